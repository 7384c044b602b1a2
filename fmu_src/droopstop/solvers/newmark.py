"""Newmark average-acceleration integration (beta = 1/4, gamma = 1/2; thesis ref. 28) with contact
located inside the step.

For the linear system of the current status, M x'' + C x' + K x = f(t), one step of size h is::

    K_eff a1 = f1 - C (v0 + h/2 a0) - K (x0 + h v0 + h^2/4 a0),   K_eff = M + h/2 C + h^2/4 K
    v1 = v0 + h/2 (a0 + a1),   x1 = x0 + h v0 + h^2/4 (a0 + a1)

i.e. z1 = A(h) z0 + B(h) f1 with z = [x, v, a]; A and B are built once per (status, h) from one
LU factorisation (``scipy.linalg.lu_factor``).  The scheme conserves the discrete energy
1/2 v^T M v + 1/2 x^T K x - f^T x exactly for constant f, and the damping loss of a step is exactly
h v_bar^T C v_bar with v_bar = (v0 + v1)/2, which is what the solver books as dissipation.

Contact: after a trial step the gap functions of the status are checked; on a sign change (or a dip
found from the cubic Hermite interpolant of the gap) the sub-step size h* where the gap is zero is
root-found with ``scipy.optimize.brentq`` on the Newmark map itself, the step is shortened to h*, the
status is switched (with the method's transfer of amplitudes), and the acceleration is recomputed
from equilibrium.  Switching exactly at a zero gap means the penalty spring never starts compressed,
so no energy is created at contact.
"""

from __future__ import annotations

import bisect
import math
import warnings
from collections import OrderedDict

import numpy as np
from scipy.linalg import LinAlgWarning
from scipy.linalg.lapack import dgetrf, dgetrs

from ..events import fired, first_hit, gap, hermite_dip, inside_hit, locate
from ..kernel import DECLINED, locator
from ..phase import FREE
from ..shared import lookup
from .base import RUNNING, ImpactSolver

__all__ = ["NewmarkSolver"]

ZENO_LIMIT = 200  # consecutive events closer than 1e-9 dt -> failure (contact chatter with no progress)
BLOCK = 64  # steps advanced at once through precomputed powers A^k when no event is near
#: a communication step of at most this many internal steps is taken in one product of a stacked
#: operator (_fast_block) when no event is near: swap_on's rule step makes a 5 ms step of the H-46
#: 26 internal steps and a 1 ms step of the model blade 17 (was 16 until issue 15)
FAST_STEPS = 32


def _lu_factor(a: np.ndarray):
    """scipy.linalg.lu_factor of a finite float64 matrix: the same LAPACK call (getrf), without the
    array checks and batch wrappers around it, which cost 10-20 us a call, more than the
    factorisation of these matrices (n <= 12): a step near an event solves a dozen of them."""
    lu, piv, info = dgetrf(a)
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of getrf (lu_factor)")
    if info > 0:
        warnings.warn(f"Diagonal number {info} is exactly zero. Singular matrix.", LinAlgWarning, stacklevel=2)
    return lu, piv


def _lu_solve(lu_piv, b: np.ndarray) -> np.ndarray:
    """scipy.linalg.lu_solve of a finite float64 right-hand side (getrs; see _lu_factor)."""
    x, info = dgetrs(lu_piv[0], lu_piv[1], b)
    if info != 0:
        raise ValueError(f"illegal value in argument {-info} of getrs (lu_solve)")
    return x


def _damping_root(ph, h: float) -> np.ndarray:
    """sqrt(h) L^T with C = L L^T (C is symmetric positive semi-definite), zero rows dropped: the
    damping loss of a step of mean velocity vbar is |sqrt(h) L^T vbar|^2."""
    if ph.diagonal:
        Lt = np.diag(np.sqrt(np.maximum(ph.c_diag, 0.0)))
    else:
        lam, Q = np.linalg.eigh(0.5 * (ph.C + ph.C.T))
        Lt = (Q * np.sqrt(np.maximum(lam, 0.0))).T
    keep = np.abs(Lt).max(axis=1) > 0 if Lt.size else np.zeros(0, bool)
    return np.sqrt(h) * Lt[keep]


def _block_rows(ph, Xk: np.ndarray, Lt: np.ndarray) -> np.ndarray:
    """The rows of a fast block (see NewmarkSolver._block_ops) for per-step matrices Xk
    (m + 1, 3n, 3n) of the states 0..m: per event its gap and its rate at each state, then the
    damping roots Lt of each step's mean velocity, then the last state."""
    n = ph.n
    rows = []
    for ev in ph.events:
        rows += [ev.row @ Xk[:, :n, :], ev.row @ Xk[:, n : 2 * n, :]]
    vbar = 0.5 * (Xk[:-1, n : 2 * n, :] + Xk[1:, n : 2 * n, :])  # (m, n, 3n)
    rows.append((Lt @ vbar).reshape(-1, Xk.shape[-1]))
    rows.append(Xk[-1])
    return np.vstack(rows)


class _LRU(OrderedDict):
    """A small least-recently-used cache of step operators."""

    def __init__(self, size: int):
        super().__init__()
        self.size = size

    def hit(self, key):
        value = self.get(key)
        if value is not None:
            self.move_to_end(key)
        return value

    def put(self, key, value):
        self[key] = value
        if len(self) > self.size:
            self.popitem(last=False)
        return value


class NewmarkSolver(ImpactSolver):
    """Newmark integration of any non-exact method of :class:`~droopstop.dynamics.ImpactSystem`."""

    name = "newmark"
    _cache_size = 16
    #: operators shared with identical solvers in this process (:mod:`droopstop.shared`), or None
    shared = None
    #: set by the compiled step (droopstop.kernel) when it declined the next interval because an
    #: event may be inside: the one-product attempt (_fast_block) would only build the interval's
    #: stacked operator to find the same; the caller clears it after the interval
    event_expected = False
    #: set by the compiled step for the rest of an interval after an event (droopstop.kernel's
    #: KernelStep._rest): block_runner(h, m) takes up to m event-free steps of size h [s] its own way
    #: and returns how many it took; advance_through and _finish then use it for their blocks
    block_runner = None

    #: Costs of the work units (measured on this project's 2-core machine while it ran other jobs,
    #: benchmarks/bench_limits.py; idle it is 2-8x faster): an internal step costs about
    #: BLOCK_COST_S + FLOP_COST_S (3 n)^2 seconds for n coordinates when taken in a block (3 us for
    #: n = 4, 55-65 us for n = 49) and SINGLE_COST_S + FLOP_COST_S (3 n)^2 when taken singly near an
    #: event (80-135 us).
    BLOCK_COST_S = 3.0e-6
    SINGLE_COST_S = 1.0e-4
    FLOP_COST_S = 2.5e-9

    @classmethod
    def work_limit_for(cls, system, budget_s: float) -> tuple[int, int]:
        """(work limit in block-step equivalents, weight of a single step) for ``budget_s`` seconds."""
        n = max(ph.n for ph in system.phases.values())
        flops = cls.FLOP_COST_S * (3 * n) ** 2
        block, single = cls.BLOCK_COST_S + flops, cls.SINGLE_COST_S + flops
        return max(100, int(budget_s / block)), max(1, math.ceil(single / block))

    def _init_state(self, w0, v0, status0):
        if self.dt is None:
            self.dt = self.system.thesis_dt()
        # operator caches, keyed by the phase's key (status and configuration) and the step
        self._ops = _LRU(self._cache_size)  # (phase key, h) -> one-step operator
        self._pows = _LRU(4)  # (phase key, h) -> powers A^1..A^k
        self._fast = _LRU(4)  # (phase key, h, m) -> stacked operator of an m-step block
        self._h_last = 0.0  # step of the last planned interval [s]
        self._held_gen = {}  # phase key -> generalised held load T^T f_held (see hold_load)
        x, v = self.system.project_physical(status0, w0, v0)
        self._set_xv(status0, x, v)
        self._zeno = 0

    # ------------------------------------------------------------------ helpers
    def _f_ext(self, phase, t):
        if not self.loads.active:
            return None
        return phase.T.T @ self.loads(t)

    def _held(self, ph):
        """Generalised held load T^T f_held of phase ``ph`` (None without a held load)."""
        if self.f_held is None:
            return None
        g = self._held_gen.get(ph.key)
        if g is None:
            g = self._held_gen[ph.key] = ph.T.T @ self.f_held
        return g

    def _set_xv(self, status, x, v):
        ph = self.system.phases[status]
        fe = self._f_ext(ph, self.t)
        g = self._held(ph)
        if g is not None:
            fe = g if fe is None else fe + g
        a = ph.acceleration(x, v, fe)
        self.contact = status
        self.z = np.concatenate([x, v, a])

    def _event_load(self, ev, t: float) -> float:
        """load_row . F of an event whose gap depends on the load (0 otherwise): F the held load and
        the external load at time t [s]."""
        lr = ev.load_row
        if lr is None:
            return 0.0
        out = 0.0 if self.f_held is None else float(lr @ self.f_held)
        if self.loads.active:
            out += float(lr @ self.loads(t))
        return out

    def _hold_impl(self):
        # the equilibrium acceleration changes with the load (and with the phase matrices)
        self._held_gen = {}
        x, v = self._state_xv()
        self._set_xv(self.contact, x.copy(), v.copy())

    def _reconfigure_impl(self):
        x, v = self._state_xv()
        self._set_xv(self.contact, x.copy(), v.copy())

    def _release_impl(self, x, v):
        self._set_xv(FREE, x, v)

    def _settle_impl(self, x, v):
        self._set_xv(self.contact, x, v)

    def _state_xv(self):
        n = self.system.phases[self.contact].n
        return self.z[:n], self.z[n : 2 * n]

    def _operator(self, status: int, h: float, cache: bool = True):
        """(A (3n,3n), B (3n,n), c (3n,)) of one Newmark step of size h in ``status``."""
        ph = self.system.phases[status]
        key = (ph.key, h)
        op = self._ops.hit(key)
        if op is None:
            op = lookup(self.shared, "ops", key, lambda: self._build_operator(ph, h))
            if cache:
                self._ops.put(key, op)
        return op

    def _build_operator(self, ph, h: float):
        """(A, B, c) of :meth:`_operator` for phase ``ph`` and step ``h`` [s] (one factorisation)."""
        n = ph.n
        M, C, K = ph.M, ph.C, ph.K
        self.n_factorizations += 1
        loc = None if ph.diagonal else locator()
        if loc is not None:
            # the same arithmetic compiled (droopstop.kernel.Locator.operator, bit for bit this one):
            # a run-up builds an operator at every rotor-speed level, 44 us here, 5 us there
            op = loc.operator(ph, h)
            if op is not None:
                return op
        Keff = M + 0.5 * h * C + 0.25 * h * h * K
        if ph.diagonal:
            inv = 1.0 / np.diag(Keff)
            G_x = -(inv * np.diag(K))[:, None] * np.eye(n)
            G_v = -(inv * (np.diag(C) + h * np.diag(K)))[:, None] * np.eye(n)
            G_a = -(inv * (0.5 * h * np.diag(C) + 0.25 * h * h * np.diag(K)))[:, None] * np.eye(n)
            Kinv = np.diag(inv)
        else:
            lu = _lu_factor(Keff)
            G_x = -_lu_solve(lu, K)
            G_v = -_lu_solve(lu, C + h * K)
            G_a = -_lu_solve(lu, 0.5 * h * C + 0.25 * h * h * K)
            Kinv = _lu_solve(lu, np.eye(n))
        eye = np.eye(n)
        A = np.zeros((3 * n, 3 * n))
        # a1 row block
        A[2 * n :, :n] = G_x
        A[2 * n :, n : 2 * n] = G_v
        A[2 * n :, 2 * n :] = G_a
        # v1 = v0 + h/2 (a0 + a1)
        A[n : 2 * n, :n] = 0.5 * h * G_x
        A[n : 2 * n, n : 2 * n] = eye + 0.5 * h * G_v
        A[n : 2 * n, 2 * n :] = 0.5 * h * (eye + G_a)
        # x1 = x0 + h v0 + h^2/4 (a0 + a1)
        A[:n, :n] = eye + 0.25 * h * h * G_x
        A[:n, n : 2 * n] = h * eye + 0.25 * h * h * G_v
        A[:n, 2 * n :] = 0.25 * h * h * (eye + G_a)
        B = np.vstack([0.25 * h * h * Kinv, 0.5 * h * Kinv, Kinv])
        return A, B, B @ ph.f

    def _trial(self, status, z0, t0, h, cache=True):
        """Newmark step of size h from z0: the cached operator for regular steps, the direct formula
        (one factorisation, one solve) for the one-off sub-steps of event location."""
        ph = self.system.phases[status]
        if not cache and (ph.key, h) not in self._ops:
            return self._direct(status, z0, t0, h)
        A, B, c = self._operator(status, h, cache)
        z1 = A @ z0 + c
        fe = None
        if self.loads.active:
            fe = self._f_ext(ph, t0 + h)
            z1 = z1 + B @ fe
        g = self._held(ph)
        if g is not None:
            z1 = z1 + B @ g
        return z1, fe

    def _direct(self, status, z0, t0, h):
        ph = self.system.phases[status]
        n = ph.n
        x0, v0, a0 = z0[:n], z0[n : 2 * n], z0[2 * n :]
        f1 = ph.f
        fe = None
        if self.loads.active:
            fe = self._f_ext(ph, t0 + h)
            f1 = f1 + fe
        g = self._held(ph)
        if g is not None:
            f1 = f1 + g
        self.n_factorizations += 1
        if ph.diagonal:
            c, k = ph.c_diag, ph.omega * ph.omega
            a1 = (f1 - c * (v0 + 0.5 * h * a0) - k * (x0 + h * v0 + 0.25 * h * h * a0)) / (
                1.0 + 0.5 * h * c + 0.25 * h * h * k
            )
        else:
            rhs = f1 - ph.C @ (v0 + 0.5 * h * a0) - ph.K @ (x0 + h * v0 + 0.25 * h * h * a0)
            a1 = _lu_solve(_lu_factor(ph.M + 0.5 * h * ph.C + 0.25 * h * h * ph.K), rhs)
        v1 = v0 + 0.5 * h * (a0 + a1)
        x1 = x0 + h * v0 + 0.25 * h * h * (a0 + a1)
        return np.concatenate([x1, v1, a1]), fe

    # ------------------------------------------------------------------ block stepping
    def _powers(self, status: int, h: float, m: int):
        """Stacked A^1..A^m ((m*3n, 3n), built lazily up to BLOCK) and the particular parts (m, 3n)
        of m constant-load steps of size h."""
        key = (self.system.phases[status].key, h)
        pw = self._pows.hit(key)
        if pw is None:

            def build():
                A, _, c = self._operator(status, h)
                size = A.shape[0]
                new = [np.empty((BLOCK, size, size)), np.empty((BLOCK, size)), 1, A, c, None, 0]
                new[0][0], new[1][0] = A, c
                return new

            pw = self._pows.put(key, lookup(self.shared, "pows", key, build))
        P, S, built, A, c = pw[:5]
        for k in range(built, m):
            P[k] = A @ P[k - 1]
            S[k] = A @ S[k - 1] + c
        pw[2] = max(built, m)
        size = A.shape[0]
        return P[:m].reshape(m * size, size), S[:m]

    def _sums(self, status: int, h: float, m: int):
        """Stacked Q_k = I + A + ... + A^(k-1), k = 1..m ((m*3n, 3n)): the particular part of k steps
        under an extra constant load of particular part c_g is Q_k c_g (a held load, hold_load)."""
        self._powers(status, h, m)
        pw = self._pows.hit((self.system.phases[status].key, h))
        P, A = pw[0], pw[3]
        size = A.shape[0]
        if pw[5] is None:
            pw[5] = np.empty((BLOCK, size, size))
            pw[5][0] = np.eye(size)
            pw[6] = 1
        Q, built = pw[5], pw[6]
        for k in range(built, m):
            Q[k] = Q[k - 1] + P[k - 1]
        pw[6] = max(built, m)
        return Q[:m].reshape(m * size, size)

    def _block_ops(self, status: int, h: float, m: int):
        """Everything an event-free block of m steps of size h needs from z0, as ONE stacked
        operator (the FMU's per-step path: one matrix-vector product per communication step).

        Returns (W (r, 3n), w (r,), n_ev, n_u): W z0 + w stacks, per event, its gap before and after
        steps 1..m, then its rate likewise (2 (m + 1) rows each); then u_k = sqrt(h) L^T vbar_k for
        steps k = 1..m, with C = L L^T and vbar_k = (v_{k-1} + v_k)/2 the step's mean velocity, so
        that the dissipation of the block h sum_k vbar_k^T C vbar_k is u . u (n_u rows); then z_m.
        """
        ph = self.system.phases[status]
        key = (ph.key, h, m)
        op = self._fast.hit(key)
        if op is None:
            op = self._fast.put(key, lookup(self.shared, "fast", key, lambda: self._build_block_ops(status, h, m)))
        return op

    def _build_block_ops(self, status: int, h: float, m: int) -> list:
        """The stacked operator of :meth:`_block_ops`."""
        ph = self.system.phases[status]
        n = ph.n
        P, S = self._powers(status, h, m)
        size = 3 * n
        # states 0..m: z_k = P_k z0 + S_k with P_0 = I, S_0 = 0
        Pk = np.concatenate([np.eye(size)[None], P.reshape(m, size, size)], axis=0)
        Sk = np.concatenate([np.zeros((1, size)), S], axis=0)
        offs = []
        for ev in ph.events:
            offs += [Sk[:, :n] @ ev.row + ev.off, Sk[:, n : 2 * n] @ ev.row]
        Lt = _damping_root(ph, h)
        vbar_off = 0.5 * (Sk[:-1, n : 2 * n] + Sk[1:, n : 2 * n])  # (m, n)
        n_u = m * len(Lt)
        offs.append((vbar_off @ Lt.T).reshape(n_u))
        offs.append(Sk[-1])
        W = np.ascontiguousarray(_block_rows(ph, Pk, Lt))
        # the damping root is kept for the held-load rows, built when a held load first needs them
        return [W, np.concatenate(offs), len(ph.events), n_u, Lt, None]

    def _held_rows(self, op, status, h, m):
        """R B with R B g the contribution of a held generalised load g (particular part c_g = B g
        per step) to the rows of the fast block: the block's rows applied to Q_0 = 0, Q_1, .., Q_m."""
        if op[5] is None:
            ph = self.system.phases[status]
            size = 3 * ph.n
            Q = self._sums(status, h, m).reshape(m, size, size)
            Qk = np.concatenate([np.zeros((1, size, size)), Q], axis=0)
            _, B, _ = self._operator(status, h)
            op[5] = np.ascontiguousarray(_block_rows(ph, Qk, op[4]) @ B)
        return op[5]

    def _fast_block(self, h: float, m: int) -> bool:
        """All m steps of an event-free block at once, or nothing (False) when an event may be
        inside; same step rule and event scan as :meth:`_block` (the dissipation is the same sum,
        evaluated as u . u, see :meth:`_block_ops`).  Kept to a handful of array operations: at
        one call per FMU communication step, numpy's per-call overhead is what costs."""
        ph = self.system.phases[self.contact]
        op = self._block_ops(self.contact, h, m)
        W, w, n_ev, n_u = op[:4]
        y = W @ self.z
        y += w
        g = self._held(ph)
        if g is not None:
            y += self._held_rows(op, self.contact, h, m) @ g
        r = 2 * (m + 1) * n_ev
        if n_ev:
            gd = y[:r].tolist()
            if not math.isfinite(sum(gd)):
                return False
            for e, ev in enumerate(ph.events):
                b = 2 * (m + 1) * e
                G, D = gd[b : b + m + 1], gd[b + m + 1 : b + 2 * (m + 1)]
                if ev.load_row is not None:
                    lo = self._event_load(ev, self.t)
                    G = [gk + lo for gk in G]
                if first_hit(ev, G[1:], D[1:], G[0], D[0], h, m) < m:
                    return False
        u = y[r : r + n_u]
        diss = float(u @ u)
        z1 = y[r + n_u :]
        if not (math.isfinite(diss) and math.isfinite(float(z1.sum()))):
            return False
        self.dissipated += diss
        if g is not None:
            self.external_work += float(g @ (z1[: ph.n] - self.z[: ph.n]))
        self.z = z1.copy()
        self.n_steps += m
        return True

    def _block(self, h: float, m: int, keep=None) -> int:
        """Advance up to ``m`` event-free steps of size h at once; returns how many were committed
        (fewer than m when the next step may contain an event, which the caller then takes singly).

        ``keep`` (optional list of step indices 1..m) collects snapshots after those steps as
        (index, x, v, dissipated) tuples in ``self._kept``.
        """
        ph, P, S, Q, B, g = self._block_operands(h, m)
        n = ph.n
        z0 = self.z
        loc = locator()
        got = None if loc is None else loc.block(self, ph, h, m, P, S, Q, B, g)
        if got is None:
            got = self._scan(ph, h, m, P, S, Q, B, g)
        Z, j, step_diss = got
        if j == 0:
            return 0
        X, V = Z[:, :n], Z[:, n : 2 * n]
        if keep:
            cum = self.dissipated + np.cumsum(step_diss)
            for i in keep:
                if i <= j:
                    self._kept.append((i, X[i - 1].copy(), V[i - 1].copy(), float(cum[i - 1])))
        self.dissipated += float(step_diss.sum())
        if g is not None:
            self.external_work += float(g @ (Z[j - 1, :n] - z0[:n]))
        self.z = Z[j - 1].copy()
        self.n_steps += j
        return j

    def _run_blocks(self, h: float, k: int, total: int, marks):
        """advance_through's blocks from step k of a run of ``total`` steps of size h [s], one after
        another, compiled (droopstop.kernel.Locator.blocks: each is _block's arithmetic, and the
        books and snapshots at the output steps ``marks`` as _block keeps them): (steps taken,
        snapshot rows [x, v, dissipated, external work]); None where it does not serve (the blocks
        then run one by one here).  A :attr:`block_runner` takes them instead, when one is set and
        no snapshot is wanted."""
        if self.block_runner is not None and not len(marks):
            return self.block_runner(h, total - k), []
        loc = locator()
        if loc is None:
            return None
        ph, P, S, Q, B, g = self._block_operands(h, min(BLOCK, total - k))
        return loc.blocks(self, ph, h, k, total, BLOCK, marks, P, S, Q, B, g)

    def _block_operands(self, h: float, m: int):
        """(phase, P, S, Q, B, g) of blocks of up to m steps of size h [s] in the current status:
        the powers and particular parts (_powers), and with a held load g its sums Q (_sums) and
        the operator's B; Q, B, g None without one."""
        ph = self.system.phases[self.contact]
        P, S = self._powers(self.contact, h, m)
        g = self._held(ph)
        B = Q = None
        if g is not None:
            _, B, _ = self._operator(self.contact, h)
            Q = self._sums(self.contact, h, m)
        return ph, P, S, Q, B, g

    def _scan(self, ph, h, m, P, S, Q, B, g):
        """The reference of _block's arithmetic (droopstop.kernel.Locator.block compiles it): the
        states after steps 1..m (m, 3n), the steps j before the first that may hold an event, and
        the damping loss of steps 1..j (j,)."""
        n = ph.n
        z0 = self.z
        Z = (P @ z0).reshape(m, 3 * n) + S
        if g is not None:
            Z += (Q @ (B @ g)).reshape(m, 3 * n)
        if not np.isfinite(Z).all():
            return Z, 0, None  # let the single step report the failure
        X, V = Z[:, :n], Z[:, n : 2 * n]
        j = m
        for ev in ph.events:
            # a block is a handful of steps: scan the gap and its rate as Python floats
            lo = self._event_load(ev, self.t)  # blocks run without external loads: a constant
            G = (X @ ev.row + ev.off + lo).tolist()  # summed as _gap and _fast_block do
            D = (V @ ev.row).tolist()
            gp = float(ev.row @ z0[:n]) + ev.off + lo
            j = first_hit(ev, G, D, gp, float(ev.row @ z0[n : 2 * n]), h, j)
        if j == 0:
            return Z, 0, None
        Vp = np.empty((j, n))
        Vp[0] = z0[n : 2 * n]
        Vp[1:] = V[: j - 1]
        vbar = 0.5 * (Vp + V[:j])
        if ph.diagonal:
            step_diss = h * ((vbar * vbar) @ ph.c_diag)
        else:
            step_diss = h * np.einsum("ki,ij,kj->k", vbar, ph.C, vbar)
        return Z, j, step_diss

    def advance_through(self, times, record: bool = True):
        """Advance through increasing output times, snapshot at each (see the base class).

        Step plan, the same whether the times come one by one (:meth:`advance_to`, the FMU) or all
        at once (:func:`~droopstop.drop.simulate_drop`): an interval [t, T] starting on an output
        time is split into n = ceil((T - t)/dt) equal steps h; after an event inside it, the rest
        of the interval continues with the same h and a last shorter step lands on T.  Runs of
        intervals with the same h are advanced in blocks of up to BLOCK steps.
        """
        if self.loads.active:
            return super().advance_through(times)
        tarr = np.asarray(times, dtype=float)
        times = tarr.tolist()
        snaps: list = []
        i = 0
        while i < len(times):
            if self.status_flag != RUNNING:
                return snaps, False, self.message
            if times[i] < self.t - 1e-12 * max(1.0, abs(self.t)):
                return snaps, False, f"target time {times[i]!r} s is before the current time {self.t!r} s"
            if times[i] <= self.t:
                if record:
                    snaps.append(self.snapshot())
                i += 1
                continue
            t_anchor = self.t
            n0, h = self._plan(times[i])
            # cumulative step counts at times[i], times[i+1], ... while the step stays the same
            if i + 1 < len(times):
                gaps = np.diff(tarr[i : i + 4096])
                nj = np.maximum(1, np.ceil(gaps / self.dt * (1.0 - 1e-12)).astype(int))
                same = np.abs(gaps / nj - h) <= 1e-9 * h
                n_same = len(same) if np.all(same) else int(np.argmin(same))
                marks = [n0] + (n0 + np.cumsum(nj[:n_same])).tolist()
            else:
                marks = [n0]
            total = marks[-1]
            k = 0  # steps done in this run
            m_idx = 0  # next mark
            while k < total:
                m = min(BLOCK, total - k)
                run = self._run_blocks(h, k, total, marks[m_idx:] if record else []) if m > 1 else None
                if run is not None:
                    # the blocks up to the next step that may hold an event (or up to the last step,
                    # which the reference takes singly), compiled (Locator.blocks)
                    done, kept = run
                    nn = self.system.phases[self.contact].n
                    for row in kept:
                        self.t = times[i + m_idx]
                        x, v = row[:nn].copy(), row[nn : 2 * nn].copy()
                        snaps.append(self._snap(x, v, float(row[-2]), self.impact_loss, float(row[-1])))
                        m_idx += 1
                else:
                    hi = bisect.bisect_right(marks, k + m, lo=m_idx)
                    keep = [mk - k for mk in marks[m_idx:hi]] if record else None
                    self._kept = []
                    done = self._block(h, m, keep) if m > 1 else 0
                    for _idx, x, v, diss in self._kept:
                        self.t = times[i + m_idx]
                        snaps.append(self._snap(x, v, diss, self.impact_loss, self.external_work))
                        m_idx += 1
                if not record:
                    m_idx = bisect.bisect_right(marks, k + done, lo=m_idx)
                k += done
                self.t = t_anchor + k * h
                if k >= total:
                    break
                if run is None and done == m:
                    continue  # an event-free block: the next one scans on from its end
                # the next step may hold an event: take it singly
                before = len(self.events)
                ok, msg = self.step(h)
                if not ok:
                    return snaps, False, msg
                if len(self.events) != before:
                    # finish the current interval from the event time with the same h
                    T = times[i + m_idx]
                    ok, msg = self._finish(T, h)
                    if not ok:
                        return snaps, False, msg
                    if record:
                        snaps.append(self.snapshot())
                    m_idx += 1
                    break
                k += 1
                self.t = t_anchor + k * h
                if k == marks[m_idx]:
                    self.t = times[i + m_idx]
                    if record:
                        snaps.append(self.snapshot())
                    m_idx += 1
            else:
                self.t = times[i + len(marks) - 1]
            if k >= total:
                self.t = times[i + len(marks) - 1]
            i += m_idx
        return snaps, True, ""

    def _finish(self, T: float, h: float):
        """From an event time to output time T: steps of h (blocks where possible), the last one
        shortened to land exactly on T; further events inside are handled the same way."""
        while self.t < T and self.status_flag == RUNNING:
            rem = T - self.t
            n_full = int(np.floor(rem / h * (1.0 + 1e-12)))
            if n_full >= 1 and rem - n_full * h <= 1e-9 * h:
                n_full -= 1  # the remainder is round-off: let the last step land on T
            t0 = self.t
            k = 0
            while k < n_full:
                m = min(BLOCK, n_full - k)
                run = self._run_blocks(h, k, n_full, []) if m > 1 else None
                if run is not None:
                    done = run[0]  # the blocks up to a step that may hold an event, compiled
                else:
                    done = self._block(h, m) if m > 1 else 0
                k += done
                self.t = t0 + k * h
                if k >= n_full:
                    break
                if run is None and done == m:
                    continue  # an event-free block: the next one scans on from its end
                before = len(self.events)
                ok, msg = self.step(h)
                if not ok:
                    return False, msg
                if len(self.events) != before:
                    break  # new event: re-plan the remainder from its time
                k += 1
                self.t = t0 + k * h
            else:
                before = len(self.events)
                ok, msg = self.step(T - self.t)
                if not ok:
                    return False, msg
                if len(self.events) == before:
                    self.t = T
        return self.status_flag == RUNNING, self.message

    def _plan(self, T: float):
        """(n, h) of the interval [t, T]: n = ceil((T - t)/dt) equal steps h."""
        n0 = max(1, math.ceil((T - self.t) / self.dt * (1.0 - 1e-12)))
        h = (T - self.t) / n0
        if abs(h - self._h_last) <= 1e-9 * h:
            # the same step as before up to round-off of the times: keep it exactly (as a run of
            # equal intervals in advance_through does), so its operators are reused, not rebuilt
            h = self._h_last
        self._h_last = h
        return n0, h

    def _advance_impl(self, t_target: float):
        if self.loads.active:
            return super()._advance_impl(t_target)  # step by step: the load changes every step
        if self.status_flag == RUNNING and self.t < t_target:
            # one communication step without an event (the FMU's common case): the same plan as
            # advance_through, its block taken in one product.  Its operator is built only for a
            # step that repeats (a master varying its step every time would pay for it in vain)
            prev = self._h_last
            n0, h = self._plan(t_target)
            key = self.system.phases[self.contact].key
            fast = 1 < n0 <= FAST_STEPS and (h == prev or (key, h, n0) in self._fast) and not self.event_expected
            if fast and self._fast_block(h, n0):
                self.t = t_target
                return True, ""
        _, ok, msg = self.advance_through([t_target], record=False)
        return ok, msg

    work_unit = "internal-step units"  # a block step counts 1, a single step single_step_weight

    def max_span(self) -> float:
        if self.work_limit is None:
            return math.inf
        return max(0, self.work_limit - (self.single_step_weight - 1)) * self.dt

    def _work_needed(self, t_target: float) -> int:
        n = super()._work_needed(t_target)
        # event-free, advance_through takes blocks of up to BLOCK steps and at most one step singly
        # (the last of an interval, when one step is left after the blocks)
        return n + (self.single_step_weight - 1)

    # ------------------------------------------------------------------ the step
    def _step_impl(self, h):
        ph = self.system.phases[self.contact]
        z0, t0 = self.z, self.t
        # a one-off step (the last, shorter step to an output time after an event) is taken
        # directly rather than building and caching an operator that will not be used again
        cache = h == self._h_last or h == self.dt
        loc = locator()
        got = loc.single(self, ph, z0, h, cache) if loc is not None and not self.loads.active else None
        if got is not None:
            # the same arithmetic compiled (droopstop.kernel's Locator.single: the trial step, the
            # first event, the state kept and its books, which are committed here as _commit does)
            k, z1, res = got
            if k == -3:
                return False, f"non-finite state after a step of {h:.3g} s at t = {t0:.9g} s"
            h_kept, diss, work = res.tolist()
            self.dissipated += diss
            if self.f_held is not None:
                self.external_work += work
            self.z = z1
            self.t = self.t + h_kept
            ev = None if k < 0 else ph.events[k]
        else:
            z1, fe1 = self._trial(self.contact, z0, t0, h, cache=cache)
            if not np.all(np.isfinite(z1)):
                return False, f"non-finite state after a step of {h:.3g} s at t = {t0:.9g} s"
            hit = self._first_event(ph, z0, z1, h)
            if hit is None:
                self._commit(ph, z0, z1, h, fe1)
                ev = None
            else:
                ev, h_kept, z_star, fe_star = hit
                self._commit(ph, z0, z_star, h_kept, fe_star)
        if ev is None:
            self._zeno = 0
            return True, ""
        self._zeno = self._zeno + 1 if h_kept < 1e-9 * self.dt else 0
        if self._zeno > ZENO_LIMIT:
            return False, f"contact chatter without progress at t = {self.t:.9g} s ({ZENO_LIMIT} events in a row)"
        self._switch(ph, ev)
        return True, f"{ev.kind} ({ev.stop}) at t = {self.t:.9g} s"

    def _commit(self, ph, z0, z1, h, fe1):
        n = ph.n
        vbar = 0.5 * (z0[n : 2 * n] + z1[n : 2 * n])
        self.dissipated += h * float(vbar @ (ph.C @ vbar))
        if fe1 is not None:
            fe0 = self._f_ext(ph, self.t)
            self.external_work += float((z1[:n] - z0[:n]) @ (0.5 * (fe0 + fe1)))
        g = self._held(ph)
        if g is not None:
            self.external_work += float(g @ (z1[:n] - z0[:n]))
        self.z = z1
        self.t = self.t + h

    def _gap(self, ev, x, t: float) -> float:
        """The event's gap at coordinates x and time t [s]."""
        return gap(ev, x, self._event_load(ev, t))

    def _first_event(self, ph, z0, z1, h):
        """Earliest event in (0, h]: (event, h*, z*, f_ext*) or None.  Compiled (droopstop.kernel's
        Locator: the same rules, scipy's brentq on the same sub-step map) where it is available
        and no external load acts; the Python below is the reference."""
        loc = locator()
        if loc is not None and not self.loads.active:
            got = loc.first_event(self, ph, z0, z1, h)
            if got is not DECLINED:
                return got
        n = ph.n
        best = None
        t0 = self.t
        for ev in ph.events:
            g0 = self._gap(ev, z0[:n], t0)
            g1 = self._gap(ev, z1[:n], t0 + h)
            bracket = None
            r0, r1 = float(ev.row @ z0[n : 2 * n]), float(ev.row @ z1[n : 2 * n])
            inside = inside_hit(ev, g0, r0, g1, r1)
            if inside is not False:
                # inside the stop (a truncated release projection): contact as soon as the blade
                # stops moving out of it
                if inside is None:
                    continue
                h_star = 0.0 if inside == "now" else self._locate(ev, z0, (0.0, h), which="rate")
                if best is None or h_star < best[1]:
                    best = (ev, h_star)
                continue
            if fired(ev.falling, g0, g1):
                bracket = (0.0, h)
            else:
                # a dip inside the step: cubic Hermite interpolant of the gap from values and rates
                s = hermite_dip(g0, g1, r0 * h, r1 * h, ev.falling)
                if s is not None:
                    zs, _ = self._trial(self.contact, z0, self.t, s * h, cache=False)
                    if fired(ev.falling, g0, self._gap(ev, zs[:n], t0 + s * h)):
                        bracket = (0.0, s * h)
            if bracket is None:
                continue
            h_star = self._locate(ev, z0, bracket)
            if best is None or h_star < best[1]:
                best = (ev, h_star)
        if best is None:
            return None
        ev, h_star = best
        if h_star == 0.0:
            return ev, 0.0, z0, None
        z_star, fe = self._trial(self.contact, z0, self.t, h_star, cache=False)
        return ev, h_star, z_star, fe

    def _locate(self, ev, z0, bracket, which: str = "gap"):
        """Sub-step size where the gap (or, ``which='rate'``, the gap rate falling) crosses zero, on
        the side where the event has happened (:func:`droopstop.events.locate` on the Newmark map)."""
        n = self.system.phases[self.contact].n
        t0 = self.t
        sl = slice(0, n) if which == "gap" else slice(n, 2 * n)
        off = ev.off if which == "gap" else 0.0
        falling = ev.falling if which == "gap" else True
        loaded = which == "gap" and ev.load_row is not None

        def gap(hh):
            if hh <= 0.0:
                g = float(ev.row @ z0[sl]) + off
                return g + self._event_load(ev, t0) if loaded else g
            zz, _ = self._trial(self.contact, z0, t0, hh, cache=False)
            g = float(ev.row @ zz[sl]) + off
            return g + self._event_load(ev, t0 + hh) if loaded else g

        lo, hi = bracket
        g0 = gap(0.0)
        # the Newmark sub-step map need not be monotone in its step when stiff modes are unresolved
        # (omega h > 1): shrink the bracket to the first of 8 sub-intervals where the event happened
        ph = self.system.phases[self.contact]
        resolved = ph.diagonal and ph.omega is not None and hi * float(ph.omega.max()) < 1.0
        for k in range(1, 1 if resolved else 8):
            hk = lo + (hi - lo) * k / 8
            if fired(falling, g0, gap(hk)):
                hi = hk
                break
        g_hi = gap(hi)
        r = locate(gap, lo, hi, lambda r: fired(falling, g0, gap(r)), nudges=60)
        assert r < hi or fired(falling, g0, g_hi)
        return r

    def _switch(self, ph, ev):
        x, v = self._state_xv()
        x2, v2, rate, e_before, e_after = self.system.switch(ph.status, ev.target, x, v)
        self._set_xv(ev.target, x2, v2)
        self._record_event(ev.kind, ev.stop, rate, e_before, e_after)

    # ------------------------------------------------------------------ state
    def _state_dict(self, with_events: bool = True):
        d = super()._state_dict(with_events)
        d["z"] = self.z.copy()
        d["zeno"] = self._zeno
        d["dt"] = self.dt
        d["h_last"] = self._h_last
        return d

    def _load_state_dict(self, d):
        super()._load_state_dict(d)
        self.z = np.asarray(d["z"], float).copy()
        self._zeno = int(d["zeno"])
        self.dt = float(d["dt"])
        self._h_last = float(d["h_last"])

    def describe(self) -> str:
        return f"Newmark/{self.system.method} dt = {self.dt:.3g} s, " + super().describe()
