"""The co-simulation core's fast paths against the library's batch paths (tier 1 numerics).

The FMU computes its outputs one state at a time and advances one communication step at a time
(one stacked operator per step); the library batches both.  These tests pin the equivalences the
FMU's accuracy contract rests on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from droopstop.cosim import BladeCoSim
from droopstop.drop import simulate_drop
from droopstop.dynamics import ImpactSystem
from droopstop.presets import model_blade
from droopstop.solvers.newmark import NewmarkSolver
from droopstop.units import DEG


@pytest.mark.parametrize("method,n", [("swap_on", 4), ("exact", 4), ("swap_off", 6), ("physical", None)])
def test_one_state_outputs_are_bit_identical_to_batch_rows(model_blade_model, method, n):
    system = ImpactSystem(model_blade_model, method, n, "modal", [0.2, 0.3, 0.4])
    rng = np.random.default_rng(7)
    for status, ph in system.phases.items():
        X = rng.normal(size=(301, ph.n)) * 1e-2
        V = rng.normal(size=(301, ph.n))
        batch = system.batch_outputs(status, X, V)
        for k in range(0, 301, 10):
            one = system.outputs(status, X[k], V[k])
            for key, col in batch.items():
                assert np.array_equal(np.asarray(one[key]), col[k]), (method, status, key, k)


def master_grid(n, dt=1e-3):
    """FMPy's communication points: t_k = k dt, h_k = t_{k+1} - t_k."""
    return [(k * dt, (k + 1) * dt - k * dt) for k in range(n)]


def _run_core(params, n_steps, dt=1e-3):
    core = BladeCoSim.create(params)
    rows = []
    for t, h in master_grid(n_steps, dt):
        ok, why = core.do_step(t, h)
        assert ok, why
        rows.append([core.outputs[k] for k in ("hinge.angle", "tip.deflection", "gauge[1].strain")])
    return core, np.array(rows)


@pytest.mark.parametrize(
    "method,n,max_step", [("swap_on", 4, 0.0), ("swap_off", 6, 0.0), ("physical", None, 1e-4), ("exact", 4, 0.0)]
)
def test_core_at_1ms_matches_the_library(method, n, max_step):
    """Communication steps of 1 ms through contacts and releases against simulate_drop's batch run
    (same internal step rule): 1e-9 relative to each output's range (exact: bit for bit)."""
    params = {"solver.method": method, "solver.maxStep": max_step}
    if n:
        params["solver.nModes"] = n
    core, rows = _run_core(params, 300)
    assert core.outputs["droopStop.contacts"] >= 3
    lib = simulate_drop(model_blade(), 2.6 * DEG, method, n, "modal", t_end=0.3, output_dt=1e-3, dt=max_step or None)
    ref = np.column_stack([lib.hinge_angle[1:], lib.tip_deflection[1:], lib.strain[1:, 0]])
    if method == "exact":
        assert np.array_equal(rows, ref)
    else:
        scale = np.abs(ref).max(axis=0)
        assert np.abs(rows - ref).max(axis=0) / scale == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize("method,n", [("swap_on", 4), ("swap_off", 6)])
def test_one_product_block_equals_the_general_block(monkeypatch, reference_kernel, method, n):
    """The FMU's one-product block (_fast_block) against the general block path it short-cuts (at
    0.5 ms: the fast path takes communication steps of at most 16 internal steps, and swap_on's
    rule step is 5.9e-5 s)."""
    params = {"solver.method": method, "solver.nModes": n}
    used = []
    original = NewmarkSolver._fast_block

    def counting(self, h, m):
        ok = original(self, h, m)
        used.append(ok)
        return ok

    monkeypatch.setattr(NewmarkSolver, "_fast_block", counting)
    core_fast, fast = _run_core(params, 500, 5e-4)
    assert sum(used) > 400 and not all(used)  # taken on most steps, declined near events
    monkeypatch.setattr(NewmarkSolver, "_fast_block", lambda self, h, m: False)
    core_slow, slow = _run_core(params, 500, 5e-4)
    assert core_fast.outputs["droopStop.contacts"] == core_slow.outputs["droopStop.contacts"]
    assert np.abs(fast - slow).max(axis=0) / np.abs(slow).max(axis=0) == pytest.approx(0, abs=1e-12)
    d_fast, d_slow = core_fast.outputs["energy.dissipated"], core_slow.outputs["energy.dissipated"]
    assert d_fast == pytest.approx(d_slow, rel=1e-12)
    assert [e.t for e in core_fast.solver.events] == pytest.approx([e.t for e in core_slow.solver.events], abs=1e-12)


def test_checkpoint_rollback_then_the_same_steps_are_bit_identical():
    core = BladeCoSim.create({})
    for t, h in master_grid(40):
        core.do_step(t, h)
    cp = core.solver.checkpoint()
    for t, h in master_grid(80)[40:]:
        core.do_step(t, h)
    first = dict(core.outputs)
    core.solver.rollback(cp)
    core._refresh()
    for t, h in master_grid(80)[40:]:
        core.do_step(t, h)
    assert core.outputs == first


def test_outputs_are_computed_when_read_and_equal_the_eager_ones():
    eager, lazy = BladeCoSim.create({}), BladeCoSim.create({})
    for t, h in master_grid(120):
        assert eager.do_step(t, h)[0] and lazy.do_step(t, h)[0]
        _ = eager.outputs["hinge.angle"]
        assert lazy._outputs is None  # nothing computed for a step whose outputs nobody read
    assert lazy.outputs == eager.outputs
    assert lazy.droop_contacts == eager.outputs["droopStop.contacts"] >= 1


def test_the_outputs_have_one_definition_keyed_by_name(reference_kernel):
    """Issue 15: the FMU's output record is built in one place (cosim.fmi_outputs) from the
    library's record and OutputSpec.record, for the reference path and the compiled step alike."""
    import inspect

    import droopstop.cosim as cosim
    from droopstop.cosim import OUTPUTS, fmi_outputs

    state = {"droopStop.contact", "droopStop.moment", "droopStop.contacts", "droopStop.lastContactTime",
             "flapStop.contact", "flapStop.moment", "rotor.azimuth", "droopStop.retracted", "flapStop.retracted"}
    assert {o.name for o in OUTPUTS if not o.record} == state
    core = BladeCoSim.create({})
    for t, h in master_grid(30):
        core.do_step(t, h)
    assert list(core.outputs) == [o.name for o in OUTPUTS]
    record = core.solver.outputs()
    assert core.outputs == fmi_outputs(
        record, core.solver.contact, core.droop_contacts, core._count[2], core.psi, core.system.config, False
    )
    # each output is its record entry (OutputSpec.record), or the unit's own state
    for o in OUTPUTS:
        if o.record:
            key, _, index = o.record.partition("[")
            want = record[key] if not index else record[key][int(index[:-1])]
            assert core.outputs[o.name] == want, o.name
    assert core.outputs["droopStop.contacts"] == core.droop_contacts
    assert core.outputs["rotor.azimuth"] == math.fmod(core.psi, 2 * math.pi) % (2 * math.pi)
    assert core.outputs["droopStop.contact"] == (core.solver.contact == 1)
    # the unit writes no output by its FMI name outside the table
    src = inspect.getsource(cosim)
    assert src.count('"tip.deflection"') == 0 and src.count('"energy.mechanical"') == 0


def test_the_compiled_steps_record_by_position_is_the_record_by_key(engine):
    """BladeCoSim reads the compiled step's output array by position (droopstop.kernel.RECORD, the
    builder generated from fmi_outputs' table): the same outputs, in the same order, as the record
    by key (KernelStep.outputs and fmi_outputs), at every point the kernel's step left, through an
    engagement with contacts and rotor-speed levels."""
    from droopstop.cosim import fmi_outputs

    engine("compiled")
    core = BladeCoSim.create({"blade.preset": "h46_blade", "init.mode": "rest", "aero.enabled": True})
    kern, nr = core.run.kernel, core.nominal_speed
    compared = 0
    for k in range(1500):
        core.set_inputs({"rotor.speed": 0.3 * nr * k / 1500, "wind.u": 20.6, "blade.pitch": 0.052})
        assert core.do_step(k * 0.005, (k + 1) * 0.005 - k * 0.005)[0]
        if not kern.current:
            continue
        by_position = core.outputs
        record = kern.outputs()
        record["dissipated"], record["impact_loss"], record["external_work"] = core.solver._books()
        _, contacts, last = core._count
        by_key = fmi_outputs(record, core.solver.contact, contacts, last, core.psi, core.system.config, False)
        assert list(by_position.items()) == list(by_key.items()), k
        compared += 1
    assert compared > 1400
