"""What the simulation gets wrong, and why: fit, look at the residuals, name the missing effect.

The method (the book's diagnosis chapter explains each choice and its thresholds):

1. **Prepare each trial** from the markers alone.  The shoulder and hip angles are computed from the
   marker lines (arm line bar->shoulder, torso line shoulder->hip, leg line hip->ankle) and
   smoothed by least-squares quintic splines with knots every :data:`KNOT_SPACING` s (as the kip
   paper prescribes its angles with 5th-order splines).  A reference time ``t_ref`` (the bottom of
   the swing: lowest shoulder relative to the bar) anchors the candidates' time profiles.
2. **Fit the base model** (angle drive: prescribed shoulder and hip angles) to every trial: its
   initial state (bar position and velocity, arm angle and rate, shoulder elongation and rate) by
   least squares on all marker coordinates.
3. **Fit each candidate extension** (:data:`CANDIDATES`), its parameters shared by all trials, the
   initial states per trial, then **cross-validate across trials**: leave one trial out, fit the
   extension on the others, refit only the held-out trial's initial state and measure its error.
   The held-out gain is ``1 - RMS_heldout(extended) / RMS_heldout(base)``.
4. **Decide**: the candidate with the largest held-out gain is a cause if that gain is at least
   :data:`MIN_GAIN` and it improved at least :data:`MIN_FOLD_FRACTION` of the held-out trials.  Then
   the same test is repeated for a second effect on top of the first.

The residual statistics (:func:`residual_statistics`) and the physical cross-correlations and
rigid-length checks (:func:`signatures`) describe what the base model gets wrong; they are reported
and drawn in the book, but the verdict rests on the held-out test, because output-error residuals
are coloured even when the model is right.

Nothing here reads anything but the session (``model.json`` and ``trials/*.csv``).
Units: SI (m, s, rad, N).
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline, PPoly
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from gymbar.core.codegen import compiled_model
from gymbar.core.markers import MARKER_COLUMNS, line_angle, lsq_spline as _lsq_spline, wrap_relative
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import default_split, model_parameters, parameter_vector
from gymbar.precision import pm
from gymbar.core.simulate import simulate_arrays
from gymbar.core.channels import Channels

KNOT_SPACING = 0.05      # s, knots of the angle-smoothing splines
MIN_GAIN = 0.03          # held-out RMS reduction needed to name a cause
MIN_FOLD_FRACTION = 0.8  # ... on at least this fraction of the held-out trials
FOLD_ITERATIONS = 8      # warm-started refits of a cross-validation fold
RTOL, ATOL = 1e-7, 1e-9  # integration tolerances of the fits
FAIL_RESIDUAL = 1.0      # m, residual of a frame whose simulation failed
E_REF = 0.05             # m, elongation at which the cubic shoulder's stiffening is expressed


# ------------------------------------------------------------------------------------------------
# trial preparation
# ------------------------------------------------------------------------------------------------
def lsq_spline(t, y, spacing=KNOT_SPACING, k=5):
    """:func:`gymbar.core.markers.lsq_spline` with the diagnosis's knot spacing by default."""
    return _lsq_spline(t, y, spacing, k)


@dataclass
class Trial:
    """One trial, prepared from its markers (times relative to the first frame)."""

    name: str
    t: np.ndarray
    markers: np.ndarray          # (n, 8) in MARKER_COLUMNS order, m
    phi_s: BSpline               # smoothed shoulder angle, rad (arm line -> torso line)
    phi_h: BSpline               # smoothed hip angle, rad (torso line -> leg line)
    theta_a: np.ndarray          # measured arm-line angle, rad
    t_ref: float                 # s, bottom of the swing
    x0: np.ndarray               # initial-state guess [x_b, y_b, theta_a, e, rates]
    base_channels: Channels = field(repr=False, default=None)
    spine: np.ndarray = field(repr=False, default=None)   # chord-implied spine bend, rad (equal split)
    coarse: np.ndarray = field(repr=False, default=None)  # frame indices ~every 10 ms (channel resampling)

    @property
    def n(self):
        return len(self.t)


def prepare_trial(name: str, frame, model: dict) -> Trial:
    t = frame["t"].to_numpy(float)
    t = t - t[0]
    M = frame[list(MARKER_COLUMNS)].to_numpy(float)
    B, S, H, K = M[:, 0:2], M[:, 2:4], M[:, 4:6], M[:, 6:8]
    th_a = line_angle(*(S - B).T)
    th_t = line_angle(*(H - S).T)
    th_l = line_angle(*(K - H).T)
    phi_s = lsq_spline(t, wrap_relative(th_t - th_a))
    phi_h = lsq_spline(t, wrap_relative(th_l - th_t))
    rel = lsq_spline(t, S[:, 1] - B[:, 1], spacing=0.1, k=3)(t)
    t_ref = float(t[int(np.argmin(rel))])
    # initial state: quadratic fit over the first 60 ms
    L_a = model["segments"]["arms"]["length"]
    e = np.hypot(*(S - B).T) - L_a
    m0 = max(int(np.searchsorted(t, 0.06)), 6)
    x0 = np.zeros(8)
    for i, y in enumerate([B[:, 0], B[:, 1], th_a, e]):
        c = np.polyfit(t[:m0], y[:m0], 2)
        x0[i], x0[4 + i] = c[2], c[1]
    trial = Trial(name, t, M, phi_s, phi_h, th_a, t_ref, x0)
    split = default_split(model["segments"]["torso"])
    trial.spine = spine_profile(trial, split["L_u"], split["L_w"])   # signs chosen later by the fit
    step = max(int(round(0.01 / np.median(np.diff(t)))), 1)
    idx = np.arange(0, len(t), step)
    trial.coarse = idx if idx[-1] == len(t) - 1 else np.append(idx, len(t) - 1)
    trial.base_channels = Channels.from_ppolys(["phi_s", "phi_h"],
                                               [PPoly.from_spline(phi_s), PPoly.from_spline(phi_h)])
    return trial


# ------------------------------------------------------------------------------------------------
# candidates
# ------------------------------------------------------------------------------------------------
def spine_magnitude(trial: "Trial", L_u: float, L_w: float) -> np.ndarray:
    """Spine bend |phi_p| (rad) implied by the measured shoulder-hip distance of a trial.

    A torso of two straight parts ``L_u``, ``L_w`` bent by ``phi`` has chord
    ``d^2 = L_u^2 + L_w^2 + 2 L_u L_w cos(phi)``.  The chord is smoothed first (least-squares cubic
    spline, knots every 0.1 s): near straight a small chord error maps to a large angle.
    """
    d = np.hypot(*(trial.markers[:, 4:6] - trial.markers[:, 2:4]).T)
    d = lsq_spline(trial.t, d, spacing=0.1, k=3)(trial.t)
    c = np.clip((d**2 - L_u**2 - L_w**2) / (2 * L_u * L_w), -1.0, 1.0)
    return np.arccos(c)


def spine_lobes(m: np.ndarray, floor: float = 0.5):
    """Split an |angle| series into lobes at its minima below ``floor`` x its peak; returns the
    start index of each lobe and each lobe's peak (rad)."""
    from scipy.signal import argrelmin

    starts = [0]
    if m.max() > 0:
        starts += [int(i) for i in argrelmin(m, order=max(len(m) // 20, 1))[0] if m[i] < floor * m.max()]
    bounds = starts + [len(m)]
    peaks = [float(m[a:b].max()) for a, b in zip(bounds[:-1], bounds[1:])]
    return starts, peaks


def spine_profile(trial: "Trial", L_u: float, L_w: float, signs=None, spacing: float = 0.15,
                  ridge: float = 5e-4) -> np.ndarray:
    """A smooth, signed spine angle (rad) whose chord matches the measured shoulder-hip distance.

    The chord gives only ``|phi_p|``, with a kink wherever the spine passes straight, and near
    straight a small chord error maps to a large angle (the chord is quadratic in the angle).  A
    prescribed angle needs smooth derivatives, so the angle is a cubic B-spline (knots every
    ``spacing`` s) fitted to the chord by least squares with a small ridge penalty (``ridge`` m of
    chord per rad of coefficient), started from the chord-implied magnitude with the sign ``signs[i]``
    on lobe ``i`` (:func:`spine_lobes`; default all +1).  The chord cannot see the signs: the
    candidate chooses them by the fit of the dynamics (:func:`choose_spine_signs`).
    """
    t = trial.t
    d = np.hypot(*(trial.markers[:, 4:6] - trial.markers[:, 2:4]).T)
    m = spine_magnitude(trial, L_u, L_w)
    starts, _ = spine_lobes(m)
    sign = np.ones_like(m)
    for start, sg in zip(starts, signs if signs is not None else [1.0] * len(starts)):
        sign[start:] = sg
    n_int = max(int(np.floor(t[-1] / spacing)), 1)
    knots = np.concatenate([[t[0]] * 4, np.linspace(t[0], t[-1], n_int + 1)[1:-1], [t[-1]] * 4])
    Bm = BSpline.design_matrix(t, knots, 3).toarray()
    c0 = np.linalg.lstsq(Bm, sign * m, rcond=None)[0]

    def chord(phi):
        return np.sqrt(L_u**2 + L_w**2 + 2 * L_u * L_w * np.cos(phi))

    def res(c):
        return np.concatenate([chord(Bm @ c) - d, ridge * c])

    def jac(c):
        phi = Bm @ c
        return np.vstack([(-L_u * L_w * np.sin(phi) / chord(phi))[:, None] * Bm, ridge * np.eye(len(c))])

    c = least_squares(res, c0, jac=jac, method="lm").x
    return Bm @ c


def choose_spine_signs(problem: "Problem", trials, start: "Fit", max_lobes: int = 3, min_peak: float = 0.08):
    """For each trial, the sign of each spine lobe that lets the two-segment model fit best.

    Lobes whose peak is below ``min_peak`` rad keep sign +1 (too small to matter or to tell);
    at most the ``max_lobes`` largest are searched (2**max_lobes patterns, each scored by refitting
    the trial's initial state for a few iterations).  The overall sign is searched too: it depends on
    the direction of the swing (a mirrored swing has mirrored angles).
    """
    import itertools

    P = problem.base_params
    for tr in trials:
        m = spine_magnitude(tr, P["L_u"], P["L_w"])
        starts, peaks = spine_lobes(m)
        order = [i for i in np.argsort(peaks)[::-1][:max_lobes] if peaks[i] >= min_peak]
        best = (np.inf, None)
        for pattern in itertools.product([1.0, -1.0], repeat=len(order)):
            signs = np.ones(len(starts))
            signs[order] = pattern
            tr.spine = spine_profile(tr, P["L_u"], P["L_w"], signs)
            f = fit(problem, [tr], shared0=np.array([1.0]), x0s=start.x0, fixed_shared=True, max_nfev=6)
            if f.ss[tr.name] < best[0]:
                best = (f.ss[tr.name], tr.spine)
        tr.spine = best[1]


@dataclass(frozen=True)
class Candidate:
    """A candidate extension: which model options, its shared parameters, their start and bounds."""

    cause: str
    names: tuple
    start: tuple
    lower: tuple
    upper: tuple
    scale: tuple
    units: tuple


def _bump(t, c, w):
    return np.exp(-(((t - c) / w) ** 2))


CANDIDATES = {
    "bar_damping": Candidate("bar_damping", ("bar_damping",), (50.0,), (0.0,), (1e4,), (100.0,), ("N s/m",)),
    "nonlinear_shoulder": Candidate("nonlinear_shoulder", ("stiffening_at_5cm",), (0.0,), (-0.9,), (20.0,), (0.1,),
                                    ("-",)),
    "active_shoulder": Candidate("active_shoulder", ("shift_m", "delay_s", "width_s"), (-0.002, 0.0, 0.15),
                                 (-0.1, -0.4, 0.04), (0.1, 0.4, 0.6), (0.005, 0.05, 0.05), ("m", "s", "s")),
    "two_segment_torso": Candidate("two_segment_torso", ("spine_scale",), (1.0,), (-2.0,), (2.0,), (0.1,), ("-",)),
}


class Problem:
    """The model of a set of causes applied to a set of trials: parameters, channels, residuals."""

    def __init__(self, model: dict, causes=()):
        self.model = model
        self.causes = tuple(causes)
        self.options = ModelOptions.with_extensions(self.causes)
        self.cm = compiled_model(self.options)
        self.candidates = [CANDIDATES[c] for c in self.causes]
        self.shared_names = [n for c in self.candidates for n in c.names]
        self.n_shared = len(self.shared_names)
        extra = default_split(model["segments"]["torso"]) if "two_segment_torso" in self.causes else {}
        self.base_params = model_parameters(model, **extra)
        self.k_s = self.base_params["k_s"]

    # -- shared parameters -> parameter vector and channels for one trial ------------------------
    def _split(self, shared):
        out, i = {}, 0
        for c in self.candidates:
            out[c.cause] = np.asarray(shared[i:i + len(c.names)], float)
            i += len(c.names)
        return out

    def params(self, shared) -> np.ndarray:
        values = dict(self.base_params)
        s = self._split(shared)
        if "bar_damping" in s:
            values["bar_damping"] = s["bar_damping"][0]
        if "nonlinear_shoulder" in s:
            values["shoulder_k3"] = s["nonlinear_shoulder"][0] * self.k_s / E_REF**2
        return parameter_vector(self.cm.param_names, values)

    def channels(self, trial: Trial, shared) -> Channels:
        s = self._split(shared)
        if "two_segment_torso" not in s and "active_shoulder" not in s:
            return trial.base_channels
        t = trial.t
        names = ["phi_s", "phi_h"]
        phi_s, phi_h = trial.phi_s(t), trial.phi_h(t)
        cols = {}
        if "two_segment_torso" in s:
            P = self.base_params
            phi_p = s["two_segment_torso"][0] * trial.spine
            beta = np.arctan2(P["L_w"] * np.sin(phi_p), P["L_u"] + P["L_w"] * np.cos(phi_p))
            cols["phi_s"] = phi_s - beta
            cols["phi_p"] = phi_p
            cols["phi_h"] = phi_h - phi_p + beta
        else:
            cols["phi_s"], cols["phi_h"] = phi_s, phi_h
        if "active_shoulder" in s:
            a, d, w = s["active_shoulder"]
            cols["u_s"] = a * _bump(t, trial.t_ref + d, w)
        names = list(self.cm.channels)
        return Channels.from_samples(names, t[trial.coarse], np.column_stack([cols[n][trial.coarse] for n in names]), k=5)

    # -- residuals --------------------------------------------------------------------------------
    def simulate(self, trial: Trial, shared, x0):
        X, Y, status = simulate_arrays(self.cm, self.params(shared), np.asarray(x0, float), trial.t,
                                       self.channels(trial, shared), RTOL, ATOL)
        return X, Y, status

    def trial_residuals(self, trial: Trial, shared, x0) -> np.ndarray:
        X, Y, status = self.simulate(trial, shared, x0)
        if status != 0 or not np.all(np.isfinite(Y[:, :8])):
            return np.full(trial.n * 8, FAIL_RESIDUAL)
        return (Y[:, :8] - trial.markers).ravel()


@dataclass
class Fit:
    causes: tuple
    shared: np.ndarray
    x0: dict                     # trial name -> initial state
    ss: dict                     # trial name -> sum of squared residuals (m^2)
    n: dict                      # trial name -> number of residuals
    nfev: int

    @property
    def rms(self) -> float:
        return float(np.sqrt(sum(self.ss.values()) / sum(self.n.values())))


def fit(problem: Problem, trials, shared0=None, x0s=None, fixed_shared=False, max_nfev=None) -> Fit:
    """Least-squares fit of the shared parameters (unless ``fixed_shared``) and every trial's
    initial state, all marker coordinates weighted equally."""
    ns = 0 if fixed_shared else problem.n_shared
    cands = problem.candidates
    if shared0 is None:
        shared0 = np.array([v for c in cands for v in c.start], float)
    shared0 = np.asarray(shared0, float)
    x0s = {tr.name: (tr.x0 if x0s is None or tr.name not in x0s else x0s[tr.name]) for tr in trials}
    lo_s = np.array([v for c in cands for v in c.lower], float)
    hi_s = np.array([v for c in cands for v in c.upper], float)
    sc_s = np.array([v for c in cands for v in c.scale], float)
    state_scale = np.array([0.01, 0.01, 0.01, 0.005, 0.05, 0.05, 0.1, 0.05])
    z0 = np.concatenate([np.clip(shared0, lo_s, hi_s)[:ns]] + [x0s[tr.name] for tr in trials])
    scale = np.concatenate([sc_s[:ns]] + [state_scale] * len(trials))
    lower = np.concatenate([lo_s[:ns]] + [np.full(8, -np.inf)] * len(trials))
    upper = np.concatenate([hi_s[:ns]] + [np.full(8, np.inf)] * len(trials))
    rows = [tr.n * 8 for tr in trials]
    offs = np.concatenate([[0], np.cumsum(rows)])
    sparsity = lil_matrix((offs[-1], len(z0)), dtype=int)
    for k, tr in enumerate(trials):
        sparsity[offs[k]:offs[k + 1], :ns] = 1
        sparsity[offs[k]:offs[k + 1], ns + 8 * k: ns + 8 * (k + 1)] = 1

    def unpack(z):
        shared = z[:ns] if ns else shared0
        return shared, [z[ns + 8 * k: ns + 8 * (k + 1)] for k in range(len(trials))]

    def fun(z):
        shared, xs = unpack(z)
        return np.concatenate([problem.trial_residuals(tr, shared, x) for tr, x in zip(trials, xs)])

    # work in scaled variables so finite-difference steps and trust regions are sensible
    def fun_scaled(y):
        return fun(z0 + y * scale)

    y_lo = (lower - z0) / scale
    y_hi = (upper - z0) / scale
    res = least_squares(fun_scaled, np.zeros_like(z0), jac_sparsity=sparsity, bounds=(y_lo, y_hi),
                        method="trf", diff_step=1e-4, x_scale=1.0, xtol=1e-6, ftol=1e-7, gtol=1e-8,
                        max_nfev=max_nfev or 40)
    z = z0 + res.x * scale
    shared, xs = unpack(z)
    r = res.fun
    ss = {tr.name: float(np.sum(r[offs[k]:offs[k + 1]] ** 2)) for k, tr in enumerate(trials)}
    n = {tr.name: int(rows[k]) for k, tr in enumerate(trials)}
    return Fit(problem.causes, np.array(shared, float), {tr.name: x for tr, x in zip(trials, xs)}, ss, n,
               int(res.nfev))


# ------------------------------------------------------------------------------------------------
# cross-validation and the decision
# ------------------------------------------------------------------------------------------------
@dataclass
class Evaluation:
    causes: tuple
    full: Fit
    heldout_ss: dict             # trial -> held-out SS (m^2)
    fold_shared: list            # shared parameters fitted without each trial
    seconds: float

    def heldout_rms(self, n) -> float:
        return float(np.sqrt(sum(self.heldout_ss.values()) / sum(n.values())))


def evaluate(problem: Problem, trials, start: Fit | None = None, progress=None) -> Evaluation:
    """Fit on all trials, then leave each trial out: refit the shared parameters on the others
    (warm-started), and refit only the held-out trial's initial state with them fixed."""
    t0 = time.perf_counter()
    shared0 = None
    x0s = start.x0 if start is not None else None
    if start is not None and len(start.shared):
        # warm start: the causes already fitted keep their values, a new one starts at its default
        own = {c: list(CANDIDATES[c].start) for c in problem.causes}
        i = 0
        for c in start.causes:
            k = len(CANDIDATES[c].names)
            own[c] = list(start.shared[i:i + k])
            i += k
        shared0 = np.array([v for c in problem.causes for v in own[c]], float)
    full = fit(problem, trials, shared0=shared0, x0s=x0s)
    heldout, folds = {}, []
    if problem.n_shared == 0:
        heldout = dict(full.ss)
    else:
        for k, tr in enumerate(trials):
            others = [o for o in trials if o is not tr]
            f = fit(problem, others, shared0=full.shared, x0s=full.x0, max_nfev=FOLD_ITERATIONS)
            h = fit(problem, [tr], shared0=f.shared, x0s=full.x0, fixed_shared=True, max_nfev=FOLD_ITERATIONS)
            heldout[tr.name] = h.ss[tr.name]
            folds.append(f.shared)
            if progress:
                progress(f"    fold {k + 1}/{len(trials)}")
    return Evaluation(problem.causes, full, heldout, folds, time.perf_counter() - t0)


def jackknife(folds):
    """Jackknife standard error of the shared parameters from the leave-one-out fits."""
    if not folds:
        return np.zeros(0)
    F = np.array(folds)
    n = len(F)
    return np.sqrt((n - 1) / n * np.sum((F - F.mean(axis=0)) ** 2, axis=0))


def _say(msg, quiet):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


@dataclass
class Diagnosis:
    result: dict                 # the contract's RESULT.json content
    trials: list
    base: Evaluation
    evaluations: dict            # tuple of causes -> Evaluation
    final: Evaluation
    noise_m: float
    seconds: float


def gain(ev: Evaluation, ref: Evaluation, n) -> float:
    return 1.0 - ev.heldout_rms(n) / ref.heldout_rms(n)


#: a held-out trial counts as improved only if its sum of squares drops by more than this fraction
#: (a tie rule: a candidate that changes nothing must not count 4/5 on one CPU and 5/5 on another)
FOLD_MARGIN = 1e-3


def folds_improved(ev: Evaluation, ref: Evaluation) -> int:
    return int(sum(ev.heldout_ss[k] < (1.0 - FOLD_MARGIN) * ref.heldout_ss[k] for k in ref.heldout_ss))


def noise_level(trials) -> float:
    """Marker noise (m) estimated from the data alone: the spread of the leg length |hip - ankle|,
    rigid under every hypothesis, about its smooth trend, divided by sqrt(2) (two markers)."""
    devs = []
    for tr in trials:
        d = np.hypot(*(tr.markers[:, 6:8] - tr.markers[:, 4:6]).T)
        devs.append(d - lsq_spline(tr.t, d, spacing=0.25, k=3)(tr.t))
    return float(np.std(np.concatenate(devs)) / np.sqrt(2.0))


def _smooth_deviation_ss(t, y, spacing=0.1):
    """Sum of squares of a series' smooth part about its mean (least-squares cubic spline)."""
    sm_ = lsq_spline(t, y, spacing=spacing, k=3)(t)
    return float(np.sum((sm_ - sm_.mean()) ** 2))


def rigid_torso_ratio(trials) -> float:
    """How much more the shoulder-hip distance varies, smoothly, than the hip-ankle distance.

    Both are distances between two noisy markers with the same measurement process; the legs are
    rigid under every hypothesis, the torso under every one but ``two_segment_torso``.  Under a rigid
    torso the ratio is about 1 (an F-like ratio of two noise variances); a bending spine raises it.
    """
    num = den = 0.0
    for tr in trials:
        S, H, K = tr.markers[:, 2:4], tr.markers[:, 4:6], tr.markers[:, 6:8]
        num += _smooth_deviation_ss(tr.t, np.hypot(*(H - S).T))
        den += _smooth_deviation_ss(tr.t, np.hypot(*(K - H).T))
    return num / den if den > 0 else np.inf


#: a torso whose shoulder-hip distance varies this many times more than the leg length is bending
TORSO_RATIO = 4.0


#: a second cause must explain at least this share of the base model's excess over the noise
SECOND_SHARE = 0.2


def _evaluate_candidate(model, trials, key, start):
    problem = Problem(model, key)
    spines = None
    if "two_segment_torso" in key and "two_segment_torso" not in start.causes:
        choose_spine_signs(problem, trials, start)
        spines = {tr.name: tr.spine for tr in trials}
    return evaluate(problem, trials, start=start), spines


_POOL_ARGS = None


def _pool_job(key):
    model, trials, start = _POOL_ARGS
    return _evaluate_candidate(model, trials, key, start)


def _run_candidates(model, trials, keys, start, workers):
    """Evaluate candidate cause sets, in ``workers`` forked processes when more than one."""
    global _POOL_ARGS
    if workers <= 1 or len(keys) == 1:
        return [_evaluate_candidate(model, trials, k, start) for k in keys]
    import multiprocessing as mp

    _POOL_ARGS = (model, trials, start)
    ctx = mp.get_context("fork")
    with ctx.Pool(min(workers, len(keys))) as pool:
        return pool.map(_pool_job, keys, chunksize=1)


def diagnose(session, quiet: bool = False, max_causes: int = 2, workers: int | None = None) -> Diagnosis:
    """Run the whole diagnosis on a :class:`gymbar.session.Session`."""
    t_start = time.perf_counter()
    import os

    workers = workers or min(2, os.cpu_count() or 1)
    model = session.model
    trials = [prepare_trial(name, df, model) for name, df in session.trials.items()]
    n = {tr.name: tr.n * 8 for tr in trials}
    _say(f"diagnose: {len(trials)} trials, {sum(tr.n for tr in trials)} frames", quiet)
    base = evaluate(Problem(model, ()), trials)
    _say(f"  base model: RMS {1000 * base.full.rms:.2f} mm ({base.seconds:.1f} s)", quiet)
    evaluations = {(): base}
    torso_ratio = rigid_torso_ratio(trials)
    _say(f"  rigid-torso check: shoulder-hip length varies {torso_ratio:.1f} x the leg length "
         f"({'bending' if torso_ratio > TORSO_RATIO else 'rigid'})", quiet)
    causes: tuple = ()
    current = base
    candidates_out = []
    noise = noise_level(trials)
    n_total = sum(n.values())
    base_excess = sum(base.heldout_ss.values()) - n_total * noise**2
    while len(causes) < max_causes:
        # a second round tries only what could explain something on its own in the first
        todo = [c for c in CANDIDATES if c not in causes
                and (not causes or gain(evaluations[(c,)], base, n) >= MIN_GAIN)
                and (c != "two_segment_torso" or torso_ratio > TORSO_RATIO or not causes)]
        if not todo:
            break
        keys = [causes + (c,) for c in todo]
        _say(f"  candidates: {', '.join(' + '.join(k) for k in keys)} ({workers} processes) ...", quiet)
        outs = _run_candidates(model, trials, keys, current.full, workers)
        round_evals = {}
        for c, key, (ev, spines) in zip(todo, keys, outs):
            if spines is not None and torso_ratio > TORSO_RATIO:
                for tr in trials:
                    tr.spine = spines[tr.name]
            evaluations[key] = ev
            round_evals[c] = ev
            _say(f"    {' + '.join(key):40s} RMS {1000 * ev.full.rms:6.2f} mm, held-out gain "
                 f"{100 * gain(ev, current, n):+6.1f} % ({folds_improved(ev, current)}/{len(trials)} trials better,"
                 f" {ev.seconds:.1f} s)", quiet)
        if not causes:
            for cause, ev in round_evals.items():
                candidates_out.append({"cause": cause, "rms_m": ev.full.rms,
                                       "score": 100.0 * gain(ev, base, n),
                                       "heldout_rms_m": ev.heldout_rms(n),
                                       "trials_improved": folds_improved(ev, base),
                                       "parameters": _named(ev), "uncertainty": _named(ev, se=True)})
        eligible = {c: e for c, e in round_evals.items()
                    if c != "two_segment_torso" or torso_ratio > TORSO_RATIO}
        if "two_segment_torso" in eligible:
            best = "two_segment_torso"   # direct kinematic evidence first
        elif eligible:
            best = max(eligible, key=lambda c: gain(eligible[c], current, n))
        else:
            break
        ev = round_evals[best]
        explained = sum(current.heldout_ss.values()) - sum(ev.heldout_ss.values())
        share = explained / base_excess if base_excess > 0 else 0.0
        accept = gain(ev, current, n) >= MIN_GAIN and folds_improved(ev, current) >= MIN_FOLD_FRACTION * len(trials)
        if causes:
            accept = accept and share >= SECOND_SHARE
        if not accept:
            break
        causes = causes + (best,)
        current = ev
    result = {
        "causes": list(causes),
        "baseline": {"rms_m": base.full.rms},
        "extended": {"rms_m": current.full.rms},
        "heldout_gain": gain(current, base, n) if causes else 0.0,
        "candidates": candidates_out,
        "noise_m": noise,
        "extension_parameters": _named(current) if causes else {},
        "extension_uncertainty": _named(current, se=True) if causes else {},
        "residual_rms_over_noise": current.full.rms / noise if noise > 0 else None,
        "rigid_torso_ratio": torso_ratio,
    }
    seconds = time.perf_counter() - t_start
    result["seconds"] = seconds
    return Diagnosis(result, trials, base, evaluations, current, noise, seconds)


def _named(ev: Evaluation, se: bool = False) -> dict:
    names = [n for c in ev.causes for n in CANDIDATES[c].names]
    values = jackknife(ev.fold_shared) if se else ev.full.shared
    return {name: float(v) for name, v in zip(names, values)}


def report(d: Diagnosis) -> str:
    r = d.result
    lines = [f"trials: {len(d.trials)}; noise estimated from the data: {1000 * d.noise_m:.2f} mm",
             f"base model RMS: {1000 * r['baseline']['rms_m']:.2f} mm",
             "candidates (fitted on all trials; held-out gain over the base model):"]
    for c in r["candidates"]:
        lines.append(f"  {c['cause']:20s} RMS {1000 * c['rms_m']:6.2f} mm  held-out gain {c['score']:+6.1f} %  "
                     f"({c['trials_improved']}/{len(d.trials)} trials better)")
    if r["causes"]:
        lines.append(f"verdict: missing effect(s): {', '.join(r['causes'])}")
        lines.append(f"extended model RMS: {1000 * r['extended']['rms_m']:.2f} mm; "
                     f"held-out gain {100 * r['heldout_gain']:.1f} %")
        for k, v in r["extension_parameters"].items():
            lines.append(f"  {k} = {pm(v, r['extension_uncertainty'][k], group=False)} (jackknife SE)")
    else:
        lines.append(f"verdict: nothing is missing: no candidate gains {100 * MIN_GAIN:.0f} % on held-out trials")
    lines.append(f"remaining RMS / noise: {r['residual_rms_over_noise']:.2f}; time {d.seconds:.1f} s")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------
# what the fitted model gets wrong: residual traces, statistics, physical signatures
# ------------------------------------------------------------------------------------------------
def residual_frame(problem: Problem, trial: Trial, fitted: Fit):
    """Per-frame residuals (simulated - measured, m) of one trial with the physical quantities the
    model computes alongside: a DataFrame with ``t``, ``r_<marker coordinate>``, the residual of the
    bar-shoulder distance ``r_arm_length``, and ``bar_force`` (N), ``elongation`` (m), ``phi_s``,
    ``phi_h`` (rad) and their rates (rad/s)."""
    import pandas as pd

    X, Y, status = problem.simulate(trial, fitted.shared, fitted.x0[trial.name])
    if status != 0:
        raise RuntimeError(f"simulation of trial {trial.name} failed")
    sim, meas = Y[:, :8], trial.markers
    out = {"t": trial.t}
    for j, col in enumerate(MARKER_COLUMNS):
        out["r_" + col] = sim[:, j] - meas[:, j]
    arm = lambda M: np.hypot(M[:, 2] - M[:, 0], M[:, 3] - M[:, 1])
    out["r_arm_length"] = arm(sim) - arm(meas)
    torso = lambda M: np.hypot(M[:, 4] - M[:, 2], M[:, 5] - M[:, 3])
    out["r_torso_length"] = torso(sim) - torso(meas)
    names = problem.cm.output_names
    out["bar_force"] = Y[:, names.index("contact_force")]
    out["elongation"] = X[:, 3]
    for name, spl in (("phi_s", trial.phi_s), ("phi_h", trial.phi_h)):
        out[name] = spl(trial.t)
        out[name + "_rate"] = spl(trial.t, 1)
    return pd.DataFrame(out)


def residual_statistics(r: np.ndarray, lags: int = 10) -> dict:
    """Mean, RMS, lag-1 autocorrelation, Ljung-Box p-value (``lags`` lags) and the runs test's z and
    p-value (signs about zero) of a residual series, with statsmodels' implementations."""
    from statsmodels.sandbox.stats.runs import runstest_1samp
    from statsmodels.stats.diagnostic import acorr_ljungbox

    r = np.asarray(r, float)
    lb = acorr_ljungbox(r, lags=[lags], return_df=True)
    z, p_runs = runstest_1samp(r, cutoff=0.0, correction=False)
    rc = r - r.mean()
    ac1 = float(np.sum(rc[1:] * rc[:-1]) / np.sum(rc * rc)) if np.any(rc) else 0.0
    return {"mean_m": float(r.mean()), "rms_m": float(np.sqrt(np.mean(r**2))), "lag1_autocorrelation": ac1,
            "ljung_box_p": float(lb["lb_pvalue"].iloc[0]), "runs_z": float(z), "runs_p": float(p_runs)}


PHYSICAL = ("bar_force", "elongation", "phi_s", "phi_h", "phi_s_rate", "phi_h_rate")


def physical_correlations(frames, residual: str = "r_arm_length") -> dict:
    """Correlation of a residual with each physical quantity, pooled over trials (each trial's
    series centred first).  A model that lacks an effect leaves residuals that follow the quantity
    the effect depends on; measurement noise follows none of them."""
    r = np.concatenate([f[residual].to_numpy() - f[residual].mean() for f in frames])
    out = {}
    for q in PHYSICAL:
        v = np.concatenate([f[q].to_numpy() - f[q].mean() for f in frames])
        out[q] = float(np.sum(r * v) / np.sqrt(np.sum(r * r) * np.sum(v * v)))
    return out
