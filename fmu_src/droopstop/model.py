"""Assembled finite-element blade: M, K_hinged, K_cantilevered and loads (thesis eq. 2.22-2.28).

Discretised equations of motion (eq. 2.23, 2.25)::

    M w'' + C w' + K w = F - F_NL(w)
    K = K_h,  F = F_g                                    if beta >  beta_DS   (hinged)
    K = K_c = K_h + K_beta e e^T,  F = F_g + K_beta beta_DS e   if beta <= beta_DS   (on the stop)

where ``e`` is the hinge-angle vector (beta = e^T w, +1 on w'_a and -1 on w'_b, Fig. 2-3) and
K_beta = factor * int_e^L (x - e) m g dx (eq. 2.16).  The root (x = 0) is clamped.  Outputs::

    w_tip = w_b(N_el)                    (eq. 2.26)
    beta  = w'_a(i) - w'_b(i-1)          (eq. 2.27)
    eps(x) = -(h(x)/2) H''(x) w_i        (eq. 2.28)

Rotation about the shaft (x is measured from the rotation axis: the clamped root is on it) adds
the centrifugal tension T(x) = Omega^2 int_x^L m(xi) xi dxi (point masses included), whose
geometric stiffness int T w'^2 dx / 2 gives, in every condition::

    K(Omega) = K_cond + Omega^2 K_G,      K_G = int tau(x) H'^T H' dx,  tau = T / Omega^2

Gravity stays vertical (the shaft is vertical).

All matrices are dense numpy arrays over the free DOFs (a blade has at most a few hundred DOFs).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .blade import Blade
from .elements import ElementBasis, Quadrature, geometric_form, hermite, load_form, mass_form, stiffness_form
from .mesh import Constraints, Mesh, mesh_segments

__all__ = ["BladeModel", "Condition", "assemble_matrix", "assemble_vector"]

MIN_ELEMENTS = 4
#: shortest element allowed, as a fraction of the blade length (see BladeModel)
MIN_ELEMENT_FRACTION = 1e-3
STANDARD_GRAVITY = 9.80665  # m/s^2


class Condition:
    """Names of the boundary conditions at the hinge."""

    HINGED = "hinged"
    CANTILEVERED = "cantilevered"  # on the droop stop
    FLAP = "flap"  # on the flap stop (same stiffness as cantilevered, other preload)
    ALL = (HINGED, CANTILEVERED, FLAP)


def assemble_matrix(element_mats: np.ndarray, dofs: np.ndarray, n_dof: int) -> np.ndarray:
    """Sum element matrices (n_el, 4, 4) into a dense (n_dof, n_dof) matrix using the DOF map (n_el, 4)."""
    A = np.zeros((n_dof, n_dof))
    rows = np.repeat(dofs, 4, axis=1)
    cols = np.tile(dofs, (1, 4))
    np.add.at(A, (rows.ravel(), cols.ravel()), element_mats.reshape(len(dofs), 16).ravel())
    return A


def assemble_vector(element_vecs: np.ndarray, dofs: np.ndarray, n_dof: int) -> np.ndarray:
    """Sum element vectors (n_el, 4) into a (n_dof,) vector."""
    v = np.zeros(n_dof)
    np.add.at(v, dofs.ravel(), element_vecs.ravel())
    return v


class BladeModel:
    """Finite-element model of a :class:`~droopstop.blade.Blade`.

    Parameters
    ----------
    blade : Blade
    n_elements : int
        Total number of elements (root to tip), >= 4 and >= the number of segments between breakpoints.
    n_gauss : int
        Gauss points per element (6 integrates the nonlinear terms to order (w')^6 well).

    Attributes (all over the free DOFs, n = n_free)
    ----------
    M : (n, n) mass matrix [kg, kg m, kg m^2 blocks]
    K_h : (n, n) hinged stiffness (blade only)
    K_c : (n, n) cantilevered stiffness (blade + stop spring)
    F_g : (n,) gravity load [N, N m]
    e_beta : (n,) hinge-angle vector, beta = e_beta @ w
    K_beta : float stop spring stiffness [N m/rad]
    """

    def __init__(self, blade: Blade, n_elements: int = 24, n_gauss: int = 6):
        if not isinstance(blade, Blade):
            raise ValueError(f"blade must be a Blade, got {type(blade).__name__}")
        if int(n_elements) != n_elements or n_elements < MIN_ELEMENTS:
            raise ValueError(f"n_elements must be an integer >= {MIN_ELEMENTS}, got {n_elements!r}")
        if int(n_gauss) != n_gauss or not 2 <= n_gauss <= 20:
            raise ValueError(f"n_gauss must be an integer in [2, 20], got {n_gauss!r}")
        self.blade = blade
        nodes = mesh_segments(blade.breakpoints, int(n_elements))
        shortest = float(np.diff(nodes).min())
        if shortest < MIN_ELEMENT_FRACTION * blade.length:
            raise ValueError(
                f"the mesh has an element of {shortest:.3g} m, shorter than {MIN_ELEMENT_FRACTION:g} x the blade "
                f"length {blade.length:g} m (a hinge offset or table station that close to another node): the "
                f"generalised eigenproblem is then too ill-conditioned for its modes (measured at 1e-4 L: LAPACK's "
                f"divide-and-conquer driver returns a non-rigid 'rigid' mode and elastic modes 70 % off)"
            )
        hinge = int(np.argmin(np.abs(nodes - blade.hinge_offset)))
        self.mesh = Mesh(nodes, hinge_node=hinge)
        self.hinge_element = hinge  # first element outboard of the hinge
        m = self.mesh
        self.constraints = Constraints(m.n_dof, (m.w_dof(0), m.slope_dof(0)))
        self.basis = ElementBasis.build(nodes, Quadrature.gauss(int(n_gauss)))
        self.dofs = m.element_dofs
        b = self.basis
        self.EI_q = blade.EI_table(b.x)
        self.m_q = blade.mass_table(b.x)

        n_full = m.n_dof
        M_full = assemble_matrix(mass_form(self.m_q, b), self.dofs, n_full)
        K_full = assemble_matrix(stiffness_form(self.EI_q, b), self.dofs, n_full)
        Fg_full = assemble_vector(load_form(-self.m_q * blade.gravity, b), self.dofs, n_full)
        for pm in blade.point_masses:
            node = int(np.argmin(np.abs(nodes - pm.x)))
            M_full[m.w_dof(node), m.w_dof(node)] += pm.mass
            Fg_full[m.w_dof(node)] -= pm.mass * blade.gravity
        self.M_full, self.K_full, self.F_g_full = M_full, K_full, Fg_full

        c = self.constraints
        self.M = c.reduce_matrix(M_full)
        self.K_h = c.reduce_matrix(K_full)
        self.F_g = c.reduce_vector(Fg_full)
        e_full = np.zeros(n_full)
        e_full[m.slope_dof(hinge, "out")] = 1.0
        e_full[m.slope_dof(hinge, "in")] = -1.0
        self.e_beta = c.reduce_vector(e_full)
        self.K_beta = blade.stop_stiffness_factor * self.static_weight_moment
        self.K_c = self.K_h + self.K_beta * np.outer(self.e_beta, self.e_beta)
        #: modes per condition, computed once by :func:`droopstop.modal.modes` (the model is immutable)
        self.modes_cache: dict = {}

    # ------------------------------------------------------------------ rotation
    def tension_per_omega2(self, x) -> np.ndarray:
        """Centrifugal tension per unit Omega^2, tau(x) = int_x^L m(xi) xi dxi + sum of m_p x_p
        outboard of x [kg m], at stations ``x`` [m] (any shape).  Integrated element by element
        with the model's Gauss rule (exact for the piecewise-linear mass tables)."""
        x = np.asarray(x, dtype=float)
        nodes = self.mesh.nodes
        quad = Quadrature.gauss(self.basis.x.shape[1])
        mt = self.blade.mass_table

        def integral(a, b):
            # int_a^b m(xi) xi dxi with the Gauss rule mapped on [a, b] (broadcast over a, b)
            xs = a[..., None] + (b - a)[..., None] * quad.xi
            return np.sum(mt(xs) * xs * quad.weights, axis=-1) * (b - a)

        full = integral(nodes[:-1], nodes[1:])  # per element
        outboard = np.concatenate([np.cumsum(full[::-1])[::-1], [0.0]])  # from node k to the tip
        k = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
        tau = integral(x, nodes[k + 1]) + outboard[k + 1]
        for pm in self.blade.point_masses:
            tau = tau + np.where(pm.x > x, pm.mass * pm.x, 0.0)
        return tau

    @cached_property
    def K_G(self) -> np.ndarray:
        """Geometric (centrifugal) stiffness per unit Omega^2, int tau H'^T H' dx (n, n) [kg m^2]."""
        g = geometric_form(self.tension_per_omega2(self.basis.x), self.basis)
        return self.constraints.reduce_matrix(assemble_matrix(g, self.dofs, self.mesh.n_dof))

    def K_rot(self, condition: str, omega: float) -> np.ndarray:
        """Stiffness of ``condition`` at rotor speed ``omega`` [rad/s]: K + omega^2 K_G (n, n)."""
        K = self.K(condition)
        return K if omega == 0 else K + omega * omega * self.K_G

    def centrifugal_energy(self, w: np.ndarray, omega: float) -> np.ndarray:
        """Centrifugal potential 1/2 Omega^2 w^T K_G w [J] (the work of the tension), ``w`` (..., n)."""
        w = np.asarray(w)
        return 0.5 * omega * omega * np.einsum("...i,ij,...j->...", w, self.K_G, w)

    # ------------------------------------------------------------------ sizes and masses
    @property
    def n_dof(self) -> int:
        """Number of free DOFs."""
        return len(self.M)

    @cached_property
    def total_mass(self) -> float:
        """Blade mass root to tip including point masses [kg] (quadrature of m(x))."""
        return float(np.sum(self.m_q * self.basis.dx) + sum(pm.mass for pm in self.blade.point_masses))

    @cached_property
    def static_weight_moment(self) -> float:
        """Weight moment of the outboard blade about the hinge, int_e^L (x-e) m g dx [N m] (eq. 2.16).

        With gravity switched off (g = 0, e.g. a pure point-load study) standard gravity is used, so
        the stop keeps the stiffness it has on the ground instead of vanishing.
        """
        b, e = self.basis, self.blade.hinge_offset
        g = self.blade.gravity if self.blade.gravity > 0 else STANDARD_GRAVITY
        out = b.x > e
        s = np.sum(np.where(out, (b.x - e) * self.m_q * b.dx, 0.0)) * g
        s += sum(pm.mass * g * (pm.x - e) for pm in self.blade.point_masses if pm.x > e)
        return float(s)

    # ------------------------------------------------------------------ conditions
    def stop_angle(self, condition: str) -> float:
        """Stop angle that preloads the spring in ``condition`` [rad] (0 for hinged)."""
        if condition == Condition.HINGED:
            return 0.0
        if condition == Condition.CANTILEVERED:
            return self.blade.droop_stop_angle
        if condition == Condition.FLAP:
            if self.blade.flap_stop_angle is None:
                raise ValueError("condition 'flap' needs a blade with flap_stop_angle set")
            return self.blade.flap_stop_angle
        raise ValueError(f"condition must be one of {Condition.ALL}, got {condition!r}")

    def K(self, condition: str) -> np.ndarray:
        """Stiffness matrix of ``condition`` (n, n)."""
        self.stop_angle(condition)  # validates
        return self.K_h if condition == Condition.HINGED else self.K_c

    def stop_load(self, stop_angle: float) -> np.ndarray:
        """Motion-independent stop-spring load K_beta beta_stop e (Fig. 2-3), shape (n,)."""
        return self.K_beta * float(stop_angle) * self.e_beta

    def F(self, condition: str, gravity_factor: float = 1.0) -> np.ndarray:
        """Load vector of ``condition``: gravity times ``gravity_factor`` plus the stop preload, (n,)."""
        F = gravity_factor * self.F_g
        if condition != Condition.HINGED:
            F = F + self.stop_load(self.stop_angle(condition))
        return F

    # ------------------------------------------------------------------ output operators
    @cached_property
    def tip_row(self) -> np.ndarray:
        """Row vector r with w_tip = r @ w, shape (n,)."""
        full = np.zeros(self.mesh.n_dof)
        full[self.mesh.w_dof(self.mesh.n_nodes - 1)] = 1.0
        return self.constraints.reduce_vector(full)

    def _shape_row(self, x: float, derivative: int) -> np.ndarray:
        """Row vector r with d^k w / dx^k (x) = r @ w (k = ``derivative``: 0, 1 or 2), shape (n,),
        from the Hermite shape functions of the element that starts at or before x."""
        return self.shape_rows([x], derivative)[0]

    def shape_rows(self, xs, derivative: int) -> np.ndarray:
        """:meth:`_shape_row` of several stations ``xs`` [m] at once, shape (len(xs), n): each row the
        same numbers as the station's alone (the shape functions are elementwise)."""
        located = [self.mesh.locate(x) for x in np.atleast_1d(xs).tolist()]
        k = np.array([p[0] for p in located], dtype=int)
        xi = np.array([p[1] for p in located])
        shapes = hermite(xi, self.mesh.lengths[k])[derivative]
        full = np.zeros((len(k), self.mesh.n_dof))
        full[np.arange(len(k))[:, None], self.dofs[k]] = shapes
        # stored by rows, as a stack of the rows is (the fancy index hands back columns; a product's
        # BLAS kernel, and so its last bits, depends on the layout)
        return np.ascontiguousarray(self.constraints.reduce_vector(full))

    def displacement_row(self, x: float) -> np.ndarray:
        """Row vector r with w(x) = r @ w, shape (n,)."""
        return self._shape_row(x, 0)

    def point_load(self, x: float, P: float) -> np.ndarray:
        """Consistent nodal load of a vertical point force ``P`` [N] (up positive) at station ``x`` [m]."""
        return float(P) * self.displacement_row(x)

    def slope_row(self, x: float) -> np.ndarray:
        """Row vector r with w'(x) = r @ w, shape (n,) (outboard of the hinge at x = e)."""
        return self._shape_row(x, 1)

    def curvature_row(self, x: float) -> np.ndarray:
        """Row vector r with w''(x) = r @ w [1/m], evaluated in the element that starts at or before x."""
        return self._shape_row(x, 2)

    def strain_row(self, x: float) -> np.ndarray:
        """Row vector r with upper-surface strain eps(x) = -(h/2) w''(x) = r @ w (eq. 2.28)."""
        return self.strain_rows([x])[0]

    def strain_rows(self, stations) -> np.ndarray:
        """Stacked strain rows (:meth:`strain_row`) for several stations [m], shape (n_s, n)."""
        xs = np.atleast_1d(stations)
        h = np.array([float(self.blade.thickness_table(x)) for x in xs.tolist()])
        return (-0.5 * h)[:, None] * self.shape_rows(xs, 2)

    def hinge_angle(self, w: np.ndarray) -> np.ndarray:
        """beta = w'_a - w'_b [rad] for state(s) ``w`` of shape (..., n)."""
        return np.asarray(w) @ self.e_beta

    def rigid_rotation(self, beta: float) -> np.ndarray:
        """Displacement of a rigid rotation ``beta`` of the outboard blade about the hinge (linearised)."""
        m = self.mesh
        full = np.zeros(m.n_dof)
        e = self.blade.hinge_offset
        for node in range(m.hinge_node, m.n_nodes):
            full[m.w_dof(node)] = (m.nodes[node] - e) * beta
            full[m.slope_dof(node, "out")] = beta
        return self.constraints.reduce_vector(full)

    # ------------------------------------------------------------------ energies
    def strain_energy(self, w: np.ndarray) -> np.ndarray:
        """Blade (linear) elastic strain energy 1/2 w^T K_h w [J]; ``w`` (..., n)."""
        w = np.asarray(w)
        return 0.5 * np.einsum("...i,ij,...j->...", w, self.K_h, w)

    def kinetic_energy(self, v: np.ndarray) -> np.ndarray:
        """1/2 v^T M v [J]; ``v`` (..., n)."""
        v = np.asarray(v)
        return 0.5 * np.einsum("...i,ij,...j->...", v, self.M, v)

    def gravity_energy(self, w: np.ndarray, gravity_factor: float = 1.0) -> np.ndarray:
        """Gravitational potential energy -F_g^T w [J], zero in the undeformed horizontal blade."""
        return -gravity_factor * (np.asarray(w) @ self.F_g)

    def describe(self) -> str:
        b = self.blade
        return (
            f"{b.name}: L = {b.length:.4f} m, e = {b.hinge_offset:.4f} m, {self.mesh.n_elements} elements, "
            f"{self.n_dof} DOFs, mass {self.total_mass:.4f} kg, K_beta = {self.K_beta:.4g} N m/rad"
        )
