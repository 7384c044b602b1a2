"""The compiled communication step (droopstop.kernel, issue 15) against the numpy reference
(tier 1): the same runs through both, every output within 1e-10 of its range and the same contacts,
on the five drops, the method comparison, h46_engage and h46_engage_deck, for every method the
kernel serves; the forced and the failed fallback; the kernel shipped in the FMU."""

from __future__ import annotations

import logging
import zipfile

import numpy as np
import pytest

import droopstop.kernel as K
from droopstop.cosim import OUTPUTS, BladeCoSim
from droopstop.dynamics import Config
from harness.coupling import Coupling, blade_specs
from harness.scenario import load_scenario

from conftest import ROOT

FLOATS = [o.name for o in OUTPUTS if o.kind is float]


def _run(scenario, method=None, kind="compiled"):
    params = dict(scenario.parameters)
    if isinstance(method, int):  # a number of modes: the default method with more modes
        params["solver.nModes"], method = method, None
    if method is not None:
        params["solver.method"] = method
        params.update(scenario.overrides.get(method, {}))
    return Coupling(None, "core").run(
        blade_specs(scenario, params),
        scenario.stop_time,
        scenario.step,
        scenario.rpm,
        scenario.airwake,
        scenario.pitch,
        scenario.length,
    )


CASES = [(f"drop_{a}", None) for a in ("2p6", "4p0", "5p2", "7p6", "9p7")]
CASES += [("compare_methods_5p2", m) for m in ("swap_off", "swap_on", "swap_on_thesis", "swap_on_incorrect")]
CASES += [("h46_engage", None), ("h46_engage_deck", None)]
# more modes: communication steps of more internal steps than one stacked block (58 and 83 at 5 ms)
CASES += [("h46_engage_deck", 6), ("h46_engage", 8)]


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize("name, method", CASES, ids=[f"{n}-{m or 'default'}" for n, m in CASES])
def test_the_kernel_agrees_with_the_reference(engine, name, method):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    engine("compiled")
    assert K.status() == "compiled"
    fast = _run(sc, method)
    engine("reference")
    ref = _run(sc, method)
    assert fast.ok and ref.ok
    served = 0
    for blade in ref.blades:
        a, b = fast.blades[blade], ref.blades[blade]
        energy = max(float(np.abs(b["energy.mechanical"]).max()), float(np.ptp(b["energy.mechanical"])))
        for col in FLOATS:
            # each output against its range; the energy books against the energy itself: an impact
            # loss is the difference of two energies of that size, each with its round-off (the
            # loss's own range can be 1e-5 of it: one gentle contact of h46_engage)
            scale = energy if col.startswith("energy.") else max(float(np.ptp(b[col])), 1e-300)
            worst = float(np.max(np.abs(a[col] - b[col]))) / scale
            # measured: 1e-15 .. 2.4e-11 (swap_off's chatter), the impact losses up to 6.8e-11 of the
            # energy (drop_9p7); the reference itself across BLAS kernels: 9.2e-8 (the reference CSV).
            # One exception: swap_off's stop moment is its penalty spring's, K_beta (beta - beta_DS)
            # with K_beta = 1e6 x the weight moment, so it carries the hinge angle's round-off times
            # 1e6 through the chatter: 2.4e-11 under SkylakeX, 1.19e-10 under Haswell's kernels
            limit = 1e-9 if (method == "swap_off" and col.endswith(".moment")) else 1e-10
            assert worst <= limit, (blade, col, worst)
        if method == "swap_off":
            # the reference's own count varies with the BLAS kernels here (see below): the
            # landings after a flight must agree
            assert _contacts_after_flight(a) == _contacts_after_flight(b)
        else:
            assert np.array_equal(a["droopStop.contacts"], b["droopStop.contacts"]), blade
        assert np.array_equal(a["flapStop.contact"], b["flapStop.contact"])
        served += 1
    assert served


def _contacts_after_flight(arr) -> int:
    """Communication steps at whose end the blade is on the droop stop after a step at whose end
    it was not.  A swap_off blade grazing its penalty stop also books zero-length release-contact
    pairs, whose number depends on the last bit: the reference alone gives 20, 25, 26 or 38
    contacts for the 5.2 deg drop of swap_off/6 under the Sandybridge, SkylakeX, Haswell and
    Prescott kernels."""
    on = arr["droopStop.contact"].astype(bool)
    return int(np.sum(~on[:-1] & on[1:]))


def test_the_kernel_takes_nearly_every_step_of_an_engagement(engine):
    engine("compiled")
    c = BladeCoSim.create(
        {"blade.preset": "h46_blade", "init.mode": "rest", "flapStop.enabled": True, "aero.enabled": True}
    )
    for k in range(400):
        c.set_inputs({"rotor.speed": 0.1 * 27.6 * k / 400, "wind.u": 20.0, "blade.pitch": 0.05})
        assert c.do_step(k * 0.005, (k + 1) * 0.005 - k * 0.005)[0]
    kern = c.run.kernel
    assert kern is not None and kern.n_steps >= 0.9 * 400, (kern.n_steps, kern.n_reference)


def _engaging(method="swap_on"):
    return BladeCoSim.create(
        {"blade.preset": "h46_blade", "init.mode": "rest", "flapStop.enabled": True, "aero.enabled": True,
         "solver.method": method}
    )  # fmt: skip


def test_a_new_speed_level_is_taken_by_the_kernel_and_a_declined_one_changes_nothing(engine):
    """A rotor-speed level with the same stops is applied in the kernel's step (the reference's
    set_config, then the new level's plan); when that step is declined, the state, the
    configuration and the books are those before it, and the reference takes it."""
    engine("compiled")
    c = _engaging()
    kern, solver, system = c.run.kernel, c.solver, c.system
    nr = c.nominal_speed
    levels_in_kernel = 0
    for k in range(300):
        c.set_inputs({"rotor.speed": 0.1 * nr * k / 300, "wind.u": 20.0, "blade.pitch": 0.05})
        before = system.config
        n = kern.n_steps
        assert c.do_step(k * 0.005, (k + 1) * 0.005 - k * 0.005)[0]
        levels_in_kernel += kern.n_steps > n and system.config != before
    assert levels_in_kernel >= 5  # 0 -> 10 %NR crosses 20 levels of 0.5 %NR
    # a new level whose step the compiled step declines (as for a load that is not finite): undone
    from droopstop.rotor import RotorInputs

    z, t, config, books = solver.z.copy(), solver.t, system.config, solver.point()[2]
    held = solver.f_held.copy()
    kern._call, call = (lambda *args: -1), kern._call
    try:
        took = kern.step(t + 0.005, RotorInputs(config.omega + 0.02 * nr, (0.05, 0, 0), (20.0, 0.0)))
    finally:
        kern._call = call
    assert not took and solver.event_expected
    assert system.config == config and np.array_equal(solver.z, z) and np.array_equal(solver.f_held, held)
    assert solver.t == t and solver.point()[2] == books
    solver.event_expected = False
    c.set_inputs({"rotor.speed": config.omega + 0.02 * nr})
    assert c.do_step(t, 0.005)[0] and system.config != config  # the reference takes it


def test_the_parked_output_operators_and_the_speed_terms_are_the_levels_to_round_off(engine):
    """ImpactSystem.static_output_ops (the kernel's plans: once per status) with what a rotor speed
    adds, KT_0 + Omega^2 G, the row + Omega^2 g and oKo_0 + Omega^2 oGo, are the level's own output
    operators (_output_ops) to round-off, in each status and at speeds up to 110 %NR; and the
    kernel's outputs at such a level are the reference's outputs of the same state."""
    engine("compiled")
    c = _engaging()
    system, solver, nr = c.system, c.solver, c.nominal_speed
    for status in system.phases.statuses:
        for frac in (0.0, 0.05, 0.3, 1.1):
            system.set_config(Config(frac * nr, True, True))
            ph = system.phases[status]
            st, lv = system.static_output_ops(ph), system._output_ops(status)
            n, nl, w2 = ph.n, lv["nl"], system.config.omega**2
            KT0, KT = st["L"][nl : nl + n, :n], lv["L"][nl : nl + n, :n]
            # round-off of the products: relative to the sums of the terms' magnitudes (K_h o nearly
            # cancels: the rigid rotation to the stop strains only the hinge's spring)
            aT, ao = np.abs(ph.T), np.abs(ph.o)
            aK = np.abs(system.model.K_h) + w2 * np.abs(system.model.K_G)
            tol = 1e-13 * (aT.T @ aK @ aT).max()
            assert np.abs(KT0 + w2 * st["G"] - KT).max() <= tol, (status, frac)
            row = 3 + lv["ng"]
            got = st["L"][row, :n] + w2 * st["g"]
            assert np.abs(got - lv["L"][row, :n]).max() <= 1e-13 * max((aT.T @ (aK @ ao)).max(), 1e-300)
            assert abs(st["oKo"] + w2 * st["oGo"] - lv["oKo"]) <= 1e-13 * max(ao @ aK @ ao, 1e-300)
            # what the speed does not change: every other row (the reaction's, of the level, is
            # Phase.reaction's in the kernel's plan), the offsets but the reaction's
            speed = {row, *range(nl, nl + n)} | ({nl - 1} if ph.reaction is not None else set())
            others = [i for i in range(len(lv["L"])) if i not in speed]
            assert np.array_equal(st["L"][others], lv["L"][others]), (status, frac)
            k = nl - (ph.reaction is not None)
            assert np.array_equal(st["off"][:k], lv["off"][:k])
    system.set_config(Config(0.0, True, True))
    # the kernel's outputs on a turning rotor, on the droop stop and free: the reference's of its state
    kern, seen = c.run.kernel, set()
    for k in range(1400):
        c.set_inputs({"rotor.speed": 0.3 * nr * k / 1400, "wind.u": 20.6, "blade.pitch": 0.052})
        assert c.do_step(k * 0.005, 0.005)[0]
        if not (kern.current and system.config.omega > 0):
            continue
        seen.add(solver.contact)
        x, v = solver._state_xv()
        ref = system.outputs(solver.contact, x, v, solver.physical_load())
        got = kern.outputs()
        for key in ("mechanical", "stop_moment", "hinge_angle", "tip_deflection", "root_moment"):
            assert abs(got[key] - ref[key]) <= 1e-9 * max(1.0, abs(ref[key])), (k, key, got[key], ref[key])
    assert seen >= {0, 1}


def _event_steps(c, n=3000, fail_at=None):
    """Steps of a 0 -> 30 %NR run-up (5 ms) whose interval the kernel took with an event inside;
    ``fail_at``: the index of such a step whose continuation is made to fail (the reference retakes
    it).  Returns (event steps, outputs per step, the state at the start of each reference retake)."""
    kern, solver, nr = c.run.kernel, c.solver, c.nominal_speed
    steps, rows, retakes = [], [], []
    original_segment, original_advance = kern._segment, solver.advance_to
    solver.advance_to = lambda t: retakes.append((solver.t, solver.z.copy(), len(solver.events))) or original_advance(t)
    for k in range(n):
        c.set_inputs({"rotor.speed": 0.3 * nr * k / n, "wind.u": 20.6, "blade.pitch": 0.052})
        if k == fail_at:
            kern._segment = lambda *a: -1
        before = (kern.n_events, solver.t, solver.z.copy(), len(solver.events))
        assert c.do_step(k * 0.005, (k + 1) * 0.005 - k * 0.005)[0]
        kern._segment = original_segment
        if kern.n_events > before[0]:
            steps.append(k)
        if k == fail_at:
            assert retakes and retakes[-1][0] == before[1] and np.array_equal(retakes[-1][1], before[2])
            assert retakes[-1][2] == before[3]  # no event of the failed continuation is kept
        rows.append([float(v) for v in c.outputs.values()])
    solver.advance_to = original_advance
    return steps, np.array(rows), retakes


def test_an_interval_with_an_event_is_the_kernels_and_a_failed_one_the_references(engine):
    """On a turning rotor the kernel takes an interval with an event too: its steps up to the one
    that may hold it, then the reference's single steps (the event located, the switch) and its own
    steps between (test_the_kernel_agrees_with_the_reference checks the numbers).  When anything in
    that rest of the interval fails, the interval is rolled back whole and the reference takes it:
    the same run, within round-off, with the same events."""
    engine("compiled")
    steps, rows, retakes = _event_steps(_engaging())
    assert len(steps) >= 10
    n_ref = len(retakes)
    steps2, rows2, retakes2 = _event_steps(_engaging(), fail_at=steps[3])
    assert len(retakes2) == n_ref + 1 and steps2 == [k for k in steps if k != steps[3]]
    names = list(_engaging().outputs)
    energy = max(float(np.abs(rows[:, names.index("energy.mechanical")]).max()), 1e-300)
    for j, name in enumerate(names):
        scale = energy if name.startswith("energy.") else max(float(np.ptp(rows[:, j])), 1e-300)
        assert float(np.max(np.abs(rows2[:, j] - rows[:, j]))) / scale <= 1e-10, name


def test_a_failure_inside_the_compiled_step_is_a_declined_step_and_the_reference_reports_it(engine, monkeypatch):
    import droopstop.shared as shared

    engine("compiled")
    monkeypatch.setattr(shared, "ENABLED", False)  # its own operators: none from an earlier test
    c = _engaging()
    nr, solver = c.nominal_speed, c.solver
    for k in range(40):
        c.set_inputs({"rotor.speed": 0.02 * nr * k / 40, "wind.u": 20.0, "blade.pitch": 0.05})
        assert c.do_step(k * 0.005, 0.005 * (k + 1) - 0.005 * k)[0]
    before = c.get_state()

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("singular test matrix")

    original = type(solver)._operator
    monkeypatch.setattr(type(solver), "_operator", broken)  # a new level needs its operator
    c.set_inputs({"rotor.speed": 0.05 * nr})
    ok, why = c.do_step(solver.t, 0.005)
    assert not ok and "singular test matrix" in why and "rolled back" in why
    monkeypatch.setattr(type(solver), "_operator", original)
    assert c.get_state()["solver"]["t"] == before["solver"]["t"]
    assert c.do_step(solver.t, 0.005)[0]


def test_an_interval_the_kernel_declined_builds_no_stacked_operator(engine, monkeypatch):
    """After the kernel declined an interval for a possible event (a parked rotor's: the default
    drop), the reference locates it without first trying the interval's stacked operator (which it
    would build only to find the same)."""
    engine("compiled")
    c = BladeCoSim.create({})
    solver = c.solver
    tried = []
    original = type(solver)._fast_block
    monkeypatch.setattr(type(solver), "_fast_block", lambda self, h, m: tried.append(1) or original(self, h, m))
    declined = 0
    for k in range(1000):
        n_ref, n_tried = c.run.kernel.n_reference, len(tried)
        assert c.do_step(k * 0.001, (k + 1) * 0.001 - k * 0.001)[0]
        assert not solver.event_expected  # cleared after the interval
        if c.run.kernel.n_reference > n_ref:
            declined += 1
            assert len(tried) == n_tried, k
    assert declined >= 5 and c.solver.events


def test_the_direct_lapack_calls_are_scipys_to_the_bit():
    from scipy.linalg import lu_factor, lu_solve

    from droopstop.solvers.newmark import _lu_factor, _lu_solve

    rng = np.random.default_rng(15)
    for n in (1, 2, 5, 7, 12, 40):
        for k in range(40):
            a = rng.standard_normal((n, n)) + (k % 3) * 1e3 * np.eye(n)
            b = rng.standard_normal((n, n)) if k % 2 else rng.standard_normal(n)
            lu, piv = lu_factor(a)
            lu2, piv2 = _lu_factor(a)
            assert np.array_equal(lu, lu2) and np.array_equal(piv, piv2)
            assert np.array_equal(lu_solve((lu, piv), b), _lu_solve((lu2, piv2), b))
    with pytest.warns(Warning, match="Singular matrix"):
        _lu_factor(np.zeros((3, 3)))


def test_the_compiled_azimuth_terms_are_pythons_to_the_bit(engine):
    """ds_step_ctx takes cos psi and sin psi from C's libm (which the compiler may merge into one
    sincos call): they must be Python's math.cos and math.sin, bit for bit, at the azimuths a run
    reaches (psi grows without bound) and at awkward ones."""
    import ctypes
    import math

    engine("compiled")
    lib = K.load()
    rng = np.random.default_rng(3)
    x = np.concatenate([
        rng.uniform(-10, 10, 20000), rng.uniform(0, 2e4, 20000), np.arange(-8, 9) * math.pi / 4,
        [0.0, -0.0, 1e-300, 5e-324, 1e22, math.pi, 2 * math.pi, 1e5 * math.pi],
    ])  # fmt: skip
    out = np.empty(2 * len(x))
    lib.ds_cos_sin(x.ctypes.data, len(x), out.ctypes.data)
    want = np.array([(math.cos(v), math.sin(v)) for v in x.tolist()]).ravel()
    assert np.array_equal(out.view(np.int64), want.view(np.int64))
    assert ctypes.sizeof(K._Ctx) == 8 * 17  # (u 9, four addresses, the bounds 4: step.c's ds_ctx)


def test_the_stop_band_decides_as_the_schedule(engine):
    """KernelStep's shortcut (the band of rotor speeds in which the stops stay) gives what
    StopSchedule.next gives, for every configuration, at and around every threshold."""
    from droopstop.dynamics import Config
    from droopstop.rotor import StopSchedule

    for schedule in (StopSchedule(), StopSchedule(retract=False), StopSchedule(droop_engage=0.3, flap_retract=0.8)):
        marks = [schedule.droop_retract, schedule.droop_engage, schedule.flap_retract, schedule.flap_engage]
        ratios = [m * (1 + d) for m in marks for d in (-1e-16, -1e-9, 0.0, 1e-9, 2e-16)]
        ratios += [-1.0, 0.0, 0.1, 0.6, 1.0, 5.0, float("nan"), float("inf")]
        for droop in (True, False):
            for flap in (True, False):
                cfg = Config(1.0, droop, flap)
                _, _, lo, hi = K._stop_band(cfg, schedule)
                for r in ratios:
                    if lo < r < hi:
                        assert schedule.next(cfg, r) == (droop, flap), (schedule, droop, flap, r)


def _bits(result) -> list:
    return [np.asarray(r, float).view(np.int64).tolist() for r in result]


@pytest.mark.cpu_sensitive
def test_the_compiled_switch_is_the_references_to_the_bit(engine, caplog):
    """Locator.switch (ds_switch: ImpactSystem.switch in C) gives switch_reference's state, hinge
    rate and energies bit for bit: contacts and releases of swap_on, whose energy guard scales the
    velocity, swap_off's switches that keep the coordinates (the very arrays), on a parked and a
    turning rotor, on 200 random states each; a pair whose compiled numbers differ stays the
    reference's, said once; a method with another transfer is the reference's."""
    from droopstop.build import build_unit
    from droopstop.phase import DROOP, FLAP, FREE
    from droopstop.presets import get_preset

    engine("compiled")
    loc = K.locator()
    assert loc is not None
    rng = np.random.default_rng(21)
    scaled = 0
    for method in ("swap_on", "swap_off"):
        blade = get_preset("h46_blade", flap_stop_angle=0.03)
        system = build_unit(blade, method=method, initial="rest", flap_stop=True).system
        for omega in (0.0, 9.0):
            system.set_config(Config(omega, True, True))
            for src, dst in ((FREE, DROOP), (DROOP, FREE), (FREE, FLAP), (FLAP, FREE)):
                n = system.phases[src].n
                for k in range(200):
                    x, v = rng.standard_normal(n) * 1e-3, rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 1)
                    if k % 2:  # (views 8 bytes off a 16-byte boundary, as x, v of a state z of odd n are)
                        z = np.empty(2 * n + 1)
                        z[1 : n + 1], z[n + 1 :] = x, v
                        x, v = z[1 : n + 1], z[n + 1 :]
                    ref = system.switch_reference(src, dst, x, v)
                    got = loc.switch(system, src, dst, x, v)
                    assert got is not None and _bits(got) == _bits(ref), (method, omega, src, dst, k)
                    if k and method == "swap_off":
                        assert got[0] is x and (got[1] is v) == (ref[1] is v)
                    if method == "swap_on" and dst != FREE:
                        scaled += not np.array_equal(got[1], system.transfer(src, dst, x, v)[1])
                entry = system.method_cache[("compiled_switch", src, dst)]
                assert entry not in (None, False)  # (the compiled switch served)
    assert scaled > 100  # the energy guard's path, taken
    # another system with operands of a kind found to be the reference's: compiled from its first
    # switch, the reference not asked
    system = build_unit(get_preset("h46_blade"), method="swap_on", initial="rest").system
    x, v = rng.standard_normal(system.phases[FREE].n), rng.standard_normal(system.phases[FREE].n)
    want = _bits(system.switch_reference(FREE, DROOP, x, v))
    system.switch_reference = None  # (not callable: asking it fails)
    assert _bits(system.switch(FREE, DROOP, x, v)) == want
    del system.switch_reference
    # a pair whose compiled numbers are not the reference's: the reference's, and said once
    loc._switch_verified.clear()
    system = build_unit(get_preset("h46_blade"), method="swap_on", initial="rest").system
    original = K.Locator._switched

    def off_by_one(self, entry, system, x, v):
        got = list(original(self, entry, system, x, v))
        got[3] = np.nextafter(got[3], np.inf)
        return tuple(got)

    K.Locator._switched = off_by_one
    try:
        with caplog.at_level("INFO", logger="droopstop.kernel"):
            for _ in range(3):
                assert _bits(system.switch(FREE, DROOP, x, v)) == _bits(system.switch_reference(FREE, DROOP, x, v))
    finally:
        K.Locator._switched = original
    assert system.method_cache[("compiled_switch", FREE, DROOP)] is False
    assert sum("compiled switch" in r.message for r in caplog.records) == 1
    # another transfer (swap_on_thesis computes its projection per switch): not compiled
    system = build_unit(get_preset("h46_blade"), method="swap_on_thesis", initial="rest").system
    n = system.phases[FREE].n
    assert loc.switch(system, FREE, DROOP, rng.standard_normal(n), rng.standard_normal(n)) is not None  # (the first)
    assert system.method_cache[("compiled_switch", FREE, DROOP)] is False


@pytest.mark.cpu_sensitive
def test_the_compiled_single_step_is_the_references_to_the_bit(engine, monkeypatch):
    """Locator.single (ds_single: NewmarkSolver._step_impl's trial step, event location and books in
    C, the one-off steps by the direct formula) leaves every drop and engagement as the numpy
    step does, bit for bit: outputs, events, books and counters, in diagonal phases (a parked rotor)
    and coupled ones (a turning rotor), with and without a held load."""
    import droopstop.shared as shared
    from droopstop import BladeModel
    from droopstop.drop import simulate_drop
    from droopstop.presets import model_blade
    from droopstop.units import DEG

    engine("compiled")
    model = BladeModel(model_blade(), 24)
    calls = []
    original = K.Locator.single

    def counted(self, *args):
        got = original(self, *args)
        calls.append(got is not None)
        return got

    def runs():
        shared.clear()  # (operators found in the process's store are not factorised again: not counted)
        drops = [
            simulate_drop(model.blade, a * DEG, meth, n, "modal", t_end=0.4, output_dt=1e-3, model=model)
            for a, meth, n in ((9.7, "swap_on", 4), (5.2, "swap_on", 8), (9.7, "swap_off", 6))
        ]
        c = _engaging()
        rows = []
        for k in range(1200):
            c.set_inputs({"rotor.speed": 0.3 * c.nominal_speed * k / 1200, "wind.u": 20.6, "blade.pitch": 0.052})
            assert c.do_step(k * 0.005, 0.005)[0]
            rows.append(list(c.outputs.values()))
        keep = [(d.to_structured().tobytes(), repr(d.events), repr(d.meta["counters"])) for d in drops]
        return keep, np.array(rows, float).tobytes(), repr(c.solver.events), c.solver.n_factorizations

    monkeypatch.setattr(K.Locator, "single", counted)
    fast = runs()
    assert len(calls) > 100 and all(calls)  # (the compiled step served every single step)
    monkeypatch.setattr(K.Locator, "single", lambda self, *args: None)
    assert fast == runs()


@pytest.mark.cpu_sensitive
def test_each_compiled_single_step_is_the_references_to_the_bit(engine, monkeypatch):
    """Every single step of a turning rotor's run-up (coupled phases, a held load) and of two drops
    (diagonal phases), taken from the same state through Locator.single and through numpy: the same
    state, time, books, contact status, events and factorisations, bit for bit; and from the states
    of the run-up with their velocities scaled at random (300 more steps, a third of them one-off
    shorter steps, the direct formula)."""
    from droopstop import BladeModel
    from droopstop.drop import simulate_drop
    from droopstop.presets import model_blade
    from droopstop.solvers.newmark import NewmarkSolver
    from droopstop.units import DEG

    engine("compiled")
    rng = np.random.default_rng(5)
    single, step_impl = K.Locator.single, NewmarkSolver._step_impl
    seen = {"steps": 0, "events": 0, "diagonal": 0, "held": 0}

    def taken(solver, h, compiled):
        K.Locator.single = single if compiled else (lambda self, *args: None)
        try:
            ok, msg = step_impl(solver, h)
        finally:
            K.Locator.single = single
        return ok, msg, solver.z.view(np.int64).tolist(), solver.t, solver.point()[2], solver.contact, \
            repr(solver.events[-1:]), solver.n_factorizations, solver._zeno  # fmt: skip

    def aligned_as(z):
        """A copy of z at the same 16-byte alignment (rollback copies the state, and a BLAS
        kernel's order of summation can depend on an operand's alignment)."""
        buf = np.empty(len(z) + 2)
        at = next(i for i in range(2) if (buf[i:].ctypes.data - z.ctypes.data) % 16 == 0)
        out = buf[at : at + len(z)]
        out[:] = z
        return out

    def both(solver, h):
        if h == solver._h_last or h == solver.dt:  # (the operator made first: its factorisation
            solver._operator(solver.contact, h)  # would be counted by whichever run made it)
        cp, n_ev, phases = solver.checkpoint(), len(solver.events), solver.system.phases
        ph = phases[solver.contact]
        z0, f0 = solver.z, solver.f_held

        def start():  # (the same state at the same alignments, the held load's projection made anew)
            solver.rollback(cp)
            del solver.events[n_ev:]
            solver.z = aligned_as(z0)
            solver.f_held = None if f0 is None else aligned_as(f0)

        start()
        fast = taken(solver, h, True)
        start()
        ref = taken(solver, h, False)
        assert fast == ref, (solver.t, h)
        seen["steps"] += 1
        seen["events"] += ref[1] != ""
        seen["diagonal"] += ph.diagonal
        seen["held"] += solver.f_held is not None
        return ref[:2]

    monkeypatch.setattr(NewmarkSolver, "_step_impl", both)
    model = BladeModel(model_blade(), 24)
    for angle, method, modes in ((9.7, "swap_on", 4), (5.2, "swap_off", 6)):
        assert simulate_drop(model.blade, angle * DEG, method, modes, "modal", t_end=0.3, model=model).ok
    c = _engaging()
    for k in range(1600):
        c.set_inputs({"rotor.speed": 0.3 * c.nominal_speed * k / 1600, "wind.u": 20.6, "blade.pitch": 0.052})
        assert c.do_step(k * 0.005, 0.005)[0]
    assert seen["events"] > 20 and seen["diagonal"] > 20 and seen["held"] > 10, seen
    solver = c.solver
    for i in range(300):
        cp, n_ev = solver.checkpoint(), len(solver.events)
        ph = solver.system.phases[solver.contact]
        solver.z = solver.z.copy()
        solver.z[ph.n : 2 * ph.n] *= rng.uniform(-20.0, 20.0)
        both(solver, solver.dt if i % 3 else solver.dt * rng.uniform(0.05, 1.0))
        solver.rollback(cp)
        del solver.events[n_ev:]


@pytest.mark.cpu_sensitive
def test_the_compiled_operator_is_the_references_to_the_bit(engine, monkeypatch):
    """Locator.operator (ds_operator: NewmarkSolver._build_operator of a coupled phase in C) gives
    the numpy reference's A, B and c bit for bit, in the same layouts (B by columns, as numpy's
    vstack of LAPACK's solutions), for unit and full mass matrices, matrices stored by rows and by
    columns, stiff and soft, and on the phases of an engagement's rotor-speed levels."""
    from droopstop.phase import Phase
    from droopstop.solvers.newmark import NewmarkSolver

    engine("compiled")
    loc = K.locator()
    assert loc is not None and loc.numpy_bits

    class Counter:
        n_factorizations = 0

    def reference(ph, h):
        with monkeypatch.context() as mp:
            mp.setattr(K, "locator", lambda: None)
            import droopstop.solvers.newmark as nm

            mp.setattr(nm, "locator", lambda: None)
            return NewmarkSolver._build_operator(Counter(), ph, h)

    def same(a, b):
        return (
            a.shape == b.shape
            and a.flags.c_contiguous == b.flags.c_contiguous
            and a.flags.f_contiguous == b.flags.f_contiguous
            and np.array_equal(a.view(np.int64), b.view(np.int64))
        )

    rng = np.random.default_rng(9)
    phases = []
    for n in (1, 2, 3, 7, 8, 12, 13):
        for k in range(6):
            spd = lambda a: a @ a.T  # noqa: E731
            M = np.eye(n) if k % 2 else spd(rng.standard_normal((n, n))) + n * np.eye(n)
            C = spd(rng.standard_normal((n, n))) * 10.0 ** rng.uniform(-3, 1)
            Kk = spd(rng.standard_normal((n, n))) * 10.0 ** rng.uniform(0, 6)
            Kk = np.asfortranarray(Kk) if k % 3 == 0 else Kk
            phases.append((Phase(0, M, C, Kk, rng.standard_normal(n), np.eye(n), np.zeros(n), [], False, None),
                           10.0 ** rng.uniform(-6, -2)))  # fmt: skip
    c = BladeCoSim.create({"blade.preset": "h46_blade", "init.mode": "rest", "aero.enabled": True})
    for omega in (1.0, 4.321, 8.29):
        phases += [(ph, c.solver.dt) for ph in c.system.phases_of(Config(omega, True, True)).values()]
    for ph, h in phases:
        got = loc.operator(ph, h)
        assert got is not None
        assert all(same(a, b) for a, b in zip(got, reference(ph, h))), (ph.n, h)
    # a diagonal phase and a singular Keff are left to the reference
    assert loc.operator(c.system.phases_of(Config(0.0, True, True))[0], 1e-4) is None
    z = np.zeros((3, 3))
    assert loc.operator(Phase(0, z, z, z, np.zeros(3), np.eye(3), np.zeros(3), [], False, None), 1e-3) is None


def test_forcing_the_reference_runs_without_the_kernel_and_says_so(engine):
    engine("reference")
    c = BladeCoSim.create({})
    assert c.run.kernel is None
    assert K.status() == "the numpy reference, by DROOPSTOP_KERNEL=reference"
    assert c.do_step(0.0, 0.001)[0]


def test_a_kernel_that_cannot_be_built_falls_back_with_one_warning(engine, monkeypatch, tmp_path, caplog):
    monkeypatch.setenv("DROOPSTOP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setattr(K, "SOURCE", tmp_path / "src" / "step.c")  # no prebuilt library next to it
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "step.c").write_bytes((ROOT / "fmu_src" / "droopstop" / "kernel" / "step.c").read_bytes())
    engine("compiled")
    with caplog.at_level(logging.WARNING, logger="droopstop.kernel"):
        a = BladeCoSim.create({})
        b = BladeCoSim.create({})
    assert a.run.kernel is None and b.run.kernel is None
    warnings = [r.getMessage() for r in caplog.records if r.name == "droopstop.kernel"]
    assert len(warnings) == 1 and "no-such-compiler" in warnings[0] and "numpy reference" in warnings[0]
    assert "compiled step is not available" in a.warnings[-1]  # the FMU logs it at initialisation
    assert a.do_step(0.0, 0.001)[0]


def test_an_edited_source_is_compiled_again_not_loaded_stale(engine, monkeypatch, tmp_path):
    monkeypatch.setenv("DROOPSTOP_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "src" / "step.c"
    src.parent.mkdir()
    text = (ROOT / "fmu_src" / "droopstop" / "kernel" / "step.c").read_text()
    src.write_text(text)
    monkeypatch.setattr(K, "SOURCE", src)
    first = K.library_name()
    src.write_text(text + "\n/* edited */\n")
    assert K.library_name() != first
    engine("compiled")
    assert K.load() is not None and (tmp_path / "cache" / K.library_name()).is_file()


@pytest.mark.fmu
def test_the_fmu_ships_the_compiled_kernel(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        names = z.namelist()
    so = [n for n in names if "/droopstop/kernel/_step-" in n and n.endswith(".so")]
    assert so and so[0].endswith(K.library_name()), (so, K.library_name())
    assert any(n.endswith("droopstop/kernel/step.c") for n in names)


def test_units_sharing_operators_step_in_two_threads_as_alone(engine):
    """Identical units share their plans (droopstop.shared); ctypes releases the GIL during a
    compiled step, so units in two threads must each step with scratch memory of their own."""
    from concurrent.futures import ThreadPoolExecutor

    import droopstop.shared as shared

    engine("compiled")

    def run(_):
        c = _engaging()
        nr, rows = c.nominal_speed, []
        for k in range(600):
            c.set_inputs({"rotor.speed": 0.2 * nr * k / 600, "wind.u": 20.6, "blade.pitch": 0.052})
            assert c.do_step(k * 0.005, (k + 1) * 0.005 - k * 0.005)[0]
            rows.append([float(v) for v in c.outputs.values()])
        return np.array(rows)

    shared.clear()
    alone = run(0)
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(run, range(6)))
    for rows in together:
        assert np.array_equal(rows, alone)


def test_the_lane_routines_scalar_form_steps_as_the_vector_form_to_the_bit(engine, monkeypatch, tmp_path):
    """step.c's lane routines (two rows per 2-lane register, GCC's vector extensions) and their
    plain-C form (-DDS_SCALAR, for a compiler without them) make the same operations in the same
    order: a gusty run-up with its stop contacts gives the same history to the bit."""
    import math

    from droopstop.build import build_unit
    from droopstop.presets import get_preset, rotor_defaults
    from droopstop.rotor import RotorInputs, RotorRun

    nr = rotor_defaults("h46_blade")["nominal_speed"]

    def history():
        blade = get_preset("h46_blade", droop_stop_angle=math.radians(-1.25), flap_stop_angle=math.radians(1.5))
        unit = build_unit(blade, method="swap_on", initial="rest", flap_stop=True, aero=dict(chord=0.4635))
        run = RotorRun(unit, nr)

        def inputs(t):
            vz = [0.5 * math.sin(3.0 * t + 0.2 * i) for i in range(15)]
            return RotorInputs(0.3 * nr * t / 3.0, (math.radians(3.0), 0.01 * t, 0.0), (20.0, 2.0), vz)

        h = run.history(3.0, 5e-3, inputs)
        assert run.kernel is not None and run.kernel.n_steps > 500
        return h

    engine("compiled")
    a = history()
    monkeypatch.setenv("DROOPSTOP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(K, "CFLAGS", [*K.CFLAGS, "-DDS_SCALAR"])
    engine("compiled")
    assert K.load() is not None and (tmp_path / "cache" / K.library_name()).is_file()
    b = history()
    assert len(a.events) >= 2 and any(e.kind == "contact" for e in a.events), a.events
    assert [(e.t, e.kind) for e in a.events] == [(e.t, e.kind) for e in b.events]
    for name in a.cols:
        assert np.asarray(a[name]).tobytes() == np.asarray(b[name]).tobytes(), name
