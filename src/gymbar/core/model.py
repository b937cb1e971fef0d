"""The one SymPy model builder: a planar gymnast on a compliant bar.

Everything the book, the virtual lab and the diagnosis simulate is derived here, once, with
:mod:`sympy.physics.mechanics` (Kane's method).  The physics is the *base model* of
``docs/session-format.md``; each effect the diagnosis tests is an option that adds its
terms to the same derivation and defaults to off.

Units and conventions
---------------------
SI throughout (m, s, kg, N, rad).  Planar, in the sagittal plane of the swing: origin at the centre
of the **unloaded** bar, ``x`` horizontal, ``y`` vertically up, gravity ``-g`` along ``y``.

Angles are absolute, counter-clockwise, measured from the *downward* vertical, so that a segment
whose proximal-to-distal direction is ``(sin a, -cos a)`` has angle ``a``: hanging straight below
the bar is 0, a handstand above the bar is ``pi``.

Generalised coordinates (``q``, with speeds ``u = dq/dt``):

=============  ======================================================================  ========
``x_b, y_b``   bar-centre displacement from the unloaded position                      m
``theta_a``    arm-line angle (bar centre -> shoulder)                                 rad
``e``          shoulder elongation along the arm line beyond ``arms.length``           m
``phi_s``      shoulder angle, arm line -> torso line (torque drive only)              rad
``phi_p``      spine angle, upper -> lower torso (two-segment torso, torque drive)     rad
``phi_h``      hip angle, torso line -> leg line (torque drive only)                   rad
=============  ======================================================================  ========

With the *angle drive* the joint angles ``phi_s, phi_h`` (and ``phi_p``) are prescribed functions
of time (with their first and second derivatives) and only ``x_b, y_b, theta_a, e`` are integrated;
with the *torque drive* they are coordinates too and joint torques are inputs.  A joint torque
``T`` acts ``+T`` on the distal segment and ``-T`` on the proximal one.

Hand friction: the hands are concentric with the bar and the friction torque on the arms is
``tau_f = -mu * r * N * sign(theta_a')`` with ``N`` the magnitude of the bar-hand contact force.
Because ``N`` depends on the accelerations, ``tau_f`` is kept as a symbol here and the numerical
code solves the (exact, quadratic) algebraic loop at every evaluation; see
:mod:`gymbar.core.codegen`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import sympy as sm
import sympy.physics.mechanics as me

from gymbar.core.generators import GENERATORS, PARAM_NAMES as TORQUE_NAMES, tmax_symbolic
from gymbar.core.options import GENERATOR_PARAMETER_DOC, PARAMETER_DOC, PER_AXIS_DAMPING, QUADRATIC_DAMPING, ModelOptions

#: m/s, the bar speed below which the direction of the ``"dry"`` bar damping's friction
#: (:class:`gymbar.core.options.ModelOptions`) is smoothed, ``v / sqrt(|v|^2 + v_d^2)``: a bar
#: swings at up to about 1 m/s and passes through rest at its turns
BAR_DRY_SPEED = 0.05

@dataclass
class SymbolicModel:
    """What :func:`build_model` returns.  All expressions are in plain symbols (no functions of t).

    Attributes
    ----------
    options : ModelOptions
    q, u : lists of Symbol
        coordinates and speeds of the integrated state ``x = [q, u]``.
    q_names : list of str
    channels : list of str
        names of the input channels (prescribed angles, joint torques, active-shoulder ``u``).
        For each channel ``c`` the symbols ``inputs[c] = (value, first, second derivative)``
        may appear; unused ones do not.
    params : list of Symbol
        model parameters, in the order of :data:`PARAMETER_NAMES`-like ``param_names``.
    tau_f : Symbol
        the hand-friction torque on the arms (solved numerically, see module docstring).
    mass_matrix : Matrix (n x n)
    forcing : Matrix (n x 1), linear in ``tau_f``
    markers : dict name -> (x, y) expressions
    bar_load : (Fx, Fy) in terms of q, u and the bar accelerations ``ud[0], ud[1]``: the force of
        the hands on the bar; its magnitude is ``N``.
    shoulder_tension : expression (N)
    energy : kinetic + potential (gravity, bar spring, shoulder spring) (J)
    kane : the :class:`sympy.physics.mechanics.KanesMethod` object (with functions of time)
    time_form : the derivation's objects with functions of time, for display: ``frames``, ``points``
        (``B`` bar, ``S`` shoulder, ``H`` hip, ``K`` ankle, ``G_*`` mass centres), ``bodies``, ``loads``,
        ``tension``, ``q``, ``u``, ``joints``, ``mass_matrix``, ``forcing``, ``energy``.
    """

    options: ModelOptions
    q: list
    u: list
    ud: list
    q_names: list
    channels: list
    inputs: dict
    params: list
    param_names: list
    tau_f: sm.Symbol
    mass_matrix: sm.Matrix
    forcing: sm.Matrix
    markers: dict
    bar_load: tuple
    shoulder_tension: sm.Expr
    energy: sm.Expr
    kane: object = field(repr=False)
    time_form: dict = field(repr=False, default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.q)


def _generator_torques(o: ModelOptions, P: dict, joints: dict, speed: dict, activations: dict, joint_names) -> dict:
    """Joint torques of the muscle drive: at each joint the sum of its generators'
    ``d T_max(theta, d theta') A`` in the anatomical flexion angle (shoulder: ``pi - phi_s``, hip:
    ``phi_h``; :func:`gymbar.core.generators.model_to_anatomical`), turned into the model's sign; a
    two-segment torso's spine is a passive spring-damper."""
    anatomy = {"shoulder": (sm.pi - joints["phi_s"], -speed["phi_s"], -1),
               "hip": (joints["phi_h"], speed["phi_h"], 1)}
    flexion = {"shoulder": sm.S.Zero, "hip": sm.S.Zero}
    for channel, (joint, d, _) in GENERATORS.items():
        theta, rate, _s = anatomy[joint]
        gp = [P[f"{channel[2:]}_{n}"] for n in TORQUE_NAMES]
        flexion[joint] += d * tmax_symbolic(theta, d * rate, gp) * activations[channel]
    torques = {"phi_s": anatomy["shoulder"][2] * flexion["shoulder"], "phi_h": anatomy["hip"][2] * flexion["hip"]}
    if o.two_segment_torso:
        torques["phi_p"] = -P["k_spine"] * joints["phi_p"] - P["b_spine"] * speed["phi_p"]
    return {name: torques[name] for name in joint_names}


def _used_parameters(o: ModelOptions) -> list:
    """The names of the parameters the model of ``o`` has, in :data:`PARAMETER_DOC` order
    (``friction_eps`` last)."""
    used = [name for name in PARAMETER_DOC if name != "friction_eps"]
    if o.two_segment_torso:
        used = [n for n in used if n not in ("L_t", "m_t", "c_t", "I_t")]
    else:
        used = [n for n in used if n not in ("L_u", "m_u", "c_u", "I_u", "L_w", "m_w", "c_w", "I_w",
                                             "spine_offset", "c_wl")]
    if not o.bar_damping:
        used.remove("bar_damping")
    if o.bar_damping not in PER_AXIS_DAMPING:
        used.remove("bar_damping_y")
    if o.bar_damping not in QUADRATIC_DAMPING:
        used.remove("bar_damping_q")
    if o.bar_damping != "dry":
        used.remove("bar_damping_dry")
    if o.nonlinear_shoulder not in ("cubic", "poly"):
        used.remove("shoulder_k3")
    if o.nonlinear_shoulder != "poly":
        used.remove("shoulder_k2")
    if o.nonlinear_shoulder != "exponential":
        used.remove("shoulder_kn")
        used.remove("shoulder_e0")
    if o.rigid_shoulder:
        used.remove("k_s")
        used.remove("b_s")
    if not o.viscous_hand:
        used.remove("hand_damping")
    if not (o.drive == "muscle" and o.two_segment_torso):
        used.remove("k_spine")
        used.remove("b_spine")
    if o.drive != "muscle":
        used = [n for n in used if n not in GENERATOR_PARAMETER_DOC]
    used.append("friction_eps")
    return used


@lru_cache(maxsize=None)
def build_model(options: ModelOptions = ModelOptions()) -> SymbolicModel:
    """Derive the equations of motion for ``options`` with Kane's method.

    Returns a :class:`SymbolicModel` whose mass matrix ``M`` and forcing ``f`` satisfy
    ``M(q, inputs) u' = f(q, u, inputs, tau_f)``.  Cached: the derivation runs once per options.
    """
    o = options
    t = me.dynamicsymbols._t
    P = {name: sm.Symbol(name, real=True) for name in PARAMETER_DOC}
    g, m_bar, k_bar = P["g"], P["m_bar"], P["k_bar"]
    tau_f = sm.Symbol("tau_f", real=True)

    # -- coordinates and prescribed functions ------------------------------------------------
    xb, yb, th, e = me.dynamicsymbols("x_b y_b theta_a e")
    if o.rigid_shoulder:
        q_names = ["x_b", "y_b", "theta_a"]
        q = [xb, yb, th]
        e = sm.S.Zero
    else:
        q_names = ["x_b", "y_b", "theta_a", "e"]
        q = [xb, yb, th, e]
    joint_names = ["phi_s"] + (["phi_p"] if o.two_segment_torso else []) + ["phi_h"]
    joints = dict(zip(joint_names, me.dynamicsymbols(" ".join(joint_names), seq=True)))
    channels: list[str] = []
    torques = {}
    activations = {}
    if o.drive == "torque":
        q += [joints[name] for name in joint_names]
        q_names += joint_names
        for name in joint_names:
            torques[name] = me.dynamicsymbols("T_" + name[4:])
            channels.append("T_" + name[4:])
    elif o.drive == "muscle":
        q += [joints[name] for name in joint_names]
        q_names += joint_names
        for channel in GENERATORS:
            activations[channel] = me.dynamicsymbols(channel)
            channels.append(channel)
    else:
        channels += joint_names
    ua = None
    if o.active_shoulder:
        ua = me.dynamicsymbols("u_s")
        channels.append("u_s")
    u = me.dynamicsymbols(" ".join("u_" + n for n in q_names), seq=True)
    u = list(u)
    if o.drive == "muscle":
        torques = _generator_torques(o, P, joints, dict(zip(q_names, u)), activations, joint_names)

    # -- kinematics ---------------------------------------------------------------------------
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)

    def along(frame):
        """Unit vector from a segment's proximal to its distal end."""
        return -frame.y

    A = N.orientnew("A", "Axis", [th, N.z])
    Tu = A.orientnew("T", "Axis", [joints["phi_s"], A.z])
    if o.two_segment_torso:
        Tw = Tu.orientnew("W", "Axis", [joints["phi_p"], Tu.z])
        L = Tw.orientnew("L", "Axis", [joints["phi_h"], Tw.z])
    else:
        Tw = None
        L = Tu.orientnew("L", "Axis", [joints["phi_h"], Tu.z])
    frames = {"N": N, "A": A, "T": Tu, "L": L, **({"W": Tw} if Tw is not None else {})}

    B = O.locatenew("B", xb * N.x + yb * N.y)
    S = B.locatenew("S", (P["L_a"] + e) * along(A))
    Ga = B.locatenew("G_a", P["c_a"] * along(A))
    bodies = []
    parts = [("arms", A, Ga, P["m_a"], P["I_a"])]
    if o.two_segment_torso:
        Gu = S.locatenew("G_u", P["c_u"] * along(Tu))
        # the spine joint may lie off the upper torso's axis (spine_offset, along its lateral
        # vector), and the lower torso's mass centre off its own (c_wl): a lumbar spine behind the
        # shoulder-hip line makes the chord grow as well as shrink
        Sp = S.locatenew("P", P["L_u"] * along(Tu) + P["spine_offset"] * Tu.x)
        Gw = Sp.locatenew("G_w", P["c_w"] * along(Tw) + P["c_wl"] * Tw.x)
        H = Sp.locatenew("H", P["L_w"] * along(Tw))
        parts += [("upper_torso", Tu, Gu, P["m_u"], P["I_u"]), ("lower_torso", Tw, Gw, P["m_w"], P["I_w"])]
    else:
        Gt = S.locatenew("G_t", P["c_t"] * along(Tu))
        H = S.locatenew("H", P["L_t"] * along(Tu))
        parts += [("torso", Tu, Gt, P["m_t"], P["I_t"])]
    Gl = H.locatenew("G_l", P["c_l"] * along(L))
    K = H.locatenew("K", P["L_l"] * along(L))
    parts += [("legs", L, Gl, P["m_l"], P["I_l"])]

    qd_to_u = dict(zip([qi.diff(t) for qi in q], u))
    for point in [B, S, Ga, H, Gl, K] + ([Gu, Sp, Gw] if o.two_segment_torso else [Gt]):
        point.set_vel(N, point.pos_from(O).dt(N).xreplace(qd_to_u))

    bar = me.Particle("bar", B, m_bar)
    for name, frame, com, mass, inertia in parts:
        body = me.RigidBody(name, com, frame, mass, (me.inertia(frame, 0, 0, inertia), com))
        bodies.append(body)

    # -- loads --------------------------------------------------------------------------------
    loads = [(B, -m_bar * g * N.y - k_bar * (xb * N.x + yb * N.y))]
    c_bx = c_by = 0
    if o.bar_damping == "viscous":
        c_bx = c_by = P["bar_damping"]
    elif o.bar_damping in PER_AXIS_DAMPING:
        c_bx, c_by = P["bar_damping"], P["bar_damping_y"]
    if o.bar_damping in QUADRATIC_DAMPING:
        # a quadratic drag adds |v| times the quadratic coefficient to both viscous ones
        bar_speed = sm.sqrt(u[0] ** 2 + u[1] ** 2)
        c_bx = c_bx + P["bar_damping_q"] * bar_speed
        c_by = c_by + P["bar_damping_q"] * bar_speed
    if o.bar_damping == "dry":
        # a dry friction of constant magnitude: F_d / sqrt(|v|^2 + v_d^2) added to both coefficients
        dry = P["bar_damping_dry"] / sm.sqrt(u[0] ** 2 + u[1] ** 2 + BAR_DRY_SPEED ** 2)
        c_bx, c_by = c_bx + dry, c_by + dry
    if o.bar_damping:
        loads.append((B, -(c_bx * u[0] * N.x + c_by * u[1] * N.y)))
    for body in bodies:
        loads.append((body.masscenter, -body.mass * g * N.y))
    loads.append((A, tau_f * N.z))
    if o.viscous_hand:
        loads.append((A, -P["hand_damping"] * u[2] * N.z))
    ed = sm.S.Zero if o.rigid_shoulder else u[3]
    if o.active_shoulder:
        stretch, stretch_rate = e - ua, ed - ua.diff(t)
    else:
        stretch, stretch_rate = e, ed
    tension = sm.S.Zero if o.rigid_shoulder else P["k_s"] * stretch + P["b_s"] * stretch_rate
    k2, k3, kn, e0 = P["shoulder_k2"], P["shoulder_k3"], P["shoulder_kn"], P["shoulder_e0"]
    if o.nonlinear_shoulder == "poly":
        tension += k2 * stretch * sm.Abs(stretch) + k3 * stretch**3
    elif o.nonlinear_shoulder == "cubic":
        tension += k3 * stretch**3
    elif o.nonlinear_shoulder == "exponential":
        tension += kn * e0 * (sm.exp(stretch / e0) - 1 - stretch / e0)
    # Tension pulls the shoulder back along the arm line; the equal and opposite force acts on the
    # arms' distal end.  Both lie on the arm line.
    E_end = B.locatenew("E", P["L_a"] * along(A))
    E_end.set_vel(N, E_end.pos_from(O).dt(N).xreplace(qd_to_u))
    if not o.rigid_shoulder:
        loads.append((S, -tension * along(A)))
        loads.append((E_end, tension * along(A)))
    chain = [A, Tu] + ([Tw] if o.two_segment_torso else []) + [L]
    if o.drive in ("torque", "muscle"):
        for (name, T), (prox, dist) in zip(torques.items(), zip(chain[:-1], chain[1:])):
            loads.append((dist, T * N.z))
            loads.append((prox, -T * N.z))

    kane = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=[qi.diff(t) - ui for qi, ui in zip(q, u)])
    kane.kanes_equations(bodies=[bar] + bodies, loads=loads)
    M_t = kane.mass_matrix
    f_t = kane.forcing

    # -- energy ------------------------------------------------------------------------------
    kinetic = bar.kinetic_energy(N) + sum(b.kinetic_energy(N) for b in bodies)
    potential = m_bar * g * yb + sum(b.mass * g * b.masscenter.pos_from(O).dot(N.y) for b in bodies)
    potential += k_bar * (xb**2 + yb**2) / 2
    if not o.rigid_shoulder:
        potential += P["k_s"] * stretch**2 / 2
    if o.nonlinear_shoulder == "poly":
        potential += k2 * sm.Abs(stretch)**3 / 3 + k3 * stretch**4 / 4
    elif o.nonlinear_shoulder == "cubic":
        potential += k3 * stretch**4 / 4
    elif o.nonlinear_shoulder == "exponential":
        potential += kn * e0 * (e0 * (sm.exp(stretch / e0) - 1) - stretch - stretch**2 / (2 * e0))
    energy_t = kinetic + potential

    # -- contact force of the hands on the bar: m_bar a_B = -k r - c v - m g y + F_hb -----------
    ud = list(sm.symbols(" ".join("ud_" + n for n in q_names), real=True))
    Fx = m_bar * ud[0] + k_bar * xb
    Fy = m_bar * ud[1] + k_bar * yb + m_bar * g
    Fx += c_bx * u[0]
    Fy += c_by * u[1]

    markers_t = {
        "bar": (B.pos_from(O).dot(N.x), B.pos_from(O).dot(N.y)),
        "shoulder": (S.pos_from(O).dot(N.x), S.pos_from(O).dot(N.y)),
        "hip": (H.pos_from(O).dot(N.x), H.pos_from(O).dot(N.y)),
        "ankle": (K.pos_from(O).dot(N.x), K.pos_from(O).dot(N.y)),
    }

    # -- replace functions of time by plain symbols -------------------------------------------
    qs = list(sm.symbols(" ".join(q_names), real=True))
    us = list(sm.symbols(" ".join("u_" + n for n in q_names), real=True))
    inputs: dict[str, tuple] = {}
    fn_of_t: list = []
    if o.drive == "angle":
        fn_of_t += [(name, joints[name]) for name in joint_names]
    elif o.drive == "torque":
        fn_of_t += [("T_" + name[4:], torques[name]) for name in joint_names]
    else:
        fn_of_t += list(activations.items())
    if ua is not None:
        fn_of_t.append(("u_s", ua))
    repl = {}
    for name, fn in fn_of_t:
        syms = sm.symbols(f"{name} {name}_d {name}_dd", real=True)
        inputs[name] = syms
        repl[fn.diff(t, 2)] = syms[2]
        repl[fn.diff(t)] = syms[1]
        repl[fn] = syms[0]
    for qi, ui, qsi, usi in zip(q, u, qs, us):
        repl[qi.diff(t, 2)] = sm.Symbol("ud_" + str(qsi))  # not expected; kept for safety
        repl[ui.diff(t)] = sm.Symbol("ud_" + str(qsi))
        repl[qi.diff(t)] = usi
    repl_fn = {}
    for qi, ui, qsi, usi in zip(q, u, qs, us):
        repl_fn[qi] = qsi
        repl_fn[ui] = usi

    def plain(expr):
        return me.msubs(me.msubs(expr, repl), repl_fn)

    used = _used_parameters(o)

    return SymbolicModel(
        options=o,
        q=qs,
        u=us,
        ud=ud,
        q_names=q_names,
        channels=channels,
        inputs=inputs,
        params=[P[n] for n in used],
        param_names=used,
        tau_f=tau_f,
        mass_matrix=sm.Matrix(plain(M_t)),
        forcing=sm.Matrix(plain(f_t)),
        markers={k: (plain(x), plain(y)) for k, (x, y) in markers_t.items()},
        bar_load=(plain(Fx), plain(Fy)),
        shoulder_tension=plain(tension),
        energy=plain(energy_t),
        kane=kane,
        time_form={"mass_matrix": M_t, "forcing": f_t, "energy": energy_t, "frames": frames,
                   "N": N, "O": O, "q": q, "u": u, "joints": joints,
                   "points": {pt.name: pt for pt in [B, S, H, K, Ga, Gl] + ([Gu, Sp, Gw] if o.two_segment_torso else [Gt])},
                   "bodies": [bar] + bodies, "loads": loads, "tension": tension},
    )
