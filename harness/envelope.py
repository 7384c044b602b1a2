"""Safe-engagement envelopes (thesis Fig. 4-22, Ref. 15): a sweep of wind speed over the deck and
relative wind azimuth, one harness run through the FMU per case, on Dask distributed.

    droopstop envelope SCENARIO.toml [--scheduler ADDRESS] [--workers N] [--out DIR] [--resume]

An envelope scenario names a base engagement and/or disengagement scenario and a grid::

    [scenario]
    name = "h46_envelope"
    kind = "envelope"
    [envelope]
    engage = "h46_engage"            # a scenario of scenarios/ or a path (relative to this file)
    disengage = "h46_disengage"
    speeds_kt = [0, 5, ..., 60]       # default 0 to 60 kt in steps of 5
    azimuths_deg = [0, 15, ..., 345]  # default 0 to 345 deg in steps of 15
    stop_time = 15.0                  # optional: shorter runs than the base scenarios'
    blades = 3                        # optional: instead of the base scenarios' count

Each case keeps everything of its base scenario (rotor-speed profile, gust ratios, blades) but the
wind.  Cases run as Dask tasks (an embedded LocalCluster with one worker process per core,
listening on localhost only, or an existing cluster at ``--scheduler``); each worker receives the
FMU's bytes once and loads it once.  Every finished case is appended to ``cases.csv`` at once
(one line, flushed and fsynced, written only by the client): a sweep killed at any moment keeps
every finished case, and ``--resume`` runs only the others.  A case that fails is retried once,
then recorded with its message; the sweep goes on.  At the end: ``envelope.csv`` (the grid) and
``envelope.png`` (the polar chart).
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .results import atomic_write, in_sector
from .scenario import SCHEMA as SCENARIO_SCHEMA
from .scenario import (
    Field,
    ScenarioError,
    check_field,
    check_name,
    field_error,
    find_scenario,
    load_scenario,
    load_validated,
)
from .sources import KT

__all__ = ["Envelope", "load_envelope", "run_case", "sweep", "COLUMNS", "read_cases"]

COLUMNS = (
    "case",
    "kind",
    "speed_kt",
    "azimuth_deg",
    "realisation",
    "seed",
    "status",
    "strike",
    "max_down_tip_in_sector_m",
    "min_clearance_m",
    "stop_contacts",
    "wall_time_s",
    "message",
)
#: columns that depend on the machine's speed, not on the physics (left out of the byte comparison)
TIMING = ("wall_time_s",)

ENVELOPE_SCHEMA = {
    "engage": Field((str,), None),
    "disengage": Field((str,), None),
    "speeds_kt": Field((list,), None),
    "azimuths_deg": Field((list,), None),
    "stop_time": Field((int, float), None, lo=0.0, hi=600.0, lo_open=True),
    "blades": Field((int,), None, lo=1, hi=8),
    "realisations": Field((int,), None, lo=1, hi=100000, doc="turbulence realisations per cell"),
    "risk": Field((int, float), None, lo=0.0, hi=1.0, lo_open=True, doc="the boundary's upper-bound risk level"),
}

#: the two-sided 95 % normal quantile of the Wilson interval
Z95 = 1.959963984540054


@dataclass
class Envelope:
    path: Path
    name: str
    bases: dict  # kind -> Scenario
    speeds_kt: list
    azimuths_deg: list
    realisations: int = 1  # > 1: that many turbulence realisations per cell (a probabilistic envelope)
    risk: float = 0.05  # the boundary: cells whose strike probability's upper 95 % bound is above it

    def cases(self) -> list:
        """(case id, kind, speed [kt], azimuth [deg], realisation or None) of every case, in a fixed
        order (realisation None: the deterministic envelope, one case per cell)."""
        ks = [None] if self.realisations == 1 else list(range(self.realisations))
        return [
            (case_id(kind, v, a, k), kind, v, a, k)
            for kind in self.bases
            for v in self.speeds_kt
            for a in self.azimuths_deg
            for k in ks
        ]


def case_id(kind: str, speed_kt: float, azimuth_deg: float, realisation: int | None = None) -> str:
    cell = f"{kind}:{speed_kt:g}kt:{azimuth_deg:g}deg"
    return cell if realisation is None else f"{cell}#r{realisation}"


def realisation_seed(seed: int, kind: str, speed_kt: float, azimuth_deg: float, realisation: int) -> int:
    """The turbulence seed of one realisation of a cell, derived from the case (and the base
    scenario's seed): a sweep is reproducible and --resume exact per (cell, realisation)."""
    text = f"{int(seed)}|{kind}|{speed_kt:g}|{azimuth_deg:g}|{int(realisation)}"
    return int(hashlib.sha256(text.encode()).hexdigest()[:15], 16)


def wilson(strikes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval (lower, upper) of a probability from ``strikes`` of ``n`` trials."""
    if n <= 0:
        return 0.0, 1.0
    p = strikes / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def _grid(path, key, value, lo, hi):
    if (
        not isinstance(value, list)
        or not value
        or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
            for v in value
        )
    ):
        raise field_error(path, f"envelope.{key}", value, f"a non-empty list of numbers in [{lo:g}, {hi:g}]")
    if len(set(value)) != len(value):
        raise field_error(path, f"envelope.{key}", value, "distinct values", "repeats a value")
    return [float(v) for v in value]


def load_envelope(path) -> Envelope:
    """Read an envelope scenario (raises ScenarioError naming the file, key, value and what is allowed)."""
    return load_validated(path, _envelope, "envelope scenario")


def _envelope(path: Path, doc: dict) -> Envelope:
    for key in doc:
        if key not in ("scenario", "envelope"):
            raise field_error(path, f"[{key}]", doc[key], "the tables scenario, envelope", "is unknown")
    head = doc.get("scenario", {})
    if not isinstance(head, dict) or head.get("kind") != "envelope":
        raise field_error(path, "scenario.kind", head.get("kind") if isinstance(head, dict) else head, "'envelope'")
    name = head.get("name")
    check_field(path, "scenario.name", SCENARIO_SCHEMA["scenario"]["name"], name)
    check_name(path, "scenario.name", name)
    env = doc.get("envelope", {})
    if not isinstance(env, dict):
        raise field_error(path, "[envelope]", env, "a table")
    for key, value in env.items():
        if key not in ENVELOPE_SCHEMA:
            raise field_error(
                path, f"envelope.{key}", value, f"the keys {', '.join(sorted(ENVELOPE_SCHEMA))}", "is unknown"
            )
        if value is not None:
            check_field(path, f"envelope.{key}", ENVELOPE_SCHEMA[key], value)
    bases = {}
    for kind in ("engage", "disengage"):
        ref = env.get(kind)
        if ref is None:
            continue
        found = find_scenario(ref, path.parent) if isinstance(ref, str) else None
        if found is None:
            raise field_error(
                path, f"envelope.{kind}", ref, "a scenario file or the name of one in scenarios/", "is not found"
            )
        base = load_scenario(found)
        if base.kind != "engage":
            raise field_error(path, f"envelope.{kind}", ref, "an engage-kind scenario", f"is a {base.kind!r} scenario")
        if env.get("stop_time") is not None:
            base.stop_time = float(env["stop_time"])
            base.step = min(base.step, base.stop_time)
        if env.get("blades") is not None:
            base.blades = int(env["blades"])
        bases[kind] = base
    if not bases:
        raise field_error(path, "envelope.engage", None, "an engage and/or a disengage base scenario", "is missing")
    speeds = _grid(path, "speeds_kt", env.get("speeds_kt", list(range(0, 61, 5))), 0.0, 150.0)
    azimuths = _grid(path, "azimuths_deg", env.get("azimuths_deg", list(range(0, 346, 15))), -360.0, 360.0)
    out = Envelope(path, name, bases, speeds, azimuths)
    if env.get("risk") is not None:
        out.risk = float(env["risk"])
    if env.get("realisations") is not None:
        set_realisations(out, int(env["realisations"]), f"{path}: envelope.realisations")
    return out


def set_realisations(envelope: Envelope, n: int, where: str) -> None:
    """Make ``envelope`` probabilistic with ``n`` realisations per cell (ScenarioError naming ``where``
    when n is not an integer >= 1, or > 1 for a base scenario without a turbulence term)."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100000:
        raise ScenarioError(f"{where} = {n!r} is out of range; allowed: an integer in [1, 100000]")
    if n > 1:
        for kind, base in envelope.bases.items():
            if not any(t.kind == "turbulence" for t in base.airwake.terms):
                raise ScenarioError(
                    f"{where} = {n} needs a turbulence airwake term in the {kind} base scenario {base.name!r}: "
                    f"the realisations of a deterministic airwake are all the same run"
                )
    envelope.realisations = n


# ---------------------------------------------------------------------------- the task
_LOADED: dict = {}  # per worker process: FMU digest -> Coupling (the FMU is extracted and loaded once)


def _coupling(fmu_bytes: bytes | None):
    from .coupling import Coupling
    from .fmu_run import install_exit_fix

    if fmu_bytes is None:  # the in-process core engine
        c = _LOADED.get("core")
        if c is None:
            c = _LOADED["core"] = Coupling(None, "core")
        return c
    key = hashlib.sha256(fmu_bytes).hexdigest()
    c = _LOADED.get(key)
    if c is None:
        install_exit_fix()
        folder = Path(tempfile.mkdtemp(prefix="droopstop-fmu-"))
        path = folder / "DroopStopBlade.fmu"
        path.write_bytes(fmu_bytes)
        c = _LOADED[key] = Coupling(path)
    return c


class CaseFailed(RuntimeError):
    """A case whose run failed (raised so that Dask retries it once)."""


def run_case(
    fmu_bytes: bytes | None, base, kind: str, speed_kt: float, azimuth_deg: float, realisation: int | None = None
) -> dict:
    """One envelope case: the base scenario in this wind (and, ``realisation`` not None, that
    realisation of its turbulence); the row of cases.csv (raises CaseFailed).  ``fmu_bytes``: the
    FMU to run it through, or None for the FMU's core in this process."""
    from .coupling import blade_specs

    tic = time.perf_counter()
    coupling = _coupling(fmu_bytes)
    terms, seed = base.airwake.terms, ""
    if realisation is not None:
        terms = [
            replace(t, seed=realisation_seed(t.seed, kind, speed_kt, azimuth_deg, realisation))
            if t.kind == "turbulence"
            else t
            for t in terms
        ]
        seed = next(t.seed for t in terms if t.kind == "turbulence")
    airwake = replace(base.airwake, speed=speed_kt * KT, azimuth_deg=azimuth_deg, terms=terms)
    blades = blade_specs(base)
    res = coupling.run(blades, base.stop_time, base.step, base.rpm, airwake, base.pitch, base.length)
    if not res.ok:
        raise CaseFailed(res.message)
    clearance = base.clearance_over_L * base.length
    deepest, margin, contacts = math.inf, math.inf, 0
    for b in blades:
        arr = res.blades[b.name]
        inside = in_sector(arr["rotor.azimuth"], b.sector_deg)
        if inside.any():
            deepest = min(deepest, float(arr["tip.deflection"][inside].min()))
            margin = min(margin, float((arr["tip.deflection"][inside] + clearance).min()))
        contacts += int(arr["droopStop.contacts"][-1]) + int(np.sum(np.diff(arr["flapStop.contact"].astype(int)) > 0))
    return {
        "case": case_id(kind, speed_kt, azimuth_deg, realisation),
        "kind": kind,
        "speed_kt": speed_kt,
        "azimuth_deg": azimuth_deg,
        "realisation": "" if realisation is None else realisation,
        "seed": seed,
        "status": "finished",
        "strike": int(margin < 0),
        "max_down_tip_in_sector_m": deepest if math.isfinite(deepest) else "",
        "min_clearance_m": margin if math.isfinite(margin) else "",
        "stop_contacts": contacts,
        "wall_time_s": time.perf_counter() - tic,
        "message": "",
    }


# ---------------------------------------------------------------------------- the store
def _format(row: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([repr(row[c]) if isinstance(row[c], float) else row[c] for c in COLUMNS])
    return buf.getvalue()


def read_cases(store: Path) -> dict:
    """Finished rows of cases.csv by case id (a torn last line of a killed sweep is dropped)."""
    if not store.exists():
        return {}
    text = store.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(io.StringIO(text)))
    return {r["case"]: r for r in rows}


class Store:
    """cases.csv, append-only: one flushed, fsynced line per finished case."""

    def __init__(self, path: Path, resume: bool):
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists() and not resume:
            raise ScenarioError(f"{path} exists: pass --resume to continue that sweep, or another --out")
        if path.exists():
            text = path.read_text()
            if text and not text.endswith("\n"):  # a line torn by a kill: cut it off
                with open(path, "r+") as fh:
                    fh.truncate(len(text[: text.rfind("\n") + 1].encode()))
        new = not path.exists() or path.stat().st_size == 0
        self.fh = open(path, "a", newline="")
        if new:
            self.fh.write(",".join(COLUMNS) + "\n")
            self._sync()

    def _sync(self):
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def append(self, row: dict):
        self.fh.write(_format(row))
        self._sync()

    def close(self):
        self.fh.close()


# ---------------------------------------------------------------------------- the sweep
def _failed_row(kind, speed, azimuth, message, wall, realisation=None) -> dict:
    return {
        "case": case_id(kind, speed, azimuth, realisation),
        "kind": kind,
        "speed_kt": speed,
        "azimuth_deg": azimuth,
        "realisation": "" if realisation is None else realisation,
        "seed": "",
        "status": "failed",
        "strike": "",
        "max_down_tip_in_sector_m": "",
        "min_clearance_m": "",
        "stop_contacts": "",
        "wall_time_s": wall,
        "message": message.replace("\n", " ")[:500],
    }


#: how long a connection to an existing scheduler may take [s]
CONNECT_TIMEOUT_S = 10.0


def connect(address: str):
    """A Dask client of the scheduler at ``address``, or ScenarioError naming it (within
    CONNECT_TIMEOUT_S when nothing answers there)."""
    from dask.distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ScenarioError(
            f"cannot reach the Dask scheduler at {address!r} within {CONNECT_TIMEOUT_S:g} s "
            f"({type(exc).__name__}: {exc}); is it running, and is the address right?"
        ) from None


def sweep(
    envelope: Envelope,
    fmu: Path,
    out: Path,
    scheduler=None,
    workers=None,
    resume=False,
    progress=True,
    dashboard="127.0.0.1:0",
    log=print,
    engine: str = "fmu",
) -> dict:
    """Run the envelope's cases not yet in ``out/<name>/cases.csv``; returns counts and paths.

    ``workers``: processes of the embedded cluster (default one per core); 0 runs the cases
    serially in this process, without Dask.  ``scheduler``: the address of an existing cluster.
    ``engine``: 'fmu' runs every case through ``fmu`` in FMPy, 'core' through the FMU's core in
    the worker (``fmu`` unused; the same rows but the wall times, tests/test_engines.py)."""
    from .coupling import ENGINES

    if engine not in ENGINES:
        raise ScenarioError(f"engine {engine!r} is not allowed; allowed: {', '.join(ENGINES)}")
    folder = Path(out) / envelope.name
    store_path = folder / "cases.csv"
    if store_path.exists() and not resume:
        raise ScenarioError(f"{store_path} exists: pass --resume to continue that sweep, or another --out")
    client = None
    if workers != 0 and scheduler is not None:
        # connect before anything is written: an address nothing answers leaves no file behind
        client = connect(scheduler)
    store = Store(store_path, resume)
    done = read_cases(store_path)
    todo = [c for c in envelope.cases() if c[0] not in done]
    log(f"{envelope.name}: {len(envelope.cases())} cases, {len(done)} already done, {len(todo)} to run")
    fmu_bytes = Path(fmu).read_bytes() if engine == "fmu" else None
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="case", mininterval=0.5, delay=1.0)
    counts = {"finished": 0, "failed": 0}

    def record(row):
        # One place for a finished case: durable first (the store fsyncs), then the counters.
        store.append(row)
        counts["finished" if row["status"] == "finished" else "failed"] += 1
        if bar:
            bar.update()

    try:
        if workers == 0:
            for _cid, kind, v, a, k in todo:
                tic = time.perf_counter()
                try:
                    row = run_case(fmu_bytes, envelope.bases[kind], kind, v, a, k)
                except CaseFailed:
                    try:  # retried once, as Dask would
                        row = run_case(fmu_bytes, envelope.bases[kind], kind, v, a, k)
                    except CaseFailed as exc:
                        row = _failed_row(kind, v, a, str(exc), time.perf_counter() - tic, k)
                record(row)
        else:
            import dask
            from dask.distributed import Client, LocalCluster, as_completed

            cluster = None
            if scheduler is None:
                n = workers or os.cpu_count() or 1
                # Dask's statistical profiler walks the task thread's stack every 10 ms; on these
                # CPU-bound cases it cost 3-9 % of each case (measured, 6 cases, 1 worker), so the
                # embedded cluster runs without it (the dashboard's Profile tab stays empty).
                with dask.config.set({"distributed.worker.profile.enabled": False}):
                    cluster = LocalCluster(
                        n_workers=n,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=dashboard,
                        # Dask's own logs at CRITICAL only: every failure of a case reaches the sweep
                        # through its future (a failed row with the reason), and at the cluster's close
                        # a worker's heartbeat racing the scheduler's shutdown logged a harmless
                        # CommClosedError with its traceback (measured on a slower machine, make demo)
                        silence_logs=50,
                    )
                client = Client(cluster)
            # else: connected before the store was opened
            try:
                if client.dashboard_link:
                    log(f"Dask dashboard: {client.dashboard_link}")
                blob = None if fmu_bytes is None else client.scatter(fmu_bytes, broadcast=True)
                bases = {k: client.scatter(b, broadcast=True) for k, b in envelope.bases.items()}
                futures = {}
                for cid, kind, v, a, k in todo:
                    f = client.submit(
                        run_case, blob, bases[kind], kind, v, a, k, key=f"case-{cid}", retries=1, pure=False
                    )
                    futures[f] = (kind, v, a, k, time.perf_counter())
                for f in as_completed(futures):
                    kind, v, a, k, tic = futures[f]
                    if f.status == "finished":
                        row = f.result()
                    else:
                        exc = f.exception()
                        row = _failed_row(kind, v, a, f"{type(exc).__name__}: {exc}", time.perf_counter() - tic, k)
                    record(row)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        store.close()
        if bar:
            bar.close()
    rows = read_cases(store_path)
    paths = write_envelope(envelope, rows, folder)
    return {
        "cases": len(envelope.cases()),
        "ran": counts["finished"] + counts["failed"],
        "failed": counts["failed"],
        "skipped": len(done),
        "store": store_path,
        **paths,
    }


# ---------------------------------------------------------------------------- the envelope
#: envelope.csv of a probabilistic envelope: one row per cell
CELL_COLUMNS = (
    "kind",
    "speed_kt",
    "azimuth_deg",
    "realisations",
    "finished",
    "strikes",
    "strike_probability",
    "wilson95_low",
    "wilson95_high",
    "unsafe",
    "clearance_mean_m",
    "clearance_p5_m",
    "clearance_worst_m",
)


def cell_statistics(envelope: Envelope, rows: dict, kind: str, v: float, a: float) -> dict:
    """A probabilistic cell from its realisations' rows: the strike probability with its 95 % Wilson
    interval, whether its upper bound is above the risk level (the boundary), and the minimum-
    clearance distribution over the realisations (mean, 5th percentile, worst)."""
    got = [rows.get(case_id(kind, v, a, k)) for k in range(envelope.realisations)]
    done = [r for r in got if r is not None and r["status"] == "finished"]
    strikes = sum(int(r["strike"]) for r in done)
    lo, hi = wilson(strikes, len(done))
    clear = np.array([float(r["min_clearance_m"]) for r in done if r["min_clearance_m"] not in ("", None)])
    return {
        "kind": kind,
        "speed_kt": f"{v:g}",
        "azimuth_deg": f"{a:g}",
        "realisations": envelope.realisations,
        "finished": len(done),
        "strikes": strikes,
        "strike_probability": repr(strikes / len(done)) if done else "",
        "wilson95_low": repr(lo) if done else "",
        "wilson95_high": repr(hi) if done else "",
        "unsafe": int(hi > envelope.risk) if done else "",
        "clearance_mean_m": repr(float(clear.mean())) if len(clear) else "",
        "clearance_p5_m": repr(float(np.percentile(clear, 5))) if len(clear) else "",
        "clearance_worst_m": repr(float(clear.min())) if len(clear) else "",
    }


def write_envelope(envelope: Envelope, rows: dict, folder: Path) -> dict:
    """envelope.csv (the grid, sorted) and envelope.png (the polar chart)."""
    if envelope.realisations > 1:
        return _write_probabilistic(envelope, rows, folder)
    lines = ["kind,speed_kt,azimuth_deg,status,strike,min_clearance_m,max_down_tip_in_sector_m"]
    grids = {}
    for kind in envelope.bases:
        S = np.full((len(envelope.speeds_kt), len(envelope.azimuths_deg)), np.nan)
        for i, v in enumerate(envelope.speeds_kt):
            for j, a in enumerate(envelope.azimuths_deg):
                r = rows.get(case_id(kind, v, a))
                if r is None:
                    lines.append(f"{kind},{v:g},{a:g},missing,,,")
                    continue
                lines.append(
                    f"{kind},{v:g},{a:g},{r['status']},{r['strike']},{r['min_clearance_m']},"
                    f"{r['max_down_tip_in_sector_m']}"
                )
                if r["status"] == "finished":
                    S[i, j] = float(r["strike"])
        grids[kind] = S
    text = "\n".join(lines) + "\n"
    csv_path = atomic_write(folder / "envelope.csv", lambda p: p.write_text(text))
    png = atomic_write(folder / "envelope.png", lambda p: _polar_chart(envelope, grids, p))
    return {"envelope_csv": csv_path, "envelope_png": png}


def _write_probabilistic(envelope: Envelope, rows: dict, folder: Path) -> dict:
    lines = [",".join(CELL_COLUMNS)]
    grids, unsafe = {}, {}
    for kind in envelope.bases:
        shape = (len(envelope.speeds_kt), len(envelope.azimuths_deg))
        P, U = np.full(shape, np.nan), np.full(shape, np.nan)
        for i, v in enumerate(envelope.speeds_kt):
            for j, a in enumerate(envelope.azimuths_deg):
                c = cell_statistics(envelope, rows, kind, v, a)
                lines.append(",".join(str(c[k]) for k in CELL_COLUMNS))
                if c["finished"]:
                    P[i, j], U[i, j] = float(c["strike_probability"]), float(c["unsafe"])
        grids[kind], unsafe[kind] = P, U
    text = "\n".join(lines) + "\n"
    csv_path = atomic_write(folder / "envelope.csv", lambda p: p.write_text(text))
    png = atomic_write(folder / "envelope.png", lambda p: _polar_chart(envelope, grids, p, unsafe))
    return {"envelope_csv": csv_path, "envelope_png": png}


def _polar_chart(envelope: Envelope, grids: dict, path: Path, unsafe: dict | None = None):
    """Ship-envelope layout: relative wind azimuth around (0 = the bow at the top, clockwise, 90 =
    starboard), wind speed over the deck outwards; safe green, strike red, failed or missing grey;
    the strike boundary drawn where safe and unsafe cells meet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    kinds = list(grids)
    fig, axes = plt.subplots(
        1, len(kinds), subplot_kw={"projection": "polar"}, figsize=(5.5 * len(kinds), 5.5), constrained_layout=True
    )
    axes = np.atleast_1d(axes)
    az = np.asarray(envelope.azimuths_deg, float)
    v = np.asarray(envelope.speeds_kt, float)
    # cell edges: half-way between grid points (wrapping in azimuth)
    order = np.argsort(az % 360.0)
    az_sorted = az[order] % 360.0
    da = np.diff(np.concatenate([az_sorted, [az_sorted[0] + 360.0]]))
    a_edges = np.concatenate([az_sorted - np.concatenate([[da[-1]], da[:-1]]) / 2, [az_sorted[-1] + da[-1] / 2]])
    dv = np.diff(v) if len(v) > 1 else np.array([5.0])
    v_edges = np.concatenate([[max(0.0, v[0] - dv[0] / 2)], (v[:-1] + v[1:]) / 2, [v[-1] + dv[-1] / 2]])
    if unsafe is None:
        cmap = ListedColormap(["#3a9d4a", "#d6342c"]).with_extremes(bad="#bbbbbb")
    else:  # a probabilistic envelope: the strike probability as a colour scale
        cmap = plt.get_cmap("RdYlGn_r").with_extremes(bad="#bbbbbb")
    boundaries = grids if unsafe is None else unsafe
    for ax, kind in zip(axes, kinds):
        S = np.ma.masked_invalid(grids[kind][:, order])
        T, R = np.meshgrid(np.radians(a_edges), v_edges)
        mesh = ax.pcolormesh(T, R, S, cmap=cmap, vmin=0, vmax=1, shading="flat", edgecolors="white", linewidth=0.3)
        if unsafe is not None:
            fig.colorbar(mesh, ax=ax, shrink=0.7, pad=0.1, label="strike probability")
        B = boundaries[kind]
        if np.nanmax(B, initial=0) > 0 and np.nanmin(B, initial=1) < 1 and len(v) > 1:
            tc = np.radians(np.concatenate([az_sorted, [az_sorted[0] + 360.0]]))
            Z = np.concatenate([B[:, order], B[:, order[:1]]], axis=1)
            Tc, Rc = np.meshgrid(tc, v)
            ax.contour(Tc, Rc, np.nan_to_num(Z, nan=0.0), levels=[0.5], colors="k", linewidths=1.6)
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        ax.set_rlim(0, v_edges[-1])
        ax.set_title(f"{kind}: tunnel-strike envelope", fontsize=11)
        ax.text(0, v_edges[-1] * 1.12, "bow", ha="center", fontsize=8)
    if unsafe is None:
        what = "safe (green) / strike (red) by wind over the deck [kt] and relative azimuth"
    else:
        what = (
            f"strike probability, {envelope.realisations} turbulence realisations per cell\n"
            f"boundary (black): its upper 95 % bound above {envelope.risk:g}"
        )
    fig.suptitle(f"{envelope.name}\n{what}", fontsize=10)
    fig.savefig(path, format="png", dpi=110)
    plt.close(fig)
