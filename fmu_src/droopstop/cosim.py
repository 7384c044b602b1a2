"""Co-simulation core of the droop-stop blade: parameters, inputs, stepping, outputs and state, without FMI.

The FMU (``fmu_src/droopstopblade_fmi2_slave.py``) only maps FMI variables onto this class.  One
communication step from t to t + h, with the inputs u (:data:`INPUTS`) held over it::

    check t, h and u;  Omega = rotor.speed
    stops: each retracts when Omega >= retractSpeed x NR and extends again when Omega <= engageSpeed x NR
    phases at Omega_q = Omega rounded to solver.speedResolution x NR   (K + Omega_q^2 K_G)
    held load f = f_aero(t, w, v; Omega, psi, pitch, wind, airwake) - (Omega^2 - Omega_q^2) K_G w
    solver.advance_to(t + h);   psi += Omega h

with the solver's own internal steps (the thesis rule, or ``solver.maxStep``) and contacts located
inside them exactly as in :func:`~droopstop.drop.simulate_drop`.  The load is evaluated from the
state at the start of the step and held over it (zero-order hold, as the master holds the
inputs); the operators are rebuilt only when Omega_q changes, and the small rest of the
centrifugal stiffness is part of the held load.  A refused or failed step leaves the state
untouched (rolled back), so a master can retry with a smaller step.  At Omega = 0 with the
aerodynamics off nothing is held and every drop test is exactly as before.

The parameter, input and output tables are :mod:`droopstop.variables` (the single source of names,
units, defaults and allowed ranges; the FMU registers its variables from them), re-exported here.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from . import variables as _variables
from .build import build_unit
from .dynamics import DROOP, FLAP, ImpactSystem
from .kernel import RECORD
from .kernel import status as kernel_status
from .methods import METHODS, get_method
from .presets import get_preset, rotor_defaults, stop_angles
from .rotor import MAX_SPEED_RATIO, RotorInputs, RotorRun, StopSchedule
from .shared import store_for
from .units import DEG
from .variables import (  # noqa: F401 - the tables are re-exported (__all__)
    _INPUT_HI,
    _INPUT_LO,
    _INPUT_NAMES,
    CALCULATED,
    FLAP_STOP_DEFAULT,
    INPUT,
    INPUTS,
    MAX_COMMUNICATION_STEP,
    MAX_ELEMENTS,
    MAX_STATIONS,
    MAX_WIND,
    MIN_STEP_FRACTION,
    OUTPUTS,
    PARAM,
    PARAMETERS,
    InputSpec,
    OutputSpec,
    ParamSpec,
)

# the unit, and the variable tables of droopstop.variables re-exported
__all__ = ["BladeCoSim", "validate_parameters", "work_limit_for", "WORK_BUDGET_S", "fmi_outputs", *_variables.__all__]


#: Budget of the planned work of one communication step [s] (:func:`work_limit_for`); events may
#: add half as much again before the call fails and is rolled back.  Each solver class converts it
#: into its own work units with costs measured on this project's 2-core machine
#: (``work_limit_for`` of :class:`~droopstop.solvers.newmark.NewmarkSolver` and
#: :class:`~droopstop.solvers.exact.ExactModalSolver`; benchmarks/bench_limits.py).
WORK_BUDGET_S = 2.0


def work_limit_for(system: ImpactSystem) -> tuple[int, int]:
    """(work limit, single-step weight) of one communication step for ``system`` (see
    :class:`~droopstop.solvers.base.ImpactSolver`), from the method's solver class."""
    return system.scheme.solver.work_limit_for(system, WORK_BUDGET_S)


def validate_parameters(values: dict) -> tuple[dict, list]:
    """Check every parameter; returns (clean values, warnings) or raises ValueError listing all problems."""
    clean = {p.name: p.default for p in PARAMETERS}
    unknown = sorted(set(values) - set(clean))
    problems = [f"unknown parameter {u!r}; known: {sorted(clean)}" for u in unknown]
    for name, value in values.items():
        if name in PARAM:
            reason = PARAM[name].check(value)
            if reason:
                problems.append(reason)
            else:
                kind = PARAM[name].kind
                clean[name] = kind(value)
    warnings = []
    if not problems and clean["stops.presetAngles"]:
        # the preset carries its stops (as rotor.nominalSpeed = 0 takes its speed); a value a user set
        # that would be ignored is refused rather than dropped silently
        preset = clean["blade.preset"]
        for name, angle in zip(("droopStop.angle", "flapStop.angle"), stop_angles(preset)):
            given = clean[name]
            if name in values and not (
                math.isclose(given, PARAM[name].default, abs_tol=1e-12) or math.isclose(given, angle, abs_tol=1e-12)
            ):
                problems.append(
                    f"{name} = {given!r} rad ({given / DEG:.4g} deg) is set, but stops.presetAngles = true takes "
                    f"the {preset} preset's {angle!r} rad ({angle / DEG:.4g} deg): set stops.presetAngles = false "
                    f"to use your own angle"
                )
            clean[name] = angle
    if not problems:
        # cross-parameter rules
        drop = clean["init.mode"] == "drop"
        if drop and not clean["init.hingeAngle"] > clean["droopStop.angle"]:
            problems.append(
                f"init.hingeAngle = {clean['init.hingeAngle']!r} rad must be above droopStop.angle = "
                f"{clean['droopStop.angle']!r} rad (the blade is dropped onto the stop)"
            )
        if clean["flapStop.enabled"]:
            if not clean["flapStop.angle"] > clean["droopStop.angle"]:
                problems.append(
                    f"flapStop.angle = {clean['flapStop.angle']!r} rad must be above droopStop.angle = "
                    f"{clean['droopStop.angle']!r} rad: raise flapStop.angle or lower droopStop.angle"
                )
            elif drop and not clean["init.hingeAngle"] < clean["flapStop.angle"]:
                problems.append(
                    f"init.hingeAngle = {clean['init.hingeAngle']!r} rad ({clean['init.hingeAngle'] / DEG:.4g} deg) "
                    f"must be below flapStop.angle = {clean['flapStop.angle']!r} rad "
                    f"({clean['flapStop.angle'] / DEG:.4g} deg) when flapStop.enabled = true: lower init.hingeAngle "
                    f"or raise flapStop.angle"
                )
        if clean["stops.retract"]:
            for stop in ("droopStop", "flapStop"):
                lo, hi = clean[f"{stop}.engageSpeed"], clean[f"{stop}.retractSpeed"]
                if not lo < hi:
                    problems.append(
                        f"{stop}.engageSpeed = {lo!r} must be below {stop}.retractSpeed = {hi!r} (the hysteresis of "
                        f"the counterweight): lower {stop}.engageSpeed or raise {stop}.retractSpeed"
                    )
        droop = stop_angles(clean["blade.preset"])[0]
        if not math.isclose(droop, clean["droopStop.angle"], abs_tol=1e-12):
            warnings.append(
                f"droopStop.angle = {clean['droopStop.angle']!r} rad differs from the {clean['blade.preset']} "
                f"preset's {droop!r} rad; using the parameter (stops.presetAngles = false)"
            )
    if problems:
        raise ValueError("; ".join(problems))
    return clean, warnings


#: (FMI name, record key or None, index or None) in the order of OUTPUTS (OutputSpec.record); a key
#: None: an output of the unit's own state (fmi_outputs)
_FROM_RECORD = tuple(
    (o.name, o.record.split("[")[0], int(o.record[o.record.index("[") + 1 : -1]) if "[" in o.record else None)
    if o.record
    else (o.name, None, None)
    for o in OUTPUTS
)


#: the FMU's own outputs (key None in _FROM_RECORD), in the order fmi_outputs computes them
_OWN = (
    "droopStop.contact",
    "droopStop.moment",
    "droopStop.contacts",
    "droopStop.lastContactTime",
    "flapStop.contact",
    "flapStop.moment",
    "rotor.azimuth",
    "droopStop.retracted",
    "flapStop.retracted",
)


def _by_key(key: str, index) -> str:
    return f"record[{key!r}]" if index is None else f"record[{key!r}][{index}]"


def _by_position(key: str, index) -> str:
    # the compiled step's record (droopstop.kernel.RECORD: its positions in KernelStep's output
    # array) and the energy books (dissipated, impact_loss, external_work)
    books = ("dissipated", "impact_loss", "external_work")
    if key in books:
        return f"books[{books.index(key)}]"
    return f"record[{RECORD[key] + (index or 0)}]"


def _record_builder(source=_by_key):
    """``build(record, own[, books]) -> {FMI name: value}`` in the order of OUTPUTS, from
    _FROM_RECORD: one dict display, generated once (a loop over the 20 outputs costs 3 us at every
    step).  ``source(key, index)`` is the expression of a record entry: by key in the library's
    record (a dict), or by position in the compiled step's output array."""
    assert sorted(n for n, k, _ in _FROM_RECORD if k is None) == sorted(_OWN)
    items = []
    for name, key, index in _FROM_RECORD:
        value = f"own[{_OWN.index(name)}]" if key is None else source(key, index)
        items.append(f"{name!r}: {value}")
    code = "def build(record, own, books=None):\n    return {" + ", ".join(items) + "}\n"
    scope = {}
    exec(compile(code, "<droopstop.cosim output record>", "exec"), scope)  # noqa: S102 - our own table
    return scope["build"]


_BUILD_RECORD = _record_builder()
_BUILD_FROM_KERNEL = _record_builder(_by_position)
_TWO_PI = 2 * math.pi


def fmi_outputs(record: dict, status: int, droop_contacts: int, last_contact: float, psi: float, config, flap_stop):
    """The FMU's outputs by their FMI names (the order of :data:`OUTPUTS`) from the library's record
    of one point (the keys of ImpactSystem.outputs and the energy books; see OutputSpec.record) and
    the unit's own state: contact status, droop-stop contacts and the time of the last [s], the
    unwrapped azimuth [rad], the configuration and whether the flap stop is enabled.  The one place
    the record is written."""
    own = _own(record["stop_moment"], status, droop_contacts, last_contact, psi, config, flap_stop)
    return _BUILD_RECORD(record, own)


def _own(moment, status, droop_contacts, last_contact, psi, config, flap_stop) -> tuple:
    """The unit's own outputs (_OWN's order) from the stop moment of the record and its state."""
    droop, flap = status == DROOP, status == FLAP
    return (
        droop,
        moment if droop else 0.0,
        droop_contacts,
        float(last_contact),
        flap,
        moment if flap else 0.0,
        math.fmod(psi, _TWO_PI) % _TWO_PI,
        not config.droop,
        not (flap_stop and config.flap),
    )


_le = operator.le
_GET_INPUTS = operator.itemgetter(*_INPUT_NAMES)  # (a tuple of the inputs' values in INPUTS order)
_LO_LIST, _HI_LIST = _INPUT_LO.tolist(), _INPUT_HI.tolist()


@dataclass
class BladeCoSim:
    """The droop-stop blade as a co-simulation unit (SI units throughout).

    Build with :meth:`create` from FMI-style parameter names (see :data:`PARAMETERS`); set the
    inputs (:data:`INPUTS`) with :meth:`set_inputs` before a step.
    """

    params: dict
    warnings: list = field(default_factory=list)

    start_time: float = 0.0

    stop_time: float | None = None

    @classmethod
    def create(
        cls, values: dict | None = None, start_time: float = 0.0, stop_time: float | None = None, inputs=None
    ) -> BladeCoSim:
        """Validate ``values`` (FMI names -> values) and build; the run starts at ``start_time`` [s].
        ``stop_time`` [s] (None: not defined) is the end of the experiment: no step may pass it.
        ``inputs`` (FMI names -> values) replaces input start values (checked at each step)."""
        if isinstance(start_time, bool) or not (isinstance(start_time, (int, float)) and math.isfinite(start_time)):
            raise ValueError(f"start time {start_time!r} s must be finite")
        if start_time < 0:
            raise ValueError(f"start time {start_time!r} s must be >= 0")
        if stop_time is not None:
            if isinstance(stop_time, bool) or not (isinstance(stop_time, (int, float)) and math.isfinite(stop_time)):
                raise ValueError(f"stop time {stop_time!r} s must be finite")
            if not stop_time > start_time:
                raise ValueError(f"stop time {stop_time!r} s must be after the start time {start_time!r} s")
            stop_time = float(stop_time)
        clean, warnings = validate_parameters(dict(values or {}))
        self = cls(clean, warnings, float(start_time), stop_time)
        self._count = (0, 0, -1.0)  # (events seen, droop contacts, time of the last one)
        self._outputs = None
        self.inputs = {i.name: i.start for i in INPUTS}
        self._build()
        if inputs:
            self.set_inputs(inputs)
        return self

    def _build(self):
        p = self.params
        overrides = dict(droop_stop_angle=p["droopStop.angle"], stop_stiffness_factor=p["stop.stiffnessFactor"])
        overrides["flap_stop_angle"] = p["flapStop.angle"] if p["flapStop.enabled"] else None
        rotor = rotor_defaults(p["blade.preset"])
        self.nominal_speed = p["rotor.nominalSpeed"] or rotor["nominal_speed"]
        method = p["solver.method"]
        scheme = get_method(method)
        try:
            n_dof = 2 * p["blade.nElements"] + 1  # two per node and the hinge's second slope, root clamped
            if scheme.modal and p["solver.nModes"] > n_dof:
                raise ValueError(
                    f"solver.nModes = {p['solver.nModes']} is out of range; allowed [1, {n_dof}] "
                    f"(the DOFs of {p['blade.nElements']} elements)"
                )
            self.blade = get_preset(p["blade.preset"], **overrides)
            aero = None
            if p["aero.enabled"]:
                aero = dict(
                    n_stations=p["aero.nStations"],
                    chord=p["aero.chord"] or rotor["chord"],
                    rho=p["aero.airDensity"],
                    twist=p["blade.twist"],
                    airfoil=dict(lift_slope=p["aero.liftSlope"], cd0=p["aero.cd0"], stall_angle=p["aero.stallAngle"]),
                )
            # solver.maxStep > 0 replaces the thesis rule (which for physical space is ~3e-8 s because
            # of the penalty stop mode); the event-driven exact method has no step
            dt = p["solver.maxStep"] if p["solver.maxStep"] > 0 and scheme.time_step else None
            unit = build_unit(
                self.blade,
                method=method,
                n_modes=p["solver.nModes"] if scheme.modal else None,
                damping=p["damping.model"],
                n_elements=p["blade.nElements"],
                gauges_x_over_L=[p[f"gauge[{k}].xOverL"] for k in (1, 2, 3)],
                flap_stop=p["flapStop.enabled"],
                dt=dt,
                initial=p["init.mode"],
                beta0=p["init.hingeAngle"],
                t0=self.start_time,
                aero=aero,
            )
            if dt is not None:
                rule = unit.system.thesis_dt()
                if dt < MIN_STEP_FRACTION * rule:
                    raise ValueError(
                        f"solver.maxStep = {dt!r} s is below {MIN_STEP_FRACTION:g} x the thesis rule step "
                        f"{rule:.6g} s of this model and method; allowed 0 (the rule) or "
                        f"[{MIN_STEP_FRACTION * rule:.6g}, 1] s"
                    )
        except ValueError as exc:
            raise ValueError(f"invalid parameters: {exc}") from None
        self.model, self.system, self.solver, self.aero = unit.model, unit.system, unit.solver, unit.aero
        if hasattr(self.solver, "shared"):
            # the blades of a rotor and the cases of a sweep build the same operators: once per process
            store = store_for(tuple(sorted((k, v) for k, v in p.items() if k != "rotor.azimuth0")))
            self.system.shared = self.solver.shared = store
        schedule = StopSchedule(
            p["stops.retract"],
            p["droopStop.retractSpeed"],
            p["droopStop.engageSpeed"],
            p["flapStop.retractSpeed"],
            p["flapStop.engageSpeed"],
        )
        self.run = RotorRun(unit, self.nominal_speed, p["solver.speedResolution"], schedule, p["rotor.azimuth0"])
        why = kernel_status()
        if self.run.kernel is None and why.startswith("the compiled step is not available"):
            self.warnings.append(why)  # the FMU logs it at initialisation
        self.solver.work_limit, self.solver.single_step_weight = work_limit_for(self.system)
        self.radii = [0.0] * MAX_STATIONS
        if self.aero is not None:
            self.radii[: self.aero.n_stations] = self.aero.radii.tolist()
        #: the calculated parameters (droopstop.variables.CALCULATED) by name
        self.calculated = {f"aero.station[{k + 1}].radius": r for k, r in enumerate(self.radii)}
        self.calculated["droopStop.angleUsed"] = p["droopStop.angle"]
        self.calculated["flapStop.angleUsed"] = p["flapStop.angle"]
        assert list(self.calculated) == [c.name for c in CALCULATED]
        self._refresh()

    def set_inputs(self, values: dict) -> None:
        """Set inputs by FMI name (checked when the next step starts, see :data:`INPUTS`)."""
        for name, value in values.items():
            if name not in INPUT:
                raise ValueError(f"unknown input {name!r}; known: {[i.name for i in INPUTS]}")
            self.inputs[name] = value

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        return self.solver.t

    def _check_inputs(self) -> str | None:
        """None when every input is a finite number in its range (then ``self._u`` holds them all,
        a list in INPUTS order), else the reason for the first that is not."""
        inputs = self.inputs
        u = list(_GET_INPUTS(inputs))
        try:
            # compared by map as they are (a master sets every input before every step: this runs
            # at every step, and converting 46 numbers first costs more than comparing them): the
            # floats an FMU master sets, and any number, compare with the bounds; NaN compares
            # False, and what is not a number raises
            fine = all(map(_le, _LO_LIST, u)) and all(map(_le, u, _HI_LIST))
        except TypeError:
            fine = False
        if not fine:
            for spec in INPUTS:
                why = spec.check(inputs[spec.name])
                if why:
                    return why
            u = [float(x) for x in u]  # (each passed its check: a real number in its range)
        self._u = u
        omega = float(u[0])
        top = MAX_SPEED_RATIO * self.nominal_speed
        if omega > top:
            return (
                f"input rotor.speed = {omega!r} rad/s is out of range; allowed [0, {top:.6g}] "
                f"rad/s (twice the nominal speed rotor.nominalSpeed = {self.nominal_speed:.6g} rad/s)"
            )
        scheme = self.system.scheme
        if (omega != 0.0 and not scheme.rotation) or (self.aero is not None and not scheme.aerodynamics):
            ok = [(c.preference, n) for n, c in METHODS.items() if c.rotation and c.aerodynamics and c.preference < 9]
            able = [n for _, n in sorted(ok)]
            return (
                f"solver.method = {self.system.method!r} {scheme.refusal} (rotor.speed = {omega!r} rad/s, "
                f"aero.enabled = {self.aero is not None}); use {', '.join(able[:-1])} or {able[-1]}"
            )
        return None

    def _rotor_inputs(self) -> RotorInputs:
        # the inputs as checked by _check_inputs, in INPUTS order
        u = self._u
        aero = self.aero
        # the airwake as a list of the checked floats: the compiled step copies it as it is, the
        # reference's aerodynamic load converts it (vz - S v)
        vz = u[6 : 6 + aero.n_stations] if aero is not None else 0.0
        return RotorInputs(u[0], (u[1], u[2], u[3]), (u[4], u[5]), vz)

    def do_step(self, t: float, h: float) -> tuple[bool, str]:
        """Advance from communication point ``t`` by ``h`` [s] with the current inputs.  Returns
        (ok, reason); on failure the state is unchanged."""
        try:
            t, h = float(t), float(h)
        except (TypeError, ValueError):
            return False, f"do_step(t={t!r}, h={h!r}): t and h must be real numbers"
        if not (math.isfinite(h) and h > 0):
            return False, f"do_step: communication step h = {h!r} s must be finite and > 0"
        if h > MAX_COMMUNICATION_STEP:
            return False, (
                f"do_step: communication step h = {h!r} s is too long; allowed (0, {MAX_COMMUNICATION_STEP:g}] s"
            )
        if not math.isfinite(t):
            return False, f"do_step: communication point t = {t!r} s must be finite"
        now = self.solver.t
        if abs(t - now) > 1e-9 * max(1.0, abs(now)):
            return False, f"do_step: communication point t = {t!r} s differs from the FMU time {now!r} s"
        if self.stop_time is not None and t + h > self.stop_time + 1e-9 * max(1.0, abs(self.stop_time)):
            return False, (
                f"do_step: t + h = {t + h!r} s is past the stop time {self.stop_time!r} s set in fmi2SetupExperiment"
            )
        if self.solver.status != "running":
            return False, f"do_step: the solver stopped earlier ({self.solver.message})"
        why = self._check_inputs()
        if why:
            return False, f"do_step at t = {now!r} s refused, state unchanged: {why}"
        # the master's own arithmetic (t + h) defines the next communication point, so that outputs
        # land exactly on the master's time grid (FMPy: t_k = t0 + k dt and h = t_{k+1} - t_k)
        ok, msg = self.run.advance(t + h, self._rotor_inputs())
        if not ok:
            return False, f"do_step at t = {now!r} s, h = {h!r} s failed and was rolled back: {msg}"
        self._refresh()
        return True, ""

    @property
    def psi(self) -> float:
        """Blade azimuth [rad] (unwrapped)."""
        return self.run.psi

    def _refresh(self):
        """A new current point: count its contacts now, compute its outputs when first read (a
        master that reads few outputs, or none on some steps, does not pay for the others)."""
        events = self.solver.events
        seen, droop_contacts, last = self._count
        if seen == len(events):  # (most steps: no new event)
            self._outputs = None
            return
        if seen > len(events):  # rolled back or restored: count again
            seen, droop_contacts, last = 0, 0, -1.0
        for e in events[seen:]:
            if e.kind == "contact" and e.stop == "droop":
                droop_contacts += 1
                last = e.t
        self._count = (len(events), droop_contacts, last)
        self._outputs = None

    @property
    def droop_contacts(self) -> int:
        """Number of droop-stop contacts so far."""
        return self._count[1]

    @property
    def outputs(self) -> dict:
        """The outputs (FMI names -> Python values, SI) at the current point."""
        if self._outputs is None:
            self._outputs = self._compute_outputs()
        return self._outputs

    def _compute_outputs(self) -> dict:
        # the library's record of the current point (ImpactSystem.outputs, or the compiled step's,
        # which computes the same), bit-identical to the rows of simulate_drop, then by FMI names
        solver = self.solver
        diss, loss, work = solver._books()
        st = solver.contact
        _, droop_contacts, last = self._count
        kernel = self.run.kernel
        if kernel is not None and kernel.current:
            # the compiled step's record read by position (the same values as by key, one dict
            # fewer at every step: fmi_outputs' table, generated for that array)
            o, system = kernel.record, self.system
            own = _own(o[RECORD["stop_moment"]], st, droop_contacts, last, self.psi, system.config, system.flap_stop)
            return _BUILD_FROM_KERNEL(o, own, (float(diss), float(loss), float(work)))
        y = self.run.point_outputs()
        y["dissipated"], y["impact_loss"], y["external_work"] = float(diss), float(loss), float(work)
        return fmi_outputs(y, st, droop_contacts, last, self.psi, self.system.config, self.system.flap_stop)

    # ------------------------------------------------------------------ state
    STATE_VERSION = 2

    def get_state(self) -> dict:
        """The full internal state as plain data (numpy arrays allowed), for FMU get/serialise state."""
        return {
            "format": "droopstop-cosim",
            "state_version": self.STATE_VERSION,
            "package_version": __version__,
            "params": dict(self.params),
            "inputs": {k: float(v) for k, v in self.inputs.items()},
            "psi": float(self.psi),
            "solver_class": type(self.solver).__name__,
            "solver": self.solver.get_state(),
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` of an instance with the same parameters.

        Raises ValueError (and changes nothing) when the state does not fit this instance.
        """
        if not isinstance(state, dict) or state.get("format") != "droopstop-cosim":
            raise ValueError("not a droopstop co-simulation state")
        if state.get("state_version") != self.STATE_VERSION:
            raise ValueError(f"state version {state.get('state_version')!r} is not {self.STATE_VERSION}")
        if state.get("params") != self.params:
            diff = {
                k: (v, state.get("params", {}).get(k))
                for k, v in self.params.items()
                if state.get("params", {}).get(k) != v
            }
            raise ValueError(f"state was saved with other parameters (this instance, state): {diff}")
        if state.get("solver_class") != type(self.solver).__name__:
            raise ValueError(f"state is for solver {state.get('solver_class')!r}, not {type(self.solver).__name__}")
        inputs = state.get("inputs")
        if not isinstance(inputs, dict) or set(inputs) != set(self.inputs):
            raise ValueError("state inputs must be a mapping of this FMU's inputs")
        if not all(isinstance(v, float) and math.isfinite(v) for v in inputs.values()):
            raise ValueError("state inputs must be finite numbers")
        psi = state.get("psi")
        if not (isinstance(psi, float) and math.isfinite(psi)):
            raise ValueError(f"state azimuth {psi!r} must be a finite number")
        sol = state.get("solver")
        _check_solver_state(self.solver, sol)
        backup = self.solver.get_state()
        self._count = (0, 0, -1.0)  # recount the contacts of the restored history
        try:
            self.solver.set_state(sol)
            self.solver.state_load = None
            self._refresh()
            self._outputs = self._compute_outputs()  # now, so that a state that does not fit fails here
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            self.solver.set_state(backup)
            self._count = (0, 0, -1.0)
            self._refresh()
            raise ValueError(f"state does not fit: {type(exc).__name__}: {exc}") from None
        self.inputs = dict(inputs)
        self.run.psi = psi


#: solver-state arrays in the coordinates of the state's contact status: key -> multiple of its size
_PHASE_SIZED = {"z": 3, "x0": 1, "v0": 1}


def _check_solver_state(solver, sol) -> None:
    """Structural validation of a solver state against the live solver (types, shapes, finiteness)."""
    if not isinstance(sol, dict):
        raise ValueError("solver state must be a mapping")
    ref = solver.get_state()
    missing = sorted(set(ref) - set(sol))
    extra = sorted(set(sol) - set(ref))
    if missing or extra:
        raise ValueError(f"solver state keys differ: missing {missing}, unexpected {extra}")
    phases = solver.system.phases
    contact = sol["contact"]
    if isinstance(contact, bool) or not isinstance(contact, (int, np.integer)) or int(contact) not in phases:
        raise ValueError(f"solver state contact status {contact!r} is not one of {sorted(phases)}")
    for key, rv in ref.items():
        v = sol[key]
        if isinstance(rv, np.ndarray):
            shape = rv.shape
            if key in _PHASE_SIZED:
                # the state is in the coordinates of its own contact status, whose size may differ
                shape = (_PHASE_SIZED[key] * phases[int(contact)].n,)
            if not isinstance(v, np.ndarray) or v.shape != shape or v.dtype != np.float64:
                raise ValueError(f"solver state {key!r} must be a float array of shape {shape}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"solver state {key!r} has non-finite values")
        elif isinstance(rv, bool) or isinstance(rv, str):
            if type(v) is not type(rv):
                raise ValueError(f"solver state {key!r} must be {type(rv).__name__}, got {type(v).__name__}")
        elif isinstance(rv, (int, float)):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"solver state {key!r} must be a number, got {type(v).__name__}")
        elif key == "config":
            if not (
                isinstance(v, (list, tuple))
                and len(v) == 3
                and isinstance(v[0], (int, float))
                and not isinstance(v[0], bool)
                and math.isfinite(v[0])
                and v[0] >= 0
                and isinstance(v[1], bool)
                and isinstance(v[2], bool)
            ):
                raise ValueError("solver state 'config' must be [rotor speed >= 0, droop extended, flap extended]")
        elif key == "events":
            if not isinstance(v, (list, tuple)) or not all(
                isinstance(e, (list, tuple)) and len(e) == 5 and isinstance(e[1], str) and isinstance(e[2], str)
                for e in v
            ):
                raise ValueError("solver state 'events' must be a list of (t, kind, stop, rate, jump)")
    if sol["contact"] not in solver.system.phases:
        raise ValueError(f"solver state contact status {sol['contact']!r} is not one of {sorted(solver.system.phases)}")
    if not (math.isfinite(sol["t"]) and sol["t"] >= 0):
        raise ValueError(f"solver state time {sol['t']!r} must be finite and >= 0")
