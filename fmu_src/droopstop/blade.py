"""Blade description: geometry, spanwise property tables, point masses and stops (SI units).

The blade is an Euler-Bernoulli beam on 0 <= x <= L, clamped at the root x = 0, with a flap hinge
at x = e.  Spanwise tables are piecewise linear in x; a station may be repeated once to describe a
step (the value just inboard and just outboard of it).  Governing equation (thesis eq. 3.1)::

    rho A(x) w_tt + ( EI(x) w_xx )_xx = -rho A(x) g

The droop stop is a conditional rotational spring at the hinge (eq. 2.14-2.16)::

    U_DS = 1/2 K_beta (beta - beta_DS)^2   if beta <= beta_DS, else 0
    K_beta = stop_stiffness_factor * integral_e^L (x - e) m(x) g dx        [N m / rad]

A flap (upper) stop, when given, is the same spring acting for beta >= beta_FS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Blade", "PointMass", "SpanTable"]


def _finite(name: str, value) -> None:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        shown = arr.tolist() if arr.ndim else float(arr)
        raise ValueError(f"{name} must be finite, got {shown!r}")


@dataclass(frozen=True)
class SpanTable:
    """A piecewise-linear spanwise table ``value(x)``.

    Parameters
    ----------
    x : array (n,)
        Stations [m], non-decreasing, first 0 and last L.  A station may appear twice to make a step.
    y : array (n,)
        Values at the stations (units of the quantity).
    """

    x: np.ndarray
    y: np.ndarray

    def __call__(self, xq):
        """Evaluate at ``xq`` [m] (scalar or array).  At a step the outboard value is returned."""
        xq = np.asarray(xq, dtype=float)
        x, y = self.x, self.y
        # right-continuous piecewise linear: find interval [x[i], x[i+1]) with x[i] < x[i+1]
        i = np.searchsorted(x, xq, side="right") - 1
        i = np.clip(i, 0, len(x) - 2)
        # if the interval is degenerate (step), step forward to the next real interval
        x0, x1 = x[i], x[i + 1]
        degenerate = x1 <= x0
        i = np.where(degenerate, np.minimum(i + 1, len(x) - 2), i)
        x0, x1 = x[i], x[i + 1]
        t = np.where(x1 > x0, (xq - x0) / np.where(x1 > x0, x1 - x0, 1.0), 0.0)
        return y[i] + t * (y[i + 1] - y[i])

    @property
    def breakpoints(self) -> np.ndarray:
        """Distinct stations [m]: elements must not straddle them."""
        return np.unique(self.x)


@dataclass(frozen=True)
class PointMass:
    """A concentrated mass (for example the tip accelerometer) at station ``x`` [m], ``mass`` [kg]."""

    x: float
    mass: float


@dataclass(frozen=True)
class Blade:
    """Articulated blade description, all SI.

    Attributes
    ----------
    length : float
        L [m], root (x = 0, clamped) to tip.
    hinge_offset : float
        e [m], flap hinge station, 0 < e < L.
    stations : array (n,)
        Table stations [m], non-decreasing, from 0 to L (a repeated station makes a step).
    EI : array (n,)
        Flapwise bending stiffness at the stations [N m^2], > 0.
    mass_per_length : array (n,)
        rho A at the stations [kg/m], > 0.
    thickness : array (n,)
        Section thickness h used for surface strain eps = -(h/2) w'' [m], > 0.
    point_masses : tuple of PointMass
        Concentrated masses.
    droop_stop_angle : float
        beta_DS [rad].
    flap_stop_angle : float or None
        beta_FS [rad] (> beta_DS) or None for no flap stop.
    stop_stiffness_factor : float
        K_beta / (static weight moment about the hinge) [1/rad]; thesis value 1e6.
    gravity : float
        g [m/s^2].
    name : str
        Label.
    """

    length: float
    hinge_offset: float
    stations: np.ndarray
    EI: np.ndarray
    mass_per_length: np.ndarray
    thickness: np.ndarray
    point_masses: tuple = field(default_factory=tuple)
    droop_stop_angle: float = 0.0
    flap_stop_angle: float | None = None
    stop_stiffness_factor: float = 1.0e6
    gravity: float = 9.80665
    name: str = "blade"

    def __post_init__(self):
        # normalise arrays (frozen dataclass: use object.__setattr__)
        for f in ("stations", "EI", "mass_per_length", "thickness"):
            object.__setattr__(self, f, np.array(getattr(self, f), dtype=float, ndmin=1))
        object.__setattr__(self, "point_masses", tuple(self.point_masses))
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        for f in ("length", "hinge_offset", "stop_stiffness_factor", "gravity", "droop_stop_angle"):
            _finite(f, getattr(self, f))
        L = float(self.length)
        if not L > 0:
            raise ValueError(f"length must be > 0 m, got {self.length!r}")
        e = float(self.hinge_offset)
        if not 0 < e < L:
            raise ValueError(f"hinge_offset must lie inside the blade, 0 < e < L = {L:g} m, got {e!r}")
        if not self.stop_stiffness_factor > 0:
            raise ValueError(f"stop_stiffness_factor must be > 0, got {self.stop_stiffness_factor!r}")
        if not self.gravity >= 0:
            raise ValueError(f"gravity must be >= 0 m/s^2, got {self.gravity!r}")
        if not -math.pi / 2 < self.droop_stop_angle < math.pi / 2:
            raise ValueError(f"droop_stop_angle must be in (-pi/2, pi/2) rad, got {self.droop_stop_angle!r}")
        if self.flap_stop_angle is not None:
            _finite("flap_stop_angle", self.flap_stop_angle)
            if not self.droop_stop_angle < self.flap_stop_angle < math.pi / 2:
                raise ValueError(
                    f"flap_stop_angle must be in (droop_stop_angle = {self.droop_stop_angle:g}, pi/2) rad, "
                    f"got {self.flap_stop_angle!r}"
                )
        x = self.stations
        n = len(x)
        if n < 2:
            raise ValueError(f"stations needs at least 2 entries (0 and L), got {x.tolist()!r}")
        for f in ("stations", "EI", "mass_per_length", "thickness"):
            arr = getattr(self, f)
            if arr.ndim != 1 or len(arr) != n:
                raise ValueError(f"{f} must be a 1-D table of {n} values like stations, got shape {arr.shape}")
            _finite(f, arr)
        if abs(x[0]) > 1e-12 * L or abs(x[-1] - L) > 1e-12 * L:
            raise ValueError(f"stations must run from 0 to length = {L:g} m, got {float(x[0])!r} .. {float(x[-1])!r}")
        dx = np.diff(x)
        if np.any(dx < 0):
            k = int(np.argmax(dx < 0))
            raise ValueError(
                f"stations must be non-decreasing (monotonic), got {float(x[k])!r} followed by "
                f"{float(x[k + 1])!r} at index {k}"
            )
        if n >= 3 and np.any((dx[:-1] == 0) & (dx[1:] == 0)):
            raise ValueError(f"a station may repeat at most once (a step), got {x.tolist()!r}")
        if dx[0] == 0 or dx[-1] == 0:
            raise ValueError(f"a step may not sit at the root or the tip, got stations {x.tolist()!r}")
        for f, unit in (("EI", "N m^2"), ("mass_per_length", "kg/m"), ("thickness", "m")):
            arr = getattr(self, f)
            if np.any(arr <= 0):
                k = int(np.argmax(arr <= 0))
                raise ValueError(
                    f"{f} must be > 0 {unit} everywhere, got {float(arr[k])!r} at station {float(x[k])!r} m"
                )
        for pm in self.point_masses:
            if not isinstance(pm, PointMass):
                raise ValueError(f"point_masses must hold PointMass entries, got {pm!r}")
            _finite("point mass x", pm.x)
            _finite("point mass mass", pm.mass)
            if not 0 < pm.x <= L:
                raise ValueError(f"point mass station must be in (0, L = {L:g}] m, got {pm.x!r}")
            if not pm.mass >= 0:
                raise ValueError(f"point mass must be >= 0 kg, got {pm.mass!r}")

    # ------------------------------------------------------------------ tables
    @property
    def EI_table(self) -> SpanTable:
        return SpanTable(self.stations, self.EI)

    @property
    def mass_table(self) -> SpanTable:
        return SpanTable(self.stations, self.mass_per_length)

    @property
    def thickness_table(self) -> SpanTable:
        return SpanTable(self.stations, self.thickness)

    @property
    def EI0(self) -> float:
        """Root bending stiffness EI(0) [N m^2] (thesis's EI_0)."""
        return float(self.EI[0])

    @property
    def rhoA0(self) -> float:
        """Root mass per length m(0) [kg/m] (thesis's rho A_0)."""
        return float(self.mass_per_length[0])

    @property
    def froude_number(self) -> float:
        """Fr = rho A_0 g L^3 / EI_0 (eq. 3.9), dimensionless."""
        return self.rhoA0 * self.gravity * self.length**3 / self.EI0

    @property
    def breakpoints(self) -> np.ndarray:
        """Stations where the mesh must have a node [m]: root, hinge, tip, table stations, point masses."""
        pts = [0.0, self.hinge_offset, self.length, *self.stations, *(pm.x for pm in self.point_masses)]
        return np.unique(np.asarray(pts, dtype=float))

    def with_(self, **changes) -> Blade:
        """A copy with some fields replaced (validated again)."""
        from dataclasses import replace

        return replace(self, **changes)

    @classmethod
    def uniform(
        cls,
        length: float,
        EI: float,
        mass_per_length: float,
        thickness: float,
        hinge_offset: float | None = None,
        **kw,
    ) -> Blade:
        """A uniform blade (handy for analytic checks).  ``hinge_offset`` defaults to 5 % of L."""
        e = 0.05 * length if hinge_offset is None else hinge_offset
        return cls(
            length=length,
            hinge_offset=e,
            stations=[0.0, length],
            EI=[EI, EI],
            mass_per_length=[mass_per_length, mass_per_length],
            thickness=[thickness, thickness],
            **kw,
        )
