"""Scenario results: tunnel-strike detection, the summary, the time series and the plots.

Tunnel strike (thesis section 1.1): a blade strikes when its tip comes closer to the fuselage
than the clearance while the blade is inside its rotor's tunnel azimuth sector.  The clearance is
a depth below the rotor disk plane (w = 0 at the hub), by default 18 % L for the H-46: 5 % static
droop plus 13 % elastic deflection::

    margin(t) = w_tip(t) + clearance x L      (inside the sector; < 0 is a strike)

Every file is written atomically (a temporary file in the same folder, then renamed): a run that
is interrupted never leaves a half-written file that looks complete.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from droopstop.drop import drop_peaks

__all__ = ["in_sector", "tunnel_strikes", "blade_summary", "atomic_write", "write_results", "thesis_comparison"]


def in_sector(psi, sector_deg) -> np.ndarray:
    """Whether azimuths ``psi`` [rad] lie in the sector [start, end] [deg] (wrapping through 0)."""
    a, b = (float(x) % 360.0 for x in sector_deg)
    d = np.degrees(np.asarray(psi, float)) % 360.0
    return (d >= a) & (d <= b) if a <= b else (d >= a) | (d <= b)


def tunnel_strikes(t, tip, psi, sector_deg, clearance_m) -> dict:
    """Minimum clearance in the sector (and its time) and every strike: contiguous stretches inside
    the sector with a negative margin, each (start, end, time of the deepest point, depth [m])."""
    t, tip = np.asarray(t, float), np.asarray(tip, float)
    inside = in_sector(psi, sector_deg)
    margin = tip + clearance_m
    out = {"min_clearance_m": None, "min_clearance_time_s": None, "strikes": []}
    if not inside.any():
        return out
    k = int(np.flatnonzero(inside)[np.argmin(margin[inside])])
    out["min_clearance_m"], out["min_clearance_time_s"] = float(margin[k]), float(t[k])
    bad = inside & (margin < 0)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        i = a + int(np.argmin(margin[a:b]))
        out["strikes"].append(
            {"start_s": float(t[a]), "end_s": float(t[b - 1]), "time_s": float(t[i]), "depth_m": float(-margin[i])}
        )
    return out


def _count_rising(flags) -> int:
    f = np.asarray(flags).astype(int)
    return int(np.sum(np.diff(np.concatenate([[0], f])) > 0))


#: the largest tip deflection over the blade length within which the thesis checked its linear
#: theory (section 4.1); results beyond it are flagged
VALID_TIP_OVER_L = 0.3
#: what a drop's summary has and an engagement's does not
DROP_FIELDS = ("first_contact_s", "first_rebound_deg", "main_rebound_deg", "snap_up_over_L")


def validity(summary: dict) -> list:
    """Why a blade's result lies beyond the model's checked range (empty when it does not)."""
    out = []
    for key in ("max_down_tip_m", "max_up_tip_m"):
        ratio = abs(summary[key]) / summary["length_m"]
        if ratio > VALID_TIP_OVER_L:
            out.append(
                f"the tip deflection reaches {ratio:.3g} L ({summary[key]:.3g} m), beyond {VALID_TIP_OVER_L} L: the "
                f"linear beam theory is outside the range the thesis checked it in (section 4.1)"
            )
    return out


def blade_summary(arr, length, sector_deg, clearance_over_L, beta_ds, kind: str = "drop") -> dict:
    """Peaks (and their times), contacts, strains, tunnel clearance and strikes of one blade's rows.
    A drop (``kind`` 'drop' or 'compare') also gets its first contact, first and main rebound and
    snap-up; an engagement gets its releases from the stop instead (a blade that starts on the stop
    has no 'first contact' of a drop)."""
    t = arr["time"]
    tip, beta = arr["tip.deflection"], arr["hinge.angle"]
    strain = np.column_stack([arr[f"gauge[{k}].strain"] for k in (1, 2, 3)])
    ki, ka = int(np.argmin(tip)), int(np.argmax(tip))
    kb, kB = int(np.argmin(beta)), int(np.argmax(beta))
    contacts = int(arr["droopStop.contacts"][-1])
    first = float(arr["droopStop.lastContactTime"][np.argmax(arr["droopStop.contacts"] >= 1)]) if contacts else math.nan
    peaks = drop_peaks(t, beta, tip, strain, length, first, contacts, beta_ds)
    strike = tunnel_strikes(t, tip, arr["rotor.azimuth"], sector_deg, clearance_over_L * length)
    out = {
        "max_down_tip_m": float(tip[ki]),
        "max_down_tip_over_L": float(tip[ki] / length),
        "max_down_tip_time_s": float(t[ki]),
        "max_up_tip_m": float(tip[ka]),
        "max_up_tip_time_s": float(t[ka]),
        "min_hinge_deg": float(np.degrees(beta[kb])),
        "min_hinge_time_s": float(t[kb]),
        "max_hinge_deg": float(np.degrees(beta[kB])),
        "max_hinge_time_s": float(t[kB]),
        "max_strain_microstrain": [float(x * 1e6) for x in strain.max(axis=0)],
        "max_strain_time_s": [float(t[int(np.argmax(strain[:, k]))]) for k in range(3)],
        "droop_stop_contacts": contacts,
        "flap_stop_contacts": _count_rising(arr["flapStop.contact"]),
        "first_contact_s": first,
        "first_rebound_deg": peaks["first_rebound_deg"],
        "main_rebound_deg": peaks["main_rebound_deg"],
        "snap_up_over_L": peaks["snap_up_over_L"],
        "min_tunnel_clearance_m": strike["min_clearance_m"],
        "min_tunnel_clearance_time_s": strike["min_clearance_time_s"],
        "strikes": strike["strikes"],
        "strike": bool(strike["strikes"]),
        "length_m": float(length),
    }
    if kind not in ("drop", "compare"):
        for key in DROP_FIELDS:
            del out[key]
        on = np.asarray(arr["droopStop.contact"]).astype(bool)
        left = np.flatnonzero(on[:-1] & ~on[1:]) + 1  # the samples where the blade was off the stop again
        out["droop_stop_releases"] = int(len(left))
        out["first_release_s"] = float(t[left[0]]) if len(left) else math.nan
    out["validity"] = validity(out)
    return out


def thesis_comparison(summary: dict, reference: dict) -> dict:
    """Percent errors of a blade's peaks against the scenario's reference values, each marked within
    the scenario's tolerance or not."""
    tol = float(reference.get("tolerance_percent", 15.0))
    rows = {}

    def row(name, value, ref):
        err = 100.0 * (value - ref) / abs(ref) if ref else math.nan
        rows[name] = {"model": value, "reference": ref, "error_percent": err, "within_tolerance": abs(err) <= tol}

    if "max_down_tip_over_L" in reference:
        row("max_down_tip_over_L", summary["max_down_tip_over_L"], float(reference["max_down_tip_over_L"]))
    if "max_strain_microstrain" in reference:
        for k, ref in enumerate(np.asarray(reference["max_strain_microstrain"], float)):
            row(f"max_strain_gauge{k + 1}_microstrain", summary["max_strain_microstrain"][k], float(ref))
    if "first_rebound_deg" in reference:
        row("first_rebound_deg", summary["first_rebound_deg"], float(reference["first_rebound_deg"]))
    if "snap_up_over_L" in reference:
        row("snap_up_over_L", summary["snap_up_over_L"], float(reference["snap_up_over_L"]))
    return {"tolerance_percent": tol, "rows": rows}


def _umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write) -> Path:
    """Call ``write(tmp_path)``, then rename the temporary file onto ``path`` (same folder).  The file
    gets the mode any file the user writes gets, 0666 less the umask (mkstemp makes it 0600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _json(obj):
    if isinstance(obj, dict):
        return {k: _json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path, data) -> Path:
    text = json.dumps(_json(data), indent=2, sort_keys=False) + "\n"
    return atomic_write(path, lambda p: p.write_text(text))


def timeseries_table(time, rotor_speed, airwake_mid, blades: dict) -> np.ndarray:
    """One structured array (FMPy's result format: 'time' first): rotor.speed, then per blade
    ``<blade>.<output>`` and ``<blade>.airwake75`` (V_z near 75 % R)."""
    names = [("time", float), ("rotor.speed", float)]
    for b, arr in blades.items():
        names += [(f"{b}.{n}", float) for n in arr.dtype.names[1:]] + [(f"{b}.airwake75", float)]
    n = min([len(time)] + [len(a) for a in blades.values()])
    out = np.zeros(n, dtype=names)
    out["time"] = time[:n]
    out["rotor.speed"] = rotor_speed[:n]
    for b, arr in blades.items():
        for name in arr.dtype.names[1:]:
            out[f"{b}.{name}"] = arr[name][:n]
        out[f"{b}.airwake75"] = airwake_mid[b][:n]
    return out


def write_results(folder: Path, table: np.ndarray, summary: dict, plots) -> dict:
    """timeseries.csv (fmpy.util.write_csv), summary.json and the plots, each written atomically."""
    from fmpy.util import write_csv

    folder = Path(folder)
    paths = {
        "timeseries": atomic_write(folder / "timeseries.csv", lambda p: write_csv(str(p), table)),
        "summary": write_json(folder / "summary.json", summary),
    }
    for name, draw in plots.items():
        paths[name] = atomic_write(folder / f"{name}.png", lambda p, d=draw: d(p))
    return paths
