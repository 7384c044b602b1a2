"""The exact method's advance through output times compiled whole (issue 15): ``ds_exact_run`` in
step.c, for :meth:`droopstop.solvers.exact.ExactModalSolver.advance_through`.

Between events each mode follows its closed form (droopstop.solvers.exact)::

    q_r(s) = a_r + b_r s + e^(-sigma_r s) (A_r cos(omega_d,r s) + B_r sin(omega_d,r s))   (and kin)

and an event is the first root of its gap g(s) = row . q(s) + off in the search windows.  The call
takes the whole of it, from output time to output time and event to event: the segments'
coefficients, the windows (the compiled scan where it is certain, the reference's samples and
candidates where not), the refinement by scipy's brentq, the switches (ds_switch, the swap_on
family's projection) and the outputs' states and books.  It returns to Python only for a switch
not yet verified in the process (the Locator's first switch of each kind is the reference's) and
where the reference would raise or report (then the reference takes the rest).

Its numbers are the reference's, bit for bit: the same IEEE operations in the same order, numpy's
BLAS for "@" and numpy's pairwise sums (as the Locator and ExactScan already check), and libm's
exp, cos, sin, cexp, hypot and pow with numpy's complex product.  Those last are numpy's own only
where numpy's loops call libm and multiply complex numbers in the way step.c does, which a
self-test checks at first use (:meth:`ExactRun._self_test`, on each function and product for
operands of the ranges a drop meets and array lengths 1 to 1000).  Where it fails, or the run is
one the call does not take (a load table, a held or state load, a work limit, a critically damped
or damped rigid mode, the "inside the stop" rule, more than 128 modes or 64 events), the solver's
own Python path runs, as without the kernel.
"""

from __future__ import annotations

import ctypes
import logging

import numpy as np

from ..solvers.base import RUNNING
from . import _addr  # (an array's data address through its buffer: a third of a.ctypes.data's cost)

LOG = logging.getLogger("droopstop.kernel")

_D = ctypes.c_void_p
#: the largest modes and events per phase step.c takes (X_MAXM, its per-event arrays)
MAX_MODES, MAX_EVENTS = 128, 64
#: output rows: t, status, dissipated, impact loss, external work, contacts, last contact, x, v
ROW_HEAD = 7


class _XPhase(ctypes.Structure):
    _fields_ = (
        [(k, ctypes.c_int) for k in ("m", "simple", "n_ev", "nu", "no", "nr")]
        + [(k, _D) for k in ("iu", "io", "ir", "pos", "c", "wp2", "w2", "f", "sig", "wd", "w4")]
        + [(k, _D) for k in ("r1", "r2", "r21", "r14", "r24", "lre", "lim", "S", "W", "inv_w2")]
        + [(k, _D) for k in ("E", "eoff", "spacing", "falling", "target", "contact", "sw")]
        + [("horizon", ctypes.c_double)]
    )


class _XRun(ctypes.Structure):
    _fields_ = (
        [(k, ctypes.c_int) for k in ("contact", "n_contacts", "n_releases")]
        + [(k, ctypes.c_double) for k in ("t", "tau", "searched", "dissipated", "impact_loss", "external_work")]
        + [("last_contact", ctypes.c_double)]
        + [(k, ctypes.c_long) for k in ("n_steps", "n_samples", "n_windows", "n_uncertain")]
        + [("x0", _D), ("v0", _D)]
        + [(k, ctypes.c_int) for k in ("i", "n_times", "mx")]
        + [("rows", _D)]
        + [(k, ctypes.c_int) for k in ("n_events", "ev_cap")]
        + [("events", _D)]
        + [(k, ctypes.c_int) for k in ("why", "pending", "t_np")]
        + [("px", _D), ("pv", _D)]
    )


def _c(a, dtype=float):
    return np.ascontiguousarray(a, dtype=dtype)


class ExactRun:
    """ds_exact_run for one process (stateless apart from the self-test's verdict and its counters; a
    solver keeps its own context and phases' structs, see :meth:`advance_through`)."""

    #: events recorded per call (the call returns when its buffer is full, and goes on)
    EVENT_CAP = 256

    def __init__(self, lib, loc, scanner):
        lib.ds_exact_probe.restype = None
        lib.ds_exact_probe.argtypes = [ctypes.c_int, _D, _D, ctypes.c_int, _D]
        lib.ds_exact_configure.restype = None
        lib.ds_exact_configure.argtypes = [ctypes.c_int]
        lib.ds_exact_ctx_size.restype = ctypes.c_long
        lib.ds_exact_ctx_size.argtypes = []
        lib.ds_exact_run.restype = ctypes.c_int
        lib.ds_exact_run.argtypes = [_D] * 8
        self.lib, self.loc, self.scanner = lib, loc, scanner
        self._run = lib.ds_exact_run  # (the function object with its argtypes)
        self._ctx_size = int(lib.ds_exact_ctx_size())
        self.runs = 0  #: advances taken here (ExactModalSolver.advance_through calls)
        self.calls = 0  #: ds_exact_run calls (more than runs: a switch for Python, a full buffer)
        self.usable, self.why = self._self_test(lib)
        if not self.usable:
            LOG.info("the exact method's run is not compiled here (%s): its Python path runs", self.why)

    # ------------------------------------------------------------------ the self-test
    def _self_test(self, lib) -> tuple[bool, str]:
        """Whether libm's functions and step.c's complex product give numpy's numbers here, on draws of
        the operands a drop meets, in arrays of 1 to 1000 (numpy's loops may treat an array's body
        and its tail apart).  Sets the product's form (fused or not) for step.c."""
        if not (self.loc.numpy_bits and self.scanner.numpy_sums):
            return False, "scipy's BLAS or the pairwise sums are not numpy's here"
        rng = np.random.default_rng(16)
        lengths = [*range(1, 18), 31, 64, 127, 128, 1000]

        def probe(fn, x, y=None, out_len=None):
            x = _c(x)
            y = _c(x if y is None else y)
            out = np.empty(out_len or len(x))
            n = len(x) if fn < 6 else (len(x) if fn == 6 else len(x) // 2)
            lib.ds_exact_probe(fn, _addr(x), _addr(y), n, _addr(out))
            return out

        def mixed(a, b):  # (half of each kind, in random places)
            return np.concatenate([a, b])[rng.permutation(len(a) + len(b))][: len(a)]

        def spread(k):
            return rng.normal(size=k) * 10.0 ** rng.uniform(-6, 6, k)

        # numpy's values array by array (one per length), libm's in one probe of them all
        cases = {"exp": ([], [], None), "cos": ([], [], None), "sin": ([], [], None), "x**3": ([], [], None),
                 "x**4": ([], [], None), "hypot": ([], [], []), "cexp": ([], [], [])}  # fmt: skip
        for k in lengths:
            x = mixed(-rng.exponential(30.0, k), rng.uniform(-1e-3, 1e-3, k))
            cases["exp"][0].append(x), cases["exp"][1].append(np.exp(x))
            x = mixed(rng.uniform(0, 2e4, k), rng.uniform(0, 1e-2, k))
            cases["cos"][0].append(x), cases["cos"][1].append(np.cos(x))
            cases["sin"][0].append(x), cases["sin"][1].append(np.sin(x))
            x = rng.uniform(0, 1.5, k) * 10.0 ** rng.uniform(-6, 0, k)
            cases["x**3"][0].append(x), cases["x**3"][1].append(x**3)
            cases["x**4"][0].append(x), cases["x**4"][1].append(x**4)
            y = rng.normal(size=k) * 10.0 ** rng.uniform(-8, 2, k)
            cases["hypot"][0].append(x), cases["hypot"][2].append(y), cases["hypot"][1].append(np.hypot(x, y))
            re = mixed(-rng.exponential(30.0, k), rng.uniform(-1e-3, 1e-3, k))
            im = mixed(rng.uniform(0, 2e4, k), rng.uniform(0, 1e-2, k))
            cases["cexp"][0].append(re), cases["cexp"][2].append(im)
            cases["cexp"][1].append(np.exp(re + 1j * im).view(float))
        for fn, (name, (xs, want, ys)) in enumerate(cases.items()):
            x, w = np.concatenate(xs), np.concatenate(want)
            y = None if ys is None else np.concatenate(ys)
            if probe(fn, x, y, len(w)).tobytes() != w.tobytes():
                what = "numpy's complex exp" if name == "cexp" else f"numpy's {name}"
                return False, f"libm's {name} is not {what}"
        # the complex product: fused or plain, whichever is numpy's for every draw (else none)
        a_all, b_all, want_all = [], [], []
        for k in lengths:
            a, b = spread(k) + 1j * spread(k), spread(k) + 1j * spread(k)
            s = rng.uniform(0, 1, k)
            for bb, w in ((b, a * b), (s + 0j, a * s), (np.full(k, b[0]), a * b[0])):
                a_all.append(a), b_all.append(bb), want_all.append(w)
        a, b, want = (np.concatenate(v) for v in (a_all, b_all, want_all))
        for fused in (1, 0):
            lib.ds_exact_configure(fused)
            if probe(7, a.view(float), b.view(float), 2 * len(a)).tobytes() == want.view(float).tobytes():
                self.fused = fused
                return True, ""
        return False, "numpy's complex product is neither the plain nor the fused form here"

    # ------------------------------------------------------------------ eligibility and structs
    def serves(self, solver):
        """The structs of the phases ``solver``'s advance can reach, where ds_exact_run takes it
        (module docstring), else None."""
        if not self.usable or solver.status_flag != RUNNING or solver.work_limit is not None:
            return None
        loads = solver.loads
        if loads.table is not None or loads.callable is not None or solver.state_load is not None:
            return None
        if solver.f_held is not None or solver.system.config.omega != 0:
            return None
        return self._phases(solver)

    def _phase(self, solver, status):
        """The ds_xphase of ``status`` for ``solver`` (kept on the solver), or None where the call does
        not take the phase."""
        cache = solver.__dict__.setdefault("_xphases", {})
        ph = solver.system.phases[status]
        got = cache.get(status)
        if got is not None and got[2] is ph:
            self._switches(solver, status, got)
            return got
        from ..solvers.exact import WINDOW_SAMPLES, search_spacing

        if not ph.diagonal or ph.omega is None or not 1 <= len(ph.events) <= MAX_EVENTS:
            return None
        m = ph.n
        if m > MAX_MODES or any(ev.falling and ev.inside for ev in ph.events):
            return None
        st = solver._structure(ph)
        if len(st.i_crit) or len(st.i_rd):
            return None
        ints = {k: _c(v, np.intc) for k, v in (("iu", st.i_und), ("io", st.i_over), ("ir", st.i_rf), ("pos", st.pos))}
        arrays = {"c": st.c, "wp2": st.wp2, "w2": st.w2, "f": ph.f, "sig": st.sig, "wd": st.wd, "w4": st.w4_und}
        arrays.update(r1=st.r1, r2=st.r2, r21=st.r21, r14=st.r14, r24=st.r24)
        if st.simple:
            arrays.update(lre=st.lam.real, lim=st.lam.imag, S=st.S, W=st.W, inv_w2=st.inv_w2)
        arrays = {k: _c(v) for k, v in arrays.items()}
        spacing = [search_spacing(ph, ev) for ev in ph.events]
        rows = [ev.row for ev in ph.events]
        if not all(r.dtype == np.float64 and r.flags.c_contiguous and r.shape == (m,) for r in rows):
            return None  # (the products' operands are the reference's own arrays: dot1)
        E = (ctypes.c_void_p * len(rows))(*(_addr(r) for r in rows))
        per_event = {
            "eoff": _c([ev.off for ev in ph.events]),
            "spacing": _c(spacing),
            "falling": _c([int(ev.falling) for ev in ph.events], np.intc),
            "target": _c([ev.target for ev in ph.events], np.intc),
            "contact": _c([int(ev.kind == "contact") for ev in ph.events], np.intc),
        }
        sw = (ctypes.c_void_p * len(rows))()
        x = _XPhase(m=m, simple=int(st.simple), n_ev=len(rows), nu=len(st.i_und), no=len(st.i_over), nr=len(st.i_rf))
        for k, a in {**ints, **arrays, **per_event}.items():
            setattr(x, k, _addr(a) if a.size else None)
        x.E, x.sw = ctypes.addressof(E), ctypes.addressof(sw)
        x.horizon = WINDOW_SAMPLES * min(spacing)
        got = cache[status] = [x, (ints, arrays, per_event, E, rows, st), ph, sw, [0] * len(rows)]
        self._switches(solver, status, got)
        return got

    def _switches(self, solver, status, got) -> None:
        """The compiled switch of each event of ``status`` where the Locator has verified its kind in
        this process (Locator.switch_entry), else NULL (the call returns for Python's switch, which
        verifies it)."""
        loc = self.loc
        ph, sw, need = got[2], got[3], got[4]
        for e, ev in enumerate(ph.events):
            if sw[e]:
                continue
            entry, _ = loc.switch_entry(solver.system, status, ev.target)
            if entry and entry[3] in loc._switch_verified and entry[2][0].transfer:
                sw[e] = entry[0]
                need[e] = entry[2][2]
                got[1] += (entry,)  # (kept alive with the struct)

    def _phases(self, solver):
        """{status: struct entry} of every status the run can reach from the current one, or None."""
        out, todo = {}, [solver.contact]
        while todo:
            status = todo.pop()
            if status in out:
                continue
            got = self._phase(solver, status)
            if got is None:
                return None
            out[status] = got
            todo += [ev.target for ev in got[2].events]
        return out

    # ------------------------------------------------------------------ the run
    def advance_through(self, solver, times, phases, columns: bool = False) -> tuple:
        """ExactModalSolver.advance_through of ``solver`` (``phases``: what :meth:`serves` gave), bit
        for bit: (snapshots, ok, message).  ``columns``: the snapshots as one
        droopstop.drop.SnapshotColumns, not as tuples, where the whole run was the call's (else the
        tuples all the same)."""
        times = np.array(times, dtype=float).ravel()
        n = len(times)
        n_status = max(phases) + 1
        mx = max(p[0].m for p in phases.values())
        ctx = solver.__dict__.get("_xctx")
        if ctx is None:
            ctx = solver._xctx = np.empty(self._ctx_size // 8 + 8)
        # scratch: a window of WINDOW_SAMPLES + 1 samples (q, q', gap, rate, books, the transcendental
        # values: 5 m + 8 per sample) and 8 levels of 9-sample subdivisions, with alignment slack
        per = 5 * mx + 8
        work = np.empty(4 * 1100 + 1100 * per + 9 * (9 * per + 64) + 1024)
        rows = np.empty((max(n, 1), ROW_HEAD + 2 * mx))
        cap = self.EVENT_CAP
        self.runs += 1
        events = np.empty((cap, 6))
        state = {k: np.zeros(mx + 2) for k in ("x0", "v0", "px", "pv")}
        r = _XRun(rows=_addr(rows), events=_addr(events), ev_cap=cap, n_times=n, mx=mx)
        for k, a in state.items():
            setattr(r, k, _addr(a))
        self._load(r, solver, state)
        snaps: list = []
        done = 0
        while True:
            table = (ctypes.c_void_p * n_status)()
            need = 8
            for status, p in phases.items():
                table[status] = ctypes.addressof(p[0])
                need = max(need, *p[4])
            sw_work = np.empty(need + 8)
            self.calls += 1
            why = self._run(
                _addr(ctx), self.loc._fns_addr, ctypes.addressof(table), n_status, ctypes.addressof(r),
                _addr(times), _addr(work), _addr(sw_work),
            )  # fmt: skip
            self._store(r, solver, state, events)
            if not columns:
                snaps += self._snaps(rows, done, r.i, phases, solver.events)
                done = r.i
            if why == 1:  # an event for Python's switch (its first of a kind in the process, or a full buffer)
                ev = solver.system.phases[r.contact].events[r.pending]
                m = solver.system.phases[r.contact].n
                x, v = state["px"][:m].copy(), state["pv"][:m].copy()
                x2, v2, rate, e_before, e_after = solver.system.switch(r.contact, ev.target, x, v)
                solver._start_phase(ev.target, solver.t, x2, v2)
                solver._record_event(ev.kind, ev.stop, rate, e_before, e_after)
                solver.n_steps += 1  # (the step that took the event: ImpactSolver.step's counters)
                solver._n_single += 1
                phases = self._phases(solver)  # (the switch just verified, compiled from now on)
                if phases is None:
                    break
                self._load(r, solver, state)
                continue
            break
        self._finish(solver)
        if why == 0:
            if columns:
                from ..drop import SnapshotColumns

                ms = {st: p[0].m for st, p in phases.items()}
                return SnapshotColumns.of_rows(rows[:n], ROW_HEAD, mx, ms), True, ""
            return snaps, True, ""
        if columns:  # (the rows so far as tuples, then the reference's)
            snaps, done = self._snaps(rows, 0, r.i, phases, solver.events), r.i
        # the rest is the reference's, from the state the call left (a time it refuses, a failure)
        rest, ok, msg = type(solver).advance_through_reference(solver, times[done:].tolist())
        return snaps + rest, ok, msg

    @staticmethod
    def _load(r, solver, state) -> None:
        """The solver's state into the run's struct (step.c's in)."""
        m = len(solver.x0)
        state["x0"][:m], state["v0"][:m] = solver.x0, solver.v0
        r.contact, r.n_contacts, r.n_releases = solver.contact, solver.n_contacts, solver.n_releases
        r.t, r.tau, r.searched = solver.t, solver.tau, solver.searched
        r.dissipated, r.impact_loss, r.external_work = solver.dissipated, solver.impact_loss, solver.external_work
        r.last_contact = solver.last_contact_time
        r.n_steps, r.n_samples, r.n_events, r.n_windows, r.n_uncertain = solver.n_steps, solver.n_samples, 0, 0, 0

    def _store(self, r, solver, state, events) -> None:
        """The run's struct back into the solver (and its events, counters); the solver's own segment
        is rebuilt at the end (:meth:`_finish`)."""
        from ..solvers.base import ContactEvent

        for t, status, e, rate, jump, np_t in events[: r.n_events].tolist():
            ev = solver.system.phases[int(status)].events[int(e)]
            # (the time's type as the reference's arithmetic makes it: step.c's t_np)
            solver.events.append(ContactEvent(np.float64(t) if np_t else t, ev.kind, ev.stop, rate, jump))
        r.n_events = 0
        m = solver.system.phases[r.contact].n
        solver.contact, solver.n_contacts, solver.n_releases = r.contact, r.n_contacts, r.n_releases
        solver.t, solver.tau, solver.searched = r.t, r.tau, r.searched
        if r.why == 1 and r.t_np:
            solver.t = np.float64(r.t)  # (the pending event's time, as the reference's _do_event has it)
        solver.dissipated, solver.impact_loss, solver.external_work = r.dissipated, r.impact_loss, r.external_work
        solver._n_single += r.n_steps - solver.n_steps
        solver.n_steps, solver.n_samples = r.n_steps, r.n_samples
        solver.x0, solver.v0 = state["x0"][:m].copy(), state["v0"][:m].copy()
        self.scanner.windows += r.n_windows
        self.scanner.uncertain += r.n_uncertain
        r.n_windows = r.n_uncertain = 0
        solver._xdirty = True

    @staticmethod
    def _finish(solver) -> None:
        """The solver's own segment of its state (its closed form for point(), snapshot(), a later
        Python step), as _start_phase left it: searched kept."""
        if solver.__dict__.pop("_xdirty", False):
            searched = solver.searched
            solver._set_segment()
            solver.searched = searched

    @staticmethod
    def _snaps(rows, i0: int, i1: int, phases, events) -> list:
        """The snapshots (ImpactSolver._snap's tuples) of the output rows i0 .. i1 - 1: x and v rows
        of one copy per status (their own arrays, as _snap's copies are); the last contact's time the
        event's own (its type: a numpy scalar or a float, as the reference's)."""
        if i1 <= i0:
            return []
        block = rows[i0:i1]
        k = len(block)
        mx = (rows.shape[1] - ROW_HEAD) // 2
        status = block[:, 1].astype(int)
        xs, vs = [None] * k, [None] * k
        for st in np.unique(status).tolist():
            idx = np.flatnonzero(status == st)
            m = phases[st][0].m
            X, V = block[idx, ROW_HEAD : ROW_HEAD + m], block[idx, ROW_HEAD + mx : ROW_HEAD + mx + m]
            for j, x, v in zip(idx.tolist(), X, V):
                xs[j], vs[j] = x, v
        t, diss, loss, work, last = (block[:, c].tolist() for c in (0, 2, 3, 4, 6))
        nc = block[:, 5].astype(int).tolist()
        if any(type(e.t) is not float for e in events if e.kind == "contact"):
            contact_t = {e.t: e.t for e in events if e.kind == "contact"}
            last = [contact_t.get(x, x) for x in last]
        return list(zip(t, status.tolist(), xs, vs, diss, loss, work, nc, last))


_STATE = {"run": None, "tried": False}


def exact_run():
    """The process's :class:`ExactRun`, or None (no kernel, no Locator or ExactScan, or the self-test
    failed: the exact solver's Python path runs)."""
    if _STATE["tried"]:
        return _STATE["run"]
    from . import exact_scan, locator

    _STATE["tried"] = True
    loc, scanner = locator(), exact_scan()
    if loc is not None and scanner is not None:
        run = ExactRun(_lib(), loc, scanner)
        _STATE["run"] = run if run.usable else None
    return _STATE["run"]


def _lib():
    from . import load

    return load()


def reset() -> None:
    _STATE.update(run=None, tried=False)
