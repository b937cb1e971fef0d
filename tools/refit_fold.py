"""Is a diverged fold the linearisation's doing?  Refit one leave-one-trial-out fold exactly.

The diagnosis's cross-validation is linearised around the all-trial fit (``gymbar.analysis.crossval``).
For a lab session (``gymbar.lab.sweep.case(SEED)``) this script runs the diagnosis, then, for the base
model and for the model with CAUSE, refits every fold exactly: the shared parameters and the other
trials' initial states by Levenberg-Marquardt on the other trials, then the held-out trial's initial
state alone on its own frames.  It prints each trial's held-out sum of squares (noise units), exact
and linearised.  Usage (a few minutes on 2 cores):

    .venv/bin/python tools/refit_fold.py 130057 active_shoulder
"""
import sys
import tempfile
from pathlib import Path

import numpy as np

from gymbar.analysis import diagnosis as dg
from gymbar.analysis.fitting import Problem, fit
from gymbar.lab import sweep
from gymbar.lab.sessions import make_session
from gymbar.session import read_session


def exact_folds(m) -> dict:
    """Trial name -> exact held-out sum of squares of model ``m`` (a :class:`gymbar.analysis.diagnosis.Model`)."""
    p, f, ns = m.problem, m.fit, m.problem.n_shared
    out = {}
    for k, tr in enumerate(p.trials):
        others = [t for i, t in enumerate(p.trials) if i != k]
        pk = Problem(p.model, others, p.causes, p.noise)
        z0 = np.concatenate([f.z[:ns]] + [f.z[ns + 8 * i:ns + 8 * (i + 1)] for i in range(len(p.trials)) if i != k])
        fk = fit(pk, z0, max_iter=30, tol=1e-6)
        z = f.z.copy()
        z[:ns] = fk.z[:ns]
        fh = fit(p, z, free=np.arange(ns + 8 * k, ns + 8 * (k + 1)), max_iter=30, tol=1e-6, final_jacobian=False)
        r = p.trial_residual(tr, fh.z, k)
        out[tr.name] = float(r @ r)
    return out


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__)
        return 2
    seed, cause = int(args[0]), args[1]
    with tempfile.TemporaryDirectory() as tmp:
        spec = sweep.session_spec(sweep.case(seed))
        make_session(spec, Path(tmp) / "session", Path(tmp) / "truth.json")
        session = read_session(Path(tmp) / "session")
        d = dg.diagnose(session, quiet=True)
        print(f"seed {seed}: named {d.result['causes'] or 'nothing'}")
        for key in [(), (cause,)]:
            m = d.models[key]
            exact = exact_folds(m)
            print(f"{' + '.join(key) or 'base model'}:")
            for name, ss in exact.items():
                print(f"  {name}: held-out SS exact {ss:10.1f}, linearised {m.cv.heldout_ss[name]:10.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
