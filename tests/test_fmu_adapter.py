"""Tier 3: the pythonfmu slave class tested directly, without building an FMU."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from xml.etree.ElementTree import tostring

import numpy as np
import pytest
from misuse_cases import CASES
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from droopstop.cosim import CALCULATED, INPUTS, OUTPUTS, PARAMETERS, BladeCoSim
from droopstop.drop import simulate_drop
from droopstop.presets import model_blade
from droopstop.statecodec import decode_state, encode_state
from droopstop.units import DEG

SCRIPT = Path(__file__).resolve().parents[1] / "fmu_src" / "droopstopblade_fmi2_slave.py"


def load_class():
    spec = importlib.util.spec_from_file_location("droopstopblade_fmi2_slave", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


MOD = load_class()
Slave = MOD.DroopStopBlade


class Driver:
    """Minimal in-process master: FMI calls on the slave object, logs collected from its queue."""

    def __init__(self, name="t", **values):
        self.s = Slave(instance_name=name)
        self.by_name = {v.name: v for v in self.s.vars.values()}
        for k, v in values.items():
            self.set(k, v)

    def set(self, name, value):
        var = self.by_name[name]
        {Real: self.s.set_real, Integer: self.s.set_integer, Boolean: self.s.set_boolean}.get(
            type(var).__mro__[1] if isinstance(var, MOD.UReal) else type(var), self.s.set_string
        )([var.value_reference], [value])

    def get(self, name):
        var = self.by_name[name]
        if isinstance(var, Real):
            return self.s.get_real([var.value_reference])[0]
        if isinstance(var, Integer):
            return self.s.get_integer([var.value_reference])[0]
        if isinstance(var, Boolean):
            return self.s.get_boolean([var.value_reference])[0]
        return self.s.get_string([var.value_reference])[0]

    def init(self, start=0.0):
        self.s.setup_experiment(start, None, None)
        self.s.enter_initialization_mode()
        self.s.exit_initialization_mode()

    def logs(self, min_status=0):
        return [(m.status, m.category, m.msg) for m in self.s.log_queue if int(m.status) >= min_status]


def test_variables_have_units_descriptions_and_the_right_kinds():
    s = Slave(instance_name="x")
    names = [v.name for v in s.vars.values()]
    assert names == [p.name for p in PARAMETERS] + [i.name for i in INPUTS] + [c.name for c in CALCULATED] + [
        o.name for o in OUTPUTS
    ]
    for v in s.vars.values():
        assert v.description
        if isinstance(v, Real):
            assert isinstance(v, MOD.UReal) and v.unit in MOD.UNITS
        if v.causality == Fmi2Causality.output:
            assert v.initial == Fmi2Initial.exact
            if isinstance(v, (Boolean, Integer)):
                assert v.variability == Fmi2Variability.discrete
        elif v.causality == Fmi2Causality.input:
            assert v.variability == Fmi2Variability.continuous and v.name in {i.name for i in INPUTS}
        elif v.causality == Fmi2Causality.calculatedParameter:
            assert v.initial == Fmi2Initial.calculated and v.variability == Fmi2Variability.fixed
        else:
            assert v.causality == Fmi2Causality.parameter and v.variability == Fmi2Variability.fixed
    xml = tostring(s.to_xml()).decode()
    for unit in {v.unit for v in s.vars.values() if isinstance(v, Real)}:
        assert f'<Unit name="{unit}"' in xml
    assert xml.index("<UnitDefinitions>") > xml.index("<CoSimulation")
    assert 'unit="rad"' in xml and 'unit="N.m"' in xml and 'unit="m/s"' in xml


def test_guid_is_deterministic():
    assert Slave(instance_name="a").guid == Slave(instance_name="b").guid


def test_steps_match_the_core_and_the_library_bit_for_bit():
    d = Driver()
    d.init()
    core = BladeCoSim.create({})
    for t, h in master_grid(200):
        assert d.s.do_step(t, h)
        assert core.do_step(t, h)[0]
    for o in OUTPUTS:
        assert d.get(o.name) == core.outputs[o.name]
    lib = simulate_drop(model_blade(), 2.6 * DEG, "exact", 4, "modal", t_end=0.2, output_dt=1e-3)
    e = Driver(**{"solver.method": "exact"})
    e.init()
    for t, h in master_grid(200):
        assert e.s.do_step(t, h)
    assert e.get("tip.deflection") == lib.tip_deflection[-1]
    assert e.get("hinge.angle") == lib.hinge_angle[-1]
    assert e.get("gauge[1].strain") == lib.strain[-1, 0]


def test_the_stepping_fast_paths_read_and_store_what_the_getters_and_setters_do():
    """While stepping, get_* read outputs by name and set_real stores inputs by name; a list that
    mixes in other variables takes the per-variable getters and setters (and their refusals)."""
    d = Driver()
    d.init()
    for t, h in master_grid(30):
        assert d.s.do_step(t, h)
    v = d.by_name
    outs = [v[o.name].value_reference for o in OUTPUTS if o.kind is float]
    others = [v[name].value_reference for name in ("rotor.speed", "init.hingeAngle", "aero.station[1].radius")]
    mixed = outs[:3] + others + outs[3:5]
    fast = d.s.get_real(outs)
    assert fast == [float(d.s.vars[vr].getter()) for vr in outs]
    assert d.s.get_real(mixed) == [float(d.s.vars[vr].getter()) for vr in mixed]
    ints = [v[o.name].value_reference for o in OUTPUTS if o.kind is int]
    bools = [v[o.name].value_reference for o in OUTPUTS if o.kind is bool]
    assert d.s.get_integer(ints) == [int(d.s.vars[vr].getter()) for vr in ints]
    assert d.s.get_boolean(bools) == [bool(d.s.vars[vr].getter()) for vr in bools]
    ins = [v[i.name].value_reference for i in INPUTS[:4]]
    d.s.set_real(ins, [0.5, 0.01, 0.0, "not a number"])  # stored as given, checked at the next step
    assert [d.s.vars[vr].getter() for vr in ins] == [0.5, 0.01, 0.0, "not a number"]
    assert not d.s.do_step(*master_grid(31)[-1])
    assert "blade.cyclicSin" in d.logs(int(Fmi2Status.discard))[-1][2]
    d.s.set_real(ins[3:], [0.0])
    with pytest.raises(ValueError, match="is an output and cannot be set"):
        d.s.set_real([ins[0], outs[0]], [0.4, 1.0])  # the guard refuses it before pythonfmu's fatal
    assert d.s.vars[ins[0]].getter() == 0.5  # a refused list stores nothing
    assert d.s.do_step(*master_grid(31)[-1])


def master_grid(n, dt=1e-3):
    """FMPy's communication points: t_k = k dt, h_k = t_{k+1} - t_k."""
    return [(k * dt, (k + 1) * dt - k * dt) for k in range(n)]


def test_outputs_before_initialisation_are_the_start_values():
    d = Driver()
    for o in OUTPUTS:
        assert d.get(o.name) == o.start


def test_state_round_trip_and_serialisation():
    d = Driver()
    d.init()
    for k in range(50):
        d.s.do_step(k * 1e-3, 1e-3)
    st = d.s._get_fmu_state()
    blob = Slave._fmu_state_to_bytes(st)
    assert blob.startswith(b"DROOPSTOP-STATE")
    for k in range(50, 120):
        d.s.do_step(k * 1e-3, 1e-3)
    ref = {o.name: d.get(o.name) for o in OUTPUTS}
    d.s._set_fmu_state(st)
    for k in range(50, 120):
        d.s.do_step(k * 1e-3, 1e-3)
    assert {o.name: d.get(o.name) for o in OUTPUTS} == ref
    fresh = Driver("fresh")
    fresh.init()
    fresh.s._set_fmu_state(Slave._fmu_state_from_bytes(blob))
    assert not fresh.logs(min_status=int(Fmi2Status.warning))
    for k in range(50, 120):
        fresh.s.do_step(k * 1e-3, 1e-3)
    assert {o.name: fresh.get(o.name) for o in OUTPUTS} == ref


def test_state_object_is_independent_of_later_steps():
    d = Driver()
    d.init()
    d.s.do_step(0.0, 1e-3)
    st = d.s._get_fmu_state()
    before = encode_state(st)
    d.s.do_step(1e-3, 1e-3)
    assert encode_state(st) == before


def test_three_instances_are_independent():
    angles = (2.6 * DEG, 5.2 * DEG, 9.7 * DEG)
    ds = [Driver(f"i{k}", **{"init.hingeAngle": a}) for k, a in enumerate(angles)]
    for d in ds:
        d.init()
    for k in range(100):
        for d in ds:
            assert d.s.do_step(k * 1e-3, 1e-3)
    for d, a in zip(ds, angles):
        alone = Driver("alone", **{"init.hingeAngle": a})
        alone.init()
        for k in range(100):
            alone.s.do_step(k * 1e-3, 1e-3)
        assert d.get("tip.deflection") == alone.get("tip.deflection")
        assert d.get("droopStop.contacts") == alone.get("droopStop.contacts")


def _state_bytes(kind):
    if kind == "corrupt":
        d = Driver()
        d.init()
        blob = bytearray(Slave._fmu_state_to_bytes(d.s._get_fmu_state()))
        blob[-20] ^= 0x01
        return bytes(blob)
    if kind == "garbage":
        return b"\x80\x04\x95cos\nsystem\n(S'echo pwned'\ntR."  # a pickle payload: must never be loaded
    if kind == "empty":
        return b""
    if kind == "foreign":
        return b'{"hinge.angle": 0.1}'
    d = Driver(**({"init.hingeAngle": 5.2 * DEG} if kind == "other_params" else {}))
    d.init()
    st = d.s._get_fmu_state()
    if kind == "truncated":
        blob = Slave._fmu_state_to_bytes(st)
        return blob[: len(blob) // 2]
    if kind == "hostile":
        st = decode_state(encode_state(st))
        st["core"]["solver"]["z"] = np.zeros(3)
    return Slave._fmu_state_to_bytes(st)


def _resolve(d, ref):
    return ref if isinstance(ref, int) else d.by_name[ref].value_reference


def run_case(case):
    """A misuse case on the adapter class: (driver, step results, exceptions raised)."""
    d = Driver(**case.params)
    results, raised = [], []
    for act in case.actions:
        kind = act[0]
        try:
            if kind == "init":
                d.init()
            elif kind == "setup":
                d.s.setup_experiment(act[1], act[2], None)
            elif kind == "enter":
                d.s.enter_initialization_mode()
            elif kind == "exit":
                d.s.exit_initialization_mode()
            elif kind == "terminate":
                d.s.terminate()
            elif kind == "step":
                results.append(d.s.do_step(act[1], act[2]))
            elif kind == "set":
                d.set(act[1], act[2])
            elif kind == "get_vr":
                getattr(d.s, f"get_{act[1].lower()}")([_resolve(d, act[2])])
            elif kind == "set_vr":
                getattr(d.s, f"set_{act[1].lower()}")([_resolve(d, act[2])], [act[3]])
            elif kind == "state":
                d.s._set_fmu_state(Slave._fmu_state_from_bytes(_state_bytes(act[1])))
            else:
                raise AssertionError(f"action {act!r} has no adapter form")
        except ValueError as exc:  # a bad variable access: logged, then raised (fmi2Fatal in pythonfmu)
            raised.append(str(exc))
    return d, results, raised


ADAPTER = [c for c in CASES if c.adapter]


@pytest.mark.parametrize("case", ADAPTER, ids=[c.name for c in ADAPTER])
def test_misuse_is_logged_and_refused(case):
    d, results, raised = run_case(case)
    msgs = [m for _, _, m in d.logs(min_status=int(Fmi2Status.warning))]
    assert any(case.expected("adapter") in m for m in msgs), msgs
    # a step is refused exactly where the built FMU refuses it
    expected_steps = [st in ("ok", "warning") for act, st in zip(case.actions, case.statuses()) if act[0] == "step"]
    assert results == expected_steps
    if any(a[0] in ("get_vr", "set_vr") for a in case.actions):
        assert raised and case.expected("adapter") in raised[-1]
    # the instance is still usable where it was initialised with good parameters
    if case.usable:
        if d.s._phase == "instantiated":  # misused before initialisation: initialises normally
            d.init()
        t = d.s._core.time
        assert d.s.do_step(t, 1e-3)


def test_defaults_with_the_flap_stop_enabled_are_valid():
    d = Driver(**{"flapStop.enabled": True})
    d.init()
    assert d.s._core is not None and not d.logs(min_status=int(Fmi2Status.error))
    assert d.s.do_step(0.0, 1e-3)


def test_refused_step_leaves_the_state_unchanged():
    d = Driver()
    d.init()
    d.s.do_step(0.0, 1e-3)
    before = {o.name: d.get(o.name) for o in OUTPUTS}
    assert d.s.do_step(1e-3, -1.0) is False
    assert d.s.do_step(1e-3, math.inf) is False
    assert {o.name: d.get(o.name) for o in OUTPUTS} == before
    assert d.s.do_step(1e-3, 1e-3)


def test_failed_solver_step_is_rolled_back(monkeypatch, reference_kernel):
    d = Driver()
    d.init()
    d.s.do_step(0.0, 1e-3)
    before = d.s._core.solver.get_state()
    outs = {o.name: d.get(o.name) for o in OUTPUTS}
    core = d.s._core

    def broken(t):
        core.solver.t = t  # pretend progress, then fail
        return core.solver._fail("injected failure")

    monkeypatch.setattr(core.solver, "advance_to", broken)
    assert d.s.do_step(1e-3, 1e-3) is False
    assert any("injected failure" in m for _, _, m in d.logs(min_status=2))
    monkeypatch.undo()
    after = d.s._core.solver.get_state()
    np.testing.assert_array_equal(after["z"], before["z"])
    assert after["t"] == before["t"] and after["status_flag"] == "running"
    assert {o.name: d.get(o.name) for o in OUTPUTS} == outs
    assert d.s.do_step(1e-3, 1e-3)


def test_percent_signs_are_escaped_for_the_printf_logger():
    d = Driver(**{"blade.preset": "100%"})
    d.init()
    assert any("100%%" in m for _, _, m in d.logs(min_status=3))


def test_start_time_is_honoured():
    d = Driver()
    d.init(start=2.0)
    assert d.s.do_step(2.0, 1e-3)
    assert d.s._core.time == pytest.approx(2.001)


def test_max_step_replaces_the_thesis_rule():
    d = Driver(**{"solver.method": "physical", "solver.maxStep": 5e-5})
    d.init()
    assert d.s._core.solver.dt == 5e-5
    assert d.s.do_step(0.0, 1e-3)
    e = Driver()
    e.init()
    assert e.s._core.solver.dt == pytest.approx(e.s._core.system.thesis_dt())


def test_the_fmu_readme_documents_every_variable():
    text = (Path(__file__).resolve().parents[1] / "fmu_src" / "README.md").read_text()
    for name in [p.name for p in PARAMETERS] + [i.name for i in INPUTS] + [o.name for o in OUTPUTS]:
        base = name.split("[")[0]
        assert name in text or base in text, name


def test_model_description_declares_every_input_range_and_closed_parameter_bounds():
    """Issue 16: the limits were only in the README; a host reading modelDescription.xml sees them."""
    from droopstop.cosim import INPUT, PARAM

    root = Slave(instance_name="x").to_xml()
    seen = set()
    for sv in root.find("ModelVariables"):
        name, node = sv.get("name"), sv[0]
        if name in INPUT:
            assert float(node.get("min")) == INPUT[name].lo and float(node.get("max")) == INPUT[name].hi, name
            assert INPUT[name].lo <= float(node.get("start")) <= INPUT[name].hi
            seen.add(name)
        elif name in PARAM and PARAM[name].kind in (int, float):
            spec = PARAM[name]
            assert (node.get("min") is not None) == (spec.lo is not None and not spec.lo_open), name
            assert (node.get("max") is not None) == (spec.hi is not None and not spec.hi_open), name
            if node.get("min") is not None:
                lo = spec.kind(float(node.get("min")))
                assert lo == spec.lo and spec.check(lo) is None
    assert seen == set(INPUT)
    angle = next(sv for sv in root.find("ModelVariables") if sv.get("name") == "droopStop.angle")[0]
    assert float(angle.get("min")) == pytest.approx(-0.2617993877991494)


@pytest.mark.parametrize("preset, droop_deg, flap_deg", [("h46_blade", -1.25, 1.5), ("model_blade", 0.0, 12.0)])
def test_presets_carry_their_stop_angles(preset, droop_deg, flap_deg):
    """Issue 16: the H-46 preset's stops had to be set by hand; now stops.presetAngles (default true)
    takes them from the preset, and the FMU publishes the angles in use."""
    import math

    values = {"blade.preset": preset, "init.mode": "rest"}
    d = Driver(**values)
    d.init()
    assert d.get("droopStop.angleUsed") == pytest.approx(math.radians(droop_deg), abs=1e-15)
    assert d.get("flapStop.angleUsed") == pytest.approx(math.radians(flap_deg), abs=1e-15)
    assert d.s._core.blade.droop_stop_angle == pytest.approx(math.radians(droop_deg), abs=1e-15)
    # a host that sets every start value explicitly (as some do) gets the preset's too
    e = Driver(**values, **{"droopStop.angle": 0.0, "flapStop.angle": math.radians(12.0)})
    e.init()
    assert e.get("droopStop.angleUsed") == d.get("droopStop.angleUsed")
    # the preset's own value, given explicitly, is accepted
    f = Driver(**values, **{"droopStop.angle": math.radians(droop_deg)})
    f.init()
    assert f.get("droopStop.angleUsed") == pytest.approx(math.radians(droop_deg), abs=1e-15)


def test_an_own_stop_angle_needs_preset_angles_off():
    import math

    from droopstop.cosim import validate_parameters

    with pytest.raises(
        ValueError,
        match=r"droopStop.angle = -0.01745.* stops.presetAngles = true takes the "
        r"h46_blade preset's -0.0218.*set stops.presetAngles = false",
    ):
        validate_parameters({"blade.preset": "h46_blade", "droopStop.angle": math.radians(-1.0)})
    d = Driver(**{"blade.preset": "h46_blade", "init.mode": "rest", "droopStop.angle": math.radians(-1.0)})
    d.init()
    assert d.s._core is None and any("stops.presetAngles = false" in m for _, _, m in d.logs())
    own = {"blade.preset": "h46_blade", "init.mode": "rest", "stops.presetAngles": False}
    g = Driver(**own, **{"droopStop.angle": math.radians(-1.0), "flapStop.angle": math.radians(2.0)})
    g.init()
    assert g.get("droopStop.angleUsed") == pytest.approx(math.radians(-1.0))
    assert g.get("flapStop.angleUsed") == pytest.approx(math.radians(2.0))
    clean, warnings = validate_parameters({**own, "droopStop.angle": math.radians(-1.0)})
    assert any("differs from the h46_blade preset's" in w for w in warnings)
