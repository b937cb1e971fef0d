"""The torque-driven swing (muscle drive) and its Nelder-Mead fit (gymbar.analysis.swing_fit), the
torque-driven virtual lab (gymbar.lab.swing) and the residual tests (gymbar.analysis.evaluation)."""
import math

import numpy as np
import pytest
from scipy.interpolate import PPoly

from gymbar.analysis import evaluation as ev
from gymbar.lab import swing as ls
from gymbar.analysis import swing_fit as sf
from gymbar.core import generators
from gymbar.core.codegen import compiled_model
from gymbar.lab.sessions import Measurement, measure
from gymbar.core.markers import MARKER_COLUMNS
from gymbar.core.model import ModelOptions
from gymbar.core.simulate import initial_state, simulate

MUSCLE = ModelOptions(drive="muscle")


@pytest.fixture(scope="module")
def truth_model():
    return sf.assemble_model(ls.gymnast(), torque_results=ls.generators())


# ------------------------------------------------------------------------------ activations
def test_activation_channels_are_the_profiles_exactly():
    rng = np.random.default_rng(0)
    lo, hi = sf.profile_bounds(1.5)
    P = sf.bounded(rng.normal(0, 2, 16), lo, hi).reshape(4, 4)
    ch = generators.activation_channels(P, -0.1, 1.6)
    t = np.linspace(-0.1, 1.6, 3001)
    assert np.allclose(ch(t), generators.activation_values(P, t), atol=1e-12)
    # C1: the first derivative is continuous across every break
    pp = PPoly(ch.c, ch.x)
    for b in ch.x[1:-1]:
        assert np.allclose(pp(b - 1e-9, 1), pp(b + 1e-9, 1), atol=1e-5)


def test_activations_never_leave_0_1_whatever_the_simplex_does():
    rng = np.random.default_rng(1)
    lo, hi = sf.profile_bounds(1.5)
    t = np.linspace(-0.5, 2.0, 801)
    for _ in range(200):
        z = rng.normal(0.0, 50.0, 16)          # far outside any principal branch
        P = sf.bounded(z, lo, hi).reshape(4, 4)
        assert np.all(P.ravel() >= lo - 1e-15) and np.all(P.ravel() <= hi + 1e-15)
        A = generators.activation_channels(P, t[0], t[-1])(t)
        assert A.min() >= -1e-12 and A.max() <= 1.0 + 1e-12
    # and the inverse transformation round-trips inside the bounds
    p = lo + (hi - lo) * rng.random(16)
    assert np.allclose(sf.bounded(sf.unbounded(p, lo, hi), lo, hi), p)


# ------------------------------------------------------------------------------ the muscle drive
def test_symbolic_tmax_equals_numpy_tmax():
    import sympy as sm

    th, om = sm.symbols("theta omega", real=True)
    params = [float(v) for v in ls.generators()["actions"]["hip_flexion"]["params"].values()]
    f = sm.lambdify((th, om), generators.tmax_symbolic(th, om, params), "math")
    rng = np.random.default_rng(2)
    for theta, omega in zip(rng.uniform(-1, 3, 300), rng.uniform(-12, 40, 300)):
        assert math.isclose(f(theta, omega), float(generators.tmax(theta, omega, params)), rel_tol=1e-12, abs_tol=1e-9)


def test_muscle_drive_equals_torque_drive_with_numpy_generator_torques(truth_model):
    """The generated generator torques (SymPy -> numba) against gymbar.experiments.dynamometer's numpy functions:
    the torque drive given those torques must accelerate the same state identically."""
    sm_ = truth_model
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.concatenate([[0.01, -0.03, rng.uniform(-3, 3), 0.01, rng.uniform(-0.5, 0.8), rng.uniform(-0.3, 1.2)],
                            rng.normal(0, 2, 6)])
        A = rng.random(4)
        T = sf.generator_torques(sm_, x[None, :], A[None, :])
        ud_m, ud_t = np.empty(6), np.empty(6)
        s_m = np.zeros(13)
        s_m[:4] = A
        sm_.cm.module.accelerations(x, s_m, sm_.p, ud_m)
        s_t = np.zeros(7)
        s_t[:2] = [T["T_s"][0], T["T_h"][0]]
        sm_.ct.module.accelerations(x, s_t, sm_.pt, ud_t)
        assert np.allclose(ud_m, ud_t, rtol=1e-10, atol=1e-9)


def test_muscle_drive_without_activation_or_losses_conserves_energy(truth_model):
    p = dict(truth_model.params, mu=0.0, b_s=0.0)
    cm = compiled_model(MUSCLE)
    x0 = initial_state(cm, theta_a=2.8, phi_s=0.2, phi_h=-0.3, u_theta_a=-1.0)
    t = np.linspace(0.0, 1.5, 301)
    f = simulate(cm, p, x0, t, generators.activation_channels(np.zeros((4, 4)) + [0, 0, 0, 0.1], -1, 2), rtol=1e-10,
                 atol=1e-11).frame
    E = f["energy"].to_numpy()
    assert np.ptp(E) < 1e-6 * np.abs(E).max()


def test_active_generators_do_the_work_the_energy_gains(truth_model):
    """dE/dt = sum of joint power (T * joint rate) - friction and damping losses; with no friction
    and damping, the energy change over a swing equals the integrated joint power."""
    sm_ = truth_model
    p = dict(sm_.params, mu=0.0, b_s=0.0)
    cm = compiled_model(MUSCLE)
    P = ls.NOMINAL.copy()
    x0 = initial_state(cm, **dict(zip(cm.state_names, ls.NOMINAL_STATE)))
    t = np.linspace(0.0, 1.2, 4801)
    ch = generators.activation_channels(P, -0.1, 1.3)
    f = simulate(cm, p, x0, t, ch, rtol=1e-10, atol=1e-11).frame
    X = f[list(cm.state_names)].to_numpy()
    T = sf.generator_torques(sm_, X, ch(t))
    power = T["T_s"] * f["u_phi_s"].to_numpy() + T["T_h"] * f["u_phi_h"].to_numpy()
    work = np.trapezoid(power, t)
    dE = f["energy"].iloc[-1] - f["energy"].iloc[0]
    gross = np.trapezoid(np.abs(power), t)
    assert gross > 10.0                          # the generators really work (J, in and out)
    assert abs(dE - work) < 1e-3 * gross


# ------------------------------------------------------------------------------ kinematics
def test_facing_is_found_from_the_hip_and_mirrored_back():
    spec = ls.TorqueSessionSpec(seed=7, noise=0.001)
    model = ls.gymnast()
    _, _, _, f = ls.simulate_trial(spec, model, np.random.default_rng(7))
    rng = np.random.default_rng(0)
    arrays = f["t"].to_numpy(), f[list(MARKER_COLUMNS)].to_numpy()
    plain = measure(*arrays, Measurement(rate=200.0, noise=0.001, duration=1.5, start=0.1), rng)
    mirror = measure(*arrays, Measurement(rate=200.0, noise=0.001, duration=1.5, start=0.1, mirror=True), rng)
    assert sf.facing(plain) == 1 and sf.facing(mirror) == -1
    k1, k2 = sf.kinematics("a", plain, model), sf.kinematics("b", mirror, model)
    assert not k1.mirrored and k2.mirrored
    assert np.max(np.abs(k1.markers - k2.markers)) < 0.01


# ------------------------------------------------------------------------------ the fit
@pytest.mark.slow
def test_fit_recovers_activations_and_initial_state_of_a_torque_driven_lab_swing(truth_model):
    """A swing of the torque-driven lab (no effect, 0.5 mm noise), fitted with the lab's own model
    from the kinematic start by the paper's method alone (simplex and polish, no global stage): the
    fit must reach the noise, and recover the activations where the
    generators can act and the initial positions and angles.

    Tolerances (stated here, not tuned to a print): marker RMS within 1.5 x the noise; for each
    generator, the activation error weighted by its capacity (A error x T_max / peak T_max along the
    swing) below 0.06 RMS; initial bar position and shoulder elongation within 1.5 mm, arm and joint
    angles within 0.01 rad."""
    noise = 0.0005
    spec = ls.TorqueSessionSpec(seed=11, noise=noise)
    model = ls.gymnast()
    trial, truth, _, _ = ls.simulate_trial(spec, model, np.random.default_rng(11))
    kin = sf.kinematics("t", trial, model)
    assert not kin.mirrored or truth["measurement"]["mirror"]
    r = sf.fit_swing(truth_model, kin, restarts=3, maxfev=2500, global_budget=0)
    assert r.rms < 1.5 * noise
    P_true = np.array(truth["profiles_from_window"])
    A_true = generators.activation_values(P_true, kin.t)
    A_fit = generators.activation_values(r.profiles, kin.t)
    X_true = sf.simulate_fit(truth_model, kin, P_true, [truth["state_at_window"][n] for n in truth_model.cm.state_names])
    env = sf.tmax_envelopes(truth_model, X_true[list(truth_model.cm.state_names)].to_numpy())
    for j, ch in enumerate(generators.ACTIVATION_CHANNELS):
        w = np.abs(env[ch]) / np.abs(env[ch]).max()
        err = np.sqrt(np.mean((w * (A_fit[:, j] - A_true[:, j])) ** 2))
        assert err < 0.06, (ch, err)
    names = truth_model.cm.state_names
    true0 = np.array([truth["state_at_window"][n] for n in names])
    d = r.state - true0
    assert np.all(np.abs(d[[0, 1, 3]]) < 0.0015), d[[0, 1, 3]]
    assert np.all(np.abs(d[[2, 4, 5]]) < 0.01), d[[2, 4, 5]]
    assert r.n_sim > 0 and r.rms < r.start_rms


# ------------------------------------------------------------------------------ residual tests
def test_runs_and_ljung_box_agree_with_hand_calculations():
    r = np.array([0.3, -0.1, -0.2, 0.5, 0.4, 0.1, -0.3, 0.2, -0.4, -0.6, 0.7, 0.2, -0.1, 0.3, -0.2,
                  -0.5, 0.6, 0.1, 0.2, -0.3, 0.4, -0.2, 0.1, -0.1])
    out = ev.residual_tests(r, lags=5)
    # runs by hand: + | - - | + + + | - | + | - - | + + | - | + | - - | + + + | - | + | - | + | -  = 16
    signs = "+--+++-+--++-+--+++-+-+-"
    runs = 1 + sum(a != b for a, b in zip(signs, signs[1:]))
    assert out["runs"] == runs == 16
    n1, n2 = signs.count("+"), signs.count("-")
    mu = 1 + 2 * n1 * n2 / (n1 + n2)
    var = 2 * n1 * n2 * (2 * n1 * n2 - n1 - n2) / ((n1 + n2) ** 2 * (n1 + n2 - 1))
    assert out["runs_z"] == pytest.approx((runs - mu) / math.sqrt(var), rel=1e-12)
    # Ljung-Box by its formula
    n = len(r)
    rc = r - r.mean()
    rho = [np.sum(rc[k:] * rc[:-k]) / np.sum(rc * rc) for k in range(1, 6)]
    q = n * (n + 2) * sum(rk**2 / (n - k) for k, rk in enumerate(rho, start=1))
    from scipy.stats import chi2

    assert out["ljung_box_q"] == pytest.approx(q, rel=1e-10)
    assert out["ljung_box_p"] == pytest.approx(chi2.sf(q, 5), rel=1e-10)
    assert out["mean_t"] == pytest.approx(r.mean() / (r.std(ddof=1) / math.sqrt(n)), rel=1e-12)


def test_residual_tests_tell_noise_from_a_correlated_error():
    rng = np.random.default_rng(4)
    noise = rng.normal(0.0, 1e-3, 300)
    t = np.linspace(0, 1.5, 300)
    drift = noise + 3e-3 * np.sin(2 * np.pi * 1.3 * t)
    assert not ev.residual_tests(drift)["uncorrelated"] and not ev.residual_tests(drift)["random"]
    # white noise: over many series, each test rejects at about its level
    rej = np.mean([not ev.residual_tests(rng.normal(size=300))["uncorrelated"] for _ in range(300)])
    assert 0.01 < rej < 0.1


def test_difference_score():
    t = np.linspace(0, 1, 101)
    m = np.column_stack([np.sin(t), 2 * t])
    assert ev.difference_score(m, m) == 0.0
    s = m + np.array([0.01 * np.ptp(m[:, 0]), 0.0])
    assert ev.difference_score(s, m) == pytest.approx(0.5)   # 1 % on one feature, 0 on the other
    with pytest.raises(ValueError):
        ev.difference_score(np.ones((5, 2)), np.ones((5, 2)))


@pytest.mark.parametrize("name", list(ls.BOOK_SESSIONS))
def test_torque_lab_sessions_are_valid_and_realistic(name):
    import json
    from pathlib import Path

    from gymbar.session import validate_session

    data = Path(__file__).resolve().parents[1] / "data"
    assert validate_session(data / "sessions" / name) == []
    truth = json.loads((data / "truth" / f"{name}.json").read_text())
    for trial in truth["trials"]:
        assert 3.5 <= trial["peak_bar_force_bw"] <= 5.0
        lo, hi = trial["phi_h_range_rad"]
        assert -0.7 < lo and hi < 1.8          # hip: at most 40 deg hyper-extension (a gymnast), 100 deg pike
        lo, hi = trial["phi_s_range_rad"]
        assert -0.35 < lo and hi < 1.8         # shoulder: at most ~20 deg past overhead
        for row in trial["technique"]["profiles_from_start"]:
            assert 0.0 <= row[0] <= 1.0 and 0.0 <= row[1] <= 1.0
