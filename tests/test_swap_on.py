"""Tier 1: swap_on (droopstop.methods.SwapOn) against converged physical space, and its invariants.

* drops of the model blade from 2.6 to 9.7 deg: the main rebound (the highest hinge angle within
  0.15 s after the first contact) within 0.3 deg of physical space at 2e-5 s (converged: 1e-5 s gives
  the same to 0.001 deg), the peak tip and strains close to it;
* the stop moment from the constrained equations is the exact static reaction for any number of
  modes (the weight moment about the hinge at rest; with rotation, the penalty model's reaction);
* no switch creates energy, and the energy books close;
* a release is exact: the physical state is the same on both sides of it.
"""

from __future__ import annotations

import numpy as np
import pytest

from droopstop.build import build_unit
from droopstop.drop import simulate_drop
from droopstop.dynamics import DROOP, FREE, Config, ImpactSystem
from droopstop.units import DEG

ANGLES = (2.6, 4.0, 5.2, 7.6, 9.7)


@pytest.fixture(scope="module")
def physical_drops(model_blade_model):
    return {
        a: simulate_drop(model_blade_model.blade, a * DEG, "physical", None, "modal", t_end=0.25, output_dt=5e-4,
                         dt=2e-5, model=model_blade_model)
        for a in ANGLES
    }


@pytest.mark.parametrize("method", ["swap_on", "exact"])
@pytest.mark.parametrize("angle", ANGLES)
def test_the_main_rebound_is_that_of_physical_space(physical_drops, model_blade_model, method, angle):
    """Measured (swap_on/4 - physical): main rebound +0.005, -0.065, +0.005, -0.002, 0.000 deg, tip
    within 0.17 %, strains within 1.7 % but for the 0.3 L gauge at 4 deg (+5.0 %: its peak is in the
    chatter after the first contact); the thesis's algorithm (swap_on_thesis/4): main rebound -0.04,
    -1.07, -0.24, -0.16, -0.10 deg, tip up to +7.5 %, strains down to -12 %."""
    ref = physical_drops[angle]
    r = simulate_drop(model_blade_model.blade, angle * DEG, method, 4, "modal", t_end=0.25, output_dt=5e-4,
                      model=model_blade_model)
    assert r.ok and ref.ok
    p, q = r.peaks(), ref.peaks()
    assert abs(p["main_rebound_deg"] - q["main_rebound_deg"]) <= 0.3, (p["main_rebound_deg"], q["main_rebound_deg"])
    assert p["max_down_tip_over_L"] == pytest.approx(q["max_down_tip_over_L"], rel=0.01)
    np.testing.assert_allclose(p["max_strain"], q["max_strain"], rtol=0.06)
    # no switch creates energy; the books close
    scale = r.meta["initial_energy"] - r.meta["rest_energy"]
    assert min(e.energy_jump for e in r.events) > -1e-12 * scale
    assert np.ptp(r.total_energy) < 1e-9 * scale


def test_the_thesis_algorithm_misses_the_main_rebound_at_4_deg(physical_drops, model_blade_model):
    """What the fix is for: swap_on_thesis/4 never leaves the stop after the first contact at 4 deg."""
    r = simulate_drop(model_blade_model.blade, 4.0 * DEG, "swap_on_thesis", 4, "modal", t_end=0.25, output_dt=5e-4,
                      model=model_blade_model)
    assert physical_drops[4.0].peaks()["main_rebound_deg"] - r.peaks()["main_rebound_deg"] > 1.0


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_at_rest_the_stop_moment_is_the_weight_moment_for_any_mode_count(model_blade_model, n):
    unit = build_unit(model_blade_model.blade, method="swap_on", n_modes=n, initial="rest", model=model_blade_model)
    out = unit.solver.outputs()
    assert unit.solver.contact == DROOP
    assert out["stop_moment"] == pytest.approx(model_blade_model.static_weight_moment, rel=1e-9)
    assert out["hinge_angle"] == pytest.approx(model_blade_model.blade.droop_stop_angle, abs=1e-12)
    assert out["stop_energy"] == pytest.approx(0.0, abs=1e-20)  # a rigid stop stores nothing


@pytest.mark.parametrize("n", [4, 8])
@pytest.mark.parametrize("omega", [2.0, 6.0, 10.0])
def test_rotating_at_rest_the_stop_moment_is_the_reaction_of_the_full_model(h46_model, omega, n):
    """The penalty model's static reaction K_beta (beta_DS - beta), K_c(Omega) w = F_g + K_beta beta_DS e
    in physical space, up to the H-46's lift-off (10.4 rad/s).  swap_on's agrees within 2e-5 of the
    weight moment for 4 and 8 modes alike (measured 0.7e-5..1.8e-5 relative): the difference is the
    penalty spring's compliance (1e-6 rad), not truncation."""
    m = h46_model
    w = np.linalg.solve(m.K_c + omega**2 * m.K_G, m.F_g + m.stop_load(m.blade.droop_stop_angle))
    exact = -m.K_beta * (m.hinge_angle(w) - m.blade.droop_stop_angle)
    assert exact > 0  # still on the stop
    system = ImpactSystem(m, "swap_on", n)
    system.set_config(Config(omega))
    ph = system.phases[DROOP]
    x = np.linalg.solve(ph.K, ph.f)
    got = system.outputs(DROOP, x, np.zeros_like(x))["stop_moment"]
    assert abs(got - exact) <= 2e-5 * m.static_weight_moment


def test_a_release_keeps_the_physical_state(h46_model):
    system = ImpactSystem(h46_model, "swap_on", 4)
    rng = np.random.default_rng(3)
    ph = system.phases[DROOP]
    x, v = rng.normal(size=ph.n) * 1e-3, rng.normal(size=ph.n) * 1e-2
    w, wd = system.physical(DROOP, x, v)
    x2, v2, _, e0, e1 = system.switch(DROOP, FREE, x, v)
    w2, wd2 = system.physical(FREE, x2, v2)
    assert np.abs(w2 - w).max() <= 1e-14 * np.abs(w).max()
    assert np.abs(wd2 - wd).max() <= 1e-14 * np.abs(wd).max()
    assert e1 <= e0
    # and a contact is the M-orthogonal projection on the locked hinge: the hinge stops, no energy is
    # made (a free state at the stop angle: a locked state released, moving with a random velocity)
    xf, _ = system.transfer(DROOP, FREE, x, v)
    vf = rng.normal(size=system.phases[FREE].n) * 1e-2
    xs, vs, rate, e0, e1 = system.switch(FREE, DROOP, xf, vf)
    ws, wds = system.physical(DROOP, xs, vs)
    assert abs(rate) > 1e-3 and abs(h46_model.hinge_angle(wds)) < 1e-12 * abs(rate)
    assert np.abs(ws - w).max() <= 1e-14 * np.abs(w).max()
    assert e1 <= e0
