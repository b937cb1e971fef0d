"""Leave-one-trial-out cross-validation of a fitted model, linearised around the fit.

For each trial the model's shared parameters (nuisance base values, skin markers, the causes'
parameters) and the other trials' initial states are refitted on the other trials alone (and the
priors); then only the held-out trial's initial state is refitted, with the shared parameters
fixed, and its residual is the trial's *held-out* error.  The held-out gain of an extension is
``1 - sqrt(sum SS_ext / sum SS_base)`` over the trials.

The refits are Gauss-Newton steps from the all-trial fit with its Jacobian, taken exactly, not
simulated (the *approximate* leave-one-out of the statistics literature).  Simulating each fold's
step and keeping it only if it lowered the fold's cost, as an earlier version did, made the
verdict chaotic: a fold whose step was refused kept parameters fitted with its held-out trial, and
whether it was refused depended on rounding.  Linearised, the held-out error is a smooth,
deterministic function of the fit, and it is the very operator the null pushes its noise draws
through (:func:`gymbar.analysis.null.heldout_gain`): observed gain and null are computed alike.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CrossValidation", "DIVERGED", "heldout_ss", "cross_validate", "gain", "gain_ss", "trimmed_gain",
           "trimmed_gain_ss", "diverged_folds"]

#: a fold *diverged* when its held-out sum of squares exceeds this many times the reference model's
#: on the same trial (:func:`diverged_folds`)
DIVERGED = 10.0


@dataclass
class CrossValidation:
    """Held-out sums of squares (noise units) per trial, and the fold's shared parameters."""

    causes: tuple
    heldout_ss: dict
    n: dict

    @property
    def heldout_rms(self) -> float:
        return float(np.sqrt(sum(self.heldout_ss.values()) / sum(self.n.values())))

    def heldout_rms_by_trial(self) -> dict:
        """Held-out RMS (noise units) of each trial, by name."""
        return {k: float(np.sqrt(v / self.n[k])) for k, v in self.heldout_ss.items()}


def heldout_ss(J: np.ndarray, blocks: list, shared: np.ndarray, states: list, e: np.ndarray) -> np.ndarray:
    """Linearised leave-one-trial-out sums of squares of residual ``e`` (rows x columns, data rows
    then optionally prior rows) for a model with Jacobian ``J``: for each trial, the columns
    ``shared`` and the other trials' initial states (``states[k]``: trial ``k``'s columns) take the
    Gauss-Newton step on the other trials' rows and the prior rows; the held-out trial's residual
    is moved by it; then only its own initial state takes its step on its own rows.  ``blocks``:
    the row slice of each trial, then of the priors.  Prior rows that ``e`` lacks count with residual
    zero (they still hold the fit).  Returns shape (trials, columns of ``e``).

    Every fold's normal equations are the whole data's minus the held-out trial's (the Gram matrices
    ``J'J`` and ``J'e`` are computed once), so a fold costs a small solve, not a fit."""
    e2 = e if e.ndim > 1 else e[:, None]
    trial_blocks = blocks[:-1]
    shared = np.asarray(shared, int)
    all_cols = np.concatenate([shared] + [np.asarray(s, int) for s in states])
    Jc = J[:, all_cols]
    index = {int(c): i for i, c in enumerate(all_cols)}
    G = Jc.T @ Jc                                   # data and prior rows
    Ge = np.zeros((len(all_cols), e2.shape[1]))
    per_G, per_Ge = [], []
    for b in trial_blocks:
        Jb = Jc[b]
        per_G.append(Jb.T @ Jb)
        per_Ge.append(Jb.T @ e2[b])
        Ge += per_Ge[-1]
    prior = blocks[-1]
    if e2.shape[0] > prior.start:                   # the prior rows' residual (or noise)
        Ge += Jc[prior].T @ e2[prior]
    sh_idx = np.array([index[int(c)] for c in shared], int)
    out = np.zeros((len(trial_blocks), e2.shape[1]))
    for k, held in enumerate(trial_blocks):
        idx = np.concatenate([sh_idx] + [np.array([index[int(c)] for c in states[i]], int)
                                         for i in range(len(states)) if i != k])
        A = (G - per_G[k])[np.ix_(idx, idx)]
        rhs = (Ge - per_Ge[k])[idx]
        coef = np.linalg.solve(A + 1e-12 * np.trace(A) / len(A) * np.eye(len(A)), rhs)
        pred = e2[held] - Jc[held][:, sh_idx] @ coef[:len(sh_idx)]
        S = Jc[held][:, [index[int(c)] for c in states[k]]]
        # least squares: a trial whose own state leaves a direction unseen (a singular S'S) takes no step in it
        c2 = np.linalg.lstsq(S, pred, rcond=None)[0]
        r = pred - S @ c2
        out[k] = np.sum(r * r, axis=0)
    return out


def cross_validate(problem, fit) -> CrossValidation:
    """Leave-one-trial-out held-out errors of ``fit`` (a :class:`gymbar.analysis.fitting.Fit` of
    ``problem`` with its Jacobian), linearised around the fit (:func:`gymbar.analysis.null.heldout_ss`)."""
    blocks = problem.row_blocks()
    n_tr = len(problem.trials)
    shared = np.arange(problem.n_shared)
    states = [problem.trial_columns(k) for k in range(n_tr)]
    ss = heldout_ss(fit.jacobian, blocks, shared, states, fit.residual)[:, 0]
    held = {tr.name: float(v) for tr, v in zip(problem.trials, ss)}
    n = {tr.name: int(blocks[k].stop - blocks[k].start) for k, tr in enumerate(problem.trials)}
    return CrossValidation(problem.causes, held, n)


def gain_ss(ext_ss: np.ndarray, base_ss: np.ndarray) -> np.ndarray:
    """The held-out gain ``1 - sqrt(sum SS_ext / sum SS_base)`` from the per-trial held-out sums of
    squares, shape (trials,) or (trials, draws) (a null's draws,
    :func:`gymbar.analysis.null.heldout_ss_pair`); returns a float or one gain per draw.  The one
    formula of the pooled gain: :func:`gain` and the null's draws both go through it."""
    ext = np.asarray(ext_ss, float)
    base = np.asarray(base_ss, float)
    return 1.0 - np.sqrt(ext.sum(axis=0) / base.sum(axis=0))


def gain(ext: CrossValidation, base: CrossValidation) -> float:
    """Held-out gain ``1 - RMS_heldout(ext) / RMS_heldout(base)`` (same trials, same rows):
    :func:`gain_ss` of the two cross-validations' per-trial sums of squares."""
    names = list(base.heldout_ss)
    return float(gain_ss(np.array([ext.heldout_ss[k] for k in names]),
                         np.array([base.heldout_ss[k] for k in names])))


def trimmed_gain_ss(ext_ss: np.ndarray, base_ss: np.ndarray) -> np.ndarray:
    """The held-out gain with the fold that the extension predicts worst, relative to the base, left
    out: ``1 - sqrt(sum SS_ext / sum SS_base)`` over the other trials.  ``ext_ss``, ``base_ss``: the
    per-trial held-out sums of squares, shape (trials,) or (trials, draws) (a null's draws,
    :func:`gymbar.analysis.null.heldout_ss_pair`); returns a float or one gain per draw.

    Recorded beside :func:`gain`, not used by the decision rules: a trial that starts near the
    handstand or swings up towards it is predicted from the other trials' parameters with an error
    that can exceed the base model's tenfold (:func:`diverged_folds`; an exact refit of the fold
    diverges too), and one such fold decides the pooled gain.  Left out for observed gain and null alike, it is a statistic
    whose threshold is its own null's quantile; one lone fold cannot decide it.  Sessions of fewer
    than three trials keep every fold."""
    ext = np.asarray(ext_ss, float)
    base = np.asarray(base_ss, float)
    if ext.shape[0] < 3:
        return gain_ss(ext, base)
    worst = np.argmax(ext / base, axis=0)
    keep = np.ones(ext.shape, bool)
    if ext.ndim == 1:
        keep[worst] = False
    else:
        keep[worst, np.arange(ext.shape[1])] = False
    return 1.0 - np.sqrt(np.where(keep, ext, 0.0).sum(axis=0) / np.where(keep, base, 0.0).sum(axis=0))


def trimmed_gain(ext: CrossValidation, base: CrossValidation) -> float:
    """:func:`trimmed_gain_ss` of two cross-validations on the same trials."""
    names = list(base.heldout_ss)
    return float(trimmed_gain_ss(np.array([ext.heldout_ss[k] for k in names]),
                                 np.array([base.heldout_ss[k] for k in names])))


def diverged_folds(ext: CrossValidation, ref: CrossValidation, factor: float = DIVERGED) -> dict:
    """The folds of ``ext`` whose held-out sum of squares exceeds ``factor`` (:data:`DIVERGED`) times
    ``ref``'s on the same trial: trial name -> the ratio.  Such a fold predicts its trial far worse
    than the model it is compared with: typically a trial that swings up towards the handstand, whose
    prediction from the other trials' parameters goes over the top or falls back (calibration case
    10045: a true refit of that fold diverged too).  One such fold dominates :func:`gain` (a sum over
    the trials).  Reported, not acted on: the decision rules use the gain as it is."""
    return {k: float(v / ref.heldout_ss[k]) for k, v in ext.heldout_ss.items()
            if ref.heldout_ss.get(k, 0.0) > 0.0 and v > factor * ref.heldout_ss[k]}
