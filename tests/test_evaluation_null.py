"""The swing chapter's submodel evaluation calibrated against the null (gymbar.analysis.evaluation:
residual_statistics, submodel_null, null_verdicts; gymbar.analysis.swing_fit: marker_jacobian,
fit_shared, the CMA-ES global stage)."""
import numpy as np
import pytest

from gymbar.analysis import evaluation as ev
from gymbar.analysis import swing_fit as sf
from gymbar.analysis.noise import NoiseModel
from gymbar.core.markers import MARKER_COLUMNS
from gymbar.lab import swing as ls


@pytest.fixture(scope="module")
def truth_model():
    return sf.assemble_model(ls.gymnast(), torque_results=ls.generators())


def test_vectorised_statistics_equal_the_single_series_tests():
    """residual_statistics (numpy, many series at once) against residual_tests (statsmodels, one
    series): white noise, noise with a mean, and a correlated AR(1) series."""
    rng = np.random.default_rng(3)
    n = 240
    white = rng.normal(size=n)
    shifted = rng.normal(size=n) + 0.3
    ar = np.zeros(n)
    for i in range(1, n):
        ar[i] = 0.8 * ar[i - 1] + rng.normal()
    R = np.stack([white, shifted, ar])
    got = ev.residual_statistics(R, lags=10)
    for k, r in enumerate(R):
        want = ev.residual_tests(r, lags=10)
        for key in ("mean_p", "runs_p", "ljung_box_p"):
            assert got[key][k] == pytest.approx(want[key], rel=1e-9, abs=1e-300), key
    # and the stacked series of a trial are the frame's columns
    M = rng.normal(size=(2, n, 8)) * 1e-3 + np.tile([0, 0, 0, -0.5, 0, -1.0, 0, -1.8], (n, 1))
    S = np.tile([0, 0, 0, -0.5, 0, -1.0, 0, -1.8], (n, 1)).astype(float)
    stacked = ev.series_arrays(M, S)
    frame = ev.submodel_residuals(np.arange(n), M[1], S)
    for col, arr in stacked.items():
        assert np.allclose(arr[1], frame[col].to_numpy(), atol=1e-15)


def _linear_session(rng, n=300, trials=3, p=12):
    """A linear stand-in for a fitted session: markers on a swing-like path (a pendulum of three
    segments), Jacobian columns that are smooth functions of time (what a fit's parameters move)."""
    t = np.linspace(0.0, 1.5, n)
    out = []
    for k in range(trials):
        a = 2.5 - 3.0 * t / 1.5 + 0.1 * k
        B = np.zeros((n, 2))
        Sh = np.column_stack([0.57 * np.sin(a), -0.57 * np.cos(a)])
        H = Sh + np.column_stack([0.48 * np.sin(a + 0.2), -0.48 * np.cos(a + 0.2)])
        A = H + np.column_stack([0.74 * np.sin(a + 0.3), -0.74 * np.cos(a + 0.3)])
        S = np.hstack([B, Sh, H, A])
        basis = np.stack([np.cos(np.pi * j * t / 1.5) for j in range(p)], axis=1)      # (n, p)
        mix = rng.normal(size=(p, 8, p)) * 0.01
        J = np.einsum("nj,jcq->ncq", basis, mix).reshape(8 * n, p)
        out.append((S, J))
    return out


def test_min_p_adjustment_holds_the_session_level_and_raw_levels_would_not():
    """Sessions of a correct (linear) model refitted by least squares, written out here (not by
    submodel_null): flagged at about SESSION_ALPHA by null_verdicts.  Fifteen raw tests at that
    level each would flag many more: the adjustment is what keeps the level."""
    rng = np.random.default_rng(11)
    trials = _linear_session(rng)
    noise = NoiseModel(s0=2 * 0.003 ** 2 / 200.0, rate=200.0)          # 3 mm, white
    null = ev.submodel_null(trials, noise, np.random.default_rng(12), draws=1000)
    adjusted, raw = 0, 0
    sessions = 200
    for _ in range(sessions):
        series = []
        for S, J in trials:
            e = rng.normal(0.0, 0.003, S.shape)
            d, *_ = np.linalg.lstsq(J, e.ravel(), rcond=None)
            series.append(ev.series_arrays(S + e, S + (J @ d).reshape(S.shape)))
        v = ev.null_verdicts(ev.pooled_statistics(series), null)
        adjusted += int(not v["holds"].all())
        raw += int(any((v[f"{prop}_p"] < ev.SESSION_ALPHA).any() for prop in ev.PROPERTIES))
    assert adjusted / sessions <= 0.035
    assert raw / sessions >= 0.05


def _fitted(truth_model, kin, P, x):
    P, x, _ = sf._polish(truth_model, kin, P, x, [0])
    S = sf.simulate_fit(truth_model, kin, P, x)[list(MARKER_COLUMNS)].to_numpy()
    return S, sf.marker_jacobian(truth_model, kin, P, x)


@pytest.mark.slow
def test_a_correct_model_holds_and_a_torso_that_shortens_is_found(truth_model):
    """Two torque-driven lab swings (3 mm noise), refitted with the lab's own model from the truth:
    every submodel holds.  The same swings with the torso shortened by a smooth 6 mm bump in the
    middle of the swing (hip and ankle markers moved along the torso line), refitted: the
    segment-lengths submodel does not hold."""
    noise_sd = 0.003
    spec = ls.TorqueSessionSpec(seed=31, noise=noise_sd)
    model = ls.gymnast()
    rng = np.random.default_rng(31)
    plain, bent = [], []
    for k in range(2):
        frame, truth, _, _ = ls.simulate_trial(spec, model, rng)
        kin = sf.kinematics(f"t{k}", frame, model)
        P = np.array(truth["profiles_from_window"])
        x = np.array([truth["state_at_window"][n] for n in truth_model.cm.state_names])
        S, J = _fitted(truth_model, kin, P, x)
        plain.append((kin, S, J))
        M = kin.markers.copy()
        u = M[:, 4:6] - M[:, 2:4]
        u /= np.linalg.norm(u, axis=1)[:, None]
        s = (kin.t - kin.t[0]) / (kin.t[-1] - kin.t[0])
        bump = 0.006 * np.where((s > 0.25) & (s < 0.75), np.sin(np.pi * (s - 0.25) / 0.5) ** 2, 0.0)
        M[:, 4:6] -= bump[:, None] * u
        M[:, 6:8] -= bump[:, None] * u
        kb = sf.Kinematics(kin.name, kin.t, M, kin.state, kin.accel, kin.mirrored, kin.t_offset)
        Sb, Jb = _fitted(truth_model, kb, P, x)
        bent.append((kb, Sb, Jb))
    noise = NoiseModel(s0=2 * noise_sd ** 2 / 200.0, rate=200.0)
    for group, expect in ((plain, None), (bent, "gymnast model: segment lengths")):
        null = ev.submodel_null([(S, J) for _, S, J in group], noise, np.random.default_rng(5), draws=500)
        obs = ev.pooled_statistics([ev.series_arrays(k.markers, S) for k, S, _ in group])
        v = ev.null_verdicts(obs, null).set_index("submodel")
        if expect is None:
            assert v["holds"].all(), v
        else:
            assert not v.loc[expect, "holds"], v


def test_global_stage_follows_the_trend_under_ripples_where_a_simplex_stalls():
    """A bowl with ripples (Rastrigin's function in 4-D, minimum 0 at the origin): Nelder-Mead from
    (3, 3, 3, 3) stops in a ripple; the CMA-ES global stage (sf._global_stage), whose population
    averages over the ripples, reaches the bottom's ripple."""
    from scipy.optimize import minimize

    def cost(z):
        z = np.asarray(z)
        return float(np.sum(z * z) + 2.0 * np.sum(1.0 - np.cos(2.0 * np.pi * z)))
    z0 = np.full(4, 3.0)
    f_nm = minimize(cost, z0, method="Nelder-Mead").fun
    f_cma, z = sf._global_stage(cost, z0, budget=3000, seed=1, stds=np.ones(4))
    assert f_nm > 10.0
    assert f_cma < 1.0 and np.all(np.abs(z) < 0.5)


@pytest.mark.slow
def test_session_refit_moves_a_mismeasured_shoulder_back_towards_the_truth(truth_model, tmp_path):
    """Two lab swings (3 mm noise) fitted with a model whose shoulder spring and damper are off by
    about one standard error each (as chapter 4 might report them): the session refit
    (sf.fit_shared, shoulder values free within their uncertainty) brings the stiffness within half
    a standard error of the lab's truth, and lowers the objective."""
    import json

    truth_k, truth_b = truth_model.params["k_s"], truth_model.params["b_s"]
    se_k, se_b = 1250.0, 99.0
    reported = {"shoulder": {"stiffness": truth_k + se_k, "damping": truth_b + se_b},
                "standard_error": {"stiffness": se_k, "damping": se_b}, "correlation": 0.97}
    path = tmp_path / "shoulder.json"
    path.write_text(json.dumps(reported))
    wrong = sf.with_values(truth_model, ["k_s", "b_s"], [truth_k + se_k, truth_b + se_b])
    spec = ls.TorqueSessionSpec(seed=41, noise=0.003)
    rng = np.random.default_rng(41)
    kins, fits = [], []
    for k in range(2):
        frame, truth, _, _ = ls.simulate_trial(spec, ls.gymnast(), rng)
        kin = sf.kinematics(f"t{k}", frame, ls.gymnast())
        P = np.array(truth["profiles_from_window"])
        x = np.array([truth["state_at_window"][n] for n in truth_model.cm.state_names])
        P, x, _ = sf._polish(wrong, kin, P, x, [0])
        kins.append(kin)
        fits.append((P, x))
    prior = sf.shared_prior(shoulder_file=path)
    assert prior.names == ["k_s", "b_s"]
    model, _, info = sf.fit_shared(wrong, kins, fits, prior, 0.003, max_nfev=20)
    assert info["cost"] < info["cost_start"]
    assert abs(model.params["k_s"] - truth_k) < 0.5 * se_k, model.params["k_s"]
