"""Tier 1: energy honesty of every integrator (undamped 1 s drop from 9.7 deg, thesis 4.2/4.3).

The scale of the energy check is the energy available to the drop, E0 - E_rest, where E_rest is the
static equilibrium on the stop (the lowest energy state).
"""

from __future__ import annotations

import numpy as np
import pytest

from droopstop.drop import simulate_drop
from droopstop.units import DEG

CORRECT = [
    ("physical", None, 1e-4),  # the thesis-rule step (~3e-8 s) is impractical; Newmark conserves energy at any step
    ("swap_off", 6, None),
    ("swap_on", 4, None),
    ("exact", 4, None),
    ("exact", 12, None),
]


@pytest.fixture(scope="module")
def undamped(model_blade_model):
    out = {}
    for method, n, dt in CORRECT + [("swap_on_incorrect", 4, None)]:
        out[(method, n)] = simulate_drop(
            model_blade_model.blade,
            9.7 * DEG,
            method,
            n,
            "none",
            t_end=1.0,
            output_dt=1e-3,
            dt=dt,
            model=model_blade_model,
        )
    return out


@pytest.mark.parametrize("method, n, dt", CORRECT, ids=[f"{m}-{n}" for m, n, _ in CORRECT])
def test_energy_never_created(undamped, method, n, dt):
    r = undamped[(method, n)]
    assert r.ok, r.message
    assert r.meta["counters"]["contacts"] >= 3
    E0, Er = r.meta["initial_energy"], r.meta["rest_energy"]
    excess = (r.mechanical.max() - E0) / (E0 - Er)
    assert excess <= 0.005, f"{method}: energy rose {100 * excess:.3f} % above its initial value"
    # every switch removes energy or keeps it (never creates more than round-off)
    assert all(e.energy_jump > -1e-9 * (E0 - Er) for e in r.events)
    # the books close: E_mech + D + impact loss = E0 (no damping here, D = 0)
    np.testing.assert_allclose(r.total_energy, E0, atol=1e-8 * (E0 - Er))
    assert np.abs(r.dissipated).max() < 1e-12 * (E0 - Er)


def test_incorrect_swap_creates_energy(undamped):
    r = undamped[("swap_on_incorrect", 4)]
    E0, Er = r.meta["initial_energy"], r.meta["rest_energy"]
    assert (r.mechanical.max() - E0) / (E0 - Er) > 0.005


def test_damped_books_balance(model_blade_model):
    for method, n in (("swap_on", 4), ("swap_off", 6), ("exact", 6)):
        r = simulate_drop(model_blade_model.blade, 5.2 * DEG, method, n, "modal", t_end=0.5, model=model_blade_model)
        E0, Er = r.meta["initial_energy"], r.meta["rest_energy"]
        assert np.all(np.diff(r.dissipated) >= -1e-12)
        assert r.dissipated[-1] > 0.1 * (E0 - Er)
        np.testing.assert_allclose(r.total_energy, E0, atol=1e-8 * (E0 - Er))


def test_exact_dissipation_matches_quadrature(model_blade_model):
    """The closed-form dissipation equals int c q'^2 dt evaluated by dense quadrature."""
    from droopstop.dynamics import ImpactSystem
    from droopstop.solvers.exact import ModalSolution

    # the hinged modes of the thesis's swap-on (the closed forms are the same for every modal method;
    # exact's free set also has a heavily damped Ritz mode of 2500 Hz that this grid cannot resolve)
    sysm = ImpactSystem(model_blade_model, "exact_thesis", 6, "modal")
    ph = sysm.phases[0]
    rng = np.random.default_rng(1)
    k = ph.n
    q0, v0 = rng.standard_normal(k) * 1e-3, rng.standard_normal(k) * 1e-2
    f1 = rng.standard_normal(k) * 1e-2
    sol = ModalSolution(q0, v0, ph.f, f1, ph.omega, ph.c_diag)
    s = np.linspace(0.0, 0.05, 200001)
    q, qd, iq = sol(s, integral=True)
    quad = np.trapezoid(ph.c_diag * qd**2, s, axis=0).sum()
    w2 = ph.omega**2
    f_end = ph.f + f1 * s[-1]
    diss = -(0.5 * (qd[-1] ** 2 - v0**2) + 0.5 * w2 * (q[-1] ** 2 - q0**2)) + (f_end * q[-1] - ph.f * q0) - f1 * iq[-1]
    assert diss.sum() == pytest.approx(quad, rel=1e-6)
    # and the closed form solves the ODE: q'' + c q' + w^2 q = f0 + f1 s (finite differences)
    acc = np.gradient(qd, s, axis=0)
    res = acc + ph.c_diag * qd + w2 * q - (ph.f + f1 * s[:, None])
    assert np.abs(res[5:-5]).max() < 1e-5 * np.abs(w2 * q).max()
