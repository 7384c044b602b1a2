"""Scenario files: TOML, read with :mod:`tomllib` and validated against :data:`SCHEMA`.

A scenario names the FMU parameters (FMI names, SI; angles may be given in degrees under
``[parameters_deg]``), the run (stop time, communication step), the rotor (blades, rotors), the
rotor-speed source, the wind over the deck and its airwake terms, the pitch, the tunnel, and
optional reference values to check.  Every error names the file, the key, the bad value and what
is allowed (:class:`ScenarioError`); nothing is run before the whole file is valid.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from droopstop.cosim import PARAM, PARAMETERS, validate_parameters
from droopstop.presets import get_preset, rotor_defaults

from .sources import KT, Airwake, AirwakeTerm, RpmSource, SourceError

__all__ = ["Scenario", "ScenarioError", "load_scenario", "SCHEMA", "KINDS", "ROTOR_POSITIONS"]

KINDS = ("drop", "engage", "compare")
DEG = math.pi / 180

#: tandem rotors (assumed geometry, not from the thesis): hub positions along the ship x [m] (aft
#: positive, from the midpoint) and the azimuth sector over the fuselage tunnel [deg]; the aft rotor
#: sweeps the tunnel pointing forward (psi = 180 deg), the forward rotor pointing aft (psi = 0)
ROTOR_POSITIONS = {
    "aft": {"hub_x": 5.0, "sector_deg": (150.0, 210.0)},
    "fore": {"hub_x": -5.0, "sector_deg": (-30.0, 30.0)},
}


class ScenarioError(ValueError):
    """An invalid scenario: the message names the file, the key, the value and what is allowed."""


@dataclass(frozen=True)
class Field:
    kind: tuple  # allowed Python types
    default: object = None
    required: bool = False
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple = ()
    doc: str = ""

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        names = {
            (int, float): "number",
            (int,): "integer",
            (str,): "string",
            (list,): "list",
            (bool,): "true/false",
            (dict,): "table",
        }.get(self.kind, "/".join(k.__name__ for k in self.kind))
        rng = ""
        if self.lo is not None or self.hi is not None:
            left = "(" if self.lo_open else "["
            lo = "-inf" if self.lo is None else f"{self.lo:g}"
            hi = "inf" if self.hi is None else f"{self.hi:g}"
            rng = f" in {left}{lo}, {hi}]"
        return f"{'an' if names[0] in 'aeiou' else 'a'} {names}{rng}"


NUM = (int, float)
SCHEMA: dict[str, dict[str, Field]] = {
    "scenario": {
        "name": Field((str,), required=True, doc="result folder name"),
        "description": Field((str,), ""),
        "kind": Field((str,), "engage", choices=KINDS),
    },
    "parameters": {},  # FMU parameters by FMI name (checked against droopstop.cosim.PARAMETERS)
    "parameters_deg": {},  # angle parameters (unit rad) in degrees
    "run": {
        "stop_time": Field(NUM, 1.0, lo=0.0, hi=600.0, lo_open=True, doc="s"),
        "step": Field(NUM, 1e-3, lo=1e-5, hi=1.0, doc="communication step [s]"),
    },
    "rotor": {
        "blades": Field((int,), 1, lo=1, hi=8),
        "phase_deg": Field(NUM, 0.0, lo=-360.0, hi=360.0, doc="azimuth of blade 1 at t = 0"),
        "rotors": Field((list,), ["aft"], doc="any of 'aft', 'fore' (tandem)"),
    },
    "rpm": {
        "kind": Field((str,), "constant", choices=RpmSource.KINDS),
        "value": Field(NUM, 0.0, lo=0.0, hi=2.0, doc="constant: fraction of NR"),
        "start": Field(NUM, 0.0, lo=0.0, hi=2.0),
        "end": Field(NUM, 0.0, lo=0.0, hi=2.0),
        "t0": Field(NUM, 0.0, lo=0.0, hi=600.0),
        "t1": Field(NUM, 1.0, lo=0.0, hi=600.0),
        "times": Field((list,), None),
        "fractions": Field((list,), None),
        "file": Field((str,), None, doc="CSV of time [s], fraction of NR (relative to the scenario file)"),
        "duration": Field(NUM, 15.0, lo=0.0, hi=600.0, lo_open=True),
    },
    "wind": {
        "speed_kt": Field(NUM, 0.0, lo=0.0, hi=150.0),
        "azimuth_deg": Field(NUM, 0.0, lo=-360.0, hi=360.0, doc="where the wind comes from, 0 = the bow"),
    },
    "airwake": {  # an array of tables [[airwake]]
        "kind": Field((str,), required=True, choices=AirwakeTerm.KINDS),
        "ratio": Field(NUM, 0.0, lo=-5.0, hi=5.0, doc="V_z / V"),
        "t0": Field(NUM, 0.0, lo=0.0, hi=600.0),
        "duration": Field(NUM, 1.0, lo=0.0, hi=600.0, lo_open=True),
        "file": Field((str,), None),
        "grid": Field((str,), "polar", choices=("polar", "cartesian")),
        "intensity": Field(NUM, 0.1, lo=0.0, hi=1.0, doc="turbulence: sigma_w / V"),
        "length_scale": Field(NUM, 20.0, lo=0.0, hi=1000.0, lo_open=True, doc="turbulence: L_w [m]"),
        "spectrum": Field((str,), "von_karman", choices=("von_karman", "dryden", "kaimal")),
        "seed": Field((int,), 0, lo=0, hi=2**63 - 1, doc="turbulence: the realisation"),
    },
    "pitch": {
        "collective_deg": Field(NUM, 0.0, lo=-30.0, hi=30.0),
        "cyclic_cos_deg": Field(NUM, 0.0, lo=-30.0, hi=30.0),
        "cyclic_sin_deg": Field(NUM, 0.0, lo=-30.0, hi=30.0),
    },
    "tunnel": {
        "clearance_over_L": Field(NUM, 0.18, lo=0.0, hi=1.0, lo_open=True, doc="depth below the disk plane"),
        "sector_deg": Field((list,), None, doc="[start, end] of the tunnel azimuth sector (default per rotor)"),
    },
    "reference": {
        "max_down_tip_over_L": Field(NUM, None, lo=-1.0, hi=0.0),
        "max_strain_microstrain": Field((list,), None),
        "first_rebound_deg": Field(NUM, None, lo=0.0, hi=90.0),
        "snap_up_over_L": Field(NUM, None, lo=0.0, hi=1.0),
        "tolerance_percent": Field(NUM, 15.0, lo=0.0, hi=100.0, lo_open=True),
        "strike": Field((bool,), None, doc="whether a tunnel strike is expected"),
    },
    "compare": {
        "methods": Field((list,), None),
        "overrides": Field((dict,), {}, doc="per-method FMU parameters, e.g. physical.solver.maxStep"),
    },
}


@dataclass
class RotorSpec:
    name: str
    hub: tuple
    sector_deg: tuple


@dataclass
class Scenario:
    """A validated scenario (SI inside)."""

    path: Path
    name: str
    description: str
    kind: str
    parameters: dict
    stop_time: float
    step: float
    blades: int
    phase_deg: float
    rotors: list
    rpm: RpmSource
    airwake: Airwake
    pitch: tuple
    clearance_over_L: float
    reference: dict
    methods: list = field(default_factory=list)
    overrides: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)

    @property
    def nominal_speed(self) -> float:
        return (
            self.parameters.get("rotor.nominalSpeed")
            or rotor_defaults(self.parameters["blade.preset"])["nominal_speed"]
        )

    @property
    def droop_stop_angle(self) -> float:
        """The droop-stop angle in use [rad]: the preset's, or droopStop.angle (stops.presetAngles)."""
        return validate_parameters(self.parameters)[0]["droopStop.angle"]

    @property
    def length(self) -> float:
        from droopstop.presets import get_preset

        return get_preset(self.parameters["blade.preset"]).length


def field_error(path, key, value, allowed, why="") -> ScenarioError:
    shown = repr(value)
    if len(shown) > 80:
        shown = shown[:77] + "..."
    return ScenarioError(f"{path}: {key} = {shown} {why or 'is not allowed'}; allowed: {allowed}")


def check_field(path, key, spec: Field, value):
    if isinstance(value, bool) and bool not in spec.kind:
        raise field_error(path, key, value, spec.allowed(), "has the wrong type")
    if not isinstance(value, spec.kind):
        raise field_error(path, key, value, spec.allowed(), "has the wrong type")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value)
        if not math.isfinite(v):
            raise field_error(path, key, value, spec.allowed(), "must be finite")
        if spec.lo is not None and (v <= spec.lo if spec.lo_open else v < spec.lo):
            raise field_error(path, key, value, spec.allowed(), "is out of range")
        if spec.hi is not None and v > spec.hi:
            raise field_error(path, key, value, spec.allowed(), "is out of range")
    if spec.choices and value not in spec.choices:
        raise field_error(path, key, value, spec.allowed())
    return value


def _table(path, doc, name, array=False):
    raw = doc.get(name, [] if array else {})
    if array:
        if isinstance(raw, dict):
            raw = [raw]
        if not isinstance(raw, list) or not all(isinstance(x, dict) for x in raw):
            raise field_error(path, f"[[{name}]]", raw, "an array of tables")
        entries = raw
    else:
        if not isinstance(raw, dict):
            raise field_error(path, f"[{name}]", raw, "a table")
        entries = [raw]
    schema = SCHEMA[name]
    out = []
    for k, entry in enumerate(entries):
        where = f"{name}[{k}]" if array else name
        for key in entry:
            if key not in schema:
                raise field_error(
                    path, f"{where}.{key}", entry[key], f"the keys {', '.join(sorted(schema))}", "is unknown"
                )
        vals = {}
        for key, spec in schema.items():
            if key in entry:
                vals[key] = check_field(path, f"{where}.{key}", spec, entry[key])
            elif spec.required:
                raise field_error(path, f"{where}.{key}", None, spec.allowed(), "is missing")
            else:
                vals[key] = spec.default
        out.append(vals)
    return out if array else out[0]


def _numbers(path, key, value, lo=None, n=None, hi=None):
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise field_error(path, key, value, "a list of numbers", "has the wrong type")
    arr = np.asarray(value, float)
    if not np.all(np.isfinite(arr)):
        raise field_error(path, key, value, "finite numbers", "must be finite")
    bounds = " and ".join(b for b in ("" if lo is None else f">= {lo:g}", "" if hi is None else f"<= {hi:g}") if b)
    if (lo is not None and np.any(arr < lo)) or (hi is not None and np.any(arr > hi)):
        raise field_error(path, key, value, f"numbers {bounds}", "is out of range")
    if n is not None and len(arr) != n:
        raise field_error(path, key, value, f"{n} numbers", "has the wrong length")
    return arr


#: the largest rotor speed of an rpm table, as a fraction of NR (the FMU takes up to twice NR)
RPM_MAX_FRACTION = 2.0
#: the fields an rpm source of each kind must give (a ramp without its end would never turn)
RPM_REQUIRED = {"constant": ("value",), "ramp": ("end", "t1")}


def read_toml(path: Path, what: str = "scenario file") -> dict:
    """The TOML document of ``path``, or :class:`ScenarioError` naming the file: unreadable, not
    UTF-8 text (TOML files are UTF-8), not TOML, or nested too deep to read."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        bom = " (it starts with a UTF-16 byte-order mark)" if data[:2] in (b"\xff\xfe", b"\xfe\xff") else ""
        raise ScenarioError(
            f"{path}: the {what} is not UTF-8 text{bom}: byte {data[exc.start]:#04x} at offset {exc.start}; "
            f"TOML files are UTF-8: save it as UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not a usable {what}: its arrays or tables nest too deep to read") from None


#: the shipped scenarios
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: a scenario's name is the name of its result folder
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def check_name(path, key: str, name) -> str:
    """``name`` if it is a usable result-folder name, else ScenarioError naming the file and key."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise field_error(path, key, name, "letters, digits, '_', '-' and '.' (a folder name)")
    return name


def find_scenario(name: str, near: Path | None = None) -> Path | None:
    """The scenario file ``name`` (with or without .toml): next to ``near`` first, then in
    scenarios/; None when there is none."""
    folders = ([near] if near is not None else []) + [SCENARIOS]
    for folder in folders:
        for cand in (folder / name, folder / f"{name}.toml"):
            if cand.is_file():
                return cand
    return None


def load_validated(path, validate, what: str = "scenario"):
    """``validate(path, doc)`` of the TOML document of ``path`` (:func:`read_toml`), a value nested
    too deep for it refused like one too deep to read (ScenarioError naming the file)."""
    path = Path(path)
    doc = read_toml(path)
    try:
        return validate(path, doc)
    except RecursionError:
        raise ScenarioError(f"{path}: not a usable {what}: its values nest too deep") from None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file (raises :class:`ScenarioError`)."""
    return load_validated(path, _validated)


def _validated(path: Path, doc: dict) -> Scenario:
    head = doc.get("scenario")
    if isinstance(head, dict) and head.get("kind") == "envelope":
        raise ScenarioError(
            f"{path}: scenario.kind = 'envelope' is an envelope scenario: run it with `droopstop envelope`"
        )
    for key in doc:
        if key not in SCHEMA:
            raise field_error(path, f"[{key}]", doc[key], f"the tables {', '.join(sorted(SCHEMA))}", "is unknown")
    head = _table(path, doc, "scenario")
    check_name(path, "scenario.name", head["name"])
    run = _table(path, doc, "run")
    rotor = _table(path, doc, "rotor")
    rpm = _table(path, doc, "rpm")
    wind = _table(path, doc, "wind")
    wake = _table(path, doc, "airwake", array=True)
    pitch = _table(path, doc, "pitch")
    tunnel = _table(path, doc, "tunnel")
    ref = _table(path, doc, "reference")
    cmp_ = _table(path, doc, "compare")
    # FMU parameters: FMI names, SI; and angle parameters in degrees
    params = {}
    raw_params = doc.get("parameters", {})
    raw_deg = doc.get("parameters_deg", {})
    for table, scale in (("parameters", 1.0), ("parameters_deg", DEG)):
        raw = raw_params if table == "parameters" else raw_deg
        if not isinstance(raw, dict):
            raise field_error(path, f"[{table}]", raw, "a table of FMU parameters")
        for key, value in raw.items():
            spec = PARAM.get(key)
            if spec is None:
                raise field_error(
                    path, f"{table}.{key}", value, f"FMU parameters: {', '.join(sorted(PARAM))}", "is unknown"
                )
            if scale != 1.0:
                if spec.unit != "rad":
                    raise field_error(path, f"{table}.{key}", value, "angle parameters (unit rad)", "is not an angle")
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise field_error(path, f"{table}.{key}", value, "a number of degrees", "has the wrong type")
                value = float(value) * scale
            elif spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            why = spec.check(value)
            if why:
                if table == "parameters" and spec.unit == "rad" and isinstance(value, float):
                    if spec.check(value * DEG) is None:
                        why += f"; did you mean [parameters_deg]? {value!r} deg ({value * DEG:.6g} rad) is in range"
                raise ScenarioError(f"{path}: {table}.{key}: {why}")
            if key in params:
                raise field_error(path, f"{table}.{key}", value, "each parameter once", "is given twice")
            params[key] = value
    try:
        clean, _ = validate_parameters(params)
    except ValueError as exc:
        raise ScenarioError(f"{path}: [parameters]: {exc}") from None
    params = {p.name: clean[p.name] for p in PARAMETERS if p.name in params or p.name == "blade.preset"}
    # run
    if run["step"] > run["stop_time"]:
        raise field_error(path, "run.step", run["step"], f"at most run.stop_time = {run['stop_time']!r} s")
    # rotors
    names = rotor["rotors"]
    if (
        not names
        or not all(isinstance(n, str) and n in ROTOR_POSITIONS for n in names)
        or len(set(names)) != len(names)
    ):
        raise field_error(path, "rotor.rotors", names, f"distinct names from {sorted(ROTOR_POSITIONS)}")
    sector = tunnel["sector_deg"]
    if sector is not None:
        sector = tuple(_numbers(path, "tunnel.sector_deg", sector, n=2).tolist())
        if not 0.0 < sector[1] - sector[0] <= 360.0:
            raise field_error(
                path, "tunnel.sector_deg", list(sector),
                "[start, end] deg with start < end <= start + 360 (azimuths from start to end; a sector through "
                "0 deg is written with a negative start, e.g. [-30, 30])",
                "is ambiguous" if sector[0] > sector[1] else "is out of range",
            )
    rotors = [
        RotorSpec(n, (ROTOR_POSITIONS[n]["hub_x"], 0.0), sector or ROTOR_POSITIONS[n]["sector_deg"]) for n in names
    ]
    # rotor speed
    nominal = params.get("rotor.nominalSpeed") or rotor_defaults(params["blade.preset"])["nominal_speed"]
    try:
        if rpm["kind"] == "table":
            if rpm["file"] is not None:
                source = RpmSource.from_csv((path.parent / rpm["file"]), nominal)
            else:
                if rpm["times"] is None or rpm["fractions"] is None:
                    raise field_error(
                        path, "rpm.times", rpm["times"], "rpm.times and rpm.fractions, or rpm.file", "is missing"
                    )
                source = RpmSource(
                    "table",
                    nominal,
                    times=_numbers(path, "rpm.times", rpm["times"]),
                    fractions=_numbers(path, "rpm.fractions", rpm["fractions"], lo=0.0, hi=RPM_MAX_FRACTION),
                )
        else:
            given = doc.get("rpm") if isinstance(doc.get("rpm"), dict) else None
            for key in RPM_REQUIRED.get(rpm["kind"], ()) if given is not None else ():  # no [rpm]: not turning
                if key not in given:
                    raise field_error(
                        path, f"rpm.{key}", None, f"rpm.{key} for kind = {rpm['kind']!r} (it needs "
                        f"{', '.join('rpm.' + k for k in RPM_REQUIRED[rpm['kind']])})", "is missing"
                    )
            if rpm["kind"] == "ramp" and not rpm["t1"] > rpm["t0"]:
                raise field_error(path, "rpm.t1", rpm["t1"], f"a time after rpm.t0 = {rpm['t0']!r} s")
            source = RpmSource(
                rpm["kind"],
                nominal,
                value=rpm["value"],
                start=rpm["start"],
                end=rpm["end"],
                t0=rpm["t0"],
                t1=rpm["t1"],
                duration=rpm["duration"],
            )
    except SourceError as exc:
        raise ScenarioError(f"{path}: [rpm]: {exc}") from None
    # airwake
    terms = []
    for k, t in enumerate(wake):
        try:
            if t["kind"] == "table":
                if t["file"] is None:
                    raise field_error(path, f"airwake[{k}].file", None, "a CSV grid file", "is missing")
                terms.append(AirwakeTerm.table_from_csv(path.parent / t["file"], t["ratio"], t["grid"]))
            elif t["kind"] == "turbulence":
                terms.append(
                    AirwakeTerm(
                        "turbulence",
                        float(t["intensity"]),
                        length_scale=float(t["length_scale"]),
                        spectrum=t["spectrum"],
                        seed=int(t["seed"]),
                    )
                )
            else:
                terms.append(AirwakeTerm(t["kind"], t["ratio"], t0=t["t0"], duration=t["duration"]))
        except SourceError as exc:
            raise ScenarioError(f"{path}: airwake[{k}]: {exc}") from None
    if clean["aero.enabled"]:
        # the stations the FMU publishes as aero.station[k].radius: a table must cover them at load,
        # not fail when a blade first reaches its edge in the middle of a run
        blade = get_preset(clean["blade.preset"])
        n_st = clean["aero.nStations"]
        radii = blade.hinge_offset + (np.arange(n_st) + 0.5) * (blade.length - blade.hinge_offset) / n_st
        for k, term in enumerate(terms):
            why = term.coverage_problem(radii, [r.hub for r in rotors])
            if why:
                raise ScenarioError(
                    f"{path}: airwake[{k}]: the table {str(path.parent / wake[k]['file'])!r} ({term.grid}) {why}; "
                    f"blade.preset = {clean['blade.preset']!r}, aero.nStations = {n_st}"
                )
    airwake = Airwake(wind["speed_kt"] * KT, wind["azimuth_deg"], terms)
    # compare
    methods, overrides = [], {}
    if head["kind"] == "compare":
        from droopstop.dynamics import METHODS

        methods = cmp_["methods"] or list(METHODS)
        bad = [m for m in methods if m not in METHODS]
        if bad or len(set(methods)) != len(methods):
            raise field_error(path, "compare.methods", methods, f"distinct methods from {', '.join(METHODS)}")
        for m, over in (cmp_["overrides"] or {}).items():
            if m not in methods or not isinstance(over, dict):
                raise field_error(
                    path, f"compare.overrides.{m}", over, "a table of FMU parameters for one of the methods"
                )
            for key, value in over.items():
                spec = PARAM.get(key)
                if spec is None:
                    raise field_error(path, f"compare.overrides.{m}.{key}", value, "FMU parameter names", "is unknown")
                why = spec.check(float(value) if spec.kind is float and isinstance(value, int) else value)
                if why:
                    raise ScenarioError(f"{path}: compare.overrides.{m}.{key}: {why}")
            overrides[m] = dict(over)
    elif doc.get("compare"):
        raise field_error(path, "[compare]", doc["compare"], "a [compare] table only in kind = 'compare' scenarios")
    if ref["max_strain_microstrain"] is not None:
        ref["max_strain_microstrain"] = _numbers(
            path, "reference.max_strain_microstrain", ref["max_strain_microstrain"]
        )
    reference = {k: v for k, v in ref.items() if v is not None}
    return Scenario(
        path=path,
        name=head["name"],
        description=head["description"],
        kind=head["kind"],
        parameters=params,
        stop_time=float(run["stop_time"]),
        step=float(run["step"]),
        blades=int(rotor["blades"]),
        phase_deg=float(rotor["phase_deg"]),
        rotors=rotors,
        rpm=source,
        airwake=airwake,
        pitch=(pitch["collective_deg"] * DEG, pitch["cyclic_cos_deg"] * DEG, pitch["cyclic_sin_deg"] * DEG),
        clearance_over_L=float(tunnel["clearance_over_L"]),
        reference=reference,
        methods=methods,
        overrides=overrides,
        raw=doc,
    )
