"""Shared numerics of the solvers."""

from __future__ import annotations

import numpy as np

__all__ = ["hermite_dip", "hermite_extremum"]

# Both helpers work on the cubic Hermite interpolant of a gap function over one interval:
# hermite_dip for one interval in scalar arithmetic (the Newmark step check, hot), hermite_extremum
# vectorised over many intervals (the exact method's sample grid).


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


def hermite_dip(g0, g1, d0, d1, falling):
    """Parameter s in (0, 1) of the interpolant's extremum towards the event side, if any.

    The cubic Hermite p(s) with p(0) = g0, p(1) = g1, p'(0) = d0, p'(1) = d1 (d = rate * h).
    For a falling event (g > 0 to g <= 0) look for an interior minimum; for rising, a maximum.
    """
    # p'(s) = a s^2 + b s + c
    a = 6 * g0 + 3 * d0 - 6 * g1 + 3 * d1
    b = -6 * g0 - 4 * d0 + 6 * g1 - 2 * d1
    c = d0
    roots = []
    if abs(a) > 1e-300:
        disc = b * b - 4 * a * c
        if disc >= 0:
            sq = np.sqrt(disc)
            roots = [(-b - sq) / (2 * a), (-b + sq) / (2 * a)]
    elif abs(b) > 1e-300:
        roots = [-c / b]
    for s in sorted(roots):
        if 0.0 < s < 1.0:
            curv = 2 * a * s + b
            if (falling and curv > 0) or (not falling and curv < 0):
                p = (
                    (2 * s**3 - 3 * s**2 + 1) * g0
                    + (s**3 - 2 * s**2 + s) * d0
                    + (-2 * s**3 + 3 * s**2) * g1
                    + (s**3 - s**2) * d1
                )
                if (falling and p <= 0) or (not falling and p > 0):
                    return float(s)
    return None
