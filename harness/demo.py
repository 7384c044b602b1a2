"""`make demo`: the main job on defaults.

1. The calibrated preset tables against the thesis (Tables 3-2 and 3-3).
2. Build ``dist/DroopStopBlade.fmu`` (if it is missing or older than its sources).
3. Run every scenario of ``scenarios/`` through the FMU with FMPy: the five thesis drop tests,
   the method comparison, the H-46 engagement and disengagement; results (timeseries.csv,
   summary.json, PNG plots) under ``results/<scenario>/``.  Prints the drop-test peaks against the
   thesis and the tunnel-strike summaries.
4. A reduced safe-engagement envelope on Dask (scenarios/h46_envelope_demo.toml): the polar chart.
5. A reduced probabilistic envelope in turbulence (scenarios/h46_envelope_turbulent_demo.toml): the
   strike probability per cell with its 95 % Wilson interval, and its polar chart.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from droopstop import BladeModel
from droopstop.calibration import calibration, format_calibration
from droopstop.presets import get_preset

ROOT = Path(__file__).resolve().parents[1]


def frequency_tables(n_elements: int = 24) -> bool:
    ok = True
    for name in ("model_blade", "h46_blade"):
        model = BladeModel(get_preset(name), n_elements)
        rows = calibration(model, name)
        print(format_calibration(rows, f"\n== {model.describe()}"))
        ok &= all(r.ok for r in rows)
    return ok


def _ref(ref, key, k=None):
    if key not in ref:
        return ""
    v = ref[key] if k is None else ref[key][k]
    return f"{float(v):g}"


def scenarios(out: Path, fmu: Path) -> bool:
    from .runner import run_scenario
    from .scenario import load_scenario

    ok = True
    drops, engages, compares = [], [], []
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        if 'kind = "envelope"' in path.read_text():
            continue  # the envelope sweeps (below)
        sc = load_scenario(path)
        tic = time.perf_counter()
        outcome = run_scenario(sc, fmu, out)
        wall = time.perf_counter() - tic
        ok &= outcome.ok
        status = "" if outcome.ok else f"  FAILED: {outcome.message}"
        print(f"  {sc.name:22s} {outcome.status:8s} {wall:6.1f} s -> {outcome.folder}{status}")
        {"drop": drops, "engage": engages, "compare": compares}[sc.kind].append((sc, outcome.summary))
    print("\n== drop tests through the FMU (swap_on, 4 modes, measured damping) against the thesis's analytic peaks")
    print(
        f"{'scenario':10s} {'tip/L':>8} {'thesis':>7} {'strain 0.2L':>11} {'thesis':>7} {'0.3L':>6} {'thesis':>7} "
        f"{'0.4L':>6} {'thesis':>7} {'1st reb':>7} {'thesis':>7} {'contacts':>8}"
    )
    for sc, s in drops:
        b, ref = s["blades"]["blade1"], sc.reference
        st = b["max_strain_microstrain"]
        print(
            f"{sc.name:10s} {b['max_down_tip_over_L']:8.4f} {_ref(ref, 'max_down_tip_over_L'):>7} "
            f"{st[0]:11.0f} {_ref(ref, 'max_strain_microstrain', 0):>7} {st[1]:6.0f} "
            f"{_ref(ref, 'max_strain_microstrain', 1):>7} {st[2]:6.0f} {_ref(ref, 'max_strain_microstrain', 2):>7} "
            f"{b['first_rebound_deg']:7.2f} {_ref(ref, 'first_rebound_deg'):>7} {b['droop_stop_contacts']:8d}"
        )
        for name, row in b.get("thesis", {}).get("rows", {}).items():
            if not row["within_tolerance"]:
                print(
                    f"           outside the {b['thesis']['tolerance_percent']:g} % tolerance: {name} "
                    f"{row['error_percent']:+.1f} %"
                )
    for sc, s in compares:
        print(f"\n== {sc.name}: {sc.description}")
        for m, b in s["methods"].items():
            st = b["max_strain_microstrain"]
            print(
                f"  {m:18s} tip {b['max_down_tip_over_L']:8.4f} L  strains {st[0]:5.0f} {st[1]:5.0f} {st[2]:5.0f} ue"
                f"  1st rebound {b['first_rebound_deg']:5.2f} deg  contacts {b['droop_stop_contacts']}"
            )
    for sc, s in engages:
        print(f"\n== {sc.name}: {sc.description}")
        print(
            f"  rotor speed up to {s['rotor_speed_max_percent_NR']:.1f} %NR; tunnel strike: "
            f"{'YES' if s['strike'] else 'no'}; minimum tunnel clearance "
            f"{s['min_tunnel_clearance_m']:.3f} m ({s['clearance_over_L']:g} L clearance)"
        )
        for name, b in s["blades"].items():
            print(
                f"  {name}: max down tip {b['max_down_tip_over_L']:.4f} L at {b['max_down_tip_time_s']:.2f} s, "
                f"droop-stop contacts {b['droop_stop_contacts']}, flap-stop contacts {b['flap_stop_contacts']}, "
                f"hinge {b['min_hinge_deg']:.2f} .. {b['max_hinge_deg']:.2f} deg"
            )
        for strike in s["strikes"]:
            print(f"  STRIKE {strike['blade']} at {strike['time_s']:.3f} s, {strike['depth_m']:.3f} m deep")
    return ok


def envelope(out: Path, fmu: Path) -> bool:
    """The reduced envelope of scenarios/h46_envelope_demo.toml on the embedded Dask cluster."""
    from .envelope import load_envelope, read_cases, sweep

    env = load_envelope(ROOT / "scenarios" / "h46_envelope_demo.toml")
    print(f"\n== envelope {env.name}: {len(env.cases())} cases on Dask (one worker process per core)")
    import shutil

    shutil.rmtree(Path(out) / env.name, ignore_errors=True)  # a fresh sweep (a kept one would be resumed)
    result = sweep(env, fmu, out, progress=False)
    rows = list(read_cases(result["store"]).values())
    strikes = sorted((float(r["speed_kt"]), float(r["azimuth_deg"])) for r in rows if r["strike"] == "1")
    print(f"  {len(rows)} cases ({result['failed']} failed); strikes at (kt, deg): {strikes or 'none'}")
    print(f"  polar chart {result['envelope_png']}, grid {result['envelope_csv']}")
    print(
        "  the full grid (13 speeds x 24 azimuths x engage and disengage): droopstop envelope h46_envelope "
        "--engine core (about 5 min on 2 cores) [--scheduler tcp://host:8786]"
    )
    return result["failed"] == 0


def probabilistic_envelope(out: Path, fmu: Path) -> bool:
    """The reduced probabilistic envelope of scenarios/h46_envelope_turbulent_demo.toml."""
    import csv
    import shutil

    from .envelope import load_envelope, sweep

    env = load_envelope(ROOT / "scenarios" / "h46_envelope_turbulent_demo.toml")
    print(
        f"\n== probabilistic envelope {env.name}: {len(env.cases())} cases ({env.realisations} turbulence "
        f"realisations per cell) on Dask"
    )
    shutil.rmtree(Path(out) / env.name, ignore_errors=True)
    result = sweep(env, fmu, out, progress=False)
    for c in csv.DictReader(open(result["envelope_csv"])):
        if int(c["strikes"]):
            print(
                f"  {float(c['speed_kt']):g} kt from {float(c['azimuth_deg']):g} deg: strike probability "
                f"{float(c['strike_probability']):.2f} (95 % Wilson [{float(c['wilson95_low']):.2f}, "
                f"{float(c['wilson95_high']):.2f}]), worst clearance {float(c['clearance_worst_m']):.3f} m"
            )
    print(f"  polar chart {result['envelope_png']}, cells {result['envelope_csv']}")
    return result["failed"] == 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    args = ap.parse_args(argv)
    from .cli import ensure_fmu
    from .fmu_run import install_exit_fix

    install_exit_fix()
    ok = frequency_tables()
    print("\ncalibration:", "all targets met" if ok else "SOME TARGETS MISSED")
    fmu = ensure_fmu(None)
    print(f"\n== FMU: {fmu}\n== scenarios through the FMU (FMPy):")
    ok &= scenarios(args.out, fmu)
    ok &= envelope(args.out, fmu)
    ok &= probabilistic_envelope(args.out, fmu)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
