"""What a user hands the harness (issue 16): files and flags that must give exit 2 with a message
naming the file or the flag, never a traceback, and leave nothing behind that blocks the next run."""

from __future__ import annotations

import time
import zipfile

import pytest

from harness.cli import main

GOOD = """[scenario]
name = "mine"
kind = "drop"

[parameters_deg]
"init.hingeAngle" = 2.6

[run]
stop_time = 0.01
step = 0.001
"""


def _run(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "content, expect",
    [
        (bytes(range(256)) * 4, "is not UTF-8 text"),
        ("\ufeff" + GOOD, None),  # UTF-8 with a byte-order mark is still not TOML: a TOML error, named
        (GOOD.encode("utf-16"), "UTF-16 byte-order mark"),
        (b"[scenario]\nname = " + b"[" * 400 + b"]" * 400 + b"\n", None),
        (GOOD.replace("stop_time = 0.01", "stop_time = " + "[" * 400 + "1.0" + "]" * 400).encode(), None),
        (b"[scenario]\nname = " + b"[" * 5000 + b"]" * 5000 + b"\n", "nest too deep"),
    ],
    ids=["binary", "utf8-bom", "utf16", "nested-400", "nested-number-400", "nested-5000"],
)
@pytest.mark.parametrize("command", ["run", "envelope"])
def test_unreadable_scenario_files_exit_2_naming_the_file(tmp_path, capsys, content, expect, command):
    path = tmp_path / "mine.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    code, err = _run(capsys, command, str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert code == 2, err
    assert str(path) in err and "Traceback" not in err
    if expect:
        assert expect in err, err


@pytest.mark.parametrize(
    "make, expect",
    [
        (lambda p: p.write_bytes(b"not a zip at all"), "an FMU is a zip archive"),
        (lambda p: zipfile.ZipFile(p, "w").writestr("readme.txt", "hello"), "no modelDescription.xml"),
        (lambda p: p.mkdir(), "does not exist (or is not a file)"),
    ],
    ids=["not-a-zip", "zip-without-model-description", "a-folder"],
)
def test_an_fmu_that_is_not_one_exits_2(tmp_path, capsys, make, expect):
    fmu = tmp_path / "some.fmu"
    make(fmu)
    for command in (["run", "drop_2p6"], ["envelope", "h46_envelope_demo"]):
        code, err = _run(capsys, *command, "--fmu", str(fmu), "--out", str(tmp_path / "out"), "--no-progress")
        assert code == 2 and expect in err and str(fmu) in err, err


@pytest.mark.parametrize("address", ["localhost:8786x", "tcp://", "tcp://host:0", "tcp://host:70000", "a b:1"])
def test_a_malformed_scheduler_address_exits_2_at_once(tmp_path, capsys, address):
    tic = time.perf_counter()
    code, err = _run(capsys, "envelope", "h46_envelope_demo", "--scheduler", address, "--out", str(tmp_path))
    assert code == 2 and repr(address) in err, err
    assert time.perf_counter() - tic < 2.0
    assert not (tmp_path / "h46_envelope_demo").exists()


def test_an_unreachable_scheduler_exits_2_within_15_s_and_blocks_no_later_run(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    tic = time.perf_counter()
    code, err = _run(capsys, "envelope", "h46_envelope_demo", "--scheduler", address, "--out", str(tmp_path))
    assert code == 2 and address in err and "cannot reach" in err, err
    assert time.perf_counter() - tic < 15.0
    assert not (tmp_path / "h46_envelope_demo" / "cases.csv").exists()


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_result_files_respect_the_umask(tmp_path, umask):
    import os

    from harness.results import atomic_write

    old = os.umask(umask)
    try:
        path = atomic_write(tmp_path / "summary.json", lambda p: p.write_text("{}"))
        with open(tmp_path / "plain.txt", "w") as fh:  # what any other file the user writes gets
            fh.write("x")
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == (0o666 & ~umask) == ((tmp_path / "plain.txt").stat().st_mode & 0o777)


# ---------------------------------------------------------------------------- airwake tables
def test_a_polar_table_wraps_in_azimuth(tmp_path):
    """A table over 0..345 deg serves 350 deg (between 345 and 360 = 0 deg), the same as the table
    that closes the circle with a 360 deg column; a span of 360 deg or more with other values is refused."""
    import math

    import numpy as np

    from harness.sources import Airwake, AirwakeTerm, SourceError

    az = list(range(0, 360, 15))
    rows = ["r," + ",".join(str(a) for a in az)]
    for r in (0.0, 10.0):
        rows.append(f"{r}," + ",".join(f"{math.cos(math.radians(a)):.12g}" for a in az))
    (tmp_path / "open.csv").write_text("\n".join(rows) + "\n")
    closed = [rows[0] + ",360"] + [row + "," + row.split(",")[1] for row in rows[1:]]
    (tmp_path / "closed.csv").write_text("\n".join(closed) + "\n")
    a = Airwake(10.0, 0.0, [AirwakeTerm.table_from_csv(tmp_path / "open.csv", 1.0)])
    b = Airwake(10.0, 0.0, [AirwakeTerm.table_from_csv(tmp_path / "closed.csv", 1.0)])
    for deg in (350.0, 352.5, -7.5, 717.0, 0.0, 100.0):
        va = a.vertical(0.0, np.array([5.0]), math.radians(deg))
        vb = b.vertical(0.0, np.array([5.0]), math.radians(deg))
        assert va == pytest.approx(vb, rel=1e-12)
    # halfway between 345 and 360: the mean of the two columns
    want = 10.0 * 0.5 * (math.cos(math.radians(345.0)) + 1.0)
    assert a.vertical(0.0, np.array([5.0]), math.radians(352.5)) == pytest.approx([want])
    bad = [rows[0] + ",360"] + [row + ",0.5" for row in rows[1:]]
    (tmp_path / "bad.csv").write_text("\n".join(bad) + "\n")
    with pytest.raises(SourceError, match="span less than 360 deg"):
        AirwakeTerm.table_from_csv(tmp_path / "bad.csv", 1.0)


SCEN = """[scenario]
name = "wake"
kind = "engage"

[parameters]
"blade.preset" = "h46_blade"
"init.mode" = "rest"
"aero.enabled" = true

[run]
stop_time = 0.02
step = 0.005

[rpm]
kind = "constant"
value = 0.1

[wind]
speed_kt = 30.0

[[airwake]]
kind = "table"
file = "wake.csv"
ratio = 1.0
grid = "{grid}"
"""


@pytest.mark.parametrize(
    "grid, table, expect",
    [
        ("polar", "r,0,180\n0,0,0\n3,1,1\n", "the aerodynamic stations need"),  # radii stop short of the tip
        ("polar", "psi,0,3,6\n0,0,0,0\n180,1,1,1\n", "is the table transposed"),
        ("cartesian", "x,-5,5\n-5,0,0\n5,1,1\n", "needs x ["),
    ],
    ids=["radii-short", "transposed", "cartesian-short"],
)
def test_an_airwake_table_that_misses_the_stations_exits_2_at_load(tmp_path, capsys, grid, table, expect):
    (tmp_path / "wake.csv").write_text(table)
    path = tmp_path / "wake.toml"
    path.write_text(SCEN.format(grid=grid))
    code, err = _run(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert code == 2, err
    assert expect in err and "wake.csv" in err and "airwake[0]" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused at load: nothing ran


@pytest.mark.parametrize(
    "content, expect",
    [
        (b"r,0,180\n\x80\xff,1,1\n", "is not UTF-8 text (byte 8"),  # found by tests/test_fuzz_files.py
        (b"r,0,180\n1,\x00,1\n8,1,1\n", "has a non-numeric entry"),
        ("\ufeffr,0,180\n0,0,0\n9,1,1\n".encode(), None),  # a UTF-8 byte-order mark is fine (Excel writes one)
    ],
    ids=["latin-1", "nul-byte", "utf-8-bom"],
)
def test_an_airwake_table_that_is_not_a_text_csv_exits_2_naming_it(tmp_path, capsys, content, expect):
    (tmp_path / "wake.csv").write_bytes(content)
    path = tmp_path / "wake.toml"
    path.write_text(SCEN.format(grid="polar"))
    code, err = _run(capsys, "show", str(path))
    if expect is None:
        assert code == 0, err
    else:
        assert code == 2 and expect in err and "wake.csv" in err, err


def test_show_resolves_an_envelope_and_run_points_to_the_envelope_command(capsys):
    code = main(["show", "h46_envelope_demo"])
    out = capsys.readouterr().out
    assert code == 0 and '"cases": 32' in out and '"engage": "h46_engage_deck"' in out
    code, err = _run(capsys, "run", "h46_envelope_demo", "--no-progress")
    assert code == 2 and "is an envelope scenario: run it with `droopstop envelope`" in err


# ---------------------------------------------------------------------------- unit slips
RPM = """[scenario]
name = "rpm"
kind = "engage"

[parameters]
"blade.preset" = "h46_blade"
"init.mode" = "rest"

[run]
stop_time = 0.02
step = 0.005

[rpm]
{rpm}
"""


@pytest.mark.parametrize(
    "rpm, expect",
    [
        ('kind = "table"\ntimes = [0, 1, 2, 3]\nfractions = [0, 10, 40, 74]', "rpm.fractions"),
        ('kind = "ramp"', "rpm.end = None is missing"),
        ('kind = "ramp"\nend = 0.3', "rpm.t1 = None is missing"),
        ('kind = "constant"', "rpm.value = None is missing"),
    ],
    ids=["table-in-percent", "ramp-without-fields", "ramp-without-t1", "constant-without-value"],
)
def test_incomplete_or_unbounded_rpm_sources_exit_2(tmp_path, capsys, rpm, expect):
    path = tmp_path / "rpm.toml"
    path.write_text(RPM.format(rpm=rpm))
    code, err = _run(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert code == 2 and expect in err and str(path) in err, err


@pytest.mark.parametrize("sector, ok", [([210, 150], False), ([150, 210], True), ([-30, 30], True), ([0, 400], False)])
def test_a_tunnel_sector_must_say_which_way_it_runs(tmp_path, capsys, sector, ok):
    path = tmp_path / "rpm.toml"
    path.write_text(RPM.format(rpm='kind = "constant"\nvalue = 0.0') + f"\n[tunnel]\nsector_deg = {sector}\n")
    from harness.scenario import ScenarioError, load_scenario

    if ok:
        load_scenario(path)
    else:
        with pytest.raises(ScenarioError, match=r"tunnel.sector_deg .*start < end <= start \+ 360"):
            load_scenario(path)


# ---------------------------------------------------------------------------- summaries
def _rows(tip_over_L=0.1, start_on_stop=True):
    import numpy as np

    names = ["time", "tip.deflection", "hinge.angle", "gauge[1].strain", "gauge[2].strain", "gauge[3].strain",
             "droopStop.contacts", "droopStop.lastContactTime", "rotor.azimuth", "flapStop.contact",
             "droopStop.contact"]
    t = np.linspace(0.0, 2.0, 201)
    arr = np.zeros(len(t), dtype=[(n, float) for n in names])
    arr["time"] = t
    arr["tip.deflection"] = -tip_over_L * 7.77 * np.sin(np.pi * t / 2.0)
    on = (t < 1.0) if start_on_stop else (t > 1.0)
    arr["droopStop.contact"] = on
    arr["droopStop.contacts"] = 0 if start_on_stop else (t > 1.0)
    arr["droopStop.lastContactTime"] = np.where(t > 1.0, 1.0, -1.0) if not start_on_stop else -1.0
    return arr


def test_an_engagement_summary_has_its_own_fields_and_a_drop_its_own():
    from harness.results import DROP_FIELDS, blade_summary

    eng = blade_summary(_rows(), 7.77, (150, 210), 0.18, -0.02, kind="engage")
    assert not any(k in eng for k in DROP_FIELDS)
    assert eng["droop_stop_releases"] == 1 and eng["first_release_s"] == pytest.approx(1.0, abs=0.011)
    drop = blade_summary(_rows(start_on_stop=False), 7.77, (150, 210), 0.18, 0.0, kind="drop")
    assert all(k in drop for k in DROP_FIELDS) and "droop_stop_releases" not in drop
    assert drop["first_contact_s"] == pytest.approx(1.0)


def test_results_beyond_the_checked_range_are_flagged():
    from harness.results import blade_summary

    ok = blade_summary(_rows(0.1), 7.77, (150, 210), 0.18, -0.02, kind="engage")
    big = blade_summary(_rows(0.35), 7.77, (150, 210), 0.18, -0.02, kind="engage")
    assert ok["validity"] == []
    assert len(big["validity"]) == 1 and "0.35 L" in big["validity"][0] and "section 4.1" in big["validity"][0]


@pytest.mark.parametrize("key, value", [("droopStop.angle", -1.25), ("flapStop.angle", 1.5), ("init.hingeAngle", 5.2)])
def test_an_angle_given_in_degrees_under_parameters_is_refused_with_a_hint(tmp_path, capsys, key, value):
    """-1.25 under [parameters] was taken as -1.25 rad (-71.6 deg) and the run exited 0 with the tip
    at -1.8 L; each angle parameter now has its physical range, and the message says what was meant."""
    path = tmp_path / "slip.toml"
    path.write_text(GOOD.replace('[parameters_deg]\n"init.hingeAngle" = 2.6', f'[parameters]\n"{key}" = {value}'))
    code, err = _run(capsys, "run", str(path), "--out", str(tmp_path / "out"), "--no-progress")
    assert code == 2, err
    assert f"{key} = {value}" in err and "did you mean [parameters_deg]?" in err and "is out of range" in err


def test_the_harness_modules_have_one_home_for_scenario_files():
    """envelope does not import cli (cli uses envelope: one direction); nothing imports scenario's
    private names; the name pattern, the TOML reading and the scenario lookup are written once (in
    harness.scenario)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "harness"
    env, cli = (root / "envelope.py").read_text(), (root / "cli.py").read_text()
    assert "from .cli" not in env and "import cli" not in env
    for text in (env, cli):
        assert not re.search(r"from \.scenario import[^\n]*\b_\w", text)
        assert "tomllib" not in text and "A-Za-z0-9][A-Za-z0-9_.-]" not in text
