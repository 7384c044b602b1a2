"""Linear and nonlinear static deflection (thesis section 4.1, eq. 4.2-4.7).

Linear:      K w = F
Nonlinear:   G(w) = K w - F + F_NL(w) = 0, by Newton-Raphson::

    (K + dF_NL/dw) dw = K w - F + F_NL(w),   w <- w - dw        (eq. 4.6, 4.7)

until ||G|| <= rtol (|K||w| + |F| + |F_NL|) and ||dw|| <= rtol ||w||, or the iteration cap is reached
(:class:`ConvergenceError`).  Static problems are posed on the stop (cantilevered) or with the hinge
locked at a chosen angle; the free hinge has a zero-stiffness rigid mode and no static solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from .model import BladeModel, Condition
from .nonlinear import nonlinear_force, nonlinear_tangent

__all__ = ["ConvergenceError", "StaticSolution", "static_load", "linear_static", "nonlinear_static"]


class ConvergenceError(RuntimeError):
    """Newton-Raphson did not converge; carries the last iterate and residual history."""

    def __init__(self, message: str, w: np.ndarray, residuals: list):
        super().__init__(message)
        self.w = w
        self.residuals = residuals


@dataclass(frozen=True)
class StaticSolution:
    """Static deflection ``w`` (n,) with its tip deflection [m], hinge angle [rad] and Newton history."""

    w: np.ndarray
    tip: float
    hinge_angle: float
    iterations: int
    residuals: tuple


def _stiffness(model: BladeModel, condition: str, stop_angle: float | None):
    if condition == Condition.HINGED:
        raise ValueError(
            "condition 'hinged' has a free rigid-body rotation and no static solution; "
            "use 'cantilevered' (on the droop stop), 'flap', or pass stop_angle to lock the hinge"
        )
    beta = model.stop_angle(condition) if stop_angle is None else float(stop_angle)
    if not np.isfinite(beta):
        raise ValueError(f"stop_angle must be finite, got {stop_angle!r}")
    return model.K_c, model.stop_load(beta)


def static_load(model: BladeModel, gravity_factor: float = 1.0, point_loads=()) -> np.ndarray:
    """External load: ``gravity_factor`` g plus point forces [(x [m], P [N] up positive), ...], shape (n,)."""
    if not np.isfinite(gravity_factor):
        raise ValueError(f"gravity_factor must be finite, got {gravity_factor!r}")
    F = gravity_factor * model.F_g
    for x, P in point_loads:
        if not np.isfinite(P):
            raise ValueError(f"point load must be finite, got {P!r} N at x = {x!r} m")
        F = F + model.point_load(x, P)
    return F


def _solution(model, w, its, res):
    return StaticSolution(w, float(model.tip_row @ w), float(model.hinge_angle(w)), its, tuple(res))


def linear_static(
    model: BladeModel,
    gravity_factor: float = 1.0,
    point_loads=(),
    condition: str = Condition.CANTILEVERED,
    stop_angle: float | None = None,
) -> StaticSolution:
    """Linear static deflection K w = F on the stop (or with the hinge locked at ``stop_angle`` [rad])."""
    K, Fs = _stiffness(model, condition, stop_angle)
    w = np.linalg.solve(K, static_load(model, gravity_factor, point_loads) + Fs)
    return _solution(model, w, 1, [0.0])


def nonlinear_static(
    model: BladeModel,
    gravity_factor: float = 1.0,
    point_loads=(),
    condition: str = Condition.CANTILEVERED,
    stop_angle: float | None = None,
    order: int = 3,
    rtol: float = 1e-10,
    max_iter: int = 50,
    load_steps: int = 1,
) -> StaticSolution:
    """Nonlinear static deflection by Newton-Raphson (eq. 4.3-4.7).

    Parameters
    ----------
    order : int
        Slope-series order n >= 1 of U_NL (n = 3 keeps terms to (w_s)^6).
    rtol : float
        Relative tolerance on the residual and the increment.
    max_iter : int
        Newton iteration cap per load step.
    load_steps : int
        Number of equal load increments (each started from the previous solution).

    Raises
    ------
    ConvergenceError
        When a load step does not converge within ``max_iter`` iterations.
    """
    if int(order) != order or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    if int(load_steps) != load_steps or load_steps < 1:
        raise ValueError(f"load_steps must be an integer >= 1, got {load_steps!r}")
    K, Fs = _stiffness(model, condition, stop_angle)
    F_ext = static_load(model, gravity_factor, point_loads)
    w = np.linalg.solve(K, F_ext + Fs)  # linear predictor
    history: list[float] = []
    total = 0
    for step in range(1, int(load_steps) + 1):
        F = F_ext * step / load_steps + Fs
        for it in range(1, int(max_iter) + 1):
            F_nl = nonlinear_force(model, w, order)
            G = K @ w - F + F_nl
            # backward-error scale: the stop penalty makes |K||w| much larger than |F| in some rows,
            # and round-off in K w is relative to |K||w|, not to the load
            scale = np.linalg.norm(np.abs(K) @ np.abs(w) + np.abs(F) + np.abs(F_nl)) + np.finfo(float).tiny
            history.append(float(np.linalg.norm(G) / scale))
            if not np.all(np.isfinite(G)):
                raise ConvergenceError(f"Newton-Raphson diverged (non-finite residual) at iteration {it}", w, history)
            dw = lu_solve(lu_factor(K + nonlinear_tangent(model, w, order)), G)
            w = w - dw
            total += 1
            if history[-1] <= rtol and np.linalg.norm(dw) <= rtol * max(np.linalg.norm(w), 1e-300):
                break
        else:
            raise ConvergenceError(
                f"Newton-Raphson did not converge in max_iter = {max_iter} iterations at load step {step}/"
                f"{load_steps}: relative residual {history[-1]:.3e} > rtol = {rtol:g}",
                w,
                history,
            )
    return _solution(model, w, total, history)
