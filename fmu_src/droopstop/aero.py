"""Quasi-steady blade-element aerodynamics of one rotating blade in a ship airwake.

Frames and signs (rotor seen from above, turning counter-clockwise)::

                y  (psi = 90 deg: the advancing side in a headwind)
                ^
                |        e_t = (-sin psi, cos psi)   direction of the blade's motion
                |   blade
                |  /   e_r = (cos psi, sin psi)
                | / psi
     -----------+-----------> x  (psi = 0: aft, over the tail or the fuselage tunnel)
                |
       z up, out of the page; w, w' and the flap velocity are up-positive

The wind over the deck V = (V_x, V_y) = (``wind.u``, ``wind.v``) is the air velocity in the hub
frame (a headwind, air moving aft, is V_x > 0); the airwake adds a vertical velocity V_z(r) at
each station (up-positive).  Velocities of the air relative to the blade section at radius r:

    U_T = Omega r - V . e_t = Omega r + V_x sin psi - V_y cos psi     (leading edge to trailing edge)
    U_R = V . e_r          = V_x cos psi + V_y sin psi                (outward)
    U_P = V_z(r) - w_t(r) - U_R w'(r)                                 (up)

    phi = atan2(U_P, U_T),   alpha = theta + phi,   U^2 = U_T^2 + U_P^2
    theta = theta_0 + theta_1c cos psi + theta_1s sin psi + theta_tw (r / R - 0.75)

Lift L' = 1/2 rho U^2 c C_L(alpha) is normal to the relative velocity, drag D' = 1/2 rho U^2 c
C_D(alpha) along it; their component normal to the blade (flapwise, up) is

    F_z' = L' cos phi + D' sin phi        [N/m]

U_T < 0 is reverse flow: phi is then beyond +-90 deg and so is alpha, where the polar
(:class:`Airfoil`) behaves as an airfoil met from its trailing edge.  With Omega = 0 and wind the
loads stay finite and physical (a blade moving up in still air, U_T = 0, feels the flat-plate drag
opposing its motion).  The radial component carries no 2-D lift; induced inflow is neglected (at
low rotor speed the wake is blown away by the wind over the deck); unsteady and dynamic-stall
effects are neglected (quasi-steady).

Discretisation: N strips of equal width between the hinge and the tip, each lumped at its mid
station r_k; the strip force F_z'(r_k) dr is applied there as a consistent nodal load
(the shape functions at r_k), f = S^T (F_z' dr), with S the (N, n) displacement rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import BladeModel

__all__ = ["Airfoil", "BladeAero", "NACA0012_LIKE"]

DEG = math.pi / 180


@dataclass(frozen=True)
class Airfoil:
    """A symmetric section's quasi-steady polar over the whole circle, alpha in (-180, 180] deg.

    * attached flow, near alpha = 0 and (reverse flow) near +-180 deg:
      C_L = a sin(alpha) cos(alpha), C_D = c_d0 + k sin(alpha)^2 (slope a at both);
    * separated flow: a flat plate, normal force C_N = c_N sin(alpha), so C_L = c_N sin cos,
      C_D = c_d0 + c_N sin^2;
    * blended smoothly (C^1) in |sin alpha| between sin(alpha_s) and sin(alpha_s + width).

    C_L is odd and C_D even in alpha, both pi-periodic and finite everywhere.
    """

    lift_slope: float = 5.73  # a [1/rad]
    cd0: float = 0.008
    drag_rise: float = 1.0  # k
    stall_angle: float = 12.0 * DEG  # alpha_s [rad]
    stall_width: float = 8.0 * DEG  # [rad]
    plate_normal: float = 2.0  # c_N of a flat plate (Hoerner: about 1.98 at 90 deg)

    def __post_init__(self):
        for name in ("lift_slope", "drag_rise", "stall_width", "plate_normal"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"airfoil {name} = {v!r} must be finite and > 0")
        if not (math.isfinite(self.cd0) and self.cd0 >= 0):
            raise ValueError(f"airfoil cd0 = {self.cd0!r} must be finite and >= 0")
        if not 0 < self.stall_angle < self.stall_angle + self.stall_width < math.pi / 2:
            raise ValueError(
                f"airfoil stall angle {self.stall_angle!r} rad and width {self.stall_width!r} rad must satisfy "
                f"0 < stall < stall + width < pi/2"
            )

    @property
    def sin_stall(self) -> float:
        """sin of the stall angle: below it the flow is attached (no blending)."""
        return math.sin(self.stall_angle)

    def separation(self, s_abs):
        """Blend weight of separated flow (0 attached, 1 separated) for |sin alpha|."""
        lo, hi = self.sin_stall, math.sin(self.stall_angle + self.stall_width)
        u = np.clip((s_abs - lo) / (hi - lo), 0.0, 1.0)
        return u * u * (3.0 - 2.0 * u)

    def polar(self, s, c):
        """(C_L, C_D) from s = sin(alpha) and c = cos(alpha) (arrays or scalars): the one place the
        polar is written.  Where no |s| exceeds sin(alpha_s) the flow is attached everywhere and
        the blend is skipped (the same numbers: the blend weight is then exactly 0)."""
        sc, ss = s * c, s * s
        if float(np.max(np.abs(s))) <= self.sin_stall:
            return self.lift_slope * sc, self.cd0 + self.drag_rise * ss
        sep = self.separation(np.abs(s))
        cl = ((1.0 - sep) * self.lift_slope + sep * self.plate_normal) * sc
        cd = self.cd0 + ((1.0 - sep) * self.drag_rise + sep * self.plate_normal) * ss
        return cl, cd

    def coefficients(self, alpha):
        """(C_L, C_D) at ``alpha`` [rad] (array or scalar)."""
        return self.polar(np.sin(alpha), np.cos(alpha))


#: NACA 0012-like section: lift slope 5.73 /rad, stall near 12 deg (a documented default, not from
#: the thesis)
NACA0012_LIKE = Airfoil()


class BladeAero:
    """Blade-element loads of one blade of ``model`` (module docstring).

    Parameters
    ----------
    model : BladeModel
    n_stations : int, strips between the hinge and the tip
    chord : c [m];  rho : air density [kg/m^3];  airfoil : Airfoil
    twist : linear twist theta_tw [rad] (tip minus root, over the radius R = L)

    Attributes: ``radii`` (N,) [m] and ``widths`` (N,) [m] of the strips; ``S`` (N, n) and ``S1``
    (N, n) the displacement and slope rows at the stations.
    """

    def __init__(
        self,
        model: BladeModel,
        n_stations: int = 15,
        chord: float = 0.05,
        rho: float = 1.225,
        airfoil: Airfoil = NACA0012_LIKE,
        twist: float = 0.0,
    ):
        if isinstance(n_stations, bool) or int(n_stations) != n_stations or not 1 <= n_stations <= 200:
            raise ValueError(f"n_stations = {n_stations!r} must be an integer in [1, 200]")
        for name, v in (("chord", chord), ("rho", rho)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r} must be finite and > 0")
        if not (math.isfinite(twist) and abs(twist) < math.pi / 2):
            raise ValueError(f"twist = {twist!r} rad must be finite and within (-pi/2, pi/2)")
        self.model = model
        blade = model.blade
        e, L = blade.hinge_offset, blade.length
        n = int(n_stations)
        self.widths = np.full(n, (L - e) / n)
        self.radii = e + (np.arange(n) + 0.5) * self.widths
        self.chord, self.rho, self.airfoil, self.twist = float(chord), float(rho), airfoil, float(twist)
        self.S = model.shape_rows(self.radii, 0)  # (displacement_row of each station)
        self.S1 = model.shape_rows(self.radii, 1)  # (slope_row of each)
        self.ST_dr = np.ascontiguousarray(self.S.T * self.widths)  # f = ST_dr @ F_z'
        self.q_factor = 0.5 * self.rho * self.chord
        self.twist_shape = self.twist * (self.radii / L - 0.75)

    @property
    def n_stations(self) -> int:
        return len(self.radii)

    def section_loads(self, w, v, omega, psi, pitch=(0.0, 0.0, 0.0), wind=(0.0, 0.0), vz=0.0) -> dict:
        """Everything at the stations (arrays (N,)): U_T, U_R, U_P [m/s], phi, alpha [rad], C_L, C_D
        and F_z' [N/m] for the physical state (w, v) (n,), rotor speed ``omega`` [rad/s], azimuth
        ``psi`` [rad], pitch (theta_0, theta_1c, theta_1s) [rad], wind (V_x, V_y) [m/s] and the
        airwake's vertical velocity ``vz`` at the stations (scalar or (N,)) [m/s]."""
        cps, sps = math.cos(psi), math.sin(psi)
        vx, vy = wind
        ut = omega * self.radii + (vx * sps - vy * cps)
        ur = vx * cps + vy * sps
        up = vz - self.S @ v - ur * (self.S1 @ w)
        theta = pitch[0] + pitch[1] * cps + pitch[2] * sps + self.twist_shape
        phi = np.arctan2(up, ut)
        alpha = theta + phi
        cl, cd = self.airfoil.coefficients(alpha)
        q = self.q_factor * (ut * ut + up * up)
        # L cos(phi) + D sin(phi) with cos(phi) = U_T / U, sin(phi) = U_P / U: U q c_l U_T / U^2 ...
        u = np.sqrt(ut * ut + up * up)
        fz = self.q_factor * u * (cl * ut + cd * up)
        return {
            "ut": ut,
            "ur": np.full_like(ut, ur),
            "up": up,
            "phi": phi,
            "alpha": alpha,
            "cl": cl,
            "cd": cd,
            "q": q,
            "fz": fz,
        }

    def load(self, w, v, omega, psi, pitch=(0.0, 0.0, 0.0), wind=(0.0, 0.0), vz=0.0) -> np.ndarray:
        """Consistent nodal load (n,) [N, N m] of the aerodynamic forces (arguments as
        :meth:`section_loads`, same result to round-off).  Written for speed (it runs once per
        communication step): alpha = theta + phi through the angle-addition formulas with
        cos(phi) = U_T / U and sin(phi) = U_P / U, and the attached-flow polar alone when no station
        is near stall (:meth:`Airfoil.polar`)."""
        cps, sps = math.cos(psi), math.sin(psi)
        vx, vy = wind
        ut = omega * self.radii + (vx * sps - vy * cps)
        ur = vx * cps + vy * sps
        up = vz - self.S @ v
        if ur != 0.0:
            up -= ur * (self.S1 @ w)
        u2 = ut * ut + up * up
        u = np.sqrt(u2)
        inv = 1.0 / np.where(u > 0.0, u, 1.0)
        cphi, sphi = ut * inv, up * inv  # 0 where the air is still relative to the section
        theta0 = pitch[0] + pitch[1] * cps + pitch[2] * sps
        if self.twist == 0.0:
            st, ct = math.sin(theta0), math.cos(theta0)
        else:
            th = theta0 + self.twist_shape
            st, ct = np.sin(th), np.cos(th)
        sa = st * cphi + ct * sphi
        ca = ct * cphi - st * sphi
        cl, cd = self.airfoil.polar(sa, ca)
        # F_z' = 1/2 rho c U^2 (C_L cos(phi) + C_D sin(phi))
        return self.ST_dr @ (self.q_factor * u2 * (cl * cphi + cd * sphi))
