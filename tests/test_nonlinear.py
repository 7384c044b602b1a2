"""Tier 1: nonlinear bending (eq. 2.10-2.13): derivatives, elastica, Fig. 4-3 claim, Newton errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_bvp

from droopstop import Blade, BladeModel
from droopstop.nonlinear import nonlinear_energy, nonlinear_force, nonlinear_tangent
from droopstop.presets import model_blade
from droopstop.statics import ConvergenceError, linear_static, nonlinear_static


@pytest.fixture(scope="module")
def small_model():
    return BladeModel(Blade.uniform(1.0, 2.0, 0.7, 0.01, hinge_offset=0.05), 8)


@given(seed=st.integers(0, 2**31 - 1), order=st.integers(1, 5))
@settings(max_examples=25, deadline=None)
def test_force_and_tangent_match_finite_differences(small_model, seed, order):
    m = small_model
    rng = np.random.default_rng(seed)
    w = 0.2 * m.rigid_rotation(rng.uniform(-0.5, 0.5)) + 0.05 * rng.standard_normal(m.n_dof)
    f = nonlinear_force(m, w, order)
    T = nonlinear_tangent(m, w, order)
    np.testing.assert_allclose(T, T.T, atol=1e-12 * np.abs(T).max())
    eps = 1e-6
    for _ in range(3):
        d = rng.standard_normal(m.n_dof)
        # central differences: O(eps^2) accurate
        dU = (nonlinear_energy(m, w + eps * d, order) - nonlinear_energy(m, w - eps * d, order)) / (2 * eps)
        assert dU == pytest.approx(f @ d, rel=1e-5, abs=1e-9 * np.abs(f).max())
        df = (nonlinear_force(m, w + eps * d, order) - nonlinear_force(m, w - eps * d, order)) / (2 * eps)
        np.testing.assert_allclose(df, T @ d, rtol=1e-5, atol=1e-6 * np.abs(T @ d).max())


def elastica_tip(alpha: float) -> float:
    """Exact vertical tip deflection / L of a uniform cantilever with tip load alpha = P L^2 / EI.

    theta'' = -alpha cos(theta), theta(0) = 0, theta'(1) = 0, w' = sin(theta), w(0) = 0, by solve_bvp.
    """

    def rhs(s, y):
        return np.vstack([y[1], -alpha * np.cos(y[0]), np.sin(y[0])])

    def bc(a, b):
        return np.array([a[0], b[1], a[2]])

    s = np.linspace(0, 1, 60)
    y0 = np.vstack([alpha * (s - s * s / 2), alpha * (1 - s), alpha * s**2 / 2])
    sol = solve_bvp(rhs, bc, s, y0, tol=1e-10)
    assert sol.success, sol.message
    return float(sol.sol(1.0)[2])


@pytest.fixture(scope="module")
def cantilever():
    # uniform beam, rigid short hub locked on the stop -> cantilever of length L - e; no gravity
    L, EI, e = 1.0, 1.0, 0.01
    blade = Blade(
        length=L,
        hinge_offset=e,
        stations=[0, e, e, L],
        EI=[1e3, 1e3, EI, EI],
        mass_per_length=[1.0] * 4,
        thickness=[0.01] * 4,
        gravity=0.0,
    )
    return BladeModel(blade, 40), L - e, EI


@pytest.mark.parametrize("alpha", [0.25, 0.5, 0.75, 1.0])
def test_nonlinear_statics_match_the_elastica(cantilever, alpha):
    model, Lc, EI = cantilever
    P = alpha * EI / Lc**2
    exact = elastica_tip(alpha) * Lc
    nl = nonlinear_static(model, point_loads=[(model.blade.length, -P)])
    lin = linear_static(model, point_loads=[(model.blade.length, -P)])
    assert -nl.tip == pytest.approx(exact, rel=0.02)
    assert -lin.tip == pytest.approx(P * Lc**3 / (3 * EI), rel=1e-3)
    if alpha == 1.0:
        assert (-lin.tip - exact) / exact > 0.08, "linear theory must be visibly off at P L^2/EI = 1"


def test_higher_order_series_converges_to_the_elastica(cantilever):
    model, Lc, EI = cantilever
    P = EI / Lc**2
    exact = elastica_tip(1.0) * Lc
    errs = [abs(-nonlinear_static(model, point_loads=[(1.0, -P)], order=n).tip - exact) / exact for n in (1, 2, 3, 6)]
    assert errs[0] > errs[1] > errs[2] > errs[3]
    assert errs[3] < 2e-4


def test_fig_4_3_linear_and_nonlinear_differ_by_less_than_4_percent_below_18_percent_L():
    model = BladeModel(model_blade(), 24)
    L = model.blade.length
    seen_large = False
    for g in np.arange(1.0, 7.0, 0.5):
        lin, nl = linear_static(model, g), nonlinear_static(model, g)
        if -nl.tip < 0.18 * L:
            assert abs(lin.tip - nl.tip) / abs(nl.tip) < 0.04
            seen_large |= -nl.tip > 0.15 * L
        # nonlinear bending stiffens: deflection below the linear one
        assert abs(nl.tip) <= abs(lin.tip)
    assert seen_large


def test_newton_reports_non_convergence(cantilever):
    model, Lc, EI = cantilever
    with pytest.raises(ConvergenceError, match="did not converge in max_iter = 1"):
        nonlinear_static(model, point_loads=[(1.0, -EI / Lc**2)], max_iter=1)


def test_hinged_statics_are_refused(cantilever):
    model, _, _ = cantilever
    with pytest.raises(ValueError, match="hinged"):
        linear_static(model, condition="hinged")
