"""`make demo`: the main job on defaults.

1. The calibrated preset tables against the thesis (Tables 3-2 and 3-3).
2. The five drop tests of the thesis (2.6, 4.0, 5.2, 7.6, 9.7 deg) with modal swapping on (4 modes,
   measured damping): a peaks table with the published values, and PNG plots in ``results/``.
3. Build ``dist/DroopStopBlade.fmu`` and run its default experiment (the 2.6 deg drop) with FMPy,
   compared with the library.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from droopstop import BladeModel
from droopstop.calibration import calibration, format_calibration
from droopstop.drop import simulate_drop
from droopstop.presets import get_preset
from droopstop.reference import thesis_tables
from droopstop.units import DEG

DROP_ANGLES = (2.6, 4.0, 5.2, 7.6, 9.7)


def frequency_tables(n_elements: int = 24) -> bool:
    ok = True
    for name in ("model_blade", "h46_blade"):
        model = BladeModel(get_preset(name), n_elements)
        rows = calibration(model, name)
        print(format_calibration(rows, f"\n== {model.describe()}"))
        ok &= all(r.ok for r in rows)
    return ok


def drop_tests(out_dir: Path, method: str = "swap_on", n_modes: int = 4) -> bool:
    from .plots import plot_drop

    pub = thesis_tables()["drop_tests_published_analytic_peaks"]
    model = BladeModel(get_preset("model_blade"), 24)
    print(f"\n== drop tests, {method} with {n_modes} modes, measured modal damping, 1 s, model_blade")
    head = f"{'beta0':>6} {'max tip/L':>10} {'(thesis)':>9} {'strain 0.2L':>11} {'0.3L':>6} {'0.4L':>6} "
    head += f"{'(thesis)':>16} {'1st reb':>8} {'(thesis)':>8} {'snap-up':>8} {'contacts':>8} {'wall ms':>8}"
    print(head)
    ok = True
    for angle in DROP_ANGLES:
        r = simulate_drop(model.blade, angle * DEG, method, n_modes, "modal", t_end=1.0, model=model)
        ok &= r.ok
        p = r.peaks()
        ref = pub.get(f"{angle:.1f}_deg", {})
        ts = ref.get("max_strain_microstrain")
        print(
            f"{angle:6.1f} {p['max_down_tip_over_L']:10.4f} {ref.get('max_tip_deflection_w_over_L', ''):>9} "
            f"{p['max_strain'][0] * 1e6:11.0f} {p['max_strain'][1] * 1e6:6.0f} {p['max_strain'][2] * 1e6:6.0f} "
            f"{str(ts) if ts else '':>16} {p['first_rebound_deg']:8.2f} {ref.get('first_rebound_deg', ''):>8} "
            f"{p['snap_up_over_L']:8.4f} {p['n_contacts']:8d} {r.meta['wall_time_s'] * 1e3:8.1f}"
            + ("" if r.ok else f"  FAILED: {r.message}")
        )
        r.to_csv(out_dir / f"drop_{angle:.1f}deg_{method}.csv")
        plot_drop(r, out_dir / f"drop_{angle:.1f}deg_{method}.png")
    print(f"range of max tip deflection: thesis about 0.08 L .. 0.18 L ({pub['range_note']})")
    print(f"plots and CSV histories in {out_dir}/")
    return ok


def fmu_drop(out_dir: Path) -> bool:
    """Build the FMU, simulate its default experiment with FMPy and compare with simulate_drop."""
    import importlib.util

    from .fmu_run import install_exit_fix, simulate

    install_exit_fix()
    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("build_fmu", root / "build_fmu.py")
    build_fmu = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build_fmu)
    fmu = build_fmu.build(root / "dist" / "DroopStopBlade.fmu")
    print(f"\n== FMU built: {fmu}")
    run = simulate(fmu)
    if not run.ok:
        print("FMU run FAILED:", run.message)
        return False
    lib = simulate_drop(get_preset("model_blade"), 2.6 * DEG, "swap_on", 4, "modal", t_end=1.0, output_dt=1e-3)
    res = run.result
    print(
        f"FMPy: {len(res)} rows to t = {res['time'][-1]:g} s, {int(res['droopStop.contacts'][-1])} droop-stop contacts"
    )
    for fmu_name, lib_name in (("hinge.angle", "hinge_angle"), ("tip.deflection", "tip_deflection")):
        err = np.abs(res[fmu_name] - getattr(lib, lib_name)).max() / np.abs(getattr(lib, lib_name)).max()
        print(f"  {fmu_name:16s} max |FMU - library| / max |library| = {err:.2e}")
    L = lib.length
    print(f"  max downward tip deflection {res['tip.deflection'].min() / L:.4f} L (thesis -0.085 L)")
    from fmpy.util import write_csv

    write_csv(str(out_dir / "fmu_drop_2.6deg.csv"), res)
    print(f"  FMPy result in {out_dir / 'fmu_drop_2.6deg.csv'}")
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder for plots and CSV")
    args = ap.parse_args(argv)
    ok = frequency_tables()
    print("\ncalibration:", "all targets met" if ok else "SOME TARGETS MISSED")
    ok &= drop_tests(args.out)
    ok &= fmu_drop(args.out)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
