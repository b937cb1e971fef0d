"""Evaluating a simulation against a measurement: the difference score and residual tests.

The methods chapter's source (``002_…``) asks for a *difference score*: one percentage that says
how far a simulation is from the performance, with the rule of thumb that under 10 % is often
sufficient in sports biomechanics.  The swing paper (``000_…``) evaluates each submodel by its
residuals: random, zero-mean and uncorrelated errors mean the submodel holds; correlated ones mean
it does not.  This module holds both.

Units: SI (m, s, rad); scores in percent.
"""
from __future__ import annotations

import numpy as np

__all__ = ["difference_score", "feature_scores", "residual_tests", "ALPHA", "SUBMODELS", "POOLED_ALPHA",
           "submodel_residuals", "submodel_tests", "submodel_verdicts"]

#: significance level of the residual tests
ALPHA = 0.05


def feature_scores(measured, simulated) -> np.ndarray:
    """Per-feature percentage differences: ``100 * RMS(simulated - measured) / range(measured)``
    for each column (feature) of the ``(n_samples, n_features)`` arrays.

    Normalising by the measured range (peak to peak) makes features of different sizes and units
    comparable: a bar centre that moves 10 cm and a hip that moves 2 m each count for what their
    error is *relative to their own motion*.
    """
    m = np.atleast_2d(np.asarray(measured, dtype=float))
    s = np.atleast_2d(np.asarray(simulated, dtype=float))
    if m.shape[0] == 1 and m.shape[1] > 1 and np.asarray(measured).ndim == 1:
        m, s = m.T, s.T
    if m.shape != s.shape:
        raise ValueError(f"measured {m.shape} and simulated {s.shape} must have the same shape")
    span = np.ptp(m, axis=0)
    if np.any(span <= 0):
        raise ValueError("a measured feature does not move (zero range): it cannot be scored relative to its motion")
    return 100.0 * np.sqrt(np.mean((s - m) ** 2, axis=0)) / span


def difference_score(measured, simulated, weights=None) -> float:
    """The difference score (%): the (weighted) mean of :func:`feature_scores`.

    ``weights`` (one per feature, default equal) are the modeller's choice the source chapter
    warns about: how much one feature's error is worth against another's.  Under 10 % is often
    sufficient (``002_…``); the score says nothing about *why* the rest is wrong.
    """
    f = feature_scores(measured, simulated)
    w = np.ones_like(f) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != f.shape or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"weights must be {f.shape[0]} non-negative numbers, not all zero")
    return float(np.sum(w * f) / np.sum(w))


def residual_tests(r, lags: int = 10, alpha: float = ALPHA) -> dict:
    """The paper's three questions about one residual series ``r`` (measured minus simulated):

    * **zero mean**: one-sample t-test of the mean (``mean``, ``mean_t``, ``mean_p``);
    * **randomness**: the Wald-Wolfowitz runs test on the signs about zero (``runs``, the number of
      runs, ``runs_expected``, ``runs_z``, ``runs_p``), statsmodels' ``runstest_1samp``;
    * **correlation**: the autocorrelation function (``acf``, lags 0..``lags``, statsmodels' ``acf``)
      and the Ljung-Box portmanteau test over ``lags`` lags (``ljung_box_q``, ``ljung_box_p``),
      statsmodels' ``acorr_ljungbox``.

    ``holds`` is True when none of the three rejects at ``alpha``: the residual looks like
    measurement noise.  ``tests/test_swing_fit.py`` checks the numbers against hand calculations.
    """
    from scipy import stats
    from statsmodels.sandbox.stats.runs import runstest_1samp
    from statsmodels.stats.diagnostic import acorr_ljungbox
    from statsmodels.tsa.stattools import acf

    r = np.asarray(r, dtype=float).ravel()
    if r.size < lags + 2 or not np.all(np.isfinite(r)):
        raise ValueError(f"need at least {lags + 2} finite residuals, got {r.size}")
    n = r.size
    t_stat, t_p = stats.ttest_1samp(r, 0.0)
    signs = r > 0.0
    n_pos, n_neg = int(signs.sum()), int(n - signs.sum())
    runs = int(1 + np.count_nonzero(signs[1:] != signs[:-1]))
    expected = 1.0 + 2.0 * n_pos * n_neg / n
    z, runs_p = runstest_1samp(r, cutoff=0.0, correction=False)
    lb = acorr_ljungbox(r, lags=[lags], return_df=True)
    q, lb_p = float(lb["lb_stat"].iloc[0]), float(lb["lb_pvalue"].iloc[0])
    out = {
        "n": n,
        "mean": float(r.mean()),
        "rms": float(np.sqrt(np.mean(r * r))),
        "mean_t": float(t_stat),
        "mean_p": float(t_p),
        "runs": runs,
        "runs_expected": float(expected),
        "runs_z": float(z),
        "runs_p": float(runs_p),
        "acf": acf(r, nlags=lags, fft=False),
        "ljung_box_q": q,
        "ljung_box_p": lb_p,
    }
    out["zero_mean"] = out["mean_p"] >= alpha
    out["random"] = out["runs_p"] >= alpha
    out["uncorrelated"] = out["ljung_box_p"] >= alpha
    out["holds"] = bool(out["zero_mean"] and out["random"] and out["uncorrelated"])
    return out


# ------------------------------------------------------------------------------------------------
# submodel by submodel (the swing paper's evaluation)
# ------------------------------------------------------------------------------------------------
#: which residual series speak for which submodel (the swing paper's assignment)
SUBMODELS = {
    "bar": ("bar_x", "bar_y"),
    "shoulder compliance": ("shoulder_bar_distance",),
    "joint torques": ("phi_s", "phi_h"),
    "gymnast model: hip and ankle": ("hip_x", "hip_y", "ankle_x", "ankle_y"),
    "gymnast model: segment lengths": ("torso_length", "leg_length"),
}
#: the paper's four submodels; the last row of :data:`SUBMODELS` is this book's addition: the
#: distances a rigid segment keeps whatever the torques, so that an error elsewhere in the model
#: (which moves every downstream position) cannot show in them
#: level of the binomial test that pools a submodel's series (see :func:`submodel_verdicts`)
POOLED_ALPHA = 0.01


def _line_angle(d):
    return np.unwrap(np.arctan2(d[:, 0], -d[:, 1]))


def submodel_residuals(t, measured, simulated):
    """Residuals (measured minus simulated) of every series of :data:`SUBMODELS` for one trial.

    ``measured`` and ``simulated`` are ``(n, 8)`` marker arrays (bar, shoulder, hip, ankle; x, y;
    m).  The shoulder-bar distance (m) tests the shoulder spring-damper; the joint angles (rad:
    shoulder, arm line -> torso line; hip, torso line -> leg line) test the joint torques; the hip
    and ankle positions test the gymnast's segment model, and so do the shoulder-hip and hip-ankle
    distances (``torso_length``, ``leg_length``, m), which a rigid segment keeps constant whatever
    drives it.  Returns a DataFrame with ``t``."""
    import pandas as pd

    out = {"t": np.asarray(t, float)}
    M, S = np.asarray(measured, float), np.asarray(simulated, float)
    for k, name in enumerate(("bar", "shoulder", "hip", "ankle")):
        out[f"{name}_x"] = M[:, 2 * k] - S[:, 2 * k]
        out[f"{name}_y"] = M[:, 2 * k + 1] - S[:, 2 * k + 1]
    dist = lambda A, i, j: np.hypot(A[:, 2 * j] - A[:, 2 * i], A[:, 2 * j + 1] - A[:, 2 * i + 1])
    out["shoulder_bar_distance"] = dist(M, 0, 1) - dist(S, 0, 1)
    out["torso_length"] = dist(M, 1, 2) - dist(S, 1, 2)
    out["leg_length"] = dist(M, 2, 3) - dist(S, 2, 3)

    def joints(A):
        arm, torso, legs = (_line_angle(A[:, 2 * (k + 1):2 * (k + 2)] - A[:, 2 * k:2 * (k + 1)]) for k in range(3))
        return torso - arm, legs - torso

    (ms, mh), (ss, sh) = joints(M), joints(S)
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi
    out["phi_s"] = wrap(ms - ss)
    out["phi_h"] = wrap(mh - sh)
    return pd.DataFrame(out)


def submodel_tests(residuals: dict, lags: int = 10):
    """:func:`residual_tests` for every series of every trial: ``residuals`` maps trial name ->
    :func:`submodel_residuals` frame.  One row per (submodel, series, trial)."""
    import pandas as pd

    rows = []
    for trial, frame in residuals.items():
        for sub, cols in SUBMODELS.items():
            for col in cols:
                r = residual_tests(frame[col].to_numpy(), lags=lags)
                rows.append({"submodel": sub, "series": col, "trial": trial, "mean": r["mean"], "rms": r["rms"],
                             "mean_p": r["mean_p"], "runs_z": r["runs_z"], "runs_p": r["runs_p"],
                             "lag1_acf": float(r["acf"][1]), "ljung_box_q": r["ljung_box_q"],
                             "ljung_box_p": r["ljung_box_p"]})
    return pd.DataFrame(rows)


def submodel_verdicts(tests, alpha: float = ALPHA, pooled_alpha: float = POOLED_ALPHA):
    """The paper's conclusion, submodel by submodel, from :func:`submodel_tests`.

    A submodel has several series (coordinates, trials).  If it holds, each test rejects each
    series with probability ``alpha`` by chance; the submodel is **flagged** for a property (zero
    mean, randomness, no correlation) when that test rejects more of its series than chance
    allows: the binomial probability of so many rejections is below ``pooled_alpha``.  A submodel
    whose errors are random, zero-mean and uncorrelated *holds*; correlated errors mean it does not."""
    import pandas as pd
    from scipy.stats import binom

    rows = []
    for sub in SUBMODELS:
        part = tests[tests["submodel"] == sub]
        n = len(part)
        # RMS in mm for positions and distances, mrad for the joint angles
        row = {"submodel": sub, "series": n, "rms_milli": 1e3 * float(np.sqrt(np.mean(part["rms"] ** 2)))}
        for prop, col in (("zero_mean", "mean_p"), ("random", "runs_p"), ("uncorrelated", "ljung_box_p")):
            k = int((part[col] < alpha).sum())
            p = float(binom.sf(k - 1, n, alpha)) if k > 0 else 1.0
            row[f"{prop}_rejected"] = f"{k}/{n}"
            row[f"{prop}_p"] = p
            row[prop] = p >= pooled_alpha
        row["holds"] = bool(row["zero_mean"] and row["random"] and row["uncorrelated"])
        rows.append(row)
    return pd.DataFrame(rows)
