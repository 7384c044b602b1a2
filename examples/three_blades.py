"""A three-blade H-46 rotor engagement with nothing but the FMU and FMPy: is there a tunnel strike?

For a user who has only ``DroopStopBlade.fmu``.  Three instances of the FMU (one per blade, phased
by ``rotor.azimuth0``), one co-simulation loop in the style of FMPy's ``simulateCS``::

    Omega(t) = NR x 0.28 (t / 15 s)^p,   p = ln(0.10 / 0.28) / ln(10 / 15)      (the engagement rpm)
    V_z(t, r, psi) = V (k_u + k_g (hub_x + r cos psi) / R + gust(t))            at aero.station[k].radius
    margin(t) = tip.deflection(t) + c L   while rotor.azimuth is in [150, 210] deg      (< 0: strike)

The airwake (a downwash, stronger aft, and a vertical 1-cosine gust of 8 s to 11 s) is evaluated
at each station's radius and the blade's azimuth at the start of every 5 ms step, and held over it.
The clearance c L is a depth below the rotor disk plane (c = 0.18: 5 % static droop + 13 % elastic
deflection, thesis section 1.1); the tunnel sector is where an aft-rotor blade passes over the
fuselage.  All values SI, angles in rad at the FMU.

    python examples/three_blades.py [--fmu dist/DroopStopBlade.fmu] [--wind-kt 40] [--stop-time 15]

Prints the minimum clearance of each blade and the verdict; exit status 0 (1 if a step failed).
"""

from __future__ import annotations

import argparse
import atexit
import ctypes
import math
import os
import shutil
import sys

from fmpy import extract, platform, read_model_description, sharedLibraryExtension
from fmpy.fmi2 import FMU2Slave

KT = 1852.0 / 3600.0  # m/s per knot
DEG = math.pi / 180.0
NR = 264.0 * (2.0 * math.pi / 60.0)  # H-46 100 %NR [rad/s] (264 rpm)
L = 25.5 * 0.3048  # H-46 blade length, shaft to tip [m] (25.5 ft)
HUB_X = 5.0  # the aft hub, aft of the ship's reference point [m]
SECTOR = (150.0, 210.0)  # tunnel azimuth sector of the aft rotor [deg] (0 = aft)
CLEARANCE = 0.18  # x L below the rotor disk plane
K_UNIFORM, K_GRADIENT = -0.05, -0.10  # airwake ratios of the wind speed
GUST = dict(ratio=-0.20, t0=8.0, duration=3.0)
PARAMETERS = {  # the preset carries its stops (-1.25 and 1.5 deg)
    "blade.preset": "h46_blade",
    "init.mode": "rest",
    "flapStop.enabled": True,
    "aero.enabled": True,
}


def rpm(t: float) -> float:
    p = math.log(0.10 / 0.28) / math.log(10.0 / 15.0)
    return 0.28 * (min(max(t, 0.0), 15.0) / 15.0) ** p * NR


def airwake(t: float, radii: list, psi: float, speed: float) -> list:
    g = GUST
    gust = 0.0
    if g["t0"] <= t <= g["t0"] + g["duration"]:
        gust = g["ratio"] * 0.5 * (1 - math.cos(2 * math.pi * (t - g["t0"]) / g["duration"]))
    return [speed * (K_UNIFORM + K_GRADIENT * (HUB_X + r * math.cos(psi)) / L + gust) for r in radii]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", default="dist/DroopStopBlade.fmu")
    ap.add_argument("--wind-kt", type=float, default=40.0, help="headwind over the deck [kt]")
    ap.add_argument("--stop-time", type=float, default=15.0, help="[s]")
    ap.add_argument("--step", type=float, default=0.005, help="communication step [s]")
    args = ap.parse_args(argv)
    md = read_model_description(args.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(args.fmu)
    speed = args.wind_kt * KT
    inputs = ["rotor.speed", "blade.pitch", "wind.u"]
    blades = []
    try:
        for k in range(3):
            s = FMU2Slave(
                guid=md.guid,
                unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"blade{k + 1}",
            )
            s.instantiate(loggingOn=False)
            if k == 0:
                # pythonfmu's binary frees a global at exit before its own unload hook uses it:
                # finalize its embedded interpreter at our exit instead (fmu_src/README.md, Hosts)
                name = md.coSimulation.modelIdentifier + sharedLibraryExtension
                lib = ctypes.CDLL(os.path.join(unzipdir, "binaries", platform, name))
                atexit.register(lib.finalizePythonInterpreter)
            s.setupExperiment(startTime=0.0, stopTime=args.stop_time)
            s.enterInitializationMode()
            for name, value in PARAMETERS.items():
                (s.setBoolean if isinstance(value, bool) else s.setString if isinstance(value, str) else s.setReal)(
                    [vr[name]], [value]
                )
            s.setReal([vr["rotor.azimuth0"]], [math.radians(120.0 * k) % (2 * math.pi)])
            s.exitInitializationMode()
            n = s.getInteger([vr["aero.nStations"]])[0]
            radii = s.getReal([vr[f"aero.station[{j}].radius"] for j in range(1, n + 1)])
            blades.append(dict(slave=s, radii=radii, psi=s.getReal([vr["rotor.azimuth"]])[0], worst=(math.inf, 0.0)))
        n_steps = int(round(args.stop_time / args.step))
        airwake_vr = [vr[f"airwake.velocity[{j}]"] for j in range(1, len(blades[0]["radii"]) + 1)]
        for i in range(n_steps):
            t = i * args.step
            h = (args.stop_time if i == n_steps - 1 else (i + 1) * args.step) - t
            for b in blades:
                s = b["slave"]
                s.setReal([vr[x] for x in inputs], [rpm(t), 3.0 * DEG, speed])  # collective 3 deg
                s.setReal(airwake_vr, airwake(t, b["radii"], b["psi"], speed))
                s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                tip, b["psi"] = s.getReal([vr["tip.deflection"], vr["rotor.azimuth"]])
                deg = math.degrees(b["psi"]) % 360.0
                if SECTOR[0] <= deg <= SECTOR[1] and tip + CLEARANCE * L < b["worst"][0]:
                    b["worst"] = (tip + CLEARANCE * L, t + h)
    except Exception as exc:  # an FMI call that fails: say why (the FMU logs the reason with logging on)
        print(f"the run failed: {exc}", file=sys.stderr)
        return 1
    finally:
        for b in blades:
            try:
                b["slave"].terminate()
                b["slave"].freeInstance()
            except Exception:  # noqa: BLE001 - the outcome is already decided
                pass
        shutil.rmtree(unzipdir, ignore_errors=True)
    for k, b in enumerate(blades):
        margin, when = b["worst"]
        text = "never in the tunnel sector" if math.isinf(margin) else f"{margin:.6f} m at t = {when:.3f} s"
        print(f"blade{k + 1}: minimum tunnel clearance {text}")
    strike = any(b["worst"][0] < 0 for b in blades)
    print(f"verdict: {'TUNNEL STRIKE' if strike else 'no tunnel strike'} at {args.wind_kt:g} kt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
