"""Does the lab time its effects by a clock the data do not show?  Noise-free fits keyed two ways.

The lab keys every time-profiled effect (a pull, a spine's bend) to the bottom of the trial's
*straight-body* swing from its release (``bottom_time_s`` in the truth file,
:func:`gymbar.lab.sessions.bottom_time`), the gymnast's actions (``gymbar.core.technique``) to that
time plus the trial's own ``timing`` (+-60 ms).  The candidates' profiles are keyed to each trial's
bottom as the data show it (the lowest shoulder relative to the bar,
``gymbar.analysis.fitting.Trial.t_ref``), with one set of amplitudes for every trial.  A clock that
moves from trial to trial relative to the data's bottom makes a shared profile misfit whatever its
amplitudes.

For each lab session (``gymbar.lab.sweep.case(SEED)``) the record keeps, per trial, the data's
bottom minus the lab's key (s), and the noise-free residuals (:func:`gymbar.lab.sessions.candidate_residuals`,
noise units) of the base model, of each hidden effect's candidate and, for two, of the pair, fitted
twice: as the diagnosis keys them (``data``), and with every trial's key moved to the lab's own
(``lab``: the lab's key plus the session's mean difference, so that the profile's window stays
where it was; an oracle no analysis of measured data has).  What the ``lab`` fits remove beyond the
``data`` fits is the clock's doing.  Read sessions; the diagnosis is not changed.  Usage (three to
six minutes per session on one core):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/timing_study.py --jobs 2 --out FILE SEED [SEED ...]
"""
import json
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import _study

from gymbar.analysis import fitting
from gymbar.lab import sweep
from gymbar.lab.sessions import candidate_residuals, make_session

STAMP = "tools/timing_study.py"


def lab_keys(spec) -> dict:
    """Each trial's lab key in the trial's own time (s from its first frame): ``{trial name: s}``."""
    with tempfile.TemporaryDirectory() as tmp:
        make_session(spec, Path(tmp) / "session", Path(tmp) / "truth.json", overwrite=True)
        truth = json.loads((Path(tmp) / "truth.json").read_text())
    return {d["trial"]: d["bottom_time_s"] - d["measurement"]["start"] for d in truth["trials"]}


@contextmanager
def keyed_to(keys: dict, seen: list):
    """Within the block, the prepared trials' bottoms (``t_ref``) are moved to ``keys`` plus their
    mean difference from the data's bottoms; ``seen`` receives each trial's data bottom minus its key
    (s).  ``fitting.prepare_trials`` is put back on leaving."""
    original = fitting.prepare_trials

    def moved(session, *args, **kwargs):
        trials = original(session, *args, **kwargs)
        diff = [tr.t_ref - keys[tr.name] for tr in trials]
        seen.extend(diff)
        mean = float(np.mean(diff))
        for tr in trials:
            tr.t_ref = keys[tr.name] + mean
        return trials

    fitting.prepare_trials = moved
    try:
        yield
    finally:
        fitting.prepare_trials = original


def session(seed: int) -> dict:
    """One session's clock differences (s) and noise-free residuals keyed both ways (noise units)."""
    t0 = time.perf_counter()
    c = sweep.case(seed)
    spec = sweep.session_spec(c)
    timed = [h for h in c["hidden"] if fitting.CANDIDATES[h].basis]
    if not timed:
        raise SystemExit(f"timing_study: seed {seed} hides no time-profiled effect ({c['hidden'] or 'nothing'})")
    causes = {h: h for h in c["hidden"]}
    if len(c["hidden"]) == 2:
        causes["pair"] = tuple(c["hidden"])
    data = candidate_residuals(spec, causes)
    diff = []
    with keyed_to(lab_keys(spec), diff):
        lab = candidate_residuals(spec, causes)
    rms = lambda fits: {k: v["rms_m"] / spec.noise for k, v in fits.items()}
    return {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"],
            "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise, "rate": spec.rate,
            "cutoff_hz": spec.cutoff, "bottom_minus_key_s": diff,
            "key_spread_s": float(np.max(diff) - np.min(diff)),
            "residual_over_noise": {"data": rms(data), "lab": rms(lab)},
            "converged": {"data": {k: v["converged"] for k, v in data.items()},
                          "lab": {k: v["converged"] for k, v in lab.items()}},
            "seconds": time.perf_counter() - t0}


def line(row: dict) -> str:
    d, lab = row["residual_over_noise"]["data"], row["residual_over_noise"]["lab"]
    return (f"{row['seed']} ({' + '.join(row['hidden'])}): key spread {1e3 * row['key_spread_s']:.0f} ms; "
            + ", ".join(f"{k} {d[k]:.3f} -> {lab[k]:.3f}" for k in d))


if __name__ == "__main__":
    raise SystemExit(_study.run(__doc__, STAMP, session, line))
