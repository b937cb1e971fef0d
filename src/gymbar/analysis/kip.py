"""The kip on a compliant bar: the rigid three-link model of the kip paper ("A dynamic simulation of
high bar movements with bar strain"), its forward-dynamics-like simulation, the identification of the
bar and the FIG-norm checks.

Model (:func:`gymbar.core.model.build_model`, never re-derived here): hands on the bar, shoulder and hip
joints; the bar a point mass ``m0`` on an isotropic spring ``K`` and damper ``B`` in the sagittal
plane; viscous hand friction ``-b theta_1'`` on the arms (``viscous_hand``, Coulomb ``mu = 0``);
rigid arms (``rigid_shoulder``).  The *extended* model adds the visco-elastic shoulder
(``rigid_shoulder=False``: elongation ``e`` along the arm line, stiffness ``k_s``, damping ``b_s``,
taken from the gymnast's separate shoulder test, not identified here).

Conventions (those of :mod:`gymbar.core.model`): the paper's ``xi = [x0, y0, theta_1]`` is the model's
``[x_b, y_b, theta_a]``: bar-centre displacement (m) from the unloaded bar, ``y`` up, and the arm-line
angle (bar -> shoulder, rad) *absolute* from the downward vertical, counter-clockwise.  The joint
angles ``phi_s`` (arm line -> torso line) and ``phi_h`` (torso -> legs) are *relative* (the paper's
``theta_2, theta_3``).  SI units throughout.

Pipeline, as in the paper:

1. :func:`prepare_trial`: markers -> ``xi`` and the joint angles; the joint angles are approximated by
   least-squares quintic splines with twenty knots evenly spaced in time (:func:`angle_spline`),
   which give the prescribed ``eta, eta', eta''``.
2. :func:`simulate_trial`: integrate ``xi`` (and ``e`` in the extended model) from the fitted initial
   value (value and slope at ``t0`` of a quintic least-squares spline of the measured ``xi``, same
   knots) with the prescribed angles.
3. :func:`objective`: the paper's eq. 3, ``Er = 1/(tf - t0) int (xi - xi^E)^T W (xi - xi^E) dt``
   with ``W = diag(1, 1, 1e-3)`` (m^2; trapezoidal rule over the frames).
4. :func:`identify`: ``m0, B, K, b`` by Nelder-Mead (``scipy.optimize.minimize``) in bounded
   log coordinates (:data:`BOUNDS`, logistic transformation), from several starts (:data:`STARTS`),
   each best point restarted once; one identification per trial.  As in the paper the simulated
   ``xi`` is compared unfiltered with the filtered data; ``filtered=True`` passes it through the
   data's Butterworth filter first (leaving out :data:`EDGE` s at either end).  Neither is right:
   the kinematics that drive the model were filtered too.  The two bracket the bar damping.
5. :func:`summarise`: the uncertainty of a gymnast's values is ``mean -+ sqrt((2 SD)^2 + shift^2)``:
   the trial-to-trial SD (the uncertainty of one trial's identification) and the shift of the mean
   between the unfiltered and the filtered comparison (systematic).  The standard error
   ``SD/sqrt(n)`` is shown too, and is too small.
6. :func:`fig_checks`: the paper's FIG-norm inequalities (A1), (C1), (C2) with ``m = m0 + 60`` kg.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import sympy as sm
import sympy.physics.mechanics as me
from scipy.interpolate import PPoly
from scipy.optimize import minimize
from scipy.signal import butter, sosfiltfilt

from gymbar.core.codegen import compiled_model
from gymbar.files import DataError, max_abs, min_rows, read_json, read_table, strictly_increasing, uniform_step
from gymbar.core.markers import TRIAL_COLUMNS, knot_spline, line_angle, wrap_relative
from gymbar.core.model import ModelOptions, build_model
from gymbar.core.parameters import model_parameters, parameter_vector
from gymbar.core.simulate import simulate_arrays
from gymbar.core.channels import Channels

#: the rigid three-link model of the paper, and the extension with a visco-elastic shoulder
RIGID = ModelOptions(drive="angle", bar_damping="viscous", viscous_hand=True, rigid_shoulder=True)
EXTENDED = ModelOptions(drive="angle", bar_damping="viscous", viscous_hand=True, rigid_shoulder=False)
MODELS = {"rigid": RIGID, "extended": EXTENDED}

KIP_COLUMNS = TRIAL_COLUMNS
N_KNOTS = 20                      # knots of the angle splines, evenly spaced in time (paper)
W = np.array([1.0, 1.0, 1e-3])    # the paper's weights of (x0, y0, theta_1)
RTOL, ATOL = 1e-7, 1e-9           # integration tolerances of the fits
FILTER = (3, 5.0)                 # the data's low-pass: Butterworth order, cut-off (Hz), zero lag
EDGE = 0.15                       # s, filtered comparison: frames this close to either end are left out

#: identified parameters: name -> (model parameter, unit, lower bound, upper bound)
IDENTIFIED = {
    "m0": ("m_bar", "kg", 0.5, 300.0),
    "B": ("bar_damping", "N s/m", 0.5, 5000.0),
    "K": ("k_bar", "N/m", 2.0e3, 2.0e5),
    "b": ("hand_damping", "N m s/rad", 0.01, 100.0),
}
NAMES = tuple(IDENTIFIED)
BOUNDS = np.log([[IDENTIFIED[n][2], IDENTIFIED[n][3]] for n in NAMES])
#: Nelder-Mead starts (m0 kg, B N s/m, K N/m, b N m s/rad): a light, lightly damped bar; the paper's
#: Table 1 (RI); a soft, heavily damped one
STARTS = ((15.0, 50.0, 2.5e4, 3.0), (47.8, 735.0, 2.85e4, 4.79), (30.0, 300.0, 1.5e4, 1.0))

#: the paper's Table 1 (m0 kg, B N s/m, K N/m, b, Er)
TABLE_1 = {
    "RI": {"m0": 47.8, "B": 735.0, "K": 2.85e4, "b": 4.79, "Er": 9.81e-5},
    "YY": {"m0": 38.6, "B": 763.0, "K": 2.80e4, "b": 4.57, "Er": 5.83e-5},
}


class KipDataError(DataError):
    """A kip data file is not as expected (each message names the file, column or key)."""


# ------------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------------
def read_trial(path) -> pd.DataFrame:
    """A kip trial CSV: columns :data:`KIP_COLUMNS` (s, m), strictly increasing uniform ``t``,
    at least 40 frames, finite numbers, |coordinate| <= 5 m (:func:`gymbar.files.read_table`)."""
    return read_table(
        path, KIP_COLUMNS, units={"t": "s", **{c: "m" for c in KIP_COLUMNS[1:]}}, what="a kip trial CSV file",
        rules=(min_rows(40, "frames", " for a kip"), strictly_increasing("t"), uniform_step("t", 1e-3, 1e-6),
               max_abs(KIP_COLUMNS[1:], 5.0, "they look like millimetres, not metres")),
        error=KipDataError)


def read_body(path) -> dict:
    """A gymnast's body file: ``gravity``, ``subject.mass``, ``segments.{arms,torso,legs}.{length,
    mass, com, inertia}``, ``bar.radius`` and ``shoulder.{stiffness, damping}`` (all positive)."""
    body = read_json(path, "no such file", KipDataError)
    keys = [("gravity",), ("subject", "mass"), ("bar", "radius"), ("shoulder", "stiffness"),
            ("shoulder", "damping")]
    keys += [("segments", s, k) for s in ("arms", "torso", "legs") for k in ("length", "mass", "com", "inertia")]
    problems = []
    for key in keys:
        node = body
        for k in key:
            node = node.get(k) if isinstance(node, dict) else None
        name = ".".join(key)
        if node is None:
            problems.append(f"{path}: key {name!r} is missing")
        elif isinstance(node, bool) or not isinstance(node, (int, float)) or not node > 0:
            problems.append(f"{path}: key {name!r} must be a positive number, got {node!r}")
    if problems:
        raise KipDataError(problems)
    return body


def read_study(folder, dataset: str) -> dict:
    """``{gymnast: {"body": dict, "trials": {name: DataFrame}}}`` from ``folder/<gymnast>.json`` and
    ``folder/<dataset>/<gymnast>/trial_*.csv``."""
    folder = Path(folder)
    base = folder / dataset
    if not base.is_dir():
        raise KipDataError(f"{base}: no such folder (expected {folder}/{dataset}/<gymnast>/trial_*.csv)")
    out = {}
    for gdir in sorted(p for p in base.iterdir() if p.is_dir()):
        files = sorted(gdir.glob("trial_*.csv"))
        if not files:
            raise KipDataError(f"{gdir}: no trial_*.csv files")
        out[gdir.name] = {"body": read_body(folder / f"{gdir.name}.json"),
                          "trials": {f.stem: read_trial(f) for f in files}}
    if not out:
        raise KipDataError(f"{base}: no gymnast folders")
    return out


# ------------------------------------------------------------------------------------------------
# markers -> angles, splines, trials
# ------------------------------------------------------------------------------------------------
def marker_angles(frame: pd.DataFrame) -> pd.DataFrame:
    """``theta_a`` (arm line), ``phi_s``, ``phi_h`` (rad) and the bar-shoulder distance ``arm`` (m)."""
    B = frame[["bar_x", "bar_y"]].to_numpy(float)
    S = frame[["shoulder_x", "shoulder_y"]].to_numpy(float)
    H = frame[["hip_x", "hip_y"]].to_numpy(float)
    K = frame[["ankle_x", "ankle_y"]].to_numpy(float)
    th_a = line_angle(*(S - B).T)
    th_t = line_angle(*(H - S).T)
    th_l = line_angle(*(K - H).T)
    return pd.DataFrame({"t": frame["t"].to_numpy(float), "theta_a": th_a, "phi_s": wrap_relative(th_t - th_a),
                         "phi_h": wrap_relative(th_l - th_t), "arm": np.hypot(*(S - B).T)})


def angle_spline(t, y, n_knots: int = N_KNOTS, k: int = 5):
    """The paper's angle spline: :func:`gymbar.core.markers.knot_spline` with :data:`N_KNOTS` knots."""
    return knot_spline(t, y, n_knots, k)


@dataclass
class KipTrial:
    """One prepared trial (time from its first frame, s)."""

    name: str
    t: np.ndarray
    xi: np.ndarray                 # (n, 3) measured [x0, y0, theta_1] (m, m, rad)
    markers: np.ndarray            # (n, 8) measured markers (m)
    arm: np.ndarray                # measured bar-shoulder distance (m)
    channels: Channels = field(repr=False)
    splines: dict = field(repr=False)   # name -> BSpline of phi_s, phi_h, x0, y0, theta_1, arm
    angles: pd.DataFrame = field(repr=False, default=None)   # measured theta_a, phi_s, phi_h, arm

    def initial(self, extended: bool, arm_length: float) -> np.ndarray:
        """The fitted initial state: value and slope at ``t0`` of the splines of ``xi`` (and of the
        shoulder elongation ``e = arm - L_a`` in the extended model)."""
        names = ["x0", "y0", "theta_1"] + (["arm"] if extended else [])
        q = [float(self.splines[n](self.t[0])) for n in names]
        u = [float(self.splines[n](self.t[0], 1)) for n in names]
        if extended:
            q[3] -= arm_length
        return np.array(q + u)


def prepare_trial(name: str, frame: pd.DataFrame) -> KipTrial:
    """Markers -> ``xi`` and the 20-knot quintic splines of the joint angles (the prescribed
    ``eta``) and of ``xi`` and the arm length (for the initial value)."""
    t = frame["t"].to_numpy(float)
    t = t - t[0]
    ang = marker_angles(frame)
    xi = np.column_stack([frame["bar_x"], frame["bar_y"], ang["theta_a"]])
    splines = {"phi_s": angle_spline(t, ang["phi_s"]), "phi_h": angle_spline(t, ang["phi_h"]),
               "x0": angle_spline(t, xi[:, 0]), "y0": angle_spline(t, xi[:, 1]),
               "theta_1": angle_spline(t, xi[:, 2]), "arm": angle_spline(t, ang["arm"])}
    channels = Channels.from_ppolys(["phi_s", "phi_h"], [PPoly.from_spline(splines["phi_s"]),
                                                         PPoly.from_spline(splines["phi_h"])])
    return KipTrial(name, t, xi, frame[list(KIP_COLUMNS[1:])].to_numpy(float), ang["arm"].to_numpy(),
                    channels, splines, ang)


# ------------------------------------------------------------------------------------------------
# simulation and objective
# ------------------------------------------------------------------------------------------------
def body_parameters(body: dict, **values) -> dict:
    """Named model parameters from a body file; ``values`` gives the bar and grip (``m0, B, K, b``
    or model names).  Hand Coulomb friction is zero (the paper's grip is purely viscous)."""
    model = {"gravity": body["gravity"], "subject": body["subject"], "segments": body["segments"],
             "bar": {"stiffness": 1.0, "mass": 1.0, "radius": body["bar"]["radius"]},
             "hand": {"friction_coefficient": 0.0},
             "shoulder": {"stiffness": body["shoulder"]["stiffness"], "damping": body["shoulder"]["damping"]}}
    extra = {IDENTIFIED[k][0] if k in IDENTIFIED else k: v for k, v in values.items()}
    extra.setdefault("mu", 0.0)
    return model_parameters(model, **extra)


class Simulator:
    """Fast repeated simulation of one trial with one model: the parameter vector is built once and
    only ``m0, B, K, b`` are changed (for the optimiser)."""

    def __init__(self, trial: KipTrial, body: dict, model: str = "rigid", filtered: bool = False):
        self.trial, self.body, self.model_name = trial, body, model
        rate = 1.0 / float(np.median(np.diff(trial.t)))
        self.sos = butter(FILTER[0], FILTER[1] / (0.5 * rate), output="sos") if filtered else None
        self.extended = model == "extended"
        self.model = compiled_model(MODELS[model])
        self.ch = trial.channels.select(self.model.channels)
        self.p = parameter_vector(self.model.param_names, body_parameters(body, m0=1.0, B=1.0, K=1.0, b=1.0))
        self.idx = [self.model.param_names.index(IDENTIFIED[n][0]) for n in NAMES]
        self.x0 = trial.initial(self.extended, body["segments"]["arms"]["length"])
        self.t = np.ascontiguousarray(trial.t)
        edge = EDGE if filtered else 0.0
        self.inner = (self.t >= self.t[0] + edge - 1e-9) & (self.t <= self.t[-1] - edge + 1e-9)

    def run(self, values):
        """``(X, Y)`` state and outputs at the trial's frames for ``values = (m0, B, K, b)``, or
        ``(None, None)`` if the integration fails."""
        p = self.p.copy()
        p[self.idx] = values
        X, Y, status = simulate_arrays(self.model, p, self.x0, self.t, self.ch, rtol=RTOL, atol=ATOL)
        if status != 0:
            return None, None
        return X, Y

    def xi(self, values):
        """Simulated ``xi`` at the frames (passed through the data's low-pass filter if
        ``filtered``)."""
        X, _ = self.run(values)
        if X is None:
            return None
        return X[:, :3] if self.sos is None else sosfiltfilt(self.sos, X[:, :3], axis=0)

    def objective(self, values) -> float:
        """The paper's eq. 3 (m^2) over the compared frames; 1.0 if the integration fails."""
        xi = self.xi(values)
        if xi is None:
            return 1.0
        k = self.inner
        return objective(self.t[k], xi[k], self.trial.xi[k])


def objective(t, xi, xi_e, weights=W) -> float:
    """Eq. 3: ``1/(tf - t0) int (xi - xi_e)^T W (xi - xi_e) dt`` (trapezoidal rule; m^2 for the
    default W, whose angle weight 1e-3 is per rad^2)."""
    d = np.asarray(xi) - np.asarray(xi_e)
    integrand = (d**2 * np.asarray(weights)).sum(axis=1)
    return float(np.trapezoid(integrand, t) / (t[-1] - t[0]))


def simulate_trial(trial: KipTrial, body: dict, values: dict, model: str = "rigid") -> pd.DataFrame:
    """The simulated kip at the trial's frames: ``t``, ``x0, y0, theta_1`` (and ``e``), the markers,
    the bar contact force (N), for ``values`` = dict of ``m0, B, K, b``."""
    sim = Simulator(trial, body, model)
    X, Y = sim.run([values[n] for n in NAMES])
    if X is None:
        raise RuntimeError(f"kip simulation of {trial.name} failed for {values}")
    out = {"t": trial.t, "x0": X[:, 0], "y0": X[:, 1], "theta_1": X[:, 2]}
    if sim.extended:
        out["e"] = X[:, 3]
    names = sim.model.output_names
    for c in KIP_COLUMNS[1:] + ("contact_force",):
        out[c] = Y[:, names.index(c)]
    return pd.DataFrame(out)


# ------------------------------------------------------------------------------------------------
# identification
# ------------------------------------------------------------------------------------------------
def to_values(z) -> np.ndarray:
    """Unbounded optimiser coordinates -> ``(m0, B, K, b)`` inside :data:`BOUNDS` (logistic in log)."""
    z = np.asarray(z, float)
    lo, hi = BOUNDS[:, 0], BOUNDS[:, 1]
    return np.exp(lo + (hi - lo) / (1.0 + np.exp(-z)))


def to_z(values) -> np.ndarray:
    lo, hi = BOUNDS[:, 0], BOUNDS[:, 1]
    s = (np.log(np.asarray(values, float)) - lo) / (hi - lo)
    s = np.clip(s, 1e-9, 1 - 1e-9)
    return np.log(s / (1.0 - s))


@dataclass
class Identification:
    """Result of :func:`identify` for one trial."""

    trial: str
    model: str
    values: dict          # m0 kg, B N s/m, K N/m, b N m s/rad
    Er: float             # eq. 3 at the optimum, m^2
    n_eval: int
    starts: list          # Er reached from each start


def identify(trial: KipTrial, body: dict, model: str = "rigid", starts=STARTS, maxfev: int = 500,
             restart_maxfev: int = 400, filtered: bool = False) -> Identification:
    """Nelder-Mead on eq. 3 for ``m0, B, K, b`` of one trial, from each of ``starts``; the best end
    point is restarted once (a fresh simplex) to escape a collapsed one."""
    sim = Simulator(trial, body, model, filtered)

    def f(z):
        return sim.objective(to_values(z))

    best, n_eval, reached = None, 0, []
    opts = {"xatol": 1e-4, "fatol": 1e-12, "maxfev": maxfev, "adaptive": False}
    for s in starts:
        r = minimize(f, to_z(s), method="Nelder-Mead", options=opts)
        n_eval += r.nfev
        reached.append(float(r.fun))
        if best is None or r.fun < best.fun:
            best = r
    r = minimize(f, best.x, method="Nelder-Mead", options={**opts, "maxfev": restart_maxfev})
    n_eval += r.nfev
    if r.fun < best.fun:
        best = r
    values = dict(zip(NAMES, (float(v) for v in to_values(best.x))))
    return Identification(trial.name, model, values, float(best.fun), n_eval, reached)


def summarise(values: list[dict], filtered_values: list[dict] | None = None, spread: float = 2.0) -> dict:
    """Across-trial summary of identified values: ``{name: {mean, sd, se, shift, lo, hi, n}}``.

    ``values`` are the identifications with the simulated ``xi`` compared unfiltered (the paper's
    way, the reported ``mean``); ``filtered_values`` (optional) those with the simulated ``xi``
    passed through the data's filter.  ``sd`` is the trial-to-trial standard deviation, the
    uncertainty of one trial's identification; ``shift`` the change of the mean between the two
    comparisons, a systematic uncertainty the data cannot settle (the 5 Hz filter is close to the
    bar's 3 Hz).  The reported interval is ``mean -+ sqrt((spread sd)^2 + shift^2)``.
    ``se = sd / sqrt(n)`` would be the mean's standard error if the trials' errors were independent
    and unbiased: it is shown for comparison and is too small (systematic errors)."""
    out = {}
    n = len(values)
    for name in NAMES:
        v = np.array([d[name] for d in values], float)
        mean = float(v.mean())
        sd = float(v.std(ddof=1)) if n > 1 else float("nan")
        shift = 0.0
        if filtered_values is not None:
            shift = float(np.mean([d[name] for d in filtered_values])) - mean
        half = math.hypot(spread * sd, shift)
        out[name] = {"mean": mean, "sd": sd, "se": sd / math.sqrt(n), "shift": shift,
                     "lo": mean - half, "hi": mean + half, "n": n}
    return out


def held_out_errors(trials: list[KipTrial], body: dict, values: list[dict], model: str) -> list[dict]:
    """Leave-one-out check: each trial simulated with the *mean of the other trials'* identified
    values; returns per trial ``Er`` (m^2), the RMS bar error (m), the RMS theta_1 error (rad) and the
    RMS of all eight marker coordinates (m)."""
    out = []
    for i, trial in enumerate(trials):
        others = [v for j, v in enumerate(values) if j != i]
        mean = {n: float(np.mean([v[n] for v in others])) for n in NAMES}
        sim = simulate_trial(trial, body, mean, model)
        xi = sim[["x0", "y0", "theta_1"]].to_numpy()
        d = xi - trial.xi
        mk = sim[list(KIP_COLUMNS[1:])].to_numpy() - trial.markers
        out.append({"trial": trial.name, "Er": objective(trial.t, xi, trial.xi),
                    "bar_rms": float(np.sqrt(np.mean(d[:, :2] ** 2))),
                    "theta_rms": float(np.sqrt(np.mean(d[:, 2] ** 2))),
                    "marker_rms": float(np.sqrt(np.mean(mk**2)))})
    return out


# ------------------------------------------------------------------------------------------------
# FIG norms
# ------------------------------------------------------------------------------------------------
def fig_checks(m0: float, B: float, K: float, g: float = 9.81, load: float = 60.0) -> dict:
    """The paper's FIG-norm inequalities for a bar ``(m0 kg, B N s/m, K N/m)``:

    * (A1) static traction test: ``(m0 g + 2180)/0.1 <= K <= (m0 g + 2220)/0.08`` (N/m);
    * (C1) oscillation-damping test: ``1.25 <= 2 m ln 2 / B <= 4.9`` (s), ``m = m0 + load``;
    * (C2) its frequency: ``3.0 <= sqrt(K/m - B^2/(4 m^2)) / (2 pi) <= 3.25`` (Hz); an overdamped
      bar (negative radicand) has no frequency and fails.

    Returns ``{"A1": {"low", "value", "high", "pass"}, "C1": {...}, "C2": {...}, "pass"}``."""
    m = m0 + load
    a_lo, a_hi = (m0 * g + 2180.0) / 0.1, (m0 * g + 2220.0) / 0.08
    half = 2.0 * m * math.log(2.0) / B
    rad = K / m - B**2 / (4.0 * m**2)
    freq = math.sqrt(rad) / (2.0 * math.pi) if rad > 0 else float("nan")
    out = {
        "A1": {"low": a_lo, "value": float(K), "high": a_hi, "unit": "N/m", "pass": bool(a_lo <= K <= a_hi)},
        "C1": {"low": 1.25, "value": half, "high": 4.9, "unit": "s", "pass": bool(1.25 <= half <= 4.9)},
        "C2": {"low": 3.0, "value": freq, "high": 3.25, "unit": "Hz",
               "pass": bool(np.isfinite(freq) and 3.0 <= freq <= 3.25)},
    }
    out["pass"] = all(out[k]["pass"] for k in ("A1", "C1", "C2"))
    return out


def fig_table(sets: dict) -> pd.DataFrame:
    """One row per named bar ``{name: {"m0", "B", "K"}}``: the three FIG quantities and verdicts."""
    rows = []
    for name, v in sets.items():
        c = fig_checks(v["m0"], v["B"], v["K"])
        rows.append({"bar": name, "m0 (kg)": v["m0"], "B (N s/m)": v["B"], "K (N/m)": v["K"],
                     "A1 range (N/m)": f"{c['A1']['low']:.0f}-{c['A1']['high']:.0f}",
                     "A1": "pass" if c["A1"]["pass"] else "FAIL",
                     "2m ln2/B (s)": c["C1"]["value"], "C1": "pass" if c["C1"]["pass"] else "FAIL",
                     "frequency (Hz)": c["C2"]["value"], "C2": "pass" if c["C2"]["pass"] else "FAIL"})
    return pd.DataFrame(rows).set_index("bar")


# ------------------------------------------------------------------------------------------------
# equations for display
# ------------------------------------------------------------------------------------------------
def equations_of_motion() -> dict:
    """The paper's eq. 1, ``M(X) X'' + H(X, X') + G(X) + D(X, X') = F``, for the rigid three-link
    model with joint torques (the builder's torque drive, rigid shoulder, viscous hand and bar
    damping, no Coulomb friction), in functions of time for display.

    Kane's method gives ``M u' = f``; the forcing is split by substitution: ``G`` = minus the terms
    with ``g``, ``D`` = minus the terms with ``K, B, b``, ``F`` = the joint-torque terms and ``H`` =
    the rest with the opposite sign (velocity-product terms).  Returns ``M, H, G, D, F`` (Matrix),
    ``X`` (coordinates) and ``symbols``: builder symbol -> paper symbol."""
    opts = ModelOptions(drive="torque", bar_damping="viscous", viscous_hand=True, rigid_shoulder=True)
    model = build_model(opts)
    tf = model.time_form
    M = tf["mass_matrix"]
    f = tf["forcing"].subs(model.tau_f, 0)
    P = {s.name: s for s in f.free_symbols | M.free_symbols if isinstance(s, sm.Symbol)}
    g, K, B, b = P["g"], P["k_bar"], P["bar_damping"], P["hand_damping"]
    t = me.dynamicsymbols._t
    torques = [s for s in f.atoms(sm.Function) if str(s.func) in ("T_s", "T_h")]
    zero = {g: 0, K: 0, B: 0, b: 0}
    tz = {T: 0 for T in torques}
    G = -(f - f.subs(g, 0))
    D = -(f.subs(g, 0) - f.subs({g: 0, K: 0, B: 0, b: 0}))
    F = f.subs(zero) - f.subs({**zero, **tz})
    H = -(f.subs({**zero, **tz}))
    speeds = {u: q.diff(t) for q, u in zip(tf["q"], tf["u"])}

    def simp(m):
        return sm.Matrix(m).applyfunc(lambda e: sm.trigsimp(sm.expand(e)).xreplace(speeds))
    return {"M": simp(M), "H": simp(H), "G": simp(G), "D": simp(D), "F": simp(F),
            "X": sm.Matrix(tf["q"]), "model": model, "t": t}


# ------------------------------------------------------------------------------------------------
# the study (precomputed results for the chapter)
# ------------------------------------------------------------------------------------------------
#: (data set, model) pairs the chapter needs
STUDY = (("threelink", "rigid"), ("realistic", "rigid"), ("realistic", "extended"))


def _round(x, digits=6):
    return float(f"{x:.{digits}g}")


def run_study(folder, study=STUDY, log=print) -> dict:
    """Identify every trial of every gymnast for each (data set, model) of ``study``; summarise,
    FIG-check the means and compute the leave-one-out errors.  Deterministic."""
    folder = Path(folder)
    out = {"about": "Kip identification results (gymbar.analysis.kip.run_study); remake with "
                    "`make kip` (gymbar kip --study data/kip --out data/kip/identification.json --force).",
           "units": {n: IDENTIFIED[n][1] for n in NAMES} | {"Er": "m^2", "bar_rms": "m", "theta_rms": "rad",
                                                            "marker_rms": "m"},
           "results": {}}
    for dataset, model in study:
        data = read_study(folder, dataset)
        for gymnast, d in data.items():
            trials = [prepare_trial(n, fr) for n, fr in d["trials"].items()]
            fits, ffits = [], []
            for tr in trials:
                r = identify(tr, d["body"], model)
                rf = identify(tr, d["body"], model, filtered=True)
                fits.append(r)
                ffits.append(rf)
                log(f"{dataset}/{model}/{gymnast}/{tr.name}: " + ", ".join(f"{k}={v:.4g}" for k, v in r.values.items())
                    + f", Er={r.Er:.3g} ({r.n_eval} evaluations); filtered: "
                    + ", ".join(f"{k}={v:.4g}" for k, v in rf.values.items()))
            vals = [r.values for r in fits]
            summ = summarise(vals, [r.values for r in ffits])
            means = {n: summ[n]["mean"] for n in NAMES}
            held = held_out_errors(trials, d["body"], vals, model)
            out["results"][f"{dataset}/{model}/{gymnast}"] = {
                "dataset": dataset, "model": model, "gymnast": gymnast,
                "trials": [{"trial": r.trial, **{k: _round(v) for k, v in r.values.items()},
                            "Er": _round(r.Er), "n_eval": r.n_eval} for r in fits],
                "filtered_trials": [{"trial": r.trial, **{k: _round(v) for k, v in r.values.items()},
                                     "Er": _round(r.Er), "n_eval": r.n_eval} for r in ffits],
                "summary": {n: {k: _round(v) if k != "n" else v for k, v in s.items()} for n, s in summ.items()},
                "fig": fig_checks(means["m0"], means["B"], means["K"]),
                "held_out": [{k: (_round(v) if k != "trial" else v) for k, v in h.items()} for h in held],
            }
    return out


def load_results(path) -> dict:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise KipDataError(f"{path}: no such file; make it with "
                           "`python -m gymbar.analysis.kip --study data/kip --out data/kip/identification.json`") from None
    if "results" not in data:
        raise KipDataError(f"{path}: key 'results' is missing (not a gymbar.analysis.kip results file)")
    return data


def results_table(results: dict) -> pd.DataFrame:
    """One row per (data set, model, gymnast): mean ± the reported uncertainty (:func:`summarise`)
    of m0, B, K, b; the mean Er and the mean leave-one-out RMS bar error (mm)."""
    rows = []
    for key, r in results["results"].items():
        row = {"data": r["dataset"], "model": r["model"], "gymnast": r["gymnast"]}
        for n in NAMES:
            sm_ = r["summary"][n]
            row[f"{n} ({IDENTIFIED[n][1]})"] = f"{sm_['mean']:.4g} ± {sm_['hi'] - sm_['mean']:.2g}"
        row["Er (m^2)"] = f"{np.mean([t['Er'] for t in r['trials']]):.3g}"
        row["held-out bar RMS (mm)"] = round(1000 * float(np.mean([h["bar_rms"] for h in r["held_out"]])), 2)
        rows.append(row)
    return pd.DataFrame(rows).set_index(["data", "model", "gymnast"])


# ------------------------------------------------------------------------------------------------
# figures
# ------------------------------------------------------------------------------------------------
def plot_angles(trial: KipTrial, ax=None):
    """Measured joint angles (black dots) and their 20-knot quintic splines (lines, knots as circles)."""
    import matplotlib.pyplot as plt

    ax = ax or plt.subplots(figsize=(7, 3.2))[1]
    ang = {"phi_s": "shoulder angle $\\phi_s$", "phi_h": "hip angle $\\phi_h$"}
    tt = np.linspace(trial.t[0], trial.t[-1], 400)
    knots = np.linspace(trial.t[0], trial.t[-1], N_KNOTS)
    for name, label in ang.items():
        sp = trial.splines[name]
        line, = ax.plot(tt, sp(tt), label=label + " (spline)")
        ax.plot(knots, sp(knots), "o", mfc="none", color=line.get_color(), ms=5)
        ax.plot(trial.t, trial.angles[name], ".", ms=2, color="k")
    ax.set_xlabel("time from first frame (s)")
    ax.set_ylabel("joint angle (rad)")
    ax.legend(fontsize=8)
    return ax


def plot_fit(trial: KipTrial, sims: dict, title: str = ""):
    """Measured ``xi`` (dots) and simulated ``xi`` for each ``{label: simulate_trial frame}``."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    labels = [("x0", 1000, "bar $x_0$ (mm)"), ("y0", 1000, "bar $y_0$ (mm)"), ("theta_1", 1, "arm line $\\theta_1$ (rad)")]
    for i, (ax, (name, scale, ylabel)) in enumerate(zip(axes, labels)):
        ax.plot(trial.t, scale * trial.xi[:, i], ".", ms=3, color="k", label="measured")
        for label, sim in sims.items():
            ax.plot(sim["t"], scale * sim[name], label=label)
        ax.set_ylabel(ylabel)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time from first frame (s)")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def plot_stick(frame: pd.DataFrame, every: int = 8, ax=None):
    """Stick figures (bar-shoulder-hip-ankle) of a trial every ``every`` frames."""
    import matplotlib.pyplot as plt

    ax = ax or plt.subplots(figsize=(5, 5))[1]
    n = len(frame)
    for k, i in enumerate(range(0, n, every)):
        r = frame.iloc[i]
        xs = [r.bar_x, r.shoulder_x, r.hip_x, r.ankle_x]
        ys = [r.bar_y, r.shoulder_y, r.hip_y, r.ankle_y]
        ax.plot(xs, ys, "-o", ms=2, lw=1, color=plt.cm.viridis(i / max(n - 1, 1)))
    ax.plot([0], [0], "k+", ms=10)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax
