"""Contact statuses, configurations and the linear system of one phase (thesis 2.4).

In every contact status s (FREE, on the DROOP stop, on the FLAP stop) the equations of motion of an
integration method are linear in the method's coordinates x::

    M_s x'' + C_s x' + K_s x = f_s + T_s^T F(t),      w = o_s + T_s x          (physical DOFs w)

A :class:`Phase` holds (M, C, K, f, T, o) and the phase's events; :mod:`droopstop.methods` builds
them, one integration method per class.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .model import Condition

__all__ = ["FREE", "DROOP", "FLAP", "STATUS_NAMES", "CONDITION_OF", "Phase", "Config"]

FREE, DROOP, FLAP = 0, 1, 2
STATUS_NAMES = {FREE: "free", DROOP: "droop_stop", FLAP: "flap_stop"}
CONDITION_OF = {FREE: Condition.HINGED, DROOP: Condition.CANTILEVERED, FLAP: Condition.FLAP}


@dataclass
class Phase:
    """Linear system of one contact status in the method's coordinates (see the module docstring).

    Attributes (n_s = number of coordinates, n = physical DOFs)
    ----------
    M, C, K : (n_s, n_s)
    f : (n_s,) constant generalised load (gravity + stop preload) [N or N m or modal]
    T : (n, n_s) coordinates -> physical displacement;  o : (n,) physical offset
    events : list of :class:`~droopstop.events.GapEvent`
    diagonal : bool, True when M = I and C, K are diagonal (modal phases)
    stop_angle : beta of the active stop [rad] (None in FREE)
    reaction : None (the stop moment is the penalty spring's, -K_beta (beta - beta_stop)) or
        (row (n_s,), off, load_row (n,)): the stop moment from the phase's equations,
        row . x + off + load_row . F [N m] with F the physical load held over the step
    """

    status: int
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    f: np.ndarray
    T: np.ndarray
    o: np.ndarray
    events: list
    diagonal: bool
    stop_angle: float | None
    omega: np.ndarray | None = None  # diagonal systems: natural frequencies [rad/s]
    c_diag: np.ndarray | None = None  # diagonal systems: 2 zeta omega [1/s]
    _Minv: np.ndarray | None = field(default=None, repr=False)
    key: tuple = ()  # (status, Config): what every cache of operators built from the phase is keyed by
    unit_mass: bool = False  # M = I (mass-normalised modal coordinates): no mass matrix to invert
    reaction: tuple | None = None

    @property
    def n(self) -> int:
        return len(self.f)

    def acceleration(self, x, v, f_ext_gen=None) -> np.ndarray:
        """Equilibrium acceleration M^-1 (f + f_ext - C v - K x)."""
        rhs = self.f - self.C @ v - self.K @ x
        if f_ext_gen is not None:
            rhs = rhs + f_ext_gen
        if self.diagonal or self.unit_mass:
            return rhs
        if self._Minv is None:
            self._Minv = np.linalg.inv(self.M)
        return self._Minv @ rhs


class Config(NamedTuple):
    """What the phases depend on besides the contact status: the rotor speed of the phase matrices
    ``omega`` [rad/s] and whether each stop is extended (``droop``, ``flap``; a retracted stop has
    no contact event).  Phases and every operator cache derived from them are keyed by
    ``(status, config)`` (a tuple: hashed in C, at every cache lookup of every step)."""

    omega: float = 0.0
    droop: bool = True
    flap: bool = True


def speed_level(omega: float, q: float) -> float:
    """The rotor-speed level Omega_q [rad/s] of a rotor speed ``omega`` [rad/s]: rounded to the
    quantum ``q`` [rad/s] (half to even, as step.c's nearbyint; q = 0: ``omega`` itself), the
    ``Config.omega`` of the interval (droopstop.rotor's module docstring)."""
    return omega if q == 0 else round(omega / q) * q
