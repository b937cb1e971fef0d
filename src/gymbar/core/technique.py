"""A swing technique: how the gymnast moves the shoulders and hips through a giant-like swing.

A dismount-preparation swing on the bar starts near handstand, goes down through the bottom
(3.5-5 body weights of bar force) and up the front.  The technique is a start (arm angle and rate at
release) and joint-angle actions keyed to the bottom of the swing: the shoulders close before the
bottom and open after it, the hips arch before it and pike after it.  The virtual lab draws its
trials' techniques from this family, and the book's chapters use it to simulate a swing.

Units: SI (m, s, rad); angles as in :mod:`gymbar.core.model`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gymbar.core.channels import Channels
from gymbar.core.model import ModelOptions
from gymbar.core.simulate import initial_state, simulate

__all__ = ["SIM_SPAN", "START_BELOW", "SPREAD_BELOW", "Technique", "bump", "step", "joint_angles", "bottom_time", "hanging_start"]

SIM_SPAN = 2.6          # s simulated from the release near handstand
START_BELOW = (0.08, 0.3)   # rad below the handstand: the range the virtual lab draws each release from
#: rad below the handstand: releases of trials of different amplitude, from near the handstand down
#: to 13 degrees below the horizontal (the lab's what-if and its split ``calibration5``)
SPREAD_BELOW = (0.08, 1.8)


@dataclass
class Technique:
    """One trial's technique: start near handstand and joint-angle actions around the bottom."""

    theta0: float        # rad, arm angle at release (pi = handstand)
    omega0: float        # rad/s, arm angular velocity at release
    shoulder: float      # rad, shoulder action amplitude
    hip: float           # rad, hip action amplitude
    timing: float        # s, shift of the actions relative to the bottom of the swing

    @classmethod
    def draw(cls, rng, below: tuple = START_BELOW) -> "Technique":
        """A technique drawn from the family: the release ``below`` (rad, a range) under the handstand,
        the rest as the virtual lab draws it (the same draws from ``rng`` whatever ``below``)."""
        return cls(theta0=float(np.pi - rng.uniform(*below)), omega0=float(-rng.uniform(0.0, 0.6)),
                   shoulder=float(rng.uniform(0.1, 0.45)), hip=float(rng.uniform(0.2, 0.6)),
                   timing=float(rng.uniform(-0.06, 0.06)))


def bump(t, centre, width):
    return np.exp(-(((t - centre) / width) ** 2))


def step(t, centre, width):
    return 0.5 * (1.0 + np.tanh((t - centre) / width))


def joint_angles(tech: Technique, t_bottom: float):
    """Shoulder and hip angle histories (rad) as functions of time, keyed to the bottom time (s)."""
    tb = t_bottom + tech.timing
    a_s, a_h = tech.shoulder, tech.hip

    def phi_s(t):
        return -a_s * bump(t, tb, 0.2) + 0.8 * a_s * step(t, tb + 0.15, 0.08)

    def phi_h(t):
        return -0.5 * a_h * bump(t, tb - 0.15, 0.15) + a_h * step(t, tb + 0.1, 0.06)

    return phi_s, phi_h


def bottom_time(params, tech: Technique) -> float:
    """Time (s) the straight-body swing passes the bottom (theta_a = 0), from a quick simulation."""
    options = ModelOptions()
    t = np.linspace(0.0, SIM_SPAN, 521)
    ch = Channels.constant(["phi_s", "phi_h"], [0.0, 0.0])
    sw = simulate(options, params, hanging_start(options, params, tech), t, ch, rtol=1e-6, atol=1e-8,
                  outputs=False)
    th = sw.frame["theta_a"].to_numpy()
    i = int(np.argmax(th < 0.0))
    if i == 0:
        raise RuntimeError("the lab swing never reached the bottom")
    return float(t[i - 1] + (t[i] - t[i - 1]) * th[i - 1] / (th[i - 1] - th[i]))


def hanging_start(options, params, tech: Technique) -> np.ndarray:
    """Initial state near handstand, statically loaded: the weight pushes the bar down whatever the
    arm angle, and stretches (hanging) or compresses (handstand) the shoulder along the arm line."""
    weight = (params["m_a"] + params["m_t"] + params["m_l"]) * params["g"]
    kw = dict(theta_a=tech.theta0, u_theta_a=tech.omega0,
              y_b=-(weight + params["m_bar"] * params["g"]) / params["k_bar"],
              e=(params["m_t"] + params["m_l"]) * params["g"] / params["k_s"] * np.cos(tech.theta0))
    return initial_state(options, **kw)
