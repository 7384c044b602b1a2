"""Shared helper of the benchmark scripts: append a measured table to benchmarks/RESULTS.md."""

from __future__ import annotations

import platform
from pathlib import Path

RESULTS = Path(__file__).with_name("RESULTS.md")


def machine() -> str:
    """What a timing here is a timing of: the CPU's model name (/proc/cpuinfo), numpy's highest SIMD
    dispatch target on it and OpenBLAS's kernels, e.g. 'AMD EPYC, numpy X86_V3, OpenBLAS Haswell'.
    The same code ran about 2x slower on the AMD EPYC of 2026-12-21 than on the AVX-512 machine of
    the sessions before (the same instruction counts, bench_instructions): compare timings of one
    machine only."""
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "")
    except OSError:
        pass
    model = model or platform.processor() or platform.machine()
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        simd = [k for k in __cpu_dispatch__ if __cpu_features__.get(k)]
        model += f", numpy {simd[-1] if simd else 'baseline'}"
    except ImportError:
        pass
    try:
        from droopstop.diagnostics import openblas_core

        model += f", OpenBLAS {openblas_core() or 'unknown'}"
    except ImportError:
        pass
    return model


def append_results(text: str) -> Path:
    """Put ``text`` (a markdown section '## <benchmark> (...)') into RESULTS.md, replacing the earlier
    section of the same benchmark (the file keeps the latest run of each), creating the file if needed."""
    old = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n"
    name = text.lstrip().split("\n", 1)[0].split(" (", 1)[0]  # '## bench_fmu'
    head, *sections = old.split("\n## ")
    kept = ["## " + s.rstrip() for s in sections if ("## " + s).split("\n", 1)[0].split(" (", 1)[0] != name]
    parts = [head.rstrip(), *kept, text.strip()]
    RESULTS.write_text("\n\n".join(parts) + "\n")
    return RESULTS


def report(lines: list, write: bool) -> int:
    """Print a benchmark's section (``lines`` joined) and, with ``write``, put it into RESULTS.md."""
    text = "\n".join(lines)
    print(text)
    if write:
        print("wrote", append_results(text))
    return 0
