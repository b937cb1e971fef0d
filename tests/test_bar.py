"""Bar stiffness and hand friction (gymbar.experiments.bar, gymbar.lab.bar): physics, recovery of the lab's
truth on fresh seeds (not the committed data), model choice, and clear errors for bad files."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from gymbar.experiments import bar
from gymbar.lab import bar as lab_bar
from gymbar.files import compare_trees
from gymbar.experiments.bar import BarDataError

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
APP = lab_bar.APPARATUS


@pytest.fixture(scope="module")
def model():
    return bar.PendulumModel(APP)


def fit_set(model, frames, laws=("coulomb",)):
    out = {law: [] for law in laws}
    amps = []
    for f in frames:
        _, turns = bar.turning_points(f.t_s.to_numpy(), f.angle_rad.to_numpy(), model.period)
        amps.append(bar.amplitudes(turns)[1])
        for law in laws:
            out[law].append(bar.fit_trial(model, turns, law))
    return out, amps


# --------------------------------------------------------------------------- static test


@pytest.mark.parametrize("seed, stiffness", [(11, 15000.0), (12, 15000.0), (13, 9000.0), (14, 22000.0)])
def test_stiffness_fit_recovers_the_lab_stiffness(seed, stiffness):
    data, truth = lab_bar.static_test(seed, stiffness=stiffness)
    fit = bar.fit_stiffness(data)
    assert fit.ci[0] < fit.stiffness < fit.ci[1]
    assert abs(fit.stiffness - truth["stiffness_N_per_m"]) < 3 * fit.se
    assert abs(fit.offset - truth["zero_offset_m"]) < 4 * fit.result.bse[0]
    # the residual SD is the gauge noise (plus the 0.01 mm rounding)
    assert fit.residual_sd == pytest.approx(truth["gauge_noise_m"], rel=0.3)


def test_stiffness_interval_covers_the_truth_about_95_percent_of_the_time():
    hits = 0
    for seed in range(1000, 1200):
        data, truth = lab_bar.static_test(seed)
        lo, hi = bar.fit_stiffness(data).ci
        hits += lo <= truth["stiffness_N_per_m"] <= hi
    assert 0.90 <= hits / 200 <= 0.99      # binomial SD 1.5 %


def test_no_hysteresis_in_a_linear_bar():
    data, _ = lab_bar.static_test(21)
    h = bar.hysteresis_test(data)
    assert abs(h["shift_m"]) < 4 * h["se_m"]


# --------------------------------------------------------------------------- pendulum physics


def test_sympy_derivation_matches_the_labs_hand_derivation(model):
    rng = np.random.default_rng(0)
    for _ in range(50):
        th, om, s = rng.uniform(-1.2, 1.2), rng.uniform(-4, 4), rng.choice([-1.0, 1.0])
        mu = rng.uniform(0, 0.5)
        a_lab, n_lab = lab_bar.pendulum_state_derivative(th, om, s, "coulomb", mu, APP)
        assert model.acceleration(th, om, "coulomb", mu, s) == pytest.approx(a_lab, rel=1e-12, abs=1e-12)
        assert model.contact_force(th, om, "coulomb", mu, s) == pytest.approx(n_lab, rel=1e-12)
        c = rng.uniform(0, 0.2)
        a_lab, n_lab = lab_bar.pendulum_state_derivative(th, om, s, "viscous", c, APP)
        assert model.acceleration(th, om, "viscous", c) == pytest.approx(a_lab, rel=1e-12, abs=1e-12)
        assert model.contact_force(th, om, "viscous", c) == pytest.approx(n_lab, rel=1e-12)


def test_contact_force_weight_plus_centripetal_at_the_bottom(model):
    m, l, g = APP["mass_kg"], APP["com_distance_m"], APP["gravity_m_s2"]
    assert model.contact_force(0.0, 0.0, "coulomb", 0.0) == pytest.approx(m * g, rel=1e-12)
    N = model.contact_force(0.0, 3.0, "coulomb", 0.0)
    assert N == pytest.approx(m * (g + l * 9.0), rel=1e-12)
    # sliding, the friction torque decelerates the pendulum: a tangential part, N^2 = R_n^2 + R_t^2
    assert model.contact_force(0.0, 3.0, "coulomb", 0.2) > N


def test_coulomb_decay_per_half_swing_is_2_mu_r_over_l_at_small_amplitude(model):
    mu, r, l = 0.08, APP["bar_radius_m"], APP["com_distance_m"]
    turns = np.abs(model.turning_angles("coulomb", mu, math.radians(5.0), 4))
    # energy: the weight's torque against mu r N, with N ~ m g (1 + O(amplitude^2))
    assert np.diff(turns) == pytest.approx(-2 * mu * r / l * np.ones(3), rel=0.01)


def test_the_grip_holds_the_pendulum_inside_the_friction_band():
    swing = lab_bar.lab_swing(APP, "coulomb", 0.08, math.radians(6.0), 30.0)
    assert math.isfinite(swing.rest_time)
    assert abs(math.sin(swing.rest_angle)) <= 0.08 * APP["bar_radius_m"] / APP["com_distance_m"]
    assert swing.angle(np.array([swing.rest_time + 1.0]))[0] == swing.rest_angle


def test_analysis_simulation_matches_the_lab(model):
    swing = lab_bar.lab_swing(APP, "coulomb", 0.08, 0.4, 8.0)
    turns = model.turning_angles("coulomb", 0.08, 0.4, 10)
    np.testing.assert_allclose(turns, swing.extremes[:10], atol=1e-7)
    t = np.linspace(0, 8, 400)
    np.testing.assert_allclose(model.simulate("coulomb", 0.08, 0.4, t), swing.angle(t), atol=1e-6)


def test_sensitivities_match_finite_differences(model):
    for law, value in (("coulomb", 0.08), ("viscous", 0.04)):
        turns, d = model.turning_angles(law, value, 0.3, 8, sensitivities=True)
        h = 1e-5
        up, down = (model.turning_angles(law, value * (1 + e), 0.3, 8) for e in (h, -h))
        dv = (up - down) / (2 * h * value)
        up, down = (model.turning_angles(law, value, 0.3 + e, 8) for e in (1e-6, -1e-6))
        da = (up - down) / 2e-6
        np.testing.assert_allclose(d[:, 0], dv, rtol=1e-3, atol=1e-6)
        np.testing.assert_allclose(d[:, 1], da, rtol=1e-3, atol=1e-6)


# --------------------------------------------------------------------------- friction fits


def test_turning_points_are_unbiased_on_noise_free_swings(model):
    frames, truth = lab_bar.pendulum_trials(41, noise=0.0)
    fits, _ = fit_set(model, frames)
    mus = np.array([f.value for f in fits["coulomb"]])
    assert np.all(np.abs(mus / 0.08 - 1) < 1e-3)
    assert abs(bar.combine_trials(fits["coulomb"])["value"] / 0.08 - 1) < 2e-4
    for fit, trial in zip(fits["coulomb"], truth["trials"]):
        assert fit.offset == pytest.approx(trial["zero_offset_rad"], abs=math.radians(0.01))


@pytest.fixture(scope="module")
def coulomb_set(model):
    frames, truth = lab_bar.pendulum_trials(31)           # a fresh seed, not the book's
    fits, amps = fit_set(model, frames, ("coulomb", "viscous"))
    return truth, fits, amps


@pytest.fixture(scope="module")
def viscous_set(model):
    frames, truth = lab_bar.pendulum_trials(33, n_trials=3, law="viscous", value=0.06,
                                            amplitudes_deg=(10.0, 20.0))
    fits, amps = fit_set(model, frames, ("coulomb", "viscous"))
    return truth, fits, amps


def test_friction_fit_recovers_mu_within_its_uncertainty(coulomb_set):
    truth, fits, _ = coulomb_set
    c = bar.combine_trials(fits["coulomb"])
    assert c["ci"][0] < c["value"] < c["ci"][1]
    assert abs(c["value"] - truth["friction_coefficient"]) < 3 * c["se"]
    assert c["se"] < 0.01 * truth["friction_coefficient"]      # and the uncertainty is useful


def test_friction_fit_recovers_another_mu(model):
    frames, truth = lab_bar.pendulum_trials(32, n_trials=4, value=0.12)
    fits, _ = fit_set(model, frames)
    c = bar.combine_trials(fits["coulomb"])
    assert abs(c["value"] - 0.12) < 3 * c["se"]


def test_viscous_fit_recovers_c_on_viscous_data(viscous_set):
    truth, fits, _ = viscous_set
    c = bar.combine_trials(fits["viscous"])
    assert abs(c["value"] - truth["viscous_coefficient_N_m_s"]) < 3 * c["se"]


def test_coulomb_beats_viscous_on_coulomb_data(coulomb_set):
    _, fits, amps = coulomb_set
    assert bar.compare_laws(fits["coulomb"], fits["viscous"])["delta_aic"] > 10
    assert sum(bar.decay_fits(a)["delta_aic"] for a in amps) > 10        # linear decay beats exponential
    # and the Coulomb model's residuals are noise-sized: ~0.06 deg per amplitude at 0.2 deg noise
    assert bar.combine_trials(fits["coulomb"])["noise_sd"] < math.radians(0.1)


def test_viscous_beats_coulomb_on_viscous_data(viscous_set):
    _, fits, amps = viscous_set
    assert bar.compare_laws(fits["coulomb"], fits["viscous"])["delta_aic"] < -10
    assert sum(bar.decay_fits(a)["delta_aic"] for a in amps) < -10


# --------------------------------------------------------------------------- data files


def test_book_data_regenerate(tmp_path):
    """The lab remakes the committed files: every number within 1e-8 relative or one unit of its last
    written digit (the last digits of a simulation depend on the CPU), everything else identical."""
    written = lab_bar.make_data(tmp_path)
    rel = {p.relative_to(tmp_path).as_posix() for p in written}
    assert rel == {
        "bar/static.csv", "bar/pendulum/pendulum.json", "truth/bar.json",
        *(f"bar/pendulum/trial_{i:02d}.csv" for i in range(1, 7))}
    assert compare_trees(tmp_path, DATA, sorted(rel)) == []


def test_book_data_read_cleanly_and_hide_the_truth():
    static = bar.read_static(DATA / "bar" / "static.csv")
    assert list(static.columns) == ["load_N", "deflection_m", "repeat", "direction"]
    app, trials = bar.read_pendulum(DATA / "bar" / "pendulum")
    assert app == APP and len(trials) == 6
    text = "".join(p.read_text() for p in (DATA / "bar").rglob("*") if p.suffix in (".csv", ".json")
                   and p.name != "bar.json")
    for word in ("mu", "friction", "stiffness", "offset", "truth"):
        assert word not in text
    notebook = json.loads((REPO / "book" / "03_bar.ipynb").read_text())
    code = "".join("".join(c["source"]) for c in notebook["cells"] if c["cell_type"] == "code")
    assert "truth" not in code and "lab_bar" not in code


def test_result_file_has_the_model_json_shape():
    result = json.loads((DATA / "bar" / "bar.json").read_text())
    assert result["bar"]["stiffness"] > 0 and result["bar"]["radius"] == APP["bar_radius_m"]
    assert result["hand"]["friction_coefficient"] > 0
    for key in ("bar.stiffness", "hand.friction_coefficient"):
        section, name = key.split(".")
        lo, hi = result["uncertainty"][key]["ci95"]
        assert lo < result[section][name] < hi


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


STATIC_OK = "load_N,deflection_m\n0,0.0001\n500,0.0335\n1000,0.0668\n1500,0.1001\n"


def errors(func, path):
    with pytest.raises(BarDataError) as info:
        func(path)
    return str(info.value)


def test_static_file_in_millimetres_is_rejected(tmp_path):
    p = write(tmp_path / "mm.csv", "load_N,deflection_m\n0,0.1\n500,33.5\n1000,66.8\n1500,100.1\n")
    msg = errors(bar.read_static, p)
    assert "mm.csv" in msg and "'deflection_m'" in msg and "millimetres" in msg and "1000x" in msg


def test_static_file_with_a_mm_column_gets_a_unit_hint(tmp_path):
    p = write(tmp_path / "col.csv", STATIC_OK.replace("deflection_m", "deflection_mm"))
    msg = errors(bar.read_static, p)
    assert "col.csv" in msg and "missing column 'deflection_m'" in msg and "'deflection_mm'" in msg
    assert "metres" in msg


def test_static_file_with_nan_names_line_and_column(tmp_path):
    p = write(tmp_path / "nan.csv", STATIC_OK.replace("0.0668", "NaN").replace("1500,", ","))
    msg = errors(bar.read_static, p)
    assert "nan.csv: line 4, column 'deflection_m'" in msg
    assert "nan.csv: line 5, column 'load_N': empty" in msg


def test_static_file_with_unknown_and_missing_columns(tmp_path):
    p = write(tmp_path / "cols.csv", "force,deflection_m,comment\n0,0,a\n")
    msg = errors(bar.read_static, p)
    assert "missing column 'load_N'" in msg and "unknown column 'comment'" in msg
    assert errors(bar.read_static, tmp_path / "absent.csv").startswith(str(tmp_path / "absent.csv"))


def test_static_file_with_bad_direction_and_negative_load(tmp_path):
    p = write(tmp_path / "dir.csv", "load_N,deflection_m,direction\n0,0,loading\n-5,0.01,up\n10,0.02,unloading\n"
                                    "20,0.03,loading\n")
    msg = errors(bar.read_static, p)
    assert "line 3, column 'direction': 'up'" in msg
    assert "line 3, column 'load_N': -5 is negative" in msg
    p = write(tmp_path / "short.csv", "load_N,deflection_m\n0,0\n500\n1000,0.06\n1500,0.1\n")
    assert "short.csv: line 3, column 'deflection_m': empty is not a finite number" in errors(bar.read_static, p)


def test_pendulum_trial_in_degrees_is_rejected(tmp_path):
    t = np.arange(200) / 100
    rows = "\n".join(f"{a:.2f},{b:.4f}" for a, b in zip(t, 20 * np.cos(7.3 * t)))
    p = write(tmp_path / "pendulum" / "trial_01.csv", "t_s,angle_rad\n" + rows + "\n")
    msg = errors(bar.read_pendulum_trial, p)
    assert "trial_01.csv" in msg and "'angle_rad'" in msg and "degrees" in msg


def test_pendulum_trial_with_nan_and_uneven_time(tmp_path):
    lines = ["t_s,angle_rad"] + [f"{i / 100:.2f},{0.1 * math.cos(i / 10):.5f}" for i in range(50)]
    lines[10] = "0.09,nan"
    lines[20] = "0.25,0.01"
    p = write(tmp_path / "trial_02.csv", "\n".join(lines) + "\n")
    msg = errors(bar.read_pendulum_trial, p)
    assert "trial_02.csv: line 11, column 'angle_rad': 'nan' is not a finite number" in msg
    p = write(tmp_path / "trial_03.csv", "\n".join(lines[:10] + lines[11:]) + "\n")
    msg = errors(bar.read_pendulum_trial, p)
    assert "trial_03.csv: line 11, column 't_s'" in msg and "uniform steps" in msg


def test_pendulum_folder_collects_every_problem(tmp_path):
    folder = tmp_path / "pendulum"
    app = dict(APP)
    del app["com_distance_m"]
    app["mass_kg"] = -4
    app["colour"] = "red"
    write(folder / "pendulum.json", json.dumps(app))
    write(folder / "trial_01.csv", "t_s,angle_deg\n0,1\n")
    msg = errors(bar.read_pendulum, folder)
    assert "pendulum.json: missing key 'com_distance_m'" in msg
    assert "pendulum.json: key 'mass_kg'" in msg and "> 0 in kg" in msg
    assert "unknown key 'colour'" in msg
    assert "trial_01.csv: missing column 'angle_rad' (found column 'angle_deg': give the angle in radians" in msg
