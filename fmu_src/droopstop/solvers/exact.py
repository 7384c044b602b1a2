"""Event-driven exact modal integration (beyond the thesis): closed-form phases between contacts.

Within a phase the swap-on modal equations are uncoupled, q_r'' + c_r q_r' + omega_r^2 q_r = f_r(s),
with f_r constant or linear in time between load-table points, so each mode has a closed form:

* omega > 0: q = a + b s + u(s), b = f1/omega^2, a = (f0 - c b)/omega^2, u the damped free response
  (under-, critically or over-damped by zeta = c / (2 omega));
* omega = 0 (hinged rigid-body mode): q = q0 + v0 s + f0 s^2/2 + f1 s^3/6 (c = 0), or the
  exponential approach to the drift velocity (c > 0).

Events: the gap g(s) = row . q(s) + off is sampled on a grid anchored at the phase start with
spacing 1/(4 omega_max) of the modes that enter g.  A sign change brackets a crossing; an interval
without one is excluded only when the cubic Hermite interpolant of g (from g and g') stays on the
safe side by more than the rigorous bound max|g''''| d^4 / 384, otherwise it is subdivided.  The
first crossing is refined by ``scipy.optimize.brentq``.  Switches re-project displacements and
velocities exactly as swap_on does.  Search windows are anchored at the phase start and never
depend on the requested output times, so outputs do not depend on the output interval.

Compiled where it gives the same numbers (issue 15): each window's crossings and suspicious
intervals come from droopstop.kernel.ExactScan where it can certify that they are this module's
(its sums of exponentials differ from these in the last bits, and it decides only what those
bits cannot change; else the window is scanned here).  The rows and books of the outputs and
of each point that closes a segment come from ExactScan.rows: numpy's own exp, cos, sin and power
passed to C, which does the rest of the array forms' operations in their order.  The event
refinement evaluates the gap through ModalSolution.q_point: those numpy calls, and the rest of
the array forms' IEEE operations in Python floats.  All of it bit for bit: a last-bit change of
the refined gap moves the 9.7 deg drop's impact loss by 3.3e-10 of its range (measured), so these
must be the reference's numbers, not nearly them.

Where droopstop.kernel.exact's ExactRun takes a run (no load table, held or state load or work
limit; no critically damped or damped rigid mode; no inside-the-stop rule), the whole of
:meth:`ExactModalSolver.advance_through` is one C call (ds_exact_run): this module's arithmetic
to the bit, with libm's exp, cos, sin, cexp, hypot and pow and numpy's complex product where a
self-test finds them to be numpy's (:meth:`advance_through_reference` is this module's own).

Damping dissipation per mode comes from the exact modal energy identity (no quadrature)::

    c int q'^2 ds = -[1/2 q'^2 + 1/2 omega^2 q^2] + [f q] - f1 int q ds
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..events import fired, hermite_extremum, locate
from ..kernel import exact_scan
from ..kernel.exact import exact_run
from .base import RUNNING, ImpactSolver

if TYPE_CHECKING:
    from ..dynamics import ImpactSystem

__all__ = ["ExactModalSolver", "ModalSolution", "ModalStructure"]

WINDOW_SAMPLES = 1024


class ModalStructure:
    """What :class:`ModalSolution` takes from the modes' frequencies and damping alone (the kinds of
    the modes, their decay rates and damped frequencies, the fourth-derivative bounds' factors),
    once per phase: the solutions of its segments differ only in their states and loads."""

    def __init__(self, omega, c):
        w, c = np.asarray(omega, float), np.asarray(c, float)
        self.omega, self.m, self.c = w, len(w), c
        self.pos = pos = w > 0
        wp = np.where(pos, w, 1.0)
        self.wp2 = wp**2
        zeta = np.where(pos, c / (2.0 * wp), 0.0)
        self.i_und = np.flatnonzero(pos & (zeta < 1.0))
        self.i_crit = np.flatnonzero(pos & (zeta == 1.0))
        self.i_over = np.flatnonzero(pos & (zeta > 1.0))
        self.i_pos = np.flatnonzero(pos)
        self.i_rf = np.flatnonzero(~pos & (c == 0.0))
        self.i_rd = np.flatnonzero(~pos & (c != 0.0))
        self.w2 = w * w
        self.sig = sig = 0.5 * c
        i = self.i_und
        self.wd = w[i] * np.sqrt(1.0 - zeta[i] ** 2)
        self.w4_und = w[i] ** 4
        i = self.i_crit
        self.r_crit = r = -sig[i]
        self.r4_crit, self.r3_crit = r**4, np.abs(r) ** 3
        i = self.i_over
        sq = np.sqrt(zeta[i] ** 2 - 1.0)
        self.r1, self.r2 = -w[i] * (zeta[i] - sq), -w[i] * (zeta[i] + sq)
        self.r21 = self.r2 - self.r1
        self.r14, self.r24 = self.r1**4, self.r2**4
        self.k3_rd = np.abs(c[self.i_rd]) ** 3
        # ModalSolution.terms' rates and their modes (the underdamped, each overdamped mode's two)
        self.lam_terms = np.concatenate([-sig[self.i_und] + 1j * self.wd, self.r1 + 0j, self.r2 + 0j])
        self.mode_terms = np.concatenate([self.i_und, self.i_over, self.i_over])
        self.simple = len(self.i_crit) == len(self.i_over) == len(self.i_rd) == 0
        if self.simple:
            S, W = np.zeros(self.m), np.zeros(self.m)
            S[self.i_und], W[self.i_und] = sig[self.i_und], self.wd
            self.S, self.W = S, W
            self.lam = -S + 1j * W
            self.inv_w2 = np.where(pos, 1.0 / self.wp2, 0.0)


class ModalSolution:
    """Closed-form response of uncoupled modes from s = 0, coefficients precomputed once.

    Parameters (arrays (m,))
    ----------
    q0, v0 : initial amplitudes and rates;  f0, f1 : load f(s) = f0 + f1 s
    omega : natural frequencies [rad/s];  c : damping coefficients 2 zeta omega [1/s]

    Attribute ``m4`` (m,) bounds |q''''(s)| for all s >= 0 (used by the event search).
    ``structure``: the :class:`ModalStructure` of (omega, c), when the caller keeps one per phase.
    """

    def __init__(self, q0, v0, f0, f1, omega, c, structure=None):
        q0, v0, f0, f1 = (np.asarray(a, float) for a in (q0, v0, f0, f1))
        st = structure if structure is not None else ModalStructure(omega, c)
        self._structure = st
        self.m, c, pos, wp2 = st.m, st.c, st.pos, st.wp2
        self.i_und, self.i_crit, self.i_over = st.i_und, st.i_crit, st.i_over
        self.i_pos, self.i_rf, self.i_rd = st.i_pos, st.i_rf, st.i_rd
        self.c = c
        m4 = np.zeros(self.m)
        b = np.where(pos, f1 / wp2, 0.0)
        a_ = np.where(pos, (f0 - c * b) / wp2, 0.0)
        u0, ud0 = q0 - a_, v0 - b
        self.a_, self.b, self.u0, self.ud0, self.w2 = a_, b, u0, ud0, st.w2
        sig = st.sig
        i = self.i_und
        wd = st.wd
        self.und = (sig[i], wd, u0[i], (ud0[i] + sig[i] * u0[i]) / wd)
        m4[i] = st.w4_und * np.hypot(self.und[2], self.und[3])
        i = self.i_crit
        r = st.r_crit
        self.crit = (r, u0[i], ud0[i] - r * u0[i])
        m4[i] = st.r4_crit * np.abs(self.crit[1]) + st.r3_crit * np.abs(self.crit[2]) * (1.0 / np.e + 4.0)
        i = self.i_over
        r1, r2 = st.r1, st.r2
        B = (ud0[i] - r1 * u0[i]) / st.r21
        self.over = (r1, r2, u0[i] - B, B)
        m4[i] = st.r14 * np.abs(u0[i] - B) + st.r24 * np.abs(B)
        i = self.i_rf
        self.rf = (q0[i], v0[i], f0[i], f1[i])  # a cubic at most: its fourth derivative vanishes
        i = self.i_rd
        k = c[i]
        p0 = (f0[i] - f1[i] / k) / k if len(i) else k
        self.rd = (k, q0[i], v0[i], p0, f1[i])
        m4[i] = st.k3_rd * np.abs(v0[i] - p0)
        self.m4 = m4
        # the usual set (every mode underdamped, or rigid and undamped, as with the measured modal
        # damping) in one form per mode, evaluated with a third of the array operations:
        #   q = p0 + p1 s + p2 s^2 + p3 s^3 + e^(-sig s) (A cos(wd s) + B sin(wd s))
        self.simple = st.simple
        if self.simple:
            P = np.zeros((4, self.m))
            A, B = np.zeros(self.m), np.zeros(self.m)
            S, W = st.S, st.W
            i = self.i_und
            P[0, i], P[1, i] = a_[i], b[i]
            A[i], B[i] = self.und[2:]
            i = self.i_rf
            P[:, i] = q0[i], v0[i], f0[i] / 2, f1[i] / 6
            self._poly = P
            self._cubic = bool(np.any(P[2:] != 0))  # rigid modes present
            # e^(-sig s) (A cos + B sin) = Re((A - iB) e^(lam s)), lam = -sig + i wd; its rate likewise
            self._lam = st.lam
            self._amp = (A - 1j * B, (-S * A + W * B) - 1j * (-S * B - W * A))
            self._u0 = (A, -S * A + W * B)  # u(0), u'(0)
            self._inv_w2 = st.inv_w2

    def terms(self):
        """The closed form as exponentials and a polynomial, for the compiled event search
        (droopstop.kernel.ExactScan), or None where a mode is critically damped or a damped rigid one::

            q(s) = P[0] + P[1] s + P[2] s^2 + P[3] s^3 + Re(amp e^(lam s)),
            q'(s) = Pd[0] + Pd[1] s + Pd[2] s^2 + Re(amp_d e^(lam s))

        with the exponential terms summed per mode.  Returns (lam, amp, amp_d, mode) (T,) (complex,
        complex, complex, int: the mode of each term) and P (4, m), Pd (3, m).  The same functions
        as __call__'s, not its arithmetic: its values agree with __call__'s to round-off."""
        got = self.__dict__.get("_terms", False)
        if got is not False:
            return got
        pt = self._point_plan()
        if pt[0] is None:
            self._terms = None
        elif pt[0]:  # the one form's own arrays, every mode (a rigid mode's term is zero)
            P = self._poly
            self._terms = (self._lam, self._amp[0], self._amp[1], np.arange(self.m), P, np.array([P[1], pt[9], pt[10]]))
        else:  # from the point plan's operands: the underdamped, then each overdamped mode's two rates
            und, over, rf = pt[3], pt[4], pt[5]
            st = self._structure
            amp = [complex(A, -B) for _, _, _, A, B, *_ in und] + [A for _, _, _, A, *_ in over]
            amp += [B for _, _, _, _, B, *_ in over]
            amp_d = [complex(CA, -CB) for *_, CA, CB, _, _, _ in und] + [Ar for *_, Ar, _, _, _, _ in over]
            amp_d += [Br for *_, Br, _, _, _ in over]
            P = np.zeros((4, self.m))
            for i, a_, b, *_ in und + over:
                P[0, i], P[1, i] = a_, b
            for i, q0, v0, f0, f1 in rf:
                P[:, i] = q0, v0, f0 / 2, f1 / 6
            Pd = np.array([P[1], 2 * P[2], 3 * P[3]])
            self._terms = (st.lam_terms, np.array(amp, complex), np.array(amp_d, complex), st.mode_terms, P, Pd)
        return self._terms

    def q_point(self, s: float) -> np.ndarray:
        """q at one time ``s`` [s]: (1, m), bit for bit ``self([s])[0]`` in a few numpy calls.

        The event refinement evaluates the gap one point at a time, and one evaluation of the
        array forms costs some thirty numpy calls on (1, m) arrays.  Here the functions with
        platform-dependent rounding (exp, cos, sin, the complex products, power) are numpy's own
        calls on the same operands (elementwise: an element's value does not depend on its
        neighbours), and the rest, the same IEEE operations in the same order, in Python floats
        (or numpy's on (m,) arrays, the one form's)."""
        pt = self._point_plan()
        if pt[0] is None:
            return self(np.array([s]))[0]
        if pt[0]:  # the one form: q = p0 + s (p1 + s (p2 + s p3)) + Re(amp e^(lam s)) (see _simple)
            _, lam, amp, p0, p1, p2, p3, cubic = pt[:8]
            u = (amp * np.exp(lam * s)).real
            if cubic:
                return (p0 + s * (p1 + s * (p2 + s * p3)) + u).reshape(1, -1)
            return (p0 + s * p1 + u).reshape(1, -1)
        return np.array([self._general_q(pt, s)])

    def batch_operands(self):
        """For the compiled batch of rows (droopstop.kernel.ExactScan.rows; None where a mode has no
        point form): the s-independent operands, :meth:`_point_plan`'s, as arrays: ('simple',
        (12, m) p0, p1, p2, p3, 2 p2, 3 p3, c, k0, 1/w2, p1/2, p2/3, p3/4, cubic) or ('general',
        underdamped (nu, 10) and overdamped (no, 10) rows (mode, a, b, A, B, CA, CB or A r1, B r2,
        c, k0, w2), rigid free (nr, 5) rows (mode, q0, v0, f0, f1))."""
        pt = self._point_plan()
        if pt[0] is None:
            return None
        if pt[0]:
            return ("simple", np.array([pt[3], pt[4], pt[5], pt[6], *pt[9:11], *pt[11:17]]), pt[7])
        _, _, _, und, over, rf, _ = pt
        return ("general", np.array(und or np.zeros((0, 10))), np.array(over or np.zeros((0, 10))),
                np.array(rf or np.zeros((0, 5))))  # fmt: skip

    def batch_values(self, s: np.ndarray) -> tuple:
        """The values at the times ``s`` (k,) [s] of the functions whose rounding is numpy's own, as
        _general and _simple compute them (elementwise, so the same numbers for these rows as for
        any other batch): one form: (u, u') (k, m); general: (e^(rates s) (k, nu + 2 no), cos
        and sin of wd s (k, nu), s**3 and s**4 (k,))."""
        pt = self._point_plan()
        S = s.reshape(-1, 1)
        if pt[0]:
            z = np.exp(pt[1] * S)
            return np.ascontiguousarray((pt[2] * z).real), np.ascontiguousarray((pt[8] * z).real), None, None, None
        rates, wd = pt[1], pt[2]
        w = wd * S
        s3 = s4 = None
        if pt[5]:
            s3, s4 = (S**3).ravel(), (S**4).ravel()
        return np.exp(rates * S), np.cos(w), np.sin(w), s3, s4

    @staticmethod
    def _general_q(pt, s: float) -> list:
        """_general's row of q at one time ``s`` in Python floats (the same IEEE operations)."""
        _, rates, wd, und, over, rf, m = pt
        e = np.exp(rates * s).tolist()  # e^(-sig s) of the underdamped modes, then e^(r1 s), e^(r2 s)
        w = wd * s
        cs, sn = np.cos(w).tolist(), np.sin(w).tolist()
        q = [0.0] * m
        for j, (i, a_, b, A, B, *_) in enumerate(und):
            q[i] = a_ + b * s + e[j] * (A * cs[j] + B * sn[j])
        k, n_over = len(und), len(over)
        for j, (i, a_, b, A, B, *_) in enumerate(over):
            q[i] = a_ + b * s + (A * e[k + j] + B * e[k + n_over + j])
        if rf:
            s2 = s * s  # (numpy's s**2 is s * s; its s**3 is its power, asked only when a slope
            # needs it: f1 * s3 is a zero of f1's sign for any finite s3 >= 0 when f1 = 0)
            s3 = float((np.array([[s]]) ** 3)[0, 0]) if any(f1 for *_, f1 in rf) else s2 * s
            for i, q0, v0, f0, f1 in rf:
                q[i] = q0 + v0 * s + f0 * s2 / 2 + f1 * s3 / 6
        return q

    def _point_plan(self):
        """The operands of q_point and of the compiled batch, once per solution (each the
        reference's own value of its s-independent part)."""
        pt = self.__dict__.get("_pt")
        if pt is not None:
            return pt
        if self.simple:
            P = self._poly
            u0, ud0 = self._u0
            pt = (True, self._lam, self._amp[0], P[0], P[1], P[2], P[3], self._cubic, self._amp[1], 2 * P[2],
                  3 * P[3], self.c, ud0 + self.c * u0, self._inv_w2, P[1] / 2, P[2] / 3, P[3] / 4)  # fmt: skip
        elif len(self.i_crit) or len(self.i_rd):
            pt = (None,)  # the modes without a point form (critically damped, damped rigid): the array form
        else:
            sig, wd, A, B = self.und
            r1, r2, Ao, Bo = self.over
            k0 = self.ud0 + self.c * self.u0  # (_general's, of the modes with omega > 0)
            # per mode (as Python floats: one conversion of each array, not one per element)
            a_, b, c, k0, w2 = (v.tolist() for v in (self.a_, self.b, self.c, k0, self.w2))
            und = zip(self.i_und.tolist(), A.tolist(), B.tolist(), (-sig * A + wd * B).tolist(),
                      (-sig * B - wd * A).tolist())  # fmt: skip
            und = [(i, a_[i], b[i], x, y, p, q, c[i], k0[i], w2[i]) for i, x, y, p, q in und]
            over = zip(self.i_over.tolist(), Ao.tolist(), Bo.tolist(), (Ao * r1).tolist(), (Bo * r2).tolist())
            over = [(i, a_[i], b[i], x, y, p, q, c[i], k0[i], w2[i]) for i, x, y, p, q in over]
            rf = [(i, *v) for i, *v in zip(self.i_rf.tolist(), *(v.tolist() for v in self.rf))]
            pt = (False, np.concatenate([-sig, r1, r2]), wd, und, over, rf, self.m)
        self._pt = pt
        return pt

    def __call__(self, s, integral: bool = False):
        """q, q' (and the integral of q from 0 when ``integral``) at times ``s`` (k,) -> arrays (k, m)."""
        s = np.asarray(s, float).reshape(-1, 1)
        if self.simple:
            return self._simple(s, integral)
        return self._general(s, integral)

    def _simple(self, s, integral):
        # few array operations on (k, m): at one evaluation per output, numpy's per-call cost rules
        p0, p1, p2, p3 = self._poly
        z = np.exp(self._lam * s)
        u = (self._amp[0] * z).real
        ud = (self._amp[1] * z).real
        if self._cubic:
            q = p0 + s * (p1 + s * (p2 + s * p3)) + u
            qd = p1 + s * (2 * p2 + s * (3 * p3)) + ud
        else:
            q = p0 + s * p1 + u
            qd = p1 + ud
        if not integral:
            return q, qd
        # int u ds = -(u' + c u)/omega^2 between 0 and s (from the homogeneous ODE; u = 0 if omega = 0)
        c = self.c
        u0, ud0 = self._u0
        iu = -((ud + c * u) - (ud0 + c * u0)) * self._inv_w2
        if self._cubic:
            return q, qd, s * (p0 + s * (p1 / 2 + s * (p2 / 3 + s * (p3 / 4)))) + iu
        return q, qd, s * (p0 + s * (p1 / 2)) + iu

    def _general(self, s, integral):
        nk = s.shape[0]
        q = np.empty((nk, self.m))
        qd = np.empty((nk, self.m))
        iq = np.empty((nk, self.m)) if integral else None
        if len(self.i_und):
            sig, wd, A, B = self.und
            e = np.exp(-sig * s)
            cs, sn = np.cos(wd * s), np.sin(wd * s)
            q[:, self.i_und] = e * (A * cs + B * sn)
            qd[:, self.i_und] = e * ((-sig * A + wd * B) * cs + (-sig * B - wd * A) * sn)
        if len(self.i_crit):
            r, A, B = self.crit
            e = np.exp(r * s)
            q[:, self.i_crit] = e * (A + B * s)
            qd[:, self.i_crit] = e * (r * (A + B * s) + B)
        if len(self.i_over):
            r1, r2, A, B = self.over
            e1, e2 = np.exp(r1 * s), np.exp(r2 * s)
            q[:, self.i_over] = A * e1 + B * e2
            qd[:, self.i_over] = A * r1 * e1 + B * r2 * e2
        p = self.i_pos
        if len(p):
            u, ud = q[:, p], qd[:, p]
            a_, b = self.a_[p], self.b[p]
            if integral:
                # int u ds = -(u' + c u)/omega^2 between 0 and s (from the homogeneous ODE)
                cp = self.c[p]
                iu = -((ud + cp * u) - (self.ud0[p] + cp * self.u0[p])) / self.w2[p]
                iq[:, p] = a_ * s + 0.5 * b * s * s + iu
            q[:, p] = a_ + b * s + u
            qd[:, p] = b + ud
        if len(self.i_rf):
            q0, v0, f0, f1 = self.rf
            i = self.i_rf
            q[:, i] = q0 + v0 * s + f0 * s**2 / 2 + f1 * s**3 / 6
            qd[:, i] = v0 + f0 * s + f1 * s**2 / 2
            if integral:
                iq[:, i] = q0 * s + v0 * s**2 / 2 + f0 * s**3 / 6 + f1 * s**4 / 24
        if len(self.i_rd):
            # q'' + k q' = f0 + f1 s  ->  q' = p0 + f1 s / k + (v0 - p0) e^{-k s}
            k, q0, v0, p0, f1 = self.rd
            e = np.exp(-k * s)
            one = (1 - e) / k
            i = self.i_rd
            qd[:, i] = p0 + f1 * s / k + (v0 - p0) * e
            q[:, i] = q0 + p0 * s + f1 * s**2 / (2 * k) + (v0 - p0) * one
            if integral:
                iq[:, i] = q0 * s + p0 * s**2 / 2 + f1 * s**3 / (6 * k) + (v0 - p0) * (s - one) / k
        return (q, qd, iq) if integral else (q, qd)


def search_spacing(ph, ev) -> float:
    """Sample spacing [s] of the event search of ``ev`` in phase ``ph``: 1/(4 omega_max) of the
    modes in the gap, at most 1 ms."""
    active = np.abs(ev.row) > 1e-12 * max(np.abs(ev.row).max(), 1e-300)
    wmax = float(ph.omega[active].max()) if np.any(active) else 0.0
    return 1e-3 if wmax <= 0 else min(1e-3, 0.25 / wmax)


class ExactModalSolver(ImpactSolver):
    """Closed-form, event-driven integration of the swap-on modal model (method 'exact').

    ``dt`` is not used for accuracy; the solution is exact in time for the truncated modal model.
    """

    name = "exact"

    #: cost of one sample of the event search: SAMPLE_COST_S + SAMPLE_COST_MODE_S m for m modes
    #: (2.5 us for m = 4, 48 us for m = 201; benchmarks/bench_limits.py)
    SAMPLE_COST_S = 2.0e-6
    SAMPLE_COST_MODE_S = 2.5e-7

    @classmethod
    def work_limit_for(cls, system, budget_s: float) -> tuple[int, int]:
        """(work limit in event-search samples, 1) for ``budget_s`` seconds."""
        n = max(ph.n for ph in system.phases.values())
        return max(1000, int(budget_s / (cls.SAMPLE_COST_S + cls.SAMPLE_COST_MODE_S * n))), 1

    def __init__(self, system: ImpactSystem, w0, v0, status0=0, t0=0.0, dt=None, loads=None):
        if not all(ph.diagonal for ph in system.phases.values()):
            raise ValueError(
                f"ExactModalSolver needs the uncoupled (diagonal) modal phases of a non-rotating system; the "
                f"{system.method} method's are not"
            )
        super().__init__(system, w0, v0, status0, t0, dt, loads)

    def _init_state(self, w0, v0, status0):
        if self.loads.callable is not None and "callable" not in self.system.scheme.loads:
            raise ValueError(
                f"the {self.system.method} method needs piecewise-linear loads: pass a table (times, values), not a "
                f"callable"
            )
        self._spacings = {}  # (status, id(event)) -> search spacing [s]
        self._structures = {}  # (id(omega), id(c)) of a phase -> its ModalStructure
        self.n_samples = 0  # samples of the event search evaluated so far (the work counter)
        x, v = self.system.project_physical(status0, w0, v0)
        self._start_phase(status0, self.t, x, v)

    # ------------------------------------------------------------------ phases
    def _start_phase(self, status, tau, x, v):
        self.contact = status
        self.tau = float(tau)
        self.x0 = np.asarray(x, float).copy()
        self.v0 = np.asarray(v, float).copy()
        self.searched = self.tau  # events before this time have been excluded
        self._set_segment()

    def _set_segment(self):
        """Load segment starting at tau: modal f0 (incl. the phase constant) and slope f1, and its end time."""
        ph = self.system.phases[self.contact]
        self.seg_end = np.inf
        f0 = ph.f.copy()
        f1 = np.zeros_like(f0)
        #: the physical external load over the segment, F(tau + s) = F0 + F1 s (None: no loads)
        self._load_seg = None
        if self.loads.table is not None:
            times, values = self.loads.table
            Tt = ph.T.T
            if self.tau < times[0]:
                F0, F1 = values[0], None
                self.seg_end = float(times[0])
            elif self.tau >= times[-1]:
                F0, F1 = values[-1], None
            else:
                k = int(np.searchsorted(times, self.tau, side="right") - 1)
                F1 = (values[k + 1] - values[k]) / (times[k + 1] - times[k])
                F0 = values[k] + (self.tau - times[k]) * F1
                f1 = Tt @ F1
                self.seg_end = float(times[k + 1])
            f0 += Tt @ F0
            self._load_seg = (F0, F1)
        self.f0, self.f1 = f0, f1
        self.sol = ModalSolution(self.x0, self.v0, f0, f1, ph.omega, ph.c_diag, self._structure(ph))
        self._window = None  # cached ((searched, w_end), hit) of the current search window
        self._fast = {}  # id(event) -> the compiled window scan's (scanner, handle) in this segment, or None
        self._constants = {}  # id(event) -> its (g4, g(0)) in this segment (_event_constants)
        self._batch_handle = False  # the compiled batch of rows' handle in this segment (_batch)

    def _structure(self, ph) -> ModalStructure:
        """The :class:`ModalStructure` of phase ``ph`` (kept: one per phase)."""
        key = (id(ph.omega), id(ph.c_diag))
        st = self._structures.get(key)
        if st is None or st.omega is not ph.omega or st.c is not ph.c_diag:
            st = self._structures[key] = ModalStructure(ph.omega, ph.c_diag)
        return st

    def _eval(self, s, integral=False):
        return self.sol(np.atleast_1d(s), integral)

    def _state_xv(self):
        q, qd = self._eval([self.t - self.tau])
        return q[0], qd[0]

    def _at(self, s: float) -> tuple:
        """(x, v, dissipation, external work) at ``s`` [s] after tau: the state (m,) and the books
        over [tau, tau + s] [J], from the closed form's rows at [0, s] (the compiled batch's, else
        the array forms') and the energy identity's terms (_energy_terms) summed over the modes."""
        fast = self._batch()
        if fast is not None:
            Q, V, D, W = fast[0].rows(fast[1], self.sol, np.array([0.0, s]))
            return Q[1], V[1], float(D[1]), float(W[1])
        q, qd, iq = self._eval([0.0, s], integral=True)
        diss, work = self._energy_terms(np.array([[s]]), q, qd, iq)
        return q[1], qd[1], float(np.sum(diss[0])), float(np.sum(work[0]))

    def _segment_energy(self, s_end):
        """(dissipation, external work) over [tau, tau + s_end] from the exact modal energy identity
        (module docstring; :meth:`_at`)."""
        return self._at(s_end)[2:]

    def _energy_terms(self, ends, q, qd, iq):
        """Per mode, the dissipation and the external work over [tau, tau + s] for the segment ends
        ``ends`` (k, 1) [s], from the closed form's rows q, qd, iq (k + 1, m) at s = 0 and at them:
        arrays (k, m) (each row's arithmetic is the same for one end or many)."""
        ph = self.system.phases[self.contact]
        fe0, f1 = self.f0 - ph.f, self.f1  # (the external part of the load at the segment start)
        q0, v0, Q, V, IQ = q[0], qd[0], q[1:], qd[1:], iq[1:]
        w2 = ph.omega**2
        f_end = self.f0 + f1 * ends
        # c int q'^2 = -[1/2 q'^2 + 1/2 w^2 q^2] + [f q] - f1 int q
        diss = -(0.5 * (V**2 - v0**2) + 0.5 * w2 * (Q**2 - q0**2)) + (f_end * Q - self.f0 * q0) - f1 * IQ
        # external work int f_ext q' = [f_ext q] - f1 int q
        work = ((fe0 + f1 * ends) * Q - fe0 * q0) - f1 * IQ
        return diss, work

    # ------------------------------------------------------------------ event search
    def _event_load(self, ev) -> tuple[float, float]:
        """(l0, l1): the load's part of the event's gap over the segment, l0 + l1 s."""
        if ev.load_row is None or self._load_seg is None:
            return 0.0, 0.0
        F0, F1 = self._load_seg
        return float(ev.load_row @ F0), 0.0 if F1 is None else float(ev.load_row @ F1)

    def _gap_fn(self, ev):
        l0, l1 = self._event_load(ev)

        def g(s):
            q = self.sol.q_point(float(s))  # (= self._eval([s])[0], bit for bit)
            if l0 or l1:
                return q @ ev.row + ev.off + (l0 + l1 * np.atleast_1d(s))
            return q @ ev.row + ev.off

        return g

    def _spacing(self, ev) -> float:
        """Sample spacing of the event search: 1/(4 omega_max) of the modes in the gap, <= 1 ms.
        A property of the phase and the event, computed once (it is asked for at every step)."""
        cache = self._spacings
        key = (self.contact, id(ev))
        d = cache.get(key)
        if d is None:
            d = cache[key] = search_spacing(self.system.phases[self.contact], ev)
        return d

    # the work of a call is the number of search samples (the event search dominates the cost)
    work_unit = "event-search samples"

    def _work(self) -> int:
        return self.n_samples

    def _min_spacing(self) -> float:
        """The finest search spacing of any phase and event [s]."""
        out = 1e-3
        for ph in self.system.phases.values():
            for ev in ph.events:
                out = min(out, search_spacing(ph, ev))
        return out

    def _work_needed(self, t_target: float) -> int:
        return max(1, int(np.ceil((t_target - self.t) / self._min_spacing())))

    def max_span(self) -> float:
        if self.work_limit is None:
            return float("inf")
        return self.work_limit * self._min_spacing()

    def _search(self, ev, s_lo, s_hi):
        """First time s in (s_lo, s_hi] where ``ev`` fires, or None (grid anchored at s = 0)."""
        g = self._gap_fn(ev)
        d = self._spacing(ev)
        g4, g_start = self._event_constants(ev, g)
        k0 = int(np.floor(s_lo / d))
        k1 = int(np.ceil(s_hi / d))
        for ka in range(k0, k1, WINDOW_SAMPLES):
            kb = min(ka + WINDOW_SAMPLES, k1)
            s = np.arange(ka, kb + 1) * d
            s[0] = max(s[0], s_lo)
            if kb == k1:
                s[-1] = min(s[-1], s_hi)
            hit = self._scan(ev, g, s, g4, g_start, 0, d)
            if hit is not None:
                return hit
        return None

    def _event_constants(self, ev, g) -> tuple[float, float]:
        """(g4, g(0)) of ``ev`` in the current segment: the bound of the gap's fourth derivative and
        the gap at the phase start, computed once per segment (the same numbers at every search)."""
        got = self._constants.get(id(ev))
        if got is None:
            got = self._constants[id(ev)] = (float(np.abs(ev.row) @ self.sol.m4), float(g(0.0)[0]))
        return got

    def _compiled(self, ev):
        """(the compiled window scan, the event's handle) for ``ev`` in the current segment, or None
        (no compiled kernel, an event inside the stop, or modes the compiled scan does not take)."""
        if ev.falling and ev.inside:
            return None
        got = self._fast.get(id(ev), False)
        if got is False:
            got = None
            scanner = exact_scan()
            terms = None if scanner is None else self.sol.terms()
            if terms is not None:
                l0, l1 = self._event_load(ev)
                got = (scanner, scanner.prepare(terms, ev.row, ev.off, l0, l1, ev.falling, self.sol.m))
            self._fast[id(ev)] = got
        return got

    def _scan(self, ev, g, s, g4, g_start, depth, d):
        """First crossing on the sample points ``s`` (equally spaced by ``d`` [s] but the first and
        the last); suspicious intervals are subdivided (8 levels)."""
        self.n_samples += len(s)
        fast = self._compiled(ev)
        if fast is not None:
            # the candidate intervals compiled (certified to be the reference's), else its own
            found = fast[0].scan(fast[1], s, d, g_start, g4)
            if found is not None:
                return self._follow(ev, g, s, g4, g_start, *found, depth)
        gv, dv = self._samples(ev, s, g_start)
        if ev.falling and ev.inside:
            ga, gb = gv[:-1], gv[1:]
            crossed = fired(ev.falling, ga, gb)
            # inside the stop (after a truncated release projection): contact when the blade stops
            # moving out of it, i.e. the rate falls through zero with the gap still <= 0
            if s[0] == 0.0 and ga[0] <= 0 and dv[0] <= 0:
                return 0.0
            inside = (ga <= 0) & (gb <= 0) & (dv[:-1] > 0) & (dv[1:] <= 0)
            first_inside = np.flatnonzero(inside)
            first_fired = np.flatnonzero(crossed)
            if len(first_inside) and (not len(first_fired) or first_inside[0] < first_fired[0]):
                i = int(first_inside[0])

                def rate(x):
                    return float(self._eval(np.atleast_1d(x))[1][0] @ ev.row)

                # make sure the rate is not positive at the chosen time
                return locate(rate, s[i], s[i + 1], lambda r: rate(r) <= 0, maxiter=100)
        cand = self._candidates(ev, s, gv, dv, g4)
        return self._follow(ev, g, s, g4, g_start, cand, gv[cand[-1] >> 1] if cand else None, depth)

    def _samples(self, ev, s, g_start):
        """The gap and its rate at the samples ``s`` (k,): arrays (k,) (g(0) is ``g_start``)."""
        q, qd = self._eval(s)
        gv = q @ ev.row + ev.off
        dv = qd @ ev.row
        l0, l1 = self._event_load(ev)
        if l0 or l1:
            gv = gv + (l0 + l1 * s)
            dv = dv + l1
        if s[0] == 0.0:
            gv[0] = g_start
        return gv, dv

    @staticmethod
    def _candidates(ev, s, gv, dv, g4) -> list:
        """The intervals [s_i, s_(i+1)] the search looks into, in order: 2 i for one where the gap's
        cubic Hermite interpolant comes within its error bound g4 h^4 / 384 of the event side
        (suspicious), 2 i + 1 for the first crossing (the last of the list)."""
        ga, gb = gv[:-1], gv[1:]
        crossed = fired(ev.falling, ga, gb)
        safe_side = ga > 0 if ev.falling else ga <= 0
        h = np.diff(s)
        err = g4 * h**4 / 384.0
        ext = hermite_extremum(ga, gb, dv[:-1], dv[1:], h, ev.falling)
        suspicious = ~crossed & safe_side & ((ext - err <= 0) if ev.falling else (ext + err > 0))
        out = []
        for i in np.flatnonzero(crossed | suspicious).tolist():
            if crossed[i]:
                out.append(2 * i + 1)
                break
            out.append(2 * i)
        return out

    def _follow(self, ev, g, s, g4, g_start, cand, ga, depth):
        """The first event in the candidate intervals ``cand`` of the samples ``s`` (_candidates':
        the crossing refined, ``ga`` the gap at its start; a suspicious interval scanned again on 9
        samples), or None."""
        for c in cand:
            i = c >> 1
            a, b = s[i], s[i + 1]
            if c & 1:
                return self._refine(ev, g, a, b, ga)
            if depth < 8 and b - a > 1e-13 * max(b, 1e-300):
                hit = self._scan(ev, g, np.linspace(a, b, 9), g4, g_start, depth + 1, (b - a) / 8)
                if hit is not None:
                    return hit
        return None

    def _refine(self, ev, g, a, b, ga):
        def gf(x):
            return float(g(x)[0])

        return locate(gf, a, b, lambda r: fired(ev.falling, ga, gf(r)))

    def _next_event(self, s_hi):
        """Earliest event of the phase in (searched - tau, s_hi]: (event, s) or None."""
        ph = self.system.phases[self.contact]
        s_lo = self.searched - self.tau
        best = None
        for ev in ph.events:
            s = self._search(ev, s_lo, s_hi)
            if s is not None and (best is None or s < best[1]):
                best = (ev, s)
        return best

    # ------------------------------------------------------------------ stepping
    def _horizon(self) -> float:
        """Search window length: fixed, anchored at the phase start (independent of output times)."""
        ph = self.system.phases[self.contact]
        return WINDOW_SAMPLES * min(self._spacing(ev) for ev in ph.events)

    def _step_impl(self, h):
        """Advance to the next of: event, load-table point, or t + h (windows searched in order)."""
        t_goal = self.t + h
        while True:
            if self._over_work_limit():
                return False, self._work_limit_message()
            win = self._horizon()
            j = int(np.floor((self.searched - self.tau) / win + 1e-12))
            w_end = min(self.tau + (j + 1) * win, self.seg_end)
            key = (self.searched, w_end)
            if self._window is not None and self._window[0] == key:
                hit = self._window[1]
            else:
                hit = self._next_event(w_end - self.tau)
                self._window = (key, hit)
            if hit is not None:
                ev, s = hit
                if self.tau + s <= t_goal:
                    self._do_event(ev, s)
                    return True, f"{ev.kind} ({ev.stop}) at t = {self.t:.9g} s"
                self.t = t_goal
                return True, ""
            if w_end >= self.seg_end and self.seg_end <= t_goal:
                self._end_segment()
                continue
            if w_end >= t_goal:
                self.t = t_goal
                return True, ""
            self.searched = w_end

    def _advance_impl(self, t_target):
        while self.t < t_target and self.status_flag == RUNNING:
            ok, msg = self.step(t_target - self.t)
            if not ok:
                return False, msg
        if self.status_flag == RUNNING:
            self.t = t_target
        return self.status_flag == RUNNING, self.message

    def _close(self, s):
        """Book the segment's dissipation and external work up to ``s`` [s] after tau; the state
        there (x, v) (m,) (:meth:`_at`'s: _eval([s])'s row, in arrays of their own as that row is)."""
        x, v, d, wk = self._at(s)
        self.dissipated += d
        self.external_work += wk
        return x.copy(), v.copy()

    def _do_event(self, ev, s):
        status = self.contact
        x, v = self._close(s)
        self.t = self.tau + s
        x2, v2, rate, e_before, e_after = self.system.switch(status, ev.target, x, v)
        self._start_phase(ev.target, self.t, x2, v2)
        self._record_event(ev.kind, ev.stop, rate, e_before, e_after)

    def _settle_impl(self, x, v):
        self._start_phase(self.contact, self.t, x, v)

    def _end_segment(self):
        """Close the load segment at seg_end and restart the phase there (same status)."""
        x, v = self._close(self.seg_end - self.tau)
        self.t = self.seg_end
        self._start_phase(self.contact, self.seg_end, x, v)

    def _books(self):
        # dissipation and external work of the current phase up to the current time
        d, wk = self._segment_energy(self.t - self.tau)
        return self.dissipated + d, self.impact_loss, self.external_work + wk

    def point(self):
        # one evaluation of the closed form for the state and the books (the rows of a closed-form
        # evaluation are independent, so this is bit-identical to _state_xv and _books)
        x, v, d, wk = self._at(self.t - self.tau)
        return x, v, (self.dissipated + d, self.impact_loss, self.external_work + wk)

    # ------------------------------------------------------------------ batched outputs
    def advance_through(self, times) -> tuple[list, bool, str]:
        """:meth:`ImpactSolver.advance_through`: compiled whole where droopstop.kernel.exact's ExactRun
        takes the run (its numbers are this method's, bit for bit), else
        :meth:`advance_through_reference`."""
        got = self._compiled_run(times, columns=False)
        return self.advance_through_reference(times) if got is None else got

    def advance_through_columns(self, times):
        """:meth:`advance_through` with its snapshots as one droopstop.drop.SnapshotColumns where the
        compiled run takes it (a list of tuples where it falls back on the way), or None where it
        does not take the run (nothing done)."""
        return self._compiled_run(times, columns=True)

    def _compiled_run(self, times, columns: bool):
        """droopstop.kernel.exact's ExactRun of the advance through ``times``, or None where it does not
        take the run (nothing done)."""
        run = exact_run()
        phases = None if run is None else run.serves(self)
        return None if phases is None else run.advance_through(self, times, phases, columns=columns)

    def advance_through_reference(self, times) -> tuple[list, bool, str]:
        """:meth:`ImpactSolver.advance_through` with the outputs between events in one evaluation.

        After each advance the solver knows its current search window and the window's first event
        (or none).  The advances to the following output times that stay short of that event, the
        window's end and the load segment's end change nothing but the time (:meth:`_step_impl`'s
        rules, emulated with its own arithmetic, counters included), so their points are evaluated
        together: one closed-form evaluation of all their times (the rows of a closed-form
        evaluation are independent, so each is bit-identical to :meth:`point`'s).
        """
        snaps = []
        times = [float(tk) for tk in times]
        i, n = 0, len(times)
        while i < n:
            ok, msg = self.advance_to(times[i])
            if not ok:
                return snaps, False, msg
            snaps.append(self.snapshot())
            i += 1
            j, steps = self._plain_run(times, i)
            if j > i:
                snaps.extend(self._snapshots(times[i:j]))
                self.t = times[j - 1]
                self.n_steps += steps
                self._n_single += steps
                i = j
        return snaps, True, ""

    def _plain_run(self, times: list, i: int) -> tuple[int, int]:
        """(j, steps): times[i:j] are advances that change only the time (see advance_through), and
        the internal steps advance_to would take for them."""
        if self.status_flag != RUNNING or self.state_load is not None or self._window is None:
            return i, 0
        (searched, w_end), hit = self._window
        if searched != self.searched:
            return i, 0
        # _step_impl's rules for a plain step to t_goal: short of the window's event, or, without one,
        # within the window and short of a segment end that the window reaches
        if hit is not None:
            limit, inclusive = self.tau + hit[1], False  # plain while tau + s > t_goal
        elif w_end >= self.seg_end:
            limit, inclusive = self.seg_end, False  # (w_end >= seg_end and seg_end <= t_goal: its end)
        else:
            limit, inclusive = w_end, True  # plain while w_end >= t_goal
        t, steps, j, n = self.t, 0, i, len(times)
        min_spacing = self._min_spacing() if self.work_limit is not None else None
        while j < n:
            target = times[j]
            if not math.isfinite(target) or target < t:
                break  # (advance_to reports it)
            if min_spacing is not None and max(1, math.ceil((target - t) / min_spacing)) > self.work_limit:
                break  # (advance_to refuses it)
            k = 0
            while t < target:  # _advance_impl's loop: step(target - t) to t + (target - t)
                goal = t + (target - t)
                if not (goal < limit or (inclusive and goal == limit)):
                    return j, steps
                t = goal
                k += 1
            t = target
            steps += k
            j += 1
        return j, steps

    def _batch(self):
        """(the compiled batch of rows, this segment's handle), or None (no kernel, its sums not
        numpy's here, more than 128 modes, or modes without a point form)."""
        got = self._batch_handle
        if got is False:
            got = None
            scanner = exact_scan()
            usable = scanner is not None and scanner.numpy_sums and self.sol.m <= 128
            ops = self.sol.batch_operands() if usable else None
            if ops is not None:
                ph = self.system.phases[self.contact]
                en = np.array([self.f0, self.f1, self.f0 - ph.f, ph.omega**2])  # (_energy_terms')
                got = (scanner, scanner.batch(ops, en, self.sol.m))
            self._batch_handle = got
        return got

    def _snapshots(self, times: list) -> list:
        """Snapshots at ``times`` [s] in the current segment (each as :meth:`snapshot` there)."""
        fast = self._batch()
        if fast is not None:  # the same rows and books compiled (bit for bit: ExactScan.rows)
            Q, V, D, W = fast[0].rows(fast[1], self.sol, np.array([0.0] + [tk - self.tau for tk in times]))
            Q, V, D, W = Q[1:], V[1:], D[1:].tolist(), W[1:].tolist()
        else:
            s = np.array([0.0] + [tk - self.tau for tk in times])
            q, qd, iq = self._eval(s, integral=True)
            diss, work = self._energy_terms(s[1:, None], q, qd, iq)  # (_segment_energy's, row by row)
            Q, V = q[1:], qd[1:]
            # each row's sum is np.sum of the row's m terms (numpy sums a row of a C-ordered array as
            # that row alone: test_drop_numerics compares them with the point-by-point books)
            D, W = diss.sum(axis=1).tolist(), work.sum(axis=1).tolist()
        out = []
        for k, tk in enumerate(times):
            self.t = tk
            books = (self.dissipated + D[k], self.impact_loss, self.external_work + W[k])
            out.append(self._snap(Q[k].copy(), V[k].copy(), *books))
        return out

    # ------------------------------------------------------------------ state
    def _state_dict(self, with_events: bool = True):
        d = super()._state_dict(with_events)
        d.update(tau=self.tau, x0=self.x0.copy(), v0=self.v0.copy(), searched=self.searched)
        return d

    def _load_state_dict(self, d):
        super()._load_state_dict(d)
        self.tau = float(d["tau"])
        self.x0 = np.asarray(d["x0"], float).copy()
        self.v0 = np.asarray(d["v0"], float).copy()
        self._set_segment()
        self.searched = float(d["searched"])
