"""Benchmark: the 1 s, 2.6 deg drop through FMPy with a 1 ms communication step against a direct
library call (simulate_drop with 1 ms output) of the same method.  Target overhead <= 1.3x.

    python benchmarks/bench_fmu.py [--repeats 5] [--methods swap_on,exact,swap_off] [--write]

Measured side by side, alternating within each repeat so that machine load affects all alike
(medians reported):

* library: ``simulate_drop`` from the blade preset (it assembles its model);
* core: ``droopstop.cosim.BladeCoSim`` stepped at 1 ms in a Python loop, all outputs read after each
  step (the FMU's work without FMI);
* FMU: ``fmpy.simulate_fmu`` on the .fmu file with FMPy's defaults (extraction, XML, validation,
  instantiation, 1000 steps, results), and "warm": on a folder extracted once with the model
  description read once and validate=False, as FMPy users do for repeated runs;
* floor: the same two runs of a no-physics twin of the FMU (``benchmarks/floor_fmi2_slave.py``: same
  variables, same packaging, do_step only advances the clock).  FMPy + pythonfmu cost at least this
  much for this interface, so (floor + library) / library bounds the ratio from below for any
  implementation of the physics that is not faster than the library itself.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import append_results, machine  # noqa: E402

from droopstop.cosim import BladeCoSim  # noqa: E402
from droopstop.drop import simulate_drop  # noqa: E402
from droopstop.presets import model_blade  # noqa: E402
from droopstop.units import DEG  # noqa: E402
from harness.fmu_run import install_exit_fix, simulate  # noqa: E402

DEFAULT_MODES = {"swap_on": 4, "exact": 4, "swap_off": 6, "physical": None}
TARGET = 1.3


def build_floor(folder: Path) -> Path:
    """Build the no-physics floor FMU into ``folder`` (packaged exactly like the real one)."""
    import build_fmu

    return build_fmu.build(folder / "DroopStopFloor.fmu", script=Path(__file__).with_name("floor_fmi2_slave.py"))


def timed(fn) -> float:
    tic = time.perf_counter()
    fn()
    return time.perf_counter() - tic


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
    from fmpy import extract, read_model_description

    tmp = Path(tempfile.mkdtemp(prefix="bench_fmu_"))
    floor = build_floor(tmp)
    fmus = {"fmu": args.fmu, "floor": floor}
    warm = {k: (extract(str(f), unzipdir=str(tmp / k)), read_model_description(str(f))) for k, f in fmus.items()}
    rows = []
    for method in methods:
        n = DEFAULT_MODES[method]
        start = {"solver.method": method}
        if n:
            start["solver.nModes"] = n

        def run(kind, how, T=1.0, start=start):
            if how == "cold":
                r = simulate(fmus[kind], start, stop_time=T, output_interval=1e-3, logging=False)
            else:
                folder, md = warm[kind]
                r = simulate(folder, start, T, 1e-3, logging=False, validate=False, model_description=md)
            if not r.ok:
                raise RuntimeError(f"{kind} {how} run failed: {r.message}")

        def core_run(start=start):
            # every output read after every step, as FMPy does (the core computes them when read)
            core = BladeCoSim.create(start)
            for k in range(1000):
                ok, why = core.do_step(k * 1e-3, (k + 1) * 1e-3 - k * 1e-3)
                if not ok:
                    raise RuntimeError(why)
                _ = core.outputs

        def lib_run(method=method, n=n):
            r = simulate_drop(model_blade(), 2.6 * DEG, method, n, "modal", t_end=1.0, output_dt=1e-3)
            if not r.ok:
                raise RuntimeError(f"library run failed: {r.message}")

        # warm-up of every path (imports, first extraction, operator caches)
        simulate_drop(model_blade(), 2.6 * DEG, method, n, "modal", t_end=0.01, output_dt=1e-3)
        for kind in fmus:
            for how in ("cold", "warm"):
                run(kind, how, T=0.01)
        cols = {k: [] for k in ("lib", "core", "fmu_cold", "fmu_warm", "floor_cold", "floor_warm")}
        try:
            for _ in range(args.repeats):
                cols["lib"].append(timed(lib_run))
                cols["core"].append(timed(core_run))
                for kind in fmus:
                    for how in ("cold", "warm"):
                        cols[f"{kind}_{how}"].append(timed(lambda kind=kind, how=how: run(kind, how)))
        except RuntimeError as exc:
            print(f"{method}: {exc}", file=sys.stderr)
            return 1
        med = {k: statistics.median(v) for k, v in cols.items()}
        rows.append((method, n, med))
        print(
            f"{method:9s} library {med['lib'] * 1e3:7.1f} ms  core {med['core'] * 1e3:7.1f} ms  "
            f"FMU {med['fmu_cold'] * 1e3:7.1f} / warm {med['fmu_warm'] * 1e3:7.1f} ms  "
            f"floor {med['floor_cold'] * 1e3:6.1f} / warm {med['floor_warm'] * 1e3:6.1f} ms  "
            f"ratio {med['fmu_cold'] / med['lib']:.2f} (bound {(med['floor_cold'] + med['lib']) / med['lib']:.2f})",
            flush=True,
        )
    lines = [
        f"## bench_fmu ({time.strftime('%Y-%m-%d')}, {machine()}, Python {sys.version.split()[0]})",
        "",
        "1 s drop from 2.6 deg, model_blade defaults, 1 ms communication / output step; medians of "
        f"{args.repeats} alternating runs.  Target: FMU / library <= {TARGET}.",
        "",
        "| method | modes | library [ms] | core at 1 ms [ms] | FMU [ms] | FMU warm [ms] | floor [ms] | "
        "floor warm [ms] | FMU / library | warm / library | bound: (floor + library) / library | "
        "bound, warm | target met |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, n, m in rows:
        lib = m["lib"]
        r_cold, r_warm = m["fmu_cold"] / lib, m["fmu_warm"] / lib
        b_cold, b_warm = (m["floor_cold"] + lib) / lib, (m["floor_warm"] + lib) / lib
        met = "yes" if r_cold <= TARGET else ("warm only" if r_warm <= TARGET else "no")
        lines.append(
            f"| {method} | {n or 'FE'} | {lib * 1e3:.1f} | {m['core'] * 1e3:.1f} | {m['fmu_cold'] * 1e3:.1f} | "
            f"{m['fmu_warm'] * 1e3:.1f} | {m['floor_cold'] * 1e3:.1f} | {m['floor_warm'] * 1e3:.1f} | "
            f"{r_cold:.2f} | {r_warm:.2f} | {b_cold:.2f} | {b_warm:.2f} | {met} |"
        )
    lines += [
        "",
        "FMU: `fmpy.simulate_fmu` on the .fmu with its defaults; warm: on a folder extracted once, model",
        "description read once, validate=False (as for repeated runs).  floor: the no-physics",
        "twin (benchmarks/floor_fmi2_slave.py, same variables and packaging), i.e. what FMPy and pythonfmu",
        "cost for this interface; 'bound' is the smallest ratio any implementation could reach that does",
        "the library's own work per step.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        print("appended to", append_results(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
