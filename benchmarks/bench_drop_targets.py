"""Benchmark: issue 15's drop targets, the library's 1 s drop of the model blade from 9.7 deg
(measured modal damping, outputs every 1 ms, ``droopstop.drop.simulate_drop``), per method and
mode count, with where the time goes.

    python benchmarks/bench_drop_targets.py [--repeats 7] [--write]

Targets (issue 15): swap_on/4 <= 3 ms, swap_on/8 <= 6 ms, exact/4 <= 10 ms.  The runs alternate
between the cases within each repeat (best and median reported).  'single steps' is the time of the
internal steps taken one by one (ImpactSolver.step: for a Newmark method the steps near an event,
with its detection, its location by brentq on the Newmark map and the switch; the exact method
takes every segment so), timed in a separate run; the rest is the event-free blocks and the output
rows.  The thesis-rule physical case is bench_drop's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))

from _results import machine, report  # noqa: E402

from droopstop import BladeModel  # noqa: E402
from droopstop.drop import simulate_drop  # noqa: E402
from droopstop.presets import model_blade  # noqa: E402
from droopstop.solvers.base import ImpactSolver  # noqa: E402
from droopstop.units import DEG  # noqa: E402

CASES = [("swap_on", 4, 3.0), ("swap_on", 8, 6.0), ("exact", 4, 10.0), ("swap_off", 6, None)]


def drop(model, method, modes):
    tic = time.perf_counter()
    r = simulate_drop(model.blade, 9.7 * DEG, method, modes, "modal", t_end=1.0, output_dt=1e-3, model=model)
    wall = time.perf_counter() - tic
    if not r.ok:
        raise RuntimeError(f"{method}/{modes} failed: {r.message}")
    return wall, r


def event_time(model, method, modes) -> float:
    """Seconds spent in single steps (ImpactSolver.step, which the Newmark and exact solvers take
    near events) in one drop."""
    spent = [0.0]
    original = ImpactSolver.step

    def timed(self, h=None):
        tic = time.perf_counter()
        try:
            return original(self, h)
        finally:
            spent[0] += time.perf_counter() - tic

    ImpactSolver.step = timed
    try:
        drop(model, method, modes)
    finally:
        ImpactSolver.step = original
    return spent[0]


def compiled_floor(model, method, modes) -> tuple:
    """Seconds inside the compiled block arithmetic alone (ds_blocks: the reference's event-free
    blocks, its stacked operators' products, which drops keep to stay within round-off of the
    reference), inside the compiled single steps with their event location (ds_single, and
    ds_first_event where it is called alone), inside the exact method's compiled run (ds_exact_run:
    the whole advance, its window scans, refinements, switches and output rows) and inside the
    unit's making and the output columns (build_unit, batch_rows: Python, the same for every
    method), in one drop.  (0, 0, 0, setup) where the kernel is not loaded."""
    import droopstop.drop as D
    import droopstop.kernel as K
    from droopstop.kernel.exact import exact_run

    spent = [0.0, 0.0, 0.0, 0.0]
    loc, xrun = K.locator(), exact_run()
    build, rows = D.build_unit, D.batch_rows

    def timed(fn, i):
        def call(*args, **kw):
            tic = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                spent[i] += time.perf_counter() - tic

        return call

    D.build_unit, D.batch_rows = timed(build, 3), timed(rows, 3)
    if loc is None:
        try:
            drop(model, method, modes)
        finally:
            D.build_unit, D.batch_rows = build, rows
        return tuple(spent)
    blocks, first, single = loc._blocks, loc._call, loc._single
    loc._blocks, loc._call, loc._single = timed(blocks, 0), timed(first, 1), timed(single, 1)
    if xrun is not None:
        run_fn = xrun._run
        xrun._run = timed(run_fn, 2)
    try:
        drop(model, method, modes)
    finally:
        loc._blocks, loc._call, loc._single = blocks, first, single
        D.build_unit, D.batch_rows = build, rows
        if xrun is not None:
            xrun._run = run_fn
    return tuple(spent)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--write", action="store_true", help="write the table into benchmarks/RESULTS.md")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    model = BladeModel(model_blade(), 24)
    for method, modes, _ in CASES:
        drop(model, method, modes)  # warm-up: imports, the bases of the model
    walls = {c[:2]: [] for c in CASES}
    results = {}
    for _ in range(args.repeats):
        for method, modes, _ in CASES:
            w, r = drop(model, method, modes)
            walls[(method, modes)].append(w)
            results[(method, modes)] = r
    lines = [
        f"## bench_drop_targets ({time.strftime('%Y-%m-%d')}, {machine()}, median (best) of {args.repeats})",
        "",
        "The library's 1 s drop from 9.7 deg (model_blade, measured modal damping, outputs every 1 ms), "
        "the cases alternating within each repeat.  'single steps': the internal steps taken one by one "
        "near events (detection, brentq location on the Newmark map, the switch), timed in a separate run.  "
        "'compiled blocks' and 'compiled single steps': the time inside ds_blocks (the reference's event-free "
        "blocks, its stacked operators' products, in C) and inside ds_single (the single steps near events "
        "with their location) alone, in another run "
        "(best of 3): the arithmetic a drop cannot do without while it stays the reference's to round-off "
        "(constraint 1), a floor under its wall time.  'compiled exact run': the exact method's whole advance "
        "inside ds_exact_run (its window scans, refinements, switches and output rows; its single steps are "
        "then none).  'unit and columns': build_unit and batch_rows (Python; the same for every method).",
        "",
        "| method | modes | wall [ms] | target [ms] | internal steps | events | single steps [ms] | per event [ms] "
        "| compiled blocks [ms] | compiled single steps [ms] | compiled exact run [ms] | unit and columns [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for method, modes, target in CASES:
        w = walls[(method, modes)]
        r = results[(method, modes)]
        ev = len(r.events)
        single = event_time(model, method, modes)
        floors = [compiled_floor(model, method, modes) for _ in range(3)]
        fb, fl, fs, fu = (min(f[i] for f in floors) for i in range(4))
        lines.append(
            f"| {method} | {modes} | {statistics.median(w) * 1e3:.1f} ({min(w) * 1e3:.1f}) | "
            f"{target if target else ''} | {r.meta['counters']['steps']} | {ev} | {single * 1e3:.1f} | "
            f"{single / max(ev, 1) * 1e3:.2f} | {fb * 1e3:.2f} | {fl * 1e3:.2f} | {fs * 1e3:.2f} | {fu * 1e3:.2f} |"
        )
    return report(lines, args.write)


if __name__ == "__main__":
    sys.exit(main())
