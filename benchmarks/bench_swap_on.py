"""The candidate formulations of swap_on on the stop, measured against converged physical space.

    python benchmarks/bench_swap_on.py [--quick]

Each candidate is a method class registered for this run only (one class and one registry line, as
any method), all with 4 cantilevered modes:

* ``thesis``: the thesis's swap-on (swap_on_thesis): cantilevered modes, the release decided on the
  penalty spring's stretch (the hinge rotation of the truncated modes);
* ``mode_acceleration``: the same, with the release and the stop moment from dynamic equilibrium
  (force summation = the displacement moment plus the static correction of the truncated modes,
  (r - Phi Phi^T M r)^T (F_g - Omega^2 K_G w) / K_beta on the gap);
* ``constraint_mode``: a Craig-Bampton stop basis, the cantilevered modes plus the hinge's static
  constraint mode (the rigid rotation, M-orthogonalised), with the penalty spring;
* ``rigid_cb_0``: swap_on's formulation (one basis for both mode sets, the stop rigid, its moment
  the constraint's multiplier) without augmentation vectors, then ``rigid_cb_1``, ``rigid_cb_2`` and
  ``swap_on`` (3, the shipped one) with that many load-dependent Ritz vectors.

Measured: the main rebound (highest hinge angle within 0.15 s after the first contact) at 2.6, 4.0,
5.2, 7.6 and 9.7 deg, the peak tip and strains, the energy a switch creates (largest), the lift-off
of a stiff rigid blade in a slow run-up against its formula, and the cost of the five drops (best of
3).  The result is appended to benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _cases import rigid_lift_off  # noqa: E402
from _results import append_results  # noqa: E402

from droopstop.drop import simulate_drop  # noqa: E402
from droopstop.events import GapEvent  # noqa: E402
from droopstop.methods import METHODS, SwapOn, SwapOnThesis, register  # noqa: E402
from droopstop.model import BladeModel  # noqa: E402
from droopstop.phase import DROOP, Phase  # noqa: E402
from droopstop.presets import model_blade  # noqa: E402
from droopstop.units import DEG  # noqa: E402

ANGLES = (2.6, 4.0, 5.2, 7.6, 9.7)


class ModeAcceleration(SwapOnThesis):
    """The thesis's swap-on with the stop moment, and so the release, from force summation."""

    name = "bench_mode_acceleration"

    def cantilevered_phase(self, system, status, config):
        ph = super().cantilevered_phase(system, status, config)
        m = system.model
        r = m.rigid_rotation(1.0)
        res = r - ph.T @ (ph.T.T @ (m.M @ r))  # the rigid rotation the truncated modes miss
        w2 = config.omega**2
        corr_row = -w2 * (res @ m.K_G @ ph.T) / m.K_beta
        corr_off = float(res @ (m.F_g - w2 * (m.K_G @ ph.o))) / m.K_beta
        sign = 1.0 if status == DROOP else -1.0
        ev = [GapEvent(e.row + sign * corr_row, e.off + sign * corr_off, e.falling, e.target, e.kind, e.stop)
              for e in ph.events]
        return Phase(ph.status, ph.M, ph.C, ph.K, ph.f, ph.T, ph.o, ev, ph.diagonal, ph.stop_angle,
                     omega=ph.omega, c_diag=ph.c_diag)


class ConstraintMode(SwapOnThesis):
    """The thesis's swap-on with a Craig-Bampton stop basis: cantilevered modes and the hinge's
    constraint mode (its static shape for a unit hinge rotation, the rigid rotation), penalty spring."""

    name = "bench_constraint_mode"

    def cantilevered_phase(self, system, status, config):
        ph = super().cantilevered_phase(system, status, config)
        m = system.model
        r = m.rigid_rotation(1.0)
        res = r - ph.T @ (ph.T.T @ (m.M @ r))
        T = np.column_stack([ph.T, res / math.sqrt(float(res @ m.M @ res))])
        om = np.sqrt(np.maximum(np.einsum("ij,ik,kj->j", T, m.K_c, T), 0.0))  # T is K_c-orthogonal too
        c = system.damping.modal_coefficients("cantilevered", om)
        f = T.T @ (m.F_g + m.stop_load(ph.stop_angle) - m.K_c @ ph.o)
        return Phase(status, np.eye(len(om)), np.diag(c), np.diag(om**2), f, T, ph.o,
                     system._events(status, T, ph.o, config), True, ph.stop_angle, omega=om, c_diag=c)


def _rigid_cb(k: int):
    cls = type(f"RigidCB{k}", (SwapOn,), {"name": f"bench_rigid_cb_{k}", "augmentation": k})
    return cls


CANDIDATES = [
    ("thesis", SwapOnThesis),
    ("mode_acceleration", ModeAcceleration),
    ("constraint_mode", ConstraintMode),
    ("rigid_cb_0", _rigid_cb(0)),
    ("rigid_cb_1", _rigid_cb(1)),
    ("rigid_cb_2", _rigid_cb(2)),
    ("swap_on", SwapOn),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--quick", action="store_true", help="two angles, one timing repeat (a smoke run)")
    args = ap.parse_args(argv)
    angles = ANGLES[:2] if args.quick else ANGLES
    repeats = 1 if args.quick else 3
    model = BladeModel(model_blade(), 24)
    kw = dict(damping="modal", t_end=0.5, output_dt=5e-4, model=model)
    ref = {a: simulate_drop(model.blade, a * DEG, "physical", None, dt=2e-5, **kw).peaks() for a in angles}
    rows = []
    for label, cls in CANDIDATES:
        name = cls.name
        temporary = name not in METHODS
        if temporary:
            register(cls)
        try:
            reb, tip, strain, made, ok = [], [], [], 0.0, True
            best = math.inf
            for _ in range(repeats):
                tic = time.perf_counter()
                runs = [simulate_drop(model.blade, a * DEG, name, 4, **kw) for a in angles]
                best = min(best, time.perf_counter() - tic)
            for a, r in zip(angles, runs):
                ok &= r.ok
                p, q = r.peaks(), ref[a]
                reb.append(p["main_rebound_deg"] - q["main_rebound_deg"])
                tip.append(p["max_down_tip_over_L"] / q["max_down_tip_over_L"] - 1)
                strain.append(np.max(np.abs(np.array(p["max_strain"]) / np.array(q["max_strain"]) - 1)))
                made = max(made, max([-e.energy_jump for e in r.events] + [0.0]))
            lift, n_events = rigid_lift_off(name, 4)
        finally:
            if temporary:
                del METHODS[name]
        rows.append((label, reb, tip, strain, made, lift, n_events, best, ok))
        print(label, "done", flush=True)
    head = " / ".join(f"{a:g}" for a in angles)
    lines = [
        f"## bench_swap_on ({time.strftime('%Y-%m-%d')}, model_blade, 4 cantilevered modes, measured modal damping; "
        f"reference: physical space at 2e-5 s)",
        "",
        f"Main rebound minus physical [deg] at {head} deg; peak tip and the worst gauge's peak strain against "
        "physical (largest |relative| difference over the angles); the largest energy a switch created [J]; a "
        "stiff rigid blade's lift-off in a slow run-up against the formula (events: 1 = one clean release); the "
        f"five drops' wall time (best of {repeats}).",
        "",
        "| candidate | main rebound error [deg] | tip | strain | energy created [J] | rigid lift-off (events) | "
        "drops [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, reb, tip, strain, made, lift, n_ev, best, ok in rows:
        lines.append(
            f"| {label}{'' if ok else ' (FAILED)'} | {' / '.join(f'{x:+.2f}' for x in reb)} | "
            f"{np.max(np.abs(tip)):.3f} | {np.max(strain):.3f} | {made:.1e} | {lift:+.4%} ({n_ev}) | {best:.2f} |"
        )
    lines += [
        "",
        "Chosen: `swap_on` (droopstop.methods.SwapOn, module docstring there): the release decided by the stop "
        "moment from equilibrium converges it statically (mode_acceleration fixes the lift-off), but the first "
        "impacts' chatter is carried by the cantilevered modes above the fourth (160 Hz, 1.8 % of the hinge's "
        "inertia), which neither a static correction nor a penalty-stiff constraint mode (unresolved at the rule "
        "step, energy created by the projection) represents; one basis for both mode sets with the hinge locked "
        "by a constraint, and load-dependent Ritz vectors of the arrested rotation's inertia load, does.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.quick:
        append_results(text)


if __name__ == "__main__":
    main()
