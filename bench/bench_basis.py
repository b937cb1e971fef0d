"""Check: how well the candidates' time basis can represent the virtual lab's effect profiles.

The active shoulder's shift and the spine's bend are sums of the basis functions of
``gymbar.analysis.fitting.shift_basis`` (Gaussian pulses and a held step, in time from the bottom of
the swing), each candidate's centres and width its ``CandidateSpec.basis`` (the shift's ``SHIFT_CENTRES``
and ``SHIFT_WIDTH``, the bend's ``SPINE_CENTRES`` and ``SPINE_WIDTH``).  The lab's laws are wider
families (``gymbar.lab.effects``: skewed pulses at any delay, two pulses, ramps; a spine's single
bend or arch-then-hollow).  However well a fit goes, a candidate cannot follow what its basis cannot
represent: the remainder is a misfit of the candidate's *law*, which the structure tests may then
flag although the cause is named (chapter 7).

For ``DRAWS`` shapes of each law drawn from the lab's own distributions (seeded), this takes the
lab's profile as built for the truth simulator (``build_truth``, the bottom at t = 0, magnitude 1),
fits it by least squares with its candidate's basis over ``WINDOW`` (s from the bottom) and prints,
per law, ``basis_<effect>_<law>_max_error_median`` and ``..._p90``: the largest error over the window, as a
fraction of the profile's peak (median and 90th percentile over the draws).  No timing error is
included: the basis is placed at the true bottom.  The ``..._jitter_...`` figures fit one set of
amplitudes to three trials whose bottoms, as the diagnosis finds them in the markers, are off the
lab's by ``-JITTER``, 0 and ``+JITTER`` (s): the amplitudes are shared by a session's trials, and
the diagnosis's bottom (the lowest shoulder) was 2-16 ms after the lab's reference one on
calibration session 10036's five trials.

Seconds on one core.  Run: ``.venv/bin/python bench/bench_basis.py``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gymbar.analysis.fitting import CANDIDATES, shift_basis
from gymbar.lab.effects import EFFECTS, build_truth, draw_effect
from gymbar.session import read_session

DRAWS = 200
WINDOW = (-0.6, 0.6)
JITTER = 0.01
SEED = 20261221


def _model_json() -> dict:
    return read_session(Path(__file__).resolve().parents[1] / "data" / "sessions" / "swing_none").model


def _profile(effect, model_json, t) -> np.ndarray:
    """The effect's time profile at ``t`` (s from the bottom): the shoulder's rest-point shift (m) or
    the spine's bend from its rest angle (rad), as the truth simulator uses it."""
    truth = build_truth(model_json, [effect], 0.0, 600.0)
    if effect.name == "two_segment_torso":
        f = truth.prescribed["phi_p"]
        v = np.array([f(x)[0] for x in t])
        return v - f(-10.0)[0]                     # from the rest angle (the bend is zero far from the bottom)
    # the shoulder's rest point u(t): the elastic energy V(e, t) = k (e - u)^2 / 2 is least at e = u
    V = truth.model.shoulder_energy
    h = 1e-4
    out = []
    for x in t:
        v0, vp, vm = V(0.0, x), V(h, x), V(-h, x)
        out.append(-((vp - vm) / (2 * h)) / ((vp - 2 * v0 + vm) / h ** 2))
    return np.array(out)


def _max_error(y: np.ndarray, B: np.ndarray) -> float:
    coef, *_ = np.linalg.lstsq(B, y, rcond=None)
    return float(np.max(np.abs(B @ coef - y)) / np.max(np.abs(y)))


def main() -> dict:
    rng = np.random.default_rng(SEED)
    model_json = _model_json()
    t = np.linspace(WINDOW[0], WINDOW[1], 241)
    figures = {}
    for name, (centres, width) in ((c, spec.basis) for c, spec in CANDIDATES.items() if spec.basis):
        B = shift_basis(t, centres, width)
        Bj = np.vstack([shift_basis(t - d, centres, width) for d in (-JITTER, 0.0, JITTER)])
        figures[f"basis_{name}_pulses"] = len(centres)
        figures[f"basis_{name}_width_s"] = width
        for law in EFFECTS[name]:
            errs, errs_j = [], []
            for _ in range(DRAWS):
                eff = draw_effect(name, rng, law=law, magnitude=1.0)
                y = _profile(eff, model_json, t)
                errs.append(_max_error(y, B))
                errs_j.append(_max_error(np.tile(y, 3), Bj))
            key = f"basis_{name}_{law}_max_error"
            figures[f"{key}_median"] = float(np.median(errs))
            figures[f"{key}_p90"] = float(np.quantile(errs, 0.9))
            figures[f"{key}_jitter_median"] = float(np.median(errs_j))
            figures[f"{key}_jitter_p90"] = float(np.quantile(errs_j, 0.9))
    return figures


if __name__ == "__main__":
    for k, v in main().items():
        print(f"{k}: {v:.3g}" if isinstance(v, float) else f"{k}: {v}")
