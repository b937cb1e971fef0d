"""Torque generators: the maximum voluntary joint torque ``T_max(theta, omega)`` and its fit.

The source paper drives its gymnast with torque generators at the shoulder and the hips,
``T = T_max(theta, omega) A(t)`` with ``0 <= A <= 1`` (its eq. 5), whose maximum was measured on an
isokinetic dynamometer.  This module holds the function, the reading and reduction of dynamometer
recordings (``data/torque/``, made by :mod:`gymbar.lab.dynamometer`) and the fit.

The function itself (the nine parameters and their meaning) is in :mod:`gymbar.core.generators`.

"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from gymbar.files import (DataError, max_abs, min_rows, min_value, one_of, read_json, read_table, whole_numbers,
                          write_json_atomic)
from gymbar.core.generators import ACTIONS, GENERATORS, PARAM_NAMES, PARAM_UNITS, isometric_max, tmax
from gymbar.precision import guarded

__all__ = [
    "LOWER", "UPPER", "DYNAMOMETER_COLUMNS", "GRAVITY_COLUMNS", "TorqueDataError",
    "read_protocol", "read_dynamometer", "read_gravity", "fit_gravity", "isokinetic_points",
    "gravity_torque", "best_repetitions", "reduce_repetitions", "TorqueFit", "fit_generator", "load_action",
    "fit_dataset", "results", "write_results", "read_results", "generator_parameters",
]

#: bounds of the fit (same order as :data:`PARAM_NAMES`); ``ecc_ratio > 1`` keeps ``omega_e > 0``
#: and the other bounds are the physiological ranges reported for this function (Yeadon et al. 2006;
#: King et al. 2006; Forrester et al. 2011): without them the velocity terms trade off against
#: each other (a strongly curved Hill curve times a ramp across the concentric range fits as well)
LOWER = np.array([1.0, 1.05, 8.0, 0.1, 0.5, -2.0, 0.2, -1.5, 0.8])
UPPER = np.array([2000.0, 2.0, 40.0, 1.0, 1.0, 2.0, 3.0, 4.5, 10.0])

# --------------------------------------------------------------------------- reading the data

DYNAMOMETER_COLUMNS = ("set", "repetition", "mode", "speed_setpoint_rad_s", "time_s", "angle_rad",
                       "velocity_rad_s", "torque_Nm")
GRAVITY_COLUMNS = ("angle_rad", "torque_Nm")
MODES = ("concentric", "eccentric")
#: |angle| beyond this (rad) can only be degrees; a dynamometer's range is well inside +-2 pi
ANGLE_LIMIT_RAD = 2 * math.pi
#: |velocity| beyond this (rad/s, 860 deg/s) can only be deg/s: isokinetic devices stop near 500 deg/s
VELOCITY_LIMIT_RAD_S = 15.0


class TorqueDataError(DataError):
    """Dynamometer data violate the format; ``.problems`` lists every problem found."""


_UNITS = {"speed_setpoint_rad_s": "rad/s", "time_s": "s", "angle_rad": "rad", "velocity_rad_s": "rad/s",
          "torque_Nm": "N m"}
#: the unit checks: angles and velocities in degrees are far beyond any dynamometer's range in radians
_RADIANS = (max_abs("angle_rad", ANGLE_LIMIT_RAD, "they look like degrees; convert with numpy.radians"),
            max_abs(("velocity_rad_s", "speed_setpoint_rad_s"), VELOCITY_LIMIT_RAD_S,
                    "they look like degrees; convert with numpy.radians"))


def read_dynamometer(path) -> pd.DataFrame:
    """Read one joint action's recording (columns :data:`DYNAMOMETER_COLUMNS`, any order).

    One row per sample: ``set`` and ``repetition`` (integers), ``mode`` (``concentric`` or
    ``eccentric``), the set's ``speed_setpoint_rad_s`` (> 0), ``time_s`` from the start of the
    repetition, the lever's ``angle_rad`` (anatomical flexion angle), ``velocity_rad_s`` (flexion
    positive) and the raw ``torque_Nm`` on the lever (flexion positive, gravity *not* removed).
    Raises :class:`TorqueDataError` naming the file, the line and column and what was expected.
    """
    df = read_table(
        path, DYNAMOMETER_COLUMNS, text_columns=("mode",), units=_UNITS, what="a dynamometer recording (CSV)",
        rules=(min_rows(1, "samples"), *_RADIANS, one_of("mode", MODES), whole_numbers("set", "repetition"),
               min_value("speed_setpoint_rad_s", 0.0, strict=True,
                         why=" (the direction is given by 'mode' and the joint action)")),
        error=TorqueDataError)
    df["set"] = df["set"].astype(int)
    df["repetition"] = df["repetition"].astype(int)
    return df


def read_gravity(path) -> pd.DataFrame:
    """Read a passive gravity trial (columns :data:`GRAVITY_COLUMNS`): the relaxed limb moved
    slowly through the range by the dynamometer; torque (N m, flexion positive) against angle (rad)."""
    return read_table(path, GRAVITY_COLUMNS, units=_UNITS, what="a passive gravity trial (CSV)",
                      rules=(min_rows(3, "samples", " to fit the gravity torque"), *_RADIANS), error=TorqueDataError)


def _load_json(path: Path, missing: str):
    """The JSON content of ``path``; a :class:`TorqueDataError` naming the file if it is missing
    (message ``missing``) or not valid JSON."""
    return read_json(path, missing, TorqueDataError)


def read_protocol(data_dir) -> dict:
    """Read ``protocol.json``: for each action in :data:`ACTIONS`, its ``file``, ``gravity_file``,
    ``joint`` and ``direction``."""
    path = Path(data_dir) / "protocol.json"
    proto = _load_json(path, "file not found")
    problems = []
    actions = proto.get("actions")
    if not isinstance(actions, dict):
        raise TorqueDataError(f"{path}: key 'actions': expected an object action -> description")
    for name, entry in actions.items():
        if name not in ACTIONS:
            problems.append(f"{path}: key 'actions.{name}': unknown action; expected one of {list(ACTIONS)}")
            continue
        for key in ("file", "gravity_file", "joint", "direction"):
            if key not in entry:
                problems.append(f"{path}: key 'actions.{name}.{key}' missing")
        if entry.get("direction") not in (None, ACTIONS[name]):
            problems.append(f"{path}: key 'actions.{name}.direction': expected {ACTIONS[name]}, "
                            f"got {entry.get('direction')!r}")
    if problems:
        raise TorqueDataError(problems)
    return proto


# --------------------------------------------------------------------------- reduction


def fit_gravity(gravity: pd.DataFrame) -> np.ndarray:
    """Gravity torque of limb and lever arm, ``G(theta) = c_s sin(theta) + c_c cos(theta)`` (N m),
    by linear least squares on the passive trial; returns ``(c_s, c_c)``.  A segment's weight
    torque about a horizontal axis is always of this form, whatever the subject's posture."""
    th = gravity["angle_rad"].to_numpy()
    X = np.column_stack([np.sin(th), np.cos(th)])
    coef, *_ = np.linalg.lstsq(X, gravity["torque_Nm"].to_numpy(), rcond=None)
    return coef


def gravity_torque(theta, coef):
    """``c_s sin(theta) + c_c cos(theta)`` (N m) with ``coef`` from :func:`fit_gravity`."""
    theta = np.asarray(theta, dtype=float)
    return coef[0] * np.sin(theta) + coef[1] * np.cos(theta)


def isokinetic_points(df: pd.DataFrame, direction: int, gravity_coef, bin_width=np.radians(10.0),
                      tolerance=0.05, settle_s=0.15, min_samples=2) -> pd.DataFrame:
    """Reduce raw samples to angle-binned isokinetic points, one row per (set, repetition, bin).

    Kept: samples whose lever velocity is within ``tolerance`` (fraction) of the set speed in the
    direction of the set (the isokinetic window: no acceleration, so no inertial torque; its first
    and last samples are dropped too, as is any sample not between two in the window) and at
    least ``settle_s`` after the start of the repetition (activation still rising before).  The
    torque is gravity-corrected (``torque - G(theta)``) and turned into the generator's torque and
    velocity (``d T``, ``d theta'``).  Samples are averaged in angle bins of ``bin_width`` rad so that
    slow sets (many samples) and fast ones (few) weigh alike per angle; bins with fewer than
    ``min_samples`` samples are dropped.  Columns: ``set, repetition, mode, speed_rad_s, theta_rad,
    omega_rad_s, torque_Nm, n``.
    """
    mode_sign = np.where(df["mode"].to_numpy() == "concentric", 1.0, -1.0)
    target = direction * mode_sign * df["speed_setpoint_rad_s"].to_numpy()  # signed joint velocity
    vel = df["velocity_rad_s"].to_numpy()
    inside = pd.Series(np.abs(vel - target) <= tolerance * np.abs(target), index=df.index)
    # erode the window by one sample at each end: the lever may already be accelerating there
    # (inertial torque), while the sampled velocity is still within the tolerance
    key = df.groupby(["set", "repetition"], sort=False).ngroup()
    same_rep = key.eq(key.shift(1)) & key.eq(key.shift(-1))
    inside = inside & same_rep & inside.shift(1, fill_value=False) & inside.shift(-1, fill_value=False)
    keep = inside.to_numpy() & (df["time_s"].to_numpy() >= settle_s)
    d = df.loc[keep].copy()
    th = d["angle_rad"].to_numpy()
    d["theta_rad"] = th
    d["omega_rad_s"] = direction * d["velocity_rad_s"].to_numpy()
    d["torque_gen"] = direction * (d["torque_Nm"].to_numpy() - gravity_torque(th, gravity_coef))
    d["bin"] = np.floor(th / bin_width).astype(int)
    g = d.groupby(["set", "repetition", "bin"], sort=True)
    out = g.agg(mode=("mode", "first"), speed_rad_s=("speed_setpoint_rad_s", "first"),
                theta_rad=("theta_rad", "mean"), omega_rad_s=("omega_rad_s", "mean"),
                torque_Nm=("torque_gen", "mean"), n=("theta_rad", "size")).reset_index()
    out = out[out["n"] >= min_samples].reset_index(drop=True)
    return out


def reduce_repetitions(points: pd.DataFrame, how: str = "best") -> pd.DataFrame:
    """One curve per set from its repetitions.

    ``"best"`` (the default, :func:`best_repetitions`): the repetition with the highest mean torque;
    ``"max"``: the largest torque in each angle bin over the repetitions (upper envelope);
    ``"mean"``: the mean over the repetitions in each bin; ``"all"``: every repetition, unreduced.
    """
    if how == "best":
        return best_repetitions(points)
    if how == "all":
        return points
    if how not in ("max", "mean"):
        raise ValueError(f"how must be 'best', 'max', 'mean' or 'all', got {how!r}")
    g = points.groupby(["set", "bin"], sort=True)
    out = g.agg(mode=("mode", "first"), speed_rad_s=("speed_rad_s", "first"),
                theta_rad=("theta_rad", "mean"), omega_rad_s=("omega_rad_s", "mean"),
                torque_Nm=("torque_Nm", how), n=("n", "sum")).reset_index()
    out["repetition"] = -1
    return out


def best_repetitions(points: pd.DataFrame) -> pd.DataFrame:
    """The maximal-effort curve of each set, by *cross-selection* of its best repetition.

    Effort varies from one repetition to the next as a whole (a factor ``<= 1``: the subject does not
    always reach maximal activation), so the repetition with the highest mean torque is the one to
    keep.  But if the same bins both rank the repetitions and are kept, the ranking also picks the
    repetition whose *noise* happened to be high, an upward bias (the bin-wise maximum over
    repetitions is worse: it picks positive noise in every bin).  So the angle bins that every
    repetition of the set covers are split into a lower and an upper half; the upper half is taken
    from the repetition ranked best on the lower half and vice versa.  Effort is shared by both
    halves, the fast fluctuation is not: the selection follows effort, and the kept values carry
    unselected noise.  Bins outside the common range come from the repetition with the best
    overall mean.  Returns the same columns as :func:`isokinetic_points`."""
    keep = []
    for _, s in points.groupby("set", sort=True):
        nrep = s["repetition"].nunique()
        counts = s.groupby("bin")["repetition"].nunique()
        common = np.sort(counts.index[counts == nrep].to_numpy())
        if nrep == 1 or len(common) < 2:
            best = s.groupby("repetition")["torque_Nm"].mean().idxmax()
            keep.append(s[s["repetition"] == best])
            continue
        half = len(common) // 2
        lower, upper = common[:half], common[half:]

        def ranked_on(bins):
            return s[s["bin"].isin(bins)].groupby("repetition")["torque_Nm"].mean().idxmax()

        rep_for_upper, rep_for_lower = ranked_on(lower), ranked_on(upper)
        overall = ranked_on(common)
        in_common = s["bin"].isin(common)
        pick = np.where(s["bin"].isin(upper), rep_for_upper,
                        np.where(s["bin"].isin(lower), rep_for_lower, overall))
        keep.append(s[(s["repetition"].to_numpy() == pick) & (in_common | (s["repetition"] == overall))])
    return pd.concat(keep, ignore_index=True)


# --------------------------------------------------------------------------- the fit


@dataclass
class TorqueFit:
    """A fitted generator.

    ``params`` in :data:`PARAM_NAMES` order; ``replicates`` the leave-one-set-out refits (one row
    per set left out) and ``cov`` their jackknife covariance; ``cov_jac`` the Jacobian covariance
    ``s^2 (J'J)^-1``; ``rms_Nm`` the RMS residual and
    ``rms_percent`` the same over ``iso_max_Nm``, the fitted maximum isometric torque ``T0 a(0)``."""

    params: np.ndarray
    cov: np.ndarray
    cov_jac: np.ndarray
    replicates: np.ndarray
    rms_Nm: float
    rms_percent: float
    iso_max_Nm: float
    n_points: int
    residuals: np.ndarray
    success: bool
    message: str
    theta_range: tuple = field(default=(0.0, 0.0))
    omega_range: tuple = field(default=(0.0, 0.0))

    @property
    def sigma(self) -> np.ndarray:
        """Standard errors of the parameters (units of :data:`PARAM_UNITS`): the larger of the
        jackknife and the Jacobian estimate, parameter by parameter (see :meth:`surface_sigma`)."""
        return np.maximum(np.sqrt(np.diag(self.cov)), np.sqrt(np.maximum(np.diag(self.cov_jac), 0.0)))

    def jackknife_sigma(self, func) -> float:
        """Jackknife standard error of any scalar function ``func(params)`` of the parameters."""
        vals = np.array([func(p) for p in self.replicates])
        G = vals.size
        return float(np.sqrt((G - 1) / G * np.sum((vals - vals.mean()) ** 2)))

    def surface(self, theta, omega):
        """The fitted ``T_max`` (N m) at flexion angle ``theta`` (rad), generator velocity ``omega`` (rad/s)."""
        return tmax(theta, omega, self.params)

    def surface_sigma(self, theta, omega) -> np.ndarray:
        """The reported standard error (N m) of the fitted surface at (theta, omega): the larger of
        :meth:`surface_sigma_jackknife` and :meth:`surface_sigma_jac`.  The jackknife carries the
        correlation of the points of one set (shared effort) but collapses where a parameter sits
        on a bound in every refit; the Jacobian estimate treats points as independent but does not
        collapse."""
        return np.maximum(self.surface_sigma_jackknife(theta, omega), self.surface_sigma_jac(theta, omega))

    def surface_sigma_jackknife(self, theta, omega) -> np.ndarray:
        """Jackknife standard error (N m) of the fitted surface at (theta, omega): the spread of the
        leave-one-set-out surfaces, ``sqrt((G-1)/G sum_i (T_i - mean T)^2)``."""
        theta, omega = np.broadcast_arrays(np.asarray(theta, float), np.asarray(omega, float))
        G = len(self.replicates)
        vals = np.array([tmax(theta, omega, p) for p in self.replicates])
        return np.sqrt((G - 1) / G * np.sum((vals - vals.mean(axis=0)) ** 2, axis=0))

    def surface_sigma_jac(self, theta, omega) -> np.ndarray:
        """Standard error (N m) of the surface from the Jacobian covariance ``s^2 (J'J)^-1``
        (delta method)."""
        theta, omega = np.broadcast_arrays(np.asarray(theta, float), np.asarray(omega, float))
        G = _param_gradient(theta.ravel(), omega.ravel(), self.params)
        var = np.einsum("ij,jk,ik->i", G, self.cov_jac, G)
        return np.sqrt(np.maximum(var, 0.0)).reshape(theta.shape)


def _param_gradient(theta, omega, p, rel=1e-6):
    """d tmax / d params (n x 9) by central differences."""
    G = np.empty((theta.size, p.size))
    for j in range(p.size):
        h = rel * max(abs(p[j]), 1e-3)
        up, dn = p.copy(), p.copy()
        up[j] += h
        dn[j] -= h
        G[:, j] = (tmax(theta, omega, up) - tmax(theta, omega, dn)) / (2 * h)
    return G


def _start(theta, omega, torque):
    slow = np.abs(omega) < 1.2
    sel = slow if slow.sum() >= 3 else np.ones_like(slow)
    i = np.argmax(np.where(sel, torque, -np.inf))
    span = float(np.ptp(theta)) if theta.size > 1 else 1.0
    return np.array([1.1 * torque[i], 1.4, 20.0, 0.4, 0.75, 0.0, 1.0, theta[i], max(1.5 * span, 1.0)])


def _least_squares(theta, omega, torque, starts):
    def resid(p):
        return tmax(theta, omega, p) - torque

    best = None
    for s in starts:
        s = np.clip(s, LOWER + 1e-6 * (UPPER - LOWER), UPPER - 1e-6 * (UPPER - LOWER))
        r = least_squares(resid, s, bounds=(LOWER, UPPER), method="trf", x_scale="jac",
                          xtol=1e-10, ftol=1e-10, max_nfev=4000)
        if best is None or r.cost < best.cost - 1e-9 * max(best.cost, 1.0):
            best = r
    return best


def fit_generator(theta, omega, torque, groups=None, x0=None) -> TorqueFit:
    """Fit the nine parameters to points ``(theta, omega, torque)`` (rad, rad/s, N m; generator
    convention) by bounded nonlinear least squares (``scipy.optimize.least_squares``, ``trf``,
    bounds :data:`LOWER`/:data:`UPPER`), from a data-driven start and two perturbed ones.

    Uncertainty: a delete-one-group jackknife over ``groups`` (one group per set, i.e. per speed;
    default: the distinct values of ``omega`` rounded to 0.1 rad/s), each refit started from the
    full fit.  A set's points share its repetition's effort and slow fluctuation, so they are not
    independent; the plain ``s^2 (J'J)^-1`` would be too optimistic, and the jackknife also carries
    the sensitivity of the fit to any one speed."""
    theta, omega, torque = (np.asarray(v, dtype=float) for v in (theta, omega, torque))
    n = theta.size
    if n <= len(PARAM_NAMES):
        raise ValueError(f"{n} points for {len(PARAM_NAMES)} parameters")
    base = _start(theta, omega, torque) if x0 is None else np.asarray(x0, dtype=float)
    starts = [base,
              base * np.array([1.0, 1.2, 0.7, 0.6, 0.9, 1.0, 0.6, 1.0, 1.3]) + [0, 0, 0, 0, 0, -0.5, 0, 0, 0],
              base * np.array([1.05, 0.9, 1.5, 1.5, 1.1, 1.0, 1.5, 1.0, 0.8]) + [0, 0, 0, 0, 0, 0.5, 0, 0, 0]]
    best = _least_squares(theta, omega, torque, starts)
    p, res, J = best.x, best.fun, best.jac
    cov_jac = np.linalg.pinv(J.T @ J) * float(res @ res) / (n - p.size)
    groups = np.round(omega, 1) if groups is None else np.asarray(groups)
    labels = pd.unique(groups)
    reps = []
    for g in labels:
        keep = groups != g
        reps.append(_least_squares(theta[keep], omega[keep], torque[keep], [p]).x)
    reps = np.array(reps)
    G = len(labels)
    dev = reps - reps.mean(axis=0)
    cov = (G - 1) / G * dev.T @ dev
    rms = float(np.sqrt(np.mean(res ** 2)))
    iso = isometric_max(p)
    return TorqueFit(params=p, cov=cov, cov_jac=cov_jac, replicates=reps, rms_Nm=rms, rms_percent=100 * rms / iso,
                     iso_max_Nm=iso, n_points=n, residuals=res, success=bool(best.success),
                     message=str(best.message),
                     theta_range=(float(theta.min()), float(theta.max())),
                     omega_range=(float(omega.min()), float(omega.max())))


def load_action(data_dir, action: str, protocol: dict | None = None, how: str = "best", **kw) -> pd.DataFrame:
    """Read one action's recording and its gravity trial, gravity-correct, bin and reduce the
    repetitions (:func:`reduce_repetitions`); returns the points to fit (generator convention)."""
    data_dir = Path(data_dir)
    protocol = read_protocol(data_dir) if protocol is None else protocol
    if action not in protocol["actions"]:
        raise TorqueDataError(f"{data_dir / 'protocol.json'}: key 'actions.{action}' missing")
    entry = protocol["actions"][action]
    raw = read_dynamometer(data_dir / entry["file"])
    coef = fit_gravity(read_gravity(data_dir / entry["gravity_file"]))
    pts = isokinetic_points(raw, entry["direction"], coef, **kw)
    return reduce_repetitions(pts, how)


def fit_dataset(data_dir, how: str = "best", **kw) -> dict:
    """Fit every action of ``protocol.json``: action -> (points, :class:`TorqueFit`).  ``how`` and
    ``kw`` (e.g. ``bin_width``) go to :func:`load_action`."""
    protocol = read_protocol(data_dir)
    out = {}
    for action in protocol["actions"]:
        pts = load_action(data_dir, action, protocol, how=how, **kw)
        fit = fit_generator(pts["theta_rad"], pts["omega_rad_s"], pts["torque_Nm"], groups=pts["set"])
        out[action] = (pts, fit)
    return out


def _r(x, digits=6):
    return float(f"{float(x):.{digits}g}")


def results(fits: dict, protocol: dict) -> dict:
    """The content of ``torque.json``: per action the direction, joint, parameters with standard
    errors (to the digits the errors support, plus two guard digits), the covariance, fit RMS (N m and % of the maximum
    isometric torque) and the tested angle and velocity ranges (outside them the function
    extrapolates)."""
    out = {
        "description": "Fitted nine-parameter maximum-torque functions T_max(theta, omega) "
                       "(gymbar.core.generators.tmax); T = d T_max(theta, d theta') A, A in [0, 1].",
        "conventions": {
            "theta": "anatomical flexion angle, rad (shoulder: arm from torso line; hip: leg from "
                     "torso line produced); model: shoulder theta = pi - phi_s, hip theta = phi_h",
            "omega": "generator velocity, rad/s, positive concentric (= direction * theta')",
            "torque": "N m; joint torque positive in flexion = direction * T_max * A",
        },
        "param_names": list(PARAM_NAMES),
        "param_units": list(PARAM_UNITS),
        "actions": {},
    }
    for action, (pts, fit) in fits.items():
        entry = protocol["actions"][action]
        out["actions"][action] = {
            "joint": entry["joint"],
            "direction": int(entry["direction"]),
            # values to two guard digits beyond what their standard errors support, the covariance
            # to about 1e-3 of sigma_i sigma_j: the digits beyond depend on the CPU (gymbar.precision)
            "params": {n: guarded(v, se) for n, v, se in zip(PARAM_NAMES, fit.params, fit.sigma)},
            "sigma": {n: guarded(se, se, 1) for n, se in zip(PARAM_NAMES, fit.sigma)},
            "cov": [[guarded(v, si * sj, 1) if si * sj > 0 else 0.0 for v, sj in zip(row, fit.sigma)]
                    for row, si in zip(fit.cov, fit.sigma)],
            "rms_Nm": _r(fit.rms_Nm, 4),
            "rms_percent_of_iso_max": _r(fit.rms_percent, 4),
            "iso_max_Nm": _r(fit.iso_max_Nm, 5),
            "n_points": int(fit.n_points),
            "theta_range_rad": [_r(v, 4) for v in fit.theta_range],
            "omega_range_rad_s": [_r(v, 4) for v in fit.omega_range],
        }
    return out


def write_results(path, fits: dict, protocol: dict) -> Path:
    """Write :func:`results` to ``path`` (``torque.json``), atomically."""
    return write_json_atomic(path, results(fits, protocol))


def generator_parameters(torque_results: dict, source: str = "torque.json") -> dict:
    """The muscle drive's generator parameters (``sf_T0_Nm`` ...) from the torque chapter's results
    (``actions.<action>.params``, see :func:`gymbar.experiments.dynamometer.write_results`)."""
    out = {}
    actions = torque_results.get("actions")
    if not isinstance(actions, dict):
        raise TorqueDataError(f"{source}: key 'actions': expected an object action -> fitted generator")
    for channel, (_, _, action) in GENERATORS.items():
        entry = actions.get(action)
        if not isinstance(entry, dict) or not isinstance(entry.get("params"), dict):
            raise TorqueDataError(f"{source}: key 'actions.{action}.params': missing; expected the nine "
                            f"parameters {list(PARAM_NAMES)}")
        for name in PARAM_NAMES:
            value = entry["params"].get(name)
            if not isinstance(value, (int, float)) or not np.isfinite(value):
                raise TorqueDataError(f"{source}: key 'actions.{action}.params.{name}': expected a finite number, got {value!r}")
            out[f"{channel[2:]}_{name}"] = float(value)
    return out


def read_results(path) -> dict:
    """Read ``torque.json`` (see :func:`write_results`); checks every action has all parameters."""
    path = Path(path)
    data = _load_json(path, "file not found (run the torque chapter to make it)")
    if not isinstance(data.get("actions"), dict):
        raise TorqueDataError(f"{path}: key 'actions': expected an object action -> fitted generator")
    problems = []
    for action, entry in data["actions"].items():
        if entry.get("direction") not in (1, -1):
            problems.append(f"{path}: key 'actions.{action}.direction': expected +1 or -1")
        for n in PARAM_NAMES:
            if n not in entry.get("params", {}):
                problems.append(f"{path}: key 'actions.{action}.params.{n}' missing")
    if problems:
        raise TorqueDataError(problems)
    return data
