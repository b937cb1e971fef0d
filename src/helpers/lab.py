"""The virtual lab: swings simulated with a richer model, then *measured*.

There is no gymnastics lab behind this project, so its data come from here, and the book says so.
The lab does two things a real lab does:

1. **The gymnast swings.**  A dismount-preparation swing on the bar: from near handstand, down
   through the bottom (3.5-5 body weights of bar force) and up the front, with a technique (shoulder
   and hip angle histories) that varies from trial to trial.  The mechanics is
   :func:`helpers.model.build_model` with any extension switched on, each following a *lab law*
   that differs from the diagnosis's candidate law (see :data:`EFFECTS`), because real effects never
   match a candidate's formula exactly.
2. **The swing is measured.**  Markers at the bar centre, shoulder, hip and ankle sampled at
   ``rate`` Hz, Gaussian marker noise of ``noise`` m (each coordinate), optionally a zero-lag
   4th-order Butterworth low-pass at ``cutoff`` Hz (applied to a longer recording, then cropped),
   a window that may start at any phase, an arbitrary clock offset, and either swing direction.

The session is written in the contract format (:func:`helpers.io.write_session`); the truth (effect,
magnitude, every parameter, technique and measurement setting) goes to a separate JSON file, so the
analysis can be run blind.  Everything is deterministic from the seed.

Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from .files import write_json_atomic
from .io import TRIAL_COLUMNS, write_session
from .model import EXTENSIONS, ModelOptions
from .parameters import example_model, model_parameters, split_torso
from .swing import Channels, initial_state, simulate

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
SIM_SPAN = 2.6          # s simulated from the release near handstand
MARGIN = 0.25           # s recorded beyond each end of the window (for the filter)


@dataclass
class Technique:
    """One trial's technique: start near handstand and joint-angle actions around the bottom."""

    theta0: float        # rad, arm angle at release (pi = handstand)
    omega0: float        # rad/s, arm angular velocity at release
    shoulder: float      # rad, shoulder action amplitude
    hip: float           # rad, hip action amplitude
    timing: float        # s, shift of the actions relative to the bottom of the swing

    @classmethod
    def draw(cls, rng) -> "Technique":
        return cls(theta0=float(np.pi - rng.uniform(0.08, 0.3)), omega0=float(-rng.uniform(0.0, 0.6)),
                   shoulder=float(rng.uniform(0.1, 0.45)), hip=float(rng.uniform(0.2, 0.6)),
                   timing=float(rng.uniform(-0.06, 0.06)))


def _bump(t, centre, width):
    return np.exp(-(((t - centre) / width) ** 2))


def _step(t, centre, width):
    return 0.5 * (1.0 + np.tanh((t - centre) / width))


def joint_angles(tech: Technique, t_bottom: float):
    """Shoulder and hip angle histories (rad) as functions of time, keyed to the bottom time (s)."""
    tb = t_bottom + tech.timing
    a_s, a_h = tech.shoulder, tech.hip

    def phi_s(t):
        return -a_s * _bump(t, tb, 0.2) + 0.8 * a_s * _step(t, tb + 0.15, 0.08)

    def phi_h(t):
        return -0.5 * a_h * _bump(t, tb - 0.15, 0.15) + a_h * _step(t, tb + 0.1, 0.06)

    return phi_s, phi_h


def spine_angle(magnitude: float, t_bottom: float):
    """The lab's spine profile (rad): arch on the downswing, hollow after the bottom."""
    def phi_p(t):
        return magnitude * (-0.5 * _bump(t, t_bottom - 0.35, 0.2) + _bump(t, t_bottom + 0.15, 0.18))
    return phi_p


def shoulder_shift(magnitude: float, t_bottom: float):
    """The lab's active-shoulder rest-point shift (m): a skewed bump around the bottom."""
    def u_s(t):
        return -magnitude * _bump(t, t_bottom + 0.05, 0.16) * (1.0 + 0.4 * np.tanh((t - t_bottom) / 0.1))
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


def bottom_time(params, tech: Technique) -> float:
    """Time (s) the straight-body swing passes the bottom (theta_a = 0), from a quick simulation."""
    options = ModelOptions()
    t = np.linspace(0.0, SIM_SPAN, 521)
    ch = Channels.constant(["phi_s", "phi_h"], [0.0, 0.0])
    sw = simulate(options, params, hanging_start(options, params, tech), t, ch, rtol=1e-6, atol=1e-8,
                  outputs=False)
    th = sw.frame["theta_a"].to_numpy()
    i = int(np.argmax(th < 0.0))
    if i == 0:
        raise RuntimeError("the lab swing never reached the bottom")
    return float(t[i - 1] + (t[i] - t[i - 1]) * th[i - 1] / (th[i - 1] - th[i]))


def hanging_start(options, params, tech: Technique) -> np.ndarray:
    """Initial state near handstand, statically loaded: the weight pushes the bar down whatever the
    arm angle, and stretches (hanging) or compresses (handstand) the shoulder along the arm line."""
    weight = (params["m_a"] + params["m_t"] + params["m_l"]) * params["g"]
    kw = dict(theta_a=tech.theta0, u_theta_a=tech.omega0,
              y_b=-(weight + params["m_bar"] * params["g"]) / params["k_bar"],
              e=(params["m_t"] + params["m_l"]) * params["g"] / params["k_s"] * np.cos(tech.theta0))
    return initial_state(options, **kw)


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


#: the data sets the book uses: name -> spec.  ``python -m helpers lab --book`` remakes them.
BOOK_DATASETS = {
    "swing_none": SessionSpec(seed=20261213, effect=None, n_trials=5, rate=200.0, noise=0.002),
    "swing_mystery": SessionSpec(seed=20261214, effect="two_segment_torso", magnitude=0.3, n_trials=5,
                                 rate=240.0, noise=0.002, cutoff=12.0),
}


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


#: the virtual lab's other experiments: module with ``make_data(root) -> list[Path]``
EXPERIMENTS = ("lab_inertia", "lab_bar", "lab_shoulder", "lab_torque", "lab_swing", "lab_kip")
#: files under data/ that are inputs from elsewhere (vendored, with their licence) or written by the
#: analysis chapters (their results), not by the lab: checked by the manifest, not regenerated
MANIFEST_EXTRA = ("inertia/female1_measurements.txt", "inertia/LICENSE-yeadon.txt")


def make_book_data(root: Path, names=None) -> list[Path]:
    """(Re)make the book's data sets under ``root``: swing sessions (``sessions/NAME``,
    ``truth/NAME.json``) and each experiment of :data:`EXPERIMENTS`; write the checksum manifest
    ``MANIFEST.sha256`` of everything the lab writes plus :data:`MANIFEST_EXTRA`.  Returns the files
    written."""
    import importlib

    root = Path(root)
    names = list(BOOK_DATASETS) if names is None else list(names)
    files = []
    for name in names:
        make_session(BOOK_DATASETS[name], root / "sessions" / name, root / "truth" / f"{name}.json",
                     overwrite=True)
    files += sorted(p for sub in ("sessions",) for p in (root / sub).rglob("*") if p.is_file())
    files += [root / "truth" / f"{name}.json" for name in names]
    for module in EXPERIMENTS:
        try:
            mod = importlib.import_module(f"helpers.{module}")
        except ModuleNotFoundError:
            continue
        files += [Path(p) for p in mod.make_data(root)]
    listed = sorted({p.resolve() for p in files} | {(root / e).resolve() for e in MANIFEST_EXTRA if (root / e).exists()})
    lines = [f"{sha256(p)}  {p.relative_to(root.resolve()).as_posix()}" for p in listed]
    (root / "MANIFEST.sha256").write_text("\n".join(lines) + "\n")
    return files
