"""The virtual lab for the kip chapter: two lab gymnasts kip on a compliant bar, filmed at 90 fps.

There is no gymnastics lab behind this project; this module plays the experiment of the kip paper
("A dynamic simulation of high bar movements with bar strain": two male gymnasts, eight kips each,
joint markers digitised from 90 fps video, 3rd-order Butterworth low-pass at 5 Hz), and the book
says so.

1. **The gymnast kips.**  From the bottom of a forward glide swing (arm line at the downward
   vertical, swinging forward at ``glide_speed``) he pikes (hip flexion), then, on the backswing,
   closes the shoulder angle and extends the hips, which lifts the shoulders over the bar.  The
   joint angles are prescribed smooth steps (quintic "smoothstep" ramps) whose onsets and amplitudes
   vary from trial to trial around the gymnast's own style; the rest (bar, arm-line angle, and in
   truth (b) the shoulder elongation) follows from the mechanics of
   :func:`gymbar.core.model.build_model` with the angle drive.
2. **Two truths.**  (a) ``threelink``: the rigid three-link model of the paper itself (rigid arms
   and shoulder, bar = point mass on a spring and a damper, viscous hand friction): the analysis
   model is exact, which is what the identification's recovery test needs.  (b) ``realistic``: the
   same gymnasts with a visco-elastic shoulder (the model's ``rigid_shoulder=False``: shoulder
   elongation ``e`` along the arm line with stiffness ``k_s`` and damping ``b_s``), the effect the
   paper suspects behind its bar parameters.
3. **It is measured.**  Markers at the bar centre, shoulder, hip and ankle sampled at ``rate`` Hz
   (90 fps), Gaussian noise of ``noise`` m on every coordinate, a zero-lag (forward-backward)
   3rd-order Butterworth low-pass at ``cutoff`` Hz applied to the whole recording, then cropped to
   the kip: from ``record_start`` until ``after_crossing`` s after the arm line first passes the
   horizontal (``theta_a = pi/2``, where the paper synchronised its trials), rounded to 0.1 mm.

The bar is the same apparatus for both gymnasts and satisfies the FIG norms (A1), (C1), (C2) of the
paper (see :func:`gymbar.analysis.kip.fig_checks`).  The gymnasts' body data (segments, from "anthropometry",
and the shoulder stiffness and damping as a separate oscillation test measured them, with their
standard uncertainty) are written for the analysis; the truth (bar, hand friction, true shoulder,
every trial's technique and initial state) goes to ``truth/kip.json``, which the analysis never
reads.

Units: SI (m, s, kg, N, rad); angles as in :mod:`gymbar.core.model` (absolute from the downward
vertical, counter-clockwise; joint angles relative).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from gymbar.core.markers import TRIAL_COLUMNS
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import model_parameters
from gymbar.core.simulate import initial_state, simulate
from gymbar.core.channels import Channels
from gymbar.files import write_json_atomic, write_table_atomic
from gymbar.lab.sessions import write_truth

#: the trial files' columns (SI units: s and m)
KIP_COLUMNS = TRIAL_COLUMNS

#: the lab's model for each truth
TRUTH_OPTIONS = {
    "threelink": ModelOptions(drive="angle", bar_damping="viscous", viscous_hand=True, rigid_shoulder=True),
    "realistic": ModelOptions(drive="angle", bar_damping="viscous", viscous_hand=True, rigid_shoulder=False),
}


@dataclass
class KipGymnast:
    """One lab gymnast: body (segment values in the contract's model.json form), grip and style.

    Segment masses follow de Leva's (1996) male fractions of body mass (both arms 9.8 %, head and
    trunk 50.4 %, both legs 39.8 %, rounded); ``arms.length`` is bar centre to shoulder joint,
    ``torso`` shoulder to hip (its mass centre pulled up by the head), ``legs`` hip to ankle.
    """

    name: str
    mass: float                 # kg
    height: float               # m
    segments: dict
    hand_damping: float         # N m s/rad, the viscous grip b (truth)
    k_s: float                  # N/m, shoulder stiffness (truth)
    b_s: float                  # N s/m, shoulder damping (truth)
    shoulder_test_sd: tuple = (2000.0, 60.0)   # (N/m, N s/m): SD of the separate shoulder test
    shoulder_onset: float = 0.85   # s, mean onset of the shoulder closing
    hip_onset: float = 0.90        # s, mean onset of the hip extension


def _gymnasts() -> tuple[KipGymnast, KipGymnast]:
    a = KipGymnast(
        name="gymnast_a", mass=61.0, height=1.70,
        segments={"arms": {"length": 0.63, "mass": 6.0, "com": 0.36, "inertia": 0.18},
                  "torso": {"length": 0.52, "mass": 30.7, "com": 0.22, "inertia": 1.10},
                  "legs": {"length": 0.92, "mass": 24.3, "com": 0.38, "inertia": 1.35}},
        hand_damping=5.0, k_s=50000.0, b_s=800.0, shoulder_onset=0.80, hip_onset=0.92)
    b = KipGymnast(
        name="gymnast_b", mass=58.0, height=1.65,
        segments={"arms": {"length": 0.61, "mass": 5.7, "com": 0.35, "inertia": 0.16},
                  "torso": {"length": 0.50, "mass": 29.2, "com": 0.21, "inertia": 0.98},
                  "legs": {"length": 0.89, "mass": 23.1, "com": 0.37, "inertia": 1.22}},
        hand_damping=4.0, k_s=45000.0, b_s=1100.0, shoulder_onset=0.92, hip_onset=0.82)
    return a, b


@dataclass
class KipLabSpec:
    """Everything that defines the kip data (nothing random that is not drawn from ``seed``).

    The bar (one apparatus for both gymnasts) is chosen inside the FIG norms: with ``m = m0 + 60``
    kg, ``2 m ln 2 / B = 3.9 s`` (C1: 1.25-4.9 s), frequency 3.10 Hz (C2: 3.0-3.25 Hz), and
    ``K`` inside (A1)."""

    seed: int = 20261208
    n_trials: int = 8
    m0: float = 10.0              # kg, bar point mass (truth)
    K: float = 26500.0            # N/m, bar stiffness (truth)
    B: float = 25.0               # N s/m, bar damping (truth)
    r_bar: float = 0.014          # m, bar radius (FIG: 28 mm diameter)
    g: float = 9.81               # m/s^2
    rate: float = 90.0            # Hz, video frame rate
    noise: float = 0.0015         # m, SD of every digitised marker coordinate
    cutoff: float = 5.0           # Hz, Butterworth cut-off
    order: int = 3                # Butterworth order (applied forward and backward)
    duration: float = 2.2         # s, simulated recording (the kip is cropped from it)
    record_start: float = 0.10    # s, first frame of the cropped kip
    after_crossing: float = 0.20  # s, kept after the arm line passes theta_a = pi/2
    glide_speed: float = -2.0     # rad/s, arm-line angular speed at the bottom of the glide (mean)
    gymnasts: tuple = field(default_factory=_gymnasts)


def model_json(spec: KipLabSpec, gymnast: KipGymnast, measured_shoulder=None) -> dict:
    """The gymnast's body data in the contract's model.json form.  The bar entries hold the truth
    here (the lab's use); :func:`body_file` writes only what the analysis may know."""
    k_s, b_s = measured_shoulder if measured_shoulder is not None else (gymnast.k_s, gymnast.b_s)
    return {
        "gravity": spec.g,
        "subject": {"mass": gymnast.mass, "height": gymnast.height},
        "segments": gymnast.segments,
        "bar": {"stiffness": spec.K, "mass": spec.m0, "radius": spec.r_bar},
        "hand": {"friction_coefficient": 0.0},
        "shoulder": {"stiffness": k_s, "damping": b_s},
    }


def true_parameters(spec: KipLabSpec, gymnast: KipGymnast) -> dict:
    """The named model parameters of the truth (both truths; the rigid one ignores k_s, b_s)."""
    return model_parameters(model_json(spec, gymnast), bar_damping=spec.B,
                            hand_damping=gymnast.hand_damping, mu=0.0)


def _smoothstep(t, t0, t1):
    s = np.clip((np.asarray(t, float) - t0) / (t1 - t0), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def draw_technique(spec: KipLabSpec, gymnast: KipGymnast, rng) -> dict:
    """One trial's technique: onsets (s), durations (s) and amplitudes (rad) of the three actions."""
    return {
        "glide_speed": float(spec.glide_speed * rng.uniform(0.93, 1.07)),
        "hip_start": float(rng.uniform(0.25, 0.35)),       # rad, hip flexion at the bottom of the glide
        "pike_onset": float(rng.uniform(0.12, 0.20)),
        "pike_duration": float(rng.uniform(0.45, 0.55)),
        "pike": float(rng.uniform(1.85, 2.05)),             # rad, extra hip flexion of the pike
        "shoulder_start": float(rng.uniform(0.15, 0.25)),
        "shoulder_onset": float(gymnast.shoulder_onset + rng.uniform(-0.05, 0.05)),
        "shoulder_duration": float(rng.uniform(0.65, 0.75)),
        "shoulder_close": float(rng.uniform(2.40, 2.60)),   # rad
        "hip_onset": float(gymnast.hip_onset + rng.uniform(-0.05, 0.05)),
        "hip_duration": float(rng.uniform(0.45, 0.55)),
        "hip_extension": float(rng.uniform(1.60, 1.80)),    # rad
    }


def joint_angles(tech: dict):
    """The prescribed shoulder and hip angles (rad) as functions of time (s).  Both are negative
    (closing): with the angle convention of :mod:`gymbar.core.model` that makes the arm line rotate
    counter-clockwise through ``theta_a = pi/2`` as the gymnast rises, as in the paper."""
    def phi_s(t):
        return -(tech["shoulder_start"] + tech["shoulder_close"] * _smoothstep(
            t, tech["shoulder_onset"], tech["shoulder_onset"] + tech["shoulder_duration"]))

    def phi_h(t):
        return -(tech["hip_start"]
                 + tech["pike"] * _smoothstep(t, tech["pike_onset"], tech["pike_onset"] + tech["pike_duration"])
                 - tech["hip_extension"] * _smoothstep(t, tech["hip_onset"], tech["hip_onset"] + tech["hip_duration"]))
    return phi_s, phi_h


def simulate_kip(spec: KipLabSpec, gymnast: KipGymnast, tech: dict, truth: str, t: np.ndarray):
    """Simulate one kip with truth ``"threelink"`` or ``"realistic"`` at times ``t`` (s, from 0).
    The bar starts at its static sag under the whole gymnast, at rest; the shoulder (truth b) at its
    static stretch under the body below it.  Returns the :class:`gymbar.core.simulate.Swing` frame."""
    options = TRUTH_OPTIONS[truth]
    params = true_parameters(spec, gymnast)
    phi_s, phi_h = joint_angles(tech)
    channels = Channels.from_functions(["phi_s", "phi_h"], [phi_s, phi_h], 0.0, float(t[-1]), rate=1000.0)
    total = spec.m0 + gymnast.mass
    start = {"y_b": -total * spec.g / spec.K, "u_theta_a": tech["glide_speed"]}
    if truth == "realistic":
        below = gymnast.segments["torso"]["mass"] + gymnast.segments["legs"]["mass"]
        start["e"] = below * spec.g / gymnast.k_s
    x0 = initial_state(options, **start)
    return simulate(options, params, x0, t, channels).frame


def measure(spec: KipLabSpec, frame: pd.DataFrame, rng) -> pd.DataFrame:
    """Markers + noise, zero-lag Butterworth over the whole recording, cropped to the kip."""
    cols = list(KIP_COLUMNS[1:])
    data = frame[cols].to_numpy(float) + rng.normal(0.0, spec.noise, (len(frame), len(cols)))
    sos = butter(spec.order, spec.cutoff / (0.5 * spec.rate), output="sos")
    data = sosfiltfilt(sos, data, axis=0)
    t = frame["t"].to_numpy(float)
    th = frame["theta_a"].to_numpy(float)
    up = np.flatnonzero(th > np.pi / 2)
    if len(up) == 0:
        raise RuntimeError("lab kip: the arm line never passed the horizontal; change the technique")
    t_cross = t[up[0]]
    keep = (t >= spec.record_start - 1e-9) & (t <= t_cross + spec.after_crossing + 1e-9)
    if t[keep][-1] > t[-1] - 0.2:
        raise RuntimeError("lab kip: recording too short for the filter's end effects; raise duration")
    out = pd.DataFrame(np.round(data[keep], 4), columns=cols)
    out.insert(0, "t", np.round(t[keep] - t[keep][0], 6))
    return out


def _r(x: float) -> float:
    return float(f"{x:.12g}")


def body_file(spec: KipLabSpec, gymnast: KipGymnast, rng) -> dict:
    """What the analysis may know about a gymnast: segments, and the shoulder as measured."""
    sd_k, sd_b = gymnast.shoulder_test_sd
    k_meas = round(float(rng.normal(gymnast.k_s, sd_k)), -1)
    b_meas = round(float(rng.normal(gymnast.b_s, sd_b)), 0)
    return {
        "about": "Body data of a virtual-lab gymnast (not a real person) for the kip chapter. Segment "
                 "values in the session contract's model.json form (SI units); the shoulder stiffness "
                 "and damping as a separate vertical-oscillation test measured them (value, sd).",
        "name": gymnast.name,
        "gravity": spec.g,
        "subject": {"mass": gymnast.mass, "height": gymnast.height},
        "segments": gymnast.segments,
        "bar": {"radius": spec.r_bar},
        "shoulder": {"stiffness": k_meas, "stiffness_sd": sd_k, "damping": b_meas, "damping_sd": sd_b},
    }


def _write_csv(path: Path, frame: pd.DataFrame) -> None:
    write_table_atomic(path, KIP_COLUMNS, frame[list(KIP_COLUMNS)].itertuples(index=False))


def make_dataset(spec: KipLabSpec, folder: Path, truth_path: Path | None = None) -> list[Path]:
    """Write ``folder/<gymnast>.json`` (body data), ``folder/<truth>/<gymnast>/trial_NN.csv`` for both
    truths (the same techniques, noise drawn separately) and the truth file; return the paths."""
    folder = Path(folder)
    rng = np.random.default_rng(spec.seed)
    n = int(round(spec.duration * spec.rate)) + 1
    t = np.arange(n) / spec.rate
    written, truth_trials = [], {}
    for gymnast in spec.gymnasts:
        body = body_file(spec, gymnast, rng)
        path = folder / f"{gymnast.name}.json"
        write_json_atomic(path, body)
        written.append(path)
        techs = [draw_technique(spec, gymnast, rng) for _ in range(spec.n_trials)]
        for truth in TRUTH_OPTIONS:
            out = folder / truth / gymnast.name
            out.mkdir(parents=True, exist_ok=True)
            for i, tech in enumerate(techs):
                frame = simulate_kip(spec, gymnast, tech, truth, t)
                measured = measure(spec, frame, rng)
                name = f"trial_{i + 1:02d}"
                path = out / f"{name}.csv"
                _write_csv(path, measured)
                written.append(path)
                cross = float(frame["t"][np.flatnonzero(frame["theta_a"] > np.pi / 2)[0]])
                truth_trials.setdefault(f"{truth}/{gymnast.name}", []).append(
                    {"trial": name, "technique": {k: _r(v) for k, v in tech.items()},
                     "theta_a_crosses_horizontal_s": _r(cross - spec.record_start),
                     "peak_bar_force_N": _r(float(frame["contact_force"].max()))})
    if truth_path is not None:
        spec_dict = asdict(spec)
        spec_dict.pop("gymnasts")
        truth = {
            "about": "The truth behind the virtual-lab kip data (data/kip). The analysis never reads this file.",
            "spec": spec_dict,
            "bar": {"m0": spec.m0, "B": spec.B, "K": spec.K},
            "models": {k: o.key for k, o in TRUTH_OPTIONS.items()},
            "gymnasts": {g.name: {"hand_damping": g.hand_damping, "shoulder_stiffness": g.k_s,
                                  "shoulder_damping": g.b_s, "mass": g.mass, "segments": g.segments}
                         for g in spec.gymnasts},
            "trials": truth_trials,
        }
        write_truth(truth_path, truth)
        written.append(Path(truth_path))
    return written


#: the book's kip data set
BOOK_SPEC = KipLabSpec()


def make_data(root: Path) -> list[Path]:
    """(Re)write the book's kip data under ``root`` (the repository's ``data/`` folder):
    ``kip/gymnast_[ab].json``, ``kip/{threelink,realistic}/gymnast_[ab]/trial_01..08.csv`` and
    ``truth/kip.json``, the same on every run.  Returns the files written (``kip/README.md`` and
    the analysis results in ``kip/`` are not touched)."""
    root = Path(root)
    return make_dataset(BOOK_SPEC, root / "kip", root / "truth" / "kip.json")
