"""The coupling loop: one instance per blade, rotor-speed and airwake sources, through the FMU in
FMPy (``engine='fmu'``) or through the FMU's core in this process (``engine='core'``).

At each communication point t_k = t_0 + k h (FMPy's grid), for every blade::

    Omega = rpm(t_k)
    V_z   = airwake(t_k, station radii, rotor.azimuth of the blade, its rotor's hub)
    setReal(all inputs)  ->  doStep(t_k, t_{k+1} - t_k)  ->  getReal/Integer/Boolean(all outputs)

The FMU is extracted and its model description read once; the instances are FMPy ``FMU2Slave``
objects of the same extracted folder (or, engine 'core', :class:`droopstop.cosim.BladeCoSim`
objects: what the FMU runs, set and read by the same FMI names, so both engines give the same
numbers, tests/test_engines.py), stepped one after the other (an instance's state is its
own: tests/test_harness.py checks that interleaved instances equal a single one).  A discarded or
failed step ends the run: the rows computed so far are kept and the FMU's logged reason is the
run's message; a run is 'finished' only if every blade reached the stop time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from droopstop.cosim import INPUTS, MAX_STATIONS, OUTPUTS

__all__ = ["Coupling", "CouplingResult", "BladeSpec", "ENGINES", "blade_specs"]


@dataclass
class BladeSpec:
    """One instance: its name, rotor, azimuth at t = 0 [rad] and the FMU parameters it gets."""

    name: str
    rotor: str
    hub: tuple
    sector_deg: tuple
    azimuth0: float
    parameters: dict


@dataclass
class CouplingResult:
    """Rows of every blade (FMPy-style structured array per blade), the rotor speed and the airwake
    at each row, the status ('finished' or 'failed'), the message and the FMU log."""

    time: np.ndarray
    blades: dict
    rotor_speed: np.ndarray
    airwake_mid: dict  # blade -> V_z at the station nearest 75 % R [m/s]
    status: str
    message: str
    log: list = field(default_factory=list)
    radii: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "finished"


ENGINES = ("fmu", "core")


class InstanceFailed(RuntimeError):
    """An instance's call that failed; the text is what the run's message says after the call."""


class _FMUInstance:
    """One blade as an FMPy ``FMU2Slave`` of the coupling's extracted FMU."""

    def __init__(self, coupling, b: BladeSpec, stop_time: float):
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave

        self.c, self.name, self._error = coupling, b.name, FMICallException
        self.slave = None
        try:
            where = dict(unzipDirectory=coupling.dir, modelIdentifier="DroopStopBlade")
            s = FMU2Slave(guid=coupling.md.guid, instanceName=b.name, **where)
            s.instantiate(callbacks=coupling._callbacks_for(b.name), loggingOn=True)
            self.slave = s
            s.setupExperiment(startTime=0.0, stopTime=stop_time)
            s.enterInitializationMode()
            coupling._set(s, {**b.parameters, "rotor.azimuth0": b.azimuth0})
            s.exitInitializationMode()
            r = np.array(s.getReal(coupling.radius_vr))
        except FMICallException as exc:
            self.close(terminate=False)
            raise InstanceFailed(f"({exc}): {coupling._reason(b.name)}") from None
        self.radii = r[r > 0]

    def step(self, t: float, h: float, u: list) -> None:
        try:
            self.slave.setReal(self.c.input_vr, u)
            self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except self._error as exc:
            raise InstanceFailed(f"({exc}): {self.c._reason()}") from None

    def read(self) -> tuple:
        """The outputs, in the coupling's row order (Coupling.row_names)."""
        c, s = self.c, self.slave
        return (*s.getReal(c.out_vr[float]), *s.getInteger(c.out_vr[int]), *s.getBoolean(c.out_vr[bool]))

    def close(self, terminate: bool) -> None:
        s, self.slave = self.slave, None
        if s is None:
            return
        try:
            if terminate:
                s.terminate()
        finally:
            s.freeInstance()


class _CoreInstance:
    """One blade as a :class:`droopstop.cosim.BladeCoSim` in this process: the FMU's own core,
    driven through the same FMI names, without FMPy and pythonfmu in between."""

    def __init__(self, coupling, b: BladeSpec, stop_time: float):
        from droopstop.cosim import BladeCoSim

        self.c, self.name = coupling, b.name
        try:
            self.core = BladeCoSim.create({**b.parameters, "rotor.azimuth0": b.azimuth0}, 0.0, stop_time)
        except ValueError as exc:
            coupling.log.append((b.name, 3, "logStatusError", f"initialisation refused: {exc}"))
            raise InstanceFailed(f"(BladeCoSim.create): {exc}") from None
        for w in self.core.warnings:
            coupling.log.append((b.name, 1, "logDroopStop", w))
        r = np.array(self.core.radii)
        self.radii = r[r > 0]
        self._names = coupling.input_names

    def step(self, t: float, h: float, u: list) -> None:
        self.core.inputs = dict(zip(self._names, u))  # every input, as setReal sets them all
        ok, msg = self.core.do_step(t, h)
        if not ok:
            self.c.log.append((self.name, 3, "logStatusDiscard", msg))
            raise InstanceFailed(f"(do_step): {msg}")

    def read(self) -> tuple:
        """The outputs, in the coupling's row order (Coupling.row_names)."""
        return tuple(map(self.core.outputs.__getitem__, self.c.row_names))

    def close(self, terminate: bool) -> None:
        pass


class Coupling:
    """Run blades through ``fmu`` (loaded once; ``engine='fmu'``) or through the FMU's core in
    this process (``engine='core'``, no FMU needed): the same loop, inputs and outputs by their FMI
    names (see the module docstring)."""

    def __init__(self, fmu=None, engine: str = "fmu"):
        if engine not in ENGINES:
            raise ValueError(f"engine {engine!r} is not allowed; allowed: {', '.join(ENGINES)}")
        self.engine = engine
        self.input_names = [i.name for i in INPUTS]
        self.out = {kind: [o.name for o in OUTPUTS if o.kind is kind] for kind in (float, int, bool)}
        self.out_names = [o.name for o in OUTPUTS]
        #: the order of an instance's row of outputs (its read()): the Reals, Integers, Booleans
        self.row_names = self.out[float] + self.out[int] + self.out[bool]
        self._psi_at = self.row_names.index("rotor.azimuth")
        self.log: list = []
        self._callbacks = []
        self.fmu = None if fmu is None else str(fmu)
        if engine == "core":
            return
        from fmpy import extract, read_model_description

        self.md = read_model_description(self.fmu)
        self.dir = extract(self.fmu)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.input_vr = [self.vars[n].valueReference for n in self.input_names]
        self.out_vr = {kind: [self.vars[n].valueReference for n in names] for kind, names in self.out.items()}
        self.radius_vr = [self.vars[f"aero.station[{k}].radius"].valueReference for k in range(1, MAX_STATIONS + 1)]

    def _callbacks_for(self, name):
        from .fmu_run import logging_callbacks

        cb = logging_callbacks(self.log, name)
        self._callbacks.append(cb)
        return cb

    def _set(self, slave, values: dict):
        for name, value in values.items():
            v = self.vars[name]
            vr = [v.valueReference]
            if v.type == "Real":
                slave.setReal(vr, [float(value)])
            elif v.type == "Integer":
                slave.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                slave.setBoolean(vr, [bool(value)])
            else:
                slave.setString(vr, [str(value)])

    def _reason(self, name=None) -> str:
        msgs = [m for inst, st, _, m in self.log if st >= 2 and (name is None or inst == name)]
        return msgs[-1] if msgs else "no reason logged"

    def run(self, blades, stop_time, step, rpm, airwake, pitch=(0.0, 0.0, 0.0), radius=1.0, progress=None):
        """Run ``blades`` (list of :class:`BladeSpec`) from 0 to ``stop_time`` [s] in steps of ``step``
        [s]; ``rpm(t)`` [rad/s], ``airwake`` an :class:`~harness.sources.Airwake`.  Never raises for a
        failing instance: the failure is in the result."""
        n = int(round(stop_time / step))
        times = np.arange(n + 1) * step
        times[-1] = stop_time
        instances, failed, message = [], False, ""
        wind_u, wind_v = airwake.wind
        rows = {b.name: [] for b in blades}
        speeds, mids = [], {b.name: [] for b in blades}
        radii = {}
        make = _FMUInstance if self.engine == "fmu" else _CoreInstance
        try:
            for b in blades:
                inst = make(self, b, stop_time)
                instances.append(inst)
                radii[b.name] = inst.radii
        except InstanceFailed as exc:
            failed, message = True, f"initialisation of {b.name} failed {exc}"
        except Exception as exc:  # noqa: BLE001 - report, keep what we have
            failed, message = True, f"initialisation failed: {type(exc).__name__}: {exc}"

        def record(k):
            for b, inst in zip(blades, instances):
                rows[b.name].append(inst.read())

        k_done = -1
        psi_at = self._psi_at
        n_inputs = len(self.input_names)
        zeros = [0.0] * n_inputs
        wind_u, wind_v = float(wind_u), float(wind_v)
        if not failed:
            vz_now = {}
            try:
                record(0)
                for b in blades:
                    mids[b.name].append(0.0)
                speeds.append(rpm(0.0))
                k_done = 0
                for k in range(n):
                    t, t1 = float(times[k]), float(times[k + 1])
                    omega = rpm(t)
                    for b, inst in zip(blades, instances):
                        r = radii[b.name]
                        psi = rows[b.name][-1][psi_at]
                        vz = airwake.vertical(t, r, psi, b.hub, radius) if len(r) else np.zeros(0)
                        vz_now[b.name] = vz
                        # every input, in INPUTS order (as floats: what setReal sets), the stations' beyond
                        # the blade's at 0
                        u = [float(omega), float(pitch[0]), float(pitch[1]), float(pitch[2]), wind_u, wind_v]
                        u += vz.tolist()
                        if len(u) > n_inputs:
                            raise ValueError(f"{len(vz)} airwake stations; the blade takes at most {n_inputs - 6}")
                        u += zeros[: n_inputs - len(u)]
                        inst.step(t, t1 - t, u)
                    record(k + 1)
                    speeds.append(omega)
                    for b in blades:
                        vz = vz_now[b.name]
                        mids[b.name].append(float(vz[int(0.75 * len(vz))]) if len(vz) else 0.0)
                    k_done = k + 1
                    if progress is not None:
                        progress(t1)
            except InstanceFailed as exc:
                failed = True
                message = f"step to t = {float(times[k_done + 1])!r} s failed {exc}"
            except Exception as exc:  # noqa: BLE001 - a source that fails (an off-grid table) ends the run
                failed = True
                message = f"step to t = {float(times[k_done + 1])!r} s failed: {type(exc).__name__}: {exc}"
        for inst in instances:
            try:
                inst.close(terminate=not failed)
            except Exception:  # noqa: BLE001, S110 - the run's outcome is already decided
                pass
        t_rows = times[: k_done + 1]
        arrays = {}
        for b in blades:
            dtype = [("time", float)] + [(o.name, float if o.kind is float else np.int32) for o in OUTPUTS]
            arr = np.zeros(len(rows[b.name]), dtype=dtype)
            arr["time"] = t_rows[: len(rows[b.name])]
            if rows[b.name]:  # (the rows' columns in one transposition)
                for name, col in zip(self.row_names, zip(*rows[b.name])):
                    arr[name] = col
            arrays[b.name] = arr
        status = "failed" if failed or k_done < n else "finished"
        if status == "failed" and not message:
            message = f"the run stopped at t = {float(t_rows[-1]) if len(t_rows) else 0.0!r} s before {stop_time!r} s"
        return CouplingResult(
            time=t_rows,
            blades=arrays,
            rotor_speed=np.array(speeds),
            airwake_mid={k: np.array(v) for k, v in mids.items()},
            status=status,
            message=message,
            log=list(self.log),
            radii=radii,
        )


def blade_specs(scenario, parameters=None) -> list:
    """The instances of a scenario: for each rotor, its blades spaced 360 deg / blades apart."""
    params = dict(scenario.parameters if parameters is None else parameters)
    out = []
    for rotor in scenario.rotors:
        for k in range(scenario.blades):
            psi0 = math.radians(scenario.phase_deg + 360.0 * k / scenario.blades) % (2 * math.pi)
            name = f"{rotor.name}{k + 1}" if len(scenario.rotors) > 1 else f"blade{k + 1}"
            out.append(BladeSpec(name, rotor.name, rotor.hub, rotor.sector_deg, psi0, params))
    return out
