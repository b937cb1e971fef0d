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
           "submodel_residuals", "submodel_tests", "submodel_verdicts", "series_arrays", "residual_statistics",
           "PROPERTIES", "SESSION_ALPHA", "NULL_DRAWS", "pooled_statistics", "submodel_null", "null_verdicts",
           "verdict_line"]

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
    """Angle of the line ``d`` (..., n, 2) from the downward vertical, unwrapped along the samples."""
    return np.unwrap(np.arctan2(d[..., 0], -d[..., 1]), axis=-1)


def series_arrays(measured, simulated) -> dict:
    """Every series of :data:`SUBMODELS` (measured minus simulated) from marker arrays of shape
    ``(..., n, 8)`` (bar, shoulder, hip, ankle; x, y; m): a dict of ``(..., n)`` arrays.  Leading
    axes broadcast, so that a stack of null draws is one call (:func:`submodel_null`)."""
    M, S = np.asarray(measured, float), np.asarray(simulated, float)
    out = {}
    for k, name in enumerate(("bar", "shoulder", "hip", "ankle")):
        out[f"{name}_x"] = M[..., 2 * k] - S[..., 2 * k]
        out[f"{name}_y"] = M[..., 2 * k + 1] - S[..., 2 * k + 1]

    def dist(A, i, j):
        return np.hypot(A[..., 2 * j] - A[..., 2 * i], A[..., 2 * j + 1] - A[..., 2 * i + 1])

    out["shoulder_bar_distance"] = dist(M, 0, 1) - dist(S, 0, 1)
    out["torso_length"] = dist(M, 1, 2) - dist(S, 1, 2)
    out["leg_length"] = dist(M, 2, 3) - dist(S, 2, 3)

    def joints(A):
        arm, torso, legs = (_line_angle(A[..., 2 * (k + 1):2 * (k + 2)] - A[..., 2 * k:2 * (k + 1)]) for k in range(3))
        return torso - arm, legs - torso

    (ms, mh), (ss, sh) = joints(M), joints(S)
    wrap = lambda x: (x + np.pi) % (2 * np.pi) - np.pi
    out["phi_s"] = wrap(ms - ss)
    out["phi_h"] = wrap(mh - sh)
    return out


def submodel_residuals(t, measured, simulated):
    """Residuals (measured minus simulated) of every series of :data:`SUBMODELS` for one trial.

    ``measured`` and ``simulated`` are ``(n, 8)`` marker arrays (bar, shoulder, hip, ankle; x, y;
    m).  The shoulder-bar distance (m) tests the shoulder spring-damper; the joint angles (rad:
    shoulder, arm line -> torso line; hip, torso line -> leg line) test the joint torques; the hip
    and ankle positions test the gymnast's segment model, and so do the shoulder-hip and hip-ankle
    distances (``torso_length``, ``leg_length``, m), which a rigid segment keeps constant whatever
    drives it.  Returns a DataFrame with ``t``."""
    import pandas as pd

    return pd.DataFrame({"t": np.asarray(t, float), **series_arrays(measured, simulated)})


def residual_statistics(R, lags: int = 10) -> dict:
    """The p-values of :func:`residual_tests` (``mean_p``: t-test of a zero mean; ``runs_p``: the
    Wald-Wolfowitz runs test on the signs, no continuity correction; ``ljung_box_p``: Ljung-Box over
    ``lags`` lags) for every series along the last axis of ``R`` at once: arrays of shape
    ``R.shape[:-1]``.  The same formulas as statsmodels' (``tests/test_swing_fit.py`` checks them
    against :func:`residual_tests`), vectorised for the null draws."""
    from scipy import stats

    R = np.asarray(R, float)
    n = R.shape[-1]
    mean = R.mean(axis=-1)
    sd = R.std(axis=-1, ddof=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = mean / (sd / np.sqrt(n))
    mean_p = 2.0 * stats.t.sf(np.abs(t), n - 1)
    pos = R >= 0.0
    n1 = pos.sum(axis=-1).astype(float)
    n2 = n - n1
    runs = 1.0 + np.count_nonzero(pos[..., 1:] != pos[..., :-1], axis=-1)
    mu = 1.0 + 2.0 * n1 * n2 / n
    var = 2.0 * n1 * n2 * (2.0 * n1 * n2 - n) / (n * n * (n - 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(var > 0, (runs - mu) / np.sqrt(np.where(var > 0, var, 1.0)), 0.0)
    runs_p = 2.0 * stats.norm.sf(np.abs(z))
    rc = R - mean[..., None]
    c0 = np.sum(rc * rc, axis=-1)
    q = np.zeros(R.shape[:-1])
    for k in range(1, lags + 1):
        rho = np.sum(rc[..., k:] * rc[..., :-k], axis=-1) / c0
        q += rho * rho / (n - k)
    q *= n * (n + 2.0)
    return {"mean_p": mean_p, "runs_p": runs_p, "ljung_box_p": stats.chi2.sf(q, lags)}


#: the three properties of a residual that holds, and the p-value that speaks for each
PROPERTIES = {"zero_mean": "mean_p", "random": "runs_p", "uncorrelated": "ljung_box_p"}
#: family-wise level of the null-calibrated verdicts (:func:`null_verdicts`): the chance that a
#: session whose model is right gets *any* submodel flagged
SESSION_ALPHA = 0.01
#: number of null draws (:func:`submodel_null`)
NULL_DRAWS = 1000


def pooled_statistics(series: list, lags: int = 10) -> dict:
    """Fisher's combination ``-2 sum log p`` of one property's p-values over a submodel's series and
    trials: ``series`` is a list (one per trial) of :func:`series_arrays` dicts; returns
    ``{(submodel, property): array}`` over any leading (draw) axes.  Large means the submodel's
    series depart from that property together; its distribution when nothing is wrong comes from
    :func:`submodel_null` (the series are not independent: x and y of a marker share the fit)."""
    stats_ = [{col: residual_statistics(arr, lags) for col, arr in trial.items()} for trial in series]
    out = {}
    for sub, cols in SUBMODELS.items():
        for prop, key in PROPERTIES.items():
            total = 0.0
            for trial in stats_:
                for col in cols:
                    total = total - 2.0 * np.log(np.maximum(trial[col][key], 1e-300))
            out[(sub, prop)] = total
    return out


def submodel_null(trials: list, noise_model, rng, draws: int = NULL_DRAWS, shared=None,
                  lags: int = 10, chunk: int = 100) -> dict:
    """The null distribution of :func:`pooled_statistics`: what the evaluation's statistics are when
    the model is right and the residual is measurement noise that the fit has partly absorbed.

    ``trials``: one ``(S, J)`` pair per trial, ``S`` the fitted simulation's markers ``(n, 8)`` (m)
    and ``J`` the Jacobian ``(8 n, p)`` of its flattened (row-major) markers in the trial's fitted
    parameters (:func:`gymbar.analysis.swing_fit.marker_jacobian`).  ``shared`` (optional): for
    measured values that every trial shares and that the fit moved within their uncertainty
    (:func:`gymbar.analysis.swing_fit.fit_shared`), the stacked Jacobian (``sum 8 n``, q; m per
    standard error, :func:`gymbar.analysis.swing_fit.value_jacobian`) of the markers in them: their
    prior rows are an identity, and their measurement error is drawn as one standard normal each
    (the same gymnast in every trial), so that the null is "the model is right, its values as
    measured, then refitted", not "the model is exact".  Noise: ``noise_model`` (:class:`gymbar.analysis.noise.NoiseModel`: level and filter,
    independent per coordinate).

    Linearised, as the diagnosis's null (:mod:`gymbar.analysis.null`): a draw ``e`` of the noise,
    the fit's shift ``J d`` that least squares (noise-weighted, with the prior rows) makes of it,
    the measured markers ``S + e`` and the refitted ``S + J d``; the statistics of the series
    between the two.  Returns ``{(submodel, property): array of draws}``."""
    sigma = noise_model.white_sd
    ns = [len(S) for S, _ in trials]
    rows = np.cumsum([0] + [8 * n for n in ns])
    cols = np.cumsum([0] + [J.shape[1] for _, J in trials])
    q = 0 if shared is None else shared.shape[1]
    A = np.zeros((rows[-1] + q, cols[-1] + q))
    for k, (_, J) in enumerate(trials):
        A[rows[k]:rows[k + 1], cols[k]:cols[k + 1]] = J / sigma
    if q:
        A[:rows[-1], cols[-1]:] = shared / sigma
        A[rows[-1]:, cols[-1]:] = np.eye(q)
    Q, _ = np.linalg.qr(A)
    out = {}
    for start in range(0, draws, chunk):
        m = min(chunk, draws - start)
        e = np.vstack([noise_model.draw(rng, n, 8 * m).reshape(n, 8, m).transpose(2, 0, 1).reshape(m, 8 * n).T
                       for n in ns])                                    # (sum 8n, m), m
        w = np.vstack([e / sigma, rng.standard_normal((q, m))]) if q else e / sigma
        shift = (Q @ (Q.T @ w))[:rows[-1]] * sigma                     # the fit's J d, m
        series = []
        for k, (S, _) in enumerate(trials):
            ek = e[rows[k]:rows[k + 1]].T.reshape(m, ns[k], 8)
            dk = shift[rows[k]:rows[k + 1]].T.reshape(m, ns[k], 8)
            series.append(series_arrays(S[None] + ek, S[None] + dk))
        for key, val in pooled_statistics(series, lags).items():
            out.setdefault(key, []).append(val)
    return {k: np.concatenate(v) for k, v in out.items()}


def null_verdicts(observed: dict, null: dict, alpha: float = SESSION_ALPHA):
    """Submodel verdicts calibrated against the null (:func:`submodel_null`), with the family-wise
    level ``alpha`` for the whole session.

    For each (submodel, property) the null p-value is the share of null draws whose statistic is at
    least the observed one.  Fifteen tests at ``alpha`` each would flag a correct model's session
    far more often than ``alpha``, so the p-values are adjusted by the min-p method over the same
    draws (Westfall and Young): the adjusted p of a test is the share of draws in which *some* test's
    null p-value is as small as its observed one.  A submodel **holds** when none of its three
    properties has an adjusted p below ``alpha``.  One row per submodel: the observed statistics,
    the null's ``1 - alpha`` quantiles, the p-values and ``holds``."""
    import pandas as pd

    keys = list(null)
    N = np.column_stack([null[k] for k in keys])                     # (draws, tests)
    B = N.shape[0]
    # each draw's null p-value of each test (its rank among the draws, from the top)
    order = np.argsort(-N, axis=0, kind="stable")
    ranks = np.empty_like(order)
    ranks[order, np.arange(N.shape[1])] = np.arange(1, B + 1)[:, None]
    p_draws = ranks / B
    min_p = p_draws.min(axis=1)
    rows = {}
    for j, key in enumerate(keys):
        obs = float(observed[key])
        p = (1.0 + np.count_nonzero(N[:, j] >= obs)) / (B + 1.0)
        p_adj = (1.0 + np.count_nonzero(min_p <= p)) / (B + 1.0)
        sub, prop = key
        row = rows.setdefault(sub, {"submodel": sub})
        row[f"{prop}_stat"] = obs
        row[f"{prop}_null_q"] = float(np.quantile(N[:, j], 1.0 - alpha))
        row[f"{prop}_p"] = float(p)
        row[f"{prop}_p_adjusted"] = float(p_adj)
        row[prop] = bool(p_adj >= alpha)
    for row in rows.values():
        row["holds"] = bool(all(row[prop] for prop in PROPERTIES))
    return pd.DataFrame(list(rows.values()))


def verdict_line(name: str, verdicts) -> str:
    """One sentence for a session from :func:`null_verdicts`: which submodels fail, and how."""
    failing = verdicts[~verdicts["holds"]]
    if failing.empty:
        return f"{name}: every submodel holds (no residual departs from the null at the session's 1 % level)"
    parts = []
    for _, row in failing.iterrows():
        how = [{"zero_mean": "not zero-mean", "random": "not random", "uncorrelated": "correlated"}[p]
               for p in PROPERTIES if not row[p]]
        parts.append(f"{row['submodel']} ({', '.join(how)})")
    return f"{name}: does not hold: " + "; ".join(parts)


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
