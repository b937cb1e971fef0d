"""The diagnosis, tested blind: the virtual lab hides an effect (or none) chosen by a seed, only the
session is written where the diagnosis can see it, and ``python -m gymbar diagnose`` must name it.

The quick subset here covers every cause and none, raw and filtered data, several rates and noise
levels and subtle cases (signature 1.5-2x the noise); ``make sweep`` runs 40 sessions.
"""
import subprocess
import sys

import numpy as np
import pytest

from gymbar.analysis.diagnosis import noise_level, prepare_trial, rigid_torso_ratio
from gymbar.session import read_session
from gymbar.lab.sessions import SessionSpec, make_session
from gymbar.core.options import EXTENSIONS
from gymbar.lab.sweep import CLASSES, case_spec, run_case

# (seed, subtle): seed % 5 picks the class, (seed // 5) % 2 == 1 means low-pass filtered
CASES = [
    (0, False),    # none, raw
    (5, False),    # none, filtered
    (1, False),    # bar damping, raw
    (7, True),     # nonlinear shoulder, filtered, subtle
    (3, False),    # active shoulder, raw
    (9, False),    # two-segment torso, filtered
    (12, True),    # nonlinear shoulder, raw, subtle
    (16, True),    # bar damping, filtered, subtle
]


def test_cases_cover_every_cause_none_raw_filtered_and_subtle():
    drawn = [case_spec(seed, subtle)[1] for seed, subtle in CASES]
    assert {d["effect"] for d in drawn} == set(CLASSES)
    assert {d["cutoff_hz"] is None for d in drawn} == {True, False}
    assert any(d["subtle"] and d["effect"] != "none" for d in drawn)
    assert all(1e-3 <= d["noise_m"] <= 3e-3 and 120 <= d["rate"] <= 240 for d in drawn)


@pytest.mark.parametrize("seed, subtle", CASES)
def test_diagnosis_names_the_hidden_effect(seed, subtle, tmp_path):
    case = run_case(seed, tmp_path, subtle=subtle)
    expected = [] if case["effect"] == "none" else [case["effect"]]
    assert case["causes"] == expected, case["report"]
    if expected:
        assert case["heldout_gain"] > 0.03
        assert case["extended_rms_m"] < case["baseline_rms_m"]
    # the result follows the contract, and the report says what was decided
    r = case["result"]
    assert set(r["causes"]) <= set(EXTENSIONS)
    assert r["baseline"]["rms_m"] > 0 and r["extended"]["rms_m"] > 0
    assert isinstance(r["heldout_gain"], float)
    assert {c["cause"] for c in r["candidates"]} == set(EXTENSIONS)
    assert all(set(c) >= {"cause", "rms_m", "score"} for c in r["candidates"])
    assert "verdict" in case["report"]


def test_bad_session_exits_non_zero_naming_the_problem(tmp_path):
    make_session(SessionSpec(seed=1, n_trials=2), tmp_path / "S")
    trial = tmp_path / "S" / "trials" / "swing_01.csv"
    trial.write_text(trial.read_text().replace("hip_y", "hipy", 1))
    out = tmp_path / "r.json"
    proc = subprocess.run([sys.executable, "-m", "gymbar", "diagnose", str(tmp_path / "S"), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "swing_01.csv" in proc.stderr and "hip_y" in proc.stderr
    assert not out.exists()


@pytest.fixture(scope="module")
def rigid_session(tmp_path_factory):
    path = tmp_path_factory.mktemp("rigid") / "S"
    make_session(SessionSpec(seed=4, effect="nonlinear_shoulder", magnitude=0.5, n_trials=3, noise=0.002), path)
    return read_session(path)


def test_noise_is_estimated_from_the_data(rigid_session):
    trials = [prepare_trial(n, df, rigid_session.model) for n, df in rigid_session.trials.items()]
    assert noise_level(trials) == pytest.approx(0.002, rel=0.15)


def test_rigid_torso_check_is_quiet_for_a_rigid_torso_and_loud_for_a_bending_one(rigid_session, tmp_path):
    trials = [prepare_trial(n, df, rigid_session.model) for n, df in rigid_session.trials.items()]
    assert rigid_torso_ratio(trials) < 2.0
    make_session(SessionSpec(seed=4, effect="two_segment_torso", magnitude=0.4, n_trials=3, noise=0.002),
                 tmp_path / "B")
    bent = read_session(tmp_path / "B")
    trials = [prepare_trial(n, df, bent.model) for n, df in bent.trials.items()]
    assert rigid_torso_ratio(trials) > 4.0


def test_joint_angles_from_noise_free_markers_are_the_prescribed_ones(tmp_path):
    make_session(SessionSpec(seed=8, n_trials=2, noise=0.0), tmp_path / "S")
    truth = make_session(SessionSpec(seed=8, n_trials=2, noise=0.0), tmp_path / "S2")
    s = read_session(tmp_path / "S")
    from gymbar.core.technique import Technique, joint_angles
    for (name, df), tt in zip(s.trials.items(), truth["trials"]):
        tr = prepare_trial(name, df, s.model)
        tech = Technique(**tt["technique"])
        phi_s, phi_h = joint_angles(tech, tt["bottom_time_s"])
        t_sim = tr.t + tt["measurement"]["start"]
        sign = -1.0 if tt["measurement"]["mirror"] else 1.0
        assert np.max(np.abs(tr.phi_s(tr.t) - sign * phi_s(t_sim))) < 2e-3
        assert np.max(np.abs(tr.phi_h(tr.t) - sign * phi_h(t_sim))) < 2e-3
