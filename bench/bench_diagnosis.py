"""Benchmark: the diagnosis's wall time, and how it grows with the number of trials and the rate.

- ``diagnosis_s``: the median over three 5-trial, 200 Hz virtual-lab sessions with a real lab's
  errors (one with nothing hidden, one with a nonlinear shoulder, one filtered with bar damping),
  everything included (noise model, base fit, four candidates with their cross-validation and
  null, a second round where a cause was named, the structure tests), on this machine's cores
  (``GYMBAR_WORKERS``, default 2);
- ``diagnosis_growth``: one session with nothing hidden, diagnosed at 2, 5 and 10 trials (200 Hz)
  and at 120 and 240 Hz (5 trials), printed as a small table; and the fitted growth exponents
  ``diagnosis_growth_trials`` (time ~ trials^a) and ``diagnosis_growth_rate`` (time ~ rate^b);
- ``diagnosis_sessions_per_hour``: 3600 / ``diagnosis_s`` on this machine (one diagnosis at a time).

The compiled models are loaded from the cache first (a cold cache adds their one-off compilation,
``cold_start_s`` of ``bench_swing.py``).  Run: ``.venv/bin/python bench/bench_diagnosis.py``.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from gymbar.analysis.diagnosis import diagnose
from gymbar.analysis.fitting import CANDIDATES
from gymbar.core.codegen import compiled_model
from gymbar.core.model import ModelOptions
from gymbar.lab.sessions import SessionSpec, calibrate, effect, make_session
from gymbar.session import read_session


def _warm():
    compiled_model(ModelOptions())
    for cause, spec in CANDIDATES.items():
        compiled_model(ModelOptions(**{cause: spec.law}))
    for a in CANDIDATES:
        for b in CANDIDATES:
            if a < b:
                compiled_model(ModelOptions(**{a: CANDIDATES[a].law, b: CANDIDATES[b].law}))


def _time(spec: SessionSpec, tmp: Path) -> tuple[float, dict]:
    folder = tmp / f"S{spec.seed}_{spec.n_trials}_{int(spec.rate)}"
    make_session(spec, folder)
    session = read_session(folder)
    t0 = time.perf_counter()
    d = diagnose(session, quiet=True)
    return time.perf_counter() - t0, d.result


def main() -> dict:
    _warm()
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        specs = [SessionSpec(seed=901, n_trials=5, rate=200.0, noise=0.002),
                 calibrate(SessionSpec(seed=902, effects=(effect("nonlinear_shoulder", 902),), n_trials=5, rate=200.0,
                                       noise=0.002, uncertainty="none"), [3.0]),
                 calibrate(SessionSpec(seed=903, effects=(effect("bar_damping", 903),), n_trials=5, rate=200.0,
                                       noise=0.002, cutoff=10.0), [3.0])]
        times = []
        for spec in specs:
            seconds, result = _time(spec, tmp)
            times.append(seconds)
            out[f"diagnosis_s_seed{spec.seed}"] = seconds
        out["diagnosis_s"] = float(np.median(times))
        out["diagnosis_sessions_per_hour"] = 3600.0 / out["diagnosis_s"]
        grid = {}
        for n in (2, 5, 10):
            grid[(n, 200)] = _time(SessionSpec(seed=911, n_trials=n, rate=200.0, noise=0.002), tmp)[0]
        for rate in (120, 240):
            grid[(5, rate)] = _time(SessionSpec(seed=911, n_trials=5, rate=float(rate), noise=0.002), tmp)[0]
    rows = ["trials  rate_hz  seconds"] + [f"{n:6d}  {r:7d}  {s:7.1f}" for (n, r), s in sorted(grid.items())]
    out["diagnosis_growth"] = "\n" + "\n".join(rows)
    n = np.array([2, 5, 10])
    out["diagnosis_growth_trials"] = float(np.polyfit(np.log(n), np.log([grid[(k, 200)] for k in n]), 1)[0])
    r = np.array([120, 200, 240])
    out["diagnosis_growth_rate"] = float(np.polyfit(np.log(r), np.log([grid[(5, k)] for k in r]), 1)[0])
    return out


if __name__ == "__main__":
    for key, value in main().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
