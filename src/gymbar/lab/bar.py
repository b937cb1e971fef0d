"""The virtual lab for chapter 3: a static bar test and a pendulum with a leather grip on the bar.

There is no lab behind this project (see ``data/README.md``); these two experiments of the source
paper are simulated here and then *measured*, deterministically from a seed.  The analysis
(:mod:`gymbar.experiments.bar`, ``book/03_bar.ipynb``) reads only the files written here, never the truth.

Static test (bar stiffness)
---------------------------
Known loads (dead weights, N, exact) hung at the bar centre, 0 to 2000 N in steps of 250 N, loading
then unloading, repeated; a dial gauge reads the vertical deflection (m, positive downwards).  The
bar is linearly elastic, ``deflection = load / k``.  The gauge has Gaussian reading noise
(``noise``, m), a zero offset (the same for the whole test, uniform in ``+-offset_max``) and a
resolution of 0.01 mm (readings rounded to ``resolution``).

Pendulum with a leather grip (hand friction)
--------------------------------------------
A rigid pendulum (mass ``m``, mass centre at ``l`` from the bar axis, moment of inertia ``I_c``
about its mass centre) hangs on the bar through a leather grip wrapped around the bar (radius
``r``).  The bar is **rigid** here: at the pendulum's loads (under 60 N) a 15 kN/m bar moves by
under 4 mm, and its motion hardly changes the grip's sliding.  Angle ``theta`` from the downward
vertical, counter-clockwise, rad.  Equation of motion (``J = I_c + m l^2``)::

    J theta'' = -m g l sin(theta) + tau_f,     tau_f = -mu r N sign(theta')   (Coulomb, the default)
                                               tau_f = -c theta'              (viscous, for checks)

where ``N`` is the magnitude of the contact force between grip and bar.  It is derived here *by
hand* (Newton's law for the mass centre; :mod:`gymbar.experiments.bar` derives the same with SymPy and the
tests compare them): with ``w = g cos(theta) + l theta'^2`` (radial: weight and centripetal) and
``v = g sin(theta) + l theta''`` (tangential), ``N = m sqrt(w^2 + v^2)``.  Because ``theta''``
contains ``tau_f`` which contains ``N``, ``v`` solves ``v = c0 - s d sqrt(w^2 + v^2)`` with
``c0 = g sin(theta) I_c / J``, ``d = mu r m l / J``, ``s = sign(theta')``, whose root is
``v = (c0 - s d sqrt(c0^2 + (1 - d^2) w^2)) / (1 - d^2)``.

The lab integrates this *exactly*, with stick-slip: each half swing is integrated with a fixed
``s`` until ``theta' = 0`` (an event of ``scipy.integrate.solve_ivp``, DOP853, rtol 1e-10); at
rest, the grip holds the pendulum if the static friction torque can (``|sin theta| <= mu r / l``,
static and kinetic coefficients equal), and the pendulum then stays put.

Measurement: the angle is sampled at ``rate`` Hz from a moment ``record_start`` after the release
(uniform in 0.1-0.4 s), with Gaussian noise ``noise`` (rad), a zero offset per trial (uniform in
``+-offset_max``: the encoder was zeroed on the resting pendulum, which the grip holds anywhere
within about 0.4 deg of vertical) and a resolution of 1 microradian.

Units: SI (m, s, kg, N, rad).  Files: ``static.csv`` (``load_N, deflection_m, repeat,
direction``), ``pendulum/pendulum.json`` (the apparatus: ``mass_kg``, ``com_distance_m``,
``inertia_com_kg_m2``, ``bar_radius_m``, ``gravity_m_s2``), ``pendulum/trial_NN.csv`` (``t_s,
angle_rad``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from gymbar.files import write_json_atomic, write_table_atomic
from gymbar.lab import STAMP

#: the paper's values, also the truth of the swing data sets (``data/truth/swing_none.json``)
STIFFNESS = 15000.0        # N/m
MU = 0.08                  # -
#: the pendulum apparatus, "known" to the experimenter (written to ``pendulum.json``)
APPARATUS = {"mass_kg": 4.0, "com_distance_m": 0.15, "inertia_com_kg_m2": 0.02, "bar_radius_m": 0.02,
             "gravity_m_s2": 9.81}
#: the book's data sets
STATIC_SEED = 20261221
PENDULUM_SEED = 20261222


# --------------------------------------------------------------------------- static test


def static_test(seed: int, stiffness: float = STIFFNESS, loads=None, repeats: int = 3, noise: float = 2e-4,
                offset_max: float = 5e-4, resolution: float = 1e-5):
    """Simulated static test: returns (DataFrame ``load_N, deflection_m, repeat, direction``, truth dict).

    ``loads`` (N) are applied in increasing order (``direction = "loading"``) and removed again
    (``"unloading"``, the top load is read once), ``repeats`` times.  Deflection in m, positive down.
    """
    rng = np.random.default_rng(seed)
    loads = np.arange(0.0, 2000.0 + 1e-9, 250.0) if loads is None else np.asarray(loads, float)
    offset = float(rng.uniform(-offset_max, offset_max))
    rows = []
    for rep in range(1, repeats + 1):
        sequence = [(f, "loading") for f in loads] + [(f, "unloading") for f in loads[-2::-1]]
        for f, direction in sequence:
            reading = f / stiffness + offset + noise * rng.standard_normal()
            rows.append((float(f), round(reading / resolution) * resolution, rep, direction))
    frame = pd.DataFrame(rows, columns=["load_N", "deflection_m", "repeat", "direction"])
    truth = {"seed": seed, "stiffness_N_per_m": stiffness, "gauge_noise_m": noise, "zero_offset_m": offset,
             "resolution_m": resolution, "loads_N": [float(f) for f in loads], "repeats": repeats}
    return frame, truth


# --------------------------------------------------------------------------- pendulum physics


def pendulum_state_derivative(theta: float, omega: float, s: float, law: str, value: float, app: dict):
    """(theta'', N): angular acceleration (rad/s^2) and grip-bar contact force (N), derived by hand.

    ``law`` is ``"coulomb"`` (``value`` = mu, ``s`` = the sign of the sliding velocity) or
    ``"viscous"`` (``value`` = c, N m s/rad; ``s`` unused).  See the module docstring.
    """
    m, l, ic, g = app["mass_kg"], app["com_distance_m"], app["inertia_com_kg_m2"], app["gravity_m_s2"]
    J = ic + m * l * l
    w = g * math.cos(theta) + l * omega * omega
    if law == "coulomb":
        c0 = g * math.sin(theta) * ic / J
        d = value * app["bar_radius_m"] * m * l / J
        v = (c0 - s * d * math.sqrt(c0 * c0 + (1.0 - d * d) * w * w)) / (1.0 - d * d)
        return (v - g * math.sin(theta)) / l, m * math.hypot(w, v)
    if law == "viscous":
        alpha = (-m * g * l * math.sin(theta) - value * omega) / J
        return alpha, m * math.hypot(w, g * math.sin(theta) + l * alpha)
    raise ValueError(f"friction law must be 'coulomb' or 'viscous'; got {law!r}")


@dataclass
class LabSwing:
    """An exactly integrated free swing: dense solution per half swing, then (maybe) at rest."""

    starts: np.ndarray      # s, start time of each half swing
    pieces: list            # scipy OdeSolution of each half swing
    rest_time: float        # s, time from which the pendulum rests (inf if it never does)
    rest_angle: float       # rad
    extremes: np.ndarray    # rad, the angle at each turning point (the release first)

    def angle(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        out = np.full(t.shape, self.rest_angle)
        idx = np.searchsorted(self.starts, t, side="right") - 1
        moving = (t < self.rest_time) & (idx >= 0)
        for i in np.unique(idx[moving]):
            sel = moving & (idx == i)
            out[sel] = self.pieces[i](t[sel])[0]
        return out


def lab_swing(app: dict, law: str, value: float, theta0: float, t_end: float) -> LabSwing:
    """Release from rest at ``theta0`` (rad) and integrate to ``t_end`` (s), half swing by half swing."""
    r, l = app["bar_radius_m"], app["com_distance_m"]
    t, theta = 0.0, float(theta0)
    starts, pieces, extremes = [], [], [theta]
    rest_time = math.inf
    while t < t_end:
        if law == "coulomb" and abs(math.sin(theta)) <= value * r / l:
            rest_time = t
            break
        s = -math.copysign(1.0, theta)          # it moves back towards the vertical

        def rhs(_t, y, s=s):
            return [y[1], pendulum_state_derivative(y[0], y[1], s, law, value, app)[0]]

        def turn(_t, y):
            return y[1]
        turn.terminal, turn.direction = True, -s
        sol = solve_ivp(rhs, (t, t_end + 5.0), [theta, 0.0], method="DOP853", rtol=1e-10, atol=1e-12,
                        events=turn, dense_output=True)
        starts.append(t)
        pieces.append(sol.sol)
        if sol.t_events[0].size == 0:     # pragma: no cover - a half swing always ends
            raise RuntimeError("lab pendulum: a half swing did not end")
        t, theta = float(sol.t_events[0][0]), float(sol.y_events[0][0][0])
        extremes.append(theta)
    return LabSwing(np.array(starts), pieces, rest_time, theta, np.array(extremes))


def pendulum_trials(seed: int, n_trials: int = 6, law: str = "coulomb", value: float = MU,
                    amplitudes_deg=(10.0, 30.0), app: dict | None = None, rate: float = 100.0,
                    noise: float = math.radians(0.2), offset_max: float = math.radians(0.3),
                    duration: float = 14.0, resolution: float = 1e-6):
    """Simulated pendulum trials: returns (list of DataFrames ``t_s, angle_rad``, truth dict).

    Release angles are spread evenly over ``amplitudes_deg`` (deg) with +-1 deg jitter, on
    alternating sides; everything random comes from ``seed``.
    """
    app = dict(APPARATUS if app is None else app)
    rng = np.random.default_rng(seed)
    nominal = np.linspace(amplitudes_deg[0], amplitudes_deg[1], n_trials)
    frames, trials = [], []
    for i in range(n_trials):
        theta0 = math.radians(nominal[i] + rng.uniform(-1.0, 1.0)) * (1 if i % 2 == 0 else -1)
        start = float(rng.uniform(0.1, 0.4))
        offset = float(rng.uniform(-offset_max, offset_max))
        swing = lab_swing(app, law, value, theta0, start + duration)
        t = np.arange(round(duration * rate)) / rate
        angle = swing.angle(start + t) + offset + noise * rng.standard_normal(t.size)
        angle = np.round(angle / resolution) * resolution
        frames.append(pd.DataFrame({"t_s": np.round(t, 6), "angle_rad": angle}))
        trials.append({"file": f"trial_{i + 1:02d}.csv", "release_angle_rad": theta0, "record_start_s": start,
                       "zero_offset_rad": offset,
                       "rest_time_s": None if math.isinf(swing.rest_time) else swing.rest_time - start})
    truth = {"seed": seed, "friction_law": law,
             ("friction_coefficient" if law == "coulomb" else "viscous_coefficient_N_m_s"): value,
             "apparatus": app, "bar": "rigid", "rate_Hz": rate, "noise_rad": noise,
             "zero_offset_max_rad": offset_max, "resolution_rad": resolution, "trials": trials}
    return frames, truth


# --------------------------------------------------------------------------- files


def write_static(frame: pd.DataFrame, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_table_atomic(path, list(frame.columns), zip(*[frame[c].tolist() for c in frame.columns]),
                              {"load_N": "{:.1f}", "deflection_m": "{:.5f}", "repeat": "{:d}", "direction": "{}"})


def write_pendulum(frames, app: dict, folder: Path) -> list[Path]:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = [write_json_atomic(folder / "pendulum.json", app)]
    for i, frame in enumerate(frames):
        written.append(write_table_atomic(folder / f"trial_{i + 1:02d}.csv", list(frame.columns),
                                          zip(*[frame[c].tolist() for c in frame.columns]),
                                          {"t_s": "{:.2f}", "angle_rad": "{:.6f}"}))
    return written


def make_data(root: Path) -> list[Path]:
    """(Re)write the chapter's data under ``root`` (the repository's ``data/``), same bytes every run:
    ``bar/static.csv``, ``bar/pendulum/pendulum.json``, ``bar/pendulum/trial_NN.csv`` and the truth
    ``truth/bar.json``.  Returns the files written (``bar/README.md`` and the analysis result
    ``bar/bar.json`` are not touched)."""
    root = Path(root)
    static, static_truth = static_test(STATIC_SEED)
    frames, pendulum_truth = pendulum_trials(PENDULUM_SEED)
    pend_dir = root / "bar" / "pendulum"
    for old in pend_dir.glob("trial_*.csv"):
        old.unlink()
    written = [write_static(static, root / "bar" / "static.csv")]
    written += write_pendulum(frames, APPARATUS, pend_dir)
    truth = {"about": "The truth behind data/bar/ (virtual lab, gymbar.lab.bar). The analysis never reads it.",
             "static": static_truth, "pendulum": pendulum_truth}
    truth_path = root / "truth" / "bar.json"
    write_json_atomic(truth_path, truth, stamp=STAMP)
    written.append(truth_path)
    return written
