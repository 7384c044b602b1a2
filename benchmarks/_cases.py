"""The accuracy cases the method benchmarks share (the cases of issue 14's acceptance).

* :func:`drops`: the model blade dropped from 2.6, 4.0, 5.2, 7.6 and 9.7 deg (measured modal damping);
* :func:`rigid_lift_off`: a stiff rigid blade in a slow still-air run-up, its lift-off against the
  formula -g / (Omega^2 (2 (R - e) / 3 + e)) = beta_DS (tests/test_rotation.py's case);
* :func:`h46_run_up`: the H-46 preset run up to 40 %NR in 12 s in still air (its lift-off);
* :func:`h46_engagement`: 10 s of H-46 engagement from rest on the stop, 0 -> 30 %NR, 40 kt headwind,
  3 deg collective, 5 ms intervals (droopstop.rotor.MODAL_ERROR's case).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))

from droopstop.blade import Blade  # noqa: E402
from droopstop.build import build_unit  # noqa: E402
from droopstop.drop import simulate_drop  # noqa: E402
from droopstop.presets import get_preset, rotor_defaults  # noqa: E402
from droopstop.rotor import RotorInputs, RotorRun, StopSchedule  # noqa: E402
from droopstop.units import DEG  # noqa: E402

ANGLES = (2.6, 4.0, 5.2, 7.6, 9.7)
KT = 1852.0 / 3600.0


def drops(model, method, n, dt=None, angles=ANGLES, t_end=0.5):
    """{angle: DropResult} of the drops (output every 0.5 ms)."""
    return {
        a: simulate_drop(model.blade, a * DEG, method, n, "modal", t_end=t_end, output_dt=5e-4, dt=dt, model=model)
        for a in angles
    }


def rigid_lift_off(method, n):
    """(lift-off speed / formula - 1, events): one clean release is one event."""
    R, e, mass, beta_ds, g = 5.0, 0.25, 10.0, math.radians(-2.0), 9.81
    blade = Blade.uniform(R, 2e7, mass, 0.05, hinge_offset=e, gravity=g, droop_stop_angle=beta_ds)
    unit = build_unit(blade, method=method, n_modes=n, damping="modal", initial="rest", dt=1e-3)
    omega_lift = math.sqrt(-g / (beta_ds * (2 * (R - e) / 3 + e)))
    run = RotorRun(unit, 2 * omega_lift, resolution=0.005, schedule=StopSchedule(retract=False))
    ramp = 1.2 * omega_lift / 20.0
    h = run.history(20.0, 2e-3, lambda t: RotorInputs(ramp * t))
    rel = [ev for ev in h.events if ev.kind == "release"]
    return (ramp * rel[0].t / omega_lift - 1 if rel else float("nan")), len(h.events)


def h46_run_up(method, n, dt=None):
    """The still-air run-up's RotorHistory."""
    blade = get_preset("h46_blade")
    nr = rotor_defaults("h46_blade")["nominal_speed"]
    unit = build_unit(blade, method=method, n_modes=n, initial="rest", flap_stop=True, aero=dict(chord=0.4635), dt=dt)
    return RotorRun(unit, nr, schedule=StopSchedule(retract=False)).history(
        12.0, 5e-3, lambda t: RotorInputs(0.40 * nr * t / 12.0)
    )


def h46_engagement(method, n, dt=None):
    """The 10 s engagement's RotorHistory."""
    blade = get_preset("h46_blade")
    nr = rotor_defaults("h46_blade")["nominal_speed"]
    unit = build_unit(blade, method=method, n_modes=n, initial="rest", flap_stop=True, aero=dict(chord=0.4635), dt=dt)
    return RotorRun(unit, nr).history(
        10.0, 5e-3, lambda t: RotorInputs(0.30 * nr * t / 10.0, (math.radians(3.0), 0, 0), (40 * KT, 0.0))
    )


def thesis_failures(peaks: dict, angle: str) -> list:
    """What of a drop's peaks misses the thesis's published analytic peaks by more than the tolerances
    of tests/test_drop_thesis.py (tip 8 %, strains 15 %, first rebound 0.5 deg; at 2.6 deg also the
    snap-up 0.003 L and its time 0.01 s, the first rebound's time 0.02 s)."""
    import numpy as np

    from droopstop.reference import thesis_tables

    pub = thesis_tables()["drop_tests_published_analytic_peaks"][f"{angle}_deg"]
    out = []
    if abs(peaks["max_down_tip_over_L"] / pub["max_tip_deflection_w_over_L"] - 1) > 0.08:
        out.append(f"{angle} deg tip")
    s = np.array(peaks["max_strain"]) * 1e6 / np.array(pub["max_strain_microstrain"]) - 1
    if np.any(np.abs(s) > 0.15):
        out.append(f"{angle} deg strain {np.round(s, 3).tolist()}")
    if abs(peaks["first_rebound_deg"] - pub["first_rebound_deg"]) > 0.5:
        out.append(f"{angle} deg first rebound {peaks['first_rebound_deg']:.2f}")
    if angle == "2.6":
        if abs(peaks["snap_up_over_L"] - pub["snap_up_w_over_L"]) > 0.003:
            out.append("snap-up")
        if abs(peaks["snap_up_time_s"] - pub["snap_up_time_s"]) > 0.01:
            out.append("snap-up time")
        if abs(peaks["first_rebound_time_s"] - pub["first_rebound_time_s"]) > 0.02:
            out.append("first rebound time")
    return out
