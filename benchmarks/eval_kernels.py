"""Evaluation for issue 15: what a compiled event-free block buys, and what it changes.

    python benchmarks/eval_kernels.py [--repeats 3] [--write]

The kernel (benchmarks/kernels/fast_block.c: the stacked block product, the event scan of
droopstop.events.first_hit with its Hermite dip test, the dissipation) is compiled with gcc and
loaded with ctypes, then swapped in for NewmarkSolver._fast_block (the FMU's per-step path) in this
process only.  Measured, numpy against C, interleaved, best of the repeats:

* the 15 s H-46 engagement of bench_engage through the library (RotorRun, 5 ms steps) and through
  the co-simulation core (BladeCoSim, all outputs read), swap_on at its default modes;
* the five drops of the model blade through the co-simulation core at 1 ms steps;
* for each: wall time, the largest deviation of an output from the numpy run as a fraction of the
  output's range, and the contact counts;
* the compile time of the kernel and the cost of loading it in a fresh process.

numba is measured when it is importable (``--numba-python PATH`` runs its part in another
interpreter that has it): the first call's compile time in a fresh process, with and without its
on-disk cache, and the cache's behaviour when the source file moves (a freshly extracted FMU).
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(HERE))

from _results import append_results  # noqa: E402

from droopstop.cosim import BladeCoSim  # noqa: E402
from droopstop.solvers.newmark import NewmarkSolver  # noqa: E402
from droopstop.units import DEG  # noqa: E402

SOURCE = HERE / "kernels" / "fast_block.c"
NUMPY_FAST_BLOCK = NewmarkSolver._fast_block


def compile_kernel(out_dir: Path) -> tuple[Path, float]:
    lib = out_dir / "fast_block.so"
    tic = time.perf_counter()
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(SOURCE), "-lm"], check=True)
    return lib, time.perf_counter() - tic


def c_fast_block_for(lib_path: Path):
    lib = ctypes.CDLL(str(lib_path))
    f = lib.ds_fast_block
    f.restype = ctypes.c_int
    dp, ip, ci, cd = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int), ctypes.c_int, ctypes.c_double
    f.argtypes = [ci, ci, dp, dp, dp, ci, dp, dp, ci, ip, ip, dp, ci, cd, ci, ci, dp, dp, dp]

    def ptr(a):
        return a.ctypes.data_as(dp)

    cache = {}

    def fast_block(self, h, m):
        ph = self.system.phases[self.contact]
        op = self._block_ops(self.contact, h, m)
        W, w, n_ev, n_u = op[:4]
        g = self._held(ph)
        H = self._held_rows(op, self.contact, h, m) if g is not None else None
        key = (id(W), H is not None and id(H))
        c = cache.get(key)
        if c is None:
            rows, cols = W.shape
            evs = ph.events
            c = cache[key] = {
                "W": np.ascontiguousarray(W),
                "w": np.ascontiguousarray(w),
                "H": None if H is None else np.ascontiguousarray(H),
                "falling": np.array([int(e.falling) for e in evs], dtype=np.intc),
                "inside": np.array([int(e.inside) for e in evs], dtype=np.intc),
                "y": np.empty(rows),
                "shape": (rows, cols),
            }
            c["ptrs"] = (ptr(c["W"]), ptr(c["w"]), None if H is None else ptr(c["H"]), c["falling"].ctypes.data_as(ip),
                         c["inside"].ctypes.data_as(ip), ptr(c["y"]))
        rows, cols = c["shape"]
        Wp, wp, Hp, fp, inp, yp = c["ptrs"]
        lo = np.array([self._event_load(ev, self.t) for ev in ph.events] or [0.0])
        z = np.ascontiguousarray(self.z)
        z1 = np.empty(3 * ph.n)
        diss = ctypes.c_double(0.0)
        gg = None if g is None else np.ascontiguousarray(g)
        ok = f(rows, cols, Wp, wp, ptr(z), 0 if g is None else len(gg), Hp, None if gg is None else ptr(gg), n_ev, fp,
               inp, ptr(lo), m, h, n_u, 3 * ph.n, yp, ptr(z1), ctypes.byref(diss))
        if not ok:
            return False
        self.dissipated += diss.value
        if g is not None:
            self.external_work += float(g @ (z1[: ph.n] - self.z[: ph.n]))
        self.z = z1
        self.n_steps += m
        return True

    return fast_block


def engagement_core():
    sys.path.insert(0, str(HERE))
    import bench_engage as be

    c = BladeCoSim.create(be.params("swap_on"))
    rows = []
    n = int(round(be.T_END / be.DT))
    for k in range(n):
        t = k * be.DT
        c.set_inputs({"rotor.speed": be.speed(t), "wind.u": be.WIND, "blade.pitch": be.PITCH})
        ok, msg = c.do_step(t, (k + 1) * be.DT - t)
        assert ok, msg
        rows.append(c.outputs)
    return rows


def engagement_library():
    import bench_engage as be

    h = be.library("swap_on")
    return [dict(zip(h.COLUMNS, row)) for row in zip(*[h[col] for col in h.COLUMNS])]


def drops_core():
    out = []
    for a in (2.6, 4.0, 5.2, 7.6, 9.7):
        c = BladeCoSim.create({"init.hingeAngle": a * DEG})
        for k in range(1000):
            ok, msg = c.do_step(k * 1e-3, (k + 1) * 1e-3 - k * 1e-3)
            assert ok, msg
            out.append(c.outputs)
    return out


def deviation(a: list, b: list) -> tuple[float, str]:
    worst, name = 0.0, ""
    for key in a[0]:
        if isinstance(a[0][key], bool) or not isinstance(a[0][key], (int, float)):
            continue
        x = np.array([r[key] for r in a], float)
        y = np.array([r[key] for r in b], float)
        d = float(np.abs(x - y).max() / (np.ptp(x) or 1.0))
        if d > worst:
            worst, name = d, key
    return worst, name


def contacts(rows):
    key = "droopStop.contacts" if "droopStop.contacts" in rows[0] else None
    if key:
        return int(sum(1 for a, b in zip(rows, rows[1:]) if b[key] > a[key]))
    st = [r["status"] for r in rows]
    return int(sum(1 for a, b in zip(st, st[1:]) if a == 0 and b != 0))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--numba-python", help="an interpreter with numba for its part (default: this one, if it has it)")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp())
    try:
        lib, t_compile = compile_kernel(tmp)
        tic = time.perf_counter()
        subprocess.run([sys.executable, "-c", f"import ctypes; ctypes.CDLL({str(lib)!r})"], check=True)
        t_load_process = time.perf_counter() - tic
        c_block = c_fast_block_for(lib)
        cases = [("engagement, library", engagement_library), ("engagement, core", engagement_core),
                 ("five drops, core at 1 ms", drops_core)]
        rows = []
        for label, fn in cases:
            times = {"numpy": [], "C": []}
            res = {}
            for _ in range(args.repeats):
                for kind, impl in (("numpy", NUMPY_FAST_BLOCK), ("C", c_block)):
                    NewmarkSolver._fast_block = impl
                    tic = time.perf_counter()
                    res[kind] = fn()
                    times[kind].append(time.perf_counter() - tic)
            NewmarkSolver._fast_block = NUMPY_FAST_BLOCK
            dev, name = deviation(res["numpy"], res["C"])
            rows.append((label, min(times["numpy"]), min(times["C"]), dev, name, contacts(res["numpy"]),
                         contacts(res["C"])))
            print(rows[-1], flush=True)
        numba = numba_part(args.numba_python or sys.executable, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    lines = [
        f"## eval_kernels ({time.strftime('%Y-%m-%d')}, best of {args.repeats}, interleaved)",
        "",
        "The event-free block (stacked product, event scan, dissipation) in C through ctypes "
        "(benchmarks/kernels/fast_block.c) against numpy, swapped in for NewmarkSolver._fast_block; swap_on at "
        f"its default modes.  gcc -O2 compiles it in {t_compile:.2f} s; loading the .so in a fresh process "
        f"(interpreter start included) takes {t_load_process:.2f} s.",
        "",
        "| case | numpy [ms] | C [ms] | speed-up | largest deviation / range | (output) | contacts numpy / C |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, tn, tc, dev, name, cn, cc in rows:
        speed = f"{tn / tc:.2f}x"
        lines.append(f"| {label} | {tn * 1e3:.0f} | {tc * 1e3:.0f} | {speed} | {dev:.1e} | {name} | {cn} / {cc} |")
    lines += ["", numba]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        append_results(text)


NUMBA_SNIPPET = r'''
import sys, time
t0 = time.perf_counter()
import numpy as np
import numba
t1 = time.perf_counter()
sys.path.insert(0, sys.argv[1])
import nb_kernel
t2 = time.perf_counter()
W = np.random.default_rng(0).normal(size=(200, 24)); z = np.ones(24); y = np.empty(200)
nb_kernel.block(W, z, y)
t3 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.3f}")
'''

NUMBA_KERNEL = r'''
import numba

@numba.njit(cache=True)
def block(W, z, y):
    for i in range(W.shape[0]):
        s = 0.0
        for j in range(W.shape[1]):
            s += W[i, j] * z[j]
        y[i] = s
    return y
'''


def numba_part(python: str, tmp: Path) -> str:
    probe = subprocess.run([python, "-c", "import numba; print(numba.__version__)"], capture_output=True, text=True)
    if probe.returncode != 0:
        return (f"numba: not importable by {python}; pass --numba-python with an interpreter that has it "
                "(it is not a dependency of this project).")
    version = probe.stdout.strip()
    results = []
    for label, where in (("first run, empty cache", "a"), ("second run, cache warm", "a"),
                         ("source moved (a freshly extracted FMU)", "b")):
        d = tmp / where
        d.mkdir(exist_ok=True)
        (d / "nb_kernel.py").write_text(NUMBA_KERNEL)
        out = subprocess.run([python, "-c", NUMBA_SNIPPET, str(d)], capture_output=True, text=True, check=True)
        imp, load, first = (float(x) for x in out.stdout.split())
        results.append(f"{label}: import numba {imp:.2f} s, first call {first:.2f} s")
    return (f"numba {version} (a 200 x 24 block product, @njit(cache=True), each in a fresh process): "
            + "; ".join(results) + ".")


if __name__ == "__main__":
    main()
