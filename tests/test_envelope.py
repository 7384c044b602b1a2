"""The safe-engagement envelope on Dask: a small grid (3 speeds x 4 azimuths, short engagements) on a
2-worker LocalCluster, killed and resumed, against a serial run, with a failing case, and on a
separately started dask scheduler and worker."""

from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harness.envelope import COLUMNS, TIMING, load_envelope, read_cases
from harness.scenario import ScenarioError

from conftest import ROOT

pytestmark = pytest.mark.fmu
SCEN = Path(__file__).resolve().parent / "scenarios"
VENV_BIN = Path(sys.executable).parent


def droopstop(*args, timeout=300, **kw):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run(
        [sys.executable, "-m", "harness", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=ROOT,
        **kw,
    )


def physics(store: Path) -> dict:
    """Rows of cases.csv by case, without the timing columns (what must be equal to the byte)."""
    rows = read_cases(store)
    return {k: tuple(r[c] for c in COLUMNS if c not in TIMING) for k, r in rows.items()}


@pytest.fixture(scope="module")
def serial(tmp_path_factory, fmu_path):
    out = tmp_path_factory.mktemp("serial")
    p = droopstop(
        "envelope",
        str(SCEN / "env_small.toml"),
        "--out",
        str(out),
        "--workers",
        "0",
        "--fmu",
        str(fmu_path),
        "--no-progress",
    )
    assert p.returncode == 0, p.stdout + p.stderr
    return out / "env_small"


def test_the_small_envelope_has_the_physical_trends(serial):
    rows = read_cases(serial / "cases.csv")
    assert len(rows) == 12 and all(r["status"] == "finished" for r in rows.values())
    # calm wind is safe everywhere
    assert all(r["strike"] == "0" for r in rows.values() if float(r["speed_kt"]) == 0)
    # in the headwind-gust case (from the bow) the deepest deflection grows with the wind speed
    head = sorted(
        (float(r["speed_kt"]), float(r["max_down_tip_in_sector_m"]))
        for r in rows.values()
        if float(r["azimuth_deg"]) == 0
    )
    assert head[0][1] > head[1][1] > head[2][1]
    assert any(r["strike"] == "1" for r in rows.values())  # and strong wind strikes
    assert (serial / "envelope.png").stat().st_size > 10000
    grid = list(csv.DictReader(open(serial / "envelope.csv")))
    assert len(grid) == 12 and {g["status"] for g in grid} == {"finished"}


def test_a_two_worker_cluster_killed_and_resumed_equals_the_serial_run(tmp_path, fmu_path, serial):
    args = [
        "envelope",
        str(SCEN / "env_small.toml"),
        "--out",
        str(tmp_path),
        "--workers",
        "2",
        "--fmu",
        str(fmu_path),
        "--no-progress",
    ]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "harness", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    store = tmp_path / "env_small" / "cases.csv"
    deadline = time.time() + 240
    while time.time() < deadline and (not store.exists() or len(read_cases(store)) < 3):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the client and the whole cluster, mid-sweep
    proc.wait(timeout=30)
    killed = read_cases(store)
    assert 3 <= len(killed) < 12, len(killed)
    p = droopstop(*args, "--resume")
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"{len(killed)} already done" in p.stdout
    lines = [ln for ln in store.read_text().splitlines()[1:] if ln]
    ids = [ln.split(",")[0] for ln in lines]
    assert len(ids) == len(set(ids)) == 12  # no duplicates, no losses
    assert physics(store) == physics(serial / "cases.csv")  # case by case, to the byte


def test_a_failing_case_is_recorded_and_the_sweep_goes_on(tmp_path, fmu_path):
    p = droopstop(
        "envelope",
        str(SCEN / "env_failing.toml"),
        "--out",
        str(tmp_path),
        "--workers",
        "2",
        "--fmu",
        str(fmu_path),
        "--no-progress",
    )
    assert p.returncode == 0, p.stdout + p.stderr
    rows = read_cases(tmp_path / "env_failing" / "cases.csv")
    assert len(rows) == 4
    failed = [r for r in rows.values() if r["status"] == "failed"]
    ok = [r for r in rows.values() if r["status"] == "finished"]
    assert len(failed) == 2 and len(ok) == 2  # at 0 kt the airwake is zero
    assert all("airwake.velocity" in r["message"] for r in failed), [r["message"] for r in failed]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_on_a_separately_started_scheduler_and_worker(tmp_path, fmu_path):
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    sched = subprocess.Popen(
        [str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    worker = subprocess.Popen(
        [
            str(VENV_BIN / "dask"),
            "worker",
            f"tcp://127.0.0.1:{port}",
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        p = droopstop(
            "envelope",
            str(SCEN / "env_two.toml"),
            "--out",
            str(tmp_path),
            "--scheduler",
            f"tcp://127.0.0.1:{port}",
            "--fmu",
            str(fmu_path),
            "--no-progress",
        )
        assert p.returncode == 0, p.stdout + p.stderr
        rows = read_cases(tmp_path / "env_two" / "cases.csv")
        assert len(rows) == 2 and all(r["status"] == "finished" for r in rows.values())
    finally:
        for proc in (worker, sched):
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)


def test_bad_envelope_scenarios(tmp_path):
    def bad(text, pattern):
        path = tmp_path / "e.toml"
        path.write_text(text)
        with pytest.raises(ScenarioError, match=pattern):
            load_envelope(path)
        p = droopstop("envelope", str(path), "--out", str(tmp_path / "out"), "--no-progress")
        assert p.returncode == 2 and "bad scenario" in p.stderr, p.stderr

    head = '[scenario]\nname = "e"\nkind = "envelope"\n[envelope]\n'
    bad(head + "speeds_kt = [0, 10]\n", r"envelope.engage = None is missing")
    bad(head + 'engage = "nope"\n', r"envelope.engage = 'nope' is not found")
    bad(head + f'engage = "{SCEN / "env_base.toml"}"\nspeeds_kt = [0, -5]\n', r"envelope.speeds_kt = \[0, -5\]")
    bad(head + f'engage = "{SCEN / "env_base.toml"}"\nazimuths = [0]\n', r"envelope.azimuths = \[0\] is unknown")
    bad(head.replace('"envelope"', '"engage"'), r"scenario.kind = 'engage' is not allowed; allowed: 'envelope'")
    p = droopstop("envelope", str(SCEN / "env_small.toml"), "--workers", "-1")
    assert p.returncode == 2 and "--workers -1 must be >= 0" in p.stderr
