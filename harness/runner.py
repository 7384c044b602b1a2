"""Run a scenario through the FMU and write its results under ``<out>/<scenario name>/``.

``drop`` and ``engage`` scenarios run their blades through :class:`~harness.coupling.Coupling`;
``compare`` scenarios run one blade per method.  The outcome is 'finished' only when every run
reached the stop time; a failure keeps what was computed (written all the same) and says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .coupling import Coupling, blade_specs
from .results import blade_summary, thesis_comparison, timeseries_table, write_results

__all__ = ["RunOutcome", "run_scenario"]


@dataclass
class RunOutcome:
    status: str
    message: str
    folder: Path
    summary: dict
    paths: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "finished"


def _plots(scenario, runs: dict, summaries: dict):
    """Plot makers {name: f(path)}; ``runs`` maps a label (blade or method) to its CouplingResult rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    L = scenario.length
    nr = scenario.nominal_speed
    ref = scenario.reference
    beta_ds = scenario.droop_stop_angle

    def figure(path, ylabel, series, hlines=(), marks=(), title=""):
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        for label, t, y in series:
            ax.plot(t, y, lw=0.9, label=label)
        for y, text, style in hlines:
            ax.axhline(y, color="k", ls=style, lw=0.8)
            ax.annotate(text, (ax.get_xlim()[0], y), fontsize=8, va="bottom")
        for t, y, text in marks:
            ax.plot([t], [y], "rv", ms=8)
            ax.annotate(text, (t, y), fontsize=8, color="r", va="top")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title or f"{scenario.name}: {ylabel}", fontsize=10)
        ax.grid(alpha=0.3)
        if len(series) > 1:
            ax.legend(fontsize=7, ncol=min(4, len(series)))
        fig.savefig(path, format="png", dpi=110)
        plt.close(fig)

    def hinge(path):
        series = [(k, r["time"], np.degrees(r["hinge.angle"])) for k, r in runs.items()]
        lines = [(math.degrees(beta_ds), "droop stop", ":")]
        if "first_rebound_deg" in ref:
            lines.append((math.degrees(beta_ds) + ref["first_rebound_deg"], "thesis first rebound", "--"))
        figure(path, "hinge angle [deg]", series, lines)

    def tip(path):
        series = [(k, r["time"], r["tip.deflection"] / L) for k, r in runs.items()]
        lines = []
        if scenario.kind == "engage":
            lines.append((-scenario.clearance_over_L, f"tunnel clearance {scenario.clearance_over_L:g} L", "--"))
        if "max_down_tip_over_L" in ref:
            lines.append((ref["max_down_tip_over_L"], "thesis max down tip", "--"))
        marks = [
            (s["time_s"], -s["depth_m"] / L - scenario.clearance_over_L, f"strike {k}")
            for k, summ in summaries.items()
            for s in summ.get("strikes", [])
        ]
        figure(path, "tip deflection / L", series, lines, marks)

    def strain(path):
        first = next(iter(runs))
        if scenario.kind == "compare" or len(runs) > 1:
            # every method or blade (a strike may be any blade's): gauge 1, the root-most
            series = [(f"{k} gauge 1", r["time"], 1e6 * r["gauge[1].strain"]) for k, r in runs.items()]
            first = "gauge 1 of " + ("every method" if scenario.kind == "compare" else "every blade")
        else:
            r = runs[first]
            series = [(f"gauge {g}", r["time"], 1e6 * r[f"gauge[{g}].strain"]) for g in (1, 2, 3)]
        lines = []
        if "max_strain_microstrain" in ref:
            for g, v in enumerate(ref["max_strain_microstrain"]):
                lines.append((float(v), f"thesis gauge {g + 1}", "--"))
        figure(path, "strain [microstrain]", series, lines, title=f"{scenario.name}: strains ({first})")

    def rpm_airwake(path):
        fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
        r = next(iter(runs.values()))
        t = r["time"]
        ax.plot(t, 100 * r["rotor.speed"][: len(t)] / nr, "k", lw=1.0, label="rotor speed")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("rotor speed [%NR]")
        ax2 = ax.twinx()
        for k, rr in runs.items():
            # a row holds the input held over the step that ends there: drawn over that step (the
            # first row is the start value, before any input was set)
            tt, vz = rr["time"], rr["airwake75"][: len(rr["time"])]
            ax2.plot(tt[1:], vz[1:], lw=0.7, alpha=0.8, drawstyle="steps-pre", label=f"{k}: V_z near 0.75 R")
        ax2.set_ylabel("airwake V_z near 0.75 R [m/s]")
        ax.set_title(f"{scenario.name}: rotor speed and airwake", fontsize=10)
        ax.grid(alpha=0.3)
        handles = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
        ax.legend(handles, [h.get_label() for h in handles], fontsize=7, loc="upper left")
        fig.savefig(path, format="png", dpi=110)
        plt.close(fig)

    return {"hinge": hinge, "tip": tip, "strain": strain, "rpm_airwake": rpm_airwake}


def _views(result) -> dict:
    """Per blade: its rows plus the rotor speed and airwake columns (for the plots)."""
    out = {}
    for b, arr in result.blades.items():
        v = {name: arr[name] for name in arr.dtype.names}
        v["rotor.speed"] = result.rotor_speed
        v["airwake75"] = result.airwake_mid[b]
        out[b] = v
    return out


def _has_peaks(reference: dict) -> bool:
    """The scenario's reference has drop-test peaks to compare with (not only a strike expectation)."""
    return any(k in reference for k in ("max_down_tip_over_L", "max_strain_microstrain", "first_rebound_deg",
                                        "snap_up_over_L"))


def run_scenario(scenario, fmu, out: Path, progress=None, engine: str = "fmu") -> RunOutcome:
    """Run ``scenario`` through ``fmu`` (or, ``engine='core'``, through the FMU's core in this
    process; ``fmu`` unused) and write ``out/<name>/``."""
    folder = Path(out) / scenario.name
    coupling = Coupling(fmu if engine == "fmu" else None, engine)
    L = scenario.length
    beta_ds = scenario.droop_stop_angle
    summary = {
        "scenario": scenario.name,
        "description": scenario.description,
        "kind": scenario.kind,
        "engine": engine,
        "stop_time_s": scenario.stop_time,
        "step_s": scenario.step,
        "blade_length_m": L,
        "clearance_over_L": scenario.clearance_over_L,
        "parameters": scenario.parameters,
    }
    if scenario.kind == "compare":
        runs, results, summaries = {}, {}, {}
        status, message = "finished", ""
        for method in scenario.methods:
            params = {**scenario.parameters, "solver.method": method, **scenario.overrides.get(method, {})}
            blade = blade_specs(scenario, params)[0]
            blade.name = method
            res = coupling.run(
                [blade], scenario.stop_time, scenario.step, scenario.rpm, scenario.airwake, scenario.pitch, L, progress
            )
            results[method] = res
            runs.update(_views(res))
            summaries[method] = blade_summary(
                res.blades[method], L, blade.sector_deg, scenario.clearance_over_L, beta_ds, scenario.kind
            )
            if _has_peaks(scenario.reference):
                summaries[method]["thesis"] = thesis_comparison(summaries[method], scenario.reference)
            if not res.ok and status == "finished":
                status, message = "failed", f"{method}: {res.message}"
        first = results[scenario.methods[0]]
        table = timeseries_table(
            first.time,
            first.rotor_speed,
            {m: r.airwake_mid[m] for m, r in results.items()},
            {m: r.blades[m][: len(first.time)] for m, r in results.items()},
        )
        summary["methods"] = summaries
    else:
        blades = blade_specs(scenario)
        res = coupling.run(
            blades, scenario.stop_time, scenario.step, scenario.rpm, scenario.airwake, scenario.pitch, L, progress
        )
        status, message = res.status, res.message
        summaries = {
            b.name: blade_summary(
                res.blades[b.name], L, b.sector_deg, scenario.clearance_over_L, beta_ds, scenario.kind
            )
            for b in blades
            if len(res.blades[b.name])
        }
        if _has_peaks(scenario.reference):
            for s in summaries.values():
                s["thesis"] = thesis_comparison(s, scenario.reference)
        runs = _views(res)
        table = timeseries_table(res.time, res.rotor_speed, res.airwake_mid, res.blades)
        summary["blades"] = summaries
        clear = [s["min_tunnel_clearance_m"] for s in summaries.values() if s["min_tunnel_clearance_m"] is not None]
        summary["min_tunnel_clearance_m"] = min(clear) if clear else None
        summary["strike"] = any(s["strike"] for s in summaries.values())
        summary["strikes"] = [dict(blade=b, **s) for b, summ in summaries.items() for s in summ["strikes"]]
        summary["rotor_speed_max_percent_NR"] = float(100 * np.max(res.rotor_speed) / scenario.nominal_speed)
    summary["status"], summary["message"] = status, message
    flags = [f"{name}: {why}" for name, s in summaries.items() for why in s.get("validity", [])]
    summary["validity"] = flags  # results beyond the model's checked range (empty: none)
    if "strike" in scenario.reference and scenario.kind != "compare":
        summary["strike_expected"] = bool(scenario.reference["strike"])
        summary["strike_as_expected"] = summary["strike"] == summary["strike_expected"]
    if status == "failed":
        summary["partial"] = True  # the rows up to the failure
    paths = write_results(folder, table, summary, _plots(scenario, runs, summaries) if len(table) > 1 else {})
    return RunOutcome(status, message, folder, summary, paths)
