"""Tier 1: the method registry (droopstop.methods) and the results it must not change.

* a method is one class and one registry line (a trivial method, physical space under another name,
  runs everywhere a built-in one does and gives its results bit for bit);
* the system, the builder, the co-simulation and the solvers never compare a method's name;
* every result of benchmarks/regression_digest.py is bit-identical to the digests stored before the
  registry was introduced (tests/data/regression_digests.json), in the environment they were
  computed in (the same BLAS kernels and numpy / scipy builds; others are skipped, with the reason).
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from droopstop import methods
from droopstop.build import build_unit
from droopstop.diagnostics import environment
from droopstop.drop import simulate_drop
from droopstop.methods import METHODS, Physical, get_method, register
from droopstop.units import DEG

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "fmu_src" / "droopstop"


@pytest.fixture
def renamed_physical():
    class Renamed(Physical):
        name = "physical_renamed"

    register(Renamed)
    yield Renamed
    del METHODS["physical_renamed"]


def test_a_new_method_is_one_class_and_one_registry_line(renamed_physical, model_blade_model):
    kw = dict(damping="modal", t_end=0.08, output_dt=1e-3, dt=2e-5, model=model_blade_model)
    a = simulate_drop(model_blade_model.blade, 2.6 * DEG, "physical", **kw)
    b = simulate_drop(model_blade_model.blade, 2.6 * DEG, "physical_renamed", **kw)
    assert a.ok and b.ok
    assert b.meta["method"] == "physical_renamed"
    for name in a.SERIES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert [(e.t, e.kind) for e in a.events] == [(e.t, e.kind) for e in b.events]
    assert a.events  # it hit the stop


def test_the_registry_lists_its_methods_and_refuses_others():
    assert list(METHODS)[:7] == [
        "physical", "swap_off", "swap_on", "swap_on_thesis", "swap_on_incorrect", "exact", "exact_thesis"
    ]
    with pytest.raises(ValueError, match="method must be one of"):
        get_method("swap_sideways")
    with pytest.raises(ValueError, match="named subclass of Method"):
        register(object)
    with pytest.raises(ValueError, match="method = 'nope' is not allowed"):
        from droopstop.presets import model_blade

        build_unit(model_blade(), method="nope", beta0=0.05)


def test_capabilities_come_from_the_class():
    from droopstop.cosim import BladeCoSim

    assert not METHODS["exact"].rotation and METHODS["swap_on"].rotation
    assert METHODS["physical"].default_modes is None and not METHODS["physical"].modal
    core = BladeCoSim.create({"solver.method": "exact"})
    core.set_inputs({"rotor.speed": 1.0})
    ok, msg = core.do_step(0.0, 1e-3)
    assert not ok and METHODS["exact"].refusal in msg and "use swap_on, swap_off or physical" in msg


#: string literals of method names compared in code: == 'x', != 'x', in ('x', ...)
_COMPARE = re.compile(r"""(==|!=)\s*["'](%s)["']|\bin\s*\(\s*["'](%s)["']""")


def test_no_module_compares_a_method_name():
    names = "|".join(re.escape(n) for n in METHODS)
    pattern = re.compile(_COMPARE.pattern % (names, names))
    files = [CORE / "dynamics.py", CORE / "build.py", CORE / "cosim.py", CORE / "rotor.py", CORE / "drop.py"]
    files += sorted((CORE / "solvers").glob("*.py"))
    files += [ROOT / "fmu_src" / "droopstopblade_fmi2_slave.py", *sorted((ROOT / "harness").glob("*.py"))]
    hits = [f"{f.name}:{i + 1}: {line.strip()}" for f in files for i, line in enumerate(f.read_text().splitlines())
            if pattern.search(line)]
    assert not hits, hits


def test_methods_module_builds_phases_for_every_registered_method(model_blade_model):
    from droopstop.dynamics import ImpactSystem

    for name, cls in METHODS.items():
        system = ImpactSystem(model_blade_model, name, None if not cls.modal else 4)
        assert system.scheme.name == name and isinstance(system.scheme, methods.Method)
        for ph in system.phases.values():
            assert ph.T.shape[1] == ph.n and np.all(np.isfinite(ph.K))


# ---------------------------------------------------------------------------- bit-identical results
def _digest_module():
    spec = importlib.util.spec_from_file_location("regression_digest", ROOT / "benchmarks" / "regression_digest.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.cpu_sensitive
def test_results_are_bit_identical_to_the_stored_digests():
    """33 results (drops of every method, rotating engagements, rigid run-up, rotating frequencies,
    hover, the co-simulation's default experiment of three methods) against their digests."""
    stored = json.loads((ROOT / "tests" / "data" / "regression_digests.json").read_text())
    env = environment()
    runs = [r for r in stored["runs"] if r["environment"] == env]
    if not runs:
        have = [r["environment"] for r in stored["runs"]]
        pytest.skip(f"no stored digests for this environment {env} (stored: {have}); they depend on the BLAS "
                    f"kernels and the numpy / scipy builds")
    mod = _digest_module()
    got = mod.all_digests(stored.get("alias", {}))
    want = runs[0]["digests"]
    changed = sorted(k for k in want if got.get(k) != want[k])
    assert not changed, changed


def test_the_defaults_are_the_cheapest_setting_that_meets_the_acceptance():
    """docs/methods.md (benchmarks/bench_methods.py): swap_on with 4 modes.  The FMU, build_unit and
    every shipped scenario use it."""
    import inspect
    import tomllib

    from droopstop.cosim import PARAM

    assert PARAM["solver.method"].default == "swap_on" and PARAM["solver.nModes"].default == 4
    assert inspect.signature(build_unit).parameters["method"].default == "swap_on"
    assert METHODS["swap_on"].default_modes == 4
    assert "**swap_on with 4 modes**" in (ROOT / "docs" / "methods.md").read_text()
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        doc = tomllib.loads(path.read_text())
        if doc["scenario"].get("kind") not in ("drop", "engage"):
            continue
        params = doc.get("parameters", {})
        assert params.get("solver.method", "swap_on") == "swap_on", path.name
        assert params.get("solver.nModes", 4) == 4, path.name


def test_the_load_capability_comes_from_the_class(model_blade_model):
    """exact takes load tables (closed forms need piecewise-linear loads), not callables."""
    n = model_blade_model.n_dof
    callable_load = lambda t: np.zeros(n)  # noqa: E731
    table = (np.array([0.0, 0.01]), np.zeros((2, n)))
    kw = dict(damping="modal", t_end=0.002, output_dt=1e-3, model=model_blade_model)
    assert METHODS["exact"].loads == ("table",) and "callable" in METHODS["swap_on"].loads
    assert simulate_drop(model_blade_model.blade, 2.6 * DEG, "exact", 4, loads=table, **kw).ok
    assert simulate_drop(model_blade_model.blade, 2.6 * DEG, "swap_on", 4, loads=callable_load, **kw).ok
    with pytest.raises(ValueError, match="the exact method needs piecewise-linear loads"):
        simulate_drop(model_blade_model.blade, 2.6 * DEG, "exact", 4, loads=callable_load, **kw)


@pytest.mark.parametrize("threads", [2, 3])
def test_results_do_not_depend_on_the_blas_thread_count(threads):
    """A build and a run give the same bits on one BLAS thread and on several (droopstop.threads:
    build_unit's eigenproblems, whose eigenvectors OpenBLAS rounds differently on two threads than
    on one, and every step on one thread), so that a result does not depend on the machine's core
    count or OPENBLAS_NUM_THREADS.  The stored digests are computed that way."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from droopstop.drop import simulate_drop
    from droopstop.presets import model_blade
    from droopstop.units import DEG

    def run():
        r = simulate_drop(model_blade(), 9.7 * DEG, "swap_off", 6, "modal", t_end=0.3, output_dt=1e-3)
        return [np.asarray(getattr(r, k)).tobytes() for k in ("hinge_angle", "tip_deflection", "stop_moment")]

    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        one = run()
    with threadpoolctl.threadpool_limits(limits=threads, user_api="blas"):
        many = run()
    assert one == many
