"""The virtual lab: swings simulated with a richer model, then *measured*.

There is no gymnastics lab behind this project, so its data come from here, and the book says so.
The lab does two things a real lab does:

1. **The gymnast swings.**  A dismount-preparation swing on the bar: from near handstand, down
   through the bottom (3.5-5 body weights of bar force) and up the front, with a technique (shoulder
   and hip angle histories) that varies from trial to trial.  The mechanics is
   :func:`gymbar.core.model.build_model` with any extension switched on, each following a *lab law*
   that differs from the diagnosis's candidate law (see :data:`EFFECTS`), because real effects never
   match a candidate's formula exactly.
2. **The swing is measured.**  Markers at the bar centre, shoulder, hip and ankle sampled at
   ``rate`` Hz, Gaussian marker noise of ``noise`` m (each coordinate), optionally a zero-lag
   4th-order Butterworth low-pass at ``cutoff`` Hz (applied to a longer recording, then cropped),
   a window that may start at any phase, an arbitrary clock offset, and either swing direction.

The session is written in the contract format (:func:`gymbar.session.write_session`); the truth (effect,
magnitude, every parameter, technique and measurement setting) goes to a separate JSON file, so the
analysis can be run blind.  Everything is deterministic from the seed.

Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from gymbar.files import write_json_atomic
from gymbar.session import TRIAL_COLUMNS, write_session
from gymbar.core.model import ModelOptions
from gymbar.core.options import EXTENSIONS
from gymbar.core.parameters import example_model, model_parameters, split_torso
from gymbar.core.simulate import initial_state, simulate
from gymbar.core.technique import SIM_SPAN, Technique, bottom_time, bump, hanging_start, joint_angles
from gymbar.core.channels import Channels

#: the lab's law for each effect, and what ``magnitude`` means for it
EFFECTS = {
    "bar_damping": {
        "law": "anisotropic",
        "reference": 300.0,
        "magnitude": "horizontal bar damping c_x, N s/m (vertical c_y = 0.6 c_x)",
    },
    "nonlinear_shoulder": {
        "law": "exponential",
        "reference": 0.3,
        "magnitude": "extra shoulder tension at 5 cm elongation as a fraction of the linear spring's "
                     "(exponential law, e0 = 1.5 cm)",
    },
    "active_shoulder": {
        "law": "shift",
        "reference": 0.015,
        "magnitude": "peak shift of the shoulder spring's rest point, m (a skewed bump around the "
                     "bottom of the swing: the gymnast pulls the shoulders in)",
    },
    "two_segment_torso": {
        "law": "spine",
        "reference": 0.3,
        "magnitude": "peak spine bend, rad (arch on the downswing, hollow after the bottom); the "
                     "torso splits at 45 % of its length with 55 % of its mass above",
    },
}
E0_EXP = 0.015
E_REF = 0.05
TORSO_SPLIT = {"length_fraction": 0.45, "mass_fraction": 0.55, "upper_com_fraction": 0.5}
MARGIN = 0.25           # s recorded beyond each end of the window (for the filter)


def spine_angle(magnitude: float, t_bottom: float):
    """The lab's spine profile (rad): arch on the downswing, hollow after the bottom."""
    def phi_p(t):
        return magnitude * (-0.5 * bump(t, t_bottom - 0.35, 0.2) + bump(t, t_bottom + 0.15, 0.18))
    return phi_p


def shoulder_shift(magnitude: float, t_bottom: float):
    """The lab's active-shoulder rest-point shift (m): a skewed bump around the bottom."""
    def u_s(t):
        return -magnitude * bump(t, t_bottom + 0.05, 0.16) * (1.0 + 0.4 * np.tanh((t - t_bottom) / 0.1))
    return u_s


def effect_parameters(effect: str | None, magnitude: float, k_s: float) -> dict:
    """Parameter overrides of the lab law for ``effect`` at ``magnitude``."""
    if effect in (None, "none", "active_shoulder"):
        return {}
    if effect == "bar_damping":
        return {"bar_damping": magnitude, "bar_damping_y": 0.6 * magnitude}
    if effect == "nonlinear_shoulder":
        shape = E0_EXP * (np.exp(E_REF / E0_EXP) - 1.0 - E_REF / E0_EXP)
        return {"shoulder_kn": magnitude * k_s * E_REF / shape, "shoulder_e0": E0_EXP}
    if effect == "two_segment_torso":
        return {}
    raise ValueError(f"unknown effect {effect!r}; known: {list(EFFECTS)} or None")


def lab_options(effect: str | None) -> ModelOptions:
    if effect in (None, "none"):
        return ModelOptions()
    if effect not in EXTENSIONS:
        raise ValueError(f"unknown effect {effect!r}; known: {list(EFFECTS)} or None")
    return ModelOptions(**{effect: EFFECTS[effect]["law"]})


@dataclass
class Measurement:
    rate: float = 200.0            # Hz
    noise: float = 0.002           # m, standard deviation per coordinate
    cutoff: float | None = None    # Hz, zero-lag low-pass; None = raw
    duration: float = 1.5          # s of the window
    start: float = 0.3             # s after release at which the window starts
    clock_offset: float = 0.0      # s added to the time column
    mirror: bool = False           # swing in the -x direction


def measure(swing: pd.DataFrame, m: Measurement, rng) -> pd.DataFrame:
    """Sampled, noisy, optionally filtered and cropped marker data in the contract's columns."""
    cols = TRIAL_COLUMNS[1:]
    data = swing[list(cols)].to_numpy().copy()
    if m.mirror:
        data[:, 0::2] *= -1.0
    data += rng.normal(0.0, m.noise, size=data.shape)
    if m.cutoff:
        sos = butter(4, m.cutoff / (0.5 * m.rate), output="sos")
        data = sosfiltfilt(sos, data, axis=0)
    t = swing["t"].to_numpy()
    keep = (t >= m.start - 1e-9) & (t <= m.start + m.duration + 1e-9)
    out = pd.DataFrame(np.round(data[keep], 6), columns=cols)
    n = int(keep.sum())
    out.insert(0, "t", np.round(m.clock_offset + np.arange(n) / m.rate, 9))
    return out


@dataclass
class SessionSpec:
    """Everything that defines a lab session (and nothing random that is not derived from ``seed``)."""

    seed: int
    effect: str | None = None
    magnitude: float = 0.0
    n_trials: int = 5
    rate: float = 200.0
    noise: float = 0.002
    cutoff: float | None = None
    duration: float = 1.5
    model: dict = field(default_factory=example_model)


def effect_signature(frame: pd.DataFrame, window, base_params: dict) -> float:
    """RMS (m) of what the base model gets wrong about a noise-free swing, given everything else right.

    The base model (angle drive) is given the true state at the window's start and the joint
    angles measured from the swing's own noise-free markers (shoulder: arm line -> shoulder-hip line;
    hip: shoulder-hip line -> leg line), and simulated over the window; the signature is the RMS of its
    marker error.  This is the part of an effect that better kinematics cannot remove.
    """
    cols = list(TRIAL_COLUMNS[1:])
    f = frame[window]
    t = f["t"].to_numpy()
    M = f[cols].to_numpy()
    ang = lambda v: np.unwrap(np.arctan2(v[:, 0], -v[:, 1]))
    th_a, th_t, th_l = ang(M[:, 2:4] - M[:, 0:2]), ang(M[:, 4:6] - M[:, 2:4]), ang(M[:, 6:8] - M[:, 4:6])
    phi_s, phi_h = th_t - th_a, th_l - th_t
    ch = Channels.from_samples(["phi_s", "phi_h"], t, np.column_stack([phi_s, phi_h]), k=5)
    names = ["x_b", "y_b", "theta_a", "e"]
    state = {n: float(f[n].iloc[0]) for n in names}
    state.update({"u_" + n: float(f["u_" + n].iloc[0]) for n in names})
    base = simulate(ModelOptions(), base_params, initial_state(ModelOptions(), **state), t, ch,
                    rtol=1e-9, atol=1e-10).frame
    return float(np.sqrt(np.mean((base[cols].to_numpy() - M) ** 2)))


def simulate_trial(spec: SessionSpec, rng, index: int):
    """Simulate and measure one trial; returns (measured frame, truth dict)."""
    options = lab_options(spec.effect)
    base = model_parameters(spec.model)
    k_s = base["k_s"]
    extra = effect_parameters(spec.effect, spec.magnitude, k_s)
    if spec.effect == "two_segment_torso":
        extra.update(split_torso(spec.model["segments"]["torso"], **TORSO_SPLIT))
    params = model_parameters(spec.model, **extra)
    tech = Technique.draw(rng)
    tb = bottom_time(base, tech)
    phi_s, phi_h = joint_angles(tech, tb)
    names, funcs = ["phi_s", "phi_h"], [phi_s, phi_h]
    if spec.effect == "two_segment_torso":
        names.append("phi_p")
        funcs.append(spine_angle(spec.magnitude, tb))
    if spec.effect == "active_shoulder":
        names.append("u_s")
        funcs.append(shoulder_shift(spec.magnitude, tb))
    ch = Channels.from_functions(names, funcs, -0.1, SIM_SPAN + 0.1, rate=1000.0)
    latest = SIM_SPAN - MARGIN - spec.duration
    meas = Measurement(rate=spec.rate, noise=spec.noise, cutoff=spec.cutoff, duration=spec.duration,
                       start=float(rng.uniform(MARGIN, latest)), clock_offset=float(np.round(rng.uniform(0, 120), 3)),
                       mirror=bool(rng.random() < 0.5))
    dt = 1.0 / spec.rate
    t = np.arange(0.0, SIM_SPAN + 0.5 * dt, dt)
    # record from a sample on the grid so that the window starts exactly on a sample
    meas.start = float(np.round(meas.start / dt) * dt)
    sw = simulate(options, params, hanging_start(options, params, tech), t, ch, rtol=1e-9, atol=1e-10)
    f = sw.frame
    window = (f["t"] >= meas.start - 1e-9) & (f["t"] <= meas.start + meas.duration + 1e-9)
    signature = effect_signature(f, window, base) if spec.effect is not None else 0.0
    weight = spec.model["subject"]["mass"] * spec.model["gravity"]
    trial = measure(f, meas, rng)
    truth = {
        "technique": asdict(tech),
        "bottom_time_s": tb,
        "measurement": asdict(meas),
        "peak_bar_force_bw": float(f["contact_force"][window].max() / weight),
        "peak_shoulder_elongation_m": float(f["e"][window].max()),
        "signature_rms_m": signature,
    }
    return trial, truth, params


def magnitude_for_signature(effect: str, ratio: float, noise: float, seed: int, model=None) -> float:
    """The magnitude of ``effect`` whose marker signature (:func:`effect_signature`) is about
    ``ratio`` x ``noise``, on a calibration swing drawn from ``seed``: start at the effect's
    reference magnitude and take two secant steps on the signature as a function of magnitude
    (close to linear for most effects, not for the spine, whose chord is quadratic in the bend)."""
    target = ratio * noise
    model = model or example_model()

    def signature(magnitude):
        spec = SessionSpec(seed=seed, effect=effect, magnitude=magnitude, n_trials=1, noise=noise, model=model)
        return simulate_trial(spec, np.random.default_rng(seed + 7919), 0)[1]["signature_rms_m"]

    m0, s0 = 0.0, 0.0
    m1 = EFFECTS[effect]["reference"]
    s1 = signature(m1)
    for _ in range(2):
        m2 = m1 + (target - s1) * (m1 - m0) / (s1 - s0) if s1 != s0 else m1
        m2 = float(np.clip(m2, 0.2 * m1, 5.0 * m1))
        m0, s0, m1 = m1, s1, m2
        s1 = signature(m1)
    return float(m1)


def make_session(spec: SessionSpec, out: Path, truth_path: Path | None = None, overwrite: bool = False) -> dict:
    """Simulate, measure and write one session; write its truth to ``truth_path``; return the truth."""
    if spec.effect == "none":
        spec = replace(spec, effect=None)
    rng = np.random.default_rng(spec.seed)
    trials, truths = {}, []
    params = None
    for i in range(spec.n_trials):
        trial, truth, params = simulate_trial(spec, rng, i)
        name = f"swing_{i + 1:02d}"
        trials[name] = trial
        truths.append({"trial": name, **truth})
    write_session(out, spec.model, trials, overwrite=overwrite)
    truth = {
        "about": "The truth behind a virtual-lab session. The analysis never reads this file.",
        "spec": {k: v for k, v in asdict(spec).items() if k != "model"},
        "effect": spec.effect,
        "law": EFFECTS[spec.effect]["law"] if spec.effect else None,
        "magnitude_meaning": EFFECTS[spec.effect]["magnitude"] if spec.effect else None,
        "parameters": params,
        "signature_over_noise": (float(np.mean([t["signature_rms_m"] for t in truths])) / spec.noise
                                 if spec.effect and spec.noise > 0 else 0.0),
        "trials": truths,
    }
    write_truth(truth_path, truth)
    return truth


def write_truth(path, truth: dict) -> None:
    """Write a lab truth file (JSON, indent 2, stamped ``written_by: gymbar lab``, atomically);
    ``None`` writes nothing."""
    if path is not None:
        write_json_atomic(path, truth, stamp="gymbar lab")


#: the data sets the book uses: name -> spec.  ``python -m gymbar lab --book`` remakes them.
BOOK_DATASETS = {
    "swing_none": SessionSpec(seed=20261213, effect=None, n_trials=5, rate=200.0, noise=0.002),
    "swing_mystery": SessionSpec(seed=20261214, effect="two_segment_torso", magnitude=0.3, n_trials=5,
                                 rate=240.0, noise=0.002, cutoff=12.0),
}
