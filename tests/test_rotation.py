"""Tier 1: the rotating blade against rotating-beam tables, rigid-blade flapping theory and energy
balances; the retracting stops; the modal methods against physical space in an engagement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import eigh

from droopstop import Blade, BladeModel
from droopstop.build import build_unit
from droopstop.dynamics import DROOP, FREE, Config
from droopstop.modal import rotating_frequencies
from droopstop.rotor import RotorInputs, RotorRun, StopSchedule

from conftest import fitted_rate

# Wright, Smith, Thresher & Wang, "Vibration modes of centrifugally stiffened beams", J. Appl. Mech.
# 49 (1982) 197-202, Table 1 (also Hodges & Rutkowski, AIAA J. 19 (1981) 1459-1466): uniform
# cantilever clamped on the axis of rotation, omega / sqrt(EI / (m L^4)) at
# lambda = Omega sqrt(m L^4 / EI), first three flapping modes.
ROTATING_CANTILEVER = {
    0: (3.5160, 22.0345, 61.6972),
    1: (3.6816, 22.1810, 61.8418),
    2: (4.1373, 22.6149, 62.2732),
    3: (4.7973, 23.3203, 62.9850),
    4: (5.5850, 24.2733, 63.9668),
    5: (6.4495, 25.4461, 65.2050),
    6: (7.3604, 26.8091, 66.6840),
    7: (8.2996, 28.3341, 68.3860),
    8: (9.2568, 29.9954, 70.2930),
    9: (10.2257, 31.7705, 72.3867),
    10: (11.2023, 33.6404, 74.6493),
    11: (12.1843, 35.5890, 77.0638),
    12: (13.1702, 37.6031, 79.6145),
}


def uniform_cantilever(n_elements=40):
    # EI = m = L = 1; the "hinge" sits on a regular node 1/40 out and the stop spring (1e6 x the weight
    # moment) makes it a clamp: a cantilever of length L clamped on the axis.  (A hinge in a tiny
    # element would put the penalty eigenvalue ~1e20 next to the low modes and cost eigh accuracy.)
    b = Blade.uniform(1.0, 1.0, 1.0, 0.01, hinge_offset=1.0 / 40, gravity=0.0)
    return BladeModel(b, n_elements)


@pytest.mark.parametrize("lam", sorted(ROTATING_CANTILEVER))
def test_rotating_uniform_cantilever_matches_the_published_table(lam):
    model = uniform_cantilever()
    # the FE eigenproblem (K_c + Omega^2 K_G) w = omega^2 M w: within 0.5 %, in fact within 2e-5
    lam2 = eigh(model.K_rot("cantilevered", float(lam)), model.M, eigvals_only=True, driver="gvd")[:3]
    np.testing.assert_allclose(np.sqrt(lam2), ROTATING_CANTILEVER[lam], rtol=5e-3)
    np.testing.assert_allclose(np.sqrt(lam2), ROTATING_CANTILEVER[lam], rtol=2e-5)
    # the modal projection the modal methods integrate (all modes, the stop's penalty mode included,
    # whose ~1e13 eigenvalue limits the absolute accuracy): within 1e-4
    w = rotating_frequencies(model, "cantilevered", float(lam), 3)
    np.testing.assert_allclose(w, ROTATING_CANTILEVER[lam], rtol=1e-4)


def test_rotating_cantilever_converges_at_fourth_order_in_the_element_size():
    lam = 12.0

    def second(n):
        m = uniform_cantilever(n)
        return math.sqrt(eigh(m.K_rot("cantilevered", lam), m.M, eigvals_only=True, driver="gvd")[1])

    ns = np.array([5, 10, 20])
    err = [abs(second(n) / ROTATING_CANTILEVER[12][1] - 1) for n in ns]
    assert 3.6 < fitted_rate(1.0 / ns, np.array(err)) < 4.4


@pytest.mark.parametrize("e", [0.05, 0.10])
@pytest.mark.parametrize("omega", [0.5, 5.0, 20.0])
def test_rigid_flap_frequency_of_an_articulated_blade(e, omega):
    """Omega sqrt(1 + 3/2 e / (R - e)) for a rigid uniform blade hinged at e (stiff EI)."""
    b = Blade.uniform(1.0, 1e4, 1.0, 0.01, hinge_offset=e, gravity=0.0)
    w1 = rotating_frequencies(BladeModel(b, 40), "hinged", omega, 1)[0]
    assert w1 == pytest.approx(omega * math.sqrt(1 + 1.5 * e / (1 - e)), rel=5e-3)


def test_with_zero_offset_the_first_hinged_mode_is_the_rotor_speed():
    # e -> 0: the mesh needs a hinge node, and elements shorter than 1e-3 L are refused (see
    # BladeModel), so e = 1e-3 L, where the formula gives 1.00075 Omega
    b = Blade.uniform(1.0, 1.0, 1.0, 0.01, hinge_offset=1e-3, gravity=0.0)
    model = BladeModel(b, 40)
    for omega in (1.0, 5.0, 20.0):
        assert rotating_frequencies(model, "hinged", omega, 1)[0] == pytest.approx(omega, rel=1e-3)
    with pytest.raises(ValueError, match=r"shorter than 0\.001 x the blade length"):
        BladeModel(Blade.uniform(1.0, 1.0, 1.0, 0.01, hinge_offset=1e-4, gravity=0.0), 40)


def test_hinged_and_cantilevered_modes_converge_as_the_rotor_speeds_up():
    model = BladeModel(Blade.uniform(1.0, 1.0, 1.0, 0.01, hinge_offset=0.05, gravity=0.0), 40)
    ratios = []
    for omega in (0.0, 2.0, 5.0, 10.0, 20.0, 40.0):
        h = rotating_frequencies(model, "hinged", omega, 3)
        c = rotating_frequencies(model, "cantilevered", omega, 3)
        ratios.append(c[:2] / np.maximum(h[:2], 1e-300) if omega else c[:2] / h[1:3])
    gaps = [abs(r[0] - 1) for r in ratios[1:]]
    assert all(a > b for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[-1] < 0.05


# ---------------------------------------------------------------------------- rigid rotor in hover
def rigid_rotor(gamma_target, chord=0.1, rho=1.225, a=5.73, e=2e-3, gravity=0.0, droop=-0.5):
    """A stiff uniform blade of R = 1 m whose Lock number is gamma_target (mass set from it)."""
    R = 1.0
    # gamma = rho a c R^4 / I_beta,  I_beta = m R^3 / 3  ->  m = 3 rho a c R / gamma
    m = 3.0 * rho * a * chord * R / gamma_target
    b = Blade.uniform(R, 1e3 * m * R**4 * 100, m, 0.01, hinge_offset=e, gravity=gravity, droop_stop_angle=droop)
    return b


def hover_unit(blade, **kw):
    aero = dict(n_stations=30, chord=0.1, rho=1.225, airfoil=dict(lift_slope=5.73, cd0=0.0, drag_rise=1e-9))
    return build_unit(blade, method="swap_on", n_modes=3, damping="none", initial="drop", beta0=0.0, aero=aero, **kw)


@pytest.mark.parametrize("theta_deg, vz", [(6.0, 0.0), (8.0, -0.4)])
def test_hover_coning_of_a_rigid_articulated_blade(theta_deg, vz):
    """beta_0 = gamma (theta_0 / 8 - lambda / 6), lambda = -V_z / (Omega R) (inflow down > 0)."""
    gamma, omega = 6.0, 20.0
    blade = rigid_rotor(gamma)
    unit = hover_unit(blade)
    m = blade.mass_per_length[0]
    i_beta = m * (1.0**3 - blade.hinge_offset**3) / 3
    gamma_model = 1.225 * 5.73 * 0.1 * (1.0 - blade.hinge_offset) ** 4 / i_beta
    run = RotorRun(unit, omega, resolution=0.0, schedule=StopSchedule(retract=False))
    theta = math.radians(theta_deg)
    h = run.history(3.0, 2e-3, lambda t: RotorInputs(omega, (theta, 0, 0), (0, 0), vz))
    assert h.status == "finished", h.message
    beta = h["hinge_angle"][-50:].mean()
    lam = -vz / (omega * 1.0)
    expected = gamma_model * (theta / 8 - lam / 6)
    assert beta == pytest.approx(expected, rel=0.02)
    assert np.ptp(h["hinge_angle"][-50:]) < 1e-3 * abs(expected)  # steady


def test_flap_damping_ratio_is_lock_number_over_16():
    """Free decay from 5 deg at zero pitch in hover (no gravity): zeta = gamma / 16."""
    gamma, omega = 4.0, 20.0
    blade = rigid_rotor(gamma)
    aero = dict(n_stations=30, chord=0.1, rho=1.225, airfoil=dict(lift_slope=5.73, cd0=0.0, drag_rise=1e-9))
    unit = build_unit(blade, method="swap_on", n_modes=3, damping="none", beta0=math.radians(5.0), aero=aero)
    run = RotorRun(unit, omega, resolution=0.0, schedule=StopSchedule(retract=False))
    h = run.history(1.0, 1e-4, lambda t: RotorInputs(omega))
    assert h.status == "finished", h.message
    beta = h["hinge_angle"]
    peaks = [i for i in range(1, len(beta) - 1) if beta[i] > beta[i - 1] and beta[i] >= beta[i + 1] and beta[i] > 0]
    assert len(peaks) >= 2
    delta = math.log(beta[peaks[0]] / beta[peaks[1]])
    zeta = delta / math.sqrt(4 * math.pi**2 + delta**2)
    m = blade.mass_per_length[0]
    i_beta = m * (1.0 - blade.hinge_offset**3) / 3
    gamma_model = 1.225 * 5.73 * 0.1 * (1.0 - blade.hinge_offset) ** 4 / i_beta
    assert zeta == pytest.approx(gamma_model / 16, rel=0.05)


# ---------------------------------------------------------------------------- gravity and the droop stop
@pytest.mark.parametrize("method, n_modes", [("physical", None), ("swap_off", 8), ("swap_on", 4), ("swap_on", 8)])
def test_a_rigid_blade_lifts_off_the_droop_stop_where_centrifugal_balances_gravity(method, n_modes):
    """-g / (Omega^2 (2 (R - e) / 3 + e)) = beta_DS in a slow, still-air run-up at zero pitch, with one
    release and no re-contact.

    Measured: physical 0.012 %, swap_off (8 modes) 0.013 %, swap_on (4 and 8 modes) 0.012 % from the
    formula.  (The thesis's swap-on, which decides the release on the hinge rotation of its truncated
    cantilevered modes, is +1.0 % off with 4 modes and chatters with 8; see droopstop.rotor.)"""
    R, e, m, beta_ds, g = 5.0, 0.25, 10.0, math.radians(-2.0), 9.81
    EI = 2e7  # first cantilevered mode ~ 200 rad/s, far above the lift-off speed (~9 rad/s)
    blade = Blade.uniform(R, EI, m, 0.05, hinge_offset=e, gravity=g, droop_stop_angle=beta_ds)
    unit = build_unit(blade, method=method, n_modes=n_modes, damping="modal", initial="rest", dt=1e-3)
    omega_lift = math.sqrt(-g / (beta_ds * (2 * (R - e) / 3 + e)))
    run = RotorRun(unit, 2 * omega_lift, resolution=0.005, schedule=StopSchedule(retract=False))
    ramp = 1.2 * omega_lift / 20.0  # rad/s per s
    h = run.history(20.0, 2e-3, lambda t: RotorInputs(ramp * t))
    assert h.status == "finished", h.message
    releases = [ev for ev in h.events if ev.kind == "release"]
    assert len(releases) == 1 and not [ev for ev in h.events if ev.kind == "contact"]
    assert ramp * releases[0].t == pytest.approx(omega_lift, rel=0.005 if method == "swap_on" else 0.01)


@pytest.fixture(scope="module")
def still_air_run_ups():
    """Still-air run-ups of the H-46 preset to 40 %NR in 12 s: physical space (1e-4 s) and the methods."""
    from droopstop.presets import get_preset, rotor_defaults

    blade = get_preset("h46_blade")
    nr = rotor_defaults("h46_blade")["nominal_speed"]
    out = {}
    for method, n, dt in (("physical", None, 1e-4), ("swap_off", 6, None), ("swap_on", 4, None)):
        unit = build_unit(blade, method=method, n_modes=n, initial="rest", flap_stop=True, aero=dict(chord=0.4635),
                          dt=dt)
        run = RotorRun(unit, nr, schedule=StopSchedule(retract=False))
        out[method] = run.history(12.0, 5e-3, lambda t: RotorInputs(0.40 * nr * t / 12.0))
    return blade, out


@pytest.mark.parametrize("method", ["swap_off", "swap_on"])
def test_still_air_run_up_of_the_h46_sits_on_the_stop_then_lifts_off_once(still_air_run_ups, method):
    """One release and no re-contact, within 1 % of physical space (measured: physical 11.4822 s,
    swap_on/4 11.4822 s, swap_off/6 11.477 s; the thesis's swap-on/4 5.5 % early, with 7 re-contacts)."""
    blade, runs = still_air_run_ups
    h, ref = runs[method], runs["physical"]
    for run in (h, ref):
        assert run.status == "finished", run.message
    kinds = [(ev.kind, ev.stop) for ev in h.events]
    assert kinds == [("release", "droop")], kinds  # no chatter before, no spurious contacts after
    assert [(ev.kind, ev.stop) for ev in ref.events] == [("release", "droop")]
    lift = h.events[0].t
    assert lift == pytest.approx(ref.events[0].t, rel=0.01)
    on = h["t"] < lift
    assert np.all(h["status"][on] == DROOP)
    assert np.abs(h["hinge_angle"][on] - blade.droop_stop_angle).max() < math.radians(1e-3)


# ---------------------------------------------------------------------------- stops and energy
def engaged_h46(method="swap_on", **kw):
    from droopstop.presets import get_preset, rotor_defaults

    blade = get_preset("h46_blade")
    unit = build_unit(blade, method=method, initial="rest", flap_stop=True, aero=dict(chord=0.4635), **kw)
    return unit, rotor_defaults("h46_blade")["nominal_speed"]


@pytest.mark.cpu_sensitive
def test_a_stop_retracting_under_the_resting_blade_creates_no_energy():
    unit, nr = engaged_h46()
    s = unit.solver
    assert s.contact == DROOP
    before = s.outputs()
    e0 = before["mechanical"] + before["dissipated"] + before["impact_loss"] - before["external_work"]
    applied = s.set_config(Config(0.0, droop=False, flap=True))
    assert not applied.droop and s.contact == FREE
    ev = s.events[-1]
    assert ev.kind == "retract" and ev.stop == "droop" and ev.energy_jump >= 0
    after = s.outputs()
    # the release keeps the state exactly; the two energies are the same state's summed in two
    # bases, equal up to round-off, which the H-46's stiff hub makes about 1e-11 of the energy:
    # +1.4e-9 J of -253.34 J under OPENBLAS_CORETYPE=Sandybridge, < 1e-12 J under SkylakeX
    assert after["mechanical"] <= before["mechanical"] + 2e-11 * abs(before["mechanical"])
    e1 = after["mechanical"] + after["dissipated"] + after["impact_loss"] - after["external_work"]
    assert e1 == pytest.approx(e0, abs=1e-9 * abs(e0))


def test_a_stop_extends_only_into_a_gap():
    unit, nr = engaged_h46()
    s = unit.solver
    s.set_config(Config(0.0, droop=False, flap=True))  # retracted under the resting blade: it falls
    ok, msg = s.advance_to(0.5)
    assert ok, msg
    assert s.outputs()["hinge_angle"] < unit.blade.droop_stop_angle  # below the stop now
    applied = s.set_config(Config(0.0, droop=True, flap=True))
    assert not applied.droop  # would start compressed: stays retracted
    assert s.contact == FREE


def test_energy_books_close_over_an_engagement_with_wind_and_stop_impacts():
    unit, nr = engaged_h46()
    run = RotorRun(unit, nr)
    kt = 1852.0 / 3600.0
    h = run.history(
        12.0, 5e-3, lambda t: RotorInputs(0.30 * nr * min(t / 12.0, 1.0), (math.radians(3.0), 0, 0), (40 * kt, 0.0))
    )
    assert h.status == "finished", h.message
    assert sum(1 for ev in h.events if ev.kind == "contact") >= 2  # the blade sails and hits the stop
    scale = np.abs(h["external_work"]).max() + np.abs(h["mechanical"] - h["mechanical"][0]).max()
    assert np.ptp(h.balance) < 1e-9 * scale


def test_the_operator_speed_resolution_changes_little():
    kt = 1852.0 / 3600.0
    out = []
    for res in (0.0, 0.005):
        unit, nr = engaged_h46()
        run = RotorRun(unit, nr, resolution=res)
        out.append(
            run.history(
                6.0, 5e-3, lambda t, nr=nr: RotorInputs(0.30 * nr * t / 6.0, (math.radians(3.0), 0, 0), (40 * kt, 0.0))
            )
        )
    a, b = out
    for name in ("tip_deflection", "hinge_angle"):
        assert np.abs(a[name] - b[name]).max() < 2e-3 * np.abs(a[name]).max()


def test_the_exact_method_refuses_rotation_with_a_reason():
    from droopstop.cosim import BladeCoSim

    core = BladeCoSim.create({"solver.method": "exact"})
    core.set_inputs({"rotor.speed": 1.0})
    ok, msg = core.do_step(0.0, 1e-3)
    assert not ok and "solver.method = 'exact'" in msg and "rotor.speed = 1.0" in msg
    core.set_inputs({"rotor.speed": 0.0})
    assert core.do_step(0.0, 1e-3)[0]


def test_modal_methods_in_an_engagement():
    """The measured errors of droopstop.rotor.MODAL_ERROR hold (within 1.5x, they are pointwise
    maxima over 10 s): physical space at 2e-4 s as the reference (within 8.6e-5 of the tip's range
    of physical space at 5e-5 s), swap_on with 4 modes (the acceptance: tip within 0.10 of the range;
    measured 0.0013), swap_off with 6, and the thesis's swap-on with 4."""
    from droopstop.rotor import MODAL_ERROR

    kt = 1852.0 / 3600.0

    def run(method, n_modes=None, dt=None):
        unit, nr = engaged_h46(method, n_modes=n_modes, dt=dt)
        h = RotorRun(unit, nr).history(
            10.0, 5e-3, lambda t: RotorInputs(0.30 * nr * t / 10.0, (math.radians(3.0), 0, 0), (40 * kt, 0.0))
        )
        assert h.status == "finished", h.message
        return h

    ref = run("physical", dt=2e-4)
    scale = {col: np.abs(ref[col]).max() for col in ("tip_deflection", "hinge_angle")}
    for method, n in (("swap_on", 4), ("swap_off", 6), ("swap_on_thesis", 4)):
        h = run(method, n)
        err = {key: np.abs(h[col] - ref[col]).max() / scale[col] for col, key in
               (("tip_deflection", "tip"), ("hinge_angle", "hinge"))}
        for key, e in err.items():
            # the reference's own error (8.6e-5 tip, 8.7e-4 hinge) is added to the bound
            assert e < 1.5 * MODAL_ERROR[(method, n)][key] + (1e-4 if key == "tip" else 1e-3), (method, n, key, e)
        if method == "swap_on":
            assert err["tip"] <= 0.10  # the acceptance of issue 14
            assert h["tip_deflection"].min() == pytest.approx(ref["tip_deflection"].min(), rel=0.01)
