"""The two engines of the harness (issue 15): the FMU through FMPy (``--engine fmu``, the default)
and the FMU's core in the same process (``--engine core``) give the same numbers, since the second
is what the first runs, driven by the same FMI names: every output of every blade equal to the bit
in the engagements, the same envelope (every strike and clearance), the same failures."""

from __future__ import annotations

import numpy as np
import pytest

from harness.coupling import Coupling, blade_specs
from harness.envelope import COLUMNS, TIMING, load_envelope, read_cases, sweep
from harness.scenario import load_scenario

from conftest import ROOT

pytestmark = pytest.mark.fmu
SCEN = ROOT / "tests" / "scenarios"


def _run(scenario, coupling, stop_time=None):
    return coupling.run(
        blade_specs(scenario),
        stop_time or scenario.stop_time,
        scenario.step,
        scenario.rpm,
        scenario.airwake,
        scenario.pitch,
        scenario.length,
    )


@pytest.mark.parametrize("name, stop", [("h46_engage", 15.0), ("h46_engage_deck", 15.0), ("drop_5p2", None)])
def test_both_engines_give_every_output_bit_for_bit(fmu_path, name, stop):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    a = _run(sc, Coupling(fmu_path), stop)
    b = _run(sc, Coupling(None, "core"), stop)
    assert a.ok and b.ok, (a.message, b.message)
    assert list(a.blades) == list(b.blades) and np.array_equal(a.time, b.time)
    for blade in a.blades:
        for col in a.blades[blade].dtype.names:
            assert np.array_equal(a.blades[blade][col], b.blades[blade][col]), (blade, col)
        assert np.array_equal(a.radii[blade], b.radii[blade])
    if sc.kind == "engage":  # something happened: contacts and releases, and the tip in the tunnel
        arr = a.blades["blade1"]
        assert arr["droopStop.contacts"][-1] >= 1 and not arr["droopStop.contact"].all()


def test_both_engines_give_the_same_envelope(tmp_path, fmu_path):
    env = load_envelope(SCEN / "env_small.toml")
    quiet = dict(workers=0, progress=False, log=lambda *a: None)
    sweep(env, fmu_path, tmp_path / "fmu", **quiet)
    sweep(env, None, tmp_path / "core", engine="core", **quiet)
    rows = {e: read_cases(tmp_path / e / "env_small" / "cases.csv") for e in ("fmu", "core")}
    assert len(rows["fmu"]) == len(env.cases()) == 12
    strikes = 0
    for case, r in rows["fmu"].items():
        s = rows["core"][case]
        assert {c: r[c] for c in COLUMNS if c not in TIMING} == {c: s[c] for c in COLUMNS if c not in TIMING}
        if r["min_clearance_m"]:
            assert abs(float(r["min_clearance_m"]) - float(s["min_clearance_m"])) <= 1e-9
        strikes += int(r["strike"] or 0)
    assert 0 < strikes < 12  # the grid has both verdicts
    a = (tmp_path / "fmu" / "env_small" / "envelope.csv").read_text()
    assert a == (tmp_path / "core" / "env_small" / "envelope.csv").read_text()


def test_a_refused_step_fails_both_engines_at_the_same_time_for_the_same_reason(fmu_path):
    sc = load_scenario(SCEN / "inputfail.toml")
    a = _run(sc, Coupling(fmu_path))
    b = _run(sc, Coupling(None, "core"))
    assert not a.ok and not b.ok
    assert len(a.time) == len(b.time) > 1
    reason = b.message.split("(do_step): ")[1]
    assert reason in a.message and "airwake.velocity" in reason, (a.message, b.message)
    for col in a.blades["blade1"].dtype.names:
        assert np.array_equal(a.blades["blade1"][col], b.blades["blade1"][col])


def test_bad_parameters_fail_both_engines_at_initialisation(fmu_path):
    sc = load_scenario(SCEN / "calm.toml")
    specs = blade_specs(sc, {**sc.parameters, "solver.nModes": 400})
    for coupling in (Coupling(fmu_path), Coupling(None, "core")):
        res = coupling.run(specs, 0.01, 0.005, sc.rpm, sc.airwake)
        assert not res.ok and "initialisation of blade1 failed" in res.message
        assert "solver.nModes = 400 is out of range" in res.message, res.message


def test_the_cli_engine_flag(tmp_path, capsys):
    from harness.cli import main

    assert main(["run", "drop_2p6", "--engine", "core", "--out", str(tmp_path), "--no-progress"]) == 0
    import json

    assert json.loads((tmp_path / "drop_2p6" / "summary.json").read_text())["engine"] == "core"
    capsys.readouterr()
    assert main(["run", "drop_2p6", "--engine", "core", "--fmu", "x.fmu", "--out", str(tmp_path)]) == 2
    assert "--fmu 'x.fmu' is for --engine fmu" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["run", "drop_2p6", "--engine", "jit"])
    assert exit_.value.code == 2 and "invalid choice: 'jit'" in capsys.readouterr().err


def test_operators_shared_between_units_change_no_bit():
    """droopstop.shared: the blades of a case and the cases on one worker share their operators;
    a case's numbers must not depend on what ran before it in the process."""
    import dataclasses

    import droopstop.shared as shared

    sc = load_scenario(ROOT / "scenarios" / "h46_engage_deck.toml")
    other = dataclasses.replace(sc, airwake=dataclasses.replace(sc.airwake, speed=25.0, azimuth_deg=90.0))
    try:
        shared.ENABLED = False
        alone = _run(sc, Coupling(None, "core"), 6.0)
        shared.ENABLED = True
        shared.clear()
        _run(other, Coupling(None, "core"), 6.0)  # fills the store with another wind's run first
        after = _run(sc, Coupling(None, "core"), 6.0)
        hits = sum(s.hits for s in shared._STORES.values())
    finally:
        shared.ENABLED = True
        shared.clear()
    assert hits > 50  # the store served this run (70 lookups with the kernel of issue 15)
    for blade in alone.blades:
        for col in alone.blades[blade].dtype.names:
            assert np.array_equal(alone.blades[blade][col], after.blades[blade][col]), (blade, col)


def test_one_blas_thread_inside_single_nested_or_not_and_the_setting_restored():
    """droopstop.threads.single: one BLAS thread inside, also after an inner single() closed and
    after an exception; the caller's setting afterwards."""
    threadpoolctl = pytest.importorskip("threadpoolctl")

    from droopstop.threads import single

    def blas():
        return sorted({i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"})

    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        outside = blas()
        with single():
            assert blas() == [1]
            with single():
                assert blas() == [1]
            assert blas() == [1]  # the inner one did not restore the outer's setting
        assert blas() == outside
        with pytest.raises(ValueError), single():
            raise ValueError("inside")
        assert blas() == outside
        with single():
            assert blas() == [1]  # still works after an exception
