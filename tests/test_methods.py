"""Tests of the methods chapter's modules: gymbar.methods.integration and gymbar.methods.handstand.

Each test checks physics or an independent derivation: convergence orders against the theory of
the methods, energy against a conservative system, the inverse dynamics (Newton-Euler rows) against
the forward simulation (Kane's method), the force plate against a numerical derivative of the mass
centre, and a still handstand against statics by hand.
"""
from __future__ import annotations

import numpy as np
import pytest

from gymbar.methods import handstand as hs
from gymbar.methods import integration as ig


# -- integrators on the swing model ------------------------------------------------------------------

@pytest.fixture(scope="module")
def swing_case():
    case = ig.conservative_case(duration=1.0, dt_out=0.02)
    return case, ig.reference(case)


def test_reference_conserves_energy(swing_case):
    case, X_ref = swing_case
    Y = case.model.module.evaluate(case.t_out, X_ref, case.channels.x, case.channels.c, case.p)
    E = Y[:, 8]
    kinetic_scale = np.ptp(E) + abs(E[0])
    assert np.abs(E - E[0]).max() < 1e-8 * kinetic_scale


def test_observed_orders(swing_case):
    case, X_ref = swing_case
    tab = ig.error_table(case, {"euler": [4e-4, 2e-4, 1e-4], "rk4": [1e-2, 5e-3, 2.5e-3]}, X_ref)
    eu = tab[tab.method == "euler"]
    rk = tab[tab.method == "rk4"]
    assert 0.85 < ig.observed_order(eu.h, eu.error) < 1.15
    assert 3.6 < ig.observed_order(rk.h, rk.error) < 4.4
    # with fewer rhs evaluations (1600 against 2500 and more) RK4 is far more accurate
    assert rk.n_rhs.max() < eu.n_rhs.min()
    assert rk.error.max() < eu.error.min() / 30


def test_euler_energy_grows_in_proportion_to_h(swing_case):
    case, X_ref = swing_case
    tab = ig.error_table(case, {"euler": [2e-4, 1e-4], "semi_implicit": [2e-4, 1e-4]}, X_ref)
    eu = tab[tab.method == "euler"].set_index("h")
    # explicit Euler amplifies every oscillation: energy is gained, not lost
    assert eu.energy_final.min() > 0
    assert 1.7 < eu.energy_final[2e-4] / eu.energy_final[1e-4] < 2.3
    si = tab[tab.method == "semi_implicit"].set_index("h")
    assert si.energy_drift[1e-4] < eu.energy_drift[1e-4] / 2


def test_adaptive_error_follows_tolerance(swing_case):
    case, X_ref = swing_case
    ad = ig.adaptive_table(case, [1e-6, 1e-8, 1e-10], X_ref)
    assert np.all(np.diff(ad.error) < 0)
    assert np.all(np.diff(ad.n_rhs) > 0)
    assert ad.error.iloc[-1] < 1e-7


def test_step_must_divide_output_interval(swing_case):
    case, _ = swing_case
    with pytest.raises(ValueError):
        ig.fixed_step(case, "rk4", 0.003)
    with pytest.raises(ValueError):
        ig.fixed_step(case, "midpoint", 0.01)


def test_cost_to_reach_interpolates():
    n = [100, 1000, 10000]
    e = [1e-2, 1e-3, 1e-4]       # error ~ 1/n
    assert ig.cost_to_reach(n, e, 3e-3) == pytest.approx(1000 / 3, rel=1e-9)
    assert np.isnan(ig.cost_to_reach(n, e, 1e-6))


def test_joint_torques_drive_the_torque_model_along_the_angle_swing():
    from gymbar.core.model import ModelOptions
    from gymbar.core.parameters import example_model, model_parameters
    from gymbar.core.simulate import simulate
    from gymbar.core.channels import Channels

    params = model_parameters(example_model())
    ch = Channels.from_functions(["phi_s", "phi_h"], [lambda t: 0.3 * np.sin(2 * t), lambda t: 0.4 * np.sin(3 * t)],
                                 -0.1, 1.2)
    am = ig.compiled_model(ModelOptions())
    tm = ig.compiled_model(ModelOptions(drive="torque"))
    t = np.arange(0.0, 0.8, 1 / 500)
    # moving from the start: at theta_a' = 0 the hand friction switches sign within friction_eps and
    # the torques are not smooth enough to be interpolated between samples
    x0 = ig.initial_state(am, theta_a=np.pi - 0.3, u_theta_a=-0.5, y_b=-0.045)
    ang = simulate(am, params, x0, t, ch).frame
    X = ang[list(am.state_names)].to_numpy()
    T, res = ig.joint_torques(params, t, X, ch)
    assert res.max() < 1e-6                      # the four torque-free rows hold: same mechanics
    x0t = np.concatenate([X[0, :4], ch(0.0), X[0, 4:], ch(0.0, 1)])
    tor = simulate(tm, params, x0t, t, Channels.from_samples(["T_s", "T_h"], t, T)).frame
    for c in ("hip_x", "hip_y", "ankle_x", "ankle_y", "bar_y"):
        assert np.abs(tor[c] - ang[c]).max() < 1e-5


# -- the handstand -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def press():
    target = hs.press_to_handstand(duration=3.0)
    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    return hs.simulate(hs.PDControl(target), t, target(0.0)[0])


def _kin(sim):
    phi = sim[list(hs.ANGLES)].to_numpy().T
    omega = sim[["d" + a for a in hs.ANGLES]].to_numpy().T
    alpha = sim[["dd" + a for a in hs.ANGLES]].to_numpy().T
    return phi, omega, alpha


def test_inverse_dynamics_returns_the_forward_torques(press):
    phi, omega, alpha = _kin(press)
    T_true = press[list(hs.TORQUES)].to_numpy().T
    ex = hs.solve_exact(phi, omega, press.F.to_numpy(), press.R.to_numpy(), press.x_p.to_numpy())
    assert np.abs(ex["T"] - T_true).max() < 1e-6
    assert np.abs(ex["alpha"] - alpha).max() < 1e-6
    ls = hs.solve_least_squares(phi, omega, press.F.to_numpy(), press.R.to_numpy(), press.x_p.to_numpy(), alpha)
    assert np.abs(ls["T"] - T_true).max() < 1e-6
    assert np.abs(ls["residual"]).max() < 1e-6
    # the torques are not trivially small: the test could fail
    assert np.abs(T_true).max() > 50


def test_force_plate_is_the_mass_centre_acceleration():
    target = hs.press_to_handstand()
    dt = 0.002
    t = np.arange(0.5, 1.5 + 1e-9, dt)
    phi0, w0 = target(0.5)
    sim = hs.simulate(hs.PDControl(target), t, phi0, w0 + 0.0)
    P = hs.HandstandParameters()
    ax = np.gradient(np.gradient(sim.com_x.to_numpy(), dt), dt)
    az = np.gradient(np.gradient(sim.com_z.to_numpy(), dt), dt)
    inner = slice(5, -5)
    assert np.abs(sim.F.to_numpy() - P.mass * ax)[inner].max() < 0.5
    assert np.abs(sim.R.to_numpy() - P.mass * (P.g + az))[inner].max() < 0.5
    assert np.abs(sim.F).max() > 5           # the movement does load the plate sideways


def test_still_handstand_needs_the_static_torques():
    phi0 = np.radians([80.0, 95.0, 110.0])
    T_static = hs.static_torques(phi0)
    # by hand: the hip carries the legs' weight moment only
    P = hs.HandstandParameters()
    assert T_static[2] == pytest.approx(P.m_c * P.g * P.c1 * np.cos(phi0[2]))
    sim = hs.simulate(lambda t, phi, omega: T_static, np.linspace(0.0, 0.5, 11), phi0)
    assert np.abs(sim[list(hs.ANGLES)].to_numpy() - phi0).max() < 1e-8
    assert np.abs(sim.F).max() < 1e-6
    assert sim.R.to_numpy() == pytest.approx(P.mass * P.g)


def test_exact_system_is_singular_at_the_handstand():
    right = np.full((3, 1), np.pi / 2)
    zero = np.zeros((3, 1))
    A, _ = hs.coefficients(right, zero, [0.0], [600.0], [0.0])
    assert np.linalg.cond(A[0]) > 1e12
    ls = hs.solve_least_squares(right, zero, [0.0], [600.0], [0.0], zero)
    assert ls["cond"][0] < 1e3
    away = np.radians([[70.0], [100.0], [120.0]])
    A, _ = hs.coefficients(away, zero, [0.0], [600.0], [0.0])
    assert np.linalg.cond(A[0]) < 1e3


def test_extra_equations_tame_the_noise_near_vertical():
    target = hs.press_to_handstand()
    t = np.arange(0.0, 3.2 + 1e-9, 0.01)
    sim = hs.simulate(hs.PDControl(target), t, target(0.0)[0])
    meas = hs.measure(sim, np.random.default_rng(2))
    T_true = sim[list(hs.TORQUES)].to_numpy().T
    ex = hs.solve_exact(meas["phi"], meas["omega"], meas["F"], meas["R"], meas["x_p"])
    ls = hs.solve_least_squares(meas["phi"], meas["omega"], meas["F"], meas["R"], meas["x_p"], meas["e"])
    late = (t > 2.0) & (t < 3.0)         # within a few degrees of vertical, away from the spline's end
    rms = lambda r: np.sqrt(np.mean((r["T"][:, late] - T_true[:, late]) ** 2))
    assert rms(ls) < rms(ex) / 5
    assert rms(ls) < 5.0                 # N m
