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
``data`` fits is the clock's doing.  With ``--fitted [--rounds N]`` a third keying, found from the data alone
(``fitted``: :func:`search_keys`, each trial's key moved on a grid of +-60 ms with everything else
held, the candidates fitted again, N rounds, default 2), shows whether a candidate with a key of its own per
trial could find what the oracle is given; with ``--keyed`` a fourth (``keyed``): the time-profiled
candidates with a key per trial fitted with everything else (``gymbar.analysis.fitting.with_keys``;
a keyed pair from the base fit, not from a single's).
Read sessions; the diagnosis is not changed.  Usage
(three to six minutes per session on one core, twice that with ``--fitted``):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/timing_study.py [--fitted [--rounds N]] [--keyed] --jobs 2 --out FILE SEED [SEED ...]
"""
import json
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import _study

from gymbar.analysis import fitting
from gymbar.analysis.diagnosis import FIT_MAX_ITER, FIT_TOL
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


#: s, the moves of a trial's key that :func:`search_keys` tries (then refined by a parabola)
KEY_GRID = tuple(np.round(np.arange(-0.06, 0.0601, 0.01), 3))
#: set by ``--fitted [--rounds N]``: the study also searches each trial's key from the data
#: (:func:`search_keys`, N rounds, default 2)
FITTED = False
ROUNDS = 2
#: set by ``--keyed``: the study also fits the time-profiled candidates with a key per trial
KEYED = False


def search_keys(problem, fit_, rounds: int = 2) -> tuple:
    """Each trial's key (``t_ref``, s) moved to where the fitted model at ``fit_``'s point predicts
    that trial best, everything else held (:data:`KEY_GRID`, refined by a parabola through the best
    point and its neighbours), then every parameter fitted again; ``rounds`` times.  Returns the
    last fit and the moves (s, per trial, from the data's bottoms).  The problem's trials keep the
    moved keys."""
    start = [tr.t_ref for tr in problem.trials]
    f = fit_
    for _ in range(rounds):
        for k, tr in enumerate(problem.trials):
            ss = []
            for move in KEY_GRID:
                tr.t_ref = start[k] + move
                problem._channels.clear()
                problem.frozen.pop(k, None)
                r = problem.trial_residual(tr, f.z, k)
                ss.append(float(r @ r))
            i = int(np.clip(np.argmin(ss), 1, len(ss) - 2))
            a, b, c = ss[i - 1], ss[i], ss[i + 1]
            step = KEY_GRID[1] - KEY_GRID[0]
            shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c > 0 else 0.0
            tr.t_ref = start[k] + KEY_GRID[i] + float(np.clip(shift, -1.0, 1.0)) * step
        problem._channels.clear()
        problem.frozen.clear()
        f = fitting.fit(problem, f.z, max_iter=FIT_MAX_ITER, tol=FIT_TOL, refresh=4)
    return f, [tr.t_ref - s0 for tr, s0 in zip(problem.trials, start)]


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
    kept = {}
    data = candidate_residuals(spec, causes, problems=kept)
    diff = []
    with keyed_to(lab_keys(spec), diff):
        lab = candidate_residuals(spec, causes)
    rms = lambda fits: {k: v["rms_m"] / spec.noise for k, v in fits.items()}
    keyed = {}
    if KEYED:
        key = lambda h: fitting.with_keys(fitting.CANDIDATES[h]) if h in timed else h
        keyed = candidate_residuals(spec, {label: tuple(map(key, c)) if isinstance(c, tuple) else key(c)
                                           for label, c in causes.items()})
    found = {}
    if FITTED:
        for label in [h for h in timed] + (["pair"] if "pair" in causes else []):
            p, f0 = kept[label]
            f, moves = search_keys(p, f0, rounds=ROUNDS)
            found[label] = {"residual_over_noise": f.rms * p.noise.white_sd / spec.noise, "converged": bool(f.converged),
                            "key_moves_s": moves}
    if keyed:
        extra = {"keyed": rms(keyed), "keyed_converged": {k: v["converged"] for k, v in keyed.items()}}
    else:
        extra = {}
    return {"seed": seed, "split": c["split"], "kind": c["kind"], "hidden": c["hidden"],
            "laws": {e["name"]: e["law"] for e in c["effects"]}, "noise_m": spec.noise, "rate": spec.rate,
            "cutoff_hz": spec.cutoff, "bottom_minus_key_s": diff,
            "key_spread_s": float(np.max(diff) - np.min(diff)),
            "residual_over_noise": {"data": rms(data), "lab": rms(lab)},
            "converged": {"data": {k: v["converged"] for k, v in data.items()},
                          "lab": {k: v["converged"] for k, v in lab.items()}},
            "fitted": found, **extra,
            "seconds": time.perf_counter() - t0}


def line(row: dict) -> str:
    d, lab = row["residual_over_noise"]["data"], row["residual_over_noise"]["lab"]
    found = row.get("fitted") or {}
    keyed = row.get("keyed") or {}
    return (f"{row['seed']} ({' + '.join(row['hidden'])}): key spread {1e3 * row['key_spread_s']:.0f} ms; "
            + ", ".join(f"{k} {d[k]:.3f} -> {lab[k]:.3f}"
                        + (f" (found {found[k]['residual_over_noise']:.3f})" if k in found else "")
                        + (f" (keyed {keyed[k]:.3f})" if k in keyed else "") for k in d))


def options(ap) -> None:
    """The tool's own options: ``--fitted [--rounds N]`` and ``--keyed``."""
    ap.add_argument("--fitted", action="store_true", help="also fit each trial's key from the data (search_keys)")
    ap.add_argument("--rounds", type=int, default=None, metavar="N",
                    help="rounds of the key search with --fitted (default 2)")
    ap.add_argument("--keyed", action="store_true", help="also fit the keyed candidates (fitting.with_keys)")


def configure(a) -> None:
    """:data:`FITTED`, :data:`ROUNDS` and :data:`KEYED` from the options; ``--rounds`` must be a count
    of at least 1, given with ``--fitted`` (else :class:`_study.UsageError`)."""
    global FITTED, ROUNDS, KEYED
    if a.rounds is not None and not (a.fitted and a.rounds >= 1):
        raise _study.UsageError(f"--rounds {a.rounds}: expected a count of at least 1, with --fitted")
    FITTED, KEYED = a.fitted, a.keyed
    ROUNDS = 2 if a.rounds is None else a.rounds


def main(argv=None) -> int:
    return _study.run(__doc__, STAMP, session, line, argv, options=options, configure=configure,
                      extra=lambda: {"fitted_rounds": ROUNDS if FITTED else None, "keyed": KEYED})

if __name__ == "__main__":
    raise SystemExit(main())
