"""From marker positions to what the model needs: marker names, line angles, joint angles, splines.

The four markers of a swing are the bar centre, the shoulder, the hip and the ankle (the order of
the session contract's columns).  The *marker lines* are arm (bar -> shoulder), torso (shoulder ->
hip) and legs (hip -> ankle); the angles follow :mod:`gymbar.core.model`: absolute angles
counter-clockwise from the downward vertical (a direction ``(sin a, -cos a)`` has angle ``a``), and
joint angles are the differences of the absolute angles of the lines they join (shoulder: arm line
-> torso line; hip: torso line -> leg line).  Units: m, s, rad.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline

__all__ = ["MARKERS", "MARKER_COLUMNS", "TRIAL_COLUMNS", "line_angle", "wrap_relative", "marker_lines",
           "lsq_spline", "knot_spline"]

MARKERS = ("bar", "shoulder", "hip", "ankle")
#: the eight marker coordinates, in the contract's order
MARKER_COLUMNS = tuple(f"{m}_{c}" for m in MARKERS for c in ("x", "y"))
#: the columns of a trial file: time, then the marker coordinates
TRIAL_COLUMNS = ("t",) + MARKER_COLUMNS


def line_angle(dx, dy) -> np.ndarray:
    """Absolute angle (rad) from the downward vertical of the directions ``(dx, dy)``, unwrapped."""
    return np.unwrap(np.arctan2(dx, -dy))


def wrap_relative(a) -> np.ndarray:
    """A relative angle series (rad) brought to ``(-pi, pi]`` at its first sample, continuous after."""
    a = np.asarray(a, float)
    return a - 2 * np.pi * np.round(a[0] / (2 * np.pi))


def marker_lines(M) -> dict:
    """Line angles and joint angles of a marker array ``M`` (n x 8, :data:`MARKER_COLUMNS` order):
    ``theta_a, theta_t, theta_l`` (arm, torso and leg lines), ``phi_s, phi_h`` (shoulder and hip
    joint angles) and the line lengths ``arm, torso, legs`` (m)."""
    M = np.asarray(M, float)
    B, S, H, K = M[:, 0:2], M[:, 2:4], M[:, 4:6], M[:, 6:8]
    th_a, th_t, th_l = line_angle(*(S - B).T), line_angle(*(H - S).T), line_angle(*(K - H).T)
    return {"theta_a": th_a, "theta_t": th_t, "theta_l": th_l,
            "phi_s": wrap_relative(th_t - th_a), "phi_h": wrap_relative(th_l - th_t),
            "arm": np.hypot(*(S - B).T), "torso": np.hypot(*(H - S).T), "legs": np.hypot(*(K - H).T)}


def lsq_spline(t, y, spacing: float = 0.05, k: int = 5) -> BSpline:
    """Least-squares spline of degree ``k`` through samples ``y(t)`` with interior knots every
    ``spacing`` s (evenly spread over the span)."""
    t = np.asarray(t, float)
    n_int = max(int(np.floor((t[-1] - t[0]) / spacing)), 1)
    interior = np.linspace(t[0], t[-1], n_int + 1)[1:-1]
    knots = np.concatenate([[t[0]] * (k + 1), interior, [t[-1]] * (k + 1)])
    return make_lsq_spline(t, np.asarray(y, float), knots, k=k)


def knot_spline(t, y, n_knots: int, k: int = 5) -> BSpline:
    """Least-squares spline of degree ``k`` with ``n_knots`` knots evenly spaced in time, the two
    ends included (the kip paper's 20-knot quintic splines)."""
    t = np.asarray(t, float)
    knots = np.linspace(t[0], t[-1], n_knots)
    full = np.concatenate([[t[0]] * k, knots, [t[-1]] * k])
    return make_lsq_spline(t, np.asarray(y, float), full, k=k)


def spline_basis(t, spacing: float = 0.05, k: int = 5):
    """The knots and the design matrix (n x n_coef) of degree-``k`` B-splines with interior knots
    every ``spacing`` s over the span of ``t`` (as :func:`lsq_spline`)."""
    t = np.asarray(t, float)
    n_int = max(int(np.floor((t[-1] - t[0]) / spacing)), 1)
    interior = np.linspace(t[0], t[-1], n_int + 1)[1:-1]
    knots = np.concatenate([[t[0]] * (k + 1), interior, [t[-1]] * (k + 1)])
    return knots, BSpline.design_matrix(t, knots, k).toarray()


def smoother(t, y, spacing: float = 0.05, k: int = 5, lam: float | None = None, order: int = 3,
             ends: float = 0.1):
    """A least-squares spline of ``y(t)`` (degree ``k``, knots every ``spacing`` s) whose ends are
    tamed: the coefficients minimise ``|y - B c|^2 + lam |D c|^2`` with ``D`` the ``order``-th
    differences of the coefficients whose support starts (or ends) within ``ends`` s of the span's
    first (last) sample.
    A plain least-squares spline lets the few noisy samples at an end set its derivatives (a joint
    angle's second derivative at a trial's first frame is otherwise noise, and drives the model's
    joints); a penalty over the whole span would also round every fast movement inside it, the same
    way in every trial, a bias a candidate could take for an effect.  ``lam=None`` chooses it by
    generalised cross-validation.  Returns ``(BSpline, lam, hat)`` with ``hat`` the linear map
    (n_coef x n) from samples to coefficients."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    knots, B = spline_basis(t, spacing, k)
    m = B.shape[1]
    D = np.diff(np.eye(m), n=order, axis=0)
    # a difference row touches coefficients j..j+order; the support of coefficient j is
    # [knots[j], knots[j+k+1]]: keep the rows whose coefficients all start near the first frame,
    # or all end near the last
    near = np.array([(knots[j + order] < t[0] + ends) or (knots[j + k + 1] > t[-1] - ends)
                     for j in range(m - order)])
    D = D[near] if near.any() else D[:0]
    BtB, DtD = B.T @ B, D.T @ D
    scale = np.trace(BtB) / max(np.trace(DtD), 1e-300) if len(D) else 1.0

    def solve(lam_):
        A = BtB + lam_ * DtD
        hat = np.linalg.solve(A, B.T)
        return hat, hat @ y

    if lam is None:
        n = len(t)
        best = None
        for rel in np.geomspace(1e-8, 1e1, 28):
            hat, c = solve(rel * scale)
            rss = float(np.sum((B @ c - y) ** 2))
            edf = float(np.trace(B @ hat))
            gcv = n * rss / max(n - edf, 1.0) ** 2
            if best is None or gcv < best[0]:
                best = (gcv, rel * scale)
        lam = best[1]
    hat, c = solve(lam)
    return BSpline(knots, c, k), float(lam), hat
