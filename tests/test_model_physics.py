"""The model's physics, checked against independent facts (not against the code's own output).

- energy is conserved when nothing dissipates or drives;
- the static sag and contact force of a hanging gymnast follow from statics alone;
- every extension at zero magnitude is the base model; a straight two-segment torso is the
  one-segment torso; a body dropped with no bar spring falls at g;
- the compiled code agrees with an independent ``sympy.lambdify`` evaluation of the same equations;
- a mirrored swing is the mirror image of the swing (the model has no handedness).
"""
import numpy as np
import pytest
import sympy as sm

from gymbar.core.codegen import compiled_model
from gymbar.core.model import ModelOptions, build_model
from gymbar.core.parameters import example_model, model_parameters, parameter_vector, split_torso_offline
from gymbar.core.simulate import initial_state, simulate, simulate_arrays
from gymbar.core.channels import Channels

MODEL = example_model()
GYMNAST_MASS = sum(s["mass"] for s in MODEL["segments"].values())
G = MODEL["gravity"]


def conservative(**extra):
    """Parameters with hand friction and shoulder damping off."""
    return model_parameters(MODEL, mu=0.0, b_s=0.0, **extra)


def relative_energy_drift(swing):
    E = swing.frame["energy"].to_numpy()
    return np.max(np.abs(E - E[0])) / np.max(np.abs(E))


def held(names, values):
    return Channels.constant(names, values)


TIMES = np.linspace(0.0, 2.0, 401)


@pytest.mark.parametrize("options, channels, extra", [
    (ModelOptions(), {"phi_s": 0.3, "phi_h": -0.4}, {}),
    (ModelOptions(nonlinear_shoulder=True), {"phi_s": 0.3, "phi_h": -0.4}, {"shoulder_k3": 3e7}),
    (ModelOptions(nonlinear_shoulder="exponential"), {"phi_s": 0.3, "phi_h": -0.4},
     {"shoulder_kn": 2e4, "shoulder_e0": 0.02}),
    (ModelOptions(active_shoulder=True), {"phi_s": 0.3, "phi_h": -0.4, "u_s": 0.01}, {}),
    (ModelOptions(two_segment_torso=True), {"phi_s": 0.3, "phi_p": 0.2, "phi_h": -0.4}, {}),
    (ModelOptions(nonlinear_shoulder="poly"), {"phi_s": 0.3, "phi_h": -0.4}, {"shoulder_k2": 4e5, "shoulder_k3": 3e7}),
    (ModelOptions(two_segment_torso=True), {"phi_s": 0.3, "phi_p": 0.2, "phi_h": -0.4}, "offline"),
    (ModelOptions(drive="torque"), {"T_s": 0.0, "T_h": 0.0}, {}),
    (ModelOptions(drive="torque", two_segment_torso=True), {"T_s": 0.0, "T_p": 0.0, "T_h": 0.0}, {}),
], ids=lambda v: v.key if isinstance(v, ModelOptions) else None)
def test_energy_is_conserved_without_dissipation(options, channels, extra):
    if extra == "offline":          # a spine joint 2 cm off the shoulder-hip line
        extra = offline_split()
    m = compiled_model(options)
    x0 = initial_state(m, theta_a=2.6, u_theta_a=-1.0, e=0.01,
                       **({"phi_s": 0.3, "phi_h": -0.4} if options.drive == "torque" else {}))
    sw = simulate(m, conservative(**extra), x0, TIMES, held(list(channels), list(channels.values())),
                  rtol=1e-10, atol=1e-11)
    assert relative_energy_drift(sw) < 1e-6
    # and something did happen: the gymnast swung through the bottom
    assert sw.frame["theta_a"].min() < 0.5


def test_energy_is_lost_with_friction_and_damping():
    m = compiled_model(ModelOptions())
    sw = simulate(m, model_parameters(MODEL), initial_state(m, theta_a=2.6), TIMES,
                  held(["phi_s", "phi_h"], [0.0, 0.0]), rtol=1e-10, atol=1e-11)
    E = sw.frame["energy"].to_numpy()
    assert E[-1] < E[0] - 1.0                      # joules lost
    assert np.all(np.diff(E) < 1e-6 * abs(E[0]))   # and never gained


def hanging_equilibrium(options, params, channels):
    """Solve u' = 0 with u = 0 for the bar deflection and shoulder elongation, hanging straight."""
    from scipy.optimize import fsolve

    m = compiled_model(options)
    p = parameter_vector(m.param_names, params)
    ch = channels.select(m.channels)
    n = m.n

    def residual(z):
        x = np.zeros(2 * n)
        x[0], x[1], x[3] = z
        dx = np.empty(2 * n)
        m.module.rhs(0.0, x, ch.x, ch.c, p, dx, np.zeros(3 * len(m.channels) + 1))
        return [dx[n], dx[n + 1], dx[n + 3]]

    z = fsolve(residual, [0.0, -0.05, 0.01], xtol=1e-14)
    return m, z


def test_static_sag_and_contact_force_follow_from_statics():
    params = model_parameters(MODEL)
    ch = held(["phi_s", "phi_h"], [0.0, 0.0])
    m, (xb, yb, e) = hanging_equilibrium(ModelOptions(), params, ch)
    k, m_bar, k_s = MODEL["bar"]["stiffness"], MODEL["bar"]["mass"], MODEL["shoulder"]["stiffness"]
    below_shoulder = MODEL["segments"]["torso"]["mass"] + MODEL["segments"]["legs"]["mass"]
    assert xb == pytest.approx(0.0, abs=1e-12)
    assert yb == pytest.approx(-(GYMNAST_MASS + m_bar) * G / k, rel=1e-9)
    assert e == pytest.approx(below_shoulder * G / k_s, rel=1e-9)
    # it is an equilibrium: it stays there, and the hands carry exactly the gymnast's weight
    x0 = initial_state(m, x_b=xb, y_b=yb, e=e)
    sw = simulate(m, params, x0, np.linspace(0, 1, 11), ch, rtol=1e-10, atol=1e-12)
    assert np.ptp(sw.frame["y_b"]) < 1e-9
    assert sw.frame["contact_force"].to_numpy() == pytest.approx(GYMNAST_MASS * G, rel=1e-9)
    assert sw.frame["shoulder_tension"].to_numpy() == pytest.approx(below_shoulder * G, rel=1e-9)


def test_dropped_body_without_bar_spring_falls_at_g():
    m = compiled_model(ModelOptions())
    params = model_parameters(MODEL, k_bar=0.0)
    t = np.linspace(0, 0.5, 51)
    x0 = initial_state(m, theta_a=0.7)
    sw = simulate(m, params, x0, t, held(["phi_s", "phi_h"], [0.4, -0.3]), rtol=1e-10, atol=1e-12)
    f = sw.frame
    fall = -0.5 * G * t**2
    for marker in ("bar", "shoulder", "hip", "ankle"):
        assert f[f"{marker}_y"].to_numpy() - f[f"{marker}_y"].iloc[0] == pytest.approx(fall, abs=1e-9)
        assert f[f"{marker}_x"].to_numpy() == pytest.approx(f[f"{marker}_x"].iloc[0], abs=1e-9)
    assert np.max(np.abs(f["contact_force"])) < 1e-6
    assert np.max(np.abs(f["shoulder_tension"])) < 1e-6


def technique(t, sign=1.0):
    """A smooth, made-up joint-angle history (rad) to exercise the models."""
    return {
        "phi_s": sign * (0.2 + 0.3 * np.sin(2.0 * t)),
        "phi_h": sign * (-0.2 + 0.5 * np.sin(3.0 * t + 0.5)),
    }


def swing_markers(options, params, channels, x0, t, tol=1e-11):
    m = compiled_model(options)
    sw = simulate(m, params, initial_state(m, **x0), t, channels, rtol=tol, atol=tol)
    return sw.frame


SWING_T = np.linspace(0.0, 1.5, 301)
MARKER_COLS = ["bar_x", "bar_y", "shoulder_x", "shoulder_y", "hip_x", "hip_y", "ankle_x", "ankle_y"]


def offline_split(offset=-0.02):
    split = split_torso_offline(MODEL["segments"]["torso"], offset, mass_fraction=0.6)
    split.pop("rest")
    return split


def test_offline_spine_at_rest_is_the_one_segment_torso():
    """The spine joint off the shoulder-hip line, held at its rest angle: the same rigid torso
    (mass, mass centre and inertia conserved by the split), so the same swing."""
    split = split_torso_offline(MODEL["segments"]["torso"], -0.02, mass_fraction=0.6)
    rest = split.pop("rest")
    x0 = {"theta_a": 2.8, "u_theta_a": -0.5}
    base = swing_markers(ModelOptions(), model_parameters(MODEL), angle_channels(), x0, SWING_T)
    names = ["phi_s", "phi_p", "phi_h"]
    funcs = [lambda t: technique(t)["phi_s"], lambda t: rest + 0.0 * t, lambda t: technique(t)["phi_h"] - rest]
    ext = swing_markers(ModelOptions(two_segment_torso=True), model_parameters(MODEL, **split),
                        Channels.from_functions(names, funcs, -0.1, 1.7), x0, SWING_T)
    assert abs(rest) > 0.05
    np.testing.assert_allclose(ext[MARKER_COLS].to_numpy(), base[MARKER_COLS].to_numpy(), atol=1e-8)


def angle_channels(extra_names=(), extra_funcs=()):
    names = ["phi_s", "phi_h", *extra_names]
    funcs = [lambda t: technique(t)["phi_s"], lambda t: technique(t)["phi_h"], *extra_funcs]
    return Channels.from_functions(names, funcs, -0.1, 1.7)


@pytest.mark.parametrize("options, extra, extra_channels", [
    (ModelOptions(bar_damping=True), {"bar_damping": 0.0}, {}),
    (ModelOptions(bar_damping="anisotropic"), {"bar_damping": 0.0, "bar_damping_y": 0.0}, {}),
    (ModelOptions(bar_damping="mixed"), {"bar_damping": 0.0, "bar_damping_y": 0.0, "bar_damping_q": 0.0}, {}),
    (ModelOptions(bar_damping="dry"), {"bar_damping": 0.0, "bar_damping_y": 0.0, "bar_damping_q": 0.0,
                                       "bar_damping_dry": 0.0}, {}),
    (ModelOptions(nonlinear_shoulder=True), {"shoulder_k3": 0.0}, {}),
    (ModelOptions(nonlinear_shoulder="exponential"), {"shoulder_kn": 0.0}, {}),
    (ModelOptions(nonlinear_shoulder="poly"), {"shoulder_k2": 0.0, "shoulder_k3": 0.0}, {}),
    (ModelOptions(active_shoulder=True), {}, {"u_s": lambda t: 0.0 * t}),
    (ModelOptions(two_segment_torso=True), {}, {"phi_p": lambda t: 0.0 * t}),
], ids=lambda v: v.key if isinstance(v, ModelOptions) else None)
def test_extension_at_zero_magnitude_is_the_base_model(options, extra, extra_channels):
    params = model_parameters(MODEL, **extra)  # friction and shoulder damping on
    x0 = {"theta_a": 2.8, "u_theta_a": -0.5}
    base = swing_markers(ModelOptions(), params, angle_channels(), x0, SWING_T)
    ext = swing_markers(options, params, angle_channels(list(extra_channels), list(extra_channels.values())),
                        x0, SWING_T)
    assert base["bar_y"].min() < -0.1   # a real swing, loading the bar
    np.testing.assert_allclose(ext[MARKER_COLS].to_numpy(), base[MARKER_COLS].to_numpy(), atol=1e-8)


def test_extensions_change_the_swing_when_switched_on():
    """The converse: non-zero magnitude must move the markers (the options are not inert)."""
    x0 = {"theta_a": 2.8, "u_theta_a": -0.5}
    base = swing_markers(ModelOptions(), model_parameters(MODEL), angle_channels(), x0, SWING_T)
    cases = [
        (ModelOptions(bar_damping=True), model_parameters(MODEL, bar_damping=300.0), angle_channels()),
        (ModelOptions(nonlinear_shoulder=True), model_parameters(MODEL, shoulder_k3=5e7), angle_channels()),
        (ModelOptions(active_shoulder=True), model_parameters(MODEL),
         angle_channels(["u_s"], [lambda t: 0.02 * np.sin(4 * t)])),
        (ModelOptions(two_segment_torso=True), model_parameters(MODEL),
         angle_channels(["phi_p"], [lambda t: 0.3 * np.sin(3 * t)])),
    ]
    for options, params, ch in cases:
        ext = swing_markers(options, params, ch, x0, SWING_T, tol=1e-9)
        diff = np.max(np.abs(ext[MARKER_COLS].to_numpy() - base[MARKER_COLS].to_numpy()))
        assert diff > 5e-3, options.key


def test_angle_drive_reproduces_the_torque_drive_and_a_straight_spine_the_one_segment_torso():
    """Drive a torque-driven swing, then prescribe its joint angles to the angle-driven models:
    the one-segment model and the two-segment model with the spine held straight must both
    reproduce the torque-driven markers (two drives, one mechanics)."""
    params = model_parameters(MODEL)
    t = np.linspace(0.0, 1.5, 1501)
    torques = Channels.from_functions(["T_s", "T_h"], [lambda t: 40 * np.sin(3 * t), lambda t: -30 * np.cos(2 * t)],
                                      -0.1, 1.7)
    x0 = {"theta_a": 2.8, "phi_s": 0.2, "phi_h": -0.1}
    ref = swing_markers(ModelOptions(drive="torque"), params, torques, x0, t)
    start = {"theta_a": 2.8, "u_theta_a": ref["u_theta_a"].iloc[0]}
    for options, names, cols in [
        (ModelOptions(), ["phi_s", "phi_h"], [ref["phi_s"], ref["phi_h"]]),
        (ModelOptions(two_segment_torso=True), ["phi_s", "phi_p", "phi_h"], [ref["phi_s"], 0 * t, ref["phi_h"]]),
    ]:
        got = swing_markers(options, params, Channels.from_samples(names, t, np.column_stack(cols)), start, t)
        np.testing.assert_allclose(got[MARKER_COLS].to_numpy(), ref[MARKER_COLS].to_numpy(), atol=1e-6)


def test_compiled_code_matches_an_independent_lambdify_of_the_equations():
    options = ModelOptions(bar_damping=True, nonlinear_shoulder=True, active_shoulder=True,
                           two_segment_torso=True)
    sym = build_model(options)
    m = compiled_model(options)
    params = model_parameters(MODEL, bar_damping=150.0, shoulder_k3=2e7)
    p = parameter_vector(m.param_names, params)
    inputs = [s for ch in sym.channels for s in sym.inputs[ch]]
    args = sym.q + sym.u + inputs + sym.params + [sym.tau_f]
    M_f = sm.lambdify(args, sym.mass_matrix)
    f_f = sm.lambdify(args, sym.forcing)
    rng = np.random.default_rng(7)
    nch = len(sym.channels)
    for _ in range(5):
        x = rng.normal(size=2 * m.n) * 0.3
        vals = rng.normal(size=3 * nch)
        s = np.concatenate([vals[0::3], vals[1::3], vals[2::3]])  # value, d1, d2 blocks
        ordered = [v for j in range(nch) for v in vals[3 * j:3 * j + 3]]
        ud = np.empty(m.n)
        N, tau = m.module.accelerations(x, s, p, ud)
        a = list(x) + ordered + list(p) + [tau]
        expected = np.linalg.solve(np.array(M_f(*a), float), np.array(f_f(*a), float).ravel())
        np.testing.assert_allclose(ud, expected, rtol=1e-9, atol=1e-9)
        # the friction torque is -mu r N sign(w), and N is the magnitude of the hand load on the bar
        w = x[m.n + 2]
        assert tau == pytest.approx(-params["mu"] * params["r_bar"] * N * np.tanh(w / params["friction_eps"]))
        Fx = params["m_bar"] * ud[0] + params["k_bar"] * x[0] + params["bar_damping"] * x[m.n]
        Fy = params["m_bar"] * ud[1] + params["k_bar"] * x[1] + params["bar_damping"] * x[m.n + 1] \
            + params["m_bar"] * params["g"]
        assert N == pytest.approx(np.hypot(Fx, Fy), rel=1e-9)


def test_mirrored_swing_is_the_mirror_image():
    params = model_parameters(MODEL)
    t = SWING_T
    names = ["phi_s", "phi_h"]
    right = Channels.from_functions(names, [lambda t: technique(t)["phi_s"], lambda t: technique(t)["phi_h"]],
                                    -0.1, 1.7)
    left = Channels.from_functions(names, [lambda t: technique(t, -1)["phi_s"], lambda t: technique(t, -1)["phi_h"]],
                                   -0.1, 1.7)
    a = swing_markers(ModelOptions(), params, right, {"theta_a": 2.8, "u_theta_a": -0.5}, t)
    b = swing_markers(ModelOptions(), params, left, {"theta_a": -2.8, "u_theta_a": 0.5}, t)
    for marker in ("bar", "shoulder", "hip", "ankle"):
        np.testing.assert_allclose(b[f"{marker}_x"], -a[f"{marker}_x"], atol=1e-8)
        np.testing.assert_allclose(b[f"{marker}_y"], a[f"{marker}_y"], atol=1e-8)


def test_frozen_steps_reproduce_the_adaptive_run_and_are_smooth_in_the_parameters():
    """The fit's integrator mode (gymbar.core.simulate.simulate_arrays, ``steps``): taking the steps an
    adaptive run took gives that run's states exactly; and with the steps frozen, the states are a
    smooth function of a parameter (a forward difference converges at first order: halving its step
    halves its error against the central difference)."""
    m = compiled_model(ModelOptions())
    params = model_parameters(MODEL)
    p = parameter_vector(m.param_names, params)
    ch = angle_channels().select(m.channels)
    x0 = initial_state(m, theta_a=2.8, u_theta_a=-0.5)
    t = SWING_T
    X, Y, status, steps = simulate_arrays(m, p, x0, t, ch, 1e-7, 1e-9, 20_000, dense=True, record=True)
    assert status == 0 and 20 < len(steps) < 2000 and abs(steps.sum() - (t[-1] - t[0])) < 1e-12
    X2, _, status2 = simulate_arrays(m, p, x0, t, ch, 1e-7, 1e-9, 20_000, dense=True, steps=steps)
    assert status2 == 0 and np.array_equal(X, X2)
    # a parameter moved: the adaptive run changes its steps, the frozen run only its states
    j = list(m.param_names).index("k_bar")   # the bar stiffness (N/m)

    def markers(dp, frozen):
        q = p.copy()
        q[j] *= 1.0 + dp
        return simulate_arrays(m, q, x0, t, ch, 1e-7, 1e-9, 20_000, dense=True,
                               steps=steps if frozen else None)[1][:, :8]

    base = markers(0.0, True)
    central = (markers(1e-4, True) - markers(-1e-4, True)) / 2e-4
    errs = [np.max(np.abs((markers(h, True) - base) / h - central)) for h in (4e-5, 2e-5, 1e-5)]
    assert np.max(np.abs(central)) > 1e-3                 # the parameter moves the markers
    assert 1.6 < errs[0] / errs[1] < 2.4 and 1.6 < errs[1] / errs[2] < 2.4, errs
