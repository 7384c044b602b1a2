"""Bad input to the structural model gets a ValueError naming the field and its value."""

from __future__ import annotations

import math

import pytest

from droopstop import Blade, BladeModel

GOOD = dict(
    length=1.0,
    hinge_offset=0.05,
    stations=[0.0, 0.2, 1.0],
    EI=[10.0, 5.0, 5.0],
    mass_per_length=[1.0, 0.5, 0.5],
    thickness=[0.01, 0.01, 0.01],
)


def make(**kw):
    d = dict(GOOD)
    d.update(kw)
    return Blade(**d)


def test_good_blade_builds():
    assert BladeModel(make(), 8).n_dof > 0


@pytest.mark.parametrize(
    "kw, pattern",
    [
        (dict(length=-1.0), r"length must be > 0 m, got -1\.0"),
        (dict(length=0.0), r"length must be > 0 m, got 0\.0"),
        (dict(length=math.nan), r"length must be finite, got nan"),
        (dict(EI=[10.0, -5.0, 5.0]), r"EI must be > 0 N m\^2 everywhere, got -5\.0 at station 0\.2"),
        (dict(EI=[0.0, 5.0, 5.0]), r"EI must be > 0 N m\^2 everywhere, got 0\.0 at station 0\.0"),
        (dict(mass_per_length=[1.0, 0.5, -0.5]), r"mass_per_length must be > 0 kg/m everywhere, got -0\.5"),
        (dict(mass_per_length=[1.0, 0.0, 0.5]), r"mass_per_length must be > 0 kg/m everywhere, got 0\.0"),
        (dict(thickness=[0.01, 0.0, 0.01]), r"thickness must be > 0 m everywhere, got 0\.0"),
        (dict(hinge_offset=1.5), r"hinge_offset must lie inside the blade, 0 < e < L = 1 m, got 1\.5"),
        (dict(hinge_offset=0.0), r"hinge_offset must lie inside the blade.*got 0\.0"),
        (dict(hinge_offset=-0.1), r"hinge_offset must lie inside the blade.*got -0\.1"),
        (
            dict(stations=[0.0, 0.6, 0.4, 1.0], EI=[1.0] * 4, mass_per_length=[1.0] * 4, thickness=[1.0] * 4),
            r"stations must be non-decreasing \(monotonic\), got 0\.6 followed by 0\.4",
        ),
        (dict(stations=[0.0, 0.2, 0.9]), r"stations must run from 0 to length"),
        (dict(EI=[10.0, math.nan, 5.0]), r"EI must be finite, got"),
        (dict(mass_per_length=[1.0, math.inf, 0.5]), r"mass_per_length must be finite"),
        (dict(thickness=[0.01, math.nan, 0.01]), r"thickness must be finite"),
        (dict(stations=[0.0, math.nan, 1.0]), r"stations must be finite"),
        (dict(hinge_offset=math.nan), r"hinge_offset must be finite, got nan"),
        (dict(EI=[10.0, 5.0]), r"EI must be a 1-D table of 3 values"),
        (dict(droop_stop_angle=math.nan), r"droop_stop_angle must be finite"),
        (dict(flap_stop_angle=-0.1), r"flap_stop_angle must be in \(droop_stop_angle = 0"),
        (dict(stop_stiffness_factor=0.0), r"stop_stiffness_factor must be > 0, got 0\.0"),
    ],
)
def test_blade_refuses_bad_input(kw, pattern):
    with pytest.raises(ValueError, match=pattern):
        make(**kw)


@pytest.mark.parametrize("n", [0, 3, -2, 2.5])
def test_too_few_elements(n):
    with pytest.raises(ValueError, match=rf"n_elements must be an integer >= 4, got {n!r}"):
        BladeModel(make(), n)


def test_too_few_elements_for_the_breakpoints():
    blade = make(stations=[0.0, 0.1, 0.2, 0.3, 0.5, 1.0], EI=[1.0] * 6, mass_per_length=[1.0] * 6, thickness=[1.0] * 6)
    with pytest.raises(ValueError, match=r"n_elements must be an integer >= 6 .*got 5"):
        BladeModel(blade, 5)
