"""Misuse scenarios of the FMU, shared by the adapter tests (tier 3) and the built-FMU tests (tier 4).

Each case: start values set before initialisation, then a list of actions, and the text the FMU must
log (with the offending value) for it.  Actions:

    ("init",)                 enter + exit initialisation mode
    ("step", t, h)            fmi2DoStep(t, h); the case says whether it must be refused
    ("set", name, value)      set a parameter (after initialisation: must be refused)
    ("state", kind)           set a serialised state of kind 'corrupt', 'garbage', 'empty', 'hostile',
                              'other_params' (a valid state of an instance with other parameters)
"""

from __future__ import annotations

import math

DEG = math.pi / 180

CASES = [
    # bad parameters: refused at initialisation, every step discarded with the reason
    ("bad preset", {"blade.preset": "x46"}, [("init",), ("step", 0.0, 1e-3)], "blade.preset = 'x46' is not allowed"),
    ("bad method", {"solver.method": "rk4"}, [("init",), ("step", 0.0, 1e-3)], "solver.method = 'rk4' is not allowed"),
    ("bad damping", {"damping.model": "viscous"}, [("init",), ("step", 0.0, 1e-3)], "damping.model = 'viscous'"),
    ("zero modes", {"solver.nModes": 0}, [("init",), ("step", 0.0, 1e-3)], "solver.nModes = 0 is out of range"),
    (
        "too many modes",
        {"solver.nModes": 300},
        [("init",), ("step", 0.0, 1e-3)],
        "solver.nModes = 300 is out of range; allowed [1, 49]",
    ),
    (
        "too few elements",
        {"blade.nElements": 2},
        [("init",), ("step", 0.0, 1e-3)],
        "blade.nElements = 2 is out of range",
    ),
    (
        "NaN hinge angle",
        {"init.hingeAngle": float("nan")},
        [("init",), ("step", 0.0, 1e-3)],
        "init.hingeAngle = nan must be finite",
    ),
    (
        "hinge below stop",
        {"init.hingeAngle": -1 * DEG},
        [("init",), ("step", 0.0, 1e-3)],
        "must be above droopStop.angle",
    ),
    (
        "flap stop below droop stop",
        {"flapStop.enabled": True, "flapStop.angle": -0.01},
        [("init",)],
        "flapStop.angle = -0.01 rad must be above droopStop.angle",
    ),
    ("zero stiffness", {"stop.stiffnessFactor": 0.0}, [("init",)], "stop.stiffnessFactor = 0.0 1/rad is out of range"),
    ("gauge outside blade", {"gauge[2].xOverL": 1.5}, [("init",)], "gauge[2].xOverL = 1.5 is out of range"),
    ("negative max step", {"solver.maxStep": -1e-4}, [("init",)], "solver.maxStep = -0.0001 s is out of range"),
    # bad steps: discarded, state unchanged
    ("zero step", {}, [("init",), ("step", 0.0, 0.0)], "communication step h = 0.0 s must be finite and > 0"),
    ("negative step", {}, [("init",), ("step", 0.0, -1e-3)], "communication step h = -0.001 s must be finite and > 0"),
    ("NaN step", {}, [("init",), ("step", 0.0, float("nan"))], "communication step h = nan s must be finite and > 0"),
    (
        "wrong time",
        {},
        [("init",), ("step", 0.5, 1e-3)],
        "communication point t = 0.5 s differs from the FMU time 0.0 s",
    ),
    ("step before init", {}, [("step", 0.0, 1e-3)], "not initialised"),
    # bad call sequences and states
    (
        "parameter after init",
        {},
        [("init",), ("set", "init.hingeAngle", 0.1)],
        "parameter init.hingeAngle is fixed after initialisation: set to 0.1 refused",
    ),
    ("corrupted state", {}, [("init",), ("state", "corrupt")], "checksum mismatch"),
    ("garbage state", {}, [("init",), ("state", "garbage")], "bad header"),
    ("empty state", {}, [("init",), ("state", "empty")], "bad header"),
    ("hostile state", {}, [("init",), ("state", "hostile")], "must be a float array of shape"),
    ("state of other parameters", {}, [("init",), ("state", "other_params")], "other parameters"),
]
