"""Fuzzed input files through the CLI's loading path (issue 16): random bytes, wrong encodings,
wrong types, deep nesting, huge and non-finite numbers, missing and malformed CSVs.

Each generated scenario or envelope file goes through ``droopstop show`` (which loads a file with
the same loaders as ``run`` and ``envelope``: :func:`harness.scenario.load_scenario` and
:func:`harness.envelope.load_envelope`) and must exit 0, or exit 2 with a message naming the file
(or the CSV it refers to); a traceback fails the test.  At least 500 files per run (the settings
below: 160 + 260 + 120)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import tempfile
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from harness.cli import main
from harness.envelope import ENVELOPE_SCHEMA
from harness.scenario import SCENARIOS, SCHEMA

#: FUZZ_SCALE=20 for a longer hunt (the counts below times 20)
SCALE = int(os.environ.get("FUZZ_SCALE", "1"))
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: the shipped scenarios, parsed: the seeds of the mutations (drops, compare, engagements)
SEEDS = {p.stem: tomllib.loads(p.read_text()) for p in sorted(SCENARIOS.glob("*.toml"))}
SCENARIO_SEEDS = {k: v for k, v in SEEDS.items() if v["scenario"]["kind"] != "envelope"}
ENVELOPE_SEEDS = {k: v for k, v in SEEDS.items() if v["scenario"]["kind"] == "envelope"}

# ------------------------------------------------------------------ a TOML writer for the generated documents
KEY = st.sampled_from(["kind", "ratio", "file", "name", "x", "speed_kt", "solver.method", "t0", "value"]) | st.text(
    st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=8
)
SCALAR = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 5e-324, float("nan"), float("inf"), 2**63 - 1, 1e-12]),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=20),
    st.booleans(),
)
VALUE = st.recursive(
    SCALAR, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(KEY, inner, max_size=3), max_leaves=12
)


def toml_value(v, depth=0) -> str:
    if depth > 900:  # deep nesting is generated as text below; keep this writer off the recursion limit
        return "0"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x, depth + 1) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x, depth + 1)}" for k, x in v.items()) + "}"
    return json.dumps(str(v))


def toml_text(doc: dict) -> str:
    lines = []
    for table, body in doc.items():
        if isinstance(body, list) and body and all(isinstance(b, dict) for b in body):
            for item in body:
                lines.append(f"[[{json.dumps(table)}]]")
                lines += [f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in item.items()]
        elif isinstance(body, dict):
            lines.append(f"[{json.dumps(table)}]")
            lines += [f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in body.items()]
        else:
            lines.insert(0, f"{json.dumps(str(table))} = {toml_value(body)}")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ CSV files a scenario may name
CSV = st.one_of(
    st.binary(max_size=300),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=200),
    # numeric grids, some ragged, some with non-finite or huge entries, some transposed
    st.lists(
        st.lists(
            st.one_of(
                st.floats(-1e3, 1e3), st.sampled_from([float("nan"), float("inf"), 1e308, 0.0, 360.0, -5.0])
            ),
            min_size=1,
            max_size=6,
        ),
        min_size=1,
        max_size=6,
    ).map(lambda rows: "\n".join(",".join(repr(x) for x in r) for r in rows) + "\n"),
    st.just("r_m,psi_deg,value\n"),  # a header and nothing else
)


@st.composite
def mutated(draw, seeds: dict, schema: dict):
    """A shipped document with a few of its fields replaced, removed or added, and maybe a CSV."""
    doc = json.loads(json.dumps(draw(st.sampled_from(sorted(seeds.items())))[1]))
    csv = None
    for _ in range(draw(st.integers(1, 4))):
        table = draw(st.sampled_from(sorted(schema) + ["parameters", "bogus"]))
        action = draw(st.sampled_from(["set", "set", "set", "delete", "scalar_table", "file"]))
        fields = sorted(schema.get(table, {})) or [
            "solver.method",
            "solver.nModes",
            "droopStop.angle",
            "init.hingeAngle",
            "aero.nStations",
        ]
        key = draw(st.sampled_from(fields + ["unknown_key"]))
        if action == "scalar_table":
            doc[table] = draw(SCALAR)
            continue
        body = doc.get(table)
        if table == "airwake":
            body = body if isinstance(body, list) and body and isinstance(body[0], dict) else [{"kind": "uniform"}]
            doc[table] = body
            body = body[draw(st.integers(0, len(body) - 1))]
        elif not isinstance(body, dict):
            body = doc[table] = {}
        if action == "delete":
            body.pop(key, None)
        elif action == "file":
            csv = draw(CSV)
            if table == "airwake":
                body.update(kind="table", file="wake.csv", grid=draw(st.sampled_from(["polar", "cartesian"])))
            else:
                doc["rpm"] = {"kind": "table", "file": draw(st.sampled_from(["wake.csv", "missing.csv"]))}
        else:
            body[key] = draw(VALUE)
    return doc, csv


def _show(path: Path) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["show", str(path)])
    return code, err.getvalue()


def _check(path: Path, *named: Path):
    code, err = _show(path)
    # what was refused (the key after the file name), for --hypothesis-show-statistics
    what = re.sub(r"^droopstop: [a-z ]+: (\S+\.(toml|csv)'?:? )?", "", err)
    event(f"exit {code} " + (re.split(r" = |: ", what)[0][:32] if code == 2 else ""))
    assert code in (0, 2), (code, err)
    if code == 2:
        assert err.startswith("droopstop: ") and any(str(p) in err for p in (path, *named)), err


@settings(max_examples=160 * SCALE, **SETTINGS)
@given(
    st.one_of(
        st.tuples(st.just("bytes"), st.binary(max_size=2000)),
        st.tuples(
            st.just("encoding"),
            st.sampled_from(sorted(SEEDS)),
            st.sampled_from(["utf-16", "utf-32", "latin-1", "cp1252", "utf-16-be", "utf-8-sig"]),
            st.text(st.characters(min_codepoint=0xA0, max_codepoint=0x2FF), min_size=1, max_size=5),
        ),
        st.tuples(st.just("nesting"), st.sampled_from(sorted(SEEDS)), st.integers(1, 3000), st.sampled_from("[{")),
    )
)
def test_bytes_encodings_and_deep_nesting(blob):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        if blob[0] == "bytes":
            path.write_bytes(blob[1])
        elif blob[0] == "encoding":
            _, name, encoding, extra = blob
            text = (SCENARIOS / f"{name}.toml").read_text().replace('description = "', f'description = "{extra}', 1)
            path.write_bytes(text.encode(encoding, errors="replace"))
        else:
            _, name, depth, opener = blob
            nested = ("[" * depth + "1" + "]" * depth) if opener == "[" else ("{a = " * depth + "1" + "}" * depth)
            text = (SCENARIOS / f"{name}.toml").read_text()
            path.write_text(text.replace("[run]\n", f"[run]\nbogus = {nested}\n", 1) if "[run]" in text else text)
        _check(path)


@settings(max_examples=260 * SCALE, **SETTINGS)
@given(mutated(SCENARIO_SEEDS, SCHEMA))
def test_mutated_scenarios(case):
    doc, csv = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(toml_text(doc))
        wake = Path(tmp) / "wake.csv"
        if csv is not None:
            (wake.write_bytes if isinstance(csv, bytes) else wake.write_text)(csv)
        _check(path, wake, Path(tmp) / "missing.csv")


@settings(max_examples=120 * SCALE, **SETTINGS)
@given(mutated(ENVELOPE_SEEDS, {"envelope": ENVELOPE_SCHEMA, "scenario": SCHEMA["scenario"]}), mutated(
    {k: v for k, v in SCENARIO_SEEDS.items() if v["scenario"]["kind"] == "engage"}, SCHEMA
))
def test_mutated_envelopes_and_their_base_scenarios(case, base):
    """An envelope names its base scenarios: here one of them is a mutated scenario next to it."""
    doc, _ = case
    env = doc.get("envelope")
    if isinstance(env, dict) and "engage" in env:
        env["engage"] = "base"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(toml_text(doc))
        (Path(tmp) / "base.toml").write_text(toml_text(base[0]))
        _check(path, Path(tmp) / "base.toml")
