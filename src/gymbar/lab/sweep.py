"""The blind sweep: the diagnosis on virtual-lab sessions it has never seen (``gymbar sweep``).

**The plan** (:func:`plan`).  Sixteen splits with disjoint seeds: ``calibration`` and ``calibration2``
(seeds from :data:`SEEDS` ``["calibration"]`` and ``["calibration2"]``, to tune the diagnosis's
thresholds on; the second, added on 2026-12-20 because a gap seen on the first's 54 sessions did not
hold on new seeds, has the test split's composition), ``test`` (seeds from ``SEEDS["test"]``, to
measure it once they are fixed), ``development``, ``development2``, ``development3``,
``development4``, ``development5``, ``development6``, ``development7``, ``development8``, ``development9`` and
``development10``.  These ten are former test splits: ``development`` (seeds from 50000) was the test
split of the sweeps before 2026-12-20, ``development2`` (seeds from 70000) the one of the rules frozen
on 2026-12-20 before the second calibration split, ``development3`` (seeds from 90000) the one of the
code of 2026-12-20 (``ec3377d``), ``development4`` (seeds from 110000) the one of the code of
2026-12-21 (``1c059f3``), ``development5`` (seeds from 130000) the one of the code of 2026-12-21
(``73e8783``, five pulses), ``development6`` (seeds from 150000) the one of the code of 2026-12-23
(``34f46ce``, nine pulses, the linear damping candidate), ``development7`` (seeds from 210000) the
one of the code of 2026-12-24 (``84109f5``, the mixed damping candidate, before ``SECOND_HELD``),
``development8`` (seeds from 230000) the one of the code of 2026-12-24 (``1b87c4d``, ``SECOND_HELD``,
before the first cause's model was fitted again before its second round, ``REFIT_MARGIN``),
``development9`` (seeds from 250000) the one of the code of 2026-12-24 (``1618047``,
``REFIT_MARGIN``, before a named first cause was keyed per trial, ``KEY_FIRST``),
``development10`` (seeds from 290000) the one of the code of 2026-12-25 (``cae4a95``, ``KEY_FIRST``,
before the spine candidate's joint was held near the shoulder-hip line,
:data:`gymbar.analysis.fitting.BOUNDED_SPINE`); the misses of each were then read.  Their records were read while the diagnosis was being
changed, so they can no longer measure it blind; each was replaced by fresh seeds, and is kept so
that its cases can be run again.  ``calibration3`` (seeds from 170000, the calibration split's
composition) and ``calibration4`` (from 190000, the test split's) were added on 2026-12-24 with the
bar's dry friction in the lab (:data:`FITTINGS_FROM`), to calibrate a damping candidate with a
quadratic drag on: that candidate holds every damping law the lab had before.  ``calibration5``
(from 270000, the test split's composition, added on 2026-12-24) is the one split whose trials are
not released near the handstand as the lab's are: each trial's release is drawn 0.08-1.8 rad below
it (:data:`RELEASES`), so that a session holds swings of different amplitude, the recording that
chapter 7 found parts a stiffening shoulder from a pull; it measures the rules on such sessions
and is where any rule for them would be chosen.  The test split
(seeds from 310000, drawn like ``calibration4``, with the bar's dry friction) holds

* 20 sessions with nothing hidden (``none``; 10 of them low-pass filtered),
* 15 for each of the four vocabulary effects (``single``), their signature/noise ratios stratified
  over 1-6 (the j-th of n drawn uniformly in the j-th of n equal parts of the range, so the
  detection curve is sampled evenly),
* 12 with two different vocabulary effects (``two``; each of the 6 pairs twice, each effect at a
  ratio drawn in 2-6),
* 12 with an effect outside the vocabulary (``outside``; 4 each of knee_bend, elbow and hand_slip,
  ratios stratified over 1-6);

the calibration split the same at about half the size (10, 8 per effect, 6, 2 per outside kind),
the calibration2, calibration4 and the eight development splits the same as the test split,
calibration3 the same as the calibration split.
A case is a function of its seed alone (:func:`case`): its slot in the split (seed - first seed)
fixes what is hidden, the ratio's stratum, whether the data are filtered (half of the ``none``
sessions, a third of the others) and whether ``model.json`` states its uncertainties (every other
slot: half the sessions); a generator seeded with the seed draws the rest: the sampling rate
(100-250 Hz), the marker noise (1-3 mm), the cut-off (6-15 Hz, never above 0.4 x the rate), the
ratio within its stratum, and each effect's law and shape from its family
(:func:`gymbar.lab.effects.draw_effect`; a shape the lab cannot build for the true gymnast -- some
torso splits leave no positive inertia -- is drawn again from the seed's next stream).  Every
session: 5 trials of 1.5 s, with a real lab's errors (skin markers, a ``model.json`` off by its
measurement errors).

**A case** (:func:`run_case`): each effect's magnitude is set so that its signature is the drawn
ratio times the noise on the session's own trials (:func:`gymbar.lab.sessions.calibrate`),
the session is written where the diagnosis can see it and the truth in another folder, and the
diagnosis runs as a user runs it (``python -m gymbar diagnose SESSION --out RESULT --quiet``, a new
process).  The statistics use the signature the truth file reports for the session's own trials
(``signature_over_noise``), which can differ from the drawn ratio (``target_ratios``).

**Correct** (:func:`judge`): for a ``none``, ``single`` or ``two`` case, the causes named are the
hidden vocabulary effects, in any order (nothing for ``none``); for an ``outside`` case, the
diagnosis flags the session ``unexplained``.  A *false alarm* is a ``none`` case with any cause
named.  Whether the diagnosis flags a vocabulary or ``none`` case ``unexplained`` does not enter
its correctness; that rate is reported on its own (``unexplained_inside``), and apart for the
cases whose causes are right (``unexplained_inside_right``: a warning where none was due) and wrong
(``unexplained_inside_wrong``: the model named is indeed not adequate).

**The statistics** (:func:`summarize`): rates with Wilson 95 % intervals (:func:`wilson`), the
confusion matrix, the detection curve, the timing.  A case whose run failed is counted apart
(``failed``) and enters no rate.

**Running it** (:func:`main`): the cases go through :func:`gymbar.batch.run_many` (a local Dask
cluster, or an existing one with ``--scheduler``); every finished case is kept in ``--cases-dir``
as ``<split>_<seed>_<hash of the case>.json``, so an interrupted sweep, started again, runs only
what is missing (and a case whose plan changed is run anew; a failed case is tried again).  The
records of a changed *diagnosis* are not detected: remove the folder to rerun everything.
"""
from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from gymbar.batch import PARENT_ENV, workdir
from gymbar.core.parameters import example_model
from gymbar.core.technique import SPREAD_BELOW, START_BELOW
from gymbar.lab.effects import EFFECTS, FIRST_EFFECTS, OUTSIDE, REFERENCE, VOCABULARY, Effect, build_truth, draw_effect

__all__ = ["SEEDS", "COMPOSITION", "SIG_BINS", "plan", "case", "case_key", "label", "run_case", "judge", "verdict_text", "wilson",
           "summarize", "print_summary", "main"]

#: the first seed of each split (the splits' seed ranges are disjoint)
SEEDS = {"calibration": 10000, "calibration2": 30000, "development": 50000, "development2": 70000,
         "development3": 90000, "development4": 110000, "development5": 130000, "development6": 150000,
         "calibration3": 170000, "calibration4": 190000, "development7": 210000, "development8": 230000,
         "development9": 250000, "calibration5": 270000, "development10": 290000, "test": 310000}
#: a split whose first seed is at least this draws the bar damping's laws with the bar's dry
#: friction (:data:`gymbar.lab.effects.EFFECTS`); one below, from the families it was first drawn
#: from (:data:`gymbar.lab.effects.FIRST_EFFECTS`), so that its cases stay those its records hold
FITTINGS_FROM = 170000
#: sessions per group: none, per vocabulary effect, two-effect, per outside kind
COMPOSITION = {"test": {"none": 20, "single": 15, "two": 12, "outside": 4},
               "calibration": {"none": 10, "single": 8, "two": 6, "outside": 2}}
COMPOSITION["development"] = dict(COMPOSITION["test"])         # former test splits, same composition
COMPOSITION["development2"] = dict(COMPOSITION["test"])
COMPOSITION["development3"] = dict(COMPOSITION["test"])
COMPOSITION["development4"] = dict(COMPOSITION["test"])
COMPOSITION["development5"] = dict(COMPOSITION["test"])
COMPOSITION["development6"] = dict(COMPOSITION["test"])
COMPOSITION["development7"] = dict(COMPOSITION["test"])
COMPOSITION["development8"] = dict(COMPOSITION["test"])
COMPOSITION["development9"] = dict(COMPOSITION["test"])
COMPOSITION["development10"] = dict(COMPOSITION["test"])
COMPOSITION["calibration2"] = dict(COMPOSITION["test"])        # the second calibration split
COMPOSITION["calibration3"] = dict(COMPOSITION["calibration"])  # the two calibration splits of the lab with
COMPOSITION["calibration4"] = dict(COMPOSITION["test"])         # the bar's dry friction (FITTINGS_FROM)
COMPOSITION["calibration5"] = dict(COMPOSITION["test"])         # trials of different amplitude (RELEASES)
#: rad below the handstand: the range each trial's release is drawn from in a split that does not
#: release near the handstand as the lab does (:data:`gymbar.core.technique.START_BELOW`); its cases
#: carry it as ``start_below`` (the other splits' cases are what their records hold)
RELEASES = {"calibration5": SPREAD_BELOW}
#: where each split's results go by default: data/sweep/<split>.json, the test split's data/sweep/sweep.json
OUT = {split: f"data/sweep/{'sweep' if split == 'test' else split}.json" for split in SEEDS}
PAIRS = tuple(itertools.combinations(VOCABULARY, 2))
RATIO_SINGLE = (1.0, 6.0)      # signature / noise of one vocabulary or outside effect
RATIO_TWO = (2.0, 6.0)         # of each effect of a two-effect case
N_TRIALS, DURATION = 5, 1.5
#: signature/noise bins of the detection curve (the first takes anything below 2, the last anything above 4)
SIG_BINS = (("1-2", 1.0, 2.0), ("2-3", 2.0, 3.0), ("3-4", 3.0, 4.0), ("4-6", 4.0, 6.0))
#: residual-signature/noise bins (what the base model's nuisances cannot absorb; the last takes the rest)
RESIDUAL_BINS = (("<0.1", 0.0, 0.1), ("0.1-0.2", 0.1, 0.2), ("0.2-0.4", 0.2, 0.4), ("0.4-0.8", 0.4, 0.8),
                 (">=0.8", 0.8, np.inf))
#: vocabulary cases whose residual signature reaches this (x the noise) are counted apart
RESIDUAL_GOAL = 0.2
Z95 = 1.959963984540054
STAMP = "gymbar sweep"
#: the workers' temporary folders (:func:`gymbar.batch.workdir`); a sweep deletes those of dead processes
WORKDIR_PREFIX = "gymbar-sweep-"


# ------------------------------------------------------------------------------------------------ the plan
def _groups(split: str) -> list[tuple[str, tuple, int, int]]:
    """The split's slots in order: (kind, hidden effect names, index in the group, group size)."""
    c = COMPOSITION[split]
    slots = [("none", (), j, c["none"]) for j in range(c["none"])]
    for name in VOCABULARY:
        slots += [("single", (name,), j, c["single"]) for j in range(c["single"])]
    slots += [("two", PAIRS[j % len(PAIRS)], j, c["two"]) for j in range(c["two"])]
    n_out = c["outside"] * len(OUTSIDE)
    slots += [("outside", (OUTSIDE[g // c["outside"]],), g, n_out) for g in range(n_out)]
    return slots


def _size(split: str) -> int:
    c = COMPOSITION[split]
    return c["none"] + len(VOCABULARY) * c["single"] + c["two"] + len(OUTSIDE) * c["outside"]


def _split_of(seed: int) -> str:
    for split, first in SEEDS.items():
        if first <= seed < first + _size(split):
            return split
    ranges = ", ".join(f"{s} {f}-{f + _size(s) - 1}" for s, f in SEEDS.items())
    raise ValueError(f"seed {seed} is in no split; expected {ranges}")


def _buildable_effect(name: str, seed: int, k: int, laws: dict = EFFECTS) -> Effect:
    """The ``k``-th effect of case ``seed``: law and shape drawn from the family ``laws[name]``
    (:func:`gymbar.lab.effects.draw_effect`), drawn again (from the next stream of the seed) while
    the lab cannot build it for the true gymnast (some torso splits have no positive inertia left)."""
    model = example_model()
    weight = model["subject"]["mass"] * model["gravity"]
    for attempt in range(50):
        e = draw_effect(name, np.random.default_rng([seed, 4242, k, attempt]), laws=laws)
        try:
            build_truth(model, [e], 1.0, weight)
            return e
        except ValueError:
            continue
    raise RuntimeError(f"case {seed}: no buildable {name} effect in 50 draws")


def case(seed: int) -> dict:
    """The case of ``seed`` (a JSON-ready descriptor), drawn from the seed alone."""
    split = _split_of(seed)
    slot = seed - SEEDS[split]
    kind, names, j, n = _groups(split)[slot]
    rng = np.random.default_rng([seed, 20261213])
    rate = float(rng.integers(100, 251))
    noise = float(np.round(rng.uniform(0.001, 0.003), 4))
    cutoff = float(np.round(rng.uniform(6.0, min(15.0, 0.4 * rate)), 1))
    u = rng.uniform(size=len(names))
    filtered = j % 4 in (1, 2) if kind == "none" else j % 3 == 1
    if kind == "two":
        lo, hi = RATIO_TWO
        ratios = [lo + (hi - lo) * x for x in u]
    else:                                     # stratified: the j-th of the n parts of 1-6
        j_kind = j % COMPOSITION[split]["outside"] if kind == "outside" else j
        n_kind = COMPOSITION[split]["outside"] if kind == "outside" else n
        lo, hi = RATIO_SINGLE
        ratios = [lo + (hi - lo) * (j_kind + x) / n_kind for x in u]
    effects = []
    for k, (name, ratio) in enumerate(zip(names, ratios)):
        e = _buildable_effect(name, seed, k, EFFECTS if SEEDS[split] >= FITTINGS_FROM else FIRST_EFFECTS)
        effects.append({"name": e.name, "law": e.law, "shape": e.shape, "ratio": round(float(ratio), 4)})
    return {"split": split, "seed": seed, "kind": kind, "effects": effects,
            "hidden": [n for n in names if n in VOCABULARY], "outside": [n for n in names if n in OUTSIDE],
            "rate": rate, "noise": noise, "cutoff": cutoff if filtered else None,
            "uncertainty": "stated" if slot % 2 == 0 else "none",
            "n_trials": N_TRIALS, "duration": DURATION, "real_lab": True,
            **({"start_below": list(RELEASES[split])} if split in RELEASES else {})}


def plan(split: str = "test") -> list[dict]:
    """Every case of ``split`` (``"test"`` or ``"calibration"``), in seed order."""
    if split not in SEEDS:
        raise ValueError(f"unknown split {split!r}; expected one of {list(SEEDS)}")
    return [case(SEEDS[split] + i) for i in range(_size(split))]


def case_key(c: dict) -> str:
    """The name of a case's record: ``<split>_<seed>_<first 8 hex digits of the case's hash>``."""
    digest = hashlib.sha256(json.dumps(c, sort_keys=True).encode()).hexdigest()[:8]
    return f"{c['split']}_{c['seed']}_{digest}"


def label(c: dict) -> str:
    """What was hidden, in one word: ``none``, the effect, or ``a + b``."""
    names = [e["name"] for e in c["effects"]]
    return " + ".join(names) if names else "none"


# ------------------------------------------------------------------------------------------------ one case
def judge(kind: str, hidden, causes, unexplained: bool) -> dict:
    """``correct``, ``false_alarm`` and ``flagged_unexplained`` of one case (see the module docstring)."""
    if kind == "outside":
        correct = bool(unexplained)
    else:
        correct = set(causes) == set(hidden)
    return {"correct": correct, "false_alarm": kind == "none" and bool(causes),
            "flagged_unexplained": bool(unexplained)}


def verdict_text(rec: dict) -> str:
    """A record's verdict in words: the causes named (``nothing`` if none), and ``(unexplained)``
    if the session was flagged so -- the one wording of the tables that compare verdicts."""
    return (", ".join(rec["causes"]) or "nothing") + (" (unexplained)" if rec["unexplained"] else "")


def session_spec(c: dict):
    """The :class:`gymbar.lab.sessions.SessionSpec` of case ``c``, each effect's magnitude set on the
    session's own trials (:func:`gymbar.lab.sessions.calibrate`)."""
    from gymbar.lab.sessions import SessionSpec, calibrate

    effects = tuple(Effect(e["name"], e["law"], REFERENCE[e["name"]], e["shape"]) for e in c["effects"])
    spec = SessionSpec(seed=c["seed"], effects=effects, n_trials=c["n_trials"], rate=c["rate"], noise=c["noise"],
                       cutoff=c["cutoff"], duration=c["duration"], real_lab=c["real_lab"],
                       uncertainty=c["uncertainty"], start_below=tuple(c.get("start_below", START_BELOW)))
    return calibrate(spec, [e["ratio"] for e in c["effects"]])


def run_case(c: dict, workdir, python: str = sys.executable, spec=None) -> dict:
    """Make case ``c`` (session under ``workdir/sessions``, truth under ``workdir/truth``), diagnose
    it as a user would, and return its record.  ``spec``: the session to make in place of the case's
    own (:func:`session_spec`; a what-if, e.g. other releases), the record's keys as for the case."""
    from gymbar.lab.sessions import make_session, residual_signature

    workdir = Path(workdir)
    key = case_key(c)
    session = workdir / "sessions" / key
    truth_file = workdir / "truth" / f"{key}.json"
    result_file = workdir / "results" / f"{key}.json"
    t0 = time.perf_counter()
    spec = session_spec(c) if spec is None else spec
    truth = make_session(spec, session, truth_file, overwrite=True)
    # how much of the effects no base-model fit can absorb (noise-free; see residual_signature)
    residual = residual_signature(spec) / spec.noise if spec.effects else 0.0
    t1 = time.perf_counter()
    result_file.parent.mkdir(parents=True, exist_ok=True)
    result_file.unlink(missing_ok=True)
    proc = subprocess.run([python, "-m", "gymbar", "diagnose", str(session), "--out", str(result_file), "--quiet"],
                          capture_output=True, text=True, env={**os.environ, PARENT_ENV: str(os.getpid())})
    t2 = time.perf_counter()
    if proc.returncode != 0:
        raise RuntimeError(f"gymbar diagnose failed (exit {proc.returncode}) on {key}:\n"
                           f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    result = json.loads(result_file.read_text(encoding="utf-8"))
    causes = list(result["causes"])
    unexplained = bool(result.get("unexplained", False))
    return {
        "key": key, "split": c["split"], "seed": c["seed"], "kind": c["kind"], "effect": label(c),
        "hidden": c["hidden"], "outside": c["outside"],
        "effects": [e.name for e in spec.effects],
        "laws": {e.name: e.law for e in spec.effects},
        "magnitudes": {e.name: e.magnitude for e in spec.effects},
        "target_ratios": {e["name"]: e["ratio"] for e in c["effects"]},
        "signature_over_noise": truth["signature_over_noise"],
        "residual_signature_over_noise": residual,
        "rate": c["rate"], "noise_m": c["noise"], "cutoff_hz": c["cutoff"], "uncertainty": c["uncertainty"],
        "causes": causes, "unexplained": unexplained,
        **judge(c["kind"], c["hidden"], causes, unexplained),
        "baseline_rms_m": result["baseline"]["rms_m"], "extended_rms_m": result["extended"]["rms_m"],
        "heldout_gain": result["heldout_gain"], "candidates": result["candidates"],
        "first_round": result.get("first_round"),
        "second_round": result.get("second_round"), "structure": result.get("structure"),
        "base_structure": result.get("base_structure"),
        "fit_failed": result.get("fit_failed"), "residual_rms_over_noise": result.get("residual_rms_over_noise"),
        "friction_check": result.get("friction_check"),
        "parameters": result.get("parameters"),
        "baseline_parameters": result["baseline"].get("parameters"),
        "baseline_heldout_rms_by_trial_m": result["baseline"].get("heldout_rms_by_trial_m"),
        "seconds_session": t1 - t0, "seconds_diagnosis": t2 - t1,
        "case": c,
    }


def _run_blind(c: dict) -> dict:
    """:func:`run_case` in a temporary folder of the worker (what :func:`main` sends to the cluster)."""
    with workdir(WORKDIR_PREFIX) as tmp:
        return run_case(c, Path(tmp))


# ------------------------------------------------------------------------------------------------ statistics
def wilson(k: int, n: int, z: float = Z95) -> dict:
    """``k`` successes in ``n``: the rate and its Wilson score interval (95 % for the default
    ``z``); ``rate``, ``lo`` and ``hi`` are ``None`` when ``n`` is 0."""
    k, n = int(k), int(n)
    if n == 0:
        return {"k": 0, "n": 0, "rate": None, "lo": None, "hi": None}
    p = k / n
    d = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z / d * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return {"k": k, "n": n, "rate": p, "lo": float(max(0.0, centre - half)), "hi": float(min(1.0, centre + half))}


def _rate(records, test) -> dict:
    return wilson(sum(bool(test(r)) for r in records), len(records))


def _sig_bin(s: float) -> str:
    """The detection curve's bin of a signature/noise ratio (below 2: the first; 4 and above: the last)."""
    for name, _, hi in SIG_BINS[:-1]:
        if s < hi:
            return name
    return SIG_BINS[-1][0]


def summarize(records: list[dict]) -> dict:
    """The sweep's statistics from its records (failed runs, ``{"error": ...}``, counted apart).

    A record needs ``kind``, ``hidden``, ``outside`` (the outside effect, if any), ``causes``,
    ``unexplained``, ``signature_over_noise`` and, for the timing, ``seconds_diagnosis`` and
    ``seconds_session``; correctness is judged again here (:func:`judge`)."""
    failed = [r for r in records if "error" in r]
    recs = [{**r, **judge(r["kind"], r["hidden"], r["causes"], r["unexplained"])}
            for r in records if "error" not in r]
    of = lambda *kinds: [r for r in recs if r["kind"] in kinds]
    sig = lambda r: r["signature_over_noise"]
    vocab_ge2 = [r for r in of("single", "two") if sig(r) >= 2.0]
    out_ge2 = [r for r in of("outside") if sig(r) >= 2.0]
    inside = of("none", "single", "two")

    rows = ["none", *VOCABULARY, "two_effects", *OUTSIDE]
    cols = ["nothing", *VOCABULARY, "other", "unexplained"]
    confusion = {row: {col: 0 for col in cols} for row in rows}
    for r in recs:
        row = confusion["two_effects" if r["kind"] == "two" else (r["hidden"] + r["outside"] + ["none"])[0]]
        for cause in r["causes"] or ["nothing"]:
            row[cause if cause in cols else "other"] += 1
        row["unexplained"] += bool(r["unexplained"])

    res = lambda r: r.get("residual_signature_over_noise")
    detection_residual = {}
    for name in VOCABULARY:
        mine = [r for r in of("single") if r["hidden"] == [name] and res(r) is not None]
        detection_residual[name] = {b: _rate([r for r in mine if lo <= res(r) < hi], lambda r: name in r["causes"])
                                    for b, lo, hi in RESIDUAL_BINS}
    vocab_res = [r for r in of("single", "two") if res(r) is not None and res(r) >= RESIDUAL_GOAL]
    detection = {}
    for name in VOCABULARY:
        mine = [r for r in of("single") if r["hidden"] == [name]]
        detection[name] = {b: _rate([r for r in mine if _sig_bin(sig(r)) == b], lambda r: name in r["causes"])
                           for b, _, _ in SIG_BINS}
    smallest = {}
    for name in VOCABULARY:
        hits = [r for r in of("single") if r["hidden"] == [name] and r["correct"]]
        if hits:
            smallest[name] = {"signature_over_noise": min(map(sig, hits))}
    outside = {}
    for name in OUTSIDE:
        mine = [r for r in of("outside") if r["outside"] == [name]]
        named: dict = {}
        for r in mine:
            for cause in r["causes"]:
                named[cause] = named.get(cause, 0) + 1
        outside[name] = {"flagged_unexplained": _rate(mine, lambda r: r["unexplained"]),
                         "named_vocabulary": _rate(mine, lambda r: r["causes"]),
                         "named_instead": _rate(mine, lambda r: r["causes"] and not r["unexplained"]),
                         "causes_named": named}
    diag = [r["seconds_diagnosis"] for r in recs if r.get("seconds_diagnosis") is not None]
    total = [r["seconds_diagnosis"] + r.get("seconds_session", 0.0) for r in recs
             if r.get("seconds_diagnosis") is not None]
    return {
        "n": len(recs), "failed": len(failed),
        "counts": {k: len(of(k)) for k in ("none", "single", "two", "outside")},
        "definitions": {
            "correct": "none/single/two: the causes named equal the hidden vocabulary effects (any order); "
                       "outside: the diagnosis flags the session unexplained",
            "false_alarm": "a none case with any cause named",
            "signature_ge_2": "the truth file's signature_over_noise >= 2 (vocabulary cases: single and two)",
            "confusion": "rows: what was hidden; columns: each cause named (a case naming two counts in both), "
                         "'nothing' if none, 'unexplained' if flagged",
            "residual_signature": "residual_signature_over_noise: the RMS that the base model, with all its "
                                  "nuisances fitted, leaves of the session's noise-free data, over the noise "
                                  "(gymbar.lab.sessions.residual_signature); absorbed: below RESIDUAL_GOAL",
            "detection": "single-effect cases: the hidden effect among the causes named, by signature/noise bin "
                         "(the first bin takes anything below 2, the last anything above 4)",
            "intervals": "Wilson score, 95 %",
        },
        "accuracy": _rate(recs, lambda r: r["correct"]),
        "accuracy_by_kind": {k: _rate(of(k), lambda r: r["correct"]) for k in ("none", "single", "two", "outside")},
        "false_alarm_rate": _rate(of("none"), lambda r: r["false_alarm"]),
        "accuracy_signature_ge_2": _rate(vocab_ge2, lambda r: r["correct"]),
        "accuracy_residual_ge": {"threshold": RESIDUAL_GOAL, **_rate(vocab_res, lambda r: r["correct"])},
        "absorbed_signature_ge_2": _rate(vocab_ge2, lambda r: res(r) is not None and res(r) < RESIDUAL_GOAL),
        "detection_residual": detection_residual,
        "unexplained_outside_ge_2": _rate(out_ge2, lambda r: r["unexplained"]),
        "unexplained_inside": _rate(inside, lambda r: r["unexplained"]),
        "unexplained_inside_right": _rate([r for r in inside if r["correct"]], lambda r: r["unexplained"]),
        "unexplained_inside_wrong": _rate([r for r in inside if not r["correct"]], lambda r: r["unexplained"]),
        "outside": outside,
        "confusion": confusion,
        "detection": detection,
        "smallest_detected": smallest,
        "median_diagnosis_s": float(np.median(diag)) if diag else None,
        "sessions_per_hour_per_worker": 3600.0 / float(np.mean(total)) if total and np.mean(total) > 0 else None,
    }


def _fmt(w: dict) -> str:
    if w["n"] == 0:
        return "n/a (no cases)"
    return f"{w['rate']:.2f} [{w['lo']:.2f}, {w['hi']:.2f}] ({w['k']}/{w['n']})"


def print_summary(s: dict, file=None) -> None:
    """The confusion matrix, the detection curve and the ``sweep_*`` lines."""
    out = lambda text="": print(text, file=file or sys.stdout)
    cols = list(next(iter(s["confusion"].values())))
    out("confusion matrix (rows: hidden; columns: causes named -- a case naming two counts in both -- "
        "and 'unexplained' flags)")
    out(" " * 19 + "".join(f"{c[:11]:>12s}" for c in cols))
    for row, counts in s["confusion"].items():
        out(f"{row[:19]:19s}" + "".join(f"{counts[c]:12d}" for c in cols))
    out()
    out("detection curve (single-effect cases: detected / cases, by signature / noise)")
    out(" " * 19 + "".join(f"{b:>12s}" for b, _, _ in SIG_BINS))
    for name, bins in s["detection"].items():
        out(f"{name[:19]:19s}" + "".join(f"{str(v['k']) + '/' + str(v['n']):>12s}" for v in bins.values()))
    out()
    if s.get("detection_residual"):
        out("detection by residual signature / noise (what the base model's nuisances cannot absorb)")
        out(" " * 19 + "".join(f"{b:>12s}" for b, _, _ in RESIDUAL_BINS))
        for name, bins in s["detection_residual"].items():
            out(f"{name[:19]:19s}" + "".join(f"{str(v['k']) + '/' + str(v['n']):>12s}" for v in bins.values()))
        out()
    for name, v in s["outside"].items():
        named = ", ".join(f"{c} {k}x" for c, k in v["causes_named"].items())
        out(f"outside {name}: flagged unexplained {_fmt(v['flagged_unexplained'])}; a cause named "
            f"{_fmt(v['named_vocabulary'])}" + (f": {named}" if named else ""))
    out(f"sweep_sessions: {s['n']}")
    if s["failed"]:
        out(f"sweep_failed: {s['failed']}")
    out(f"sweep_accuracy: {_fmt(s['accuracy'])}")
    out(f"sweep_false_alarm_rate: {_fmt(s['false_alarm_rate'])}")
    out(f"sweep_accuracy_signature_ge_2: {_fmt(s['accuracy_signature_ge_2'])}")
    if "accuracy_residual_ge" in s:
        out(f"sweep_accuracy_residual_ge_{s['accuracy_residual_ge']['threshold']:g}: {_fmt(s['accuracy_residual_ge'])}")
        out(f"sweep_absorbed_signature_ge_2: {_fmt(s['absorbed_signature_ge_2'])}")
    out(f"sweep_unexplained_outside_ge_2: {_fmt(s['unexplained_outside_ge_2'])}")
    out(f"sweep_unexplained_inside: {_fmt(s['unexplained_inside'])}")
    if "unexplained_inside_right" in s:
        out(f"sweep_unexplained_inside_right: {_fmt(s['unexplained_inside_right'])} "
            f"(wrong verdicts: {_fmt(s['unexplained_inside_wrong'])})")
    if s["median_diagnosis_s"] is not None:
        out(f"sweep_median_diagnosis_s: {s['median_diagnosis_s']:.1f}")
    run = s.get("run") or {}
    line = (f"{s['sessions_per_hour_per_worker']:.1f} per worker" if s["sessions_per_hour_per_worker"] else "n/a")
    if run.get("sessions_per_hour"):
        line += f" (this run: {run['sessions_per_hour']:.1f} {run['where']})"
    out(f"sweep_sessions_per_hour: {line}")


# ------------------------------------------------------------------------------------------------ command
def _spread(cases: list, n: int | None) -> list:
    """``n`` cases spread evenly over the plan (all of them without ``n``)."""
    if n is None or n >= len(cases):
        return cases
    return [cases[(i * len(cases)) // n] for i in range(max(n, 0))]


def main(argv=None, prog: str = "gymbar sweep") -> int:
    from gymbar.batch import add_arguments, is_error, remove_stale_workdirs, run_many, where
    from gymbar.files import OutputError, check_output, write_json_atomic

    ap = argparse.ArgumentParser(
        prog=prog, description="The blind sweep of the diagnosis over virtual-lab sessions: each case made\n"
                               "from its seed and diagnosed as a user would, on a Dask cluster; resumable.",
        epilog=f"example:\n  {prog} --split test --workers 2 --force\n"
               f"  {prog} --split calibration --scheduler tcp://10.0.0.5:8786\n"
               f"  {prog} --limit 8 --out /tmp/sweep_look.json      # a quick look at 8 cases spread over the plan\n\n"
               "Finished cases are kept in --cases-dir: run the same command again to resume an interrupted sweep.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--split", choices=list(SEEDS), default="test",
                    help="which cases: 'test' (104 sessions), 'calibration' (54), 'calibration2' and 'calibration4' (104 "
                         "each: more sessions to tune on), 'calibration3' (54), 'development' to 'development10' "
                         "(104 each: former test splits, read, no longer blind); disjoint seeds")
    ap.add_argument("--out", type=Path, default=None,
                    help="summary + records (default data/sweep/sweep.json; data/sweep/SPLIT.json for the "
                         "other splits)")
    ap.add_argument("--cases-dir", type=Path, default=None,
                    help="one record per finished case, read back on resume (default data/sweep/cases_SPLIT/)")
    add_arguments(ap, workers=2)
    ap.add_argument("--force", action="store_true", help="replace a previous --out of this command")
    ap.add_argument("--limit", type=int, default=None, metavar="N",
                    help="run only N cases spread evenly over the plan (same records as the full sweep's)")
    a = ap.parse_args(argv)
    out = a.out or Path(OUT[a.split])
    cases_dir = a.cases_dir or Path(f"data/sweep/cases_{a.split}")
    try:
        check_output(out, STAMP, reads=[cases_dir], force=a.force)
        if cases_dir.exists() and not cases_dir.is_dir():
            raise OutputError(f"{cases_dir}: exists and is a file; expected a folder for the cases' records")
    except OutputError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    if a.limit is not None and a.limit < 1:
        ap.error("--limit: expected at least 1")
    cases = _spread(plan(a.split), a.limit)
    keys = [case_key(c) for c in cases]
    remove_stale_workdirs(WORKDIR_PREFIX)
    done_before = {k for k in keys if (cases_dir / f"{k}.json").exists()}
    place = where(a.scheduler, a.workers)
    print(f"{prog}: {len(cases)} {a.split} cases ({len(done_before)} already in {cases_dir}), {place}",
          file=sys.stderr)
    t0 = time.perf_counter()
    try:
        by_key = run_many(_run_blind, cases, keys, cases_dir, scheduler=a.scheduler, n_workers=a.workers,
                          retry_errors=True, desc="sweep")
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; the finished cases are in {cases_dir}: run the same command to resume",
              file=sys.stderr)
        return 130
    wall = time.perf_counter() - t0
    records = [by_key[k] for k in keys]
    failed = [k for k in keys if is_error(by_key[k])]
    records = [{"key": k, "case": c, **r} if is_error(r) else r for k, c, r in zip(keys, cases, records)]
    s = summarize(records)
    ran = [k for k in keys if k not in done_before or is_error(by_key[k])]       # run (again) now
    ran_ok = sum(not is_error(by_key[k]) for k in ran)
    s["run"] = {"split": a.split, "cases": len(cases), "ran": len(ran), "ran_ok": ran_ok, "where": place,
                "wall_s": wall, "sessions_per_hour": 3600.0 * ran_ok / wall if ran_ok and wall > 0 else None}
    write_json_atomic(out, {"summary": s, "cases": records}, stamp=STAMP)
    print_summary(s)
    print(f"wrote {out}")
    if failed:
        print(f"{prog}: {len(failed)} case(s) failed ({', '.join(failed[:5])}{', ...' if len(failed) > 5 else ''}); "
              f"their tracebacks are in {cases_dir}; run again to retry them", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
