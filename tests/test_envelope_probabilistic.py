"""The probabilistic envelope (issue 17): N turbulence realisations per (speed, azimuth) cell, the
strike probability with its 95 % Wilson interval, the clearance distribution, the boundary at a
risk level; reproducible seeds, an exact resume per (cell, realisation), through the FMU on Dask."""

from __future__ import annotations

import csv
import dataclasses
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from harness.envelope import (
    CELL_COLUMNS,
    COLUMNS,
    TIMING,
    case_id,
    load_envelope,
    read_cases,
    realisation_seed,
    set_realisations,
    sweep,
    wilson,
)
from harness.scenario import ScenarioError

from conftest import ROOT

SCEN = ROOT / "tests" / "scenarios"
QUIET = dict(workers=0, progress=False, log=lambda *a: None, engine="core")


def physics(store):
    return {k: tuple(r[c] for c in COLUMNS if c not in TIMING) for k, r in read_cases(store).items()}


@pytest.fixture(scope="module")
def turb(tmp_path_factory):
    """env_turb: 4 speeds x 2 azimuths x 8 realisations through the core engine, serially."""
    out = tmp_path_factory.mktemp("turb")
    env = load_envelope(SCEN / "env_turb.toml")
    sweep(env, None, out, **QUIET)
    return env, out / "env_turb"


def test_the_wilson_interval():
    assert wilson(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    assert wilson(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert wilson(0, 0) == (0.0, 1.0)


def test_cells_report_probability_interval_clearances_and_the_boundary(turb):
    env, folder = turb
    rows = read_cases(folder / "cases.csv")
    assert len(rows) == 4 * 2 * 8 and all(r["status"] == "finished" for r in rows.values())
    # one row per realisation, with its seed: derived from the case, distinct
    seeds = {r["seed"] for r in rows.values()}
    assert len(seeds) == len(rows)
    r = rows[case_id("engage", 40.0, 0.0, 3)]
    assert int(r["seed"]) == realisation_seed(11, "engage", 40.0, 0.0, 3) and r["realisation"] == "3"
    cells = list(csv.DictReader(open(folder / "envelope.csv")))
    assert list(cells[0]) == list(CELL_COLUMNS) and len(cells) == 8
    by = {(float(c["speed_kt"]), float(c["azimuth_deg"])): c for c in cells}
    for c in cells:
        n, k = int(c["finished"]), int(c["strikes"])
        p, lo, hi = float(c["strike_probability"]), float(c["wilson95_low"]), float(c["wilson95_high"])
        assert n == 8 and p == k / n and lo <= p <= hi and (lo, hi) == pytest.approx(wilson(k, n))
        assert int(c["unsafe"]) == int(hi > 0.4)  # env_turb's risk level
        clear = [float(rows[case_id("engage", float(c["speed_kt"]), float(c["azimuth_deg"]), j)]["min_clearance_m"])
                 for j in range(8)]
        assert float(c["clearance_worst_m"]) == min(clear)
        assert float(c["clearance_mean_m"]) == pytest.approx(np.mean(clear))
        assert float(c["clearance_p5_m"]) == pytest.approx(np.percentile(clear, 5))
        assert (float(c["clearance_worst_m"]) < 0) == (k > 0)
    # 0 kt never strikes (the turbulence scales with the wind like every airwake term)
    assert all(int(by[(0.0, a)]["strikes"]) == 0 for a in (0.0, 180.0))
    # the strike probability does not fall as the wind rises, on average over the azimuths
    mean_p = [np.mean([float(by[(v, a)]["strike_probability"]) for a in (0.0, 180.0)]) for v in (0, 25, 40, 55)]
    assert all(b >= a for a, b in zip(mean_p, mean_p[1:])) and mean_p[-1] > 0, mean_p
    assert 0 < sum(int(c["unsafe"]) for c in cells) < len(cells)  # the boundary crosses the grid
    assert (folder / "envelope.png").stat().st_size > 10000


def test_a_probability_of_n_realisations_is_inside_the_wilson_interval_of_4n(tmp_path):
    env = load_envelope(SCEN / "env_turb.toml")
    env = dataclasses.replace(env, speeds_kt=[55.0], azimuths_deg=[0.0])
    for n in (5, 20):
        set_realisations(env, n, "test")
        sweep(env, None, tmp_path / f"n{n}", **QUIET)
    (small,), (large,) = (list(csv.DictReader(open(tmp_path / f"n{n}" / "env_turb" / "envelope.csv"))) for n in (5, 20))
    p5 = float(small["strike_probability"])
    assert float(large["wilson95_low"]) <= p5 <= float(large["wilson95_high"]), (small, large)
    assert 0 < int(large["strikes"]) < 20  # a cell where it is a probability, not a certainty


def test_zero_intensity_reproduces_the_deterministic_envelope_exactly(tmp_path):
    env = load_envelope(SCEN / "env_turb.toml")
    base = env.bases["engage"]
    calm = [dataclasses.replace(t, ratio=0.0) if t.kind == "turbulence" else t for t in base.airwake.terms]
    base = dataclasses.replace(base, airwake=dataclasses.replace(base.airwake, terms=calm))
    env = dataclasses.replace(env, bases={"engage": base}, speeds_kt=[25.0, 55.0])
    det = dataclasses.replace(env, realisations=1)
    set_realisations(env, 3, "test")
    sweep(det, None, tmp_path / "det", **QUIET)
    sweep(env, None, tmp_path / "prob", **QUIET)
    d = read_cases(tmp_path / "det" / "env_turb" / "cases.csv")
    p = read_cases(tmp_path / "prob" / "env_turb" / "cases.csv")
    for cell, row in d.items():
        for k in range(3):
            r = p[f"{cell}#r{k}"]
            assert (r["strike"], r["min_clearance_m"], r["max_down_tip_in_sector_m"]) == (
                row["strike"], row["min_clearance_m"], row["max_down_tip_in_sector_m"]
            )


def test_a_killed_probabilistic_sweep_on_two_workers_through_the_fmu_resumes_exactly(tmp_path, fmu_path, turb):
    """As issue 11's test: the client and the whole cluster killed mid-sweep, then --resume; no
    realisation is lost or counted twice, and every row equals the serial run's (the core engine's:
    the two engines give the same numbers)."""
    _, serial = turb
    args = ["envelope", str(SCEN / "env_turb.toml"), "--out", str(tmp_path), "--workers", "2", "--fmu", str(fmu_path),
            "--no-progress"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    run = dict(cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc = subprocess.Popen([sys.executable, "-m", "harness", *args], start_new_session=True, **run)
    store = tmp_path / "env_turb" / "cases.csv"
    deadline = time.time() + 240
    while time.time() < deadline and (not store.exists() or len(read_cases(store)) < 10):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    killed = read_cases(store)
    assert 10 <= len(killed) < 64, len(killed)
    p = subprocess.run([sys.executable, "-m", "harness", *args, "--resume"], timeout=300, text=True, **run)
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"{len(killed)} already done" in p.stdout
    ids = [ln.split(",")[0] for ln in store.read_text().splitlines()[1:] if ln]
    assert len(ids) == len(set(ids)) == 64
    assert physics(store) == physics(serial / "cases.csv")


@pytest.mark.parametrize(
    "change, expect",
    [
        ("realisations = 0", "envelope.realisations = 0 is out of range; allowed: an integer in [1, 100000]"),
        ("realisations = 2.5", "envelope.realisations = 2.5 has the wrong type"),
        ("realisations = 8\nrisk = 0\n#", "envelope.risk = 0 is out of range"),
    ],
)
def test_bad_probabilistic_envelopes_exit_2(tmp_path, capsys, change, expect):
    from harness.cli import main

    text = (SCEN / "env_turb.toml").read_text().replace("risk = 0.4", "").replace("realisations = 8", change)
    path = tmp_path / "bad.toml"
    path.write_text(text.replace('"env_turb_base.toml"', repr(str(SCEN / "env_turb_base.toml")).replace("'", '"')))
    assert main(["envelope", str(path), "--out", str(tmp_path / "out"), "--engine", "core"]) == 2
    err = capsys.readouterr().err
    assert expect in err and str(path) in err, err
    assert not (tmp_path / "out").exists()


def test_realisations_need_turbulence_and_the_flag_is_checked(tmp_path, capsys):
    from harness.cli import main

    env = load_envelope(SCEN / "env_small.toml")
    with pytest.raises(ScenarioError, match="needs a turbulence airwake term in the engage base scenario 'env_base'"):
        set_realisations(env, 4, "--realisations")
    args = ["envelope", str(SCEN / "env_turb.toml"), "--out", str(tmp_path), "--engine", "core", "--realisations"]
    assert main([*args, "0"]) == 2
    assert "--realisations = 0 is out of range; allowed: an integer in [1, 100000]" in capsys.readouterr().err
    assert main(["envelope", str(SCEN / "env_small.toml"), "--out", str(tmp_path), "--realisations", "3"]) == 2
    assert "needs a turbulence airwake term" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
