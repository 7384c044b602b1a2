"""Benchmark: a 1 s drop of the model blade from 9.7 deg (measured modal damping), every method with
its thesis time-step rule (dt = 1/4 of 1/(2 omega_max), eq. 4.8), wall times side by side.

    python benchmarks/bench_drop.py [--repeats 5] [--write]

Physical space uses omega_max of the whole FE model (which includes the 1e6 penalty stop mode), so
its rule step is tiny; a second physical row with swap_off's step shows how much of the ratio is
the step and how much the system size.  Medians of ``--repeats`` runs; the model is assembled once
outside the timing (the same for every method).  ``--write`` appends the table to RESULTS.md.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from _results import append_results, machine

from droopstop import BladeModel
from droopstop.drop import simulate_drop
from droopstop.presets import model_blade
from droopstop.units import DEG

THESIS_RATIOS = {"swap_off": 3.0, "swap_on": 5.4}
TARGETS = {"swap_on": 50.0, "swap_off": 10.0}


def run(model, method, n_modes, dt=None):
    tic = time.perf_counter()
    r = simulate_drop(model.blade, 9.7 * DEG, method, n_modes, "modal", t_end=1.0, output_dt=1e-3, dt=dt, model=model)
    wall = time.perf_counter() - tic
    if not r.ok:
        raise RuntimeError(f"{method} failed: {r.message}")
    return wall, r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs per method (median reported), >= 1")
    ap.add_argument("--physical-repeats", type=int, default=None, help="runs of the thesis-rule physical case")
    ap.add_argument("--write", action="store_true", help="append the table to benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    phys_rep = args.physical_repeats or args.repeats
    model = BladeModel(model_blade(), 24)
    cases = [("swap_on", 4, None), ("exact", 4, None), ("swap_off", 6, None)]
    rows = {}
    for method, n, dt in cases:
        run(model, method, n, dt)  # warm-up (operator caches are per run, imports are not)
        walls, r = [], None
        for _ in range(args.repeats):
            w, r = run(model, method, n, dt)
            walls.append(w)
        rows[method] = (statistics.median(walls), walls, r)
        print(f"{method:10s} median {rows[method][0] * 1e3:9.1f} ms  dt {r.meta['dt']}", flush=True)
    dt_off = rows["swap_off"][2].meta["dt"]
    walls, r = [], None
    for _ in range(args.repeats):
        w, r = run(model, "physical", None, dt_off)
        walls.append(w)
    rows["physical@swap_off_dt"] = (statistics.median(walls), walls, r)
    print(f"physical at swap_off dt: median {rows['physical@swap_off_dt'][0]:.2f} s", flush=True)
    walls = []
    for _ in range(phys_rep):
        w, r = run(model, "physical", None)
        walls.append(w)
        print(f"physical (thesis rule dt = {r.meta['dt']:.3g} s) run: {w:.1f} s", flush=True)
    rows["physical"] = (statistics.median(walls), walls, r)

    t_phys = rows["physical"][0]
    lines = [
        f"## bench_drop ({time.strftime('%Y-%m-%d')}, {machine()}, Python {sys.version.split()[0]})",
        "",
        "1 s drop from 9.7 deg, model_blade, 24 elements, measured modal damping, output every 1 ms. "
        f"Medians of {args.repeats} runs ({phys_rep} for thesis-rule physical space).",
        "",
        "| method | modes | dt [s] | steps | contacts | median wall [s] | physical / method | thesis | target |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    order = ["physical", "physical@swap_off_dt", "swap_off", "swap_on", "exact"]
    for key in order:
        med, walls, r = rows[key]
        m = r.meta
        ratio = t_phys / med
        lines.append(
            f"| {key} | {m['n_modes'] or 'all (FE)'} | {m['dt'] if m['dt'] else 'event-driven'} | "
            f"{m['counters']['steps']} | {m['counters']['contacts']} | {med:.4g} | {ratio:.4g}x | "
            f"{str(THESIS_RATIOS.get(key, '')) + ('x' if key in THESIS_RATIOS else '')} | "
            f"{'>= ' + str(TARGETS[key]) + 'x' if key in TARGETS else ''} |"
        )
    on = rows["swap_on"][0]
    lines += [
        "",
        f"swap_on 1 s drop: {on * 1e3:.1f} ms (target <= 50 ms): {'met' if on <= 0.05 else 'NOT met'}.  "
        f"swap_on / physical ratio {t_phys / on:.4g}x (target >= 50x), swap_off {t_phys / rows['swap_off'][0]:.4g}x "
        "(target >= 10x).  Same step for both (physical at swap_off's dt): physical / swap_off = "
        f"{rows['physical@swap_off_dt'][0] / rows['swap_off'][0]:.3g}x, the system-size part of the speed-up.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.write:
        print("appended to", append_results(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
