"""Check: the diagnosis's linearised null against a simulated one (a parametric bootstrap).

The diagnosis judges a candidate's held-out gain against its *linearised* null: noise drawn from the
session's noise model, pushed through the fit's Jacobian (and the angles' path) and the
cross-validation's normal equations (``gymbar.analysis.null``).  This script checks that shortcut
on one virtual-lab session with nothing hidden: it makes ``DRAWS`` new sessions from the fitted base
model itself (its simulated markers plus noise drawn from the same noise model), runs the whole
nonlinear pipeline on each (base fit from the session's starting guesses, each candidate fitted and
cross-validated), and compares each candidate's simulated gains with the linearised null's
quantiles.  It prints, per candidate, ``null_<cause>_linear_q50/q90`` and
``null_<cause>_simulated_q50/q90`` (held-out gain, %) and the fraction of simulated gains above the
linear 99 % quantile (``null_<cause>_above_q99``; 0.01 if the shortcut is right).

About 15 minutes on two cores (``DRAWS`` = 20).  Run: ``.venv/bin/python bench/bench_null.py``.
"""
from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from gymbar.analysis import crossval, diagnosis as dg
from gymbar.analysis.fitting import CANDIDATES, Problem, fit, prepare_trials
from gymbar.core.markers import MARKER_COLUMNS
from gymbar.lab.sessions import SessionSpec, make_session
from gymbar.session import Session, read_session

DRAWS = 20


def _gains(session, noise) -> dict:
    trials = prepare_trials(session)
    base_p = Problem(session.model, trials, (), noise)
    base_f, _ = dg.fit_base(base_p)
    base_cv = crossval.cross_validate(base_p, base_f)
    out = {}
    for cause in CANDIDATES:
        p = Problem(session.model, trials, (cause,), noise)
        z0 = dg._embed(base_p, base_f.z, p)
        cols = dg._cause_columns(p, cause)
        J0 = dg._embed_jacobian(base_p, base_f.jacobian, p, cols, p.jacobian(z0, columns=cols))
        f = fit(p, z0, max_iter=10, jacobian=J0, refresh=4)
        out[cause] = crossval.gain(crossval.cross_validate(p, f), base_cv)
    return out


def main() -> dict:
    rng = np.random.default_rng(7)
    with tempfile.TemporaryDirectory() as tmp:
        make_session(SessionSpec(seed=921, n_trials=5, rate=200.0, noise=0.002), Path(tmp) / "S")
        session = read_session(Path(tmp) / "S")
    d = dg.diagnose(session, quiet=True)
    base = d.base
    p, z = base.problem, base.fit.z
    simulated = {c: [] for c in CANDIDATES}
    for _ in range(DRAWS):
        frames = {}
        for k, tr in enumerate(p.trials):
            _, Y, _ = p.simulate(tr, z, k)
            sim = p.markers(tr, Y, z)                                   # rows from trial.first on
            M = copy.deepcopy(tr.markers)                               # frames before the start: as measured
            M[tr.first:] = sim + d.noise.draw(rng, len(sim), 8)
            frame = pd.DataFrame(M, columns=list(MARKER_COLUMNS))
            frame.insert(0, "t", tr.t)
            frames[tr.name] = frame
        boot = Session(session.path, session.model, frames)
        for cause, g in _gains(boot, d.noise).items():
            simulated[cause].append(g)
    out = {}
    for cause in CANDIDATES:
        lin = d.nulls[cause]
        sim = np.array(simulated[cause])
        out[f"null_{cause}_linear_q50"] = 100 * float(np.median(lin))
        out[f"null_{cause}_linear_q90"] = 100 * float(np.quantile(lin, 0.9))
        out[f"null_{cause}_simulated_q50"] = 100 * float(np.median(sim))
        out[f"null_{cause}_simulated_q90"] = 100 * float(np.quantile(sim, 0.9))
        out[f"null_{cause}_above_q99"] = float(np.mean(sim > np.quantile(lin, 0.99)))
    return out


if __name__ == "__main__":
    for key, value in main().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
