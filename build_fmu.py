"""Build dist/DroopStopBlade.fmu with pythonfmu's builder.

    python build_fmu.py [-o dist/DroopStopBlade.fmu] [--no-get-set-state] [--no-serialize-state]
                        [--fixed-step] [--reproducible] [--reference]

The physics package ``fmu_src/droopstop`` is bundled as project files.  After pythonfmu builds the
archive it is re-zipped with sorted entries and ``extra/`` added (the readme and the reference result
CSV, as the Modelica Reference-FMUs ship them); the GUID is derived from the version and variable
names, so two builds differ only in timestamps (``--reproducible`` pins those too).
``--reference`` regenerates ``fmu_src/DroopStopBlade_ref.csv`` from the co-simulation core first.
"""

from __future__ import annotations

import argparse
import html
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE / "fmu_src"
SCRIPT = SRC / "droopstopblade_fmi2_slave.py"
PACKAGE = SRC / "droopstop"
README = SRC / "README.md"
REFERENCE = SRC / "DroopStopBlade_ref.csv"
MODEL = "DroopStopBlade"
FIXED_DATE = (2000, 1, 1, 0, 0, 0)


def write_reference(path: Path = REFERENCE, stop_time: float = 1.0, step: float = 1e-3) -> Path:
    """Reference result of the FMU's default experiment, computed by the co-simulation core."""
    import numpy as np
    from fmpy.util import write_csv

    from droopstop.cosim import OUTPUTS, BladeCoSim

    core = BladeCoSim.create({})
    n = int(round(stop_time / step))
    rows = [core.outputs.copy()]
    times = [0.0]
    for k in range(n):
        # FMPy's communication grid: t_k = k step, h_k = t_{k+1} - t_k
        ok, msg = core.do_step(k * step, (k + 1) * step - k * step)
        if not ok:
            raise RuntimeError(msg)
        rows.append(core.outputs.copy())
        times.append((k + 1) * step)
    # Booleans as 0/1: fmpy.util.read_csv cannot parse the True/False that write_csv writes for them
    dtype = [("time", float)] + [(o.name, float if o.kind is float else np.int32) for o in OUTPUTS]
    arr = np.zeros(len(rows), dtype=dtype)
    arr["time"] = times
    for o in OUTPUTS:
        arr[o.name] = [r[o.name] for r in rows]
    write_csv(str(path), arr)
    return path


def _documentation(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    text = README.read_text()
    shutil.copy(README, folder / "README.md")
    (folder / "index.html").write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>DroopStopBlade</title></head><body>"
        f"<pre>{html.escape(text)}</pre></body></html>\n"
    )


def _rezip(fmu: Path, extra: dict, reproducible: bool) -> None:
    with zipfile.ZipFile(fmu) as zi:
        items = {i.filename: zi.read(i) for i in zi.infolist() if "__pycache__" not in i.filename}
        dates = {i.filename: i.date_time for i in zi.infolist()}
    if reproducible:
        md = items["modelDescription.xml"].decode("utf-8")
        md = re.sub(r'generationDateAndTime="[^"]*"', 'generationDateAndTime="2000-01-01T00:00:00Z"', md, count=1)
        items["modelDescription.xml"] = md.encode("utf-8")
    items.update(extra)
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zo:
        for name in sorted(items):
            info = zipfile.ZipInfo(name, date_time=FIXED_DATE if reproducible else dates.get(name, FIXED_DATE))
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zo.writestr(info, items[name])
    tmp.replace(fmu)


def build(
    output: Path = HERE / "dist" / f"{MODEL}.fmu",
    get_set_state: bool = True,
    serialize_state: bool = True,
    variable_step: bool = True,
    reproducible: bool = False,
    script: Path = SCRIPT,
) -> Path:
    """Build the FMU at ``output``; returns its path.  ``script`` is the pythonfmu slave script
    (another one only for benchmarks/bench_fmu.py's no-physics floor FMU, packaged the same way)."""
    from pythonfmu.builder import FmuBuilder

    if serialize_state and not get_set_state:
        raise ValueError("canSerializeFMUstate needs canGetAndSetFMUstate")
    if not REFERENCE.exists():
        write_reference()
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        pkg = tmp / "droopstop"
        shutil.copytree(PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        _documentation(tmp / "documentation")
        fmu = FmuBuilder.build_FMU(
            script,
            dest=tmp / "out",
            project_files=[pkg],
            documentation_folder=tmp / "documentation",
            canGetAndSetFMUstate=get_set_state,
            canSerializeFMUstate=serialize_state,
            canHandleVariableCommunicationStepSize=variable_step,
            needsExecutionTool=True,
        )
        extra = {
            f"extra/{MODEL}_ref.csv": REFERENCE.read_bytes(),
            "extra/README.md": README.read_bytes(),
        }
        _rezip(Path(fmu), extra, reproducible)
        shutil.move(str(fmu), output)
    return output


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", type=Path, default=HERE / "dist" / f"{MODEL}.fmu", help="FMU path to write")
    ap.add_argument("--no-get-set-state", action="store_true", help="canGetAndSetFMUstate = false")
    ap.add_argument("--no-serialize-state", action="store_true", help="canSerializeFMUstate = false")
    ap.add_argument("--fixed-step", action="store_true", help="canHandleVariableCommunicationStepSize = false")
    ap.add_argument("--reproducible", action="store_true", help="pin the zip timestamps and generationDateAndTime")
    ap.add_argument("--reference", action="store_true", help="regenerate fmu_src/DroopStopBlade_ref.csv first")
    args = ap.parse_args(argv)
    if args.output.suffix != ".fmu":
        ap.error(f"--output must end in .fmu, got {str(args.output)!r}")
    if args.reference:
        print("wrote", write_reference())
    try:
        path = build(
            args.output,
            get_set_state=not args.no_get_set_state,
            serialize_state=not (args.no_serialize_state or args.no_get_set_state),
            variable_step=not args.fixed_step,
            reproducible=args.reproducible,
        )
    except (ValueError, OSError) as exc:
        print(f"build_fmu: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
