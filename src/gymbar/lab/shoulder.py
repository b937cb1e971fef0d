"""The virtual lab for the shoulder experiment: released vertical oscillations of bar and gymnast.

There is no gymnastics lab behind this project; this module plays the experiment of the source
paper's shoulder test, and the book says so.

1. **Bar and gymnast oscillate.**  The two-mass model of the paper's eq. 2 (``x`` down, from the
   unloaded springs, gravity included): ``m_ba = m_b + m_a`` on the bar spring ``k_b``, ``m_g``
   hanging from it through the shoulder spring ``k_s`` and damper ``b_s``.  Each trial starts
   from rest at a different non-equilibrium position: the torso pulled down (or pushed up) by
   ``pull_min``-``pull_max`` N and let go, which displaces the bar by ``F/k_b`` and the shoulder by
   ``F/k_s``, plus a random extra shoulder displacement of up to ``shoulder_set`` (the gymnast's
   muscle set at release).  The linear system is solved exactly: the state at every sample is
   ``expm(A dt)`` applied repeatedly to the start (the gravity term carried as a constant state),
   so there is no integration error.
2. **It is measured.**  The vertical sternum-to-forearm marker distance ``d = L0 + x_s - x_b``
   (``L0``: the markers' distance with both springs unloaded) at ``rate`` Hz from the first frame
   after release (a random fraction of a frame after it), with Gaussian noise of ``noise`` m
   (SD) and rounded to the micrometre.
3. **The known constants are measured too.**  ``constants.json`` holds ``m_ba, m_g, k_b`` as the
   separate experiments found them: the truth plus a normal error of the stated ``sd`` (one draw
   for the whole data set, seeded).  The analysis must propagate those uncertainties.

The lab's only departures from the analysis's model are this measurement process and the errors
of the constants.  The truth (``k_s, b_s``, the true constants, each trial's release and timing,
the eigenvalues) goes to ``truth/shoulder.json``; the analysis never reads it.

Units: SI (m, s, kg, N/m, N s/m).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.linalg import expm

from gymbar.experiments.shoulder import CONSTANTS, TRIAL_COLUMNS, model_eigen, state_matrix
from gymbar.files import write_json_atomic, write_table_atomic
from gymbar.lab.sessions import write_truth


@dataclass
class ShoulderLabSpec:
    """Everything that defines the shoulder data set (nothing random that is not drawn from ``seed``).

    The true shoulder stiffness is the book's (45 kN/m, as in the contract's example model.json);
    the true damping is chosen so that the four eigenvalues are one complex pair and two real ones,
    the form eq. 1 assumes.  With this bar and these masses a damper below 1151 N s/m (at 45 kN/m)
    gives two complex pairs instead (the example model.json's 400 N s/m does), and eq. 1 would not
    describe the data at all."""

    seed: int = 20260404
    n_trials: int = 10
    k_s: float = 45000.0         # N/m, shoulder stiffness (truth)
    b_s: float = 1400.0          # N s/m, shoulder damping (truth)
    m_ba: float = 6.56           # kg, effective bar mass + arm mass (truth)
    m_g: float = 53.80           # kg, rest of the gymnast (truth)
    k_b: float = 15000.0         # N/m, bar stiffness (truth)
    g: float = 9.81              # m/s^2
    sd_m_ba: float = 0.10        # kg, stated uncertainty of the measured m_ba
    sd_m_g: float = 0.30         # kg, ... of m_g
    sd_k_b: float = 100.0        # N/m, ... of k_b
    rate: float = 240.0          # Hz
    duration: float = 3.0        # s per trial
    noise: float = 0.0005        # m, SD of the measured distance
    marker_offset: float = 0.32  # m, L0: sternum-to-forearm marker distance with unloaded springs
    pull_min: float = 150.0      # N, smallest pull (down) or push (up) on the torso before release
    pull_max: float = 400.0      # N, largest
    shoulder_set: float = 0.005  # m, max |extra shoulder displacement| held at release (muscle set)


def static_position(spec: ShoulderLabSpec) -> np.ndarray:
    """``(x_b, x_s)`` (m, down) at rest: the bar carries everything, the shoulder carries ``m_g``."""
    x_b = (spec.m_ba + spec.m_g) * spec.g / spec.k_b
    return np.array([x_b, x_b + spec.m_g * spec.g / spec.k_s])


def augmented_matrix(spec: ShoulderLabSpec) -> np.ndarray:
    """5x5 matrix of ``z' = A z`` for ``z = (x_b, x_s, x_b', x_s', 1)``: eq. 2 with gravity."""
    M = np.diag([spec.m_ba, spec.m_g])
    C = spec.b_s * np.array([[1.0, -1.0], [-1.0, 1.0]])
    K = np.array([[spec.k_b + spec.k_s, -spec.k_s], [-spec.k_s, spec.k_s]])
    Minv = np.linalg.inv(M)
    A = np.zeros((5, 5))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = -Minv @ K
    A[2:4, 2:4] = -Minv @ C
    A[2:4, 4] = spec.g
    return A


def simulate(spec: ShoulderLabSpec, x0, t) -> np.ndarray:
    """Exact states ``(x_b, x_s, x_b', x_s')`` (m, m/s) at times ``t`` (uniform step, s) from rest
    at ``x0 = (x_b, x_s)`` at ``t = 0``."""
    A = augmented_matrix(spec)
    z = expm(A * t[0]) @ np.r_[x0, 0.0, 0.0, 1.0]
    step = expm(A * (t[1] - t[0]))
    out = np.empty((len(t), 4))
    for i in range(len(t)):
        out[i] = z[:4]
        z = step @ z
    return out


def simulate_trial(spec: ShoulderLabSpec, rng):
    """One trial: draw the release and the first frame's delay, simulate, measure.  Returns the
    measured frame (``t_s, distance_m``) and the trial's truth dict."""
    rest = static_position(spec)
    pull = float(rng.choice([-1.0, 1.0]) * rng.uniform(spec.pull_min, spec.pull_max))
    shoulder_set = float(rng.uniform(-1.0, 1.0) * spec.shoulder_set)
    bar = pull / spec.k_b                               # the pull loads both springs in series
    shoulder = pull / spec.k_s + shoulder_set
    x0 = rest + np.array([bar, bar + shoulder])
    delay = float(rng.uniform(0.0, 1.0) / spec.rate)
    n = int(round(spec.duration * spec.rate))
    t = delay + np.arange(n) / spec.rate
    state = simulate(spec, x0, t)
    d_true = spec.marker_offset + state[:, 1] - state[:, 0]
    d = np.round(d_true + rng.normal(0.0, spec.noise, n), 6)
    frame = pd.DataFrame({"t_s": np.round(np.arange(n) / spec.rate, 9), "distance_m": d})
    truth = {"pull_N": _r(pull), "shoulder_set_m": _r(shoulder_set), "release_bar_m": _r(bar),
             "release_shoulder_m": _r(shoulder), "first_frame_after_release_s": _r(delay)}
    return frame, truth


def _r(x: float) -> float:
    """12 significant digits: the truth file's bytes must not depend on the last bits of LAPACK."""
    return float(f"{x:.12g}")


def true_eigen(spec: ShoulderLabSpec) -> dict:
    """The truth's ``w_n, zeta, tau2, tau3`` and eigenvalues (1/s, as ``[real, imag]``)."""
    e = model_eigen(spec.k_s, spec.b_s, spec.m_ba, spec.m_g, spec.k_b)
    roots = np.linalg.eigvals(state_matrix(spec.k_s, spec.b_s, spec.m_ba, spec.m_g, spec.k_b))
    roots = sorted(roots, key=lambda r: (round(r.real, 9), r.imag))
    return {"w_n": _r(e[0]), "zeta": _r(e[1]), "tau2": _r(e[2]), "tau3": _r(e[3]),
            "eigenvalues": [[_r(r.real), _r(r.imag)] for r in roots]}


def measured_constants(spec: ShoulderLabSpec, rng) -> dict:
    """The constants as the separate experiments measured them (truth + one normal draw of each sd)."""
    how = {
        "bar_arm_mass": "effective bar mass (from the bar's own vibration) plus the arm mass (inertia model)",
        "gymnast_mass": "body mass on a scale minus the arm mass (inertia model)",
        "bar_stiffness": "known loads at the bar centre against the measured deflection",
    }
    truth = {"bar_arm_mass": (spec.m_ba, spec.sd_m_ba), "gymnast_mass": (spec.m_g, spec.sd_m_g),
             "bar_stiffness": (spec.k_b, spec.sd_k_b)}
    out = {"about": "Known constants of eq. 2 as measured in separate experiments (value and standard "
                    "uncertainty sd, SI units)."}
    for key, (value, sd) in truth.items():
        symbol, unit, meaning = CONSTANTS[key]
        digits = 3 if unit == "kg" else 0
        out[key] = {"symbol": symbol, "value": round(float(rng.normal(value, sd)), digits), "sd": sd,
                    "unit": unit, "how": how[key]}
    return out


def make_dataset(spec: ShoulderLabSpec, folder: Path, truth_path: Path | None = None) -> list[Path]:
    """Write ``folder/constants.json``, ``folder/trials/trial_NN.csv`` and the truth; return the paths."""
    folder = Path(folder)
    rng = np.random.default_rng(spec.seed)
    constants = measured_constants(spec, rng)
    trials, truths = {}, []
    for i in range(spec.n_trials):
        frame, truth = simulate_trial(spec, rng)
        name = f"trial_{i + 1:02d}"
        trials[name] = frame
        truths.append({"trial": name, **truth})
    (folder / "trials").mkdir(parents=True, exist_ok=True)
    for old in (folder / "trials").glob("*.csv"):
        if old.stem not in trials:
            old.unlink()
    written = []
    written.append(write_json_atomic(folder / "constants.json", constants))
    for name, frame in trials.items():
        written.append(write_table_atomic(folder / "trials" / f"{name}.csv", TRIAL_COLUMNS,
                                          zip(frame["t_s"].tolist(), frame["distance_m"].tolist())))
    if truth_path is not None:
        truth = {
            "about": "The truth behind the virtual-lab shoulder data (data/shoulder). "
                     "The analysis never reads this file.",
            "spec": asdict(spec),
            "shoulder": {"stiffness": spec.k_s, "damping": spec.b_s},
            "constants": {"bar_arm_mass": spec.m_ba, "gymnast_mass": spec.m_g, "bar_stiffness": spec.k_b},
            "eigen": true_eigen(spec),
            "trials": truths,
        }
        write_truth(truth_path, truth)
        written.append(Path(truth_path))
    return written


#: the book's shoulder data set
BOOK_SPEC = ShoulderLabSpec()


def make_data(root: Path) -> list[Path]:
    """(Re)write the book's shoulder data under ``root`` (the repository's ``data/`` folder):
    ``shoulder/constants.json``, ``shoulder/trials/trial_01..10.csv`` and ``truth/shoulder.json``,
    byte for byte the same on every run.  Returns the files written (``shoulder/README.md`` and the
    analysis result ``shoulder/shoulder.json`` are not touched)."""
    root = Path(root)
    return make_dataset(BOOK_SPEC, root / "shoulder", root / "truth" / "shoulder.json")

