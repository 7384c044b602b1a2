"""FMI 2.0 co-simulation adapter of the droop-stop blade (pythonfmu).  FMI glue only.

Every variable is registered from the tables of :mod:`droopstop.cosim`; the physics lives in
:class:`droopstop.cosim.BladeCoSim`.  Misuse never raises into the host: it is logged with the
offending values and refused (parameters at initialisation, steps with fmi2Discard, states with a
logged error and the state left unchanged).

Module-level code here is re-executed by pythonfmu at build time and at every instantiation, so it
only defines things.
"""

from __future__ import annotations

import operator
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, DefaultExperiment, Fmi2Slave, Integer, Real, String
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

import droopstop
from droopstop.cosim import CALCULATED, INPUT, INPUTS, OUTPUTS, PARAM, PARAMETERS, BladeCoSim
from droopstop.statecodec import StateError, decode_state, encode_state

#: base-unit exponents of the units used (FMI 2.0 <UnitDefinitions>)
UNITS = {
    "rad": {"rad": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "s": {"s": 1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "1": {},
    "1/rad": {"rad": -1},
}
REJECTED = "__rejected__"


class UReal(Real):
    """A pythonfmu Real that writes its unit (pythonfmu 0.7 has no unit argument)."""

    def __init__(self, name, unit, **kw):
        super().__init__(name, **kw)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return node


_PHASE_TEXT = {
    "instantiated": "before fmi2EnterInitializationMode",
    "initialisation": "in initialisation mode",
    "stepping": "after fmi2ExitInitializationMode",
    "terminated": "after fmi2Terminate",
}


def _fmi_text(msg: str) -> str:
    # the host logger treats the message as a printf format string
    return str(msg).replace("%", "%%")


class DroopStopBlade(Fmi2Slave):
    """Articulated rotor blade dropped onto its droop stop (Keller 1997), FMI 2.0 co-simulation."""

    author = "droopstop developers"
    description = (
        "Articulated helicopter rotor blade with a droop stop (and optional flap stop) as a conditional "
        "rotational spring, cubic-Hermite FE, integrated in physical space (Newmark), modal swapping off/on, "
        "or event-driven exact modal phases (J. A. Keller, Penn State MS thesis, 1997).  SI units."
    )
    version = droopstop.__version__
    license = "MIT"
    copyright = "droopstop developers"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
    log_categories = {
        **Fmi2Slave.log_categories,
        "logDroopStop": "Model events: initialisation, contacts, state handling.",
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        names = [p.name for p in PARAMETERS] + [i.name for i in INPUTS] + [o.name for o in OUTPUTS + CALCULATED]
        self.guid = (
            "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"droopstop:{droopstop.__version__}:" + ",".join(names))) + "}"
        )
        self._values = {p.name: p.default for p in PARAMETERS}
        self._input_values = {i.name: i.start for i in INPUTS}  # until initialisation, then the core's
        self._core: BladeCoSim | None = None
        self._guard = None  # (publish, pick, copy, its address, count): see _find_guard
        self._refused: str | None = None
        self._start_time = 0.0
        self._stop_time: float | None = None
        # FMI 2.0 life cycle: instantiated -> initialisation -> stepping -> terminated.  The
        # compiled guard in front of pythonfmu (fmu_src/guard) enforces it with statuses; these
        # checks log the same refusals for hosts that reach this class directly.
        self._phase = "instantiated"
        C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial  # noqa: E741
        for p in PARAMETERS:
            kw = dict(
                causality=C.parameter,
                variability=V.fixed,
                description=self._describe(p),
                getter=self._param_getter(p.name),
                setter=self._param_setter(p.name),
            )
            if p.kind is float:
                self.register_variable(UReal(p.name, p.unit or "1", **kw))
            elif p.kind is int:
                self.register_variable(Integer(p.name, **kw))
            elif p.kind is bool:
                self.register_variable(Boolean(p.name, **kw))
            else:
                self.register_variable(String(p.name, **kw))
        for i in INPUTS:
            rng = f" Allowed [{i.lo:g}, {i.hi:g}] {i.unit}; held over a communication step."
            kw = dict(
                causality=C.input,
                variability=V.continuous,
                description=f"{i.description}.{rng}",
                getter=self._input_getter(i.name),
                setter=self._input_setter(i.name),
            )
            self.register_variable(UReal(i.name, i.unit, **kw))
        for c in CALCULATED:
            kw = dict(
                causality=C.calculatedParameter,
                variability=V.fixed,
                initial=I.calculated,
                description=c.description,
                getter=self._calculated_getter(c),
            )
            self.register_variable(UReal(c.name, c.unit, **kw))
        for o in OUTPUTS:
            kw = dict(causality=C.output, initial=I.exact, description=o.description, getter=self._out_getter(o))
            if o.kind is float:
                self.register_variable(UReal(o.name, o.unit or "1", variability=V.continuous, **kw))
            elif o.kind is int:
                self.register_variable(Integer(o.name, variability=V.discrete, **kw))
            else:
                self.register_variable(Boolean(o.name, variability=V.discrete, **kw))
        # value reference -> getter, per type, for the get_* fast paths below
        self._getters = {
            kind: {vr: var.getter for vr, var in self.vars.items() if isinstance(var, kind)}
            for kind in (Real, Integer, Boolean)
        }
        # value reference -> output name, per type, and -> input name (the stepping fast paths)
        out_names = {o.name for o in OUTPUTS}
        self._output_names = {
            kind: {vr: var.name for vr, var in self.vars.items() if isinstance(var, kind) and var.name in out_names}
            for kind in (Real, Integer, Boolean)
        }
        in_names = {i.name for i in INPUTS}
        self._input_names = {vr: var.name for vr, var in self.vars.items() if var.name in in_names}
        self._picks = {}  # (type, references) -> itemgetter of those outputs, or False (_table_get)
        self._keys = {}  # references -> the input names (set_real)
        # value reference -> setter of the settable Reals (a master sets every input at every step)
        self._real_setters = {
            vr: var.setter for vr, var in self.vars.items() if isinstance(var, Real) and var.setter is not None
        }

    # ------------------------------------------------------------------ model description
    @staticmethod
    def _describe(p) -> str:
        rng = f" Allowed: {p.range_text()}." if p.kind is not bool else ""
        return f"{p.description}.{rng} Default {p.default!r}."

    def to_xml(self, model_options=dict()):  # noqa: B006 - signature of the base class
        root = super().to_xml(model_options)
        used = sorted({v.unit for v in self.vars.values() if isinstance(v, UReal)})
        ud = Element("UnitDefinitions")
        for name in used:
            unit = SubElement(ud, "Unit", {"name": name})
            if UNITS.get(name):
                SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        # schema order: after CoSimulation, before LogCategories / DefaultExperiment
        root.insert(list(root).index(root.find("CoSimulation")) + 1, ud)
        # declared ranges (FMI min/max are closed): every input's, and each numeric parameter's
        # closed bounds; an open bound (e.g. stop.stiffnessFactor > 0) is left to the refusal message
        for sv in root.find("ModelVariables"):
            name, node = sv.get("name"), sv[0]
            if name in INPUT:
                node.set("min", repr(INPUT[name].lo))
                node.set("max", repr(INPUT[name].hi))
            elif name in PARAM and PARAM[name].kind in (int, float):
                spec = PARAM[name]
                text = (lambda v: str(int(v))) if spec.kind is int else repr
                if spec.lo is not None and not spec.lo_open:
                    node.set("min", text(spec.lo))
                if spec.hi is not None and not spec.hi_open:
                    node.set("max", text(spec.hi))
        # calculated parameters are initial unknowns (FMI 2.0 section 2.2.8); pythonfmu lists outputs only
        structure = root.find("ModelStructure")
        calc = [
            k + 1 for k, sv in enumerate(root.find("ModelVariables")) if sv.get("causality") == "calculatedParameter"
        ]
        if calc:
            unknowns = SubElement(structure, "InitialUnknowns")
            for index in calc:
                SubElement(unknowns, "Unknown", {"index": str(index)})
        return root

    # ------------------------------------------------------------------ variable access
    def _param_getter(self, name):
        return lambda: self._values[name]

    def _param_setter(self, name):
        def setter(value):
            if self._phase in ("stepping", "terminated") or self._core is not None or self._refused is not None:
                self._log(
                    f"parameter {name} is fixed after initialisation: set to {value!r} refused, "
                    f"keeping {self._values[name]!r}",
                    Fmi2Status.error,
                )
                return
            self._values[name] = value

        return setter

    def _input_getter(self, name):
        def getter():
            core = self._core
            return self._input_values[name] if core is None else core.inputs[name]

        return getter

    def _input_setter(self, name):
        # stored as given; checked (finite, in range) when the next step starts, which a bad value
        # makes a logged fmi2Discard (a set call cannot return a soft status in pythonfmu)
        def setter(value):
            core = self._core
            if core is None:
                self._input_values[name] = value
            else:
                core.inputs[name] = value  # the outputs of the current point do not depend on inputs

        return setter

    def _calculated_getter(self, spec):
        name, start = spec.name, spec.start

        def getter():
            core = self._core
            return start if core is None else core.calculated[name]

        return getter

    def _out_getter(self, spec):
        name, start = spec.name, spec.start

        def getter():
            core = self._core
            return start if core is None else core.outputs[name]

        return getter

    # pythonfmu's get_* check the type of every variable on every call; a master reads all outputs
    # after every step, so these look the getters up in per-type tables instead.
    def _table_get(self, kind, convert, vrs):
        core = self._core
        if core is not None:
            # while stepping, a master reads the outputs after every step, with the same references
            # each time: by name from the current point's record, one itemgetter per list of
            # references (made on its first use), no getter call each
            key = (kind, tuple(vrs))
            pick = self._picks.get(key)
            if pick is None:
                names = self._output_names[kind]
                if len(vrs) and all(vr in names for vr in vrs):
                    got = operator.itemgetter(*(names[vr] for vr in vrs))
                    pick = (lambda out, got=got: (got(out),)) if len(vrs) == 1 else got
                else:
                    pick = False  # not all outputs: the getters below
                if len(self._picks) > 64:
                    self._picks.clear()
                self._picks[key] = pick
            if pick:
                return list(map(convert, pick(core.outputs)))
        getters = self._getters[kind]
        try:
            return [convert(getters[vr]()) for vr in vrs]
        except KeyError:
            self._refuse_access("get", kind, vrs)

    def _refuse_access(self, op, kind, vrs, values=None):
        """Log why an access is wrong (unknown reference, wrong type, a set on an output), then
        raise.  pythonfmu turns any exception into fmi2Fatal; the compiled guard in front of it
        refuses these calls with fmi2Error before they get here, so this is the last line only."""
        fmi = {Real: "Real", Integer: "Integer", Boolean: "Boolean", String: "String"}[kind]
        for k, vr in enumerate(vrs):
            var = self.vars.get(vr)
            if var is None:
                why = f"fmi2{op.capitalize()}{fmi}: value reference {vr!r} is not a variable of this FMU"
            elif not isinstance(var, kind):
                kind_name = {Real: "Real", Integer: "Integer", Boolean: "Boolean", String: "String"}[
                    next(k for k in (Real, Integer, Boolean, String) if isinstance(var, k))
                ]
                why = f"fmi2{op.capitalize()}{fmi}: value reference {vr} is {var.name} of type {kind_name}, not {fmi}"
            elif op == "set" and var.setter is None:
                why = f"fmi2Set{fmi}: {var.name} (value reference {vr}) is an output and cannot be set"
            else:
                continue
            self._log(why, Fmi2Status.error)
            raise ValueError(why)
        raise ValueError(f"fmi2{op.capitalize()}{fmi}: bad value references {list(vrs)!r}")

    def get_real(self, vrs):
        return self._table_get(Real, float, vrs)

    def get_integer(self, vrs):
        return self._table_get(Integer, int, vrs)

    def get_boolean(self, vrs):
        return self._table_get(Boolean, bool, vrs)

    def get_string(self, vrs):
        return self._checked(String, vrs, None, super().get_string)

    def _checked(self, kind, vrs, values, call):
        for vr in vrs:
            var = self.vars.get(vr)
            if var is None or not isinstance(var, kind) or (values is not None and var.setter is None):
                self._refuse_access("get" if values is None else "set", kind, vrs, values)
        return call(vrs) if values is None else call(vrs, values)

    def set_real(self, vrs, values):
        core = self._core
        if core is not None:
            # while stepping, a master sets the inputs before every step: stored by name as the
            # setters store them (checked when the next step starts)
            ref = tuple(vrs)
            keys = self._keys.get(ref)
            if keys is None:
                names = self._input_names
                keys = tuple(names[vr] for vr in ref) if all(vr in names for vr in ref) else False
                if len(self._keys) > 64:
                    self._keys.clear()
                self._keys[ref] = keys
            if keys:
                core.inputs.update(zip(keys, values))
                return
            # not all inputs: the setters below (which log a refusal)
        setters = self._real_setters
        try:
            calls = [setters[vr] for vr in vrs]
        except KeyError:
            return self._checked(Real, vrs, values, super().set_real)  # logs the reason, then refuses
        for setter, value in zip(calls, values):
            setter(value)

    def set_integer(self, vrs, values):
        return self._checked(Integer, vrs, values, super().set_integer)

    def set_boolean(self, vrs, values):
        return self._checked(Boolean, vrs, values, super().set_boolean)

    def set_string(self, vrs, values):
        return self._checked(String, vrs, values, super().set_string)

    def _log(self, msg, status=Fmi2Status.ok, category=None):
        if category is None and status == Fmi2Status.ok:
            category = "logDroopStop"
        self.log(_fmi_text(msg), status=status, category=category)

    # ------------------------------------------------------------------ life cycle
    def _sequence_error(self, call, allowed):
        """Log an illegal call sequence (True) or nothing (False) for ``call`` in the current phase."""
        if self._phase in allowed:
            return False
        self._log(f"{call} is not allowed {_PHASE_TEXT[self._phase]}; refused", Fmi2Status.error)
        return True

    def setup_experiment(self, start_time, stop_time, tolerance):
        if self._sequence_error("fmi2SetupExperiment", ("instantiated",)):
            return
        self._start_time = 0.0 if start_time is None else float(start_time)
        self._stop_time = None if stop_time is None else float(stop_time)

    def enter_initialization_mode(self):
        if self._sequence_error("fmi2EnterInitializationMode", ("instantiated",)):
            return
        self._phase = "initialisation"

    def terminate(self):
        if self._sequence_error("fmi2Terminate", ("stepping",)):
            return
        self._phase = "terminated"

    def exit_initialization_mode(self):
        if self._sequence_error("fmi2ExitInitializationMode", ("initialisation",)):
            return
        self._phase = "stepping"
        try:
            self._guard = self._find_guard()
        except Exception:  # noqa: BLE001 - only an optimisation: without it every get goes to Python
            self._guard = None
        try:
            self._core = BladeCoSim.create(self._values, self._start_time, self._stop_time, self._input_values)
        except Exception as exc:  # noqa: BLE001 - ValueError for bad parameters; anything else is refused too
            # pythonfmu ignores the return value here and an exception would be fmi2Fatal: refuse
            # softly instead; every do_step then returns fmi2Discard with this reason
            self._refused = str(exc)
            self._core = None
            reason = str(exc) if isinstance(exc, ValueError) else f"internal error {type(exc).__name__}: {exc}"
            self._refused = reason
            self._log(f"initialisation refused: {reason}", Fmi2Status.error)
            return
        for w in self._core.warnings:
            self._log(w, Fmi2Status.warning)
        c = self._core
        self._log(
            f"initialised: {c.model.describe()}; method {c.params['solver.method']}, "
            f"dt {c.solver.dt if c.solver.dt else 'event-driven'}, beta0 {c.params['init.hingeAngle']!r} rad"
        )

    def do_step(self, current_time, step_size):
        if self._phase != "stepping":
            self._log(
                f"do_step(t={current_time!r}, h={step_size!r}) is not allowed {_PHASE_TEXT[self._phase]}; refused",
                Fmi2Status.error,
            )
            return False
        if self._core is None:
            why = self._refused or "the FMU is not initialised (call fmi2ExitInitializationMode first)"
            self._log(f"do_step(t={current_time!r}, h={step_size!r}) refused: {why}", Fmi2Status.discard)
            return False
        try:
            n_before = self._core.droop_contacts
            ok, reason = self._core.do_step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - an FMU must never raise into its host
            ok, reason = (
                False,
                f"do_step(t={current_time!r}, h={step_size!r}): internal error {type(exc).__name__}: {exc}",
            )
        if not ok:
            self._log(reason, Fmi2Status.discard)
            return False
        if self._core.droop_contacts != n_before:
            self._log(
                f"droop-stop contact #{self._core.outputs['droopStop.contacts']} at t = "
                f"{self._core.outputs['droopStop.lastContactTime']:.6g} s"
            )
        if self._guard is not None:
            try:
                self._publish()
            except Exception:  # noqa: BLE001 - nothing published: the guard asks Python for the outputs
                self._guard = None
        return True

    # ------------------------------------------------------------------ outputs for the guard
    def _find_guard(self):
        """(publish, a picker of the outputs in the guard's order, the ctypes copy they go into, its
        address, their count) when this instance runs behind
        the FMU's compiled guard (fmu_src/guard: "outputs answered here"), else None: the class
        alone (tests of the adapter), or a guard that does not list exactly the outputs."""
        if not self.resources:
            return None
        import ctypes
        import os

        root = Path(self.resources).parent
        for lib_path in sorted(root.glob(f"binaries/*/{type(self).__name__}.*")):
            try:  # (the host has loaded it: RTLD_NOLOAD never loads a second copy)
                lib = ctypes.CDLL(str(lib_path), mode=os.RTLD_NOLOAD | os.RTLD_NOW)
                count, vr_of, publish = (
                    lib.droopstop_guard_output_count,
                    lib.droopstop_guard_output_vr,
                    lib.droopstop_guard_publish,
                )
            except (OSError, AttributeError):
                continue
            count.restype, count.argtypes = ctypes.c_size_t, []
            vr_of.restype, vr_of.argtypes = ctypes.c_long, [ctypes.c_size_t]
            publish.restype, publish.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_size_t]
            n = count()
            names = [self.vars[vr].name if vr in self.vars else None for vr in (vr_of(i) for i in range(n))]
            if n == 0 or sorted(map(str, names)) != sorted(o.name for o in OUTPUTS):
                return None
            copy = (ctypes.c_double * n)()
            return publish, operator.itemgetter(*names), copy, ctypes.addressof(copy), n
        return None

    def _publish(self):
        """Hand the guard this step's outputs (see _find_guard); Booleans and integers as numbers."""
        publish, pick, copy, addr, n = self._guard
        copy[:] = pick(self._core.outputs)
        publish(addr, n)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        return {
            "values": dict(self._values),
            "inputs": dict(self._input_values),
            "refused": self._refused,
            "start_time": self._start_time,
            "core": None if self._core is None else self._core.get_state(),
        }

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict):
                raise ValueError(f"state must be a mapping, got {type(state).__name__}")
            if REJECTED in state:
                raise ValueError(state[REJECTED])
            if state.get("values") != self._values and self._core is not None:
                raise ValueError("state was saved by an instance with other parameters")
            core = state.get("core")
            if core is None:
                if self._core is not None:
                    raise ValueError("state was saved before initialisation; this instance is initialised")
                self._values = dict(state["values"])
                if isinstance(state.get("inputs"), dict):
                    self._input_values = dict(state["inputs"])
                return
            if self._core is None:
                # a fresh instance: initialise with the state's parameters, then restore
                if self._refused is not None:
                    raise ValueError(f"this instance refused its parameters: {self._refused}")
                values = state["values"]
                if not isinstance(values, dict):
                    raise ValueError("state parameters must be a mapping")
                # the receiving instance's own stop time (fmi2SetupExperiment) applies
                fresh = BladeCoSim.create(values, float(state.get("start_time", 0.0)), self._stop_time)
                fresh.set_state(core)
                self._values, self._core = dict(fresh.params), fresh
            else:
                self._core.set_state(core)
            self._phase = "stepping"
        except Exception as exc:  # noqa: BLE001 - a bad state is refused, never fatal
            self._log(f"FMU state rejected, state unchanged: {exc}", Fmi2Status.error)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return encode_state(state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        # static in pythonfmu (no logger here): hand the reason to _set_fmu_state, which logs it
        try:
            return decode_state(data)
        except StateError as exc:
            return {REJECTED: f"serialised state rejected: {exc}"}
        except Exception as exc:  # noqa: BLE001
            return {REJECTED: f"serialised state rejected: {type(exc).__name__}: {exc}"}
