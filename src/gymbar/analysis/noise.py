"""The marker noise of a session, estimated from the data alone: its level and its colour.

A lab's markers are noisy, and often low-pass filtered before anyone sees them.  Both matter to
every verdict: a candidate that absorbs smooth noise gains more on filtered data, because the
filter removes the fast noise from the residual but keeps the slow part that a smooth candidate can
fit (the held-out gain a candidate gets by chance grows with the ratio of the noise's
low-frequency power to its total power).  So the diagnosis estimates a noise *model*:

    S(f) = s0 / (1 + (f / fc)^(2k))^2     (one-sided PSD of one coordinate, m^2/Hz)

white noise of level ``s0`` seen through a zero-lag Butterworth low-pass of order ``k`` and
cut-off ``fc`` (the filter labs apply, forwards and backwards), or white noise (no filter).  It is
fitted by Whittle's likelihood to the periodograms of the *rigid distances* of every trial: the
hip-ankle and, separately, the shoulder-hip distances, detrended by a smooth spline (knots every
0.25 s) and tapered, over 3 Hz to the Nyquist frequency.  Those distances are rigid (or change
slowly: skin slide), so above 3 Hz they hold the noise of their two markers and nothing else; the
model, its fit and the prescribed angles play no part.  A segment that is not rigid (a bent knee, a
bending spine) adds power to its distance, so of the two estimates the lower one is kept.  Models (white; ``k = 1, 2, 4`` with free
``fc``, plus a white floor: the rounding of the recorded values) are compared by BIC.

:meth:`NoiseModel.draw` draws noise with that spectrum (spectral synthesis) for the null
calibration of :mod:`gymbar.analysis.null`.  Units: m, s, Hz.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from gymbar.core.markers import lsq_spline

__all__ = ["NoiseModel", "estimate_noise", "F_LOW"]

F_LOW = 3.0            # Hz, lowest frequency of the fit
F_CUT_MIN = 4.0        # Hz, lowest low-pass cut-off considered (a swing's markers are never filtered below)
TREND_KNOTS = 0.25     # s, knot spacing of the detrending spline
ORDERS = (1, 2, 4)     # Butterworth orders tried (zero lag: applied twice)


@dataclass(frozen=True)
class NoiseModel:
    """Noise of one marker coordinate: white level ``s0`` (one-sided PSD, m^2/Hz) through a zero-lag
    Butterworth low-pass of order ``order`` at ``cutoff`` Hz (``None``: white), sampled at ``rate``."""

    s0: float
    rate: float
    cutoff: float | None = None
    order: int = 0

    def gain(self, f) -> np.ndarray:
        """PSD multiplier of the filter at frequencies ``f`` (Hz)."""
        f = np.asarray(f, float)
        if self.cutoff is None:
            return np.ones_like(f)
        return 1.0 / (1.0 + (f / self.cutoff) ** (2 * self.order)) ** 2

    def psd(self, f) -> np.ndarray:
        return self.s0 * self.gain(f)

    @property
    def white_sd(self) -> float:
        """SD (m) of the white noise before any filter: ``sqrt(s0 rate / 2)``."""
        return math.sqrt(self.s0 * self.rate / 2.0)

    @property
    def sd(self) -> float:
        """SD (m) of the noise as it is in the data (after the filter)."""
        f = np.linspace(0.0, self.rate / 2.0, 4001)
        return math.sqrt(float(np.trapezoid(self.psd(f), f)))

    def describe(self) -> str:
        if self.cutoff is None:
            return f"{1e3 * self.sd:.2f} mm, white (no low-pass filter found)"
        return (f"{1e3 * self.sd:.2f} mm as recorded: {1e3 * self.white_sd:.2f} mm white noise through a "
                f"zero-lag low-pass at about {self.cutoff:.0f} Hz (order {self.order})")

    def draw(self, rng, n: int, size: int) -> np.ndarray:
        """``size`` independent noise series of ``n`` samples with this spectrum, shape (n, size):
        white Gaussian noise of SD :attr:`white_sd`, shaped in the frequency domain (zero phase) on a
        doubled length and cropped, so that the ends are not wrapped."""
        m = 2 * n
        w = rng.normal(0.0, self.white_sd, size=(m, size))
        if self.cutoff is None:
            return w[:n]
        f = np.fft.rfftfreq(m, 1.0 / self.rate)
        return np.fft.irfft(np.fft.rfft(w, axis=0) * np.sqrt(self.gain(f))[:, None], n=m, axis=0)[n // 2:n // 2 + n]

    def to_json(self) -> dict:
        return {"sd_m": self.sd, "white_sd_m": self.white_sd, "cutoff_hz": self.cutoff, "order": self.order,
                "rate_hz": self.rate}


def _periodograms(trials, pair=(4, 6)):
    """(frequency, periodogram) pairs of one rigid distance of each trial (columns ``pair``:
    hip-ankle by default), detrended and tapered: one-sided, per coordinate (a distance carries the
    noise of two markers, its PSD is 2 S(f)), m^2/Hz."""
    out = []
    for tr in trials:
        M = tr.markers
        for a, b in (pair,):
            d = np.hypot(*(M[:, b:b + 2] - M[:, a:a + 2]).T)
            d = d - lsq_spline(tr.t, d, spacing=TREND_KNOTS, k=3)(tr.t)
            w = np.hanning(len(d))
            rate = 1.0 / float(np.median(np.diff(tr.t)))
            spec = np.abs(np.fft.rfft(d * w)) ** 2 * 2.0 / (rate * np.sum(w * w))
            f = np.fft.rfftfreq(len(d), 1.0 / rate)
            keep = (f >= F_LOW) & (f < 0.5 * rate)
            out.append((f[keep], spec[keep] / 2.0, rate))    # per coordinate
    return out


def distance_spectra(trials, pair=(4, 6)):
    """Periodograms (per coordinate, one-sided, m^2/Hz) of one rigid distance of each trial: the
    columns ``pair`` of the markers (hip-ankle ``(4, 6)``, shoulder-hip ``(2, 4)``), detrended and
    tapered; a list of ``(frequency (Hz), periodogram, rate (Hz))``, from 3 Hz up.  What
    :func:`estimate_noise` fits."""
    return _periodograms(trials, pair)


def _nll(pgrams, s0, floor, order, cutoff):
    """Whittle's negative log-likelihood of the periodograms for ``s0 G(f) + floor``."""
    total = 0.0
    for f, p, _ in pgrams:
        g = np.ones_like(f) if cutoff is None else 1.0 / (1.0 + (f / cutoff) ** (2 * order)) ** 2
        model = s0 * g + floor
        total += float(np.sum(np.log(model) + p / model))
    return total


def estimate_noise(trials) -> NoiseModel:
    """The session's :class:`NoiseModel` from its trials (objects with ``t`` (s) and ``markers``
    (n x 8, m)); see the module docstring.  The fit allows a white floor besides the model (the
    rounding of the recorded values: a file written to the micrometre holds 0.3 um of quantisation
    noise, which above a low-pass filter's cut-off is all there is); the floor is not part of the
    returned model, it is far below anything a fit can use."""
    # each distance alone: a segment that is not rigid (a bent knee, a bending spine) only adds
    # power, so the distance that shows less is the one to believe
    fits = [_estimate(_periodograms(trials, pair)) for pair in ((4, 6), (2, 4))]
    return min(fits, key=lambda m: m.s0)


def _estimate(pgrams) -> NoiseModel:
    rate = float(np.median([r for _, _, r in pgrams]))
    n = sum(len(f) for f, _, _ in pgrams)
    level = float(np.median(np.concatenate([p for _, p, _ in pgrams])))
    res = minimize_scalar(lambda ls: _nll(pgrams, math.exp(ls), 0.0, 0, None),
                          bounds=(math.log(level) - 10, math.log(level) + 10), method="bounded")
    best = (res.fun, NoiseModel(math.exp(res.x), rate))
    for order in ORDERS:
        for lf0 in np.log(np.geomspace(F_CUT_MIN, 0.4 * rate, 6)):
            z0 = np.array([math.log(max(level, 1e-30)) + 3.0, math.log(max(level, 1e-30)) - 3.0, lf0])
            fun = lambda z: _nll(pgrams, math.exp(z[0]), math.exp(z[1]), order,
                                 math.exp(min(max(z[2], math.log(F_CUT_MIN)), math.log(0.49 * rate))))
            sol = minimize(fun, z0, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 2000})
            fc = math.exp(min(max(sol.x[2], math.log(F_CUT_MIN)), math.log(0.49 * rate)))
            if sol.fun + 2 * math.log(n) < best[0] and fc < 0.45 * rate:     # two more parameters: BIC
                best = (sol.fun, NoiseModel(math.exp(sol.x[0]), rate, fc, order))
    return best[1]
