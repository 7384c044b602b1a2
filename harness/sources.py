"""Rotor-speed and airwake sources of the scenario harness (SI units: rad/s, m, s, m/s).

Rotor speed Omega(t) (:class:`RpmSource`): constant, linear ramp, table (inline or CSV, linear
between points, held outside), the H-46 engagement shape, and its time reverse (a disengagement)::

    h46_engage:  Omega(t) / NR = f_15 (t / 15 s)^p,   f_15 = 0.28,  p = ln(0.10 / 0.28) / ln(10 / 15) = 2.54

The H-46 shape is RECONSTRUCTED from the thesis's description of Fig. 1-4 (the measured engagement of
Ref. 15: "under 10 %NR for approximately 10 seconds", the axis ending at 30 %NR at 15 s); the
figure's data are not available, so the power law is fitted to exactly those two statements
(10 %NR at 10 s, 28 %NR at 15 s).

Wind over the deck: speed V [m/s] from the relative wind azimuth chi (0 = from the bow, 90 deg =
from starboard).  In the hub frame (x aft, y to starboard, z up; psi measured from x towards y, the
rotor turning counter-clockwise seen from above) the air moves along d = (cos chi, -sin chi)::

    wind.u = V cos chi,   wind.v = -V sin chi

Airwake (:class:`Airwake`): the vertical velocity V_z (up > 0) at a station at radius r and blade
azimuth psi, position p = hub + r (cos psi, sin psi), as a sum of terms, each a ratio of V::

    uniform:        V_z = k V
    gradient:       V_z = k V (p . d) / R            (linear along the wind: + downwind of the hub)
    half_disk:      V_z = k V  where (p - hub) . d < 0 (the windward half), else 0
    gust:           V_z = k V (1 - cos(2 pi (t - t0) / T)) / 2   for t0 <= t <= t0 + T (1-cosine)
    table:          V_z = k V g(r, psi) or k V g(x, y), g a CSV grid interpolated linearly (scipy)
    turbulence:     V_z = k V w1(p - V d t)   (k = sigma_w / V, w1 a frozen unit-variance field with
                    a von Karman, Dryden or Kaimal spectrum of length scale L_w, harness.turbulence)
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["RpmSource", "Airwake", "AirwakeTerm", "wind_components", "H46_SHAPE", "SourceError"]

KT = 1852.0 / 3600.0
H46_SHAPE = {"final_fraction": 0.28, "final_time": 15.0, "exponent": math.log(0.10 / 0.28) / math.log(10.0 / 15.0)}


class SourceError(ValueError):
    """A source that cannot be evaluated (a table off its grid, an unreadable file)."""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def wind_components(speed: float, azimuth_deg: float) -> tuple[float, float]:
    """(wind.u, wind.v) [m/s] of a wind of ``speed`` [m/s] from ``azimuth_deg`` (0 = from the bow)."""
    chi = math.radians(azimuth_deg)
    return speed * math.cos(chi), -speed * math.sin(chi)


def _read_rows(path: Path) -> list:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            return [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise SourceError(f"cannot read table {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise SourceError(
            f"table {str(path)!r} is not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r}): "
            f"save it as a UTF-8 CSV"
        ) from None
    except csv.Error as exc:  # a NUL byte, an unterminated quote at the end
        raise SourceError(f"table {str(path)!r} is not a readable CSV: {exc}") from None


def _numeric(path, rows) -> np.ndarray:
    try:
        return np.array([[float(v) for v in r] for r in rows], dtype=float)
    except ValueError as exc:
        raise SourceError(f"table {str(path)!r} has a non-numeric entry: {exc}") from None


def _read_table(path: Path, columns: int) -> np.ndarray:
    rows = _read_rows(path)
    if rows and rows[0] and not _is_number(rows[0][0]):
        rows = rows[1:]  # a header line
    data = _numeric(path, rows)
    if data.ndim != 2 or (columns and data.shape[1] != columns) or len(data) < 2:
        raise SourceError(f"table {str(path)!r} must have at least 2 rows of {columns} numbers, got shape {data.shape}")
    return data


@dataclass
class RpmSource:
    """Rotor speed Omega(t) [rad/s] (see the module docstring); ``nominal`` is 100 %NR [rad/s]."""

    kind: str
    nominal: float
    value: float = 0.0  # constant: fraction of NR
    start: float = 0.0  # ramp: fraction of NR at t0
    end: float = 0.0  # ramp: fraction of NR at t1
    t0: float = 0.0
    t1: float = 1.0
    times: np.ndarray | None = None  # table [s]
    fractions: np.ndarray | None = None  # table: fraction of NR
    duration: float = 15.0  # h46 shapes: length of the engagement [s]
    reverse: bool = False  # h46 shape backwards: a disengagement

    KINDS = ("constant", "ramp", "table", "h46_engage", "h46_disengage")

    def __post_init__(self):
        if self.kind not in self.KINDS:
            raise SourceError(f"rpm kind {self.kind!r} is not allowed; allowed: {', '.join(self.KINDS)}")
        if self.kind == "table":
            t, f = np.asarray(self.times, float), np.asarray(self.fractions, float)
            if t.ndim != 1 or t.shape != f.shape or len(t) < 2:
                raise SourceError(f"rpm table needs matching times and fractions (>= 2), got {t.shape} and {f.shape}")
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
                raise SourceError("rpm table has a NaN or infinite entry")
            if np.any(np.diff(t) <= 0):
                k = int(np.argmax(np.diff(t) <= 0))
                raise SourceError(
                    f"rpm table times must increase strictly: {float(t[k])!r} then {float(t[k + 1])!r} at row {k + 1}"
                )
            if np.any(f < 0):
                raise SourceError(f"rpm table fractions must be >= 0, got {float(f.min())!r}")
            self.times, self.fractions = t, f

    @classmethod
    def from_csv(cls, path, nominal: float) -> RpmSource:
        """A table from a CSV file of rows ``time [s], fraction of NR`` (lines starting with # skipped)."""
        data = _read_table(Path(path), 2)
        return cls("table", nominal, times=data[:, 0], fractions=data[:, 1])

    def fraction(self, t: float) -> float:
        """Omega(t) / NR."""
        k = self.kind
        if k == "constant":
            return self.value
        if k == "ramp":
            if t <= self.t0:
                return self.start
            if t >= self.t1:
                return self.end
            return self.start + (self.end - self.start) * (t - self.t0) / (self.t1 - self.t0)
        if k == "table":
            return float(np.interp(t, self.times, self.fractions))
        s = H46_SHAPE
        tau = (self.duration - t) if k == "h46_disengage" else t
        tau = min(max(tau, 0.0), self.duration)
        return s["final_fraction"] * (tau / self.duration) ** s["exponent"]

    def __call__(self, t: float) -> float:
        return self.fraction(t) * self.nominal


@dataclass
class AirwakeTerm:
    """One term of an :class:`Airwake` (see the module docstring); ``ratio`` is k."""

    kind: str
    ratio: float = 0.0
    t0: float = 0.0  # gust start [s]
    duration: float = 1.0  # gust length [s]
    grid: str = "polar"  # table: 'polar' (r [m], psi [deg]) or 'cartesian' (x, y [m])
    length_scale: float = 20.0  # turbulence: L_w [m]
    spectrum: str = "von_karman"  # turbulence: von_karman, dryden or kaimal
    seed: int = 0  # turbulence: the realisation
    axis0: np.ndarray | None = None
    axis1: np.ndarray | None = None
    values: np.ndarray | None = None
    _interp: object = field(default=None, repr=False)
    # the turbulence realisation, built at first use; not an init field, so that a replace() with
    # another seed never carries the old realisation over
    _field: object = field(default=None, init=False, repr=False, compare=False)

    KINDS = ("uniform", "gradient", "half_disk", "gust", "table", "turbulence")

    def __post_init__(self):
        if self.kind not in self.KINDS:
            raise SourceError(f"airwake kind {self.kind!r} is not allowed; allowed: {', '.join(self.KINDS)}")
        if not math.isfinite(self.ratio):
            raise SourceError(f"airwake {self.kind} ratio must be finite, got {self.ratio!r}")
        if self.kind == "gust" and not (math.isfinite(self.duration) and self.duration > 0):
            raise SourceError(f"gust duration must be > 0 s, got {self.duration!r}")
        if self.kind == "turbulence":
            from .turbulence import SPECTRA

            if not self.ratio >= 0:
                raise SourceError(f"turbulence intensity sigma_w / V = {self.ratio!r} must be >= 0")
            if not (math.isfinite(self.length_scale) and self.length_scale > 0):
                raise SourceError(f"turbulence length scale {self.length_scale!r} m must be finite and > 0")
            if self.spectrum not in SPECTRA:
                raise SourceError(f"turbulence spectrum {self.spectrum!r} is not one of {', '.join(SPECTRA)}")
        if self.kind == "table":
            from scipy.interpolate import RegularGridInterpolator

            a0, a1, v = (np.asarray(x, float) for x in (self.axis0, self.axis1, self.values))
            if v.shape != (len(a0), len(a1)):
                raise SourceError(f"airwake table values must be {len(a0)} x {len(a1)}, got {v.shape}")
            for name, ax in (("first", a0), ("second", a1)):
                if len(ax) < 2 or np.any(np.diff(ax) <= 0):
                    raise SourceError(f"airwake table {name} axis must increase strictly, got {ax.tolist()!r}")
            if not np.all(np.isfinite(v)):
                raise SourceError("airwake table has a NaN or infinite value")
            self.axis0, self.axis1, self.values = a0, a1, v
            if self.grid == "polar":
                # azimuth is periodic: the grid wraps (from the last azimuth on to the first + 360); a
                # closing column at the first azimuth + 360 with the first column's values is dropped
                if a1[-1] - a1[0] == 360.0 and len(a1) > 2 and np.array_equal(v[:, -1], v[:, 0]):
                    a1, v = a1[:-1], v[:, :-1]
                    self.axis1, self.values = a1, v
                gap = a1[0] + 360.0 - a1[-1]  # the interval across the wrap
                if a1[-1] - a1[0] < 360.0 and gap > 2.0 * float(np.max(np.diff(a1))) + 1e-9:
                    raise SourceError(
                        f"airwake table azimuths {a1[0]:g}..{a1[-1]:g} deg leave {gap:g} deg open across the wrap, "
                        f"more than twice their spacing: a polar table's header row is the azimuth psi [deg] "
                        f"around the circle and its first column the radius r [m] (is the table transposed?)"
                    )
                if a1[-1] - a1[0] >= 360.0:
                    raise SourceError(
                        f"airwake table azimuths span {a1[0]:g} to {a1[-1]:g} deg: they must span less than 360 deg "
                        f"(0 and 360 are the same azimuth; the table wraps from its last azimuth to its first)"
                    )
                a1 = np.concatenate([[a1[-1] - 360.0], a1, [a1[0] + 360.0]])
                v = np.column_stack([v[:, -1], v, v[:, 0]])
            self._interp = RegularGridInterpolator((a0, a1), v, bounds_error=True)

    @classmethod
    def table_from_csv(cls, path, ratio: float, grid: str = "polar") -> AirwakeTerm:
        """A table term from a CSV grid: the first row is the second axis (psi [deg] or y [m]) after an
        empty or ignored first cell, the first column the first axis (r or x [m]), the rest V_z / V."""
        if grid not in ("polar", "cartesian"):
            raise SourceError(f"airwake table grid {grid!r} is not allowed; allowed: polar, cartesian")
        rows = _read_rows(Path(path))
        if len(rows) < 3 or any(len(r) != len(rows[0]) for r in rows) or len(rows[0]) < 3:
            raise SourceError(
                f"airwake table {str(path)!r} must be a grid: a header row of second-axis values and at least two "
                f"rows of (first-axis value, values), all of the same length"
            )
        axis1 = _numeric(path, [rows[0][1:]])[0]
        body = _numeric(path, rows[1:])
        try:
            return cls("table", ratio, grid=grid, axis0=body[:, 0], axis1=axis1, values=body[:, 1:])
        except SourceError as exc:
            raise SourceError(f"{str(path)!r}: {exc}") from None

    def turbulence_at(self, t: float, r: np.ndarray, psi: float, hub: np.ndarray, d: np.ndarray, speed: float):
        """sigma_w / V times the unit field at the stations (the turbulence term; see
        :mod:`harness.turbulence`): the frozen field moves with the wind, so a point p sees, at
        time t, the field at p - speed d t, in the field's frame (x along the wind d, y across)."""
        if self.ratio == 0:
            return 0.0
        f = self.field()
        px, py = hub[0] + r * math.cos(psi), hub[1] + r * math.sin(psi)
        along = px * d[0] + py * d[1] - speed * t
        across = -px * d[1] + py * d[0]
        return self.ratio * f.at(along, across)

    def field(self):
        """The unit-variance realisation of this term, generated at first use (once per term):
        periodic over 32 L_w (at least 600 m: a 15 s run at 60 kt covers 463 m) along the wind and
        8 L_w (at least 64 m: the tandem's disks span 26 m) across, on a grid of L_w / 32 (at least
        0.25 m, half the stations' spacing); tests/test_turbulence.py checks the statistics at
        L_w / 32.  It costs 45-85 ms (L_w 30 to 5 m), 4-6 % of an engagement of three blades
        (benchmarks/bench_turbulence.py: 1.2-1.4 s through the core engine)."""
        if self._field is None:
            from .turbulence import TurbulenceField

            L = float(self.length_scale)
            extent = (max(32 * L, 600.0), max(8 * L, 64.0))
            self._field = TurbulenceField(self.spectrum, 1.0, L, int(self.seed), extent, max(L / 32, 0.25))
        return self._field

    def coverage_problem(self, radii, hubs) -> str | None:
        """Why this table term cannot serve stations at ``radii`` [m] of rotors at ``hubs`` [(x, y) m]
        (None when it covers them): polar, the radii; cartesian, every point of every rotor's disk."""
        if self.kind != "table":
            return None
        rmin, rmax = float(np.min(radii)), float(np.max(radii))
        a0, a1 = self.axis0, self.axis1
        if self.grid == "polar":
            if rmin < a0[0] or rmax > a0[-1]:
                return (f"its radii cover [{a0[0]:g}, {a0[-1]:g}] m; the aerodynamic stations need [{rmin:.4g}, "
                        f"{rmax:.4g}] m (first column: radius r [m])")
            return None
        for hx, hy in hubs:
            need = (hx - rmax, hx + rmax, hy - rmax, hy + rmax)
            if need[0] < a0[0] or need[1] > a0[-1] or need[2] < a1[0] or need[3] > a1[-1]:
                return (
                    f"its grid covers x [{a0[0]:g}, {a0[-1]:g}] m, y [{a1[0]:g}, {a1[-1]:g}] m; the rotor at "
                    f"({hx:g}, {hy:g}) m with stations out to {rmax:.4g} m needs x [{need[0]:.4g}, "
                    f"{need[1]:.4g}] m, y [{need[2]:.4g}, {need[3]:.4g}] m (first column x, header row y)"
                )
        return None

    def ratio_at(self, t: float, r: np.ndarray, psi: float, hub: np.ndarray, d: np.ndarray, radius: float):
        """V_z / V at the stations r (N,) of a blade at azimuth psi [rad]."""
        k = self.kind
        if k == "uniform":
            return np.full_like(r, self.ratio)
        if k == "gust":
            if self.t0 <= t <= self.t0 + self.duration:
                return np.full_like(r, self.ratio * 0.5 * (1 - math.cos(2 * math.pi * (t - self.t0) / self.duration)))
            return np.zeros_like(r)
        px, py = r * math.cos(psi), r * math.sin(psi)
        along = px * d[0] + py * d[1]  # downwind of the hub > 0
        if k == "gradient":
            return self.ratio * ((hub @ d) + along) / radius
        if k == "half_disk":
            return np.where(along < 0, self.ratio, 0.0)
        if self.grid == "polar":
            # an azimuth in [first, first + 360): on the wrapped grid
            a = self.axis1[0] + (math.degrees(psi) - self.axis1[0]) % 360.0
            pts = np.column_stack([r, np.full_like(r, a)])
        else:
            pts = np.column_stack([hub[0] + px, hub[1] + py])
        try:
            return self.ratio * self._interp(pts)
        except ValueError:
            lo = (self.axis0[0], self.axis1[0] if self.grid != "polar" else -np.inf)
            hi = (self.axis0[-1], self.axis1[-1] if self.grid != "polar" else np.inf)
            bad = pts[(pts[:, 0] < lo[0]) | (pts[:, 0] > hi[0]) | (pts[:, 1] < lo[1]) | (pts[:, 1] > hi[1])]
            raise SourceError(
                f"airwake table is off its grid at {bad[0].tolist()!r} (grid {self.grid}: first axis "
                f"[{lo[0]:g}, {hi[0]:g}], second axis [{lo[1]:g}, {hi[1]:g}])"
            ) from None


#: the airwake terms :meth:`Airwake.vertical` sums in Python floats (the others in numpy)
_FLOAT_KINDS = frozenset({"uniform", "gust", "half_disk", "gradient"})


@dataclass
class Airwake:
    """Wind over the deck and the sum of its airwake terms."""

    speed: float = 0.0  # V [m/s]
    azimuth_deg: float = 0.0  # chi: where the wind comes from (0 = the bow)
    terms: list = field(default_factory=list)

    def __post_init__(self):
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise SourceError(f"wind speed must be finite and >= 0, got {self.speed!r}")
        if not math.isfinite(self.azimuth_deg):
            raise SourceError(f"wind azimuth must be finite, got {self.azimuth_deg!r}")

    @property
    def wind(self) -> tuple[float, float]:
        return wind_components(self.speed, self.azimuth_deg)

    @property
    def direction(self) -> np.ndarray:
        chi = math.radians(self.azimuth_deg)
        return np.array([math.cos(chi), -math.sin(chi)])

    def vertical(self, t: float, r: np.ndarray, psi: float, hub=(0.0, 0.0), radius: float = 1.0) -> np.ndarray:
        """V_z [m/s] at the stations r (N,) [m] of a blade at azimuth ``psi`` [rad] of a rotor at ``hub``."""
        r = np.asarray(r, float)
        if not self.terms or self.speed == 0:
            return np.zeros_like(r)
        got = self._vertical_floats(t, r, psi, hub, radius) if r.ndim == 1 else None
        return got if got is not None else self._vertical_arrays(t, r, psi, hub, radius)

    def _vertical_floats(self, t: float, r: np.ndarray, psi: float, hub, radius: float) -> np.ndarray | None:
        """:meth:`vertical` of the uniform, gust, half-disk and gradient terms in Python floats, the
        same IEEE operations as :meth:`_vertical_arrays` in the same order, station by station (this
        runs for every blade and step, and numpy's calls on a blade's 15 stations cost more than the
        arithmetic; tests/test_harness.py compares the two bit for bit); None where a term is of
        another kind (a table, turbulence: numpy's)."""
        rl = r.tolist()
        acc, rows = 0.0, None  # the sum so far: one number for every station, then one per station
        c = s = d0 = d1 = None
        for term in self.terms:
            k = term.kind
            if k == "uniform":
                add = term.ratio
            elif k == "gust":
                if not term.t0 <= t <= term.t0 + term.duration:
                    continue
                add = term.ratio * 0.5 * (1 - math.cos(2 * math.pi * (t - term.t0) / term.duration))
            elif k not in _FLOAT_KINDS:
                return None
            else:
                if c is None:  # (AirwakeTerm.ratio_at's along = px d0 + py d1, px = r cos psi, py = r sin psi)
                    c, s = math.cos(psi), math.sin(psi)
                    chi = math.radians(self.azimuth_deg)
                    d0, d1 = math.cos(chi), -math.sin(chi)  # (self.direction)
                ratio = term.ratio
                if k == "half_disk":  # the sum so far plus the term's value (ratio, or 0 where along >= 0)
                    if rows is None:
                        hi, lo = acc + ratio, acc + 0.0
                        rows = [hi if ri * c * d0 + ri * s * d1 < 0 else lo for ri in rl]
                    else:
                        rows = [x + (ratio if ri * c * d0 + ri * s * d1 < 0 else 0.0) for x, ri in zip(rows, rl)]
                else:  # gradient: ratio ((hub . d) + along) / radius, hub . d numpy's own dot
                    hd = float(np.asarray(hub, float) @ self.direction)
                    vals = [ratio * (hd + (ri * c * d0 + ri * s * d1)) / radius for ri in rl]
                    rows = [acc + v for v in vals] if rows is None else [x + v for x, v in zip(rows, vals)]
                continue
            if rows is None:
                acc = acc + add
            else:
                rows = [x + add for x in rows]
        if rows is None:
            return np.full_like(r, self.speed * acc)
        return self.speed * np.array(rows, dtype=float)

    def _vertical_arrays(self, t: float, r: np.ndarray, psi: float, hub, radius: float) -> np.ndarray:
        """:meth:`vertical` of any terms, in numpy (the reference of :meth:`_vertical_floats`)."""
        # the terms summed in their order, 0 + term_1 + term_2 + ...; the uniform and gust terms as
        # scalars (the same IEEE sums as over arrays of them: this runs for every blade and step)
        out, where, d = 0.0, None, None
        for term in self.terms:
            k = term.kind
            if k == "uniform":
                out = out + term.ratio
            elif k == "gust":
                if term.t0 <= t <= term.t0 + term.duration:
                    out = out + term.ratio * 0.5 * (1 - math.cos(2 * math.pi * (t - term.t0) / term.duration))
            else:
                if k == "turbulence" and term.ratio == 0:
                    continue  # zero intensity: the deterministic airwake, bit for bit
                if where is None:  # the terms that vary over the deck: the hub and the wind's direction
                    where, d = np.asarray(hub, float), self.direction
                if k == "turbulence":
                    out = out + term.turbulence_at(t, r, psi, where, d, self.speed)
                else:
                    out = out + term.ratio_at(t, r, psi, where, d, radius)
        if isinstance(out, np.ndarray):
            return self.speed * out
        return np.full_like(r, self.speed * out)
