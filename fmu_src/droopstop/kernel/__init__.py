"""The compiled communication step (issue 15): ``step.c`` next to this file, loaded with ctypes.

One call does what :meth:`droopstop.rotor.RotorRun.advance` does for an event-free communication
step of a Newmark method: the held load (aerodynamics and the rest of the centrifugal stiffness)
from the state at the step's start, the acceleration of that load, the m internal steps, the event
scan of :func:`droopstop.events.first_hit`, the energy books and the outputs::

    f = -(Omega^2 - Omega_q^2) K_G w + S_dr^T F_z'(w, w'),   g = T^T f
    z_0 = [x, v, M^-1 (f_c + g - C v - K x)],   z_k = A z_(k-1) + c + B g   (k = 1..m)

with (A, B, c) the one-step operator of :meth:`~droopstop.solvers.newmark.NewmarkSolver._operator`
(a turning rotor: a new rotor-speed level needs only that), or, on a parked rotor, whose
configuration lasts, all m steps in one product of the reference's stacked operator
(:meth:`~droopstop.solvers.newmark.NewmarkSolver._block_ops`).  A new rotor-speed level with the same
stops is applied here (:meth:`KernelStep._new_level`: the new phases, the centrifugal potential's
change booked as external work) and undone if the step is declined.
When an internal step may hold an event, the kernel stops before it; on a turning rotor the
interval goes on with the reference's own plan (``advance_through`` and ``_finish``): its single
steps where an event may be (the event located by :class:`Locator`, the method's switch), the
kernel's steps between.  A parked rotor's interval with a possible event is the reference's.  A
failure anywhere rolls the interval back whole, and the reference takes it.
:meth:`KernelStep.advance_table` (ds_run) takes many such intervals of
:meth:`droopstop.rotor.RotorRun.history` in one call, with their inputs as a table: each interval
as :meth:`KernelStep.step` would take it on the plan of the last one, up to the first it would not
(a new level, an event, a stop that moves), which is left to the caller.

The reference's event location (``NewmarkSolver._first_event``) and event-free blocks
(``NewmarkSolver._scan``) are compiled too (:class:`Locator`), with scipy's own C routines (brentq,
getrf/getrs, ddot/dgemv) on the reference's arrays: they give the reference's numbers, bit for bit
where scipy's BLAS reproduces numpy's (checked at load).  So is the one-step operator of a coupled
phase (:meth:`Locator.operator`, which ``NewmarkSolver._build_operator`` asks first: a run-up builds
one at every rotor-speed level).

The exact method's event-search windows are compiled too (:class:`ExactScan`, ds_exact_scan): the
gap's samples as sums of exponentials advanced by one complex product per sample, each decision
of the reference's scan taken only where a bound of the samples' difference from the reference's
cannot change it, the window the reference's otherwise; and its batched output rows with their
energy books (:meth:`ExactScan.rows`, ds_modal_rows), from numpy's own values of exp, cos, sin and
power, every other operation the reference's in its order.  A drop's whole advance through its
output times is one call (:mod:`droopstop.kernel.exact`, ds_exact_run), with libm's functions
where a self-test finds them to be numpy's.

The numpy implementation stays the reference: ``DROOPSTOP_KERNEL=reference`` selects it, and it is
what runs wherever the kernel cannot be loaded (no compiler, another platform), after one logged
warning.

Where the library comes from, first found:

1. ``_step-<source hash>-<machine>.so`` next to ``step.c`` (``build_fmu.py`` compiles it into the
   FMU with the guard's compiler);
2. the same name in the user cache (``$DROOPSTOP_CACHE``, default ``~/.cache/droopstop``),
   compiled there at first use with ``$CC`` (default gcc or cc), atomically.

The file name carries the SHA-256 of ``step.c``: an edited source never loads a stale binary.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import math
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..phase import Config, speed_level
from ..shared import lookup
from ..solvers.base import RUNNING
from ..threads import single

__all__ = [
    "load", "status", "KernelStep", "Locator", "locator", "SOURCE", "library_name", "compile_to", "reset", "RECORD",
    "ExactScan", "exact_scan",
]  # fmt: skip

LOG = logging.getLogger("droopstop.kernel")
SOURCE = Path(__file__).with_name("step.c")
VERSION = 16
#: compiler flags: no contraction into fused multiply-adds, so that every machine rounds alike;
#: loops unrolled (the short products of a step: ds_step 13.6 -> 12.6 ms in an engagement, the
#: same operations in the same order, so the same numbers)
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-funroll-loops"]
NOUT = 7  # outputs before the strains (step.c)
#: where each entry of the library's record of a point (ImpactSystem.outputs' keys) is in the
#: output array ds_step writes (step.c; the strains from "strain" on, one per gauge)
RECORD = {
    "hinge_angle": 0,
    "tip_deflection": 1,
    "tip_velocity": 2,
    "hinge_rate": 3,
    "stop_moment": 4,
    "mechanical": 5,
    "root_moment": 6,
    "strain": NOUT,
}

# the plan's arrays as plain addresses (c_void_p fields take an int; a typed pointer field needs
# a ctypes cast, 2 us each, a quarter of a plan's cost at every rotor-speed level)
_D = _I = ctypes.c_void_p


class _Plan(ctypes.Structure):
    _fields_ = (
        [(k, ctypes.c_int) for k in ("n", "N", "ns", "n_ev", "n_lt", "nl", "ng")]
        + [(k, ctypes.c_int) for k in ("has_load", "has_aero", "has_minv", "stop_kind")]
        + [("h", ctypes.c_double)]
        + [(k, _D) for k in ("fc", "C", "K", "Minv", "T", "o", "KGT", "KGo", "ST", "S1T", "S1o", "STdr")]
        + [(k, _D) for k in ("radii", "twist_shape")]
        + [
            (k, ctypes.c_double)
            for k in ("q_factor", "twist", "lift_slope", "cd0", "drag_rise", "sin_stall", "sin_hi", "plate_normal")
        ]
        + [(k, _D) for k in ("At", "c", "B", "LtT")]
        + [(k, ctypes.c_int) for k in ("na", "nq")]
        + [(k, _D) for k in ("W", "w", "H")]
        + [(k, ctypes.c_int) for k in ("m", "r", "n_u")]
        + [(k, _D) for k in ("E", "eoff")]
        + [(k, _I) for k in ("falling", "inside", "loaded")]
        + [("lrow", _D), ("L", _D), ("off", _D)]
        + [(k, ctypes.c_double) for k in ("oKo", "stop_angle", "K_beta")]
        + [("reaction_load", _D)]
        + [(k, _D) for k in ("G", "g", "rrow")]
        + [(k, ctypes.c_double) for k in ("w2", "oGo", "roff")]
        + [(k, ctypes.c_int) for k in ("ld_N", "ld_ns", "ld_L")]
    )


def _source_hash() -> str:
    """SHA-256 of step.c and the compiler flags: a change of either never loads a stale binary."""
    return hashlib.sha256(SOURCE.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()[:16]


def library_name() -> str:
    """File name of the compiled kernel for this source and machine."""
    return f"_step-{_source_hash()}-{platform.system().lower()}-{platform.machine().lower()}.so"


def compile_to(folder: Path, cc: str | None = None) -> Path:
    """Compile ``step.c`` into ``folder/library_name()`` (atomically); returns the path.  Raises
    OSError naming the compiler and its message when it cannot."""
    cc = cc or os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise OSError("no C compiler found (set CC, or install gcc)")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / library_name()
    fd, tmp = tempfile.mkstemp(prefix=".step-", suffix=".so", dir=folder)
    os.close(fd)
    try:
        cmd = [cc, *CFLAGS, "-o", tmp, str(SOURCE), "-lm"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.SubprocessError) as exc:
            raise OSError(f"compiling the kernel with {cc!r} failed: {exc}") from None
        if proc.returncode != 0:
            raise OSError(f"compiling the kernel with {cc!r} failed: {proc.stderr.strip()[:500]}")
        os.chmod(tmp, 0o755)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def _cache_dir() -> Path:
    return Path(os.environ.get("DROOPSTOP_CACHE") or Path.home() / ".cache" / "droopstop")


_STATE = {"lib": None, "tried": False, "why": "", "loc": None, "loc_tried": False}


def reset() -> None:
    """Forget the loaded kernel (the next :func:`load` looks again; for tests)."""
    _STATE.update(lib=None, tried=False, why="", loc=None, loc_tried=False, xscan=None, numpy_sums=None)
    from . import exact  # (the exact method's run: made again from the new kernel)

    exact.reset()


def _open(path: Path):
    lib = ctypes.CDLL(str(path))
    if lib.ds_kernel_version() != VERSION:
        raise OSError(f"{path} is kernel version {lib.ds_kernel_version()}, not {VERSION}")
    lib.ds_step.restype = ctypes.c_int
    # addresses as plain integers: converting arrays to ctypes pointers costs more than the step
    lib.ds_step.argtypes = [ctypes.c_void_p] * 9 + [ctypes.c_int]
    lib.ds_step_ctx.restype = ctypes.c_int
    lib.ds_step_ctx.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
    lib.ds_run.restype = ctypes.c_int
    lib.ds_run.argtypes = [ctypes.c_void_p] * 8
    lib.ds_cos_sin.restype = None
    lib.ds_cos_sin.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    lib.ds_operator.restype = ctypes.c_int
    lib.ds_operator.argtypes = [ctypes.c_void_p, ctypes.c_int] + [ctypes.c_void_p, ctypes.c_int] * 3
    lib.ds_operator.argtypes += [ctypes.c_double] + [ctypes.c_void_p] * 6
    lib.ds_first_event.restype = ctypes.c_int
    lib.ds_first_event.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_double] + [ctypes.c_void_p] * 7
    lib.ds_block.restype = ctypes.c_int
    lib.ds_block.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_int] + [ctypes.c_void_p] * 4 + [ctypes.c_int]
    lib.ds_block.argtypes += [ctypes.c_void_p] * 6
    lib.ds_quad_forms.restype = None
    lib.ds_quad_forms.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_void_p]
    lib.ds_blocks.restype = ctypes.c_int
    lib.ds_blocks.argtypes = [ctypes.c_void_p, ctypes.c_double] + [ctypes.c_int] * 3 + [ctypes.c_void_p] * 4
    lib.ds_blocks.argtypes += [ctypes.c_int] + [ctypes.c_void_p] * 4 + [ctypes.c_int] + [ctypes.c_void_p] * 6
    lib.ds_numpy_sum.restype = ctypes.c_double
    lib.ds_numpy_sum.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.ds_gemv.restype = None
    lib.ds_gemv.argtypes = [ctypes.c_void_p] * 2 + [ctypes.c_int] * 4 + [ctypes.c_void_p] * 2
    lib.ds_dot.restype = ctypes.c_double
    lib.ds_dot.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    lib.ds_switch.restype = ctypes.c_int
    lib.ds_switch.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_double] + [ctypes.c_void_p] * 4
    lib.ds_single.restype = ctypes.c_int
    lib.ds_single.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_int]
    lib.ds_single.argtypes += [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    lib.ds_single.argtypes += [ctypes.c_double] + [ctypes.c_void_p] * 6
    lib.ds_exact_scan.restype = ctypes.c_int
    lib.ds_exact_scan.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int] + [ctypes.c_double] * 3
    lib.ds_exact_scan.argtypes += [ctypes.c_void_p] * 2
    lib.ds_modal_rows.restype = ctypes.c_int
    lib.ds_modal_rows.argtypes = [ctypes.c_void_p, ctypes.c_int] + [ctypes.c_void_p] * 10
    return lib


def load():
    """The loaded kernel library, or None (the reference path runs).  Looks once per process; a
    kernel that cannot be loaded is reported once, as a warning (see :func:`status`)."""
    if _STATE["tried"]:
        return _STATE["lib"]
    _STATE["tried"] = True
    choice = os.environ.get("DROOPSTOP_KERNEL", "compiled").strip().lower()
    if choice == "reference":
        _STATE["why"] = "the numpy reference, by DROOPSTOP_KERNEL=reference"
        return None
    if choice != "compiled":
        _STATE["why"] = f"DROOPSTOP_KERNEL = {choice!r} is not 'compiled' or 'reference'; running the reference"
        LOG.warning(_STATE["why"])
        return None
    name = library_name()
    try:
        for folder in (SOURCE.parent, _cache_dir()):
            if (folder / name).is_file():
                _STATE["lib"] = _open(folder / name)
                break
        else:
            _STATE["lib"] = _open(compile_to(_cache_dir()))
        _STATE["why"] = "compiled"
    except OSError as exc:
        _STATE["lib"] = None
        _STATE["why"] = f"the compiled step is not available ({exc}); running the numpy reference (slower)"
        LOG.warning(_STATE["why"])
    return _STATE["lib"]


def status() -> str:
    """'compiled', or why the reference runs (after :func:`load`)."""
    load()
    return _STATE["why"]


_CHAR = ctypes.c_char


def _addr(a) -> int:
    """The data address of an array: through its buffer (0.3 us), which is a third of what numpy's
    ``a.ctypes.data`` costs (it makes a helper object each time; a block asks for five)."""
    try:
        return ctypes.addressof(_CHAR.from_buffer(a))
    except (TypeError, ValueError, BufferError):  # read-only, empty, or not stored by rows
        return a.ctypes.data


def _ptr(a):
    """:func:`_addr`, or None (a NULL pointer) for None."""
    return None if a is None else _addr(a)


def _c(a, dtype=float):
    return np.ascontiguousarray(a, dtype=dtype)


def _pack(arrays: dict):
    """The float arrays of ``arrays`` copied into one buffer: (buffer, {name: address})."""
    # (views where the arrays are C-ordered; the method, not np.ravel's Python wrapper, for arrays)
    flat = [a.ravel() if type(a) is np.ndarray else np.ravel(a) for a in arrays.values()]
    buf = np.concatenate(flat, dtype=float, casting="same_kind") if flat else np.empty(1)
    if len(buf) == 0:
        buf = np.empty(1)
    base, at, addr = _addr(buf), 0, {}
    for k, a in zip(arrays, flat):
        addr[k] = base + 8 * at
        at += a.size
    return buf, addr


def _lanes(rows: np.ndarray) -> np.ndarray:
    """The rows (r, k) transposed and padded to an even count with zeros, (k, r + r % 2), as
    step.c's lane routines read them (each lane of a pair one row)."""
    r, k = rows.shape
    out = np.zeros((k, r + r % 2))
    out[:, :r] = rows.T
    return out


def _stop_band(config, schedule) -> tuple:
    """(config, schedule, lo, hi): rotor-speed ratios lo < Omega / NR < hi at which
    ``schedule.next(config, ratio)`` keeps both stops as they are (StopSchedule.next's rules: an
    extended stop retracts at ratio >= its retract speed, a retracted one extends at ratio <= its
    engage speed).  Outside, the step asks the schedule itself."""
    from ..rotor import StopSchedule  # (rotor imports this module)

    inf = math.inf
    if type(schedule) is not StopSchedule:
        return config, schedule, inf, -inf  # another schedule's rules: always ask it
    if not schedule.retract:
        return (config, schedule, -inf, inf) if config.droop and config.flap else (config, schedule, inf, -inf)
    lo, hi = -inf, inf
    for extended, retract, engage in (
        (config.droop, schedule.droop_retract, schedule.droop_engage),
        (config.flap, schedule.flap_retract, schedule.flap_engage),
    ):
        if extended:
            hi = min(hi, retract)
        else:
            lo = max(lo, engage)
    return config, schedule, lo, hi


class _Ctx(ctypes.Structure):
    """ds_step_ctx's context (step.c): the held inputs u (9) and the unit's fixed buffers."""

    _fields_ = [("u", ctypes.c_double * 9), ("vz", _D), ("out", _D), ("books", _D), ("work", _D)]
    _fields_.append(("bounds", ctypes.c_double * 4))  # the inputs' bounds (KernelStep.__init__)


class _Run(ctypes.Structure):
    """ds_run's operands and running state (step.c): the intervals of one KernelStep.advance_table."""

    _fields_ = (
        [(k, ctypes.c_int) for k in ("n_in", "width", "has_aero", "work_limit")]
        + [("k0", ctypes.c_longlong)]
        + [(k, ctypes.c_double) for k in ("t0", "dt", "t_end", "lo", "hi", "nominal", "q", "omega_level")]
        + [(k, ctypes.c_double) for k in ("status", "dt_solver", "h", "t", "psi", "diss", "loss", "work")]
        + [("n_steps", ctypes.c_longlong), ("taken", ctypes.c_int), ("last", ctypes.c_int)]
    )


#: the columns of one interval's row that ds_run writes (RotorHistory.COLUMNS, in their order)
RUN_COLUMNS = 12


def station_values(vz, ns: int) -> list | None:
    """An airwake ``vz`` (one number, or ns of them: a list, an array, a numpy scalar) as the list
    of its values at the ns stations, as KernelStep.step passes it to ds_step and the reference's
    RotorRun.configure reads it; None where it is not numbers or its shape is neither one value nor
    ns (the reference path reports it)."""
    try:
        vz = np.asarray(vz, float)
    except (TypeError, ValueError, OverflowError):
        return None
    if vz.shape == ():
        return [float(vz)] * ns
    return vz.tolist() if vz.shape == (ns,) else None


class _Declined(Exception):
    """The kernel's steps in the rest of an interval failed (KernelStep._rest rolls it back)."""


#: what building a plan or applying a configuration may raise: the step is declined and the
#: reference path, which catches these, reports them as a failed step
_FAILURES = (ValueError, FloatingPointError, ArithmeticError, np.linalg.LinAlgError)


class KernelStep:
    """The compiled step of one :class:`~droopstop.rotor.RotorRun` (None from :meth:`for_run` when
    the kernel is not loaded or the run's method is not a Newmark one)."""

    def __init__(self, lib, run):
        self.lib, self.run = lib, run
        unit = run.unit
        self.solver, self.system, self.model, self.aero = unit.solver, unit.system, unit.model, unit.aero
        self._ns = self.aero.n_stations if self.aero is not None else 0  # aerodynamic stations
        self._has_aero = self.aero is not None
        self._vz = (ctypes.c_double * max(1, self._ns))()  # the airwake at the stations [m/s]
        self._vz_scalar = None  # the one value self._vz holds at every station, if so
        N = self.model.n_dof
        self._N = N
        # ctypes arrays: an item read is a Python float, no numpy scalar in between
        self._out = (ctypes.c_double * (NOUT + len(self.system.gauges)))()
        #: the output array of the last step the kernel took (floats by position: RECORD)
        self.record = self._out
        self._books = (ctypes.c_double * 2)()
        # the held inputs and the fixed buffers, in one context (ds_step_ctx): a call passes five
        # addresses, not ten; u is written in one slice assignment (cheaper than numpy's, or items)
        self._ctx = _Ctx(vz=ctypes.addressof(self._vz), out=ctypes.addressof(self._out))
        self._ctx.books = ctypes.addressof(self._books)
        self._ctx_addr = ctypes.addressof(self._ctx)
        # the inputs' bounds (droopstop.rotor: the reference refuses an interval outside them, and
        # ds_step_ctx declines it): Omega <= MAX_SPEED_RATIO NR, |pitch|, |wind|, |airwake|
        from ..rotor import MAX_PITCH, MAX_SPEED_RATIO, MAX_WIND

        self._bounds = (MAX_SPEED_RATIO * run.nominal_speed, MAX_PITCH, MAX_WIND, MAX_WIND)
        self._ctx.bounds[:] = self._bounds
        self._u = self._ctx.u
        self._call = lib.ds_step_ctx
        self._band = (None, None, 0.0, 0.0)  # (config, schedule, lo, hi): see _stop_band
        self._plans = {}
        self._statics = {}  # (status, coordinates, has_load) -> speed-independent plan arrays
        self._templates = {}  # see _template
        self.n_steps = 0  # communication steps taken by the kernel
        self.n_reference = 0  # steps the kernel declined (the reference path took them)
        self.n_events = 0  # of the steps taken, those with a possible event inside (see _rest)
        self.n_table = 0  # of the steps taken, those taken by advance_table (RotorRun.history's runs)
        self._last_plan = (None, 0.0, False, 0, None)  # (phase, h, has_load, m or 0, plan)
        self._work, self._work_len = None, 0  # ds_step's scratch, this unit's own (in the context)
        from ..solvers import newmark  # (newmark imports this module)

        # the reference's block lengths: a stacked operator of at most BLOCK steps, a communication
        # step in one product of at most FAST_STEPS
        self._block_steps, self._fast_steps = newmark.BLOCK, newmark.FAST_STEPS
        self._z_out = None
        self._z_addr = 0
        self._run_args = _Run()  # (advance_table's, reused)
        self._run_ref = ctypes.addressof(self._run_args)
        self._slab, self._slab_addr, self._slab_used, self._slab_len = None, 0, 0, 0

    @classmethod
    def for_run(cls, run):
        from ..solvers.newmark import NewmarkSolver  # (newmark imports this module)

        lib = load()
        if lib is None or not isinstance(run.unit.solver, NewmarkSolver):
            return None
        return cls(lib, run)

    # ------------------------------------------------------------------ plans
    def _static(self, ph, has_load: bool) -> dict:
        """The plan's fields that depend on the phase's coordinates only (w = o + T x), not on the
        rotor speed: built once per status, not once per rotor-speed level.  Returns {field:
        address or number} and keeps the arrays alive."""
        config = self.system.config  # (the stops extended decide the events, whose kinds are here)
        key = (ph.status, id(ph.T), id(ph.o), has_load, config.droop, config.flap)
        got = self._statics.get(key)
        if got is not None:
            return got
        N = self.model.n_dof
        # the outputs' operators of the parked rotor and what a rotor speed adds (step.c)
        ops = self.system.static_output_ops(ph)
        # (the row-stacked operators transposed and padded for step.c's lane routines)
        arrays = {"T": _lanes(ph.T.T), "o": ph.o, "L": _lanes(ops["L"]), "off": ops["off"], "G": _lanes(ops["G"])}
        arrays["g"] = ops["g"]
        if has_load:
            KG = self.model.K_G
            arrays["KGT"], arrays["KGo"] = _lanes(KG @ ph.T), KG @ ph.o
            aero = self.aero
            if aero is not None:
                arrays["ST"], arrays["S1T"] = _lanes(aero.S @ ph.T), _lanes(aero.S1 @ ph.T)
                arrays["S1o"], arrays["STdr"] = aero.S1 @ ph.o, _lanes(aero.ST_dr)
                arrays["radii"], arrays["twist_shape"] = aero.radii, aero.twist_shape
        rows = [ev.load_row if ev.load_row is not None else np.zeros(N) for ev in ph.events] or [np.zeros(N)]
        arrays["lrow"] = np.vstack(rows)
        flags = {
            "falling": [int(ev.falling) for ev in ph.events] or [0],
            "inside": [int(ev.inside) for ev in ph.events] or [0],
            "loaded": [int(ev.load_row is not None) for ev in ph.events] or [0],
        }
        buf, fields = _pack(arrays)
        ints = {k: _c(v, np.intc) for k, v in flags.items()}
        fields.update({k: _ptr(a) for k, a in ints.items()})
        L = ops["L"]
        fields.update(ld_N=N + N % 2, ld_L=len(L) + len(L) % 2)
        if has_load and self.aero is not None:
            ns = self.aero.n_stations
            fields["ld_ns"] = ns + ns % 2
        got = self._statics[key] = {"fields": fields, "_keep": (ph.T, ph.o, buf, ints)}
        return got

    def _keep(self, key, plan):
        """Put ``plan`` into this unit's own table of plans (the oldest dropped beyond 64)."""
        if len(self._plans) > 64:
            self._plans.pop(next(iter(self._plans)))
        self._plans[key] = plan
        return plan

    def _plan(self, contact: int, h: float, has_load: bool):
        """The plan (ds_plan) of steps of size h in ``contact``: the phase, its one-step operator
        (NewmarkSolver._operator, shared with the reference), events, output operators."""
        key = (self.system.phases[contact].key, h, has_load)
        shared = getattr(self.solver, "shared", None)
        return self._keep(key, lookup(shared, "plans", key, lambda: self._build_plan(contact, h, has_load)))

    def _template(self, ph, h: float, has_load: bool):
        """The plan's fields that do not change with the rotor speed, for steps of size h [s] in the
        status of ``ph`` (its coordinates, damping, mass, events' kinds, outputs, the aerodynamics),
        as a filled ds_plan that a level's plan copies: (plan, what it keeps alive)."""
        from ..solvers.newmark import _damping_root

        config = self.system.config
        key = (ph.status, id(ph.T), id(ph.o), id(ph.C), id(ph.M), h, has_load, config.droop, config.flap)
        got = self._templates.get(key)
        if got is not None and got[2] is ph.C and got[3] is ph.M:
            return got
        n, N = ph.n, self.model.n_dof
        st = self._static(ph, has_load)
        # the damping roots depend on C and h only, and C on the status only (eigh for a coupled C)
        Lt = _damping_root(ph, h)
        # the outputs' operators of the parked rotor, once per status, and what the level's rotor
        # speed adds to them (step.c): not the reference's per level (ImpactSystem._output_ops),
        # equal to it to round-off
        ops = self.system.static_output_ops(ph)
        arrays = {"LtT": _lanes(Lt), "C": ph.C}
        has_minv = not (ph.diagonal or ph.unit_mass)
        if has_minv:
            arrays["Minv"] = np.linalg.inv(ph.M)
        if ops["reaction_load"] is not None:
            arrays["reaction_load"] = ops["reaction_load"]
        buf, fields = _pack(arrays)
        fields.update(st["fields"])
        aero = self.aero
        p = _Plan(
            n=n, N=N, n_ev=len(ph.events), n_lt=len(Lt), na=n + n % 2, nq=len(Lt) + len(Lt) % 2, h=h,
            has_minv=int(has_minv), has_load=int(has_load), has_aero=int(aero is not None and has_load),
            nl=ops["nl"], ng=ops["ng"], oKo=ops["oKo"],
            K_beta=self.model.K_beta, oGo=ops["oGo"],
        )  # fmt: skip
        for name, value in fields.items():  # (the held load's fields only in a plan that has one)
            setattr(p, name, value)
        if p.has_aero:
            af = aero.airfoil
            p.ns = aero.n_stations
            p.q_factor, p.twist = aero.q_factor, aero.twist
            p.lift_slope, p.cd0, p.drag_rise = af.lift_slope, af.cd0, af.drag_rise
            p.sin_stall, p.sin_hi = af.sin_stall, math.sin(af.stall_angle + af.stall_width)
            p.plate_normal = af.plate_normal
        stop = ops["stop"]
        p.stop_kind = 0 if stop is None else (2 if ops["reaction_load"] is not None else 1)
        p.stop_angle = 0.0 if stop is None else stop
        if len(self._templates) > 64:
            self._templates.pop(next(iter(self._templates)))
        got = self._templates[key] = (p, (buf, st), ph.C, ph.M)
        return got

    def _build_plan(self, contact: int, h: float, has_load: bool):
        """The plan (ds_plan) of steps of size h [s] in ``contact`` at the current rotor-speed level:
        a copy of the status's :meth:`_template` with the level's operator (A, B, c), stiffness,
        constant load, events' rows and offsets, and the stop moment's row and offset."""
        solver, system = self.solver, self.system
        ph = system.phases[contact]
        n = ph.n
        template, keep = self._template(ph, h, has_load)[:2]
        A, B, c = solver._operator(contact, h)
        arrays = {
            "At": _lanes(A[2 * n :]),
            "c": c,
            "B": B,
            "E": [ev.row for ev in ph.events] or np.zeros((1, n)),
            "eoff": [ev.off for ev in ph.events] or [0.0],
            "fc": ph.f,
            "K": ph.K,
        }
        if ph.reaction is not None:
            arrays["rrow"] = ph.reaction[0]  # (the level's: its speed's K)
        # one buffer for the level's arrays: one address to ask numpy for, not a dozen
        buf, fields = _pack(arrays)
        p = _Plan.from_buffer_copy(template)
        for name, value in fields.items():
            setattr(p, name, value)
        w2 = system.config.omega * system.config.omega
        if w2 != 0:
            p.w2 = w2
        else:
            p.G = None  # (a parked rotor: the outputs' operators as they are)
        if ph.reaction is not None:
            p.roff = ph.reaction[1]
        # (the work array is the caller's, not the plan's: plans are shared between units, which
        # may step in other threads while ctypes has released the GIL)
        return (ctypes.addressof(p), (p, (buf, keep)), 11 * n + p.N + 6 * p.ns + 3 * max(1, p.n_ev), 3 * n)

    def _stacked(self, base, contact: int, h: float, has_load: bool, m: int):
        """The plan of ``base`` with the stacked operator of m steps (NewmarkSolver._block_ops and
        _held_rows: the reference's own rows, shared with it)."""
        solver = self.solver
        key = (self.system.phases[contact].key, h, has_load, m)

        def build():
            op = solver._block_ops(contact, h, m)
            W, w, _, n_u = op[:4]
            arrays = {"W": W, "w": w}
            if has_load:
                arrays["H"] = solver._held_rows(op, contact, h, m)
            buf, fields = _pack(arrays)
            p = _Plan.from_buffer_copy(base[1][0])
            p.W, p.w, p.H, p.m, p.r, p.n_u = fields["W"], fields["w"], fields.get("H"), m, len(W), n_u
            return (ctypes.addressof(p), (p, (base[1][1], buf)), base[2] + len(W), base[3])

        return self._keep(key, lookup(getattr(solver, "shared", None), "plans", key, build))

    # ------------------------------------------------------------------ the step
    def step(self, t_end: float, inp) -> bool:
        """Take the communication step to ``t_end`` [s] with inputs ``inp`` (RotorInputs) if it is
        event-free and keeps the stops (a new rotor-speed level is applied here); False (nothing
        changed) otherwise."""
        solver = self.solver
        if solver.status_flag != RUNNING or solver._work_end is not None or solver.loads.active:
            return False
        run = self.run
        try:
            omega = float(inp.omega)
        except (TypeError, ValueError, AttributeError, OverflowError):
            return False  # (not a number, not a RotorInputs: the reference path reports it)
        if not 0.0 <= omega <= self._bounds[0]:
            return False  # (out of range, or NaN: the reference path reports it)
        old = self.system.config
        schedule, nominal = run.schedule, run.nominal_speed
        band = self._band
        if band[0] is not old or band[1] is not schedule:
            band = self._band = _stop_band(old, schedule)
        ratio = omega / nominal
        if not band[2] < ratio < band[3]:  # (inside the band the schedule keeps the stops)
            droop, flap = schedule.next(old, ratio)
            if droop != old.droop or flap != old.flap:
                return False  # the reference retracts or extends the stop (a release, an event)
        q = run.resolution * nominal
        omega_q = speed_level(omega, q)
        rest = omega * omega - omega_q * omega_q
        has_load = self._has_aero or rest != 0
        if not has_load and solver.f_held is not None:
            return False  # the reference removes the held load (and recomputes the acceleration)
        t0 = solver.t
        if not t_end > t0:
            return False
        # the step plan of NewmarkSolver._plan and _advance_impl, without changing the solver
        n0 = math.ceil((t_end - t0) / solver.dt * (1.0 - 1e-12))
        if n0 <= 1 or (solver.work_limit is not None and n0 > solver.work_limit):
            return False  # (a one-step interval, or none: the reference's max(1, n0) steps)
        h = (t_end - t0) / n0
        prev = solver._h_last
        if abs(h - prev) <= 1e-9 * h:
            h = prev
        same = omega_q == old.omega
        if h != prev and (
            not same or n0 > self._fast_steps or (self.system.phases[solver.contact].key, h, n0) not in solver._fast
        ):
            return False  # a one-off step (the reference builds no operators for it either)
        ns = self._ns
        if ns:
            vz = inp.vz
            if type(vz) is list and len(vz) == ns:
                try:
                    self._vz[:] = vz  # (BladeCoSim's checked floats)
                except (TypeError, ValueError, OverflowError):
                    return False  # (a string, which ctypes refuses: the reference path reports it)
                self._vz_scalar = None
            elif type(vz) is float:  # one value at every station (a library run's still air)
                if vz != self._vz_scalar:
                    self._vz[:] = [vz] * ns
                    self._vz_scalar = vz
            else:
                values = station_values(vz, ns)
                if values is None:
                    return False  # the reference path reports it
                self._vz[:] = values
                self._vz_scalar = None
        try:  # (cos psi, sin psi and theta_0 at psi: ds_step_ctx, as BladeAero.load; three
            # angles and two velocities exactly, numbers in their bounds: ds_step_ctx checks them)
            p0, p1, p2 = inp.pitch
            w0, w1 = inp.wind
            self._u[:] = (omega, rest, run.psi, p0, p1, p2, w0, w1, 0.0)
        except (TypeError, IndexError, ValueError, OverflowError):
            return False  # the reference path reports it
        if same:
            return self._take(t0, t_end, n0, h, omega, has_load)
        # a new rotor-speed level with the same stops: the new level's phases, the centrifugal
        # potential's change booked as external work (_new_level), then the step on the new
        # level's plan; all undone when the step is declined
        config = Config(omega_q, old.droop, old.flap)
        cp = solver.checkpoint()
        done = False
        try:
            with single():  # the new level's phases and plan: small matrices (droopstop.threads)
                if has_load:
                    self._new_level(config)
                else:
                    solver.set_config(config)  # (the step keeps the acceleration: the reference's)
                done = self.system.config == config and self._take(t0, t_end, n0, h, omega, has_load)
        except _FAILURES:
            done = False  # the reference path meets the same and reports it (RotorRun.advance)
        finally:
            if not done:
                solver.rollback(cp)  # (keeps event_expected: not part of the state)
        return done

    def advance_table(self, t0: float, dt: float, t_end: float, k0: int, table: np.ndarray, row0: int, count: int):
        """The intervals k0, k0 + 1, ... of RotorRun.history (from t0 [s] in steps of dt [s] to
        t_end [s]) with the inputs of rows row0, row0 + 1, ... (at most ``count``) of ``table``
        (:meth:`table`'s) in one compiled call (ds_run), for as long as each is an event-free step
        that :meth:`step` would take on the plan of the last one.  Returns their rows (k,
        RUN_COLUMNS), RotorRun._row's, bit for bit (None: none taken, nothing changed); the interval
        after them is the caller's to take."""
        solver = self.solver
        if (
            solver.z is not self._z_out  # (the state of the last kernel step: its plan is the last)
            or solver.status_flag != RUNNING
            or solver._work_end is not None
            or solver.loads.active
        ):
            return None
        ph = self.system.phases[solver.contact]
        last = self._last_plan
        config = self.system.config
        if last[0] is not ph or last[3] or last[1] != solver._h_last or config.omega == 0:
            return None  # (another phase's plan, or a parked rotor's stacked one)
        has_load = last[2]
        if not has_load and solver.f_held is not None:
            return None
        run = self.run
        # a first interval on a new rotor-speed level (or out of bounds), where ds_run would stop at
        # once: step() takes it, without the call's setting up (a run-up meets one per level)
        omega = table.item(row0, 0)
        if not 0.0 <= omega <= self._bounds[0]:
            return None
        q = run.resolution * run.nominal_speed
        if speed_level(omega, q) != config.omega:
            return None
        width = 6 + self._ns
        band = self._band
        if band[0] is not config or band[1] is not run.schedule:
            band = self._band = _stop_band(config, run.schedule)
        r = self._run_args
        r.n_in, r.width, r.has_aero = count, width, int(self._has_aero)
        r.work_limit = -1 if solver.work_limit is None else min(int(solver.work_limit), 2**31 - 1)
        r.k0, r.t0, r.dt, r.t_end = k0, t0, dt, t_end
        r.lo, r.hi, r.nominal = band[2], band[3], run.nominal_speed
        r.q, r.omega_level, r.status = q, config.omega, float(solver.contact)
        r.dt_solver, r.h, r.t, r.psi = solver.dt, last[1], solver.t, run.psi
        r.diss, r.loss, r.work, r.n_steps = solver.dissipated, solver.impact_loss, solver.external_work, solver.n_steps
        rows = np.empty((count, RUN_COLUMNS))
        p_addr, _keep, _need, size = last[4]  # (its scratch was grown for the last step already)
        stride = size + self._N
        at = self._slab_used
        if at + 2 * stride > self._slab_len:
            at, zbuf = self._new_state(2 * stride)
        else:
            zbuf = self._slab_addr + 8 * at
        vz = ctypes.addressof(self._vz)
        inputs = _addr(table) + 8 * row0 * width
        taken = self.lib.ds_run(p_addr, self._z_addr, zbuf, self._ctx_addr, vz, inputs, _addr(rows), self._run_ref)
        self._vz_scalar = None  # (the airwake buffer holds the last interval's values now)
        if taken <= 0:
            return None
        # the last state (and its held load) is the solver's, as _commit makes it
        z_at = at + r.last * stride
        slab = self._slab
        self._slab_used = at + 2 * stride
        solver.z = slab[z_at : z_at + size]
        self._z_addr = self._slab_addr + 8 * z_at
        self._z_out = solver.z
        solver.dissipated, solver.n_steps, solver.t = r.diss, r.n_steps, r.t
        if has_load:
            solver.external_work = r.work
            solver.f_held = slab[z_at + size : z_at + stride]
            if solver._held_gen:
                solver._held_gen = {}
        run.psi = r.psi
        self.n_steps += taken
        self.n_table += taken
        return rows[:taken]

    def table(self, inputs: list):
        """The inputs (RotorInputs, one per interval) as :meth:`advance_table`'s table: (k, 6 + ns)
        (Omega, pitch, wind, the airwake at the ns stations), up to the first that :meth:`step` would
        not take as it is (its interval is then the caller's, and so is every one after it).  Each
        value is the C double :meth:`step` would pass.  Returns (table, k)."""
        ns = self._ns
        heads, airwakes = [], []  # per row: (Omega, pitch, wind); the airwake (a float or ns floats)
        scalar = True  # every airwake one float (a library run's still air, a uniform gust)
        for inp in inputs:
            try:
                p0, p1, p2 = inp.pitch
                w0, w1 = inp.wind
                head = (float(inp.omega), p0, p1, p2, w0, w1)
                if ns:
                    vz = inp.vz
                    if type(vz) is not float:
                        if type(vz) is not list or len(vz) != ns:
                            vz = station_values(vz, ns)
                            if vz is None:
                                break
                        scalar = False
                    airwakes.append(vz)
            except (TypeError, IndexError, ValueError, AttributeError, OverflowError):
                break
            heads.append(head)
        k = len(heads)
        # the two blocks converted apart (an airwake of one value broadcast over the stations, not
        # converted ns times); either not plainly of float64 numbers: the flat list's conversion
        try:
            top = np.array(heads)
            side = np.array(airwakes) if ns else None
        except (TypeError, ValueError, OverflowError):
            top = side = None
        if (
            k
            and top is not None
            and top.dtype == np.float64
            and top.shape == (k, 6)
            and (not ns or (side.dtype == np.float64 and side.shape == ((k,) if scalar else (k, ns))))
        ):
            table = np.empty((k, 6 + ns))
            table[:, :6] = top
            if ns:
                table[:, 6:] = side[:, None] if scalar else side
            return table, k
        flat = []
        for i in range(k):
            flat += heads[i]
            if ns:
                vz = airwakes[i]
                flat += [vz] * ns if type(vz) is float else vz
        try:
            table = np.array(flat)
        except (TypeError, ValueError, OverflowError):
            table = None
        if table is not None and table.dtype == np.float64:
            # (every value a number that converts as ctypes converts it for step(): floats, ints,
            # numpy's reals, bools)
            return table.reshape(k, 6 + ns), k
        return self._strict_table(flat, k, 6 + ns)

    @staticmethod
    def _strict_table(flat: list, k: int, width: int):
        """:meth:`table` where a value is not plainly a number (a string, which numpy would parse, an
        object with __float__): each converted by ctypes as step() converts it, up to the first row
        that it refuses."""
        out = []
        for i in range(k):
            try:
                out.append([ctypes.c_double(x).value for x in flat[i * width : (i + 1) * width]])
            except (TypeError, ValueError, OverflowError):
                break
        return np.array(out, dtype=float).reshape(len(out), width), len(out)

    def _new_level(self, config) -> None:
        """ImpactSolver.set_config for a new rotor-speed level with the same stops, as the kernel's
        step needs it: the phases of ``config`` and the change of the centrifugal potential of the
        current state, 1/2 (Omega_new^2 - Omega_old^2) w^T K_G w, booked as external work (the
        reference books the same as the difference of two mechanical energies: equal to
        round-off).  The acceleration is left as it is: ds_step recomputes it from the state for the
        new level's held load (has_load; without one the reference's set_config runs)."""
        solver, system = self.solver, self.system
        old = system.config
        ph = system.phases[solver.contact]
        w = ph.o + ph.T @ solver._state_xv()[0]  # (ImpactSystem.physical's displacement)
        model = system.model
        # (BladeModel.centrifugal_energy's potential, 1/2 Omega^2 w^T K_G w, at the two speeds in one
        # product: its einsum, twice, costs 1 % of a run-up)
        work = 0.5 * (config.omega * config.omega - old.omega * old.omega) * float(w @ (model.K_G @ w))
        system.set_config(config)
        solver.external_work += work

    def _take(self, t0, t_end, n0, h, omega, has_load) -> bool:
        """The n0 internal steps of size h in the current configuration (see :meth:`step`; the
        inputs are in the context already)."""
        solver = self.solver
        contact = solver.contact
        ph = self.system.phases[contact]
        # a parked rotor (drops; Omega_q = 0) keeps its configuration: the m steps in one product of
        # the reference's stacked operator.  A turning one changes it every few dozen steps (a new
        # rotor-speed level), where building that operator costs more than it saves: the steps one
        # by one.  Decided by the configuration alone, so that a run's numbers never depend on what
        # an earlier run or a restored state left in a cache.
        stacked = n0 if self.system.config.omega == 0 and n0 <= self._block_steps else 0
        last = self._last_plan  # the plan of the last step, most often this one's
        if last[0] is ph and last[1] == h and last[2] == has_load and last[3] == stacked:
            plan = last[4]
        else:
            plan = self._plans.get((ph.key, h, has_load, n0) if stacked else (ph.key, h, has_load))
            if plan is None:
                key, plans = ph.key, self._plans
                try:
                    with single():  # the plan's operators: small matrices (droopstop.threads)
                        plan = plans.get((key, h, has_load)) or self._plan(contact, h, has_load)
                        if stacked:
                            plan = self._stacked(plan, contact, h, has_load, n0)
                except _FAILURES:
                    return False  # nothing changed: the reference path meets the same and reports it
            self._last_plan = (ph, h, has_load, stacked, plan)
        p_addr, _keep, need, size = plan
        if need > self._work_len:
            self._grow(need)
        z0 = solver.z
        if z0 is self._z_out:
            z0_addr = self._z_addr  # the state the last kernel step wrote
        elif z0.dtype != np.float64 or not z0.flags.c_contiguous or z0.shape != (size,):
            return False
        else:
            z0_addr = _addr(z0)
        # the new state and the held load go to a fresh part of the slab (see _new_state)
        N = self._N
        at = self._slab_used
        if at + size + N > self._slab_len:
            at, z1_addr = self._new_state(size + N)
        else:
            z1_addr = self._slab_addr + 8 * at
        k = self._call(p_addr, z0_addr, z1_addr, self._ctx_addr, n0)
        if k < 0 or (k < n0 and stacked):
            # a parked rotor's interval with a possible event is the reference's, as its event-free
            # ones are the reference's stacked arithmetic: drops stay within round-off of it (the
            # kernel's own steps between events move its impact losses by 1.04e-10 of the energy)
            self.n_reference += 1
            solver.event_expected = True  # (a non-finite load or state, which the reference reports)
            return False
        if k < n0:
            # step k + 1 may hold an event: the k steps, then the rest of the interval with the
            # reference's single steps where an event may be, the kernel's steps between (_rest)
            return self._rest(t0, t_end, n0, h, k, at, z1_addr, size, has_load, omega)
        self._commit(at, z1_addr, size, n0, has_load)
        self._z_out = solver.z
        solver._h_last = h
        solver.t = t_end
        self.run.psi += omega * (t_end - t0)
        self.n_steps += 1
        return True

    def _commit(self, at: int, z1_addr: int, size: int, k: int, has_load: bool) -> None:
        """Make the state ds_step wrote at slab offset ``at`` (after k internal steps) the
        solver's, with the held load after it."""
        solver, slab = self.solver, self._slab
        end = at + size
        self._slab_used = end + self._N
        self._z_addr = z1_addr
        solver.z = slab[at:end]
        books = self._books
        solver.dissipated += books[0]
        solver.n_steps += k
        if has_load:
            solver.external_work += books[1]
            solver.f_held = slab[end : end + self._N]
            if solver._held_gen:
                solver._held_gen = {}

    def _rest(self, t0, t_end, n0, h, k, at, z1_addr, size, has_load, omega) -> bool:
        """The rest of an interval of n0 steps of size h [s] from t0 to t_end [s] after its first k
        steps (written by ds_step at slab offset ``at``), where step k + 1 may hold an event: the
        reference's own plan of it (NewmarkSolver.advance_through, and _finish after an event),
        whose single steps locate the events and make the switches, with the kernel's steps
        (ds_step with the interval's held load) as its event-free blocks.  False, with the state as
        before the interval, when anything fails: the reference then takes the whole interval and
        meets the same."""
        solver, run = self.solver, self.run
        cp = solver.checkpoint()
        self._commit(at, z1_addr, size, k, has_load)
        solver._h_last = h
        solver.t = t0 + k * h
        if solver.work_limit is not None:  # as advance_to bounds one call
            solver._work_end = solver._work() + solver.work_limit + solver.work_limit // 2

        def kernel_steps(hh: float, m: int) -> int:
            j = self._segment(m, hh, has_load)
            if j < 0:
                raise _Declined
            return j

        solver.block_runner = kernel_steps
        try:
            with single():
                ok = solver.advance_through([t_end], record=False)[1]
        except (*_FAILURES, _Declined):
            ok = False
        finally:
            solver._work_end = None
            solver.block_runner = None
        if not ok or solver.status_flag != RUNNING:
            solver.rollback(cp)
            self.n_reference += 1
            solver.event_expected = True
            return False
        self._z_out = None  # (the outputs of the last point: the reference's, from the state)
        solver.t = t_end
        run.psi += omega * (t_end - t0)
        self.n_steps += 1
        self.n_events += 1
        return True

    def _segment(self, m: int, h: float, has_load: bool) -> int:
        """Up to m kernel steps of size h from the solver's state with the held load it has (the
        rest of an interval, see _rest; the interval's inputs are in the context); returns the steps
        taken (-1 on a failure)."""
        solver, system = self.solver, self.system
        contact = solver.contact
        key = (system.phases[contact].key, h, has_load)
        plan = self._plans.get(key) or self._plan(contact, h, has_load)
        p_addr, _keep, need, size = plan
        if need > self._work_len:
            self._grow(need)
        z0 = solver.z
        if z0.dtype != np.float64 or not z0.flags.c_contiguous or z0.shape != (size,):
            return -1
        at, z1_addr = self._new_state(size + self._N)
        if has_load:
            self._slab[at + size : at + size + self._N] = solver.f_held
        u = self._u
        u[8] = 1.0  # the held load given (ds_step)
        try:
            j = self._call(p_addr, _addr(z0), z1_addr, self._ctx_addr, m)
        finally:
            u[8] = 0.0
        if j < 0:
            return -1
        self._commit(at, z1_addr, size, j, has_load)
        if solver._over_work_limit():
            return -1
        return j

    def _grow(self, need: int) -> None:
        """A scratch array of at least ``need`` doubles for ds_step, in the context."""
        self._work = np.zeros(max(need, 2 * self._work_len))
        self._work_len = len(self._work)
        self._ctx.work = _addr(self._work)

    def _new_state(self, size: int):
        """(offset, address) of a fresh part (size,) of the slab for the next state: views of a slab
        never handed out twice (a state array is never reused: whoever holds one keeps its values),
        so that no address has to be asked of numpy, which costs more than the step's arithmetic."""
        k = self._slab_used
        if k + size > self._slab_len:
            self._slab = np.empty(max(4096 * size, 1))
            self._slab_addr, self._slab_len = _addr(self._slab), len(self._slab)
            self._slab_used = k = 0
        return k, self._slab_addr + 8 * k

    @property
    def current(self) -> bool:
        """The solver is still at the point of the kernel's last step (its outputs are its)."""
        return self.solver.z is self._z_out

    def outputs(self) -> dict:
        """The outputs of the last step the kernel took (ImpactSystem.outputs' names)."""
        o = self._out
        got = {key: o[i] for key, i in RECORD.items() if key != "strain"}
        got["strain"] = o[NOUT : len(o)]
        return got


# ---------------------------------------------------------------------------------- event location
class _Switch(ctypes.Structure):
    """ds_switch's operands (step.c): one per system and pair of statuses."""

    _fields_ = (
        [(k, ctypes.c_int) for k in ("N", "ns", "nd", "transfer", "keeps_state", "guard", "has_stop_s", "has_stop_d")]
        + [(k, ctypes.c_int) for k in ("Ts_f", "Ts_ld", "Td_f", "Td_ld", "P_f", "P_ld")]
        + [(k, _D) for k in ("Ts", "os", "Td", "od", "P", "p0", "M", "Kh", "KG", "e_beta", "Fg")]
        + [(k, ctypes.c_double) for k in ("K_beta", "stop_s", "stop_d")]
    )


#: ds_switch's fields that are values or addresses, not the kind of its operands (Locator.switch)
_SWITCH_VALUES = {"Ts", "os", "Td", "od", "P", "p0", "M", "Kh", "KG", "e_beta", "Fg", "K_beta", "stop_s", "stop_d"}


class _LocPhase(ctypes.Structure):
    _fields_ = (
        [("n", ctypes.c_int), ("n_ev", ctypes.c_int), ("diagonal", ctypes.c_int), ("omega_max", ctypes.c_double)]
        + [(k, _D) for k in ("M", "C", "K", "c_diag", "k_diag", "f", "E", "eoff", "falling", "inside", "loaded")]
        + [(k, ctypes.c_int) for k in ("einsum_order", "M_f", "C_f", "K_f")]
        + [(k, ctypes.c_void_p) for k in ("brentq", "getrf", "getrs", "ddot", "dgemv")]
    )


#: the C signatures step.c calls them with (Cython's names for the types spelled out)
_SIGNATURES = {
    ("scipy.optimize.cython_optimize._zeros", "brentq"): "double (callback_type, double, double, void *, double, "
    "double, int, zeros_full_output *)",
    ("scipy.linalg.cython_lapack", "dgetrf"): "void (int *, int *, d *, int *, int *, int *)",
    ("scipy.linalg.cython_lapack", "dgetrs"): "void (char *, int *, int *, d *, int *, int *, d *, int *, int *)",
    ("scipy.linalg.cython_blas", "ddot"): "d (int *, d *, int *, d *, int *)",
    ("scipy.linalg.cython_blas", "dgemv"): "void (char *, int *, int *, d *, d *, int *, d *, int *, d *, d *, int *)",
}


def _unmangle(match) -> str:
    """A Cython type name without its module: __pyx_t_<len><part>_..._<name> -> <name>."""
    s, i = match.group(0)[len("__pyx_t_") :], 0
    while i < len(s) and s[i].isdigit():
        j = i
        while s[j].isdigit():
            j += 1
        i = j + int(s[i:j]) + 1  # the part, then "_"
    return s[i:]


def _scipy_function(module: str, name: str) -> int:
    """The address of scipy's C-level ``name`` (exported to Cython in ``module.__pyx_capi__``);
    OSError when it is missing or its signature is not the one step.c calls."""
    import importlib
    import re

    try:
        capsule = importlib.import_module(module).__pyx_capi__[name]
    except (ImportError, AttributeError, KeyError) as exc:
        raise OSError(f"scipy does not export {module}.{name} to C ({exc!r})") from None
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_ptr = ctypes.pythonapi.PyCapsule_GetPointer
    get_ptr.restype, get_ptr.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    cname = get_name(capsule)
    plain = re.sub(r"__pyx_t_\w+", _unmangle, cname.decode())
    want = _SIGNATURES[(module, name)]
    if plain != want:
        raise OSError(f"{module}.{name} has the signature {plain!r}, not {want!r}")
    return get_ptr(capsule, cname)


#: :meth:`Locator.first_event` declined the step (the reference locates the event)
DECLINED = object()


class Locator:
    """The compiled :meth:`~droopstop.solvers.newmark.NewmarkSolver._first_event` (ds_first_event):
    the earliest event of one Newmark step, located by scipy's own brentq on the direct sub-step
    map, with the reference's rules (droopstop.events).  Stateless: one per process."""

    def __init__(self, lib):
        self._call = lib.ds_first_event
        self._block = lib.ds_block
        self._blocks = lib.ds_blocks
        self._operator = lib.ds_operator
        self._fns = [_scipy_function(m, n) for m, n in _SIGNATURES]
        self._fns_only = _LocPhase()  # (ds_operator reads only the functions of a phase)
        self._fns_only.brentq, self._fns_only.getrf, self._fns_only.getrs = self._fns[:3]
        self._fns_only.ddot, self._fns_only.dgemv = self._fns[3:]
        self._fns_addr = ctypes.addressof(self._fns_only)
        self.numpy_bits = self._reproduces_numpy(lib)
        self.einsum_order = self._sums_as_einsum(lib)
        self.numpy_sums = _numpy_sums(lib)
        self._fns_only.einsum_order = int(self.einsum_order)
        self._switch = lib.ds_switch
        self._single = lib.ds_single
        self._switch_verified = set()  # kinds of ds_switch operands found to be the reference's
        self._phases = {}  # id(phase) -> (struct address, (struct, arrays, phase))
        self._loc_templates = {}  # (status, ..., events' kinds) -> a coupled phase's struct, see _phase

    def _reproduces_numpy(self, lib) -> bool:
        """Whether scipy's ddot and dgemv reproduce numpy's "@" here, bit for bit, on fixed vectors of
        1 to 40 terms and matrices of up to 64 x 49 stored by rows and by columns (they do wherever
        this was measured: the same OpenBLAS kernels).  When they do not, the located events and the
        blocks agree with the reference to round-off only (logged once; the tests then check that)."""
        rng = np.random.default_rng(15)
        pairs = [(rng.standard_normal(k), rng.standard_normal(k)) for k in range(1, 41) for _ in range(4)]
        at = self._fns_addr
        same = all(lib.ds_dot(at, _addr(a), _addr(b), len(a)) == float(a @ b) for a, b in pairs)
        # and gemv, for matrices stored by rows and by columns, at both 16-byte alignments of x
        for rows, cols in ((1, 1), (1, 3), (1, 8), (2, 1), (3, 4), (4, 4), (7, 7), (12, 4), (21, 7), (26, 12),
                           (64, 24), (49, 49)):  # fmt: skip
            if not same:
                break
            for fortran in (0, 1):
                A = rng.standard_normal((rows, cols))
                A = np.asfortranarray(A) if fortran else A
                buf = rng.standard_normal(cols + 1)
                for x in (buf[:cols], buf[1:]):
                    y = np.empty(rows)
                    lda = rows if fortran else cols
                    lib.ds_gemv(at, _addr(A), fortran, rows, cols, lda, _addr(x), _addr(y))
                    same = same and np.array_equal(y, A @ x)
        if not same:
            LOG.info("scipy's BLAS does not reproduce numpy's here: events located to round-off, not bit for bit")
        return same

    @staticmethod
    def _sums_as_einsum(lib) -> bool:
        """Whether step.c's quad_form sums v . C v as numpy.einsum("ki,ij,kj->k") does here, on fixed
        draws of 3 to 24 coordinates and 1 to 64 rows (the reference's damping loss of a block in a
        coupled phase, NewmarkSolver._scan).  When not, such blocks take the reference path."""
        rng = np.random.default_rng(15)
        for n in (3, 4, 5, 7, 8, 9, 12, 13, 24):
            for m in (1, 2, 3, 5, 26, 64):
                v, C = rng.standard_normal((m, n)), rng.standard_normal((n, n))
                out = np.empty(m)
                lib.ds_quad_forms(_addr(v), _addr(C), m, n, _addr(out))
                if not np.array_equal(out, np.einsum("ki,ij,kj->k", v, C, v)):
                    LOG.info("numpy's einsum sums in another order here: coupled blocks take the reference path")
                    return False
        return True

    @staticmethod
    def _sums_as_numpy(lib) -> bool:
        """Whether step.c's numpy_sum gives ndarray.sum's value for 1 to 128 terms here (numpy's
        pairwise summation; the reference's books of a block).  When not, the runs of blocks take
        the reference path (blocks one by one)."""
        rng = np.random.default_rng(15)
        draws = [rng.standard_normal(k) * 10.0 ** rng.uniform(-3, 3, k) for k in range(1, 129)]
        for a in draws + [np.full(k, -0.0) for k in (1, 7, 8, 9)]:  # (and the sign of a zero sum)
            if np.float64(lib.ds_numpy_sum(_addr(a), len(a))).tobytes() != a.sum().tobytes():
                LOG.info("numpy sums in another order here: runs of blocks take the reference path")
                return False
        return True

    def _phase(self, ph):
        got = self._phases.get(id(ph))
        if got is not None and got[1][2] is ph:
            return got[0]
        if ph.diagonal and ph.omega is None:
            return None  # (no such phase is built; the reference would not know its stiffness either)
        n = ph.n
        # what a rotor-speed level changes: the load, the events' offsets and rows (the reference's
        # own arrays for the products: their addresses' alignment can decide a BLAS kernel's order
        # of summation, step.c's dot1)
        arrays = {"f": ph.f, "eoff": [ev.off for ev in ph.events] or [0.0]}
        if ph.diagonal:
            arrays["k_diag"] = ph.omega * ph.omega  # as NewmarkSolver._direct
        buf, fields = _pack(arrays)
        own = [_c(ev.row) for ev in ph.events] or [np.zeros(n)]
        rows = (ctypes.c_void_p * len(own))(*(_ptr(a) for a in own))
        fields["E"] = ctypes.addressof(rows)
        kinds = tuple((ev.falling, ev.inside, ev.load_row is not None) for ev in ph.events)
        tkey = (ph.status, ph.diagonal, id(ph.M), id(ph.C), kinds)
        template = None if ph.diagonal else self._loc_templates.get(tkey)
        if template is not None and template[1][0] is ph.M and template[1][1] is ph.C:
            # a coupled phase of another rotor-speed level: the status's struct with this level's
            # stiffness, load and events' rows and offsets
            K, K_f = _stored(ph.K)
            st = _LocPhase.from_buffer_copy(template[0])
            st.f, st.eoff, st.E, st.K, st.K_f = fields["f"], fields["eoff"], fields["E"], _ptr(K), K_f
            return self._keep_phase(ph, st, (buf, template[1], own, rows, K))
        mats, orders = [], {}
        if ph.diagonal:
            mats.append(_c(ph.c_diag))
            fields["c_diag"] = _ptr(mats[-1])
        else:
            for name in ("M", "C", "K"):
                a, fortran = _stored(getattr(ph, name))
                mats.append(a)
                fields[name], orders[f"{name}_f"] = _ptr(a), fortran
        ints = {
            "falling": _c([int(ev.falling) for ev in ph.events] or [0], np.intc),
            "inside": _c([int(ev.inside) for ev in ph.events] or [0], np.intc),
            "loaded": _c([int(ev.load_row is not None) for ev in ph.events] or [0], np.intc),
        }
        fields.update({k: _ptr(a) for k, a in ints.items()})
        omega_max = float(ph.omega.max()) if ph.diagonal else -1.0
        st = _LocPhase(n=n, n_ev=len(ph.events), diagonal=int(ph.diagonal), omega_max=omega_max)
        st.einsum_order = int(self.einsum_order)
        for name, value in orders.items():
            setattr(st, name, value)
        for name, value in fields.items():
            setattr(st, name, value)
        st.brentq, st.getrf, st.getrs, st.ddot, st.dgemv = self._fns
        if not ph.diagonal:
            if len(self._loc_templates) > 16:
                self._loc_templates.pop(next(iter(self._loc_templates)))
            self._loc_templates[tkey] = (_LocPhase.from_buffer_copy(st), (ph.M, ph.C, ints, mats[:2]))
        return self._keep_phase(ph, st, (buf, ints, own, rows, mats))

    def _keep_phase(self, ph, st, arrays) -> int:
        """Keep ``st`` (the _LocPhase of ``ph``) and the arrays it points to; its address."""
        if len(self._phases) > 64:
            self._phases.pop(next(iter(self._phases)))
        self._phases[id(ph)] = (ctypes.addressof(st), (st, arrays, ph))
        return self._phases[id(ph)][0]

    def operator(self, ph, h: float):
        """NewmarkSolver._build_operator's (A, B, c) of a coupled phase ``ph`` and step ``h`` [s],
        computed in C (ds_operator: the same LAPACK calls and numpy's gemv on the phase's own
        arrays, so bit for bit the reference's), or None: a diagonal phase, scipy's BLAS not
        reproducing numpy's here (numpy_bits), or a singular Keff (the reference then meets it)."""
        if ph.diagonal or not self.numpy_bits:
            return None
        n, f = ph.n, ph.f
        if not _rows(f) or f.shape != (n,):
            return None
        mats = []
        for a in (ph.M, ph.C, ph.K):  # (read element by element: any layout, flagged)
            if a.dtype != np.float64 or a.shape != (n, n):
                return None
            a, fortran = _stored(a)
            mats += [_addr(a), fortran]
        A, B, c = np.empty((3 * n, 3 * n)), np.empty((3 * n, n), order="F"), np.empty(3 * n)
        work, ipiv = np.empty(5 * n * n + 8), np.empty(max(1, n), np.intc)
        args = (_addr(f), _addr(A), _addr(B), _addr(c), _addr(work), _addr(ipiv))
        if self._operator(self._fns_addr, n, *mats, h, *args) != 0:
            return None
        return A, B, c

    def switch(self, system, src: int, dst: int, x, v):
        """ImpactSystem.switch (x2, v2, hinge rate, E before, E after) of ``system`` from status
        ``src`` to ``dst`` at coordinates x, v, compiled (ds_switch: the reference's arithmetic in its
        order, with numpy's BLAS), or None where it does not serve: a transfer other than the
        swap_on family's projection or none, matrices stored otherwise, scipy's BLAS not numpy's.
        The first switch of each kind of operands in this process (their sizes, layouts and 16-byte
        alignments: what the products' order can depend on, not their values) is the reference's,
        and the compiled one's numbers must equal it bit for bit, or that pair of statuses of this
        system stays the reference's (logged once)."""
        if not (self.numpy_bits and self.einsum_order):
            return None
        key = ("compiled_switch", src, dst)
        cache = system.method_cache
        entry, made = self.switch_entry(system, src, dst)
        if entry is False:
            return None
        if not made:
            return self._switched(entry, system, x, v)
        if entry is not None and entry[3] in self._switch_verified:
            got = self._switched(entry, system, x, v)
            if got is not None:
                return got
        ref = system.switch_reference(src, dst, x, v)
        if entry is None:
            cache[key] = False
            return ref
        got = self._switched(entry, system, x, v)
        same = got is not None and all(
            np.array_equal(np.asarray(p).view(np.int64), np.asarray(q).view(np.int64)) for p, q in zip(got, ref)
        )
        if not same:
            LOG.info("the compiled switch %s -> %s is not the reference's here, bit for bit: the reference's", src, dst)
            cache[key] = False
            return ref
        cache[key] = entry
        self._switch_verified.add(entry[3])
        return ref

    def switch_entry(self, system, src: int, dst: int):
        """(entry, made) of the compiled switch ``src`` -> ``dst`` of ``system`` for its phases now:
        the system's cached entry (made False: its kind was verified when it was cached), else
        ds_switch's operands made now (made True; cached here where their kind is verified in this
        process, else for :meth:`switch` to verify), None where they do not serve, False where the
        pair stays the reference's.  (None, True) where scipy's BLAS or einsum's order is not
        numpy's."""
        if not (self.numpy_bits and self.einsum_order):
            return None, True
        key = ("compiled_switch", src, dst)
        cache = system.method_cache
        entry = cache.get(key)
        if entry is False:
            return False, False
        a, b = system.phases[src], system.phases[dst]
        if entry is not None:
            refs = entry[1]  # (the phases' coordinates it was made for: the same arrays at every speed)
            if refs[0] is a.T and refs[1] is b.T and refs[2] is a.o and refs[3] is b.o:
                return entry, False
        entry = self._switch_operands(system, src, dst, a, b)
        if entry is not None and entry[3] in self._switch_verified:
            cache[key] = entry
        return entry, True

    def _switch_operands(self, system, src, dst, a, b):
        """(struct address, (the phases' T and o, for the cache's check), (struct, arrays kept), the
        operands' kind: sizes, flags, layouts, alignments) of ds_switch for ``src`` -> ``dst``, or
        None where it does not serve."""
        from ..methods import Method, SwapOn

        scheme, model = system.scheme, system.model
        transfer = type(scheme).transfer
        if transfer is SwapOn.transfer:
            op = system.method_cache.get(("transfer", src, dst))
            if op is None:  # (the projection is made at the first transfer: make it)
                zero = np.zeros(a.n)
                scheme.transfer(system, src, dst, zero, zero)
                op = system.method_cache.get(("transfer", src, dst))
                if op is None:
                    return None
            P, p0 = op
        elif transfer is Method.transfer:
            P = p0 = None
        else:
            return None
        N = model.n_dof
        mats = (model.M, model.K_h, model.K_G)
        vecs = (model.e_beta, model.F_g, a.o, b.o) + (() if p0 is None else (p0,))
        if not all(_rows(m) and m.shape == (N, N) for m in mats) or not all(_rows(u) and u.ndim == 1 for u in vecs):
            return None  # (einsum's order and the dot products' alignment: the reference's own arrays)
        layouts = []
        for A in (a.T, b.T) + (() if P is None else (P,)):
            if A.dtype != np.float64 or A.ndim != 2:
                return None
            if A.flags.c_contiguous:
                layouts.append((0, A.shape[1]))
            elif A.flags.f_contiguous:
                layouts.append((1, A.shape[0]))
            else:
                return None
        if a.T.shape[0] != N or b.T.shape[0] != N:
            return None
        st = _Switch(N=N, ns=a.T.shape[1], nd=b.T.shape[1], transfer=int(P is not None))
        st.keeps_state, st.guard = int(bool(scheme.keeps_state(src, dst))), int(bool(scheme.energy_guard))
        (st.Ts_f, st.Ts_ld), (st.Td_f, st.Td_ld) = layouts[:2]
        if P is not None:
            (st.P_f, st.P_ld), st.P, st.p0 = layouts[2], _addr(P), _addr(p0)
        st.Ts, st.os, st.Td, st.od = _addr(a.T), _addr(a.o), _addr(b.T), _addr(b.o)
        st.M, st.Kh, st.KG = (_addr(m) for m in mats)
        st.e_beta, st.Fg = _addr(model.e_beta), _addr(model.F_g)
        st.K_beta = model.K_beta
        for side, status in (("s", src), ("d", dst)):
            stop = system._stop_angle(status)
            setattr(st, f"has_stop_{side}", int(stop is not None))
            setattr(st, f"stop_{side}", 0.0 if stop is None else stop)
        arrays = (a.T, b.T, a.o, b.o, P, p0, *mats, model.e_beta, model.F_g)
        kind = tuple(getattr(st, name) for name, _ in _Switch._fields_ if name not in _SWITCH_VALUES)
        kind += tuple(None if u is None else _addr(u) % 16 for u in arrays)
        return ctypes.addressof(st), (a.T, b.T, a.o, b.o), (st, arrays, 4 * N + 2 * b.T.shape[1] + 8), kind

    def _switched(self, entry, system, x, v):
        """ds_switch of one cached entry (see :meth:`switch`): the reference's tuple, or None."""
        addr, _, (st, _arrays, need) = entry[:3]
        if not (_rows(x) and _rows(v)) or len(x) != st.ns or len(v) != st.ns:
            return None
        x2, v2, res, work = np.empty(st.nd), np.empty(st.nd), np.empty(4), np.empty(need)
        omega = float(system.config.omega)
        if self._switch(self._fns_addr, addr, _addr(x), _addr(v), omega, _addr(x2), _addr(v2), _addr(res), _addr(work)):
            return None
        rate, e_before, e_after, scaled = res.tolist()
        if not st.transfer:  # (the reference's transfer hands back the arrays themselves)
            x2 = x
            if not scaled:
                v2 = v
        return x2, v2, rate, e_before, e_after

    def single(self, solver, ph, z0, h: float, cache: bool):
        """NewmarkSolver._step_impl's arithmetic for a step of size h [s] from z0 (3n,) in phase
        ``ph`` (ds_single: the trial step with the solver's operator, the first event as
        :meth:`first_event` locates it, the books of the state kept), without external loads:
        (event index or -1, or -3 for a trial state not finite; the state kept (3n,); its step,
        dissipation and held load's work), or None where it does not serve (the reference takes
        the step)."""
        addr = self._phase(ph)
        if addr is None or not self.numpy_bits or not _rows(z0) or z0.shape != (3 * ph.n,):
            return None
        if cache or (ph.key, h) in solver._ops:
            A, B, c = solver._operator(solver.contact, h, cache)
            if not (_rows(A) and _rows(c)):
                return None
            B_f = not _rows(B)
            if B_f and not (B.flags.f_contiguous and B.dtype == np.float64):
                return None  # (numpy's product of another layout: the reference's)
        else:
            A = B = c = None  # a one-off step: NewmarkSolver._direct's formula (sub_step)
            B_f = False
        C = ph.C
        C_f = not _rows(C)
        if C_f and not (C.flags.f_contiguous and C.dtype == np.float64):
            return None
        g = solver._held(ph)
        if g is not None and not _rows(g):
            return None
        n = ph.n
        lo = _event_loads(solver, ph)
        z, res = np.empty(3 * n), np.empty(3)
        work, ipiv = np.empty(21 * n + n * n + 32), np.empty(n + 1, np.intc)
        a_ipiv = _addr(ipiv)
        with single():  # getrf/getrs: small matrices (droopstop.threads)
            k = self._single(
                addr, _ptr(A), 0, _ptr(B), int(B_f), _ptr(c), _addr(C), int(C_f), _ptr(g), _addr(z0), h,
                _addr(lo), _addr(z), _addr(res), _addr(work), a_ipiv, a_ipiv + 4 * n,
            )  # fmt: skip
        if k == -2:
            return None  # (the reference takes the step, and counts its own factorisations)
        solver.n_factorizations += int(ipiv[n])
        return k, z, res

    def first_event(self, solver, ph, z0, z1, h: float):
        """(event, h*, z*, None), None (no event in the step) or DECLINED, for the step of size h
        [s] from z0 to z1 ((3n,) each) of ``solver`` in phase ``ph`` (no external loads)."""
        addr = self._phase(ph)
        if addr is None or z1.dtype != np.float64 or not (z0.flags.c_contiguous and z1.flags.c_contiguous):
            return DECLINED
        n = ph.n
        g = solver._held(ph)
        if g is not None and (g.dtype != np.float64 or not g.flags.c_contiguous):
            g = _c(g)
        lo = _event_loads(solver, ph)
        # everything the call writes is this call's own (ctypes releases the GIL: another thread's
        # location may run meanwhile): z* (3n), h*, then the sub-step's work (8n + n^2 + 12); the
        # pivots (n), then the count of sub-step solves
        work = np.empty(11 * n + n * n + 15)
        ipiv = np.empty(n + 1, np.intc)
        a_work, a_ipiv = _addr(work), _addr(ipiv)
        a_h, a_counts = a_work + 8 * 3 * n, a_ipiv + 4 * n
        with single():  # getrf/getrs: small matrices (droopstop.threads)
            k = self._call(
                addr, _addr(z0), _addr(z1), h, _ptr(g), _addr(lo),
                a_work, a_h, a_work + 8 * (3 * n + 3), a_ipiv, a_counts,
            )  # fmt: skip
        solver.n_factorizations += int(ipiv[n])
        if k == -2:
            return DECLINED
        if k < 0:
            return None
        return ph.events[k], float(work[3 * n]), work[: 3 * n], None

    def _block_operands(self, solver, ph, P, S, Q, B, g):
        """(phase struct, whether B is stored by columns, z0) for ds_block/ds_blocks, or None where
        they cannot take these operands (a layout step.c does not read)."""
        addr = self._phase(ph)
        z0 = solver.z
        if addr is None or not all(_rows(a) for a in (P, S, Q, g, z0) if a is not None):
            return None
        b_f = B is not None and not _rows(B)
        if b_f and not (B.flags.f_contiguous and B.dtype == np.float64):
            return None
        return addr, b_f, z0

    @staticmethod
    def _buffers(solver, ph, key, make):
        """The solver's own reusable arrays ``make()`` for ``key`` (the callers copy out of them before
        the next call; a solver steps in one thread at a time), with the events' loads load_row . F
        written into the last of them: (arrays, their addresses)."""
        bufs = solver.__dict__.setdefault("_block_buffers", {})
        got = bufs.get(key)
        if got is None:
            arrays = (*make(), np.empty(max(8, len(ph.events))))
            got = bufs[key] = (arrays, [_addr(a) for a in arrays])
        arrays, addrs = got
        lo = arrays[-1]
        if len(ph.events) > len(lo):
            arrays = (*arrays[:-1], np.empty(len(ph.events)))
            got = bufs[key] = (arrays, [*addrs[:-1], _addr(arrays[-1])])
            lo = arrays[-1]
        for e, ev in enumerate(ph.events):
            lo[e] = solver._event_load(ev, solver.t)
        return got

    def block(self, solver, ph, h: float, m: int, P, S, Q, B, g):
        """NewmarkSolver._scan of up to m steps (its arithmetic, compiled: ds_block): (Z (m, 3n), j, the
        damping loss of steps 1..j (j,)), or None (the reference scans) where ds_block declines."""
        got = self._block_operands(solver, ph, P, S, Q, B, g)
        if got is None:
            return None
        addr, b_f, z0 = got
        n = ph.n
        arrays, (a_Z, a_sd, a_work, a_lo) = self._buffers(
            solver, ph, (m, n), lambda: (np.empty((m, 3 * n)), np.empty(m), np.empty(4 * m * n + 3 * n + 2 * m + 16))
        )
        Z, sd = arrays[:2]
        j = self._block(
            addr, h, m, _addr(P), _addr(S), _ptr(Q), _ptr(B), int(b_f), _ptr(g), _addr(z0),
            a_lo, a_Z, a_sd, a_work,
        )  # fmt: skip
        return None if j < 0 else (Z, j, sd[:j])

    def blocks(self, solver, ph, h: float, k: int, total: int, block: int, marks, P, S, Q, B, g):
        """NewmarkSolver.advance_through's run of event-free blocks from step k of ``total`` (ds_blocks:
        the reference's _block one after another, compiled): (steps taken, snapshots as rows of x,
        v, dissipated, external work), the solver's state, books and step count updated; None (the
        reference runs its blocks) where ds_blocks declines.  ``marks``: the run's output steps
        after k (ascending ints)."""
        if not self.numpy_sums or block > 128:
            return None
        got = self._block_operands(solver, ph, P, S, Q, B, g)
        if got is None:
            return None
        addr, b_f, z0 = got
        n = ph.n
        arrays, (a_Z, a_sd, a_work, a_z, a_books, a_lo) = self._buffers(
            solver, ph, ("run", block, n),
            lambda: (np.empty((block, 3 * n)), np.empty(block), np.empty(4 * block * n + 4 * n + 2 * block + 32),
                     np.empty(3 * n), np.empty(2)),
        )  # fmt: skip
        z, books = arrays[3:5]
        z[:] = z0
        books[0], books[1] = solver.dissipated, solver.external_work
        marks = np.asarray(marks, np.intc)
        snaps = np.empty((max(1, len(marks)), 2 * n + 2))
        n_snaps = ctypes.c_int(0)
        done = self._blocks(
            addr, h, k, total, block, _addr(P), _addr(S), _ptr(Q), _ptr(B), int(b_f), _ptr(g), a_z, a_lo,
            _addr(marks) if len(marks) else None, len(marks), a_books, _addr(snaps), ctypes.addressof(n_snaps),
            a_Z, a_sd, a_work,
        )  # fmt: skip
        if done < 0:
            return None
        solver.dissipated, solver.external_work = float(books[0]), float(books[1])
        if done:
            solver.z = z.copy()
            solver.n_steps += done
        return done, snaps[: n_snaps.value]


def _event_loads(solver, ph) -> np.ndarray:
    """The loads load_row . F of the events of phase ``ph`` now (n_ev,; one 0 without events): the
    part of each event's gap the held load makes (NewmarkSolver._event_load)."""
    return np.array([solver._event_load(ev, solver.t) for ev in ph.events] or [0.0])


def _rows(a) -> bool:
    """A float64 array stored by rows (the layout step.c reads)."""
    return a.dtype == np.float64 and a.flags.c_contiguous


def _stored(a) -> tuple:
    """(the matrix as step.c reads it, 1 if that is by columns else 0): a float64 matrix stored by
    columns as it is (its own array), any other as a float64 array stored by rows (itself when it
    is one)."""
    fortran = a.dtype == np.float64 and a.flags.f_contiguous and not a.flags.c_contiguous
    return (a, 1) if fortran else (_c(a), 0)


def _numpy_sums(lib) -> bool:
    """:meth:`Locator._sums_as_numpy` of the loaded kernel, checked once per process (the Locator
    and the ExactScan both ask)."""
    got = _STATE.get("numpy_sums")
    if got is None:
        got = _STATE["numpy_sums"] = Locator._sums_as_numpy(lib)
    return got


def locator():
    """The process's :class:`Locator`, or None (the reference locates events): None with
    ``DROOPSTOP_KERNEL=reference``, without the compiled kernel, or when scipy does not export
    brentq, getrf and getrs to C (one logged warning)."""
    if _STATE["loc_tried"]:
        return _STATE["loc"]
    lib = load()
    _STATE["loc_tried"] = True
    if lib is not None:
        try:
            _STATE["loc"] = Locator(lib)
        except OSError as exc:
            LOG.warning("the compiled event location is not available (%s); the numpy reference locates events", exc)
    return _STATE["loc"]


class _XScan(ctypes.Structure):
    _fields_ = (
        [(k, ctypes.c_int) for k in ("nt", "m", "falling")]
        + [(k, _D) for k in ("lre", "lim", "are", "aim", "bre", "bim", "amag", "bmag")]
        + [("pg", ctypes.c_double * 4), ("pd", ctypes.c_double * 3)]
        + [("ag", ctypes.c_double * 4), ("ad", ctypes.c_double * 3)]
    )


class ExactScan:
    """The exact method compiled: its event-search windows (ds_exact_scan, :meth:`scan`: the
    reference's decisions for a window of samples, ExactModalSolver._scan's crossed and suspicious
    intervals in order, each certified against the reference's last bits, or None where one is
    not: the solver then scans that window with the reference), and its rows and energy books
    (ds_modal_rows, :meth:`rows`: the reference's arithmetic to the bit).  Stateless
    apart from its counters and the last terms' packing: one per process, used by every thread."""

    def __init__(self, lib):
        self._call = lib.ds_exact_scan
        self._rows = lib.ds_modal_rows
        #: the kernel's numpy_sum is ndarray.sum here (the batch's books; else the reference's batch)
        self.numpy_sums = _numpy_sums(lib)
        self._last_terms = None  # (terms, what _packed made of them)
        self.windows = 0  #: windows scanned here
        self.uncertain = 0  #: of them, windows left to the reference (a decision not certain)

    def prepare(self, terms, row, off: float, l0: float, l1: float, falling: bool, m: int):
        """The event's gap in the form step.c reads, from ModalSolution.terms ``terms``, the event's
        row (m,) and offset, and the load's part of the gap l0 + l1 s: an opaque handle."""
        lam, amp, amp_d, mode, P, Pd = terms
        packed = self._packed(terms)
        nt = len(lam)
        r = row[mode]
        buf = np.empty((8, nt))  # lambda (re, im), a and b (re, im), the bounds of |a| and |b|
        buf[:2] = packed[0]
        np.multiply(packed[1], r, out=buf[2:6])
        np.multiply(packed[2], np.abs(r), out=buf[6:])
        at, step = _addr(buf), 8 * nt
        x = _XScan(nt, m, int(bool(falling)), *((at + k * step) if nt else None for k in range(8)))
        pg, ag = (packed[3] @ row).tolist(), (packed[4] @ np.abs(row)).tolist()
        pg[0] += off + l0
        pg[1] += l1
        pg[4] += l1
        ag[0] += abs(off) + abs(l0)
        ag[1] += abs(l1)
        ag[4] += abs(l1)
        x.pg[:], x.pd[:], x.ag[:], x.ad[:] = pg[:4], pg[4:], ag[:4], ag[4:]
        return x, buf

    def _packed(self, terms):
        """The event-independent part of :meth:`prepare` for ``terms``: lambda (2, nt), the
        amplitudes (4, nt), their bounds' factors (2, nt), the polynomials (7, m) and their
        absolute values (the last solution's, kept: its events ask in turn)."""
        got = self._last_terms
        if got is not None and got[0] is terms:
            return got[1]
        lam, amp, amp_d, mode, P, Pd = terms
        size = np.abs(amp.real) + np.abs(amp.imag)
        packed = (
            np.array([lam.real, lam.imag]),
            np.array([amp.real, amp.imag, amp_d.real, amp_d.imag]),
            np.array([size, np.abs(amp_d.real) + np.abs(amp_d.imag) + np.abs(lam) * size]),
            np.vstack([P, Pd]),
            np.abs(np.vstack([P, Pd])),
        )
        self._last_terms = (terms, packed)
        return packed

    def batch(self, ops, en, m: int):
        """A segment's handle for :meth:`rows`, from ModalSolution.batch_operands ``ops`` and the
        energy books' constants ``en`` (4, m): f0, f1, fe0 (the external load's f0), omega^2."""
        keep = [_c(en)]
        if ops[0] == "simple":
            sp = _c(ops[1])
            keep.append(sp)
            x = _Modal(m, 1, int(ops[2]), 0, 0, 0, None, None, None, None, None, None, _addr(sp), _addr(keep[0]))
        else:
            und, over, rf = ops[1:]
            parts = []
            for rows in (und, over, rf):
                idx, coef = _c(rows[:, 0], np.intc), _c(rows[:, 1:])
                parts += [idx, coef]
            keep += parts
            ptr = [_ptr(a) if a.size else None for a in parts]
            x = _Modal(m, 0, 0, len(und), len(over), len(rf), ptr[0], ptr[2], ptr[4], ptr[1], ptr[3], ptr[5])
            x.en = _addr(keep[0])
        return x, keep

    def rows(self, handle, sol, s):
        """(Q, V (k, m), D, W (k,)): the rows of q and q' at the times ``s`` (k,) [s] of the segment
        of ``sol`` (a ModalSolution), s[0] = 0 its start, and the books' sums over [0, s_i]
        (D[0] = W[0] = 0): the arithmetic of ``sol(s, integral=True)``, _energy_terms and numpy's
        row sums, to the bit (ds_modal_rows, numpy's values of exp, cos and sin from
        sol.batch_values)."""
        k, m = len(s), handle[0].m
        vals = sol.batch_values(s)
        Q, V, D, W = np.empty((k, m)), np.empty((k, m)), np.empty(k), np.empty(k)
        args = [_ptr(a) for a in vals]
        if self._rows(ctypes.addressof(handle[0]), k, _addr(s), *args, _addr(Q), _addr(V), _addr(D), _addr(W)):
            raise ValueError(f"{m} modes: the compiled batch takes at most 128")
        return Q, V, D, W

    def scan(self, handle, s, d: float, g_start: float, g4: float):
        """(candidates, ga) for the window's samples ``s`` (the reference's array) with spacing ``d``
        [s]: the candidate intervals as 2 i + 1 (crossed, the last) or 2 i (suspicious), and the gap
        at the crossed interval's start; or None (not certain: the reference's window)."""
        ns = len(s)
        # (the candidates and ga in buffers of this call: ctypes releases the GIL, and solvers in
        # other threads scan at the same time)
        cand, ga = np.empty(ns, dtype=np.intc), ctypes.c_double()
        self.windows += 1
        n = self._call(ctypes.addressof(handle[0]), _addr(s), ns, d, g_start, g4, _addr(cand), ctypes.addressof(ga))
        if n < 0:
            self.uncertain += 1
            return None
        return cand[:n].tolist(), ga.value


class _Modal(ctypes.Structure):
    _fields_ = [(k, ctypes.c_int) for k in ("m", "simple", "cubic", "nu", "no", "nr")] + [
        (k, _D) for k in ("iu", "io", "ir", "uc", "oc", "rc", "sp", "en")
    ]


def exact_scan():
    """The process's :class:`ExactScan`, or None (the reference scans: ``DROOPSTOP_KERNEL=reference``
    or no compiled kernel)."""
    got = _STATE.get("xscan")
    if got is None:
        lib = load()
        if lib is None:
            return None
        got = _STATE["xscan"] = ExactScan(lib)
    return got
