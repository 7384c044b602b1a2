"""Tier 1: RotorRun.history with its inputs evaluated ahead, the intervals between two rotor-speed
levels in one compiled call (droopstop.kernel.KernelStep.advance_table, step.c's ds_run), is the
interval-by-interval history (ahead=1: KernelStep.step, else the reference) to the bit: every
column, every event, the status and the message, for every form of input and every reason the
compiled run stops (a new level, an event, a stop that retracts, an input it does not take)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from droopstop.build import build_unit
from droopstop.presets import get_preset, rotor_defaults
from droopstop.rotor import RotorInputs, RotorRun, StopSchedule

KT = 1852.0 / 3600.0
NR = rotor_defaults("h46_blade")["nominal_speed"]


def _run(method="swap_on", schedule=None, **kw):
    blade = get_preset("h46_blade", droop_stop_angle=math.radians(-1.25), flap_stop_angle=math.radians(1.5))
    unit = build_unit(blade, method=method, initial="rest", flap_stop=True, aero=dict(chord=0.4635), **kw)
    return RotorRun(unit, NR, schedule=schedule or StopSchedule())


def _same(a, b):
    """Two histories equal to the bit (NaN where NaN)."""
    assert a.status == b.status and a.message == b.message
    assert list(a.cols) == list(b.cols)
    for name in a.cols:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert [(e.t, e.kind, e.stop) for e in a.events] == [(e.t, e.kind, e.stop) for e in b.events]


def _history(ahead, inputs, t_end=6.0, dt=5e-3, **kw):
    run = _run(**kw)
    h = run.history(t_end, dt, inputs, ahead=ahead)
    return h, run


def _gusty(t):
    """A run-up through the flap stop's retraction (35 %NR) with wind, pitch and a varying airwake."""
    vz = [0.5 * math.sin(3.0 * t + 0.2 * i) for i in range(15)]
    return RotorInputs(0.45 * NR * t / 6.0, (math.radians(3.0), 0.01 * t, 0), (40 * KT, 2.0), vz)


@pytest.mark.parametrize("method", ["swap_on", "swap_off"])
def test_a_history_taken_ahead_is_the_interval_by_interval_one_to_the_bit(engine, method):
    engine("compiled")
    a, run = _history(64, _gusty, method=method)
    b, _ = _history(1, _gusty, method=method)
    _same(a, b)
    assert a.status == "finished" and sum(e.kind == "contact" for e in a.events) >= 2
    assert any(e.kind == "release" for e in a.events)
    kern = run.kernel
    # most intervals in the compiled runs: the others are the new levels, the events, the stops
    assert kern.n_table >= 0.8 * len(a["t"]), (kern.n_table, kern.n_steps, kern.n_reference)
    assert np.ptp(a.balance) < 1e-9 * (np.abs(a["external_work"]).max() + np.ptp(a["mechanical"]))


def test_the_compiled_runs_stop_where_the_stops_retract_and_extend(engine):
    """Up through both retractions (flap 35 %, droop 70 %NR) and down again through both engagements."""
    engine("compiled")

    def inputs(t):
        ratio = 0.8 * (t / 4.0 if t < 4.0 else (8.0 - t) / 4.0)
        return RotorInputs(ratio * NR, (math.radians(2.0), 0, 0), (20 * KT, 0.0))

    a, run = _history(64, inputs, t_end=8.0)
    b, _ = _history(1, inputs, t_end=8.0)
    _same(a, b)
    assert run.kernel.n_table > 0
    omega = a["omega_q"]
    assert omega.max() > 0.75 * NR


@pytest.mark.parametrize(
    "form",
    [
        "float", "list", "array", "numpy scalar", "ints", "numpy floats", "a string pitch",
        "a list of the wrong length", "an airwake list of ints", "airwakes of one value and of the stations mixed",
        "a string airwake",
    ],
)  # fmt: skip
def test_every_form_of_input_gives_the_same_history_ahead_or_not(engine, form):
    engine("compiled")

    def inputs(t):
        omega, pitch, wind, vz = 0.3 * NR * t / 3.0, (math.radians(3.0), 0.0, 0.0), (40 * KT, 0.0), 0.25
        odd = 1.0 <= t < 1.5  # the form applies to these intervals only
        if form == "list":
            vz = [0.25 + 0.01 * i for i in range(15)]
        elif form == "array":
            vz = np.linspace(0.0, 0.5, 15)
        elif form == "numpy scalar":
            vz = np.float64(0.25)
        elif form == "ints":
            pitch, wind = (0, 0, 0), (20, 0)
        elif form == "numpy floats":
            pitch = tuple(np.float32(p) for p in pitch)
        elif form == "a string pitch" and odd:
            pitch = ("0.05", 0.0, 0.0)  # (step() refuses it, the reference parses it)
        elif form == "a list of the wrong length" and odd:
            vz = [0.1] * 14
        elif form == "an airwake list of ints":
            vz = [i % 2 for i in range(15)]  # (KernelStep.table's blocks then convert as one list)
        elif form == "airwakes of one value and of the stations mixed" and odd:
            vz = [0.25 - 0.01 * i for i in range(15)]
        elif form == "a string airwake" and odd:
            vz = ["0.25"] * 15  # (step() refuses it, the reference parses it)
        return RotorInputs(omega, pitch, wind, vz)

    a, _ = _history(64, inputs, t_end=3.0)
    b, _ = _history(1, inputs, t_end=3.0)
    _same(a, b)
    if form == "a list of the wrong length":
        assert a.status == "failed" and "14" in a.message and a["t"][-1] == pytest.approx(1.0)
    else:
        assert a.status == "finished"


def test_an_error_of_the_inputs_is_raised_at_its_interval(engine):
    """inputs() is called ahead, but its exception comes when its interval does: after the
    intervals before it are taken, as interval by interval."""
    engine("compiled")
    calls = []

    def inputs(t):
        calls.append(t)
        if t >= 1.0:
            raise RuntimeError(f"no wind data at t = {t}")
        return RotorInputs(0.2 * NR * t, (0.05, 0, 0), (20.0, 0.0))

    for ahead in (64, 1):
        calls.clear()
        run = _run()
        with pytest.raises(RuntimeError, match="no wind data at t = 1.0"):
            run.history(3.0, 5e-3, inputs, ahead=ahead)
        assert run.unit.solver.t == pytest.approx(1.0)
        assert calls == sorted(calls) and len(set(calls)) == len(calls)  # once each, in order
        assert calls[-1] == pytest.approx(1.0)  # (nothing after the one that failed)


def test_a_controller_reading_the_run_sees_its_interval_with_ahead_1(engine):
    engine("compiled")
    run = _run()
    seen = []

    def controller(t):
        seen.append((t, run.unit.solver.t))
        return RotorInputs(0.2 * NR * min(t, 1.0), (0.05, 0, 0), (20.0, 0.0))

    run.history(2.0, 5e-3, controller, ahead=1)
    assert all(s == pytest.approx(t, abs=1e-12) for t, s in seen)


@pytest.mark.parametrize("ahead", [0, -3, 2.5, "64", None])
def test_ahead_must_be_a_positive_integer(ahead):
    with pytest.raises(ValueError, match=rf"ahead must be an integer >= 1 \(intervals\), got {ahead!r}"):
        _run().history(1.0, 5e-3, lambda t: RotorInputs(), ahead=ahead)


def test_without_the_kernel_the_history_is_the_references(engine):
    engine("reference")
    a, run = _history(64, _gusty, t_end=2.0)
    assert run.kernel is None
    b, _ = _history(1, _gusty, t_end=2.0)
    _same(a, b)


@pytest.mark.parametrize("reuse", ["one object", "one airwake array", "one airwake list", "one pitch list"])
def test_an_input_changed_after_its_call_is_taken_as_called(engine, reuse):
    """An inputs function that returns one object each time, or fills one airwake array or list
    in place, changes it at the next call: evaluated ahead, each interval still sees the values of
    its own call (the history is the interval-by-interval one, to the bit)."""
    engine("compiled")

    def make():
        held = RotorInputs()
        arr, lst, pitch = np.zeros(15), [0.0] * 15, [0.0, 0.0, 0.0]

        def inputs(t):
            omega = 0.35 * NR * t / 4.0
            vz = [0.4 * math.sin(5.0 * t + 0.1 * i) for i in range(15)]
            if reuse == "one object":
                held.omega, held.pitch, held.wind, held.vz = omega, (0.05 + 0.01 * t, 0, 0), (20.0, 0.0), vz
                return held
            if reuse == "one airwake array":
                arr[:] = vz
                return RotorInputs(omega, (0.05, 0, 0), (20.0, 0.0), arr)
            if reuse == "one airwake list":
                lst[:] = vz
                return RotorInputs(omega, (0.05, 0, 0), (20.0, 0.0), lst)
            pitch[0] = 0.05 + 0.01 * t
            return RotorInputs(omega, pitch, (20.0, 0.0), vz)

        return inputs

    a, run = _history(64, make(), t_end=4.0)
    b, _ = _history(1, make(), t_end=4.0)
    _same(a, b)
    assert run.kernel.n_table > 0.5 * len(a["t"])


BAD = [
    ("omega", None, "rotor speed omega = None must be a number in [0, 55.292] rad/s"),
    ("omega", "fast", "rotor speed omega = 'fast'"),
    ("omega", float("nan"), "rotor speed omega = nan"),
    ("omega", -1.0, "rotor speed omega = -1.0"),
    ("omega", 2.5 * NR, "(up to 2 x NR)"),
    ("omega", [1.0], "rotor speed omega = [1.0]"),
    ("omega", 3 + 1j, "rotor speed omega = (3+1j)"),
    ("pitch", None, "pitch (theta_0, theta_1c, theta_1s) = None must be 3 numbers in [-1.5708, 1.5708] rad"),
    ("pitch", (0.1, 0.0), "= (0.1, 0.0) must be 3 numbers"),
    ("pitch", (0.1, 0.0, 0.0, 9.0), "must be 3 numbers"),
    ("pitch", (2.0, 0.0, 0.0), "= 2.0 must be a number in [-1.5708, 1.5708] rad"),
    ("pitch", ("x", 0.0, 0.0), "= 'x' must be a number"),
    ("pitch", (float("nan"), 0.0, 0.0), "= nan must be a number"),
    ("wind", 5.0, "wind (V_x, V_y) = 5.0 must be 2 numbers in [-100, 100] m/s"),
    ("wind", (1e300, 0.0), "wind (V_x, V_y) = 1e+300 must be a number in [-100, 100] m/s"),
    ("wind", (float("inf"), 0.0), "= inf must be a number"),
    ("vz", None, "airwake vz = None must be one number or 15 numbers, one per station, in [-100, 100] m/s"),
    ("vz", "gusty", "airwake vz = 'gusty'"),
    ("vz", [0.1] * 7 + ["x"] * 8, "airwake vz = [0.1, 0.1"),
    ("vz", [0.1] * 3, "(shape (3,))"),
    ("vz", 150.0, "airwake vz = 150.0"),
    ("vz", [0.0] * 14 + [float("nan")], "nan]"),
    ("inputs", None, "the inputs of an interval must be a RotorInputs, got None"),
    ("inputs", (0.2, (0.05, 0, 0)), "must be a RotorInputs, got (0.2,"),
]


@pytest.mark.parametrize("field,value,says", BAD, ids=[f"{f}={v!r}"[:40] for f, v, _ in BAD])
def test_an_input_out_of_its_bounds_fails_the_run_naming_it(engine, field, value, says):
    """Not a traceback from deep inside the aerodynamics or ctypes, and not a run that goes on with
    the compiled step where the reference would refuse: a failed run at the bad interval, its
    message naming the value and what is allowed, the history up to it kept: ahead or not to the
    bit, the same message compiled or not (the bounds are the FMU's: droopstop.rotor.MAX_*)."""
    got = []
    for kind in ("compiled", "reference"):
        engine(kind)

        def inputs(t):
            d = dict(omega=0.2 * NR, pitch=(0.05, 0.0, 0.0), wind=(20 * KT, 0.0), vz=0.0)
            if t < 0.5:
                return RotorInputs(**d)
            if field == "inputs":
                return value
            d[field] = value
            return RotorInputs(**d)

        for ahead in (64, 1):
            h, _ = _history(ahead, inputs, t_end=1.0)
            assert h.status == "failed", (kind, ahead, h.status)
            assert says in h.message, (kind, ahead, h.message)
            assert h["t"][-1] == pytest.approx(0.5)
            got.append(h)
    _same(got[0], got[1])  # (compiled, ahead or not)
    _same(got[2], got[3])  # (the reference's)
    assert got[0].message == got[2].message and len(got[0]["t"]) == len(got[2]["t"])
