"""One builder of a simulation unit: Blade -> BladeModel -> ImpactSystem -> solver (+ aerodynamics).

:func:`~droopstop.drop.simulate_drop` (the library's drop tests), :class:`~droopstop.cosim.BladeCoSim`
(the FMU's core) and the scenario harness all build through :func:`build_unit`, and every check of
the arguments is made here, once.

Initial states (eq. 3.13 and its engagement counterpart)::

    'drop':  K_c(beta_0) w_0 = F_g + K_beta beta_0 e,  w_0' = 0,  released hinged at t0 (beta_0 > beta_DS)
    'rest':  at rest on the droop stop, in contact at t0 (engagements): the static equilibrium K x = f of
             the method's droop-stop phase (the physical one projected for physical space and swap_on)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .aero import Airfoil, BladeAero
from .blade import Blade
from .dynamics import DROOP, FREE, ImpactSystem
from .methods import METHODS, get_method
from .model import BladeModel
from .solvers.base import ImpactSolver
from .threads import single

__all__ = ["Unit", "build_unit", "make_solver", "initial_state", "GAUGES_X_OVER_L", "DEFAULT_MODES", "INITIAL_MODES"]

GAUGES_X_OVER_L = (0.20, 0.30, 0.40)
#: default modes per condition of each registered method (a snapshot of the registry at import)
DEFAULT_MODES = {name: cls.default_modes for name, cls in METHODS.items()}
INITIAL_MODES = ("drop", "rest")


def initial_state(model: BladeModel, beta0: float):
    """Locked-hinge static droop at beta0 (eq. 3.13): (w0 (n,), v0 (n,))."""
    w0 = np.linalg.solve(model.K_c, model.F_g + model.stop_load(beta0))
    return w0, np.zeros_like(w0)


def make_solver(system: ImpactSystem, w0, v0, status0=FREE, t0=0.0, dt=None, loads=None) -> ImpactSolver:
    """The solver of the system's method (its class attribute ``solver``)."""
    return system.scheme.solver(system, w0, v0, status0, t0, dt, loads)


@dataclass
class Unit:
    """What :func:`build_unit` builds: the blade, its model, the method's system, the solver at the
    initial state, and the blade-element aerodynamics (None when off)."""

    blade: Blade
    model: BladeModel
    system: ImpactSystem
    solver: ImpactSolver
    aero: BladeAero | None
    initial: str
    beta0: float


def _finite(name, value, unit=""):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} = {value!r} must be a real number")
    if not math.isfinite(float(value)):
        raise ValueError(f"{name} = {value!r}{unit} must be finite")
    return float(value)


def build_unit(
    blade: Blade,
    *,
    method: str = "swap_on",
    n_modes: int | None = None,
    damping="modal",
    n_elements: int = 24,
    gauges_x_over_L=GAUGES_X_OVER_L,
    flap_stop: bool = False,
    dt: float | None = None,
    initial: str = "drop",
    beta0: float | None = None,
    t0: float = 0.0,
    loads=None,
    aero: dict | None = None,
    model: BladeModel | None = None,
) -> Unit:
    """Build and check a unit (SI units).

    Parameters
    ----------
    method, n_modes, damping : integration method, modes per condition (default: the thesis's,
        6 for swap_off and 4 for the others), structural damping ('none', 'modal', 'proportional')
    n_elements, gauges_x_over_L : mesh size, strain-gauge stations x/L
    flap_stop : include the blade's flap stop
    dt : internal step [s] (default: the thesis rule, eq. 4.8; unused by 'exact')
    initial : 'drop' (from the locked hinge angle ``beta0`` [rad]) or 'rest' (on the droop stop)
    t0 : start time [s];  loads : external loads (see :class:`~droopstop.solvers.base.ExternalLoad`)
    aero : None (no aerodynamics) or keyword arguments of :class:`~droopstop.aero.BladeAero`
        (n_stations, chord, rho, twist) plus ``airfoil`` (an Airfoil or its keyword arguments)
    model : an already built BladeModel of ``blade`` (skips the assembly)
    """
    if not isinstance(blade, Blade):
        raise ValueError(f"blade must be a Blade, got {type(blade).__name__}")
    if not (isinstance(method, str) and method in METHODS):
        raise ValueError(f"method = {method!r} is not allowed; allowed: {', '.join(METHODS)}")
    scheme = get_method(method)
    if initial not in INITIAL_MODES:
        raise ValueError(f"initial = {initial!r} is not allowed; allowed: {', '.join(INITIAL_MODES)}")
    t0 = _finite("t0", t0, " s")
    if flap_stop and blade.flap_stop_angle is None:
        raise ValueError("flap_stop = True needs a blade with a flap_stop_angle")
    if initial == "drop":
        if beta0 is None:
            raise ValueError("initial = 'drop' needs beta0, the locked hinge angle [rad]")
        beta0 = _finite("beta0", beta0, " rad")
        if not beta0 > blade.droop_stop_angle:
            raise ValueError(
                f"beta0 = {beta0!r} rad must be above the droop-stop angle beta_DS = {blade.droop_stop_angle!r} rad"
            )
        if flap_stop and not beta0 < blade.flap_stop_angle:
            raise ValueError(
                f"beta0 = {beta0!r} rad must be below the flap-stop angle beta_FS = {blade.flap_stop_angle!r} rad"
            )
        if not beta0 < math.pi / 2:
            raise ValueError(f"beta0 = {beta0!r} rad must be < pi/2")
    else:
        beta0 = blade.droop_stop_angle
    if dt is not None:
        dt = _finite("dt", dt, " s")
        if not dt > 0:
            raise ValueError(f"dt = {dt!r} s must be > 0")
    gauges = np.asarray(gauges_x_over_L, float)
    if gauges.ndim != 1 or not np.all(np.isfinite(gauges)) or np.any((gauges < 0) | (gauges > 1)):
        raise ValueError(f"gauges_x_over_L must be stations in [0, 1], got {gauges.tolist()!r}")
    # one BLAS thread for the model's small eigenproblems and factorisations (droopstop.threads:
    # measured, the hinged blade's 49 x 49 eigh took 8 ms on two threads with the other core
    # busy, 0.5 ms on one)
    with single():
        if model is None:
            model = BladeModel(blade, n_elements)
        elif model.blade is not blade:
            raise ValueError("model must be a BladeModel of the given blade")
        nm = scheme.default_modes if n_modes is None else n_modes
        if nm is not None and (isinstance(nm, bool) or int(nm) != nm or not 1 <= nm <= model.n_dof):
            raise ValueError(
                f"n_modes = {n_modes!r} is out of range; allowed [1, {model.n_dof}] (the DOFs of "
                f"{model.mesh.n_elements} elements)"
            )
        system = ImpactSystem(model, method, nm, damping, gauges * blade.length, flap_stop)
        w0, v0 = initial_state(model, beta0)
        status0 = FREE if initial == "drop" else DROOP
        solver = make_solver(system, w0, v0, status0, t0, dt, loads)
        if initial == "rest":
            solver.settle()  # the equilibrium of the method's own discretisation, not a projection
    blade_aero = None
    if aero is not None:
        kw = dict(aero)
        foil = kw.pop("airfoil", None)
        if isinstance(foil, dict):
            foil = Airfoil(**foil)
        if foil is not None:
            kw["airfoil"] = foil
        blade_aero = BladeAero(model, **kw)
    return Unit(blade, model, system, solver, blade_aero, initial, float(beta0))
