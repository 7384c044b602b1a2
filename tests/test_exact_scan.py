"""The exact method's event-search window compiled (droopstop.kernel.ExactScan, issue 15) against
the numpy reference (tier 1): the closed form as exponentials and a polynomial, the window's
decisions where the compiled scan certifies them, the windows it leaves to the reference, and
whole drops bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import droopstop.kernel as K
from droopstop.drop import simulate_drop
from droopstop.events import GapEvent
from droopstop.solvers.exact import WINDOW_SAMPLES, ExactModalSolver, ModalSolution
from droopstop.units import DEG

OMEGA = np.array([0.0, 59.0, 179.0, 399.0, 747.0, 1225.0, 2082.0, 17878.0])


def _solution(rng, over: bool, rigid: bool = True):
    """Eight modes like the model blade's hinged phase: a rigid one (or not), light damping, and
    (``over``) an overdamped top mode."""
    omega = OMEGA.copy() if rigid else OMEGA + 3.0
    c = 2 * omega * rng.uniform(0.001, 0.2, omega.size)
    if over:
        c[-1] = 2 * omega[-1] * 1.25
    if rigid:
        c[0] = 0.0
    q0, v0 = rng.normal(size=8) * 10.0 ** -np.arange(8), rng.normal(size=8) * 10.0 ** -np.arange(8) * omega
    f0, f1 = rng.normal(size=8), rng.normal(size=8)
    return ModalSolution(q0, v0, f0, f1 * (omega**2 * 1e-3 + 1.0), omega, c)  # (a load slope on every mode)


def _from_terms(sol, s):
    lam, amp, amp_d, mode, P, Pd = sol.terms()
    s = s.reshape(-1, 1)
    z = np.exp(lam * s)
    q = P[0] + s * (P[1] + s * (P[2] + s * P[3]))
    qd = Pd[0] + s * (Pd[1] + s * Pd[2])
    np.add.at(q.T, mode, (amp * z).real.T)
    np.add.at(qd.T, mode, (amp_d * z).real.T)
    return q, qd


@pytest.mark.parametrize("over, rigid", [(False, True), (True, True), (True, False), (False, False)])
def test_the_closed_forms_terms_are_its_values_to_round_off(over, rigid):
    rng = np.random.default_rng(7)
    for _ in range(20):
        sol = _solution(rng, over, rigid)
        assert sol.simple == (not over)
        s = np.sort(rng.uniform(0, 0.5, 300))
        q, qd = sol(s)
        tq, tqd = _from_terms(sol, s)
        assert np.abs(tq - q).max() <= 1e-12 * np.abs(q).max()
        assert np.abs(tqd - qd).max() <= 1e-12 * np.abs(qd).max()


def test_a_critically_damped_mode_has_no_terms_and_its_windows_are_the_references():
    omega, c = np.array([10.0, 50.0]), np.array([0.2, 100.0])  # zeta = 1 for the second
    sol = ModalSolution(np.ones(2), np.ones(2), np.zeros(2), np.zeros(2), omega, c)
    assert len(sol.i_crit) == 1 and sol.terms() is None


def _windows(rng, n_cases):
    """(solution, event, samples, g_start, g4) of windows around crossings, grazings and phase starts."""
    out = []
    for k in range(n_cases):
        sol = _solution(rng, over=k % 2 == 0)
        row = rng.normal(size=8) * (rng.uniform(size=8) < 0.8)
        row[1] += 0.1  # (an elastic mode in the gap: the spacing 1/(4 omega_max) of the reference)
        d = 0.25 / OMEGA[np.abs(row) > 0].max()
        ka = int(rng.integers(0, 30)) * WINDOW_SAMPLES // 4
        s = np.arange(ka, ka + WINDOW_SAMPLES + 1) * d
        if k % 5 == 0:
            s = s[: int(rng.integers(2, 40))]
        q, _ = sol(s)
        base = q @ row
        kind = k % 4
        if kind == 0:  # a crossing at a random sample's neighbourhood
            off = -base[int(rng.integers(1, len(s)))] + rng.normal() * 1e-9 * np.abs(base).max()
        elif kind == 1:  # grazing: the gap's least sample just above (below) zero
            j = int(np.argmin(base))
            off = -base[j] + abs(rng.normal()) * 10.0 ** rng.uniform(-16, -6) * np.abs(base).max()
        elif kind == 2:  # far from the stop
            off = -base.min() + 0.5 * np.ptp(base) + 1e-3
        else:  # the phase start: s[0] = 0 with g(0) given, near zero
            s = s - s[0]
            q, _ = sol(s)
            base = q @ row
            off = -base[0] + 1e-12
        falling = bool(rng.uniform() < 0.6)
        ev = GapEvent(row=row, off=float(off), falling=falling, target=1, kind="contact", stop="droop", inside=False)
        g_start = float(base[0] + off)
        out.append((sol, ev, s, d, g_start, float(np.abs(row) @ sol.m4)))
    return out


def test_the_compiled_window_decides_as_the_reference_wherever_it_is_sure(engine):
    """Every window the compiled scan certifies has the reference's candidate intervals (the same
    suspicious ones, the same first crossing, the sign of the gap at its start); the rest are few
    and are the reference's."""
    engine("compiled")
    scanner = K.exact_scan()
    assert scanner is not None
    rng = np.random.default_rng(11)
    sure = unsure = 0
    for sol, ev, s, d, g_start, g4 in _windows(rng, 400):
        q, qd = sol(s)
        gv, dv = q @ ev.row + ev.off, qd @ ev.row
        if s[0] == 0.0:
            gv[0] = g_start
        want = ExactModalSolver._candidates(ev, s, gv, dv, g4)
        got = scanner.scan(scanner.prepare(sol.terms(), ev.row, ev.off, 0.0, 0.0, ev.falling, sol.m), s, d, g_start, g4)
        if got is None:
            unsure += 1
            continue
        sure += 1
        assert got[0] == want
        if want and want[-1] & 1:
            i = want[-1] >> 1
            assert (got[1] > 0) == (gv[i] > 0)
    assert sure > 0.8 * (sure + unsure) and unsure > 0  # (the grazing windows leave some unsure)


def test_a_window_with_a_sample_at_the_roundoff_of_zero_is_left_to_the_reference(engine):
    engine("compiled")
    scanner = K.exact_scan()
    rng = np.random.default_rng(5)
    sol = _solution(rng, over=True)
    row = np.ones(8)
    d = 0.25 / OMEGA.max()
    s = np.arange(0, 200) * d + 3 * d
    q, qd = sol(s)
    base = q @ row
    for falling in (True, False):
        handle = scanner.prepare(sol.terms(), row, float(-base[57]), 0.0, 0.0, falling, 8)
        assert scanner.scan(handle, s, d, 0.0, 1.0) is None
        far = scanner.prepare(sol.terms(), row, float(-base.min() + 1.0), 0.0, 0.0, falling, 8)
        assert scanner.scan(far, s, d, 0.0, 0.0) is not None


@pytest.mark.cpu_sensitive
def test_exact_drops_with_the_compiled_scan_are_the_references_to_the_bit(engine, model_blade_model):
    """Drops of the exact method, with and without a load table, through both scans: every array,
    event and counter the same; nearly every window the compiled scan's."""
    from test_drop_numerics import _bits

    m = model_blade_model
    P = m.point_load(m.blade.length, -0.5)
    table = (np.array([0.0, 0.0123, 0.1]), np.vstack([0 * P, 0.3 * P, P]))
    cases = [(9.7, 4, dict(t_end=1.0, output_dt=1e-3)), (2.6, 6, dict(t_end=0.3, output_dt=7e-5, loads=table))]
    for angle, n, kw in cases:
        engine("compiled")
        fast = simulate_drop(m.blade, angle * DEG, "exact", n, "modal", model=m, **kw)
        scanner = K.exact_scan()
        assert scanner.windows > 20 and scanner.uncertain <= 0.1 * scanner.windows
        engine("reference")
        ref = simulate_drop(m.blade, angle * DEG, "exact", n, "modal", model=m, **kw)
        assert K.exact_scan() is None
        assert fast.ok and len(fast.events) > 3
        assert _bits(fast) == _bits(ref)


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize("over, rigid", [(False, True), (True, True), (True, False), (False, False)])
@pytest.mark.parametrize("slope", [True, False])
def test_one_point_of_the_closed_form_is_the_array_forms_to_the_bit(over, rigid, slope):
    """ModalSolution.q_point (the event refinement's evaluation) against __call__, bit for bit, with
    and without a load slope (q_point skips numpy's s**3 without one)."""
    rng = np.random.default_rng(17)
    for _ in range(40):
        sol = _solution(rng, over, rigid)
        if not slope:
            omega = OMEGA if rigid else OMEGA + 3.0
            sol = ModalSolution(rng.normal(size=8), rng.normal(size=8), rng.normal(size=8), np.zeros(8), omega, sol.c)
        for s in np.concatenate([[0.0, 5e-324, 1e-300], rng.uniform(0, 0.6, 60), rng.uniform(0, 1e-4, 20)]).tolist():
            got, want = sol.q_point(s), sol(np.atleast_1d(s))[0]
            assert got.shape == want.shape == (1, 8) and got.dtype == want.dtype
            assert got.tobytes() == want.tobytes(), s
    omega, c = np.array([10.0, 50.0]), np.array([0.2, 100.0])  # critically damped: the array form
    crit = ModalSolution(np.ones(2), np.ones(2), np.zeros(2), np.zeros(2), omega, c)
    assert crit.q_point(0.3).tobytes() == crit(np.array([0.3]))[0].tobytes()


def test_exact_drops_in_two_threads_are_each_as_alone(engine, model_blade_model):
    """The compiled window scan is one per process and ctypes releases the GIL during a scan: drops
    in two threads each give the result of a drop alone."""
    from concurrent.futures import ThreadPoolExecutor

    from test_drop_numerics import _bits

    engine("compiled")
    m = model_blade_model

    def run(angle):
        return _bits(simulate_drop(m.blade, angle * DEG, "exact", 4, "modal", t_end=0.4, output_dt=1e-3, model=m))

    angles = [9.7, 5.2, 9.7, 2.6, 5.2, 9.7]
    alone = {a: run(a) for a in set(angles)}
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(run, angles))
    assert all(got == alone[a] for got, a in zip(together, angles))


@pytest.mark.parametrize("over", [False, True])
def test_a_shared_modal_structure_changes_no_bit(over):
    """ModalSolution built on a phase's ModalStructure (the solver keeps one per phase) against one
    built alone: the same values, rates, integrals and fourth-derivative bounds, bit for bit."""
    from droopstop.solvers.exact import ModalStructure

    rng = np.random.default_rng(29)
    ref = _solution(rng, over)
    st = ModalStructure(OMEGA, ref.c)
    s = np.concatenate([[0.0], rng.uniform(0, 0.6, 50)])
    for _ in range(10):
        q0, v0, f0, f1 = (rng.normal(size=8) for _ in range(4))
        alone = ModalSolution(q0, v0, f0, f1, OMEGA, ref.c)
        shared = ModalSolution(q0, v0, f0, f1, OMEGA, ref.c, st)
        assert alone.m4.tobytes() == shared.m4.tobytes() and alone.simple == shared.simple == (not over)
        for a, b in zip(alone(s, True), shared(s, True)):
            assert a.tobytes() == b.tobytes()


@pytest.mark.cpu_sensitive
@pytest.mark.parametrize("over, rigid", [(False, True), (True, True), (True, False), (False, False)])
def test_the_compiled_batch_of_rows_is_the_references_to_the_bit(engine, over, rigid):
    """ExactScan.rows (the rows and books of the batched outputs and of one point) against the array
    forms: ModalSolution.__call__ on [0, s...], _energy_terms, numpy's row sums."""
    from types import SimpleNamespace

    engine("compiled")
    scanner = K.exact_scan()
    assert scanner.numpy_sums
    rng = np.random.default_rng(31)
    for _ in range(20):
        sol = _solution(rng, over, rigid)
        fc, f0, f1 = (rng.normal(size=8) for _ in range(3))  # (any loads: the arithmetic is compared)
        ph = SimpleNamespace(f=fc, omega=OMEGA if rigid else OMEGA + 3.0)
        fake = SimpleNamespace(f0=f0, f1=f1, contact=0, system=SimpleNamespace(phases={0: ph}))
        s = np.sort(rng.uniform(0, 0.4, int(rng.integers(1, 40))))
        s = np.concatenate([[0.0], s])  # (the segment's start first, as _snapshots and _at ask)
        q, qd, iq = sol(s, True)
        diss, work = ExactModalSolver._energy_terms(fake, s[1:, None], q, qd, iq)
        en = np.array([f0, f1, f0 - fc, ph.omega**2])
        Q, V, D, W = scanner.rows(scanner.batch(sol.batch_operands(), en, 8), sol, s)
        assert Q.tobytes() == q.tobytes() and V.tobytes() == qd.tobytes()
        assert D[0] == W[0] == 0.0
        assert D[1:].tobytes() == diss.sum(axis=1).tobytes() and W[1:].tobytes() == work.sum(axis=1).tobytes()
        # and one point, as _at asks it: its books as np.sum of the single row (_at's reference path)
        one = s[:2]
        q, qd, iq = sol(one, True)
        diss, work = ExactModalSolver._energy_terms(fake, one[1:, None], q, qd, iq)
        Q, V, D, W = scanner.rows(scanner.batch(sol.batch_operands(), en, 8), sol, one)
        assert Q[1].tobytes() == q[1].tobytes() and V[1].tobytes() == qd[1].tobytes()
        assert float(D[1]) == float(np.sum(diss[0])) and float(W[1]) == float(np.sum(work[0]))


def test_the_compiled_window_decides_as_the_reference_with_loads_many_modes_and_late_windows(engine):
    """As above with 16 modes (frequencies up to 30000 rad/s, two overdamped), a load's part of the
    gap (l0 + l1 s) and windows up to seconds after the phase start."""
    engine("compiled")
    scanner = K.exact_scan()
    rng = np.random.default_rng(37)
    omega = np.concatenate([[0.0], np.sort(rng.uniform(20, 30000, 15))])
    sure = 0
    for k in range(300):
        c = 2 * omega * rng.uniform(0.0005, 0.3, 16)
        c[0] = 0.0
        if k % 2:
            c[-2:] = 2 * omega[-2:] * np.array([1.1, 1.5])
        q0 = rng.normal(size=16) * 10.0 ** -rng.uniform(0, 6, 16)
        v0 = rng.normal(size=16) * 10.0 ** -rng.uniform(0, 4, 16) * (omega + 1)
        sol = ModalSolution(q0, v0, rng.normal(size=16), rng.normal(size=16) * (omega**2 * 1e-3 + 1), omega, c)
        row = rng.normal(size=16) * (rng.uniform(size=16) < 0.7)
        row[1] += 0.1
        d = min(1e-3, 0.25 / omega[np.abs(row) > 0].max())
        s = np.arange(0, WINDOW_SAMPLES + 1) * d + int(rng.integers(0, 1500)) * WINDOW_SAMPLES * d
        q, qd = sol(s)
        base = q @ row
        off = -base[int(rng.integers(1, len(s)))] + rng.normal() * 10.0 ** rng.uniform(-14, -3) * np.abs(base).max()
        l0, l1 = (rng.normal() * 1e-3, rng.normal() * 1e-3) if k % 3 else (0.0, 0.0)
        ev = GapEvent(row=row, off=float(off), falling=bool(k % 4 < 2), target=1, kind="contact", stop="droop",
                      inside=False)  # fmt: skip
        gv, dv = base + off + (l0 + l1 * s), qd @ row + l1
        g4 = float(np.abs(row) @ sol.m4)
        want = ExactModalSolver._candidates(ev, s, gv, dv, g4)
        handle = scanner.prepare(sol.terms(), row, ev.off, l0, l1, ev.falling, 16)
        got = scanner.scan(handle, s, d, float(gv[0]), g4)  # (g(0) where s[0] = 0: the reference's own)
        if got is not None:
            sure += 1
            assert got[0] == want
            if want and want[-1] & 1:
                assert (got[1] > 0) == (gv[want[-1] >> 1] > 0)
    assert sure > 200
