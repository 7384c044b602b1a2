"""Frozen turbulence over the deck: a random field of the vertical velocity w(x, y) [m/s] with a
chosen spectrum, convected with the wind (Taylor's hypothesis), sampled at the blade stations.

The field is homogeneous and isotropic in the horizontal plane (the rotor disk's), the plane of
the vertical component's transverse statistics in isotropic turbulence: its one-dimensional
spectrum along any horizontal line is the model's vertical-gust spectrum F_1(k) (two-sided, k the
angular wavenumber [rad/m], the integral over all k is sigma_w^2):

    von Karman (MIL-HDBK-1797):  F_1(k) = sigma^2 L / (2 pi) (1 + 8/3 (a L k)^2) / (1 + (a L k)^2)^(11/6),  a = 1.339
    Dryden (MIL-HDBK-1797):      F_1(k) = sigma^2 L / (2 pi) (1 + 3 (L k)^2) / (1 + (L k)^2)^2
    Kaimal (IEC 61400-1 form):   F_1(k) = sigma^2 L / pi / (1 + 6 L |k| / (2 pi))^(5/3) / 1   (per rad/m, two-sided)

and its two-dimensional spectrum F_2(kappa), kappa = |(k1, k2)|, is the inverse Abel transform of
F_1 (the one-dimensional spectrum of a planar isotropic field is the line integral of F_2):

    F_2(kappa) = -1/pi int_kappa^inf F_1'(q) / sqrt(q^2 - kappa^2) dq = -1/pi int_0^inf F_1'(kappa cosh s) ds

A realisation is periodic white noise shaped in Fourier space (scipy.fft), on a grid of spacing
dx that covers the region the wind carries over the rotors during the run.  Its correlation at a
horizontal separation r is the model's: for von Karman the transverse correlation of isotropic
turbulence, g(r) = 2^(2/3) / Gamma(1/3) (r/b)^(1/3) [K_1/3(r/b) - r/(2b) K_2/3(r/b)], b = a L; for
Dryden g(r) = exp(-r/L) (1 - r/(2L)); for all three the cosine transform of F_1 (:func:`correlation`).

The field is frozen and moves with the wind over the deck: a point p of the hub frame sees, at
time t, the field at p - U t (U the wind vector).  All blades of a rotor, and both rotors of a
tandem, sample the same realisation, so their gusts are correlated in space and time.

Written here on scipy.fft rather than taken from a generator package: pyconturb makes Kaimal/IEC
time series at fixed points (no von Karman or Dryden, and no planar field to convect past moving
blade stations); hipersim's Mann generator has the von Karman tensor (Gamma = 0) but neither
Dryden nor Kaimal, and three components on a 3-D box where one component on a plane is needed.
The planar scalar field above is 60 lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import fft, special

__all__ = ["SPECTRA", "one_dimensional", "two_dimensional", "correlation", "TurbulenceField"]

SPECTRA = ("von_karman", "dryden", "kaimal")
VK_A = 1.339  # von Karman: the integral scale of the longitudinal velocity over L (MIL-HDBK-1797)


def one_dimensional(kind: str, k, sigma: float, L: float):
    """Two-sided one-dimensional spectrum F_1(k) [m^3/s^2 per rad/m] of the vertical velocity at
    angular wavenumbers ``k`` [rad/m] (module docstring)."""
    k = np.abs(np.asarray(k, float))
    s2 = sigma * sigma
    if kind == "von_karman":
        x = (VK_A * L * k) ** 2
        return s2 * L / (2 * math.pi) * (1 + 8.0 / 3.0 * x) / (1 + x) ** (11.0 / 6.0)
    if kind == "dryden":
        x = (L * k) ** 2
        return s2 * L / (2 * math.pi) * (1 + 3 * x) / (1 + x) ** 2
    if kind == "kaimal":
        return s2 * L / math.pi / (1 + 6 * L * k / (2 * math.pi)) ** (5.0 / 3.0)
    raise ValueError(f"spectrum {kind!r} is not one of {', '.join(SPECTRA)}")


def _d_one_dimensional(kind: str, k, sigma: float, L: float):
    """dF_1/dk for k >= 0 (analytic)."""
    k = np.asarray(k, float)
    s2 = sigma * sigma
    if kind == "von_karman":
        b = VK_A * L
        x = (b * k) ** 2
        dx = 2 * b * b * k
        num, den = 1 + 8.0 / 3.0 * x, (1 + x) ** (11.0 / 6.0)
        return s2 * L / (2 * math.pi) * (8.0 / 3.0 * dx * den - num * 11.0 / 6.0 * (1 + x) ** (5.0 / 6.0) * dx) / den**2
    if kind == "dryden":
        x = (L * k) ** 2
        dx = 2 * L * L * k
        return s2 * L / (2 * math.pi) * (3 * dx * (1 + x) ** 2 - (1 + 3 * x) * 2 * (1 + x) * dx) / (1 + x) ** 4
    if kind == "kaimal":
        c = 6 * L / (2 * math.pi)
        return s2 * L / math.pi * (-5.0 / 3.0) * c / (1 + c * k) ** (8.0 / 3.0)
    raise ValueError(f"spectrum {kind!r} is not one of {', '.join(SPECTRA)}")


#: quadrature of the inverse Abel transform in s (q = kappa cosh s), trapezoidal to s = 12
_S = np.linspace(0.0, 12.0, 1201)


def two_dimensional(kind: str, kappa, sigma: float, L: float):
    """Two-sided two-dimensional spectrum F_2(kappa) [m^4/s^2 per (rad/m)^2] of the planar isotropic
    field at radial wavenumbers ``kappa`` [rad/m] (the inverse Abel transform of F_1)."""
    kappa = np.atleast_1d(np.asarray(kappa, float))
    # at kappa = 0 the transform's limit; evaluated at a wavenumber far below 1/L
    kap = np.maximum(kappa, 1e-9 / L)
    q = kap[:, None] * np.cosh(_S)[None, :]
    integrand = _d_one_dimensional(kind, q, sigma, L)
    out = -np.trapezoid(integrand, _S, axis=1) / math.pi
    return np.maximum(out, 0.0)


def correlation(kind: str, r, L: float):
    """The model's correlation coefficient of w at horizontal separations ``r`` [m]: closed forms for
    von Karman and Dryden, the cosine transform of F_1 for Kaimal."""
    r = np.abs(np.asarray(r, float))
    if kind == "von_karman":
        b = VK_A * L
        x = np.maximum(r / b, 1e-12)
        g = 2 ** (2.0 / 3.0) / special.gamma(1.0 / 3.0) * x ** (1.0 / 3.0) * (
            special.kv(1.0 / 3.0, x) - 0.5 * x * special.kv(2.0 / 3.0, x)
        )
        return np.where(r == 0, 1.0, g)
    if kind == "dryden":
        return np.exp(-r / L) * (1 - r / (2 * L))
    if kind == "kaimal":
        k = np.linspace(0.0, 400.0 / L, 400001)
        F = one_dimensional(kind, k, 1.0, L)
        return np.array([2 * np.trapezoid(F * np.cos(k * ri), k) for ri in np.atleast_1d(r)]).reshape(np.shape(r))
    raise ValueError(f"spectrum {kind!r} is not one of {', '.join(SPECTRA)}")


@dataclass
class TurbulenceField:
    """One realisation of the frozen field w(x, y) [m/s] on a periodic grid.

    ``sigma`` [m/s], ``length_scale`` L [m], ``spectrum`` one of :data:`SPECTRA`, ``seed`` (int);
    the grid spans ``extent`` = (X, Y) [m] with spacing ``dx`` [m] (rounded up to a size the FFT
    likes); generated at construction.  ``resolved``: the fraction of the model's variance in the
    grid's band, before the field is scaled to sigma^2."""

    spectrum: str
    sigma: float
    length_scale: float
    seed: int
    extent: tuple
    dx: float
    values: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.spectrum not in SPECTRA:
            raise ValueError(f"spectrum {self.spectrum!r} is not one of {', '.join(SPECTRA)}")
        L, dx = float(self.length_scale), float(self.dx)
        if not (math.isfinite(L) and L > 0 and math.isfinite(dx) and dx > 0):
            raise ValueError(f"length scale {L!r} m and grid spacing {dx!r} m must be finite and > 0")
        nx, ny = (fft.next_fast_len(max(8, int(math.ceil(e / dx)))) for e in self.extent)
        k1 = 2 * math.pi * fft.fftfreq(nx, dx)
        k2 = 2 * math.pi * fft.rfftfreq(ny, dx)
        kappa = np.hypot(k1[:, None], k2[None, :])
        # F_2 tabulated on 600 log-spaced radii and interpolated in log-log (the quadrature is the
        # costly part; F_2 is smooth in log kappa)
        kmin, kmax = 2 * math.pi / (max(nx, ny) * dx), math.pi * math.sqrt(2) / dx
        table = np.geomspace(kmin / 2, kmax * 1.01, 600)
        logF = np.log(np.maximum(two_dimensional(self.spectrum, table, float(self.sigma), L), 1e-300))
        kap = np.where(kappa > 0, kappa, table[0])
        F2 = np.exp(np.interp(np.log(kap), np.log(table), logF))
        F2[0, 0] = 0.0  # no mean
        dk1, dk2 = 2 * math.pi / (nx * dx), 2 * math.pi / (ny * dx)
        # the grid resolves wavenumbers from 2 pi / extent to pi / dx: the variance outside (finer
        # than the grid, coarser than the domain) is given to the resolved band, so that the field's
        # variance is sigma^2 (the blade strips average finer scales anyway); the spectrum is then
        # 1 / resolved above the model's, 0.2-0.4 dB for the defaults
        weight = np.full(F2.shape, 2.0)
        weight[:, 0] = 1.0  # the real FFT's k2 = 0 (and Nyquist) columns are not doubled
        if ny % 2 == 0:
            weight[:, -1] = 1.0
        self.resolved = float(np.sum(weight * F2) * dk1 * dk2) / float(self.sigma) ** 2
        F2 /= self.resolved
        noise = np.random.default_rng(int(self.seed)).standard_normal((nx, ny))
        shaped = fft.rfft2(noise) * np.sqrt(nx * ny * F2 * dk1 * dk2)
        self.values = fft.irfft2(shaped, s=(nx, ny))
        self.shape = (nx, ny)
        self.period = (nx * dx, ny * dx)

    def at(self, x, y) -> np.ndarray:
        """w [m/s] at points (x, y) [m] of the field's own frame, bilinear between grid points, the
        field periodic in both directions."""
        nx, ny = self.shape
        fx = np.asarray(x, float) / self.dx
        fy = np.asarray(y, float) / self.dx
        i0, j0 = np.floor(fx), np.floor(fy)
        tx, ty = fx - i0, fy - j0
        i0, j0 = i0.astype(np.int64) % nx, j0.astype(np.int64) % ny
        i1, j1 = (i0 + 1) % nx, (j0 + 1) % ny
        v = self.values
        return (1 - tx) * ((1 - ty) * v[i0, j0] + ty * v[i0, j1]) + tx * ((1 - ty) * v[i1, j0] + ty * v[i1, j1])
