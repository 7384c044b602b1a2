"""Which method should I use?  Error against cost of every method and mode count.

    python benchmarks/bench_methods.py [--quick]

For each setting (method and modes 4, 6, 8, 12; physical space at two steps) the errors against
converged physical space and the wall time (best of 3 on this machine):

* drops of the model blade from 2.6 to 9.7 deg (benchmarks/_cases.py; reference: physical space at
  1e-5 s): the main rebound (the highest hinge angle within 0.15 s after the first contact) [deg],
  the peak tip and the peak strain (relative, the worst gauge), the largest over the five angles;
* a 10 s H-46 engagement (reference: physical space at 5e-5 s): the tip error over the tip's range;
* issue 14's acceptance, applied to every setting: main rebound within 0.3 deg at the five angles,
  the thesis's published peaks within the tier-2 tolerances at 2.6 and 5.2 deg, a rigid blade's
  lift-off within 0.5 % of the formula with one release, the H-46's still-air lift-off within 1 % of
  physical space with one release, and the engagement's tip within 0.10 of the range.

Writes docs/methods.md (the table, the acceptance and the recommendation), docs/methods.png (the
figure) and a section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "fmu_src"))
sys.path.insert(0, str(HERE))

from _cases import drops, h46_engagement, h46_run_up, rigid_lift_off, thesis_failures  # noqa: E402
from _results import append_results  # noqa: E402

from droopstop.methods import METHODS  # noqa: E402
from droopstop.model import BladeModel  # noqa: E402
from droopstop.presets import model_blade  # noqa: E402

MODES = (4, 6, 8, 12)
MODAL = ("swap_on", "swap_on_thesis", "swap_off", "exact")


def best_of(k, fn):
    times, out = [], None
    for _ in range(k):
        tic = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - tic)
    return out, min(times)


def evaluate(model, method, n, refs, repeats, dt_drop=None, dt_rotor=None):
    """One setting: errors, costs and the acceptance checks (a dict)."""
    ref_drops, ref_eng, ref_lift = refs
    res, t_drops = best_of(repeats, lambda: drops(model, method, n, dt=dt_drop))
    row = {"method": method, "n": n, "dt": dt_drop, "drop_s": t_drops, "failures": []}
    reb, tip, strain = [], [], []
    for a, r in res.items():
        if not r.ok:
            row["failures"].append(f"{a} deg drop failed: {r.message}")
            continue
        p, q = r.peaks(), ref_drops[a]
        reb.append(abs(p["main_rebound_deg"] - q["main_rebound_deg"]))
        tip.append(abs(p["max_down_tip_over_L"] / q["max_down_tip_over_L"] - 1))
        strain.append(np.max(np.abs(np.array(p["max_strain"]) / np.array(q["max_strain"]) - 1)))
        if a in (2.6, 5.2):
            row["failures"] += thesis_failures(p, f"{a}")
    row.update(rebound=max(reb), tip=max(tip), strain=max(strain))
    if max(reb) > 0.3:
        row["failures"].append(f"main rebound {max(reb):.2f} deg off")
    if not METHODS[method].rotation:
        row.update(engage=math.nan, engage_s=math.nan)
        row["failures"].append("no rotation (engagements)")
        return row
    h, t_eng = best_of(max(1, repeats - 1), lambda: h46_engagement(method, n, dt=dt_rotor))
    err = np.abs(h["tip_deflection"] - ref_eng["tip_deflection"]).max() / np.ptp(ref_eng["tip_deflection"])
    row.update(engage=float(err), engage_s=t_eng)
    if h.status != "finished" or err > 0.10:
        row["failures"].append(f"engagement tip {err:.3f} of the range")
    lift, events = rigid_lift_off(method, n)
    if not (abs(lift) <= 0.005 and events == 1):
        row["failures"].append(f"rigid lift-off {lift:+.4%} with {events} events")
    run = h46_run_up(method, n, dt=dt_rotor)
    kinds = [ev.kind for ev in run.events]
    if kinds != ["release"] or abs(run.events[0].t / ref_lift - 1) > 0.01:
        t = run.events[0].t if run.events else math.nan
        row["failures"].append(f"H-46 lift-off at {t:.4g} s (physical {ref_lift:.4g} s), events {kinds[:4]}")
    return row


def figure(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    marks = {"physical": "s", "swap_on": "o", "swap_on_thesis": "v", "swap_off": "^", "exact": "D"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, (xkey, ykey, title, ylabel, floor) in zip(
        axes,
        (
            ("drop_s", "rebound", "drops 2.6-9.7 deg (model blade)", "worst main-rebound error [deg]", 1e-3),
            ("engage_s", "engage", "10 s H-46 engagement", "tip error / tip range", 1e-5),
        ),
    ):
        for method in marks:
            pts = [(r[xkey], max(r[ykey], floor), r) for r in rows if r["method"] == method and np.isfinite(r[ykey])]
            if not pts:
                continue
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], marks[method] + "-", label=method, alpha=0.85)
            for x, y, r in pts:
                ax.annotate(str(r["n"]) if r["n"] else f"{r['dt']:g} s", (x, y), textcoords="offset points",
                            xytext=(4, 3), fontsize=7)
        ax.axhline(0.3 if ykey == "rebound" else 0.10, color="k", lw=0.8, ls="--")
        ax.set_xlabel("wall time [s] (best of 3, this 2-core machine)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(
        "error against cost (labels: modes; dashed: the acceptance of issue 14; errors below 1e-3 deg "
        "and 1e-5 drawn on that floor)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--quick", action="store_true", help="4 modes only, one repeat (a smoke run)")
    args = ap.parse_args(argv)
    modes = (4,) if args.quick else MODES
    repeats = 1 if args.quick else 3
    model = BladeModel(model_blade(), 24)
    print("references (physical space) ...", flush=True)
    ref_drops = {a: r.peaks() for a, r in drops(model, "physical", None, dt=1e-5).items()}
    ref_eng = h46_engagement("physical", None, dt=5e-5)
    ref_run = h46_run_up("physical", None, dt=1e-4)
    refs = (ref_drops, ref_eng, ref_run.events[0].t)
    rows = []
    settings = [("physical", None, 1e-4, 2e-4)] if not args.quick else []
    settings += [("physical", None, 5e-5, 1e-4)] if not args.quick else []
    settings += [(m, n, None, None) for m in MODAL for n in modes]
    if not args.quick:
        settings.insert(2, ("swap_on", 3, None, None))
    for method, n, dt_drop, dt_rotor in settings:
        rows.append(evaluate(model, method, n, refs, repeats, dt_drop, dt_rotor))
        r = rows[-1]
        print(f"{method}/{n or r['dt']}: rebound {r['rebound']:.3f} tip {r['tip']:.4f} strain {r['strain']:.3f} "
              f"engage {r['engage']:.4f} ({r['drop_s']:.2f} s, {r['engage_s']:.2f} s) "
              f"{'meets all' if not r['failures'] else r['failures']}", flush=True)
    passing = [r for r in rows if not r["failures"]]
    cheapest = min(passing, key=lambda r: r["drop_s"] + r["engage_s"]) if passing else None
    docs = ROOT / "docs"
    if not args.quick:
        figure(rows, docs / "methods.png")
    stamp = time.strftime("%Y-%m-%d")
    table = [
        "| method | modes | drops: main rebound [deg] | peak tip | peak strain | engagement tip / range | "
        "drops [s] | engagement [s] | acceptance |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        label = r["n"] if r["n"] else f"step {r['dt']:g} s"
        verdict = "**meets all**" if not r["failures"] else "; ".join(r["failures"][:3])
        table.append(
            f"| {r['method']} | {label} | {r['rebound']:.3f} | {r['tip']:.4f} | {r['strain']:.3f} | "
            f"{r['engage']:.4f} | {r['drop_s']:.2f} | {r['engage_s']:.2f} | {verdict} |"
        )
    choice = (
        f"The cheapest setting that meets every criterion: **{cheapest['method']} with {cheapest['n']} modes** "
        f"({cheapest['drop_s']:.2f} s for the five drops, {cheapest['engage_s']:.2f} s for the engagement)."
        if cheapest else "No setting meets every criterion."
    )
    section = "\n".join([f"## bench_methods ({stamp}, errors against converged physical space, wall time best of "
                         f"{repeats})", "", *table, "", choice]) + "\n"
    print(section)
    if args.quick:
        return
    append_results(section)
    (docs / "methods.md").write_text(METHODS_MD.format(stamp=stamp, table="\n".join(table), choice=choice))


METHODS_MD = """# Which method should I use?

Generated by `benchmarks/bench_methods.py` on {stamp} (this 2-core machine; timings are wall time, best
of 3, of the library in one process).  Errors are against converged physical space: the five drops of
the model blade (2.6, 4.0, 5.2, 7.6, 9.7 deg, measured modal damping; reference Newmark at 1e-5 s) and
a 10 s H-46 engagement from rest on the stop (0 to 30 %NR, 40 kt headwind, 3 deg collective, 5 ms
intervals; reference Newmark at 5e-5 s).

![error against cost](methods.png)

* **main rebound**: the highest hinge angle within 0.15 s after the first contact (a converged drop
  chatters by about 0.1 deg right after the first contact; this is the rebound the thesis reports),
  the worst difference over the five angles;
* **peak tip**, **peak strain**: relative differences of the peaks, the worst over the angles (and over
  the three gauges);
* **engagement tip / range**: max over time of |tip - tip of physical space| / the tip's range;
* **acceptance** (issue 14, applied to every setting): main rebound within 0.3 deg at the five angles;
  the thesis's published peaks within the tier-2 tolerances at 2.6 and 5.2 deg (tip 8 %, strains
  15 %, first rebound 0.5 deg, snap-up); a stiff rigid blade's lift-off within 0.5 % of the formula
  with one release; the H-46's still-air lift-off within 1 % of physical space with one release; the
  engagement's tip within 0.10 of its range.  `exact` takes no rotation.

{table}

{choice}

The methods (droopstop/methods.py has their equations):

* `swap_on`: the hinged and cantilevered mode sets of one Craig-Bampton basis (the hinge's rigid
  rotation, the cantilevered modes, three load-dependent Ritz vectors), the stop rigid and its moment
  from equilibrium.  It is the default of the library, the FMU and every shipped scenario.
* `swap_on_thesis`: the thesis's algorithm (cantilevered modes on the stop, the release on the penalty
  spring's stretch), kept to reproduce the thesis.  It misses the impacts' chatter with few modes and
  lifts off early in a slow run-up.
* `swap_off`: the hinged modes with the stop spring as a modal load; its penalty spring in few modes
  chatters in repeated impacts.
* `exact`: swap_on's phases in closed form (no time step, no rotation): a reference for drops.
* `physical`: the whole FE model, the stop a penalty spring; the reference, at a cost.
"""


if __name__ == "__main__":
    main()
