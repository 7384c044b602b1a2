"""Shared numerics of the solvers."""

from __future__ import annotations

import numpy as np

__all__ = ["hermite_extremum"]


def hermite_extremum(ga, gb, da, db, d, falling):
    """Vectorised minimum (``falling``) or maximum of the cubic Hermite interpolant on intervals of
    length d (k,) with end values ga, gb and end slopes da, db (per unit time)."""
    p0, p1, m0, m1 = ga, gb, da * d, db * d
    a = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1
    b = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1
    c = m0
    ext = np.minimum(ga, gb) if falling else np.maximum(ga, gb)
    disc = b * b - 4 * a * c
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    big_a = np.abs(a) > 1e-300
    big_b = np.abs(b) > 1e-300
    for sgn in (-1.0, 1.0):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(
                big_a,
                (-b + sgn * sq) / np.where(big_a, 2 * a, 1.0),
                np.where(big_b, -c / np.where(big_b, b, 1.0), -1.0),
            )
        inside = ok & (t > 0) & (t < 1)
        t = np.where(inside, t, 0.0)
        t2, t3 = t * t, t * t * t
        p = (2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * m1
        ext = np.where(inside, np.minimum(ext, p) if falling else np.maximum(ext, p), ext)
    return ext
