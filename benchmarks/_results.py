"""Shared helper of the benchmark scripts: append a measured table to benchmarks/RESULTS.md."""

from __future__ import annotations

from pathlib import Path

RESULTS = Path(__file__).with_name("RESULTS.md")


def append_results(text: str) -> Path:
    """Append ``text`` (a markdown section) to RESULTS.md, creating it with a title if needed."""
    old = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\n"
    RESULTS.write_text(old.rstrip() + "\n\n" + text.rstrip() + "\n")
    return RESULTS
