"""Tier 1: time-step independence, second-order convergence, modal convergence (Fig. 4-7), damping."""

from __future__ import annotations

import numpy as np
import pytest

from droopstop import BladeModel
from droopstop.drop import simulate_drop
from droopstop.presets import model_blade
from droopstop.units import DEG

from conftest import fitted_rate


def test_exact_outputs_do_not_depend_on_the_output_interval(model_blade_model):
    b = model_blade_model.blade
    a = simulate_drop(b, 5.2 * DEG, "exact", 6, "modal", t_end=0.4, output_dt=1e-3, model=model_blade_model)
    c = simulate_drop(b, 5.2 * DEG, "exact", 6, "modal", t_end=0.4, output_dt=2.5e-4, model=model_blade_model)
    sub = c.t[::4]
    np.testing.assert_allclose(sub, a.t, rtol=0, atol=1e-15)
    for name in ("hinge_angle", "tip_deflection", "tip_velocity", "stop_moment", "dissipated"):
        x, y = getattr(a, name), getattr(c, name)[::4]
        np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-9 * np.abs(x).max())
    np.testing.assert_allclose(c.strain[::4], a.strain, rtol=1e-9, atol=1e-9 * np.abs(a.strain).max())
    assert [e.t for e in a.events] == [e.t for e in c.events]


def _newmark_errors(blade, model, method, n_modes, ref, factors, base_dt, t_end):
    errs = []
    dts = []
    for f in factors:
        dt = base_dt / f
        r = simulate_drop(blade, 5.2 * DEG, method, n_modes, "modal", t_end=t_end, output_dt=1e-3, dt=dt, model=model)
        assert len(r.events) == len(ref.events)
        errs.append(np.abs(r.tip_deflection - ref.tip_deflection).max() / np.abs(ref.tip_deflection).max())
        dts.append(dt)
    return np.array(dts), np.array(errs)


def test_swap_on_newmark_converges_at_second_order_to_exact(model_blade_model):
    b = model_blade_model.blade
    ref = simulate_drop(b, 5.2 * DEG, "exact", 4, "modal", t_end=0.3, output_dt=1e-3, model=model_blade_model)
    rule = simulate_drop(b, 5.2 * DEG, "swap_on", 4, "modal", t_end=1e-3, model=model_blade_model).meta["dt"]
    dts, errs = _newmark_errors(b, model_blade_model, "swap_on", 4, ref, [1, 2, 4, 8], rule, 0.3)
    rate = fitted_rate(dts, errs)
    assert 1.8 < rate < 2.2, f"observed order {rate:.2f}"
    assert errs[0] < 2e-4  # at the thesis-rule step the tip is already within 0.02 % of exact (measured 1.4e-4)


def test_physical_newmark_converges_at_second_order_to_exact_with_all_modes():
    """Physical space is the thesis's modal model (exact_thesis: the stop a penalty spring) with every
    mode.  A softer stop (factor 1e3) makes the stop mode resolvable at testable steps; the
    integrator's order does not depend on it."""
    b = model_blade(stop_stiffness_factor=1e3)
    model = BladeModel(b, 8)
    ref = simulate_drop(b, 5.2 * DEG, "exact_thesis", model.n_dof, "modal", t_end=0.1, output_dt=1e-3, model=model)
    dts, errs = _newmark_errors(b, model, "physical", None, ref, [1, 2, 4, 8], 2e-5, 0.1)
    rate = fitted_rate(dts, errs)
    assert 1.8 < rate < 2.2, f"observed order {rate:.2f}"


def test_swap_off_newmark_self_convergence_is_second_order(model_blade_model):
    """swap_off has no closed form on the stop (the stop couples the modes): Richardson ratio instead."""
    b = model_blade_model.blade
    runs = [
        simulate_drop(b, 2.6 * DEG, "swap_off", 6, "modal", t_end=0.05, output_dt=1e-3, dt=dt, model=model_blade_model)
        for dt in (4e-5, 2e-5, 1e-5)
    ]
    d1 = np.abs(runs[0].tip_deflection - runs[1].tip_deflection).max()
    d2 = np.abs(runs[1].tip_deflection - runs[2].tip_deflection).max()
    assert 3.0 < d1 / d2 < 5.0


def strain_peak(model, method, n):
    r = simulate_drop(model.blade, 9.7 * DEG, method, n, "modal", t_end=0.5, output_dt=5e-4, model=model)
    return max(r.strain[:, 0])


def test_fig_4_7_modal_convergence(model_blade_model):
    """Max strain at x/L = 0.2 for the 9.7 deg drop against exact with 16 modes (thesis Fig. 4-7)."""
    ref = strain_peak(model_blade_model, "exact", 16)
    on = {n: strain_peak(model_blade_model, "swap_on", n) for n in (2, 3, 4)}
    off = {n: strain_peak(model_blade_model, "swap_off", n) for n in (2, 3, 4)}
    assert min(n for n in on if abs(on[n] / ref - 1) <= 0.02) <= 4  # swapping on: converged by 4 modes
    assert all(abs(off[n] / ref - 1) > 0.02 for n in off)  # swapping off: needs more
    assert abs(off[2] / ref - 1) > abs(off[4] / ref - 1)


def test_damping_removes_small_rebounds_and_lowers_strain(model_blade_model):
    """Thesis 4.3 (5.5 deg drop): with measured damping the smaller rebounds vanish, peak strain drops."""
    b = model_blade_model.blade
    res = {
        d: simulate_drop(b, 5.5 * DEG, "exact", 8, d, t_end=1.0, output_dt=5e-4, model=model_blade_model).peaks()
        for d in ("none", "modal")
    }
    small = {d: sum(1 for _, a in res[d]["rebounds_deg"] if a < 1.0) for d in res}
    assert small["modal"] < small["none"]
    assert small["none"] >= 3
    assert res["modal"]["max_strain"][0] < 0.95 * res["none"]["max_strain"][0]
    # the tip deflection barely changes (thesis: "minimal effect on the tip deflections")
    assert res["modal"]["max_down_tip_over_L"] == pytest.approx(res["none"]["max_down_tip_over_L"], rel=0.05)


@pytest.mark.parametrize("angle", [2.6, 5.5])
def test_incorrect_swap_shows_the_thesis_artefacts(model_blade_model, angle):
    """Thesis 4.2: hinge above its drop angle, or below the stop, or a jumping tip."""
    r = simulate_drop(
        model_blade_model.blade,
        angle * DEG,
        "swap_on_incorrect",
        4,
        "modal",
        t_end=0.5,
        output_dt=5e-4,
        model=model_blade_model,
    )
    L = model_blade_model.blade.length
    above = np.degrees(r.hinge_angle[r.t > 0.01]).max() > angle
    below = np.degrees(r.hinge_angle).min() < -0.1
    jumps = np.abs(np.diff(r.tip_deflection)).max() > 0.02 * L
    assert above or below or jumps
    good = simulate_drop(
        model_blade_model.blade, angle * DEG, "swap_on", 4, "modal", t_end=0.5, output_dt=5e-4, model=model_blade_model
    )
    assert np.degrees(good.hinge_angle[good.t > 0.01]).max() < angle
    assert np.degrees(good.hinge_angle).min() > -0.01
    assert np.abs(np.diff(good.tip_deflection)).max() < 0.005 * L


@pytest.mark.parametrize("angle", [2.6, 4.0, 5.2, 7.6, 9.7])
def test_long_drops_never_pass_through_the_stop_or_gain_energy(model_blade_model, angle):
    """Regression: a truncated release projection once left the blade inside the stop, where the
    falling-gap event never fired and the blade fell through it (tip -0.77 L after 1 s)."""
    for method in ("swap_on", "exact"):
        r = simulate_drop(model_blade_model.blade, angle * DEG, method, 4, "modal", t_end=2.0, model=model_blade_model)
        assert r.ok
        assert np.degrees(r.hinge_angle).min() > -0.01
        assert r.tip_deflection.min() > -0.2 * model_blade_model.blade.length
        scale = r.meta["initial_energy"] - r.meta["rest_energy"]
        assert min(e.energy_jump for e in r.events) > -1e-12 * scale


@pytest.mark.parametrize("rigid", [True, False])
def test_modal_solution_one_form_equals_the_per_kind_forms(rigid):
    """The one-form evaluation of the usual mode set (underdamped, or rigid and undamped) against the
    per-kind closed forms it short-cuts, values, rates and integrals, over many periods."""
    from droopstop.solvers.exact import ModalSolution

    rng = np.random.default_rng(3)
    omega = np.array([0.0 if rigid else 1.5, 3.0, 40.0, 700.0, 2500.0])
    c = np.array([0.0, 0.3, 2.0, 30.0, 0.0])  # zeta < 1 for every elastic mode
    q0, v0, f0, f1 = (rng.normal(size=5) for _ in range(4))
    sol = ModalSolution(q0, v0, f0, f1, omega, c)
    assert sol.simple and sol._cubic == rigid
    s = np.concatenate([[0.0], np.sort(rng.uniform(0, 2.0, 200))]).reshape(-1, 1)
    fast, slow = sol._simple(s, True), sol._general(s, True)
    for a, b in zip(fast, slow):
        assert np.allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
    # and it solves the ODE: q'' + c q' + omega^2 q = f0 + f1 s (q'' by central differences of q')
    h = 1e-6
    sp = np.array([0.3, 0.7, 1.1])
    _, qd_p = sol(sp + h)
    _, qd_m = sol(sp - h)
    q, qd = sol(sp)
    qdd = (qd_p - qd_m) / (2 * h)
    resid = qdd + c * qd + omega**2 * q - (f0 + f1 * sp[:, None])
    assert np.abs(resid).max() < 1e-5 * max(1.0, np.abs(omega**2 * q).max())


def _bits(r) -> list:
    import dataclasses

    arrays = [getattr(r, f.name) for f in dataclasses.fields(r)]
    return [np.ascontiguousarray(a).tobytes() for a in arrays if isinstance(a, np.ndarray)] + [
        repr([(e.kind, e.stop, e.t) for e in r.events]),
        repr(r.meta["counters"]),
        r.status,
        r.message,
    ]


@pytest.mark.parametrize("method, n, angle", [("exact", 4, 9.7), ("exact", 6, 2.6), ("exact_thesis", 4, 5.2)])
def test_the_exact_methods_batched_outputs_are_the_point_by_point_ones(model_blade_model, monkeypatch, method, n, angle):  # noqa: E501
    """ExactModalSolver.advance_through evaluates the outputs between events together; the result is
    the one-advance-per-output result bit for bit (states, books, events, counters), with a load
    table (segment ends between outputs) and with outputs finer than the event search's samples."""
    from droopstop.solvers.base import ImpactSolver
    from droopstop.solvers.exact import ExactModalSolver

    m = model_blade_model
    P = m.point_load(m.blade.length, -0.5)
    table = (np.array([0.0, 0.0123, 0.1]), np.vstack([0 * P, 0.3 * P, P]))
    cases = [dict(t_end=0.6, output_dt=1e-3), dict(t_end=0.3, output_dt=7e-5, loads=table)]
    for kw in cases:
        batched = simulate_drop(m.blade, angle * DEG, method, n, "modal", model=m, **kw)
        with monkeypatch.context() as mp:
            mp.setattr(ExactModalSolver, "advance_through", ImpactSolver.advance_through)
            single = simulate_drop(m.blade, angle * DEG, method, n, "modal", model=m, **kw)
        assert batched.ok and len(batched.events) > 3
        assert _bits(batched) == _bits(single)
