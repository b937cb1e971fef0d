"""The blind sweep (gymbar.lab.sweep) and the batch runner under it (gymbar.batch).

The real diagnosis is not run here (it takes minutes a session): the plan, the statistics and the
command are tested on their own, and the Dask path of ``run_many`` on a cheap, deterministic job of
the project's own (making and reading four small lab sessions)."""
import itertools
import json
import math
import os
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from gymbar import batch
from gymbar.lab import sweep
from gymbar.core.parameters import example_model
from gymbar.core.technique import SPREAD_BELOW, START_BELOW
from gymbar.lab.effects import EFFECTS, OUTSIDE, VOCABULARY, Effect, build_truth


# ------------------------------------------------------------------------------------------------ (a) the plan
def test_the_test_split_has_the_stated_composition():
    p = sweep.plan("test")
    assert len(p) == 104
    assert Counter(c["kind"] for c in p) == {"none": 20, "single": 60, "two": 12, "outside": 12}
    assert Counter(c["effects"][0]["name"] for c in p if c["kind"] == "single") == {v: 15 for v in VOCABULARY}
    assert Counter(c["effects"][0]["name"] for c in p if c["kind"] == "outside") == {o: 4 for o in OUTSIDE}
    assert sum(c["cutoff"] is not None for c in p if c["kind"] == "none") == 10
    assert 0.3 <= np.mean([c["cutoff"] is not None for c in p]) <= 0.4       # about a third filtered
    assert sum(c["uncertainty"] == "stated" for c in p) == 52                  # half
    for c in p:
        assert 100 <= c["rate"] <= 250 and 0.001 <= c["noise"] <= 0.003
        assert c["cutoff"] is None or 6.0 <= c["cutoff"] <= min(15.0, 0.4 * c["rate"])
        assert (c["n_trials"], c["duration"], c["real_lab"]) == (5, 1.5, True)
        for e in c["effects"]:
            assert e["law"] in EFFECTS[e["name"]]
        if c["kind"] == "two":
            a, b = c["effects"]
            assert a["name"] != b["name"] and set(c["hidden"]) == {a["name"], b["name"]} <= set(VOCABULARY)
            assert 2.0 <= a["ratio"] <= 6.0 and 2.0 <= b["ratio"] <= 6.0
        else:
            assert c["hidden"] == [e["name"] for e in c["effects"] if e["name"] in VOCABULARY]
    # each effect's ratios are stratified over 1-6: one in each fifteenth of the range
    for name in VOCABULARY:
        r = sorted(c["effects"][0]["ratio"] for c in p if c["kind"] == "single" and c["hidden"] == [name])
        assert [int((x - 1.0) / (5.0 / 15)) for x in r] == list(range(15))
    calib = sweep.plan("calibration")
    assert Counter(c["kind"] for c in calib) == {"none": 10, "single": 32, "two": 6, "outside": 6}
    for split in ("development", "development2", "development3", "development4", "development5", "development6",
                  "development7", "development8", "development9", "development10", "calibration2", "calibration4"):
        assert Counter(c["kind"] for c in sweep.plan(split)) == Counter(c["kind"] for c in p)
    assert Counter(c["kind"] for c in sweep.plan("calibration3")) == Counter(c["kind"] for c in calib)
    # every effect drawn can be built for the true gymnast (no torso split without inertia left)
    model = example_model()
    for c in p + calib + sweep.plan("calibration2") + sweep.plan("calibration3") + sweep.plan("calibration4"):
        for e in c["effects"]:
            build_truth(model, [Effect(e["name"], e["law"], 1.0, e["shape"])], 1.0, 700.0)


def test_the_bars_dry_friction_is_drawn_only_in_the_splits_made_after_it():
    """The splits drawn before the lab had the ``fittings`` law keep their cases (their records were
    made on them): none of them draws it; the splits from :data:`sweep.FITTINGS_FROM` on draw every
    bar-damping law, that one among them."""
    laws = {split: Counter(e["law"] for c in sweep.plan(split) for e in c["effects"] if e["name"] == "bar_damping")
            for split in sweep.SEEDS}
    for split, first in sweep.SEEDS.items():
        if first < sweep.FITTINGS_FROM:
            assert "fittings" not in laws[split], split
    new = laws["calibration3"] + laws["calibration4"] + laws["development7"] + laws["development8"]
    new = new + laws["development9"] + laws["development10"] + laws["test"]
    assert set(new) == set(EFFECTS["bar_damping"]) and "fittings" in EFFECTS["bar_damping"]


def test_only_the_splits_named_in_releases_release_their_trials_elsewhere():
    """A split of :data:`sweep.RELEASES` (trials of different amplitude) carries its release range in
    every case and passes it to the session; every other split's cases have no such key (their
    records' keys hash the case as it was) and their sessions release where the lab does."""
    assert sweep.RELEASES == {"calibration5": SPREAD_BELOW}
    assert SPREAD_BELOW[0] == START_BELOW[0] and SPREAD_BELOW[1] > START_BELOW[1]
    assert Counter(c["kind"] for c in sweep.plan("calibration5")) == Counter(c["kind"] for c in sweep.plan("test"))
    for split in sweep.SEEDS:
        cases = sweep.plan(split)
        below = sweep.RELEASES.get(split)
        assert all(c.get("start_below") == (None if below is None else list(below)) for c in cases), split
        none = next(c for c in cases if c["kind"] == "none")      # no effect to calibrate: no simulation
        spec = sweep.session_spec(none)
        assert spec.start_below == (START_BELOW if below is None else below), split
        assert spec.other_releases == (below is not None)


def test_the_splits_seeds_are_disjoint_and_each_case_comes_from_its_seed_alone():
    test, calib, dev = sweep.plan("test"), sweep.plan("calibration"), sweep.plan("development")
    calib2, dev2, dev3 = sweep.plan("calibration2"), sweep.plan("development2"), sweep.plan("development3")
    dev4, dev5, dev6 = sweep.plan("development4"), sweep.plan("development5"), sweep.plan("development6")
    cal3, cal4, dev7 = sweep.plan("calibration3"), sweep.plan("calibration4"), sweep.plan("development7")
    dev8, dev9, dev10 = sweep.plan("development8"), sweep.plan("development9"), sweep.plan("development10")
    seeds = {s: [c["seed"] for c in sweep.plan(s)] for s in sweep.SEEDS}
    assert all(len(set(v)) == len(v) for v in seeds.values())
    for a, b in itertools.combinations(seeds, 2):
        assert not set(seeds[a]) & set(seeds[b]), (a, b)
    assert min(seeds["test"]) > max(seeds["development10"]) > min(seeds["development10"]) > max(seeds["calibration5"])
    assert max(seeds["calibration5"]) > min(seeds["calibration5"]) > max(seeds["development9"])
    assert max(seeds["development9"]) > min(seeds["development9"]) > max(seeds["development8"])
    assert max(seeds["development8"]) > min(seeds["development8"]) > max(seeds["development7"])
    assert max(seeds["development7"]) > min(seeds["development7"]) > max(seeds["calibration4"])
    assert min(seeds["development6"]) > max(seeds["development5"]) > min(seeds["development5"]) > max(seeds["development4"])
    assert max(seeds["development4"]) > min(seeds["development4"]) > max(seeds["development3"])
    assert max(seeds["development3"]) > min(seeds["development3"]) > max(seeds["development2"])
    assert max(seeds["development2"]) > min(seeds["development2"]) > max(seeds["development"])
    assert max(seeds["development"]) > min(seeds["development"]) > max(seeds["calibration2"])
    assert min(seeds["calibration2"]) > max(seeds["calibration"])
    assert min(seeds["calibration4"]) > max(seeds["calibration3"]) > min(seeds["calibration3"]) > max(seeds["development6"])
    every = test + calib + dev + calib2 + dev2 + dev3 + dev4 + dev5 + dev6 + cal3 + cal4 + dev7 + dev8 + dev9
    every += sweep.plan("calibration5") + dev10
    for c in reversed(every):     # drawn in another order, one by one: the same cases
        assert sweep.case(c["seed"]) == c
    keys = [sweep.case_key(c) for c in every]
    assert len(set(keys)) == len(keys) and all(batch.KEY.fullmatch(k) for k in keys)
    with pytest.raises(ValueError, match="no split"):
        sweep.case(max(seeds["test"]) + 1)


# ------------------------------------------------------------------------------------------------ (b) Wilson
def test_wilson_intervals_against_hand_computed_values():
    # 19/20: centre (0.95 + z^2/40) / (1 + z^2/20) = 0.87750, half-width 0.11362
    w = sweep.wilson(19, 20)
    assert (w["k"], w["n"], w["rate"]) == (19, 20, 0.95)
    assert w["lo"] == pytest.approx(0.7639, abs=5e-5) and w["hi"] == pytest.approx(0.9911, abs=5e-5)
    # 0/20: from 0 to (z^2/20) / (1 + z^2/20) = 0.16113
    w = sweep.wilson(0, 20)
    assert w["lo"] == pytest.approx(0.0, abs=1e-12) and w["hi"] == pytest.approx(0.16113, abs=5e-6)
    assert sweep.wilson(20, 20)["hi"] == pytest.approx(1.0) and sweep.wilson(20, 20)["lo"] == pytest.approx(0.83887, abs=5e-6)
    assert sweep.wilson(0, 0) == {"k": 0, "n": 0, "rate": None, "lo": None, "hi": None}


# ------------------------------------------------------------------------------------------------ (c) summarize
def _rec(kind, hidden=(), outside=(), causes=(), unexplained=False, sig=0.0, seconds=10.0):
    return {"kind": kind, "hidden": list(hidden), "outside": list(outside), "causes": list(causes),
            "unexplained": unexplained, "signature_over_noise": sig, "seconds_diagnosis": seconds,
            "seconds_session": 2.0, "correct": "stale: judged again"}


def test_summarize_on_hand_made_records():
    bd, ns, act, tor = VOCABULARY
    records = [
        _rec("none"), _rec("none"), _rec("none"), _rec("none", causes=[bd]),                 # 1 false alarm
        _rec("single", [bd], sig=1.5), _rec("single", [bd], causes=[bd], sig=3.0),           # missed; right
        _rec("single", [bd], causes=[bd, act], sig=4.5),                                     # one too many
        _rec("single", [act], causes=[act], unexplained=True, sig=2.5),                      # right, flagged
        _rec("two", [bd, tor], causes=[tor, bd], sig=4.0),                                   # right (any order)
        _rec("outside", outside=["knee_bend"], unexplained=True, sig=3.0),                   # right
        _rec("outside", outside=["knee_bend"], causes=[tor], sig=1.5),                       # wrong
        _rec("outside", outside=["elbow"], causes=[ns], sig=5.0, seconds=40.0),              # wrong
        {"error": "Traceback ...: boom"},
    ]
    s = sweep.summarize(records)
    assert (s["n"], s["failed"]) == (12, 1)
    assert s["counts"] == {"none": 4, "single": 4, "two": 1, "outside": 3}
    assert (s["accuracy"]["k"], s["accuracy"]["n"]) == (7, 12)
    assert s["accuracy"]["lo"] == pytest.approx(0.3195, abs=5e-5) and s["accuracy"]["hi"] == pytest.approx(0.8067, abs=5e-5)
    assert [(s["accuracy_by_kind"][k]["k"], s["accuracy_by_kind"][k]["n"]) for k in ("none", "single", "two", "outside")] \
        == [(3, 4), (2, 4), (1, 1), (1, 3)]
    assert (s["false_alarm_rate"]["k"], s["false_alarm_rate"]["n"]) == (1, 4)
    assert (s["accuracy_signature_ge_2"]["k"], s["accuracy_signature_ge_2"]["n"]) == (3, 4)
    assert (s["unexplained_outside_ge_2"]["k"], s["unexplained_outside_ge_2"]["n"]) == (1, 2)
    assert (s["unexplained_inside"]["k"], s["unexplained_inside"]["n"]) == (1, 9)
    assert (s["unexplained_inside_right"]["k"], s["unexplained_inside_right"]["n"]) == (1, 6)     # the flagged pull
    assert (s["unexplained_inside_wrong"]["k"], s["unexplained_inside_wrong"]["n"]) == (0, 3)
    knee, elbow, slip = (s["outside"][o] for o in ("knee_bend", "elbow", "hand_slip"))
    assert (knee["flagged_unexplained"]["k"], knee["flagged_unexplained"]["n"]) == (1, 2)
    assert (knee["named_vocabulary"]["k"], knee["causes_named"]) == (1, {tor: 1})
    assert (elbow["flagged_unexplained"]["k"], elbow["named_instead"]["k"], elbow["causes_named"]) == (0, 1, {ns: 1})
    assert slip["flagged_unexplained"]["rate"] is None
    c = s["confusion"]
    nonzero = lambda row: {k: v for k, v in c[row].items() if v}
    assert nonzero("none") == {"nothing": 3, bd: 1}
    assert nonzero(bd) == {"nothing": 1, bd: 2, act: 1}
    assert nonzero(act) == {act: 1, "unexplained": 1}
    assert nonzero("two_effects") == {tor: 1, bd: 1}
    assert nonzero("knee_bend") == {"nothing": 1, tor: 1, "unexplained": 1}
    assert nonzero("elbow") == {ns: 1} and nonzero(ns) == {} and nonzero("hand_slip") == {}
    curve = {b: (v["k"], v["n"]) for b, v in s["detection"][bd].items()}
    assert curve == {"1-2": (0, 1), "2-3": (0, 0), "3-4": (1, 1), "4-6": (1, 1)}
    assert s["detection"][act]["2-3"]["k"] == 1
    assert s["median_diagnosis_s"] == 10.0
    assert s["sessions_per_hour_per_worker"] == pytest.approx(3600 / (12 * 2.0 / 12 + (11 * 10 + 40) / 12))
    json.dumps(s, allow_nan=False)            # written as JSON as it is


def test_what_counts_as_correct():
    assert sweep.judge("none", [], [], False) == {"correct": True, "false_alarm": False, "flagged_unexplained": False}
    assert sweep.judge("none", [], [], True)["correct"]                  # the flag is counted on its own
    assert sweep.judge("none", [], ["bar_damping"], False)["false_alarm"]
    assert sweep.judge("two", ["a", "b"], ["b", "a"], False)["correct"]
    assert not sweep.judge("two", ["a", "b"], ["a"], False)["correct"]
    assert sweep.judge("outside", [], ["bar_damping"], True)["correct"]
    assert not sweep.judge("outside", [], [], False)["correct"]


def test_a_verdict_in_words():
    assert sweep.verdict_text({"causes": [], "unexplained": False}) == "nothing"
    assert sweep.verdict_text({"causes": [], "unexplained": True}) == "nothing (unexplained)"
    assert sweep.verdict_text({"causes": ["a", "b"], "unexplained": False}) == "a, b"


def test_the_command_writes_the_summary_and_resumes(tmp_path, monkeypatch, capsys):
    calls = []

    def fake_run(c):                          # what run_case returns, without the diagnosis
        calls.append(c["seed"])
        causes = list(c["hidden"])
        return {"key": sweep.case_key(c), "kind": c["kind"], "hidden": c["hidden"], "outside": c["outside"],
                "causes": causes, "unexplained": c["kind"] == "outside", "signature_over_noise": 3.0,
                "seconds_diagnosis": 60.0, "seconds_session": 5.0,
                **sweep.judge(c["kind"], c["hidden"], causes, c["kind"] == "outside")}

    monkeypatch.setattr(sweep, "_run_blind", fake_run)
    out, cases = tmp_path / "sweep.json", tmp_path / "cases"
    argv = ["--split", "calibration", "--limit", "9", "--out", str(out), "--cases-dir", str(cases),
            "--scheduler", "serial"]
    assert sweep.main(argv) == 0
    printed = capsys.readouterr().out
    for line in ("sweep_sessions: 9", "sweep_accuracy: 1.00 [0.70, 1.00] (9/9)", "sweep_false_alarm_rate:",
                 "sweep_accuracy_signature_ge_2:", "sweep_unexplained_outside_ge_2:", "sweep_unexplained_inside:",
                 "sweep_unexplained_inside_right:",
                 "sweep_sessions_per_hour: 55.4 per worker", "confusion matrix"):
        assert line in printed, line
    written = json.loads(out.read_text())
    assert written["written_by"] == "gymbar sweep" and len(written["cases"]) == 9 and len(calls) == 9
    assert len(list(cases.glob("*.json"))) == 9
    assert sweep.main(argv) == 1 and "--force" in capsys.readouterr().err      # no silent overwrite
    assert sweep.main(argv + ["--force"]) == 0 and len(calls) == 9           # resumed: nothing run again


# ------------------------------------------------------------------------------------------------ (d) run_many
def session_numbers(seed: int) -> dict:
    """Make a small lab session, read and check it as ``gymbar validate`` does, return numbers of it."""
    from gymbar.lab.sessions import SessionSpec, make_session
    from gymbar.session import read_session, validate_session

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "session"
        spec = SessionSpec(seed, n_trials=2, duration=0.5, rate=100, real_lab=False, uncertainty="none")
        truth = make_session(spec, folder, Path(tmp) / "truth.json")
        problems = validate_session(folder)
        session = read_session(folder)
    return {"seed": seed, "problems": problems,
            "trials": {name: {"frames": len(df), "rate_hz": float(1 / np.median(np.diff(df["t"]))),
                              "mean_m": {c: float(df[c].mean()) for c in df.columns if c != "t"},
                              "sd_m": {c: float(df[c].std()) for c in df.columns if c != "t"}}
                       for name, df in session.trials.items()},
            "peak_bar_force_bw": [t["peak_bar_force_bw"] for t in truth["trials"]]}


@pytest.mark.slow
def test_the_dask_path_equals_the_serial_path_and_a_resumed_run_skips_finished_items(tmp_path, monkeypatch, capsys):
    # the workers are new processes: they import this module by its name, from this folder
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))
    assert session_numbers.__module__ == Path(__file__).stem
    seeds = [3, 4, 5, 6]
    keys = [f"s{seed}" for seed in seeds]
    on_dask = batch.run_many(session_numbers, seeds, keys, tmp_path / "dask", n_workers=2, progress=True)
    assert "4/4" in capsys.readouterr().err                                   # the progress line
    serial = batch.run_many(session_numbers, seeds, keys, tmp_path / "serial", scheduler="serial", progress=False)
    assert list(on_dask) == keys and on_dask == serial
    assert all(r["problems"] == [] and r["trials"]["swing_01"]["frames"] == 51 for r in serial.values())
    assert on_dask["s3"] != on_dask["s4"]
    for k in keys:                                                            # one file per item, as returned
        assert json.loads((tmp_path / "dask" / f"{k}.json").read_text()) == on_dask[k]

    (tmp_path / "dask" / "s5.json").unlink()                                  # an interrupted run
    calls = []
    counted = lambda seed: calls.append(seed) or session_numbers(seed)
    resumed = batch.run_many(counted, seeds, keys, tmp_path / "dask", scheduler="serial", progress=False)
    assert calls == [5] and resumed == serial


def test_a_failing_item_is_recorded_and_the_others_finish(tmp_path):
    calls = []

    def job(x):
        calls.append(x)
        if x == 2:
            raise ValueError("no good")
        return {"x": x, "half": x / 2, "nan": math.nan} if x == 3 else {"x": x, "half": x / 2}

    keys = ["a", "b", "c", "d"]
    r = batch.run_many(job, [0, 1, 2, 3], keys, tmp_path, scheduler="serial", progress=False)
    assert r["a"] == {"x": 0, "half": 0.0} and r["b"] == {"x": 1, "half": 0.5}
    assert batch.is_error(r["c"]) and "ValueError: no good" in r["c"]["error"] and "Traceback" in r["c"]["error"]
    assert batch.is_error(r["d"]) and "not JSON compliant" in r["d"]["error"]        # NaN: not JSON-ready
    assert json.loads((tmp_path / "c.json").read_text()) == r["c"]
    calls.clear()
    assert batch.run_many(job, [0, 1, 2, 3], keys, tmp_path, scheduler="serial", progress=False) == r
    assert calls == []                                                        # failures are kept, not rerun ...
    batch.run_many(job, [0, 1, 2, 3], keys, tmp_path, scheduler="serial", progress=False, retry_errors=True)
    assert calls == [2, 3]                                                    # ... unless asked to
    with pytest.raises(ValueError, match="more than once"):
        batch.run_many(job, [0, 1], ["a", "a"], tmp_path, scheduler="serial")
    with pytest.raises(ValueError, match="file names"):
        batch.run_many(job, [0], ["../x"], tmp_path, scheduler="serial")


def _workers_into(q):
    from gymbar.analysis.fitting import workers
    q.put(workers())


def test_a_daemonic_worker_computes_its_jacobians_itself(monkeypatch):
    """A Dask worker (a daemonic process) may not start processes: the fits it runs (the lab's
    residual signature, a diagnosis) must not ask for Jacobian workers there."""
    import multiprocessing as mp

    from gymbar.analysis.fitting import workers

    monkeypatch.setenv("GYMBAR_WORKERS", "2")
    assert workers() == 2
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_workers_into, args=(q,), daemon=True)
    p.start()
    p.join(30)
    assert q.get(timeout=5) == 1
