"""Simulating swings with the compiled model.

A swing is the integration of ``x = [q, u]`` (see :mod:`gymbar.core.model`) from an initial state,
with the input channels (prescribed joint angles for the angle drive, joint torques for the torque
drive, the active-shoulder rest-point shift ``u_s``) given as piecewise polynomials of time.

Units: SI; angles in rad; time in s.  Output columns are those of
:attr:`gymbar.core.codegen.CompiledModel.output_names` plus the state.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gymbar.core.channels import Channels
from gymbar.core.codegen import CompiledModel, compiled_model
from gymbar.core.markers import TRIAL_COLUMNS
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import parameter_vector


class SimulationError(RuntimeError):
    pass


@dataclass
class Swing:
    """Result of :func:`simulate`: a DataFrame with ``t``, the state, the outputs and the input
    channels' values (prescribed joint angles, torques, ``u_s``)."""

    frame: pd.DataFrame
    status: int
    n_rhs: int

    def markers(self) -> pd.DataFrame:
        return self.frame[list(TRIAL_COLUMNS)]


def _as_model(model) -> CompiledModel:
    if isinstance(model, CompiledModel):
        return model
    if isinstance(model, ModelOptions):
        return compiled_model(model)
    raise TypeError("model must be a CompiledModel or ModelOptions")


def initial_state(model, **values) -> np.ndarray:
    """State vector from named values (``x_b``, ``theta_a``, ``u_theta_a`` ...); the rest zero."""
    m = _as_model(model)
    names = m.state_names
    unknown = set(values) - set(names)
    if unknown:
        raise KeyError(f"unknown state name(s) {sorted(unknown)}; state is {names}")
    return np.array([float(values.get(n, 0.0)) for n in names])


def simulate(model, params: dict, x0, t, inputs: Channels | None = None, rtol: float = 1e-8,
             atol: float = 1e-9, max_steps: int = 2_000_000, outputs: bool = True) -> Swing:
    """Integrate ``model`` from ``x0`` at ``t[0]`` and report at every time of ``t`` (s).

    ``params`` is a name -> value dict (see :func:`gymbar.core.parameters.model_parameters`);
    ``inputs`` must hold every channel of the model (for the angle drive: ``phi_s``, ``phi_h``
    (and ``phi_p``), for the torque drive ``T_s``, ``T_h`` (and ``T_p``); ``u_s`` for the active
    shoulder).  Raises :class:`SimulationError` if the integration fails.
    """
    m = _as_model(model)
    t = np.ascontiguousarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 1 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be a strictly increasing 1-D array of output times (s)")
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.shape != (2 * m.n,):
        raise ValueError(f"x0 must have {2 * m.n} entries {m.state_names}, got shape {x0.shape}")
    ch = (inputs or Channels.empty()).select(m.channels) if m.channels else Channels.empty()
    p = parameter_vector(m.param_names, params)
    X, status, n_rhs = m.module.integrate(t, x0, ch.x, ch.c, p, rtol, atol, max_steps)
    if status != 0:
        why = {1: "too many steps", 2: "step size underflow", 3: "non-finite state"}[status]
        raise SimulationError(f"integration of model {m.options.key!r} failed ({why}) "
                              f"at t = {t[np.isfinite(X[:, 0])][-1]:.4f} s")
    data = {"t": t}
    for i, name in enumerate(m.state_names):
        data[name] = X[:, i]
    if outputs:
        Y = m.module.evaluate(t, X, ch.x, ch.c, p)
        for i, name in enumerate(m.output_names):
            data[name] = Y[:, i]
        if m.channels:
            values = ch(t)
            for j, name in enumerate(m.channels):
                data.setdefault(name, values[:, j])
    return Swing(pd.DataFrame(data), status, int(n_rhs))


def simulate_arrays(model: CompiledModel, p: np.ndarray, x0: np.ndarray, t: np.ndarray, ch: Channels,
                    rtol: float = 1e-7, atol: float = 1e-9, max_steps: int = 200_000, dense: bool = False,
                    steps: np.ndarray | None = None, record: bool = False):
    """Lean path for fitting: returns ``(X, Y, status)`` as arrays (state and outputs at ``t``),
    with ``p`` a parameter vector in ``model.param_names`` order and ``ch`` already in
    ``model.channels`` order.  ``Y[:, :8]`` are the marker coordinates.  No DataFrame, no checks.
    ``dense``: the integrator takes its own steps and interpolates the outputs (its 4th-order dense
    output) instead of landing a step on every output time: far fewer steps for dense outputs.
    With ``dense``, ``steps`` (s) are step sizes to take instead, without error control (the
    integrator's ``integrate_steps``: a smooth function of ``p`` and ``x0``), and ``record`` returns
    ``(X, Y, status, steps_taken)`` (``None`` without ``dense``)."""
    if dense:
        h = np.empty(0) if steps is None else np.asarray(steps, float)
        X, status, _, taken = model.module.integrate_steps(t, x0, ch.x, ch.c, p, rtol, atol, max_steps, h)
    else:
        X, status, _ = model.module.integrate(t, x0, ch.x, ch.c, p, rtol, atol, max_steps)
        taken = None
    Y = model.module.evaluate(t, X, ch.x, ch.c, p) if status == 0 else None
    return (X, Y, status, taken) if record else (X, Y, status)
