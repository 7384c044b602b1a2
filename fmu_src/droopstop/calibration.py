"""Model-versus-thesis calibration figures for the presets (Tables 3-1 to 3-3).

For a blade model this computes the numbers the thesis prints and their relative errors::

    model_blade: f_hinged[1..6], f_cantilevered[1..6] in Hz (Table 3-2), rigid mode, droop/L
    h46_blade:   omega*_hinged[1..6], omega*_cantilevered[1..6] (Table 3-3), droop/L, Fr (eq. 3.9)

Static droop is the elastic tip deflection on the stop under 1 g, measured from the rigid line at
the actual hinge angle: droop = (w_tip - (L - e) beta) / L (negative = down).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .modal import modes, nondimensional_frequency
from .model import BladeModel, Condition
from .reference import thesis_tables

__all__ = ["CalibrationRow", "calibration", "format_calibration", "static_droop"]


@dataclass(frozen=True)
class CalibrationRow:
    quantity: str
    model: float
    thesis: float
    tolerance: float  # allowed |relative error|, or |absolute error| when ``kind`` is "absolute"
    kind: str = "relative"  # "relative", "absolute" or "below" (model < thesis, tolerance unused)

    @property
    def absolute(self) -> bool:
        return self.kind != "relative"

    @property
    def error(self) -> float:
        if self.absolute:
            return self.model - self.thesis
        return (self.model - self.thesis) / self.thesis

    @property
    def ok(self) -> bool:
        if self.kind == "below":
            return self.model < self.thesis
        return abs(self.error) <= self.tolerance


def static_droop(model: BladeModel) -> float:
    """Elastic static tip droop on the droop stop under gravity, divided by L (negative = down)."""
    w = np.linalg.solve(model.K_c, model.F(Condition.CANTILEVERED))
    b = model.blade
    return float((model.tip_row @ w - (b.length - b.hinge_offset) * model.hinge_angle(w)) / b.length)


def calibration(model: BladeModel, preset: str | None = None) -> list[CalibrationRow]:
    """Rows comparing ``model`` with the thesis targets of ``preset`` (defaults to the blade's name)."""
    T = thesis_tables()
    preset = preset or model.blade.name
    mh = modes(model, Condition.HINGED, 7)
    mc = modes(model, Condition.CANTILEVERED, 6)
    rows: list[CalibrationRow] = []
    if preset == "model_blade":
        t = T["table_3_2_model_blade_frequencies_hz"]
        names = t["hinged"]["modes"]
        rows.append(CalibrationRow("hinged rigid body [Hz] (below)", float(mh.hz[0]), 0.1, 0.0, kind="below"))
        for k in range(1, 7):
            rows.append(CalibrationRow(f"hinged {names[k]} [Hz]", float(mh.hz[k]), t["hinged"]["predicted"][k], 0.05))
        for k in range(6):
            rows.append(
                CalibrationRow(
                    f"cantilevered {t['cantilevered']['modes'][k]} [Hz]",
                    float(mc.hz[k]),
                    t["cantilevered"]["predicted"][k],
                    0.05,
                )
            )
        droop = T["table_3_1_physical_characteristics"]["model_blade"]["static_tip_droop_w_over_L"]
        rows.append(CalibrationRow("static tip droop -w/L", -static_droop(model), droop, 0.005, kind="absolute"))
    elif preset == "h46_blade":
        t = T["table_3_3_nondimensional_frequencies"]
        wh = nondimensional_frequency(mh.omega[1:], model)
        wc = nondimensional_frequency(mc.omega, model)
        for k in range(6):
            rows.append(
                CalibrationRow(f"hinged omega* mode {k + 1}", float(wh[k]), t["hinged"]["h46_predicted"][k], 0.08)
            )
        for k in range(6):
            rows.append(
                CalibrationRow(
                    f"cantilevered omega* mode {k + 1}", float(wc[k]), t["cantilevered"]["h46_predicted"][k], 0.08
                )
            )
        t1 = T["table_3_1_physical_characteristics"]["h46_blade"]
        rows.append(
            CalibrationRow(
                "static tip droop -w/L", -static_droop(model), t1["static_tip_droop_w_over_L"], 0.005, kind="absolute"
            )
        )
        rows.append(CalibrationRow("Froude number (eq. 3.9)", model.blade.froude_number, t1["froude_number"], 0.02))
    else:
        raise ValueError(f"no thesis targets for preset {preset!r}; allowed: 'model_blade', 'h46_blade'")
    return rows


def format_calibration(rows: list[CalibrationRow], title: str = "") -> str:
    """A plain-text table of calibration rows."""
    out = [title] if title else []
    out.append(f"{'quantity':<38} {'model':>10} {'thesis':>10} {'error':>9} {'tol':>7}  ok")
    for r in rows:
        err = f"{r.error:+.4f}" if r.absolute else f"{100 * r.error:+.2f}%"
        tol = {"relative": f"{100 * r.tolerance:.0f}%", "absolute": f"{r.tolerance:.3f}", "below": "<"}[r.kind]
        out.append(f"{r.quantity:<38} {r.model:>10.4g} {r.thesis:>10.4g} {err:>9} {tol:>7}  {'yes' if r.ok else 'NO'}")
    return "\n".join(out)
