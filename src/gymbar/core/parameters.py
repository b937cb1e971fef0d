"""From a session's ``model.json`` (and extension values) to the model's numeric parameter vector.

The names are those of :data:`gymbar.core.model.PARAMETER_DOC` (SI units).  Extension parameters default
to zero magnitude, so any extended model with defaults is the base model.
"""
from __future__ import annotations

import numpy as np

from gymbar.core.options import PARAMETER_DOC

#: values of the extension parameters at zero magnitude
EXTENSION_DEFAULTS = {"bar_damping": 0.0, "bar_damping_y": 0.0, "shoulder_k2": 0.0, "shoulder_k3": 0.0, "shoulder_kn": 0.0,
                      "shoulder_e0": 0.02, "spine_offset": 0.0, "c_wl": 0.0}
#: extension parameters at zero magnitude that :func:`model_parameters` does not list (so the
#: parameter sets the lab records in its truth files stay as they were made), filled in by
#: :func:`parameter_vector` for a model that has them: the mixed bar damping's quadratic drag and
#: the dry law's friction
LATE_DEFAULTS = {"bar_damping_q": 0.0, "bar_damping_dry": 0.0}
#: the sign() of the Coulomb friction is tanh(omega / friction_eps); 1e-3 rad/s is far below the
#: arm angular speeds of a swing (several rad/s) except for the instant it turns.
FRICTION_EPS = 1e-3


def split_torso(torso: dict, length_fraction: float = 0.5, mass_fraction: float = 0.5,
                upper_com_fraction: float = 0.5, strict: bool = True) -> dict:
    """Split a one-segment torso into upper and lower parts with the *same* rigid-body properties.

    ``torso`` has ``length, mass, com, inertia`` (com from the shoulder, inertia about the mass
    centre).  The upper part gets ``length_fraction`` of the length and ``mass_fraction`` of the mass,
    its mass centre at ``upper_com_fraction`` of its length; the lower part's mass centre is placed so
    that the whole keeps its mass centre, and the remaining moment of inertia is shared in proportion
    to mass.  Held straight, the two parts are therefore exactly the one-segment torso.
    Returns ``L_u, m_u, c_u, I_u, L_w, m_w, c_w, I_w`` (lower-part com measured from the spine joint).
    ``strict=False`` skips the two consistency checks (a fit that moves the torso's values a standard
    error or so keeps the split it started with, smoothly, rather than failing at the boundary).
    """
    L, m, c, inertia = (float(torso[k]) for k in ("length", "mass", "com", "inertia"))
    L_u = length_fraction * L
    m_u = mass_fraction * m
    m_w = m - m_u
    c_u = upper_com_fraction * L_u
    z_w = (m * c - m_u * c_u) / m_w
    if strict and not (L_u <= z_w <= L):
        raise ValueError(f"torso split: lower mass centre at {z_w:.3f} m is outside the lower part "
                         f"[{L_u:.3f}, {L:.3f}] m; choose other fractions")
    rest = inertia - m_u * (c_u - c) ** 2 - m_w * (z_w - c) ** 2
    if strict and rest <= 0:
        raise ValueError(f"torso split: the parts' offsets alone exceed the torso inertia {inertia} kg m^2")
    return {"L_u": L_u, "m_u": m_u, "c_u": c_u, "I_u": rest * m_u / m,
            "L_w": L - L_u, "m_w": m_w, "c_w": z_w - L_u, "I_w": rest * m_w / m}


def spine_joint(lower: float, offset: float) -> tuple:
    """The lower torso part of a spine joint ``offset`` (m) off the shoulder-hip line (along the
    upper part's lateral vector; negative: behind the line), whose hip end lies ``lower`` (m) along
    the line from the joint's foot: ``(L_w, rest)``, the part's length (m, joint to hip) and the
    spine angle (rad, the lower axis relative to the upper one) at which the two parts make the
    straight torso.  The one formula behind :func:`split_torso_offline` and the spine candidate's
    chord angles (:meth:`gymbar.analysis.fitting.Problem.channels`)."""
    return float(np.hypot(lower, offset)), float(np.arctan2(-offset, lower))


def split_torso_offline(torso: dict, offset: float, length_fraction: float = 0.5, mass_fraction: float = 0.5,
                        upper_com_fraction: float = 0.5, strict: bool = True) -> dict:
    """Split a one-segment torso into two parts with the spine joint ``offset`` (m) off the
    shoulder-hip line (along the upper part's lateral vector), with the *same* rigid-body properties
    when the spine is at rest: the upper part runs from the shoulder along the shoulder-hip line, the
    lower part from the offset joint to the hip; masses, mass centre and inertia as
    :func:`split_torso`.  Returns ``L_u, m_u, c_u, I_u, L_w, m_w, c_w, c_wl, I_w, spine_offset`` and
    ``rest``, the spine angle (rad) at which the parts make the straight torso."""
    base = split_torso(torso, length_fraction, mass_fraction, upper_com_fraction, strict)
    L = float(torso["length"])
    L_u = base["L_u"]
    z_w = L_u + base["c_w"]                        # lower mass centre along the chord, from the shoulder
    L_w, rest = spine_joint(L - L_u, offset)
    v = np.array([z_w - L_u, -offset])             # joint -> lower mass centre, upper frame (along, lateral)
    d_w = np.array([np.cos(rest), np.sin(rest)])
    n_w = np.array([-np.sin(rest), np.cos(rest)])
    return {**base, "L_w": L_w, "c_w": float(v @ d_w), "c_wl": float(v @ n_w), "spine_offset": float(offset),
            "rest": rest}


def default_split_offline(torso: dict, offset: float) -> dict:
    """:func:`split_torso_offline` with the mass shares of :func:`default_split`."""
    try:
        return split_torso_offline(torso, offset)
    except ValueError as first:
        for mass_fraction in (0.55, 0.6, 0.65, 0.7, 0.75, 0.8):
            try:
                return split_torso_offline(torso, offset, mass_fraction=mass_fraction)
            except ValueError:
                continue
        raise first


def default_split(torso: dict) -> dict:
    """The torso split the diagnosis uses: equal halves if that is consistent (:func:`split_torso`);
    a torso whose mass centre lies high (head and chest, as Yeadon's model gives) cannot be split so,
    and then the upper half gets the smallest larger share of the mass (55 %, 60 % ... 80 %) that
    keeps the lower half's mass centre inside it."""
    try:
        return split_torso(torso)
    except ValueError as first:
        for mass_fraction in (0.55, 0.6, 0.65, 0.7, 0.75, 0.8):
            try:
                return split_torso(torso, mass_fraction=mass_fraction)
            except ValueError:
                continue
        raise first


def model_parameters(model: dict, **extra) -> dict:
    """All named parameters (see :data:`gymbar.core.model.PARAMETER_DOC`) from a model.json dict.

    ``extra`` overrides or adds values: extension magnitudes (``bar_damping``, ``shoulder_k3``),
    the torso split (``L_u`` ...) or any base parameter.
    """
    seg = model["segments"]
    values = {
        "g": model["gravity"],
        "m_bar": model["bar"]["mass"],
        "k_bar": model["bar"]["stiffness"],
        "r_bar": model["bar"]["radius"],
        "mu": model["hand"]["friction_coefficient"],
        "k_s": model["shoulder"]["stiffness"],
        "b_s": model["shoulder"]["damping"],
        "friction_eps": FRICTION_EPS,
    }
    for short, name in (("a", "arms"), ("t", "torso"), ("l", "legs")):
        values[f"L_{short}"] = seg[name]["length"]
        values[f"m_{short}"] = seg[name]["mass"]
        values[f"c_{short}"] = seg[name]["com"]
        values[f"I_{short}"] = seg[name]["inertia"]
    values.update(default_split(seg["torso"]))
    values.update(EXTENSION_DEFAULTS)
    unknown = set(extra) - set(PARAMETER_DOC)
    if unknown:
        raise KeyError(f"unknown parameter(s) {sorted(unknown)}; known: {sorted(PARAMETER_DOC)}")
    values.update(extra)
    return {k: float(v) for k, v in values.items()}


def parameter_vector(names, values: dict) -> np.ndarray:
    """The numeric vector in the order ``names`` (a compiled model's ``param_names``); a name of
    :data:`LATE_DEFAULTS` that ``values`` lacks takes its zero magnitude."""
    missing = [n for n in names if n not in values and n not in LATE_DEFAULTS]
    if missing:
        raise KeyError(f"parameter(s) {missing} have no value")
    return np.array([values.get(n, LATE_DEFAULTS.get(n)) for n in names], dtype=float)


def example_model() -> dict:
    """The contract's example ``model.json`` (the 60.6 kg, 1.58 m gymnast of the source paper)."""
    return {
        "gravity": 9.81,
        "subject": {"mass": 60.6, "height": 1.58},
        "segments": {
            "arms": {"length": 0.60, "mass": 6.5, "com": 0.32, "inertia": 0.22},
            "torso": {"length": 0.56, "mass": 35.3, "com": 0.29, "inertia": 1.30},
            "legs": {"length": 0.84, "mass": 18.8, "com": 0.38, "inertia": 1.10},
        },
        "bar": {"stiffness": 15000.0, "mass": 5.0, "radius": 0.02},
        "hand": {"friction_coefficient": 0.08},
        "shoulder": {"stiffness": 45000.0, "damping": 400.0},
    }
