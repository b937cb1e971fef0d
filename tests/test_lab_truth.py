"""The lab's independent truth simulator (:mod:`gymbar.lab.truth`).

1. Cross-check: with the physics both formulations share, it reproduces the project's SymPy/Kane
   model (:mod:`gymbar.core.model`, compiled integrator) swing for swing, option by option.
2. Its richer features, from independent facts: energy conservation, statics, a straight
   two-segment limb is the one-segment limb, the chord of an off-line spine, mirror symmetry,
   the energy balance of prescribed joints.
3. Friction only dissipates, and exactly the power -tau_f theta_a'; so does the bar's damping, with
   the lab's dry friction of the bar's fittings (its ``bar_power``).
"""
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import simpson

from gymbar.lab import truth as lt
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import example_model, model_parameters, split_torso
from gymbar.core.simulate import initial_state, simulate
from gymbar.core.channels import Channels

MODEL = example_model()
SEG = MODEL["segments"]
G = MODEL["gravity"]
GYMNAST_MASS = sum(s["mass"] for s in SEG.values())
MARKERS = ["bar_x", "bar_y", "shoulder_x", "shoulder_y", "hip_x", "hip_y", "ankle_x", "ankle_y"]
T_SWING = np.linspace(0.0, 2.6, 521)
START = {"theta_a": np.pi - 0.2, "u_theta_a": -0.3, "y_b": -0.045, "e": -0.004}


class ChannelFunctions:
    """The project's piecewise-polynomial channels as the truth's callables t -> (v, v', v'')
    (exactly the same derivatives; evaluated once per time for all channels)."""

    def __init__(self, ch: Channels):
        self.ch, self.t, self.v = ch, None, None

    def values(self, t):
        if t != self.t:
            self.t, self.v = t, [self.ch(t, nu) for nu in range(3)]
        return self.v

    def __getitem__(self, name):
        j = self.ch.names.index(name)
        return lambda t: tuple(float(v[j]) for v in self.values(t))


def phi_s(t):
    return -0.3 * np.exp(-((t - 1.0) / 0.2) ** 2)


def phi_h(t):
    return 0.4 * np.tanh((t - 1.1) / 0.1)


def truth_torso(params):
    return (lt.Segment("upper_torso", params["L_u"], params["m_u"], params["c_u"], params["I_u"]),
            lt.Segment("lower_torso", params["L_w"], params["m_w"], params["c_w"], params["I_w"]))


def exp_tension(k, b, kn, e0):
    return lambda e, ed, t: k * e + kn * e0 * (np.exp(e / e0) - 1 - e / e0) + b * ed


# options, extra params, extra channels (name -> function), how the truth gets the same physics
CASES = {
    "base": (ModelOptions(), {}, {}, lambda m, p, f: m),
    "viscous_bar": (ModelOptions(bar_damping="viscous"), {"bar_damping": 300.0}, {},
                    lambda m, p, f: replace(m, bar=replace(m.bar, damping=300.0))),
    "anisotropic_bar": (ModelOptions(bar_damping="anisotropic"), {"bar_damping": 300.0, "bar_damping_y": 120.0}, {},
                        lambda m, p, f: replace(m, bar=replace(m.bar, damping=300.0, damping_y=120.0))),
    # the mixed law against the truth's own quadratic drag (-c2 |v| v, written apart in lab.truth)
    "mixed_bar": (ModelOptions(bar_damping="mixed"), {"bar_damping": 300.0, "bar_damping_y": 120.0, "bar_damping_q": 900.0},
                  {}, lambda m, p, f: replace(m, bar=replace(m.bar, damping=300.0, damping_y=120.0,
                                                             damping_quadratic=900.0))),
    "two_segment_torso": (ModelOptions(two_segment_torso=True), split_torso(SEG["torso"]),
                          {"phi_p": lambda t: 0.25 * np.sin(3.0 * t)},
                          lambda m, p, f: replace(m, body=replace(m.body, torso=truth_torso(p)))),
    "active_shoulder": (ModelOptions(active_shoulder=True), {}, {"u_s": lambda t: 0.01 * np.sin(4.0 * t)},
                        lambda m, p, f: lt.active_shoulder(m, f["u_s"])),
    "exponential_shoulder": (ModelOptions(nonlinear_shoulder="exponential"),
                             {"shoulder_kn": 2e4, "shoulder_e0": 0.02}, {},
                             lambda m, p, f: replace(m, shoulder_tension=exp_tension(p["k_s"], p["b_s"], 2e4, 0.02))),
}


@pytest.mark.parametrize("case", list(CASES))
def test_reproduces_the_projects_model(case):
    options, extra, extra_ch, adapt = CASES[case]
    params = model_parameters(MODEL, **extra)
    names = ["phi_s"] + (["phi_p"] if options.two_segment_torso else []) + ["phi_h"] + list(extra_ch)
    funcs = {"phi_s": phi_s, "phi_h": phi_h, **extra_ch}
    ch = Channels.from_functions(names, [funcs[n] for n in names], -0.1, 2.7, rate=1000.0)
    x0 = initial_state(options, **START)
    ref = simulate(options, params, x0, T_SWING, ch, rtol=1e-10, atol=1e-11).frame
    fns = ChannelFunctions(ch)
    truth = adapt(lt.base_model(MODEL), params, fns)
    joints = [n for n in names if n.startswith("phi")]
    got = lt.simulate(truth, {n: fns[n] for n in joints}, START, T_SWING).frame
    # a real swing: from near handstand through the bottom, about 4 body weights on the bar
    assert got["theta_a"].iloc[0] > 2.9 and got["theta_a"].min() < -2.0
    assert got["contact_force"].max() > 3.5 * GYMNAST_MASS * G
    marker_error = np.max(np.abs(got[MARKERS].to_numpy() - ref[MARKERS].to_numpy()))
    print(f"{case}: max marker difference {marker_error:.2e} m")
    assert marker_error <= 1e-6
    np.testing.assert_allclose(got["theta_a"], ref["theta_a"], atol=1e-7)
    np.testing.assert_allclose(got["e"], ref["e"], atol=1e-8)
    scale = ref["contact_force"].abs().max()
    np.testing.assert_allclose(got["contact_force"], ref["contact_force"], atol=1e-6 * scale)
    np.testing.assert_allclose(got["shoulder_tension"], ref["shoulder_tension"], atol=1e-6 * scale)
    np.testing.assert_allclose(got["friction_torque"], ref["friction_torque"], atol=1e-6 * scale * 0.0016)
    np.testing.assert_allclose(got["energy"], ref["energy"], atol=1e-7 * ref["energy"].abs().max())


# -- richer physics -----------------------------------------------------------------------------

def conservative(model=None, **body_changes):
    """The example gymnast with nothing dissipating: no friction, no shoulder damping."""
    m = replace(model or lt.base_model(MODEL), mu=0.0, shoulder_damping=0.0)
    return replace(m, body=replace(m.body, **body_changes)) if body_changes else m


def body_parts():
    b = lt.base_body(MODEL)
    return b.arms[0], b.torso[0], b.legs[0]


def split_arms():
    return lt.split_segment(body_parts()[0], ("forearm", "upper_arm"), 0.5, 0.5, 0.55)


def split_torso_offline(offset):
    """Torso with the spine joint ``offset`` m off the shoulder-hip line (lateral vector n)."""
    upper, lower = lt.split_segment(body_parts()[1], ("upper_torso", "lower_torso"), 0.5, 0.6, 0.5)
    return replace(upper, distal_lateral=offset), replace(lower, distal_lateral=-offset)


def split_legs():
    return lt.split_segment(body_parts()[2], ("thigh", "shank"), 0.5, 0.6, 0.5)


def relative_drift(frame):
    E = frame["energy"].to_numpy()
    return np.max(np.abs(E - E[0])) / np.max(np.abs(E))


HELD = {"phi_s": 0.2, "phi_h": -0.3}
T_CONS = np.linspace(0.0, 2.2, 221)


@pytest.mark.parametrize("case", ["elbow", "offline_spine", "knee"])
def test_energy_is_conserved_with_passive_joints(case):
    if case == "elbow":
        model = conservative(arms=split_arms(), joints={"phi_e": lt.Joint.passive(2000.0, rest=0.05)})
        x0 = {"theta_a": np.pi - 0.3, "phi_e": 0.02, "u_phi_e": 0.5}
    elif case == "offline_spine":
        model = conservative(torso=split_torso_offline(0.03), joints={"phi_p": lt.Joint.passive(800.0, rest=-0.1)})
        x0 = {"theta_a": np.pi - 0.3, "phi_p": 0.1}
    else:
        model = conservative(legs=split_legs(), joints={"phi_k": lt.Joint.passive(600.0, rest=0.1)})
        x0 = {"theta_a": np.pi - 0.3, "phi_k": -0.05}
    f = lt.simulate(model, HELD, x0, T_CONS).frame
    joint = next(iter(model.body.joints))
    assert f["theta_a"].min() < 0.0                 # it swung through the bottom
    assert np.ptp(f[joint]) > 0.02                  # and the passive joint moved
    assert relative_drift(f) < 1e-7
    # Newton-Euler on the distal part gives back the passive joint's law torque
    law = model.body.joints[joint]
    expected = np.array([law.torque(p, 0.0, 0.0) for p in f[joint]])
    np.testing.assert_allclose(f["torque_" + joint], expected, atol=1e-6 * np.max(np.abs(expected)))


def test_energy_is_conserved_with_a_nonlinear_shoulder_law():
    """A general shoulder law's energy comes from quadrature of its elastic part."""
    model = replace(conservative(), shoulder_tension=exp_tension(45000.0, 0.0, 3e4, 0.015))
    f = lt.simulate(model, HELD, {"theta_a": np.pi - 0.3}, T_CONS).frame
    assert f["e"].max() > 0.02
    assert relative_drift(f) < 1e-7


def test_prescribed_joints_do_the_work_that_changes_the_energy():
    """With moving prescribed joints and nothing dissipating, E(t) - E(0) = int sum tau_j phi_j' dt."""
    model = conservative(torso=split_torso_offline(0.03), legs=split_legs(),
                         joints={"phi_k": lt.Joint.passive(600.0)})
    prescribed = {"phi_s": lambda t: (0.3 * np.sin(3 * t), 0.9 * np.cos(3 * t), -2.7 * np.sin(3 * t)),
                  "phi_p": lambda t: (0.2 * np.sin(2 * t), 0.4 * np.cos(2 * t), -0.8 * np.sin(2 * t)),
                  "phi_h": lambda t: (-0.4 * np.sin(2.5 * t), -np.cos(2.5 * t), 2.5 * np.sin(2.5 * t))}
    t = np.linspace(0.0, 2.0, 2001)
    f = lt.simulate(model, prescribed, {"theta_a": np.pi - 0.3}, t).frame
    E = f["energy"].to_numpy()
    work = np.concatenate([[0.0], [simpson(f["joint_power"][:i + 1], x=t[:i + 1]) for i in range(200, 2001, 200)]])
    change = np.concatenate([[0.0], E[200::200] - E[0]])
    assert np.max(np.abs(change)) > 10.0            # the joints did real work
    np.testing.assert_allclose(change, work, atol=1e-6 * np.max(np.abs(E)))


@pytest.mark.parametrize("split", [False, True])
def test_hanging_still_sags_the_bar_and_stretches_the_shoulder_by_statics(split):
    model = lt.base_model(MODEL)
    if split:
        model = replace(model, body=replace(model.body, arms=split_arms(), torso=split_torso_offline(0.0),
                                            legs=split_legs()))
    k, m_bar, k_s = MODEL["bar"]["stiffness"], MODEL["bar"]["mass"], MODEL["shoulder"]["stiffness"]
    below = SEG["torso"]["mass"] + SEG["legs"]["mass"]
    x0 = {"y_b": -(GYMNAST_MASS + m_bar) * G / k, "e": below * G / k_s}
    held = {n: 0.0 for n in model.body.joint_names}
    f = lt.simulate(model, held, x0, np.linspace(0.0, 1.0, 11)).frame
    for name in ("x_b", "theta_a"):
        assert np.max(np.abs(f[name])) < 1e-12
    assert np.ptp(f["y_b"]) < 1e-12 and np.ptp(f["e"]) < 1e-12
    np.testing.assert_allclose(f["contact_force"], GYMNAST_MASS * G, rtol=1e-10)
    np.testing.assert_allclose(f["shoulder_tension"], below * G, rtol=1e-10)
    for name in model.coordinate_names:            # an equilibrium: no acceleration at all
        assert abs(f["ud_" + name].iloc[0]) < 1e-10


def test_a_straight_two_segment_limb_is_the_one_segment_limb():
    prescribed = {"phi_s": lambda t: (0.2 + 0.3 * np.sin(2 * t), 0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t)),
                  "phi_h": lambda t: (-0.2 + 0.5 * np.sin(3 * t), 1.5 * np.cos(3 * t), -4.5 * np.sin(3 * t))}
    one = lt.base_model(MODEL)
    one = replace(one, bar=replace(one.bar, damping=200.0))   # friction, shoulder and bar damping on
    t = np.linspace(0.0, 2.0, 201)
    ref = lt.simulate(one, prescribed, START, t).frame
    two = replace(one, body=replace(one.body, arms=split_arms(), torso=split_torso_offline(0.0), legs=split_legs()))
    got = lt.simulate(two, {**prescribed, "phi_e": 0.0, "phi_p": 0.0, "phi_k": 0.0}, START, t).frame
    assert ref["theta_a"].min() < 0.0
    np.testing.assert_allclose(got[MARKERS].to_numpy(), ref[MARKERS].to_numpy(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["contact_force"], ref["contact_force"], rtol=1e-9)


def test_the_chord_of_an_off_line_spine_grows_one_way_and_shrinks_the_other():
    offset = 0.06
    model = conservative(torso=split_torso_offline(offset))
    upper, lower = model.body.torso
    chords = {}
    for bend in (-0.4, 0.0, 0.4):
        f = lt.simulate(model, {"phi_s": 0.0, "phi_p": bend, "phi_h": 0.0}, {}, [0.0, 1e-3]).frame.iloc[0]
        chords[bend] = np.hypot(f["hip_x"] - f["shoulder_x"], f["hip_y"] - f["shoulder_y"])
        # geometry in the upper torso's frame (along, lateral): S -> P -> H
        c, s = np.cos(bend), np.sin(bend)
        expected = np.array([upper.length, offset]) + np.array([[c, -s], [s, c]]) @ np.array([lower.length, -offset])
        assert chords[bend] == pytest.approx(np.hypot(*expected), abs=1e-12)
        # the spine point lies off the line by the offset when straight
        spine = np.array([f["spine_x"] - f["shoulder_x"], f["spine_y"] - f["shoulder_y"]])
        assert np.hypot(*spine) == pytest.approx(np.hypot(upper.length, offset), abs=1e-12)
    assert chords[0.0] == pytest.approx(upper.length + lower.length, abs=1e-12)
    assert chords[0.4] > chords[0.0] + 0.005 and chords[-0.4] < chords[0.0] - 0.005


def mirrored(model):
    flip = lambda s: replace(s, com_lateral=-s.com_lateral, distal_lateral=-s.distal_lateral)
    b = model.body
    joints = {n: replace(j, rest=-j.rest) for n, j in b.joints.items()}
    return replace(model, body=replace(b, arms=tuple(map(flip, b.arms)), torso=tuple(map(flip, b.torso)),
                                       legs=tuple(map(flip, b.legs)), joints=joints))


def test_mirrored_start_and_technique_give_the_mirrored_swing():
    base = lt.base_model(MODEL)
    torso = tuple(replace(s, com_lateral=0.01) for s in split_torso_offline(0.03))
    model = replace(base, bar=replace(base.bar, damping=150.0, damping_y=80.0, damping_quadratic=20.0),
                    body=replace(base.body, torso=torso, joints={"phi_p": lt.Joint.passive(700.0, 5.0, 0.1)}))
    tech = {"phi_s": lambda t: (0.2 + 0.3 * np.sin(2 * t), 0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t)),
            "phi_h": lambda t: (-0.4 * np.sin(3 * t), -1.2 * np.cos(3 * t), 3.6 * np.sin(3 * t))}
    x0 = {"x_b": 0.003, "y_b": -0.04, "theta_a": np.pi - 0.25, "u_theta_a": -0.4, "phi_p": 0.05, "u_phi_p": 0.3,
          "e": 0.002, "u_x_b": 0.05}
    t = np.linspace(0.0, 2.0, 201)
    a = lt.simulate(model, tech, x0, t).frame
    flipped = {k: (-v if k in ("x_b", "u_x_b", "theta_a", "u_theta_a", "phi_p", "u_phi_p") else v) for k, v in x0.items()}
    neg = {n: (lambda f: lambda t: tuple(-v for v in f(t)))(f) for n, f in tech.items()}
    b = lt.simulate(mirrored(model), neg, flipped, t).frame
    assert a["theta_a"].min() < 0.0
    for name in ("bar", "shoulder", "spine", "hip", "ankle"):
        np.testing.assert_allclose(b[name + "_x"], -a[name + "_x"], atol=1e-9)
        np.testing.assert_allclose(b[name + "_y"], a[name + "_y"], atol=1e-9)
    np.testing.assert_allclose(b["contact_force"], a["contact_force"], rtol=1e-8)


# -- friction -----------------------------------------------------------------------------------

def friction_case(**changes):
    m = replace(lt.base_model(MODEL), shoulder_damping=0.0, **changes)
    t = np.linspace(0.0, 2.6, 2601)
    return lt.simulate(m, {"phi_s": 0.1, "phi_h": -0.2}, START, t).frame, t


def check_friction_balance(f, t):
    E = f["energy"].to_numpy()
    assert np.all(np.diff(E) <= 1e-9 * np.max(np.abs(E)))          # friction only dissipates
    lost = E[0] - E[-1]
    assert lost > 1.0
    dissipated = -simpson(f["friction_power"].to_numpy(), x=t)
    assert dissipated == pytest.approx(lost, rel=1e-6)
    return lost


def test_coulomb_friction_dissipates_exactly_its_power():
    f, t = friction_case()
    assert np.all(f["friction_power"] <= 1e-12)
    lost = check_friction_balance(f, t)
    # the contact-force loop is solved consistently: tau_f = -mu r N sign
    mu, r = MODEL["hand"]["friction_coefficient"], MODEL["bar"]["radius"]
    np.testing.assert_allclose(f["friction_torque"], -mu * r * f["contact_force"] * np.tanh(f["u_theta_a"] / 1e-3),
                               atol=1e-12)
    # the general-law path (fixed-point iteration) agrees with the closed-form quadratic
    coulomb = lambda N, w, t: -mu * r * N * np.tanh(w / 1e-3)
    g, _ = friction_case(friction=coulomb)
    np.testing.assert_allclose(g[MARKERS].to_numpy(), f[MARKERS].to_numpy(), atol=1e-9)
    assert lost > 5.0


def test_a_slipping_grip_law_dissipates_exactly_its_power():
    """A grip whose friction drops above a load (N0): solved consistently with N at every step."""
    mu, r, N0 = 0.15, MODEL["bar"]["radius"], 1500.0
    law = lambda N, w, t: -mu / (1.0 + (N / N0) ** 4) * r * N * np.tanh(w / 1e-3)
    f, t = friction_case(friction=law)
    check_friction_balance(f, t)
    np.testing.assert_allclose(f["friction_torque"], [law(N, w, 0.0) for N, w in zip(f["contact_force"], f["u_theta_a"])],
                               atol=1e-12)


def test_the_bars_dry_friction_takes_its_load_times_its_magnitude_and_dissipates_exactly_its_power():
    """The lab's ``fittings`` law (:mod:`gymbar.lab.effects`): at a bar spring's load of one body
    weight and a speed far above its smoothing speed it pulls ``magnitude * 0.3`` N against the
    motion, twice that at twice the load, none at rest; along a swing it only takes energy out, and
    the energy lost is what the hands' friction and the bar's power (``bar_power``) took."""
    from gymbar.lab.effects import V_REF, Effect, build_truth

    weight = GYMNAST_MASS * G
    k = MODEL["bar"]["stiffness"]
    eff = Effect("bar_damping", "fittings", 300.0, {"v0": 0.03})
    m = build_truth(MODEL, [eff], 1.0, weight).model
    sag = np.array([0.0, -weight / k])
    F = m.bar.force(sag, np.array([30.0, 0.0]), 0.0) + k * sag            # the spring's force taken out
    assert F[0] == pytest.approx(-300.0 * V_REF, rel=1e-6) and F[1] == 0.0
    F2 = m.bar.force(2 * sag, np.array([0.0, -30.0]), 0.0) + k * 2 * sag
    assert F2[1] == pytest.approx(2 * 300.0 * V_REF, rel=1e-6)
    assert np.all(m.bar.force(sag, np.zeros(2), 0.0) + k * sag == 0.0)
    f, t = friction_case(bar=m.bar)
    assert np.all(f["bar_power"] <= 0.0) and f["bar_power"].min() < -10.0     # W: it took energy out
    E = f["energy"].to_numpy()
    assert np.all(np.diff(E) <= 1e-9 * np.max(np.abs(E)))
    dissipated = -simpson((f["friction_power"] + f["bar_power"]).to_numpy(), x=t)
    assert dissipated == pytest.approx(E[0] - E[-1], rel=1e-6)
    assert -simpson(f["bar_power"].to_numpy(), x=t) > 5.0                    # J, the bar's share


def test_errors_are_clear():
    model = lt.base_model(MODEL)
    with pytest.raises(KeyError, match="phi_h"):
        lt.simulate(model, {"phi_s": 0.0}, START, [0.0, 0.1])
    with pytest.raises(KeyError, match="phi_p"):
        lt.simulate(model, {"phi_s": 0.0, "phi_h": 0.0, "phi_p": 0.0}, START, [0.0, 0.1])
    with pytest.raises(KeyError, match="phi_k"):
        lt.simulate(model, {"phi_s": 0.0, "phi_h": 0.0}, {"phi_k": 0.1}, [0.0, 0.1])
    # a friction law that makes the contact-force loop diverge
    wild = replace(model, friction=lambda N, w, t: -1e6 * N)
    with pytest.raises(lt.TruthSimulationError, match="friction"):
        lt.simulate(wild, {"phi_s": 0.0, "phi_h": 0.0}, START, [0.0, 0.1])
