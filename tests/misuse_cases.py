"""Misuse of the FMU, shared by the adapter tests (tier 3) and the built-FMU tests (tier 4).

Each :class:`Case` sets start values before initialisation, then runs a list of actions; the FMU
must log ``message`` (with the offending value) and answer with the statuses given.  Actions:

    ("init",)                  fmi2SetupExperiment(0) + Enter + ExitInitializationMode
    ("setup", start, stop)     fmi2SetupExperiment with a stop time (None: not defined)
    ("enter",) ("exit",) ("terminate",) ("reset",)
    ("step", t, h)             fmi2DoStep(t, h)
    ("set", name, value)       set a variable by name (a parameter, or an output: refused)
    ("get_vr", kind, ref)      fmi2Get<kind> of a value reference: an int, or a variable's name
    ("set_vr", kind, ref, v)   fmi2Set<kind> likewise
    ("state", kind)            fmi2DeSerializeFMUstate + fmi2SetFMUstate of a state of kind
                               'corrupt', 'truncated', 'garbage', 'empty', 'foreign', 'hostile',
                               'other_params' (a valid state of an instance with other parameters)
    ("raw_string", name, b)    fmi2SetString with raw bytes (invalid UTF-8: built FMU only)

Statuses through the built FMU (the guard in front of pythonfmu) are "ok", "warning", "discard",
"error"; ``fmu`` lists them per action (default: every action "ok" but the last, ``status``).
The adapter class (tier 3) has no statuses: there a misuse is logged, a step returns False and a
bad variable access raises after logging.  ``usable``: the instance steps normally afterwards.

Crash-prone misuse that only a C host can commit (NULL pointers, bad fmi2Instantiate arguments)
is in :data:`INSTANTIATE_CASES` and :data:`RAW_CASES`, each run in its own process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DEG = math.pi / 180


@dataclass(frozen=True)
class Case:
    name: str
    params: dict
    actions: tuple
    message: str
    status: str = "error"
    fmu: tuple | None = None
    usable: bool = True
    adapter: bool = True  # run against the adapter class (tier 3)
    built: bool = True  # run through the built FMU (tier 4)
    adapter_message: str | None = None  # what the adapter logs, where it differs from the guard's

    def expected(self, tier: str) -> str:
        return self.adapter_message if tier == "adapter" and self.adapter_message else self.message

    def statuses(self) -> tuple:
        """Expected FMI status of each action through the built FMU."""
        if self.fmu is not None:
            return self.fmu
        return ("ok",) * (len(self.actions) - 1) + (self.status,)


INIT = ("init",)
STEP = ("step", 0.0, 1e-3)


def _bad_parameter(name, params, message):
    # refused at fmi2ExitInitializationMode (fmi2Error, the instance in the error state): every
    # later step is refused too
    return Case(name, params, (INIT, STEP), message, fmu=("error", "error"), usable=False)


def _bad_input(name, variable, value, message, params=None):
    # a bad input makes the next step a discard (rolled back); with the input corrected the
    # instance steps on
    good = ("set", variable, 0.0)
    return Case(
        name, params or {}, (INIT, ("set", variable, value), STEP, good), message, fmu=("ok", "ok", "discard", "ok")
    )


CASES = [
    # ------------------------------------------------------------------ parameters
    _bad_parameter("bad preset", {"blade.preset": "x46"}, "blade.preset = 'x46' is not allowed"),
    _bad_parameter("bad method", {"solver.method": "rk4"}, "solver.method = 'rk4' is not allowed"),
    _bad_parameter("bad damping", {"damping.model": "viscous"}, "damping.model = 'viscous'"),
    _bad_parameter("zero modes", {"solver.nModes": 0}, "solver.nModes = 0 is out of range"),
    _bad_parameter("too many modes", {"solver.nModes": 300}, "solver.nModes = 300 is out of range; allowed [1, 49]"),
    _bad_parameter("too few elements", {"blade.nElements": 2}, "blade.nElements = 2 is out of range"),
    _bad_parameter(
        "too many elements", {"blade.nElements": 101}, "blade.nElements = 101 is out of range; allowed [4, 100]"
    ),
    _bad_parameter("NaN hinge angle", {"init.hingeAngle": float("nan")}, "init.hingeAngle = nan must be finite"),
    _bad_parameter("infinite hinge angle", {"init.hingeAngle": float("inf")}, "init.hingeAngle = inf must be finite"),
    _bad_parameter("hinge angle of 90 deg", {"init.hingeAngle": math.pi / 2}, "init.hingeAngle = 1.5707963267948966"),
    _bad_parameter("hinge below stop", {"init.hingeAngle": -1 * DEG}, "must be above droopStop.angle"),
    _bad_parameter(
        "flap stop below droop stop",
        {"flapStop.enabled": True, "stops.presetAngles": False, "flapStop.angle": -0.01},
        "flapStop.angle = -0.01 rad must be above droopStop.angle",
    ),
    _bad_parameter(
        "drop above the flap stop",
        {"flapStop.enabled": True, "stops.presetAngles": False, "flapStop.angle": 1.5 * DEG},
        "when flapStop.enabled = true: lower init.hingeAngle or raise flapStop.angle",
    ),
    _bad_parameter("zero stiffness", {"stop.stiffnessFactor": 0.0}, "stop.stiffnessFactor = 0.0 1/rad is out of range"),
    _bad_parameter("gauge outside blade", {"gauge[2].xOverL": 1.5}, "gauge[2].xOverL = 1.5 is out of range"),
    _bad_parameter("negative max step", {"solver.maxStep": -1e-4}, "solver.maxStep = -0.0001 s is out of range"),
    _bad_parameter("tiny max step", {"solver.maxStep": 1e-12}, "solver.maxStep = 1e-12 s is below 0.001 x the thesis"),
    _bad_parameter("subnormal max step", {"solver.maxStep": 1e-300}, "solver.maxStep = 1e-300 s is below"),
    _bad_parameter("fine max step", {"solver.maxStep": 1e-9}, "solver.maxStep = 1e-09 s is below"),
    # ------------------------------------------------------------------ steps
    # the guard refuses bad arguments (fmi2Error, nothing changes); the model refuses a step it
    # cannot take (fmi2Discard, rolled back): either way the instance goes on
    Case("zero step", {}, (INIT, ("step", 0.0, 0.0)), "communicationStepSize = 0 s must", adapter=False),
    Case("negative step", {}, (INIT, ("step", 0.0, -1e-3)), "communicationStepSize = -0.001 s", adapter=False),
    Case("NaN step", {}, (INIT, ("step", 0.0, float("nan"))), "communicationStepSize = nan s", adapter=False),
    Case("infinite step", {}, (INIT, ("step", 0.0, float("inf"))), "communicationStepSize = inf s", adapter=False),
    Case("NaN time", {}, (INIT, ("step", float("nan"), 1e-3)), "currentCommunicationPoint = nan s", adapter=False),
    Case(
        "negative step (model)",
        {},
        (INIT, ("step", 0.0, -1e-3)),
        "communication step h = -0.001 s must be finite",
        built=False,
    ),
    Case(
        "zero step (model)",
        {},
        (INIT, ("step", 0.0, 0.0)),
        "communication step h = 0.0 s must be finite and > 0",
        built=False,
    ),
    Case(
        "NaN step (model)",
        {},
        (INIT, ("step", 0.0, float("nan"))),
        "communication step h = nan s must be finite",
        built=False,
    ),
    Case(
        "huge step",
        {},
        (INIT, ("step", 0.0, 1e300)),
        "h = 1e+300 s is too long; allowed (0, 10000] s",
        status="discard",
    ),
    Case(
        "step beyond the work limit",
        {},
        (INIT, ("step", 0.0, 1e4)),
        "allowed in one call; take steps of at most",
        status="discard",
    ),
    Case(
        "exact step beyond the work limit",
        {"solver.method": "exact"},
        (INIT, ("step", 0.0, 1e4)),
        "event-search samples, more than the",
        status="discard",
    ),
    Case(
        "wrong time",
        {},
        (INIT, ("step", 0.5, 1e-3)),
        "communication point t = 0.5 s differs from the FMU time 0.0 s",
        status="discard",
    ),
    Case(
        "step past the stop time",
        {},
        (("setup", 0.0, 0.01), ("enter",), ("exit",), ("step", 0.0, 1e-3), ("step", 1e-3, 0.01)),
        "is past the stop time 0.01 s",
        fmu=("ok", "ok", "ok", "ok", "error"),
    ),
    Case("step before init", {}, (STEP,), "is not allowed before fmi2EnterInitializationMode", usable=False),
    Case(
        "step in initialisation mode",
        {},
        (("setup", 0.0, None), ("enter",), STEP),
        "is not allowed in initialisation mode",
        usable=False,
    ),
    Case(
        "step after terminate",
        {},
        (INIT, STEP, ("terminate",), ("step", 1e-3, 1e-3)),
        "is not allowed after fmi2Terminate",
        usable=False,
    ),
    # ------------------------------------------------------------------ inputs: checked when a step starts
    _bad_input("NaN rotor speed", "rotor.speed", float("nan"), "input rotor.speed = nan rad/s"),
    _bad_input(
        "negative rotor speed", "rotor.speed", -1.0, "input rotor.speed = -1.0 rad/s is out of range; allowed [0, 1000]"
    ),
    _bad_input(
        "rotor speed beyond twice the nominal", "rotor.speed", 900.0, "(twice the nominal speed rotor.nominalSpeed"
    ),
    _bad_input(
        "pitch beyond 90 deg",
        "blade.pitch",
        2.0,
        "input blade.pitch = 2.0 rad is out of range; allowed [-1.5708, 1.5708]",
    ),
    _bad_input(
        "wind beyond the physical bound",
        "wind.u",
        150.0,
        "input wind.u = 150.0 m/s is out of range; allowed [-100, 100]",
    ),
    _bad_input("infinite airwake", "airwake.velocity[4]", float("inf"), "input airwake.velocity[4] = inf m/s"),
    _bad_input(
        "exact method with rotation",
        "rotor.speed",
        5.0,
        "solver.method = 'exact' has closed forms for the non-rotating modal phases",
        {"solver.method": "exact"},
    ),
    Case(
        "set a calculated parameter",
        {},
        (INIT, ("set_vr", "Real", "aero.station[1].radius", 1.0)),
        "is an internal variable and cannot be set",
        adapter=False,
    ),
    # ------------------------------------------------------------------ call sequence
    Case(
        "enter initialisation twice",
        {},
        (("setup", 0.0, None), ("enter",), ("enter",)),
        "fmi2EnterInitializationMode is not allowed in initialisation mode",
        usable=False,
    ),
    Case(
        "exit initialisation twice", {}, (INIT, ("exit",)), "fmi2ExitInitializationMode is not allowed after fmi2Exit"
    ),
    Case(
        "exit without enter",
        {},
        (("setup", 0.0, None), ("exit",)),
        "fmi2ExitInitializationMode is not allowed before fmi2EnterInitializationMode",
        usable=False,
    ),
    Case("setup after initialisation", {}, (INIT, ("setup", 0.0, 1.0)), "fmi2SetupExperiment is not allowed after"),
    Case("terminate before initialisation", {}, (("terminate",),), "fmi2Terminate is not allowed before", usable=False),
    Case(
        "terminate twice",
        {},
        (INIT, ("terminate",), ("terminate",)),
        "fmi2Terminate is not allowed after fmi2Terminate",
        usable=False,
    ),
    Case(
        "stop time before the start",
        {},
        (("setup", 1.0, 0.5),),
        "stopTime = 0.5 s must be finite and after",
        usable=False,
        adapter=False,
    ),
    Case(
        "parameter after init",
        {},
        (INIT, ("set", "init.hingeAngle", 0.1)),
        "is a fixed parameter and cannot be set after fmi2ExitInitializationMode",
        adapter_message="parameter init.hingeAngle is fixed after initialisation: set to 0.1 refused",
    ),
    # ------------------------------------------------------------------ FMU states
    Case("corrupted state", {}, (INIT, ("state", "corrupt")), "checksum mismatch", fmu=("ok", "error")),
    Case("truncated state", {}, (INIT, ("state", "truncated")), "checksum", fmu=("ok", "error")),
    Case("garbage state", {}, (INIT, ("state", "garbage")), "bad header", fmu=("ok", "error")),
    Case("empty state", {}, (INIT, ("state", "empty")), "bad header", fmu=("ok", "error")),
    Case("foreign state", {}, (INIT, ("state", "foreign")), "bad header", fmu=("ok", "error")),
    Case("hostile state", {}, (INIT, ("state", "hostile")), "must be a float array of shape", fmu=("ok", "error")),
    Case("state of other parameters", {}, (INIT, ("state", "other_params")), "other parameters", fmu=("ok", "error")),
    # ------------------------------------------------------------------ variable access
    Case("unknown value reference", {}, (INIT, ("get_vr", "Real", 9999)), "value reference 9999 is not a variable"),
    Case("getReal of an Integer", {}, (INIT, ("get_vr", "Real", "droopStop.contacts")), "of type Integer, not Real"),
    Case(
        "getInteger of a Boolean",
        {},
        (INIT, ("get_vr", "Integer", "droopStop.contact")),
        "of type Boolean, not Integer",
    ),
    Case(
        "setReal of an output", {}, (INIT, ("set_vr", "Real", "tip.deflection", 1.0)), "is an output and cannot be set"
    ),
    Case("setInteger of a Real", {}, (("set_vr", "Integer", "init.hingeAngle", 1),), "of type Real, not Integer"),
    Case("setString of an Integer", {}, (("set_vr", "String", "solver.nModes", "4"),), "of type Integer, not String"),
    Case(
        "repeated bad references",
        {},
        (INIT, ("get_vr", "Real", 9999), ("get_vr", "Real", 9999), ("set_vr", "Real", "hinge.angle", 0.0), STEP),
        "value reference 9999 is not a variable",
        fmu=("ok", "error", "error", "error", "ok"),
        adapter=False,  # in pythonfmu alone the second of these is the use-after-free crash
    ),
    Case(
        "invalid UTF-8 string",
        {},
        (("raw_string", "blade.preset", b"\xff\xfe"), ("raw_string", "blade.preset", b"model_blade\xc0\xaf"), INIT),
        "is not valid UTF-8",
        fmu=("error", "error", "ok"),
        adapter=False,
    ),
]

#: fmi2Instantiate misuse (each in its own process): the argument, its bad value, the message
INSTANTIATE_CASES = [
    ("wrong GUID", {"guid": "{00000000-0000-0000-0000-000000000000}"}, "does not match this FMU's"),
    ("model exchange", {"fmu_type": 0}, "fmuType = 0 is not supported; DroopStopBlade is a co-simulation FMU"),
    ("empty resource folder", {"resources": "empty"}, "has no slavemodule.txt"),
    ("missing resource folder", {"resources": "missing"}, "the folder does not exist"),
    ("resource location not a file URI", {"resources": "http"}, "is not a local file URI"),
    ("NULL resource location", {"resources": None}, "fmuResourceLocation is NULL"),
    ("NULL instance name", {"name": None}, "instanceName is NULL"),
]

#: raw C-level misuse of a valid instance (each in its own process): name, what the job does
RAW_CASES = [
    ("NULL component", "null_component"),
    ("freed component", "freed_component"),
    ("NULL value array", "null_values"),
    ("serialise with a wrong size", "wrong_size"),
    ("file:/ resource URI (RFC 8089) is accepted", "rfc8089"),
]
