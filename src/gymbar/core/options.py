"""Which model to build: the options of :func:`gymbar.core.model.build_model` and the parameters.

:class:`ModelOptions` names the drive (joint angles prescribed, joint torques, or torque
generators) and each effect the diagnosis tests, off by default; :data:`PARAMETER_DOC` lists every
parameter a model can have, with its unit.  Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

from dataclasses import dataclass

from gymbar.core.generators import GENERATORS, PARAM_DOC as TORQUE_DOC, PARAM_NAMES as TORQUE_NAMES
from gymbar.core.markers import MARKERS

__all__ = ["EXTENSIONS", "DRIVES", "MARKERS", "LAWS", "PER_AXIS_DAMPING", "QUADRATIC_DAMPING", "ModelOptions", "PARAMETER_DOC", "GENERATOR_PARAMETER_DOC"]

EXTENSIONS = ("bar_damping", "nonlinear_shoulder", "active_shoulder", "two_segment_torso")
DRIVES = ("angle", "torque", "muscle")

#: the laws each extension can follow; the first is the diagnosis's candidate law (``True``).
#: The others exist so that the virtual lab's "real" effects need not match a candidate's formula.
LAWS = {
    "bar_damping": ("viscous", "anisotropic", "mixed", "dry"),
    "nonlinear_shoulder": ("cubic", "exponential", "poly"),
    "active_shoulder": ("shift",),
    "two_segment_torso": ("spine",),
}
#: the bar-damping laws with a viscous coefficient per axis (``bar_damping``, ``bar_damping_y``) ...
PER_AXIS_DAMPING = ("anisotropic", "mixed", "dry")
#: ... and those of them that add a quadratic drag (``bar_damping_q``)
QUADRATIC_DAMPING = ("mixed", "dry")


@dataclass(frozen=True)
class ModelOptions:
    """Which model to build.  Each extension is ``False`` (off), ``True`` (its candidate law) or the
    name of a law in :data:`LAWS`.

    drive
        ``"angle"`` (joint angles prescribed) or ``"torque"`` (joint torques are inputs).
    bar_damping
        ``"viscous"``: isotropic damping of the bar, force ``-c_b v`` (parameter ``bar_damping``,
        N s/m); ``"anisotropic"``: ``-(c_b v_x, c_y v_y)`` (``bar_damping``, ``bar_damping_y``);
        ``"mixed"``: the anisotropic law plus an isotropic quadratic drag, ``-(c_b v_x, c_y v_y) -
        c_q |v| v`` (``bar_damping_q``, N s^2/m^2), a damping that grows with the bar's speed;
        ``"dry"``: the mixed law plus a dry (Coulomb) friction of constant magnitude against the
        bar's velocity, ``-F_d v / sqrt(|v|^2 + v_d^2)`` (``bar_damping_dry``, N; ``v_d``:
        :data:`gymbar.core.model.BAR_DRY_SPEED`), a force that levels off with speed.
    nonlinear_shoulder
        a stiffening shoulder spring.  ``"cubic"``: tension ``k_s e + k3 e^3`` (``shoulder_k3``,
        N/m^3); ``"exponential"``: ``k_s e + k_n e0 (exp(e/e0) - 1 - e/e0)`` (``shoulder_kn``, N/m,
        ``shoulder_e0``, m); ``"poly"``: ``k_s e + k2 e |e| + k3 e^3`` (``shoulder_k2``, N/m^2, and
        ``shoulder_k3``).
    active_shoulder
        the shoulder spring's rest point moved by a time function ``u_s(t)`` (m): tension
        ``k_s (e - u_s) + b_s (e' - u_s')``.  ``u_s`` is an input channel.
    two_segment_torso
        the torso split at a spine joint (angle ``phi_p``, prescribed or driven; with the muscle
        drive the spine is a passive rotational spring-damper, ``k_spine``, ``b_spine``).

    Two further switches change the model's structure rather than add an effect (they are not in
    the diagnosis's vocabulary; the kip chapter uses them):

    viscous_hand
        a viscous hand-bar torque ``-hand_damping * theta_a'`` (N m s/rad) on the arms, besides
        the Coulomb friction (set ``mu = 0`` for a purely viscous grip).
    rigid_shoulder
        no shoulder elongation coordinate ``e``: the arm is rigid from the bar to the shoulder.

    Drives: ``"angle"`` (joint angles prescribed), ``"torque"`` (joint torques ``T_s``, ``T_h``
    (``T_p``) are input channels) or ``"muscle"``: torque generators ``T = T_max(theta, omega) A(t)``
    at shoulder and hip (:data:`GENERATORS`, :func:`gymbar.core.generators.tmax_symbolic`), the four
    activations ``A_sf, A_se, A_hf, A_he`` being the input channels.
    """

    drive: str = "angle"
    bar_damping: bool | str = False
    nonlinear_shoulder: bool | str = False
    active_shoulder: bool | str = False
    two_segment_torso: bool | str = False
    viscous_hand: bool = False
    rigid_shoulder: bool = False

    def __post_init__(self):
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")
        for name, laws in LAWS.items():
            value = getattr(self, name)
            if value is True:
                object.__setattr__(self, name, laws[0])
            elif value not in (False, None) and value not in laws:
                raise ValueError(f"{name} must be True, False or one of {laws}, got {value!r}")
            elif value is None:
                object.__setattr__(self, name, False)
        if self.rigid_shoulder and (self.nonlinear_shoulder or self.active_shoulder):
            raise ValueError("a rigid shoulder has no spring: nonlinear_shoulder and active_shoulder need it")

    @classmethod
    def with_extensions(cls, extensions=(), drive="angle") -> "ModelOptions":
        """Options from a list of extension names (candidate laws) or a dict name -> law."""
        items = dict(extensions) if isinstance(extensions, dict) else {n: True for n in extensions}
        unknown = set(items) - set(EXTENSIONS)
        if unknown:
            raise ValueError(f"unknown extension(s) {sorted(unknown)}; known: {EXTENSIONS}")
        return cls(drive=drive, **items)

    @property
    def extensions(self) -> tuple[str, ...]:
        return tuple(name for name in EXTENSIONS if getattr(self, name))

    @property
    def key(self) -> str:
        parts = [self.drive]
        for name in self.extensions:
            law = getattr(self, name)
            parts.append(name if law == LAWS[name][0] else f"{name}={law}")
        for name in ("viscous_hand", "rigid_shoulder"):
            if getattr(self, name):
                parts.append(name)
        return "-".join(parts)


# Parameter names and their meaning (units).  The numeric vector follows ``SymbolicModel.param_names``.
PARAMETER_DOC = {
    "g": "gravitational acceleration, m/s^2",
    "m_bar": "bar point mass, kg",
    "k_bar": "bar stiffness, N/m",
    "r_bar": "bar radius, m",
    "mu": "hand friction coefficient, -",
    "L_a": "arm length, bar centre to shoulder at e = 0, m",
    "m_a": "arm mass (both arms), kg",
    "c_a": "arm mass-centre distance from the bar centre, m",
    "I_a": "arm moment of inertia about its mass centre, kg m^2",
    "L_t": "torso length, shoulder to hip, m",
    "m_t": "torso mass, kg",
    "c_t": "torso mass-centre distance from the shoulder, m",
    "I_t": "torso moment of inertia about its mass centre, kg m^2",
    "L_u": "upper-torso length, shoulder to spine joint, m",
    "m_u": "upper-torso mass, kg",
    "c_u": "upper-torso mass-centre distance from the shoulder, m",
    "I_u": "upper-torso moment of inertia, kg m^2",
    "L_w": "lower-torso length, spine joint to hip, m",
    "m_w": "lower-torso mass, kg",
    "c_w": "lower-torso mass-centre distance from the spine joint, m",
    "I_w": "lower-torso moment of inertia, kg m^2",
    "spine_offset": "spine joint's offset from the upper torso's axis, along its lateral vector (the axis "
                    "turned 90 deg counter-clockwise), m",
    "c_wl": "lower-torso mass-centre offset from its axis, along its lateral vector, m",
    "L_l": "leg length, hip to ankle, m",
    "m_l": "leg mass (both legs), kg",
    "c_l": "leg mass-centre distance from the hip, m",
    "I_l": "leg moment of inertia about its mass centre, kg m^2",
    "k_s": "shoulder stiffness, N/m",
    "b_s": "shoulder damping, N s/m",
    "bar_damping": "bar viscous damping (horizontal, for the anisotropic law), N s/m",
    "bar_damping_y": "bar viscous damping, vertical (anisotropic, mixed and dry laws), N s/m",
    "bar_damping_q": "bar quadratic damping (mixed and dry laws: force -c_q |v| v), N s^2/m^2",
    "bar_damping_dry": "bar dry friction (dry law: force -F_d v / sqrt(|v|^2 + v_d^2)), N",
    "shoulder_k2": "quadratic shoulder stiffness (poly law: k2 e |e|), N/m^2",
    "shoulder_k3": "cubic shoulder stiffness, N/m^3",
    "shoulder_kn": "exponential shoulder stiffening, N/m",
    "shoulder_e0": "exponential shoulder stiffening length, m",
    "friction_eps": "angular speed below which sign() is smoothed (tanh), rad/s",
    "hand_damping": "viscous hand-bar torque coefficient (viscous_hand), N m s/rad",
    "k_spine": "passive spine stiffness (muscle drive, two-segment torso), N m/rad",
    "b_spine": "passive spine damping (muscle drive, two-segment torso), N m s/rad",
}


def _generator_parameters():
    out = {}
    for channel, (joint, direction, action) in GENERATORS.items():
        for name in TORQUE_NAMES:
            out[f"{channel[2:]}_{name}"] = f"{action.replace('_', ' ')} generator: {TORQUE_DOC[name]}"
    return out


#: the torque generators' parameters (muscle drive): ``<sf|se|hf|he>_<name>`` for each name of
#: :data:`gymbar.core.generators.PARAM_NAMES`
GENERATOR_PARAMETER_DOC = _generator_parameters()
PARAMETER_DOC.update(GENERATOR_PARAMETER_DOC)
