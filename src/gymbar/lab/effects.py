"""The lab's effects: what a real swing holds that the base model lacks, from families wider than
the diagnosis's candidates, and effects outside the diagnosis's vocabulary.

Each effect is an :class:`Effect` (name, law, magnitude, shape) that :func:`build_truth` turns into
a :class:`gymbar.lab.truth.TruthModel` (richer bodies, force laws) and prescribed joint functions for
:func:`gymbar.lab.truth.simulate`.  The shape parameters (timings, widths, splits, offsets) are drawn
from a random generator by :func:`draw_effect`, so that no two sessions share a law's exact form and
no law matches a candidate's formula.

In the vocabulary (the diagnosis's four causes), with what ``magnitude`` means:

==================== ================ ===========================================================
effect               laws             magnitude
==================== ================ ===========================================================
bar_damping          linear,          bar damping at a bar speed of 0.3 m/s, N s/m (quadratic:
                     anisotropic,     ``c2 |v| v`` with ``c2 = magnitude / 0.3``; anisotropic:
                     quadratic,       ``c_y = ratio c_x``, ratio drawn in 0.3-1.5; fittings: a
                     fittings         dry friction of the bar's fittings that grows with the load
                                      they carry, ``magnitude * 0.3`` N per body weight of the
                                      bar spring's force, against the bar's velocity, smoothed
                                      below a speed ``v0`` drawn in 0.02-0.06 m/s)
nonlinear_shoulder   exponential,     extra shoulder tension at 5 cm elongation as a fraction of
                     piecewise,       the linear spring's (exponential: length 1-2.5 cm;
                     asymmetric       piecewise: stiffer beyond 2-3.5 cm; asymmetric: quadratic
                                      stiffening in tension only)
active_shoulder      pulse,           peak shift of the shoulder spring's rest point, m (the
                     two_pulses,      gymnast pulls the shoulders in; a skewed pulse at any timing
                     ramp             near the bottom, two pulses, or a ramp to a held shift)
two_segment_torso    arch_hollow,     peak spine bend, rad, of a torso split at 40-60 % of its
                     single,          length with 50-65 % of its mass above (offline: the spine
                     offline          joint 1-3 cm behind the shoulder-hip line, so that the
                                      chord grows as well as shrinks)
==================== ================ ===========================================================

Outside the vocabulary (no candidate models them; the honest verdict is "unexplained"):

==================== ================ ===========================================================
knee_bend            bend             peak knee flexion, rad (legs as thigh + shank, a bend
                                      around the bottom: the hip-ankle distance shortens)
elbow                give             elbow flexion the load undoes, rad: the arms as forearm +
                                      upper arm with a passive elbow at rest flexed by
                                      ``magnitude``; compression (near handstand) bends it
                                      further, tension straightens it (4 body weights undo
                                      30-50 % of the flexion)
hand_slip            slip             fraction by which the grip's friction drops above 3 body
                                      weights (the hands slip round the bar at the bottom)
==================== ================ ===========================================================

Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from gymbar.lab.truth import Joint, Segment, TruthBody, TruthModel, active_shoulder, base_model, split_segment

__all__ = ["VOCABULARY", "OUTSIDE", "EFFECTS", "FIRST_EFFECTS", "Effect", "draw_effect", "build_truth", "REFERENCE"]

VOCABULARY = ("bar_damping", "nonlinear_shoulder", "active_shoulder", "two_segment_torso")
OUTSIDE = ("knee_bend", "elbow", "hand_slip")
#: the laws of each effect
EFFECTS = {
    "bar_damping": ("linear", "anisotropic", "quadratic", "fittings"),
    "nonlinear_shoulder": ("exponential", "piecewise", "asymmetric"),
    "active_shoulder": ("pulse", "two_pulses", "ramp"),
    "two_segment_torso": ("arch_hollow", "single", "offline"),
    "knee_bend": ("bend",),
    "elbow": ("give",),
    "hand_slip": ("slip",),
}
#: the laws the sweeps' splits first drawn from (seeds below 170000, :mod:`gymbar.lab.sweep`): the
#: bar's dry friction ("fittings") came later, when the diagnosis's damping candidate grew a
#: quadratic drag that holds every law before it; those splits' cases stay what they were when
#: their records were made
FIRST_EFFECTS = {name: tuple(law for law in laws if law != "fittings") for name, laws in EFFECTS.items()}
#: a first guess of each effect's magnitude for a signature of a few times 2 mm of noise
REFERENCE = {"bar_damping": 300.0, "nonlinear_shoulder": 0.3, "active_shoulder": 0.012, "two_segment_torso": 0.3,
             "knee_bend": 0.25, "elbow": 0.25, "hand_slip": 0.6}
E_REF = 0.05           # m, elongation at which the shoulder's stiffening is expressed
V_REF = 0.3            # m/s, bar speed at which a quadratic damping equals the magnitude


@dataclass(frozen=True)
class Effect:
    """One hidden effect: ``name`` (:data:`EFFECTS`), ``law``, ``magnitude`` (see the module
    docstring for its meaning and unit) and ``shape`` (law-specific parameters, drawn once per
    session by :func:`draw_effect`)."""

    name: str
    law: str
    magnitude: float
    shape: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.name not in EFFECTS:
            raise ValueError(f"unknown effect {self.name!r}; known: {list(EFFECTS)}")
        if self.law not in EFFECTS[self.name]:
            raise ValueError(f"{self.name}: unknown law {self.law!r}; known: {EFFECTS[self.name]}")

    def scaled(self, magnitude: float) -> "Effect":
        return replace(self, magnitude=float(magnitude))


def draw_effect(name: str, rng, law: str | None = None, magnitude: float | None = None,
                laws: dict | None = None) -> Effect:
    """An effect of family ``name`` with its law (drawn from ``laws[name]`` if not given; ``laws``:
    :data:`EFFECTS` unless given, e.g. :data:`FIRST_EFFECTS`) and shape drawn from ``rng``."""
    law = law or str(rng.choice((EFFECTS if laws is None else laws)[name]))
    u = lambda a, b: float(rng.uniform(a, b))
    shape: dict = {}
    if name == "bar_damping" and law == "anisotropic":
        shape = {"ratio": u(0.3, 1.5)}
    elif name == "bar_damping" and law == "fittings":
        shape = {"v0": u(0.02, 0.06)}
    elif name == "nonlinear_shoulder":
        shape = {"e0": u(0.01, 0.025), "e1": u(0.02, 0.035)}
    elif name == "active_shoulder":
        shape = {"delay": u(-0.15, 0.15), "width": u(0.08, 0.22), "skew": u(-0.6, 0.6),
                 "second": u(0.25, 0.5) * float(rng.choice([-1.0, 1.0])), "gap": u(0.2, 0.35)}
    elif name == "two_segment_torso":
        shape = {"length_fraction": u(0.4, 0.6), "mass_fraction": u(0.5, 0.65), "delay": u(-0.12, 0.12),
                 "width": u(0.12, 0.22), "offset": u(0.01, 0.03), "sign": float(rng.choice([-1.0, 1.0]))}
    elif name == "knee_bend":
        shape = {"delay": u(-0.15, 0.15), "width": u(0.12, 0.25), "length_fraction": u(0.48, 0.55)}
    elif name == "elbow":
        shape = {"give_at": u(0.3, 0.5), "length_fraction": u(0.45, 0.55)}
    elif name == "hand_slip":
        shape = {"load_bw": u(2.8, 3.4), "sharpness": u(0.15, 0.3)}
    m = REFERENCE[name] if magnitude is None else float(magnitude)
    return Effect(name, law, m, shape)


def _bump(t, c, w):
    return math.exp(-((t - c) / w) ** 2)


def _profile(f, h=1e-4):
    """A function of time -> (value, first, second derivative) by central differences of ``f``."""
    def g(t):
        a, b, c = f(t - h), f(t), f(t + h)
        return b, (c - a) / (2 * h), (c - 2 * b + a) / (h * h)
    return g


def _skewed_bump(t, c, w, skew):
    """A smooth pulse at ``c`` of width ``w`` (s), skewed (``skew`` in -1..1: later or earlier tail)."""
    s = w * (1.0 + skew * math.tanh((t - c) / w))
    return math.exp(-((t - c) / s) ** 2)


def _shoulder_law(effect: Effect, k: float, b: float):
    """Tension law (N) and its elastic energy for a stiffening shoulder of ``effect``."""
    a = effect.magnitude
    if effect.law == "exponential":
        e0 = effect.shape["e0"]
        kn = a * k * E_REF / (e0 * (math.exp(E_REF / e0) - 1 - E_REF / e0))

        def extra(e):
            return kn * e0 * (math.exp(e / e0) - 1 - e / e0) if e > 0 else 0.0

        def energy(e):
            return kn * e0 * (e0 * (math.exp(e / e0) - 1) - e - e * e / (2 * e0)) if e > 0 else 0.0
    elif effect.law == "piecewise":
        e1 = effect.shape["e1"]
        k2 = a * k * E_REF / (E_REF - e1)          # extra stiffness beyond e1

        def extra(e):
            return k2 * (e - e1) if e > e1 else 0.0

        def energy(e):
            return 0.5 * k2 * (e - e1) ** 2 if e > e1 else 0.0
    else:                                          # asymmetric: quadratic stiffening in tension only
        k2 = a * k / E_REF

        def extra(e):
            return k2 * e * e if e > 0 else 0.0

        def energy(e):
            return k2 * e ** 3 / 3 if e > 0 else 0.0

    def tension(e, e_dot, t):
        return k * e + b * e_dot + extra(e)

    def potential(e, t):
        return 0.5 * k * e * e + energy(e)

    return tension, potential


def _offline_torso(torso: Segment, length_fraction: float, mass_fraction: float, offset: float):
    """Upper and lower torso with the spine joint ``offset`` (m, along the lateral vector) off the
    shoulder-hip line, with the one-segment torso's mass, mass centre and inertia at rest; returns the
    two segments and the rest spine angle (rad) at which the chord is the straight torso's."""
    L, m, c, inertia = torso.length, torso.mass, torso.com_along, torso.inertia
    L_u, m_u = length_fraction * L, mass_fraction * m
    m_w, c_u = m - m_u, 0.5 * length_fraction * L
    z_w = (m * c - m_u * c_u) / m_w                 # lower mass centre along the chord, from S
    rest = inertia - m_u * (c_u - c) ** 2 - m_w * (z_w - c) ** 2
    if not (L_u < z_w < L) or rest <= 0:
        raise ValueError("offline torso split: choose other fractions")
    L_w = math.hypot(L - L_u, offset)
    alpha = math.atan2(-offset, L - L_u)            # lower axis relative to the upper one
    v = np.array([z_w - L_u, -offset])              # P -> lower mass centre, upper frame (along, lateral)
    d_w = np.array([math.cos(alpha), math.sin(alpha)])
    n_w = np.array([-math.sin(alpha), math.cos(alpha)])
    upper = Segment("upper_torso", L_u, m_u, c_u, rest * m_u / m, 0.0, offset)
    lower = Segment("lower_torso", L_w, m_w, float(v @ d_w), rest * m_w / m, float(v @ n_w), 0.0)
    return upper, lower, alpha


def _consistent(split, mass_fraction: float):
    """``split(mass_fraction)``, or with the nearest upper-part mass fraction (steps of 0.025,
    alternately smaller and larger, within 0.3-0.85) for which the parts keep the whole's mass centre
    and inertia: not every split of a torso is a torso."""
    error = None
    steps = [0.0] + [s * d for d in np.arange(0.025, 0.56, 0.025) for s in (-1.0, 1.0)]
    for mf in (mass_fraction + d for d in steps):
        if not 0.3 <= mf <= 0.85:
            continue
        try:
            return split(float(mf))
        except ValueError as err:
            error = err
    raise error


@dataclass(frozen=True)
class FittingsFriction:
    """The bar's ``extra`` force (:class:`gymbar.lab.truth.Bar`) of a dry friction in its fittings:
    ``force`` (N) per body weight of load, the load being the bar spring's force ``k |r|`` in body
    weights (``per_weight``: ``k`` over the weight, 1/m), against the bar's velocity ``v`` with the
    sign smoothed below ``v0`` (m/s): ``F = -force per_weight |r| v / sqrt(|v|^2 + v0^2)``, which
    takes energy out at every speed and none at rest.  A value (not a closure), so that two bars
    with the same friction compare equal."""

    force: float
    per_weight: float
    v0: float

    def __call__(self, r, v, t):
        f = self.force * self.per_weight * math.hypot(r[0], r[1]) / math.sqrt(v[0] ** 2 + v[1] ** 2 + self.v0 ** 2)
        return (-f * v[0], -f * v[1])


@dataclass
class Truth:
    """What :func:`build_truth` returns: the model, the extra prescribed joints' functions of time
    (``name -> f(t) -> (value, first, second derivative)``), extra initial state (passive joints),
    and a description of the laws for the truth file."""

    model: TruthModel
    prescribed: dict
    x0: dict
    described: dict


def build_truth(model_json: dict, effects, t_bottom: float, weight: float) -> Truth:
    """The lab's truth model for the true ``model_json`` with ``effects`` (a list of :class:`Effect`)
    acting; ``t_bottom`` (s) keys the time profiles to the bottom of the swing, ``weight`` (N) is the
    gymnast's weight (the hand slip's load threshold, the fittings' friction's load unit)."""
    model = base_model(model_json)
    body = model.body
    prescribed, x0, described = {}, {}, {}
    tb = t_bottom
    rest_shift = None
    # every law below binds its own magnitude (``a=a``): a late-bound ``a`` would take the last
    # effect's magnitude, and a pair's first effect would act at its partner's size
    for eff in effects:
        a, sh = eff.magnitude, eff.shape
        described[eff.name] = {"law": eff.law, "magnitude": a, "shape": dict(sh)}
        if eff.name == "bar_damping":
            bar = model.bar
            if eff.law == "linear":
                bar = replace(bar, damping=a)
            elif eff.law == "anisotropic":
                bar = replace(bar, damping=a, damping_y=sh["ratio"] * a)
            elif eff.law == "fittings":
                bar = replace(bar, extra=FittingsFriction(a * V_REF, bar.stiffness / weight, sh["v0"]))
            else:
                bar = replace(bar, damping_quadratic=a / V_REF)
            model = replace(model, bar=bar)
        elif eff.name == "nonlinear_shoulder":
            tension, potential = _shoulder_law(eff, model.shoulder_stiffness, model.shoulder_damping)
            model = replace(model, shoulder_tension=tension, shoulder_potential=potential)
        elif eff.name == "active_shoulder":
            c, w, skew = tb + sh["delay"], sh["width"], sh["skew"]
            if eff.law == "pulse":
                f = lambda t, a=a, c=c, w=w, s=skew: -a * _skewed_bump(t, c, w, s)
            elif eff.law == "two_pulses":
                f = lambda t, a=a, c=c, w=w, s=skew, r=sh["second"], g=sh["gap"]: -a * (
                    _skewed_bump(t, c - 0.5 * g, w, s) + r * _skewed_bump(t, c + 0.5 * g, w, -s))
            else:
                f = lambda t, a=a, c=c, w=w: -a * 0.5 * (1 + math.tanh((t - c) / w))
            rest_shift = _profile(f)      # applied after the loop, to whatever law the shoulder has
        elif eff.name == "two_segment_torso":
            torso = body.torso[0]
            c, w = tb + sh["delay"], sh["width"]
            if eff.law == "offline":
                upper, lower, rest = _consistent(lambda mf: _offline_torso(torso, sh["length_fraction"], mf,
                                                                           sh["offset"]), sh["mass_fraction"])
                bend = lambda t, a=a, c=c, w=w, s=sh["sign"]: s * a * _bump(t, c, w)
            else:
                upper, lower = _consistent(lambda mf: split_segment(torso, ("upper_torso", "lower_torso"),
                                                                    sh["length_fraction"], mf), sh["mass_fraction"])
                rest = 0.0
                if eff.law == "arch_hollow":
                    bend = lambda t, a=a, c=c, w=w: a * (-0.5 * _bump(t, c - 0.45, 1.2 * w) + _bump(t, c + 0.1, w))
                else:
                    bend = lambda t, a=a, c=c, w=w, s=sh["sign"]: s * a * _bump(t, c, w)
            body = replace(body, torso=(upper, lower))
            prescribed["phi_p"] = _profile(lambda t, r=rest, f=bend: r + f(t))
        elif eff.name == "knee_bend":
            thigh, shank = split_segment(body.legs[0], ("thigh", "shank"), sh["length_fraction"], 0.65)
            body = replace(body, legs=(thigh, shank))
            c, w = tb + sh["delay"], sh["width"]
            # the knee flexes: the shank turns back relative to the thigh (clockwise for a gymnast
            # whose front faces the counter-clockwise side, as the lab's technique has it)
            prescribed["phi_k"] = _profile(lambda t, a=a, c=c, w=w: -a * _bump(t, c, w))
        elif eff.name == "elbow":
            fore, upper_arm = split_segment(body.arms[0], ("forearm", "upper_arm"), sh["length_fraction"], 0.45)
            body = replace(body, arms=(fore, upper_arm))
            # a passive elbow at rest flexed by `a`; its stiffness lets the peak tension of a swing
            # straighten it by about `give_at` of that (the joint's torque from the load is the
            # tension times the lever of the bend, ~ T L_f L_u / L * phi)
            # (equilibrium k_e (a - phi) = T lever phi: at T = 4 body weights phi = (1 - give_at) a)
            lever = fore.length * upper_arm.length / (fore.length + upper_arm.length)
            g = sh["give_at"]
            k_e = (1.0 - g) / g * 4.0 * weight * lever
            inertia = fore.inertia + upper_arm.inertia + upper_arm.mass * (0.5 * upper_arm.length) ** 2
            b_e = 2.0 * 0.3 * math.sqrt(k_e * inertia)          # damping ratio about 0.3
            body = replace(body, joints={**body.joints, "phi_e": Joint.passive(k_e, b_e, a)})
            x0["phi_e"] = ("elbow_equilibrium", a, k_e, lever)
        elif eff.name == "hand_slip":
            mu, r = model.mu, model.bar.radius
            n_s, width = sh["load_bw"] * weight, sh["sharpness"] * weight

            def friction(N, rate, t, mu=mu, r=r, n_s=n_s, width=width, drop=a, eps=model.friction_eps):
                slip = 0.5 * (1.0 + math.tanh((N - n_s) / width))
                return -mu * (1.0 - drop * slip) * r * N * math.tanh(rate / eps)
            model = replace(model, friction=friction)
    if rest_shift is not None:
        model = active_shoulder(model, rest_shift)
    model = replace(model, body=TruthBody(body.arms, body.torso, body.legs, dict(body.joints)))
    return Truth(model, prescribed, x0, described)
