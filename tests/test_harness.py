"""The scenario harness: sources, scenario validation, the CLI, the FMPy coupling of several blades,
tunnel strikes, reproducibility and atomic results (tier 4 where the FMU runs)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.results import atomic_write, in_sector, tunnel_strikes
from harness.scenario import ScenarioError, load_scenario
from harness.sources import H46_SHAPE, Airwake, AirwakeTerm, RpmSource, SourceError, wind_components

from conftest import ROOT, run_job

SCEN = ROOT / "scenarios"
TESTS_SCEN = Path(__file__).resolve().parent / "scenarios"


# ---------------------------------------------------------------------------- sources
def test_h46_engagement_shape_follows_the_thesis_description():
    rpm = RpmSource("h46_engage", 27.646)
    assert rpm.fraction(10.0) == pytest.approx(0.10, rel=1e-12)  # "under 10 %NR for about 10 s"
    assert rpm.fraction(15.0) == pytest.approx(H46_SHAPE["final_fraction"])  # 28 %NR at 15 s
    assert rpm.fraction(0.0) == 0.0 and all(rpm.fraction(t) < 0.1 for t in np.linspace(0, 9.99, 50))
    down = RpmSource("h46_disengage", 27.646)
    for t in (0.0, 3.0, 11.0, 15.0):
        assert down.fraction(t) == pytest.approx(rpm.fraction(15.0 - t))
    assert rpm(15.0) == pytest.approx(0.28 * 27.646)


def test_rpm_ramp_table_and_errors(tmp_path):
    ramp = RpmSource("ramp", 10.0, start=0.1, end=0.3, t0=1.0, t1=3.0)
    assert [ramp.fraction(t) for t in (0.0, 2.0, 5.0)] == pytest.approx([0.1, 0.2, 0.3])
    table = RpmSource("table", 10.0, times=[0, 1, 2], fractions=[0, 0.5, 0.2])
    assert table.fraction(1.5) == pytest.approx(0.35) and table.fraction(9.0) == pytest.approx(0.2)
    (tmp_path / "rpm.csv").write_text("time,fraction\n0,0\n2,0.4\n")
    assert RpmSource.from_csv(tmp_path / "rpm.csv", 10.0)(1.0) == pytest.approx(2.0)
    with pytest.raises(SourceError, match="times must increase strictly: 2.0 then 1.0 at row 2"):
        RpmSource("table", 10.0, times=[0, 2, 1], fractions=[0, 0, 0])
    with pytest.raises(SourceError, match="cannot read table"):
        RpmSource.from_csv(tmp_path / "missing.csv", 10.0)


def test_wind_components_and_airwake_terms(tmp_path):
    assert wind_components(10.0, 0.0) == pytest.approx((10.0, 0.0))  # from the bow: air moves aft (+x)
    assert wind_components(10.0, 90.0) == pytest.approx((0.0, -10.0))  # from starboard: air moves to port
    r = np.array([1.0, 2.0])
    uniform = Airwake(10.0, 0.0, [AirwakeTerm("uniform", -0.1)])
    assert uniform.vertical(0.0, r, 0.3) == pytest.approx([-1.0, -1.0])
    # the windward half of a headwind is forward of the hub (x < 0): psi = 180 deg
    half = Airwake(10.0, 0.0, [AirwakeTerm("half_disk", 0.2)])
    assert half.vertical(0.0, r, math.pi) == pytest.approx([2.0, 2.0])
    assert half.vertical(0.0, r, 0.0) == pytest.approx([0.0, 0.0])
    grad = Airwake(10.0, 0.0, [AirwakeTerm("gradient", 0.1)])
    assert grad.vertical(0.0, r, 0.0, radius=2.0) == pytest.approx([0.5, 1.0])  # downwind (aft) positive
    gust = Airwake(10.0, 0.0, [AirwakeTerm("gust", -0.4, t0=1.0, duration=2.0)])
    assert gust.vertical(2.0, r, 0.0) == pytest.approx([-4.0, -4.0])  # the peak, mid-gust
    assert gust.vertical(0.5, r, 0.0) == pytest.approx([0.0, 0.0])
    both = Airwake(10.0, 0.0, [AirwakeTerm("uniform", -0.1), AirwakeTerm("gust", -0.4, t0=1.0, duration=2.0)])
    assert both.vertical(2.0, r, 0.0) == pytest.approx([-5.0, -5.0])  # the sources compose
    (tmp_path / "g.csv").write_text("r,0,180,360\n0,0,0,0\n4,1,3,1\n")
    table = Airwake(10.0, 0.0, [AirwakeTerm.table_from_csv(tmp_path / "g.csv", 0.5)])
    assert table.vertical(0.0, np.array([2.0]), math.radians(90.0)) == pytest.approx([5.0])  # 0.5 x 10 x 1.0
    with pytest.raises(SourceError, match="off its grid"):
        table.vertical(0.0, np.array([5.0]), 0.0)


def test_the_airwake_in_python_floats_is_the_numpy_sum_to_the_bit():
    """Airwake.vertical sums the uniform, gust, half-disk and gradient terms in Python floats
    (_vertical_floats); its numpy form (_vertical_arrays, which also takes tables and turbulence)
    gives the same bits, for every order and mix of those terms, at random times, azimuths, hubs
    and stations, integer ratios included; a term of another kind takes the numpy form."""
    rng = np.random.default_rng(7)
    kinds = ["uniform", "gust", "half_disk", "gradient"]
    n_float = 0
    for trial in range(400):
        terms = []
        for _ in range(int(rng.integers(1, 5))):
            kind = kinds[int(rng.integers(len(kinds)))]
            ratio = float(rng.normal(0, 0.3)) if trial % 7 else int(rng.integers(-2, 3))
            terms.append(AirwakeTerm(kind, ratio, t0=float(rng.uniform(0, 5)), duration=float(rng.uniform(0.5, 4))))
        wake = Airwake(float(rng.uniform(0.1, 30)), float(rng.uniform(-360, 360)), terms)
        r = np.sort(rng.uniform(0.5, 8.0, int(rng.integers(1, 20))))
        hub = (float(rng.normal(0, 10)), float(rng.normal(0, 10)))
        for _ in range(5):
            t, psi = float(rng.uniform(0, 8)), float(rng.uniform(-10, 30))
            if trial % 11 == 0:  # an azimuth on the half-disk's edge, where along is at the round-off of 0
                psi = math.radians(90.0 - wake.azimuth_deg)
            got = wake.vertical(t, r, psi, hub, 4.5)
            want = wake._vertical_arrays(t, r, psi, hub, 4.5)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes(), (terms, t, psi)
            n_float += 1
    assert n_float == 2000
    # a term of another kind: the numpy form, whole
    mixed = Airwake(10.0, 30.0, [AirwakeTerm("uniform", -0.1), AirwakeTerm("turbulence", 0.0)])
    r = np.array([1.0, 2.0])
    assert mixed.vertical(1.0, r, 0.3).tobytes() == mixed._vertical_arrays(1.0, r, 0.3, (0.0, 0.0), 1.0).tobytes()


def test_tunnel_sector_and_strikes():
    assert list(in_sector(np.radians([0, 10, 180, 350]), (-30, 30))) == [True, True, False, True]
    t = np.linspace(0, 1, 11)
    tip = np.array([-0.1, -0.1, -0.3, -0.35, -0.1, -0.1, -0.4, -0.1, -0.1, -0.1, -0.1])
    psi = np.radians([180, 180, 180, 180, 180, 0, 0, 180, 180, 180, 180])  # the second dip is outside
    s = tunnel_strikes(t, tip, psi, (150, 210), 0.25)
    assert len(s["strikes"]) == 1 and s["strikes"][0]["depth_m"] == pytest.approx(0.10)
    assert s["strikes"][0]["time_s"] == pytest.approx(0.3) and s["min_clearance_m"] == pytest.approx(-0.10)


# ---------------------------------------------------------------------------- scenario validation
GOOD = """
[scenario]
name = "x"
kind = "engage"
[parameters]
"blade.preset" = "h46_blade"
[run]
stop_time = 1.0
step = 0.005
[rpm]
kind = "ramp"
end = 0.1
t1 = 1.0
"""

BAD = [
    ("unknown table", GOOD + "[wheels]\nn = 1\n", r"\[wheels\] = .* is unknown; allowed: the tables"),
    (
        "unknown key",
        GOOD.replace("step = 0.005", "step = 0.005\nstepp = 1"),
        r"run.stepp = 1 is unknown; allowed: the keys",
    ),
    ("wrong type", GOOD.replace("stop_time = 1.0", 'stop_time = "long"'), r"run.stop_time = 'long' has the wrong type"),
    ("negative time", GOOD.replace("stop_time = 1.0", "stop_time = -1.0"), r"run.stop_time = -1.0 is out of range"),
    ("NaN", GOOD.replace("stop_time = 1.0", "stop_time = nan"), r"run.stop_time = nan must be finite"),
    (
        "step above stop",
        GOOD.replace("step = 0.005", "step = 0.8").replace("stop_time = 1.0", "stop_time = 0.5"),
        r"run.step = 0.8 is not allowed; allowed: at most run.stop_time",
    ),
    ("unknown preset", GOOD.replace('"h46_blade"', '"x46"'), r"blade.preset = 'x46' is not allowed"),
    (
        "unknown method",
        GOOD.replace('"h46_blade"', '"h46_blade"\n"solver.method" = "rk4"'),
        r"solver.method = 'rk4' is not allowed",
    ),
    (
        "unknown parameter",
        GOOD.replace('"blade.preset" = "h46_blade"', '"blade.colour" = 1'),
        r"parameters.blade.colour = 1 is unknown; allowed: FMU parameters",
    ),
    (
        "degrees of a length",
        GOOD + '[parameters_deg]\n"aero.chord" = 1.0\n',
        r"parameters_deg.aero.chord .* is not an angle",
    ),
    ("missing name", GOOD.replace('name = "x"', ""), r"scenario.name = None is missing"),
    ("bad kind", GOOD.replace('kind = "engage"', 'kind = "hover"'), r"scenario.kind = 'hover' is not allowed"),
    (
        "ramp backwards",
        GOOD.replace("t1 = 1.0", "t1 = 0.0"),
        r"rpm.t1 = 0.0 is not allowed; allowed: a time after rpm.t0",
    ),
    (
        "non-monotonic table",
        GOOD.replace(
            'kind = "ramp"\nend = 0.1\nt1 = 1.0', 'kind = "table"\ntimes = [0, 2, 1]\nfractions = [0, 0.1, 0.2]'
        ),
        r"\[rpm\]: rpm table times must increase strictly",
    ),
    (
        "missing table file",
        GOOD.replace('kind = "ramp"\nend = 0.1\nt1 = 1.0', 'kind = "table"\nfile = "nope.csv"'),
        r"cannot read table",
    ),
    ("airwake kind", GOOD + '[[airwake]]\nkind = "tornado"\n', r"airwake\[0\].kind = 'tornado' is not allowed"),
    ("airwake table file", GOOD + '[[airwake]]\nkind = "table"\n', r"airwake\[0\].file = None is missing"),
    (
        "wind too strong",
        GOOD + "[wind]\nspeed_kt = 500\n",
        r"wind.speed_kt = 500 is out of range; allowed: a number in \[0, 150\]",
    ),
    ("unknown rotor", GOOD + '[rotor]\nrotors = ["middle"]\n', r"rotor.rotors = \['middle'\] is not allowed"),
    ("bad TOML", GOOD + "[run\n", r"not valid TOML"),
    (
        "cross-parameter",
        GOOD.replace(
            '"h46_blade"',
            '"h46_blade"\n"flapStop.enabled" = true\n"stops.presetAngles" = false\n"flapStop.angle" = 0.01\n'
            '"init.hingeAngle" = 0.02',
        ),
        r"\[parameters\]: .*lower init.hingeAngle or raise flapStop.angle",
    ),
    ("compare in engage", GOOD + '[compare]\nmethods = ["exact"]\n', r"a \[compare\] table only in kind = 'compare'"),
    ("bad name", GOOD.replace('name = "x"', 'name = "../x"'), r"scenario.name = '../x' is not allowed"),
]


@pytest.mark.parametrize("label, text, pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_name_the_key_the_value_and_what_is_allowed(tmp_path, capsys, label, text, pattern):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=pattern):
        load_scenario(path)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "bad scenario" in err and str(path) in err
    assert not (tmp_path / "out").exists()  # nothing run, nothing written


def test_at_least_15_bad_scenario_kinds():
    assert len(BAD) >= 15


def test_every_shipped_scenario_is_valid():
    names = sorted(p.stem for p in SCEN.glob("*.toml"))
    assert {
        "drop_2p6",
        "drop_4p0",
        "drop_5p2",
        "drop_7p6",
        "drop_9p7",
        "h46_engage",
        "h46_disengage",
        "compare_methods_5p2",
    } <= set(names)
    from harness.envelope import load_envelope

    for p in SCEN.glob("*.toml"):
        sc = load_envelope(p) if 'kind = "envelope"' in p.read_text() else load_scenario(p)
        assert sc.name == p.stem


def test_cli_list_show_and_bad_flags(capsys, tmp_path):
    assert main(["list"]) == 0
    assert "h46_engage" in capsys.readouterr().out
    assert main(["show", "h46_engage"]) == 0
    out = capsys.readouterr().out
    assert "rotor_speed_at_end_percent_NR" in out and "28" in out
    assert main(["list", "--dir", str(tmp_path / "nope")]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["run"])
    assert exc.value.code == 2
    assert main(["run", "drop_2p6", "--fmu", str(tmp_path / "missing.fmu"), "--no-progress"]) == 2


# ---------------------------------------------------------------------------- through the FMU
pytestmark_fmu = pytest.mark.fmu


def _run(fmu_path, scenario, out, **kw):
    return run_job("scenario", fmu=str(fmu_path), scenario=str(scenario), out=str(out), **kw)


@pytest.mark.fmu
def test_drop_scenario_through_the_fmu_reproduces_the_library_peaks(fmu_path, tmp_path):
    from droopstop.drop import simulate_drop
    from droopstop.presets import model_blade
    from droopstop.units import DEG

    r = _run(fmu_path, SCEN / "drop_2p6.toml", tmp_path)
    assert r["rc"] == 0, r
    s = json.loads((tmp_path / "drop_2p6" / "summary.json").read_text())
    lib = simulate_drop(model_blade(), 2.6 * DEG, "swap_on", 4, "modal", t_end=1.0, output_dt=1e-3).peaks()
    b = s["blades"]["blade1"]
    assert b["max_down_tip_over_L"] == pytest.approx(lib["max_down_tip_over_L"], rel=1e-9)
    assert b["max_strain_microstrain"] == pytest.approx([1e6 * x for x in lib["max_strain"]], rel=1e-9)
    assert b["first_rebound_deg"] == pytest.approx(lib["first_rebound_deg"], rel=1e-6)
    assert b["droop_stop_contacts"] == lib["n_contacts"]
    assert all(row["within_tolerance"] for row in b["thesis"]["rows"].values())
    from fmpy.util import read_csv

    ts = read_csv(str(tmp_path / "drop_2p6" / "timeseries.csv"))
    assert len(ts) == 1001 and "blade1.tip.deflection" in ts.dtype.names
    for png in ("hinge", "tip", "strain", "rpm_airwake"):
        assert (tmp_path / "drop_2p6" / f"{png}.png").stat().st_size > 1000


@pytest.mark.fmu
def test_strike_and_no_strike(fmu_path, tmp_path):
    r = _run(fmu_path, TESTS_SCEN / "strike.toml", tmp_path)
    assert r["rc"] == 0, r
    s = json.loads((tmp_path / "strike" / "summary.json").read_text())
    assert s["strike"] and s["strike_as_expected"] and s["min_tunnel_clearance_m"] < 0
    first = s["strikes"][0]
    assert first["blade"].startswith("blade") and first["depth_m"] > 0 and 0 < first["time_s"] <= 4.0
    r = _run(fmu_path, TESTS_SCEN / "calm.toml", tmp_path)
    assert r["rc"] == 0, r
    s = json.loads((tmp_path / "calm" / "summary.json").read_text())
    assert not s["strike"] and s["strike_as_expected"] and s["min_tunnel_clearance_m"] > 0


@pytest.mark.fmu
def test_engagement_is_byte_for_byte_reproducible(fmu_path, tmp_path):
    a = _run(fmu_path, SCEN / "h46_engage.toml", tmp_path / "a", stop_time=2.0)
    b = _run(fmu_path, SCEN / "h46_engage.toml", tmp_path / "b", stop_time=2.0)
    assert a["rc"] == b["rc"] == 0, (a, b)
    ca = (tmp_path / "a" / "h46_engage" / "timeseries.csv").read_bytes()
    assert ca == (tmp_path / "b" / "h46_engage" / "timeseries.csv").read_bytes() and len(ca) > 10000


@pytest.mark.fmu
def test_interleaved_blades_equal_each_blade_alone(fmu_path):
    r = run_job("blades_alone", fmu=str(fmu_path), scenario=str(SCEN / "h46_engage.toml"), stop_time=1.0)
    assert r["together"] == r["alone"] and len(r["together"]) == 3
    assert len({tuple(x) for x in r["together"]}) == 3  # three different blades


@pytest.mark.fmu
def test_a_failing_run_says_why_keeps_its_rows_and_exits_1(fmu_path, tmp_path):
    r = _run(fmu_path, TESTS_SCEN / "inputfail.toml", tmp_path)
    assert r["rc"] == 1
    assert "airwake.velocity" in r["stderr"] and "partial results written" in r["stderr"], r["stderr"]
    s = json.loads((tmp_path / "inputfail" / "summary.json").read_text())
    assert s["status"] == "failed" and s["partial"] and "airwake.velocity" in s["message"]
    ts = (tmp_path / "inputfail" / "timeseries.csv").read_text().splitlines()
    assert len(ts) > 10  # the rows before the failure are kept


def test_an_airwake_table_short_of_the_tip_is_refused_at_load(fmu_path, tmp_path):
    r = _run(fmu_path, TESTS_SCEN / "offgrid.toml", tmp_path)
    assert r["rc"] == 2, r["stderr"]
    assert "offgrid.csv" in r["stderr"] and "the aerodynamic stations need" in r["stderr"]
    assert not (tmp_path / "offgrid").exists()


def test_atomic_write_leaves_no_half_file(tmp_path):
    target = tmp_path / "out.csv"

    def crash(p):
        p.write_text("half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        atomic_write(target, crash)
    assert not target.exists() and list(tmp_path.iterdir()) == []
    atomic_write(target, lambda p: p.write_text("whole"))
    assert target.read_text() == "whole" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.fmu
def test_an_fmu_discard_ends_the_run_with_the_fmus_reason(fmu_path, tmp_path):
    r = _run(fmu_path, TESTS_SCEN / "discard.toml", tmp_path)
    assert r["rc"] == 1
    assert "solver.method = 'exact' has closed forms" in r["stderr"], r["stderr"]
    s = json.loads((tmp_path / "discard" / "summary.json").read_text())
    assert s["status"] == "failed" and s["partial"]


@pytest.mark.fmu
def test_tandem_rotors_in_a_cartesian_airwake_table(fmu_path, tmp_path):
    r = _run(fmu_path, TESTS_SCEN / "tandem.toml", tmp_path)
    assert r["rc"] == 0, r
    s = json.loads((tmp_path / "tandem" / "summary.json").read_text())
    assert sorted(s["blades"]) == ["aft1", "aft2", "fore1", "fore2"]
    from fmpy.util import read_csv

    ts = read_csv(str(tmp_path / "tandem" / "timeseries.csv"))
    # the grid's V_z / V falls from 0 ahead of the ship's midpoint to -2 behind it: the aft rotor
    # (hub at x = +5 m) sees more downwash than the forward one (x = -5 m)
    assert ts["aft1.airwake75"][1:].mean() < ts["fore1.airwake75"][1:].mean() < 0
