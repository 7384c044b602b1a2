"""The FMU host example (examples/three_blades.py, issue 16): it runs against the built FMU, prints
the strike verdict, and its clearances are the harness's for the same engagement (tier 4)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "three_blades.py"

#: the example's engagement as a scenario file: the same rpm, wind, airwake, pitch and tunnel
SCENARIO = """[scenario]
name = "example"
kind = "engage"

[parameters]
"blade.preset" = "h46_blade"
"init.mode" = "rest"
"flapStop.enabled" = true
"aero.enabled" = true

[run]
stop_time = {stop}
step = 0.005

[rotor]
blades = 3
rotors = ["aft"]

[rpm]
kind = "h46_engage"
duration = 15.0

[wind]
speed_kt = {wind}
azimuth_deg = 0.0

[[airwake]]
kind = "uniform"
ratio = -0.05

[[airwake]]
kind = "gradient"
ratio = -0.10

[[airwake]]
kind = "gust"
ratio = -0.20
t0 = 8.0
duration = 3.0

[pitch]
collective_deg = 3.0

[tunnel]
clearance_over_L = 0.18
"""


def _example(fmu, wind, stop):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLE), "--fmu", str(fmu), "--wind-kt", str(wind), "--stop-time", str(stop)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


@pytest.mark.fmu
@pytest.mark.parametrize("wind, stop, strike", [(40.0, 15.0, False), (70.0, 12.0, True)])
def test_the_host_example_prints_the_harness_verdict(fmu_path, tmp_path, wind, stop, strike):
    from harness.runner import run_scenario
    from harness.scenario import load_scenario

    out = _example(fmu_path, wind, stop)
    verdict = "TUNNEL STRIKE" if strike else "no tunnel strike"
    assert f"verdict: {verdict} at {wind:g} kt" in out, out
    mine = {m[0]: float(m[1]) for m in re.findall(r"(blade\d): minimum tunnel clearance (-?[\d.]+) m", out)}
    assert len(mine) == 3, out

    path = tmp_path / "example.toml"
    path.write_text(SCENARIO.format(stop=stop, wind=wind))
    outcome = run_scenario(load_scenario(path), fmu_path, tmp_path / "out")
    assert outcome.summary["status"] == "finished"
    theirs = [s["min_tunnel_clearance_m"] for s in outcome.summary["blades"].values()]
    # the same FMU, inputs and order of operations: equal to the printed 6 decimals
    assert sorted(mine.values()) == pytest.approx(sorted(round(c, 6) for c in theirs), abs=1.5e-6)
    assert bool(outcome.summary["strike"]) is strike
