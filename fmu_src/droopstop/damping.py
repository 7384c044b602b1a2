"""Structural damping models (thesis section 3.2.5, Table 3-4, eq. 2.24, 2.37, 3.11).

Three models, each giving per-condition modal ratios and, for physical space, a damping matrix:

* ``none``: C = 0.
* ``modal``: measured ratios zeta_r per bending mode and condition ("corrected" column of
  Table 3-4; negative printed values set to 0 as in the thesis; the rigid-body mode undamped).
  Modes beyond the six measured ones get, by default, the ratio of the fitted proportional model
  (``beyond_table="proportional"``), so that the unmeasured high FE modes -- the stiff hub and the
  stop-spring mode that physical space carries -- are damped as the thesis's physical-space model
  damps them; ``"zero"`` leaves them undamped.  Modal equations get 2 zeta_r omega_r q_r'; physical
  space uses the equivalent matrix C = M Phi diag(2 zeta omega) Phi^T M of the full modal basis.
* ``proportional``: C = alpha M + eta K_blade per condition (eq. 2.24), alpha and eta fitted by
  non-negative least squares to the printed "physical space" column through (eq. 3.11)::

      zeta(omega) = alpha / (2 omega) + eta omega / 2

  K_blade is the blade stiffness without the stop spring: damping the 1e6 penalty spring with
  eta K_beta would add an artificial dashpot of order eta K_beta at the hinge.  Modal methods use
  the diagonal ratios c_r = alpha + eta omega_r^2 (the stop-spring coupling is neglected).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import nnls

from .model import BladeModel, Condition
from .reference import thesis_tables

__all__ = ["Damping", "fit_proportional", "thesis_modal_ratios", "thesis_proportional_constants", "DAMPING_KINDS"]

DAMPING_KINDS = ("none", "modal", "proportional")


def thesis_modal_ratios() -> dict:
    """Corrected modal damping ratios (fractions) of bending modes 1..6 per condition, negatives -> 0."""
    t = thesis_tables()["table_3_4_modal_damping_percent_critical"]
    return {
        Condition.HINGED: np.maximum(np.asarray(t["hinged"]["corrected"], float), 0.0) / 100.0,
        Condition.CANTILEVERED: np.maximum(np.asarray(t["cantilevered"]["corrected"], float), 0.0) / 100.0,
    }


def fit_proportional(omega, zeta) -> tuple[float, float]:
    """Non-negative least-squares (alpha [1/s], eta [s]) with zeta = alpha/(2 omega) + eta omega/2."""
    omega = np.asarray(omega, float)
    zeta = np.asarray(zeta, float)
    A = np.column_stack([1.0 / (2.0 * omega), omega / 2.0])
    # relative residuals: every printed ratio counts equally
    w = 1.0 / np.maximum(zeta, 1e-6)
    (alpha, eta), _ = nnls(A * w[:, None], zeta * w)
    return float(alpha), float(eta)


def thesis_proportional_constants() -> dict:
    """(alpha, eta) per condition fitted to Table 3-4's physical-space column at Table 3-2's frequencies
    (a new dict of the fit, which every default Damping asks for: made once)."""
    return dict(_thesis_proportional_fit())


@functools.lru_cache(maxsize=1)
def _thesis_proportional_fit() -> dict:
    T = thesis_tables()
    t = T["table_3_4_modal_damping_percent_critical"]
    f = T["table_3_2_model_blade_frequencies_hz"]
    out = {}
    for cond, freqs in (
        (Condition.HINGED, f["hinged"]["predicted"][1:]),
        (Condition.CANTILEVERED, f["cantilevered"]["predicted"]),
    ):
        zeta = np.asarray(t[cond]["physical_space_proportional"], float) / 100.0
        out[cond] = fit_proportional(2 * np.pi * np.asarray(freqs, float), zeta)
    out[Condition.FLAP] = out[Condition.CANTILEVERED]
    return out


def _cond_key(condition: str) -> str:
    return Condition.HINGED if condition == Condition.HINGED else Condition.CANTILEVERED


@dataclass(frozen=True)
class Damping:
    """A damping model.

    Parameters
    ----------
    kind : "none", "modal" or "proportional"
    modal_ratios : dict condition -> (k,) ratios of bending modes 1..k (fractions); default Table 3-4
    proportional : dict condition -> (alpha [1/s], eta [s]); default fitted to Table 3-4
    """

    kind: str = "modal"
    modal_ratios: dict = field(default_factory=thesis_modal_ratios)
    proportional: dict = field(default_factory=thesis_proportional_constants)
    beyond_table: str = "proportional"

    def __post_init__(self):
        if self.kind not in DAMPING_KINDS:
            raise ValueError(f"damping must be one of {DAMPING_KINDS}, got {self.kind!r}")
        if self.beyond_table not in ("proportional", "zero"):
            raise ValueError(f"beyond_table must be 'proportional' or 'zero', got {self.beyond_table!r}")
        for cond, z in self.modal_ratios.items():
            z = np.asarray(z, float)
            if not np.all(np.isfinite(z)) or np.any(z < 0):
                raise ValueError(f"modal damping ratios must be finite and >= 0, got {z.tolist()!r} for {cond}")
        for cond, ab in self.proportional.items():
            if len(ab) != 2 or not all(np.isfinite(v) and v >= 0 for v in ab):
                raise ValueError(f"proportional damping (alpha, eta) must be finite and >= 0, got {ab!r} for {cond}")

    @classmethod
    def make(cls, spec) -> Damping:
        """From a Damping, a kind name, or None (= 'none')."""
        if isinstance(spec, Damping):
            return spec
        if spec is None:
            return cls("none")
        if isinstance(spec, str):
            return cls(spec)
        raise ValueError(f"damping must be one of {DAMPING_KINDS} or a Damping, got {spec!r}")

    def modal_coefficients(self, condition: str, omega: np.ndarray, mode_index=None) -> np.ndarray:
        """Diagonal modal damping coefficients c_r = 2 zeta_r omega_r [1/s] for modes ``omega`` [rad/s].

        In the hinged condition the first mode is the rigid-body rotation, so bending mode k is
        index k; in the cantilevered condition bending mode k is index k-1.  ``mode_index`` (k,)
        says which mode of the condition each of ``omega`` is (approximate modes of a reduced
        basis; -1: none of them); by default the i-th is mode i.  A mode without a measured ratio
        gets the proportional model's coefficient (``beyond_table='proportional'``) or none.
        """
        omega = np.asarray(omega, float)
        if self.kind == "none":
            return np.zeros_like(omega)
        if self.kind == "proportional":
            alpha, eta = self.proportional[_cond_key(condition)]
            return alpha + eta * omega**2
        if mode_index is not None:
            return self._indexed_coefficients(condition, omega, np.asarray(mode_index, int))
        z = np.zeros_like(omega)
        table = np.asarray(self.modal_ratios[_cond_key(condition)], float)
        first = 1 if condition == Condition.HINGED else 0
        n = max(0, min(len(omega) - first, len(table)))
        z[first : first + n] = table[:n]
        c = 2.0 * z * omega
        if self.beyond_table == "proportional" and len(omega) > first + n:
            alpha, eta = self.proportional[_cond_key(condition)]
            rest = omega[first + n :]
            c[first + n :] = alpha + eta * rest**2
        return c

    def _indexed_coefficients(self, condition, omega, idx):
        table = np.asarray(self.modal_ratios[_cond_key(condition)], float)
        first = 1 if condition == Condition.HINGED else 0
        k = idx - first  # bending mode number - 1
        measured = (idx >= 0) & (k < len(table))
        z = np.where(measured & (k >= 0), table[np.clip(k, 0, max(len(table) - 1, 0))] if len(table) else 0.0, 0.0)
        c = 2.0 * z * omega
        rest = ~measured
        if self.beyond_table == "proportional" and np.any(rest):
            alpha, eta = self.proportional[_cond_key(condition)]
            c = np.where(rest, alpha + eta * omega**2, c)
        return c

    def matrix(self, model: BladeModel, condition: str, basis=None) -> np.ndarray:
        """Physical-space damping matrix C (n, n) for ``condition``.

        ``basis`` (a full :class:`~droopstop.modal.ModalBasis` of the condition) is needed for 'modal'.
        """
        n = model.n_dof
        if self.kind == "none":
            return np.zeros((n, n))
        if self.kind == "proportional":
            alpha, eta = self.proportional[_cond_key(condition)]
            return alpha * model.M + eta * model.K_h
        if basis is None or basis.n_modes != n:
            raise ValueError("modal damping in physical space needs the full modal basis of the condition")
        MP = model.M @ basis.phi
        c = self.modal_coefficients(condition, basis.omega)
        return (MP * c) @ MP.T
