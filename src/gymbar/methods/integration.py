"""Fixed-step integrators against the adaptive one, on the compiled swing model.

The methods chapter (``book/09_methods.ipynb``) asks why the choice of integrator matters.  This
module runs the *same* right-hand side (the numba ``rhs`` of :mod:`gymbar.core.codegen`, derived from
:mod:`gymbar.core.model`) through

* ``"euler"``: explicit Euler, ``x_{n+1} = x_n + h f(t_n, x_n)`` (first order, 1 rhs per step);
* ``"semi_implicit"``: semi-implicit (symplectic-style) Euler: the speeds are advanced first,
  ``u_{n+1} = u_n + h u'(t_n, q_n, u_n)``, then the coordinates with the *new* speeds,
  ``q_{n+1} = q_n + h u_{n+1}`` (first order, 1 rhs per step).  It is symplectic for a separable
  Hamiltonian with a constant mass matrix; the swing's mass matrix depends on ``q``, so here it is
  only "nearly" so;
* ``"rk4"``: the classical fourth-order Runge-Kutta method (4 rhs per step);
* the adaptive Dormand-Prince 5(4) of the compiled module (``module.integrate``), which is also the
  reference at a tight tolerance.

Units: SI (s, m, rad, J).  Step sizes ``h`` in s.  The *error* of a run is the largest distance
(m) over the output times between its ankle marker and the reference's: the feet are the point of
the body that moves farthest, and a metre is a unit a reader can judge.  *Energy drift* is the
largest ``|E(t) - E(0)|`` (J) over the output times of a conservative case, where it would be zero
for the exact solution.  *Cost* is counted in right-hand-side evaluations (deterministic); wall
times are measured only by ``bench/bench_integration.py``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numba import njit

from gymbar.core import inverse
from gymbar.core.codegen import CompiledModel, compiled_model
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import example_model, model_parameters, parameter_vector
from gymbar.core.simulate import initial_state
from gymbar.core.channels import Channels

__all__ = ["SwingCase", "conservative_case", "fixed_step", "adaptive", "reference", "run_errors",
           "error_table", "adaptive_table", "observed_order", "cost_to_reach", "METHODS",
           "RHS_PER_STEP"]

METHODS = ("euler", "semi_implicit", "rk4")
RHS_PER_STEP = {"euler": 1, "semi_implicit": 1, "rk4": 4}
_CODE = {"euler": 0, "semi_implicit": 1, "rk4": 2}
_ANKLE = (6, 7)      # columns of the ankle marker in the compiled module's outputs
_ENERGY = 8          # column of the energy


@dataclass
class SwingCase:
    """One initial-value problem of the compiled swing model: integrate ``x0`` from ``t = 0`` to
    ``duration`` (s), reporting every ``dt_out`` (s)."""

    model: CompiledModel
    p: np.ndarray
    x0: np.ndarray
    channels: Channels
    duration: float
    dt_out: float

    @property
    def t_out(self) -> np.ndarray:
        n = int(round(self.duration / self.dt_out))
        return np.arange(n + 1) * self.dt_out


def conservative_case(theta0: float = np.pi - 0.35, duration: float = 2.0, dt_out: float = 0.01,
                      mu: float = 0.0, b_s: float = 0.0) -> SwingCase:
    """A giant-swing downswing of the paper's 60.6 kg gymnast (:func:`gymbar.core.parameters.example_model`)
    held straight (angle drive, ``phi_s = phi_h = 0``), released at rest ``theta0`` rad from the
    downward vertical (default 20 deg short of the handstand) with the bar and shoulder statically
    loaded.  With the defaults ``mu = 0`` (no hand friction) and ``b_s = 0`` (no shoulder damping)
    nothing dissipates energy and nothing adds it (the joint angles do not move), so the exact
    solution conserves the energy: any change is the integrator's.  In ``duration = 2`` s the
    body falls through the bottom (about 4 body weights on the bar) and rises on the other side;
    the bar (about 2.4 Hz) and the shoulder spring (about 4.6 Hz) oscillate meanwhile.
    """
    params = model_parameters(example_model(), mu=mu, b_s=b_s)
    m = compiled_model(ModelOptions(drive="angle"))
    weight = (params["m_a"] + params["m_t"] + params["m_l"]) * params["g"]
    x0 = initial_state(m, theta_a=theta0,
                       y_b=-(weight + params["m_bar"] * params["g"]) / params["k_bar"],
                       e=(params["m_t"] + params["m_l"]) * params["g"] / params["k_s"] * np.cos(theta0))
    ch = Channels.constant(["phi_s", "phi_h"], [0.0, 0.0]).select(m.channels)
    return SwingCase(m, parameter_vector(m.param_names, params), x0, ch, duration, dt_out)


@njit
def _fixed(rhs, method, h, n_steps, every, x0, pp_x, pp_c, p, nq, nch):
    """Fixed-step loop; returns the state every ``every`` steps (row 0 is x0)."""
    n = x0.shape[0]
    out = np.empty((n_steps // every + 1, n))
    s = np.zeros(3 * nch + 1)
    x = x0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    out[0] = x
    row = 1
    for i in range(n_steps):
        t = i * h
        if method == 0:
            rhs(t, x, pp_x, pp_c, p, k1, s)
            for j in range(n):
                x[j] += h * k1[j]
        elif method == 1:
            rhs(t, x, pp_x, pp_c, p, k1, s)
            for j in range(nq):
                x[nq + j] += h * k1[nq + j]
            for j in range(nq):
                x[j] += h * x[nq + j]
        else:
            rhs(t, x, pp_x, pp_c, p, k1, s)
            for j in range(n):
                tmp[j] = x[j] + 0.5 * h * k1[j]
            rhs(t + 0.5 * h, tmp, pp_x, pp_c, p, k2, s)
            for j in range(n):
                tmp[j] = x[j] + 0.5 * h * k2[j]
            rhs(t + 0.5 * h, tmp, pp_x, pp_c, p, k3, s)
            for j in range(n):
                tmp[j] = x[j] + h * k3[j]
            rhs(t + h, tmp, pp_x, pp_c, p, k4, s)
            for j in range(n):
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if (i + 1) % every == 0:
            out[row] = x
            row += 1
    return out


def fixed_step(case: SwingCase, method: str, h: float):
    """Integrate ``case`` with a fixed step ``h`` (s) by ``method`` (one of :data:`METHODS`).

    ``h`` must divide the output interval ``case.dt_out`` into a whole number of steps.  Returns
    ``(X, n_rhs)``: the states at ``case.t_out`` (non-finite rows where the run blew up) and the
    number of right-hand-side evaluations.
    """
    if method not in _CODE:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    every = case.dt_out / h
    if abs(every - round(every)) > 1e-9 * every or round(every) < 1:
        raise ValueError(f"step h = {h} s must divide the output interval {case.dt_out} s")
    every = int(round(every))
    n_steps = every * (len(case.t_out) - 1)
    m = case.model
    with np.errstate(all="ignore"):
        X = _fixed(m.module.rhs, _CODE[method], float(h), n_steps, every, case.x0, case.channels.x,
                   case.channels.c, case.p, m.n, len(m.channels))
    return X, n_steps * RHS_PER_STEP[method]


def adaptive(case: SwingCase, rtol: float, atol: float | None = None):
    """The compiled adaptive Dormand-Prince 5(4) at tolerance ``rtol`` (``atol`` defaults to
    ``rtol``).  Returns ``(X, n_rhs)``; raises ``RuntimeError`` if it fails."""
    atol = rtol if atol is None else atol
    X, status, n_rhs = case.model.module.integrate(case.t_out, case.x0, case.channels.x, case.channels.c,
                                                   case.p, rtol, atol, 10_000_000)
    if status != 0:
        raise RuntimeError(f"adaptive integration failed with status {status}")
    return X, int(n_rhs)


def reference(case: SwingCase, rtol: float = 1e-12) -> np.ndarray:
    """Reference solution: the adaptive integrator at ``rtol = atol = 1e-12``."""
    return adaptive(case, rtol)[0]


def _outputs(case: SwingCase, X: np.ndarray) -> np.ndarray:
    return case.model.module.evaluate(case.t_out, X, case.channels.x, case.channels.c, case.p)


def run_errors(case: SwingCase, X: np.ndarray, Y_ref: np.ndarray) -> dict:
    """``error`` (m): largest ankle-marker distance from the reference over the output times
    (``inf`` if the run blew up); ``energy_drift`` (J): largest ``|E - E(0)|``; ``energy_final``
    (J): ``E(T) - E(0)``."""
    if not np.all(np.isfinite(X)):
        return {"error": np.inf, "energy_drift": np.inf, "energy_final": np.inf}
    Y = _outputs(case, X)
    d = np.hypot(Y[:, _ANKLE[0]] - Y_ref[:, _ANKLE[0]], Y[:, _ANKLE[1]] - Y_ref[:, _ANKLE[1]])
    E = Y[:, _ENERGY]
    if not np.all(np.isfinite(d)) or d.max() > 10.0:
        return {"error": np.inf, "energy_drift": np.inf, "energy_final": np.inf}
    return {"error": float(d.max()), "energy_drift": float(np.abs(E - E[0]).max()),
            "energy_final": float(E[-1] - E[0])}


def error_table(case: SwingCase, steps: dict, X_ref: np.ndarray | None = None) -> pd.DataFrame:
    """One row per (method, h) of ``steps = {method: [h, ...]}``: ``error`` (m), ``energy_drift``
    (J), ``energy_final`` (J) and ``n_rhs``."""
    X_ref = reference(case) if X_ref is None else X_ref
    Y_ref = _outputs(case, X_ref)
    rows = []
    for method, hs in steps.items():
        for h in hs:
            X, n_rhs = fixed_step(case, method, h)
            rows.append({"method": method, "h": h, "n_rhs": n_rhs, **run_errors(case, X, Y_ref)})
    return pd.DataFrame(rows)


def adaptive_table(case: SwingCase, rtols, X_ref: np.ndarray | None = None) -> pd.DataFrame:
    """One row per tolerance of the adaptive integrator (``rtol = atol``): ``error``, ``energy_drift``,
    ``energy_final``, ``n_rhs`` as :func:`error_table`."""
    X_ref = reference(case) if X_ref is None else X_ref
    Y_ref = _outputs(case, X_ref)
    rows = []
    for rtol in rtols:
        X, n_rhs = adaptive(case, rtol)
        rows.append({"method": "dopri5 (adaptive)", "rtol": rtol, "n_rhs": n_rhs, **run_errors(case, X, Y_ref)})
    return pd.DataFrame(rows)


def observed_order(h, err) -> float:
    """Least-squares slope of ``log(err)`` against ``log(h)``: the observed order of convergence
    (about 1 for Euler, 4 for RK4 once ``h`` is small enough to be in the asymptotic range)."""
    h = np.asarray(h, dtype=float)
    err = np.asarray(err, dtype=float)
    ok = np.isfinite(err) & (err > 0)
    if ok.sum() < 2:
        raise ValueError("need at least two finite, positive errors")
    return float(np.polyfit(np.log(h[ok]), np.log(err[ok]), 1)[0])


def cost_to_reach(n_rhs, err, target: float) -> float:
    """Right-hand-side evaluations needed for an error of ``target`` (m), interpolated log-log
    between the runs that bracket it; ``nan`` if no run reaches it."""
    n = np.asarray(n_rhs, dtype=float)
    e = np.asarray(err, dtype=float)
    ok = np.isfinite(e) & (e > 0)
    n, e = n[ok], e[ok]
    order = np.argsort(n)
    n, e = n[order], e[order]
    below = np.nonzero(e <= target)[0]
    if below.size == 0:
        return float("nan")
    i = below[0]
    if i == 0:
        return float(n[0])
    # log-log interpolation between run i-1 (above target) and run i (at or below)
    f = (np.log(target) - np.log(e[i - 1])) / (np.log(e[i]) - np.log(e[i - 1]))
    return float(np.exp(np.log(n[i - 1]) + f * (np.log(n[i]) - np.log(n[i - 1]))))


# --------------------------------------------------------------------------------------------------
# angle-driven -> torque-driven: the joint torques an angle-driven swing needs
# --------------------------------------------------------------------------------------------------

def joint_torques(params: dict, t, X, channels: Channels, angle_model: CompiledModel | None = None,
                  torque_model: CompiledModel | None = None):
    """Inverse dynamics of an angle-driven swing: the joint torques ``T_s, T_h`` (N m) that the
    torque-driven model needs to move exactly as the angle-driven one did.

    ``X`` are the angle-driven states at the times ``t`` (s) (``x_b, y_b, theta_a, e`` and their
    speeds), ``channels`` its prescribed ``phi_s, phi_h``.  This wrapper only assembles the motion
    in the torque-driven model's coordinates (the free accelerations from the angle-driven model,
    the joint ones from the prescribed angles) and hands it to :func:`gymbar.core.inverse.joint_torques`,
    which solves the equations ``M(q) q'' = f(q, q', T) + f_b tau_f``, linear in ``T``, at every
    sample (with the friction torque ``tau_f`` of the motion's own contact force).  Four rows have
    no torque in them; their residual (returned, N or N m, largest over the rows) checks that the
    two models are the same mechanics.  Returns ``(T (n, 2), residual (n,))``.
    """
    am = angle_model or compiled_model(ModelOptions(drive="angle"))
    tm = torque_model or compiled_model(ModelOptions(drive="torque"))
    if tuple(tm.q_names[:4]) != tuple(am.q_names) or tuple(tm.channels) != ("T_s", "T_h"):
        raise ValueError("expects the base angle and torque models (x_b, y_b, theta_a, e; T_s, T_h)")
    t = np.asarray(t, dtype=float)
    ch = channels.select(am.channels)
    Y = am.module.evaluate(t, X, ch.x, ch.c, parameter_vector(am.param_names, params))
    ud = Y[:, [am.output_names.index(f"ud_{q}") for q in am.q_names]]
    nf = am.n
    q = np.hstack([X[:, :nf], ch(t)])
    u = np.hstack([X[:, nf:], ch(t, 1)])
    qdd = np.hstack([ud, ch(t, 2)])
    T, residual = inverse.joint_torques(params, t, q, u, qdd, model=tm)
    return T, np.abs(residual).max(axis=1)
