"""How much of a two-effect session's second effect can any rule see?  Noise-free fits of the pair.

For each lab session with two effects hidden (``gymbar.lab.sweep.case(SEED)``) the session is made
again without noise and fitted (:func:`gymbar.lab.sessions.candidate_residuals`) by the base model,
by the base model with each hidden effect's candidate alone, and by the base model with both
candidates together (from the better single's fit, as the diagnosis's second round starts from its
first cause).  Residuals in noise units (the session's marker noise).

What the better single candidate leaves that the pair removes is the part of the second effect
that the first candidate cannot mimic: ``beyond_first = sqrt(single**2 - pair**2)`` (noise units,
the RMS of the difference when the pair's residual is orthogonal to it, as a least-squares fit's
is to first order).  The session's ``signature_over_noise`` counts the whole of both effects; a
second effect whose ``beyond_first`` is a small fraction of the noise cannot be named by any
amount of data like these, whatever the rule.  What the pair leaves is what the two candidates'
laws miss of the lab's.  Usage (two to four minutes per session on one core):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/pair_residuals.py --jobs 2 --out FILE SEED [SEED ...]
"""
import math
import time

import _study

from gymbar.lab import sweep
from gymbar.lab.sessions import candidate_residuals

STAMP = "tools/pair_residuals.py"


def beyond_first(residual: dict) -> tuple:
    """``(better single's label, sqrt(max(single^2 - pair^2, 0)))`` from a session's residuals
    (noise units): the part of the data the pair removes and the better single candidate does not."""
    singles = {k: v for k, v in residual.items() if k not in ("base", "pair")}
    best = min(singles, key=singles.get)
    return best, math.sqrt(max(singles[best] ** 2 - residual["pair"] ** 2, 0.0))


def session(seed: int) -> dict:
    """One two-effect session's noise-free residuals (noise units) and whether each fit converged."""
    t0 = time.perf_counter()
    c = sweep.case(seed)
    if len(c["hidden"]) != 2:
        raise SystemExit(f"pair_residuals: seed {seed} hides {c['hidden'] or 'nothing'}: expected two effects")
    spec = sweep.session_spec(c)
    a, b = c["hidden"]
    fits = candidate_residuals(spec, {a: a, b: b, "pair": (a, b)})
    residual = {k: v["rms_m"] / spec.noise for k, v in fits.items()}
    best, beyond = beyond_first(residual)
    return {"seed": seed, "split": c["split"], "hidden": c["hidden"],
            "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise,
            "target_ratios": {e["name"]: e["ratio"] for e in c["effects"]},
            "residual_over_noise": residual, "better_single": best, "beyond_first_over_noise": beyond,
            "converged": {k: v["converged"] for k, v in fits.items()},
            "seconds": time.perf_counter() - t0}


def line(row: dict) -> str:
    r = row["residual_over_noise"]
    return (f"{row['seed']} ({' + '.join(row['hidden'])}): " + ", ".join(f"{k} {v:.3f}" for k, v in r.items())
            + f"; beyond {row['better_single']}: {row['beyond_first_over_noise']:.3f}")


if __name__ == "__main__":
    raise SystemExit(_study.run(__doc__, STAMP, session, line))
