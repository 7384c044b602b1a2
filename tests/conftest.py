"""Shared fixtures.  Tiers: 1 analytic/reference, 2 thesis numbers, 3 adapter class, 4 built FMU."""

from __future__ import annotations

import numpy as np
import pytest

from droopstop import BladeModel
from droopstop.presets import h46_blade, model_blade


def fitted_rate(h, err) -> float:
    """Observed convergence order: slope of log(err) against log(h) by np.polyfit."""
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


@pytest.fixture(scope="session")
def model_blade_model() -> BladeModel:
    return BladeModel(model_blade(), 24)


@pytest.fixture(scope="session")
def h46_model() -> BladeModel:
    return BladeModel(h46_blade(), 24)
