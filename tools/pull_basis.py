"""Can the shoulder-pull candidate follow the lab's pulls at all?  Noise-free fits with three bases.

For each lab session (``gymbar.lab.sweep.case(SEED)``) the session is made again without noise and
fitted by the base model and by the base model with each candidate, one at a time
(:func:`gymbar.lab.sessions.candidate_residuals`): the stiffening, the spine and the pull with the
basis it has (``gymbar.analysis.fitting.SHIFT_CENTRES``, ``SHIFT_WIDTH``: nine pulses every 0.1 s
from -0.4 to 0.4 s, 0.08 s wide, then the held step), then the pull again with two other bases
(:func:`gymbar.analysis.fitting.with_pulses`, a what-if: the diagnosis itself is not changed), all
from one base fit:

* ``five``: the basis it had until 2026-12-23, five pulses 0.2 s apart, 0.12 s wide, then the held step;
* ``thirteen``: the spine's basis (``SPINE_CENTRES``, ``SPINE_WIDTH``: thirteen pulses every 0.1 s
  from -0.6 to 0.6 s, 0.08 s wide), then the held step.

``data/sweep/current/pull_basis.json`` was made when the pull had five pulses (its ``bases_s``
names each column's basis: ``present`` was five, and nine was the what-if).

What a candidate leaves of noise-free data no amount of such data removes: a pull candidate that
leaves nearly what the stiffening leaves cannot be told from it.  Residuals in noise units (the
session's marker noise).  Usage (about a minute per session on one core):

    .venv/bin/python tools/pull_basis.py --out data/sweep/current/pull_basis.json SEED [SEED ...]
"""
import time

import _study

from gymbar.analysis import fitting
from gymbar.lab import sweep
from gymbar.lab.sessions import candidate_residuals

STAMP = "tools/pull_basis.py"
BASES = {"five": ((-0.4, -0.2, 0.0, 0.2, 0.4), 0.12),
         "thirteen": (fitting.SPINE_CENTRES, fitting.SPINE_WIDTH)}


def session(seed: int) -> dict:
    """One session's noise-free residuals (noise units) and whether each fit converged."""
    t0 = time.perf_counter()
    c = sweep.case(seed)
    spec = sweep.session_spec(c)
    pull = fitting.CANDIDATES["active_shoulder"]
    causes = {k: k for k in ("nonlinear_shoulder", "two_segment_torso", "active_shoulder")}
    causes.update({f"active_shoulder_{name}": fitting.with_pulses(pull, centres, width)
                   for name, (centres, width) in BASES.items()})
    fits = candidate_residuals(spec, causes)
    return {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"],
            "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise,
            "residual_over_noise": {k: v["rms_m"] / spec.noise for k, v in fits.items()},
            "converged": {k: v["converged"] for k, v in fits.items()},
            "seconds": time.perf_counter() - t0}


def line(row: dict) -> str:
    r = row["residual_over_noise"]
    return f"{row['seed']} ({' + '.join(row['hidden']) or row['kind']}): " + ", ".join(f"{k} {v:.3f}" for k, v in r.items())


def bases() -> dict:
    centres, width = fitting.CANDIDATES["active_shoulder"].basis
    return {"bases_s": {"present": (list(centres), width), **{k: (list(c), w) for k, (c, w) in BASES.items()}}}


def main(argv=None) -> int:
    return _study.run(__doc__, STAMP, session, line, argv, extra=bases)


if __name__ == "__main__":
    raise SystemExit(main())
