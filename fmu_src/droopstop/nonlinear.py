"""Nonlinear bending strain energy (thesis eq. 2.10-2.13) and its FE force vector and tangent.

With s the arc length of the inextensible blade and w(s) the vertical displacement, the exact
curvature is theta_s = w_ss / sqrt(1 - w_s^2), so (eq. 2.10-2.12)::

    U_B = 1/2 int EI w_ss^2 / (1 - w_s^2) ds
        = 1/2 int EI w_ss^2 ds  +  1/2 int EI w_ss^2 S_n(w_s^2) ds,    S_n(a) = a + a^2 + ... + a^n
          (linear part)            (U_NL, kept to order n: n = 3 means the (w_s)^6 term)

The nonlinear force vector and tangent of one element with DOFs d (w_s = H' d, w_ss = H'' d)::

    f_NL = dU_NL/dd = int EI [ w_ss S H'' + w_ss^2 w_s S' H' ] ds
    k_NL = d f_NL/dd = int EI [ S H''H''^T + 2 w_ss w_s S' (H''H'^T + H'H''^T) + w_ss^2 (S' + 2a S'') H'H'^T ] ds

with a = w_s^2, S' = dS/da, S'' = d^2S/da^2.  These were derived here (the thesis appendix is not
available) and are checked against finite differences in the tests.
"""

from __future__ import annotations

import numpy as np

from .model import BladeModel, assemble_matrix, assemble_vector

__all__ = ["series", "nonlinear_energy", "nonlinear_force", "nonlinear_tangent"]


def series(a: np.ndarray, order: int):
    """S_n(a) = sum_{k=1}^n a^k and its first two a-derivatives, elementwise."""
    if int(order) != order or order < 0:
        raise ValueError(f"order must be an integer >= 0, got {order!r}")
    S = np.zeros_like(a)
    dS = np.zeros_like(a)
    ddS = np.zeros_like(a)
    for k in range(1, int(order) + 1):
        S += a**k
        dS += k * a ** (k - 1)
        if k >= 2:
            ddS += k * (k - 1) * a ** (k - 2)
    return S, dS, ddS


def _fields(model: BladeModel, w: np.ndarray):
    full = model.constraints.expand(np.asarray(w, dtype=float))
    d = full[model.dofs]  # (n_el, 4)
    b = model.basis
    ws = np.einsum("eqi,ei->eq", b.dH, d)
    wss = np.einsum("eqi,ei->eq", b.ddH, d)
    return ws, wss


def nonlinear_energy(model: BladeModel, w: np.ndarray, order: int = 3) -> float:
    """U_NL(w) [J] for free-DOF vector ``w`` (n,)."""
    ws, wss = _fields(model, w)
    S, _, _ = series(ws * ws, order)
    return float(0.5 * np.sum(model.EI_q * model.basis.dx * wss * wss * S))


def nonlinear_force(model: BladeModel, w: np.ndarray, order: int = 3) -> np.ndarray:
    """F_NL(w) = dU_NL/dw over the free DOFs, shape (n,)."""
    b = model.basis
    ws, wss = _fields(model, w)
    S, dS, _ = series(ws * ws, order)
    c = model.EI_q * b.dx
    fe = np.einsum("eq,eqi->ei", c * wss * S, b.ddH) + np.einsum("eq,eqi->ei", c * wss * wss * ws * dS, b.dH)
    full = assemble_vector(fe, model.dofs, model.mesh.n_dof)
    return model.constraints.reduce_vector(full)


def nonlinear_tangent(model: BladeModel, w: np.ndarray, order: int = 3) -> np.ndarray:
    """dF_NL/dw over the free DOFs, shape (n, n)."""
    b = model.basis
    ws, wss = _fields(model, w)
    a = ws * ws
    S, dS, ddS = series(a, order)
    c = model.EI_q * b.dx
    cross = np.einsum("eqi,eqj->eqij", b.ddH, b.dH)
    ke = (
        np.einsum("eq,eqi,eqj->eij", c * S, b.ddH, b.ddH)
        + np.einsum("eq,eqij->eij", c * 2.0 * wss * ws * dS, cross + np.swapaxes(cross, -1, -2))
        + np.einsum("eq,eqi,eqj->eij", c * wss * wss * (dS + 2.0 * a * ddS), b.dH, b.dH)
    )
    full = assemble_matrix(ke, model.dofs, model.mesh.n_dof)
    return model.constraints.reduce_matrix(full)
