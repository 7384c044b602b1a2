"""One BLAS thread for droopstop's own small matrices (at most a few hundred rows).

OpenBLAS runs a factorisation or a product of a 24 x 24 matrix on every core it has; on a machine
whose other core is busy, its threads wait for each other and a call costs 10-100x its arithmetic
(measured here: a 15 s engagement with 6 modes, 0.32 s with one BLAS thread, 0.92 s with two while
another process ran; scipy's lu_solve 0.5 ms per call instead of 5 us).  :func:`single` limits the
BLAS of this process to one thread while droopstop builds or solves, through threadpoolctl (one
controller, 8 us per use; a single() inside another costs nothing), and restores the caller's
setting afterwards.  Without threadpoolctl (an FMU host that lacks it) it does nothing.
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

            _CONTROLLER = ThreadpoolController()
        except Exception:  # noqa: BLE001 - absent or broken: run with the process's own setting
            _CONTROLLER = False
    if _CONTROLLER is False or getattr(_OPEN, "depth", 0):
        return contextlib.nullcontext()
    return _Limited()


class _Limited:
    """One BLAS thread while open (threadpoolctl's limit), counted per thread."""

    def __enter__(self):
        self._limit = _CONTROLLER.limit(limits=1, user_api="blas")  # applied when made
        _OPEN.depth = getattr(_OPEN, "depth", 0) + 1
        return self

    def __exit__(self, *exc):
        _OPEN.depth -= 1
        self._limit.__exit__(*exc)  # restores the caller's setting
        return False
