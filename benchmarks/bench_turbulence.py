"""Benchmark: what a turbulence realisation costs against the engagement it serves (issue 17:
at most 10 % of one engagement).

    python benchmarks/bench_turbulence.py [--repeats 5] [--write]

Side by side, interleaved, medians and best: generating the field of the turbulence term of
scenarios/h46_engage_turbulent.toml (a new seed each time, as every realisation of a probabilistic
envelope has), for the length scales 5, 15 (the scenario's) and 30 m, against one envelope case of
that scenario through the core engine (3 blades, 15 s, 40 kt) with the field already built.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import machine, report  # noqa: E402

from harness.envelope import run_case  # noqa: E402
from harness.scenario import load_scenario  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    base = load_scenario(ROOT / "scenarios" / "h46_engage_turbulent.toml")
    term = next(t for t in base.airwake.terms if t.kind == "turbulence")
    run_case(None, base, "engage", 40.0, 0.0)  # warm: imports, operators, the field
    times = {f"field, L_w = {L:g} m": [] for L in (5.0, 15.0, 30.0)} | {"engagement (3 blades, 15 s)": []}
    for k in range(args.repeats):
        for L in (5.0, 15.0, 30.0):
            t = dataclasses.replace(term, length_scale=L, seed=1000 + k)
            tic = time.perf_counter()
            t.field()
            times[f"field, L_w = {L:g} m"].append(time.perf_counter() - tic)
        tic = time.perf_counter()
        run_case(None, base, "engage", 40.0, 0.0)
        times["engagement (3 blades, 15 s)"].append(time.perf_counter() - tic)
    med = {k: statistics.median(v) for k, v in times.items()}
    eng = med["engagement (3 blades, 15 s)"]
    lines = [
        f"## bench_turbulence ({time.strftime('%Y-%m-%d')}, {machine()}, median (best) of {args.repeats}, "
        f"load average {os.getloadavg()[0]:.2f})",
        "",
        "A turbulence realisation (harness.turbulence, the airwake term's grid) against one envelope case of "
        "h46_engage_turbulent through the core engine.  Target: at most 10 % of the engagement.",
        "",
        "| what | wall time | of the engagement |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {med[k] * 1e3:.0f} ({min(v) * 1e3:.0f}) ms | {med[k] / eng:.1%} |" for k, v in times.items()]
    return report(lines, args.write)


if __name__ == "__main__":
    sys.exit(main())
