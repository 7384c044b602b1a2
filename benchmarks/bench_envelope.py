"""Benchmark: the envelope sweep on 2 Dask workers against 1, on a 24-case grid of full engagements
(scenarios/h46_engage_deck.toml: 15 s, 3 blades, 5 ms steps; 4 speeds x 6 azimuths).  Target
speed-up >= 1.7x on this 2-core machine; the projected wall time of the full default envelope
(13 speeds x 24 azimuths x engage and disengage = 624 cases) is printed against its target of
<= 5 minutes.

    python benchmarks/bench_envelope.py [--write] [--repeats 3]

Each configuration runs the same grid from scratch (embedded LocalCluster, FMU scattered and loaded
once per worker; the cluster start-up is part of the time).  The configurations are interleaved in
each repeat and the medians reported: this VM's second core is shared with its neighbours, and what
two processes get from it varies from run to run (1.3x to 1.7x measured), so a single run says
little and the plain two-process bound is measured in the same repeat as the Dask runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import append_results, machine  # noqa: E402

from harness.envelope import Envelope, load_envelope, sweep  # noqa: E402
from harness.fmu_run import install_exit_fix  # noqa: E402

SPEEDS = [0.0, 20.0, 40.0, 60.0]
AZIMUTHS = [0.0, 60.0, 120.0, 180.0, 240.0, 300.0]
FULL_CASES = 13 * 24 * 2


def grid(base) -> Envelope:
    env = load_envelope(ROOT / "scenarios" / "h46_envelope.toml")
    return Envelope(env.path, "bench_envelope", {"engage": env.bases["engage"]}, SPEEDS, AZIMUTHS)


def _plain(code_fmt, parts, fmu, out):
    """Wall time of the grid split over ``parts`` plain processes without Dask, in the environment
    Dask's nanny gives its workers (distributed.nanny.pre-spawn-environ: single-threaded BLAS)."""
    import subprocess

    import dask

    pre = {k: str(v) for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()}
    tic = time.perf_counter()
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-c",
                code_fmt.format(
                    root=str(ROOT), bench=str(Path(__file__).parent), k=k, parts=parts, fmu=str(fmu), out=str(out)
                ),
            ],
            env={**os.environ, **pre},
        )
        for k in range(parts)
    ]
    assert all(p.wait() == 0 for p in procs)
    return time.perf_counter() - tic


PLAIN = (
    "import sys; sys.path.insert(0, {root!r}); sys.path.insert(0, {bench!r});"
    "from bench_envelope import grid; from harness.envelope import sweep, Envelope;"
    "e = grid(None); part = e.azimuths_deg[{k}::{parts}];"
    "sweep(Envelope(e.path, 'part{k}', e.bases, e.speeds_kt, part), {fmu!r}, {out!r}, workers=0,"
    " progress=False, log=lambda *a: None)"
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write the table into benchmarks/RESULTS.md")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repeats of every configuration (1..9)")
    args = ap.parse_args(argv)
    if not 1 <= args.repeats <= 9:
        ap.error(f"--repeats {args.repeats}: allowed 1..9")
    install_exit_fix()
    import build_fmu

    labels = ("dask1", "dask2", "serial", "plain2")
    walls = {k: [] for k in labels}
    ratios = {"dask": [], "plain": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = build_fmu.build(tmp / "DroopStopBlade.fmu")
        env = grid(None)
        n = len(env.cases())
        for rep in range(args.repeats):
            for workers in (1, 2):
                tic = time.perf_counter()
                out = tmp / f"r{rep}w{workers}"
                result = sweep(env, fmu, out, workers=workers, progress=False, log=lambda *a: None)
                walls[f"dask{workers}"].append(time.perf_counter() - tic)
                assert result["failed"] == 0 and result["ran"] == n, result
            walls["serial"].append(_plain(PLAIN, 1, fmu, tmp / f"r{rep}serial"))
            walls["plain2"].append(_plain(PLAIN, 2, fmu, tmp / f"r{rep}plain"))
            ratios["dask"].append(walls["dask1"][-1] / walls["dask2"][-1])
            ratios["plain"].append(walls["serial"][-1] / walls["plain2"][-1])
            print(f"repeat {rep + 1}: " + ", ".join(f"{k} {walls[k][-1]:.1f} s" for k in labels), flush=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    speedup = statistics.median(ratios["dask"])
    bound = statistics.median(ratios["plain"])
    full = FULL_CASES / (n / med["dask2"])

    def span(v):
        return f"{min(v):.2f}-{max(v):.2f}"

    rows = [
        ("Dask, 1 worker", "dask1"),
        ("Dask, 2 workers", "dask2"),
        ("serial, no Dask (one process, the workers' environment)", "serial"),
        ("two plain processes, no Dask, half the grid each, the workers' environment", "plain2"),
    ]
    text = "\n".join(
        [
            f"## bench_envelope ({time.strftime('%Y-%m-%d')}, {machine()})",
            "",
            f"{n} full engagements (h46_engage_deck: 15 s, 3 blades, 5 ms steps; {len(SPEEDS)} speeds x "
            f"{len(AZIMUTHS)} azimuths) on an embedded LocalCluster, cluster start-up included; "
            f"median of {args.repeats} interleaved repeats (range in brackets).",
            "",
            "| configuration | wall | cases / min |",
            "|---|---|---|",
            *(
                f"| {name} | {med[k]:.1f} s [{min(walls[k]):.1f}-{max(walls[k]):.1f}] | {60.0 * n / med[k]:.1f} |"
                for name, k in rows
            ),
            "",
            f"Speed-up 2 workers / 1: {speedup:.2f}x [{span(ratios['dask'])}] (target >= 1.7x).  What the "
            f"machine gives two independent plain processes of this work in the same repeats: {bound:.2f}x "
            f"[{span(ratios['plain'])}], the bound of any 2-worker speed-up here.",
            "",
            f"Projected full default envelope ({FULL_CASES} cases, 3 blades, 15 s each) on 2 workers: "
            f"{full / 60:.1f} min (target <= 5 min); it would need "
            f"{FULL_CASES / 300 * (med['dask2'] / n) * 2:.0f} workers of this speed for 5 min.",
        ]
    )
    print(text)
    if args.write:
        print("wrote", append_results(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
