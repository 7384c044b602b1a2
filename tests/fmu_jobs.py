"""Jobs that drive the built FMU, each run in its own subprocess by the tier-4 tests.

    python tests/fmu_jobs.py <job> <json args>      ->  one JSON object on the last line of stdout

Running every FMU simulation in a fresh process keeps the test process free of pythonfmu's
embedded state, and lets the tests check the exit status of every run: pythonfmu's binary frees a
global at exit before its unload hook uses it, so each job ends with
:func:`harness.fmu_run.release_pythonfmu` (see that module).
"""

from __future__ import annotations

import json
import math
import sys
from ctypes import byref

import numpy as np

from harness.fmu_run import release_pythonfmu, simulate


def _series(result, names):
    return {n: result[n].tolist() for n in names if n in result.dtype.names}


def _input_table(spec):
    """FMPy input table from {"time": [...], name: [...]} (JSON-able)."""
    if not spec:
        return None
    names = list(spec)
    arr = np.zeros(len(spec["time"]), dtype=[(n, float) for n in names])
    for n in names:
        arr[n] = spec[n]
    return arr


def job_simulate(args):
    run = simulate(
        args["fmu"],
        args.get("start_values"),
        args.get("stop_time", 1.0),
        args.get("output_interval", 1e-3),
        input=_input_table(args.get("input")),
    )
    names = list(run.result.dtype.names)
    return {"status": run.status, "message": run.message, "series": _series(run.result, names), "log": run.log}


class Host:
    """FMU2Slave instances of one extracted FMU, with a log sink per instance."""

    def __init__(self, fmu):
        from fmpy import extract, read_model_description

        self.md = read_model_description(fmu)
        self.dir = extract(fmu)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.logs = {}
        self._callbacks = []

    def slave(self, name, values=None, init=True):
        from fmpy.fmi2 import FMU2Slave

        from harness.fmu_run import logging_callbacks

        cb = logging_callbacks(self.logs.setdefault(name, []))
        self._callbacks.append(cb)
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier="DroopStopBlade", instanceName=name)
        s.instantiate(callbacks=cb, loggingOn=True)
        if init:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            self.set(s, values or {})
            s.exitInitializationMode()
        elif values:
            self.set(s, values)
        return s

    def set(self, s, values):
        for name, value in values.items():
            v = self.vars[name]
            vr = [v.valueReference]
            if v.type == "Real":
                s.setReal(vr, [float(value)])
            elif v.type == "Integer":
                s.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                s.setBoolean(vr, [bool(value)])
            else:
                s.setString(vr, [str(value)])

    def outputs(self, s):
        out = {}
        for name, v in self.vars.items():
            if v.causality != "output":
                continue
            vr = [v.valueReference]
            if v.type == "Real":
                out[name] = s.getReal(vr)[0]
            elif v.type == "Integer":
                out[name] = s.getInteger(vr)[0]
            else:
                out[name] = bool(s.getBoolean(vr)[0])
        return out

    def step(self, s, t, h):
        """doStep; returns the FMI status (0 ok, 2 discard)."""
        from fmpy.fmi1 import FMICallException

        try:
            s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            return 0
        except FMICallException as exc:
            return exc.status


def grid(t0, t1, dt=1e-3):
    n0, n1 = int(round(t0 / dt)), int(round(t1 / dt))
    return [(k * dt, (k + 1) * dt - k * dt) for k in range(n0, n1)]


def job_states(args):
    h = Host(args["fmu"])
    s = h.slave("a", args.get("start_values"))
    for t, dt in grid(0.0, 0.05):
        h.step(s, t, dt)
    st = s.getFMUstate()
    blob = bytes(s.serializeFMUstate(st))
    for t, dt in grid(0.05, 0.2):
        h.step(s, t, dt)
    ref = h.outputs(s)
    s.setFMUstate(st)
    for t, dt in grid(0.05, 0.2):
        h.step(s, t, dt)
    again = h.outputs(s)
    s.freeFMUstate(st)
    fresh = h.slave("b", args.get("start_values"))
    st2 = fresh.deSerializeFMUstate(blob)
    fresh.setFMUstate(st2)
    for t, dt in grid(0.05, 0.2):
        h.step(fresh, t, dt)
    restored = h.outputs(fresh)
    fresh.freeFMUstate(st2)
    # a corrupted blob: logged, refused, state unchanged, no crash
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 0x20
    before = h.outputs(fresh)
    from fmpy.fmi1 import FMICallException

    try:
        st3 = fresh.deSerializeFMUstate(bytes(bad))
        fresh.setFMUstate(st3)
        corrupt_status = 0
    except FMICallException as exc:
        corrupt_status = exc.status
    after = h.outputs(fresh)
    for x in (s, fresh):
        x.terminate()
        x.freeInstance()
    return {
        "same_after_restore": ref == again,
        "same_after_deserialize": ref == restored,
        "bytes": len(blob),
        "unchanged_after_corrupt": before == after,
        "corrupt_status": corrupt_status,
        "corrupt_logs": [m for st_, _, m in h.logs["b"] if st_ >= 3],
        "ref": ref,
    }


def job_instances(args):
    h = Host(args["fmu"])
    angles = args["angles"]
    slaves = [h.slave(f"i{k}", {"init.hingeAngle": a}) for k, a in enumerate(angles)]
    for t, dt in grid(0.0, 0.15):
        for s in slaves:
            assert h.step(s, t, dt) == 0
    together = [h.outputs(s) for s in slaves]
    alone = []
    for k, a in enumerate(angles):
        s = h.slave(f"alone{k}", {"init.hingeAngle": a})
        for t, dt in grid(0.0, 0.15):
            h.step(s, t, dt)
        alone.append(h.outputs(s))
        s.terminate()
        s.freeInstance()
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return {"together": together, "alone": alone}


class RawHost:
    """The FMU's binary called through ctypes with the raw FMI 2.0 signatures: statuses are returned,
    never raised, and any argument a C host could pass can be passed (NULL pointers, bad bytes)."""

    STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

    def __init__(self, fmu):
        import ctypes as C
        import os

        from fmpy import extract, read_model_description
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        self.C = C
        self.md = read_model_description(fmu)
        self.dir = extract(fmu)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.lib = C.CDLL(os.path.join(self.dir, "binaries", "linux64", "DroopStopBlade.so"), mode=os.RTLD_LOCAL)
        self.logs = []  # (instance, status, category, message)

        def logger(env, inst, status, cat, msg):
            self.logs.append(
                (
                    inst.decode() if inst else None,
                    int(status),
                    cat.decode() if cat else None,
                    msg.decode(errors="replace"),
                )
            )

        from fmpy import calloc, free

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self.callbacks, self._logger = cb, logger
        L, S, V, D, B, Z = self.lib, C.c_int, C.c_void_p, C.c_double, C.c_int, C.c_size_t
        L.fmi2Instantiate.restype = V
        L.fmi2Instantiate.argtypes = [C.c_char_p, S, C.c_char_p, C.c_char_p, V, B, B]
        L.fmi2FreeInstance.argtypes = [V]
        L.fmi2FreeInstance.restype = None
        L.fmi2SetupExperiment.argtypes = [V, B, D, D, B, D]
        for f in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset"):
            getattr(L, f).argtypes = [V]
        L.fmi2DoStep.argtypes = [V, D, D, B]
        U = C.POINTER(C.c_uint)
        L.fmi2GetReal.argtypes = L.fmi2SetReal.argtypes = [V, U, Z, C.POINTER(C.c_double)]
        L.fmi2GetInteger.argtypes = L.fmi2SetInteger.argtypes = [V, U, Z, C.POINTER(C.c_int)]
        L.fmi2GetBoolean.argtypes = L.fmi2SetBoolean.argtypes = [V, U, Z, C.POINTER(C.c_int)]
        L.fmi2GetString.argtypes = L.fmi2SetString.argtypes = [V, U, Z, C.POINTER(C.c_char_p)]
        L.fmi2GetFMUstate.argtypes = [V, C.POINTER(V)]
        L.fmi2SetFMUstate.argtypes = [V, V]
        L.fmi2FreeFMUstate.argtypes = [V, C.POINTER(V)]
        L.fmi2SerializedFMUstateSize.argtypes = [V, V, C.POINTER(Z)]
        L.fmi2SerializeFMUstate.argtypes = [V, V, C.c_char_p, Z]
        L.fmi2DeSerializeFMUstate.argtypes = [V, C.c_char_p, Z, C.POINTER(V)]
        L.finalizePythonInterpreter.argtypes = []
        L.finalizePythonInterpreter.restype = None

    def instantiate(self, name="raw", guid=None, resources="ok", fmu_type=1, logging=True):
        import os
        import pathlib
        import tempfile

        if resources == "ok":
            loc = pathlib.Path(self.dir, "resources").as_uri()
        elif resources == "empty":
            loc = pathlib.Path(tempfile.mkdtemp()).as_uri()
        elif resources == "missing":
            loc = pathlib.Path(self.dir, "no-such-folder").as_uri()
        elif resources == "http":
            loc = "http://example.com/resources"
        elif resources == "rfc8089":
            loc = "file:" + os.path.join(os.path.abspath(self.dir), "resources")
        else:
            loc = resources
        c = self.lib.fmi2Instantiate(
            None if name is None else name.encode(),
            fmu_type,
            (guid or self.md.guid).encode(),
            None if loc is None else loc.encode(),
            self.C.addressof(self.callbacks),
            0,
            1 if logging else 0,
        )
        return c

    def vr(self, ref):
        return ref if isinstance(ref, int) else self.vars[ref].valueReference

    def status(self, code):
        return self.STATUS[int(code)]

    def call(self, c, act, states):
        """Run one misuse action; returns its status name."""
        C, L = self.C, self.lib
        kind = act[0]
        if kind == "init":
            worst = 0
            for code in (
                L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
                L.fmi2EnterInitializationMode(c),
                L.fmi2ExitInitializationMode(c),
            ):
                worst = max(worst, int(code))
            return self.status(worst)
        if kind == "setup":
            start, stop = act[1], act[2]
            return self.status(L.fmi2SetupExperiment(c, 0, 0.0, start, stop is not None, stop or 0.0))
        if kind in ("enter", "exit", "terminate", "reset"):
            f = {
                "enter": "fmi2EnterInitializationMode",
                "exit": "fmi2ExitInitializationMode",
                "terminate": "fmi2Terminate",
                "reset": "fmi2Reset",
            }[kind]
            return self.status(getattr(L, f)(c))
        if kind == "step":
            return self.status(L.fmi2DoStep(c, act[1], act[2], 1))
        if kind == "set":
            v = self.vars[act[1]]
            return self.call(c, ("set_vr", v.type, act[1], act[2]), states)
        if kind in ("get_vr", "set_vr"):
            t, vr = act[1], (C.c_uint * 1)(self.vr(act[2]))
            ctype = {"Real": C.c_double, "Integer": C.c_int, "Boolean": C.c_int, "String": C.c_char_p}[t]
            if kind == "get_vr":
                out = (ctype * 1)()
                return self.status(getattr(L, f"fmi2Get{t}")(c, vr, 1, out))
            value = act[3].encode() if t == "String" else act[3]
            return self.status(getattr(L, f"fmi2Set{t}")(c, vr, 1, (ctype * 1)(value)))
        if kind == "raw_string":
            vr = (C.c_uint * 1)(self.vr(act[1]))
            return self.status(L.fmi2SetString(c, vr, 1, (C.c_char_p * 1)(act[2])))
        if kind == "state":
            blob = states[act[1]]
            st = C.c_void_p()
            code = int(L.fmi2DeSerializeFMUstate(c, blob, len(blob), C.byref(st)))
            if code <= 1:
                code = max(code, int(L.fmi2SetFMUstate(c, st)))
                L.fmi2FreeFMUstate(c, C.byref(st))
            return self.status(code)
        raise ValueError(f"unknown action {act!r}")

    def current_time(self, c):
        """The FMU's time, from a state round trip (there is no time output)."""
        from droopstop.statecodec import decode_state

        C, L = self.C, self.lib
        st, n = C.c_void_p(), C.c_size_t()
        if L.fmi2GetFMUstate(c, C.byref(st)) > 1:
            return None
        L.fmi2SerializedFMUstateSize(c, st, C.byref(n))
        buf = C.create_string_buffer(n.value)
        L.fmi2SerializeFMUstate(c, st, buf, n.value)
        L.fmi2FreeFMUstate(c, C.byref(st))
        core = decode_state(buf.raw)["core"]
        return None if core is None else core["solver"]["t"]

    def serialised(self, values=None):
        C, L = self.C, self.lib
        c = self.instantiate("donor")
        for name, value in (values or {}).items():
            self.call(c, ("set", name, value), {})
        self.call(c, ("init",), {})
        st, n = C.c_void_p(), C.c_size_t()
        L.fmi2GetFMUstate(c, C.byref(st))
        L.fmi2SerializedFMUstateSize(c, st, C.byref(n))
        buf = C.create_string_buffer(n.value)
        L.fmi2SerializeFMUstate(c, st, buf, n.value)
        L.fmi2FreeFMUstate(c, C.byref(st))
        L.fmi2Terminate(c)
        L.fmi2FreeInstance(c)
        return buf.raw


def misuse_states(host):
    from droopstop.statecodec import decode_state, encode_state

    blob = host.serialised()
    hostile = decode_state(blob)
    hostile["core"]["solver"]["z"] = np.zeros(3)
    return {
        "corrupt": blob[:-20] + bytes([blob[-20] ^ 1]) + blob[-19:],
        "truncated": blob[: len(blob) // 2],
        "garbage": b"\x80\x04\x95cos\nsystem\n(S'echo pwned'\ntR.",
        "empty": b"",
        "foreign": b'{"hinge.angle": 0.1}',  # pythonfmu's default JSON state of some other FMU
        "hostile": encode_state(hostile),
        "other_params": host.serialised({"init.hingeAngle": 5.2 * math.pi / 180}),
    }


def job_misuse(args):
    """Every misuse case through the built FMU, one instance each, with the time of every call."""
    import time

    sys.path.insert(0, args["tests_dir"])
    from misuse_cases import CASES

    host = RawHost(args["fmu"])
    states = misuse_states(host)
    out = []
    only = args.get("only")
    for case in CASES:
        if not case.built or (only and case.name not in only):
            continue
        before = len(host.logs)
        c = host.instantiate(case.name)
        for name, value in case.params.items():
            host.call(c, ("set", name, value), states)
        statuses, durations = [], []
        for act in case.actions:
            t0 = time.perf_counter()
            statuses.append(host.call(c, act, states))
            durations.append(time.perf_counter() - t0)
        usable = None
        if case.usable:
            if not any(a[0] in ("init", "exit") for a in case.actions):  # misused before initialisation
                host.call(c, ("init",), states)
            t = host.current_time(c)
            usable = t is not None and host.call(c, ("step", t, 1e-3), states) == "ok"
        host.lib.fmi2FreeInstance(c)
        logs = [(st, cat, m) for inst, st, cat, m in host.logs[before:] if inst == case.name]
        out.append({"name": case.name, "statuses": statuses, "seconds": durations, "logs": logs, "usable": usable})
    return {"cases": out}


def job_instantiate_case(args):
    """One bad fmi2Instantiate in a fresh process: NULL expected, the reason logged, no crash; then a
    good instance still works."""
    host = RawHost(args["fmu"])
    kw = dict(args["kw"])
    c = host.instantiate(**kw)
    refused = not c
    logs = [(st, m) for _, st, _, m in host.logs]
    good = host.instantiate("good")
    ok = host.call(good, ("init",), {}) == "ok" and host.call(good, ("step", 0.0, 1e-3), {}) == "ok"
    host.lib.fmi2FreeInstance(good)
    if c:
        host.lib.fmi2FreeInstance(c)
    host.lib.finalizePythonInterpreter()
    return {"refused": refused, "logs": logs, "good_instance_ok": ok}


def job_raw_case(args):
    """Raw C-level misuse of a valid instance in a fresh process (see misuse_cases.RAW_CASES)."""
    C = None
    host = RawHost(args["fmu"])
    C, L = host.C, host.lib
    what = args["what"]
    result = {}
    if what == "rfc8089":
        c = host.instantiate("rfc", resources="rfc8089")
        result["instantiated"] = bool(c)
        result["status"] = host.call(c, ("init",), {}) if c else None
        if c:
            L.fmi2FreeInstance(c)
    else:
        c = host.instantiate("raw")
        host.call(c, ("init",), {})
        if what == "null_component":
            result["statuses"] = [
                host.status(L.fmi2DoStep(None, 0.0, 1e-3, 1)),
                host.status(L.fmi2GetReal(None, (C.c_uint * 1)(14), 1, (C.c_double * 1)())),
                host.status(L.fmi2Terminate(None)),
            ]
            L.fmi2FreeInstance(None)
        elif what == "freed_component":
            L.fmi2FreeInstance(c)
            result["statuses"] = [host.status(L.fmi2DoStep(c, 0.0, 1e-3, 1)), host.status(L.fmi2Terminate(c))]
            L.fmi2FreeInstance(c)  # twice
            c = None
        elif what == "null_values":
            result["statuses"] = [
                host.status(L.fmi2GetReal(c, None, 3, None)),
                host.status(L.fmi2SetReal(c, (C.c_uint * 1)(5), 1, None)),
            ]
        elif what == "wrong_size":
            st, n = C.c_void_p(), C.c_size_t()
            L.fmi2GetFMUstate(c, C.byref(st))
            L.fmi2SerializedFMUstateSize(c, st, C.byref(n))
            buf = C.create_string_buffer(n.value + 100)
            result["statuses"] = [host.status(L.fmi2SerializeFMUstate(c, st, buf, n.value + 100))]
            L.fmi2FreeFMUstate(c, C.byref(st))
        if c:
            result["after"] = host.call(c, ("step", 0.0, 1e-3), {})
            L.fmi2FreeInstance(c)
    result["logs"] = [(st, m) for _, st, _, m in host.logs]
    L.finalizePythonInterpreter()
    return result


def job_libcosim(args):
    import os

    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    dt_ns = int(round(args.get("output_interval", 1e-3) * 1e9))
    n = int(round(args.get("stop_time", 1.0) / args.get("output_interval", 1e-3)))
    ex = CosimExecution.from_step_size(step_size=dt_ns)
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=os.path.abspath(args["fmu"]), instance_name="blade"))
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    for name, value in (args.get("start_values") or {}).items():
        if isinstance(value, str):
            ex.string_initial_value(idx, vr[name], value)
        elif isinstance(value, bool):
            ex.boolean_initial_value(idx, vr[name], value)
        elif isinstance(value, int):
            ex.integer_initial_value(idx, vr[name], value)
        else:
            ex.real_initial_value(idx, vr[name], float(value))
    last = CosimObserver.create_last_value()
    ex.add_observer(observer=last)
    series = CosimObserver.create_time_series()
    ex.add_observer(observer=series)
    names = ["hinge.angle", "tip.deflection", "gauge[1].strain"]
    for name in names:
        series.start_time_series(idx, value_reference=vr[name], variable_type=CosimVariableType.REAL)
    ok = ex.step(step_count=n)
    finals = dict(zip(names, last.last_real_values(idx, [vr[x] for x in names])))
    ts = {}
    for name in names:
        t, steps, values = series.time_series_real_samples(idx, vr[name], from_step=1, sample_count=n)
        ts[name] = {"t": [float(x) / 1e9 for x in t], "v": list(map(float, values))}
    return {
        "ok": bool(ok),
        "final": finals,
        "series": ts,
        "contacts": last.last_integer_values(idx, [vr["droopStop.contacts"]])[0],
    }


def job_smoke(args):
    """The reliability unit: an FMPy simulation plus a state round trip."""
    a = job_simulate({"fmu": args["fmu"], "stop_time": 0.3})
    b = job_states({"fmu": args["fmu"]})
    c = job_libcosim({"fmu": args["fmu"], "stop_time": 0.1})
    tip = a["series"]["tip.deflection"]
    return {
        "status": a["status"],
        "n": len(tip),
        "tip_min": min(tip),
        "states_ok": b["same_after_deserialize"],
        "libcosim_ok": c["ok"],
        "libcosim_tip": c["final"]["tip.deflection"],
    }


def job_scenario(args):
    """`droopstop run` in this process (its exit status and what it printed)."""
    import contextlib
    import io

    from harness.cli import main as cli

    argv = ["run", args["scenario"], "--out", args["out"], "--fmu", args["fmu"], "--no-progress"]
    if args.get("stop_time"):
        argv += ["--stop-time", str(args["stop_time"])]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli(argv)
    return {"rc": rc, "stdout": out.getvalue(), "stderr": err.getvalue()}


def job_blades_alone(args):
    """A scenario's blades stepped together (interleaved) and each alone: their final outputs."""
    from harness.coupling import Coupling, blade_specs
    from harness.scenario import load_scenario

    sc = load_scenario(args["scenario"])
    blades = blade_specs(sc)
    c = Coupling(args["fmu"])
    t_end = args["stop_time"]

    def finals(res):
        return [
            [float(arr[n][-1]) for n in ("hinge.angle", "tip.deflection", "rotor.azimuth", "blade.rootMoment")]
            for arr in res.blades.values()
        ]

    together = c.run(blades, t_end, sc.step, sc.rpm, sc.airwake, sc.pitch, sc.length)
    alone = []
    for b in blades:
        alone += finals(c.run([b], t_end, sc.step, sc.rpm, sc.airwake, sc.pitch, sc.length))
    return {"together": finals(together), "alone": alone}


def job_output_copy(args):
    """The guard's copy of the outputs (fmu_src/guard: "outputs answered here") against the Python
    slave's own answers: after steps, after a restored state and after a discarded step; and how
    many gets reached Python."""
    h = Host(args["fmu"])
    s = h.slave("a", args.get("start_values"))
    slave_cls = next(m.DroopStopBlade for m in list(sys.modules.values()) if hasattr(m, "DroopStopBlade"))
    calls = {"n": 0}
    for name in ("get_real", "get_integer", "get_boolean"):
        original = getattr(slave_cls, name)

        def counted(self, vrs, _original=original):
            calls["n"] += 1
            return _original(self, vrs)

        setattr(slave_cls, name, counted)
    outs = [v for v in h.vars.values() if v.causality == "output"]
    params = {t: next(v for v in h.vars.values() if v.causality == "parameter" and v.type == t)
              for t in ("Real", "Integer", "Boolean")}  # fmt: skip
    get = {"Real": s.getReal, "Integer": s.getInteger, "Boolean": s.getBoolean}

    def read(with_parameter):
        # the outputs of each type in one get; with a parameter first, the get is not of outputs
        # only, so Python answers it
        out = {}
        for t, fn in get.items():
            vs = [v for v in outs if v.type == t]
            refs = ([params[t].valueReference] if with_parameter else []) + [v.valueReference for v in vs]
            got = list(fn(refs))[1 if with_parameter else 0 :]
            out.update({v.name: (bool(x) if t == "Boolean" else x) for v, x in zip(vs, got)})
        return out

    same, steps = True, grid(0.0, 0.12)
    for t, dt in steps[:60]:
        h.step(s, t, dt)
        n0 = calls["n"]
        a = read(False)
        from_copy = calls["n"] == n0
        same = same and from_copy and a == read(True)
    st = s.getFMUstate()
    saved = read(True)
    for t, dt in steps[60:]:
        h.step(s, t, dt)
    s.setFMUstate(st)
    n0 = calls["n"]
    restored = read(False)
    after_restore_python = calls["n"] > n0  # (no step since: Python answers)
    h.set(s, {"rotor.speed": float("nan")})
    t, dt = steps[60]
    status = h.step(s, t, dt)
    after_discard, python_after_discard = read(False), read(True)
    # (a restored state's outputs are computed from the state, the step's by the compiled step:
    # the same to round-off)
    close = all(
        math.isclose(float(restored[k]), float(saved[k]), rel_tol=1e-12, abs_tol=1e-15) for k in saved
    )
    return {
        "same_each_step": same,
        "restored": close,
        "after_restore_python": after_restore_python,
        "discard_status": status,
        "after_discard": after_discard == restored and python_after_discard == restored,
    }


JOBS = {name[4:]: fn for name, fn in globals().items() if name.startswith("job_")}


def main():
    job, args = sys.argv[1], json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    result = JOBS[job](args)
    release_pythonfmu()
    sys.stdout.flush()
    print(json.dumps(result))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
