"""Inverse dynamics of the torque-driven swing model: the joint torques a motion needs.

One function, :func:`joint_torques`, serves the book's two uses: the methods chapter's torques of
an angle-driven swing (:func:`gymbar.methods.integration.joint_torques`) and the swing fit's
kinematic start, the torques that give the measured joint accelerations
(:func:`gymbar.analysis.swing_fit.required_torques`).

The torque-driven model (:func:`gymbar.core.model.build_model` with ``drive="torque"``, compiled by
:func:`gymbar.core.codegen.compiled_model`) has the equations of motion

    ``M(q) q'' = f0(q, q', T) + f_b(q) tau_f``,

with ``f0`` linear in the joint torques ``T`` (``T_s``, ``T_h``, and ``T_p`` with the two-segment
torso) and ``tau_f`` the hand-friction torque on the arms.  A joint torque appears only in its own
joint's row (a joint torque is internal: ``+T`` on the distal segment and ``-T`` on the proximal
one cancel in every other generalised force), so the joint rows give the torques and the other
rows (``x_b, y_b, theta_a, e``: the *torque-free rows*) are a consistency check on the motion.

Units: SI (m, s, rad, N, N m).  Coordinates, angles and signs as in :mod:`gymbar.core.model`.
"""
from __future__ import annotations

import numpy as np

from gymbar.core.channels import Channels
from gymbar.core.codegen import CompiledModel, compiled_model
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import parameter_vector

__all__ = ["joint_torques", "torque_free_rows", "GIVEN"]

#: which accelerations of the motion :func:`joint_torques` takes as given
GIVEN = ("all", "joints")


def _model(options: ModelOptions, model: CompiledModel | None) -> CompiledModel:
    m = model if model is not None else compiled_model(options)
    if m.options.drive != "torque":
        raise ValueError(f"inverse dynamics needs the torque drive, got drive={m.options.drive!r}")
    return m


def _torque_channels(m: CompiledModel) -> list[int]:
    return [j for j, c in enumerate(m.channels) if c.startswith("T_")]


def _structure(m: CompiledModel, p: np.ndarray, x: np.ndarray, s: np.ndarray):
    """The mass matrix, the forcing at zero joint torques, the friction column and the torque
    columns ``G`` (the forcing per N m of each joint torque) at one state."""
    n = m.n
    M = np.empty((n, n))
    f0 = np.empty(n)
    fb = np.empty(n)
    tq = _torque_channels(m)
    s = s.copy()
    s[tq] = 0.0
    m.module.mass_forcing(x, s, p, M, f0, fb)
    G = np.empty((n, len(tq)))
    Mj = np.empty((n, n))
    fj = np.empty(n)
    fbj = np.empty(n)
    for col, j in enumerate(tq):
        s1 = s.copy()
        s1[j] = 1.0
        m.module.mass_forcing(x, s1, p, Mj, fj, fbj)
        G[:, col] = fj - f0
    return M, f0, fb, G


def torque_free_rows(options: ModelOptions = ModelOptions(drive="torque"),
                     model: CompiledModel | None = None) -> tuple:
    """Names (in ``q_names`` order) of the rows of the torque-driven model's equations that have no
    joint torque in them: the columns of :func:`joint_torques`' residual (base model:
    ``("x_b", "y_b", "theta_a", "e")``)."""
    m = _model(options, model)
    x = np.zeros(2 * m.n)
    x[list(m.q_names).index("theta_a")] = 0.3
    p = np.ones(len(m.param_names))
    _, _, _, G = _structure(m, p, x, np.zeros(3 * len(m.channels) + 1))
    return tuple(q for q, row in zip(m.q_names, G) if not np.any(row))


def _contact_root(F0, F1, beta):
    """``N = |F0 + F1 tau|`` with ``tau = -beta N``: the positive root of
    ``(1 - beta^2 |F1|^2) N^2 + 2 beta (F0 . F1) N - |F0|^2 = 0`` (as the compiled
    ``accelerations``), evaluated without cancellation.  Arrays over samples; ``F0, F1`` are (n, 2)."""
    F00 = np.einsum("ij,ij->i", F0, F0)
    a = 1.0 - beta**2 * np.einsum("ij,ij->i", F1, F1)
    b = 2.0 * beta * np.einsum("ij,ij->i", F0, F1)
    disc = np.sqrt(b * b + 4.0 * a * F00)
    with np.errstate(divide="ignore", invalid="ignore"):
        pos = np.where(F00 > 0.0, 2.0 * F00 / (b + disc), 0.0)
        neg = (disc - b) / (2.0 * a)
    return np.where(b >= 0.0, pos, neg)


def joint_torques(params: dict, t, q, u, ud, channels: Channels | None = None,
                  options: ModelOptions = ModelOptions(drive="torque"), *,
                  model: CompiledModel | None = None, given: str = "all"):
    """Inverse dynamics: the joint torques (N m) that make the torque-driven model move along a
    given motion, and the residual of the equations that have no torque in them.

    Parameters
    ----------
    params : dict
        every parameter of the model by name (:func:`gymbar.core.parameters.model_parameters`;
        extra names, e.g. the generators', are ignored).
    t : array (n,) or None
        times of the samples (s); used only to evaluate ``channels``.
    q, u, ud : arrays (n, nq)
        coordinates (m, rad), their rates (m/s, rad/s) and accelerations (m/s^2, rad/s^2) along
        the motion, every coordinate of the torque-driven model in its ``q_names`` order (base
        model: ``x_b, y_b, theta_a, e, phi_s, phi_h``).  One-dimensional arrays are one sample.
        Angles as in :mod:`gymbar.core.model`: absolute ``theta_a`` counter-clockwise from the
        downward vertical, joint angles ``phi_s`` (arm line -> torso), ``phi_h`` (torso -> legs).
    channels : Channels, optional
        the model's input channels other than the joint torques (``u_s`` of the active shoulder);
        not needed for the base model.  Joint-torque channels in it are ignored.
    options, model
        the torque-driven model (``model``, a compiled model, overrides ``options``).
    given : ``"all"`` or ``"joints"``
        which of the accelerations ``ud`` are the motion's.

        ``"all"`` (inverse dynamics proper): every acceleration is given.  The hand-friction
        torque ``tau_f = -mu r N tanh(theta_a' / friction_eps)`` is computed from the contact
        force ``N`` that the given bar acceleration implies (the force of the hands on the bar from
        the bar's own equation, ``N = |m_bar a_B + k_bar r_B + m_bar g y|`` plus the bar damping if
        modelled), so no iteration is needed; the joint rows give ``T``, and the torque-free rows'
        residual says how far the motion is from one the model can make (zero, to rounding, for a
        motion of the model itself).

        ``"joints"``: only the joint accelerations are given (those of the other coordinates are
        ignored and may be NaN); the bar, arm and shoulder-elongation accelerations are the
        model's response, solved from the torque-free rows together with the friction loop (the
        contact force depends on the bar acceleration, which depends on ``tau_f``; the loop is a
        quadratic in ``N``, solved exactly as in the compiled ``accelerations``).  The torques
        are then exactly those with which the forward model gives the prescribed joint
        accelerations, and the residual is zero to rounding.  This is the swing fit's use: a
        measured bar and arm acceleration is too noisy to be imposed.

    Returns
    -------
    T : array (n, n_joints)
        the joint torques in the model's channel order (``T_s``, ``T_h``; ``T_p`` with the
        two-segment torso), N m.  A joint torque acts ``+T`` on the distal segment and ``-T`` on
        the proximal one (``T_s`` on the torso from the arms, ``T_h`` on the legs from the torso),
        so a positive torque drives its joint angle positive (counter-clockwise).
    residual : array (n, n_free)
        ``M q'' - f(q, q', T, tau_f)`` of the torque-free rows (:func:`torque_free_rows`, base
        model ``x_b, y_b, theta_a, e``), i.e. the generalised force (N for ``x_b, y_b, e``, N m for
        ``theta_a``) missing for the given motion to obey the model.  No choice of joint torques
        changes it: it is the motion's inconsistency with the model (an angle-driven swing of the
        same mechanics, a measured or splined motion), not an error of the solution.
    """
    if given not in GIVEN:
        raise ValueError(f"given must be one of {GIVEN}, got {given!r}")
    m = _model(options, model)
    nq = m.n
    q, u, ud = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, u, ud))
    n = q.shape[0]
    for name, a in (("q", q), ("u", u), ("ud", ud)):
        if a.shape != (n, nq):
            raise ValueError(f"{name} must have shape ({n}, {nq}) (columns {m.q_names}), got {a.shape}")
    if tuple(m.q_names[:2]) != ("x_b", "y_b"):
        raise ValueError(f"expects the bar coordinates first, got {m.q_names}")
    p = parameter_vector(m.param_names, params)
    mod = m.module
    nch = len(m.channels)
    tq = _torque_channels(m)
    others = [j for j in range(nch) if j not in tq]
    S = np.zeros((n, 3 * nch + 1))
    if others:
        if channels is None or t is None:
            raise ValueError(f"the model has input channels {[m.channels[j] for j in others]}: give channels and t")
        ch = channels.select([m.channels[j] for j in others])
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        for d in range(3):
            S[:, [d * nch + j for j in others]] = np.reshape(ch(tt, d), (n, len(others)))

    # the equations at every sample: M q'' = f0 + G T + fb tau_f
    M = np.empty((n, nq, nq))
    f0 = np.empty((n, nq))
    fb = np.empty((n, nq))
    G = np.empty((n, nq, len(tq)))
    rest = np.empty((n, 3))
    r3 = np.empty(3)
    for k in range(n):
        x = np.concatenate([q[k], u[k]])
        M[k], f0[k], fb[k], G[k] = _structure(m, p, x, S[k])
        mod.bar_rest(x, S[k], p, r3)
        rest[k] = r3
    free = ~np.any(G != 0.0, axis=(0, 2))           # rows no joint torque enters
    rows = ~free
    if rows.sum() != len(tq):
        raise ValueError(f"expected one row per joint torque, found {rows.sum()} for {len(tq)} torques")
    beta = p[mod.IDX_MU] * p[mod.IDX_R] * np.tanh(u[:, mod.IDX_THETA] / p[mod.IDX_EPS])

    acc = ud.copy()
    if given == "all":
        F = rest[:, 2:3] * acc[:, :2] + rest[:, :2]
        tau = -beta * np.hypot(F[:, 0], F[:, 1])
    else:
        # the free accelerations a_F = a0 + a1 tau_f from the torque-free rows, then the friction loop
        fi, ji = np.nonzero(free)[0], np.nonzero(rows)[0]
        if not (free[0] and free[1]):
            raise ValueError("the bar coordinates must be free for given='joints'")
        MFF = M[:, fi][:, :, fi]
        MFJ = M[:, fi][:, :, ji]
        rhs0 = f0[:, fi] - np.einsum("kij,kj->ki", MFJ, acc[:, ji])
        sol = np.linalg.solve(MFF, np.stack([rhs0, fb[:, fi]], axis=2))
        a0, a1 = sol[:, :, 0], sol[:, :, 1]
        F0 = rest[:, 2:3] * a0[:, :2] + rest[:, :2]
        F1 = rest[:, 2:3] * a1[:, :2]
        tau = -beta * _contact_root(F0, F1, beta)
        acc[:, fi] = a0 + a1 * tau[:, None]

    lhs = np.einsum("kij,kj->ki", M, acc) - f0 - fb * tau[:, None]
    T = np.linalg.solve(G[:, rows, :], lhs[:, rows, None])[:, :, 0]
    return T, lhs[:, free]
