"""The virtual lab's torque-driven swings: the gymnast of the measurement chapters, on the bar.

:mod:`gymbar.lab.sessions` makes the diagnosis's swings with prescribed joint angles.  The swing chapter
needs swings made the way the source paper models them, by **torque generators** (the muscle drive
of :func:`gymbar.core.model.build_model`), and by the *same* gymnast the measurement chapters measured:

* segments: the Yeadon (1990) model of the committed 95 measurements, limb masses corrected to the
  scale's 60.6 kg (the computation of :mod:`gymbar.experiments.inertia`, as in ``02_inertia``);
* bar and grip: the lab's bar (15 kN/m, radius 2 cm, :mod:`gymbar.lab.bar`) and leather grip
  (Coulomb, mu = 0.08), the bar's effective mass 5 kg (the contract's example);
* shoulder: the lab's spring and damper (:class:`gymbar.lab.shoulder.ShoulderLabSpec`);
* torque generators: the nine-parameter part of the lab's dynamometer subject
  (:data:`gymbar.lab.dynamometer.SUBJECT`).  The dynamometer's own law differs from the nine-parameter
  function (its eccentric slope, its asymmetric angle factor), so the torque chapter's fitted
  surfaces are close to these but not equal: a realistic parameter error.

The gymnast is released near handstand and swings down, through the bottom and up the front, with
activation histories of the swing chapter's family (:mod:`gymbar.core.generators`: four parameters per
generator) drawn around a nominal technique (:data:`NOMINAL`).  The measurement is
:func:`gymbar.lab.sessions.measure`'s (sampling, Gaussian marker noise, optional zero-lag low-pass,
window, clock offset, direction).

``effect="two_segment_torso"``: the truth's torso bends at a passive spine joint (rotational spring
``k_spine`` = ``magnitude`` N m/rad, damping :data:`SPINE_DAMPING`), split as in
:data:`TORSO_SPLIT`.  The rigid-torso model lacks it: the swing paper's proposed cause
of its correlated hip and ankle errors.

Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gymbar.session import write_session
from gymbar.core.markers import MARKER_COLUMNS
from gymbar.lab.measure import Measurement, measure
from gymbar.lab.sessions import MARGIN, write_truth

from gymbar.core.model import ModelOptions
from gymbar.core.parameters import example_model, model_parameters, split_torso
from gymbar.core.simulate import initial_state, simulate
from gymbar.core.generators import ACTIONS, PARAM_NAMES

#: the torque lab's spine: the torso splits at 45 % of its length with 55 % of its mass above
TORSO_SPLIT = {"length_fraction": 0.45, "mass_fraction": 0.55, "upper_com_fraction": 0.5}

#: nominal activation histories, one row (a0, a1, onset s, ramp s) per generator in
#: :data:`gymbar.core.generators.ACTIVATION_CHANNELS` order (shoulder flexors, extensors, hip flexors,
#: extensors), times from the start of the lab's simulation, and the nominal state there
#: (:data:`NOMINAL_STATE`, the muscle drive's order: x_b, y_b, theta_a, e, phi_s, phi_h, rates).
#: They were found by fitting this model (:func:`gymbar.analysis.swing_fit.fit_swing`) to a swing of the
#: angle-driven lab (:mod:`gymbar.lab.sessions`, its technique for seed 5, from 0.3 s after the release near
#: handstand), so the torque-driven technique is a realistic one: it follows that swing to 16 mm RMS.
#: That fit co-contracted the hip flexors and extensors early in the swing; only their difference
#: (the net torque) shapes the motion, so the lab's gymnast activates them reciprocally instead,
#: with about the same net torque (the hip rows here), which makes each activation identifiable.
#: In words: the shoulder flexors hold the arms overhead down the swing and hand over to the
#: extensors, which pull the body round the bar after the bottom; the hip extensors hold the body
#: against the arch on the way down and hand over to the hip flexors, which pike it after the bottom.
NOMINAL = np.array([
    [1.0, 0.0, 0.8353, 0.0458],
    [0.0, 0.9492, 0.7820, 0.0613],
    [0.0, 0.36, 0.66, 0.13],
    [0.12, 0.0, 0.60, 0.13],
])
NOMINAL_STATE = np.array([-0.00552, -0.01907, 2.56302, -0.01252, 0.08408, -0.00337,
                          -0.13561, 0.23635, -1.43832, 0.02648, -0.13354, -0.7529])
#: per-trial variation of the state (SD): arm angle and the joint angles (rad), their rates (rad/s)
STATE_JITTER = {"theta_a": 0.03, "phi_s": 0.02, "phi_h": 0.02, "u_theta_a": 0.1, "u_phi_s": 0.1, "u_phi_h": 0.1}
SIM_SPAN = 1.75                # s simulated
SPINE_DAMPING = 20.0           # N m s/rad


@dataclass
class TorqueSessionSpec:
    """Everything that defines a torque-driven lab session (randomness only from ``seed``)."""

    seed: int
    effect: str | None = None          # None or "two_segment_torso"
    magnitude: float = 0.0             # k_spine, N m/rad, for the spine
    n_trials: int = 4
    rate: float = 200.0
    noise: float = 0.002
    cutoff: float | None = None
    duration: float = 1.5
    jitter_level: float = 0.05         # SD of each activation level
    jitter_time: float = 0.02          # s, SD of each onset


def gymnast() -> dict:
    """The lab gymnast's base model (contract ``model.json`` form)."""
    from gymbar.experiments.inertia import build_human, correct_limb_masses, lump_segments, model_segments, read_measurements
    from gymbar.lab.bar import MU, STIFFNESS
    from gymbar.lab.inertia import SUBJECT
    from gymbar.lab.shoulder import ShoulderLabSpec

    here = Path(__file__).resolve().parents[3] / "data" / "inertia" / "female1_measurements.txt"
    human, _ = build_human(read_measurements(here))
    segments, _ = correct_limb_masses(lump_segments(human), SUBJECT["mass_kg"])
    model = example_model()
    model.update(model_segments(segments, SUBJECT))
    model["bar"]["stiffness"] = STIFFNESS
    model["hand"]["friction_coefficient"] = MU
    spec = ShoulderLabSpec()
    model["shoulder"] = {"stiffness": spec.k_s, "damping": spec.b_s}
    return model


def generators() -> dict:
    """The lab gymnast's torque generators in the form of the torque chapter's results."""
    from gymbar.lab.dynamometer import SUBJECT

    return {"actions": {a: {"params": dict(zip(PARAM_NAMES, SUBJECT[a]["nine"]))} for a in ACTIONS}}


def truth_parameters(spec: TorqueSessionSpec, model: dict) -> tuple[ModelOptions, dict]:
    from gymbar.experiments.dynamometer import generator_parameters

    extra = {}
    options = ModelOptions(drive="muscle")
    if spec.effect == "two_segment_torso":
        options = ModelOptions(drive="muscle", two_segment_torso=True)
        extra.update(split_torso(model["segments"]["torso"], **TORSO_SPLIT))
        extra.update(k_spine=spec.magnitude, b_spine=SPINE_DAMPING)
    elif spec.effect is not None:
        raise ValueError(f"unknown effect {spec.effect!r}: the torque lab knows None and 'two_segment_torso'")
    params = model_parameters(model, **extra)
    params.update(generator_parameters(generators(), "gymbar.lab.dynamometer.SUBJECT"))
    return options, params


def draw_technique(rng, spec: TorqueSessionSpec, names) -> dict:
    P = NOMINAL.copy()
    P[:, :2] = np.clip(P[:, :2] + rng.normal(0.0, spec.jitter_level, size=(4, 2)), 0.0, 1.0)
    P[:, 2] += rng.normal(0.0, spec.jitter_time, size=4)
    state = dict(zip(["x_b", "y_b", "theta_a", "e", "phi_s", "phi_h", "u_x_b", "u_y_b", "u_theta_a", "u_e",
                      "u_phi_s", "u_phi_h"], NOMINAL_STATE))
    for k, sd in STATE_JITTER.items():
        state[k] = float(state[k] + rng.normal(0.0, sd))
    return {"profiles": np.round(P, 4), "state": state}


def simulate_trial(spec: TorqueSessionSpec, model: dict, rng):
    from gymbar.core.generators import activation_channels

    options, params = truth_parameters(spec, model)
    names = options_state_names(options)
    tech = draw_technique(rng, spec, names)
    dt = 1.0 / spec.rate
    t = np.arange(0.0, SIM_SPAN + 0.5 * dt, dt)
    weight = sum(s["mass"] for s in model["segments"].values()) * params["g"]
    # a bent spine starts straight: the rigid torso's state, split
    x0 = initial_state(options, **tech["state"])
    ch = activation_channels(tech["profiles"], -0.1, SIM_SPAN + 0.1)
    f = simulate(options, params, x0, t, ch, rtol=1e-9, atol=1e-10).frame
    latest = SIM_SPAN - spec.duration - (MARGIN if spec.cutoff else 0.0)
    meas = Measurement(rate=spec.rate, noise=spec.noise, cutoff=spec.cutoff, duration=spec.duration,
                       start=float(np.round(rng.uniform(MARGIN if spec.cutoff else 0.0, latest) / dt) * dt),
                       clock_offset=float(np.round(rng.uniform(0, 120), 3)), mirror=bool(rng.random() < 0.3))
    window = (f["t"] >= meas.start - 1e-9) & (f["t"] <= meas.start + meas.duration + 1e-9)
    trial = measure(f["t"].to_numpy(), f[list(MARKER_COLUMNS)].to_numpy(), meas, rng)
    fw = f[window]
    truth = {
        "technique": {"state_at_start": tech["state"], "profiles_from_start": tech["profiles"].tolist()},
        "measurement": asdict(meas),
        # the truth in the window's own time (from its first frame), as the fit sees it
        "profiles_from_window": [[a0, a1, on - meas.start, r] for a0, a1, on, r in tech["profiles"].tolist()],
        "state_at_window": {n: float(fw[n].iloc[0]) for n in options_state_names(options)},
        "peak_bar_force_bw": float(fw["contact_force"].max() / weight),
        "phi_s_range_rad": [float(fw["phi_s"].min()), float(fw["phi_s"].max())],
        "phi_h_range_rad": [float(fw["phi_h"].min()), float(fw["phi_h"].max())],
    }
    if spec.effect == "two_segment_torso":
        truth["phi_p_range_rad"] = [float(fw["phi_p"].min()), float(fw["phi_p"].max())]
    return trial, truth, params, f


def options_state_names(options: ModelOptions):
    from gymbar.core.codegen import compiled_model

    return compiled_model(options).state_names


def make_session(spec: TorqueSessionSpec, out: Path, truth_path: Path | None = None, overwrite: bool = False) -> dict:
    """Simulate, measure and write one torque-driven session (contract format) and its truth."""
    model = gymnast()
    rng = np.random.default_rng(spec.seed)
    trials, truths, params = {}, [], None
    for i in range(spec.n_trials):
        trial, truth, params, _ = simulate_trial(spec, model, rng)
        name = f"swing_{i + 1:02d}"
        trials[name] = trial
        truths.append({"trial": name, **truth})
    write_session(out, model, trials, overwrite=overwrite)
    truth = {
        "about": "The truth behind a torque-driven virtual-lab session. The analysis never reads this file.",
        "spec": asdict(spec),
        "effect": spec.effect,
        "magnitude_meaning": ("passive spine stiffness k_spine, N m/rad (damping "
                              f"{SPINE_DAMPING} N m s/rad; torso split {TORSO_SPLIT})") if spec.effect else None,
        "activation_law": "A = a0 + (a1 - a0) S((t - onset)/ramp), S(s) = 3 s^2 - 2 s^3 clipped to [0, 1]",
        "parameters": params,
        "trials": truths,
    }
    write_truth(truth_path, truth)
    return truth


#: marker noise (m, SD per coordinate) of the swing chapter's sessions: joint centres digitised from
#: video, as the source paper's were, are good to about half a centimetre, not to the 1-3 mm of the
#: diagnosis sessions' markers
NOISE = 0.005
#: the swing chapter's sessions
BOOK_SESSIONS = {
    "swing_torque_none": TorqueSessionSpec(seed=20261301, effect=None, n_trials=4, noise=NOISE),
    "swing_torque_spine": TorqueSessionSpec(seed=20261302, effect="two_segment_torso", magnitude=200.0,
                                            n_trials=4, noise=NOISE),
}


def residual_signature(spec: TorqueSessionSpec) -> float:
    """RMS (m) of what the diagnosis's base model cannot absorb of the session ``spec`` makes, noise
    aside: the session made again without noise (the same draws otherwise) and fitted with every
    nuisance (:func:`gymbar.lab.sessions.base_residual`).  Divided by ``spec.noise`` it is the
    signature the diagnosis sweep's detection curve is drawn against."""
    import tempfile
    from dataclasses import replace

    from gymbar.lab.sessions import base_residual

    with tempfile.TemporaryDirectory() as tmp:
        make_session(replace(spec, noise=0.0), Path(tmp) / "session")
        return base_residual(Path(tmp) / "session", spec.noise, spec.rate, spec.cutoff)


def make_data(root: Path) -> list[Path]:
    """(Re)write the swing chapter's sessions under ``root/sessions`` and their truth under
    ``root/truth``; returns the files written.  Deterministic."""
    root = Path(root)
    files = []
    for name, spec in BOOK_SESSIONS.items():
        out = root / "sessions" / name
        make_session(spec, out, root / "truth" / f"{name}.json", overwrite=True)
        files += sorted(p for p in out.rglob("*") if p.is_file())
        files.append(root / "truth" / f"{name}.json")
    return files
