"""What a candidate gains, and what a residual looks like, when nothing is missing: the null
distributions behind every verdict, by linearisation.

Near the fitted model the residual is linear in the measurement noise.  Two paths carry the noise:

* the markers themselves (``-eps``, with the session's noise model: level and filter,
  :mod:`gymbar.analysis.noise`), and
* the joint angles, which the angle-driven model takes from the same noisy markers: the noise moves
  the smoothed angles (:func:`angle_noise_map`: the angles' linearisation in the marker coordinates,
  then the smoothing spline's projection) and the simulated markers follow them (the Jacobian of the
  residual in the angle splines' coefficients, by finite differences).

A fit removes the part of that noise its parameters can absorb: with ``J`` the Jacobian (data rows
and the nuisances' prior rows), the fitted residual of noise ``e`` is ``e - J (J'J)^-1 J'e``.  So the
null distribution of any statistic of the diagnosis -- a candidate's held-out gain under the same
leave-one-trial-out scheme, or the smooth power left in a residual -- follows from a few hundred
noise draws pushed through these linear maps, with no further simulation.  The approximation holds
where the null holds: small residuals around a model that fits.  ``tests/test_null.py`` checks the
linear algebra against independent derivations (each fold solved as its own least-squares problem);
the linearisation itself is not checked there: ``tools/refit_fold.py`` refits one session's folds
exactly (far from the null, on the diverged fold of lab seed 130057, the linearised held-out sum of
squares was 5.5 % below the exact refit's).  Units: noise units (the residual divided by the noise's
white level) throughout.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline


from gymbar.analysis.crossval import gain_ss, heldout_ss

__all__ = ["angle_noise_map", "angle_jacobian", "draw_noise", "fitted", "heldout_gain", "smooth_power"]


def _dangle(v):
    """Gradient of the line angle ``atan2(vx, -vy)`` in ``(vx, vy)``: ``(-vy, vx) / |v|^2``."""
    r2 = np.sum(v * v, axis=1)
    return np.column_stack([-v[:, 1], v[:, 0]]) / r2[:, None]


def angle_noise_map(trial, spacing: float = 0.05):
    """Linear maps from a trial's marker noise (n x 8, flattened row-major) to the coefficients of
    its two angle splines (shoulder, hip): a pair of (n_coef x 8 n) matrices."""
    M = trial.corrected
    n = len(trial.t)
    B, S, H, K = M[:, 0:2], M[:, 2:4], M[:, 4:6], M[:, 6:8]
    ga, gt, gl = _dangle(S - B), _dangle(H - S), _dangle(K - H)
    # phi_s = th(H - S) - th(S - B); phi_h = th(K - H) - th(H - S); d th(v) = g . dv
    Ds = np.zeros((n, n, 8))
    Dh = np.zeros((n, n, 8))
    i = np.arange(n)
    Ds[i, i, 4:6] += gt
    Ds[i, i, 2:4] -= gt
    Ds[i, i, 2:4] -= ga
    Ds[i, i, 0:2] += ga
    Dh[i, i, 6:8] += gl
    Dh[i, i, 4:6] -= gl
    Dh[i, i, 4:6] -= gt
    Dh[i, i, 2:4] += gt
    # the angles' smoothers (penalised splines, held fixed per trial): samples -> coefficients
    hs, hh = trial.smoothing["phi_s"][1], trial.smoothing["phi_h"][1]
    return hs @ Ds.reshape(n, 8 * n), hh @ Dh.reshape(n, 8 * n), None


def angle_jacobian(problem, z, k: int, step: float = 1e-4):
    """The residual rows of trial ``k`` against the coefficients of its two angle splines (shoulder
    then hip), by forward differences at parameters ``z``: shape (rows, 2 n_coef)."""
    tr = problem.trials[k]
    base = problem.trial_residual(tr, z, k)
    cols = []
    saved = (tr.phi_s, tr.phi_h)
    for which in ("phi_s", "phi_h"):
        spl = getattr(tr, which)
        for j in range(len(spl.c)):
            c = spl.c.copy()
            c[j] += step
            setattr(tr, which, BSpline(spl.t, c, spl.k))
            cols.append((problem.trial_residual(tr, z, k) - base) / step)
            setattr(tr, which, spl)
    tr.phi_s, tr.phi_h = saved
    return np.column_stack(cols)


def draw_noise(problem, noise_model, rng, size: int, maps=None, angle_jacs=None, priors: bool = True) -> np.ndarray:
    """``size`` draws of the residual noise (noise units), shape (rows, size): each trial's marker
    noise from ``noise_model``, minus itself on the data side, plus its path through the joint angles
    when ``maps`` (per trial, :func:`angle_noise_map`) and ``angle_jacs`` (per trial,
    :func:`angle_jacobian`) are given; then, with ``priors``, one standard normal per prior row.

    The prior rows' noise is the reported values' own error: a ``model.json`` value is a measurement,
    off by about its standard error, and the fit's prior pulls towards it.  That error is shared by
    every trial, so a candidate fitted on some trials can learn to undo it on the others: without it
    the null would miss the held-out gain a candidate makes of a mis-measured base value."""
    out = []
    w = problem.weight
    for k, tr in enumerate(problem.trials):
        n = len(tr.t)
        eps = noise_model.draw(rng, n, 8 * size).reshape(n, 8, size)          # m
        e = -eps[tr.rows].reshape(-1, size) * w
        if maps is not None and angle_jacs is not None:
            As, Ah, _ = maps[k]
            flat = eps.reshape(n * 8, size)
            dc = np.vstack([As @ flat, Ah @ flat])
            e = e + angle_jacs[k] @ dc
        out.append(e)
    if priors:
        out.append(rng.standard_normal((problem.n_nuis + problem.n_skin, size)))
        # a cause's prior is a bound at zero, not a measurement: no error to draw
        out.append(np.zeros((problem.n_cause, size)))
    return np.vstack(out)


def fitted(J: np.ndarray, e: np.ndarray, n_data: int) -> np.ndarray:
    """The residual a least-squares fit with Jacobian ``J`` (data rows first, then prior rows) leaves
    of noise ``e`` (columns are draws; data rows, or data then prior rows):
    ``e - J_d (J'J)^-1 J' e``; data rows only."""
    Jd = J[:n_data]
    G = J.T @ J
    coef = np.linalg.solve(G + 1e-12 * np.trace(G) / len(G) * np.eye(len(G)), J[:len(e)].T @ e)
    return e[:n_data] - Jd @ coef


def heldout_gain(J: np.ndarray, blocks: list, shared: np.ndarray, states: list, extra: np.ndarray,
                 e: np.ndarray) -> np.ndarray:
    """The linearised held-out gain of adding the columns ``extra`` to a model, for noise ``e``
    (rows x draws), under the diagnosis's leave-one-trial-out scheme (:func:`heldout_ss`): returns
    ``1 - sqrt(sum SS_ext / sum SS_base)`` per draw.  The added columns' prior rows (if ``J`` has
    them) stay in both: at zero they are zero."""
    base, ext = heldout_ss_pair(J, blocks, shared, states, extra, e)
    return gain_ss(ext, base)


def heldout_ss_pair(J: np.ndarray, blocks: list, shared: np.ndarray, states: list, extra: np.ndarray,
                    e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The per-trial held-out sums of squares behind :func:`heldout_gain`: ``(base, ext)``, each of
    shape (trials, draws), without and with the columns ``extra``.  Any statistic of the folds
    (:func:`gymbar.analysis.crossval.trimmed_gain_ss`) takes its null from these."""
    base = heldout_ss(J, blocks, shared, states, e)
    ext = heldout_ss(J, blocks, np.concatenate([np.asarray(shared, int), np.asarray(extra, int)]), states, e)
    return base, ext


def smooth_power(r: np.ndarray, trials, rate: float, f_max: float = 2.5) -> np.ndarray:
    """The power (mean square) of a residual's slow part, below ``f_max`` Hz, per column (draw):
    every trial's residual rows reshaped to its 8 coordinate series, each low-passed (FFT mask on
    the series detrended by nothing: a slow misfit *is* the signal) and squared."""
    out = np.zeros(r.shape[1] if r.ndim > 1 else 1)
    r2 = r if r.ndim > 1 else r[:, None]
    i = 0
    count = 0
    for tr in trials:
        m = len(tr.rows)
        block = r2[i:i + 8 * m].reshape(m, 8, -1)
        i += 8 * m
        f = np.fft.rfftfreq(m, 1.0 / rate)
        F = np.fft.rfft(block, axis=0)
        F[f > f_max] = 0.0
        slow = np.fft.irfft(F, n=m, axis=0)
        out += np.sum(slow * slow, axis=(0, 1))
        count += 8 * m
    return out / count
