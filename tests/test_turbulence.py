"""The frozen turbulence field of harness.turbulence (issue 17, tier 1, ensembles of seeds): its
variance, its one-dimensional spectrum along the wind, its transverse correlation, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.turbulence import SPECTRA, TurbulenceField, correlation, one_dimensional, two_dimensional

L = 10.0  # length scale [m]
DX = L / 32  # the airwake term's default spacing (harness.sources)
SEEDS = range(20)


def _fields(kind, sigma=1.5):
    return [TurbulenceField(kind, sigma, L, seed, (32 * L, 24 * L), DX) for seed in SEEDS]


@pytest.fixture(scope="module", params=SPECTRA)
def ensemble(request):
    return request.param, _fields(request.param)


def test_the_abel_inversion_gives_back_the_one_dimensional_spectrum():
    """The line integral of F_2 through k1 is F_1(k1), to the quadrature's 1e-4."""
    k2 = np.concatenate([-np.geomspace(1e-4, 300, 3000)[::-1], [0.0], np.geomspace(1e-4, 300, 3000)]) / L
    for kind in SPECTRA:
        for k1 in np.array([0.05, 0.2, 1.0, 3.0]) / L:
            line = np.trapezoid(two_dimensional(kind, np.hypot(k1, k2), 1.0, L), k2)
            assert line == pytest.approx(float(one_dimensional(kind, k1, 1.0, L)), rel=5e-4), (kind, k1)


def test_each_one_dimensional_spectrum_holds_sigma_squared():
    k = np.concatenate([np.linspace(0, 1 / L, 20001), np.geomspace(1 / L, 1e7 / L, 200001)[1:]])
    for kind in SPECTRA:
        assert 2 * np.trapezoid(one_dimensional(kind, k, 2.0, L), k) == pytest.approx(4.0, rel=2e-3), kind


def test_the_variance_is_sigma_squared(ensemble):
    kind, fields = ensemble
    var = np.mean([f.values.var() for f in fields])
    assert var == pytest.approx(1.5**2, rel=0.03), kind  # measured: within 1.3 %


def test_the_spectrum_along_the_wind_is_the_model_within_1_db(ensemble):
    """Periodogram along x (the wind), averaged over every grid line and seed, in ten logarithmic
    bands from 0.1 / L to pi / (2 dx) (a quarter of the grid's wavenumbers in cycles, 1 / (4 dx))."""
    kind, fields = ensemble
    f0 = fields[0]
    nx = f0.shape[0]
    k = 2 * math.pi * np.fft.rfftfreq(nx, DX)
    P = np.zeros(len(k))
    for f in fields:
        W = np.fft.rfft(f.values, axis=0) * DX
        P += np.mean(np.abs(W) ** 2, axis=1) / (2 * math.pi * nx * DX)
    P /= len(fields)
    edges = np.geomspace(0.1 / L, math.pi / (2 * DX), 11)
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (k >= lo) & (k < hi)
        if not band.any():
            continue
        measured = P[band].mean()
        model = float(np.mean(one_dimensional(kind, k[band], 1.5, L)))
        db = 10 * math.log10(measured / model)
        assert abs(db) <= 1.0, (kind, lo, hi, db)


def test_the_transverse_correlation_is_the_model(ensemble):
    kind, fields = ensemble
    for sep in (0.25, 0.5, 1.0, 2.0):
        m = int(round(sep * L / DX))
        rho = np.mean([np.mean(f.values * np.roll(f.values, -m, axis=1)) / f.values.var() for f in fields])
        assert rho == pytest.approx(float(correlation(kind, sep * L, L)), abs=0.05), (kind, sep)


def test_the_same_seed_gives_the_same_field_and_others_are_uncorrelated():
    # a domain of 128 L x 64 L: the correlation of two independent fields is then known to about
    # +-0.02 (one standard deviation), so |rho| < 0.05 is a test, not a coin toss
    a = TurbulenceField("von_karman", 1.0, L, 7, (128 * L, 64 * L), L / 4)
    b = TurbulenceField("von_karman", 1.0, L, 7, (128 * L, 64 * L), L / 4)
    assert a.values.tobytes() == b.values.tobytes()
    for seed in (8, 9, 1234):
        c = TurbulenceField("von_karman", 1.0, L, seed, (128 * L, 64 * L), L / 4)
        rho = np.corrcoef(a.values.ravel(), c.values.ravel())[0, 1]
        assert abs(rho) < 0.05, (seed, rho)


def test_sampling_between_grid_points_is_periodic_and_bilinear():
    f = TurbulenceField("dryden", 1.0, L, 3, (16 * L, 8 * L), DX)
    X, Y = f.period
    x, y = np.array([0.0, 3 * DX, 2.5 * DX]), np.array([0.0, 2 * DX, 2 * DX])
    w = f.at(x, y)
    assert w[0] == f.values[0, 0] and w[1] == f.values[3, 2]
    assert w[2] == pytest.approx(0.5 * (f.values[2, 2] + f.values[3, 2]))
    assert np.array_equal(f.at(x + X, y - Y), w)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(spectrum="gauss"), "spectrum 'gauss' is not one of von_karman, dryden, kaimal"),
        (dict(length_scale=0.0), "length scale 0.0 m"),
        (dict(dx=-1.0), "grid spacing -1.0 m"),
    ],
)
def test_bad_field_parameters_are_refused(kwargs, match):
    args = dict(spectrum="dryden", sigma=1.0, length_scale=L, seed=0, extent=(10 * L, 10 * L), dx=DX) | kwargs
    with pytest.raises(ValueError, match=match):
        TurbulenceField(**args)
