"""Shared helper of the benchmark scripts: append a measured table to benchmarks/RESULTS.md."""

from __future__ import annotations

from pathlib import Path

RESULTS = Path(__file__).with_name("RESULTS.md")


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
