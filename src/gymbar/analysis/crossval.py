"""Leave-one-trial-out cross-validation of a fitted model, by the chord method.

For each trial the model's shared parameters (nuisance base values, skin markers, the causes'
parameters) and the other trials' initial states are refitted on the other trials alone; then only
the held-out trial's initial state is refitted, with the shared parameters fixed, and its residual
is the trial's *held-out* error.  The held-out gain of an extension is ``1 - sqrt(sum SS_ext /
sum SS_base)`` over the trials.

The refits start from the all-trial fit and take Gauss-Newton steps with its Jacobian (the *chord
method*: the Jacobian is not recomputed, the residual is): each fold's steps use only the other
trials' rows, so the held-out trial never enters its own fold's parameters; the start point is
shared by all folds, which the steps remove to first order.  Two steps for the fold, two for the
held-out initial state; each step is accepted only if it lowers the cost.  The same scheme,
linearised, is :func:`gymbar.analysis.null.heldout_gain`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CrossValidation", "cross_validate", "gain"]


@dataclass
class CrossValidation:
    """Held-out sums of squares (noise units) per trial, and the fold's shared parameters."""

    causes: tuple
    heldout_ss: dict
    fold_shared: list
    n: dict

    @property
    def heldout_rms(self) -> float:
        return float(np.sqrt(sum(self.heldout_ss.values()) / sum(self.n.values())))


def _steps(problem, z, J, rows, cols, trials, n_steps):
    """Chord-method Gauss-Newton steps on the residual rows ``rows`` over columns ``cols``."""
    A = J[np.ix_(rows, cols)]
    G = A.T @ A
    G += 1e-12 * np.trace(G) / len(G) * np.eye(len(G))
    z = z.copy()

    def residual_of(zz):
        full = np.concatenate([problem.trial_residual(tr, zz, k) if k in trials else np.zeros(0)
                               for k, tr in enumerate(problem.trials)] + [problem.prior_rows(zz)])
        return full

    blocks = problem.row_blocks()
    keep = np.concatenate([np.arange(blocks[k].start, blocks[k].stop) for k in sorted(trials)]
                          + [np.arange(blocks[-1].start, blocks[-1].stop)])
    pos = {int(r): i for i, r in enumerate(keep)}
    sel = np.array([pos[int(r)] for r in rows])
    r = residual_of(z)[sel]
    cost = float(r @ r)
    for _ in range(n_steps):
        try:
            dz = -np.linalg.solve(G, A.T @ r)
        except np.linalg.LinAlgError:
            break
        zt = z.copy()
        zt[cols] += dz
        rt = residual_of(zt)[sel]
        ct = float(rt @ rt)
        if not np.isfinite(ct) or ct >= cost:
            break
        z, r, cost = zt, rt, ct
    return z


def cross_validate(problem, fit, n_steps: int = 2) -> CrossValidation:
    """Leave-one-trial-out held-out errors of ``fit`` (a :class:`gymbar.analysis.fitting.Fit` of
    ``problem`` with its Jacobian)."""
    J = fit.jacobian
    blocks = problem.row_blocks()
    n_tr = len(problem.trials)
    shared = np.arange(problem.n_shared)
    states = [np.arange(problem.n_shared + 8 * k, problem.n_shared + 8 * (k + 1)) for k in range(n_tr)]
    prior_rows = np.arange(blocks[-1].start, blocks[-1].stop)
    held, folds, n = {}, [], {}
    for k, tr in enumerate(problem.trials):
        others = [i for i in range(n_tr) if i != k]
        rows = np.concatenate([np.arange(blocks[i].start, blocks[i].stop) for i in others] + [prior_rows])
        cols = np.concatenate([shared] + [states[i] for i in others])
        zf = _steps(problem, fit.z, J, rows, cols, set(others), n_steps)
        zh = _steps(problem, zf, J, np.arange(blocks[k].start, blocks[k].stop), states[k], {k}, n_steps)
        r = problem.trial_residual(tr, zh, k)
        held[tr.name] = float(r @ r)
        n[tr.name] = len(r)
        folds.append(zf[:problem.n_shared].copy())
    return CrossValidation(problem.causes, held, folds, n)


def gain(ext: CrossValidation, base: CrossValidation) -> float:
    """Held-out gain ``1 - RMS_heldout(ext) / RMS_heldout(base)`` (same trials, same rows)."""
    return 1.0 - float(np.sqrt(sum(ext.heldout_ss.values()) / sum(base.heldout_ss.values())))
