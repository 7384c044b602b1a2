"""The compiled event location (droopstop.kernel.Locator, ds_first_event in step.c) against the
numpy reference, NewmarkSolver._first_event (tier 1).

The location calls scipy's own brentq, getrf/getrs and the BLAS numpy's "@" uses, with the
reference's operands: where scipy's ddot reproduces numpy's (``Locator.numpy_bits``, measured true
under the SkylakeX, Haswell, Sandybridge and Prescott kernels), every located event is the
reference's to the bit, and so is every drop; elsewhere they agree to round-off."""

from __future__ import annotations

import logging
from types import SimpleNamespace

import numpy as np
import pytest

import droopstop.kernel as K
from droopstop.drop import simulate_drop
from droopstop.events import GapEvent
from droopstop.phase import FREE, Phase
from droopstop.solvers import newmark as NM
from droopstop.units import DEG

COLS = [
    "hinge_angle", "hinge_rate", "tip_deflection", "tip_velocity", "strain", "stop_moment", "kinetic", "elastic",
    "stop_energy", "gravity", "dissipated", "impact_loss", "external_work", "mechanical",
]  # fmt: skip


@pytest.fixture
def model(model_blade_model):
    return model_blade_model


def _drop(model, method, modes, angle, **kw):
    kw.setdefault("t_end", 1.0)
    return simulate_drop(model.blade, angle * DEG, method, modes, "modal", output_dt=1e-3, model=model, **kw)


def _assert_same(a, b, bits: bool):
    assert a.ok and b.ok
    assert [(e.kind, e.t) for e in a.events] == [(e.kind, e.t) for e in b.events] or not bits
    assert len(a.events) == len(b.events)
    energy = max(float(np.abs(b.mechanical).max()), float(np.ptp(b.mechanical)))
    for col in COLS:
        x, y = getattr(a, col), getattr(b, col)
        if bits:
            assert np.array_equal(x, y), col
        else:
            scale = energy if col in COLS[6:] else max(float(np.ptp(y)), 1e-300)
            assert float(np.max(np.abs(x - y))) / scale <= 1e-10, col


DROPS = [(m, k, a) for m, k in (("swap_on", 4), ("swap_on", 8), ("swap_off", 6)) for a in (2.6, 4.0, 5.2, 7.6, 9.7)]
DROPS += [(m, 4, a) for m in ("swap_on_thesis", "swap_on_incorrect") for a in (2.6, 9.7)]


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize("method, modes, angle", DROPS, ids=[f"{m}-{k}-{a}" for m, k, a in DROPS])
def test_a_drop_with_compiled_location_is_the_references(engine, model, method, modes, angle):
    engine("compiled")
    loc = K.locator()
    assert loc is not None
    fast = _drop(model, method, modes, angle)
    engine("reference")
    assert K.locator() is None
    ref = _drop(model, method, modes, angle)
    _assert_same(fast, ref, loc.numpy_bits)


@pytest.mark.cpu_sensitive
def test_a_physical_drop_with_compiled_location_is_the_references(engine, model):
    """The physical method's phases are not diagonal: each sub-step is a getrf/getrs solve."""
    engine("compiled")
    loc = K.locator()
    fast = _drop(model, "physical", None, 9.7, t_end=0.2, dt=1e-5)
    engine("reference")
    ref = _drop(model, "physical", None, 9.7, t_end=0.2, dt=1e-5)
    assert len(ref.events) >= 5
    _assert_same(fast, ref, loc.numpy_bits)


STEPPED = [("swap_on", 4, 9.7), ("swap_on_incorrect", 4, 2.6), ("swap_off", 6, 9.7), ("physical", None, 9.7)]


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize("method, modes, angle", STEPPED)
def test_every_located_event_is_the_references(engine, model, monkeypatch, method, modes, angle):
    """Step by step: at every call of _first_event in a drop the compiled answer (event, h*, z*) and
    its count of sub-step solves equal the reference's, through all of its branches (counted: a
    sign change, a dip of the Hermite interpolant, inside the stop now and when the rate falls)."""
    engine("compiled")
    loc = K.locator()
    reference = NM.NewmarkSolver._first_event
    seen = {"calls": 0, "events": 0, "now": 0, "rate": 0, "dip": 0}

    def both(self, ph, z0, z1, h):
        n0 = self.n_factorizations
        got = loc.first_event(self, ph, z0, z1, h)
        n1 = self.n_factorizations
        monkeypatch.setattr(K, "_STATE", {**K._STATE, "loc": None})  # the reference's own path
        ref = reference(self, ph, z0, z1, h)
        monkeypatch.setattr(K, "_STATE", {**K._STATE, "loc": loc})
        assert got is not K.DECLINED
        assert self.n_factorizations - n1 == n1 - n0
        seen["calls"] += 1
        if ref is None:
            assert got is None
            return ref
        seen["events"] += 1
        seen["now"] += ref[1] == 0.0
        ev, h_star, z_star, _ = got
        assert ev is ref[0]
        if loc.numpy_bits:
            assert h_star == ref[1] and np.array_equal(z_star, ref[2])
        else:
            assert abs(h_star - ref[1]) <= 1e-12 * h and np.allclose(z_star, ref[2], rtol=1e-10, atol=0)
        return ref

    original_inside, original_dip = NM.inside_hit, NM.hermite_dip

    def inside(*a):
        r = original_inside(*a)
        seen["rate"] += r == "rate"
        return r

    def dip(*a):
        r = original_dip(*a)
        seen["dip"] += r is not None
        return r

    monkeypatch.setattr(NM, "inside_hit", inside)
    monkeypatch.setattr(NM, "hermite_dip", dip)
    monkeypatch.setattr(NM.NewmarkSolver, "_first_event", both)
    # the single steps through _first_event (Locator.single calls the same ds_first_event from C;
    # tests/test_kernel.py compares its steps with the reference's)
    monkeypatch.setattr(K.Locator, "single", lambda self, *args: None)
    kw = {"t_end": 0.2, "dt": 1e-5} if method == "physical" else {}
    assert _drop(model, method, modes, angle, **kw).ok
    assert seen["events"] >= 5 and seen["calls"] > seen["events"], seen
    if method == "swap_on_incorrect":  # its truncated release leaves it inside the stop
        assert seen["now"] >= 1 and seen["rate"] >= 5, seen
    if method in ("swap_off", "physical"):
        assert seen["dip"] >= 1, seen


def _one_dof(M, C, K_, diagonal):
    row = np.array([1.0])
    ev = GapEvent(row, 0.0, True, 1, "contact", "droop")
    return Phase(
        FREE, np.array([[M]]), np.array([[C]]), np.array([[K_]]), np.array([-9.81]), np.eye(1), np.zeros(1),
        [ev], diagonal, None, omega=np.array([np.sqrt(K_)]) if diagonal else None,
        c_diag=np.array([C]) if diagonal else None, key=("one-dof", M, C, K_),
    )  # fmt: skip


def _solver():
    return SimpleNamespace(_held=lambda ph: None, _event_load=lambda ev, t: 0.0, t=0.0, n_factorizations=0)


def test_a_falling_mass_is_located_where_the_newmark_map_reaches_the_stop(engine):
    """A unit mass falling under gravity from x = 1 m, at rest: one Newmark step of size s is exact
    for constant acceleration, x(s) = 1 - g s^2 / 2, so the contact is at s = sqrt(2 / g)."""
    engine("compiled")
    loc = K.locator()
    ph = _one_dof(1.0, 0.0, 0.0, True)
    z0 = np.array([1.0, 0.0, -9.81])
    h = 0.5
    z1 = np.array([1.0 - 9.81 * h * h / 2, -9.81 * h, -9.81])
    ev, h_star, z_star, _ = loc.first_event(_solver(), ph, z0, z1, h)
    assert abs(h_star - np.sqrt(2 / 9.81)) <= 1e-14
    assert z_star[0] <= 0.0 and abs(z_star[0]) <= 1e-13  # on the side where the event has happened


def test_a_singular_sub_step_is_declined_to_the_reference(engine):
    """M = C = K = 0: the sub-step's factorisation fails; the compiled location declines (the
    reference then meets the same and reports it) instead of returning a number."""
    engine("compiled")
    loc = K.locator()
    ph = _one_dof(0.0, 0.0, 0.0, False)
    z0, z1 = np.array([1.0, -1.0, 0.0]), np.array([-1.0, -1.0, 0.0])
    assert loc.first_event(_solver(), ph, z0, z1, 0.1) is K.DECLINED


def test_a_scipy_without_the_c_routines_falls_back_with_one_warning(engine, monkeypatch, model, caplog):
    key = ("scipy.linalg.cython_blas", "ddot")
    monkeypatch.setitem(K._SIGNATURES, key, "float (int *)")
    engine("compiled")
    with caplog.at_level(logging.WARNING, logger="droopstop.kernel"):
        assert K.locator() is None and K.locator() is None
        fast = _drop(model, "swap_on", 4, 9.7)
    warnings = [r.getMessage() for r in caplog.records if r.name == "droopstop.kernel"]
    assert len(warnings) == 1 and "ddot" in warnings[0] and "numpy reference" in warnings[0]
    engine("reference")
    _assert_same(fast, _drop(model, "swap_on", 4, 9.7), bits=True)


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize("method", ["swap_on", "swap_off"])
def test_an_engagement_on_the_reference_path_with_compiled_location_is_the_references(engine, method):
    """A turning rotor with aerodynamics: held loads (ds_block's Q B g rows), events whose gap
    depends on the load, stop phases at many rotor-speed levels.  The compiled communication step
    is switched off, so every interval runs the reference path, whose blocks and events are
    compiled (ds_block, ds_first_event); against the reference with nothing compiled."""
    from droopstop.cosim import BladeCoSim

    def run(kind):
        engine(kind)
        c = BladeCoSim.create(
            {"blade.preset": "h46_blade", "init.mode": "rest", "flapStop.enabled": True, "aero.enabled": True,
             "solver.method": method}
        )  # fmt: skip
        c.run.kernel = None
        nr, rows = c.nominal_speed, []
        for k in range(1500):
            c.set_inputs({"rotor.speed": 0.3 * nr * k / 1500, "wind.u": 20.6, "blade.pitch": 0.052})
            assert c.do_step(k * 0.005, (k + 1) * 0.005 - k * 0.005)[0]
            rows.append(list(c.outputs.values()))
        return np.array(rows, float), len(c.solver.events), K.locator()

    fast, n_fast, loc = run("compiled")
    ref, n_ref, _ = run("reference")
    assert loc is not None and n_ref >= 5 and n_fast == n_ref
    if loc.numpy_bits:
        assert np.array_equal(fast, ref)
    else:
        scale = np.maximum(np.ptp(ref, axis=0), 1e-300)
        assert float(np.max(np.abs(fast - ref) / scale)) <= 1e-10


def test_drops_in_two_threads_are_the_drops_run_alone(engine, model):
    """ctypes releases the GIL while the compiled location and blocks run: two threads locating at
    once must not share anything they write."""
    from concurrent.futures import ThreadPoolExecutor

    engine("compiled")
    cases = [("swap_on", 4, 9.7), ("swap_off", 6, 5.2), ("swap_on", 4, 2.6), ("swap_off", 6, 9.7)] * 2
    alone = [_drop(model, m, k, a) for m, k, a in cases]
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(lambda c: _drop(model, *c), cases))
    for a, b in zip(together, alone):
        _assert_same(a, b, bits=True)


@pytest.mark.parametrize("flag", ["numpy_sums", "einsum_order"])
def test_where_a_numpy_order_is_not_reproduced_those_parts_run_the_reference(engine, model, flag):
    """Locator checks at load that step.c sums as numpy does (ndarray.sum of a block's losses; the
    einsum of a coupled phase's); where one does not hold, the parts that need it run the numpy
    reference, and the drop is still the reference's."""
    engine("compiled")
    loc = K.locator()
    setattr(loc, flag, False)
    loc._phases.clear()  # (the phase structs carry einsum_order)
    calls = []
    original = K.Locator.blocks
    K.Locator.blocks = lambda self, *a: calls.append(1) or original(self, *a)
    try:
        fast = _drop(model, "swap_off", 6, 9.7)
    finally:
        K.Locator.blocks = original
    assert calls
    engine("reference")
    _assert_same(fast, _drop(model, "swap_off", 6, 9.7), bits=True)
