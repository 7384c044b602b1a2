"""SHA-256 digests of a fixed set of results, to show that a refactoring changes no bit of them.

    python benchmarks/regression_digest.py [--out FILE] [--alias OLD=NEW ...]

Every case hashes the raw float64 bytes of its outputs (and its event list), so two digests are
equal only if every number is.  Floating-point results depend on the BLAS kernels (OpenBLAS picks
them per CPU) and on the numpy / scipy builds, so a digest is only comparable with one computed in
the same environment: the JSON records the environment next to the digests, and
``tests/test_regression_digest.py`` compares only when it matches.

``--alias swap_on=swap_on_thesis`` computes the cases of method ``swap_on`` with the method now
called ``swap_on_thesis`` and stores them under the old name (a method renamed must give the
results of the old one, bit for bit).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))

from droopstop.build import build_unit  # noqa: E402
from droopstop.diagnostics import environment  # noqa: E402
from droopstop.drop import simulate_drop  # noqa: E402
from droopstop.modal import rotating_frequencies  # noqa: E402
from droopstop.model import BladeModel  # noqa: E402
from droopstop.presets import get_preset, model_blade, rotor_defaults  # noqa: E402
from droopstop.rotor import RotorInputs, RotorRun, StopSchedule  # noqa: E402
from droopstop.units import DEG  # noqa: E402

KT = 1852.0 / 3600.0

#: (angle deg, method, modes, dt) of the drop cases (model_blade, measured modal damping, 0.3 s)
DROPS = [
    (a, m, n, dt)
    for a in (2.6, 5.2, 9.7)
    for m, n, dt in (
        ("physical", None, 2e-5),
        ("swap_off", 6, None),
        ("swap_on", 4, None),
        ("swap_on", 8, None),
        ("swap_on_incorrect", 4, None),
        ("exact", 4, None),
        ("exact", 8, None),
    )
]
#: (method, modes, dt) of the rotating cases (H-46, 3 s of a 40 kt engagement)
ROTOR = [("physical", None, 2e-4), ("swap_off", 6, None), ("swap_on", 4, None), ("swap_on", 8, None)]


def _digest(*arrays, events=()) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
    for e in events:
        h.update(repr((e.t, e.kind, e.stop, e.hinge_rate, e.energy_jump)).encode())
    return h.hexdigest()


def drop_cases(alias: dict) -> dict:
    model = BladeModel(model_blade(), 24)
    out = {}
    for angle, method, n, dt in DROPS:
        name = alias.get(method, method)
        r = simulate_drop(model.blade, angle * DEG, name, n, "modal", t_end=0.3, output_dt=5e-4, dt=dt, model=model)
        arr = r.to_structured()
        out[f"drop/{angle}/{method}/{n}"] = _digest(*[arr[name] for name in arr.dtype.names], events=r.events)
    return out


def rotor_cases(alias: dict) -> dict:
    blade = get_preset("h46_blade")
    nr = rotor_defaults("h46_blade")["nominal_speed"]
    out = {}
    for method, n, dt in ROTOR:
        name = alias.get(method, method)
        aero = dict(chord=0.4635)
        unit = build_unit(blade, method=name, n_modes=n, initial="rest", flap_stop=True, aero=aero, dt=dt)
        h = RotorRun(unit, nr).history(
            3.0, 5e-3, lambda t: RotorInputs(0.30 * nr * t / 3.0, (math.radians(3.0), 0, 0), (40 * KT, 0.0))
        )
        out[f"rotor/{method}/{n}"] = _digest(*[h[c] for c in h.COLUMNS], events=h.events)
    # still-air run-up of a stiff rigid blade (the lift-off test's case, 4 s of it)
    from droopstop.blade import Blade

    blade = Blade.uniform(5.0, 2e7, 10.0, 0.05, hinge_offset=0.25, gravity=9.81, droop_stop_angle=math.radians(-2.0))
    for method, n in (("physical", None), ("swap_off", 8), ("swap_on", 4)):
        unit = build_unit(blade, method=alias.get(method, method), n_modes=n, damping="modal", initial="rest", dt=1e-3)
        h = RotorRun(unit, 20.0, resolution=0.005, schedule=StopSchedule(retract=False)).history(
            4.0, 2e-3, lambda t: RotorInputs(0.5 * t)
        )
        out[f"rigid_runup/{method}/{n}"] = _digest(*[h[c] for c in h.COLUMNS], events=h.events)
    return out


def other_cases(alias: dict) -> dict:
    out = {}
    model = BladeModel(get_preset("h46_blade"), 24)
    out["rotating_frequencies/h46"] = _digest(
        *[rotating_frequencies(model, c, w, 6) for c in ("hinged", "cantilevered") for w in (0.0, 5.0, 10.0, 20.0)]
    )
    # hover coning (tests/test_rotation.py's rigid rotor, swap_on 3 modes, never on the stop)
    from droopstop.blade import Blade

    m = 3.0 * 1.225 * 5.73 * 0.1 / 6.0
    blade = Blade.uniform(1.0, 1e3 * m * 100, m, 0.01, hinge_offset=2e-3, gravity=0.0, droop_stop_angle=-0.5)
    aero = dict(n_stations=30, chord=0.1, rho=1.225, airfoil=dict(lift_slope=5.73, cd0=0.0, drag_rise=1e-9))
    name = alias.get("swap_on", "swap_on")
    unit = build_unit(blade, method=name, n_modes=3, damping="none", initial="drop", beta0=0.0, aero=aero)
    h = RotorRun(unit, 20.0, resolution=0.0, schedule=StopSchedule(retract=False)).history(
        1.0, 2e-3, lambda t: RotorInputs(20.0, (math.radians(6.0), 0, 0), (0, 0), 0.0)
    )
    out["hover/swap_on/3"] = _digest(*[h[c] for c in h.COLUMNS], events=h.events)
    return out


def cosim_reference(alias: dict) -> dict:
    """The FMU's default experiment (build_fmu.write_reference's loop), every output."""
    from droopstop.cosim import OUTPUTS, BladeCoSim

    out = {}
    for method in ("swap_on", "swap_off", "exact"):
        core = BladeCoSim.create({"solver.method": alias.get(method, method)})
        rows = [core.outputs.copy()]
        for k in range(300):
            ok, msg = core.do_step(k * 1e-3, (k + 1) * 1e-3 - k * 1e-3)
            assert ok, msg
            rows.append(core.outputs.copy())
        out[f"cosim/{method}"] = _digest(*[[float(r[o.name]) for r in rows] for o in OUTPUTS])
    return out


def all_digests(alias: dict | None = None) -> dict:
    """The digests of the numpy reference: the compiled step (droopstop.kernel) is switched off
    while they are computed (tests/test_kernel.py checks the kernel against the reference)."""
    import os

    import droopstop.kernel as kernel

    alias = alias or {}
    d = {}
    before = os.environ.get("DROOPSTOP_KERNEL")
    os.environ["DROOPSTOP_KERNEL"] = "reference"
    kernel.reset()
    try:
        for fn in (drop_cases, rotor_cases, other_cases, cosim_reference):
            d.update(fn(alias))
    finally:
        if before is None:
            del os.environ["DROOPSTOP_KERNEL"]
        else:
            os.environ["DROOPSTOP_KERNEL"] = before
        kernel.reset()
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--out", type=Path, help="write the JSON here (default: print)")
    ap.add_argument("--alias", action="append", default=[], help="OLD=NEW: compute OLD's cases with method NEW")
    args = ap.parse_args(argv)
    alias = dict(a.split("=", 1) for a in args.alias)
    doc = {"environment": environment(), "alias": alias, "digests": all_digests(alias)}
    text = json.dumps(doc, indent=1, sort_keys=True)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
