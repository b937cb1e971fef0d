"""Would trials of different amplitude part a stiffening from a pull?  Noise-free fits, two trial sets.

Chapter 7 finds a stiffening shoulder and a pull at the bottom nearly indistinguishable in the
lab's sessions: every trial is released from near the handstand (0.08-0.3 rad below it,
``gymbar.lab.sessions.START_BELOW``), so every swing reaches much the same stretch at the same
moment from the bottom, and a pull timed there moves the markers as a stiffening does.  A
stiffening is a force that grows with the stretch, a pull a shift at set times: in trials of
different amplitude they should part.  For each lab session (``gymbar.lab.sweep.case(SEED)``, its
hidden effect and magnitudes unchanged) the session is made again without noise twice, with the
lab's releases and with releases drawn from ``WIDE`` (rad below the handstand: from near it to below
the horizontal), every other draw the same (each window placed so that the bottom lies where the
lab's release of the same draw has it: ``SessionSpec.start_below``), and fitted by the base model and by the base model with
each candidate, one at a time (:func:`gymbar.lab.sessions.candidate_residuals`).  What a wrong
candidate leaves of noise-free data no amount of such data removes: the wider the gap between the
true candidate's residual and the other's, the better such trials tell them apart.  Residuals in
noise units (the session's marker noise).  A what-if: the sweeps and the diagnosis are unchanged.
Usage (about a minute per session on one core):

    .venv/bin/python tools/amplitude_study.py --out data/sweep/current/amplitude.json SEED [SEED ...]
"""
import time
from dataclasses import replace

import _study

from gymbar.lab import sweep
from gymbar.lab.sessions import SPREAD_BELOW, START_BELOW, candidate_residuals

STAMP = "tools/amplitude_study.py"
#: rad below the handstand: the wide trial set's releases
WIDE = SPREAD_BELOW
CAUSES = ("nonlinear_shoulder", "active_shoulder")


def session(seed: int) -> dict:
    """One session's noise-free residuals (noise units) with each trial set, and whether each fit
    converged."""
    t0 = time.perf_counter()
    c = sweep.case(seed)
    spec = sweep.session_spec(c)
    out = {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"],
           "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise}
    for name, below in (("lab", START_BELOW), ("wide", WIDE)):
        fits = candidate_residuals(replace(spec, start_below=below), CAUSES)
        out[name] = {"residual_over_noise": {k: v["rms_m"] / spec.noise for k, v in fits.items()},
                     "converged": {k: v["converged"] for k, v in fits.items()}}
    out["seconds"] = time.perf_counter() - t0
    return out


def line(row: dict) -> str:
    parts = [f"{name}: " + ", ".join(f"{k} {v:.3f}" for k, v in row[name]["residual_over_noise"].items())
             for name in ("lab", "wide")]
    return f"{row['seed']} ({' + '.join(row['hidden']) or row['kind']}): " + "; ".join(parts)


def main(argv=None) -> int:
    return _study.run(__doc__, STAMP, session, line, argv,
                      extra=lambda: {"start_below_rad": {"lab": list(START_BELOW), "wide": list(WIDE)}})


if __name__ == "__main__":
    raise SystemExit(main())
