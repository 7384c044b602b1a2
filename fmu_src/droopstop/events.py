"""Contact and release events: directional gap functions, located inside a step (one module for
every solver).

An event of a phase is a gap function of the phase's coordinates x and of the physical load F held
over the step (zero for most events)::

    g = row . x + off + load_row . F

that fires when g goes from > 0 to <= 0 (``falling``: a contact) or from <= 0 to > 0 (rising: a
release).  Its rate is row . x' (F is constant over a step).  In FREE the droop gap beta - beta_DS
(and the flap gap beta_FS - beta) falling through zero means contact; on a stop the gap rising
through zero means release, i.e. the stop moment changes sign.

Rules kept here and nowhere else:

* :func:`fired` -- the sign change of a directional event;
* :func:`inside_hit` -- "inside the stop": a method whose release is a truncated projection (the
  thesis's swap-on) can leave the free state a hair inside the stop; its contact event then also
  fires when the blade, inside the stop, stops moving out of it (gap <= 0 and the rate <= 0), so it
  can never pass through the stop.  Events with ``inside=False`` (exact releases) do not use it;
* :func:`first_hit` -- the scan of a block of steps (gap and rate after each step; an interior
  extremum flagged by the cubic Hermite interpolant of the gap, :func:`hermite_dip`);
* :func:`locate` -- the root on the side where the event has happened (``scipy.optimize.brentq``,
  then nudged towards the far end of the bracket until the event has really fired).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "GapEvent",
    "gap",
    "fired",
    "inside_hit",
    "first_hit",
    "locate",
    "hermite_dip",
    "hermite_extremum",
]

EPS = float(np.finfo(float).eps)
#: doublings of the nudge after a root (from the root tolerance, they span any bracket)
NUDGES = 80


@dataclass(frozen=True)
class GapEvent:
    """A directional event g = row . x + off (+ load_row . F): fires when g goes from > 0 to <= 0
    (``falling``) or from <= 0 to > 0 (rising); ``target`` is the status after the event, ``kind``
    'contact' or 'release', ``stop`` 'droop' or 'flap'.  ``inside``: the contact event also fires
    inside the stop (see :func:`inside_hit`); ``load_row`` (n,) or None: the gap's part linear in
    the physical load held over the step."""

    row: np.ndarray
    off: float
    falling: bool
    target: int
    kind: str
    stop: str
    inside: bool = True
    load_row: np.ndarray | None = None


def gap(ev: GapEvent, x, load_off: float = 0.0) -> float:
    """g at coordinates ``x`` (n_s,); ``load_off`` = load_row . F of the held load, when there is one."""
    return float(ev.row @ x) + ev.off + load_off


def fired(falling: bool, g0, g1):
    """The event has happened between gap values g0 and g1 (floats or arrays)."""
    return (g0 > 0) & (g1 <= 0) if falling else (g0 <= 0) & (g1 > 0)


def inside_hit(ev: GapEvent, g0: float, r0: float, g1: float, r1: float):
    """For a contact event whose step starts inside the stop (g0 <= 0, ``ev.inside``): 'now' when
    the blade is not moving out of it (rate r0 <= 0), 'rate' when it stops moving out within the
    step (g1 <= 0 and r1 <= 0: locate where the rate falls through zero), None otherwise or when the
    rule does not apply (returns False)."""
    if not (ev.falling and ev.inside and g0 <= 0):
        return False
    if r0 <= 0:
        return "now"
    if g1 <= 0 and r1 <= 0:
        return "rate"
    return None


def first_hit(ev: GapEvent, G, D, gp: float, dp: float, h: float, j: int) -> int:
    """Index of the first of the steps 0..j-1 that may contain ``ev`` (j if none), from the gap
    values G and rates D (lists) after each step and gp, dp before the first."""
    falling, inside = ev.falling, ev.inside
    for i in range(j):
        g, d = G[i], D[i]
        if falling:
            # crossing into the stop, or inside it (after a truncated release) and moving in
            hit = (gp > 0 >= g) or (inside and gp <= 0 and ((g <= 0 and d <= 0) or dp <= 0))
            dip = not hit and gp > 0 and g > 0 and dp < 0 < d
        else:
            hit = gp <= 0 < g
            dip = not hit and gp <= 0 and g <= 0 and dp > 0 > d
        if dip:
            # an interior extremum: flagged when the cubic Hermite interpolant crosses zero
            hit = hermite_dip(gp, g, dp * h, d * h, falling) is not None
        if hit:
            return i
        gp, dp = g, d
    return j


def locate(fun, lo: float, hi: float, happened, maxiter: int = 200, nudges: int = NUDGES) -> float:
    """A point r in (lo, hi] near the root of ``fun`` where ``happened(r)`` is True: the root by
    brentq (xtol 1e-15 hi, rtol 4 eps), then nudged towards hi in steps that start at the root
    tolerance and double (the event must really have happened at the point returned); hi if the
    nudges do not get there."""
    xtol = 1e-15 * max(hi, 1e-300)
    r = brentq(fun, lo, hi, xtol=xtol, rtol=4 * EPS, maxiter=maxiter)
    step = max(abs(r) * 4 * EPS, xtol)
    for _ in range(nudges):
        if happened(r):
            return r
        r = min(hi, r + step)
        step *= 2
    return hi


# Both helpers below work on the cubic Hermite interpolant of a gap function over one interval:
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
