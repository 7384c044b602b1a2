"""The drop-test API and the solver contract: events, counters, failures, bad input, CSV."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.util import read_csv

from droopstop import BladeModel
from droopstop.damping import Damping, fit_proportional, thesis_proportional_constants
from droopstop.drop import initial_state, make_solver, simulate_drop
from droopstop.dynamics import DROOP, FREE, METHODS, ImpactSystem
from droopstop.presets import h46_blade, model_blade
from droopstop.units import DEG


def test_initial_state_is_the_locked_static_droop(model_blade_model):
    m = model_blade_model
    w0, v0 = initial_state(m, 2.6 * DEG)
    assert m.hinge_angle(w0) == pytest.approx(2.6 * DEG, abs=1e-5)
    assert np.all(v0 == 0)
    r = simulate_drop(m.blade, 2.6 * DEG, "swap_on", 4, t_end=0.01, model=m)
    L, e = m.blade.length, m.blade.hinge_offset
    # eq. 3.13: w_tip(0) = (L - e) beta_0 + w_sd (linearised rotation)
    from droopstop.calibration import static_droop

    assert r.tip_deflection[0] == pytest.approx((L - e) * 2.6 * DEG + static_droop(m) * L, rel=0.02)


def test_default_step_is_the_thesis_rule(model_blade_model):
    for method, n in (("swap_on", 4), ("swap_off", 6), ("physical", None)):
        sysm = ImpactSystem(model_blade_model, method, n)
        r = simulate_drop(model_blade_model.blade, 2.6 * DEG, method, n, t_end=1e-6, model=model_blade_model)
        assert r.meta["dt"] == pytest.approx(0.25 / (2 * sysm.omega_max))
    on = ImpactSystem(model_blade_model, "swap_on", 4)
    # swap_on: the highest of its modes with the hinge locked (the augmentation vectors' Ritz modes)
    assert on.omega_max == pytest.approx(on.scheme.basis(on)["omega_s"].max())
    thesis = ImpactSystem(model_blade_model, "swap_on_thesis", 4)
    assert thesis.omega_max == pytest.approx(max(thesis.basis_h.omega[-1], thesis.basis_c.omega[-1]))


@pytest.mark.parametrize("method", METHODS)
def test_events_and_counters(model_blade_model, method):
    n = None if method == "physical" else 4
    dt = 5e-5 if method == "physical" else None
    r = simulate_drop(
        model_blade_model.blade, 2.6 * DEG, method, n, "modal", t_end=0.15, dt=dt, model=model_blade_model
    )
    assert r.ok
    c = r.meta["counters"]
    kinds = [e.kind for e in r.events]
    assert kinds[0] == "contact" and c["contacts"] == kinds.count("contact") and c["releases"] == kinds.count("release")
    assert all(a == "contact" for a in kinds[::2]) and all(b == "release" for b in kinds[1::2])
    times = [e.t for e in r.events]
    assert times == sorted(times)
    # the first impact: the hinge falls onto the stop at about -1 rad/s
    assert r.events[0].hinge_rate < -0.5
    if method in ("swap_on_thesis", "exact_thesis", "swap_on_incorrect"):
        # resolved modal dynamics: contacts fall onto the stop, releases rise off it.  (Physical space
        # and swap_off carry the 1e6 penalty mode at omega dt >> 1, where the end-of-sub-step rate of
        # a Newmark step need not have the sign of the gap's crossing.)
        # (a grazing contact, located where the rate falls through zero inside the stop, has a rate of
        # round-off size: 1e-12 rad/s is allowed for it)
        for e in r.events:
            assert (e.hinge_rate < 1e-12) if e.kind == "contact" else (e.hinge_rate >= 0)
    if method in ("swap_on", "exact"):
        # a rigid stop: contacts fall onto it, and the hinge leaves it at rest (locked to round-off)
        for e in r.events:
            assert (e.hinge_rate < 0) if e.kind == "contact" else (abs(e.hinge_rate) < 1e-12)
    assert c["steps"] > 0
    if METHODS[method].time_step:
        assert c["factorizations"] >= 1
    # the contact flag and the stop moment follow the events
    assert np.all(r.stop_moment[~r.contact] == 0)


@pytest.mark.parametrize("method", ["exact", "exact_thesis"])
@pytest.mark.parametrize("n", [4, 6, 8])
def test_stop_moment_is_compressive_on_the_stop(model_blade_model, n, method):
    """The stop only pushes.  With the thesis's swap-on and 4 cantilevered modes the projected contact
    state starts with a small tensile moment (truncation of the stop's own response), gone within a
    millisecond; the stop moment from equilibrium (exact, as swap_on) is never tensile (measured)."""
    r = simulate_drop(
        model_blade_model.blade, 2.6 * DEG, method, n, "modal", t_end=0.15, output_dt=1e-4, model=model_blade_model
    )
    on = r.contact
    peak = r.stop_moment.max()
    tensile = on & (r.stop_moment < 0)
    assert peak > 0
    if n >= 6 or method == "exact":
        assert not tensile.any()
    else:
        assert r.stop_moment[tensile].min() > -0.15 * peak
        contacts = np.array([e.t for e in r.events if e.kind == "contact"])
        for t in r.t[tensile]:
            assert (t - contacts[contacts <= t].max()) < 1e-3


def test_solver_contract_step_and_advance(model_blade_model):
    sysm = ImpactSystem(model_blade_model, "swap_on", 4, "modal", [0.2 * model_blade_model.blade.length])
    w0, v0 = initial_state(model_blade_model, 2.6 * DEG)
    s = make_solver(sysm, w0, v0)
    assert s.status == "running" and s.t == 0.0 and s.contact == FREE
    ok, msg = s.step()
    assert ok and s.t == pytest.approx(s.dt) and s.n_steps == 1
    ok, msg = s.advance_to(0.026)  # on the stop after the first contact (at 0.0246 s; release at 0.028 s)
    assert ok and s.t == 0.026 and s.contact == DROOP and s.n_contacts == 1
    out = s.outputs()
    for k in ("hinge_angle", "tip_deflection", "tip_velocity", "strain", "contact", "stop_moment", "mechanical"):
        assert k in out
    assert out["contact"] and out["stop_moment"] > 0
    ok, msg = s.advance_to(0.01)
    assert not ok and "before the current time" in msg and s.status == "running"
    ok, msg = s.step(-1.0)
    assert not ok and "step size" in msg and s.status == "failed"
    ok, msg = s.advance_to(0.1)
    assert not ok and "failed" in msg


def test_state_round_trip_is_bit_identical(model_blade_model):
    for method in ("swap_on", "exact", "physical"):
        n = None if method == "physical" else 4
        sysm = ImpactSystem(model_blade_model, method, n, "modal")
        w0, v0 = initial_state(model_blade_model, 2.6 * DEG)
        s = make_solver(sysm, w0, v0, dt=5e-5 if method == "physical" else None)
        s.advance_to(0.03)
        saved = s.get_state()
        s.advance_to(0.08)
        a = s.outputs()
        s.set_state(saved)
        s.advance_to(0.08)
        b = s.outputs()
        assert a["tip_deflection"] == b["tip_deflection"] and a["hinge_angle"] == b["hinge_angle"]
        assert a["n_contacts"] == b["n_contacts"]


def test_failure_keeps_the_history(model_blade_model):
    n = model_blade_model.n_dof

    def bad(t):
        return np.full(n, np.nan) if t > 0.05 else np.zeros(n)

    r = simulate_drop(model_blade_model.blade, 2.6 * DEG, "swap_on", 4, t_end=0.2, loads=bad, model=model_blade_model)
    assert r.status == "failed" and "non-finite" in r.message
    assert 0.04 < r.t[-1] <= 0.051 and len(r.t) > 40
    assert np.all(np.isfinite(r.tip_deflection))


@pytest.mark.cpu_sensitive
def test_time_varying_loads_do_work(model_blade_model):
    # failed with OpenBLAS's Sandybridge kernels (exact method's external work 1.86 J instead of
    # 0.0099 J) until the hinged rigid-body frequency was made exactly zero; the energy books
    # close to 2e-9 of the drop energy with every kernel set measured
    m = model_blade_model
    P = m.point_load(m.blade.length, -0.5)  # 0.5 N down at the tip, ramped in
    table = (np.array([0.0, 0.1]), np.vstack([0 * P, P]))
    for method in ("swap_on", "exact"):
        r = simulate_drop(m.blade, 2.6 * DEG, method, 4, "modal", t_end=0.3, loads=table, model=m)
        base = simulate_drop(m.blade, 2.6 * DEG, method, 4, "modal", t_end=0.3, model=m)
        assert r.ok and r.tip_deflection.min() < base.tip_deflection.min()
        assert r.external_work[-1] > 0
        E0, Er = r.meta["initial_energy"], r.meta["rest_energy"]
        np.testing.assert_allclose(r.total_energy, E0, atol=1e-7 * (E0 - Er))
    r2 = simulate_drop(
        m.blade, 2.6 * DEG, "swap_on", 4, "modal", t_end=0.3, loads=lambda t: min(t / 0.1, 1) * P, model=m
    )
    a = simulate_drop(m.blade, 2.6 * DEG, "swap_on", 4, "modal", t_end=0.3, loads=table, model=m)
    np.testing.assert_allclose(r2.tip_deflection, a.tip_deflection, atol=1e-12)


def test_csv_round_trip(tmp_path, model_blade_model):
    r = simulate_drop(model_blade_model.blade, 2.6 * DEG, t_end=0.05, model=model_blade_model)
    path = r.to_csv(tmp_path / "drop.csv")
    back = read_csv(path)
    assert back.dtype.names[0] == "time"
    np.testing.assert_array_equal(back["tip.deflection"], r.tip_deflection)
    np.testing.assert_array_equal(back["gauge[1].strain"], r.strain[:, 0])


def test_h46_drop_with_negative_stop_angle_and_flap_stop():
    """Nonzero beta_DS: the swap-on coordinates about the stop keep the hinge on the stop."""
    b = h46_blade()
    m = BladeModel(b, 16)
    r = simulate_drop(b, 1.0 * DEG, "swap_on", 4, "modal", t_end=1.0, model=m, flap_stop=True)
    assert r.ok and r.meta["counters"]["contacts"] >= 1
    on = r.contact
    np.testing.assert_allclose(r.hinge_angle[on], b.droop_stop_angle, atol=1e-3 * DEG)
    ex = simulate_drop(b, 1.0 * DEG, "physical", None, "modal", t_end=1.0, model=m, dt=2e-4, flap_stop=True)
    assert r.tip_deflection.min() == pytest.approx(ex.tip_deflection.min(), rel=0.05)


def test_proportional_fit_reproduces_the_column():
    consts = thesis_proportional_constants()
    for alpha, eta in consts.values():
        assert alpha >= 0 and eta >= 0
    w = 2 * np.pi * np.array([10.0, 100.0, 300.0])
    a, e = fit_proportional(w, 0.5 / w + 1e-4 * w / 2)
    assert a == pytest.approx(1.0) and e == pytest.approx(1e-4)


BAD = [
    (dict(beta0=-1 * DEG), r"beta0 = -0\.01745\d* rad must be above the droop-stop angle"),
    (dict(beta0=0.0), r"beta0 = 0\.0 rad must be above the droop-stop angle beta_DS = 0\.0 rad"),
    (dict(beta0=math.nan), r"beta0 = nan rad must be finite"),
    (dict(t_end=0.0), r"t_end must be > 0 s, got 0\.0"),
    (dict(t_end=-1.0), r"t_end must be > 0 s, got -1\.0"),
    (dict(t_end=math.nan), r"t_end must be finite"),
    (dict(n_modes=500), r"n_modes = 500 is out of range; allowed \[1, 49\]"),
    (dict(n_modes=0), r"n_modes = 0 is out of range; allowed \[1, 49\]"),
    (dict(dt=0.0), r"dt = 0\.0 s must be > 0"),
    (dict(dt=-1e-4), r"dt = -0\.0001 s must be > 0"),
    (dict(output_dt=0.0), r"output_dt must be > 0 s"),
    (dict(method="rk4"), r"method = 'rk4' is not allowed; allowed: physical, swap_off"),
    (dict(damping="viscous"), r"damping must be one of .*got 'viscous'"),
    (dict(gauges_x_over_L=(0.2, 1.5)), r"gauges_x_over_L must be stations in \[0, 1\]"),
]


@pytest.mark.parametrize("kw, pattern", BAD)
def test_bad_input(model_blade_model, kw, pattern):
    args = dict(beta0=2.6 * DEG, method="swap_on", t_end=0.1)
    args.update(kw)
    with pytest.raises(ValueError, match=pattern):
        simulate_drop(model_blade_model.blade, model=model_blade_model, **args)


def test_negative_damping_is_refused():
    with pytest.raises(ValueError, match=r"modal damping ratios must be finite and >= 0, got \[0\.1, -0\.2\]"):
        Damping("modal", modal_ratios={"hinged": [0.1, -0.2], "cantilevered": [0.0]})
    with pytest.raises(ValueError, match=r"proportional damping \(alpha, eta\) must be finite and >= 0"):
        Damping("proportional", proportional={"hinged": (-1.0, 0.0), "cantilevered": (0.0, 0.0)})
    with pytest.raises(ValueError, match="damping must be one of"):
        simulate_drop(model_blade(), 2.6 * DEG, damping=-0.01)
