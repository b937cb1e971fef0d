"""Inverse dynamics (gymbar.core.inverse) against the forward model and against statics by hand.

The forward simulations integrate the torque-driven (or muscle-driven) model; inverse dynamics of
their motion must return the torques that drove it, and the torque-free rows must hold to rounding.
A body hanging still is checked against the moments of its segments' weights, computed here by hand.
(The methods chapter's wrapper, angle drive -> torques, is tested in ``test_methods.py``.)
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from gymbar.analysis import swing_fit as sf
from gymbar.core import generators, inverse
from gymbar.core.channels import Channels
from gymbar.core.codegen import compiled_model
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import example_model, model_parameters
from gymbar.core.simulate import initial_state, simulate
from gymbar.lab import swing as ls

TORQUE = ModelOptions(drive="torque")
GIVEN = inverse.GIVEN


@pytest.fixture(scope="module")
def params():
    return model_parameters(example_model())          # hand friction (mu = 0.08) and shoulder damping on


def _motion(frame, m):
    q = frame[list(m.q_names)].to_numpy()
    u = frame[["u_" + n for n in m.q_names]].to_numpy()
    ud = frame[["ud_" + n for n in m.q_names]].to_numpy()
    return q, u, ud


def _swing(params, channels, t, **state):
    m = compiled_model(TORQUE)
    x0 = initial_state(m, **state)
    return m, simulate(m, params, x0, t, channels, rtol=1e-10, atol=1e-11).frame


def test_torque_free_rows_are_the_bar_arm_and_shoulder():
    assert inverse.torque_free_rows() == ("x_b", "y_b", "theta_a", "e")


@pytest.mark.parametrize("given", GIVEN)
def test_inverse_of_a_torque_driven_swing_returns_its_torques(params, given):
    """A downswing from near the handstand with smooth shoulder and hip torques (tens of N m)."""
    ch = Channels.from_functions(["T_s", "T_h"], [lambda t: 20 + 60 * np.sin(3 * t), lambda t: -40 * np.sin(4 * t + 0.5)],
                                 -0.1, 1.6)
    t = np.linspace(0.0, 1.5, 301)
    m, f = _swing(params, ch, t, theta_a=np.pi - 0.3, u_theta_a=-0.5, y_b=-0.045, e=-0.012,
                  phi_s=0.2, phi_h=-0.1)
    assert np.abs(f.theta_a.to_numpy() - np.pi).max() > 2.0          # it really swings through the bottom
    q, u, ud = _motion(f, m)
    if given == "joints":                                             # only the joint accelerations are used
        ud = ud.copy()
        ud[:, :4] = np.nan
    T, res = inverse.joint_torques(params, t, q, u, ud, given=given)
    T_true = ch(t)
    assert np.abs(T_true).max() > 50
    assert np.abs(T - T_true).max() < 1e-6
    # the torque-free rows hold to rounding: forces of thousands of N, residual ~1e-12 N
    assert res.shape == (len(t), 4)
    assert np.abs(res).max() < 1e-8


def test_swing_fit_start_returns_the_generator_torques_that_drove_the_swing():
    """The lab's muscle-driven nominal swing: the swing fit's inverse dynamics (joint accelerations
    given, the model's own bar and arm accelerations) gives back the generators' torques."""
    sm_ = sf.assemble_model(ls.gymnast(), torque_results=ls.generators())
    cm = sm_.cm
    x0 = initial_state(cm, **dict(zip(cm.state_names, ls.NOMINAL_STATE)))
    t = np.linspace(0.0, 1.4, 141)
    ch = generators.activation_channels(ls.NOMINAL.copy(), -0.1, 1.5)
    f = simulate(cm, sm_.params, x0, t, ch, rtol=1e-10, atol=1e-11).frame
    X = f[list(cm.state_names)].to_numpy()
    acc = f[["ud_" + q for q in cm.q_names]].to_numpy()
    kin = sf.Kinematics("sim", t, f[list(sf.MARKER_COLUMNS)].to_numpy(), X, acc, False, 0.0)
    T_id = sf.required_torques(sm_, kin)
    T = sf.generator_torques(sm_, X, ch(t))
    assert np.abs(T["T_s"]).max() > 50 and np.abs(T["T_h"]).max() > 50
    assert np.max(np.abs(T_id[:, 0] - T["T_s"])) < 1e-6
    assert np.max(np.abs(T_id[:, 1] - T["T_h"])) < 1e-6
    # every acceleration given: the same torques
    T_all, res = inverse.joint_torques(sm_.params, t, X[:, :6], X[:, 6:], acc)
    assert np.abs(T_all - T_id).max() < 1e-6
    assert np.abs(res).max() < 1e-8


@pytest.mark.parametrize("given", GIVEN)
def test_a_passive_swing_needs_no_torque(params, given):
    """Joints free (zero torque channels), flopping from a bent, moving start: no torque comes back."""
    t = np.linspace(0.0, 1.0, 201)
    m, f = _swing(params, Channels.constant(["T_s", "T_h"], [0.0, 0.0]), t, theta_a=2.6, u_theta_a=-1.0,
                  phi_s=0.5, phi_h=0.8, u_phi_s=2.0, u_phi_h=-3.0, y_b=-0.04)
    assert np.ptp(f.phi_h.to_numpy()) > 0.3                             # the joints do move
    q, u, ud = _motion(f, m)
    T, res = inverse.joint_torques(params, t, q, u, ud, given=given)
    assert np.abs(T).max() < 1e-6
    assert np.abs(res).max() < 1e-8


@pytest.mark.parametrize("given", GIVEN)
def test_hanging_still_the_joint_torques_balance_gravity(params, given):
    """A piked body hanging still (shoulder 0.6 rad, hip 0.9 rad) with its mass centre below the bar.
    By hand, with segment angles a_t = theta_a + phi_s, a_l = a_t + phi_h and horizontal lever arms
    from ``(sin a, -cos a)``: the hip holds the legs, T_h = m_l g c_l sin a_l; the shoulder holds
    torso and legs, T_s = g (m_t c_t sin a_t + m_l (L_t sin a_t + c_l sin a_l)).  The bar and the
    shoulder spring carry the weights, and the arm line leans so that the mass centre is under the bar."""
    P = params
    g, ms, phi_s, phi_h = P["g"], P["m_t"] + P["m_l"], 0.6, 0.9

    def stretch(th):                                  # shoulder spring: the weight below it along the arm line
        return ms * g * np.cos(th) / P["k_s"]

    def moment(th):                                   # sum of m x about the bar centre
        a_t, a_l = th + phi_s, th + phi_s + phi_h
        return (P["m_a"] * P["c_a"] * np.sin(th) + ms * (P["L_a"] + stretch(th)) * np.sin(th)
                + P["m_t"] * P["c_t"] * np.sin(a_t) + P["m_l"] * (P["L_t"] * np.sin(a_t) + P["c_l"] * np.sin(a_l)))

    th = brentq(moment, -1.5, 0.0, xtol=1e-15)
    a_t, a_l = th + phi_s, th + phi_s + phi_h
    T_h = P["m_l"] * g * P["c_l"] * np.sin(a_l)
    T_s = g * (P["m_t"] * P["c_t"] * np.sin(a_t) + P["m_l"] * (P["L_t"] * np.sin(a_t) + P["c_l"] * np.sin(a_l)))
    y_b = -(P["m_bar"] + P["m_a"] + ms) * g / P["k_bar"]
    q = np.array([0.0, y_b, th, stretch(th), phi_s, phi_h])
    T, res = inverse.joint_torques(params, None, q, np.zeros(6), np.zeros(6), given=given)
    assert T.shape == (1, 2) and abs(T_s) > 50 and abs(T_h) > 50
    assert T[0] == pytest.approx([T_s, T_h], abs=1e-9)
    assert np.abs(res).max() < 1e-9                   # the pose is in equilibrium: nothing else is missing


def test_bad_arguments_are_refused(params):
    with pytest.raises(ValueError):
        inverse.joint_torques(params, None, np.zeros(6), np.zeros(6), np.zeros(6), given="free")
    with pytest.raises(ValueError):
        inverse.joint_torques(params, None, np.zeros(4), np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError):
        inverse.joint_torques(params, None, np.zeros(4), np.zeros(4), np.zeros(4), ModelOptions(drive="angle"))
