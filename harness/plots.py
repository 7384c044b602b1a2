"""Plots of drop-test histories (matplotlib, Agg backend: no display needed).

One figure per drop: hinge angle [deg], tip deflection [w/L] and the three gauge strains [microstrain]
against time, with the thesis's published analytic peaks marked where the thesis gives them.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from droopstop.reference import thesis_tables  # noqa: E402

__all__ = ["plot_drop"]


def _published(angle_deg: float):
    pub = thesis_tables()["drop_tests_published_analytic_peaks"]
    return pub.get(f"{angle_deg:.1f}_deg")


def plot_drop(results, path, title: str = "") -> Path:
    """Plot one or more DropResults of the same drop (overlaid) into ``path`` (PNG)."""
    results = list(results) if isinstance(results, (list, tuple)) else [results]
    r0 = results[0]
    L = r0.length
    angle = np.degrees(r0.meta["beta0_rad"])
    pub = _published(angle)
    fig, axes = plt.subplots(5, 1, figsize=(8, 12), sharex=True)
    for r in results:
        label = f"{r.meta['method']} ({r.meta['n_modes'] or 'FE'} modes)"
        axes[0].plot(r.t, np.degrees(r.hinge_angle), lw=1, label=label)
        axes[1].plot(r.t, r.tip_deflection / L, lw=1)
        for k in range(min(3, r.strain.shape[1])):
            axes[2 + k].plot(r.t, r.strain[:, k] * 1e6, lw=1)
    axes[0].set_ylabel("hinge angle [deg]")
    axes[1].set_ylabel("tip deflection w/L")
    gauges = r0.meta.get("gauges_x_over_L", [])
    for k in range(3):
        axes[2 + k].set_ylabel(f"strain x/L={gauges[k]:.2f} [ue]" if k < len(gauges) else "strain")
    if pub:
        kw = dict(color="k", ls="--", lw=0.8)
        axes[1].axhline(pub["max_tip_deflection_w_over_L"], **kw, label="thesis max")
        if "snap_up_w_over_L" in pub:
            axes[1].plot([pub["snap_up_time_s"]], [pub["snap_up_w_over_L"]], "kv", label="thesis snap-up")
        for k, s in enumerate(pub["max_strain_microstrain"]):
            axes[2 + k].axhline(s, **kw, label="thesis max")
        if "first_rebound_time_s" in pub:
            axes[0].plot([pub["first_rebound_time_s"]], [pub["first_rebound_deg"]], "kv", label="thesis 1st rebound")
        else:
            axes[0].axhline(pub["first_rebound_deg"], **kw, label="thesis 1st rebound")
        axes[1].legend(loc="lower right", fontsize=8)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"{r0.meta['blade']}: drop from {angle:.1f} deg")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
