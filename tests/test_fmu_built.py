"""Tier 4: the built FMU in FMPy, libcosimpy and a C host (each FMU run in its own process)."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from misuse_cases import CASES, INSTANTIATE_CASES, RAW_CASES

from droopstop.cosim import OUTPUTS
from droopstop.drop import simulate_drop
from droopstop.presets import model_blade
from droopstop.units import DEG

from conftest import ROOT, TESTS, run_job

pytestmark = pytest.mark.fmu
VENV_BIN = Path(sys.executable).parent


def test_fmpy_validate_reports_no_problems(fmu_path):
    proc = subprocess.run([str(VENV_BIN / "fmpy"), "validate", str(fmu_path)], capture_output=True, text=True)
    assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr


def test_fmutool_check_passes(fmu_path):
    proc = subprocess.run(
        [str(VENV_BIN / "fmutool"), "-input", str(fmu_path), "-check"], capture_output=True, text=True
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "compliant with FMI-2.0" in out and "No semantic error" in out


def test_model_description_metadata(fmu_path):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    import tomllib

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert md.version == version and md.author and md.description
    assert float(md.defaultExperiment.stopTime) == 1.0 and float(md.defaultExperiment.stepSize) == 1e-3
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name
        if v.causality == "output":
            assert v.initial == "exact"
        if v.causality == "input":  # the ranges a host reads (issue 16), as FMPy parses them
            assert v.min is not None and v.max is not None and float(v.min) <= float(v.start) <= float(v.max), v.name
    units = {u.name for u in md.unitDefinitions}
    assert {"rad", "m", "m/s", "s", "N.m", "J", "1"} <= units
    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
    assert {"documentation/index.html", "documentation/README.md", "extra/DroopStopBlade_ref.csv"} <= names
    assert "resources/droopstop/cosim.py" in names and "resources/droopstopblade_fmi2_slave.py" in names
    assert not any("__pycache__" in n for n in names)


def test_build_is_deterministic_apart_from_timestamps(fmu_path, tmp_path):
    other = tmp_path / "again.fmu"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "build_fmu.py"), "-o", str(other)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    import re

    with zipfile.ZipFile(fmu_path) as a, zipfile.ZipFile(other) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist():
            x, y = a.read(name), b.read(name)
            if name == "modelDescription.xml":
                x, y = (re.sub(rb'generationDateAndTime="[^"]*"', b"", s) for s in (x, y))
            assert x == y, name
    repro = [tmp_path / f"r{k}.fmu" for k in (1, 2)]
    for r in repro:
        subprocess.run(
            [sys.executable, str(ROOT / "build_fmu.py"), "-o", str(r), "--reproducible"],
            check=True,
            capture_output=True,
        )
    assert repro[0].read_bytes() == repro[1].read_bytes()


def test_build_options_and_bad_flags(tmp_path):
    out = tmp_path / "nostate.fmu"
    subprocess.run(
        [sys.executable, str(ROOT / "build_fmu.py"), "-o", str(out), "--no-get-set-state", "--fixed-step"],
        check=True,
        capture_output=True,
    )
    from fmpy import read_model_description

    cs = read_model_description(str(out)).coSimulation
    assert not cs.canGetAndSetFMUstate and not cs.canSerializeFMUstate
    assert not cs.canHandleVariableCommunicationStepSize
    bad = subprocess.run(
        [sys.executable, str(ROOT / "build_fmu.py"), "-o", str(tmp_path / "x.zip")], capture_output=True, text=True
    )
    assert bad.returncode != 0 and "--output must end in .fmu, got" in bad.stderr


@pytest.fixture(scope="module")
def fmpy_default(fmu_path):
    return run_job("simulate", fmu=str(fmu_path))


@pytest.mark.cpu_sensitive
def test_fmpy_matches_the_library(fmpy_default):
    # FMPy (a child process) against the library (this process), one machine: the library chains
    # its internal steps across output times and the FMU restarts them per communication step,
    # measured 5e-13 relative apart; 1e-9 relative (and of each output's range) is the bound
    r = fmpy_default
    assert r["status"] == "finished", r["message"]
    s = {k: np.array(v) for k, v in r["series"].items()}
    lib = simulate_drop(model_blade(), 2.6 * DEG, "swap_on", 4, "modal", t_end=1.0, output_dt=1e-3)
    np.testing.assert_array_equal(s["time"], lib.t)
    for fmu_name, lib_name in (
        ("hinge.angle", "hinge_angle"),
        ("tip.deflection", "tip_deflection"),
        ("tip.velocity", "tip_velocity"),
        ("droopStop.moment", "stop_moment"),
    ):
        np.testing.assert_allclose(
            s[fmu_name], getattr(lib, lib_name), rtol=1e-9, atol=1e-9 * np.abs(getattr(lib, lib_name)).max()
        )
    for k in range(3):
        np.testing.assert_allclose(
            s[f"gauge[{k + 1}].strain"], lib.strain[:, k], rtol=1e-9, atol=1e-9 * np.abs(lib.strain).max()
        )
    np.testing.assert_array_equal(s["droopStop.contact"].astype(bool), lib.contact)
    assert int(s["droopStop.contacts"][-1]) == sum(1 for e in lib.events if e.kind == "contact")
    # contacts are logged through the FMI logger
    assert sum("droop-stop contact #" in m for _, _, m in r["log"]) == int(s["droopStop.contacts"][-1])


def _as_result(series) -> np.ndarray:
    """A structured array with FMI's types (Integer and Boolean outputs as integers: FMPy's band
    check interpolates them as steps, and Reals linearly)."""
    dtype = [("time", float)] + [(o.name, float if o.kind is float else np.int32) for o in OUTPUTS]
    arr = np.zeros(len(series["time"]), dtype=dtype)
    for name, _ in dtype:
        arr[name] = np.asarray(series[name], float)
    return arr


@pytest.mark.cpu_sensitive
def test_fmpy_matches_the_reference_csv(fmpy_default):
    """The shipped reference result, written on another machine: within REFERENCE_TOLERANCE of each
    output's range (see harness.fmu_run for the measured cross-CPU spread), never bit for bit."""
    from fmpy.util import read_csv, validate_result

    from harness.fmu_run import REFERENCE_TOLERANCE, compare_with_reference

    ref = _as_result(read_csv(str(ROOT / "fmu_src" / "DroopStopBlade_ref.csv")))
    res = _as_result(fmpy_default["series"])
    report = compare_with_reference(res, ref)
    assert report["problems"] == [], report["problems"]
    assert max(report["deviation"].values()) <= REFERENCE_TOLERANCE
    # FMPy's own check (the FMI cross-check band): no sample outside it
    assert validate_result(res, ref, stop_time=1.0) == 0


def test_the_reference_check_catches_a_real_change():
    """compare_with_reference must fail for a change of the physics smaller than any a user would
    call real: a 1e-6 relative change of the drop angle, and one contact flag flipped."""
    from fmpy.util import read_csv

    from droopstop.cosim import BladeCoSim
    from harness.fmu_run import compare_with_reference

    ref = _as_result(read_csv(str(ROOT / "fmu_src" / "DroopStopBlade_ref.csv")))
    core = BladeCoSim.create({"init.hingeAngle": 2.6 * DEG * (1 + 1e-6)})
    rows = [core.outputs.copy()]
    for k in range(1000):
        assert core.do_step(k * 1e-3, (k + 1) * 1e-3 - k * 1e-3)[0]
        rows.append(core.outputs.copy())
    series = {o.name: [r[o.name] for r in rows] for o in OUTPUTS}
    series["time"] = ref["time"]
    report = compare_with_reference(_as_result(series), ref)
    assert any("tip.deflection deviates" in p for p in report["problems"]), report
    flipped = ref.copy()
    flipped["droopStop.contact"][500] = 1 - flipped["droopStop.contact"][500]
    assert any("droopStop.contact" in p for p in compare_with_reference(ref, flipped)["problems"])
    assert compare_with_reference(ref, ref)["problems"] == []


def test_exact_method_is_bit_identical_to_the_library(fmu_path):
    r = run_job("simulate", fmu=str(fmu_path), start_values={"solver.method": "exact"}, stop_time=0.3)
    lib = simulate_drop(model_blade(), 2.6 * DEG, "exact", 4, "modal", t_end=0.3, output_dt=1e-3)
    s = r["series"]
    assert np.array_equal(np.array(s["tip.deflection"]), lib.tip_deflection)
    assert np.array_equal(np.array(s["hinge.angle"]), lib.hinge_angle)
    assert np.array_equal(np.array(s["gauge[1].strain"]), lib.strain[:, 0])


def test_outputs_do_not_depend_on_the_communication_step(fmu_path):
    coarse = run_job(
        "simulate", fmu=str(fmu_path), start_values={"solver.method": "exact"}, stop_time=0.3, output_interval=5e-3
    )
    fine = run_job(
        "simulate", fmu=str(fmu_path), start_values={"solver.method": "exact"}, stop_time=0.3, output_interval=1e-3
    )
    c, f = (np.array(x["series"]["tip.deflection"]) for x in (coarse, fine))
    np.testing.assert_allclose(c, f[::5], rtol=1e-12, atol=1e-15)
    # Newmark methods: the same to the method's own error (the rule step is re-divided per interval)
    a = run_job("simulate", fmu=str(fmu_path), stop_time=0.3, output_interval=5e-3)
    b = run_job("simulate", fmu=str(fmu_path), stop_time=0.3, output_interval=1e-3)
    x, y = (np.array(r["series"]["tip.deflection"]) for r in (a, b))
    assert np.abs(x - y[::5]).max() < 1e-3 * np.abs(y).max()


def test_harness_detects_a_shortened_result(fmu_path):
    # 2 s steps of the exact method are fine (its limit is ~245 s per step); 100 s steps of swap_on
    # exceed its work limit (~75 s): the first step is discarded and FMPy stops early, silently
    ok = run_job(
        "simulate", fmu=str(fmu_path), start_values={"solver.method": "exact"}, stop_time=4.0, output_interval=2.0
    )
    assert ok["status"] == "finished", ok["message"]
    r = run_job("simulate", fmu=str(fmu_path), stop_time=200.0, output_interval=100.0)
    assert r["status"] == "failed"
    assert "before the stop time" in r["message"] and "allowed in one call" in r["message"], r["message"]
    assert r["series"]["time"][-1] == 0.0


def test_harness_reports_refused_parameters(fmu_path):
    r = run_job("simulate", fmu=str(fmu_path), start_values={"blade.nElements": 2})
    assert r["status"] == "failed"
    assert "fmi2ExitInitializationMode" in r["message"] and "blade.nElements = 2 is out of range" in r["message"]


def test_get_set_and_serialised_state_are_bit_identical(fmu_path):
    r = run_job("states", fmu=str(fmu_path))
    assert r["same_after_restore"] and r["same_after_deserialize"]
    assert r["unchanged_after_corrupt"] and r["corrupt_status"] == 3  # fmi2Error
    assert any("checksum mismatch" in m for m in r["corrupt_logs"])
    assert r["ref"]["droopStop.contacts"] >= 2  # the saved window spans contacts


def test_the_guard_answers_output_gets_from_the_models_copy(fmu_path):
    """After each step the guard answers gets of outputs only from the copy the model handed it
    (no crossing into Python), with Python's own values; a restored state and a discarded step
    invalidate it, and their outputs are the restored ones."""
    r = run_job("output_copy", fmu=str(fmu_path), start_values={"init.hingeAngle": 9.7 * DEG})
    assert r["same_each_step"]
    assert r["restored"] and r["after_restore_python"]
    assert r["discard_status"] == 2 and r["after_discard"]


def test_three_instances_stepping_alternately_are_independent(fmu_path):
    r = run_job("instances", fmu=str(fmu_path), angles=[2.6 * DEG, 5.2 * DEG, 9.7 * DEG])
    assert r["together"] == r["alone"]
    tips = [o["tip.deflection"] for o in r["together"]]
    assert len(set(tips)) == 3


@pytest.fixture(scope="module")
def misuse(fmu_path):
    return {c["name"]: c for c in run_job("misuse", fmu=str(fmu_path), tests_dir=str(TESTS))["cases"]}


def test_at_least_40_kinds_of_misuse(misuse):
    kinds = len(misuse) + len(INSTANTIATE_CASES) + len(RAW_CASES)
    assert kinds >= 40, kinds


BUILT = [c for c in CASES if c.built]


@pytest.mark.parametrize("case", BUILT, ids=[c.name for c in BUILT])
def test_misuse_through_the_built_fmu(misuse, case):
    """The guard's statuses, the logged reason, no call longer than 5 s, and the instance goes on."""
    r = misuse[case.name]
    msgs = [m for st, _, m in r["logs"] if st >= 1]
    assert any(case.expected("fmu") in m for m in msgs), msgs
    assert tuple(r["statuses"]) == case.statuses(), (r["statuses"], msgs)
    assert max(r["seconds"]) < 5.0, r["seconds"]
    # no message reaches the host without a category, and no message is left in printf form
    assert all(cat for _, cat, _ in r["logs"]), r["logs"]
    assert not any("%%" in m for _, _, m in r["logs"])
    if case.usable:
        assert r["usable"], msgs


def test_the_readme_misuse_table_is_what_the_fmu_does(misuse):
    """fmu_src/README.md's table (benchmarks/report_misuse.py) lists every case with its statuses."""
    text = (ROOT / "fmu_src" / "README.md").read_text()
    rows = text.split("<!-- misuse-table -->", 1)[1].split("<!-- /misuse-table -->", 1)[0].strip().splitlines()[2:]
    table = {r.split(" | ")[0].lstrip("| "): r.split(" | ")[2] for r in rows}
    for case in BUILT:
        assert table.get(case.name) == ", ".join(misuse[case.name]["statuses"]), (
            f"{case.name}: README says {table.get(case.name)!r}; run benchmarks/report_misuse.py"
        )
    for name, _, _ in INSTANTIATE_CASES:
        assert table.get(name) == "NULL", name
    for name, _ in RAW_CASES:
        assert name in table, name


@pytest.mark.parametrize("name, kw, message", INSTANTIATE_CASES, ids=[c[0] for c in INSTANTIATE_CASES])
def test_bad_instantiate_returns_null_in_its_own_process(fmu_path, name, kw, message):
    r = run_job("instantiate_case", fmu=str(fmu_path), kw=kw, timeout=60)  # exit status 0: no crash
    assert r["refused"], r
    assert any(st == 3 and message in m for st, m in r["logs"]), r["logs"]
    assert r["good_instance_ok"]


@pytest.mark.parametrize("name, what", RAW_CASES, ids=[c[0] for c in RAW_CASES])
def test_raw_c_level_misuse_in_its_own_process(fmu_path, name, what):
    r = run_job("raw_case", fmu=str(fmu_path), what=what, timeout=60)  # exit status 0: no crash
    if what == "rfc8089":
        assert r["instantiated"] and r["status"] == "ok", r
        return
    assert all(s == "error" for s in r["statuses"]), r
    if what in ("null_values", "wrong_size"):
        assert r["after"] == "ok"  # the instance goes on
        assert any("NULL" in m or "differs from fmi2SerializedFMUstateSize" in m for _, m in r["logs"]), r["logs"]


#: Another host process on the same machine (libcosim's integer-nanosecond clock, the C host's
#: t = k h) against FMPy: the communication times differ in the last digit, which the impacts
#: amplify.  Measured with the Prescott, Sandybridge, Haswell and SkylakeX kernels (both hosts on
#: the same kernels): at most 3.2e-12 of an output's range (relative 2.7e-9 where a value is near
#: zero, which is why this is not a relative tolerance); 1e-10 of the range is 30x that.  Across
#: CPUs the same outputs differ by up to 5.7e-9 of the range, so this must never be compared with
#: a file written elsewhere.
CROSS_HOST = 1e-10


def _assert_same_signal(values, ref, name):
    values, ref = np.asarray(values, float), np.asarray(ref, float)
    scale = float(np.ptp(ref)) or 1.0
    dev = np.abs(values - ref).max() / scale
    assert dev <= CROSS_HOST, f"{name}: {dev:.3g} of its range {scale:.3g} apart (allowed {CROSS_HOST:g})"


@pytest.mark.cpu_sensitive
def test_libcosimpy_gives_the_same_outputs(fmu_path, fmpy_default):
    r = run_job("libcosim", fmu=str(fmu_path))
    assert r["ok"]
    s = fmpy_default["series"]
    for name in ("hinge.angle", "tip.deflection", "gauge[1].strain"):
        ts = r["series"][name]
        assert len(ts["t"]) == 1000
        np.testing.assert_allclose(ts["t"], np.array(s["time"][1 : len(ts["t"]) + 1]), rtol=1e-12)
        _assert_same_signal(ts["v"], s[name][1 : len(ts["v"]) + 1], name)
        assert abs(r["final"][name] - s[name][-1]) <= CROSS_HOST * float(np.ptp(s[name]))
    assert r["contacts"] == s["droopStop.contacts"][-1]


def _libpython() -> str:
    libdir = sysconfig.get_config_var("LIBDIR")
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(libdir) / name
    assert path.exists(), path
    return str(path)


@pytest.mark.cpu_sensitive
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_host_runs_the_drop(fmu_path, tmp_path, fmpy_default):
    import fmpy
    from fmpy import extract, read_model_description

    headers = Path(fmpy.__file__).parent / "c-code"
    exe = tmp_path / "host"
    subprocess.run(
        ["gcc", "-O1", "-Wall", "-Werror", "-o", str(exe), str(TESTS / "c_host" / "host.c"), f"-I{headers}", "-ldl"],
        check=True,
        capture_output=True,
    )
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = extract(str(fmu_path), str(tmp_path / "fmu"))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME", "PYTHONPATH")}
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["LD_PRELOAD"] = _libpython()
    args = [
        str(exe),
        str(Path(folder).resolve()),
        md.guid,
        "1000",
        "0.001",
        str(vr["init.hingeAngle"]),
        repr(2.6 * DEG),
        str(vr["hinge.angle"]),
        str(vr["tip.deflection"]),
        str(vr["droopStop.contacts"]),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("t=")]
    assert len(lines) == 10
    s = fmpy_default["series"]
    for line in lines:
        f = dict(kv.split("=") for kv in line.split())
        k = int(round(float(f["t"]) / 1e-3))
        for key, name in (("hinge", "hinge.angle"), ("tip", "tip.deflection")):
            assert abs(float(f[key]) - s[name][k]) <= CROSS_HOST * float(np.ptp(s[name])), (line, s[name][k])
    assert int(f["contacts"]) == s["droopStop.contacts"][-1]


def test_twenty_runs_without_an_abort(fmu_path):
    """pythonfmu processes have been seen to abort at exit; every run here must exit 0 with one result."""
    results = [run_job("smoke", fmu=str(fmu_path)) for _ in range(20)]
    assert all(r["status"] == "finished" and r["states_ok"] and r["libcosim_ok"] for r in results)
    assert len({(r["n"], r["tip_min"], r["libcosim_tip"]) for r in results}) == 1


def test_exit_fix_finds_fmu_libraries_even_when_deleted():
    from harness.fmu_run import fmu_libraries_in_maps

    lines = [
        "7f00-7f10 r-xp 00000000 08:01 123 /tmp/libcosim_1/guid/binaries/linux64/DroopStopBlade.so (deleted)\n",
        "7f10-7f20 r-xp 00000000 08:01 124 /tmp/fmpy x/binaries/linux64/DroopStopBlade.so\n",
        "7f20-7f30 r-xp 00000000 08:01 125 /usr/lib/libc.so.6\n",
        "7f30-7f40 rw-p 00000000 00:00 0 [heap]\n",
        "7f40-7f50 r-xp 00000000 08:01 126 /tmp/fmpy x/binaries/linux64/DroopStopBlade_pythonfmu.so\n",
        "7f50-7f60 r-xp 00000000 08:01 127 /tmp/fmpy y/binaries/linux64/DroopStopBlade_pythonfmu.so\n",
    ]
    # the guard where it is loaded (it forwards to pythonfmu once), pythonfmu's binary where the
    # host has unloaded the guard already
    assert fmu_libraries_in_maps(lines) == [
        "/tmp/libcosim_1/guid/binaries/linux64/DroopStopBlade.so",
        "/tmp/fmpy x/binaries/linux64/DroopStopBlade.so",
        "/tmp/fmpy y/binaries/linux64/DroopStopBlade_pythonfmu.so",
    ]


# ---------------------------------------------------------------------------- rotation and airwake inputs
def _engagement_inputs(t_end=3.0, dt=5e-3):
    from droopstop.presets import rotor_defaults

    nr = rotor_defaults("h46_blade")["nominal_speed"]
    t = np.arange(int(round(t_end / dt)) + 1) * dt
    return {
        "time": t.tolist(),
        "rotor.speed": (0.25 * nr * t / t_end).tolist(),
        "wind.u": [20.6] * len(t),  # 40 kt headwind
        "blade.pitch": [math.radians(3.0)] * len(t),
        "airwake.velocity[3]": (-2.0 * np.sin(np.pi * t / t_end)).tolist(),
    }


ENGAGE = {
    "blade.preset": "h46_blade",
    "init.mode": "rest",
    "droopStop.angle": math.radians(-1.25),
    "flapStop.enabled": True,
    "flapStop.angle": math.radians(1.5),
    "aero.enabled": True,
    "solver.nModes": 8,
}


def test_fmpy_engagement_with_ramped_rotor_speed_and_wind_sails_and_matches_the_library(fmu_path):
    """FMPy drives rotor.speed (a ramp), wind.u and an airwake station through simulate_fmu(input=);
    the blade sails off the stop; the co-simulation core stepped by hand with the same inputs gives
    bit-identical outputs (same machine, same code)."""
    from droopstop.cosim import BladeCoSim

    inputs = _engagement_inputs()
    r = run_job("simulate", fmu=str(fmu_path), start_values=ENGAGE, stop_time=3.0, output_interval=5e-3, input=inputs)
    assert r["status"] == "finished", r["message"]
    s = {k: np.array(v) for k, v in r["series"].items()}
    assert s["rotor.azimuth"].max() > 1.0 and s["hinge.angle"].max() > math.radians(-1.0)  # turning, sailing
    core = BladeCoSim.create(ENGAGE)
    t = np.array(inputs["time"])
    names = [n for n in inputs if n != "time"]
    rows = [core.outputs.copy()]
    for k in range(len(t) - 1):
        core.set_inputs({n: inputs[n][k] for n in names})
        ok, msg = core.do_step(t[k], t[k + 1] - t[k])
        assert ok, msg
        rows.append(core.outputs.copy())
    for name in ("hinge.angle", "tip.deflection", "rotor.azimuth", "blade.rootMoment", "energy.externalWork"):
        assert np.array_equal(s[name], np.array([row[name] for row in rows])), name


def test_bad_inputs_are_logged_and_discarded_through_fmpy(fmu_path):
    inputs = _engagement_inputs(0.1)
    inputs["rotor.speed"] = [float("nan")] * len(inputs["time"])
    r = run_job("simulate", fmu=str(fmu_path), start_values=ENGAGE, stop_time=0.1, output_interval=5e-3, input=inputs)
    assert r["status"] == "failed"
    assert "input rotor.speed = nan rad/s is out of range; allowed [0, 1000] rad/s" in r["message"], r["message"]
