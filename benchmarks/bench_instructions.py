"""Benchmark: instruction counts (valgrind's callgrind) of the measured runs, for changes of a few per
cent that this VM's wall times cannot resolve (its speed swings 1.5x within minutes).

    python benchmarks/bench_instructions.py [--cases library,core,fmu,floor,drop,exact] [--cold]

Each case runs once to warm up (imports, the model, the FMU extracted), then once more with
callgrind counting only inside that run (its client requests around the call: a 3-line C helper
compiled here with the system's valgrind headers).  OPENBLAS_NUM_THREADS=1, so the count is
deterministic to about 0.1 %.  ``--cold`` clears droopstop.shared before the counted run.

* library: the 15 s H-46 engagement through RotorRun.history (bench_engage.library, swap_on);
* core: the same through BladeCoSim (bench_engage.core);
* fmu: the same through FMPy (bench_engage's FMU run);
* floor: the no-physics floor twin through FMPy;
* drop: the library's 1 s 9.7 deg drop of the model blade, swap_on/4; exact: the same drop, exact/4.

Needs valgrind (and its headers, valgrind/callgrind.h); a machine without them says so and exits 2.
A run takes about 20-40 s per case (callgrind is 50x slower than the run).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HELPER = """#include <valgrind/callgrind.h>
void cg_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; }
void cg_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS; }
"""
CASES = ("library", "core", "fmu", "floor", "drop", "exact")


def _child(case: str, cold: bool, helper: str) -> None:
    """Run ``case`` twice in this process, counting the second run only."""
    import ctypes

    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "fmu_src"))
    import droopstop.shared as shared

    cg = ctypes.CDLL(helper)
    if case in ("drop", "exact"):
        from droopstop import BladeModel
        from droopstop.drop import simulate_drop
        from droopstop.presets import model_blade
        from droopstop.units import DEG

        model = BladeModel(model_blade(), 24)
        method = "swap_on" if case == "drop" else "exact"

        def run():
            return simulate_drop(model.blade, 9.7 * DEG, method, 4, "modal", t_end=1.0, output_dt=1e-3, model=model)

    elif case in ("library", "core"):
        import bench_engage as B

        def run():
            return B.library("swap_on") if case == "library" else B.core("swap_on")

    else:
        import bench_engage as B
        from fmpy import extract, read_model_description

        import build_fmu
        from harness.fmu_run import install_exit_fix, simulate

        install_exit_fix()
        tmp = Path(tempfile.mkdtemp())
        if case == "floor":
            fmu = build_fmu.build(tmp / "DroopStopFloor.fmu", script=ROOT / "benchmarks" / "floor_fmi2_slave.py")
            params = {}
        else:
            fmu = build_fmu.build(tmp / "DroopStopBlade.fmu")
            params = B.params("swap_on")
        folder, md, table = extract(str(fmu)), read_model_description(str(fmu)), B.input_table()

        def run():
            r = simulate(
                folder, params, B.T_END, B.DT, logging=False, validate=False, model_description=md, input=table
            )
            assert r.ok, r.message
            return r

    run()
    if cold:
        shared.clear()
    cg.cg_start()
    run()
    cg.cg_stop()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--cold", action="store_true", help="clear droopstop.shared before the counted run")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--helper", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child, args.cold, args.helper)
        return 0
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in cases if c not in CASES]
    if bad:
        ap.error(f"unknown case(s) {bad}; allowed: {', '.join(CASES)}")
    valgrind, cc = shutil.which("valgrind"), shutil.which(os.environ.get("CC") or "gcc") or shutil.which("cc")
    if not valgrind or not cc:
        print("bench_instructions needs valgrind and a C compiler (gcc or cc)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        src, helper = Path(tmp) / "cg.c", Path(tmp) / "cg.so"
        src.write_text(HELPER)
        build = [cc, "-O2", "-shared", "-fPIC", "-o", str(helper), str(src)]
        proc = subprocess.run(build, capture_output=True, text=True)
        if proc.returncode != 0:
            why = proc.stderr.strip()
            print(f"cannot build the callgrind helper (valgrind/callgrind.h missing?): {why}", file=sys.stderr)
            return 2
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(ROOT / "fmu_src"))
        print(f"## bench_instructions ({'cold' if args.cold else 'warm'}; millions of instructions in the counted run)")
        print()
        print("| case | instructions |")
        print("|---|---|")
        for case in cases:
            out = Path(tmp) / f"callgrind.{case}"
            cmd = [valgrind, "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}"]
            cmd += [sys.executable, __file__, "--child", case, "--helper", str(helper)]
            cmd += ["--cold"] if args.cold else []
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp)
            counted = [ln.split()[-1] for ln in proc.stderr.splitlines() if "Collected :" in ln]
            if proc.returncode != 0 or not counted:
                print(f"| {case} | failed: {proc.stderr.strip().splitlines()[-1:]} |")
                continue
            print(f"| {case} | {int(counted[-1]) / 1e6:.1f}M |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
