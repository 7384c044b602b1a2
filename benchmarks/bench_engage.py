"""Benchmark: a 15 s H-46 engagement of one blade (rotor speed 0 -> 30 %NR, 40 kt headwind, default
aerodynamic stations) with a 5 ms communication step, through the compiled step (droopstop.kernel)
and through the numpy reference.  Issue 15's targets: library >= 300x real time, the FMU through
FMPy >= 60x, (FMU - floor) / library <= 1.3.

    python benchmarks/bench_engage.py [--repeats 3] [--methods swap_on,swap_off] [--write]

Measured side by side, alternating within each repeat (best and median reported):

* library: :class:`droopstop.rotor.RotorRun` stepped in 5 ms intervals with the inputs held, a row of
  outputs recorded after each (built from the preset each time); compiled and reference;
* core: :class:`droopstop.cosim.BladeCoSim` (the FMU's core: input checks, FMI names, the harness's
  ``--engine core``) stepped the same way, all outputs read after each step;
* FMU: ``fmpy.simulate_fmu`` with the inputs as an FMPy input table, warm (extracted once, model
  description read once, validate=False), 3000 steps; compiled and reference;
* floor: the same FMPy run of the no-physics twin (``benchmarks/floor_fmi2_slave.py``, same
  variables and packaging): what FMPy and pythonfmu cost by themselves;
* floor + library step: that twin taking the library's step in ``do_step`` (the library run's work,
  without the FMU's adapter): (that - floor) / library bounds (FMU - floor) / library from below.

The kernel is switched per run with ``DROOPSTOP_KERNEL`` (``droopstop.kernel.reset``): the FMU
runs in this process, so its core is this process's ``droopstop``.  The process's compiled library
and its Locator (whose one-time checks that scipy's BLAS reproduces numpy's take about 3.5 ms) are
made before the timer, as a process makes them once (bench_first_run measures that first run).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import machine, report  # noqa: E402

import droopstop.shared as shared  # noqa: E402
from droopstop.build import build_unit  # noqa: E402
from droopstop.cosim import BladeCoSim  # noqa: E402
from droopstop.presets import get_preset, rotor_defaults  # noqa: E402
from droopstop.rotor import RotorInputs, RotorRun  # noqa: E402
from droopstop.units import DEG, KT  # noqa: E402
from harness.fmu_run import install_exit_fix, simulate  # noqa: E402

T_END, DT = 15.0, 5e-3
NR = rotor_defaults("h46_blade")["nominal_speed"]
WIND = 40 * KT
PITCH = 3.0 * DEG


def speed(t):
    return 0.30 * NR * t / T_END


def with_kernel(on: bool) -> None:
    """Select the compiled step (on) or the numpy reference for the runs built next."""
    import droopstop.kernel as kernel

    os.environ["DROOPSTOP_KERNEL"] = "compiled" if on else "reference"
    kernel.reset()
    kernel.locator()  # (the process's, with its one-time checks: made before a run is timed)


def params(method):
    return {
        "blade.preset": "h46_blade",
        "init.mode": "rest",
        "droopStop.angle": -1.25 * DEG,
        "flapStop.enabled": True,
        "flapStop.angle": 1.5 * DEG,
        "aero.enabled": True,
        "solver.method": method,
    }


def library(method):
    blade = get_preset("h46_blade", droop_stop_angle=-1.25 * DEG, flap_stop_angle=1.5 * DEG)
    unit = build_unit(
        blade, method=method, initial="rest", flap_stop=True, aero=dict(chord=rotor_defaults("h46_blade")["chord"])
    )
    h = RotorRun(unit, NR).history(T_END, DT, lambda t: RotorInputs(speed(t), (PITCH, 0, 0), (WIND, 0.0)))
    assert h.status == "finished", h.message
    return h


def core(method):
    c = BladeCoSim.create(params(method))
    n = int(round(T_END / DT))
    for k in range(n):
        t = k * DT
        c.set_inputs({"rotor.speed": speed(t), "wind.u": WIND, "blade.pitch": PITCH})
        ok, msg = c.do_step(t, (k + 1) * DT - t)
        assert ok, msg
        c.outputs  # noqa: B018 - read every output, as a master does
    return c


def components(n=2000):
    with_kernel(False)
    try:
        return _components(n)
    finally:
        with_kernel(True)


def _components(n=2000):
    """Median-free per-call costs [s] of the pieces of one communication step, measured in a typical
    state (8 s into the engagement): the aerodynamic load, a 5 ms advance with it held, the outputs."""
    blade = get_preset("h46_blade", droop_stop_angle=-1.25 * DEG, flap_stop_angle=1.5 * DEG)
    unit = build_unit(
        blade, method="swap_on", initial="rest", flap_stop=True, aero=dict(chord=rotor_defaults("h46_blade")["chord"])
    )
    run = RotorRun(unit, NR)
    run.history(8.0, DT, lambda t: RotorInputs(speed(t), (PITCH, 0, 0), (WIND, 0.0)))
    s = unit.solver
    x, v = s._state_xv()
    ph = unit.system.phases[s.contact]
    w, wd = ph.o + ph.T @ x, ph.T @ v
    out = {}

    def bench(name, fn, k=n):
        tic = time.perf_counter()
        for _ in range(k):
            fn()
        out[name] = (time.perf_counter() - tic) / k

    bench("aerodynamic load", lambda: unit.aero.load(w, wd, speed(8.0), 1.0, (PITCH, 0, 0), (WIND, 0.0), 0.0))
    bench("outputs", lambda: unit.system.outputs(s.contact, x, v))
    run.configure(RotorInputs(speed(8.0), (PITCH, 0, 0), (WIND, 0.0)))
    cp = s.checkpoint()

    def advance():
        s.rollback(cp)
        s.advance_to(s.t + DT)

    bench("rollback", lambda: s.rollback(cp))
    bench("advance 5 ms (load evaluated and held)", advance, n // 4)
    out["advance 5 ms (load evaluated and held)"] -= out["rollback"]
    return out


def input_table():
    """Every input of the FMU, sampled at the communication points (a master sets them all)."""
    from droopstop.cosim import INPUTS

    t = np.arange(int(round(T_END / DT)) + 1) * DT
    arr = np.zeros(len(t), dtype=[("time", float)] + [(i.name, float) for i in INPUTS])
    arr["time"], arr["rotor.speed"], arr["wind.u"], arr["blade.pitch"] = t, speed(t), WIND, PITCH
    return arr


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--warmup", type=int, default=1, help="untimed rounds of every run first (first calls: bench_first_run)"
    )
    ap.add_argument("--methods", default="swap_on,swap_off")
    ap.add_argument("--write", action="store_true", help="write the table into benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    if args.warmup < 0:
        ap.error(f"--warmup must be >= 0, got {args.warmup}")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    install_exit_fix()
    from fmpy import extract, read_model_description

    import build_fmu

    table = input_table()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = build_fmu.build(tmp / "DroopStopBlade.fmu")
        floor = build_fmu.build(tmp / "DroopStopFloor.fmu", script=Path(__file__).with_name("floor_fmi2_slave.py"))
        dirs = {"fmu": extract(str(fmu)), "floor": extract(str(floor))}
        mds = {k: read_model_description(str(f)) for k, f in (("fmu", fmu), ("floor", floor))}

        def fmpy_run(kind, method):
            run = simulate(
                dirs[kind],
                params(method) if kind == "fmu" else {},
                T_END,
                DT,
                logging=False,
                validate=False,
                model_description=mds[kind],
                input=table,
            )
            assert run.ok, run.message
            return run

        def floor_physics(method):
            # the floor twin taking the library's step in do_step (floor_fmi2_slave.py's docstring)
            os.environ["DROOPSTOP_FLOOR_PHYSICS"] = method
            try:
                return fmpy_run("floor", method)
            finally:
                del os.environ["DROOPSTOP_FLOOR_PHYSICS"]

        rows = []
        for method in methods:
            runs = {
                "library": lambda m=method: library(m),
                "library_ref": lambda m=method: library(m),
                "core": lambda m=method: core(m),
                "core_warm": lambda m=method: core(m),
                "fmu": lambda m=method: fmpy_run("fmu", m),
                "fmu_ref": lambda m=method: fmpy_run("fmu", m),
                "floor": lambda m=method: fmpy_run("floor", m),
                "floor_physics": lambda m=method: floor_physics(m),
            }
            times = {k: [] for k in runs}
            for rnd in range(args.warmup + args.repeats):
                for key, fn in runs.items():
                    with_kernel(not key.endswith("_ref"))
                    if key == "core_warm":
                        core(method)  # the operators of this engagement in droopstop.shared, as on a sweep's worker
                    else:
                        shared.clear()  # a cold start: every operator built in the run
                    tic = time.perf_counter()
                    fn()
                    if rnd >= args.warmup:
                        times[key].append(time.perf_counter() - tic)
            with_kernel(True)
            med = {k: statistics.median(v) for k, v in times.items()}
            best = {k: min(v) for k, v in times.items()}
            h = library(method)
            contacts = sum(1 for e in h.events if e.kind == "contact")
            rows.append((method, med, best, contacts, float(h["tip_deflection"].min())))
    lines = [
        f"## bench_engage ({time.strftime('%Y-%m-%d')}, {machine()}, "
        f"median (best) of {args.repeats} after {args.warmup} untimed round(s), "
        f"load average {os.getloadavg()[0]:.2f} at the start)",
        "",
        f"15 s H-46 engagement of one blade: 0 -> 30 %NR ({0.30 * NR:.2f} rad/s), 40 kt headwind, 3 deg collective, "
        f"{15} aerodynamic stations, 5 ms communication step (3000 steps).  x RT = 15 s / wall time (median).  "
        "compiled: droopstop.kernel; reference: DROOPSTOP_KERNEL=reference.  Targets: library >= 300x, FMU >= 60x, "
        "(FMU - floor) / library <= 1.3.  Every run starts cold (droopstop.shared cleared: its operators are built "
        "in the run) but 'core, warm', which finds the operators of an identical earlier unit, as the blades of a "
        "rotor and the cases of a sweep on one worker do.  'floor + library step': the floor FMU whose do_step "
        "takes the library's step (RotorRun.advance and the history row, benchmarks/floor_fmi2_slave.py): its "
        "(that - floor) / library is the least (FMU - floor) / library any adapter of this physics can reach here.",
        "",
        "| method | library compiled | x RT | library reference | core compiled | core, warm | FMU compiled | x RT "
        "| FMU reference | floor FMU | (FMU - floor) / library | floor + library step | (that - floor) / library "
        "| contacts | min tip [m] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def ms(key, med, best):
        return f"{med[key] * 1e3:.0f} ({best[key] * 1e3:.0f}) ms"

    for method, med, best, contacts, tip in rows:
        lines.append(
            f"| {method} | {ms('library', med, best)} | {T_END / med['library']:.0f} | {ms('library_ref', med, best)} "
            f"| {ms('core', med, best)} | {ms('core_warm', med, best)} | {ms('fmu', med, best)} | "
            f"{T_END / med['fmu']:.0f} | "
            f"{ms('fmu_ref', med, best)} | {ms('floor', med, best)} | "
            f"{(med['fmu'] - med['floor']) / med['library']:.2f} | {ms('floor_physics', med, best)} | "
            f"{(med['floor_physics'] - med['floor']) / med['library']:.2f} | {contacts} | {tip:.3f} |"
        )
    comp = components()
    lines += [
        "",
        "What one 5 ms step costs (swap_on, a typical state, per call, reference path): "
        + ", ".join(f"{k} {v * 1e6:.0f} us" for k, v in comp.items() if k != "rollback")
        + ".",
    ]
    return report(lines, args.write)


if __name__ == "__main__":
    sys.exit(main())
