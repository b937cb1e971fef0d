"""Inverse dynamics of a four-segment handstand: the method of ``002_…``, derived with SymPy.

The source chapter's gymnast is four rigid segments in the sagittal plane, the hand **H** flat and
stationary on a force plate, the arm **A**, the trunk **B** and the legs **C**, joined at the wrist
``J1``, the shoulder ``J2`` and the hip ``J3``.  Its inverse dynamics eliminates the six joint
reaction forces from the twelve Newton-Euler equations and solves six linear equations for the
three joint torques and the three angular accelerations; those equations become singular near the
handstand (``phi = 90 deg``) and are rescued by three more, ``A44 phi_a'' = A44 e1`` (and for b, c)
with ``e1, e2, e3`` video estimates of the angular accelerations, solved by least squares.

Units and conventions (those of the source)
-------------------------------------------
SI: m, s, kg, N, N m, rad.  ``x`` horizontal, ``z`` vertically up (SymPy's ``N.y`` plays ``z``),
floor at ``z = 0``, wrist ``J1`` fixed at ``(0, z1)``.

* ``phi_a, phi_b, phi_c``: absolute segment angles from the **horizontal** ``+x`` axis,
  counter-clockwise, of the proximal-to-distal line of arm (wrist -> shoulder), trunk
  (shoulder -> hip) and legs (hip -> ankle): ``x_a = x1 + a1 cos phi_a``, ``z_a = z1 + a1 sin
  phi_a``.  The straight handstand is ``phi_a = phi_b = phi_c = 90 deg``.
* lengths: ``a1`` wrist -> arm mass centre, ``a2`` wrist -> shoulder, ``b1`` shoulder -> trunk mass
  centre, ``b2`` shoulder -> hip, ``c1`` hip -> leg mass centre; ``I_a, I_b, I_c`` moments of
  inertia about the segments' mass centres (kg m^2); the hand's mass centre at ``(x_h, z_h)``.
* ``T1, T2, T3`` (N m): the torques at the wrist, shoulder and hip exerted by the proximal segment
  (hand, arm, trunk) **on the distal one** (arm, trunk, legs), counter-clockwise positive; the
  distal segment exerts ``-T`` on the proximal one.  This is the sign the source's eq. 16 implies
  (``... = T2 + I_a phi_a'' + ...`` for the moments about ``J2`` of hand and arm).
* floor reaction on the hand: ``F`` horizontal and ``R`` vertical (N), acting at the centre of
  pressure ``P = (x_p, 0)``, the source's letters (its eq. 16 ``F(z2 - zp) - R(x2 - xp)`` makes
  ``F`` the horizontal component).

The six equations (rows of ``A z = B``, unknowns ``z = (T1, T2, T3, phi_a'', phi_b'', phi_c'')``)
---------------------------------------------------------------------------------------------------
The source prints the coefficient form but not which combination of the twelve equations is row
1 ... 6 (its text is cut there).  This module takes six that contain no reaction force and orders
them so that the diagonal coefficients ``A44, A55, A66`` that weight the extra equations are the
generalised inertias that multiply ``phi_a'', phi_b'', phi_c''`` in the moment equations of the
segments they start:

1. moments about ``J1`` on the hand (stationary):    ``T1`` from the force plate;
2. horizontal force on the whole body:               ``F = sum m_j x_j''``;
3. vertical force on the whole body:                 ``R - M g = sum m_j z_j''``;
4. moments about ``J1`` on arm + trunk + legs:        ``T1`` and all three accelerations;
5. moments about ``J2`` on trunk + legs:             ``T2``;
6. moments about ``J3`` on the legs:                  ``T3``.

Rows 2 and 3 are the only ones that tie the accelerations to the force plate.  In row 3 they are
multiplied by ``cos phi_j``: near the handstand the segments' mass centres move sideways, not up
and down, so the vertical force says nothing about the angular accelerations and the system is
singular (it is exactly singular at ``phi_a = phi_b = phi_c = 90 deg``).  Noise in ``R`` is then
divided by ``cos phi``.  Rows 7-9, ``A44 phi_a'' = A44 e1`` etc., add the video's estimates and
make the 9 x 6 system well conditioned everywhere.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import lru_cache

import numpy as np
import pandas as pd
import sympy as sm
import sympy.physics.mechanics as me
from scipy.integrate import solve_ivp
from scipy.interpolate import UnivariateSpline

__all__ = ["HandstandParameters", "HandstandModel", "build_handstand", "simulate", "force_plate",
           "PDControl", "press_to_handstand", "coefficients", "solve_exact", "solve_least_squares",
           "video_kinematics", "measure", "TORQUES", "ANGLES"]

TORQUES = ("T1", "T2", "T3")
ANGLES = ("phi_a", "phi_b", "phi_c")


@dataclass(frozen=True)
class HandstandParameters:
    """Segment parameters (SI).  The defaults split the book's 60.6 kg, 1.58 m gymnast
    (:func:`gymbar.core.parameters.example_model`) for a handstand: the trunk and legs are the swing
    model's torso and legs (mass-centre distances from the shoulder and hip), and the swing's arm
    (bar to shoulder, 6.5 kg) is cut at the wrist into both hands (0.8 kg) and both arms (5.7 kg)."""

    m_h: float = 0.8       # kg, both hands
    x_h: float = 0.05      # m, hand mass centre, horizontal from the wrist (fingers forward)
    z_h: float = 0.02      # m, hand mass centre height above the floor
    z1: float = 0.05       # m, wrist height above the floor
    m_a: float = 5.7       # kg, both arms
    a1: float = 0.25       # m, wrist -> arm mass centre
    a2: float = 0.54       # m, wrist -> shoulder
    I_a: float = 0.15      # kg m^2, about the arm mass centre
    m_b: float = 35.3      # kg, trunk (incl. head)
    b1: float = 0.29       # m, shoulder -> trunk mass centre
    b2: float = 0.56       # m, shoulder -> hip
    I_b: float = 1.30      # kg m^2
    m_c: float = 18.8      # kg, legs
    c1: float = 0.38       # m, hip -> leg mass centre
    I_c: float = 1.10      # kg m^2
    g: float = 9.81        # m/s^2

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def mass(self) -> float:
        return self.m_h + self.m_a + self.m_b + self.m_c


@dataclass
class HandstandModel:
    """The symbolic handstand (:func:`build_handstand`).

    ``mass_matrix``, ``forcing``: Kane's equations ``M(q) u' = f(q, u, T)`` of the forward model
    (``q = phi``, ``u = phi'``).  ``A``, ``B``: the six inverse-dynamics rows in the unknowns
    ``(T1, T2, T3, phi'')`` with ``phi, phi', F, R, x_p`` known.  ``com``: whole-body mass centre
    ``(x, z)``; ``accelerations``: ``(x'', z'')`` of the mass centres of A, B, C in ``phi, phi',
    phi''``; ``x_p``: the centre of pressure solved from row 1.
    """

    symbols: dict
    mass_matrix: sm.Matrix
    forcing: sm.Matrix
    A: sm.Matrix
    B: sm.Matrix
    com: tuple
    accelerations: dict
    x_p: sm.Expr
    kane: me.KanesMethod = field(repr=False)
    joints: dict = field(repr=False)


@lru_cache(maxsize=1)
def build_handstand() -> HandstandModel:
    """Derive the handstand twice with ``sympy.physics.mechanics``: Kane's method for the forward
    model, and the reaction-free Newton-Euler rows of the module docstring for the inverse
    dynamics.  The two derivations share only the kinematics, so the tests can check one against
    the other."""
    t = me.dynamicsymbols._t
    q = me.dynamicsymbols("phi_a phi_b phi_c")
    u = me.dynamicsymbols("omega_a omega_b omega_c")
    P = {k: sm.Symbol(k, real=True) for k in HandstandParameters().as_dict()}
    T = sm.symbols("T1 T2 T3", real=True)
    F, R, xp = sm.symbols("F R x_p", real=True)
    g = P["g"]

    N = me.ReferenceFrame("N")            # N.x horizontal, N.y vertical up ("z" in the docs)
    frames = []
    for name, qi, ui in zip("ABC", q, u):
        fr = N.orientnew(name, "Axis", (qi, N.z))
        fr.set_ang_vel(N, ui * N.z)
        frames.append(fr)
    Af, Bf, Cf = frames
    J1 = me.Point("J1")
    J1.set_pos(me.Point("O"), P["z1"] * N.y)
    J1.set_vel(N, 0)
    Ao = J1.locatenew("Ao", P["a1"] * Af.x)
    J2 = J1.locatenew("J2", P["a2"] * Af.x)
    Bo = J2.locatenew("Bo", P["b1"] * Bf.x)
    J3 = J2.locatenew("J3", P["b2"] * Bf.x)
    Co = J3.locatenew("Co", P["c1"] * Cf.x)
    for pt, fr, base in ((Ao, Af, J1), (J2, Af, J1), (Bo, Bf, J2), (J3, Bf, J2), (Co, Cf, J3)):
        pt.v2pt_theory(base, N, fr)

    bodies = [me.RigidBody(f"body_{n}", o, fr, P[f"m_{n}"], (me.inertia(fr, 0, 0, P[f"I_{n}"]), o))
              for n, o, fr in (("a", Ao, Af), ("b", Bo, Bf), ("c", Co, Cf))]
    loads = [(o, -P[f"m_{n}"] * g * N.y) for n, o in (("a", Ao), ("b", Bo), ("c", Co))]
    loads += [(Af, (T[0] - T[1]) * N.z), (Bf, (T[1] - T[2]) * N.z), (Cf, T[2] * N.z)]
    kane = me.KanesMethod(N, q_ind=q, u_ind=u, kd_eqs=[qi.diff(t) - ui for qi, ui in zip(q, u)])
    kane.kanes_equations(bodies, loads)
    M = kane.mass_matrix
    f = kane.forcing

    # -- inverse dynamics: plain symbols for phi, phi', phi'' -----------------------------------
    ph = sm.symbols("phi_a phi_b phi_c", real=True)
    w = sm.symbols("omega_a omega_b omega_c", real=True)
    al = sm.symbols("alpha_a alpha_b alpha_c", real=True)     # phi''
    plain = {}
    for qi, ui, p_, w_, a_ in zip(q, u, ph, w, al):
        plain[ui.diff(t)] = a_
        plain[qi.diff(t, 2)] = a_
        plain[ui] = w_
        plain[qi.diff(t)] = w_
    for qi, p_ in zip(q, ph):
        plain[qi] = p_

    def sub(e):
        return sm.expand(me.msubs(e, plain))

    def xz(pt):
        r = pt.pos_from(J1)
        return (r.dot(N.x), P["z1"] + r.dot(N.y))

    acc = {}
    for n, o in (("a", Ao), ("b", Bo), ("c", Co)):
        a = o.acc(N)
        acc[n] = (sub(a.dot(N.x)), sub(a.dot(N.y)))
    pos = {"a": xz(Ao), "b": xz(Bo), "c": xz(Co), "J1": (sm.Integer(0), P["z1"]), "J2": xz(J2),
           "J3": xz(J3), "h": (P["x_h"], P["z_h"]), "p": (xp, sm.Integer(0))}
    pos = {k: (sub(v[0]), sub(v[1])) for k, v in pos.items()}

    def moment(point, at, fx, fz):
        """z-moment about ``at`` of the force ``(fx, fz)`` applied at ``point`` (CCW positive)."""
        return (pos[point][0] - pos[at][0]) * fz - (pos[point][1] - pos[at][1]) * fx

    def h_dot(segs, at):
        """``sum_j (I_j phi_j'' + (r_j - r_at) x m_j a_j)`` over ``segs``: the moment about ``at``
        that the external forces on ``segs`` must supply (exact for any point ``at``, moving or
        not, since ``a_j`` are absolute accelerations)."""
        out = 0
        for n in segs:
            i = "abc".index(n)
            m = P[f"m_{n}"]
            out += P[f"I_{n}"] * al[i] + moment(n, at, m * acc[n][0], m * acc[n][1])
        return out

    def weights(segs, at):
        return sum(moment(n, at, 0, -P[f"m_{n}"] * g) for n in segs)

    T1, T2, T3 = T
    mtot = P["m_h"] + P["m_a"] + P["m_b"] + P["m_c"]
    rows = [
        # 1: hand about J1 (no inertia: the hand is stationary); the arm acts -T1 on it
        moment("p", "J1", F, R) + moment("h", "J1", 0, -P["m_h"] * g) - T1,
        # 2, 3: whole body, horizontal and vertical (internal forces cancel; the hand is still)
        F - sum(P[f"m_{n}"] * acc[n][0] for n in "abc"),
        R - mtot * g - sum(P[f"m_{n}"] * acc[n][1] for n in "abc"),
        # 4-6: moments about the proximal joint of the distal chain (the reaction passes through it)
        T1 + weights("abc", "J1") - h_dot("abc", "J1"),
        T2 + weights("bc", "J2") - h_dot("bc", "J2"),
        T3 + weights("c", "J3") - h_dot("c", "J3"),
    ]
    unknowns = list(T) + list(al)
    A, Bneg = sm.linear_eq_to_matrix([sm.expand(r) for r in rows], unknowns)
    A = (-A).applyfunc(lambda c: sm.factor_terms(sm.trigsimp(c)))   # rows written as  A z = B
    B = -Bneg
    x_p = sm.solve(rows[0], xp)[0]

    ms = [P["m_a"], P["m_b"], P["m_c"]]
    com_x = (P["m_h"] * P["x_h"] + sum(m * pos[n][0] for m, n in zip(ms, "abc"))) / mtot
    com_z = (P["m_h"] * P["z_h"] + sum(m * pos[n][1] for m, n in zip(ms, "abc"))) / mtot
    symbols = {"params": P, "q": q, "u": u, "T": T, "F": F, "R": R, "x_p": xp, "phi": ph,
               "omega": w, "alpha": al}
    return HandstandModel(symbols, M, f, A, B, (com_x, com_z), acc,
                          x_p, kane, {"J2": pos["J2"], "J3": pos["J3"], "a": pos["a"], "b": pos["b"],
                                      "c": pos["c"]})


# --------------------------------------------------------------------------------------------------
# numerical functions
# --------------------------------------------------------------------------------------------------

def _lambdify(args, exprs):
    """Vectorised numpy function returning an array ``(len(exprs), *broadcast shape)``."""
    fn = sm.lambdify(args, list(exprs), "numpy", cse=True)

    def call(*values):
        out = fn(*values)
        shape = np.broadcast(*[np.asarray(v) for v in values]).shape
        return np.stack([np.broadcast_to(np.asarray(o, dtype=float), shape) for o in out])
    return call


@lru_cache(maxsize=1)
def _numeric():
    hm = build_handstand()
    S = hm.symbols
    pnames = list(HandstandParameters().as_dict())
    psyms = [S["params"][k] for k in pnames]
    q, u = S["q"], S["u"]
    ph, w, al = S["phi"], S["omega"], S["alpha"]
    rep = dict(zip(list(q) + list(u), list(ph) + list(w)))
    M = me.msubs(hm.mass_matrix, rep)
    f = me.msubs(hm.forcing, rep)
    base = list(ph) + list(w)
    fns = {
        "M": _lambdify(base + psyms, list(M)),
        "f": _lambdify(base + list(S["T"]) + psyms, list(f)),
        "A": _lambdify(base + psyms, list(hm.A)),
        "B": _lambdify(base + [S["F"], S["R"], S["x_p"]] + psyms, list(hm.B)),
        "acc": _lambdify(base + list(al) + psyms, [c for n in "abc" for c in hm.accelerations[n]]),
        "x_p": _lambdify(base + list(S["T"]) + [S["F"], S["R"]] + psyms, [hm.x_p]),
        "com": _lambdify(list(ph) + psyms, list(hm.com)),
        "joints": _lambdify(list(ph) + psyms, [c for k in ("J2", "J3") for c in hm.joints[k]]),
    }
    return fns, pnames


def _p(params: HandstandParameters):
    return [getattr(params, k) for k in _numeric()[1]]


def accelerations(phi, omega, T, params: HandstandParameters = HandstandParameters()) -> np.ndarray:
    """Forward dynamics: ``phi''`` (rad/s^2) from ``phi, phi'`` (rad, rad/s) and ``T`` (N m), each
    ``(3,)`` or ``(3, n)``, by Kane's equations."""
    fns, _ = _numeric()
    phi, omega, T = (np.asarray(v, dtype=float) for v in (phi, omega, T))
    M = fns["M"](*phi, *omega, *_p(params))
    f = fns["f"](*phi, *omega, *T, *_p(params))
    shape = M.shape[1:]
    M = np.moveaxis(M.reshape((3, 3) + shape), (0, 1), (-2, -1))
    f = np.moveaxis(f.reshape((3,) + shape), 0, -1)
    return np.moveaxis(np.linalg.solve(M, f[..., None])[..., 0], -1, 0)


@dataclass
class PDControl:
    """Joint torques that track a target posture: ``T_i = kp_i (q_i* - q_i) + kd_i (q_i*' - q_i')``
    on the relative joint angles ``q = (phi_a, phi_b - phi_a, phi_c - phi_b)`` (wrist relative to
    the flat hand, shoulder, hip; rad), plus the static torque of the target posture as
    feed-forward.  ``target(t)`` returns ``(phi*, phi*')`` as ``(3,)`` arrays (rad, rad/s).
    Gains in N m/rad and N m s/rad.  It only *makes* torques for the forward simulation; the
    inverse dynamics knows nothing of it."""

    target: object
    kp: tuple = (1500.0, 800.0, 300.0)
    kd: tuple = (150.0, 60.0, 20.0)
    params: HandstandParameters = field(default_factory=HandstandParameters)

    def __call__(self, t, phi, omega) -> np.ndarray:
        ps, ws = self.target(t)
        rel = np.array([[1, 0, 0], [-1, 1, 0], [0, -1, 1]], dtype=float)
        e, ed = rel @ (ps - phi), rel @ (ws - omega)
        return static_torques(ps, self.params) + np.asarray(self.kp) * e + np.asarray(self.kd) * ed


def static_torques(phi, params: HandstandParameters = HandstandParameters()) -> np.ndarray:
    """Joint torques (N m) that hold posture ``phi`` still, by statics: each torque carries the
    weight moment of everything distal to its joint, ``T3 = m_c g c1 cos phi_c`` and so on."""
    pa, pb, pc = phi
    P = params
    g = P.g
    T3 = P.m_c * g * P.c1 * np.cos(pc)
    T2 = P.m_b * g * P.b1 * np.cos(pb) + P.m_c * g * (P.b2 * np.cos(pb) + P.c1 * np.cos(pc))
    T1 = (P.m_a * g * P.a1 * np.cos(pa) + (P.m_b + P.m_c) * g * P.a2 * np.cos(pa)
          + P.m_b * g * P.b1 * np.cos(pb) + P.m_c * g * (P.b2 * np.cos(pb) + P.c1 * np.cos(pc)))
    return np.array([T1, T2, T3])


def press_to_handstand(duration: float = 3.0, start=(75.0, 100.0, 125.0), sway_deg: float = 1.0,
                       sway_hz: float = 1.0):
    """Target posture (deg in ``start``; returns rad): from an arched lean (arms 15 deg forward of
    vertical, trunk and legs behind it) smoothly (quintic ramp, 0.3-1.8 s) to the straight
    handstand, then a small sway of ``sway_deg`` about it at ``sway_hz`` so that the last second
    has angular accelerations at ``phi ~ 90 deg``.  Returns ``target(t) -> (phi*, phi*')``."""
    p0 = np.radians(np.asarray(start, dtype=float))
    p1 = np.full(3, np.pi / 2)
    t0, t1 = 0.3, 1.8
    amp = np.radians(sway_deg) * np.array([0.5, -0.5, 1.0])
    om = 2 * np.pi * sway_hz

    def target(t):
        s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        r = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        dr = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / (t1 - t0) if 0.0 < s < 1.0 else 0.0
        sw = np.sin(om * (t - t1)) if t > t1 else 0.0
        dsw = om * np.cos(om * (t - t1)) if t > t1 else 0.0
        return p0 + (p1 - p0) * r + amp * sw, (p1 - p0) * dr + amp * dsw
    return target


def simulate(torque, t, phi0, omega0=(0.0, 0.0, 0.0), params: HandstandParameters = HandstandParameters(),
             rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    """Forward simulation driven by the known torques ``torque(t, phi, omega) -> (T1, T2, T3)``
    (N m; a function of time alone is fine too).  Integrates Kane's equations with scipy's DOP853
    and reports at the times ``t`` (s): the angles, angular velocities and accelerations (rad,
    rad/s, rad/s^2), the torques actually applied, and the force plate (:func:`force_plate`)."""
    def rhs(tt, x):
        T = np.asarray(torque(tt, x[:3], x[3:]), dtype=float)
        return np.concatenate([x[3:], accelerations(x[:3], x[3:], T, params)])

    t = np.asarray(t, dtype=float)
    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate([phi0, omega0]).astype(float), method="DOP853",
                    t_eval=t, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"handstand simulation failed: {sol.message}")
    phi, omega = sol.y[:3], sol.y[3:]
    T = np.column_stack([torque(tt, phi[:, k], omega[:, k]) for k, tt in enumerate(t)])
    alpha = accelerations(phi, omega, T, params)
    data = {"t": t}
    for i, n in enumerate(ANGLES):
        data[n] = phi[i]
        data["d" + n] = omega[i]
        data["dd" + n] = alpha[i]
    for i, n in enumerate(TORQUES):
        data[n] = T[i]
    data.update(force_plate(phi, omega, alpha, T, params))
    com = _numeric()[0]["com"](*phi, *_p(params))
    data["com_x"], data["com_z"] = com
    return pd.DataFrame(data)


def force_plate(phi, omega, alpha, T, params: HandstandParameters = HandstandParameters()) -> dict:
    """What a force plate under the hand would read: horizontal ``F`` and vertical ``R`` (N) from
    the mass centres' accelerations (Newton for the whole body), and the centre of pressure
    ``x_p`` (m) from the hand's moment balance about the wrist (row 1)."""
    fns, _ = _numeric()
    p = _p(params)
    a = fns["acc"](*phi, *omega, *alpha, *p)
    ms = (params.m_a, params.m_b, params.m_c)
    F = sum(m * a[2 * i] for i, m in enumerate(ms))
    R = params.mass * params.g + sum(m * a[2 * i + 1] for i, m in enumerate(ms))
    x_p = fns["x_p"](*phi, *omega, *T, F, R, *p)[0]
    return {"F": F, "R": R, "x_p": x_p}


def coefficients(phi, omega, F, R, x_p, params: HandstandParameters = HandstandParameters()):
    """The six rows ``A z = B`` at every sample: ``A (n, 6, 6)``, ``B (n, 6)`` (rows in N m and N,
    see the module docstring)."""
    fns, _ = _numeric()
    p = _p(params)
    phi, omega = np.atleast_2d(phi), np.atleast_2d(omega)
    F, R, x_p = (np.asarray(v, dtype=float) for v in (F, R, x_p))
    A = fns["A"](*phi, *omega, *p)
    B = fns["B"](*phi, *omega, F, R, x_p, *p)
    n = A.shape[-1]
    return np.moveaxis(A.reshape(6, 6, n), -1, 0), np.moveaxis(B.reshape(6, n), -1, 0)


def solve_exact(phi, omega, F, R, x_p, params: HandstandParameters = HandstandParameters()) -> dict:
    """(i) the exactly determined system, solved sample by sample: ``T (3, n)`` (N m), ``alpha
    (3, n)`` (rad/s^2) and the condition number ``cond (n,)`` of ``A``."""
    A, B = coefficients(phi, omega, F, R, x_p, params)
    z = np.linalg.solve(A, B[..., None])[..., 0]
    return {"T": z[:, :3].T, "alpha": z[:, 3:].T, "cond": np.linalg.cond(A)}


def solve_least_squares(phi, omega, F, R, x_p, e, params: HandstandParameters = HandstandParameters(),
                        weight: float = 1.0) -> dict:
    """(ii) the over-determined system: the six rows plus ``A44 phi_a'' = A44 e1``,
    ``A55 phi_b'' = A55 e2``, ``A66 phi_c'' = A66 e3`` (``e (3, n)`` video estimates of the
    angular accelerations, rad/s^2), solved by ``numpy.linalg.lstsq`` sample by sample.
    ``weight`` multiplies the three extra rows (1 is the source's choice).  Returns ``T``,
    ``alpha``, ``cond`` (of the 9 x 6 matrix) and ``residual`` (the 9 row residuals, ``(9, n)``)."""
    A, B = coefficients(phi, omega, F, R, x_p, params)
    n = A.shape[0]
    e = np.atleast_2d(e)
    T = np.empty((3, n))
    al = np.empty((3, n))
    cond = np.empty(n)
    res = np.empty((9, n))
    for k in range(n):
        extra = np.zeros((3, 6))
        rhs = np.zeros(3)
        for j in range(3):
            d = A[k, 3 + j, 3 + j]
            extra[j, 3 + j] = weight * d
            rhs[j] = weight * d * e[j, k]
        Ak = np.vstack([A[k], extra])
        Bk = np.concatenate([B[k], rhs])
        z = np.linalg.lstsq(Ak, Bk, rcond=None)[0]
        T[:, k], al[:, k] = z[:3], z[3:]
        cond[k] = np.linalg.cond(Ak)
        res[:, k] = Ak @ z - Bk
    return {"T": T, "alpha": al, "cond": cond, "residual": res}


def video_kinematics(t, phi_measured, sigma: float):
    """Smooth noisy angles ``phi_measured (3, n)`` (rad) sampled at ``t`` (s) with quintic smoothing
    splines (``scipy.interpolate.UnivariateSpline``, ``k = 5``, smoothing ``s = n sigma^2`` for a
    noise of standard deviation ``sigma`` rad) and differentiate them: returns ``phi, omega, e``
    (rad, rad/s, rad/s^2), each ``(3, n)``, ``e`` being the video estimate of ``phi''``."""
    t = np.asarray(t, dtype=float)
    out = np.empty((3, 3, len(t)))
    for i in range(3):
        sp = UnivariateSpline(t, phi_measured[i], k=5, s=len(t) * sigma ** 2)
        for d in range(3):
            out[d, i] = sp.derivative(d)(t) if d else sp(t)
    return out[0], out[1], out[2]


def measure(sim: pd.DataFrame, rng, sigma_angle: float = np.radians(0.5), sigma_force: float = 3.0,
            sigma_cop: float = 0.002) -> dict:
    """Noisy "measurements" of a simulated handstand: video angles (noise ``sigma_angle`` rad,
    smoothed by :func:`video_kinematics`) and force plate ``F, R`` (``sigma_force`` N) and ``x_p``
    (``sigma_cop`` m), Gaussian and independent, drawn from ``rng``.  Returns the arrays the two
    solvers take: ``phi, omega, e, F, R, x_p``."""
    t = sim.t.to_numpy()
    phi_true = sim[list(ANGLES)].to_numpy().T
    phi_m = phi_true + rng.normal(0.0, sigma_angle, phi_true.shape)
    phi, omega, e = video_kinematics(t, phi_m, sigma_angle)
    F = sim.F.to_numpy() + rng.normal(0.0, sigma_force, len(t))
    R = sim.R.to_numpy() + rng.normal(0.0, sigma_force, len(t))
    x_p = sim.x_p.to_numpy() + rng.normal(0.0, sigma_cop, len(t))
    return {"phi": phi, "omega": omega, "e": e, "F": F, "R": R, "x_p": x_p}
