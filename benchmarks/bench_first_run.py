"""Benchmark: what a fresh process pays for its first FMU run, with the compiled step and without
(issue 15, constraint 2: at most 0.3 s more than the reference).

    python benchmarks/bench_first_run.py [--repeats 5] [--write]

Each run is a new interpreter that imports FMPy and calls ``simulate_fmu`` on the built FMU for one
1 ms step (FMPy extracts the FMU, pythonfmu starts the slave, droopstop builds the model and
loads its kernel from the FMU's resources).  ``DROOPSTOP_KERNEL=reference`` is the same run
without the kernel.  Also measured: the library's first use on a machine, which compiles the kernel
into the user cache (a fresh, empty ``DROOPSTOP_CACHE``).  Medians and best of the repeats, the
configurations interleaved.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import machine, report  # noqa: E402

FMU_RUN = (
    "import time; t = time.perf_counter(); from fmpy import simulate_fmu; "
    "r = simulate_fmu({fmu!r}, stop_time=0.001, output_interval=0.001, validate=False); "
    "print(time.perf_counter() - t)"
)
LIBRARY_RUN = (
    "import time; t = time.perf_counter(); from droopstop.cosim import BladeCoSim; "
    "c = BladeCoSim.create({}); c.do_step(0.0, 0.001); "
    "import droopstop.kernel as k; assert k.status() == 'compiled', k.status(); print(time.perf_counter() - t)"
)


def _time(code: str, env: dict) -> float:
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **env}, cwd=ROOT
    )
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    return float(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    import build_fmu

    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu.build(Path(tmp) / "DroopStopBlade.fmu")
        code = FMU_RUN.format(fmu=str(fmu))
        times = {"FMU, compiled": [], "FMU, reference": [], "library, first use (compiles)": [], "library, cached": []}
        for k in range(args.repeats):
            times["FMU, compiled"].append(_time(code, {"DROOPSTOP_KERNEL": "compiled"}))
            times["FMU, reference"].append(_time(code, {"DROOPSTOP_KERNEL": "reference"}))
            cache = Path(tmp) / f"cache{k}"
            times["library, first use (compiles)"].append(_time(LIBRARY_RUN, {"DROOPSTOP_CACHE": str(cache)}))
            times["library, cached"].append(_time(LIBRARY_RUN, {"DROOPSTOP_CACHE": str(cache)}))
    med = {k: statistics.median(v) for k, v in times.items()}
    lines = [
        f"## bench_first_run ({time.strftime('%Y-%m-%d')}, {machine()}, median (best) of {args.repeats}, "
        f"load average {os.getloadavg()[0]:.2f})",
        "",
        "A new interpreter's first run: FMPy simulate_fmu of one 1 ms step of the built FMU (import, extract, "
        "instantiate, build the model, load the kernel from the FMU), and the library's first BladeCoSim step "
        "(compiling the kernel into an empty user cache, then with it cached).",
        "",
        "| run | wall time |",
        "|---|---|",
    ]
    lines += [f"| {k} | {med[k]:.3f} ({min(v):.3f}) s |" for k, v in times.items()]
    lines += [
        "",
        f"The compiled step adds {med['FMU, compiled'] - med['FMU, reference']:+.3f} s to the FMU's first run "
        f"(limit +0.3 s); compiling it at the library's first use costs "
        f"{med['library, first use (compiles)'] - med['library, cached']:.3f} s once per machine.",
    ]
    return report(lines, args.write)


if __name__ == "__main__":
    sys.exit(main())
