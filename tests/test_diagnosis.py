"""The diagnosis, tested blind on data its own model did not make.

Every session here comes from the virtual lab's independent simulator (hand-written Newton-Euler,
scipy's integrator: ``gymbar.lab.truth``) with a real lab's errors: ``model.json`` values off by
their measurement errors, skin markers (offsets and slides), noise, some of them filtered.  Only
the session is written where the diagnosis can see it; ``gymbar diagnose`` runs as a user runs it.
The blind cases: nothing missing (raw and filtered, which must not be blamed on anything), a clear
effect of each kind that must be named, two at once, a knee that bends and a grip that slips
(outside the vocabulary: the honest answer is "unexplained"), and a session the base model cannot
fit at all (labels swapped by a typo), which must be reported as a failed fit, never as "nothing
missing".  ``make sweep`` measures the rates
over a hundred sessions; these are the fast guarantees.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gymbar.analysis import crossval
from gymbar.analysis import diagnosis as dg
from gymbar.analysis.fitting import CANDIDATES, Problem, facing, prepare_trials
from gymbar.analysis.noise import estimate_noise
from gymbar.lab.sessions import SessionSpec, calibrate, effect, make_session
from gymbar.session import read_session

ENV = {**os.environ, "GYMBAR_WORKERS": "1"}     # pytest-xdist runs two tests at once on two cores


def diagnose(session, tmp_path):
    out = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, "-m", "gymbar", "diagnose", str(session), "--out", str(out)],
                          capture_output=True, text=True, env=ENV)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text()), proc.stdout


def blind(tmp_path, seed, effects=(), ratios=(), **kw):
    spec = SessionSpec(seed=seed, effects=tuple(effects), **kw)
    if effects:
        spec = calibrate(spec, ratios)
    session, truth = tmp_path / "session", tmp_path / "elsewhere" / "truth.json"
    make_session(spec, session, truth)
    return session, json.loads(truth.read_text())


def check_contract(r):
    assert set(r["causes"]) <= set(CANDIDATES)
    assert r["baseline"]["rms_m"] > 0 and r["extended"]["rms_m"] > 0
    assert isinstance(r["heldout_gain"], float) and isinstance(r["unexplained"], bool)
    assert {c["cause"] for c in r["candidates"]} == set(CANDIDATES) or r["fit_failed"]
    assert all(set(c) >= {"cause", "rms_m", "score", "null_quantile"} for c in r["candidates"])
    for key, p in r["parameters"].items():
        assert set(p) >= {"reported", "fitted", "shift_se"}, key
    # each candidate's held-out errors by trial add up to its held-out RMS (every trial has its own
    # number of frames), and a fold is called diverged exactly where its error exceeds the base
    # model's on that trial by the factor, in sums of squares
    base = r["baseline"]["heldout_rms_by_trial_m"]
    for c in r["candidates"]:
        by_trial = c["heldout_rms_by_trial_m"]
        assert set(by_trial) == set(base)
        assert min(by_trial.values()) <= c["heldout_rms_m"] <= max(by_trial.values())
        assert set(c["diverged_folds"]) == {k for k, v in by_trial.items() if v ** 2 > crossval.DIVERGED * base[k] ** 2}
        # the trimmed gain leaves out the one fold the candidate predicts worst relative to the base
        # model, so it is at least the pooled gain (a weighted mean of the folds' ratios, less its largest)
        t = c["trimmed"]["heldout_gain"]
        assert t >= c["heldout_gain"] - 1e-12
        assert set(c["trimmed"]["null_quantiles"]) == set(c["null_quantiles"])
        # a fit that stopped at the iteration limit is said so, not passed off as converged
        assert 1 <= c["iterations"] <= dg.FIT_MAX_ITER and (c["converged"] or c["iterations"] == dg.FIT_MAX_ITER)
        assert c["converged"] or c["last_decrease"] is None or c["last_decrease"] >= dg.FIT_TOL
    # each first-round candidate is significant exactly when its recorded gain, by the statistic the
    # result names, exceeds its recorded null's threshold (and its fit is physical)
    fr = r["first_round"]
    assert fr["statistic"] in dg.FIRST_ROUND_STATISTICS and fr["scale"] > 0
    for c in r["candidates"]:
        g = c["trimmed"]["heldout_gain"] if fr["statistic"] == "trimmed" else c["heldout_gain"]
        null = c["trimmed"] if fr["statistic"] == "trimmed" else c
        med = null["null_median"]
        assert c["significant"] == bool(c["physical"] and g > med + fr["scale"] * (null["null_quantiles"]["0.99"] - med))
    # the decision rules replayed on the recorded numbers (the sweep's sensitivity tables use this)
    # give the verdict the diagnosis reached while fitting
    assert dg.replay(r) == {k: r[k] for k in ("causes", "unexplained", "fit_failed")}


@pytest.mark.slow
@pytest.mark.parametrize("seed, cutoff", [(101, None), (102, 8.0)], ids=["raw", "filtered"])
def test_nothing_missing_is_blamed_on_nothing(tmp_path, seed, cutoff):
    session, truth = blind(tmp_path, seed, cutoff=cutoff, rate=200.0, noise=0.0015, uncertainty="stated")
    r, report = diagnose(session, tmp_path)
    check_contract(r)
    assert r["causes"] == [], report
    assert not r["unexplained"], report
    assert "nothing the candidates describe is missing" in report


@pytest.mark.slow
@pytest.mark.parametrize("name, seed", [("bar_damping", 111), ("active_shoulder", 112)])
def test_a_clear_effect_is_named(tmp_path, name, seed):
    session, truth = blind(tmp_path, seed, [effect(name, seed)], [4.0], noise=0.002, uncertainty="none")
    r, report = diagnose(session, tmp_path)
    check_contract(r)
    assert r["causes"][:1] == [name], report
    assert r["heldout_gain"] > 0 and r["extended"]["rms_m"] < r["baseline"]["rms_m"]
    named = next(c for c in r["candidates"] if c["cause"] == name)
    assert named["heldout_gain"] > named["null_quantile"]


@pytest.mark.slow
def test_two_effects_are_both_named(tmp_path):
    """A damped bar and a stiffening shoulder at once (each alone 4x the noise): the second cause is
    named on top of the first, and it passes the second round's own tests (its null's 99.9 %
    threshold around the extended fit, and most of the gain it had alone kept on top of the first)."""
    hidden = ["bar_damping", "nonlinear_shoulder"]
    session, truth = blind(tmp_path, 141, [effect(n, 141) for n in hidden], [4.0, 4.0], noise=0.002)
    r, report = diagnose(session, tmp_path)
    check_contract(r)
    assert sorted(r["causes"]) == sorted(hidden), report
    second = next(c for c in r["second_round"]["candidates"] if c["cause"] == r["causes"][1])
    assert second["passes_second"] and second["heldout_gain"] > second["second_threshold"]
    assert r["extended"]["rms_m"] < r["baseline"]["rms_m"]


@pytest.mark.slow
def test_a_bent_knee_is_unexplained(tmp_path):
    session, truth = blind(tmp_path, 121, [effect("knee_bend", 121)], [3.0], noise=0.002)
    r, report = diagnose(session, tmp_path)
    assert r["unexplained"] is True, report
    assert any("legs are not rigid" in w for w in r["warnings"]), report
    assert "unexplained: yes" in report


@pytest.mark.slow
def test_a_slipping_grip_is_unexplained(tmp_path):
    """Hands that slip round the bar under load (outside the vocabulary; 5x the noise): the fitted
    friction coefficient absorbs the slip and no residual test sees it, but the final model needs the
    grip's friction far below its measurement, which no candidate explains."""
    session, truth = blind(tmp_path, 151, [effect("hand_slip", 151)], [5.0], noise=0.002)
    r, report = diagnose(session, tmp_path)
    check_contract(r)
    assert r["unexplained"] is True, report
    assert r["friction_check"]["flag"] and r["friction_check"]["shift_se"] < r["friction_check"]["limit_se"]
    assert any("less energy on the bar than their measured friction allows" in w for w in r["warnings"]), report
    assert "unexplained: yes" in report


@pytest.mark.slow
def test_a_fit_that_fails_is_reported_not_excused(tmp_path):
    session, _ = blind(tmp_path, 131, noise=0.002, n_trials=3)
    for csv in (session / "trials").glob("*.csv"):          # a typo: hip and ankle labels swapped
        text = csv.read_text().splitlines()
        head = text[0].split(",")
        i, j = head.index("hip_x"), head.index("ankle_x")
        head[i], head[j] = head[j], head[i]
        i, j = head.index("hip_y"), head.index("ankle_y")
        head[i], head[j] = head[j], head[i]
        csv.write_text("\n".join([",".join(head)] + text[1:]) + "\n")
    r, report = diagnose(session, tmp_path)
    assert r["fit_failed"] is True and r["unexplained"] is True, report
    assert r["causes"] == []
    assert dg.replay(r) == {"causes": [], "unexplained": True, "fit_failed": True}
    assert "fit failed" in report and "nothing the candidates describe is missing" not in report


def test_bad_session_exits_non_zero_naming_the_problem(tmp_path):
    make_session(SessionSpec(seed=1, n_trials=2, duration=0.5), tmp_path / "S")
    trial = tmp_path / "S" / "trials" / "swing_01.csv"
    trial.write_text(trial.read_text().replace("hip_y", "hipy", 1))
    out = tmp_path / "r.json"
    proc = subprocess.run([sys.executable, "-m", "gymbar", "diagnose", str(tmp_path / "S"), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "swing_01.csv" in proc.stderr and "hip_y" in proc.stderr
    assert not out.exists()


# --- the pieces, against the lab's truth ----------------------------------------------------------
def test_noise_model_recovers_level_and_filter(tmp_path):
    for seed, rate, noise, cutoff in ((141, 200.0, 0.002, None), (142, 150.0, 0.001, 10.0)):
        make_session(SessionSpec(seed=seed, rate=rate, noise=noise, cutoff=cutoff, n_trials=3, uncertainty="none"),
                     tmp_path / f"S{seed}")
        nm = estimate_noise(prepare_trials(read_session(tmp_path / f"S{seed}")))
        assert nm.white_sd == pytest.approx(noise, rel=0.25)
        if cutoff is None:
            assert nm.cutoff is None
        else:
            assert nm.cutoff == pytest.approx(cutoff, rel=0.2)


def test_facing_is_found_for_every_trial(tmp_path):
    truth = make_session(SessionSpec(seed=151, n_trials=5, duration=1.0, uncertainty="none"), tmp_path / "S")
    trials = prepare_trials(read_session(tmp_path / "S"))
    assert [tr.mirrored for tr in trials] == [t["measurement"]["mirror"] for t in truth["trials"]]


def test_the_fit_recovers_the_skin_markers_of_noise_free_data(tmp_path):
    """Noise-free, with skin markers and the true base values: the base model with its skin
    nuisance fits to well below a millimetre and finds the lab's offsets."""
    truth = make_session(SessionSpec(seed=161, n_trials=3, noise=0.0, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    s.model = {k: v for k, v in truth["true_model"].items()}
    trials = prepare_trials(s)
    from gymbar.analysis.fitting import SKIN, fit
    from gymbar.analysis.noise import NoiseModel

    p = Problem(s.model, trials, (), NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0))
    f = fit(p, free=p.state_columns(), max_iter=15, final_jacobian=False)
    f = fit(p, f.z, max_iter=20, final_jacobian=False)
    assert f.rms * 0.002 < 2e-4
    fitted = p.skin_values(f.z)
    for (name, marker, kind, comp), value in zip(SKIN, fitted):
        if kind == "offset":
            true = truth["skin_markers"]["offsets_m"][marker][comp]
            assert abs(value - true) < 1e-3, name
    assert facing(trials[0].markers) == 1


def test_every_candidate_at_zero_is_the_base_model_at_any_nuisance_values(tmp_path):
    """A candidate's held-out gain is measured from the base fit: at zero magnitude it must be the
    base model, whatever the nuisances (base values moved, skin markers, initial states) -- the
    torso candidate once reproduced it only at the reported torso values."""
    from gymbar.analysis.diagnosis import _embed
    from gymbar.analysis.noise import NoiseModel

    make_session(SessionSpec(seed=171, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    base = Problem(s.model, prepare_trials(s), (), nm)
    z = base.z0()
    rng = np.random.default_rng(0)
    z[:base.n_nuis + base.n_skin] = rng.normal(0.0, 1.0, base.n_nuis + base.n_skin)
    r0 = base.residual(z)
    for cause in CANDIDATES:
        p = Problem(s.model, prepare_trials(s), (cause,), nm)
        r1 = p.residual(_embed(base, z, p))                  # data, priors, then the cause's priors
        assert np.max(np.abs(r1[:len(r0)] - r0)) < 1e-3, cause   # noise units: 2 micrometres
        assert np.all(r1[len(r0):] == 0.0), cause


@pytest.mark.slow
def test_a_jacobian_is_a_smooth_function_of_the_point(tmp_path):
    """The null pushes noise through the Jacobian at the fit's end point, and a flat direction lets
    that point move (by 1.3e-4 between two BLAS thread counts, on the imported session of chapter
    10).  The Jacobian must then move smoothly with the point: its columns are differences of the
    residual with the integrator's steps frozen, not of the adaptive integration, whose step
    sequence jumps as the point moves (a candidate column then jumped by 2e-3 relative, and a
    printed null threshold with it).  Along a line through parameter space, the second differences
    of the candidates' columns stay at the smooth function's level: 2e-8 here, where the adaptive
    differences jumped by 2e-5 (1e-3 on the imported session); with the code before the fix this
    test fails."""
    from gymbar.analysis.diagnosis import _cause_columns, _embed
    from gymbar.analysis.noise import NoiseModel

    make_session(SessionSpec(seed=172, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    base = Problem(s.model, prepare_trials(s), (), nm)
    rng = np.random.default_rng(3)
    line = rng.normal(0.0, 1.0, base.n)
    line *= 1e-2 / np.max(np.abs(line))
    for cause in ("nonlinear_shoulder", "bar_damping"):
        C = []
        p = Problem(s.model, prepare_trials(s), (cause,), nm)    # each Jacobian freezes its own steps
        cols = _cause_columns(p, cause)
        for s_ in np.linspace(0.0, 1.0, 21):
            zp = _embed(base, base.z0() + s_ * line, p)
            C.append(p.jacobian(zp, columns=cols)[:, cols])
        C = np.array(C)
        second = np.linalg.norm(C[2:] - 2 * C[1:-1] + C[:-2], axis=1) / np.linalg.norm(C[1:-1], axis=1)
        assert np.max(second) < 1e-6, (cause, np.max(second, axis=1))


def test_the_rigidity_tests_see_a_segment_that_stretches_not_one_that_turns():
    """A marker pair's distance residual is the part of their residuals' difference along the
    measured line: the ankle's residual away from the hip is the legs' misfit in full, one across the
    line (a turn of the rigid segment, to first order) none of it; the slow part keeps what lies below
    SLOW_HZ and removes the rest (and the mean)."""
    rate, n = 200.0, 400                                  # 2 s: whole periods of 1 and 10 Hz
    t = np.arange(n) / rate
    M = np.zeros((n, 8))
    M[:, 6:8] = np.column_stack([0.9 * np.sin(t), -0.9 * np.cos(t)])   # ankle 0.9 m from the hip, turning
    u = M[:, 6:8] / 0.9
    slow, fast = 0.004 * np.sin(2 * np.pi * 1.0 * t), 0.002 * np.sin(2 * np.pi * 10.0 * t)
    along = np.zeros((n, 8, 1))
    along[:, 6:8, 0] = (0.001 + slow + fast)[:, None] * u                 # ankle residual along the leg
    across = np.zeros((n, 8, 1))
    across[:, 6:8, 0] = 0.003 * np.column_stack([u[:, 1], -u[:, 0]])    # ... and across it
    a, b = dg.RIGID_PAIRS["legs"]
    d = dg._distance_residual(M, along, a, b)
    assert np.allclose(d[:, 0], 0.001 + slow + fast, atol=1e-15)
    assert np.max(np.abs(dg._distance_residual(M, across, a, b))) < 1e-15
    # the hip's residual along the line shortens the distance as much as the ankle's lengthens it
    hip = np.zeros((n, 8, 1))
    hip[:, 4:6, 0] = 0.002 * u
    assert np.allclose(dg._distance_residual(M, hip, a, b), -0.002, atol=1e-15)
    kept = dg._slow_part(d, rate)[:, 0]
    assert dg.SLOW_HZ > 1.0 and dg.SLOW_HZ < 10.0
    assert np.max(np.abs(kept - slow)) < 1e-12


def test_a_second_cause_not_significant_alone_is_named_only_if_it_removes_structure():
    """``SECOND_UNSEEN``, replayed on recorded sweep sessions (``data/sweep/current/second_unseen.json``:
    every calibration and ``development4`` session in which a second-round candidate passed its null
    without being significant alone, run on the code that records its structure test).  Such a
    candidate is named second with a share just above the structure it kept, never with one just
    below it; without the rule, the verdict is the one the code reached while fitting (it ran
    without it)."""
    from pathlib import Path

    recs = json.loads((Path(__file__).parents[1] / "data/sweep/current/second_unseen.json").read_text())["cases"]
    tried = 0
    for rec in recs:
        # these records were run with the pooled first round at the null scale of their code (1.8, while
        # the pull had five pulses): replayed under those rules
        opts = {"first_statistic": "pooled", "null_scale": 1.8}
        assert dg.replay(rec, second_unseen=None, **opts)["causes"] == rec["causes"]
        for c in rec["second_round"]["candidates"]:
            if not c["unseen_second"]:
                continue
            assert c["gain_alone"] is None and c["heldout_gain"] > c["second_threshold"] and c["physical"]
            kept = c["structure_kept"]
            below = dg.replay(rec, second_unseen=kept * (1 - 1e-9), **opts)["causes"]
            above = dg.replay(rec, second_unseen=kept * (1 + 1e-9), **opts)["causes"]
            assert c["cause"] not in below
            assert below[:1] == above[:1] == rec["second_round"]["given"]
            # named, unless another candidate passes as well and is preferred (_name)
            others = below[1:] + [o["cause"] for o in rec["second_round"]["candidates"]
                                  if o is not c and o["unseen_second"] and o["structure_kept"] <= kept * (1 + 1e-9)]
            assert len(above) == 2 and (above[1] == c["cause"] or above[1] in others)
            tried += 1
    assert tried >= 10


def test_a_second_held_back_by_retain_is_admitted_by_its_own_structure_at_the_share_given():
    """``replay(second_held=...)`` on recorded sweep sessions (``data/sweep/current/below_retain.json``:
    the sessions in which a second-round candidate passed every gain test but ``SECOND_RETAIN``'s, run
    on the code that records its structure, ``below_retain``, before ``SECOND_HELD`` was a rule).
    With the rule not applied the verdict is the one the code reached while fitting; such a
    candidate is admitted with a share just above the structure it kept, never just below it; and
    the default is the module's ``SECOND_HELD``."""
    from pathlib import Path

    recs = json.loads((Path(__file__).parents[1] / "data/sweep/current/below_retain.json").read_text())["cases"]
    tried = 0
    for rec in recs:
        if not rec.get("second_round"):
            continue
        # replayed under the first round's rule that made the record (its statistic and null scale)
        opts = {"first_statistic": rec["first_round"]["statistic"], "null_scale": rec["first_round"]["scale"]}
        assert dg.replay(rec, second_held=None, **opts)["causes"] == rec["causes"]
        assert dg.replay(rec, **opts) == dg.replay(rec, second_held=dg.SECOND_HELD, **opts)
        for c in rec["second_round"]["candidates"]:
            kept = (c.get("below_retain") or {}).get("structure_kept")
            if kept is None:
                continue
            assert not c["passes_second"] and c["heldout_gain"] > c["second_threshold"]
            eps = 1e-9 * max(abs(kept), 1e-6)          # a share kept can be 0 (the candidate left no structure)
            below = dg.replay(rec, second_held=kept - eps, **opts)["causes"]
            above = dg.replay(rec, second_held=kept + eps, **opts)["causes"]
            assert c["cause"] not in below
            assert below[:1] == above[:1] == rec["causes"][:1]
            # admitted, unless another admitted candidate is preferred (_name)
            others = below[1:] + [o["cause"] for o in rec["second_round"]["candidates"] if o is not c
                                  and (o.get("below_retain") or {}).get("structure_kept") is not None
                                  and o["below_retain"]["structure_kept"] <= kept + eps]
            assert len(above) == 2 and (above[1] == c["cause"] or above[1] in others)
            tried += 1
    assert tried >= 20


def _cand(cause, gain, trimmed, *, diverged=False, significant=None, left=1.0, explains=False, trimmed_left=None):
    """A hand-made first-round record: nulls at median 0 with their 99 % quantile at 0.01 (so the
    threshold is NULL_SCALE x 0.01), for the pooled and the trimmed gain alike."""
    q = {str(p): 0.01 for p in (0.9, 0.95, 0.99, 0.995, 0.999)}
    sig = gain > dg.NULL_SCALE * 0.01 if significant is None else significant
    rec = {"cause": cause, "heldout_gain": gain, "physical": True, "null_median": 0.0, "null_quantiles": q,
           "significant": sig, "diverged_folds": {"swing_03": 12.0} if diverged else {},
           "trimmed": {"heldout_gain": trimmed, "null_median": 0.0, "null_quantiles": q}}
    if sig:
        rec.update({"structure_left": left, "explains_structure": explains})
    if trimmed_left is not None:
        rec["trimmed"].update({"structure_left": trimmed_left, "explains_structure": False})
    return rec


def test_the_first_round_is_replayed_with_each_statistic_from_its_own_records():
    """A pull whose pooled gain one diverged fold sank (-0.7) but whose other folds gained (+0.2), and
    a stiffening significant by both: the pooled round names the stiffening; the trimmed and the
    rescued rounds both judge the pull by its trimmed gain and name it, as it leaves less structure;
    without the pull's recorded structure the round cannot be replayed; a stiffening that explains
    the structure is named whatever the pull gains."""
    stiff = _cand("nonlinear_shoulder", 0.07, 0.12, left=1.8)
    pull = _cand("active_shoulder", -0.74, 0.21, diverged=True, trimmed_left=0.6)
    rec = {"candidates": [stiff, pull]}
    assert dg.first_round(rec, "pooled")[0] == "nonlinear_shoulder"
    assert dg.first_round(rec, "trimmed")[0] == "active_shoulder"
    cause, sig = dg.first_round(rec, "rescued")
    assert cause == "active_shoulder" and sig["nonlinear_shoulder"][0] == 0.07 and sig["active_shoulder"][0] == 0.21
    # a trimmed gain below its threshold is not significant, however the pooled one fails
    weak = _cand("active_shoulder", -0.74, 0.5 * dg.NULL_SCALE * 0.01, diverged=True)
    assert dg.first_round({"candidates": [stiff, weak]}, "rescued")[0] == "nonlinear_shoulder"
    assert dg.first_round({"candidates": [stiff, _cand("active_shoulder", -0.74, 0.21, diverged=True)]}, "trimmed") is None
    explained = _cand("nonlinear_shoulder", 0.07, 0.12, left=0.0, explains=True)
    assert dg.first_round({"candidates": [explained, pull]}, "rescued")[0] == "nonlinear_shoulder"
    assert dg.first_round({"candidates": [_cand("bar_damping", 0.001, 0.002)]}, "pooled") == (None, {})
    with pytest.raises(ValueError, match="statistic"):
        dg.first_round(rec, "median")


def test_replay_follows_the_first_rounds_statistic_and_keeps_the_pooled_gains_for_the_second():
    """A run whose first round was judged by the trimmed gain named the pull (its pooled gain sank by
    one diverged fold): replayed with that statistic it names the pull again, with the structure
    recorded for it; replayed with the pooled gain the first cause would be the stiffening, whose
    second round was never run, so the replay says it cannot tell (None).  A second candidate that
    keeps too little of its *pooled* gain alone is not named on top."""
    stiff = _cand("nonlinear_shoulder", 0.07, 0.12, left=1.8)
    pull = _cand("active_shoulder", -0.74, 0.21, diverged=True, significant=True, left=0.6)
    for c in (stiff, pull):
        c.update({"structure": {}, "shifts_se": {}})
    second = {"cause": "nonlinear_shoulder", "heldout_gain": 0.02, "second_threshold": 0.01, "physical": True,
              "gain_alone": 0.07, "structure_left": 0.1, "structure_kept": 0.1, "explains_structure": True,
              "structure": {}, "shifts_se": {}}
    run = {"causes": ["active_shoulder"], "candidates": [stiff, pull], "fit_failed": False, "structure": {},
           "base_structure": {}, "parameters": {}, "second_round": {"given": ["active_shoulder"], "candidates": [second]}}
    assert dg.replay(run, first_statistic="trimmed") == {"causes": ["active_shoulder"], "unexplained": False,
                                                          "fit_failed": False}
    assert dg.replay(run, first_statistic="pooled") is None
    # the gain that decided, and its threshold, follow the statistic the result names
    assert dg.deciding_gain(pull, {"first_round": {"statistic": "trimmed", "scale": 2.0}}) == (0.21, 2.0 * 0.01)
    assert dg.deciding_gain(pull, {}) == (-0.74, dg.NULL_SCALE * 0.01)
    # "significant alone", for the second round, is by the pooled gain whatever names the first cause
    assert dg._alone(run["candidates"], "trimmed", dg.TRIMMED_SCALE) == {"nonlinear_shoulder": 0.07}
    assert dg._alone(run["candidates"], "pooled", 0.07 / 0.01) == {}
    # the stiffening kept 0.02 / 0.07 = 0.29 of its pooled gain alone (below SECOND_RETAIN); with a
    # larger gain on top it keeps enough and is named second
    assert 0.02 / 0.07 < dg.SECOND_RETAIN < 0.06 / 0.07
    run["second_round"]["candidates"][0]["heldout_gain"] = 0.06
    run["causes"] = ["active_shoulder", "nonlinear_shoulder"]
    assert dg.replay(run, first_statistic="trimmed")["causes"] == ["active_shoulder", "nonlinear_shoulder"]


def test_a_second_held_back_by_retain_is_named_when_it_removes_the_first_causes_structure():
    """``SECOND_HELD``: a stiffening on top of a pull that keeps 0.29 of its gain alone (below
    ``SECOND_RETAIN``) is named second when its extended model keeps at most ``SECOND_HELD`` of the
    structure the pull left (its ``below_retain`` test), not when it keeps more, nor with the rule
    off; one that never passed the other gain tests (no ``below_retain``) is never named by it."""
    pull = _cand("active_shoulder", 0.21, 0.21, significant=True, left=0.6)
    pull.update({"structure": {}, "shifts_se": {}})
    second = {"cause": "nonlinear_shoulder", "heldout_gain": 0.02, "second_threshold": 0.01, "physical": True,
              "gain_alone": 0.07, "retained": 0.02 / 0.07, "passes_second": False, "shifts_se": {}}
    assert 0.02 / 0.07 < dg.SECOND_RETAIN and 0.0 < dg.SECOND_HELD < dg.SECOND_STRUCTURE
    stiff = _cand("nonlinear_shoulder", 0.07, 0.07, significant=True, left=1.8)
    stiff.update({"structure": {}, "shifts_se": {}})
    run = {"causes": ["active_shoulder"], "candidates": [pull, stiff], "fit_failed": False, "structure": {},
           "base_structure": {}, "parameters": {}, "second_round": {"given": ["active_shoulder"], "candidates": [second]}}
    for kept, named in ((0.5 * dg.SECOND_HELD, True), (dg.SECOND_HELD * (1 + 1e-9), False)):
        second["below_retain"] = {"structure": {}, "structure_left": kept * 0.6, "structure_kept": kept,
                                  "explains_structure": True}
        assert dg._held_seconds([second]) == ({"nonlinear_shoulder"} if named else set())
        assert dg.replay(run)["causes"] == (["active_shoulder", "nonlinear_shoulder"] if named else ["active_shoulder"])
        assert dg.replay(run, second_held=None)["causes"] == ["active_shoulder"]
    # a first cause that left no structure gives no share kept: nothing is held
    second["below_retain"]["structure_kept"] = None
    assert dg._held_seconds([second]) == set() and dg.replay(run)["causes"] == ["active_shoulder"]
    del second["below_retain"]
    assert dg.replay(run, second_held=1.0)["causes"] == ["active_shoulder"]


def test_a_record_is_replayed_under_the_null_scale_it_was_made_with():
    """``pooled_scale``: a stiffening whose pooled gain lies between 1.8 and 1.9 times its null's
    distance to the 99 % quantile (named by rules at 1.8, not at 1.9) is named by the replay at
    ``pooled_scale=1.8`` and by ``first_round`` too, not at 2.0; for a first round judged by the
    trimmed gain, "significant alone" in the second round follows ``pooled_scale`` as well."""
    stiff = _cand("nonlinear_shoulder", 0.0185, 0.0185, significant=True, left=0.5)
    stiff.update({"structure": {}, "shifts_se": {}})
    run = {"causes": ["nonlinear_shoulder"], "candidates": [stiff], "fit_failed": False, "structure": {},
           "base_structure": {}, "parameters": {}, "second_round": {"given": ["nonlinear_shoulder"], "candidates": []}}
    assert dg.replay(run, pooled_scale=1.8, first_statistic="pooled")["causes"] == ["nonlinear_shoulder"]
    assert dg.first_round(run, "pooled", pooled_scale=1.8)[0] == "nonlinear_shoulder"
    assert dg.first_round(run, "pooled", pooled_scale=2.0)[0] is None
    # an explicit null_scale wins over pooled_scale for the statistic judged
    assert dg.first_round(run, "pooled", 2.0, pooled_scale=1.8)[0] is None
    assert dg._alone(run["candidates"], "trimmed", dg.TRIMMED_SCALE, pooled_scale=1.8) == {"nonlinear_shoulder": 0.0185}
    assert dg._alone(run["candidates"], "trimmed", dg.TRIMMED_SCALE, pooled_scale=2.0) == {}


@pytest.mark.slow
def test_a_first_fit_left_in_a_poorer_point_is_fitted_again_from_an_extended_models_point(tmp_path):
    """``REFIT_MARGIN`` (``_refit_first``): a model left at a poorer point (its base values moved by
    two standard errors and held there, only the initial states fitted) is fitted again from the
    point of an extended model fitted well; that fit ends lower, near the well-fitted model's cost,
    and is returned with its record; a model already at its minimum is left as it is."""
    from gymbar.analysis.diagnosis import Model, _embed, _refit_first
    from gymbar.analysis.fitting import fit
    from gymbar.analysis.noise import NoiseModel

    make_session(SessionSpec(seed=171, n_trials=2, duration=0.8, uncertainty="none"), tmp_path / "S")
    s = read_session(tmp_path / "S")
    nm = NoiseModel(2 * 0.002 ** 2 / 200.0, 200.0)
    base = Problem(s.model, prepare_trials(s), (), nm)
    good = fit(base, fit(base, free=base.state_columns(), max_iter=15, final_jacobian=False).z, max_iter=25)
    poor_z = good.z.copy()
    poor_z[:base.n_nuis] += 2.0                              # every base value 2 SE off (fit scales)
    poor = fit(base, poor_z, free=base.state_columns(), max_iter=10)
    assert poor.cost > 2.0 * good.cost
    ext_p = Problem(s.model, prepare_trials(s), ("bar_damping",), nm)
    ext_f = fit(ext_p, _embed(base, good.z, ext_p), max_iter=10)
    ext = Model(ext_p, ext_f, crossval.cross_validate(ext_p, ext_f))
    current = Model(base, poor, crossval.cross_validate(base, poor))
    refit_, rec = _refit_first(current, [ext], quiet=True)
    assert refit_ is not None and rec["refitted"] and rec["from"] == "bar_damping"
    assert refit_.fit.cost < current.fit.cost * (1 - dg.REFIT_MARGIN)
    assert refit_.fit.cost < 1.05 * good.cost and rec["rms"] == pytest.approx(refit_.fit.rms)
    # (the held-out gain over the poorer fit is recorded, not asserted: the folds' linearised refits
    # free the held base values too, so the poorer fit's held-out error is nearly the good one's)
    assert np.isfinite(rec["heldout_gain_over_before"]) and rec["rms_from"]["bar_damping"] == pytest.approx(refit_.fit.rms)
    settled = Model(base, refit_.fit, refit_.cv)
    again, rec2 = _refit_first(settled, [ext], quiet=True)
    assert again is None and not rec2["refitted"] and "from" not in rec2


def test_replay_judges_the_second_round_against_the_first_causes_model_fitted_again():
    """A first cause whose model was fitted again before its second round (``second_round.first_refit``):
    the replay takes that fit's structure for the second round's structure test and for a first-only
    verdict.  A stiffening that leaves 0.15 of structure removes most of the 1.0 the pull's first
    fit left, not of the 0.2 its fit again left (``SECOND_STRUCTURE``); a refit whose structure is
    flagged, and no smaller than the base model's, makes the first-only verdict unexplained."""
    pull = _cand("active_shoulder", 0.21, 0.21, significant=True, left=1.0)
    pull.update({"structure": {}, "shifts_se": {}})
    stiff = _cand("nonlinear_shoulder", 0.07, 0.07, significant=True, left=1.8)
    stiff.update({"structure": {}, "shifts_se": {}})
    second = {"cause": "nonlinear_shoulder", "heldout_gain": 0.06, "second_threshold": 0.01, "physical": True,
              "gain_alone": 0.07, "retained": 0.06 / 0.07, "passes_second": True, "structure_left": 0.15,
              "explains_structure": True, "structure": {}, "shifts_se": {}}
    assert 0.15 / 1.0 <= dg.SECOND_STRUCTURE < 0.15 / 0.2 and 0.06 / 0.07 >= dg.SECOND_RETAIN
    run = {"causes": ["active_shoulder", "nonlinear_shoulder"], "candidates": [pull, stiff], "fit_failed": False,
           "structure": {}, "base_structure": {}, "parameters": {},
           "second_round": {"given": ["active_shoulder"], "candidates": [second], "first_refit": None}}
    assert dg.replay(run)["causes"] == ["active_shoulder", "nonlinear_shoulder"]
    refit = {"refitted": True, "structure": {}, "structure_left": 0.2, "explains_structure": True, "shifts_se": {}}
    run["second_round"]["first_refit"] = refit
    assert dg.replay(run) == {"causes": ["active_shoulder"], "unexplained": False, "fit_failed": False}
    # the first-only verdict's final tests are the refit's: a flagged test whose excess the cause
    # did not reduce from the base model's (not mended, REMAIN_SHARE)
    refit["structure"] = {"torso": {"flag": True, "excess_rms": 1.0}}
    run["base_structure"] = {"torso": {"flag": True, "excess_rms": 1.0}}
    assert dg.replay(run)["unexplained"] is True
    # a record made before the refit (no first_refit), or one whose refit found nothing lower
    run["second_round"]["first_refit"] = {"refitted": False, "rms_before": 1.0, "rms_from": {}}
    assert dg.replay(run)["causes"] == ["active_shoulder", "nonlinear_shoulder"]


def test_a_candidate_whose_held_out_prediction_diverged_is_said_not_judged():
    """A failed fold is no verdict: on recorded sweep sessions (``calibration4_current.json``), the
    round that ended the search warns of each of its candidates whose held-out prediction diverged
    on some trial, by name and trial, and of no other; a round a cause was named in warns of none."""
    from pathlib import Path

    recs = json.loads((Path(__file__).parents[1] / "data/sweep/current/calibration4_current.json").read_text())["cases"]
    warned = 0
    for rec in recs:
        if rec.get("fit_failed") or not rec["candidates"]:
            continue
        rounds = [rec["candidates"], (rec.get("second_round") or {}).get("candidates") or []]
        causes = tuple(rec["causes"])
        got = dg._undecided_warnings(rounds, causes, 2)
        ending = [] if len(causes) == 2 else rounds[len(causes)]
        diverged = [c for c in ending if c["diverged_folds"]]
        assert len(got) == len(diverged)
        for c, w in zip(diverged, got):
            assert w.startswith(f"{c['cause']} was not judged ")
            assert all(trial in w for trial in c["diverged_folds"])
            assert (f"on top of {' + '.join(causes)}" if causes else "on the base model") in w
        warned += len(got)
        # a round that named a cause ends nothing: its diverged candidates are not warned of
        assert dg._undecided_warnings(rounds, causes + ("bar_damping",) * (2 - len(causes)), 2) == []
    # 190091: the pull on top of the spine diverged on swing 3
    rec = next(r for r in recs if r["seed"] == 190091)
    got = dg._undecided_warnings([rec["candidates"], rec["second_round"]["candidates"]], ("two_segment_torso",), 2)
    assert got and got[0].startswith("active_shoulder was not judged on top of two_segment_torso") and "swing_03" in got[0]
    assert warned >= 1


@pytest.mark.slow
def test_a_diagnosis_whose_time_profiled_candidates_are_keyed_runs_through_and_names_the_pull(tmp_path, monkeypatch):
    """The what-if of a key per trial (``fitting.with_keys``) through the whole diagnosis: with the
    pull and the spine keyed, a session with a pull hidden (the lab times it by a clock that moves
    against the data's bottom; the session of ``test_a_clear_effect_is_named``) is diagnosed, its
    result keeps the contract, and the pull is named first.  (Not the diagnosis's candidates: their
    null is not yet calibrated, chapter 7.)"""
    from gymbar.analysis import fitting

    monkeypatch.setenv("GYMBAR_WORKERS", "1")
    for name in ("active_shoulder", "two_segment_torso"):
        monkeypatch.setitem(fitting.CANDIDATES, name, fitting.with_keys(fitting.CANDIDATES[name]))
    session, truth = blind(tmp_path, 112, [effect("active_shoulder", 112)], [4.0], noise=0.002, uncertainty="none")
    r = dg.diagnose(read_session(session), quiet=True, draws=100).result
    check_contract(r)
    assert r["causes"][:1] == ["active_shoulder"]


@pytest.mark.slow
def test_a_named_pull_keyed_per_trial_finds_the_clock_the_lab_timed_it_by(tmp_path, monkeypatch):
    """A named time-profiled first cause is fitted again with a key per trial before its second
    round (``KEY_FIRST``).  On a session with a clear pull hidden (``test_a_clear_effect_is_named``'s
    seed, six times the noise), which the lab times by the bottom of each trial's straight-body
    swing, the keys pass their own null (linearised at the pull's fit, where their columns are
    live), the keyed fit lowers the RMS, and the keys it finds are the lab's clock against the
    data's bottom (up to the common shift the pulses take up), each within 5 ms at this noise; the
    pull stays named first.  (At four times the noise the same clock, 18 ms from end to end, gains
    about what the keys' null allows: how much a clock costs grows with the pull's size.)"""
    monkeypatch.setenv("GYMBAR_WORKERS", "1")
    monkeypatch.setattr(dg, "KEY_FIRST", True)
    session, truth = blind(tmp_path, 112, [effect("active_shoulder", 112)], [6.0], noise=0.002, uncertainty="none")
    r = dg.diagnose(read_session(session), quiet=True, draws=100).result
    check_contract(r)
    assert r["causes"][:1] == ["active_shoulder"]
    keyed = r["second_round"]["first_keyed"]
    assert keyed["cause"] == "active_shoulder" and keyed["converged"]
    assert keyed["keyed"] and keyed["heldout_gain"] > keyed["threshold"]
    assert keyed["rms"] < keyed["rms_before"]
    lab = {d["trial"]: d["bottom_time_s"] - d["measurement"]["start"] for d in truth["trials"]}
    trials = prepare_trials(read_session(session))
    true = np.array([lab[tr.name] - tr.t_ref for tr in trials])
    found = np.array([keyed["keys_ms"][tr.name] for tr in trials]) * 1e-3
    assert np.ptp(true) > 0.015                             # the clocks differ, by three times the tolerance
    np.testing.assert_allclose(found - found.mean(), true - true.mean(), atol=0.005)
    # the rules replayed on the record read the keyed model's structure, as the run judged by it
    assert dg.replay(r) == {k: r[k] for k in ("causes", "unexplained", "fit_failed")}
