"""Drop tests at zero rotor speed (thesis sections 3.3 and 4.4).

Initial state (eq. 3.13): the blade rests cantilevered on a hinge locked at beta_0 with its static
droop, at rest::

    K_c w_0 = F_g + K_beta beta_0 e,     w_0' = 0

and is released at t = 0 (hinged, free of the stop since beta_0 > beta_DS).  The time step defaults
to the thesis rule dt = 1/4 dt_max with dt_max = 1/(2 omega_max) (eq. 4.8), omega_max the largest
frequency used (the modes of the method, or the whole FE model in physical space).

:func:`simulate_drop` returns a :class:`DropResult`: arrays on the output grid (hinge angle, tip
deflection and velocity, strains at the gauges, contact flag, stop moment, energy terms), the
contact events, counters and metadata; it writes CSV.  A solver failure ends the run with
``status = 'failed'`` and the message, keeping the history up to the failure.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .blade import Blade
from .build import DEFAULT_MODES, GAUGES_X_OVER_L, build_unit, initial_state, make_solver
from .dynamics import FREE, ImpactSystem
from .model import BladeModel
from .threads import single

__all__ = [
    "DropResult",
    "drop_peaks",
    "MAIN_REBOUND_WINDOW_S",
    "simulate_drop",
    "make_solver",
    "initial_state",
    "GAUGES_X_OVER_L",
    "DEFAULT_MODES",
]


@dataclass
class DropResult:
    """Time history of a drop (SI units; arrays of length n_t unless noted).

    Attributes
    ----------
    t, hinge_angle [rad], hinge_rate [rad/s], tip_deflection [m], tip_velocity [m/s], strain (n_t, n_g) [-],
    contact (bool), stop_moment [N m], kinetic, elastic, stop_energy, gravity, dissipated,
    impact_loss, external_work, mechanical [J]; events (list of ContactEvent); meta (dict);
    status ('finished' or 'failed') and message.
    """

    t: np.ndarray
    hinge_angle: np.ndarray
    hinge_rate: np.ndarray
    tip_deflection: np.ndarray
    tip_velocity: np.ndarray
    strain: np.ndarray
    contact: np.ndarray
    stop_moment: np.ndarray
    kinetic: np.ndarray
    elastic: np.ndarray
    stop_energy: np.ndarray
    gravity: np.ndarray
    dissipated: np.ndarray
    impact_loss: np.ndarray
    external_work: np.ndarray
    mechanical: np.ndarray
    events: list
    meta: dict = field(default_factory=dict)
    status: str = "finished"
    message: str = ""

    SERIES = (
        "hinge_angle",
        "hinge_rate",
        "tip_deflection",
        "tip_velocity",
        "contact",
        "stop_moment",
        "kinetic",
        "elastic",
        "stop_energy",
        "gravity",
        "dissipated",
        "impact_loss",
        "external_work",
        "mechanical",
    )

    @property
    def ok(self) -> bool:
        return self.status == "finished"

    @property
    def total_energy(self) -> np.ndarray:
        """E_mech + dissipated + impact loss - external work: constant when the books balance [J]."""
        return self.mechanical + self.dissipated + self.impact_loss - self.external_work

    @property
    def length(self) -> float:
        return float(self.meta["length"])

    #: CSV / FMU names of the series, with units (the FMU uses the same names for its outputs)
    NAMES = {
        "hinge_angle": ("hinge.angle", "rad"),
        "hinge_rate": ("hinge.rate", "rad/s"),
        "tip_deflection": ("tip.deflection", "m"),
        "tip_velocity": ("tip.velocity", "m/s"),
        "contact": ("droopStop.contact", "1"),
        "stop_moment": ("droopStop.moment", "N.m"),
        "kinetic": ("energy.kinetic", "J"),
        "elastic": ("energy.elastic", "J"),
        "stop_energy": ("energy.stop", "J"),
        "gravity": ("energy.gravity", "J"),
        "dissipated": ("energy.dissipated", "J"),
        "impact_loss": ("energy.impactLoss", "J"),
        "external_work": ("energy.externalWork", "J"),
        "mechanical": ("energy.mechanical", "J"),
    }

    def to_structured(self) -> np.ndarray:
        """The history as a structured array with a 'time' column (FMPy's result format)."""
        names = ["time"] + [self.NAMES[k][0] for k in self.SERIES]
        names += [f"gauge[{k + 1}].strain" for k in range(self.strain.shape[1])]
        arr = np.zeros(len(self.t), dtype=[(n, float) for n in names])
        arr["time"] = self.t
        for k in self.SERIES:
            arr[self.NAMES[k][0]] = getattr(self, k)
        for k in range(self.strain.shape[1]):
            arr[f"gauge[{k + 1}].strain"] = self.strain[:, k]
        return arr

    def to_csv(self, path) -> Path:
        """Write the history with :func:`fmpy.util.write_csv` (SI units, see :attr:`NAMES`)."""
        from fmpy.util import write_csv

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_csv(str(path), self.to_structured())
        return path

    def peaks(self, rebound_threshold_deg: float = 0.1) -> dict:
        """Peak quantities the thesis reports (see :func:`drop_peaks`)."""
        first_contact = next((e.t for e in self.events if e.kind == "contact"), np.nan)
        n_contacts = sum(1 for e in self.events if e.kind == "contact")
        return drop_peaks(
            self.t,
            self.hinge_angle,
            self.tip_deflection,
            self.strain,
            self.length,
            first_contact,
            n_contacts,
            self.meta.get("droop_stop_angle_rad", 0.0),
            rebound_threshold_deg,
        )


#: the main rebound is the highest hinge angle within this time after the first contact [s]
MAIN_REBOUND_WINDOW_S = 0.15


def drop_peaks(t, beta, tip, strain, length, first_contact, n_contacts, beta_ds=0.0, rebound_threshold_deg=0.1):
    """Peak quantities the thesis reports (normalised by L where it does), from histories on an output
    grid: t (k,) [s], hinge angle beta (k,) [rad], tip deflection (k,) [m], strain (k, n_g) [-].

    Rebounds are the excursions of the hinge above the droop stop after the first contact that
    exceed ``rebound_threshold_deg`` (the micro-bounces of the stiff penalty spring are not
    rebounds one can see in Fig. 4-8); each is reported as (time [s], peak angle above the stop [deg]).
    The main rebound (``main_rebound_deg``, ``main_rebound_time_s``) is the highest hinge angle above
    the stop within ``MAIN_REBOUND_WINDOW_S`` after the first contact: a converged drop chatters by
    about 0.1 deg right after the first contact, and the rebound the thesis reports comes after it.
    """
    t, beta, tip = (np.asarray(a, float) for a in (t, beta, tip))
    strain = np.asarray(strain, float).reshape(len(t), -1) if np.size(strain) else np.zeros((len(t), 0))
    L = float(length)
    out = {
        "max_down_tip_over_L": float(tip.min() / L),
        "max_strain": [float(s) for s in strain.max(axis=0)] if strain.size else [],
        "first_contact_s": float(first_contact),
        "n_contacts": int(n_contacts),
    }
    # snap-up: maximum tip before first contact
    pre = t <= (first_contact if np.isfinite(first_contact) else t[-1])
    k = int(np.argmax(np.where(pre, tip, -np.inf)))
    out["snap_up_over_L"] = float(tip[k] / L)
    out["snap_up_time_s"] = float(t[k])
    # rebounds: one per excursion of the hinge above the stop by more than the threshold
    rel = np.degrees(beta - beta_ds)
    after = t > (first_contact if np.isfinite(first_contact) else t[-1])
    up = after & (rel > rebound_threshold_deg)
    rebounds = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], up.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        i = a + int(np.argmax(rel[a:b]))
        rebounds.append((float(t[i]), float(rel[i])))
    out["rebounds_deg"] = rebounds
    window = after & (t <= (first_contact + MAIN_REBOUND_WINDOW_S if np.isfinite(first_contact) else -np.inf))
    if window.any():
        k = int(np.argmax(np.where(window, rel, -np.inf)))
        out["main_rebound_deg"], out["main_rebound_time_s"] = float(rel[k]), float(t[k])
    else:
        out["main_rebound_deg"], out["main_rebound_time_s"] = 0.0, float("nan")
    out["first_rebound_deg"] = rebounds[0][1] if rebounds else 0.0
    out["first_rebound_time_s"] = rebounds[0][0] if rebounds else float("nan")
    out["second_rebound_deg"] = rebounds[1][1] if len(rebounds) > 1 else 0.0
    return out


def _check(name, value, lo=None, hi=None, lo_open=False, allowed=""):
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise ValueError(f"{name} must be {'>' if lo_open else '>='} {lo:g}{allowed}, got {value!r}")
    if hi is not None and value > hi:
        raise ValueError(f"{name} must be <= {hi:g}{allowed}, got {value!r}")


def simulate_drop(
    blade: Blade,
    beta0: float,
    method: str = "swap_on",
    n_modes: int | None = None,
    damping="modal",
    t_end: float = 1.0,
    output_dt: float = 1e-3,
    dt: float | None = None,
    n_elements: int = 24,
    gauges_x_over_L=GAUGES_X_OVER_L,
    loads=None,
    flap_stop: bool = False,
    model: BladeModel | None = None,
) -> DropResult:
    """Drop ``blade`` from hinge angle ``beta0`` [rad] and integrate to ``t_end`` [s].

    Parameters
    ----------
    method : 'physical', 'swap_off', 'swap_on', 'swap_on_incorrect' or 'exact'
    n_modes : modes per condition (modal methods); default 6 for swap_off, 4 for the others (thesis)
    damping : 'none', 'modal' (Table 3-4 corrected), 'proportional' (fitted alpha, eta) or a Damping
    output_dt : output interval [s]; outputs include t = 0 and t_end
    dt : internal step [s] (default: thesis rule, eq. 4.8); unused by 'exact'
    loads : external loads (None, callable f(t) -> (n,), or (times, values) table; see ExternalLoad)
    model : an already built BladeModel of ``blade`` (skips re-assembly)
    """
    _check("t_end", float(t_end), lo=0.0, lo_open=True, allowed=" s")
    _check("output_dt", float(output_dt), lo=0.0, lo_open=True, allowed=" s")
    unit = build_unit(
        blade,
        method=method,
        n_modes=n_modes,
        damping=damping,
        n_elements=n_elements,
        gauges_x_over_L=gauges_x_over_L,
        flap_stop=flap_stop,
        dt=dt,
        initial="drop",
        beta0=beta0,
        loads=loads,
        model=model,
    )
    model, system, solver = unit.model, unit.system, unit.solver
    beta0 = unit.beta0
    gauges = np.asarray(gauges_x_over_L, float)
    n_out = int(np.floor(t_end / output_dt * (1 + 1e-12))) + 1
    times = np.arange(n_out) * output_dt
    if times[-1] < t_end * (1 - 1e-12):
        times = np.append(times, t_end)
    tic = time.perf_counter()
    first = solver.snapshot()
    with single():  # small matrices: one BLAS thread, the same numbers on any core count (droopstop.threads)
        # (the exact method's compiled run hands its snapshots over as columns: SnapshotColumns)
        as_columns = getattr(solver, "advance_through_columns", None)
        got = None if as_columns is None else as_columns(times[1:])
        snaps, ok, msg = solver.advance_through(times[1:]) if got is None else got
    if isinstance(snaps, SnapshotColumns):
        snaps = SnapshotColumns.of_snapshots([first]).join(snaps)
    else:
        snaps.insert(0, first)
    status, message = ("finished", "") if ok else ("failed", msg)
    rows = batch_rows(system, snaps, solver.loads if solver.loads.active else None)
    wall = time.perf_counter() - tic
    meta = {
        "blade": blade.name,
        "length": blade.length,
        "beta0_rad": beta0,
        "droop_stop_angle_rad": blade.droop_stop_angle,
        "method": method,
        "n_modes": system.n_modes,
        "damping": system.damping.kind,
        "dt": solver.dt,
        "omega_max": system.omega_max,
        "n_elements": model.mesh.n_elements,
        "output_dt": float(output_dt),
        "t_end": float(t_end),
        "gauges_x_over_L": gauges.tolist(),
        "counters": solver.counters,
        "wall_time_s": wall,
        "initial_energy": solver.initial_energy,
        "rest_energy": system.rest_energy,
    }
    return _result(rows, solver.events, meta, status, message)


@dataclass
class SnapshotColumns:
    """Solver snapshots (ImpactSolver.snapshot's tuples) as columns over k of them: ``t`` (k,) [s],
    ``status`` (k,) int, ``X``, ``V`` (k, mx) (the m coordinates of the row's status first),
    ``books`` (k, 5): dissipated, impact loss, external work [J], contacts, the last contact's time
    [s]; ``ms``: status -> m."""

    t: np.ndarray
    status: np.ndarray
    X: np.ndarray
    V: np.ndarray
    books: np.ndarray
    ms: dict

    @classmethod
    def of_rows(cls, rows: np.ndarray, head: int, mx: int, ms: dict) -> SnapshotColumns:
        """From rows (k, head + 2 mx): t, status, the five books, then x and v (step.c's)."""
        return cls(rows[:, 0].copy(), rows[:, 1].astype(int), rows[:, head : head + mx], rows[:, head + mx :],
                   rows[:, 2:7].copy(), dict(ms))  # fmt: skip

    @classmethod
    def of_snapshots(cls, snaps: list) -> SnapshotColumns:
        """From snapshot tuples."""
        ms = {int(s[1]): len(s[2]) for s in snaps}
        mx = max(ms.values())
        X, V = np.zeros((len(snaps), mx)), np.zeros((len(snaps), mx))
        for i, s in enumerate(snaps):
            X[i, : len(s[2])], V[i, : len(s[3])] = s[2], s[3]
        books = np.array([s[4:9] for s in snaps], dtype=float).reshape(len(snaps), 5)
        t = np.array([s[0] for s in snaps], dtype=float)
        return cls(t, np.array([s[1] for s in snaps], dtype=int), X, V, books, ms)

    def join(self, other: SnapshotColumns) -> SnapshotColumns:
        """These snapshots, then ``other``'s."""
        mx = max(self.X.shape[1], other.X.shape[1])

        def pad(a):
            return a if a.shape[1] == mx else np.hstack([a, np.zeros((len(a), mx - a.shape[1]))])

        return SnapshotColumns(np.concatenate([self.t, other.t]), np.concatenate([self.status, other.status]),
                               np.vstack([pad(self.X), pad(other.X)]), np.vstack([pad(self.V), pad(other.V)]),
                               np.vstack([self.books, other.books]), {**self.ms, **other.ms})  # fmt: skip

    def __len__(self) -> int:
        return len(self.t)


def batch_rows(system: ImpactSystem, snaps, loads=None) -> dict:
    """Output columns of solver snapshots (tuples, or a :class:`SnapshotColumns`), computed per
    contact status in one vectorised pass; ``loads(t) -> (n,)``: the external load, when there is
    one (a stop moment from equilibrium depends on it)."""
    if isinstance(snaps, SnapshotColumns):
        c = snaps

        def states(st, idx):
            m = c.ms[st]
            return c.X[idx, :m], c.V[idx, :m], c.t[idx]

        return _output_columns(system, c.t, c.status, c.books, states, loads)
    k = len(snaps)
    t = np.array([s[0] for s in snaps])
    status = np.array([s[1] for s in snaps], dtype=int)
    # (one conversion of the five books' columns, and of each status's states: np.array of the
    # rows, not np.vstack, which makes each row a 2-d array first; the same numbers)
    books = np.array([s[4:9] for s in snaps], dtype=float).reshape(k, 5)

    def rows_of(st, idx):
        rows = [snaps[i] for i in idx.tolist()]
        X = np.array([s[2] for s in rows], dtype=float)
        V = np.array([s[3] for s in rows], dtype=float)
        return X, V, [s[0] for s in rows]

    return _output_columns(system, t, status, books, rows_of, loads)


def _output_columns(system: ImpactSystem, t, status, books, states, loads) -> dict:
    """:func:`batch_rows`' columns from the snapshots' times ``t`` (k,), statuses (k,), books (k, 5)
    and ``states(status, idx) -> (X, V, times)``, the states of the snapshots ``idx`` of a status
    (each status's outputs in one ImpactSystem.batch_outputs)."""
    k = len(t)
    cols: dict = {"t": t, "contact": status != FREE}
    for i, name in enumerate(("dissipated", "impact_loss", "external_work", "n_contacts", "last_contact_time")):
        cols[name] = books[:, i].copy()
    n_g = len(system.gauges)
    for st in np.unique(status):
        idx = np.flatnonzero(status == st)
        X, V, times = states(int(st), idx)
        F = None if loads is None else np.vstack([loads(tk) for tk in times])
        for name, val in system.batch_outputs(int(st), X, V, F).items():
            if name not in cols:
                cols[name] = np.zeros((k, n_g)) if name == "strain" else np.zeros(k)
            cols[name][idx] = val
    return cols


def _result(cols, events, meta, status, message) -> DropResult:
    def col(name, dtype=float):
        return np.asarray(cols[name], dtype=dtype)

    strain = cols["strain"]
    return DropResult(
        t=col("t"),
        hinge_angle=col("hinge_angle"),
        hinge_rate=col("hinge_rate"),
        tip_deflection=col("tip_deflection"),
        tip_velocity=col("tip_velocity"),
        strain=strain,
        contact=col("contact", bool),
        stop_moment=col("stop_moment"),
        kinetic=col("kinetic"),
        elastic=col("elastic"),
        stop_energy=col("stop_energy"),
        gravity=col("gravity"),
        dissipated=col("dissipated"),
        impact_loss=col("impact_loss"),
        external_work=col("external_work"),
        mechanical=col("mechanical"),
        events=list(events),
        meta=meta,
        status=status,
        message=message,
    )
