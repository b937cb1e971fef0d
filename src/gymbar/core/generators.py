"""Torque generators: the law ``T = d T_max(theta, d theta') A(t)`` and the activation family.

Core physics shared by the model builder (:mod:`gymbar.core.model`, muscle drive), the dynamometer
experiment that measures ``T_max`` (:mod:`gymbar.experiments.dynamometer`), the swing fit
(:mod:`gymbar.analysis.swing_fit`) and the virtual lab.  Nothing here reads or fits data.

The nine-parameter function
---------------------------
After Yeadon, King & Wilson (2006, J. Biomech. 39, 476-482: the seven-parameter torque/angular
velocity function) and King, Wilson & Yeadon (2006: the angle factor), the maximum torque is a
product of a *tetanic* torque/velocity curve, a *differential activation* and an angle factor::

    T_max(theta, omega) = T_tet(omega) * a(omega) * f(theta)

``T_tet`` (four parameters): concentric (``omega >= 0``) a Hill rectangular hyperbola
``(T + T_c)(omega + omega_c) = (T_0 + T_c) omega_c`` through ``T_0`` at 0 and 0 at ``omega_max``,
with ``omega_c = Gamma omega_max`` and ``T_c = Gamma T_0``; eccentric (``omega < 0``) a second
hyperbola ``T = T_ecc - (T_ecc - T_0) omega_e / (omega_e - omega)`` rising from ``T_0`` to the
plateau ``T_ecc = r T_0``.  Yeadon et al. chose ``omega_e`` so that the eccentric slope at 0 is
``k = 4.3`` times the concentric one, which leaves a kink at ``omega = 0``; here ``k = 1``
(:data:`SLOPE_RATIO`), so ``T_tet`` and ``T_max`` are continuous with a continuous first derivative
(C1) through ``omega = 0``: the steeper eccentric rise is carried by the smooth activation ramp.

``a(omega)`` (three parameters): ``a_min + (1 - a_min) / (1 + exp(-(omega - omega_1)/omega_r))``,
rising from ``a_min`` (eccentric: neural inhibition) to full activation for fast concentric motion.

``f(theta)`` (two parameters): ``max(0, 1 - ((theta - theta_opt)/w)^2)``, a quadratic in angle.

=====================  ========  ============================================================
parameter              unit      meaning
=====================  ========  ============================================================
``T0_Nm``              N m       tetanic isometric torque at the optimum angle (``T_tet(0)``)
``ecc_ratio``          1         ``r = T_ecc / T0``: tetanic eccentric plateau over ``T0`` (> 1)
``omega_max_rad_s``    rad/s     concentric velocity at which the torque falls to zero
``gamma``              1         ``Gamma = omega_c / omega_max``: Hill curvature (small = curved)
``a_min``              1         activation at fast eccentric velocities (``a(-inf)``)
``omega_1_rad_s``      rad/s     centre of the activation ramp
``omega_r_rad_s``      rad/s     width of the activation ramp
``theta_opt_rad``      rad       joint angle of the largest torque
``theta_width_rad``    rad       half-width of the angle factor: ``f = 0`` at ``theta_opt +- w``
=====================  ========  ============================================================

The maximum *voluntary* isometric torque is ``T0 a(0)`` (at ``theta_opt``); the voluntary eccentric
plateau is ``r a_min T0``.

Conventions
-----------
SI units (N m, rad, rad/s).  ``theta`` is the **anatomical flexion angle** of the joint as the
dynamometer records it (the paper's definition: flexion moves the distal segment anteriorly):

* shoulder: angle of the arm (shoulder -> hand) from the torso line (shoulder -> hip), 0 with the
  arm alongside the torso, ``pi/2`` arm forward horizontal, ``pi`` arm overhead in line with it;
* hip: angle of the leg line (hip -> ankle) from the torso line produced (shoulder -> hip),
  0 for a straight body, positive when the legs move forward (pike), negative for hyper-extension.

The generator's own velocity ``omega`` is positive when it shortens (concentric).  A generator has a
``direction`` ``d = +1`` (flexors) or ``-1`` (extensors): with the joint's flexion velocity
``theta'`` the generator velocity is ``omega = d theta'`` and its torque on the joint, positive in
flexion, is ``d T_max(theta, d theta') A``.  :func:`joint_torque` does this.

Mapping to the swing model of :mod:`gymbar.core.model` (relative angles, counter-clockwise, with the
gymnast's front on the counter-clockwise side, as in the lab's technique where ``phi_h < 0`` is the
arch before the bottom and ``phi_h > 0`` the pike after it): hip ``theta = phi_h`` and the model's
hip torque is the flexion torque; shoulder ``theta = pi - phi_s`` (``phi_s = 0`` is the straight
body with the arms overhead, anatomical flexion 180 deg), so ``theta' = -phi_s'`` and the model's
shoulder torque ``T_s = -(flexion torque)``.  :func:`model_to_anatomical` implements this.

Activation histories
--------------------
Each of the four generators (:data:`gymbar.core.model.GENERATORS`: shoulder flexors ``A_sf``, shoulder
extensors ``A_se``, hip flexors ``A_hf``, hip extensors ``A_he``) has a four-parameter history
(:data:`PROFILE_NAMES`)::

    A(t) = a0 + (a1 - a0) S((t - onset) / ramp),     S(s) = 3 s^2 - 2 s^3 on [0, 1], 0 before, 1 after

a smooth (C1) change from level ``a0`` to level ``a1`` that starts at ``onset`` (s, from the first
frame) and lasts ``ramp`` (s).  With ``a0, a1`` in ``[0, 1]`` the activation is a convex combination of
the two levels and so **never leaves [0, 1]**.  The histories are exact piecewise cubics, handed to the
compiled model as one piecewise polynomial (:func:`activation_channels`).
"""
from __future__ import annotations

import numpy as np

from gymbar.core.channels import Channels

__all__ = [
    "PARAM_NAMES", "PARAM_UNITS", "PARAM_DOC", "GENERATOR_NAMES", "SLOPE_RATIO", "ACTIONS", "GENERATORS",
    "ACTIVATION_CHANNELS", "PROFILE_NAMES",
    "tetanic", "activation_ramp", "angle_factor", "tmax", "tmax_symbolic", "joint_torque", "generator_vector",
    "model_to_anatomical", "isometric_max", "smoothstep", "activation_values", "activation_channels",
]

PARAM_NAMES = ("T0_Nm", "ecc_ratio", "omega_max_rad_s", "gamma", "a_min", "omega_1_rad_s",
               "omega_r_rad_s", "theta_opt_rad", "theta_width_rad")
PARAM_UNITS = ("N m", "1", "rad/s", "1", "1", "rad/s", "rad/s", "rad", "rad")
PARAM_DOC = {
    "T0_Nm": "tetanic isometric torque at the optimum angle, N m",
    "ecc_ratio": "tetanic eccentric plateau over T0 (r > 1), dimensionless",
    "omega_max_rad_s": "concentric velocity of zero torque, rad/s",
    "gamma": "Hill curvature omega_c/omega_max, dimensionless",
    "a_min": "activation at fast eccentric velocity, dimensionless",
    "omega_1_rad_s": "centre of the activation ramp, rad/s",
    "omega_r_rad_s": "width of the activation ramp, rad/s",
    "theta_opt_rad": "joint flexion angle of the largest torque, rad",
    "theta_width_rad": "half-width of the quadratic angle factor, rad",
}
#: the layout of the vector :func:`joint_torque` takes: the direction, then :data:`PARAM_NAMES`
GENERATOR_NAMES = ("direction",) + PARAM_NAMES
#: ratio of the eccentric to the concentric slope of ``T_tet`` at ``omega = 0`` (1: C1 there)
SLOPE_RATIO = 1.0

#: joint actions and their generator direction (+1 flexors, -1 extensors)
ACTIONS = {"shoulder_flexion": 1, "shoulder_extension": -1, "hip_flexion": 1, "hip_extension": -1}

#: the torque generators of the muscle drive: activation channel -> (joint, direction, action).
#: Direction +1 are the flexors, -1 the extensors.
GENERATORS = {
    "A_sf": ("shoulder", 1, "shoulder_flexion"),
    "A_se": ("shoulder", -1, "shoulder_extension"),
    "A_hf": ("hip", 1, "hip_flexion"),
    "A_he": ("hip", -1, "hip_extension"),
}
ACTIVATION_CHANNELS = tuple(GENERATORS)
PROFILE_NAMES = ("a0", "a1", "onset", "ramp")


# --------------------------------------------------------------------------- the function
# Pure arithmetic on numpy arrays (np.where / np.maximum / np.tanh only), so that each function
# ports to numba unchanged.


def tetanic(omega, T0, ratio, omega_max, gamma):
    """Tetanic torque/velocity curve ``T_tet(omega)`` (N m) for generator velocity ``omega``
    (rad/s, > 0 concentric).  Concentric: Hill hyperbola, 0 at ``omega_max`` and clipped at 0
    beyond; eccentric: hyperbola rising to ``ratio * T0``.  C1 at 0 (:data:`SLOPE_RATIO` = 1)."""
    omega = np.asarray(omega, dtype=float)
    wc = gamma * omega_max
    tc = gamma * T0
    con_w = np.maximum(omega, 0.0)
    concentric = np.maximum(tc * (omega_max + wc) / (wc + con_w) - tc, 0.0)
    we = (ratio - 1.0) * omega_max * wc / (SLOPE_RATIO * (omega_max + wc))
    ecc_w = np.minimum(omega, 0.0)
    eccentric = ratio * T0 - (ratio - 1.0) * T0 * we / (we - ecc_w)
    return np.where(omega >= 0.0, concentric, eccentric)


def activation_ramp(omega, a_min, omega_1, omega_r):
    """Differential activation ``a(omega)`` (dimensionless, in ``[a_min, 1]``): a logistic ramp
    centred at ``omega_1`` (rad/s) with width ``omega_r`` (rad/s)."""
    omega = np.asarray(omega, dtype=float)
    # 1 / (1 + exp(-x)) written as 0.5 (1 + tanh(x / 2)): the same number, no overflow
    return a_min + (1.0 - a_min) * 0.5 * (1.0 + np.tanh(0.5 * (omega - omega_1) / omega_r))


def angle_factor(theta, theta_opt, width):
    """Angle factor ``max(0, 1 - ((theta - theta_opt)/width)^2)`` (dimensionless); ``theta`` and
    ``theta_opt`` in rad (anatomical flexion angle), ``width`` in rad."""
    x = (np.asarray(theta, dtype=float) - theta_opt) / width
    return np.maximum(1.0 - x * x, 0.0)


def tmax(theta, omega, params):
    """Maximum voluntary torque (N m, >= 0) of one generator at flexion angle ``theta`` (rad) and
    generator velocity ``omega`` (rad/s, > 0 concentric); ``params`` in :data:`PARAM_NAMES` order."""
    T0, ratio, wmax, gamma, amin, w1, wr, topt, width = (float(v) for v in params[:9])
    return (tetanic(omega, T0, ratio, wmax, gamma) * activation_ramp(omega, amin, w1, wr)
            * angle_factor(theta, topt, width))


def tmax_symbolic(theta, omega, params):
    """The same ``T_max(theta, omega)`` as :func:`tmax`, as a SymPy expression (``Piecewise`` and
    ``Max``), for the model builder's torque-generator drive.  ``params`` are nine SymPy symbols or
    numbers in :data:`PARAM_NAMES` order; ``theta`` (rad) and ``omega`` (rad/s, > 0 concentric) are
    expressions.  ``tests/test_torque.py`` checks it against :func:`tmax`."""
    import sympy as sm

    T0, ratio, wmax, gamma, amin, w1, wr, topt, width = params
    wc = gamma * wmax
    tc = gamma * T0
    concentric = sm.Max(tc * (wmax + wc) / (wc + sm.Max(omega, 0)) - tc, 0)
    we = (ratio - 1) * wmax * wc / (SLOPE_RATIO * (wmax + wc))
    eccentric = ratio * T0 - (ratio - 1) * T0 * we / (we - sm.Min(omega, 0))
    tet = sm.Piecewise((concentric, omega >= 0), (eccentric, True))
    ramp = amin + (1 - amin) * (1 + sm.tanh((omega - w1) / (2 * wr))) / 2
    x = (theta - topt) / width
    return tet * ramp * sm.Max(1 - x * x, 0)


def joint_torque(theta, omega, activation, params):
    """Joint torque (N m, positive in flexion) of a torque generator: ``d T_max(theta, d omega) A``.

    theta : anatomical flexion angle (rad); omega : its rate ``theta'`` (rad/s, flexion positive);
    activation : ``A``, clipped into ``[0, 1]``; params : 10 numbers in :data:`GENERATOR_NAMES`
    order, ``params[0]`` the direction ``d`` (+1 flexors, -1 extensors) and ``params[1:]`` the nine
    parameters (:func:`generator_vector` builds it from ``torque.json``).  Vectorised over arrays.
    """
    d = params[0]
    a = np.minimum(np.maximum(np.asarray(activation, dtype=float), 0.0), 1.0)
    return d * tmax(theta, d * np.asarray(omega, dtype=float), params[1:]) * a


def generator_vector(entry: dict) -> np.ndarray:
    """The 10-vector :func:`joint_torque` takes, from one action's entry of ``torque.json``."""
    return np.array([float(entry["direction"])] + [float(entry["params"][n]) for n in PARAM_NAMES])


def model_to_anatomical(joint: str, phi, phi_dot=None):
    """Swing-model joint angle (``phi_s`` or ``phi_h``, rad) -> anatomical flexion angle (rad) and
    rate (rad/s), and the factor ``s`` with model torque = ``s`` * flexion torque.

    shoulder: ``theta = pi - phi_s``, ``theta' = -phi_s'``, ``s = -1``;
    hip: ``theta = phi_h``, ``theta' = phi_h'``, ``s = +1``.
    """
    phi = np.asarray(phi, dtype=float)
    rate = None if phi_dot is None else np.asarray(phi_dot, dtype=float)
    if joint == "shoulder":
        return np.pi - phi, (None if rate is None else -rate), -1.0
    if joint == "hip":
        return phi, rate, 1.0
    raise ValueError(f"joint must be 'shoulder' or 'hip', got {joint!r}")


def isometric_max(params) -> float:
    """Maximum voluntary isometric torque ``T0 a(0)`` (N m): the torque at ``theta_opt``, omega 0."""
    p = np.asarray(params, dtype=float)
    return float(p[0] * activation_ramp(0.0, p[4], p[5], p[6]))


# ------------------------------------------------------------------------------------------------
# activation histories
# ------------------------------------------------------------------------------------------------
def smoothstep(s):
    """``3 s^2 - 2 s^3`` on [0, 1], 0 below, 1 above (C1)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def activation_values(profiles, t) -> np.ndarray:
    """Activations ``(len(t), 4)`` in :data:`ACTIVATION_CHANNELS` order from ``profiles`` (4 x 4:
    one row ``a0, a1, onset, ramp`` per generator; onset in s, ramp in s)."""
    P = np.asarray(profiles, dtype=float).reshape(4, 4)
    t = np.asarray(t, dtype=float)
    return np.column_stack([a0 + (a1 - a0) * smoothstep((t - on) / r) for a0, a1, on, r in P])


def _taylor(a0, a1, on, r, x, mid):
    """Coefficients (highest power first) of the cubic piece of one profile on an interval that
    starts at ``x`` and whose midpoint is ``mid``."""
    if mid <= on:
        return [0.0, 0.0, 0.0, a0]
    if mid >= on + r:
        return [0.0, 0.0, 0.0, a1]
    d = a1 - a0
    s = (x - on) / r
    v = a0 + d * s * s * (3 - 2 * s)
    d1 = d * (6 * s - 6 * s * s) / r
    d2 = d * (6 - 12 * s) / r**2
    d3 = d * (-12.0) / r**3
    return [d3 / 6.0, d2 / 2.0, d1, v]


def activation_channels(profiles, t0: float, t1: float) -> Channels:
    """The four activation histories as one exact piecewise cubic on ``[t0, t1]`` (s)."""
    P = np.asarray(profiles, dtype=float).reshape(4, 4)
    breaks = {t0, t1}
    for _, _, on, r in P:
        for b in (on, on + r):
            if t0 < b < t1:
                breaks.add(float(b))
    x = np.array(sorted(breaks))
    c = np.zeros((4, len(x) - 1, 4))
    for i in range(len(x) - 1):
        mid = 0.5 * (x[i] + x[i + 1])
        for j, (a0, a1, on, r) in enumerate(P):
            c[:, i, j] = _taylor(a0, a1, on, r, x[i], mid)
    return Channels(ACTIVATION_CHANNELS, x, c)
