"""The virtual lab's swing sessions: an independent simulator, effects from wider families, and a
real lab's errors.

There is no gymnastics lab behind this project, so its data come from here, and the book says so.
Testing an analysis only on data made by the very model it fits hides every error of that model:
the fit recovers its own formulation perfectly.  So the lab is built apart from what it tests:

1. **The gymnast swings in an independent simulator** (:mod:`gymbar.lab.truth`: hand-written
   Newton-Euler, integrated by scipy's DOP853; it shares no code with :mod:`gymbar.core`).  A
   dismount-preparation swing from near handstand, down through the bottom (3.5-5 body weights of
   bar force) and up the front, with a technique (:mod:`gymbar.core.technique`'s family) that
   varies from trial to trial.  Hidden effects (:mod:`gymbar.lab.effects`) follow laws from families
   wider than the diagnosis's candidates, and some lie outside its vocabulary altogether.
2. **The swing is measured as a real lab measures it** (:mod:`gymbar.lab.measure`): with
   ``real_lab`` the markers are skin markers (offsets of 2-10 mm, a slide of 1-3 mm per rad of the
   joint angle), and ``model.json`` holds values off by their measurement errors (some sessions state
   those errors in a contract-version-2 ``uncertainty`` block, others rely on the analysis's
   defaults); always: sampling at ``rate`` Hz, marker noise, optionally a zero-lag low-pass filter,
   a window at any phase, a clock offset, either direction.

The session is written in the contract format (:func:`gymbar.session.write_session`); the truth
(effects, their laws and shapes, the true and the reported parameters, the skin markers, every
trial's technique, measurement and signature) goes to a separate JSON file, so that the analysis
runs blind.  Everything is deterministic from the seed.

The *signature* of an effect (:func:`effect_signature`) is the RMS of what the project's base model
gets wrong about a noise-free trial when everything else is right: the true initial state and
parameters, and the joint angles measured from the trial's own joint centres.

Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from gymbar.core.channels import Channels
from gymbar.core.markers import MARKER_COLUMNS, marker_lines
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import example_model, model_parameters
from gymbar.core.simulate import initial_state, simulate
from gymbar.core.technique import SIM_SPAN, SPREAD_BELOW, START_BELOW, Technique, joint_angles
from gymbar.files import write_json_atomic
from gymbar.lab import STAMP, truth as truth_sim
from gymbar.lab.effects import FIRST_EFFECTS, REFERENCE, Effect, build_truth, draw_effect
from gymbar.lab.measure import LAB_SE, Measurement, draw_skin, measure, reported_model, skin_positions, uncertainty_block
from gymbar.session import write_session

__all__ = ["MARGIN", "SessionSpec", "bottom_time", "simulate_trial", "effect_signature", "base_residual",
           "magnitude_for_signature", "session_signature", "calibrate", "make_session", "write_truth",
           "BOOK_DATASETS", "residual_signature", "START_BELOW", "SPREAD_BELOW"]

MARGIN = 0.25           # s recorded beyond each end of the window (for the filter)


@dataclass
class SessionSpec:
    """Everything that defines a lab session (and nothing random that is not derived from ``seed``).

    ``effects``: hidden effects (:class:`gymbar.lab.effects.Effect`), none for a session with nothing
    missing.  ``real_lab``: skin markers and a ``model.json`` off by its measurement errors;
    ``uncertainty``: ``"stated"`` (an ``uncertainty`` block for most values), ``"none"`` (the
    analysis's defaults apply).  ``model``: the true gymnast and bar (``model.json`` form)."""

    seed: int
    effects: tuple = ()
    n_trials: int = 5
    rate: float = 200.0
    noise: float = 0.002
    cutoff: float | None = None
    duration: float = 1.5
    real_lab: bool = True
    uncertainty: str = "stated"
    model: dict = field(default_factory=example_model)
    #: rad: the range each trial's release angle is drawn from, below the handstand
    #: (:meth:`gymbar.core.technique.Technique.draw`).  The default gives swings from near the
    #: handstand of much the same amplitude (every sweep split's sessions but those of
    #: :data:`gymbar.lab.sweep.RELEASES`); a wider range gives trials of different amplitude
    #: (:data:`SPREAD_BELOW`: the book's what-if, ``tools/amplitude_study.py``, and those splits)
    start_below: tuple = START_BELOW

    @property
    def other_releases(self) -> bool:
        """Whether the trials are released from a range other than the lab's (:data:`START_BELOW`)."""
        return tuple(self.start_below) != START_BELOW

    def to_json(self) -> dict:
        out = {"seed": self.seed, "effects": [{"name": e.name, "law": e.law, "magnitude": e.magnitude,
                                               "shape": e.shape} for e in self.effects],
               "n_trials": self.n_trials, "rate": self.rate, "noise": self.noise, "cutoff": self.cutoff,
               "duration": self.duration, "real_lab": self.real_lab, "uncertainty": self.uncertainty}
        if self.other_releases:      # the sweeps' truth files stay as they were
            out["start_below"] = list(self.start_below)
        return out


def _held(value):
    return lambda t: (value, 0.0, 0.0)


def _channel(f, h=1e-4):
    """A vectorised function of time -> (value, first, second derivative) by central differences."""
    def g(t):
        a, b, c = f(t - h), f(t), f(t + h)
        return float(b), float((c - a) / (2 * h)), float((c - 2 * b + a) / (h * h))
    return g


def _start(model: truth_sim.TruthModel, tech: Technique) -> dict:
    """Initial state near handstand, statically loaded: the weight pushes the bar down whatever the
    arm angle, and stretches (hanging) or compresses (handstand) the shoulder along the arm line."""
    body = model.body
    g = model.gravity
    below_shoulder = sum(s.mass for s in body.torso + body.legs)
    y_b = -(body.mass + model.bar.mass) * g / model.bar.stiffness
    return {"theta_a": tech.theta0, "u_theta_a": tech.omega0, "y_b": y_b,
            "e": below_shoulder * g / model.shoulder_stiffness * np.cos(tech.theta0)}


#: bottom_time's results by (model, start): it depends on neither the effects nor their
#: magnitudes, and :func:`calibrate` makes the same trials again at every secant step
_BOTTOM_TIMES: dict = {}


def bottom_time(model_json: dict, tech: Technique) -> float:
    """Time (s) the straight-body swing passes the bottom (arm angle 0), in the truth simulator
    (remembered for the process: the same model and start give the same number)."""
    key = (json.dumps(model_json, sort_keys=True), tech.theta0, tech.omega0)
    if key not in _BOTTOM_TIMES:
        if len(_BOTTOM_TIMES) > 4096:
            _BOTTOM_TIMES.clear()
        _BOTTOM_TIMES[key] = _bottom_time(model_json, tech)
    return _BOTTOM_TIMES[key]


def _bottom_time(model_json: dict, tech: Technique) -> float:
    model = truth_sim.base_model(model_json)
    t = np.linspace(0.0, SIM_SPAN, 261)
    sw = truth_sim.simulate(model, {"phi_s": 0.0, "phi_h": 0.0}, _start(model, tech), t, rtol=1e-7, atol=1e-9)
    th = sw.frame["theta_a"].to_numpy()
    i = int(np.argmax(th < 0.0))
    if i == 0:
        raise RuntimeError("the lab swing never reached the bottom")
    return float(t[i - 1] + (t[i] - t[i - 1]) * th[i - 1] / (th[i - 1] - th[i]))


def effect_signature(t, M, state0: dict, base_params: dict) -> float:
    """RMS (m) of what the base model gets wrong about a noise-free trial, given everything else right.

    The project's base model (angle drive) is given the true state at the window's start (bar
    position and velocity, arm-line angle and rate, shoulder elongation and rate, all from the
    joint centres) and the joint angles measured from the trial's own joint centres ``M`` (n x 8),
    and simulated over the window ``t``; the signature is the RMS of its marker error."""
    lines = marker_lines(M)
    ch = Channels.from_samples(["phi_s", "phi_h"], t, np.column_stack([lines["phi_s"], lines["phi_h"]]), k=5)
    base = simulate(ModelOptions(), base_params, initial_state(ModelOptions(), **state0), t, ch,
                    rtol=1e-9, atol=1e-10).frame
    return float(np.sqrt(np.mean((base[list(MARKER_COLUMNS)].to_numpy() - M) ** 2)))


def _chord_state(frame, L_a: float, t0: float) -> dict:
    """The base model's state at time ``t0`` from a noise-free truth ``frame`` (joint centres and the
    bar's state, sampled finely around ``t0``): bar position and velocity, the arm line's angle and
    the shoulder elongation, their rates from interpolating cubic splines over the whole frame
    (exact to the sampling's fourth order: a polynomial fitted to a few rows would add its own
    error, which at a bar's or shoulder's vibration is many times the noise)."""
    from scipy.interpolate import CubicSpline

    t = frame["t"].to_numpy()
    B = frame[["bar_x", "bar_y"]].to_numpy()
    rel = frame[["shoulder_x", "shoulder_y"]].to_numpy() - B
    th = np.unwrap(np.arctan2(rel[:, 0], -rel[:, 1]))
    e = np.hypot(*rel.T) - L_a
    at = lambda y, nu=0: float(CubicSpline(t, y)(t0, nu))
    return {"x_b": at(B[:, 0]), "y_b": at(B[:, 1]), "theta_a": at(th), "e": at(e),
            "u_x_b": at(frame["u_x_b"].to_numpy()), "u_y_b": at(frame["u_y_b"].to_numpy()),
            "u_theta_a": at(th, 1), "u_e": at(e, 1)}


def _lab_release(tech: Technique, below: tuple) -> Technique:
    """The technique ``tech`` (released within ``below``, rad under the handstand) with the release
    that the same uniform draw gives within the lab's range, :data:`START_BELOW`."""
    u = (np.pi - tech.theta0 - below[0]) / (below[1] - below[0])
    return replace(tech, theta0=float(np.pi - (START_BELOW[0] + u * (START_BELOW[1] - START_BELOW[0]))))


def simulate_trial(spec: SessionSpec, rng, skin=None) -> tuple:
    """Simulate one trial in the truth simulator and measure it (with ``skin`` markers, if any);
    returns (measured frame, truth dict)."""
    true = spec.model
    tech = Technique.draw(rng, tuple(spec.start_below))
    tb = bottom_time(true, tech)
    weight = true["subject"]["mass"] * true["gravity"]
    built = build_truth(true, spec.effects, tb, weight)
    phi_s, phi_h = joint_angles(tech, tb)
    prescribed = {"phi_s": _channel(phi_s), "phi_h": _channel(phi_h), **built.prescribed}
    for name in built.model.body.joint_names:
        if name not in prescribed and built.model.body.joint(name).mode == "prescribed":
            prescribed[name] = _held(0.0)
    latest = SIM_SPAN - MARGIN - spec.duration
    meas = Measurement(rate=spec.rate, noise=spec.noise, cutoff=spec.cutoff, duration=spec.duration,
                       start=float(rng.uniform(MARGIN, latest)), clock_offset=float(np.round(rng.uniform(0, 120), 3)),
                       mirror=bool(rng.random() < 0.5))
    if spec.other_releases:
        # releases from another range: the window keeps the bottom where the lab's release of the same
        # draw would have it (a swing released lower reaches its bottom sooner, and a window drawn from
        # the release could start after it), within the simulated span
        meas.start = float(np.clip(meas.start + tb - bottom_time(true, _lab_release(tech, spec.start_below)),
                                   MARGIN, latest))
    dt = 1.0 / spec.rate
    t = np.arange(0.0, SIM_SPAN + 0.5 * dt, dt)
    meas.start = float(np.round(meas.start / dt) * dt)       # the window starts on a sample
    x0 = _start(built.model, tech)
    for name, value in built.x0.items():
        if isinstance(value, tuple) and value[0] == "elbow_equilibrium":
            # a passive elbow starts at its static equilibrium under the initial load along the arm
            _, rest, k_e, lever = value
            below = sum(s.mass for s in built.model.body.torso + built.model.body.legs)
            tension = below * built.model.gravity * np.cos(tech.theta0)
            value = rest * k_e / (k_e + tension * lever)
        x0[name] = value
    f = truth_sim.simulate(built.model, prescribed, x0, t).frame
    window = ((f["t"] >= meas.start - 1e-9) & (f["t"] <= meas.start + meas.duration + 1e-9)).to_numpy()
    signature = 0.0
    if spec.effects:
        fw = f[window].reset_index(drop=True)
        state0 = _chord_state(f, true["segments"]["arms"]["length"], float(fw["t"].iloc[0]))
        signature = effect_signature(fw["t"].to_numpy(), fw[list(MARKER_COLUMNS)].to_numpy(), state0,
                                     model_parameters(true))
    trial = measure(t, skin_positions(f, skin), meas, rng)
    joint_ranges = {name: [float(f[name][window].min()), float(f[name][window].max())]
                    for name in built.model.body.joint_names}
    truth = {
        "technique": tech.__dict__,
        "bottom_time_s": tb,
        "measurement": meas.to_json(),
        "peak_bar_force_bw": float(f["contact_force"][window].max() / weight),
        "peak_shoulder_elongation_m": float(f["e"][window].max()),
        "joint_ranges_rad": joint_ranges,
        "signature_rms_m": signature,
    }
    return trial, truth


def _session_errors(spec: SessionSpec, rng):
    """The session's reported model.json and skin markers (drawn once: one gymnast, one marker set)."""
    if not spec.real_lab:
        return copy.deepcopy(spec.model), None
    reported = reported_model(spec.model, rng, LAB_SE)
    if spec.uncertainty == "stated":
        reported["uncertainty"] = uncertainty_block(rng, LAB_SE)
    return reported, draw_skin(rng)


def magnitude_for_signature(effect: Effect, ratio: float, noise: float, seed: int, model=None) -> Effect:
    """``effect`` scaled so that its signature (:func:`effect_signature`) is about ``ratio`` x ``noise``
    on a calibration trial drawn from ``seed``: start at the effect's reference magnitude and take
    secant steps on the signature as a function of magnitude (three at most)."""
    target = ratio * noise
    model = model or example_model()

    def signature(magnitude):
        spec = SessionSpec(seed=seed, effects=(effect.scaled(magnitude),), n_trials=1, noise=noise, model=model,
                           real_lab=False)
        rng = np.random.default_rng(seed + 7919)
        return simulate_trial(spec, rng)[1]["signature_rms_m"]

    return effect.scaled(_secant(signature, REFERENCE[effect.name], target, 3))


def session_signature(spec: SessionSpec) -> float:
    """Mean signature (m) of the session ``spec`` makes, over its own trials (the same draws as
    :func:`make_session`: the same techniques and windows), without writing anything."""
    rng = np.random.default_rng(spec.seed)
    _, skin = _session_errors(spec, rng)
    return float(np.mean([simulate_trial(spec, rng, skin)[1]["signature_rms_m"] for _ in range(spec.n_trials)]))


def residual_signature(spec: SessionSpec) -> float:
    """RMS (m) of what the base model, with every nuisance the diagnosis fits (initial states, the
    base values within their uncertainty, skin markers), cannot absorb of the session ``spec``'s
    noise-free data: the session made again without noise (the same draws otherwise: the same
    trials, errors and filter) and fitted by :func:`gymbar.analysis.diagnosis.fit_base`, weighted
    as a session with ``spec``'s noise would be.

    :func:`effect_signature` measures how far an effect moves the markers; this measures how much
    of that no base-model fit can explain -- an effect the nuisances absorb is invisible to any
    analysis of these data, however large its raw signature."""
    import tempfile
    from dataclasses import replace

    with tempfile.TemporaryDirectory() as tmp:
        make_session(replace(spec, noise=0.0), Path(tmp) / "session")
        return base_residual(Path(tmp) / "session", spec.noise, spec.rate, spec.cutoff)


def base_residual(folder: Path, noise: float, rate: float, cutoff: float | None) -> float:
    """RMS (m) of the base model's fit (:func:`gymbar.analysis.diagnosis.fit_base`) to the noise-free
    session in ``folder``, weighted as a session of white noise ``noise`` (m) at ``rate`` (Hz),
    low-pass filtered at ``cutoff`` (Hz, or None), would be."""
    from gymbar.analysis.diagnosis import fit_base
    from gymbar.analysis.fitting import Problem, prepare_trials
    from gymbar.session import read_session

    session = read_session(folder)
    trials = prepare_trials(session)
    nm = _noise_model(noise, rate, cutoff)
    f, _ = fit_base(Problem(session.model, trials, (), nm))
    return float(f.rms * nm.white_sd)


def _noise_model(noise: float, rate: float, cutoff: float | None):
    """The :class:`gymbar.analysis.noise.NoiseModel` of a session of white marker noise ``noise`` (m)
    at ``rate`` (Hz), low-pass filtered at ``cutoff`` (Hz, or None) as the lab filters."""
    from gymbar.analysis.noise import NoiseModel

    return NoiseModel(2.0 * noise ** 2 / rate, rate, cutoff, 4 if cutoff else 0)


def candidate_residuals(spec: SessionSpec, causes, problems: dict | None = None) -> dict:
    """What the base model, and the base model with each candidate of ``causes`` (one at a time),
    leave of the session ``spec``'s noise-free data: the session made again without noise (the same
    draws otherwise, as in :func:`residual_signature`), the base model fitted once by
    :func:`gymbar.analysis.diagnosis.fit_base`, then each candidate from that fit with its own
    parameters at zero, as the diagnosis starts it (weighted as a session with ``spec``'s noise).
    ``causes``: candidates' names, or ``{label: name or CandidateSpec or tuple of them}``
    (candidates of other forms, :func:`gymbar.analysis.fitting.with_pulses`, under labels of their
    own; a tuple: those candidates fitted together, from the fit of whichever of them, fitted alone
    by its name (a label whose value is that name), left least, else from the base fit, as the
    diagnosis's second round starts from its first cause; a tuple of CandidateSpecs starts from the
    base fit).
    ``problems``: a dict that receives ``{"base" or label: (Problem, Fit)}`` (for a study that goes
    on from a fit).  Returns ``{"base" or cause or label: {"rms_m", "converged", "iterations", "shifts_se"}}``,
    ``shifts_se`` the fitted base values' shifts from their reported ones in standard errors
    (``{"hand.friction_coefficient": ...}``, as the diagnosis's ``parameters`` report them).

    Noise-free, a candidate that leaves as little as the true one cannot be told from it by any
    amount of data like these: the two residual RMS values side by side measure, for each pair, how
    far the session's trials can separate them."""
    import tempfile
    from dataclasses import replace

    from gymbar.analysis.diagnosis import FIT_MAX_ITER, FIT_TOL, _embed, fit_base
    from gymbar.analysis.fitting import Problem, fit, prepare_trials
    from gymbar.session import read_session

    with tempfile.TemporaryDirectory() as tmp:
        make_session(replace(spec, noise=0.0), Path(tmp) / "session")
        session = read_session(Path(tmp) / "session")
        trials = prepare_trials(session)
    nm = _noise_model(spec.noise, spec.rate, spec.cutoff)
    base_p = Problem(session.model, trials, (), nm)
    base, _ = fit_base(base_p)
    entry = lambda f: {"rms_m": float(f.rms * nm.white_sd), "converged": bool(f.converged), "iterations": int(f.iterations),
                       "shifts_se": base_p.shifts_se(f.z)}
    out = {"base": entry(base)}
    kept = {} if problems is None else problems
    kept["base"] = (base_p, base)
    if not isinstance(causes, dict):
        causes = {c: c for c in causes}
    singles = {}                       # a cause fitted alone: (its problem, its fit), for the tuples
    for label, cause in causes.items():
        together = tuple(cause) if isinstance(cause, tuple) else (cause,)
        p = Problem(session.model, trials, together, nm)
        # the base fit's values, the candidates' parameters (and keys) at zero (the base model, to the
        # integrator's error)
        z0 = _embed(base_p, base.z, p)
        starts = [singles[c] for c in together if c in singles]
        if len(together) > 1 and starts:
            src, f0 = min(starts, key=lambda s: s[1].rms)
            z0 = _embed(src, f0.z, p)
        f = fit(p, z0, max_iter=FIT_MAX_ITER, tol=FIT_TOL, refresh=4)
        if len(together) == 1 and isinstance(cause, str):
            singles[cause] = (p, f)
        kept[label] = (p, f)
        out[label] = entry(f)
    return out


def _secant(signature, m1: float, target: float, steps: int) -> float:
    """The magnitude at which ``signature`` (a function of the magnitude, from zero at zero) meets
    ``target`` within 5 %: at most ``steps`` secant steps from ``m1`` (and the origin), each kept
    within 0.2-5 times the previous magnitude."""
    m0, s0 = 0.0, 0.0
    s1 = signature(m1)
    for _ in range(steps):
        if abs(s1 - target) < 0.05 * target:
            break
        m2 = m1 + (target - s1) * (m1 - m0) / (s1 - s0) if s1 != s0 else m1
        m2 = float(np.clip(m2, 0.2 * m1, 5.0 * m1))
        m0, s0, m1 = m1, s1, m2
        s1 = signature(m1)
    return m1


def calibrate(spec: SessionSpec, ratios) -> SessionSpec:
    """``spec`` with each effect's magnitude set so that the effect alone gives the session's own
    trials a mean signature of ``ratios[i]`` x the noise: secant steps on the signature as a
    function of the magnitude (at most four, stopping within 5 %)."""
    from dataclasses import replace

    effects = []
    for eff, ratio in zip(spec.effects, ratios):
        target = ratio * spec.noise

        def signature(m, eff=eff):
            return session_signature(replace(spec, effects=(eff.scaled(m),)))

        start = eff.magnitude if eff.magnitude > 0 else REFERENCE[eff.name]
        effects.append(eff.scaled(_secant(signature, start, target, 4)))
    return replace(spec, effects=tuple(effects))


def make_session(spec: SessionSpec, out: Path, truth_path: Path | None = None, overwrite: bool = False) -> dict:
    """Simulate, measure and write one session; write its truth to ``truth_path``; return the truth."""
    rng = np.random.default_rng(spec.seed)
    reported, skin = _session_errors(spec, rng)
    trials, truths = {}, []
    for i in range(spec.n_trials):
        trial, truth = simulate_trial(spec, rng, skin)
        name = f"swing_{i + 1:02d}"
        trials[name] = trial
        truths.append({"trial": name, **truth})
    write_session(out, reported, trials, overwrite=overwrite)
    truth = {
        "about": "The truth behind a virtual-lab session (gymbar.lab.sessions). The analysis never reads this file.",
        "spec": spec.to_json(),
        "effects": [e.name for e in spec.effects],
        "laws": {e.name: {"law": e.law, "magnitude": e.magnitude, "shape": e.shape} for e in spec.effects},
        "true_model": spec.model,
        "reported_model": reported,
        "skin_markers": skin.to_json() if skin is not None else None,
        "signature_over_noise": (float(np.mean([t["signature_rms_m"] for t in truths])) / spec.noise
                                 if spec.effects and spec.noise > 0 else 0.0),
        "trials": truths,
    }
    write_truth(truth_path, truth)
    return truth


def write_truth(path, truth: dict) -> None:
    """Write a lab truth file (JSON, indent 2, stamped ``written_by: gymbar lab``, atomically);
    ``None`` writes nothing."""
    if path is not None:
        write_json_atomic(path, truth, stamp=STAMP)


def effect(name: str, seed: int, law: str | None = None, magnitude: float | None = None,
           laws: dict = FIRST_EFFECTS) -> Effect:
    """An effect of family ``name`` with its shape drawn from ``seed`` (for specs written by hand),
    its law drawn from ``laws[name]`` unless given: by default from the families the specs written
    by hand (the book's, the tests', ``gymbar lab``'s) were first drawn from
    (:data:`gymbar.lab.effects.FIRST_EFFECTS`), so that a seed keeps its session; a law of
    :data:`gymbar.lab.effects.EFFECTS` beyond them (the bar's ``fittings``) is had by naming it."""
    return draw_effect(name, np.random.default_rng([seed, 4242]), law, magnitude, laws=laws)


#: the data sets the book uses: name -> spec.  ``gymbar lab --book DATA`` remakes them.
BOOK_DATASETS = {
    "swing_none": SessionSpec(seed=20261213, n_trials=5, rate=200.0, noise=0.002),
    "swing_mystery": SessionSpec(seed=20261214, effects=(effect("two_segment_torso", 20261214, "arch_hollow", 0.3),),
                                 n_trials=5, rate=240.0, noise=0.002, cutoff=12.0, uncertainty="none"),
    # outside the diagnosis's vocabulary: knees that bend by up to 0.6 rad around the bottom
    "swing_knee": SessionSpec(seed=20261216, effects=(effect("knee_bend", 20261216, "bend", 0.6),),
                              n_trials=5, rate=200.0, noise=0.002),
}
