"""Calibrated blade presets reconstructed from Keller (1997) Table 3-1 to 3-3.

The thesis prints only root values (EI_0, rho A_0), length, material and the resulting frequencies.
Each preset is a small parametric family (stiff hub, outboard blade, hinge offset, tip mass) whose
parameters were fitted to the thesis frequencies and static droop by :mod:`droopstop.presets.fit`;
the fitted numbers live in ``params.json`` and the fit report in ``FIT.md`` next to this file.

Imperial thesis values are converted to SI here and only here (through :mod:`droopstop.units`).
"""

from __future__ import annotations

import json
from importlib import resources

from ..blade import Blade, PointMass
from ..units import (
    DEG,
    FT,
    G_THESIS,
    IN,
    LBF_IN2,
    PSI,
    RPM,
    weight_density_to_mass_density,
    weight_per_length_to_mass,
)

__all__ = [
    "PRESETS",
    "get_preset",
    "model_blade",
    "h46_blade",
    "load_params",
    "THESIS",
    "ROTOR",
    "rotor_defaults",
    "STOPS",
    "stop_angles",
]

#: Table 3-1 values as printed (imperial), converted once below.
THESIS = {
    "model_blade": {
        "E_psi": 10.0e6,
        "weight_density_lb_per_in3": 0.0955,
        "thickness_in": 0.125,
        "length_ft": 3.28,
        "EI0_lb_in2": 0.089e6,
        "rhoA0_lb_per_in": 0.275,
        "droop_stop_angle_deg": 0.0,
    },
    "h46_blade": {
        "length_ft": 25.5,
        "EI0_lb_in2": 569.0e6,
        "rhoA0_lb_per_in": 6.79,
        "droop_stop_angle_deg": -1.25,
        "flap_stop_angle_deg": 1.5,
        # NACA 0012-like section of 18.25 in chord (public figure, not from the thesis): t = 0.12 c
        "outboard_thickness_in": 0.12 * 18.25,
    },
}


# Read once at import: an FMU host may delete the folder the package was imported from (FMPy
# removes its extraction folder after a run) while the module stays imported.
_PARAMS_TEXT = resources.files(__package__).joinpath("params.json").read_text()


def load_params() -> dict:
    """Fitted preset parameters from ``params.json`` (dimensionless, see FIT.md)."""
    return json.loads(_PARAMS_TEXT)


def model_blade(params: dict | None = None, **overrides) -> Blade:
    """The 1/8-scale 6061-T6 aluminium model blade.

    Parameterisation (fitted): a uniform hub 0 <= x <= x_hub with the Table 3-1 root values
    EI_0, rho A_0, then a uniform strip of width b and the Table 3-1 thickness h = 0.125 in
    (EI = E b h^3 / 12, rho A = rho b h), hinge at e, tip mass m_tip (accelerometer).
    The hub's strain thickness is the equivalent solid thickness (12 EI_0 / (E b))^(1/3).
    """
    p = dict(load_params()["model_blade"] if params is None else params)
    t = THESIS["model_blade"]
    L = t["length_ft"] * FT
    E = t["E_psi"] * PSI
    rho = weight_density_to_mass_density(t["weight_density_lb_per_in3"])
    h = t["thickness_in"] * IN
    EI0 = t["EI0_lb_in2"] * LBF_IN2
    m0 = weight_per_length_to_mass(t["rhoA0_lb_per_in"])
    b = p["strip_width_in"] * IN
    EIs, ms = E * b * h**3 / 12.0, rho * b * h
    xh = p["hub_end_over_L"] * L
    h_hub = (12.0 * EI0 / (E * b)) ** (1.0 / 3.0)
    kw = dict(
        length=L,
        hinge_offset=p["hinge_offset_over_L"] * L,
        stations=[0.0, xh, xh, L],
        EI=[EI0, EI0, EIs, EIs],
        mass_per_length=[m0, m0, ms, ms],
        thickness=[h_hub, h_hub, h, h],
        point_masses=(PointMass(L, p["tip_mass_g"] * 1e-3),),
        droop_stop_angle=t["droop_stop_angle_deg"] * DEG,
        gravity=G_THESIS,
        name="model_blade",
    )
    kw.update(overrides)
    return Blade(**kw)


def h46_blade(params: dict | None = None, **overrides) -> Blade:
    """The full-scale H-46 blade (Table 3-1), reconstructed.

    Parameterisation (fitted): uniform hub 0 <= x <= x_hub with EI_0, rho A_0; outboard blade
    with EI and rho A linear from (r_EI EI_0, r_m rho A_0) at the hub end to
    (r_EI t_EI EI_0, r_m t_m rho A_0) at the tip; hinge at e; tip mass mu_tip rho A_0 L.
    The droop stop is at -1.25 deg, the flap stop at +1.5 deg (thesis Fig. 1-4 text).
    """
    p = dict(load_params()["h46_blade"] if params is None else params)
    t = THESIS["h46_blade"]
    L = t["length_ft"] * FT
    EI0 = t["EI0_lb_in2"] * LBF_IN2
    m0 = weight_per_length_to_mass(t["rhoA0_lb_per_in"])
    xh = p["hub_end_over_L"] * L
    rEI, rm = p["outboard_EI_ratio"], p["outboard_mass_ratio"]
    h_out = t["outboard_thickness_in"] * IN
    kw = dict(
        length=L,
        hinge_offset=p["hinge_offset_over_L"] * L,
        stations=[0.0, xh, xh, L],
        EI=[EI0, EI0, rEI * EI0, rEI * p["tip_EI_taper"] * EI0],
        mass_per_length=[m0, m0, rm * m0, rm * p["tip_mass_taper"] * m0],
        thickness=[2.0 * h_out, 2.0 * h_out, h_out, h_out],
        point_masses=(PointMass(L, p["tip_mass_over_rhoA0_L"] * m0 * L),),
        droop_stop_angle=t["droop_stop_angle_deg"] * DEG,
        flap_stop_angle=t["flap_stop_angle_deg"] * DEG,
        gravity=G_THESIS,
        name="h46_blade",
    )
    kw.update(overrides)
    return Blade(**kw)


PRESETS = {"model_blade": model_blade, "h46_blade": h46_blade}

#: Rotor and section data that are NOT in the thesis (documented defaults, SI):
#:
#: * h46_blade: 264 rpm at 100 %NR, chord 18.25 in, 3 blades per rotor (public figures for the
#:   CH-46 Sea Knight, not verified against a primary source here; the thesis gives none of them);
#:   the NACA 0012-like polar is :data:`droopstop.aero.NACA0012_LIKE`.
#: * model_blade: the 1/8 model was only drop-tested.  Its nominal speed is the H-46's Froude-scaled
#:   (same Omega^2 R / g): 264 rpm x sqrt(8) = 746.7 rpm; its chord is the strip width of the fit.
ROTOR = {
    "h46_blade": {"nominal_speed": 264.0 * RPM, "chord": 18.25 * IN, "n_blades": 3},
    "model_blade": {
        "nominal_speed": 264.0 * RPM * 8**0.5,
        "chord": load_params()["model_blade"]["strip_width_in"] * IN,
        "n_blades": 3,
    },
}


def rotor_defaults(name: str) -> dict:
    """Nominal rotor speed [rad/s], chord [m] and blade count of a preset (see :data:`ROTOR`)."""
    if name not in ROTOR:
        raise ValueError(f"unknown blade preset {name!r}; allowed: {sorted(ROTOR)}")
    return dict(ROTOR[name])


#: the stops each preset carries (rad): (droop stop beta_DS, flap stop beta_FS), the FMU's
#: droopStop.angle / flapStop.angle when stops.presetAngles = true.
#: * h46_blade: -1.25 and 1.5 deg, thesis p. 4 (Ref. 15);
#: * model_blade: the drop tests' 0 deg (Table 3-1); the model had no flap stop, so its flap stop is
#:   an assumed 12 deg, above every thesis drop angle (2.6-9.7 deg), so enabling it alone is valid.
STOPS = {
    "h46_blade": (THESIS["h46_blade"]["droop_stop_angle_deg"] * DEG, THESIS["h46_blade"]["flap_stop_angle_deg"] * DEG),
    "model_blade": (THESIS["model_blade"]["droop_stop_angle_deg"] * DEG, 12.0 * DEG),
}


def stop_angles(name: str) -> tuple[float, float]:
    """(droop-stop, flap-stop) angles [rad] a preset carries (see :data:`STOPS`)."""
    if name not in STOPS:
        raise ValueError(f"unknown blade preset {name!r}; allowed: {sorted(STOPS)}")
    return STOPS[name]


def get_preset(name: str, **overrides) -> Blade:
    """Blade preset by name (``model_blade`` or ``h46_blade``) with optional field overrides."""
    if name not in PRESETS:
        raise ValueError(f"unknown blade preset {name!r}; allowed: {sorted(PRESETS)}")
    return PRESETS[name](**overrides)
