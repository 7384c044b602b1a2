"""Tier 2: calibrated presets against Tables 3-1 to 3-3 (also printed by `make demo`)."""

from __future__ import annotations

import pytest

from droopstop import BladeModel
from droopstop.calibration import calibration, format_calibration
from droopstop.presets import get_preset


@pytest.mark.parametrize("name", ["model_blade", "h46_blade"])
@pytest.mark.parametrize("n_el", [24, 40])
def test_preset_meets_thesis_targets(name, n_el):
    rows = calibration(BladeModel(get_preset(name), n_el), name)
    bad = [r for r in rows if not r.ok]
    assert not bad, format_calibration(bad)
    assert len(rows) == (14 if name == "model_blade" else 14)


def test_model_blade_specifics():
    rows = {r.quantity: r for r in calibration(BladeModel(get_preset("model_blade"), 24))}
    assert rows["hinged rigid body [Hz] (below)"].model < 0.1
    assert abs(rows["static tip droop -w/L"].model - 0.04) <= 0.005


def test_h46_froude_number():
    assert get_preset("h46_blade").froude_number == pytest.approx(0.342, rel=0.01)


def test_unknown_preset_is_refused():
    with pytest.raises(ValueError, match="unknown blade preset 'x46'.*allowed"):
        get_preset("x46")
