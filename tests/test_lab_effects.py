"""The virtual lab's effects (gymbar.lab.effects): two effects together act as each does alone.

A two-effect session is only a test of the diagnosis if each hidden effect is there at the size it
was calibrated to alone.  These tests build every pair of the vocabulary and compare each effect's
part of the pair's truth model with the same effect built alone: its prescribed joint profile, the
shoulder's tension law, the bar's law and the body's segments.
"""
import itertools

import numpy as np
import pytest

from gymbar.core.parameters import example_model
from gymbar.lab.effects import VOCABULARY, build_truth
from gymbar.lab.sweep import _buildable_effect

MODEL = example_model()
WEIGHT = MODEL["subject"]["mass"] * MODEL["gravity"]
T_BOTTOM = 1.1                                    # s
TIMES = np.linspace(0.2, 2.4, 23)                 # s, around the bottom of the swing
STRETCH = np.linspace(-0.02, 0.06, 9)             # m, shoulder elongations of a swing


def _effect(name, k):
    """A buildable effect of family ``name`` at its family's own drawn magnitude, the ``k``-th of
    a fixed case seed (the sweep's own draw, :func:`gymbar.lab.sweep._buildable_effect`)."""
    return _buildable_effect(name, 2026, k)


def _rest_shift(truth_alone, t, d=1e-3):
    """The rest point's shift u(t) (m) and its rate u'(t) (m/s) of an active shoulder built alone on
    the linear shoulder (stiffness k, damping b): its energy k (e - u)^2 / 2 gives
    u = -(V(d) - V(-d)) / (2 k d); its tension at e = u, e' = 0 is -b u'."""
    m = truth_alone.model
    k, b = m.shoulder_stiffness, m.shoulder_damping
    u = -(m.shoulder_energy(d, t) - m.shoulder_energy(-d, t)) / (2.0 * k * d)
    ud = -m.tension(u, 0.0, t) / b if b > 0 else 0.0
    return u, ud


@pytest.mark.parametrize("pair", list(itertools.combinations(VOCABULARY, 2)), ids="+".join)
@pytest.mark.parametrize("order", ["as listed", "reversed"])
def test_each_effect_of_a_pair_acts_as_it_does_alone(pair, order):
    effects = [_effect(name, k) for k, name in enumerate(pair)]
    if order == "reversed":
        effects = effects[::-1]
    both = build_truth(MODEL, effects, T_BOTTOM, WEIGHT)
    alone = {e.name: build_truth(MODEL, [e], T_BOTTOM, WEIGHT) for e in effects}
    base = build_truth(MODEL, [], T_BOTTOM, WEIGHT)

    # prescribed joint profiles (the spine's bend): the pair's are each effect's own
    for name, truth in alone.items():
        for joint, profile in truth.prescribed.items():
            got = np.array([both.prescribed[joint](t) for t in TIMES])
            want = np.array([profile(t) for t in TIMES])
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=f"{name}: {joint}")

    # the body: the torso's split if a spine effect is in the pair, else the base body
    body = alone["two_segment_torso"].model.body if "two_segment_torso" in alone else base.model.body
    assert both.model.body == body

    # the bar: damped only if bar damping is in the pair, and as it is alone
    bar = alone["bar_damping"].model.bar if "bar_damping" in alone else base.model.bar
    assert both.model.bar == bar

    # the shoulder: the stiffening law, its rest point moved by the active shoulder's u(t)
    law = alone["nonlinear_shoulder"].model if "nonlinear_shoulder" in alone else base.model
    for t in TIMES:
        u, ud = _rest_shift(alone["active_shoulder"], t) if "active_shoulder" in alone else (0.0, 0.0)
        got = [both.model.tension(e + u, 0.1 + ud, t) for e in STRETCH]
        want = [law.tension(e, 0.1, t) for e in STRETCH]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9, err_msg=f"tension at t = {t:.2f} s")
        got = [both.model.shoulder_energy(e + u, t) for e in STRETCH]
        want = [law.shoulder_energy(e, t) for e in STRETCH]
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12, err_msg=f"energy at t = {t:.2f} s")


def test_an_active_shoulder_moves_the_rest_point_by_its_own_magnitude():
    """The rest point's largest shift equals the drawn magnitude (the laws' profiles peak at 1)
    whatever effect comes after it."""
    active = _effect("active_shoulder", 0)
    fine = np.linspace(0.0, 2.6, 2601)
    for partner in ("bar_damping", "nonlinear_shoulder", "two_segment_torso"):
        truth = build_truth(MODEL, [active, _effect(partner, 1)], T_BOTTOM, WEIGHT)
        alone = build_truth(MODEL, [active], T_BOTTOM, WEIGHT)
        peak_alone = max(abs(_rest_shift(alone, t)[0]) for t in fine)
        assert 0.5 * active.magnitude <= peak_alone <= 1.5 * active.magnitude
        if partner != "nonlinear_shoulder":
            peak = max(abs(_rest_shift(truth, t)[0]) for t in fine)
            assert peak == pytest.approx(peak_alone, rel=1e-9), partner


@pytest.mark.parametrize("partner", [n for n in VOCABULARY if n != "bar_damping"])
def test_the_bars_dry_friction_in_a_pair_is_the_bar_it_is_alone(partner):
    """The ``fittings`` law (drawn only in the splits made after it) with each other effect: the
    bar of the pair is the bar alone, its friction a value that compares equal."""
    from gymbar.lab.effects import Effect

    dry = Effect("bar_damping", "fittings", 30.0, {"v0": 0.04})
    other = _effect(partner, 1)
    both = build_truth(MODEL, [dry, other], T_BOTTOM, WEIGHT)
    alone = build_truth(MODEL, [dry], T_BOTTOM, WEIGHT)
    assert both.model.bar == alone.model.bar and both.model.bar.extra is not None
    assert build_truth(MODEL, [other], T_BOTTOM, WEIGHT).model.bar.extra is None
