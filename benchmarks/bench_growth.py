"""Benchmark: how the cost of one case grows with the aerodynamic stations (5 to 20) and the modes
(4 to 12), compiled step and numpy reference side by side (issue 15).

    python benchmarks/bench_growth.py [--repeats 3] [--write]

The case is bench_engage's 15 s H-46 engagement of one blade through :class:`BladeCoSim` (the
FMU's core, what ``--engine core`` runs), swap_on; medians of the repeats, the two paths
interleaved, each run cold (droopstop.shared cleared).  An envelope case is 3 blades of this (and the
harness's airwake and rows), warm after the first blade.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from _results import machine, report  # noqa: E402
from bench_engage import DT, PITCH, T_END, WIND, params, speed, with_kernel  # noqa: E402

import droopstop.shared as shared  # noqa: E402
from droopstop.cosim import BladeCoSim  # noqa: E402


def case(stations: int, modes: int) -> float:
    shared.clear()  # cold: every operator built in the run
    tic = time.perf_counter()
    c = BladeCoSim.create({**params("swap_on"), "aero.nStations": stations, "solver.nModes": modes})
    for k in range(int(round(T_END / DT))):
        t = k * DT
        c.set_inputs({"rotor.speed": speed(t), "wind.u": WIND, "blade.pitch": PITCH})
        ok, msg = c.do_step(t, (k + 1) * DT - t)
        assert ok, msg
        c.outputs  # noqa: B018 - every output read, as a master does
    return time.perf_counter() - tic


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    grid = [(s, 4) for s in (5, 10, 15, 20)] + [(15, m) for m in (6, 8, 12)]
    times = {g: {True: [], False: []} for g in grid}
    for _ in range(args.repeats):
        for g in grid:
            for on in (True, False):
                with_kernel(on)
                times[g][on].append(case(*g))
    with_kernel(True)
    lines = [
        f"## bench_growth ({time.strftime('%Y-%m-%d')}, {machine()}, medians of {args.repeats}, load "
        f"average {os.getloadavg()[0]:.2f})",
        "",
        "One blade's 15 s H-46 engagement through BladeCoSim (swap_on, 5 ms steps, every output read), as the "
        "stations and the modes grow: compiled step and numpy reference.",
        "",
        "| stations | modes | compiled | reference | reference / compiled |",
        "|---|---|---|---|---|",
    ]
    for (s, m), t in times.items():
        a, b = statistics.median(t[True]), statistics.median(t[False])
        lines.append(f"| {s} | {m} | {a * 1e3:.0f} ms | {b * 1e3:.0f} ms | {b / a:.2f} |")
    return report(lines, args.write)


if __name__ == "__main__":
    sys.exit(main())
