"""The FMI variables of the droop-stop blade: parameters, inputs, calculated parameters and outputs.

The single source of the names, types, units, defaults, allowed ranges and descriptions: the FMU
registers its variables from these tables, the co-simulation unit (:mod:`droopstop.cosim`) checks
its parameters and inputs against them, and the harness and the tests read them.  SI units
throughout (angles in rad); the thesis's imperial values never appear here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .build import INITIAL_MODES
from .methods import METHODS
from .presets import PRESETS, stop_angles
from .rotor import MAX_PITCH
from .rotor import MAX_WIND as _ROTOR_MAX_WIND
from .units import DEG

__all__ = [
    "ParamSpec",
    "InputSpec",
    "OutputSpec",
    "PARAMETERS",
    "PARAM",
    "INPUTS",
    "INPUT",
    "OUTPUTS",
    "CALCULATED",
    "MAX_STATIONS",
    "MAX_ELEMENTS",
    "MAX_WIND",
    "MAX_COMMUNICATION_STEP",
    "MIN_STEP_FRACTION",
    "FLAP_STOP_DEFAULT",
]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: FMI name, Python type, default, unit, description, and its allowed values or range."""

    name: str
    kind: type
    default: object
    unit: str = ""
    description: str = ""
    allowed: tuple = ()
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def range_text(self) -> str:
        if self.allowed:
            return "one of " + ", ".join(repr(a) for a in self.allowed)
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if self.lo_open or self.lo is None else "["
        right = ")" if self.hi_open or self.hi is None else "]"
        return f"{left}{lo}, {hi}{right}"

    def check(self, value) -> str | None:
        """None if ``value`` is allowed, else the reason (with the value and the allowed range)."""
        unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
        if self.kind is str:
            if not isinstance(value, str) or value not in self.allowed:
                return f"{self.name} = {value!r} is not allowed; allowed: {self.range_text()}"
            return None
        if self.kind is bool:
            return None if isinstance(value, (bool, np.bool_)) else f"{self.name} = {value!r} must be a Boolean"
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                return f"{self.name} = {value!r} must be an integer in {self.range_text()}"
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                return f"{self.name} = {value!r} must be a real number in {self.range_text()}{unit}"
            if not math.isfinite(float(value)):
                return f"{self.name} = {value!r} must be finite, allowed range {self.range_text()}{unit}"
        v = float(value)
        bad = (
            self.lo is not None
            and (v <= self.lo if self.lo_open else v < self.lo)
            or self.hi is not None
            and (v >= self.hi if self.hi_open else v > self.hi)
        )
        if bad:
            return f"{self.name} = {value!r}{unit} is out of range; allowed {self.range_text()}{unit}"
        return None


@dataclass(frozen=True)
class OutputSpec:
    """One output (or calculated parameter).  ``record``: where its value is in the library's
    record of a point (the keys of :meth:`droopstop.dynamics.ImpactSystem.outputs` and the energy
    books), 'strain[k]' for a strain gauge; empty for the outputs of the unit's own state (contact
    flags and counts, the azimuth, the stops), :func:`droopstop.cosim.fmi_outputs` says which."""

    name: str
    kind: type
    unit: str
    description: str
    start: object
    record: str = ""


@dataclass(frozen=True)
class InputSpec:
    """A continuous Real input: held constant over a communication step (FMI 2.0, no derivatives).
    Values outside [lo, hi] (or not finite) make the step a logged fmi2Discard, rolled back."""

    name: str
    unit: str
    start: float
    lo: float
    hi: float
    description: str

    def check(self, value) -> str | None:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            return f"input {self.name} = {value!r} must be a real number in [{self.lo:g}, {self.hi:g}] {self.unit}"
        v = float(value)
        if not math.isfinite(v) or not self.lo <= v <= self.hi:
            rng = f"[{self.lo:g}, {self.hi:g}] {self.unit}"
            return f"input {self.name} = {value!r} {self.unit} is out of range; allowed {rng}"
        return None


#: default flap-stop angle [rad] (the model blade's, :data:`droopstop.presets.STOPS`): above the
#: largest thesis drop (9.7 deg), so that the defaults stay a valid combination when only
#: flapStop.enabled is switched on
FLAP_STOP_DEFAULT = stop_angles("model_blade")[1]

#: the longest communication step [s]: beyond it the floating-point time loses the resolution of
#: the internal steps (and no engagement or drop lasts that long); the work of a step is bounded
#: separately by the solver's work limit
MAX_COMMUNICATION_STEP = 1.0e4

#: solver.maxStep may not be smaller than this fraction of the thesis rule step (eq. 4.8): a step
#: a thousand times finer than the rule resolves nothing more and makes every communication step
#: cost a thousand times more internal steps
MIN_STEP_FRACTION = 1e-3

#: most finite elements: the model build (two full generalised eigenproblems) must stay well
#: inside one FMI call's time budget on a small machine (see droopstop.cosim.work_limit_for)
MAX_ELEMENTS = 100

#: airwake inputs (and station radii) the FMU declares; aero.nStations of them are used
MAX_STATIONS = 20

#: physical bound of the wind and airwake inputs [m/s] (100 m/s = 194 kt: beyond any deck wind),
#: the library's (droopstop.rotor) too
MAX_WIND = _ROTOR_MAX_WIND

#: an angle strictly between -pi/2 and pi/2
_ANGLE = dict(lo=-math.pi / 2, hi=math.pi / 2, lo_open=True, hi_open=True)

PARAMETERS = (
    ParamSpec("blade.preset", str, "model_blade", description="blade preset", allowed=tuple(sorted(PRESETS))),
    ParamSpec(
        "solver.method",
        str,
        "swap_on",
        description="integration method (swap_on_incorrect is the wrong historical method, kept for comparison)",
        allowed=tuple(METHODS),
    ),
    ParamSpec(
        "solver.nModes", int, 4, "1", "modes per condition of the modal methods (ignored by physical)", lo=1, hi=400
    ),
    ParamSpec("blade.nElements", int, 24, "1", "number of finite elements root to tip", lo=4, hi=MAX_ELEMENTS),
    ParamSpec(
        "damping.model",
        str,
        "modal",
        description="structural damping: Table 3-4 modal ratios, fitted proportional, or none",
        allowed=("none", "modal", "proportional"),
    ),
    ParamSpec(
        "init.hingeAngle",
        float,
        2.6 * DEG,
        "rad",
        "initial flap hinge angle of the drop (locked, then released at t = 0); at most 30 deg from the rotor "
        "plane (the thesis's drops are 2.6-9.7 deg)",
        lo=-15.0 * DEG,
        hi=30.0 * DEG,
    ),
    ParamSpec(
        "droopStop.angle",
        float,
        0.0,
        "rad",
        "droop-stop angle beta_DS, used when stops.presetAngles = false; within 15 deg of the rotor plane "
        "(the presets': 0 for the model blade, -1.25 deg for the H-46)",
        lo=-15.0 * DEG,
        hi=15.0 * DEG,
    ),
    ParamSpec(
        "flapStop.angle",
        float,
        FLAP_STOP_DEFAULT,
        "rad",
        "flap-stop angle beta_FS (when flapStop.enabled), used when stops.presetAngles = false; within "
        "[-15, 30] deg (the presets': 12 deg for the model blade, above every thesis drop angle, so enabling "
        "the stop alone is valid; 1.5 deg for the H-46, the thesis's ref 15)",
        lo=-15.0 * DEG,
        hi=30.0 * DEG,
    ),
    ParamSpec("flapStop.enabled", bool, False, description="enable the flap (upper) stop"),
    ParamSpec(
        "stops.presetAngles",
        bool,
        True,
        description="the droop and flap stops are the blade preset's (model_blade: 0 and 12 deg; h46_blade: -1.25 "
        "and 1.5 deg, thesis p. 4); false = droopStop.angle and flapStop.angle.  While true, a droopStop.angle or "
        "flapStop.angle other than its start value and the preset's is refused (it would be ignored)",
    ),
    ParamSpec(
        "stop.stiffnessFactor",
        float,
        1.0e6,
        "1/rad",
        "stop spring stiffness / static weight moment about the hinge (eq. 2.16)",
        lo=0.0,
        hi=1e12,
        lo_open=True,
    ),
    ParamSpec("gauge[1].xOverL", float, 0.20, "1", "station of strain gauge 1, x/L from the root", lo=0.0, hi=1.0),
    ParamSpec("gauge[2].xOverL", float, 0.30, "1", "station of strain gauge 2, x/L from the root", lo=0.0, hi=1.0),
    ParamSpec("gauge[3].xOverL", float, 0.40, "1", "station of strain gauge 3, x/L from the root", lo=0.0, hi=1.0),
    ParamSpec(
        "solver.maxStep",
        float,
        0.0,
        "s",
        "maximum internal step of the Newmark methods, 0 = the thesis rule dt = 1/(8 omega_max) (eq. 4.8)",
        lo=0.0,
        hi=1.0,
    ),
    ParamSpec(
        "init.mode",
        str,
        "drop",
        description="initial state: 'drop' (released from the locked hinge angle init.hingeAngle, the thesis's drop "
        "test) or 'rest' (at rest on the droop stop, for engagements)",
        allowed=INITIAL_MODES,
    ),
    ParamSpec(
        "rotor.nominalSpeed",
        float,
        0.0,
        "rad/s",
        "100 %NR; 0 = the preset's (h46_blade: 264 rpm, a public figure; model_blade: its Froude scaling, 746.7 rpm)",
        lo=0.0,
        hi=1000.0,
    ),
    ParamSpec("rotor.azimuth0", float, 0.0, "rad", "blade azimuth psi_0 at the start time (0 = aft)", lo=-7.0, hi=7.0),
    ParamSpec(
        "solver.speedResolution",
        float,
        0.005,
        "1",
        "rotor speeds of the implicit operators are rounded to this fraction of NR (the rest of K_G is held with "
        "the aerodynamic load); 0 = exact, new operators at every change",
        lo=0.0,
        hi=0.05,
    ),
    ParamSpec(
        "stops.retract",
        bool,
        True,
        description="droop and flap stops retract and re-extend with rotor speed (counterweights, thesis Fig. 1-2)",
    ),
    ParamSpec(
        "droopStop.retractSpeed",
        float,
        0.70,
        "1",
        "rotor speed / NR above which the droop stop retracts (assumed: public figure for a comparable articulated "
        "rotor, droop stops out at about 70 %NR)",
        lo=0.0,
        hi=2.0,
        lo_open=True,
    ),
    ParamSpec(
        "droopStop.engageSpeed",
        float,
        0.50,
        "1",
        "rotor speed / NR below which the droop stop extends again (assumed: reseat below about 50 %NR)",
        lo=0.0,
        hi=2.0,
    ),
    ParamSpec(
        "flapStop.retractSpeed",
        float,
        0.35,
        "1",
        "rotor speed / NR above which the flap stop retracts (assumed: flap restraints pull out above about 35 %NR)",
        lo=0.0,
        hi=2.0,
        lo_open=True,
    ),
    ParamSpec(
        "flapStop.engageSpeed",
        float,
        0.25,
        "1",
        "rotor speed / NR below which the flap stop extends again (assumed, no public figure: 10 %NR below the "
        "pull-out speed, like the droop stop's hysteresis scaled)",
        lo=0.0,
        hi=2.0,
    ),
    ParamSpec(
        "aero.enabled", bool, False, description="quasi-steady blade-element aerodynamics (off: the thesis's drops)"
    ),
    ParamSpec(
        "aero.nStations",
        int,
        15,
        "1",
        f"aerodynamic strips between the hinge and the tip (the first of the {MAX_STATIONS} airwake inputs are used)",
        lo=1,
        hi=MAX_STATIONS,
    ),
    ParamSpec(
        "aero.chord",
        float,
        0.0,
        "m",
        "blade chord; 0 = the preset's (h46_blade: 18.25 in, a public figure; model_blade: its strip width)",
        lo=0.0,
        hi=5.0,
    ),
    ParamSpec("aero.airDensity", float, 1.225, "kg/m3", "air density (ISA sea level)", lo=0.0, hi=2.0, lo_open=True),
    ParamSpec(
        "aero.liftSlope",
        float,
        5.73,
        "1/rad",
        "section lift-curve slope (NACA 0012-like default)",
        lo=0.0,
        hi=10.0,
        lo_open=True,
    ),
    ParamSpec("aero.cd0", float, 0.008, "1", "section zero-lift drag coefficient", lo=0.0, hi=1.0),
    ParamSpec("aero.stallAngle", float, 12.0 * DEG, "rad", "angle of attack where stall begins", lo=0.01, hi=1.2),
    ParamSpec(
        "blade.twist", float, 0.0, "rad", "linear twist theta_tw, pitch change root to tip (r/R - 0.75)", **_ANGLE
    ),
)
PARAM = {p.name: p for p in PARAMETERS}

#: inputs: held over a communication step; the start values reproduce the drop test
INPUTS = (
    InputSpec("rotor.speed", "rad/s", 0.0, 0.0, 1000.0, "rotor speed Omega (>= 0)"),
    InputSpec("blade.pitch", "rad", 0.0, -MAX_PITCH, MAX_PITCH, "collective pitch theta_0"),
    InputSpec("blade.cyclicCos", "rad", 0.0, -MAX_PITCH, MAX_PITCH, "cyclic pitch theta_1c (x cos psi)"),
    InputSpec("blade.cyclicSin", "rad", 0.0, -MAX_PITCH, MAX_PITCH, "cyclic pitch theta_1s (x sin psi)"),
    InputSpec("wind.u", "m/s", 0.0, -MAX_WIND, MAX_WIND, "wind over the deck along hub x (aft; a headwind is > 0)"),
    InputSpec("wind.v", "m/s", 0.0, -MAX_WIND, MAX_WIND, "wind over the deck along hub y (towards psi = 90 deg)"),
) + tuple(
    InputSpec(
        f"airwake.velocity[{k}]",
        "m/s",
        0.0,
        -MAX_WIND,
        MAX_WIND,
        f"airwake vertical velocity (up > 0) at aerodynamic station {k} (see aero.station[{k}].radius)",
    )
    for k in range(1, MAX_STATIONS + 1)
)
INPUT = {i.name: i for i in INPUTS}
_INPUT_NAMES = [i.name for i in INPUTS]
_INPUT_LO = np.array([i.lo for i in INPUTS])
_INPUT_HI = np.array([i.hi for i in INPUTS])
assert _INPUT_NAMES[:6] == ["rotor.speed", "blade.pitch", "blade.cyclicCos", "blade.cyclicSin", "wind.u", "wind.v"]

#: calculated parameters (known after initialisation): the aerodynamic station radii (0 beyond
#: aero.nStations or with the aerodynamics off), then the stop angles in use (the preset's or the
#: parameters', see stops.presetAngles)
CALCULATED = tuple(
    OutputSpec(
        f"aero.station[{k}].radius",
        float,
        "m",
        f"radius of aerodynamic station {k} from the shaft (0 when aero.nStations < {k} or the aerodynamics are off)",
        0.0,
    )
    for k in range(1, MAX_STATIONS + 1)
) + (
    OutputSpec("droopStop.angleUsed", float, "rad", "the droop-stop angle in use (see stops.presetAngles)", 0.0),
    OutputSpec(
        "flapStop.angleUsed",
        float,
        "rad",
        "the flap-stop angle in use when flapStop.enabled (see stops.presetAngles)",
        FLAP_STOP_DEFAULT,
    ),
)

OUTPUTS = (
    OutputSpec(
        "hinge.angle", float, "rad", "flap hinge angle beta = w'_a - w'_b (eq. 2.27)", 0.0, record="hinge_angle"
    ),
    OutputSpec(
        "tip.deflection",
        float,
        "m",
        "tip flapping deflection w_tip, up positive (eq. 2.26)",
        0.0,
        record="tip_deflection",
    ),
    OutputSpec("tip.velocity", float, "m/s", "tip flapping velocity", 0.0, record="tip_velocity"),
    OutputSpec(
        "gauge[1].strain", float, "1", "upper-surface strain at gauge 1, -(h/2) w'' (eq. 2.28)", 0.0, record="strain[0]"
    ),
    OutputSpec("gauge[2].strain", float, "1", "upper-surface strain at gauge 2", 0.0, record="strain[1]"),
    OutputSpec("gauge[3].strain", float, "1", "upper-surface strain at gauge 3", 0.0, record="strain[2]"),
    OutputSpec("droopStop.contact", bool, "", "blade on the droop stop", False),
    OutputSpec("droopStop.moment", float, "N.m", "moment of the droop stop on the blade, nose up positive", 0.0),
    OutputSpec("droopStop.contacts", int, "", "number of droop-stop contacts so far", 0),
    OutputSpec(
        "droopStop.lastContactTime", float, "s", "time of the last droop-stop contact (-1 before the first)", -1.0
    ),
    OutputSpec("flapStop.contact", bool, "", "blade on the flap stop", False),
    OutputSpec("flapStop.moment", float, "N.m", "moment of the flap stop on the blade, nose up positive", 0.0),
    OutputSpec(
        "energy.mechanical", float, "J", "kinetic + elastic + stop + gravitational energy", 0.0, record="mechanical"
    ),
    OutputSpec(
        "energy.dissipated", float, "J", "energy dissipated by structural damping so far", 0.0, record="dissipated"
    ),
    OutputSpec(
        "energy.impactLoss", float, "J", "energy removed at mode switches (impacts) so far", 0.0, record="impact_loss"
    ),
    OutputSpec(
        "energy.externalWork",
        float,
        "J",
        "work of the aerodynamic load and of the rotor drive on the blade so far (the energy books close: "
        "mechanical + dissipated + impactLoss - externalWork is constant)",
        0.0,
        record="external_work",
    ),
    OutputSpec("rotor.azimuth", float, "rad", "blade azimuth psi in [0, 2 pi) (0 = aft)", 0.0),
    OutputSpec(
        "blade.rootMoment",
        float,
        "N.m",
        "flapwise bending moment at the root (shaft), EI w''(0)",
        0.0,
        record="root_moment",
    ),
    OutputSpec("droopStop.retracted", bool, "", "droop stop retracted (no contact possible)", False),
    OutputSpec("flapStop.retracted", bool, "", "flap stop retracted (or not enabled)", False),
)
