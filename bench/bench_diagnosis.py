"""Benchmark: one diagnosis of a 5-trial virtual-lab session (``diagnosis_s``).

The session hides a nonlinear shoulder (signature 3x the 2 mm noise, 200 Hz, raw); the compiled
models are loaded from the cache first (a cold cache adds their one-off compilation, reported by
``bench_swing.py`` as ``cold_start_s``).  Run: ``.venv/bin/python bench/bench_diagnosis.py``.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from gymbar.core.codegen import compiled_model
from gymbar.analysis.diagnosis import CANDIDATES, diagnose
from gymbar.session import read_session
from gymbar.lab.sessions import SessionSpec, magnitude_for_signature, make_session
from gymbar.core.model import ModelOptions


def main() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        magnitude = magnitude_for_signature("nonlinear_shoulder", 3.0, 0.002, 101)
        make_session(SessionSpec(seed=101, effect="nonlinear_shoulder", magnitude=magnitude, n_trials=5),
                     Path(tmp) / "S")
        session = read_session(Path(tmp) / "S")
        for cause in ((),) + tuple((c,) for c in CANDIDATES):
            compiled_model(ModelOptions.with_extensions(cause))
        t0 = time.perf_counter()
        d = diagnose(session, quiet=True)
        seconds = time.perf_counter() - t0
    return {"diagnosis_s": seconds, "diagnosis_trials": len(d.trials),
            "diagnosis_causes": ",".join(d.result["causes"]) or "none"}


if __name__ == "__main__":
    for key, value in main().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
