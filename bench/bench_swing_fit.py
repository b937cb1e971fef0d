"""Benchmark: the swing chapter's fit of one torque-driven trial.

Fits the first trial of ``data/sessions/swing_torque_none`` with the model assembled from the
measurement chapters' results (``gymbar.analysis.swing_fit.fit_swing``, default settings: the CMA-ES
global stage, the simplex from the kinematic start and from the CMA-ES point, each polished) and
reports the simulations, the wall time, the time per simulation, the RMS reached and the RMS of the
paper's branch alone (simplex from the kinematic start, polished).  Run:
``.venv/bin/python bench/bench_swing_fit.py`` (or ``make bench``).
"""
from __future__ import annotations

import time
from pathlib import Path


from gymbar import session as io
from gymbar.analysis import swing_fit

ROOT = Path(__file__).resolve().parents[1]


def main() -> dict:
    s = io.read_session(ROOT / "data" / "sessions" / "swing_torque_none")
    files = {k: ROOT / v for k, v in swing_fit.CHAPTER_FILES.items()}
    model = swing_fit.assemble_model(s.model, **files)
    name = sorted(s.trials)[0]
    kin = swing_fit.kinematics(name, s.trials[name], model.model)
    P0, x0, _ = swing_fit.start_from_kinematics(model, kin)
    swing_fit._simulate(model, P0, x0, kin.t)          # compile/load outside the clock
    clock = time.perf_counter()
    for _ in range(50):
        swing_fit._simulate(model, P0, x0, kin.t)
    per_sim = (time.perf_counter() - clock) / 50
    r = swing_fit.fit_swing(model, kin, start=(P0, x0))
    return {"swing_fit_simulations": r.n_sim, "swing_fit_s": round(r.seconds, 1),
            "swing_fit_ms_per_simulation": round(1e3 * per_sim, 2), "swing_fit_rms_mm": round(1e3 * r.rms, 2),
            "swing_fit_simplex_branch_rms_mm": round(1e3 * next(
                rms for label, _, rms in r.stages if label == "simplex from the kinematic start, polished (least squares)"), 2),
            "swing_fit_frames": int(kin.n)}


if __name__ == "__main__":
    for k, v in main().items():
        print(f"{k}: {v}")
