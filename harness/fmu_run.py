"""Run the DroopStopBlade FMU with FMPy, and check what FMPy does not.

:func:`simulate` wraps :func:`fmpy.simulate_fmu`.  FMPy returns a *shortened* result, without
raising, when a step is discarded (fmi2Discard); :func:`simulate` compares the last time with the
stop time and reports the run as failed with the FMU's own logged reason, keeping the rows computed.

:func:`release_pythonfmu` works around an exit-time heap corruption of pythonfmu's binary (a global
is freed before the library's unload hook uses it): it calls the exported
``finalizePythonInterpreter()`` of every loaded pythonfmu FMU library once, after the last instance
has been freed.  :func:`install_exit_fix` registers it with :mod:`atexit`.
"""

from __future__ import annotations

import atexit
import ctypes
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "FmuRun",
    "simulate",
    "check_complete",
    "compare_with_reference",
    "REFERENCE_TOLERANCE",
    "release_pythonfmu",
    "install_exit_fix",
]

#: Tolerance of a comparison with the shipped reference result ``DroopStopBlade_ref.csv``, as a
#: fraction of each output's range over the run.  The CSV was written on one CPU (with OpenBLAS's
#: Haswell kernels); OpenBLAS picks its kernels per CPU and the impacts amplify their last-digit
#: differences.  Measured spread of the default experiment (swap_on, 4 modes: 38 contacts in 1 s,
#: the chatter of physical space) against the CSV with the Prescott, Sandybridge and SkylakeX
#: kernels: at most 9.2e-8 of the range (droopStop.moment and blade.rootMoment; tip.deflection
#: 1.5e-8), contact flags and counts identical.  1e-6 is 11x that, and a 1e-6 relative change of
#: the drop angle moves tip.deflection by 6.7e-6 of its range (other outputs up to 1.7e-4), so a
#: real change of the physics or of the step control fails it.  (The thesis's swap-on, with 9
#: contacts, spread 7.2e-9.)
REFERENCE_TOLERANCE = 1e-6


@dataclass
class FmuRun:
    """Result of an FMU run: FMPy's structured array, status ('finished' or 'failed'), reason, log."""

    result: np.ndarray
    status: str
    message: str = ""
    log: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status == "finished"

    def __getitem__(self, name):
        return self.result[name]


def check_complete(result: np.ndarray, stop_time: float, start_time: float = 0.0) -> str:
    """'' when ``result`` reaches ``stop_time``, else why not (FMPy silently shortens discarded runs)."""
    if result is None or len(result) == 0:
        return "the FMU produced no result rows"
    t_end = float(result["time"][-1])
    tol = 1e-9 * max(1.0, abs(stop_time))
    if t_end < stop_time - tol:
        return f"result stops at t = {t_end!r} s before the stop time {stop_time!r} s (a step was discarded)"
    if len(result) >= 2 and result["time"][-1] == result["time"][-2] and stop_time > start_time:
        return f"result repeats its last time {t_end!r} s (a step was discarded)"
    return ""


def simulate(
    fmu: str | os.PathLike,
    start_values: dict | None = None,
    stop_time: float = 1.0,
    output_interval: float = 1e-3,
    start_time: float = 0.0,
    output: list | None = None,
    logging: bool = True,
    validate: bool = True,
    model_description=None,
    input: np.ndarray | None = None,  # noqa: A002 - FMPy's own name
) -> FmuRun:
    """Simulate ``fmu`` (an .fmu file, or a folder FMPy extracted it to) with FMPy; never raises for a
    failing FMU, the failure is in the returned run.  ``model_description`` (from
    ``fmpy.read_model_description``) saves FMPy reading it again on repeated runs.  ``input`` is
    FMPy's input table (a structured array: 'time' and input names), applied at each
    communication point."""
    from fmpy import simulate_fmu

    if not (np.isfinite(stop_time) and np.isfinite(output_interval) and output_interval > 0 and stop_time > start_time):
        raise ValueError(
            f"need finite stop_time > start_time and output_interval > 0, got stop_time={stop_time!r}, "
            f"start_time={start_time!r}, output_interval={output_interval!r}"
        )
    log: list = []

    def logger(_component, _instance, status, category, message):
        log.append((int(status), category.decode() if category else "", message.decode(errors="replace")))

    try:
        result = simulate_fmu(
            str(fmu),
            start_time=start_time,
            stop_time=stop_time,
            output_interval=output_interval,
            start_values=dict(start_values or {}),
            output=output,
            debug_logging=logging,
            logger=logger if logging else None,
            validate=validate,
            model_description=model_description,
            input=input,
        )
    except Exception as exc:  # noqa: BLE001 - report, keep the log
        reasons = [m for s, _, m in log if s >= 3]  # the FMU's own error messages say why
        why = f"{type(exc).__name__}: {exc}" + (": " + reasons[0] if reasons else "")
        return FmuRun(np.zeros(0, dtype=[("time", float)]), "failed", why, log)
    why = check_complete(result, stop_time, start_time)
    if why:
        reasons = [m for s, _, m in log if s >= 2]  # discard / error messages of the FMU
        why += ": " + (reasons[-1] if reasons else "no reason logged")
        return FmuRun(result, "failed", why, log)
    return FmuRun(result, "finished", "", log)


def compare_with_reference(result, reference, tolerance: float = REFERENCE_TOLERANCE) -> dict:
    """Compare an FMU result with a reference result (both structured arrays, the time first).

    Real outputs must agree within ``tolerance`` x the output's range in the reference, at the
    same time points; Integer and Boolean outputs (contact flags and counts) must be equal.
    Returns ``{"problems": [...], "deviation": {name: max |y - y_ref| / range}}``; no problems
    means the result matches.  FMPy's own band check, ``fmpy.util.validate_result`` (a band of
    10 % of the range, the FMI cross-check rule), is far looser and passes too.
    """
    problems = []
    deviation = {}
    t, t_ref = np.asarray(result["time"], float), np.asarray(reference["time"], float)
    if t.shape != t_ref.shape or np.abs(t - t_ref).max(initial=0.0) > 1e-9 * max(1.0, abs(t_ref[-1])):
        return {"problems": [f"time grids differ: {len(t)} rows against {len(t_ref)} reference rows"], "deviation": {}}
    for name in reference.dtype.names[1:]:
        if name not in result.dtype.names:
            problems.append(f"{name} is missing from the result")
            continue
        y, y_ref = np.asarray(result[name]), np.asarray(reference[name])
        if y_ref.dtype.kind in "iub" or y.dtype.kind in "iub":
            bad = np.flatnonzero(y.astype(np.int64) != y_ref.astype(np.int64))
            deviation[name] = float(len(bad))
            if len(bad):
                k = bad[0]
                problems.append(f"{name} = {y[k]!r} at t = {t[k]!r} s, reference {y_ref[k]!r} ({len(bad)} rows differ)")
            continue
        y, y_ref = y.astype(float), y_ref.astype(float)
        scale = float(np.ptp(y_ref)) or max(float(np.abs(y_ref).max()), 1e-300)
        d = np.abs(y - y_ref)
        deviation[name] = float(d.max() / scale)
        if not deviation[name] <= tolerance:
            k = int(np.nanargmax(d))
            problems.append(
                f"{name} deviates by {d[k]:.3g} ({deviation[name]:.3g} of its range {scale:.3g}) at t = {t[k]!r} s; "
                f"allowed {tolerance:g} of the range"
            )
    return {"problems": problems, "deviation": deviation}


def logging_callbacks(sink: list, name: str | None = None):
    """FMI 2.0 callbacks whose logger appends (instance, status, category, message) to ``sink``
    (``(status, category, message)`` when ``name`` is None).  FMPy's logger proxy formats the
    variadic message first.  Keep the returned object alive as long as the instance."""
    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    def logger(env, inst, status, cat, msg):
        entry = (int(status), cat.decode() if cat else "", msg.decode(errors="replace"))
        sink.append(entry if name is None else (name, *entry))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    cb._keep = logger  # the ctypes callback must outlive the instance
    return cb


def fmu_libraries_in_maps(lines) -> list[str]:
    """The FMU binaries (``.../binaries/linux64/*.so``) in lines of /proc/<pid>/maps whose
    finalizePythonInterpreter() is to be called: per FMU folder the model's own binary (the guard,
    which forwards the call once to pythonfmu's ``<model>_pythonfmu.so`` behind it), or that inner
    binary alone when a host has already unloaded the guard (FMPy's freeInstance does)."""
    found = []
    for line in lines:
        if "/" not in line:
            continue
        # the path is the rest of the line; a host may have deleted the extracted FMU already
        # (libcosim does), which /proc shows as "<path> (deleted)"
        path = line[line.index("/") :].rstrip("\n").removesuffix(" (deleted)")
        if "/binaries/linux64/" in path and path.endswith(".so") and path not in found:
            found.append(path)
    libs = []
    for path in found:
        if path.endswith("_pythonfmu.so"):
            guard = path.removesuffix("_pythonfmu.so") + ".so"
            if guard in found:
                continue
        libs.append(path)
    return libs


def _pythonfmu_libraries() -> list[str]:
    try:
        with open("/proc/self/maps") as fh:
            return fmu_libraries_in_maps(fh)
    except OSError:
        return []


def release_pythonfmu() -> int:
    """Call finalizePythonInterpreter() of every loaded pythonfmu FMU library; returns how many."""
    n = 0
    for path in _pythonfmu_libraries():
        try:
            lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
            fn = getattr(lib, "finalizePythonInterpreter", None)
        except OSError:
            continue
        if fn is not None:
            fn()
            n += 1
    return n


def install_exit_fix() -> None:
    """Register :func:`release_pythonfmu` to run at interpreter exit (idempotent)."""
    if not getattr(install_exit_fix, "_done", False):
        atexit.register(release_pythonfmu)
        install_exit_fix._done = True


def default_fmu() -> Path:
    return Path(__file__).resolve().parents[1] / "dist" / "DroopStopBlade.fmu"
