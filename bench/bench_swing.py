"""Benchmark: one right-hand-side call and one 1.5 s swing, fast path against the naive path.

Same model (base, angle drive, hand friction and shoulder damping on), same technique, same
initial state, same tolerances (rtol = atol = 1e-9) for both paths:

- fast: :func:`gymbar.core.simulate.simulate` (numba code generated from the SymPy model, compiled
  Dormand-Prince 5(4) loop, outputs landed on exactly);
- naive: ``sympy.lambdify`` of the same mass matrix, forcing and markers, ``numpy.linalg.solve``,
  the friction loop solved with the same formula in Python, and ``scipy.integrate.solve_ivp``
  (RK45, the same Dormand-Prince pair) with ``t_eval``.

Checks that both give the same marker trajectories within 1e-6 m, then prints ``name: value``
lines.  Run: ``.venv/bin/python bench/bench_swing.py`` (or ``make bench``).
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import timeit

import numpy as np
import sympy as sm
from scipy.integrate import solve_ivp
from scipy.interpolate import PPoly

from gymbar.core.codegen import compiled_model
from gymbar.core.technique import Technique, bottom_time, hanging_start, joint_angles
from gymbar.core.model import ModelOptions, build_model
from gymbar.core.parameters import example_model, model_parameters, parameter_vector
from gymbar.core.simulate import simulate
from gymbar.core.channels import Channels

RTOL = ATOL = 1e-9
DURATION = 1.5
RATE = 200.0


def setup():
    params = model_parameters(example_model())
    tech = Technique(theta0=np.pi - 0.2, omega0=-0.3, shoulder=0.3, hip=0.4, timing=0.0)
    tb = bottom_time(params, tech)
    phi_s, phi_h = joint_angles(tech, tb)
    ch = Channels.from_functions(["phi_s", "phi_h"], [phi_s, phi_h], -0.1, 3.0)
    t0 = tb - 1.0
    x0 = simulate(ModelOptions(), params, hanging_start(ModelOptions(), params, tech), np.array([0.0, t0]),
                  ch, rtol=1e-11, atol=1e-12, outputs=False).frame.iloc[-1, 1:].to_numpy()
    t = t0 + np.arange(0.0, DURATION + 0.5 / RATE, 1.0 / RATE)
    return params, ch, x0, t


def naive_path(params):
    """lambdify + numpy: the straightforward way to run the SymPy model."""
    sym = build_model(ModelOptions())
    nch = len(sym.channels)
    inputs = [sym.inputs[c][d] for d in range(3) for c in sym.channels]
    args = sym.q + sym.u + inputs + sym.params + [sym.tau_f]
    M_f = sm.lambdify(args, sym.mass_matrix, cse=True)
    f_f = sm.lambdify(args, sym.forcing, cse=True)
    mk = sm.lambdify(args, [c for name in ("bar", "shoulder", "hip", "ankle") for c in sym.markers[name]], cse=True)
    p = [params[n] for n in sym.param_names]
    P = {n: params[n] for n in sym.param_names}
    n = sym.n
    return sym, nch, M_f, f_f, mk, p, P, n


def naive_rhs_factory(params, ch):
    sym, nch, M_f, f_f, mk, p, P, n = naive_path(params)
    pp = PPoly(ch.c, ch.x)
    pps = [pp, pp.derivative(1), pp.derivative(2)]

    def rhs(t, x):
        s = np.concatenate([q(t) for q in pps])
        a = list(x) + list(s) + p
        M = np.asarray(M_f(*a, 0.0), float)
        f0 = np.asarray(f_f(*a, 0.0), float).ravel()
        fb = np.asarray(f_f(*a, 1.0), float).ravel() - f0
        a0 = np.linalg.solve(M, f0)
        a1 = np.linalg.solve(M, fb)
        F0 = np.array([P["m_bar"] * a0[0] + P["k_bar"] * x[0], P["m_bar"] * a0[1] + P["k_bar"] * x[1] + P["m_bar"] * P["g"]])
        F1 = P["m_bar"] * a1[:2]
        beta = P["mu"] * P["r_bar"] * np.tanh(x[n + 2] / P["friction_eps"])
        qa = 1.0 - beta**2 * F1 @ F1
        qb = 2.0 * beta * F0 @ F1
        N = (-qb + np.sqrt(qb**2 + 4 * qa * (F0 @ F0))) / (2 * qa)
        return np.concatenate([x[n:], a0 - beta * N * a1])

    def markers(t, x):
        s = np.concatenate([q(t) for q in pps])
        return np.asarray(mk(*(list(x) + list(s) + p), 0.0), float)

    return rhs, markers


def cold_start_seconds() -> float:
    """Generate + compile the base model into an empty cache, in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, GYMBAR_CACHE_DIR=tmp)
        code = ("from gymbar.core.codegen import compiled_model; from gymbar.core.model import ModelOptions; "
                "from gymbar.core.simulate import simulate, Channels, initial_state; import numpy as np; "
                "from gymbar.core.parameters import model_parameters, example_model; m = compiled_model(ModelOptions()); "
                "simulate(m, model_parameters(example_model()), initial_state(m, theta_a=1.0), np.linspace(0, 0.1, 5), "
                "Channels.constant(['phi_s', 'phi_h'], [0.0, 0.0]))")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env)
        return time.perf_counter() - t0


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> dict:
    params, ch, x0, t = setup()
    m = compiled_model(ModelOptions())
    pvec = parameter_vector(m.param_names, params)
    cc = ch.select(m.channels)

    # -- one right-hand side call ------------------------------------------------------------
    dx = np.empty(2 * m.n)
    s = np.zeros(3 * len(m.channels) + 1)
    m.module.rhs(t[0], x0, cc.x, cc.c, pvec, dx, s)
    calls = 20000
    rhs_us = min(timeit.repeat(lambda: m.module.rhs(t[0], x0, cc.x, cc.c, pvec, dx, s), number=calls, repeat=5)) / calls * 1e6
    naive_rhs, naive_markers = naive_rhs_factory(params, ch)
    calls_n = 2000
    naive_rhs_us = min(timeit.repeat(lambda: naive_rhs(t[0], x0), number=calls_n, repeat=3)) / calls_n * 1e6
    np.testing.assert_allclose(naive_rhs(t[0], x0), dx, rtol=1e-9, atol=1e-9)

    # -- one 1.5 s swing ---------------------------------------------------------------------
    simulate(m, params, x0, t, ch, rtol=RTOL, atol=ATOL, outputs=False)  # warm (JIT cache load)
    fast_s, fast = best_of(lambda: simulate(m, params, x0, t, ch, rtol=RTOL, atol=ATOL, outputs=False), 7)
    fast_out_s, fast_full = best_of(lambda: simulate(m, params, x0, t, ch, rtol=RTOL, atol=ATOL), 5)
    naive_s, sol = best_of(lambda: solve_ivp(naive_rhs, (t[0], t[-1]), x0, t_eval=t, rtol=RTOL, atol=ATOL), 2)
    assert sol.success, sol.message
    naive_mk = np.array([naive_markers(tt, sol.y[:, k]) for k, tt in enumerate(sol.t)])
    fast_mk = fast_full.markers().to_numpy()[:, 1:]
    diff = float(np.max(np.abs(naive_mk - fast_mk)))
    if diff > 1e-6:
        raise SystemExit(f"marker trajectories differ by {diff:.3g} m > 1e-6 m")
    weight = 60.6 * 9.81
    return {
        "rhs_us": rhs_us,
        "rhs_in_loop_us": fast_s / fast.n_rhs * 1e6,
        "naive_rhs_us": naive_rhs_us,
        "rhs_speedup": naive_rhs_us / rhs_us,
        "swing_ms": fast_s * 1e3,
        "swing_with_outputs_ms": fast_out_s * 1e3,
        "naive_swing_ms": naive_s * 1e3,
        "swing_speedup": naive_s / fast_s,
        "swing_rhs_evals": fast.n_rhs,
        "naive_rhs_evals": int(sol.nfev),
        "max_marker_diff_m": diff,
        "peak_bar_force_bw": float(fast_full.frame["contact_force"].max() / weight),
        "cold_start_s": cold_start_seconds(),
    }


if __name__ == "__main__":
    for key, value in main().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
