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
    swap_on:    one Craig-Bampton basis V for both mode sets, the stop rigid (below)
    swap_on_thesis: the thesis's swap-on.  FREE: x = q_h; on a stop x = q_c (cantilevered modes, eq.
                2.39) about the rigid rotation o_s to the stop angle (for beta_stop = 0, the model blade,
                exactly eq. 2.40-2.44), with the amplitudes re-projected at a switch::

                    q_c = Phi_c^T M (Phi_h q_h - o_c),   q_c' = Phi_c^T M Phi_h q_h'      (eq. 2.42)
                    q_h = Phi_h^T M (Phi_c q_c + o_c),   q_h' = Phi_h^T M Phi_c q_c'      (eq. 2.44)

                and the release decided by the penalty spring's stretch.  After a release the truncated
                projection can leave the hinged state a hair inside the stop: its contact event uses the
                'inside the stop' rule (:mod:`droopstop.events`).  With few cantilevered modes the
                projected contact state can start with a small tensile stop moment that decays within a
                millisecond.
    swap_on_incorrect: as swap_on_thesis, but the amplitudes are copied unchanged at a switch (Fig. 2-4
                top).  THE WRONG METHOD, kept only to reproduce the thesis's section 4.2 artefacts.
    exact, exact_thesis: the swap_on (swap_on_thesis) phases integrated in closed form between events
                (:class:`~droopstop.solvers.exact.ExactModalSolver`); no rotation, no held loads.

swap_on
-------
Why not the thesis's algorithm: on the stop its n cantilevered modes carry almost none of the hinge
rotation whose stretch of the penalty spring measures the stop moment, so the release is decided on
a quantity the truncated basis does not represent (with 4 modes the model blade's 4.0 deg drop never
leaves the stop after its first contact, and a quasi-static lift-off comes 1 % early and chatters).
The formulation (Craig & Bampton 1968 for the basis, Dickens, Nakagawa & Wittbrodt 1997 and Wilson,
Yuan & Dickens 1982 for the augmentation)::

    V = span{ r, Phi_c (n cantilevered modes), psi_1..psi_k },   M-orthonormal (columns of V)
        r      the hinge's constraint mode: the rigid rotation for a unit hinge angle
        psi_1  = K_c^-1 M r, psi_j = K_c^-1 M psi_(j-1): load-dependent Ritz vectors of the inertia
               load of the arrested rotation (k = ``augmentation`` = 3)
    free set:    x = q_f, w = T_f q_f, the Ritz modes of (V^T K_h V, I): n + 1 + k modes
    locked set:  x = q_s, w = o_s + T_s q_s, T_s the Ritz modes of V with the hinge locked, c . q = 0,
                 c = V^T e: the stop is rigid (the K_beta -> infinity limit of the penalty spring)
    stop moment: lambda = u . (K(Omega) w - F_g - F),  u = V c / (c . c)
                 (the multiplier of the constraint in V: it equals the force summation about the hinge,
                 r^T (M w'' + C w' + K(Omega) w - F_g - F), since r is in V)
    release:     when lambda falls through zero on the droop stop (rises through zero on the flap stop)
    switches:    release q_f = T_f^T M (o_s + T_s q_s): exact, the locked set lies in the free set;
                 contact  q_s = T_s^T M (T_f q_f - o_s), velocity likewise: the M-orthogonal projection
                 on the locked hinge, a plastic impact of the hinge (energy is only lost)
    damping:     a Ritz mode is a mode of the full model when their mass-weighted MAC is >= 0.9 and takes
                 its measured ratio; the others (the free set's image of the augmentation) the
                 proportional model's coefficient, as the unmeasured high modes of physical space

A contact is located at a penetration of CONTACT_MARGIN (1e-12 rad) and uses no 'inside the stop'
rule: a blade just released sits at the stop angle to round-off, with zero hinge rate and
acceleration, and must not touch the stop again at once.  The time step rule (eq. 4.8) takes the
highest mode of the locked set (the augmentation's, 339 Hz for the model blade with n = 4); the free
set's highest mode (its image of the augmentation, 2845 Hz) is left unresolved, which changes the drop
peaks by less than 1 % (measured at a quarter of the step).

Measured with n = 4 against physical space (benchmarks/bench_swap_on.py, RESULTS.md; drops of the
model blade 2.6-9.7 deg, converged physical space at 2e-5 s): the main rebound within 0.07 deg (the
thesis's algorithm: up to 1.07 deg off), the peak tip within 0.2 %, strains within 5 %; a stiff rigid
blade lifts off 0.012 % from the formula with one release (thesis's: +1.0 %); the H-46's still-air
lift-off at the time of physical space, one release; a 10 s H-46 engagement's tip within 0.0013 of
its range (thesis's: 0.40).  The candidates measured there (all with 4 cantilevered modes):

* the thesis's release with the stop moment from force summation (the static correction of the
  truncated modes): the quasi-static lift-off is right (0.012 %) but chatters (10 events), and the
  impacts are not (4.0 deg: 1.07 deg low), whose chatter is carried by the cantilevered modes above
  the fourth (160 Hz, 1.8 % of the hinge's inertia);
* a Craig-Bampton stop basis, the cantilevered modes and the hinge's constraint mode, with the
  penalty spring: its stiff mode is unresolved at the rule step and the projection at contact
  creates energy (8e3 J);
* the shared basis with the rigid stop: one clean lift-off already without augmentation, the
  impacts with one augmentation vector (main rebound within 0.07 deg, strains 6.9 %), and with
  three (chosen) the strains within 5 %, so within the thesis's tolerances, whose published strains
  are 10-12 % below the converged ones (with one, the 0.4 L gauge at 2.6 deg is 17.8 % above its
  published value, the tolerance 15 %).

It costs 2-3 times the thesis's algorithm with the same n (more coordinates, a smaller rule step).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh, null_space

from .events import GapEvent
from .model import Condition
from .phase import CONDITION_OF, DROOP, FREE, Phase
from .solvers.exact import ExactModalSolver
from .solvers.newmark import NewmarkSolver

__all__ = [
    "Method",
    "METHODS",
    "register",
    "get_method",
    "Physical",
    "SwapOff",
    "SwapOn",
    "SwapOnThesis",
    "SwapOnIncorrect",
    "Exact",
    "ExactThesis",
    "CONTACT_MARGIN",
]

EPS = float(np.finfo(float).eps)
#: penetration [rad] at which swap_on locates a contact (module docstring): far below anything
#: physical (the penalty spring's static compression is 1e-6 rad) and far above round-off (1e-17)
CONTACT_MARGIN = 1e-12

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


#: a mode of a reduced basis is taken for a mode of the full model when their mass-weighted MAC
#: (phi_i^T M phi_j)^2 of the two mass-normalised shapes is at least this
MATCH_MAC = 0.9


def _match(T, Phi, M) -> np.ndarray:
    """For each column of T (n, k), the index of the column of Phi (n, p) it is a mode of (the
    largest mass-weighted MAC, if >= MATCH_MAC), else -1 (k,)."""
    mac = (T.T @ (M @ Phi)) ** 2
    best = np.argmax(mac, axis=1)
    return np.where(mac[np.arange(len(best)), best] >= MATCH_MAC, best, -1)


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
    #: takes a non-zero rotor speed and held (aerodynamic) loads
    rotation = True
    aerodynamics = True
    #: the external loads it takes (ExternalLoad specs: a callable f(t), a table (times, values))
    loads = ("callable", "table")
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
    def phase_uses_speed(self, status: int) -> bool:
        """:meth:`phase` of ``status`` depends on the configuration's rotor speed (else the system
        builds it once per status and extended stops, and adds the centrifugal terms per speed)."""
        return False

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
    def keeps_state(self, src: int, dst: int) -> bool:
        """The switch from ``src`` to ``dst`` keeps the physical state (displacement and velocity)
        exactly, up to round-off (see :meth:`~droopstop.dynamics.ImpactSystem.switch`)."""
        return False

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


class SwapOnThesis(Method):
    name = "swap_on_thesis"
    description = (
        "the thesis's swap-on: hinged modes in flight, cantilevered modes on a stop (penalty spring), amplitudes "
        "re-projected at a switch (eq. 2.42, 2.44)"
    )
    default_modes = 4
    energy_guard = True
    preference = 9  # kept to reproduce the thesis; swap_on is the accurate method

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


class SwapOnIncorrect(SwapOnThesis):
    name = "swap_on_incorrect"
    description = "THE WRONG historical swap: amplitudes copied unchanged at a switch (thesis Fig. 2-4 top)"
    energy_guard = False
    preference = 9

    def transfer(self, system, src, dst, x, v):
        # the historical error: keep the numbers, change the shapes (thesis Fig. 2-4 top)
        return x.copy(), v.copy()


class SwapOn(Method):
    """The swap-on of this tool: both mode sets from one Craig-Bampton basis, a rigid stop whose moment
    comes from the equations of motion (module docstring, 'swap_on')."""

    name = "swap_on"
    description = (
        "modal: the hinged and cantilevered mode sets of one Craig-Bampton basis (cantilevered modes, the hinge's "
        "rigid rotation, a modal-truncation-augmentation vector), a rigid stop, its moment from equilibrium"
    )
    default_modes = 4
    energy_guard = True
    preference = 0
    augmentation = 3

    def basis(self, system) -> dict:
        """The shared basis and its two mode sets, built once per system (module docstring).

        Returns {'V': (n, m) M-orthonormal basis, 'c': V^T e (m,), 'Tf', 'omega_f': the m free modes
        (n, m) and their frequencies [rad/s], 'Ts', 'omega_s': the m - 1 modes with the hinge locked,
        'u': V c / c.c (n,), the stop moment's weights (lambda = u . (K w - F))}."""
        got = system.method_cache.get("craig_bampton")
        if got is not None:
            return got
        # (a function of the model, the mode count and the augmentation alone: kept with the model's
        # modes, so that a drop or run built on a built model does not make it again, 1 ms)
        mkey = ("craig_bampton", type(self).__name__, system.n_modes, self.augmentation)
        got = system.model.modes_cache.get(mkey)
        if got is not None:
            system.method_cache["craig_bampton"] = got
            return got
        m = system.model
        M = m.M
        r = m.rigid_rotation(1.0)
        vectors = [r, *system.full_cant.phi[:, : system.n_modes].T]
        cols: list = []

        def add(a):
            # M-Gram-Schmidt, twice; a vector whose new part is below 1e-8 of it adds nothing
            u = a.copy()
            for _ in range(2):
                for q in cols:
                    u = u - q * float(q @ (M @ u))
            nu, na = math.sqrt(float(u @ (M @ u))), math.sqrt(float(a @ (M @ a)))
            if nu > 1e-8 * na:
                cols.append(u / nu)
                return True
            return False

        for a in vectors:
            add(a)
        # the modal-truncation-augmentation vectors: the static response of the blade on the stop to
        # the inertia load of its arrested rigid rotation (Dickens, Nakagawa & Wittbrodt 1997), then
        # (augmentation > 1) to the inertia load of the previous vector (a block Krylov sequence)
        load = M @ r
        for _ in range(self.augmentation):
            if not add(np.linalg.solve(m.K_c, load)):
                break
            load = M @ cols[-1]
        V = np.column_stack(cols)
        KV = V.T @ m.K_h @ V
        KV = 0.5 * (KV + KV.T)
        c = V.T @ m.e_beta
        lam_f, Qf = eigh(KV)
        # the hinged rigid-body eigenvalue is exactly zero (eigh gives it to within its round-off)
        if lam_f[0] <= lam_f.size * EPS * lam_f[-1]:
            lam_f[0] = 0.0
        N = null_space(c[None, :])  # the coordinates of V with the hinge locked: c . q = 0
        lam_s, Qs = eigh(N.T @ KV @ N)
        Tf, Ts = V @ Qf, V @ (N @ Qs)
        for T in (Tf, Ts):  # deterministic signs: tip displacement positive (else the largest entry)
            ref = T.T @ m.tip_row
            big = T[np.argmax(np.abs(T), axis=0), np.arange(T.shape[1])]
            T *= np.where(np.abs(ref) > 1e-12 * np.abs(T).max(axis=0), np.sign(ref), np.sign(big))
        got = {
            "V": V,
            "c": c,
            "Tf": Tf,
            "omega_f": np.sqrt(np.maximum(lam_f, 0.0)),
            "index_f": _match(Tf, system.full_hinged.phi, M),
            "Ts": Ts,
            "omega_s": np.sqrt(np.maximum(lam_s, 0.0)),
            "index_s": _match(Ts, system.full_cant.phi, M),
            "u": V @ c / float(c @ c),
        }
        system.method_cache["craig_bampton"] = system.model.modes_cache[mkey] = got
        return got

    def phase_uses_speed(self, status):
        return status != FREE  # on a stop, the stop moment's row u . K(Omega)

    def phase(self, system, status, config):
        m = system.model
        if status == FREE:
            B = self.basis(system)
            T, om = B["Tf"], B["omega_f"]
            c = system.damping.modal_coefficients(Condition.HINGED, om, B["index_f"])
            zero = np.zeros(m.n_dof)
            # contacts are exact switches: no 'inside the stop' rule; a contact is located at a
            # penetration of CONTACT_MARGIN, so that a blade just released (beta = beta_stop to
            # round-off, rate and acceleration zero) does not touch the stop again at once
            events = system._events(status, T, zero, config, margin=CONTACT_MARGIN, inside=False)
            return Phase(FREE, np.eye(len(om)), np.diag(c), np.diag(om**2), T.T @ m.F_g, T, zero, events, True,
                         None, omega=om, c_diag=c)  # fmt: skip
        stop = system._stop_angle(status)
        key = ("swap_on_stop", status)
        got = system.method_cache.get(key)
        if got is None:
            B = self.basis(system)
            T, om = B["Ts"], B["omega_s"]
            o = m.rigid_rotation(stop)
            c = system.damping.modal_coefficients(CONDITION_OF[status], om, B["index_s"])
            # no stop spring on the locked hinge: K = T^T K_h T = diag(omega_s^2), f = T^T (F_g - K_h o)
            f = T.T @ (m.F_g - m.K_h @ o)
            # the matrices too, so that every speed's phase shares them (the damping roots of C,
            # an eigendecomposition, are then computed once per status; droopstop.kernel)
            got = system.method_cache[key] = (T, om, o, c, f, B["u"], np.eye(len(om)), np.diag(c), np.diag(om**2))
        T, om, o, c, f, u, M, C, K0 = got
        # the stop moment on the blade (positive nose-up), lambda = u . (K(Omega) w - F_g - F):
        # w = o + T x, F the physical load held over the step
        K = m.K_h if config.omega == 0 else m.K_h + config.omega * config.omega * m.K_G
        row, off = (u @ K) @ T, float(u @ (K @ o - m.F_g))
        reaction = (row, off, -u)
        # release when the stop would have to pull: the droop stop's moment falls through zero, the
        # flap stop's rises through zero (g in radians of an equivalent spring K_beta)
        sign = 1.0 if status == DROOP else -1.0
        kb = m.K_beta
        ev = GapEvent(-sign * row / kb, -sign * off / kb, False, FREE, "release",
                      "droop" if status == DROOP else "flap", inside=False, load_row=sign * u / kb)  # fmt: skip
        return Phase(status, M, C, K0, f, T, o, [ev], True, stop, omega=om, c_diag=c, reaction=reaction)

    def omega_max(self, system):
        # the modes with the hinge locked include the augmentation's (the highest that carries the
        # impact); the free set's last mode, the augmentation seen with the hinge free, is not
        # resolved by the rule step (benchmarks/bench_swap_on.py: the drop peaks change < 1 %)
        return float(self.basis(system)["omega_s"].max())

    def keeps_state(self, src, dst):
        return dst == FREE  # a release: the locked set lies in the free set

    def transfer(self, system, src, dst, x, v):
        # both mode sets span the same basis: a release is exact, a contact the M-orthogonal
        # projection on the locked hinge (a plastic impact of the hinge; energy is only lost)
        key = ("transfer", src, dst)
        op = system.method_cache.get(key)
        if op is None:
            a, b = system.phases[src], system.phases[dst]
            PT = b.T.T @ system.model.M
            op = system.method_cache[key] = (PT @ a.T, PT @ (a.o - b.o))
        P, p0 = op
        return P @ x + p0, P @ v


class Exact(SwapOn):
    name = "exact"
    description = "the swap_on phases in closed form between events (event-driven, no time step)"
    rotation = False
    aerodynamics = False
    time_step = False
    loads = ("table",)  # closed forms need piecewise-linear loads
    solver = ExactModalSolver
    preference = 9
    refusal = "has closed forms for the non-rotating modal phases without aerodynamics only"


class ExactThesis(SwapOnThesis):
    name = "exact_thesis"
    description = "the swap_on_thesis phases in closed form between events (event-driven, no time step)"
    rotation = False
    aerodynamics = False
    time_step = False
    loads = ("table",)
    solver = ExactModalSolver
    preference = 9
    refusal = Exact.refusal


for _cls in (Physical, SwapOff, SwapOn, SwapOnThesis, SwapOnIncorrect, Exact, ExactThesis):
    register(_cls)
