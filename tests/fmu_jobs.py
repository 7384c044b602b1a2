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


def job_simulate(args):
    run = simulate(args["fmu"], args.get("start_values"), args.get("stop_time", 1.0), args.get("output_interval", 1e-3))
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
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        sink = self.logs.setdefault(name, [])

        def logger(env, inst, status, cat, msg):
            sink.append((int(status), cat.decode() if cat else "", msg.decode(errors="replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._callbacks.append((cb, logger))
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
    st3 = fresh.deSerializeFMUstate(bytes(bad))
    fresh.setFMUstate(st3)
    after = h.outputs(fresh)
    for x in (s, fresh):
        x.terminate()
        x.freeInstance()
    return {
        "same_after_restore": ref == again,
        "same_after_deserialize": ref == restored,
        "bytes": len(blob),
        "unchanged_after_corrupt": before == after,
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


def job_misuse(args):
    sys.path.insert(0, args["tests_dir"])
    from misuse_cases import CASES

    from droopstop.statecodec import decode_state, encode_state

    h = Host(args["fmu"])
    good = h.slave("ref")
    blob = bytes(good.serializeFMUstate(good.getFMUstate()))
    other = h.slave("other", {"init.hingeAngle": 5.2 * math.pi / 180})
    other_blob = bytes(other.serializeFMUstate(other.getFMUstate()))
    hostile = decode_state(blob)
    hostile["core"]["solver"]["z"] = np.zeros(3)
    states = {
        "corrupt": blob[:-20] + bytes([blob[-20] ^ 1]) + blob[-19:],
        "garbage": b"\x80\x04\x95cos\nsystem\n(S'echo pwned'\ntR.",
        "empty": b"",
        "hostile": encode_state(hostile),
        "other_params": other_blob,
    }
    out = []
    for k, (name, params, actions, expected) in enumerate(CASES):
        inst = f"case{k}"
        s = h.slave(inst, params, init=False)
        statuses = []
        for act in actions:
            if act[0] == "init":
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
                s.exitInitializationMode()
            elif act[0] == "step":
                statuses.append(h.step(s, act[1], act[2]))
            elif act[0] == "set":
                h.set(s, {act[1]: act[2]})
            elif act[0] == "state":
                st = s.deSerializeFMUstate(states[act[1]])
                s.setFMUstate(st)
        # still usable after a refused step / state when initialised with good parameters
        usable = None
        if not params and ("step", 0.0, 1e-3) != actions[-1] and actions[0] == ("init",):
            usable = h.step(s, 0.0, 1e-3) == 0
        out.append({"name": name, "expected": expected, "statuses": statuses, "logs": h.logs[inst], "usable": usable})
        s.terminate()
        s.freeInstance()
    return {"cases": out}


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
