"""Does a quadratic drag in the damping candidate take the loss off the hands' friction?  Noise-free fits.

For each lab session (``gymbar.lab.sweep.case(SEED)``) the session is made again without noise and
fitted by the base model and by the base model with the bar-damping candidate, once linear
(anisotropic viscous, ``fitting.ANISOTROPIC_DAMPING``, the diagnosis's candidate when this study
was run) and once with a quadratic drag besides (``fitting.MIXED_DAMPING``, the core's ``"mixed"``
law, the candidate since), both from one base fit (:func:`gymbar.lab.sessions.candidate_residuals`).  Each fit's
residual in noise units (the session's marker noise) and the shift of the hands' friction
coefficient it needed, in standard errors of its measurement: what the diagnosis's friction check
(``FRICTION_DEFICIT``) reads.  A slipping grip's session tells whether the drag would hide a slip.
Usage (about a minute per session on one core):

    .venv/bin/python tools/damping_law.py --out data/sweep/current/damping_law.json SEED [SEED ...]
"""
import time

import _study

from gymbar.analysis import fitting
from gymbar.lab import sweep
from gymbar.lab.sessions import candidate_residuals

STAMP = "tools/damping_law.py"
FRICTION = "hand.friction_coefficient"


def session(seed: int) -> dict:
    """One session's noise-free residuals (noise units), friction shifts (SE) and convergence."""
    t0 = time.perf_counter()
    c = sweep.case(seed)
    spec = sweep.session_spec(c)
    fits = candidate_residuals(spec, {"linear": fitting.ANISOTROPIC_DAMPING, "mixed": fitting.MIXED_DAMPING})
    return {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"], "outside": c["outside"],
            "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise,
            "residual_over_noise": {k: v["rms_m"] / spec.noise for k, v in fits.items()},
            "friction_shift_se": {k: v["shifts_se"][FRICTION] for k, v in fits.items()},
            "converged": {k: v["converged"] for k, v in fits.items()},
            "seconds": time.perf_counter() - t0}


def line(row: dict) -> str:
    r, f = row["residual_over_noise"], row["friction_shift_se"]
    what = " + ".join(row["hidden"] + row["outside"]) or row["kind"]
    return f"{row['seed']} ({what}, {row['laws']}): " + ", ".join(f"{k} {r[k]:.3f} (friction {f[k]:+.1f} SE)" for k in r)


def main(argv=None) -> int:
    return _study.run(__doc__, STAMP, session, line, argv)


if __name__ == "__main__":
    raise SystemExit(main())
