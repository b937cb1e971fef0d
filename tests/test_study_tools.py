"""What the study scripts of ``tools/`` share (``tools/_study.py``): one row per seed, in seed order
whether the sessions run one at a time or N at once in forked processes, one stamped JSON file, and
no other program's file overwritten."""
from __future__ import annotations

import importlib
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

STUDY = Path(__file__).resolve().parent.parent / "tools" / "_study.py"
STAMP = "tools/a_study.py"


@pytest.fixture()
def study(monkeypatch):
    """``tools/_study.py`` imported by the name the scripts import it by (the forked workers find
    its functions under that name)."""
    monkeypatch.syspath_prepend(str(STUDY.parent))
    return importlib.import_module("_study")


def _session(seed: int) -> dict:
    """A session whose duration falls with its seed, so that with two processes the later seeds
    finish first."""
    time.sleep(0.05 * (5 - seed % 5))
    return {"seed": seed, "square": seed * seed, "pid": os.getpid()}


def test_jobs_give_the_rows_of_one_at_a_time_in_seed_order(study, tmp_path, capsys):
    seeds = [14, 10, 13, 11, 12]
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    line = lambda row: f"seed {row['seed']}"
    assert study.run("A study.\n\nMore.", STAMP, _session, line, [*map(str, seeds), "--out", str(one)]) == 0
    printed_one = capsys.readouterr().out
    assert study.run("A study.", STAMP, _session, line, [*map(str, seeds), "--out", str(two), "--jobs", "2"]) == 0
    printed_two = capsys.readouterr().out
    a, b = (json.loads(p.read_text()) for p in (one, two))
    assert a["written_by"] == b["written_by"] == STAMP and a["about"] == "A study."
    strip = lambda rows: [{k: v for k, v in r.items() if k != "pid"} for r in rows]
    assert strip(a["sessions"]) == strip(b["sessions"]) == [{"seed": s, "square": s * s} for s in seeds]
    assert {r["pid"] for r in a["sessions"]} == {os.getpid()}
    pids = {r["pid"] for r in b["sessions"]}
    assert os.getpid() not in pids and len(pids) == 2          # two forked workers did the work
    assert printed_one.splitlines()[:5] == printed_two.splitlines()[:5] == [f"seed {s}" for s in seeds]


def test_it_refuses_a_bad_job_count_and_another_programs_file(study, tmp_path, capsys):
    out = tmp_path / "out.json"
    assert study.run("A study.", STAMP, _session, str, ["1", "--out", str(out), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err and not out.exists()
    other = tmp_path / "other.json"
    other.write_text('{"written_by": "gymbar diagnose"}\n')
    assert study.run("A study.", STAMP, _session, str, ["1", "--out", str(other), "--force"]) == 1
    assert json.loads(other.read_text()) == {"written_by": "gymbar diagnose"}
    # its own previous file only with --force
    assert study.run("A study.", STAMP, _session, str, ["1", "--out", str(out)]) == 0
    assert study.run("A study.", STAMP, _session, str, ["2", "--out", str(out)]) == 1
    assert json.loads(out.read_text())["sessions"][0]["seed"] == 1
    assert study.run("A study.", STAMP, _session, str, ["2", "--out", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["sessions"][0]["seed"] == 2


def test_rerun_cases_refuses_bad_options_naming_them_before_any_session(monkeypatch, tmp_path, capsys):
    """``tools/rerun_cases.py``: ``--start-below LO HI`` is a pair of angles with 0 <= LO < HI, and
    ``--records`` must be sweep files holding every seed asked for; anything else ends the run with
    exit code 2 and a message naming the option (or the file), before any session is made or any
    file written."""
    monkeypatch.syspath_prepend(str(STUDY.parent))
    rerun = importlib.import_module("rerun_cases")
    assert rerun.start_below([0.08, 1.8]) == (0.08, 1.8) and rerun.start_below(None) is None
    records, bad, out = tmp_path / "sweep.json", tmp_path / "bad.json", tmp_path / "out.json"
    records.write_text(json.dumps({"cases": [{"seed": 12}]}))
    bad.write_text(json.dumps({"sessions": []}))
    given = ["--records", str(records)]
    cases = [([*given, "--start-below", "0.5"], "--start-below"),
             ([*given, "--start-below", "1.8", "0.08"], "--start-below"),
             ([*given, "--start-below", "a", "b"], "--start-below"),
             ([*given, "--start-below", "-0.1", "1.0"], "--start-below"),
             (["--records", str(bad)], str(bad)), (["--records", str(tmp_path / "none.json")], "none.json"),
             ([*given, "13"], "[13]"), ([], "--records")]
    for extra, named in cases:
        argv = ["12", *extra, "--out", str(out)]
        assert rerun.main(argv) == 2, argv
        assert named in capsys.readouterr().err, argv
    assert not out.exists()


def test_the_order_study_forces_the_first_naming_alone_and_puts_the_rule_back(monkeypatch):
    """``tools/order_study.py``: the runner-up is the significant first-round candidate with the
    largest held-out gain beside the first cause named (none without one), and inside
    ``first_named`` only the first naming is forced, and only to a significant candidate."""
    monkeypatch.syspath_prepend(str(STUDY.parent))
    order = importlib.import_module("order_study")
    from gymbar.analysis import diagnosis as dg

    rec = {"causes": ["two_segment_torso"], "candidates": [
        {"cause": "bar_damping", "significant": False, "heldout_gain": 0.5},
        {"cause": "active_shoulder", "significant": True, "heldout_gain": 0.17},
        {"cause": "nonlinear_shoulder", "significant": True, "heldout_gain": 0.05},
        {"cause": "two_segment_torso", "significant": True, "heldout_gain": 0.19}]}
    assert order.runner_up(rec) == "active_shoulder"
    assert order.runner_up({**rec, "causes": []}) is None
    assert order.runner_up({**rec, "candidates": rec["candidates"][-1:]}) is None
    rule = dg._name
    gains, explains = {"two_segment_torso": 0.19, "active_shoulder": 0.17}, ["two_segment_torso"]
    assert rule(gains, explains, {}) == "two_segment_torso"
    with order.first_named("active_shoulder"):
        assert dg._name(gains, explains, {}) == "active_shoulder"
        assert dg._name(gains, explains, {}) == "two_segment_torso"      # every later naming: the rule's
    assert dg._name is rule
    with order.first_named("bar_damping"):                               # not significant: the rule's
        assert dg._name(gains, explains, {}) == "two_segment_torso"
    assert dg._name is rule


def test_the_pair_study_measures_what_the_pair_removes_beyond_the_better_single(monkeypatch):
    """``tools/pair_residuals.py``: beyond the better single candidate, the pair removes
    ``sqrt(single^2 - pair^2)`` (noise units); nothing when the pair leaves as much."""
    monkeypatch.syspath_prepend(str(STUDY.parent))
    pairs = importlib.import_module("pair_residuals")
    best, beyond = pairs.beyond_first({"base": 1.0, "a": 0.5, "b": 0.3, "pair": 0.24})
    assert best == "b" and beyond == pytest.approx(0.18)
    assert pairs.beyond_first({"base": 1.0, "a": 0.5, "b": 0.3, "pair": 0.3 + 1e-9}) == ("b", 0.0)


def test_the_timing_study_moves_every_trials_key_by_the_lab_clock_and_puts_the_preparation_back(monkeypatch):
    """``tools/timing_study.py``: inside ``keyed_to`` each prepared trial's bottom becomes its lab
    key plus the session's mean difference (the differences between trials are the lab's), the
    differences are reported, and ``fitting.prepare_trials`` is the original again after the block."""
    from types import SimpleNamespace

    monkeypatch.syspath_prepend(str(STUDY.parent))
    timing = importlib.import_module("timing_study")
    from gymbar.analysis import fitting

    original = fitting.prepare_trials
    made = lambda session: [SimpleNamespace(name="a", t_ref=0.50), SimpleNamespace(name="b", t_ref=0.62)]
    monkeypatch.setattr(fitting, "prepare_trials", made)
    seen = []
    with timing.keyed_to({"a": 0.48, "b": 0.56}, seen):
        trials = fitting.prepare_trials(None)
    assert seen == pytest.approx([0.02, 0.06])
    assert [t.t_ref for t in trials] == pytest.approx([0.52, 0.60])
    assert fitting.prepare_trials is made
    monkeypatch.setattr(fitting, "prepare_trials", original)


def test_the_timing_studys_key_search_finds_each_trials_own_best_key(monkeypatch):
    """``tools/timing_study.py --fitted``: each trial's key is moved to where that trial's own
    residual is least (a grid of +-60 ms, refined by a parabola: exact for a quadratic), the other
    trials' keys untouched while it is searched, then the model fitted again; the moves are returned."""
    from types import SimpleNamespace

    monkeypatch.syspath_prepend(str(STUDY.parent))
    timing = importlib.import_module("timing_study")
    from gymbar.analysis import fitting

    target = [0.513, 0.4785]
    trials = [SimpleNamespace(t_ref=0.5), SimpleNamespace(t_ref=0.5)]
    refits = []
    problem = SimpleNamespace(
        trials=trials, _channels={}, frozen={},
        trial_residual=lambda tr, z, k: np.array([tr.t_ref - target[k], 0.01]))
    monkeypatch.setattr(fitting, "fit", lambda p, z, **kw: refits.append(z) or SimpleNamespace(z=z))
    f, moves = timing.search_keys(problem, SimpleNamespace(z="z0"), rounds=2)
    assert moves == pytest.approx([0.013, -0.0215], abs=1e-12)
    assert [t.t_ref for t in trials] == pytest.approx(target, abs=1e-12)
    assert len(refits) == 2 and f.z == "z0"


def test_the_timing_study_takes_rounds_only_with_the_key_search(monkeypatch, tmp_path, capsys):
    """``--rounds N`` needs ``--fitted`` and a count of at least 1, and is refused naming itself
    before any session is made."""
    monkeypatch.syspath_prepend(str(STUDY.parent))
    timing = importlib.import_module("timing_study")
    out = str(tmp_path / "t.json")
    for argv in (["1", "--rounds", "3", "--out", out], ["1", "--fitted", "--rounds", "0", "--out", out],
                 ["1", "--fitted", "--out", out, "--rounds"]):
        assert timing.main(argv) == 2
        assert "--rounds" in capsys.readouterr().err
    assert not (tmp_path / "t.json").exists()


def test_the_spine_split_study_tells_a_body_from_a_split_no_gymnast_has(monkeypatch, tmp_path, capsys):
    """``tools/spine_split.py``: a split is a body when the lower part's mass centre lies inside it
    and both parts' inertias are positive. The book's torso (mass centre high, 0.17 of 0.48 m from
    the shoulder) split at half its length is a body with 60 % of the mass above (the default
    split's share) and not with 50 % (the lower part's centre would lie in the upper part); an
    upper part of 75 % of the length with 30 % of the mass is not either. The lab's split of a torso
    whose drawn shares make a body is those shares; otherwise the nearest mass share that does. It
    refuses to run without the run's file, or with one that lacks a seed asked for."""
    monkeypatch.syspath_prepend(str(STUDY.parent))
    tool = importlib.import_module("spine_split")
    torso = {"length": 0.479, "mass": 29.33, "com": 0.171, "inertia": 1.31}
    assert all(tool.is_body(torso, 0.5, 0.6).values())
    assert tool.is_body(torso, 0.5, 0.5) == {"lower_centre_inside": False, "inertias_positive": True}
    assert not tool.is_body(torso, 0.75, 0.3)["lower_centre_inside"]
    assert tool.lab_split(torso, {"length_fraction": 0.5, "mass_fraction": 0.6}) == (0.5, 0.6)
    lf, mf = tool.lab_split(torso, {"length_fraction": 0.5, "mass_fraction": 0.5})
    assert lf == 0.5 and mf != 0.5 and all(tool.is_body(torso, lf, mf).values())
    for d in np.arange(0.025, abs(mf - 0.5) - 1e-9, 0.025):      # no nearer share makes a body
        assert not any(all(tool.is_body(torso, 0.5, 0.5 + sign * d).values()) for sign in (-1.0, 1.0))
    assert tool.main(["1", "--out", str(tmp_path / "x.json")]) == 2          # no --fits FILE
    assert "--fits" in capsys.readouterr().err
    other = tmp_path / "fits.json"
    other.write_text(json.dumps({"sessions": [{"seed": 2}]}))
    assert tool.main(["1", "--fits", str(other), "--out", str(tmp_path / "x.json")]) == 2
    assert "[1]" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
