"""The virtual isokinetic dynamometer: maximal-effort repetitions, simulated and then *measured*.

There is no strength lab behind this project; this module plays one, deterministic from a seed.
The protocol is the source paper's (a Biodex System 2): shoulder and hip flexion and extension,
at least three maximal efforts at each of nine concentric speeds (30-400 deg/s) and four eccentric
ones (30-210 deg/s), over a range of joint angles.

1. **The subject.**  The maximum voluntary torque of each joint action follows a *lab law* that is
   similar to, but not, the nine-parameter function the analysis fits (:mod:`gymbar.experiments.dynamometer`):
   Yeadon et al.'s original tetanic curve with an eccentric slope 4.3 times the concentric one at
   ``omega = 0`` (a kink), a normal-CDF activation ramp instead of a logistic one, an asymmetric
   Gaussian angle factor whose optimum angle shifts with velocity (``theta_opt + c omega``).  With
   ``law="nine_parameter"`` the truth *is* :func:`gymbar.experiments.dynamometer.tmax` (for tests).
   Each repetition has an effort ``e = 1 - max(0, N(0, effort_sd))``: about half the repetitions
   are maximal, the others fall short by a few per cent.  Activation rises with a 40 ms time
   constant from the start of a repetition (eccentric: pre-activated for 100 ms).
2. **The machine.**  The lever moves at the set speed (trapezoidal profile, 60 rad/s^2 ramps) from
   one end of the range to the other; the recorded torque is the subject's joint torque plus the
   weight torque of limb and attachment, ``G(theta)``, minus the inertial torque of limb and lever
   during the ramps, plus noise: the force fluctuation of a maximal contraction (Gaussian,
   low-passed at 10 Hz), ``noise_fraction`` = 4 % of the current torque (force variability grows
   with force), a slow drift of effort (1.5 Hz) of ``drift_fraction`` = 1 %, and white sensor noise
   of ``sensor_fraction`` = 0.5 % of the action's maximal isometric torque.  Angle and velocity
   carry encoder noise.  100 Hz.  A passive trial (relaxed limb, 10 deg/s) records ``G(theta)``.

Postures: shoulder seated upright (arm hangs at 0, ``G = -W r sin theta``), hip supine (leg
horizontal at 0, ``G = -W r cos theta``).  Angles are anatomical flexion angles (rad), torques and
velocities positive in flexion; see :mod:`gymbar.experiments.dynamometer` for the mapping to the swing model.

Files (:func:`write_dataset`): ``<action>.csv`` (columns
:data:`gymbar.experiments.dynamometer.DYNAMOMETER_COLUMNS`), ``shoulder_gravity.csv``, ``hip_gravity.csv``,
``protocol.json``, ``README.md``; the truth to a separate JSON.  Units: SI.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt
from scipy.special import ndtr

from gymbar.core.generators import ACTIONS, PARAM_NAMES, tmax
from gymbar.experiments.dynamometer import DYNAMOMETER_COLUMNS, GRAVITY_COLUMNS
from gymbar.files import write_json_atomic, write_text_atomic
from gymbar.lab import STAMP

SEED = 20260505
CONCENTRIC_DEG_S = (30, 60, 90, 120, 180, 240, 300, 350, 400)
ECCENTRIC_DEG_S = (30, 90, 150, 210)
YEADON_SLOPE_RATIO = 4.3

#: tested ranges of the anatomical flexion angle (rad) and the set-ups
JOINTS = {
    "shoulder": {"range_rad": (np.radians(20.0), np.radians(170.0)), "posture": "seated upright, trunk "
                 "strapped, elbow extended, dynamometer axis through the shoulder; 0 = arm alongside the "
                 "torso", "weight_torque_Nm": 10.5, "gravity": "sin", "inertia_kg_m2": 0.35},
    "hip": {"range_rad": (np.radians(-10.0), np.radians(95.0)), "posture": "supine, pelvis and other leg "
            "strapped, knee extended, dynamometer axis through the hip; 0 = leg in line with the torso",
            "weight_torque_Nm": 41.0, "gravity": "cos", "inertia_kg_m2": 1.6},
}

#: the subject: nine-parameter values (torque.PARAM_NAMES order) and the lab law's extra shape
SUBJECT = {
    "shoulder_flexion": {"nine": (62.0, 1.45, 20.0, 0.40, 0.70, -0.5, 0.9, 0.9, 2.6),
                         "sigma_lo_rad": 1.2, "sigma_hi_rad": 1.55, "opt_shift_s": 0.02},
    "shoulder_extension": {"nine": (85.0, 1.40, 18.0, 0.38, 0.72, -0.4, 0.8, 2.4, 2.8),
                           "sigma_lo_rad": 1.7, "sigma_hi_rad": 1.3, "opt_shift_s": -0.02},
    "hip_flexion": {"nine": (150.0, 1.35, 19.0, 0.42, 0.75, -0.6, 1.0, 0.35, 2.4),
                    "sigma_lo_rad": 1.1, "sigma_hi_rad": 1.45, "opt_shift_s": 0.025},
    "hip_extension": {"nine": (230.0, 1.40, 16.0, 0.36, 0.70, -0.5, 1.0, 1.5, 2.5),
                      "sigma_lo_rad": 1.5, "sigma_hi_rad": 1.1, "opt_shift_s": -0.02},
}


@dataclass
class DynoSpec:
    """What the virtual lab does: the seed, the truth law and the measurement settings."""

    seed: int = SEED
    law: str = "lab"                 # "lab" or "nine_parameter"
    rate_hz: float = 100.0
    noise_fraction: float = 0.04     # force fluctuation (10 Hz band), SD over the current torque
    noise_cutoff_hz: float = 10.0
    drift_fraction: float = 0.01     # slow drift of effort within a repetition, same reference
    drift_cutoff_hz: float = 1.5
    sensor_fraction: float = 0.005   # white sensor noise, SD over the max isometric torque
    effort_sd: float = 0.06          # e = 1 - max(0, N(0, effort_sd))
    reps_min: int = 3
    reps_max: int = 5
    accel_rad_s2: float = 60.0
    tau_activation_s: float = 0.04
    preactivation_s: float = 0.10
    angle_noise_rad: float = 2e-4
    velocity_noise_rad_s: float = 0.01
    gravity_noise_Nm: float = 0.4

    def __post_init__(self):
        if self.law not in ("lab", "nine_parameter"):
            raise ValueError(f"law must be 'lab' or 'nine_parameter', got {self.law!r}")


def _tetanic_k(omega, T0, ratio, wmax, gamma, k):
    wc, tc = gamma * wmax, gamma * T0
    con = np.maximum(tc * (wmax + wc) / (wc + np.maximum(omega, 0.0)) - tc, 0.0)
    we = (ratio - 1.0) * wmax * wc / (k * (wmax + wc))
    ecc = ratio * T0 - (ratio - 1.0) * T0 * we / (we - np.minimum(omega, 0.0))
    return np.where(omega >= 0.0, con, ecc)


def truth_tmax(entry: dict, theta, omega, law: str = "lab"):
    """The lab subject's maximum voluntary torque (N m) for one action's truth ``entry`` (an element
    of ``SUBJECT`` or of the truth JSON's ``actions``) at flexion angle ``theta`` (rad) and generator
    velocity ``omega`` (rad/s, > 0 concentric)."""
    theta, omega = np.asarray(theta, float), np.asarray(omega, float)
    nine = entry["nine"] if "nine" in entry else [entry["nine_parameter"][n] for n in PARAM_NAMES]
    if law == "nine_parameter":
        return tmax(theta, omega, nine)
    T0, ratio, wmax, gamma, amin, w1, wr, topt, _ = nine
    tet = _tetanic_k(omega, T0, ratio, wmax, gamma, YEADON_SLOPE_RATIO)
    act = amin + (1.0 - amin) * ndtr((omega - w1) / (1.7 * wr))
    x = theta - (topt + entry["opt_shift_s"] * omega)
    sig = np.where(x < 0.0, entry["sigma_lo_rad"], entry["sigma_hi_rad"])
    return tet * act * np.exp(-0.5 * (x / sig) ** 2)


def _gravity(joint, theta):
    j = JOINTS[joint]
    trig = np.sin if j["gravity"] == "sin" else np.cos
    return -j["weight_torque_Nm"] * trig(theta)


def _lowpass_noise(rng, n, rate, cutoff):
    """Unit-SD low-pass Gaussian noise of n samples (filtered on a longer record, then cropped)."""
    pad = int(2 * rate)
    w = rng.standard_normal(n + 2 * pad)
    sos = butter(2, cutoff / (0.5 * rate), output="sos")
    y = sosfiltfilt(sos, w)
    y /= y.std()
    return y[pad:pad + n]


def _profile(speed, rom, accel, rate):
    """Trapezoidal lever motion over ``rom`` rad at ``speed`` rad/s: times, distance, speed, accel."""
    t_ramp = speed / accel
    d_ramp = 0.5 * speed * t_ramp
    t_flat = (rom - 2 * d_ramp) / speed
    T = 2 * t_ramp + t_flat
    t = np.arange(int(np.floor(T * rate)) + 1) / rate
    s = np.where(t < t_ramp, 0.5 * accel * t ** 2,
                 np.where(t < t_ramp + t_flat, d_ramp + speed * (t - t_ramp),
                          rom - 0.5 * accel * np.maximum(T - t, 0.0) ** 2))
    v = np.where(t < t_ramp, accel * t, np.where(t < t_ramp + t_flat, speed, accel * np.maximum(T - t, 0.0)))
    a = np.where(t < t_ramp, accel, np.where(t < t_ramp + t_flat, 0.0, -accel))
    return t, s, v, a


def run_dynamometer(spec: DynoSpec) -> tuple[dict, dict, dict]:
    """Simulate and measure the whole protocol.  Returns (frames by file name, protocol, truth)."""
    rng = np.random.default_rng(spec.seed)
    frames, efforts = {}, {}
    protocol = {
        "description": "Virtual isokinetic dynamometer (gymbar.lab.dynamometer), not a real laboratory.",
        "rate_Hz": spec.rate_hz,
        "conventions": {
            "angle_rad": "anatomical flexion angle of the joint (lever angle after the anatomical zero "
                         "set-up); shoulder: arm from the torso line, hip: leg from the torso line produced",
            "velocity_rad_s": "lever angular velocity, flexion positive",
            "torque_Nm": "torque on the lever, flexion positive, NOT gravity-corrected",
            "time_s": "from the start of the repetition",
            "mode": "concentric: the tested muscles shorten (move the lever); eccentric: the lever "
                    "moves against them",
        },
        "actions": {},
        "gravity_trials": {},
    }
    truth = {"seed": spec.seed, "law": spec.law, "spec": asdict(spec), "slope_ratio_lab": YEADON_SLOPE_RATIO,
             "activation_ramp_lab": "a_min + (1 - a_min) * Phi((omega - omega_1) / (1.7 omega_r))",
             "angle_factor_lab": "exp(-0.5 ((theta - theta_opt - opt_shift_s omega)/sigma)^2), "
                                 "sigma_lo_rad below the optimum, sigma_hi_rad above",
             "joints": {}, "actions": {}}
    for joint, j in JOINTS.items():
        lo, hi = j["range_rad"]
        th = np.arange(lo, hi, np.radians(10.0) / 20.0)  # 10 deg/s at 20 Hz
        tq = _gravity(joint, th) + spec.gravity_noise_Nm * rng.standard_normal(th.size)
        th_m = th + spec.angle_noise_rad * rng.standard_normal(th.size)
        frames[f"{joint}_gravity.csv"] = pd.DataFrame({"angle_rad": np.round(th_m, 5),
                                                       "torque_Nm": np.round(tq, 3)})[list(GRAVITY_COLUMNS)]
        protocol["gravity_trials"][joint] = {"file": f"{joint}_gravity.csv", "posture": j["posture"],
                                             "description": "relaxed limb moved by the dynamometer at 10 deg/s"}
        truth["joints"][joint] = {"range_rad": list(j["range_rad"]), "weight_torque_Nm": j["weight_torque_Nm"],
                                  "gravity": f"-weight_torque_Nm * {j['gravity']}(theta)",
                                  "inertia_kg_m2": j["inertia_kg_m2"]}

    for action, direction in ACTIONS.items():
        joint = action.split("_")[0]
        j, entry = JOINTS[joint], SUBJECT[action]
        lo, hi = j["range_rad"]
        grid = np.linspace(lo, hi, 301)
        t_ref = float(np.max(truth_tmax(entry, grid, 0.0, spec.law)))
        rows = []
        sets = [("concentric", s) for s in CONCENTRIC_DEG_S] + [("eccentric", s) for s in ECCENTRIC_DEG_S]
        efforts[action] = []
        for k, (mode, deg_s) in enumerate(sets, start=1):
            speed = np.radians(deg_s)
            joint_sign = direction * (1 if mode == "concentric" else -1)
            nrep = int(rng.integers(spec.reps_min, spec.reps_max + 1))
            for rep in range(1, nrep + 1):
                e = 1.0 - max(0.0, spec.effort_sd * rng.standard_normal())
                efforts[action].append({"set": k, "repetition": rep, "effort": e})
                t, s, v, a = _profile(speed, hi - lo, spec.accel_rad_s2, spec.rate_hz)
                theta = lo + s if joint_sign > 0 else hi - s
                omega_j, alpha_j = joint_sign * v, joint_sign * a
                pre = spec.preactivation_s if mode == "eccentric" else 0.0
                act = 1.0 - np.exp(-(t + pre) / spec.tau_activation_s)
                muscle = direction * e * act * truth_tmax(entry, theta, direction * omega_j, spec.law)
                noise = (muscle * (spec.noise_fraction * _lowpass_noise(rng, t.size, spec.rate_hz, spec.noise_cutoff_hz)
                                   + spec.drift_fraction * _lowpass_noise(rng, t.size, spec.rate_hz, spec.drift_cutoff_hz))
                         + t_ref * spec.sensor_fraction * rng.standard_normal(t.size))
                torque = muscle + _gravity(joint, theta) - j["inertia_kg_m2"] * alpha_j + noise
                rows.append(pd.DataFrame({
                    "set": k, "repetition": rep, "mode": mode, "speed_setpoint_rad_s": round(float(speed), 6),
                    "time_s": np.round(t, 4),
                    "angle_rad": np.round(theta + spec.angle_noise_rad * rng.standard_normal(t.size), 5),
                    "velocity_rad_s": np.round(omega_j + spec.velocity_noise_rad_s * rng.standard_normal(t.size), 4),
                    "torque_Nm": np.round(torque, 3)}))
        frames[f"{action}.csv"] = pd.concat(rows, ignore_index=True)[list(DYNAMOMETER_COLUMNS)]
        protocol["actions"][action] = {"file": f"{action}.csv", "gravity_file": f"{joint}_gravity.csv",
                                       "joint": joint, "direction": direction, "posture": j["posture"],
                                       "concentric_deg_s": list(CONCENTRIC_DEG_S),
                                       "eccentric_deg_s": list(ECCENTRIC_DEG_S),
                                       "range_rad": [round(float(lo), 6), round(float(hi), 6)]}
        truth["actions"][action] = {
            "nine_parameter": dict(zip(PARAM_NAMES, entry["nine"])),
            "sigma_lo_rad": entry["sigma_lo_rad"], "sigma_hi_rad": entry["sigma_hi_rad"],
            "opt_shift_s": entry["opt_shift_s"], "iso_max_Nm": t_ref, "efforts": efforts[action]}
    return frames, protocol, truth


README = """# Isokinetic dynamometer data (chapter 5)

**Virtual lab, not a real laboratory.** These files are made by `src/gymbar/lab/dynamometer.py`, a
simulated isokinetic dynamometer (Biodex-like protocol of the source paper) and a simulated subject
whose maximum voluntary torque follows a law that is similar to, but not, the nine-parameter function
the book fits. Seed {seed}; the truth is in `data/truth/torque.json` (the analysis never reads it).

| file | what |
| --- | --- |
| `shoulder_flexion.csv`, `shoulder_extension.csv`, `hip_flexion.csv`, `hip_extension.csv` | raw samples at {rate:g} Hz of every repetition: `set, repetition, mode, speed_setpoint_rad_s, time_s, angle_rad, velocity_rad_s, torque_Nm` |
| `shoulder_gravity.csv`, `hip_gravity.csv` | passive trial, relaxed limb at 10 deg/s: `angle_rad, torque_Nm` (the weight torque of limb and attachment) |
| `protocol.json` | set-ups, conventions, which file is which action, the generator direction (+1 flexors, -1 extensors) |
| `torque.json` | written by the chapter (`book/05_torque.ipynb`): the fitted parameters, not lab output |

Conventions: SI; `angle_rad` is the anatomical flexion angle (shoulder: arm from the torso line,
0 with the arm alongside the torso; hip: leg from the torso line produced, 0 for a straight body);
velocity and torque positive in flexion; the torque is the raw lever torque, gravity not removed.
Nine concentric speeds (30-400 deg/s) and four eccentric ones (30-210 deg/s), 3 to 5 maximal efforts
each. Remake (byte for byte): `.venv/bin/python -m gymbar lab --book data` (calls
`gymbar.lab.dynamometer.make_data`). Licence: CC0 1.0.
"""


def _csv_bytes(df: pd.DataFrame) -> str:
    return df.to_csv(index=False, lineterminator="\n")


def write_dataset(folder: Path, truth_path: Path, spec: DynoSpec = DynoSpec()) -> list[Path]:
    """Run the lab and write its files into ``folder`` and the truth to ``truth_path``."""
    folder, truth_path = Path(folder), Path(truth_path)
    frames, protocol, truth = run_dynamometer(spec)
    written = [write_text_atomic(folder / name, _csv_bytes(df)) for name, df in frames.items()]
    written.append(write_json_atomic(folder / "protocol.json", protocol))
    written.append(write_text_atomic(folder / "README.md", README.format(seed=spec.seed, rate=spec.rate_hz)))
    written.append(write_json_atomic(truth_path, truth, stamp=STAMP))
    return written


def make_data(root: Path) -> list[Path]:
    """(Re)write the book's dynamometer data under ``root`` (the repository's ``data/``):
    ``torque/*.csv``, ``torque/protocol.json``, ``torque/README.md`` and ``truth/torque.json``.
    Deterministic: the same bytes every run.  ``torque/torque.json`` (the chapter's output) is left alone."""
    root = Path(root)
    return write_dataset(root / "torque", root / "truth" / "torque.json", DynoSpec(seed=SEED))
