"""The torque-driven swing and its fit by the downhill simplex method (the source paper's method).

The swing paper (``000_…``) drives its gymnast with torque generators at the shoulder and the hips,
``T = T_max(theta, omega) A(t)``, and finds the activation histories ``A(t)`` and the simulation's
initial conditions with the downhill simplex method (Nelder-Mead), minimising the difference between
the measured and simulated bar-centre, shoulder, hip and ankle positions over the whole swing.  This
module does the same with the muscle drive of :func:`gymbar.core.model.build_model`.

Activation histories: :mod:`gymbar.core.generators` (:func:`~gymbar.core.generators.activation_channels`).

The fit
-------
The unknowns are the 16 activation parameters and the initial state (12 numbers: bar position and
velocity, arm angle, shoulder elongation, shoulder and hip angles, and their rates).

* **A sensible start from the measured kinematics** (:func:`start_from_kinematics`): the state along
  the swing is estimated from the markers (least-squares quintic splines); the joint torques that
  would produce the measured joint accelerations are found by inverse dynamics with the torque-drive
  model (:func:`required_torques`, :func:`gymbar.core.inverse.joint_torques`); divided by the
  generators' ``T_max`` they give the activations the swing needs, to which the four-parameter
  histories are fitted by bounded least squares.
* **Bounds by transformation**: the simplex works on unbounded variables ``z``; a bounded parameter
  is ``lo + (hi - lo) (1 + sin z) / 2`` (the transformation of ``fminsearchbnd``).  The initial
  state is searched in scaled offsets from the kinematic estimate.
* **Restarts**: Nelder-Mead's simplex can collapse before the minimum; the fit restarts from the
  best point with a fresh simplex (:data:`RESTARTS` times), the standard remedy.
* **Fast**: every objective evaluation is one compiled simulation (:mod:`gymbar.core.codegen`); the
  number of simulations and the time are recorded.

Units: SI (m, s, rad, N m); activations dimensionless.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.optimize import least_squares, minimize

from gymbar.core.codegen import compiled_model
from gymbar.core.markers import MARKER_COLUMNS, line_angle, lsq_spline, marker_lines
from gymbar.session import DataError, read_json
from gymbar.core.generators import ACTIVATION_CHANNELS, GENERATORS, activation_channels, activation_values
from gymbar.core.model import ModelOptions
from gymbar.core.parameters import model_parameters, parameter_vector
from gymbar.core import generators, inverse
from gymbar.experiments.dynamometer import generator_parameters

__all__ = [
    "PROFILE_BOUNDS", "RESTARTS", "STATE_SCALE", "bounded", "unbounded",
    "profile_bounds", "fit_session", "fit_session_with", "CHAPTER_FILES",
    "assemble_model", "SwingModel", "Kinematics", "kinematics", "facing", "required_torques",
    "required_activations", "fit_profiles", "start_from_kinematics", "SwingFitResult", "fit_swing",
    "simulate_fit", "marker_jacobian", "SharedPrior", "shared_prior", "value_jacobian", "with_values", "fit_shared", "SHARED_NFEV", "generator_torques", "tmax_envelopes", "result_to_dict", "result_from_dict",
]

#: bounds of each profile parameter; onset is relative to the first frame, in units of the
#: window's duration (``onset_fraction``), ramp in s
PROFILE_BOUNDS = {"a0": (0.0, 1.0), "a1": (0.0, 1.0), "onset": (-0.2, 1.0), "ramp": (0.04, 0.8)}
#: scale of the initial-state search (offsets from the kinematic estimate), state order of the
#: muscle drive: x_b, y_b, theta_a, e, phi_s, phi_h and their rates
STATE_SCALE = np.array([0.002, 0.002, 0.01, 0.001, 0.01, 0.01, 0.02, 0.02, 0.05, 0.01, 0.1, 0.1])
RESTARTS = 2
#: the global stage before the simplex: CMA-ES (Hansen's ``cma``) over the same 28 transformed
#: variables, from the kinematic start; its budget (simulations), population, step size (in the
#: units of the simplex's initial steps, :func:`fit_swing`) and seed.  ``global_budget=0`` in
#: :func:`fit_swing` gives the paper's method alone (simplex, then the polish).
GLOBAL_BUDGET = 6000
GLOBAL_POPSIZE = 16
GLOBAL_SIGMA = 0.5
GLOBAL_SEED = 1
POLISH_NFEV = 40          # least-squares iterations of the polish (each a 28-simulation Jacobian)
POLISH_RTOL = 1e-8        # tighter integration for finite differences
START_WINDOW = 0.08      # s, frames used for the first state's position and rate
RTOL, ATOL = 1e-6, 1e-8
FAIL_COST = 1.0          # m^2, mean squared error of a failed simulation
MUSCLE = ModelOptions(drive="muscle")
TORQUE = ModelOptions(drive="torque")


# ------------------------------------------------------------------------------------------------
# the model, assembled from the measurement chapters
# ------------------------------------------------------------------------------------------------
def _read_json(path) -> dict:
    return read_json(path)


@dataclass
class SwingModel:
    """The muscle-driven swing model with its numbers: ``model`` is a contract-style model.json
    dict, ``params`` every named parameter (:data:`gymbar.core.model.PARAMETER_DOC`), ``sources`` says
    where each group of values came from."""

    model: dict
    params: dict
    sources: dict = field(default_factory=dict)

    def __post_init__(self):
        self.cm = compiled_model(MUSCLE)
        self.ct = compiled_model(TORQUE)
        self.p = parameter_vector(self.cm.param_names, self.params)
        self.pt = parameter_vector(self.ct.param_names, self.params)

    def generator(self, channel: str) -> np.ndarray:
        """The 10-vector of :func:`gymbar.experiments.dynamometer.joint_torque` for one activation channel."""
        d = GENERATORS[channel][1]
        return np.array([d] + [self.params[f"{channel[2:]}_{n}"] for n in generators.PARAM_NAMES])


def assemble_model(session_model: dict, segments_file=None, bar_file=None, shoulder_file=None,
                   torque_file=None, torque_results: dict | None = None) -> SwingModel:
    """The swing model assembled from the measurement chapters' result files: segments
    (``02_inertia``: ``segments``), bar stiffness and radius and the hand friction (``03_bar``),
    the shoulder stiffness and damping (``04_shoulder``) and the torque generators (``05_torque``).
    Whatever a file does not give (gravity, the bar's effective mass) comes from the session's
    ``model.json``; a ``None`` file leaves the session's value."""
    model = json.loads(json.dumps(session_model))
    sources = {k: "session model.json" for k in ("segments", "bar", "hand", "shoulder")}
    if segments_file is not None:
        seg = _read_json(segments_file)
        if "segments" not in seg:
            raise DataError(f"{segments_file}: key 'segments': missing; expected arms/torso/legs")
        model["segments"] = seg["segments"]
        sources["segments"] = str(segments_file)
    if bar_file is not None:
        b = _read_json(bar_file)
        for key in ("stiffness", "radius"):
            if key not in b.get("bar", {}):
                raise DataError(f"{bar_file}: key 'bar.{key}': missing")
            model["bar"][key] = b["bar"][key]
        if "friction_coefficient" not in b.get("hand", {}):
            raise DataError(f"{bar_file}: key 'hand.friction_coefficient': missing")
        model["hand"]["friction_coefficient"] = b["hand"]["friction_coefficient"]
        sources["bar"] = sources["hand"] = str(bar_file)
    if shoulder_file is not None:
        s = _read_json(shoulder_file)
        for key in ("stiffness", "damping"):
            if key not in s.get("shoulder", {}):
                raise DataError(f"{shoulder_file}: key 'shoulder.{key}': missing")
            model["shoulder"][key] = s["shoulder"][key]
        sources["shoulder"] = str(shoulder_file)
    if torque_results is None:
        if torque_file is None:
            raise DataError("the torque generators need the torque chapter's results (torque_file)")
        torque_results = _read_json(torque_file)
        sources["torque"] = str(torque_file)
    else:
        sources["torque"] = "given"
    params = model_parameters(model)
    params.update(generator_parameters(torque_results, str(torque_file or "torque results")))
    return SwingModel(model, params, sources)


# ------------------------------------------------------------------------------------------------
# kinematics from the markers
# ------------------------------------------------------------------------------------------------
@dataclass
class Kinematics:
    """A trial's markers and the state estimated from them (times from the first frame).

    ``markers`` (n, 8) in :data:`gymbar.core.markers.MARKER_COLUMNS` order, mirrored if the gymnast
    faces the clockwise side (``mirrored``); ``state`` (n, 12) and ``accel`` (n, 6) in the muscle
    drive's state order, from least-squares quintic splines (knots every 50 ms)."""

    name: str
    t: np.ndarray
    markers: np.ndarray
    state: np.ndarray
    accel: np.ndarray
    mirrored: bool
    t_offset: float

    @property
    def n(self) -> int:
        return len(self.t)


def facing(frame) -> int:
    """+1 if the gymnast's front is on the counter-clockwise side of the model (the convention of
    :mod:`gymbar.experiments.dynamometer`), -1 if on the clockwise side.  A body bends to its front: the shoulder
    closes (the arms come down from overhead towards the front) and the hip pikes much further than
    either over-extends.  With the front counter-clockwise both ``phi_s`` and ``phi_h`` then swing
    further positive than negative; the sign of the summed asymmetry ``max + min`` of the two
    angles decides (:func:`gymbar.analysis.fitting.facing`, on this trial alone)."""
    from gymbar.analysis.fitting import facing as facing_markers

    return facing_markers(frame[list(MARKER_COLUMNS)].to_numpy(float))


def kinematics(name: str, frame: pd.DataFrame, model: dict) -> Kinematics:
    """Estimate the swing's state from one trial's markers (see :class:`Kinematics`)."""
    frame = frame.copy()
    mirrored = facing(frame) < 0
    if mirrored:
        for c in MARKER_COLUMNS[0::2]:
            frame[c] = -frame[c]
    t = frame["t"].to_numpy(float)
    t = t - t[0]
    M = frame[list(MARKER_COLUMNS)].to_numpy(float)
    lines = marker_lines(M)
    B, S = M[:, 0:2], M[:, 2:4]
    L_a = model["segments"]["arms"]["length"]
    series = [B[:, 0], B[:, 1], line_angle(*(S - B).T),
              np.hypot(*(S - B).T) - L_a]
    splines = [lsq_spline(t, y) for y in series + [lines["phi_s"], lines["phi_h"]]]
    q = np.column_stack([s(t) for s in splines])
    u = np.column_stack([s(t, 1) for s in splines])
    a = np.column_stack([s(t, 2) for s in splines])
    # a spline's end derivative is at the mercy of the last few noisy frames: the first state comes
    # from a quadratic over the first START_WINDOW s instead (position and rate at t = 0)
    m0 = max(int(np.searchsorted(t, START_WINDOW)), 6)
    raw = series + [line_angle(*(M[:, 4:6] - S).T) - series[2], line_angle(*(M[:, 6:8] - M[:, 4:6]).T) - line_angle(*(M[:, 4:6] - S).T)]
    for i, y in enumerate(raw):
        y = y - 2 * np.pi * np.round((y[0] - q[0, i]) / (2 * np.pi))
        c = np.polyfit(t[:m0], y[:m0], 2)
        q[0, i], u[0, i] = c[2], c[1]
    return Kinematics(name, t, M, np.hstack([q, u]), a, mirrored, float(frame["t"].iloc[0]))


# ------------------------------------------------------------------------------------------------
# a sensible start: inverse dynamics of the measured kinematics
# ------------------------------------------------------------------------------------------------
def required_torques(sm: SwingModel, kin: Kinematics) -> np.ndarray:
    """Joint torques ``(n, 2)`` (model's ``T_s``, ``T_h``, N m) that give the measured joint angular
    accelerations at the measured state, with the torque drive: :func:`gymbar.core.inverse.joint_torques`
    with ``given="joints"`` (the bar, arm and shoulder accelerations are the model's response, the
    friction loop solved exactly; the measured ones are too noisy to impose)."""
    nq = sm.ct.n
    if tuple(sm.cm.q_names) != tuple(sm.ct.q_names):
        raise ValueError("the muscle and torque drives must share their coordinates")
    T, _ = inverse.joint_torques(sm.params, kin.t, kin.state[:, :nq], kin.state[:, nq:], kin.accel,
                                 model=sm.ct, given="joints")
    return T


def generator_torques(sm: SwingModel, state: np.ndarray, activations: np.ndarray) -> dict:
    """Each generator's torque ``d T_max(theta, omega) A`` (N m, in the model's joint-torque sign:
    ``T_s`` on the torso from the arms, ``T_h`` on the legs from the torso) along a simulated swing,
    summed forward from the activations (not inverse dynamics); keys are the activation channels,
    plus ``T_s`` and ``T_h`` (the sums)."""
    qn = sm.cm.q_names
    n = len(qn)
    out = {}
    for joint, col in (("shoulder", "phi_s"), ("hip", "phi_h")):
        theta, rate, sign = generators.model_to_anatomical(joint, state[:, qn.index(col)], state[:, n + qn.index(col)])
        total = np.zeros(len(state))
        for j, (ch, (jn, d, _)) in enumerate(GENERATORS.items()):
            if jn != joint:
                continue
            out[ch] = sign * generators.joint_torque(theta, rate, activations[:, j], sm.generator(ch))
            total += out[ch]
        out["T_s" if joint == "shoulder" else "T_h"] = total
    return out


def tmax_envelopes(sm: SwingModel, state: np.ndarray) -> dict:
    """``T_max`` of each generator along the swing (N m, in the model's joint-torque sign): the
    most the generator could give at that angle and speed (its activation at 1)."""
    ones = np.ones((len(state), 4))
    return generator_torques(sm, state, ones)


def required_activations(sm: SwingModel, kin: Kinematics, torques: np.ndarray | None = None) -> np.ndarray:
    """Activations ``(n, 4)`` that would give the inverse-dynamics torques: the flexors carry a
    positive flexion torque, the extensors a negative one (the other generator of the pair off),
    each divided by its ``T_max`` at the measured angle and speed and clipped into [0, 1]."""
    T = required_torques(sm, kin) if torques is None else torques
    env = tmax_envelopes(sm, kin.state)
    A = np.zeros((kin.n, 4))
    for j, ch in enumerate(ACTIVATION_CHANNELS):
        joint = GENERATORS[ch][0]
        Tj = T[:, 0] if joint == "shoulder" else T[:, 1]
        e = env[ch]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.abs(e) > 1e-6, Tj / e, 0.0)
        A[:, j] = np.clip(ratio, 0.0, 1.0)
    return A


def fit_profiles(t: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Bounded least-squares fit of the four-parameter histories to activations ``A`` (n, 4); a few
    onsets are tried for each generator and the best kept.  Returns the 4 x 4 profiles."""
    T = float(t[-1] - t[0])
    out = np.zeros((4, 4))
    lo, hi = (b[:4] for b in profile_bounds(T, float(t[0])))
    for j in range(4):
        y = A[:, j]
        best = None
        for frac in (0.15, 0.35, 0.55, 0.75):
            p0 = [np.clip(y[:10].mean(), 0, 1), np.clip(y[-10:].mean(), 0, 1), t[0] + frac * T, 0.2]
            r = least_squares(lambda p: activation_values(np.tile(p, (4, 1)), t)[:, 0] - y, p0,
                              bounds=(lo, hi))
            if best is None or r.cost < best.cost:
                best = r
        out[j] = best.x
    return out


# ------------------------------------------------------------------------------------------------
# the fit
# ------------------------------------------------------------------------------------------------
@dataclass
class SwingFitResult:
    """What :func:`fit_swing` found: the activation ``profiles`` (4 x 4), the initial ``state``
    (12), the RMS marker error (m), the number of simulations, the time (s), and the start."""

    name: str
    profiles: np.ndarray
    state: np.ndarray
    rms: float
    n_sim: int
    seconds: float
    start_profiles: np.ndarray
    start_state: np.ndarray
    start_rms: float
    nelder_mead: tuple = (0, float("nan"))         # (simulations, RMS) when the paper's simplex stopped
    stages: list = field(default_factory=list)    # (stage name, simulations so far, that stage's RMS)

    @property
    def history(self) -> list:
        """(simulations so far, RMS) after each stage: :attr:`stages` without the names."""
        return [(n, rms) for _, n, rms in self.stages]


def bounded(z, lo, hi):
    """The sine transformation: any real ``z`` -> ``lo + (hi - lo) (1 + sin z) / 2`` in ``[lo, hi]``."""
    return lo + (hi - lo) * (1.0 + np.sin(z)) / 2.0


def unbounded(p, lo, hi):
    """The inverse of :func:`bounded` on its principal branch (``p`` clipped into the bounds)."""
    u = np.clip(2.0 * (np.asarray(p, float) - lo) / (hi - lo) - 1.0, -1.0, 1.0)
    return np.arcsin(u)


def profile_bounds(duration: float, t0: float = 0.0):
    """Lower and upper bounds (16 each, row-major 4 x 4 profiles) for a trial of ``duration`` s:
    levels in [0, 1], onsets from ``t0 - 0.2 duration`` to ``t0 + duration``, ramps 0.04-0.8 s."""
    (a_lo, a_hi), (on_lo, on_hi), (r_lo, r_hi) = (PROFILE_BOUNDS[n] for n in ("a0", "onset", "ramp"))
    lo = np.array([[a_lo, a_lo, t0 + on_lo * duration, r_lo]] * 4).ravel()
    hi = np.array([[a_hi, a_hi, t0 + on_hi * duration, r_hi]] * 4).ravel()
    return lo, hi


def _polish_space(t):
    """The polish's variables for a trial at times ``t``: the 28 fitted numbers (16 profile
    parameters, 12 of the initial state) in units of ``scale`` (a quarter of each profile bound's
    width; the state's :data:`STATE_SCALE`), with their ``lower`` and ``upper`` bounds (the state is
    unbounded).  Shared by :func:`_polish`, :func:`marker_jacobian` and :func:`fit_shared`."""
    lo, hi = profile_bounds(float(t[-1] - t[0]), float(t[0]))
    scale = np.concatenate([(hi - lo) / 4.0, STATE_SCALE])
    return scale, np.concatenate([lo, np.full(12, -np.inf)]), np.concatenate([hi, np.full(12, np.inf)])


def _simulate(sm: SwingModel, profiles, x0, t):
    ch = activation_channels(profiles, t[0] - 0.05, t[-1] + 0.05)
    X, status, _ = sm.cm.module.integrate(t, np.ascontiguousarray(x0), ch.x, ch.c, sm.p, RTOL, ATOL, 200_000)
    if status != 0:
        return X, None
    return X, sm.cm.module.evaluate(t, X, ch.x, ch.c, sm.p)


def _markers_tight(sm: SwingModel, p, t, pvec=None):
    """Simulated markers ``(n, 8)`` (m) at times ``t`` of the 28 fitted numbers ``p`` (16 profile
    parameters, then the 12 of the initial state), with the polish's tighter integration
    (:data:`POLISH_RTOL`) and the model's parameter vector ``pvec`` (default ``sm.p``).  Returns
    ``(markers, 0)``, or ``(None, status)`` if the integration fails."""
    pvec = sm.p if pvec is None else pvec
    ch = activation_channels(np.asarray(p[:16], float).reshape(4, 4), t[0] - 0.05, t[-1] + 0.05)
    X, status, _ = sm.cm.module.integrate(t, np.ascontiguousarray(p[16:], dtype=float), ch.x, ch.c, pvec,
                                          POLISH_RTOL, POLISH_RTOL * 1e-2, 400_000)
    if status != 0:
        return None, status
    return sm.cm.module.evaluate(t, X, ch.x, ch.c, pvec)[:, :8], 0


def start_from_kinematics(sm: SwingModel, kin: Kinematics):
    """The fit's start: profiles fitted to the inverse-dynamics activations and the kinematic state
    at the first frame.  Returns ``(profiles, state, required_activations)``."""
    A = required_activations(sm, kin)
    return fit_profiles(kin.t, A), kin.state[0].copy(), A


def fit_swing(sm: SwingModel, kin: Kinematics, restarts: int = RESTARTS, maxfev: int = 3000,
              start=None, progress=None, polish: bool = True, global_budget: int = GLOBAL_BUDGET,
              seed: int = GLOBAL_SEED) -> SwingFitResult:
    """Fit the activation profiles and the initial state to one trial's markers by Nelder-Mead
    (scipy's adaptive variant, suited to this many dimensions), with bounds by the sine
    transformation.

    The stages:

    1. **global** (``global_budget`` simulations, 0 to skip): CMA-ES (:func:`_global_stage`) over
       all 28 transformed variables from the start.  A simplex is local: from the kinematic start it
       can settle in a valley whose floor lies above the noise (the chapter shows one);
       the evolution strategy samples a population around a mean that it moves and reshapes, and
       crosses ridges the simplex cannot;
    2. **simplex** (the source paper's method), from the kinematic start *and* from the CMA-ES
       point: the initial state alone first (12 dimensions, with the activations held), then
       everything, restarting up to ``restarts`` times from the best point with a fresh simplex
       (until a restart gains under 0.1 % of RMS); ``maxfev`` simulations per run;
    3. **polish** (``polish``) of each branch: trust-region least squares (:func:`_polish`).

    The better branch is the result: neither start is always the better one (both are recorded in
    ``stages``, each stage's RMS after the simulations so far, so that the paper's method is
    compared with the global stage on every trial; ``nelder_mead`` is the paper's branch before
    its polish).  (Fitting a growing window of the
    swing first, a continuation, was tried and ended in worse valleys.)"""
    t = kin.t
    T = float(t[-1] - t[0])
    lo, hi = profile_bounds(T, float(t[0]))
    if start is None:
        P0, x0, _ = start_from_kinematics(sm, kin)
    else:
        P0, x0 = start
    P0 = np.clip(np.asarray(P0, float).reshape(4, 4), lo.reshape(4, 4), hi.reshape(4, 4))
    x0 = np.asarray(x0, float)
    Mk = kin.markers
    count = [0]

    def decode(z):
        return bounded(z[:16], lo, hi).reshape(4, 4), x0 + z[16:] * STATE_SCALE

    def encode(P, x):
        return np.concatenate([unbounded(np.ravel(P), lo, hi), (np.asarray(x) - x0) / STATE_SCALE])

    def make_cost(n):
        tn = t[:n]

        def cost(z):
            count[0] += 1
            P, x = decode(z)
            X, Y = _simulate(sm, P, x, tn)
            if Y is None or not np.all(np.isfinite(Y[:, :8])):
                return FAIL_COST
            return float(np.mean((Y[:, :8] - Mk[:n]) ** 2))
        return cost

    def run(cost, z, free=slice(None)):
        """One Nelder-Mead run over the variables ``free`` (the others held), from ``z``."""
        steps = np.concatenate([np.full(16, 0.4), np.full(12, 2.0)])[free]
        zf = z[free]
        simplex = np.vstack([zf] + [zf + np.eye(len(zf))[i] * steps[i] for i in range(len(zf))])

        def sub(y):
            w = z.copy()
            w[free] = y
            return cost(w)

        res = minimize(sub, zf, method="Nelder-Mead",
                       options={"initial_simplex": simplex, "maxfev": maxfev, "adaptive": True,
                                "xatol": 1e-4, "fatol": 1e-12})
        out = z.copy()
        out[free] = res.x
        return float(res.fun), out

    clock = time.perf_counter()
    full = make_cost(kin.n)
    z = encode(P0, x0)
    start_rms = float(np.sqrt(full(z)))
    stages = [("start", count[0], start_rms)]

    def say(label, f):
        stages.append((label, count[0], float(np.sqrt(f))))
        if progress:
            progress(f"{kin.name}: {label}: RMS {1e3 * stages[-1][2]:.2f} mm after {count[0]} simulations")

    def simplex(z, label):
        # the initial state first, with the activations held: the state is what the kinematic
        # estimate gets most wrong (rates at the first frame), and 12 dimensions converge fast
        f, z = run(full, z, slice(16, None))
        best = (f, z)
        for k in range(restarts + 1):
            f, z = run(full, best[1])
            if f < best[0]:
                gain = best[0] - f
                best = (f, z)
                if k > 0 and gain < 2e-3 * f:      # RMS gained < 0.1 %
                    break
            elif k > 0:
                break
        say(label, best[0])
        return best

    branches = [("simplex from the kinematic start", z)]
    if global_budget > 0:
        f, zg = _global_stage(full, z, global_budget, seed)
        say("global stage (CMA-ES)", f)
        branches.append(("simplex from the CMA-ES point", zg))
    ends = []
    for label, zb in branches:
        f, zb = simplex(zb, label)
        P, x = decode(zb)
        if label.endswith("kinematic start"):
            nm = (count[0], float(np.sqrt(f)))
        if polish:
            Pp, xp, fp = _polish(sm, kin, P, x, count)
            if fp < f:
                P, x, f = Pp, xp, fp
            say(f"{label}, polished (least squares)", f)
        ends.append((f, P, x))
    f, P, x = min(ends, key=lambda e: e[0])
    return SwingFitResult(kin.name, P, x, float(np.sqrt(f)), count[0], time.perf_counter() - clock,
                          P0, x0, start_rms, nm, stages)


def _global_stage(cost, z0, budget: int, seed: int, stds=None):
    """CMA-ES (``cma.CMAEvolutionStrategy``) on ``cost`` from ``z0`` (the 28 transformed variables
    of :func:`fit_swing`): step size :data:`GLOBAL_SIGMA` times the simplex's initial steps (0.4 for
    the profiles' transformed variables, 2 for the scaled state offsets), population
    :data:`GLOBAL_POPSIZE`, at most ``budget`` evaluations, seeded.  ``stds`` replaces those
    per-variable scales (another problem's).  Returns ``(best cost, best z)``."""
    import cma

    if stds is None:
        stds = np.concatenate([np.full(16, 0.4), np.full(12, 2.0)])
    es = cma.CMAEvolutionStrategy(np.asarray(z0, float), GLOBAL_SIGMA,
                                  {"CMA_stds": stds.tolist(), "popsize": GLOBAL_POPSIZE, "maxfevals": budget,
                                   "seed": int(seed), "verbose": -9, "tolfun": 1e-12, "tolx": 1e-6})
    best = (float(cost(z0)), np.asarray(z0, float).copy())
    while not es.stop():
        X = es.ask()
        f = [float(cost(x)) for x in X]
        es.tell(X, f)
        k = int(np.argmin(f))
        if f[k] < best[0]:
            best = (f[k], np.array(X[k], float))
    return best


def _polish(sm: SwingModel, kin: Kinematics, P, x, count, max_nfev: int = POLISH_NFEV):
    """Gauss-Newton polish (scipy's trust-region reflective least squares, bounds kept) of a
    Nelder-Mead result: the simplex finds the valley, but crawls along its floor; near the minimum
    a least-squares method with finite-difference Jacobians converges in a few dozen of them."""
    t, Mk = kin.t, kin.markers
    scale, lower, upper = _polish_space(t)
    p0 = np.clip(np.concatenate([np.ravel(P), x]), lower, upper)

    def fun(y):
        count[0] += 1
        Y, _ = _markers_tight(sm, p0 + y * scale, t)
        return np.full(Mk.size, 1.0) if Y is None else (Y - Mk).ravel()

    res = least_squares(fun, np.zeros_like(p0), bounds=((lower - p0) / scale, (upper - p0) / scale),
                        method="trf", diff_step=1e-4, x_scale=1.0, max_nfev=max_nfev, xtol=1e-8, ftol=1e-10)
    p = p0 + res.x * scale
    f = float(np.mean(res.fun ** 2))
    return p[:16].reshape(4, 4), p[16:], f


def marker_jacobian(sm: SwingModel, kin: Kinematics, profiles, state, step: float = 1e-3) -> np.ndarray:
    """Jacobian ``(8 n, 28)`` (m per unit) of the simulated markers (flattened row-major, the
    :data:`gymbar.core.markers.MARKER_COLUMNS` of every frame) in the fitted parameters: the 16
    profile parameters, then the 12 numbers of the initial state.  One-sided finite differences,
    each parameter stepped by ``step`` times its scale (a quarter of its bounds' width; the state's
    :data:`STATE_SCALE`) towards the inside of its bounds, with the polish's tighter integration.
    A profile parameter that the fit left at a bound is an active constraint: its column is zero
    (held), the linear null's approximation of a parameter that cannot move out.  The
    linearisation behind :func:`gymbar.analysis.evaluation.submodel_null`."""
    t = kin.t
    scale, lo, hi = _polish_space(t)
    p0 = np.concatenate([np.ravel(profiles), np.asarray(state, float)])

    def sim(p):
        Y, status = _markers_tight(sm, p, t)
        if Y is None:
            raise RuntimeError(f"{kin.name}: the fitted swing does not integrate (status {status})")
        return Y.ravel()

    y0 = sim(p0)
    J = np.zeros((y0.size, p0.size))
    for i in range(p0.size):
        h = step * scale[i]
        if i < 16:
            room_up, room_down = hi[i] - p0[i], p0[i] - lo[i]
            if min(room_up, room_down) < 1e-6 * scale[i]:
                continue
            h = h if room_up >= room_down else -h
        p = p0.copy()
        p[i] += h
        J[:, i] = (sim(p) - y0) / h
    return J


# ------------------------------------------------------------------------------------------------
# the measured values within their uncertainty
# ------------------------------------------------------------------------------------------------
SHARED_NFEV = 60       # function evaluations of the session refit (:func:`fit_shared`)


@dataclass
class SharedPrior:
    """Measured values with their covariance: ``names`` (the model's parameter names), ``values``
    (as measured), ``L`` with ``L L' = cov`` (a value is ``values + L u``, ``u`` in standard
    errors), ``source``: which file said so."""

    names: list
    values: np.ndarray
    L: np.ndarray
    source: dict


def shared_prior(torque_file=None, shoulder_file=None, torque_results: dict | None = None) -> SharedPrior:
    """:class:`SharedPrior` of the torque surfaces (``actions.<action>.cov`` of ``torque.json``) and
    the shoulder's stiffness and damping (``standard_error``, ``correlation`` of ``shoulder.json``).
    A covariance that is not positive definite to rounding is clipped at zero eigenvalues."""
    names, values, blocks, source = [], [], [], {}
    if torque_results is None and torque_file is not None:
        torque_results = _read_json(torque_file)
    if torque_results is not None:
        for channel, (_, _, action) in GENERATORS.items():
            entry = torque_results.get("actions", {}).get(action, {})
            cov = entry.get("cov")
            if cov is None:
                raise DataError(f"{torque_file or 'torque results'}: key 'actions.{action}.cov': missing; expected "
                                f"the 9 x 9 covariance of {list(generators.PARAM_NAMES)}")
            cov = np.asarray(cov, float)
            if cov.shape != (9, 9) or not np.all(np.isfinite(cov)):
                raise DataError(f"{torque_file or 'torque results'}: key 'actions.{action}.cov': expected a "
                                f"finite 9 x 9 matrix, got shape {cov.shape}")
            names += [f"{channel[2:]}_{n}" for n in generators.PARAM_NAMES]
            values += [float(entry["params"][n]) for n in generators.PARAM_NAMES]
            blocks.append(cov)
        source["torque"] = str(torque_file or "given")
    if shoulder_file is not None:
        sh = _read_json(shoulder_file)
        try:
            se = sh["standard_error"]
            sk, sc, rho = float(se["stiffness"]), float(se["damping"]), float(sh.get("correlation", 0.0))
            k, c = float(sh["shoulder"]["stiffness"]), float(sh["shoulder"]["damping"])
        except (KeyError, TypeError, ValueError) as err:
            raise DataError(f"{shoulder_file}: keys 'shoulder.stiffness', 'shoulder.damping', "
                            f"'standard_error.stiffness', 'standard_error.damping': expected numbers ({err})")
        names += ["k_s", "b_s"]
        values += [k, c]
        blocks.append(np.array([[sk * sk, rho * sk * sc], [rho * sk * sc, sc * sc]]))
        source["shoulder"] = str(shoulder_file)
    q = len(names)
    cov = np.zeros((q, q))
    i = 0
    for b in blocks:
        cov[i:i + len(b), i:i + len(b)] = b
        i += len(b)
    w, V = np.linalg.eigh(cov)
    L = V * np.sqrt(np.clip(w, 0.0, None))
    return SharedPrior(names, np.array(values), L, source)


def value_jacobian(sm: SwingModel, kin: Kinematics, profiles, state, prior: SharedPrior,
                   step: float = 0.02) -> np.ndarray:
    """Jacobian ``(8 n, q)`` (m per standard error) of a fitted trial's simulated markers (flattened
    row-major) in the measured values of ``prior``, along the columns of ``prior.L`` (independent
    directions of one standard error each; a direction of zero variance is a zero column).  Central
    differences of ``step`` standard errors, with the polish's tighter integration.  What a
    measured value's error does to the swing, for the null of
    :func:`gymbar.analysis.evaluation.submodel_null` (``shared``)."""
    idx = [sm.cm.param_names.index(n) for n in prior.names]
    p = np.concatenate([np.ravel(profiles), np.asarray(state, float)])

    def sim(pvec):
        Y, status = _markers_tight(sm, p, kin.t, pvec)
        if Y is None:
            raise RuntimeError(f"{kin.name}: the fitted swing does not integrate with a measured value "
                               f"moved by {step} standard errors (status {status})")
        return Y.ravel()

    G = np.zeros((kin.markers.size, len(prior.names)))
    for j in range(len(prior.names)):
        col = prior.L[:, j]
        if not np.any(col):
            continue
        plus, minus = sm.p.copy(), sm.p.copy()
        plus[idx] = np.asarray(sm.p)[idx] + step * col
        minus[idx] = np.asarray(sm.p)[idx] - step * col
        G[:, j] = (sim(plus) - sim(minus)) / (2.0 * step)
    return G


def with_values(sm: SwingModel, names, values) -> SwingModel:
    """A copy of ``sm`` with the parameters ``names`` set to ``values``."""
    params = dict(sm.params)
    params.update({n: float(v) for n, v in zip(names, values)})
    return SwingModel(sm.model, params, dict(sm.sources))


def fit_shared(sm: SwingModel, kins: list, fits: list, prior: SharedPrior, noise_sd: float,
               max_nfev: int = SHARED_NFEV, progress=None):
    """One least-squares refit of a whole session: every trial's activations and initial state
    (from ``fits``, a list of ``(profiles, state)``) *and* the measured values of ``prior``, which
    are the same gymnast in every trial, pulled towards their measurement by their covariance.

    The objective is ``sum_k |markers_k - simulated_k|^2 / noise_sd^2 + |u|^2`` with the values
    ``prior.values + prior.L u``: marker noise and measurement error, each in its own units.
    Trust-region least squares with a Jacobian by one-sided finite differences, assembled by
    blocks (a trial's own parameters touch only its rows).

    Returns ``(model, fits, info)``: the model with the refitted values, the refitted ``(profiles,
    state)`` per trial, and ``info`` (``u``: the whitened shifts; ``values`` and ``shift_se``, each
    value's shift in its own standard errors, by name; ``rms_m`` per trial; the simulations used).
    The null of the refitted session needs the markers' Jacobian in the values at the solution:
    :func:`value_jacobian`."""
    q = len(prior.names)
    idx = [sm.cm.param_names.index(n) for n in prior.names]
    per = []
    for kin, (P, x) in zip(kins, fits):
        scale, lower, upper = _polish_space(kin.t)
        p0 = np.clip(np.concatenate([np.ravel(P), np.asarray(x, float)]), lower, upper)
        per.append((kin, p0, scale, (lower - p0) / scale, (upper - p0) / scale))
    count = [0]

    def params(u):
        p = sm.p.copy()
        p[idx] = prior.values + prior.L @ u
        return p

    def sim(k, y, pvec):
        kin, p0, scale, _, _ = per[k]
        count[0] += 1
        Y, _ = _markers_tight(sm, p0 + y * scale, kin.t, pvec)
        if Y is None:
            return np.full(kin.markers.size, 1.0 / noise_sd)
        return (Y - kin.markers).ravel() / noise_sd

    sizes = [k[0].markers.size for k in per]
    rows = np.cumsum([0] + sizes)

    def split(z):
        return z[:q], [z[q + 28 * k:q + 28 * (k + 1)] for k in range(len(per))]

    def fun(z):
        u, ys = split(z)
        pv = params(u)
        return np.concatenate([sim(k, y, pv) for k, y in enumerate(ys)] + [u])

    def jac(z):
        u, ys = split(z)
        pv = params(u)
        r0 = [sim(k, y, pv) for k, y in enumerate(ys)]
        J = np.zeros((rows[-1] + q, q + 28 * len(per)))
        h = 1e-4
        for j in range(q):
            if not np.any(prior.L[:, j]):
                continue
            du = np.zeros(q)
            du[j] = h
            pj = params(u + du)
            for k, y in enumerate(ys):
                J[rows[k]:rows[k + 1], j] = (sim(k, y, pj) - r0[k]) / h
        J[rows[-1]:, :q] = np.eye(q)
        for k, y in enumerate(ys):
            _, _, _, ylo, yhi = per[k]
            for i in range(28):
                step = 1e-4 if y[i] + 1e-4 <= yhi[i] else -1e-4
                yy = y.copy()
                yy[i] += step
                J[rows[k]:rows[k + 1], q + 28 * k + i] = (sim(k, yy, pv) - r0[k]) / step
        return J

    lower = np.concatenate([np.full(q, -np.inf)] + [k[3] for k in per])
    upper = np.concatenate([np.full(q, np.inf)] + [k[4] for k in per])
    z0 = np.zeros(q + 28 * len(per))
    res = least_squares(fun, z0, jac=jac, bounds=(lower, upper), method="trf", x_scale=1.0,
                        max_nfev=max_nfev, xtol=1e-10, ftol=1e-10)
    u, ys = split(res.x)
    values = prior.values + prior.L @ u
    new = with_values(sm, prior.names, values)
    out_fits, rms = [], []
    f = res.fun
    for k, y in enumerate(ys):
        kin, p0, scale, _, _ = per[k]
        p = p0 + y * scale
        out_fits.append((p[:16].reshape(4, 4), p[16:]))
        rms.append(float(np.sqrt(np.mean(f[rows[k]:rows[k + 1]] ** 2)) * noise_sd))
        if progress:
            progress(f"{kin.name}: session refit: RMS {1e3 * rms[-1]:.2f} mm")
    sd = np.sqrt(np.sum(prior.L ** 2, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(sd > 0, (values - prior.values) / sd, 0.0)
    info = {"u": u, "values": dict(zip(prior.names, values.tolist())), "shift_se": dict(zip(prior.names, shift.tolist())),
            "rms_m": rms, "n_sim": count[0], "nfev": int(res.nfev), "status": int(res.status),
            "cost_start": float(0.5 * np.sum(fun(z0) ** 2)), "cost": float(res.cost)}
    return new, out_fits, info


def simulate_fit(sm: SwingModel, kin: Kinematics, profiles, state) -> pd.DataFrame:
    """The fitted swing at the trial's frames: state, markers, outputs (contact force ...) and the
    activations, as a DataFrame (times from the first frame)."""
    from gymbar.core.simulate import simulate

    ch = activation_channels(profiles, kin.t[0] - 0.05, kin.t[-1] + 0.05)
    sw = simulate(sm.cm, sm.params, state, kin.t, ch, rtol=RTOL, atol=ATOL)
    return sw.frame


def result_to_dict(r: SwingFitResult) -> dict:
    return {"name": r.name, "profiles": np.round(r.profiles, 6).tolist(), "state": np.round(r.state, 8).tolist(),
            "rms_m": round(r.rms, 7), "n_sim": r.n_sim, "seconds": round(r.seconds, 1),
            "start_profiles": np.round(r.start_profiles, 6).tolist(), "start_state": np.round(r.start_state, 8).tolist(),
            "start_rms_m": round(r.start_rms, 7), "history": [[int(a), round(b, 7)] for a, b in r.history],
            "nelder_mead": {"n_sim": int(r.nelder_mead[0]), "rms_m": round(float(r.nelder_mead[1]), 7)},
            "stages": [{"stage": a, "n_sim": int(b), "rms_m": round(float(c), 7)} for a, b, c in r.stages]}


def result_from_dict(d: dict) -> SwingFitResult:
    return SwingFitResult(d["name"], np.array(d["profiles"]), np.array(d["state"]), d["rms_m"], d["n_sim"],
                          d["seconds"], np.array(d["start_profiles"]), np.array(d["start_state"]),
                          d["start_rms_m"], (d["nelder_mead"]["n_sim"], d["nelder_mead"]["rms_m"]),
                          [(g["stage"], g["n_sim"], g["rms_m"]) for g in d["stages"]] if "stages" in d
                          else [("", int(n), rms) for n, rms in d["history"]])


# ------------------------------------------------------------------------------------------------
# a whole session, from the command line
# ------------------------------------------------------------------------------------------------
CHAPTER_FILES = {"segments_file": "data/inertia/segments.json", "bar_file": "data/bar/bar.json",
                 "shoulder_file": "data/shoulder/shoulder.json", "torque_file": "data/torque/torque.json"}


def fit_session(session, files: dict | None = None, trials=None, restarts: int = RESTARTS, maxfev: int = 3000,
                progress=None, global_budget: int = GLOBAL_BUDGET, refit: bool = True) -> dict:
    """Fit every trial (or ``trials``) of a session with the model assembled from ``files``
    (:data:`CHAPTER_FILES` keys), then (``refit``) refit the whole session with the measured values
    of chapters 4 and 5 free within their uncertainty (:func:`fit_shared`).  Returns a JSON-ready
    dict: the files, the assembled parameters, one :func:`result_to_dict` per trial (with
    ``mirrored``), the session's noise (:func:`gymbar.analysis.noise.estimate_noise`), the refit
    (``session_refit``) and the total simulations and time."""
    from gymbar.session import read_session

    s = read_session(session)
    files = dict(CHAPTER_FILES if files is None else files)
    sm = assemble_model(s.model, **files)
    prior = shared_prior(files.get("torque_file"), files.get("shoulder_file")) if refit else None
    return fit_session_with(s, sm, files, trials, restarts, maxfev, progress, global_budget, prior)


def fit_session_with(s, sm: "SwingModel", files: dict, trials=None, restarts: int = RESTARTS, maxfev: int = 3000,
                     progress=None, global_budget: int = GLOBAL_BUDGET, prior: "SharedPrior | None" = None) -> dict:
    """:func:`fit_session` for a read session ``s`` and an assembled model ``sm``; the session
    refit runs when ``prior`` is given."""
    from gymbar.analysis.noise import estimate_noise

    session = s.path
    method = ("CMA-ES, then Nelder-Mead, then least squares" if global_budget > 0
              else "Nelder-Mead, then least squares")
    out = {"about": f"Torque-driven swing fits (gymbar.analysis.swing_fit.fit_session: {method})",
           "session": str(session), "files": {k: str(v) for k, v in files.items()},
           "settings": {"restarts": restarts, "maxfev": maxfev, "rtol": RTOL, "atol": ATOL,
                        "global_budget": global_budget, "global_popsize": GLOBAL_POPSIZE,
                        "global_sigma": GLOBAL_SIGMA, "global_seed": GLOBAL_SEED,
                        "shared_nfev": SHARED_NFEV if prior is not None else 0},
           "parameters": {k: sm.params[k] for k in sm.cm.param_names}, "trials": {}}
    names = list(s.trials) if trials is None else list(trials)
    kins, results = [], []
    for name in names:
        kin = kinematics(name, s.trials[name], sm.model)
        r = fit_swing(sm, kin, restarts=restarts, maxfev=maxfev, progress=progress, global_budget=global_budget)
        out["trials"][name] = {**result_to_dict(r), "mirrored": kin.mirrored}
        kins.append(kin)
        results.append(r)
    noise = estimate_noise(kins)
    out["noise"] = noise.to_json()
    n_sim, seconds = sum(r.n_sim for r in results), sum(r.seconds for r in results)
    if prior is not None:
        clock = time.perf_counter()
        _, fits, info = fit_shared(sm, kins, [(r.profiles, r.state) for r in results], prior, noise.white_sd,
                                   progress=progress)
        took = time.perf_counter() - clock
        out["session_refit"] = {
            "about": "every trial's activations and initial state refitted together with the measured values of "
                     "chapters 4 and 5 (shoulder spring and damper, torque surfaces), pulled towards their "
                     "measurement by their covariance (gymbar.analysis.swing_fit.fit_shared)",
            "sources": prior.source, "measured": dict(zip(prior.names, prior.values.tolist())),
            "values": info["values"], "shift_se": {k: round(v, 4) for k, v in info["shift_se"].items()},
            "trials": {name: {"profiles": np.round(P, 6).tolist(), "state": np.round(x, 8).tolist(),
                              "rms_m": round(rms, 7)}
                       for name, (P, x), rms in zip(names, fits, info["rms_m"])},
            "cost_start": round(info["cost_start"], 3), "cost": round(info["cost"], 3),
            "nfev": info["nfev"], "status": info["status"], "n_sim": info["n_sim"], "seconds": round(took, 1)}
        n_sim += info["n_sim"]
        seconds += took
    out["n_sim"] = int(n_sim)
    out["seconds"] = round(seconds, 1)
    return out
