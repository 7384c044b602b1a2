"""What a floating-point result depends on besides the code: the BLAS kernels and library versions.

OpenBLAS picks its kernels per CPU (``OPENBLAS_CORETYPE`` overrides it), and the impacts amplify
last-digit differences, so a result is only comparable bit for bit with one computed under the
same kernels and the same numpy / scipy builds (README, Testing).
"""

from __future__ import annotations

import ctypes
import glob
import os
import platform

__all__ = ["openblas_core", "environment"]


def openblas_core() -> str:
    """The OpenBLAS kernel set scipy's OpenBLAS picked for this CPU ('' when not OpenBLAS)."""
    import scipy

    for lib in sorted(glob.glob(os.path.join(os.path.dirname(scipy.__file__) + ".libs", "*openblas*"))):
        try:
            dll = ctypes.CDLL(lib)
        except OSError:
            continue
        for fn in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename"):
            f = getattr(dll, fn, None)
            if f is not None:
                f.restype = ctypes.c_char_p
                return f().decode()
    return ""


def environment() -> dict:
    """{'blas_kernels', 'numpy', 'scipy', 'machine'}: the environment of a bit-for-bit comparison."""
    import numpy
    import scipy

    return {
        "blas_kernels": openblas_core() or "unknown",
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "machine": platform.machine(),
    }
