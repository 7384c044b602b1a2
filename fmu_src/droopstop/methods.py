"""Integration methods as objects in one registry (in the manner of scipy's ``solve_ivp`` METHODS).

Each method is a class: its phases (the linear system of every contact status in its own
coordinates, thesis 2.4), the transfer of its coordinates at a switch, its default number of modes,
its capabilities and the solver that runs it.  :class:`~droopstop.dynamics.ImpactSystem`, the
builder and the co-simulation look a method up here and never compare its name.  Adding a method is
one class and one :func:`register` call.

Governing equations, per method (x its coordinates, w = o + T x the physical DOFs)::

    physical:   x = w;  K_FREE = K_h, K_stop = K_c = K_h + K_beta e e^T, f_stop = F_g + K_beta beta_stop e
                (eq. 2.23, 2.25); modal or proportional damping matrices
    swap_off:   x = q_h (hinged modes, eq. 2.38); on a stop the spring is a modal load, treated
                implicitly: K = Omega_h^2 + K_beta b b^T, f = Phi_h^T F_g + K_beta beta_stop b, b = Phi_h^T e
                (eq. 2.37); the damping on a stop is the cantilevered one projected on the hinged modes,
                Phi_h^T C_c Phi_h, so that with all modes swap_off is exactly physical space
    swap_on:    FREE: x = q_h; on a stop x = q_c (cantilevered modes, eq. 2.39) about the rigid rotation
                o_s to the stop angle (for beta_stop = 0, the model blade, exactly eq. 2.40-2.44), with
                the amplitudes re-projected at a switch::

                    q_c = Phi_c^T M (Phi_h q_h - o_c),   q_c' = Phi_c^T M Phi_h q_h'      (eq. 2.42)
                    q_h = Phi_h^T M (Phi_c q_c + o_c),   q_h' = Phi_h^T M Phi_c q_c'      (eq. 2.44)

                After a release the truncated projection can leave the hinged state a hair inside the
                stop: its contact event uses the 'inside the stop' rule (:mod:`droopstop.events`).
                With few cantilevered modes the projected contact state can start with a small tensile
                stop moment that decays within a millisecond.
    swap_on_incorrect: as swap_on, but the amplitudes are copied unchanged at a switch (Fig. 2-4 top).
                THE WRONG METHOD, kept only to reproduce the thesis's section 4.2 artefacts.
    exact:      the swap_on phases integrated in closed form between events
                (:class:`~droopstop.solvers.exact.ExactModalSolver`); no rotation, no held loads.
"""

from __future__ import annotations

import numpy as np

from .model import Condition
from .phase import CONDITION_OF, FREE, Phase
from .solvers.exact import ExactModalSolver
from .solvers.newmark import NewmarkSolver

__all__ = ["Method", "METHODS", "register", "get_method", "Physical", "SwapOff", "SwapOn", "SwapOnIncorrect", "Exact"]

#: name -> method class; the order is the order users see them listed in
METHODS: dict = {}


def register(cls):
    """Add a method class to :data:`METHODS` under ``cls.name`` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Method)) or not cls.name:
        raise ValueError(f"a method must be a named subclass of Method, got {cls!r}")
    METHODS[cls.name] = cls
    return cls


def get_method(name) -> type:
    """The method class registered as ``name``, or ValueError naming the allowed ones."""
    if isinstance(name, type) and issubclass(name, Method):
        return name
    cls = METHODS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValueError(f"method must be one of {tuple(METHODS)}, got {name!r}")
    return cls


class Method:
    """One integration method.  Class attributes say what it is and can do; the methods build its
    phases (for a non-rotating configuration: the system adds the centrifugal terms) and move its
    coordinates across a switch.  ``system`` is the :class:`~droopstop.dynamics.ImpactSystem`."""

    name = ""
    description = ""
    #: modes per condition when the user gives none (None: not a modal method)
    default_modes: int | None = None
    #: coordinates are mass-normalised modal amplitudes (n_modes applies, M = I)
    modal = True
    #: takes a non-zero rotor speed, held (aerodynamic) loads and load callables
    rotation = True
    aerodynamics = True
    #: integrates with an internal time step (dt, solver.maxStep)
    time_step = True
    #: a switch that would raise the mechanical energy takes the excess out of the kinetic energy
    energy_guard = False
    #: the solver class that runs the method
    solver = NewmarkSolver
    #: why a configuration it cannot take is refused (with rotation = False or aerodynamics = False)
    refusal = ""
    #: the order in which the method is recommended when another is refused (lower first; 9: never)
    preference = 9

    # ------------------------------------------------------------------ phases
    def phase(self, system, status: int, config) -> Phase:  # pragma: no cover - abstract
        raise NotImplementedError

    def hinged_phase(self, system, status: int, config) -> Phase:
        """The hinged modes, with the stop spring as a modal load on a stop (swap_off; the free phase
        of the swap-on family)."""
        m = system.model
        stop = system._stop_angle(status)
        B = system.basis_h
        T = B.phi
        c = system.damping.modal_coefficients(Condition.HINGED, B.omega)
        K = np.diag(B.omega**2)
        f = T.T @ m.F_g
        C = np.diag(c)
        zero = np.zeros(m.n_dof)
        if status != FREE:
            b = T.T @ m.e_beta
            K = K + m.K_beta * np.outer(b, b)
            f = f + T.T @ m.stop_load(stop)
            if system.damping.kind != "none":
                # on the stop the blade is cantilevered: use the cantilevered damping, projected on
                # the hinged modes (with all modes this is exactly physical space)
                C = T.T @ system.damping.matrix(m, CONDITION_OF[status], system.full_cant) @ T
        diag = status == FREE
        return Phase(
            status,
            np.eye(B.n_modes),
            C,
            K,
            f,
            T,
            zero,
            system._events(status, T, zero, config),
            diag,
            stop,
            omega=B.omega if diag else None,
            c_diag=c if diag else None,
        )

    def cantilevered_phase(self, system, status: int, config) -> Phase:
        """Cantilevered modes about the rigid rotation to the stop (the thesis's swap-on stop phase)."""
        m = system.model
        stop = system._stop_angle(status)
        B = system.basis_c
        T = B.phi
        o = m.rigid_rotation(stop)
        c = system.damping.modal_coefficients(CONDITION_OF[status], B.omega)
        # K_c o = K_beta beta_stop e exactly, so the preload cancels: f = Phi_c^T (F_g + Fstop - K_c o)
        f = T.T @ (m.F_g + m.stop_load(stop) - m.K_c @ o)
        return Phase(
            status,
            np.eye(B.n_modes),
            np.diag(c),
            np.diag(B.omega**2),
            f,
            T,
            o,
            system._events(status, T, o, config),
            True,
            stop,
            omega=B.omega,
            c_diag=c,
        )

    def omega_max(self, system) -> float:
        """Largest non-rotating natural frequency the method integrates [rad/s] (eq. 4.8's omega_max)."""
        return float(max(system.basis_h.omega[-1], system.basis_c.omega[-1]))

    # ------------------------------------------------------------------ coordinates
    def transfer(self, system, src: int, dst: int, x, v):
        """Coordinates after switching from ``src`` to ``dst`` (default: unchanged)."""
        return x, v

    def project(self, system, status: int, w, v):
        """Method coordinates of a physical state (w, v) in ``status``: the M-orthogonal projection."""
        ph = system.phases[status]
        PT = ph.T.T @ system.model.M
        return PT @ (w - ph.o), PT @ v


class Physical(Method):
    name = "physical"
    description = "Newmark in physical space (the whole FE model; the stop a penalty spring)"
    modal = False
    preference = 2

    def phase(self, system, status, config):
        m = system.model
        n = m.n_dof
        stop = system._stop_angle(status)
        Fstop = np.zeros(n) if stop is None else m.stop_load(stop)
        zero = np.zeros(n)
        K = m.K_h if status == FREE else m.K_c
        basis = system.full_hinged if status == FREE else system.full_cant
        C = system.damping.matrix(m, CONDITION_OF[status], basis)
        T = np.eye(n)
        return Phase(status, m.M, C, K, m.F_g + Fstop, T, zero, system._events(status, T, zero, config), False, stop)

    def omega_max(self, system):
        return float(max(system.full_hinged.omega[-1], system.full_cant.omega[-1]))

    def project(self, system, status, w, v):
        return w.copy(), v.copy()


class SwapOff(Method):
    name = "swap_off"
    description = "modal, the hinged modes only, the stop spring a modal load (thesis 'swapping off')"
    default_modes = 6
    preference = 1

    def phase(self, system, status, config):
        return self.hinged_phase(system, status, config)

    def omega_max(self, system):
        return float(system.basis_h.omega[-1])


class SwapOn(Method):
    name = "swap_on"
    description = "modal, hinged modes in flight and cantilevered modes on a stop, re-projected at a switch"
    default_modes = 4
    energy_guard = True
    preference = 0

    def phase(self, system, status, config):
        if status == FREE:
            return self.hinged_phase(system, status, config)
        return self.cantilevered_phase(system, status, config)

    def transfer(self, system, src, dst, x, v):
        a, b = system.phases[src], system.phases[dst]
        MT = system.model.M @ a.T
        P = b.T.T @ MT  # Phi_dst^T M Phi_src
        x2 = P @ x + b.T.T @ (system.model.M @ (a.o - b.o))
        v2 = P @ v
        return x2, v2


class SwapOnIncorrect(SwapOn):
    name = "swap_on_incorrect"
    description = "THE WRONG historical swap: amplitudes copied unchanged at a switch (thesis Fig. 2-4 top)"
    energy_guard = False
    preference = 9

    def transfer(self, system, src, dst, x, v):
        # the historical error: keep the numbers, change the shapes (thesis Fig. 2-4 top)
        return x.copy(), v.copy()


class Exact(SwapOn):
    name = "exact"
    description = "the swap_on phases in closed form between events (event-driven, no time step)"
    rotation = False
    aerodynamics = False
    time_step = False
    solver = ExactModalSolver
    refusal = "has closed forms for the non-rotating modal phases without aerodynamics only"


for _cls in (Physical, SwapOff, SwapOn, SwapOnIncorrect, Exact):
    register(_cls)
