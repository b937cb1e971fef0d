"""Tests of the kip chapter's analysis (gymbar.analysis.kip) and its virtual lab (gymbar.lab.kip)."""
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from gymbar.analysis import kip
from gymbar.lab import kip as L
from gymbar.core.parameters import model_parameters
from gymbar.core.simulate import initial_state, simulate
from gymbar.core.channels import Channels

SPEC = L.KipLabSpec()
GYM = SPEC.gymnasts[0]


def _lab_trials(truth, n, seed, gymnast=GYM):
    """Fresh lab trials (not the committed data): body file dict and prepared trials."""
    spec = replace(SPEC, seed=seed)
    rng = np.random.default_rng(spec.seed)
    body = L.body_file(spec, gymnast, rng)
    t = np.arange(int(round(spec.duration * spec.rate)) + 1) / spec.rate
    trials = []
    for i in range(n):
        tech = L.draw_technique(spec, gymnast, rng)
        frame = L.measure(spec, L.simulate_kip(spec, gymnast, tech, truth, t), rng)
        trials.append(kip.prepare_trial(f"trial_{i + 1:02d}", frame))
    return body, trials


# --------------------------------------------------------------------------------------- FIG norms
@pytest.mark.parametrize("subject, half, freq", [("RI", 0.20, 2.53), ("YY", 0.18, 2.61)])
def test_fig_checks_reproduce_table_1(subject, half, freq):
    v = kip.TABLE_1[subject]
    c = kip.fig_checks(v["m0"], v["B"], v["K"])
    assert c["A1"]["pass"] and not c["C1"]["pass"] and not c["C2"]["pass"] and not c["pass"]
    assert c["C1"]["value"] == pytest.approx(half, abs=0.005)
    assert c["C2"]["value"] == pytest.approx(freq, abs=0.005)
    # by hand: m = m0 + 60
    m = v["m0"] + 60
    assert c["C1"]["value"] == pytest.approx(2 * m * np.log(2) / v["B"], rel=1e-12)
    assert c["A1"]["low"] == pytest.approx((v["m0"] * 9.81 + 2180) / 0.1)


def test_fig_checks_lab_bar_and_edge_cases():
    assert kip.fig_checks(SPEC.m0, SPEC.B, SPEC.K)["pass"]          # the lab's bar is inside the norms
    over = kip.fig_checks(10.0, 5000.0, 26500.0)                     # overdamped: no frequency
    assert np.isnan(over["C2"]["value"]) and not over["C2"]["pass"]
    assert not kip.fig_checks(10.0, 25.0, 40000.0)["A1"]["pass"]     # too stiff for (A1)


# --------------------------------------------------------------------------------------- physics
def _params(**extra):
    return model_parameters(L.model_json(SPEC, GYM), mu=0.0, **extra)


def test_constant_angles_conserve_energy_without_damping():
    p = _params(bar_damping=0.0, hand_damping=0.0)
    ch = Channels.constant(["phi_s", "phi_h"], [-0.4, -1.2])
    x0 = initial_state(kip.RIGID, x_b=0.01, y_b=-0.05, theta_a=0.8, u_theta_a=-1.0)
    f = simulate(kip.RIGID, p, x0, np.linspace(0, 3, 301), ch, rtol=1e-10, atol=1e-12).frame
    drift = f["energy"] - f["energy"].iloc[0]
    assert np.max(np.abs(drift)) < 1e-6 * (SPEC.m0 + GYM.mass) * 9.81
    assert f["theta_a"].max() - f["theta_a"].min() > 1.0             # it really swung
    # with damping the energy falls
    p = _params(bar_damping=200.0, hand_damping=5.0)
    g = simulate(kip.RIGID, p, x0, np.linspace(0, 3, 301), ch).frame
    assert g["energy"].iloc[-1] < g["energy"].iloc[0] - 1.0


def test_static_sag_is_total_weight_over_K():
    p = _params(bar_damping=SPEC.B, hand_damping=GYM.hand_damping)
    sag = -(SPEC.m0 + GYM.mass) * SPEC.g / SPEC.K
    ch = Channels.constant(["phi_s", "phi_h"], [0.0, 0.0])
    x0 = initial_state(kip.RIGID, y_b=sag)
    f = simulate(kip.RIGID, p, x0, np.linspace(0, 1, 11), ch).frame
    assert np.max(np.abs(f["y_b"] - sag)) < 1e-9
    assert np.max(np.abs(f[["x_b", "theta_a"]].to_numpy())) < 1e-9
    assert f["contact_force"].iloc[-1] == pytest.approx(GYM.mass * SPEC.g, rel=1e-9)
    # started off the sag, the damped bar settles there
    x0 = initial_state(kip.RIGID, y_b=0.0)
    f = simulate(kip.RIGID, p, x0, np.linspace(0, 40, 41), ch).frame
    assert f["y_b"].iloc[-1] == pytest.approx(sag, abs=2e-4)


def test_marker_angles_invert_the_model():
    p = _params(bar_damping=SPEC.B, hand_damping=GYM.hand_damping)
    tech = L.draw_technique(SPEC, GYM, np.random.default_rng(3))
    t = np.arange(0, 1.4, 1 / 90)
    f = L.simulate_kip(SPEC, GYM, tech, "threelink", t)
    ang = kip.marker_angles(f)
    np.testing.assert_allclose(ang["theta_a"], f["theta_a"], atol=1e-9)
    np.testing.assert_allclose(ang["phi_s"], f["phi_s"], atol=1e-9)
    np.testing.assert_allclose(ang["phi_h"], f["phi_h"], atol=1e-9)
    np.testing.assert_allclose(ang["arm"], GYM.segments["arms"]["length"], atol=1e-12)
    assert p["k_bar"] == SPEC.K


# --------------------------------------------------------------------------------------- pieces
def test_objective_weights_and_transform():
    t = np.linspace(0, 1, 11)
    xi = np.zeros((11, 3))
    assert kip.objective(t, xi, xi) == 0.0
    d = xi.copy()
    d[:, 2] = 1.0                        # 1 rad everywhere counts 1e-3 m^2
    assert kip.objective(t, xi, d) == pytest.approx(1e-3)
    d = xi.copy()
    d[:, 1] = 0.01
    assert kip.objective(t, xi, d) == pytest.approx(1e-4)
    v = np.array([10.0, 25.0, 26500.0, 5.0])
    np.testing.assert_allclose(kip.to_values(kip.to_z(v)), v, rtol=1e-10)
    lo, hi = kip.to_values([-50] * 4), kip.to_values([50] * 4)
    np.testing.assert_allclose(lo, np.exp(kip.BOUNDS[:, 0]), rtol=1e-9)
    np.testing.assert_allclose(hi, np.exp(kip.BOUNDS[:, 1]), rtol=1e-9)


def test_angle_spline_has_twenty_even_knots():
    t = np.linspace(0, 1.5, 136)
    sp = kip.angle_spline(t, np.sin(3 * t))
    inner = np.unique(sp.t)
    np.testing.assert_allclose(inner, np.linspace(0, 1.5, 20))
    assert sp.k == 5
    assert np.max(np.abs(sp(t) - np.sin(3 * t))) < 1e-6


def test_readers_give_clear_errors(tmp_path):
    good = pd.DataFrame({c: np.linspace(0, 1, 50) * (0.1 if c != "t" else 1) for c in kip.KIP_COLUMNS})
    good.to_csv(tmp_path / "ok.csv", index=False)
    assert len(kip.read_trial(tmp_path / "ok.csv")) == 50
    good.drop(columns=["hip_y"]).to_csv(tmp_path / "a.csv", index=False)
    with pytest.raises(kip.KipDataError, match="hip_y"):
        kip.read_trial(tmp_path / "a.csv")
    bad = good.copy()
    bad.loc[10, "t"] = bad.loc[9, "t"]
    bad.to_csv(tmp_path / "b.csv", index=False)
    with pytest.raises(kip.KipDataError, match=r"b\.csv: line 12, column 't': time \S+ s is not greater than \S+ s "
                                               r"at line 11; expected strictly increasing time"):
        kip.read_trial(tmp_path / "b.csv")
    bad = good.copy()
    bad["bar_y"] = bad["bar_y"] * 1000       # millimetres
    bad.to_csv(tmp_path / "c.csv", index=False)
    with pytest.raises(kip.KipDataError, match="bar_y.*metres"):
        kip.read_trial(tmp_path / "c.csv")
    (tmp_path / "body.json").write_text('{"gravity": 9.81, "subject": {"mass": 60}}')
    with pytest.raises(kip.KipDataError) as err:
        kip.read_body(tmp_path / "body.json")
    assert "segments.arms.length" in str(err.value) and "shoulder.damping" in str(err.value)
    with pytest.raises(kip.KipDataError, match="no such folder"):
        kip.read_study(tmp_path, "threelink")


# --------------------------------------------------------------------------------------- identification
@pytest.mark.slow
def test_identification_recovers_the_three_link_truth():
    """Fresh lab kips (not the book's seed) whose truth is the rigid three-link model: the truth
    lies inside the reported uncertainty (kip.summarise: 2 SD over the trials combined with the
    shift between unfiltered and filtered comparison) of all four parameters."""
    body, trials = _lab_trials("threelink", 6, seed=7)
    fits = [kip.identify(tr, body, "rigid") for tr in trials]
    filtered = [kip.identify(tr, body, "rigid", filtered=True) for tr in trials]
    summary = kip.summarise([f.values for f in fits], [f.values for f in filtered])
    truth = {"m0": SPEC.m0, "B": SPEC.B, "K": SPEC.K, "b": GYM.hand_damping}
    for name, value in truth.items():
        s = summary[name]
        assert s["lo"] <= value <= s["hi"], (name, s, value)
    assert summary["K"]["sd"] < 0.02 * SPEC.K            # and the stiffness is sharp
    assert kip.fig_checks(summary["m0"]["mean"], summary["B"]["mean"], summary["K"]["mean"])["pass"]


def test_rigid_model_absorbs_the_shoulder_and_the_extension_returns():
    body, trials = _lab_trials("realistic", 2, seed=11)
    rigid = kip.summarise([kip.identify(tr, body, "rigid").values for tr in trials])
    ext = kip.summarise([kip.identify(tr, body, "extended").values for tr in trials])
    assert rigid["m0"]["mean"] > 1.5 * SPEC.m0
    assert abs(ext["m0"]["mean"] - SPEC.m0) < 0.25 * SPEC.m0
    assert abs(ext["K"]["mean"] - SPEC.K) < 0.03 * SPEC.K
