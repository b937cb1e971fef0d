"""Torque generators (gymbar.experiments.dynamometer) and the virtual dynamometer (gymbar.lab.dynamometer).

Physics of the nine-parameter function (continuity and C1 through omega = 0, Hill hyperbola,
eccentric plateau, angle factor, activation clipping), recovery of a known surface from a fresh
virtual-lab data set whose truth *is* the nine-parameter function, the choice of the repetition
estimator, gravity correction, and clear errors for bad files.
"""
from __future__ import annotations

import filecmp
import json

import numpy as np
import pandas as pd
import pytest

from gymbar.lab import dynamometer as L
from gymbar.core import generators
from gymbar.experiments import dynamometer as T

P = np.array([80.0, 1.4, 18.0, 0.35, 0.7, -0.5, 0.9, 1.0, 2.5])


# --------------------------------------------------------------------------- the function


@pytest.mark.parametrize("p", [P, np.array([200.0, 1.8, 12.0, 0.15, 0.55, 0.4, 0.3, -0.2, 1.5]),
                               np.array([40.0, 1.06, 35.0, 0.9, 0.95, -1.5, 2.5, 2.0, 4.0])])
def test_continuous_and_c1_through_zero_velocity(p):
    theta = p[7] + 0.3
    for h in (1e-3, 1e-4, 1e-5):
        left, mid, right = generators.tmax(theta, [-h, 0.0, h], p)
        assert abs(right - left) < 10 * h * p[0]          # continuous (O(h))
        slope_left = (mid - left) / h
        slope_right = (right - mid) / h
        # one-sided slopes agree to O(h): no kink
        assert abs(slope_right - slope_left) < 50 * h * p[0]
    # the tetanic curve's slope at 0 is the Hill value -T0 (1 + Gamma) / (Gamma omega_max) on both sides
    h = 1e-6
    expected = -p[0] * (1 + p[3]) / (p[3] * p[2])
    for side in (-1, 1):
        s = (generators.tetanic(side * h, *p[:4]) - generators.tetanic(0.0, *p[:4])) / (side * h)
        assert s == pytest.approx(expected, rel=1e-4)


def test_hill_hyperbola_and_zero_beyond_omega_max():
    T0, r, wmax, g = P[:4]
    w = np.linspace(0.0, wmax, 50)
    tt = generators.tetanic(w, T0, r, wmax, g)
    wc, tc = g * wmax, g * T0
    assert np.allclose((tt + tc) * (w + wc), (T0 + tc) * wc)   # (T + Tc)(w + wc) = const
    assert generators.tetanic(0.0, T0, r, wmax, g) == pytest.approx(T0)
    assert generators.tetanic(wmax, T0, r, wmax, g) == pytest.approx(0.0, abs=1e-9)
    assert np.all(generators.tetanic(np.array([1.2, 3.0]) * wmax, T0, r, wmax, g) == 0.0)
    # the tetanic curve decreases with velocity everywhere; T_max need not (the activation ramp
    # rises across low concentric speeds: Yeadon et al.'s "differential activation")
    assert np.all(np.diff(generators.tetanic(np.linspace(-20, 20, 401), T0, r, wmax, g)) <= 1e-12)


def test_eccentric_plateau_ratio():
    T0, r = P[0], P[1]
    for w in (-1e4, -1e6):
        assert generators.tetanic(w, *P[:4]) / T0 == pytest.approx(r, rel=1e-2 if w == -1e4 else 1e-4)
    # with the activation ramp the voluntary plateau is r * a_min * T0 (at the optimum angle)
    assert generators.tmax(P[7], -1e6, P) / T0 == pytest.approx(r * P[4], rel=1e-4)
    # the plateau is approached from below and never exceeded
    w = -np.logspace(-2, 4, 200)
    assert np.all(generators.tetanic(w, *P[:4]) < r * T0)


def test_angle_factor_and_isometric_max():
    assert generators.angle_factor(P[7], P[7], P[8]) == 1.0
    assert generators.angle_factor(P[7] + P[8], P[7], P[8]) == pytest.approx(0.0)
    assert generators.angle_factor(P[7] - 2 * P[8], P[7], P[8]) == 0.0          # clipped, never negative
    th = np.linspace(P[7] - 3, P[7] + 3, 301)
    iso = generators.tmax(th, 0.0, P)
    assert iso.max() == pytest.approx(generators.isometric_max(P))
    assert th[np.argmax(iso)] == pytest.approx(P[7], abs=0.011)


def test_joint_torque_clips_activation_and_handles_direction():
    flex = np.concatenate([[1.0], P])
    ext = np.concatenate([[-1.0], P])
    theta, omega = np.full(5, 1.2), np.full(5, 2.0)
    A = np.array([-0.5, 0.0, 0.4, 1.0, 3.0])
    tq = generators.joint_torque(theta, omega, A, flex)
    full = generators.tmax(1.2, 2.0, P)
    assert np.allclose(tq, full * np.array([0.0, 0.0, 0.4, 1.0, 1.0]))
    assert np.all(tq >= 0)
    # extensors: torque negative in the flexion convention; concentric when the joint extends
    assert generators.joint_torque(1.2, -2.0, 1.0, ext) == pytest.approx(-full)
    assert generators.joint_torque(1.2, 2.0, 1.0, ext) == pytest.approx(-generators.tmax(1.2, -2.0, P))
    assert abs(generators.joint_torque(1.2, 2.0, 1.0, ext)) > abs(generators.joint_torque(1.2, -2.0, 1.0, ext))  # eccentric > concentric
    # generator_vector from a torque.json entry
    entry = {"direction": -1, "params": dict(zip(generators.PARAM_NAMES, P))}
    assert np.array_equal(generators.generator_vector(entry), ext)


def test_model_to_anatomical():
    th, rate, s = generators.model_to_anatomical("shoulder", 0.0, 1.0)
    assert th == pytest.approx(np.pi) and rate == -1.0 and s == -1.0    # arms overhead: 180 deg flexion
    th, rate, s = generators.model_to_anatomical("hip", 0.4, 2.0)
    assert th == 0.4 and rate == 2.0 and s == 1.0
    with pytest.raises(ValueError, match="joint"):
        generators.model_to_anatomical("knee", 0.0)


# --------------------------------------------------------------------------- recovery


@pytest.fixture(scope="module")
def nine_lab(tmp_path_factory):
    """A fresh virtual-lab data set whose truth is the nine-parameter function itself."""
    d = tmp_path_factory.mktemp("dyno")
    L.write_dataset(d / "torque", d / "truth.json", L.DynoSpec(seed=4242, law="nine_parameter"))
    return d / "torque", json.loads((d / "truth.json").read_text())


@pytest.fixture(scope="module")
def nine_fits(nine_lab):
    return T.fit_dataset(nine_lab[0])


def test_fit_recovers_the_surface_within_its_uncertainty(nine_lab, nine_fits):
    _, truth = nine_lab
    for action, (pts, fit) in nine_fits.items():
        assert fit.success, action
        entry = truth["actions"][action]
        th, om = pts["theta_rad"].to_numpy(), pts["omega_rad_s"].to_numpy()   # the measured conditions
        true = L.truth_tmax(entry, th, om, "nine_parameter")
        z = (fit.surface(th, om) - true) / fit.surface_sigma(th, om)
        assert np.sqrt(np.mean(z ** 2)) < 2.5, action
        assert np.mean(np.abs(z) < 3) > 0.8, action   # the points of a set are correlated
        err = np.sqrt(np.mean((fit.surface(th, om) - true) ** 2)) / entry["iso_max_Nm"]
        assert err < 0.03, action
        # the fit's residual is the noise left after binning: a few per cent, as in the literature
        assert 0.5 < fit.rms_percent < 6.0, action
        # the surface's uncertainty is a small fraction of the torque where there are data
        assert np.median(fit.surface_sigma(th, om)) < 0.03 * entry["iso_max_Nm"], action


def test_fit_recovers_well_determined_parameters(nine_lab, nine_fits):
    """theta_opt is well determined by isokinetic data; compare it within 4 of its sigmas."""
    _, truth = nine_lab
    i = generators.PARAM_NAMES.index("theta_opt_rad")
    for action, (_, fit) in nine_fits.items():
        true = truth["actions"][action]["nine_parameter"]["theta_opt_rad"]
        assert abs(fit.params[i] - true) < 4 * fit.sigma[i] + 1e-9, action


def test_best_repetition_is_the_least_biased_estimator(nine_lab):
    """Effort shortfalls bias the mean down; the bin-wise maximum picks noise and is biased up; the
    cross-selected best repetition is closest to the maximal torque."""
    data_dir, truth = nine_lab
    bias = {}
    for how in ("best", "max", "mean"):
        rel = []
        for action in generators.ACTIONS:
            pts = T.load_action(data_dir, action, how=how)
            true = L.truth_tmax(truth["actions"][action], pts["theta_rad"], pts["omega_rad_s"], "nine_parameter")
            rel.append(np.asarray(pts["torque_Nm"] / true - 1.0))
        bias[how] = float(np.median(np.concatenate(rel)))
    assert bias["max"] > 0.01 and bias["mean"] < -0.005
    assert abs(bias["best"]) < abs(bias["max"]) and abs(bias["best"]) < abs(bias["mean"])
    assert abs(bias["best"]) < 0.01


def test_gravity_correction_recovers_the_weight_torque(nine_lab):
    data_dir, truth = nine_lab
    sh = T.fit_gravity(T.read_gravity(data_dir / "shoulder_gravity.csv"))
    hip = T.fit_gravity(T.read_gravity(data_dir / "hip_gravity.csv"))
    w_s = truth["joints"]["shoulder"]["weight_torque_Nm"]
    w_h = truth["joints"]["hip"]["weight_torque_Nm"]
    assert sh == pytest.approx([-w_s, 0.0], abs=0.3)        # seated: -W r sin(theta)
    assert hip == pytest.approx([0.0, -w_h], abs=0.3)       # supine: -W r cos(theta)


def test_results_roundtrip(tmp_path, nine_lab, nine_fits):
    proto = T.read_protocol(nine_lab[0])
    path = T.write_results(tmp_path / "torque.json", nine_fits, proto)
    back = T.read_results(path)
    for action, (_, fit) in nine_fits.items():
        v = generators.generator_vector(back["actions"][action])
        assert v[0] == generators.ACTIONS[action]
        # stored two digits beyond what the standard errors support: within 1 % of a standard error
        # (a parameter at a bound, with no standard error, to 1e-6)
        assert np.all(np.abs(v[1:] - fit.params) <= np.maximum(0.01 * fit.sigma, 1e-6))
        assert back["actions"][action]["rms_percent_of_iso_max"] == pytest.approx(fit.rms_percent, rel=1e-2)


def test_make_data_is_deterministic(tmp_path):
    a = L.make_data(tmp_path / "a")
    b = L.make_data(tmp_path / "b")
    assert [p.relative_to(tmp_path / "a") for p in a] == [p.relative_to(tmp_path / "b") for p in b]
    for pa, pb in zip(a, b):
        assert filecmp.cmp(pa, pb, shallow=False), pa.name
    names = {p.name for p in a}
    assert {"shoulder_flexion.csv", "hip_extension.csv", "protocol.json", "README.md", "torque.json"} <= names
    assert (tmp_path / "a" / "truth" / "torque.json").is_file()
    assert not (tmp_path / "a" / "torque" / "torque.json").exists()   # the chapter's output, not the lab's


def test_lab_records_at_least_three_repetitions_of_thirteen_speeds(nine_lab):
    raw = T.read_dynamometer(nine_lab[0] / "hip_flexion.csv")
    sets = raw.groupby("set").agg(mode=("mode", "first"), speed=("speed_setpoint_rad_s", "first"),
                                  reps=("repetition", "nunique"))
    assert (sets["mode"] == "concentric").sum() == 9 and (sets["mode"] == "eccentric").sum() == 4
    assert sets["reps"].min() >= 3
    con = np.degrees(sets.loc[sets["mode"] == "concentric", "speed"])
    assert con.min() == pytest.approx(30) and con.max() == pytest.approx(400)


# --------------------------------------------------------------------------- bad data


@pytest.fixture()
def good_csv(tmp_path, nine_lab):
    df = pd.read_csv(nine_lab[0] / "shoulder_flexion.csv").head(200)
    return tmp_path, df


def test_wrong_columns_are_named(good_csv):
    d, df = good_csv
    path = d / "bad.csv"
    df.rename(columns={"torque_Nm": "torque"}).to_csv(path, index=False)
    with pytest.raises(T.TorqueDataError) as e:
        T.read_dynamometer(path)
    msg = str(e.value)
    assert "bad.csv" in msg and "torque_Nm" in msg and "torque" in msg and "expected" in msg


def test_degrees_are_detected_by_magnitude(good_csv):
    d, df = good_csv
    path = d / "deg.csv"
    df.assign(angle_rad=np.degrees(df["angle_rad"])).to_csv(path, index=False)
    with pytest.raises(T.TorqueDataError, match=r"deg\.csv: column 'angle_rad'.*degrees"):
        T.read_dynamometer(path)
    df.assign(velocity_rad_s=np.degrees(df["velocity_rad_s"]) * 10).to_csv(path, index=False)
    with pytest.raises(T.TorqueDataError, match=r"column 'velocity_rad_s'.*degrees"):
        T.read_dynamometer(path)
    g = pd.DataFrame({"angle_rad": np.linspace(20, 170, 10), "torque_Nm": np.zeros(10)})
    g.to_csv(d / "g.csv", index=False)
    with pytest.raises(T.TorqueDataError, match=r"g\.csv: column 'angle_rad'.*degrees"):
        T.read_gravity(d / "g.csv")


def test_nan_is_reported_with_file_column_and_line(good_csv):
    d, df = good_csv
    path = d / "nan.csv"
    df = df.astype({"torque_Nm": object})
    df.loc[5, "torque_Nm"] = "NaN"
    df.to_csv(path, index=False)
    with pytest.raises(T.TorqueDataError) as e:
        T.read_dynamometer(path)
    msg = str(e.value)
    assert "nan.csv: line 7, column 'torque_Nm': 'NaN' is not a finite number" in msg
    assert "expected a finite number in N m" in msg


def test_bad_mode_and_protocol(good_csv, nine_lab):
    d, df = good_csv
    path = d / "mode.csv"
    df.assign(mode="isometric").to_csv(path, index=False)
    with pytest.raises(T.TorqueDataError, match=r"mode\.csv: line 2, column 'mode': 'isometric' is not allowed "
                                                r"\(here and on 199 more lines\); expected 'concentric' or 'eccentric'"):
        T.read_dynamometer(path)
    proto = json.loads((nine_lab[0] / "protocol.json").read_text())
    del proto["actions"]["hip_flexion"]["gravity_file"]
    proto["actions"]["hip_extension"]["direction"] = 1
    (d / "protocol.json").write_text(json.dumps(proto))
    with pytest.raises(T.TorqueDataError) as e:
        T.read_protocol(d)
    msg = str(e.value)
    assert "actions.hip_flexion.gravity_file" in msg and "actions.hip_extension.direction" in msg
    with pytest.raises(T.TorqueDataError, match="file not found"):
        T.read_dynamometer(d / "missing.csv")
