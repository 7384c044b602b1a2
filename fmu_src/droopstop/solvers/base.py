"""One solver contract for every impact integrator (in the style of scipy.integrate's OdeSolver).

A solver is built from an :class:`~droopstop.dynamics.ImpactSystem` and an initial physical state.
The public :meth:`ImpactSolver.step` and :meth:`ImpactSolver.advance_to` handle status, counters and
failures; each method implements ``_step_impl(h) -> (ok, message)`` (and may override
``_advance_impl``).  A numerical failure is a status ('failed') with a message, never an exception;
the state stays at the last good point so that the history computed so far is kept.

Energy balance kept by every solver (J)::

    E_mech(t) + D_damping(t) + E_impact_loss(t) - W_external(t) = E_mech(0)

E_impact_loss collects the jumps of E_mech at mode switches (positive = energy removed).
W_external is the work of the external loads, of a held load (:meth:`ImpactSolver.hold_load`,
e.g. the aerodynamic load of a communication step) and of the rotor drive: a change of the rotor
speed changes the centrifugal potential of the current state, 1/2 (Omega_new^2 - Omega_old^2)
w^T K_G w, which is booked as work done on the blade (:meth:`ImpactSolver.set_config`).

State-dependent loads: ``state_load``, a callable f(t, w, v) -> (n,) of the physical state
[N, N m on the free DOFs], is evaluated at the start of every :meth:`ImpactSolver.advance_to` call
and held constant over it (zero-order hold, the way a co-simulation master holds inputs over a
communication step).  Within the call the load is a constant, so events are located and the
energy books kept exactly as without it; the splitting error is first order in the length of
the call.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..phase import DROOP, FLAP, FREE, STATUS_NAMES, Config

if TYPE_CHECKING:  # the system is built by droopstop.dynamics, which imports the solvers through the methods
    from ..dynamics import ImpactSystem

__all__ = ["ContactEvent", "ImpactSolver", "ExternalLoad", "RUNNING", "FAILED"]

RUNNING, FAILED = "running", "failed"


@dataclass(frozen=True)
class ContactEvent:
    """A contact or release: time [s], kind, stop, hinge rate [rad/s], energy jump at the switch [J]."""

    t: float
    kind: str
    stop: str
    hinge_rate: float
    energy_jump: float


class ExternalLoad:
    """Time-varying external load on the physical DOFs.

    ``spec`` is None, a callable ``f(t) -> (n,)`` [N, N m on the free DOFs], or a table
    ``(times (k,), values (k, n))`` interpolated linearly and held constant outside its range.
    """

    def __init__(self, spec, n_dof: int):
        self.callable = None
        self.table = None
        if spec is None:
            pass
        elif callable(spec):
            self.callable = spec
        else:
            try:
                times, values = spec
            except (TypeError, ValueError):
                raise ValueError("loads must be None, a callable f(t) or a table (times, values)") from None
            times = np.asarray(times, float)
            values = np.asarray(values, float)
            if times.ndim != 1 or len(times) < 1 or values.shape != (len(times), n_dof):
                raise ValueError(
                    f"load table must be times (k,) and values (k, {n_dof}), got {times.shape} and {values.shape}"
                )
            if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
                raise ValueError("load table must be finite (NaN or inf found)")
            if np.any(np.diff(times) <= 0):
                raise ValueError("load table times must be strictly increasing")
            self.table = (times, values)
        self.n_dof = n_dof

    @property
    def active(self) -> bool:
        return self.callable is not None or self.table is not None

    def __call__(self, t: float) -> np.ndarray:
        if self.callable is not None:
            f = np.asarray(self.callable(t), float)
            if f.shape != (self.n_dof,):
                raise ValueError(f"load callable must return shape ({self.n_dof},), got {f.shape} at t = {t!r}")
            return f
        if self.table is not None:
            times, values = self.table
            if t <= times[0]:
                return values[0].copy()
            if t >= times[-1]:
                return values[-1].copy()
            k = int(np.searchsorted(times, t, side="right") - 1)
            s = (t - times[k]) / (times[k + 1] - times[k])
            return values[k] + s * (values[k + 1] - values[k])
        return np.zeros(self.n_dof)


class ImpactSolver:
    """Base class: status, counters, events, energy bookkeeping and the stepping contract.

    ``work_limit`` (None = unlimited) bounds the work of one :meth:`advance_to` call, counted by
    :meth:`_work` (internal steps; the exact method counts the samples of its event search): a
    call that would need more is refused before it starts (the state is unchanged, the solver
    keeps running), and one that runs over it (many events) fails, so that the caller can roll
    back.  The co-simulation unit sets it: no communication step can run away.

    Parameters
    ----------
    system : ImpactSystem
    w0, v0 : (n,) initial physical displacement [m, rad] and velocity
    status0 : initial contact status (FREE, DROOP or FLAP)
    t0 : initial time [s]
    dt : nominal internal step [s] (methods with a time step)
    loads : external load spec (see :class:`ExternalLoad`)
    """

    name = "base"

    def __init__(self, system: ImpactSystem, w0, v0, status0: int = FREE, t0: float = 0.0, dt=None, loads=None):
        self.system = system
        n = system.model.n_dof
        w0 = np.asarray(w0, float)
        v0 = np.asarray(v0, float)
        if w0.shape != (n,) or v0.shape != (n,):
            raise ValueError(f"initial state must have shape ({n},), got {w0.shape} and {v0.shape}")
        if not (np.all(np.isfinite(w0)) and np.all(np.isfinite(v0))):
            raise ValueError("initial state must be finite (NaN or inf found)")
        if status0 not in system.phases:
            raise ValueError(f"initial status must be one of {sorted(system.phases)}, got {status0!r}")
        if not np.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite time step > 0 s, got {dt!r}")
        self.loads = ExternalLoad(loads, n)
        self.t = float(t0)
        self.t0 = float(t0)
        self.dt = None if dt is None else float(dt)
        self.status_flag = RUNNING
        self.message = ""
        self.n_steps = 0
        self.n_factorizations = 0
        self.n_contacts = 0
        self.n_releases = 0
        self.events: list[ContactEvent] = []
        self.dissipated = 0.0
        self.impact_loss = 0.0
        self.external_work = 0.0
        self.contact = status0
        self.work_limit: int | None = None
        self._work_end: int | None = None
        #: a constant physical load (n,) applied over the coming steps (see hold_load), or None
        self.f_held: np.ndarray | None = None
        #: f(t, w, v) -> (n,) evaluated at the start of each advance_to and held over it (or None)
        self.state_load = None
        self._n_single = 0  # steps taken through step() (a work counter, not part of the state)
        self._init_state(w0, v0, status0)
        self.initial_energy = self.outputs()["mechanical"]

    # ------------------------------------------------------------------ to implement
    def _init_state(self, w0, v0, status0):  # pragma: no cover - abstract
        raise NotImplementedError

    def _step_impl(self, h: float):  # pragma: no cover - abstract
        """Advance by at most ``h`` (ending early at an event); return (ok, message)."""
        raise NotImplementedError

    def _state_xv(self):  # pragma: no cover - abstract
        """Current (x, v) in the coordinates of the current status."""
        raise NotImplementedError

    def _advance_impl(self, t_target: float):
        """Default: substeps of equal size <= dt, re-planned after each event."""
        while self.t < t_target and self.status_flag == RUNNING:
            remaining = t_target - self.t
            n = max(1, int(np.ceil(remaining / self.dt * (1.0 - 1e-12))))
            h = remaining / n
            t_start = self.t
            for k in range(n):
                before = len(self.events)
                ok, msg = self.step(h if k < n - 1 else t_target - self.t)
                if not ok:
                    return False, msg
                if len(self.events) != before:
                    break  # re-plan from the event time
                if k < n - 1:
                    # keep time on the planned grid (no accumulated round-off)
                    self.t = t_start + (k + 1) * h
            else:
                self.t = t_target
        return self.status_flag == RUNNING, self.message

    # ------------------------------------------------------------------ held loads and configurations
    def hold_load(self, f) -> None:
        """Apply the constant physical load ``f`` (n,) [N, N m] from now on (None: remove it).  The
        acceleration is recomputed; the load's work is booked in ``external_work``."""
        if f is not None:
            f = np.asarray(f, float)
            n = self.system.model.n_dof
            if f.shape != (n,):
                raise ValueError(f"a held load must have shape ({n},), got {f.shape}")
            if not np.all(np.isfinite(f)):
                raise ValueError(f"a held load must be finite, got {f.tolist()!r}")
        self.f_held = None if f is None else f.copy()
        self._hold_impl()

    def settle(self) -> None:
        """Put the blade at rest at the static equilibrium of the current phase in the method's own
        coordinates, K x = f (for a truncated modal basis this is not the projection of the physical
        equilibrium: swap_off carries the stop spring as a modal load in the hinged modes)."""
        ph = self.system.phases[self.contact]
        x = np.linalg.solve(ph.K, ph.f)
        self._settle_impl(x, np.zeros_like(x))
        self.initial_energy = self.outputs()["mechanical"]

    def _settle_impl(self, x, v):
        raise NotImplementedError

    def _hold_impl(self):
        raise ValueError(f"the {self.name} method takes no held (state-dependent) loads")

    def set_config(self, config: Config) -> Config:
        """Change the rotor speed of the phases and the extended stops (:class:`Config`); returns
        the configuration applied.

        * The change of the centrifugal potential of the current state is booked as external work
          (the rotor drive's).
        * A stop may extend only into a gap: while the blade is at or beyond it, it stays retracted
          (the stop would otherwise start compressed and create energy); a later call extends it.
        * A stop that retracts while the blade rests on it releases the blade: the switch to the free
          phase is a 'retract' event, its stop energy is lost (booked in impact_loss) and, as at any
          switch, no energy is created.
        """
        sys = self.system
        old = sys.config
        if config == old:
            return old
        x, v = self._state_xv()
        w, wd = sys.physical(self.contact, x, v)
        beta = float(sys.model.hinge_angle(w))
        if config.droop and not old.droop and (self.contact != FREE or beta <= sys.beta_ds):
            config = Config(config.omega, False, config.flap)
        if sys.flap_stop and config.flap and not old.flap and (self.contact != FREE or beta >= sys.beta_fs):
            config = Config(config.omega, config.droop, False)
        if config == old:
            return old
        parts = sys._energy_parts(w, wd, self.contact)  # the same before and after: computed once
        e_before = sys.mechanical_at(parts, w, old.omega)
        sys.set_config(config)
        self.external_work += sys.mechanical_at(parts, w, config.omega) - e_before
        released = (self.contact == DROOP and not config.droop) or (self.contact == FLAP and not config.flap)
        if released:
            stop = "droop" if self.contact == DROOP else "flap"
            x2, v2, rate, e1, e2 = sys.switch(self.contact, FREE, x.copy(), v.copy())
            self._release_impl(x2, v2)
            self._record_event("retract", stop, rate, e1, e2)
        else:
            self._reconfigure_impl()
        return config

    def _reconfigure_impl(self):
        raise ValueError(f"the {self.name} method takes no rotation or stop retraction")

    def _release_impl(self, x, v):
        raise ValueError(f"the {self.name} method takes no stop retraction")

    # ------------------------------------------------------------------ work bound
    #: what :meth:`_work` counts (for messages)
    work_unit = "internal steps"
    #: a step taken singly through :meth:`step` (near an event) counts as this many steps taken
    #: in a block (methods that advance event-free stretches in blocks set it to the cost ratio)
    single_step_weight = 1

    def _work(self) -> int:
        """Work done so far, in :attr:`work_unit`."""
        return self.n_steps + (self.single_step_weight - 1) * self._n_single

    def _work_needed(self, t_target: float) -> int:
        """Work of advancing to ``t_target`` without events (the planned internal steps)."""
        if self.dt is None:
            return 0
        return max(1, math.ceil((t_target - self.t) / self.dt * (1.0 - 1e-12)))

    def max_span(self) -> float:
        """The longest advance one call may take under :attr:`work_limit` [s] (inf if unlimited)."""
        if self.work_limit is None or self.dt is None:
            return math.inf
        return self.work_limit * self.dt

    def _over_work_limit(self) -> bool:
        return self._work_end is not None and self._work() > self._work_end

    def _work_limit_message(self) -> str:
        return (
            f"more than {self.work_limit} {self.work_unit} in one call (contacts at every step?) at t = "
            f"{self.t:.9g} s; take shorter communication steps"
        )

    # ------------------------------------------------------------------ public contract
    @property
    def status(self) -> str:
        return self.status_flag

    def step(self, h: float | None = None):
        """One internal step of at most ``h`` (default dt).  Returns (ok, message)."""
        if self.status_flag != RUNNING:
            return False, f"solver is {self.status_flag}: {self.message}"
        h = self.dt if h is None else float(h)
        if h is None or not (np.isfinite(h) and h > 0):
            return self._fail(f"step size must be finite and > 0 s, got {h!r}")
        try:
            ok, msg = self._step_impl(h)
        except (FloatingPointError, np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            return self._fail(f"{type(exc).__name__} at t = {self.t:.9g} s: {exc}")
        if not ok:
            return self._fail(msg)
        self.n_steps += 1
        self._n_single += 1
        if self._over_work_limit():
            return self._fail(self._work_limit_message())
        return True, msg

    def advance_to(self, t_target: float):
        """Integrate up to ``t_target`` [s] (events located inside the steps).  Returns (ok, message)."""
        if self.status_flag != RUNNING:
            return False, f"solver is {self.status_flag}: {self.message}"
        t_target = float(t_target)
        if not np.isfinite(t_target):
            return self._fail(f"target time must be finite, got {t_target!r}")
        if t_target < self.t - 1e-12 * max(1.0, abs(self.t)):
            return False, f"target time {t_target!r} s is before the current time {self.t!r} s"
        if t_target <= self.t:
            return True, ""
        if self.state_load is not None:
            try:
                w, wd = self.system.physical(self.contact, *self._state_xv())
                f = np.asarray(self.state_load(self.t, w, wd), float)
                if f.shape != w.shape or not math.isfinite(float(f.sum())):
                    raise ValueError(f"the load must be finite with shape {w.shape}, got {f!r}")
                self.f_held = f
                self._hold_impl()
            except (FloatingPointError, ValueError, ArithmeticError) as exc:
                return self._fail(f"state-dependent load at t = {self.t:.9g} s: {type(exc).__name__}: {exc}")
        if self.work_limit is not None:
            need = self._work_needed(t_target)
            if need > self.work_limit:
                # refused before any work: the state is unchanged and the solver keeps running
                return False, (
                    f"advancing {t_target - self.t!r} s from t = {self.t!r} s needs about {need} {self.work_unit}, "
                    f"more than the {self.work_limit} allowed in one call; take steps of at most "
                    f"{self.max_span():.6g} s"
                )
            # the planned work and half as much again for the extra steps and root finding of events
            self._work_end = self._work() + self.work_limit + self.work_limit // 2
        try:
            return self._advance_impl(t_target)
        except (FloatingPointError, np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            return self._fail(f"{type(exc).__name__} at t = {self.t:.9g} s: {exc}")
        finally:
            self._work_end = None

    def advance_through(self, times) -> tuple[list, bool, str]:
        """Advance through increasing output ``times`` [s], taking a :meth:`snapshot` at each.

        Returns (snapshots, ok, message); on failure the snapshots up to the failure are kept.
        Equivalent to calling :meth:`advance_to` and :meth:`snapshot` per time (methods may batch it).
        """
        snaps = []
        for tk in times:
            ok, msg = self.advance_to(float(tk))
            if not ok:
                return snaps, False, msg
            snaps.append(self.snapshot())
        return snaps, True, ""

    def _fail(self, message: str):
        self.status_flag = FAILED
        self.message = message
        return False, message

    def snapshot(self) -> tuple:
        """Cheap record of the current point for batch output: (t, status, x, v, dissipated,
        impact_loss, external_work, n_contacts, last_contact_time)."""
        x, v, (dissipated, impact_loss, external_work) = self.point()
        return self._snap(x.copy(), v.copy(), dissipated, impact_loss, external_work)

    def point(self):
        """(x, v, (dissipated, impact_loss, external_work)) at the current time: the state in the
        coordinates of the current status (views, do not modify) and the energy books [J]."""
        x, v = self._state_xv()
        return x, v, self._books()

    def _snap(self, x, v, dissipated, impact_loss, external_work) -> tuple:
        return (
            self.t,
            self.contact,
            x,
            v,
            dissipated,
            impact_loss,
            external_work,
            self.n_contacts,
            self.last_contact_time,
        )

    def _books(self):
        """(dissipated, impact_loss, external_work) up to the current time [J]."""
        return self.dissipated, self.impact_loss, self.external_work

    @property
    def last_contact_time(self) -> float:
        for ev in reversed(self.events):
            if ev.kind == "contact":
                return ev.t
        return float("nan")

    def physical_load(self):
        """The physical load beyond gravity acting now (n,) [N, N m]: the held load plus the external
        load at the current time, or None when there is neither."""
        f = self.f_held
        if self.loads.active:
            fe = self.loads(self.t)
            f = fe if f is None else f + fe
        return f

    def outputs(self) -> dict:
        """Current outputs (see :meth:`ImpactSystem.outputs`) plus time and energy bookkeeping."""
        x, v = self._state_xv()
        out = self.system.outputs(self.contact, x, v, self.physical_load())
        diss, loss, work = self._books()
        out["t"] = self.t
        out["contact"] = self.contact != FREE
        out["dissipated"] = diss
        out["impact_loss"] = loss
        out["external_work"] = work
        out["balance"] = out["mechanical"] + diss + loss - work
        out["n_contacts"] = self.n_contacts
        out["last_contact_time"] = self.last_contact_time
        return out

    @property
    def counters(self) -> dict:
        return {
            "steps": self.n_steps,
            "factorizations": self.n_factorizations,
            "contacts": self.n_contacts,
            "releases": self.n_releases,
        }

    def _record_event(self, kind: str, stop: str, hinge_rate: float, e_before: float, e_after: float):
        jump = e_before - e_after
        self.impact_loss += jump
        if kind == "contact":
            self.n_contacts += 1
        else:
            self.n_releases += 1
        self.events.append(ContactEvent(self.t, kind, stop, float(hinge_rate), float(jump)))

    # ------------------------------------------------------------------ state (for FMU get/set state)
    def get_state(self) -> dict:
        """A deep copy of the full internal state (plain Python / numpy data)."""
        return copy.deepcopy(self._state_dict())

    def set_state(self, state: dict) -> None:
        self._load_state_dict(copy.deepcopy(state))

    _BASE_FIELDS = (
        "t",
        "status_flag",
        "message",
        "n_steps",
        "n_factorizations",
        "n_contacts",
        "n_releases",
        "dissipated",
        "impact_loss",
        "external_work",
        "contact",
    )

    def _state_dict(self, with_events: bool = True) -> dict:
        d = {k: getattr(self, k) for k in self._BASE_FIELDS}
        c = self.system.config
        d["config"] = [float(c.omega), bool(c.droop), bool(c.flap)]
        d["held"] = self.f_held is not None
        d["f_held"] = np.zeros(self.system.model.n_dof) if self.f_held is None else self.f_held.copy()
        if with_events:
            d["events"] = [(e.t, e.kind, e.stop, e.hinge_rate, e.energy_jump) for e in self.events]
        else:
            d["n_events"] = len(self.events)
        return d

    def _load_state_dict(self, d: dict) -> None:
        for k in self._BASE_FIELDS:
            setattr(self, k, d[k])
        omega, droop, flap = d["config"]
        self.system.set_config(Config(float(omega), bool(droop), bool(flap)))
        self.f_held = np.asarray(d["f_held"], float).copy() if d["held"] else None
        self._held_gen = {}
        if "events" in d:
            self.events = [ContactEvent(*e) for e in d["events"]]
        else:
            del self.events[d["n_events"] :]  # events are only ever appended

    def checkpoint(self) -> dict:
        """A cheap restore point (taken before every FMU step): the state dict without the event
        list, which :meth:`rollback` restores by truncation (events are only ever appended)."""
        return self._state_dict(with_events=False)

    def rollback(self, cp: dict) -> None:
        """Return to a :meth:`checkpoint` taken earlier in this run."""
        self._load_state_dict(cp)

    def describe(self) -> str:
        return f"{self.name} at t = {self.t:.6g} s, {STATUS_NAMES[self.contact]}, {self.counters}"
