"""Tier 1: assembly invariants, output operators, stop spring, modal utilities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from droopstop import Blade, BladeModel, PointMass, mac, modes, nondimensional_frequency
from droopstop.presets import model_blade


def rigid_translation(model):
    full = np.zeros(model.mesh.n_dof)
    for node in range(model.mesh.n_nodes):
        full[model.mesh.w_dof(node)] = 1.0
    return full


def rigid_root_rotation(model):
    m = model.mesh
    full = np.zeros(m.n_dof)
    for node in range(m.n_nodes):
        full[m.w_dof(node)] = m.nodes[node]
        full[m.slope_dof(node, "in")] = 1.0
        full[m.slope_dof(node, "out")] = 1.0
    return full


@pytest.mark.parametrize("n_el", [6, 13, 30])
def test_mass_matrix_reproduces_total_mass_and_first_moment(n_el):
    blade = model_blade()
    model = BladeModel(blade, n_el)
    m = blade.mass_table
    breaks = blade.breakpoints
    mass = sum(quad(m, a, b)[0] for a, b in zip(breaks[:-1], breaks[1:]))
    moment = sum(quad(lambda x: x * m(x), a, b)[0] for a, b in zip(breaks[:-1], breaks[1:]))
    mass += sum(p.mass for p in blade.point_masses)
    moment += sum(p.mass * p.x for p in blade.point_masses)
    u, r = rigid_translation(model), rigid_root_rotation(model)
    assert u @ model.M_full @ u == pytest.approx(mass, rel=1e-12)
    assert u @ model.M_full @ r == pytest.approx(moment, rel=1e-12)
    assert model.total_mass == pytest.approx(mass, rel=1e-12)
    # a rigid motion of the whole (unconstrained) beam stores no strain energy
    assert abs(r @ model.K_full @ r) < 1e-9 * np.abs(model.K_full).max()


def test_rigid_hinge_rotation_stores_no_strain_energy(model_blade_model):
    m = model_blade_model
    w = m.rigid_rotation(0.1)
    assert m.hinge_angle(w) == pytest.approx(0.1)
    scale = 0.5 * np.abs(m.K_h).max() * (w @ w)
    assert m.strain_energy(w) < 1e-12 * scale
    # ... but on the stop it compresses the spring: 1/2 K_beta beta^2
    assert 0.5 * w @ m.K_c @ w == pytest.approx(0.5 * m.K_beta * 0.1**2, rel=1e-9)


def test_stop_spring_adds_exactly_K_beta_to_the_hinge_pair(model_blade_model):
    m = model_blade_model
    b = m.blade
    iv_a = m.constraints.free.tolist().index(m.mesh.slope_dof(m.mesh.hinge_node, "out"))
    iv_b = m.constraints.free.tolist().index(m.mesh.slope_dof(m.mesh.hinge_node, "in"))
    D = m.K_c - m.K_h
    expected = np.zeros_like(D)
    expected[iv_a, iv_a] = expected[iv_b, iv_b] = m.K_beta
    expected[iv_a, iv_b] = expected[iv_b, iv_a] = -m.K_beta
    np.testing.assert_array_equal(D, expected)
    # K_beta = 1e6 x static weight moment of the outboard blade about the hinge (eq. 2.16)
    e, g = b.hinge_offset, b.gravity
    S = quad(lambda x: (x - e) * b.mass_table(x) * g, e, b.breakpoints[2])[0]
    S += quad(lambda x: (x - e) * b.mass_table(x) * g, b.breakpoints[2], b.length)[0]
    S += sum(p.mass * g * (p.x - e) for p in b.point_masses)
    assert m.K_beta == pytest.approx(1e6 * S, rel=1e-10)
    # load vector: +K_beta beta_DS on w'_a and -K_beta beta_DS on w'_b (Fig. 2-3)
    Fs = m.stop_load(0.03)
    assert Fs[iv_a] == pytest.approx(m.K_beta * 0.03) and Fs[iv_b] == pytest.approx(-m.K_beta * 0.03)
    assert np.count_nonzero(Fs) == 2


def test_gravity_load_is_the_weight(model_blade_model):
    m = model_blade_model
    u = rigid_translation(m)
    assert u @ m.F_g_full == pytest.approx(-m.total_mass * m.blade.gravity, rel=1e-12)


def cubic_state(model, c):
    """Nodal values of w(x) = c (x - e)^3 outboard, 0 inboard, which Hermite cubics reproduce exactly."""
    mesh, e = model.mesh, model.blade.hinge_offset
    full = np.zeros(mesh.n_dof)
    for node in range(mesh.hinge_node, mesh.n_nodes):
        x = mesh.nodes[node]
        full[mesh.w_dof(node)] = c * (x - e) ** 3
        full[mesh.slope_dof(node, "out")] = 3 * c * (x - e) ** 2
    return model.constraints.reduce_vector(full)


@given(x=st.floats(0.05, 1.0), c=st.floats(-2.0, 2.0))
@settings(max_examples=40, deadline=None)
def test_strain_and_displacement_operators(model_blade_model, x, c):
    m = model_blade_model
    e, L = m.blade.hinge_offset, m.blade.length
    xs = e + x * (L - e)
    w = cubic_state(m, c)
    h = float(m.blade.thickness_table(xs))
    assert m.strain_row(xs) @ w == pytest.approx(-0.5 * h * 6 * c * (xs - e), rel=1e-9, abs=1e-12)
    assert m.displacement_row(xs) @ w == pytest.approx(c * (xs - e) ** 3, rel=1e-9, abs=1e-15)
    assert m.tip_row @ w == pytest.approx(c * (L - e) ** 3, rel=1e-12)


def test_the_rows_of_many_stations_are_each_stations_row_to_the_bit(model_blade_model):
    """BladeModel.shape_rows (the aerodynamic stations' and the gauges' rows in one evaluation) is
    the stack of each station's own row, bit for bit and stored by rows as the stack is (a
    product's last bits depend on its operands' layout), at nodes, ends and between."""
    m = model_blade_model
    xs = np.concatenate([np.linspace(0.0, m.blade.length, 41), m.mesh.nodes[[1, 4, -1]]])
    for d in (0, 1, 2):
        rows, stack = m.shape_rows(xs, d), np.vstack([m._shape_row(x, d) for x in xs])
        assert rows.flags.c_contiguous and np.array_equal(rows.view(np.int64), stack.view(np.int64)), d
    rows, stack = m.strain_rows(xs), np.vstack([m.strain_row(x) for x in xs])
    assert rows.flags.c_contiguous and np.array_equal(rows.view(np.int64), stack.view(np.int64))
    with pytest.raises(ValueError, match="outside the mesh"):
        m.shape_rows([0.5, 2 * m.blade.length], 0)


def test_modes_are_mass_normalised_and_mac(model_blade_model):
    m = model_blade_model
    for cond in ("hinged", "cantilevered"):
        b = modes(m, cond, 8)
        np.testing.assert_allclose(b.phi.T @ m.M @ b.phi, np.eye(8), atol=1e-10)
        np.testing.assert_allclose(b.phi.T @ m.K(cond) @ b.phi, np.diag(b.omega**2), atol=1e-6 * b.omega[-1] ** 2)
        A = mac(b.phi, b.phi)
        assert np.all((A >= 0) & (A <= 1 + 1e-12))
        np.testing.assert_allclose(np.diag(A), 1.0)
    h, c = modes(m, "hinged", 7), modes(m, "cantilevered", 6)
    assert h.hz[0] < 0.1  # rigid-body mode
    cross = mac(h.phi[:, 1:], c.phi)
    assert cross.shape == (6, 6) and np.all(cross <= 1)


def test_nondimensional_frequency_matches_table_3_3_conversion():
    blade = model_blade()
    # Table 3-2 -> 3-3: 9.3 Hz hinged 1st bending is 8.1, 3.0 Hz cantilevered is 2.6
    assert nondimensional_frequency(2 * np.pi * 9.3, blade) == pytest.approx(8.1, abs=0.06)
    assert nondimensional_frequency(2 * np.pi * 3.0, blade) == pytest.approx(2.6, abs=0.06)


def test_point_mass_adds_to_mass_and_weight():
    base = Blade.uniform(1.0, 10.0, 0.5, 0.01, hinge_offset=0.1)
    heavy = base.with_(point_masses=(PointMass(0.7, 0.2),))
    m0, m1 = BladeModel(base, 10), BladeModel(heavy, 10)
    assert m1.total_mass - m0.total_mass == pytest.approx(0.2)
    assert m1.static_weight_moment - m0.static_weight_moment == pytest.approx(0.2 * base.gravity * 0.6)
    assert 0.7 in m1.mesh.nodes
