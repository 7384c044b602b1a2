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


# ---------------------------------------------------------------------------- the airwake term
def _airwake(*extra):
    from harness.sources import Airwake, AirwakeTerm

    terms = [AirwakeTerm("uniform", -0.05), AirwakeTerm("half_disk", -0.25), AirwakeTerm("gust", -0.2, 1.0, 3.0)]
    return Airwake(20.0, 30.0, terms + list(extra))


def test_zero_intensity_is_the_deterministic_airwake_bit_for_bit():
    from harness.sources import AirwakeTerm

    plain, zero = _airwake(), _airwake(AirwakeTerm("turbulence", 0.0, length_scale=15.0, seed=3))
    rng = np.random.default_rng(0)
    r = np.linspace(0.4, 7.5, 15)
    for _ in range(200):
        t, psi = float(rng.uniform(0, 15)), float(rng.uniform(0, 7))
        a, b = plain.vertical(t, r, psi, (5.0, 0.0), 7.77), zero.vertical(t, r, psi, (5.0, 0.0), 7.77)
        assert a.tobytes() == b.tobytes()


def test_the_field_is_frozen_and_moves_with_the_wind():
    """A point p sees at t + dt what the point p - U dt saw at t: the blades of a rotor and both
    rotors of a tandem sample one field, correlated in space and time."""
    from harness.sources import Airwake, AirwakeTerm

    term = AirwakeTerm("turbulence", 0.15, length_scale=15.0, spectrum="dryden", seed=5)
    aw = Airwake(20.0, 30.0, [term])
    d = aw.direction
    r = np.array([3.0])
    hub = np.array([5.0, 0.0])
    for psi in (0.3, 2.0, 4.0):
        p = hub + r[0] * np.array([np.cos(psi), np.sin(psi)])
        upwind = p - 20.0 * 0.5 * d  # where the air at p at t = 1.5 s was at t = 1.0 s
        w_now = aw.vertical(1.5, r, psi, hub, 7.77)
        rel = upwind - hub
        w_before = aw.vertical(1.0, np.array([np.hypot(*rel)]), float(np.arctan2(rel[1], rel[0])), hub)
        assert w_now[0] == pytest.approx(w_before[0], rel=1e-9, abs=1e-12)
    assert float(np.std([aw.vertical(t, r, 1.0, hub)[0] for t in np.linspace(0, 30, 3001)])) > 0.5 * 0.15 * 20.0


@pytest.mark.parametrize(
    "entry, key, expect",
    [
        ("intensity = -0.1", "airwake[0].intensity = -0.1", "a number in [0, 1]"),
        ("length_scale = 0", "airwake[0].length_scale = 0", "a number in (0, 1000]"),
        ('spectrum = "gauss"', "airwake[0].spectrum = 'gauss'", "'von_karman', 'dryden', 'kaimal'"),
        ("seed = -3", "airwake[0].seed = -3", "an integer in [0,"),
        ("seed = 1.5", "airwake[0].seed = 1.5", "has the wrong type"),
    ],
)
def test_bad_turbulence_entries_exit_2_with_the_key_and_the_range(tmp_path, capsys, entry, key, expect):
    from harness.cli import main

    path = tmp_path / "t.toml"
    path.write_text(
        '[scenario]\nname = "t"\nkind = "engage"\n[run]\nstop_time = 0.01\nstep = 0.005\n'
        f'[wind]\nspeed_kt = 20\n[[airwake]]\nkind = "turbulence"\n{entry}\n'
    )
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert key in err and expect in err and str(path) in err, err


def test_both_rotors_of_a_tandem_sample_one_field():
    """The fore and the aft rotor (hubs 10 m apart) see the same value at the same point and time."""
    from harness.sources import Airwake, AirwakeTerm

    aw = Airwake(25.0, 45.0, [AirwakeTerm("turbulence", 0.2, length_scale=15.0, seed=9)])
    aft, fore = np.array([5.0, 0.0]), np.array([-5.0, 0.0])
    point = np.array([0.0, 3.0])  # inside both disks (R = 7.77 m)
    for t in (0.0, 2.5, 7.0):
        w = []
        for hub in (aft, fore):
            rel = point - hub
            w.append(aw.vertical(t, np.array([np.hypot(*rel)]), float(np.arctan2(rel[1], rel[0])), hub)[0])
        assert w[0] == pytest.approx(w[1], rel=1e-12, abs=1e-12) and w[0] != 0.0
