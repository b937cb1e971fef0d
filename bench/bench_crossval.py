"""Check: the diagnosis's linearised leave-one-trial-out cross-validation against true refits.

The held-out gain of every candidate rests on a shortcut (``gymbar.analysis.crossval``): each fold's
shared parameters take one Gauss-Newton step from the all-trial fit, on the all-trial Jacobian,
instead of being fitted again without the held-out trial.  This script checks that shortcut on one
virtual-lab session: it diagnoses the session, then for the base model and the models named by
``MODELS`` it refits every fold for real (the shared parameters and the other trials' initial
states on the other trials, from the all-trial fit; then the held-out trial's initial state alone)
and prints, per model, ``crossval_<model>_gain_linear`` and ``crossval_<model>_gain_refit``
(held-out gain over the base model, %), the largest relative difference of a fold's held-out sum
of squares (``crossval_<model>_fold_max_rel``), and the worst fold's refitted held-out sum of
squares over the mean of the model's folds (``crossval_<model>_worst_fold``).

The session is read test case 90085 (a two-pulse active shoulder and a spine bend, both about 4x
the noise; one of its five trials starts 0.9 s before the bottom, the others 0.3-0.55 s): there
the shoulder candidate on top of the spine gains -6 % because the fold without that trial moves the
shift's held step and the markers' offsets along the body by about 4 mm each, and the refits show
that this is what the refitted folds do too, not an artefact of the linearisation.

About 2 minutes on two cores.  Run: ``.venv/bin/python bench/bench_crossval.py``.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from gymbar.analysis import diagnosis as dg
from gymbar.analysis.fitting import Problem, fit
from gymbar.lab.sessions import make_session
from gymbar.lab.sweep import case, session_spec
from gymbar.session import read_session

SEED = 90085
MODELS = [("two_segment_torso",), ("two_segment_torso", "active_shoulder")]


def make(seed: int, folder: Path):
    make_session(session_spec(case(seed)), folder / "session", folder / "truth.json", overwrite=True)
    return read_session(folder / "session")


def refit_folds(session, D, model) -> list:
    """Held-out sums of squares (noise units) of every fold, refitted for real."""
    p, f = model.problem, model.fit
    n_tr = len(p.trials)
    states = lambda i: f.z[p.n_shared + 8 * i:p.n_shared + 8 * (i + 1)]
    out = []
    for k in range(n_tr):
        keep = [i for i in range(n_tr) if i != k]
        fold_p = Problem(session.model, [D.trials[i] for i in keep], p.causes, D.noise)
        fold = fit(fold_p, np.concatenate([f.z[:p.n_shared]] + [states(i) for i in keep]),
                   max_iter=dg.FIT_MAX_ITER, refresh=2, tol=dg.FIT_TOL)
        one = Problem(session.model, [D.trials[k]], p.causes, D.noise)
        held = fit(one, np.concatenate([fold.z[:p.n_shared], states(k)]), free=one.state_columns(),
                   max_iter=20, tol=dg.FIT_TOL)
        out.append(float(np.sum(held.residual[one.row_blocks()[0]] ** 2)))
    return out


def main() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        session = make(SEED, Path(tmp))
        D = dg.diagnose(session, quiet=True)
        res = {}
        for key in [()] + MODELS:
            m = D.models[key]
            res[key] = (np.array([m.cv.heldout_ss[tr.name] for tr in m.problem.trials]),
                        np.array(refit_folds(session, D, m)))
    base_lin, base_ref = res[()]
    out = {}
    for key in MODELS:
        lin, ref = res[key]
        name = "+".join(key)
        out[f"crossval_{name}_gain_linear"] = 100 * float(1 - np.sqrt(lin.sum() / base_lin.sum()))
        out[f"crossval_{name}_gain_refit"] = 100 * float(1 - np.sqrt(ref.sum() / base_ref.sum()))
        out[f"crossval_{name}_fold_max_rel"] = float(np.max(np.abs(lin - ref) / ref))
        out[f"crossval_{name}_worst_fold"] = float(np.max(ref) / np.mean(ref))
    return out


if __name__ == "__main__":
    for key, value in main().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
