"""Shared fixtures.  Tiers: 1 analytic/reference, 2 thesis numbers, 3 adapter class, 4 built FMU."""

from __future__ import annotations

import numpy as np
import pytest

from droopstop import BladeModel
from droopstop.presets import h46_blade, model_blade


def fitted_rate(h, err) -> float:
    """Observed convergence order: slope of log(err) against log(h) by np.polyfit."""
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


@pytest.fixture(scope="session")
def model_blade_model() -> BladeModel:
    return BladeModel(model_blade(), 24)


@pytest.fixture(scope="session")
def h46_model() -> BladeModel:
    return BladeModel(h46_blade(), 24)


# ---------------------------------------------------------------------------- built FMU (tier 4)
import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory) -> Path:
    """The FMU, built once per pytest run with build_fmu.py into a temporary folder."""
    out = tmp_path_factory.mktemp("fmu") / "DroopStopBlade.fmu"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "build_fmu.py"), "-o", str(out)], capture_output=True, text=True, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def run_job(job: str, timeout: float = 600, **args) -> dict:
    """Run a job of tests/fmu_jobs.py in a fresh Python process; its exit status must be 0."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, str(TESTS / "fmu_jobs.py"), job, json.dumps(args, default=str)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    assert proc.returncode == 0, (
        f"job {job} exited with {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------- BLAS kernels
from droopstop.diagnostics import openblas_core  # noqa: E402,F401 - used by tests and the report header


def pytest_report_header(config):
    want = os.environ.get("OPENBLAS_CORETYPE", "")
    return f"OpenBLAS kernels: {openblas_core() or 'unknown'}" + (f" (OPENBLAS_CORETYPE={want})" if want else "")


# ---------------------------------------------------------------------------- the compiled step
@pytest.fixture
def reference_kernel(engine):
    """Run the numpy reference path (DROOPSTOP_KERNEL=reference) for the objects built in the test:
    for tests of the reference's own internals (which the compiled step short-cuts)."""
    engine("reference")


@pytest.fixture
def engine(monkeypatch):
    """engine(kind) selects the compiled step ('compiled') or the numpy reference ('reference') for
    the objects built next (DROOPSTOP_KERNEL, droopstop.kernel.reset)."""
    import droopstop.kernel as kernel

    def select(kind):
        monkeypatch.setenv("DROOPSTOP_KERNEL", kind)
        kernel.reset()

    yield select
    monkeypatch.delenv("DROOPSTOP_KERNEL", raising=False)
    kernel.reset()
