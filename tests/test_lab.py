"""The virtual lab: reproducible data sets, realistic swings, an honest measurement process."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gymbar.files import compare_trees
from gymbar.session import read_session, validate_session
from gymbar.lab.effects import Effect
from gymbar.lab.book import make_book_data, sha256
from gymbar.lab.sessions import BOOK_DATASETS, Measurement, SessionSpec, make_session, measure

DATA = Path(__file__).resolve().parents[1] / "data"


def manifest(root):
    lines = (Path(root) / "MANIFEST.sha256").read_text().split("\n")
    return dict(reversed(line.split("  ", 1)) for line in lines if line)


def test_committed_data_match_their_manifest():
    listed = manifest(DATA)
    on_disk = {p.relative_to(DATA).as_posix() for sub in ("sessions", "truth") for p in (DATA / sub).rglob("*")
               if p.is_file()}
    assert on_disk <= set(listed)
    for rel, digest in listed.items():
        assert sha256(DATA / rel) == digest, rel


def test_regenerated_data_agree_with_the_committed_data(tmp_path):
    import shutil

    from gymbar.lab.book import MANIFEST_EXTRA

    for extra in MANIFEST_EXTRA:   # inputs the lab does not make (vendored files)
        (tmp_path / extra).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(DATA / extra, tmp_path / extra)
    make_book_data(tmp_path)
    regenerated, committed = manifest(tmp_path), manifest(DATA)
    assert set(regenerated) == set(committed)
    # numbers within 1e-8 relative or one unit of their last written digit: the last digits of a
    # simulation depend on the CPU that ran it.  The truth files' derived numbers have less: a
    # residual signature is the RMS of a fit of the base model (converged to a relative cost change
    # of 1e-9), and the kip's peak bar force the maximum of a stiff simulation's contact force (rtol
    # 1e-8).  Measured with another CPU's rounding (make test-cross-cpu): 6e-8 relative for a
    # signature, 9e-8 for a peak force; they are compared at 1e-6.  A real change of the lab moves
    # them by far more, and the manifest test above checks every committed byte.
    derived = {f"truth/{name}.json": (1e-6, 1e-12) for name in ("kip", *BOOK_DATASETS)}
    assert compare_trees(tmp_path, DATA, sorted(committed), tolerances=derived) == []
    # ... and a change of 1e-5 relative in one derived number is still caught, naming file and key
    kip = tmp_path / "truth" / "kip.json"
    changed = json.loads(kip.read_text())
    changed["trials"]["threelink/gymnast_b"][1]["peak_bar_force_N"] *= 1.0 + 1e-5
    kip.write_text(json.dumps(changed, indent=1))
    found = compare_trees(tmp_path, DATA, ["truth/kip.json"], tolerances=derived)
    assert len(found) == 1 and "peak_bar_force_N" in found[0], found


@pytest.mark.parametrize("name", list(BOOK_DATASETS))
def test_book_sessions_are_valid_and_swings_are_realistic(name):
    assert validate_session(DATA / "sessions" / name) == []
    truth = json.loads((DATA / "truth" / f"{name}.json").read_text())
    for trial in truth["trials"]:
        assert 3.5 <= trial["peak_bar_force_bw"] <= 5.0
        assert trial["technique"]["theta0"] > np.pi - 0.35   # starts near handstand


def test_session_data_do_not_carry_the_truth():
    session = DATA / "sessions" / "swing_mystery"
    text = (session / "model.json").read_text() + "".join(p.read_text()[:200] for p in (session / "trials").iterdir())
    for word in ("torso_split", "two_segment", "effect", "magnitude", "spine"):
        assert word not in text


def test_same_seed_same_session_other_seed_other_session(tmp_path):
    damping = Effect("bar_damping", "linear", 200.0)
    spec = SessionSpec(seed=5, effects=(damping,), n_trials=2, duration=1.0)
    make_session(spec, tmp_path / "a")
    make_session(spec, tmp_path / "b")
    make_session(SessionSpec(seed=6, effects=(damping,), n_trials=2, duration=1.0), tmp_path / "c")
    a, b, c = (read_session(tmp_path / x) for x in "abc")
    for name in a.trials:
        pd.testing.assert_frame_equal(a.trials[name], b.trials[name])
    assert not a.trials["swing_01"].equals(c.trials["swing_01"])


def test_releases_lower_under_the_handstand_swing_with_less_bar_force(tmp_path):
    """``SessionSpec.start_below``: every trial is released within the range asked for, and trials
    released further below the handstand swing through the bottom with less energy, so with the
    same other draws their peak bar force is lower (a pendulum's bottom force grows with its drop),
    and varies more across trials than the lab's default releases give."""
    from dataclasses import replace

    from gymbar.lab.sessions import MARGIN, START_BELOW

    spec = SessionSpec(seed=11, n_trials=4, duration=1.5, real_lab=False)
    wide = replace(spec, start_below=(0.3, 1.6))
    lab = make_session(spec, tmp_path / "lab")
    low = make_session(wide, tmp_path / "wide")
    assert "start_below" not in lab["spec"] and low["spec"]["start_below"] == [0.3, 1.6]
    force = lambda truth: np.array([t["peak_bar_force_bw"] for t in truth["trials"]])
    drop = lambda truth: np.array([np.pi - t["technique"]["theta0"] for t in truth["trials"]])
    for truth, (lo, hi) in ((lab, START_BELOW), (low, (0.3, 1.6))):
        assert np.all((lo <= drop(truth)) & (drop(truth) <= hi))
    # the same uniform draws, mapped to the wider range: each trial released lower swings with less force
    assert np.all(drop(low) > drop(lab)) and np.all(force(low) < force(lab))
    assert np.ptp(force(low)) > 2 * np.ptp(force(lab))
    # and reaches its bottom sooner, which its window still holds, where the lab's release would have it
    for a, b in zip(lab["trials"], low["trials"]):
        assert b["bottom_time_s"] < a["bottom_time_s"]
        for t in (a, b):
            start = t["measurement"]["start"]
            assert start < t["bottom_time_s"] < start + t["measurement"]["duration"]
        if b["measurement"]["start"] > MARGIN + 1e-9:
            # (each window starts on a sample: to half a sampling interval)
            offset = lambda t: t["bottom_time_s"] - t["measurement"]["start"]
            assert abs(offset(b) - offset(a)) <= 0.5 / spec.rate + 1e-9


def clean_swing(rate=200.0, duration=2.0):
    t = np.arange(0, duration + 0.5 / rate, 1 / rate)
    cols = {"t": t}
    for i, name in enumerate(["bar_x", "bar_y", "shoulder_x", "shoulder_y", "hip_x", "hip_y", "ankle_x", "ankle_y"]):
        cols[name] = (i + 1) * 0.1 * np.sin(2 * np.pi * 0.7 * t + i)
    return pd.DataFrame(cols)


def _arrays(frame):
    return frame["t"].to_numpy(), frame.iloc[:, 1:].to_numpy()


def test_measurement_adds_the_stated_noise_and_the_filter_removes_most_of_it():
    clean = clean_swing()
    rng = np.random.default_rng(1)
    m = Measurement(rate=200.0, noise=0.002, duration=1.5, start=0.25, clock_offset=17.5)
    raw = measure(*_arrays(clean), m, rng)
    window = clean[(clean.t >= 0.25 - 1e-9) & (clean.t <= 1.75 + 1e-9)].reset_index(drop=True)
    err = raw.iloc[:, 1:].to_numpy() - window.iloc[:, 1:].to_numpy()
    assert np.std(err) == pytest.approx(0.002, rel=0.05)
    assert abs(np.mean(err)) < 2e-4
    # time: uniform at the rate, starting at the clock offset; window length as asked
    assert raw.t.iloc[0] == pytest.approx(17.5)
    np.testing.assert_allclose(np.diff(raw.t), 1 / 200.0, atol=1e-9)
    assert len(raw) == len(window) == 301
    filt = measure(*_arrays(clean), Measurement(rate=200.0, noise=0.002, cutoff=8.0, duration=1.5, start=0.25),
                   np.random.default_rng(1))
    err_f = filt.iloc[:, 1:].to_numpy() - window.iloc[:, 1:].to_numpy()
    # an 8 Hz low-pass keeps ~sqrt(2 * 8 / 200) of white noise (zero-lag: applied twice)
    assert np.std(err_f) < 0.35 * 0.002
    # and does not distort the 0.7 Hz signal (no lag, no end effects inside the window)
    assert np.max(np.abs(err_f)) < 0.003


def test_mirror_flips_the_swing_direction():
    clean = clean_swing()
    a = measure(*_arrays(clean), Measurement(noise=0.0, start=0.25), np.random.default_rng(0))
    b = measure(*_arrays(clean), Measurement(noise=0.0, start=0.25, mirror=True), np.random.default_rng(0))
    for col in a.columns:
        if col.endswith("_x"):
            np.testing.assert_allclose(b[col], -a[col], atol=1e-12)
        elif col != "t":
            np.testing.assert_allclose(b[col], a[col], atol=1e-12)


def test_a_candidate_fitted_to_noise_free_data_leaves_no_more_than_the_base_model_and_its_own_effect_least():
    """``candidate_residuals`` on a noise-free bar-damping session: every candidate starts from the
    base fit with its parameters at zero (the base model), so none can end above it; the damping
    candidate, the effect's own, removes most of what the base model leaves, and more than the
    shoulder's stiffening does."""
    from gymbar.lab.sessions import candidate_residuals

    spec = SessionSpec(seed=11, effects=(Effect("bar_damping", "linear", 60.0),), n_trials=2, duration=1.0)
    fits = candidate_residuals(spec, ("bar_damping", "nonlinear_shoulder"))
    base = fits["base"]["rms_m"]
    assert fits["base"]["converged"] and base > 0.1 * spec.noise     # the effect is there to see
    for cause in ("bar_damping", "nonlinear_shoulder"):
        # (at zero the candidate is the base model to the integrator's error, about 1e-7 m: another
        # compiled variant with its own steps)
        assert fits[cause]["rms_m"] <= base + 1e-6
    assert fits["bar_damping"]["rms_m"] < 0.2 * base
    assert fits["bar_damping"]["rms_m"] < fits["nonlinear_shoulder"]["rms_m"]


def test_two_candidates_fitted_together_leave_no_more_than_the_better_one_alone_and_remove_both_effects():
    """``candidate_residuals`` with a pair (a tuple): fitted together from the better single's fit,
    the pair cannot end above it (a least-squares descent from its point); on a noise-free session
    with a damping and a stiffening hidden it removes most of what either leaves alone."""
    from gymbar.lab.sessions import candidate_residuals

    from gymbar.lab.effects import draw_effect

    stiffening = draw_effect("nonlinear_shoulder", np.random.default_rng(12), law="exponential")
    spec = SessionSpec(seed=12, effects=(Effect("bar_damping", "linear", 60.0), stiffening), n_trials=2, duration=1.0)
    fits = candidate_residuals(spec, {"bar_damping": "bar_damping", "nonlinear_shoulder": "nonlinear_shoulder",
                                      "pair": ("bar_damping", "nonlinear_shoulder")})
    single = min(fits["bar_damping"]["rms_m"], fits["nonlinear_shoulder"]["rms_m"])
    assert fits["base"]["rms_m"] > 0.1 * spec.noise and single < fits["base"]["rms_m"]
    assert fits["pair"]["rms_m"] <= single + 1e-6
    assert fits["pair"]["rms_m"] < 0.5 * single


def test_a_keyed_pull_recovers_the_clock_the_lab_timed_each_trial_by():
    """The lab times a pull by the bottom of each trial's straight-body swing, which moves against
    the data's bottom from trial to trial.  Noise-free, the pull candidate with a key per trial
    (``fitting.with_keys``) finds those differences from the data (each within 4 ms, up to the
    common shift its pulses take up), and leaves less than the unkeyed pull."""
    import tempfile

    from gymbar.analysis import fitting
    from gymbar.lab.effects import draw_effect
    from gymbar.lab.sessions import candidate_residuals

    pull = draw_effect("active_shoulder", np.random.default_rng(1), law="pulse", magnitude=0.01)
    spec = SessionSpec(seed=1, effects=(pull,), n_trials=3, duration=1.2, uncertainty="none")
    with tempfile.TemporaryDirectory() as tmp:
        make_session(spec, Path(tmp) / "S", Path(tmp) / "truth.json")
        truth = json.loads((Path(tmp) / "truth.json").read_text())
    lab = {d["trial"]: d["bottom_time_s"] - d["measurement"]["start"] for d in truth["trials"]}
    kept = {}
    fits = candidate_residuals(spec, {"plain": "active_shoulder",
                                      "keyed": fitting.with_keys(fitting.CANDIDATES["active_shoulder"])}, problems=kept)
    p, f = kept["keyed"]
    found = np.array([p.key_of(f.z, k) for k in range(len(p.trials))])
    true = np.array([lab[tr.name] - tr.t_ref for tr in p.trials])
    assert np.ptp(true) > 0.02                              # the clocks do differ, by tens of ms
    np.testing.assert_allclose(found - found.mean(), true - true.mean(), atol=0.004)
    assert fits["keyed"]["rms_m"] < 0.7 * fits["plain"]["rms_m"]
