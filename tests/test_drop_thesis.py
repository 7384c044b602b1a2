"""Tier 2: drop tests against the thesis (sections 4.2-4.4, thesis-tables.json published peaks).

Two groups of runs on the model_blade preset with the measured (Table 3-4 corrected) modal damping:

* converged settings: physical space, swap_on and exact with 8 modes, swap_off with all modes;
  these must meet the published peaks and agree with one another within 5 %;
* the thesis's mode counts: 4 for swap_on and exact (the method users get), 6 for swap_off, and 4
  for the thesis's own swap-on algorithm (swap_on_thesis, exact_thesis).  All meet the published tip
  deflection, strains and snap-up.  swap_on and exact with 4 modes also meet the first rebound at
  5.2 deg; the thesis's algorithms and swap_off/6 rebound 0.63-0.66 deg there, 0.54 deg below the
  published 1.2 deg and just outside the 0.5 deg band, which is asserted as a known shortfall (see
  benchmarks/PEAKS.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from droopstop.drop import simulate_drop
from droopstop.reference import thesis_tables
from droopstop.units import DEG

PUB = thesis_tables()["drop_tests_published_analytic_peaks"]
CONVERGED = [("physical", None, 2e-5), ("swap_off", 49, 2e-5), ("swap_on", 8, None), ("exact", 8, None)]
THESIS_SETTINGS = [("swap_off", 6, None), ("swap_on", 4, None), ("exact", 4, None)]
THESIS_ALGORITHMS = [("swap_on_thesis", 4, None), ("exact_thesis", 4, None)]
SHORTFALL = [("swap_off", 6, None), *THESIS_ALGORITHMS]
ANGLES = ("2.6", "5.2")


@pytest.fixture(scope="module")
def runs(model_blade_model):
    out = {}
    for angle in ANGLES:
        for method, n, dt in CONVERGED + THESIS_SETTINGS + THESIS_ALGORITHMS:
            r = simulate_drop(
                model_blade_model.blade,
                float(angle) * DEG,
                method,
                n,
                "modal",
                t_end=0.45,
                output_dt=5e-4,
                dt=dt,
                model=model_blade_model,
            )
            assert r.ok, r.message
            out[(angle, method, n)] = r.peaks()
    return out


def check_published(p, angle, rebound=True):
    pub = PUB[f"{angle}_deg"]
    assert p["max_down_tip_over_L"] == pytest.approx(pub["max_tip_deflection_w_over_L"], rel=0.08)
    np.testing.assert_allclose(np.array(p["max_strain"]) * 1e6, pub["max_strain_microstrain"], rtol=0.15)
    if rebound:
        assert abs(p["first_rebound_deg"] - pub["first_rebound_deg"]) <= 0.5
    if angle == "2.6":
        assert p["snap_up_over_L"] == pytest.approx(pub["snap_up_w_over_L"], abs=0.003)
        assert p["snap_up_time_s"] == pytest.approx(pub["snap_up_time_s"], abs=0.01)
        assert p["first_rebound_time_s"] == pytest.approx(pub["first_rebound_time_s"], abs=0.02)


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("method, n, dt", CONVERGED, ids=[f"{m}-{n}" for m, n, _ in CONVERGED])
def test_converged_methods_meet_published_peaks(runs, angle, method, n, dt):
    check_published(runs[(angle, method, n)], angle)


@pytest.mark.parametrize("angle", ANGLES)
def test_converged_methods_agree_within_5_percent(runs, angle):
    ps = [runs[(angle, m, n)] for m, n, _ in CONVERGED]
    for key in ("max_down_tip_over_L", "first_rebound_deg"):
        vals = np.array([p[key] for p in ps])
        assert np.ptp(vals) <= 0.05 * np.abs(vals).mean(), (key, vals)
    strains = np.array([p["max_strain"] for p in ps])
    assert np.all(np.ptp(strains, axis=0) <= 0.05 * strains.mean(axis=0)), strains


ALL_4 = THESIS_SETTINGS + THESIS_ALGORITHMS


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("method, n, dt", ALL_4, ids=[f"{m}-{n}" for m, n, _ in ALL_4])
def test_thesis_settings_meet_published_peaks(runs, angle, method, n, dt):
    check_published(runs[(angle, method, n)], angle, rebound=angle == "2.6")


@pytest.mark.parametrize("method", ["swap_on", "exact"])
def test_swap_on_with_4_modes_meets_the_first_rebound_at_5_2_deg(runs, method):
    p = runs[("5.2", method, 4)]
    assert abs(p["first_rebound_deg"] - PUB["5.2_deg"]["first_rebound_deg"]) <= 0.5


@pytest.mark.xfail(strict=True, reason="known shortfall: truncated modal impact rebounds 0.54-0.57 deg low at 5.2 deg")
@pytest.mark.parametrize("method, n, dt", SHORTFALL, ids=[f"{m}-{n}" for m, n, _ in SHORTFALL])
def test_thesis_algorithms_first_rebound_at_5_2_deg(runs, method, n, dt):
    p = runs[("5.2", method, n)]
    assert abs(p["first_rebound_deg"] - PUB["5.2_deg"]["first_rebound_deg"]) <= 0.5


@pytest.mark.parametrize("newmark, exact", [("swap_on", "exact"), ("swap_on_thesis", "exact_thesis")])
def test_exact_and_newmark_are_the_same_model(runs, newmark, exact):
    for angle in ANGLES:
        a, b = runs[(angle, newmark, 4)], runs[(angle, exact, 4)]
        assert a["max_down_tip_over_L"] == pytest.approx(b["max_down_tip_over_L"], rel=2e-3)
        np.testing.assert_allclose(a["max_strain"], b["max_strain"], rtol=5e-3)


def test_second_rebound_at_5_2_deg_is_the_larger_one(runs):
    """Thesis 4.4.3: the first rebound decreases (1.2 deg) and the second increases (2.5 deg)."""
    for method, n, _ in CONVERGED:
        p = runs[("5.2", method, n)]
        big = [a for t, a in p["rebounds_deg"] if 0.3 < t < 0.45]
        assert big and max(big) > 2 * p["first_rebound_deg"], (method, p["rebounds_deg"])
        assert max(big) == pytest.approx(PUB["5.2_deg"]["second_rebound_deg"], abs=0.5)
