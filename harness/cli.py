"""The ``droopstop`` command (also ``python -m harness``).

    droopstop run SCENARIO.toml [--out DIR] [--fmu FILE] [--no-progress]
    droopstop list [--dir DIR]
    droopstop show SCENARIO
    droopstop build-fmu [-o FILE]
    droopstop envelope SCENARIO.toml [--scheduler ADDRESS] [--workers N] [--out DIR] [--resume]

Exit status: 0 success, 2 bad input (a scenario, a flag), 1 a simulation that failed (its partial
results are written all the same and the reason printed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .coupling import ENGINES
from .scenario import SCENARIOS, find_scenario

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own exit status for bad flags is 2 already; keep its text
        self.print_usage(sys.stderr)
        print(f"droopstop: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _resolve(name: str) -> Path:
    """A scenario path, or the name of one in scenarios/ (with or without .toml)."""
    p = Path(name)
    if p.exists():
        return p
    return find_scenario(name) or p


def ensure_fmu(path: Path | None) -> Path:
    """The FMU to run: ``path``, or dist/DroopStopBlade.fmu, built if missing or older than its sources."""
    if path is not None:
        return path
    fmu = ROOT / "dist" / "DroopStopBlade.fmu"
    sources = [ROOT / "build_fmu.py", *(ROOT / "fmu_src").rglob("*.py"), *(ROOT / "fmu_src").rglob("*.c")]
    if not fmu.exists() or fmu.stat().st_mtime < max(s.stat().st_mtime for s in sources):
        sys.path.insert(0, str(ROOT))
        import build_fmu

        print(f"building {fmu} ...", file=sys.stderr)
        build_fmu.build(fmu)
    return fmu


def _progress(total: float, enabled: bool):
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        unit="s",
        unit_scale=False,
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}]",
        mininterval=0.5,
        delay=1.0,
        file=sys.stderr,
    )
    state = {"t": 0.0}

    def update(t):
        bar.update(max(0.0, t - state["t"]))
        state["t"] = t

    return update, bar.close


def _fmu_problem(path) -> str | None:
    """Why ``--fmu`` cannot be used (None when it can, or when none is given)."""
    import zipfile

    if path is None:
        return None
    if not path.is_file():
        return f"--fmu {str(path)!r} does not exist (or is not a file)"
    if not zipfile.is_zipfile(path):
        return f"--fmu {str(path)!r} is not an FMU: an FMU is a zip archive, this file is not one"
    try:
        with zipfile.ZipFile(path) as z:
            if "modelDescription.xml" not in z.namelist():
                return f"--fmu {str(path)!r} is not an FMU: the archive has no modelDescription.xml"
    except (zipfile.BadZipFile, OSError) as exc:
        return f"--fmu {str(path)!r} is not a readable FMU: {exc}"
    return None


def _engine_fmu(args) -> Path | None:
    """The FMU of ``--engine fmu`` (built when needed, pythonfmu's exit fix installed), None for core."""
    if args.engine != "fmu":
        return None
    from harness.fmu_run import install_exit_fix

    install_exit_fix()
    return ensure_fmu(args.fmu)


def _engine_problem(args) -> str | None:
    if args.engine == "core" and args.fmu is not None:
        return f"--fmu {str(args.fmu)!r} is for --engine fmu; --engine core runs the FMU's core in this process"
    return None


def scheduler_problem(address: str) -> str | None:
    """Why a Dask scheduler address is malformed (None when it is well formed): [tcp|tls|ws|wss|inproc]://
    host:port or host:port, the port a number in [1, 65535]."""
    import re

    m = re.fullmatch(r"(?:(tcp|tls|ws|wss)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([^:/]*)/?", address)
    if not m:
        return (f"--scheduler {address!r} is not a scheduler address: use tcp://host:port (for example "
                f"tcp://127.0.0.1:8786)")
    port = m.group(3)
    if not (port.isdigit() and 1 <= int(port) <= 65535):
        return f"--scheduler {address!r}: the port {port!r} is not a number in [1, 65535]; use tcp://host:port"
    return None


def cmd_run(args) -> int:

    from .runner import run_scenario
    from .scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(_resolve(args.scenario))
    except ScenarioError as exc:
        print(f"droopstop: bad scenario: {exc}", file=sys.stderr)
        return 2
    if args.stop_time is not None:
        if not (math.isfinite(args.stop_time) and args.stop_time > 0):
            print(f"droopstop: bad input: --stop-time {args.stop_time!r} must be a time > 0 s", file=sys.stderr)
            return 2
        scenario.stop_time = args.stop_time
        scenario.step = min(scenario.step, args.stop_time)
    why = _engine_problem(args) or _fmu_problem(args.fmu)
    if why:
        print(f"droopstop: bad input: {why}", file=sys.stderr)
        return 2
    fmu = _engine_fmu(args)
    runs = max(1, len(scenario.methods)) if scenario.kind == "compare" else 1
    update, close = _progress(scenario.stop_time * runs, not args.no_progress)
    done = {"offset": 0.0, "last": 0.0}

    def progress(t):
        if update is None:
            return
        if t < done["last"]:
            done["offset"] += scenario.stop_time
        done["last"] = t
        update(done["offset"] + t)

    tic = time.perf_counter()
    try:
        outcome = run_scenario(scenario, fmu, args.out, progress, engine=args.engine)
    finally:
        close()
    wall = time.perf_counter() - tic
    s = outcome.summary
    line = f"{scenario.name}: {outcome.status} in {wall:.1f} s -> {outcome.folder}"
    if "strike" in s:
        line += f"; tunnel strike: {'YES' if s['strike'] else 'no'}"
        if s.get("min_tunnel_clearance_m") is not None:
            line += f", min clearance {s['min_tunnel_clearance_m']:.3f} m"
    print(line)
    for why in s.get("validity", []):
        print(f"droopstop: beyond the model's checked range: {why}", file=sys.stderr)
    if not outcome.ok:
        print(f"droopstop: simulation failed: {outcome.message} (partial results written)", file=sys.stderr)
        return 1
    return 0


def cmd_list(args) -> int:
    from .scenario import ScenarioError, load_scenario

    folder = args.dir
    if not folder.is_dir():
        print(f"droopstop: bad input: --dir {str(folder)!r} is not a folder", file=sys.stderr)
        return 2
    from .envelope import load_envelope

    for p in sorted(folder.glob("*.toml")):
        try:
            if 'kind = "envelope"' in p.read_text():
                env = load_envelope(p)
                print(
                    f"{p.stem:22s} envelope {len(env.cases())} cases: {', '.join(env.bases)} x "
                    f"{len(env.speeds_kt)} speeds x {len(env.azimuths_deg)} azimuths"
                )
                continue
            sc = load_scenario(p)
            print(f"{p.stem:22s} {sc.kind:8s} {sc.description}")
        except ScenarioError as exc:
            print(f"{p.stem:22s} INVALID  {exc}")
    return 0


def cmd_show(args) -> int:
    from .envelope import load_envelope
    from .scenario import ScenarioError, load_scenario, read_toml

    path = _resolve(args.scenario)
    try:
        head = read_toml(path).get("scenario")
        if isinstance(head, dict) and head.get("kind") == "envelope":
            env = load_envelope(path)
        else:
            env, sc = None, load_scenario(path)
    except ScenarioError as exc:
        print(f"droopstop: bad scenario: {exc}", file=sys.stderr)
        return 2
    print(path.read_text().rstrip())
    print("\n# resolved:")
    if env is not None:
        info = {
            "kind": "envelope",
            "cases": len(env.cases()),
            "base_scenarios": {kind: base.name for kind, base in env.bases.items()},
            "speeds_kt": env.speeds_kt,
            "azimuths_deg": env.azimuths_deg,
            "realisations": env.realisations,
            "risk": env.risk,
            "stop_time_s": next(iter(env.bases.values())).stop_time,
            "blades": next(iter(env.bases.values())).blades,
        }
        print(json.dumps(info, indent=2, default=str))
        return 0
    info = {
        "kind": sc.kind,
        "parameters": sc.parameters,
        "stop_time_s": sc.stop_time,
        "step_s": sc.step,
        "blades": sc.blades,
        "rotors": [r.name for r in sc.rotors],
        "nominal_speed_rad_s": sc.nominal_speed,
        "rotor_speed_at_end_percent_NR": 100 * sc.rpm.fraction(sc.stop_time),
        "wind_u_v_m_s": sc.airwake.wind,
    }
    print(json.dumps(info, indent=2, default=str))
    return 0


def cmd_envelope(args) -> int:

    from .envelope import load_envelope, sweep
    from .scenario import ScenarioError

    if args.workers is not None and args.workers < 0:
        print(f"droopstop: bad input: --workers {args.workers} must be >= 0 (0: serial, no Dask)", file=sys.stderr)
        return 2
    if args.scheduler is not None and args.workers is not None:
        print(
            "droopstop: bad input: --workers is for the embedded cluster; with --scheduler the cluster's own "
            "workers run the cases",
            file=sys.stderr,
        )
        return 2
    try:
        env = load_envelope(_resolve(args.scenario))
    except ScenarioError as exc:
        print(f"droopstop: bad scenario: {exc}", file=sys.stderr)
        return 2
    if args.realisations is not None:
        from .envelope import set_realisations

        try:
            set_realisations(env, args.realisations, "--realisations")
        except ScenarioError as exc:
            print(f"droopstop: bad input: {exc}", file=sys.stderr)
            return 2
    why = (
        _engine_problem(args)
        or _fmu_problem(args.fmu)
        or (args.scheduler is not None and scheduler_problem(args.scheduler))
    )
    if why:
        print(f"droopstop: bad input: {why}", file=sys.stderr)
        return 2
    if args.scheduler is not None:
        from .envelope import connect

        try:  # before anything is built or written: an address nothing answers fails at once
            connect(args.scheduler).close()
        except ScenarioError as exc:
            print(f"droopstop: bad input: {exc}", file=sys.stderr)
            return 2
    fmu = _engine_fmu(args)
    tic = time.perf_counter()
    try:
        result = sweep(
            env,
            fmu,
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
            progress=not args.no_progress,
            dashboard=args.dashboard,
            engine=args.engine,
        )
    except ScenarioError as exc:
        print(f"droopstop: bad input: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - tic
    print(
        f"{env.name}: {result['ran']} cases run ({result['failed']} failed), {result['skipped']} already done, "
        f"{result['cases']} in all, {wall:.1f} s -> {result['envelope_png']}"
    )
    return 0


def cmd_build(args) -> int:
    sys.path.insert(0, str(ROOT))
    import build_fmu

    argv = ["-o", str(args.output)] if args.output else []
    return build_fmu.main(argv)


def main(argv=None) -> int:
    ap = _Parser(prog="droopstop", description="Rotor blade / droop-stop impact scenarios through the FMU.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("run", help="run a scenario")
    p.add_argument("scenario", help="a scenario file, or the name of one in scenarios/")
    p.add_argument("--out", type=Path, default=Path("results"), help="results folder (default: results)")
    p.add_argument(
        "--fmu", type=Path, default=None, help="FMU to run (default: dist/DroopStopBlade.fmu, built if needed)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--stop-time", type=float, default=None, help="end the run earlier than the scenario [s]")
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="fmu",
        help="fmu (default): through the FMU in FMPy; core: the FMU's core in this process (the same numbers)",
    )
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("envelope", help="sweep wind speed and azimuth on Dask: the safe-engagement envelope")
    p.add_argument("scenario", help="an envelope scenario file, or the name of one in scenarios/")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:8786)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes of the embedded cluster (default: one per core; 0: run serially without Dask)",
    )
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--resume", action="store_true", help="continue a sweep: run only the cases not yet in cases.csv")
    p.add_argument("--fmu", type=Path, default=None)
    p.add_argument(
        "--dashboard",
        default="127.0.0.1:0",
        help="address of the embedded cluster's dashboard (default: localhost, a free port)",
    )
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--realisations",
        type=int,
        default=None,
        help="turbulence realisations per cell (a probabilistic envelope; default: the scenario's, or 1)",
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="fmu",
        help="fmu (default): every case through the FMU in FMPy; core: the FMU's core in the workers (the same "
        "numbers, faster)",
    )
    p.set_defaults(func=cmd_envelope)
    p = sub.add_parser("list", help="list the scenarios")
    p.add_argument("--dir", type=Path, default=SCENARIOS)
    p.set_defaults(func=cmd_list)
    p = sub.add_parser("show", help="print a scenario and what it resolves to")
    p.add_argument("scenario")
    p.set_defaults(func=cmd_show)
    p = sub.add_parser("build-fmu", help="build the FMU")
    p.add_argument("-o", "--output", type=Path, default=None)
    p.set_defaults(func=cmd_build)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
