"""The exact method's advance compiled whole (droopstop.kernel.exact.ExactRun, ds_exact_run; issue
15) against its numpy reference (ExactModalSolver.advance_through_reference), tier 1: whole drops
bit for bit (every array, the events with their times' types, the counters), the returns to Python
(a switch not yet verified, a full buffer of events), what it leaves to the Python path, and the
self-test that guards its libm functions."""

from __future__ import annotations

import numpy as np
import pytest

import droopstop.kernel as K
import droopstop.kernel.exact as KX
from droopstop.drop import simulate_drop
from droopstop.solvers.exact import ExactModalSolver
from droopstop.units import DEG


def _bits(r) -> list:
    from test_drop_numerics import _bits as bits

    return bits(r) + [repr(r.events)]  # (repr: an event time's type too, np.float64 or float)


def _pair(monkeypatch, m, angle, n, **kw):
    """(compiled, reference) results of one drop, and the ExactRun's counters' increase."""
    run = KX.exact_run()
    assert run is not None and run.usable
    runs, calls = run.runs, run.calls
    fast = simulate_drop(m.blade, angle * DEG, "exact", n, "modal", model=m, **kw)
    counts = (run.runs - runs, run.calls - calls)
    with monkeypatch.context() as mp:
        mp.setattr(ExactModalSolver, "advance_through", ExactModalSolver.advance_through_reference)
        ref = simulate_drop(m.blade, angle * DEG, "exact", n, "modal", model=m, **kw)
    return fast, ref, counts


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize(
    "angle, n, kw",
    [
        (9.7, 4, dict(t_end=1.0, output_dt=1e-3)),
        (2.6, 6, dict(t_end=0.3, output_dt=7e-5)),
        (12.0, 8, dict(t_end=0.6, output_dt=1e-3)),
        (5.2, 12, dict(t_end=0.4, output_dt=2.5e-3)),
        (7.5, 4, dict(t_end=1.0, output_dt=1e-3, gauges_x_over_L=(0.1, 0.5))),
    ],
)
def test_the_compiled_exact_run_is_the_references_to_the_bit(engine, model_blade_model, monkeypatch, angle, n, kw):
    engine("compiled")
    fast, ref, (runs, _) = _pair(monkeypatch, model_blade_model, angle, n, **kw)
    assert runs == 1  # (the compiled run took it)
    assert fast.ok and len(fast.events) > 3
    assert _bits(fast) == _bits(ref)


@pytest.mark.cpu_sensitive
def test_a_switch_not_verified_and_a_full_buffer_of_events_return_to_python(engine, model_blade_model, monkeypatch):
    """A process whose Locator has not verified a switch yet takes its first of each kind in Python
    (and verifies it), and a buffer of 3 events makes the call return and go on: the same bits."""
    engine("compiled")
    loc = K.locator()
    monkeypatch.setattr(loc, "_switch_verified", set())
    monkeypatch.setattr(KX.ExactRun, "EVENT_CAP", 3)
    fast, ref, (runs, calls) = _pair(monkeypatch, model_blade_model, 9.7, 4, t_end=0.6, output_dt=1e-3)
    assert runs == 1 and calls >= len(fast.events) // 4  # (3 compiled events, then one of Python's)
    assert loc._switch_verified  # (Python's switches verified the compiled ones)
    assert _bits(fast) == _bits(ref)


def test_what_the_compiled_run_does_not_take_is_the_python_paths(engine, model_blade_model, monkeypatch):
    """A time it refuses (not finite, or before the current time: the rest is the reference's, from
    where the call stopped), a load table and a work limit (not taken): each as the reference."""
    engine("compiled")
    m = model_blade_model
    from droopstop.build import build_unit

    def unit(**kw):
        return build_unit(m.blade, method="exact", n_modes=4, initial="drop", beta0=9.7 * DEG, model=m, **kw)

    run = KX.exact_run()
    for times in ([0.1, 0.2, float("nan"), 0.3], [0.1, 0.25, 0.2], [0.05, 0.05, 0.3]):
        fast = unit().solver.advance_through(times)
        with monkeypatch.context() as mp:
            mp.setattr(ExactModalSolver, "advance_through", ExactModalSolver.advance_through_reference)
            ref = unit().solver.advance_through(times)
        assert fast[1:] == ref[1:] and len(fast[0]) == len(ref[0])
        for a, b in zip(fast[0], ref[0]):
            assert repr(a) == repr(b)
    P = m.point_load(m.blade.length, -0.5)
    table = (np.array([0.0, 0.05, 0.1]), np.vstack([0 * P, 0.3 * P, P]))
    assert run.serves(unit(loads=table).solver) is None
    limited = unit().solver
    limited.work_limit = 10**6
    assert run.serves(limited) is None and run.serves(unit().solver) is not None


def test_the_self_test_refuses_a_numpy_whose_functions_round_otherwise(engine, monkeypatch):
    """The self-test compares each libm function and the complex product with numpy's: a numpy whose
    exp (or product) differs in one last bit makes it refuse, naming the function."""
    engine("compiled")
    run = KX.exact_run()
    assert run.usable and run._self_test(run.lib) == (True, "")

    class OneUlpOff:
        def __getattr__(self, name):
            return getattr(np, name)

        @staticmethod
        def exp(x):  # (the real exp one ulp up; the complex one as it is)
            return np.exp(x) if np.iscomplexobj(x) else np.nextafter(np.exp(x), np.inf)

    monkeypatch.setattr(KX, "np", OneUlpOff())
    ok, why = run._self_test(run.lib)
    assert not ok and "exp" in why
    monkeypatch.undo()
    # the other form of the complex product is not numpy's (both are tried; one is kept)
    rng = np.random.default_rng(3)
    a = rng.normal(size=64) * 1e3 + 1j * rng.normal(size=64)
    b = rng.normal(size=64) + 1j * rng.normal(size=64) * 1e-3
    out = np.empty(128)
    for fused in (run.fused, 1 - run.fused):
        run.lib.ds_exact_configure(fused)
        run.lib.ds_exact_probe(7, a.ctypes.data, b.ctypes.data, 64, out.ctypes.data)
        assert (out.tobytes() == (a * b).view(float).tobytes()) == (fused == run.fused)
    run.lib.ds_exact_configure(run.fused)


def test_without_the_compiled_run_the_python_path_runs(engine, model_blade_model):
    engine("reference")
    assert KX.exact_run() is None
    r = simulate_drop(model_blade_model.blade, 9.7 * DEG, "exact", 4, "modal", model=model_blade_model, t_end=0.2)
    assert r.ok and len(r.events) > 0


@pytest.mark.cpu_sensitive
def test_random_drops_compiled_or_not_are_the_references_to_the_bit(engine, model_blade_model, monkeypatch):
    """40 drops drawn at random (method, modes 1-12, damping none, modal or proportional, angle
    0.01-30 deg, output intervals 1e-5 to 0.2 s, lengths 1e-4 to 0.7 s): each the reference's to
    the bit, whether the compiled run takes it or the Python path does (a critically damped mode,
    exact_thesis's inside-the-stop rule)."""
    import random

    engine("compiled")
    rng = random.Random(13)
    run = KX.exact_run()
    compiled = 0
    for _ in range(40):
        kw = dict(t_end=rng.choice([1e-4, 0.003, 0.05, 0.3]), output_dt=rng.choice([1e-5, 7e-5, 1e-3, 2.5e-3, 0.2]))
        method = rng.choice(["exact", "exact", "exact_thesis"])
        args = (rng.choice([0.01, 2.6, 5.2, 9.7, 30.0]) * DEG, method, rng.choice([1, 2, 4, 8, 12]))
        damping = rng.choice(["modal", "none", "proportional"])
        m = model_blade_model
        before = run.runs
        fast = simulate_drop(m.blade, *args, damping, model=m, **kw)
        compiled += run.runs > before
        with monkeypatch.context() as mp:
            mp.setattr(ExactModalSolver, "advance_through", ExactModalSolver.advance_through_reference)
            ref = simulate_drop(m.blade, *args, damping, model=m, **kw)
        assert _bits(fast) == _bits(ref), (args, damping, kw)
    assert 10 < compiled < 40  # (both paths met)


def test_the_scans_scalar_form_gives_the_same_drop(engine, model_blade_model, monkeypatch, tmp_path):
    """ds_exact_scan's interior samples, two terms per register, and their plain-C form
    (-DDS_SCALAR) sum in other orders; both are within the window's certified bound, so the drop is
    the same to the bit (and the compiled run took it both times)."""
    engine("compiled")
    m = model_blade_model
    a = simulate_drop(m.blade, 9.7 * DEG, "exact", 4, "modal", model=m, t_end=0.5)
    monkeypatch.setenv("DROOPSTOP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(K, "CFLAGS", [*K.CFLAGS, "-DDS_SCALAR"])
    engine("compiled")
    assert K.load() is not None and (tmp_path / "cache" / K.library_name()).is_file()
    run = KX.exact_run()
    b = simulate_drop(m.blade, 9.7 * DEG, "exact", 4, "modal", model=m, t_end=0.5)
    assert run.runs == 1 and len(a.events) > 3
    assert _bits(a) == _bits(b)
