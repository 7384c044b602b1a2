"""The FMI floor of bench_fmu: the DroopStopBlade interface without its physics (benchmark only).

Same variables (names, types, causality, variability) from the tables of :mod:`droopstop.cosim`,
the same packaging (built by ``build_fmu.build`` with the physics package bundled), the same
table-driven getters, but initialisation builds nothing and ``do_step`` only advances the clock.
Run through FMPy exactly like the real FMU, it measures what FMPy and pythonfmu cost for this
interface: no implementation of the physics behind it can be faster than this plus the physics.

With ``DROOPSTOP_FLOOR_PHYSICS=<method>`` in the environment at fmi2ExitInitializationMode (an FMU
run in the benchmark's own process), ``do_step`` also takes bench_engage's library step: the
engagement's unit (built from the preset, as bench_engage.library builds it), one
RotorRun.advance with the inputs held and its history row, the library's work of one step and
nothing else.  (That run - the floor) / the library run is then the least (FMU - floor) / library
that any adapter of this physics can reach in this process.
"""

from __future__ import annotations

import os

from pythonfmu import Boolean, Fmi2Slave, Integer, Real, String
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Variability

from droopstop.cosim import CALCULATED, INPUTS, OUTPUTS, PARAMETERS


class DroopStopFloor(Fmi2Slave):
    """No-physics twin of DroopStopBlade (benchmark floor)."""

    author = "droopstop developers"
    description = "DroopStopBlade's FMI interface without physics: the FMI cost floor of benchmarks/bench_fmu.py"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._values = {p.name: p.default for p in PARAMETERS}
        self._outputs = {o.name: o.start for o in OUTPUTS}
        self._t = 0.0
        C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial  # noqa: E741
        kinds = {float: Real, int: Integer, bool: Boolean, str: String}
        for p in PARAMETERS:
            self.register_variable(
                kinds[p.kind](
                    p.name,
                    causality=C.parameter,
                    variability=V.fixed,
                    getter=lambda n=p.name: self._values[n],
                    setter=lambda v, n=p.name: self._values.__setitem__(n, v),
                )
            )
        self._inputs = {i.name: i.start for i in INPUTS}
        for i in INPUTS:
            self.register_variable(
                Real(
                    i.name,
                    causality=C.input,
                    variability=V.continuous,
                    getter=lambda n=i.name: self._inputs[n],
                    setter=lambda v, n=i.name: self._inputs.__setitem__(n, v),
                )
            )
        for c in CALCULATED:
            self.register_variable(
                Real(
                    c.name,
                    causality=C.calculatedParameter,
                    variability=V.fixed,
                    initial=I.calculated,
                    getter=lambda: 0.0,
                )
            )
        for o in OUTPUTS:
            var = V.continuous if o.kind is float else V.discrete
            self.register_variable(
                kinds[o.kind](
                    o.name,
                    causality=C.output,
                    variability=var,
                    initial=I.exact,
                    getter=lambda n=o.name: self._outputs[n],
                )
            )
        self._getters = {
            kind: {vr: v.getter for vr, v in self.vars.items() if isinstance(v, kind)}
            for kind in (Real, Integer, Boolean)
        }

    def get_real(self, vrs):
        g = self._getters[Real]
        return [float(g[vr]()) for vr in vrs]

    def get_integer(self, vrs):
        g = self._getters[Integer]
        return [int(g[vr]()) for vr in vrs]

    def get_boolean(self, vrs):
        g = self._getters[Boolean]
        return [bool(g[vr]()) for vr in vrs]

    def exit_initialization_mode(self):
        method = os.environ.get("DROOPSTOP_FLOOR_PHYSICS")
        self._physics = None if not method else _library_step(method, self._inputs)

    def do_step(self, current_time, step_size):
        self._t = current_time + step_size
        if getattr(self, "_physics", None) is not None:
            return self._physics(self._t)
        return True


def _library_step(method: str, inputs: dict):
    """bench_engage.library's unit and one of its history's steps to t, with ``inputs`` (FMI names)
    held: a function of t -> bool."""
    from droopstop.build import build_unit
    from droopstop.presets import get_preset, rotor_defaults
    from droopstop.rotor import RotorInputs, RotorRun
    from droopstop.units import DEG

    defaults = rotor_defaults("h46_blade")
    blade = get_preset("h46_blade", droop_stop_angle=-1.25 * DEG, flap_stop_angle=1.5 * DEG)
    unit = build_unit(blade, method=method, initial="rest", flap_stop=True, aero=dict(chord=defaults["chord"]))
    run = RotorRun(unit, defaults["nominal_speed"])
    rows = [run._row()]

    def step(t: float) -> bool:
        inp = RotorInputs(inputs["rotor.speed"], (inputs["blade.pitch"], 0.0, 0.0), (inputs["wind.u"], 0.0))
        ok, _ = run.advance(t, inp)
        rows.append(run._row())
        return ok

    return step
