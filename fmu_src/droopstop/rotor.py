"""A blade on a turning rotor: rotor speed, azimuth, retracting stops and the aerodynamic load,
stepped one input interval at a time (the FMI-free engine of both the FMU and library runs).

Over an interval [t, t + h] the inputs are held (:class:`RotorInputs`).  Governing equations in the
method's coordinates (see :mod:`droopstop.dynamics`)::

    M x'' + C x' + (K + Omega_q^2 G) x = f + T^T [ f_aero(t, w, w'; Omega, psi, theta, V, V_z)
                                                  - (Omega^2 - Omega_q^2) K_G w ]_(held at t)
    psi(t + h) = psi(t) + Omega h

* Omega_q is Omega rounded to ``resolution`` (a fraction of the nominal speed NR): the implicit
  Newmark operators are rebuilt only when it changes (0: every change is exact, and costly); the
  small rest of the centrifugal stiffness is part of the held load.
* Stops (:class:`StopSchedule`): a stop retracts when Omega >= retract x NR and extends again when
  Omega <= engage x NR (engage < retract: the counterweight's hysteresis, thesis Fig. 1-2).  A stop
  extends only into a gap, and one that retracts under a resting blade releases it without
  creating energy (:meth:`~droopstop.solvers.base.ImpactSolver.set_config`).
* The bracketed load is evaluated from the state at t and held over the interval (zero-order
  hold); with the aerodynamics off and Omega_q = Omega nothing is held, and a run at Omega = 0 is
  exactly the drop test.

Modal methods at varying Omega use the fixed non-rotating bases with the projected, coupled
Omega^2 Phi^T K_G Phi (:mod:`droopstop.dynamics`): the rotor speed changes no basis and needs no
re-projection, and up to 30 %NR the centrifugal stiffness is at most 9 % of its full-speed value.
Measured against physical space (Newmark at 5e-5 s, converged: 2e-4 s differs by 8.6e-5 in the tip
and 8.7e-4 in the hinge angle) over a 10 s H-46 engagement from rest on the stop (0 -> 30 %NR,
40 kt headwind, 3 deg collective, 5 ms intervals; tests/test_rotation.py), as max over time of
|modal - physical| / max |physical| (:data:`MODAL_ERROR`; benchmarks/bench_methods.py):

    method              tip      hinge   stop contacts (physical: 7)   wall time (physical 5e-5 s: 27 s)
    swap_on  4          0.0013   0.018   8                             0.40 s
    swap_on  8          <1e-4    3e-4    7                             0.50 s
    swap_off 6          0.025    0.087   26 (chatter)                  0.36 s
    swap_off 12         0.017    0.062   12                            0.84 s
    swap_on_thesis 4    0.40     1.83    5                             0.28 s
    swap_on_thesis 8    0.054    0.20    7                             0.38 s

swap_on (:class:`droopstop.methods.SwapOn`) takes both mode sets from one basis and treats the
stop as rigid with its moment from the equations of motion, so it releases where physical space
does (a still-air run-up lifts off at 11.4822 s, as physical space, with no re-contact).  The
thesis's swap-on (swap_on_thesis) decides releases on the hinge rotation of the truncated
cantilevered modes, which carry almost none of it: its releases come early and chatter.  swap_off
keeps the hinged modes on the stop and lifts off where physical space does, but its penalty
spring in few modes chatters in repeated impacts.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from .build import Unit
from .dynamics import Config
from .kernel import RECORD, station_values
from .phase import speed_level
from .threads import single

#: intervals whose inputs RotorRun.history evaluates ahead (see there)
AHEAD = 64

#: the inputs' physical bounds, the FMU's too (droopstop.variables): a rotor speed up to twice the
#: nominal, pitch angles within +-90 deg, wind and airwake velocities within 100 m/s (194 kt:
#: beyond any deck wind).  Outside, an interval is refused: its run fails, naming the value.
MAX_SPEED_RATIO = 2.0
MAX_PITCH = math.pi / 2
MAX_WIND = 100.0

# where a history row's outputs are in the compiled step's record
_HA, _TD, _TV, _HR, _ME = (
    RECORD[k] for k in ("hinge_angle", "tip_deflection", "tip_velocity", "hinge_rate", "mechanical")
)

__all__ = ["StopSchedule", "RotorInputs", "RotorRun", "RotorHistory", "MODAL_ERROR"]

#: max over time of |modal - physical| / max |physical| in a 10 s H-46 engagement against physical
#: space at 5e-5 s (module docstring; measured 2026-12-15, checked by
#: tests/test_rotation.py::test_modal_methods_in_an_engagement)
MODAL_ERROR = {
    ("swap_on", 4): {"tip": 0.0013, "hinge": 0.018},
    ("swap_on", 8): {"tip": 1e-4, "hinge": 3e-4},
    ("swap_off", 6): {"tip": 0.025, "hinge": 0.087},
    ("swap_off", 12): {"tip": 0.017, "hinge": 0.062},
    ("swap_on_thesis", 4): {"tip": 0.40, "hinge": 1.83},
    ("swap_on_thesis", 8): {"tip": 0.054, "hinge": 0.20},
}


@dataclass(frozen=True)
class StopSchedule:
    """When the stops retract and extend again, as fractions of the nominal rotor speed."""

    retract: bool = True
    droop_retract: float = 0.70
    droop_engage: float = 0.50
    flap_retract: float = 0.35
    flap_engage: float = 0.25

    def __post_init__(self):
        for stop in ("droop", "flap"):
            lo, hi = getattr(self, f"{stop}_engage"), getattr(self, f"{stop}_retract")
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
                raise ValueError(
                    f"{stop} stop: engage speed {lo!r} must be below the retract speed {hi!r} (fractions of NR, >= 0)"
                )

    def next(self, config: Config, ratio: float) -> tuple[bool, bool]:
        """(droop extended, flap extended) at rotor speed ``ratio`` x NR, from the current state."""
        droop, flap = config.droop, config.flap
        if not self.retract:
            return True, True
        if droop and ratio >= self.droop_retract:
            droop = False
        elif not droop and ratio <= self.droop_engage:
            droop = True
        if flap and ratio >= self.flap_retract:
            flap = False
        elif not flap and ratio <= self.flap_engage:
            flap = True
        return droop, flap


@dataclass(slots=True)  # (slots: made and read once per interval, a third faster than a dict's)
class RotorInputs:
    """Inputs held over an interval: rotor speed [rad/s], pitch (theta_0, theta_1c, theta_1s) [rad],
    wind (V_x, V_y) [m/s] in the hub frame, airwake vertical velocity at the stations [m/s]."""

    omega: float = 0.0
    pitch: tuple = (0.0, 0.0, 0.0)
    wind: tuple = (0.0, 0.0)
    vz: np.ndarray | list | float = 0.0


#: the types of an input's fields that nothing can change after the call (kept as they are)
_FIXED = (float, int, tuple, np.floating, np.integer)
_PLAIN = frozenset({float, int, tuple, bool})  # (the common ones, by type alone: cheaper than isinstance)


def _as_called(inp, seen: set):
    """``inp`` as it is now, for RotorRun.history's inputs evaluated ahead: the object itself when
    neither it nor a field of it can change before its interval is taken, else a copy (an inputs
    function may return one object each time, or an airwake array it fills in place, and change
    it at the next call: the interval must see the values of its own call).  ``seen``: the ids of
    the objects already taken in this chunk (a second return of one is copied)."""
    if type(inp) is not RotorInputs and not isinstance(inp, RotorInputs):
        return inp  # (its interval is refused, naming it: RotorRun.configure)
    o, p, w, v = fields = inp.omega, inp.pitch, inp.wind, inp.vz
    if (type(o) in _PLAIN and type(p) in _PLAIN and type(w) in _PLAIN and type(v) in _PLAIN) or all(
        isinstance(x, _FIXED) for x in fields
    ):
        key = id(inp)
        if key not in seen:
            seen.add(key)
            return inp
    # (a list, an array: copy.copy gives the same values and types, an array's data copied)
    return RotorInputs(*(x if isinstance(x, _FIXED) else copy.copy(x) for x in fields))


def _number(name: str, value, lo: float, hi: float, unit: str) -> float:
    """``value`` as a float in [lo, hi] (numbers as float() takes them); ValueError naming it else."""
    try:
        got = None if isinstance(value, bool) else float(value)
    except (TypeError, ValueError, OverflowError):
        got = None
    if got is None or not lo <= got <= hi:
        raise ValueError(f"{name} = {value!r} must be a number in [{lo:.6g}, {hi:.6g}] {unit}")
    return got


def _numbers(name: str, value, k: int, bound: float, unit: str) -> tuple:
    """``value`` as k floats in [-bound, bound]; ValueError naming it and what is allowed else."""
    try:
        items = list(value)
    except TypeError:
        items = None
    if items is None or len(items) != k or isinstance(value, (str, bytes)):
        raise ValueError(f"{name} = {value!r} must be {k} numbers in [{-bound:.6g}, {bound:.6g}] {unit}")
    return tuple(_number(name, x, -bound, bound, unit) for x in items)


def _airwake(vz, ns: int) -> list:
    """The airwake ``vz`` [m/s] as its ns values at the stations (the compiled step's reading of it,
    droopstop.kernel's station_values: one number or ns of them, as float() takes numbers), each
    within MAX_WIND; ValueError naming the value and what is allowed otherwise."""
    values = station_values(vz, ns)
    if values is None or not all(-MAX_WIND <= x <= MAX_WIND for x in values):
        try:
            got = np.asarray(vz, dtype=float)
        except (TypeError, ValueError):
            got = None
        text = repr(vz)
        text = text if len(text) <= 160 else text[:157] + "..."
        shape = "" if got is None or got.ndim == 0 else f" (shape {got.shape})"
        raise ValueError(
            f"airwake vz = {text}{shape} must be one number or {ns} numbers, one per station, "
            f"in [{-MAX_WIND:g}, {MAX_WIND:g}] m/s"
        )
    return values


@dataclass
class RotorRun:
    """Steps a built :class:`~droopstop.build.Unit` on a turning rotor (module docstring)."""

    unit: Unit
    nominal_speed: float
    resolution: float = 0.005
    schedule: StopSchedule = field(default_factory=StopSchedule)
    psi: float = 0.0

    def __post_init__(self):
        from .kernel import KernelStep

        #: the compiled step (droopstop.kernel), None where it does not load or serve the method
        self.kernel = KernelStep.for_run(self)
        if not (math.isfinite(self.nominal_speed) and self.nominal_speed > 0):
            raise ValueError(f"nominal rotor speed {self.nominal_speed!r} rad/s must be finite and > 0")
        if not (math.isfinite(self.resolution) and 0 <= self.resolution <= 0.05):
            raise ValueError(f"speed resolution {self.resolution!r} must be in [0, 0.05] (a fraction of NR)")
        if not math.isfinite(self.psi):
            raise ValueError(f"azimuth {self.psi!r} rad must be finite")

    @property
    def solver(self):
        return self.unit.solver

    def configure(self, inp: RotorInputs) -> None:
        """Stops, the phases' rotor speed and the held-load hook for an interval with inputs ``inp``."""
        solver, model, aero = self.unit.solver, self.unit.model, self.unit.aero
        if not isinstance(inp, RotorInputs):
            raise ValueError(f"the inputs of an interval must be a RotorInputs, got {inp!r}")
        top = MAX_SPEED_RATIO * self.nominal_speed
        omega = _number("rotor speed omega", inp.omega, 0.0, top, f"rad/s (up to {MAX_SPEED_RATIO:g} x NR)")
        pitch = _numbers("pitch (theta_0, theta_1c, theta_1s)", inp.pitch, 3, MAX_PITCH, "rad")
        wind = _numbers("wind (V_x, V_y)", inp.wind, 2, MAX_WIND, "m/s")
        droop, flap = self.schedule.next(self.unit.system.config, omega / self.nominal_speed)
        q = self.resolution * self.nominal_speed
        omega_q = speed_level(omega, q)
        solver.set_config(Config(omega_q, droop, flap))
        rest = omega * omega - omega_q * omega_q
        if aero is None and rest == 0:
            solver.state_load = None
            if solver.f_held is not None:
                solver.hold_load(None)
            return
        KG = model.K_G
        psi = self.psi
        vz = inp.vz
        if aero is not None:
            vz = _airwake(vz, aero.n_stations)

        def load(t, w, v):
            f = -rest * (KG @ w) if rest else np.zeros(len(w))
            if aero is not None:
                f = f + aero.load(w, v, omega, psi, pitch, wind, vz)
            return f

        solver.state_load = load

    def advance(self, t_end: float, inp: RotorInputs) -> tuple[bool, str]:
        """Advance to ``t_end`` [s] with the inputs held; on failure the state is rolled back."""
        if self.kernel is not None and self.kernel.step(t_end, inp):
            return True, ""
        return self._advance_reference(t_end, inp)

    def _advance_reference(self, t_end: float, inp: RotorInputs) -> tuple[bool, str]:
        """:meth:`advance` on the numpy reference path (the compiled step declined the interval)."""
        solver = self.unit.solver
        t0 = solver.t
        cp = solver.checkpoint()
        hook = solver.state_load
        try:
            with single():  # new operators, event location: small matrices (droopstop.threads)
                self.configure(inp)
                ok, msg = solver.advance_to(t_end)
        except (ValueError, FloatingPointError, ArithmeticError, np.linalg.LinAlgError) as exc:
            ok, msg = False, f"{type(exc).__name__}: {exc}"
        finally:
            solver.event_expected = False
        if not ok:
            solver.rollback(cp)
            solver.state_load = hook
            return False, msg
        self.psi += float(inp.omega) * (solver.t - t0)
        return True, ""

    def history(self, t_end: float, dt: float, inputs, ahead: int = AHEAD) -> RotorHistory:
        """Run to ``t_end`` [s] in intervals of ``dt`` [s] with ``inputs(t) -> RotorInputs`` evaluated at
        each interval's start; a failure ends the run (the history up to it is kept).  BLAS runs on one
        thread throughout (droopstop.threads.single), the calls of ``inputs`` included.

        ``inputs`` is a function of t: it is called once per interval, in order, but up to ``ahead``
        intervals before the interval is taken, so that the compiled step takes the intervals
        between two rotor-speed levels in one call (KernelStep.advance_table).  Each interval sees
        the values of its own call: an object returned again, or a field that can change (a list,
        an array filled in place), is copied at the call.  An inputs function that reads the run's
        own state (a controller) needs ``ahead=1``: each call then comes just before its interval
        (as always without the compiled step).  An exception of ``inputs`` is raised when its
        interval is reached, after the intervals before it; the history to there is the same
        either way, to the bit."""
        if not (math.isfinite(dt) and dt > 0 and math.isfinite(t_end)):
            raise ValueError(f"need a finite t_end and dt > 0, got t_end = {t_end!r} s, dt = {dt!r} s")
        if type(ahead) is not int or ahead < 1:
            raise ValueError(f"ahead must be an integer >= 1 (intervals), got {ahead!r}")
        solver, system = self.unit.solver, self.unit.system
        t0 = solver.t
        n = int(math.ceil((t_end - t0) / dt * (1 - 1e-12)))
        blocks = []  # the rows' arrays: the compiled runs' (k, 12), the single intervals' lists
        rows = [self._row()]
        append = rows.append
        status, message = "finished", ""
        kernel = self.kernel
        step = kernel.step if kernel is not None else None
        run = kernel.advance_table if kernel is not None and ahead > 1 else None
        if run is None:
            ahead = 1  # (nothing to take in one call: each input just before its interval)
        # the inputs evaluated ahead: of intervals k0 ... k0 + len(chunk) - 1, the next one chunk[pos]
        chunk, pos, failure, table, good = [], 0, None, None, 0
        # one BLAS thread for the whole run, as for each of its steps (droopstop.threads): opened
        # once here, the steps' own single() cost nothing
        with single():
            k = 0
            while k < n:
                if pos == len(chunk):
                    if failure is not None:
                        raise failure
                    chunk, pos = [], 0
                    seen = set()
                    try:
                        for j in range(k, min(n, k + ahead)):
                            inp = inputs(t0 + j * dt)
                            chunk.append(_as_called(inp, seen) if ahead > 1 else inp)
                    except Exception as exc:  # noqa: BLE001 - raised when its interval comes
                        if not chunk:
                            raise
                        failure = exc
                    table, good = kernel.table(chunk) if run is not None else (None, 0)
                if pos < good:
                    got = run(t0, dt, t_end, k, table, pos, good - pos)
                    if got is not None:
                        if rows:
                            blocks.append(np.array(rows, dtype=float))
                            rows = []
                            append = rows.append
                        blocks.append(got)
                        k += len(got)
                        pos += len(got)
                        continue
                inp = chunk[pos]
                pos += 1
                t_next = t0 + (k + 1) * dt
                if t_next > t_end:  # (min(t_next, t_end) without a builtin call, 0.2 us a step)
                    t_next = t_end
                k += 1
                if step is not None and step(t_next, inp):  # (advance's compiled step, without its call)
                    append(self._row())
                    continue
                ok, msg = self._advance_reference(t_next, inp)
                if not ok:
                    status, message = "failed", msg
                    break
                append(self._row())
        # (one conversion of the rows, then its columns; the status column as integers)
        if rows:
            blocks.append(np.array(rows, dtype=float))
        table = np.vstack(blocks).T.copy() if len(blocks) > 1 else blocks[0].T.copy()
        cols = dict(zip(RotorHistory.COLUMNS, table))
        cols["status"] = table[RotorHistory.COLUMNS.index("status")].astype(int)
        return RotorHistory(cols, list(solver.events), status, message, system.model.blade.length)

    def point_outputs(self) -> dict:
        """The library's record of the current point (:meth:`ImpactSystem.outputs`): the compiled
        step's, when it took the step that led here, else computed from the state."""
        k = self.kernel
        if k is not None and k.current:
            return k.outputs()
        solver = self.unit.solver
        x, v = solver._state_xv()
        return self.unit.system.outputs(solver.contact, x, v, solver.physical_load())

    def _row(self):
        solver = self.unit.solver
        diss, loss, work = solver._books()
        k = self.kernel
        if k is not None and k.current:  # the compiled step's record, as point_outputs reads it
            o = k.record
            beta, tip, tip_rate, beta_rate, mech = o[_HA], o[_TD], o[_TV], o[_HR], o[_ME]
        else:
            y = self.point_outputs()
            beta, tip, tip_rate, beta_rate = y["hinge_angle"], y["tip_deflection"], y["tip_velocity"], y["hinge_rate"]
            mech = y["mechanical"]
        return (
            solver.t, beta, tip, tip_rate, beta_rate, solver.contact, self.psi, self.unit.system.config.omega, mech,
            diss, loss, work,
        )  # fmt: skip


@dataclass
class RotorHistory:
    """Columns (arrays over the interval ends, t = 0 included) of :meth:`RotorRun.history`."""

    cols: dict
    events: list
    status: str
    message: str
    length: float

    COLUMNS = (
        "t",
        "hinge_angle",
        "tip_deflection",
        "tip_velocity",
        "hinge_rate",
        "status",
        "psi",
        "omega_q",
        "mechanical",
        "dissipated",
        "impact_loss",
        "external_work",
    )

    def __getitem__(self, name):
        return self.cols[name]

    @property
    def balance(self) -> np.ndarray:
        """E_mech + dissipated + impact loss - external work [J]: constant when the books close."""
        c = self.cols
        return c["mechanical"] + c["dissipated"] + c["impact_loss"] - c["external_work"]
