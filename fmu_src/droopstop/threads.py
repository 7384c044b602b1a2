"""One BLAS thread for droopstop's own small matrices (at most a few hundred rows).

OpenBLAS runs a factorisation or a product of a 24 x 24 matrix on every core it has; on a machine
whose other core is busy, its threads wait for each other and a call costs 10-100x its arithmetic
(measured here: a 15 s engagement with 6 modes, 0.32 s with one BLAS thread, 0.92 s with two while
another process ran; scipy's lu_solve 0.5 ms per call instead of 5 us).  :func:`single` limits the
BLAS of this process to one thread while droopstop builds or solves, through threadpoolctl's
controllers of the BLAS libraries loaded (found once; each use reads and sets their thread counts,
4 us, where threadpoolctl's own ``limit`` gathers every library's information first, 11 us), and
restores the caller's setting afterwards.  A single() inside another costs nothing, so a whole run
opens one (RotorRun.history, simulate_drop).  Without threadpoolctl (an FMU host that lacks it) it
does nothing.
"""

from __future__ import annotations

import contextlib
import threading

__all__ = ["single"]

_CONTROLLER = None


_OPEN = threading.local()  # .depth: single() contexts open in this thread (an inner one has nothing to do)


def single():
    """A context manager: one BLAS thread inside it (a no-op without threadpoolctl, or inside
    another single())."""
    global _CONTROLLER
    if _CONTROLLER is None:
        try:
            from threadpoolctl import ThreadpoolController

            # (the BLAS libraries loaded by now: numpy's and scipy's, which droopstop imports first)
            _CONTROLLER = [c for c in ThreadpoolController().lib_controllers if c.user_api == "blas"]
        except Exception:  # noqa: BLE001 - absent or broken: run with the process's own setting
            _CONTROLLER = False
    if _CONTROLLER is False or getattr(_OPEN, "depth", 0):
        return contextlib.nullcontext()
    return _Limited()


class _Limited:
    """One BLAS thread while open (each library's controller: threadpoolctl's set_num_threads, which
    leaves a pool another thread controls alone), counted per thread."""

    def __enter__(self):
        changed = []
        for c in _CONTROLLER:
            n = c.get_num_threads()
            if n is not None and n != 1:
                c.set_num_threads(1)
                changed.append((c, n))
        self._changed = changed
        _OPEN.depth = getattr(_OPEN, "depth", 0) + 1
        return self

    def __exit__(self, *exc):
        _OPEN.depth -= 1
        for c, n in self._changed:  # the caller's setting back
            c.set_num_threads(n)
        return False
