"""The phases of one integration method, its switches, and its outputs and energies in physical terms.

:class:`ImpactSystem` holds the method (an entry of :data:`~droopstop.methods.METHODS`), the phases of
every contact status in the method's coordinates (:mod:`droopstop.phase`), their events
(:mod:`droopstop.events`) and the output operators.  The equations of each method are in
:mod:`droopstop.methods`.

Energy terms (all in J): kinetic 1/2 w'^T M w', elastic 1/2 w^T (K_h + Omega^2 K_G) w (strain and
centrifugal), stop 1/2 K_beta g^2 (on a stop), gravity -F_g^T w; mechanical = their sum, written
once (:meth:`ImpactSystem._derived`).

Rotation (:class:`Config`): every phase at rotor speed Omega has K + Omega^2 T^T K_G T and, about a
stop's rigid-rotation offset, f - Omega^2 T^T K_G o; the modal bases stay the non-rotating ones
(see :class:`ImpactSystem`).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import replace

import numpy as np

from .damping import Damping
from .events import GapEvent
from .methods import METHODS, get_method
from .modal import ModalBasis, modes
from .model import BladeModel, Condition
from .phase import DROOP, FLAP, FREE, STATUS_NAMES, Config, Phase
from .shared import lookup

__all__ = [
    "PhaseTable",
    "FREE",
    "DROOP",
    "FLAP",
    "STATUS_NAMES",
    "METHODS",
    "GapEvent",
    "Phase",
    "Config",
    "ImpactSystem",
    "mechanical",
]


def mechanical(kinetic, elastic, stop, gravity):
    """The mechanical energy [J]: the one place its four terms are summed (floats or arrays)."""
    return kinetic + elastic + stop + gravity


class PhaseTable(dict):
    """{status: Phase} of one configuration, each phase built when it is first used: a new
    rotor-speed level of a run-up needs the current status's phase only, not all three (each is
    tens of microseconds, and a run-up makes 60 levels).  Iterates over the statuses in order,
    building the rest."""

    def __init__(self, statuses, build, config):
        super().__init__()
        self.statuses = tuple(statuses)
        self._build, self._config = build, config

    def __missing__(self, status):
        if status not in self.statuses:
            raise KeyError(status)
        ph = self._build(status, self._config)
        dict.__setitem__(self, status, ph)
        return ph

    def __contains__(self, status) -> bool:
        return status in self.statuses

    def __iter__(self):
        return iter(self.statuses)

    def __len__(self) -> int:
        return len(self.statuses)

    def get(self, status, default=None):
        return self[status] if status in self.statuses else default

    def keys(self):
        return list(self.statuses)

    def values(self):
        return [self[st] for st in self.statuses]

    def items(self):
        return [(st, self[st]) for st in self.statuses]


class ImpactSystem:
    """The phases of one integration method plus outputs and energies in physical terms.

    Parameters
    ----------
    model : BladeModel
    method : a name in METHODS (or a Method class)
    n_modes : int or None
        Modes per condition for the modal methods (None: all).
    damping : Damping, kind name or None
    gauges : stations x [m] of the strain outputs
    flap_stop : bool, include the flap stop events (blade.flap_stop_angle must be set)

    The current :class:`Config` (rotor speed, extended stops) is :attr:`config`, changed with
    :meth:`set_config`; :attr:`phases` are the phases of the current configuration, built once
    per configuration and kept in a small least-recently-used table.

    Rotation, modal methods: the bases are the non-rotating hinged and cantilevered modes, fixed;
    the centrifugal stiffness enters as the projected, coupled Omega^2 Phi^T K_G Phi (so a rotating
    phase is no longer diagonal).  Within a phase nothing else changes, so switching Omega needs
    no re-projection: the coordinates keep their meaning.
    """

    _config_cache_size = 8
    #: operators shared with identical systems in this process (:mod:`droopstop.shared`), or None
    shared = None

    def __init__(
        self,
        model: BladeModel,
        method: str,
        n_modes: int | None = None,
        damping="modal",
        gauges=(),
        flap_stop: bool = False,
    ):
        cls = get_method(method)
        #: the method (a :class:`~droopstop.methods.Method`), and its name
        self.scheme = cls()
        self.method = cls.name
        self.model = model
        self.damping = Damping.make(damping)
        blade = model.blade
        if flap_stop and blade.flap_stop_angle is None:
            raise ValueError("flap_stop=True needs a blade with flap_stop_angle set")
        self.flap_stop = bool(flap_stop)
        self.beta_ds = blade.droop_stop_angle
        self.beta_fs = blade.flap_stop_angle if flap_stop else None
        n = model.n_dof
        if not self.scheme.modal:
            self.n_modes = None
        else:
            nm = n if n_modes is None else n_modes
            if isinstance(nm, bool) or int(nm) != nm or not 1 <= nm <= n:
                raise ValueError(f"n_modes must be an integer in [1, {n}] (the model's DOFs), got {n_modes!r}")
            self.n_modes = int(nm)
        #: what a method computes once per system (its bases, transfer operators), by its own keys
        self.method_cache: dict = {}
        self.full_hinged = modes(model, Condition.HINGED)
        self.full_cant = modes(model, Condition.CANTILEVERED)
        self.gauges = np.atleast_1d(np.asarray(gauges, float))
        # (the gauges' strain rows and the root's moment row: the model's, kept with its modes for
        # the next system built on it, as a drop sweep builds one per drop)
        key = ("output_rows", self.gauges.tobytes())
        rows = model.modes_cache.get(key)
        if rows is None:
            strain = model.strain_rows(self.gauges) if len(self.gauges) else np.zeros((0, n))
            #: flapwise bending moment at the root (the shaft), EI(0) w''(0) = root_row @ w [N m]
            root = float(model.blade.EI_table(0.0)) * model.curvature_row(0.0)
            rows = model.modes_cache[key] = (strain, root)
        self.strain_rows, self.root_row = rows
        self.config = Config()
        #: Config -> {status: Phase}, least recently used last (a ramp of the rotor speed makes a
        #: new configuration every communication step)
        self._phase_sets: OrderedDict = OrderedDict()
        #: phase key -> output operators (see :meth:`_output_ops`)
        self._ops_cache: OrderedDict = OrderedDict()
        self._rotation_terms: dict = {}  # status -> what Omega^2 adds to K and f in its coordinates
        #: {status: Phase} of the current configuration (an attribute: the solvers read it at every step)
        self.phases = self.phases_of(self.config)
        # rest energy: static equilibrium on the droop stop (the lowest energy state), for energy scales
        w_rest = np.linalg.solve(model.K_c, model.F(Condition.CANTILEVERED))
        self.rest_energy = self.mechanical_energy(w_rest, np.zeros(n), DROOP)

    # ------------------------------------------------------------------ configurations
    @property
    def statuses(self) -> tuple:
        return (FREE, DROOP, FLAP) if self.flap_stop else (FREE, DROOP)

    def phases_of(self, config: Config) -> dict:
        """{status: Phase} of ``config`` (a :class:`PhaseTable`: each phase built when first used)."""
        table = self._phase_sets.get(config)
        if table is None:
            table = lookup(self.shared, "phases", config, lambda: PhaseTable(self.statuses, self._phase, config))
            self._phase_sets[config] = table
            if len(self._phase_sets) > self._config_cache_size:
                self._phase_sets.popitem(last=False)
        else:
            self._phase_sets.move_to_end(config)
        return table

    def set_config(self, config: Config) -> None:
        """Make ``config`` current (the phases change; the caller recomputes accelerations)."""
        if not isinstance(config, Config):
            raise ValueError(f"config must be a Config, got {type(config).__name__}")
        if not (np.isfinite(config.omega) and config.omega >= 0):
            raise ValueError(f"rotor speed omega = {config.omega!r} rad/s must be finite and >= 0")
        if not self.scheme.rotation and config.omega != 0:
            rotating = ", ".join(n for n, c in METHODS.items() if c.rotation)
            raise ValueError(
                f"the {self.method} method {self.scheme.refusal}; rotor speed {config.omega!r} rad/s needs a "
                f"method that takes rotation ({rotating})"
            )
        if config != self.config:
            self.config = config
            self.phases = self.phases_of(config)

    @property
    def basis_h(self) -> ModalBasis:
        return self.full_hinged.truncate(self.n_modes)

    @property
    def basis_c(self) -> ModalBasis:
        return self.full_cant.truncate(self.n_modes)

    @property
    def omega_max(self) -> float:
        """Largest non-rotating natural frequency used by the method [rad/s] (eq. 4.8's omega_max)."""
        return self.scheme.omega_max(self)

    def thesis_dt(self) -> float:
        """Default time step: 1/4 of dt_max = 1/(2 omega_max) (eq. 4.8 and section 4.4) [s]."""
        return 0.25 / (2.0 * self.omega_max)

    def _stop_angle(self, status: int):
        return {FREE: None, DROOP: self.beta_ds, FLAP: self.beta_fs}[status]

    def _events(
        self, status: int, T: np.ndarray, o: np.ndarray, config: Config, margin: float = 0.0, inside: bool = True
    ) -> list:
        """The hinge-angle gap events of a phase with coordinates w = o + T x: in FREE the contacts with
        the extended stops (located at a penetration ``margin`` [rad]; ``inside``: the 'inside the
        stop' rule applies), on a stop its release where the gap rises through zero."""
        e = self.model.e_beta
        row = e @ T  # beta = row . x + e . o
        b0 = float(e @ o)
        ev = []
        if status == FREE:
            droop_off, flap_off = b0 - self.beta_ds, (None if self.beta_fs is None else self.beta_fs - b0)
            if margin:
                droop_off += margin
                flap_off = None if flap_off is None else flap_off + margin
            if config.droop:
                ev.append(GapEvent(row, droop_off, True, DROOP, "contact", "droop", inside))
            if self.flap_stop and config.flap:
                ev.append(GapEvent(-row, flap_off, True, FLAP, "contact", "flap", inside))
        elif status == DROOP:
            ev.append(GapEvent(row, b0 - self.beta_ds, False, FREE, "release", "droop"))
        else:
            ev.append(GapEvent(-row, self.beta_fs - b0, False, FREE, "release", "flap"))
        return ev

    def _rotation(self, status: int, T: np.ndarray, o: np.ndarray):
        """(T^T K_G T, T^T K_G o) of a phase's coordinates, computed once per status."""
        got = self._rotation_terms.get(status)
        if got is None:
            KG = self.model.K_G
            got = self._rotation_terms[status] = (T.T @ KG @ T, T.T @ (KG @ o))
        return got

    def _phase(self, status: int, config: Config) -> Phase:
        ph = self._phase_static(status, config)
        if config.omega != 0:
            # centrifugal stiffening: K += Omega^2 T^T K_G T and, about the offset o of a stop
            # phase, f -= Omega^2 T^T K_G o (the tension acting on the rigid rotation to the stop)
            G, g = self._rotation(status, ph.T, ph.o)
            w2 = config.omega * config.omega
            return replace(
                ph,
                K=ph.K + w2 * G,
                f=ph.f - w2 * g,
                diagonal=False,
                omega=None,
                c_diag=None,
                _Minv=None,
                key=(status, config),
                unit_mass=self.scheme.modal,
            )
        return replace(ph, key=(status, config), unit_mass=self.scheme.modal)

    def _phase_static(self, status: int, config: Config) -> Phase:
        scheme = self.scheme
        if scheme.phase_uses_speed(status):
            return scheme.phase(self, status, config)
        # the same for every rotor speed (only the extended stops change its events): built once
        # per status and stops, not once per rotor-speed level (a run-up makes 60 of them)
        key = ("static_phase", status, config.droop, config.flap)
        ph = self.method_cache.get(key)
        if ph is None:
            ph = self.method_cache[key] = scheme.phase(self, status, config)
        return ph

    # ------------------------------------------------------------------ switching
    def transfer(self, src: int, dst: int, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates after switching from status ``src`` to ``dst`` (acceleration is recomputed by the caller)."""
        return self.scheme.transfer(self, src, dst, x, v)

    def switch(self, src: int, dst: int, x: np.ndarray, v: np.ndarray):
        """Switch status: (x2, v2, hinge_rate, E_before, E_after) with :meth:`transfer`.

        The projection of swap_on is an impact map; it cannot create energy in the full modal basis,
        but truncation can raise the potential energy by up to the static energy of the load in the
        omitted modes (measured ~1e-4 of the drop energy).  For a method with ``energy_guard`` the
        excess is then taken out of the kinetic energy (velocity scaled down, direction kept), so a
        switch never creates energy.  The incorrect method is left as it is.

        A switch that keeps the physical state (:meth:`~droopstop.methods.Method.keeps_state`, e.g.
        swap_on's release) changes the energy by the stop's spring energy alone, which is lost; it is
        booked so, rather than by differencing energies of the same state evaluated in two bases
        (round-off that the stiff hub of a blade magnifies to 1e-11 of the energy).

        Compiled where droopstop.kernel's Locator serves it (the same numbers, bit for bit: checked
        against the reference at the first switch of each kind of operands in the process, and
        tested); :meth:`switch_reference` is the reference.
        """
        from .kernel import locator

        loc = locator()
        if loc is not None:
            got = loc.switch(self, src, dst, x, v)
            if got is not None:
                return got
        return self.switch_reference(src, dst, x, v)

    def switch_reference(self, src: int, dst: int, x: np.ndarray, v: np.ndarray):
        """:meth:`switch` in numpy: the reference."""
        w, wd = self.physical(src, x, v)
        terms = self.energy_terms(w, wd, src)
        e_before = mechanical(*terms)
        x2, v2 = self.transfer(src, dst, x, v)
        if self.scheme.keeps_state(src, dst):
            return x2, v2, float(self.model.hinge_angle(wd)), e_before, e_before - terms[2]
        w2, wd2 = self.physical(dst, x2, v2)
        terms = self.energy_terms(w2, wd2, dst)
        e_after, k2 = mechanical(*terms), terms[0]
        if self.scheme.energy_guard and e_after > e_before and k2 > 0:
            scale = np.sqrt(max(0.0, (k2 - (e_after - e_before)) / k2))
            v2 = v2 * scale
            w2, wd2 = self.physical(dst, x2, v2)
            e_after = self.mechanical_energy(w2, wd2, dst)
        return x2, v2, float(self.model.hinge_angle(wd)), e_before, e_after

    # ------------------------------------------------------------------ outputs
    def physical(self, status: int, x: np.ndarray, v: np.ndarray):
        ph = self.phases[status]
        return ph.o + ph.T @ x, ph.T @ v

    def mechanical_energy(self, w, v, status: int) -> float:
        return mechanical(*self.energy_terms(w, v, status))

    def energy_terms(self, w, v, status: int):
        """(kinetic, elastic, stop, gravity) [J] of physical state (w, v) in ``status``; 'elastic' is
        the strain energy plus, when rotating, the centrifugal potential 1/2 Omega^2 w^T K_G w at
        the current configuration's rotor speed."""
        return self.energy_terms_at(self._energy_parts(w, v, status), w, self.config.omega)

    def _energy_parts(self, w, v, status: int) -> tuple:
        """(kinetic, strain, stop, gravity) [J]: the terms of :meth:`energy_terms` that do not
        depend on the rotor speed."""
        m = self.model
        stop = self._stop_angle(status)
        st = 0.0 if stop is None else 0.5 * m.K_beta * float(m.hinge_angle(w) - stop) ** 2
        return float(m.kinetic_energy(v)), float(m.strain_energy(w)), st, float(m.gravity_energy(w))

    def mechanical_at(self, parts: tuple, w, omega: float) -> float:
        """The mechanical energy [J] from :meth:`_energy_parts` at rotor speed ``omega`` [rad/s]."""
        return mechanical(*self.energy_terms_at(parts, w, omega))

    def energy_terms_at(self, parts: tuple, w, omega: float) -> tuple:
        """:meth:`energy_terms` from its speed-independent ``parts`` (:meth:`_energy_parts`) at rotor
        speed ``omega`` [rad/s] (a change of speed books the change of the centrifugal potential)."""
        kinetic, el, st, gravity = parts
        if omega != 0:
            el += float(self.model.centrifugal_energy(w, omega))
        return kinetic, el, st, gravity

    def _output_ops(self, status: int) -> dict:
        """Output operators of a phase in its own coordinates z = [x, v] (2 n_s,), precomputed once.

        ``L`` (nl + 2 n_s, 2 n_s) stacks the rows of everything linear in z: hinge angle, tip,
        the ng strains, the root moment, (T^T K_h o) . x, (T^T F_g) . x, hinge rate, tip velocity
        and, for a phase whose stop moment comes from its equations (``Phase.reaction``), that
        moment (the ``nl`` = 7 + ng (+ 1) linear outputs), then KT x and MT v (KT = T^T K_h T,
        MT = T^T M T) for the elastic and kinetic quadratic forms.
        """
        ph = self.phases[status]
        cache = self._ops_cache
        ops = cache.get(ph.key)
        if ops is None:
            ops = cache[ph.key] = lookup(self.shared, "outputs", ph.key, lambda: self._build_output_ops(ph, status))
            if len(cache) > 3 * self._config_cache_size:
                cache.popitem(last=False)
        return ops

    def static_output_ops(self, ph) -> dict:
        """The output operators of phase ``ph`` (of this system) as they are on a
        parked rotor (:meth:`_output_ops` with Omega = 0: no centrifugal potential), once per
        status and coordinates, with the terms a rotor speed adds to them per Omega^2: ``G`` = T^T K_G
        T (n_s, n_s), ``g`` = T^T K_G o (n_s,) and ``oGo`` = o . K_G o, so that at rotor speed Omega
        KT = KT_0 + Omega^2 G, the row (T^T Kp o) = its Omega = 0 row + Omega^2 g and oKo = oKo_0 +
        Omega^2 oGo (equal to :meth:`_output_ops`' to round-off).  A phase with a ``reaction`` has
        its reaction row and offset of the current speed in ``Phase.reaction``, not here
        (droopstop.kernel's plans: built once per status, not once per rotor-speed level)."""
        status = ph.status
        key = ("static_output_ops", status, id(ph.T), id(ph.o))
        got = self.method_cache.get(key)
        if got is None or got["refs"][0] is not ph.T or got["refs"][1] is not ph.o:
            G, g = self._rotation(status, ph.T, ph.o)
            got = self._build_output_ops(ph, status, omega=0.0)
            got.update(refs=(ph.T, ph.o), G=G, g=g, oGo=float(ph.o @ (self.model.K_G @ ph.o)))
            self.method_cache[key] = got
        return got

    def _build_output_ops(self, ph, status: int, omega: float | None = None) -> dict:
        """The output operators of phase ``ph`` (see :meth:`_output_ops`) at rotor speed ``omega``
        [rad/s] (None: the configuration's)."""
        m = self.model
        T, o, n = ph.T, ph.o, ph.n
        ng = len(self.gauges)
        # the rows that do not depend on the rotor speed, once per coordinates (a run-up makes a
        # new configuration at every rotor-speed level)
        skey = ("output_rows", ph.status, id(T), id(o))
        st = self.method_cache.get(skey)
        if st is None:
            st = self.method_cache[skey] = {
                "refs": (T, o),
                "x": [m.e_beta @ T, m.tip_row @ T, self.strain_rows @ T, self.root_row @ T],
                "FgT": T.T @ m.F_g,
                "v": np.vstack([m.e_beta @ T, m.tip_row @ T]),
                "MT": T.T @ m.M @ T,
                "off": [[m.e_beta @ o, m.tip_row @ o], self.strain_rows @ o, [self.root_row @ o, 0.0, m.F_g @ o]],
            }
        # the potential of the elastic forces: strain energy and, rotating, the centrifugal one
        Kp = m.K_rot(Condition.HINGED, self.config.omega if omega is None else omega)
        on_x = np.vstack(st["x"] + [T.T @ (Kp @ o), st["FgT"]])
        so = st["off"]
        off = [so[0], so[1], so[2] + [0.0, 0.0]]
        # L = [[on_x, 0], [0, on_v], ([reaction row, 0]), [T^T Kp T, 0], [0, T^T M T]]
        nx, nr = len(on_x), int(ph.reaction is not None)
        L = np.zeros((nx + 2 + nr + 2 * n, 2 * n))
        L[:nx, :n] = on_x
        L[nx : nx + 2, n:] = st["v"]
        if nr:
            L[nx + 2, :n] = ph.reaction[0]
            off.append([ph.reaction[1]])
        L[nx + 2 + nr : nx + 2 + nr + n, :n] = T.T @ Kp @ T
        L[nx + 2 + nr + n :, n:] = st["MT"]
        off = np.concatenate(off)
        ops = {
            "L": np.ascontiguousarray(L),
            "off": off,
            "off_list": off.tolist(),
            "ng": ng,
            "nl": len(off),
            "n": n,
            "oKo": float(o @ Kp @ o),
            "stop": self._stop_angle(status),
            "reaction_load": None if ph.reaction is None else ph.reaction[2],
        }
        return ops

    def batch_outputs(self, status: int, X: np.ndarray, V: np.ndarray, loads: np.ndarray | None = None) -> dict:
        """Outputs of k states of one status, X and V of shape (k, n_s); every entry is an array (k,)
        except 'strain' (k, n_g): hinge_angle [rad], hinge_rate [rad/s], tip_deflection [m],
        tip_velocity [m/s], strain [-], stop_moment, root_moment [N m], kinetic, elastic, stop_energy,
        gravity, mechanical [J].  ``loads`` (k, n) [N, N m]: the physical load beyond gravity acting at
        each state (held and external), which a stop moment from equilibrium depends on (None: zero).

        Row-independent and bit-identical to :meth:`outputs` of each row (see there).
        """
        ops = self._output_ops(status)
        Zs = np.concatenate((X, V), axis=1)
        Y, quad = self._linear_and_quadratic(ops, Zs)
        ng, nl = ops["ng"], ops["nl"]
        Y = Y[:, :nl] + ops["off"]
        lr = ops["reaction_load"]
        extra = None if lr is None or loads is None else np.asarray(loads, float) @ lr
        out = self._derived(ops, [Y[:, j] for j in range(nl)], quad[:, 0], quad[:, 1], np.zeros(len(Zs)), extra)
        out["strain"] = Y[:, 2 : 2 + ng]
        return out

    def outputs(self, status: int, x: np.ndarray, v: np.ndarray, load: np.ndarray | None = None) -> dict:
        """Outputs of one state (x, v of shape (n_s,)) as Python floats ('strain' a list), plus the
        status; ``load`` (n,): the physical load beyond gravity acting now (see :meth:`batch_outputs`).

        Bit-identical to the same state's row of :meth:`batch_outputs`: the sums are the same einsum
        calls (einsum runs its own loops, not BLAS, whose kernels depend on the number of rows), and
        the rest is the same sequence of IEEE operations on floats instead of arrays.  This is the
        FMU's per-step path, hence two einsum calls and no other array operation.
        """
        ops = self._output_ops(status)
        Y, quad = self._linear_and_quadratic(ops, np.concatenate((x, v))[None, :])
        ng = ops["ng"]
        cols = [y + o for y, o in zip(Y[0, : ops["nl"]].tolist(), ops["off_list"])]
        qx, qv = quad[0].tolist()
        lr = ops["reaction_load"]
        extra = None if lr is None or load is None else float(lr @ load)
        out = self._derived(ops, cols, qx, qv, 0.0, extra)
        out["strain"] = cols[2 : 2 + ng]
        out["status"] = status
        return out

    @staticmethod
    def _linear_and_quadratic(ops, Zs):
        """(L z (k, nl + 2 n_s) without the offsets, (x . KT x, v . MT v) (k, 2)) of rows z = [x, v]."""
        k, n = len(Zs), ops["n"]
        Y = np.einsum("ki,mi->km", Zs, ops["L"], optimize=False)
        q = ops["nl"]  # first column of [KT x, MT v]
        quad = np.einsum("kci,kci->kc", Zs.reshape(k, 2, n), Y[:, q:].reshape(k, 2, n), optimize=False)
        return Y, quad

    def _derived(self, ops, cols, qx, qv, zero, reaction_load=None) -> dict:
        """Outputs from the linear columns and quadratic forms: the same code on arrays or floats
        (``reaction_load``: the load's part of a stop moment from equilibrium, or None)."""
        ng = ops["ng"]
        beta = cols[0]
        stop = ops["stop"]
        if stop is None:
            moment, st = zero, zero * 1.0  # two objects, not one array under two names
        elif ops["reaction_load"] is not None:
            # the stop moment from the phase's equations (a rigid stop has no spring energy)
            moment = cols[7 + ng] if reaction_load is None else cols[7 + ng] + reaction_load
            KB = self.model.K_beta
            rel = beta - stop
            st = 0.5 * KB * rel * rel
        else:
            KB = self.model.K_beta
            rel = beta - stop
            moment = -KB * rel
            st = 0.5 * KB * rel * rel
        kinetic, elastic, gravity = 0.5 * qv, 0.5 * qx + cols[3 + ng] + 0.5 * ops["oKo"], -cols[4 + ng]
        return {
            "hinge_angle": beta,
            "hinge_rate": cols[5 + ng],
            "tip_deflection": cols[1],
            "tip_velocity": cols[6 + ng],
            "stop_moment": moment,
            "kinetic": kinetic,
            "elastic": elastic,
            "stop_energy": st,
            "gravity": gravity,
            "mechanical": mechanical(kinetic, elastic, st, gravity),
            "root_moment": cols[2 + ng],
        }

    def project_physical(self, status: int, w: np.ndarray, v: np.ndarray):
        """Method coordinates of a physical state (w, v) in ``status`` (M-orthogonal projection for modes)."""
        return self.scheme.project(self, status, w, v)
