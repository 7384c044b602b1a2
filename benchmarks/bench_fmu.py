"""Benchmark: the 1 s, 2.6 deg drop through FMPy with a 1 ms communication step against a direct
library call (simulate_drop with 1 ms output) of the same method.  Target overhead <= 1.3x.

    python benchmarks/bench_fmu.py [--repeats 5] [--methods swap_on,exact] [--write]

Both sides start from the blade preset (the library call assembles its model, the FMU assembles it
at initialisation); the FMU side includes FMPy's extraction, instantiation and result recording.
Runs alternate library / FMU so that machine load affects both alike; medians are reported.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import append_results  # noqa: E402

from droopstop.cosim import BladeCoSim  # noqa: E402
from droopstop.drop import simulate_drop  # noqa: E402
from droopstop.presets import model_blade  # noqa: E402
from droopstop.units import DEG  # noqa: E402
from harness.fmu_run import install_exit_fix, simulate  # noqa: E402

DEFAULT_MODES = {"swap_on": 4, "exact": 4, "swap_off": 6, "physical": None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--methods", default="swap_on,exact,swap_off")
    ap.add_argument("--fmu", type=Path, default=ROOT / "dist" / "DroopStopBlade.fmu")
    ap.add_argument("--write", action="store_true", help="append the table to benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    methods = args.methods.split(",")
    for m in methods:
        if m not in DEFAULT_MODES:
            ap.error(f"--methods: unknown method {m!r}; allowed {sorted(DEFAULT_MODES)}")
    if not args.fmu.exists():
        ap.error(f"--fmu {str(args.fmu)!r} does not exist; run `python build_fmu.py` first")
    install_exit_fix()
    blade = model_blade()
    rows = []
    for method in methods:
        n = DEFAULT_MODES[method]
        start = {"solver.method": method}
        if n:
            start["solver.nModes"] = n
        # warm-up of both paths (imports, first extraction)
        simulate_drop(blade, 2.6 * DEG, method, n, "modal", t_end=0.01, output_dt=1e-3)
        simulate(args.fmu, start, stop_time=0.01, logging=False)
        lib_t, fmu_t, core_t, nov_t = [], [], [], []
        for _ in range(args.repeats):
            tic = time.perf_counter()
            r = simulate_drop(model_blade(), 2.6 * DEG, method, n, "modal", t_end=1.0, output_dt=1e-3)
            lib_t.append(time.perf_counter() - tic)
            tic = time.perf_counter()
            core = BladeCoSim.create(start)
            for k in range(1000):
                core.do_step(k * 1e-3, (k + 1) * 1e-3 - k * 1e-3)
            core_t.append(time.perf_counter() - tic)
            tic = time.perf_counter()
            run = simulate(args.fmu, start, stop_time=1.0, output_interval=1e-3, logging=False)
            fmu_t.append(time.perf_counter() - tic)
            tic = time.perf_counter()
            simulate(args.fmu, start, stop_time=1.0, output_interval=1e-3, logging=False, validate=False)
            nov_t.append(time.perf_counter() - tic)
            if not (r.ok and run.ok):
                print(f"{method}: run failed: {r.message} {run.message}", file=sys.stderr)
                return 1
        lib_m, fmu_m, core_m = statistics.median(lib_t), statistics.median(fmu_t), statistics.median(core_t)
        nov_m = statistics.median(nov_t)
        rows.append((method, n, lib_m, core_m, fmu_m, nov_m, fmu_m / lib_m))
        print(
            f"{method:9s} library {lib_m * 1e3:8.1f} ms   core at 1 ms {core_m * 1e3:8.1f} ms   "
            f"FMU via FMPy {fmu_m * 1e3:8.1f} ms   ratio {fmu_m / lib_m:.2f}",
            flush=True,
        )
    lines = [
        f"## bench_fmu ({time.strftime('%Y-%m-%d')}, {platform.machine()}, Python {sys.version.split()[0]})",
        "",
        "1 s drop from 2.6 deg, model_blade defaults, 1 ms communication / output step; medians of "
        f"{args.repeats} alternating runs.  Target: FMU / library <= 1.3.",
        "",
        "| method | modes | library simulate_drop [ms] | core stepped at 1 ms [ms] | FMU through FMPy [ms] | "
        "FMU, validate=False [ms] | FMU / library | FMU / core | target met |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for method, n, lib_m, core_m, fmu_m, nov_m, ratio in rows:
        lines.append(
            f"| {method} | {n or 'FE'} | {lib_m * 1e3:.1f} | {core_m * 1e3:.1f} | {fmu_m * 1e3:.1f} | "
            f"{nov_m * 1e3:.1f} | {ratio:.2f} | {fmu_m / core_m:.2f} | {'yes' if ratio <= 1.3 else 'no'} |"
        )
    lines += [
        "",
        "'core stepped at 1 ms' drives droopstop.cosim.BladeCoSim.do_step in a Python loop: the FMU's work",
        "without FMI, so FMU / core is the cost of FMPy and pythonfmu alone.  'validate=False' skips FMPy's",
        "per-run checks (the FMU itself is validated once by `fmpy validate` in the tests).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        print("appended to", append_results(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
