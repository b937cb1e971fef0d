"""Benchmark: wall time of the integrators of gymbar.methods.integration on the conservative swing.

Same case as ``book/09_methods.ipynb`` section 1 (2 s giant-swing downswing, straight body, no
friction or damping).  For each method one step size (or tolerance) that gives an ankle error of
about a millimetre or better is timed (best of 5, after a warm-up run that compiles), and the rhs
cost per call is reported.  Prints ``name: value`` lines.  Run:
``.venv/bin/python bench/bench_integration.py`` (or ``make bench`` once wired into run_all.py).
"""
from __future__ import annotations

import timeit

from gymbar.methods import integration as ig

RUNS = {"euler_h20us": ("euler", 2e-5), "semi_implicit_h100us": ("semi_implicit", 1e-4),
        "rk4_h10ms": ("rk4", 1e-2), "rk4_h1ms": ("rk4", 1e-3)}


def main() -> dict:
    case = ig.conservative_case()
    x_ref = ig.reference(case)
    y_ref = case.model.module.evaluate(case.t_out, x_ref, case.channels.x, case.channels.c, case.p)
    out = {}
    for name, (method, h) in RUNS.items():
        X, n_rhs = ig.fixed_step(case, method, h)              # warm-up (compiles)
        t = min(timeit.repeat(lambda: ig.fixed_step(case, method, h), number=1, repeat=5))
        out[f"{name}_error_m"] = ig.run_errors(case, X, y_ref)["error"]
        out[f"{name}_n_rhs"] = n_rhs
        out[f"{name}_wall_s"] = t
        out[f"{name}_us_per_rhs"] = 1e6 * t / n_rhs
    for rtol in (1e-6, 1e-9):
        X, n_rhs = ig.adaptive(case, rtol)
        t = min(timeit.repeat(lambda: ig.adaptive(case, rtol), number=1, repeat=5))
        key = f"dopri5_rtol{rtol:.0e}".replace("-0", "-")
        out[f"{key}_error_m"] = ig.run_errors(case, X, y_ref)["error"]
        out[f"{key}_n_rhs"] = n_rhs
        out[f"{key}_wall_s"] = t
    return out


if __name__ == "__main__":
    for k, v in main().items():
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
