"""Shoulder stiffness ``k_s`` and damping ``b_s`` from vertical oscillations, by eigenvalues.

The method of the source paper (its eqs. 1-4).  The gymnast hangs on the bar and is released from a
non-equilibrium position; bar and gymnast oscillate vertically and the sternum-to-forearm distance
``d_e(t)`` is recorded.  The model (eq. 2) has two masses on a line, ``x`` **downwards**, measured
from the positions of the unloaded springs:

* ``m_ba = m_b + m_a`` (effective bar mass + arm mass) on the bar spring ``k_b``;
* ``m_g`` (the rest of the gymnast) hanging from it through the shoulder spring ``k_s`` and damper
  ``b_s``::

    m_ba x_b'' = -k_b x_b + k_s (x_s - x_b) + b_s (x_s' - x_b') + m_ba g
    m_g  x_s'' =          - k_s (x_s - x_b) - b_s (x_s' - x_b') + m_g g

Its four eigenvalues are, when the shoulder damper is strong enough, one complex pair and two real
ones, and the shoulder distance ``d = x_s - x_b`` then has the form of eq. 1 (plus a constant, the
marker distance at equilibrium, which the paper's eq. 1 leaves out)::

    d(t) = c0 + c1 sin(w_d t + phi) exp(-zeta w_n t) + c2 exp(-t/tau2) + c3 exp(-t/tau3)

with ``w_d = w_n sqrt(1 - zeta^2)`` and, by convention here, ``tau2 > tau3``.

Steps (each a function below):

1. :func:`read_data` reads a data folder (``constants.json`` + ``trials/*.csv``), with clear errors;
2. :func:`fit_trial` fits eq. 1 to one trial (``scipy.optimize.least_squares``, started from an
   FFT peak, the decay of the oscillation's peaks and a small grid of time constants);
3. :func:`characteristic_polynomial` derives ``det(s^2 M + s C + K)`` of eq. 2 with SymPy;
   :func:`paper_constants` recovers ``m_ba, m_g, k_b`` from the coefficients of the paper's eq. 3;
4. :func:`fit_eq4` finds ``k_s, b_s`` minimising eq. 4 (``scipy.optimize.minimize``, Nelder-Mead as
   the paper); :func:`estimate` adds the uncertainty: a bootstrap over trials and a Monte Carlo over
   the stated uncertainties of the known constants.

Units: SI throughout (m, s, kg, N/m, N s/m, rad/s).  Trial files have exactly the columns
:data:`TRIAL_COLUMNS` (``t_s``: time, s; ``distance_m``: sternum-to-forearm distance, m).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import sympy as sm
from scipy.optimize import least_squares, minimize
from scipy.signal import find_peaks

from gymbar.files import (DataError, max_abs, min_duration, min_rate, min_rows, read_table, strictly_increasing,
                          uniform_step)
from gymbar.precision import guarded

TRIAL_COLUMNS = ("t_s", "distance_m")
#: the known constants: key -> (symbol, unit, meaning)
CONSTANTS = {
    "bar_arm_mass": ("m_b + m_a", "kg", "effective bar mass plus the gymnast's arm mass"),
    "gymnast_mass": ("m_g", "kg", "the rest of the gymnast's mass"),
    "bar_stiffness": ("k_b", "N/m", "vertical bar stiffness at the bar centre"),
}
#: eq. 3 of the paper: 0 = s^4 + 0.171 b_s s^3 + (2290.555 + 0.171 k_s) s^2 + 42.574 b_s s + 42.574 k_s
PAPER_COEFFICIENTS = {"alpha": "0.171", "beta": "2290.555", "gamma": "42.574"}
MIN_RATE_HZ = 100.0      # the fast exponential of eq. 1 lasts a few milliseconds
MIN_DURATION_S = 1.0     # at least two periods of the ~2 Hz oscillation
MAX_DISTANCE_M = 2.0     # a sternum-to-forearm distance beyond this is not in metres
MIN_TRIALS = 3
EIGEN_NAMES = ("w_n", "zeta", "tau2", "tau3")
EIGEN_UNITS = ("rad/s", "", "s", "s")


class ShoulderDataError(DataError):
    """A shoulder data file (or folder) is not as expected; ``.problems`` lists every problem."""


# --------------------------------------------------------------------------- reading data


def read_trial(path) -> pd.DataFrame:
    """One trial CSV -> DataFrame with float columns ``t_s, distance_m`` (in that order).

    Checks: exactly the columns :data:`TRIAL_COLUMNS`; every cell a finite number; time strictly
    increasing with a uniform step at >= :data:`MIN_RATE_HZ`; >= :data:`MIN_DURATION_S` of data;
    distances in metres (``|d| <= MAX_DISTANCE_M``; millimetres are rejected, not rescaled).
    Raises :class:`ShoulderDataError` listing every problem found, each naming the file and column.
    """
    return read_table(
        path, TRIAL_COLUMNS, units={"t_s": "s", "distance_m": "m"}, what="a trial CSV file",
        hints={"distance_mm": "a distance in millimetres? convert it to metres (divide by 1000)",
               "distance_cm": "a distance in centimetres? convert it to metres (divide by 100)"},
        rules=(min_rows(10, "frames"), strictly_increasing("t_s"), uniform_step("t_s", 1e-3, 1e-9),
               min_rate("t_s", MIN_RATE_HZ, " (the fast exponential of eq. 1 lasts a few milliseconds)"),
               min_duration("t_s", MIN_DURATION_S),
               max_abs("distance_m", MAX_DISTANCE_M, "millimetres? divide by 1000 (the sternum-to-forearm distance "
                                                     "is in metres)")),
        error=ShoulderDataError)


def read_constants(path) -> dict:
    """The known constants JSON -> ``{key: {"value": float, "sd": float}}`` for the keys of
    :data:`CONSTANTS`.  Each entry must be an object with a positive ``value``, a non-negative
    ``sd`` (standard uncertainty of the separate measurement) and the ``unit`` given in
    :data:`CONSTANTS`; other keys (``about``, ``symbol``, ``how``) are ignored."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ShoulderDataError(f"{src}: missing; expected the known constants {', '.join(CONSTANTS)}")
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ShoulderDataError(f"{src}: not valid JSON ({exc.msg} at line {exc.lineno}); expected an object "
                                f"with keys {', '.join(CONSTANTS)}") from None
    if not isinstance(raw, dict):
        raise ShoulderDataError(f"{src}: the top level must be a JSON object with keys {', '.join(CONSTANTS)}")
    problems, out = [], {}
    for key, (symbol, unit, meaning) in CONSTANTS.items():
        entry = raw.get(key)
        if not isinstance(entry, dict):
            problems.append(f"{src}: key '{key}' ({meaning}, {symbol}) must be an object with 'value', 'sd' and "
                            f"'unit': \"{unit}\"; got {'nothing' if entry is None else type(entry).__name__}")
            continue
        if entry.get("unit") != unit:
            problems.append(f"{src}: key '{key}.unit' is {entry.get('unit')!r}; expected {unit!r} (SI; the values "
                            f"are not converted)")
        for sub, ok, want in (("value", lambda x: x > 0, "> 0"), ("sd", lambda x: x >= 0, ">= 0")):
            x = entry.get(sub)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not ok(x):
                problems.append(f"{src}: key '{key}.{sub}' must be a finite number {want} ({unit}); got {x!r}")
        if not problems:
            out[key] = {"value": float(entry["value"]), "sd": float(entry["sd"])}
    if problems:
        raise ShoulderDataError(problems)
    return out


@dataclass
class ShoulderData:
    """A shoulder data folder: the known constants and the trials by file stem (sorted)."""

    path: Path
    constants: dict
    trials: dict = field(default_factory=dict)


def read_data(data_dir) -> ShoulderData:
    """Read ``data_dir/constants.json`` and every ``data_dir/trials/*.csv`` (at least
    :data:`MIN_TRIALS`); raises :class:`ShoulderDataError` with every problem of every file."""
    root = Path(data_dir)
    problems = []
    constants = {}
    try:
        constants = read_constants(root / "constants.json")
    except ShoulderDataError as err:
        problems += err.problems
    files = sorted((root / "trials").glob("*.csv"))
    if len(files) < MIN_TRIALS:
        problems.append(f"{root / 'trials'}: {len(files)} trial files (*.csv); expected at least {MIN_TRIALS}")
    trials = {}
    for f in files:
        try:
            trials[f.stem] = read_trial(f)
        except ShoulderDataError as err:
            problems += err.problems
    if problems:
        raise ShoulderDataError(problems)
    return ShoulderData(root, constants, trials)


def constant_values(constants: dict) -> tuple[float, float, float]:
    """``(m_ba, m_g, k_b)`` from :func:`read_constants`' dict (or from plain numbers)."""
    get = lambda k: float(constants[k]["value"] if isinstance(constants[k], dict) else constants[k])
    return get("bar_arm_mass"), get("gymnast_mass"), get("bar_stiffness")


# --------------------------------------------------------------------------- eq. 1 per trial


def eq1(t, c0, c1, phi, c2, c3, w_n, zeta, tau2, tau3):
    """Eq. 1 of the paper plus the constant ``c0`` (m): the shoulder distance at time ``t`` (s)."""
    w_d = w_n * np.sqrt(1.0 - zeta ** 2)
    return (c0 + c1 * np.sin(w_d * t + phi) * np.exp(-zeta * w_n * t)
            + c2 * np.exp(-t / tau2) + c3 * np.exp(-t / tau3))


def _basis(t, w_n, zeta, tau2, tau3):
    """The five columns that multiply eq. 1's linear amplitudes, in a form that stays regular when
    ``tau2 -> tau3``: ``1, env sin(w_d t), env cos(w_d t), e2, (e2 - e3) / (1/tau3 - 1/tau2)`` with
    ``env = exp(-zeta w_n t)``, ``e_k = exp(-t/tau_k)``.  The last column tends to ``t e2`` as the
    time constants merge, so a least-squares fit never needs infinite, cancelling ``c2, c3``."""
    w_d = w_n * np.sqrt(1.0 - zeta ** 2)
    env = np.exp(-zeta * w_n * t)
    l2, l3 = 1.0 / tau2, 1.0 / tau3
    e2 = np.exp(-l2 * t)
    gap = abs(l3 - l2)                     # (e2 - e3)/(l3 - l2) = e_slow (1 - exp(-gap t)) / gap
    slow = np.exp(-min(l2, l3) * t)
    merged = slow * (-np.expm1(-gap * t) / gap if gap * t[-1] > 1e-8 else t * (1.0 - 0.5 * gap * t))
    return np.column_stack([np.ones_like(t), env * np.sin(w_d * t), env * np.cos(w_d * t), e2, merged])


def _amplitudes(coef, tau2, tau3):
    """``(c0, c1, phi, c2, c3)`` of eq. 1 from the coefficients of :func:`_basis`."""
    c0, A, B, p, q = coef
    l2, l3 = 1.0 / tau2, 1.0 / tau3
    c3 = q / (l2 - l3) if l2 != l3 else math.copysign(math.inf, q)   # q (e2 - e3)/(l3 - l2)
    return c0, math.hypot(A, B), math.atan2(B, A), p - c3, c3   # A sin + B cos = c1 sin(. + phi)


def oscillation_start(t, d) -> tuple[float, float]:
    """Start values ``(w_n, zeta)``: the FFT peak of the centred, Hann-windowed signal (zero-padded
    to 2^16 points) gives ``w_d``; the straight-line fit of log peak heights after 0.1 s gives the
    decay rate ``zeta w_n``."""
    dt = t[1] - t[0]
    y = d - np.mean(d[len(d) // 2:])
    n_fft = 1 << 16
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(len(y)), n_fft))
    freq = np.fft.rfftfreq(n_fft, dt)
    spec[freq < 0.5] = 0.0
    w_d = 2 * np.pi * float(freq[np.argmax(spec)])
    late = t > t[0] + 0.1
    peaks, _ = find_peaks(np.abs(y[late]), distance=max(1, int(0.35 * np.pi / w_d / dt)))
    sigma = 0.5
    if len(peaks) >= 3:
        slope = np.polyfit(t[late][peaks], np.log(np.abs(y[late][peaks])), 1)[0]
        sigma = float(np.clip(-slope, 0.01, 0.5 * w_d))
    return float(np.hypot(w_d, sigma)), float(sigma / np.hypot(w_d, sigma))


@dataclass
class TrialFit:
    """Eq. 1 fitted to one trial.  ``se`` holds the standard errors of ``w_n, zeta, tau2, tau3``
    (Gauss-Newton covariance of the projected problem, residual variance from the fit; near-equal
    time constants make those of ``tau2, tau3`` large); ``rms_m`` is the residual RMS (m);
    ``coef`` the amplitudes of :func:`_basis` (``c0, c1, phi, c2, c3`` follow from them)."""

    w_n: float
    zeta: float
    tau2: float
    tau3: float
    coef: np.ndarray
    rms_m: float
    se: dict
    start: dict

    @property
    def amplitudes(self) -> dict:
        """``c0, c1, phi, c2, c3`` of eq. 1 (m, m, rad, m, m)."""
        return dict(zip(("c0", "c1", "phi", "c2", "c3"), _amplitudes(self.coef, self.tau2, self.tau3)))

    @property
    def eigen(self) -> np.ndarray:
        """``(w_n, zeta, tau2, tau3)`` as an array."""
        return np.array([self.w_n, self.zeta, self.tau2, self.tau3])

    @property
    def eigenvalues(self) -> np.ndarray:
        """The four eigenvalues (1/s) the fit implies: ``-zeta w_n +- i w_d, -1/tau2, -1/tau3``."""
        return eigenvalues_from(self.eigen)

    def curve(self, t):
        """The fitted eq. 1 (m) at times ``t`` (s from the trial's first frame)."""
        return _basis(np.asarray(t, float), self.w_n, self.zeta, self.tau2, self.tau3) @ self.coef


def eigenvalues_from(eigen) -> np.ndarray:
    """``(w_n, zeta, tau2, tau3)`` -> the eigenvalues ``-zeta w_n +- i w_d, -1/tau2, -1/tau3``."""
    w_n, zeta, tau2, tau3 = eigen
    w_d = w_n * math.sqrt(1.0 - zeta ** 2)
    return np.array([complex(-zeta * w_n, w_d), complex(-zeta * w_n, -w_d), -1.0 / tau2, -1.0 / tau3])


#: a trial whose fitted oscillation amplitude c1 is below this many residual RMS is rejected
MIN_OSCILLATION_SNR = 2.0
#: :func:`fit_trial` starts from this many of the best time-constant pairs of its grid
START_PAIRS = 6
#: fits whose sums of squares differ by less than this (relative) are equally good
TIE_RTOL = 1e-6
#: a fit direction whose singular value is below this fraction of the largest is not determined
UNDETERMINED = 1e-5


def fit_trial(trial: pd.DataFrame, tau_grid=None, name: str = "trial") -> TrialFit:
    """Least-squares fit of eq. 1 (+ constant) to one trial (``t_s``, ``distance_m``).

    Time is counted from the first frame (the amplitudes absorb any delay after release).  The
    five amplitudes enter linearly, so for given ``(w_n, zeta, tau2, tau3)`` they are solved
    exactly (``numpy.linalg.lstsq``: variable projection) and ``scipy.optimize.least_squares``
    (trust-region reflective) adjusts the four nonlinear parameters, ``tau`` as logarithms, within
    ``0.5-2 x`` the start of ``w_n``, ``0 <= zeta <= 0.99`` and ``0.1 ms <= tau <= 10 s``.
    Start: :func:`oscillation_start` for ``w_n, zeta``, and each of the :data:`START_PAIRS` best
    pairs ``tau2 >= tau3`` of ``tau_grid`` (s; default 12 values from 2 ms to 0.3 s) for the time
    constants; the deepest end is kept (ends within :data:`TIE_RTOL` are equal: the first wins).
    A trial without an oscillation clearly above the noise (``c1 < MIN_OSCILLATION_SNR x`` the
    residual RMS) raises :class:`ShoulderDataError` naming ``name``.
    """
    t = trial["t_s"].to_numpy(float)
    t = t - t[0]
    d = trial["distance_m"].to_numpy(float)
    w_n0, zeta0 = oscillation_start(t, d)
    if tau_grid is None:
        tau_grid = np.geomspace(2e-3, 0.3, 12)

    def project(theta):
        X = _basis(t, theta[0], theta[1], math.exp(theta[2]), math.exp(theta[3]))
        coef, *_ = np.linalg.lstsq(X, d, rcond=None)
        return coef, X @ coef - d

    grid = sorted((float(np.sum(project([w_n0, zeta0, math.log(a), math.log(b)])[1] ** 2)), a, b)
                  for i, a in enumerate(tau_grid) for b in tau_grid[:i + 1])
    lo = np.array([0.5 * w_n0, 0.0, math.log(1e-4), math.log(1e-4)])
    hi = np.array([2.0 * w_n0, 0.99, math.log(10.0), math.log(10.0)])
    # The two slow time constants are often barely identifiable: the sum of squares has several
    # valleys of nearly the same depth, and which one a single start ends in depends on the last
    # bits of the arithmetic (the CPU).  So the fit starts from the best START_PAIRS grid pairs and
    # keeps the deepest end; ends within TIE_RTOL of each other count as equal, and the first of
    # them in grid order is kept (a tie rule that does not depend on rounding).
    best = None
    for _, tau2_s, tau3_s in grid[:START_PAIRS]:
        theta0 = np.array([w_n0, zeta0, math.log(tau2_s), math.log(tau3_s)])
        sol_k = least_squares(lambda th: project(th)[1], np.clip(theta0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi),
                              x_scale=np.array([1.0, 0.01, 1.0, 1.0]), diff_step=1e-7, xtol=1e-10, ftol=1e-12,
                              gtol=1e-10, max_nfev=500)
        ss = 2.0 * float(sol_k.cost)
        if best is None or ss < best[0] * (1.0 - TIE_RTOL):
            best = (ss, sol_k, tau2_s, tau3_s)
    _, sol, tau2_0, tau3_0 = best
    w_n, zeta, l2, l3 = sol.x
    coef, res = project(sol.x)
    dof = max(1, len(d) - 9)
    # Gauss-Newton variances by SVD (not the pseudo-inverse, which gives a direction the data do
    # not determine -- e.g. a time constant shorter than a frame interval -- zero variance instead
    # of a huge one)
    # Directions with a singular value below UNDETERMINED x the largest are not determined by the
    # data (two time constants that have merged, one shorter than a frame): a parameter that lies
    # along one (|component| > 0.1) gets an infinite variance; the others are quoted conditionally
    # on it (as if that direction were held), which keeps their standard errors from depending on
    # where in the flat valley the fit happened to stop.
    _, sv, vt = np.linalg.svd(sol.jac, full_matrices=False)
    determined = sv > UNDETERMINED * sv[0]
    var = np.sum(vt[determined] ** 2 / sv[determined, None] ** 2, axis=0) * (np.sum(res ** 2) / dof)
    along_null = np.any(np.abs(vt[~determined]) > 0.1, axis=0)
    cov = np.diag(np.where(along_null, np.inf, var))
    tau2, tau3 = math.exp(l2), math.exp(l3)
    se = {"w_n": math.sqrt(cov[0, 0]), "zeta": math.sqrt(cov[1, 1]),
          "tau2": tau2 * math.sqrt(cov[2, 2]), "tau3": tau3 * math.sqrt(cov[3, 3])}
    if tau3 > tau2:                                   # convention: tau2 is the slower one
        tau2, tau3 = tau3, tau2
        se["tau2"], se["tau3"] = se["tau3"], se["tau2"]
        coef, _ = project([w_n, zeta, math.log(tau2), math.log(tau3)])
    rms = float(np.sqrt(np.mean(res ** 2)))
    c1 = math.hypot(coef[1], coef[2])
    if c1 < MIN_OSCILLATION_SNR * rms:
        raise ShoulderDataError(f"{name}: column 'distance_m': the fitted oscillation amplitude {1e3 * c1:.3g} mm "
                                f"is below {MIN_OSCILLATION_SNR:g} x the residual RMS {1e3 * rms:.3g} mm; expected "
                                f"a release far enough from equilibrium to set bar and gymnast oscillating")
    return TrialFit(w_n=float(w_n), zeta=float(zeta), tau2=tau2, tau3=tau3, coef=coef, rms_m=rms, se=se,
                    start={"w_n": w_n0, "zeta": zeta0, "tau2": float(tau2_0), "tau3": float(tau3_0)})


def fit_trials(data: ShoulderData) -> dict:
    """:func:`fit_trial` for every trial of ``data``: ``{name: TrialFit}``."""
    return {name: fit_trial(df, name=str(data.path / "trials" / f"{name}.csv")) for name, df in data.trials.items()}


def fit_note(f: TrialFit) -> str:
    """What is wrong with a trial's time constants, if anything: ``"merged"`` (``tau2 = tau3``
    within 1 %: the data show one exponential times ``(a + b t)``, not two), ``"at bound"`` (a time
    constant at a bound of :func:`fit_trial`), else ``""``."""
    if f.tau2 >= 0.99 * 10.0 or f.tau3 <= 1.01e-4:
        return "at bound"
    if f.tau2 - f.tau3 < 0.01 * f.tau2:
        return "merged"
    return ""


def fits_table(fits: dict) -> pd.DataFrame:
    """One row per trial: ``w_n, zeta, tau2, tau3`` with their standard errors, the residual RMS
    and :func:`fit_note`."""
    rows = []
    for name, f in fits.items():
        row = {"trial": name}
        for k in EIGEN_NAMES:
            row[k] = getattr(f, k)
            row["se_" + k] = f.se[k]
        row["rms_m"] = f.rms_m
        row["note"] = fit_note(f)
        rows.append(row)
    return pd.DataFrame(rows).set_index("trial")


# --------------------------------------------------------------------------- symbolic model


def symbols():
    """The SymPy symbols of eq. 2: ``m_ba, m_g, k_b, k_s, b_s, g, s`` (all positive but ``s``)."""
    m_ba = sm.Symbol("m_{ba}", positive=True)
    m_g, k_b, k_s, b_s, g = sm.symbols("m_g k_b k_s b_s g", positive=True)
    return m_ba, m_g, k_b, k_s, b_s, g, sm.Symbol("s")


def equations_of_motion():
    """Eq. 2 as two ``sympy.Eq`` in ``x_b(t), x_s(t)`` (``x`` down, from the unloaded springs),
    and the coordinate list ``[x_b, x_s]``."""
    from sympy.physics.mechanics import dynamicsymbols

    m_ba, m_g, k_b, k_s, b_s, g, _ = symbols()
    x_b, x_s = dynamicsymbols("x_b x_s")
    t = dynamicsymbols._t
    rel, rel_dot = x_s - x_b, (x_s - x_b).diff(t)
    eqs = [sm.Eq(m_ba * x_b.diff(t, 2), -k_b * x_b + k_s * rel + b_s * rel_dot + m_ba * g),
           sm.Eq(m_g * x_s.diff(t, 2), -k_s * rel - b_s * rel_dot + m_g * g)]
    return eqs, [x_b, x_s]


def matrices():
    """``M, C, K`` (SymPy matrices) with eq. 2 written as ``M q'' + C q' + K q = f`` (Jacobians of
    each equation's ``lhs - rhs`` with respect to ``q'', q', q``)."""
    from sympy.physics.mechanics import dynamicsymbols

    eqs, q = equations_of_motion()
    t = dynamicsymbols._t
    expr = sm.Matrix([e.lhs - e.rhs for e in eqs])
    qd = [x.diff(t) for x in q]
    qdd = [x.diff(t, 2) for x in q]
    return expr.jacobian(qdd), expr.jacobian(qd), expr.jacobian(q)


def characteristic_polynomial() -> sm.Poly:
    """``det(s^2 M + s C + K)`` of eq. 2 as a polynomial in ``s`` (SymPy ``Poly``)."""
    M, C, K = matrices()
    s = symbols()[-1]
    return sm.Poly(sm.expand((s ** 2 * M + s * C + K).det()), s)


def paper_form():
    """Eq. 3 in symbols: ``s^4 + alpha b_s s^3 + (beta + alpha k_s) s^2 + gamma b_s s + gamma k_s``
    with ``alpha = 1/m_ba + 1/m_g``, ``beta = k_b/m_ba``, ``gamma = k_b/(m_ba m_g)``; returns the
    ``Poly`` and the dict of those three definitions."""
    m_ba, m_g, k_b, k_s, b_s, _, s = symbols()
    alpha, beta, gamma = sm.symbols("alpha beta gamma", positive=True)
    defs = {alpha: 1 / m_ba + 1 / m_g, beta: k_b / m_ba, gamma: k_b / (m_ba * m_g)}
    form = s ** 4 + alpha * b_s * s ** 3 + (beta + alpha * k_s) * s ** 2 + gamma * b_s * s + gamma * k_s
    return form, defs


def paper_constants(coefficients=None) -> dict:
    """Solve ``alpha = 1/m_ba + 1/m_g, beta = k_b/m_ba, gamma = k_b/(m_ba m_g)`` for the known
    constants, from the paper's ``alpha = 0.171, beta = 2290.555, gamma = 42.574`` (exact rationals,
    so that the solution can be substituted back exactly).  Returns ``{m_ba, m_g, k_b}`` as SymPy
    numbers keyed by symbol name, and the equations under ``"equations"``."""
    coefficients = coefficients or PAPER_COEFFICIENTS
    m_ba, m_g, k_b, *_ = symbols()
    _, defs = paper_form()
    alpha, beta, gamma = defs
    values = {alpha: sm.Rational(coefficients["alpha"]), beta: sm.Rational(coefficients["beta"]),
              gamma: sm.Rational(coefficients["gamma"])}
    equations = [sm.Eq(values[c], defs[c]) for c in (alpha, beta, gamma)]
    solutions = sm.solve(equations, [m_ba, m_g, k_b], dict=True)
    if len(solutions) != 1:
        raise RuntimeError(f"expected one positive solution of the eq.-3 coefficient equations, got {solutions}")
    sol = solutions[0]
    return {"m_ba": sol[m_ba], "m_g": sol[m_g], "k_b": sol[k_b], "equations": equations}


# --------------------------------------------------------------------------- numeric model, eq. 4


def char_coefficients(k_s, b_s, m_ba, m_g, k_b) -> np.ndarray:
    """Coefficients (highest power first) of eq. 3: the characteristic polynomial / (m_ba m_g)."""
    alpha, beta, gamma = 1 / m_ba + 1 / m_g, k_b / m_ba, k_b / (m_ba * m_g)
    return np.array([1.0, alpha * b_s, beta + alpha * k_s, gamma * b_s, gamma * k_s])


def state_matrix(k_s, b_s, m_ba, m_g, k_b) -> np.ndarray:
    """The 4x4 first-order system matrix of eq. 2 for ``z = (x_b, x_s, x_b', x_s')``."""
    M = np.diag([m_ba, m_g])
    C = b_s * np.array([[1.0, -1.0], [-1.0, 1.0]])
    K = np.array([[k_b + k_s, -k_s], [-k_s, k_s]])
    Minv = np.linalg.inv(M)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -Minv @ C]])


def model_eigen(k_s, b_s, m_ba, m_g, k_b, strict=True):
    """``(w_n, zeta, tau2, tau3)`` of eq. 2 (roots of eq. 3), ``tau2 > tau3``.

    Eq. 1 holds only if the roots are one complex pair and two (negative) real ones; otherwise
    this raises ``ValueError`` (``strict``) or returns ``None``."""
    a = char_coefficients(k_s, b_s, m_ba, m_g, k_b)
    companion = np.zeros((4, 4))
    companion[0] = -a[1:]
    companion[1, 0] = companion[2, 1] = companion[3, 2] = 1.0
    roots = np.linalg.eigvals(companion)            # what numpy.roots does, without its checks
    scale = np.max(np.abs(roots))
    cplx = roots[np.abs(roots.imag) > 1e-9 * scale]
    real = np.sort(roots[np.abs(roots.imag) <= 1e-9 * scale].real)
    if len(cplx) != 2 or len(real) != 2 or np.any(real >= 0):
        if strict:
            raise ValueError(f"k_s = {k_s:.6g} N/m, b_s = {b_s:.6g} N s/m give eigenvalues {np.round(roots, 3)}: "
                             f"not one complex pair and two negative real ones, so eq. 1 does not hold")
        return None
    lam = cplx[np.argmax(cplx.imag)]
    w_n = abs(lam)
    return np.array([w_n, -lam.real / w_n, -1.0 / real[1], -1.0 / real[0]])


def critical_damping(k_s, constants, lo=1.0, hi=1e5) -> float:
    """The shoulder damping (N s/m) above which eq. 2 has one complex pair and two real eigenvalues
    (the form of eq. 1) at stiffness ``k_s`` (N/m); below it the two real roots merge and become a
    second complex pair.  Bisection on :func:`model_eigen`'s classification (relative 1e-12)."""
    c = constant_values(constants)
    holds = lambda b: model_eigen(k_s, b, *c, strict=False) is not None
    if holds(lo) or not holds(hi):
        raise ValueError(f"no single change of eigenvalue form for b_s in [{lo:g}, {hi:g}] N s/m at k_s = {k_s:g} N/m")
    while hi - lo > 1e-12 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if holds(mid) else (mid, hi)
    return 0.5 * (lo + hi)


def scatter_weights(observed) -> np.ndarray:
    """Weights that make eq. 4 dimensionless: 1 / (trial-to-trial variance) of each of
    ``w_n, zeta, tau2, tau3`` (``ddof = 1``).  A poorly determined quantity (one the trials
    disagree on) then counts little; the paper's eq. 4 adds rad^2/s^2 to s^2 unweighted."""
    var = np.var(np.asarray(observed, float), axis=0, ddof=1)
    if not np.all(var > 0):
        raise ValueError("scatter weights need at least two different trials")
    return 1.0 / var


def eq4(x, observed, constants, weights=None) -> float:
    """Eq. 4: ``sum_i (w_n - w_n,i)^2 + (zeta - zeta_i)^2 + (tau2 - tau2_i)^2 + (tau3 - tau3_i)^2``.

    ``x = (k_s, b_s)``; ``observed`` is an ``(n, 4)`` array of the trials' ``w_n, zeta, tau2, tau3``;
    ``constants`` as :func:`read_constants` (or plain numbers).  ``weights`` (4 numbers) multiply
    the four squared terms (``None``: all ones, the paper's eq. 4).  Where eq. 1 does not hold the
    value is ``inf`` (Nelder-Mead then shrinks away from there)."""
    k_s, b_s = x
    if not (k_s > 0 and b_s > 0):
        return np.inf
    model = model_eigen(k_s, b_s, *constant_values(constants), strict=False)
    if model is None:
        return np.inf
    w = np.ones(4) if weights is None else np.asarray(weights, float)
    return float(np.sum(w * (np.asarray(observed) - model) ** 2))


def linear_start(observed, constants) -> np.ndarray:
    """A start for eq. 4 needing no iteration: each trial's eigenvalues give the coefficients of its
    characteristic polynomial (``numpy.poly``), which eq. 3 makes *linear* in ``(k_s, b_s)``:
    ``a3 = alpha b_s, a2 - beta = alpha k_s, a1 = gamma b_s, a0 = gamma k_s``.  Least squares over
    all trials, each equation divided by its coefficient's size."""
    m_ba, m_g, k_b = constant_values(constants)
    alpha, beta, gamma = 1 / m_ba + 1 / m_g, k_b / m_ba, k_b / (m_ba * m_g)
    rows, rhs = [], []
    for e in np.asarray(observed):
        a = np.real(np.poly(eigenvalues_from(e)))
        for coef, (ck, cb), scale in ((a[1], (0, alpha), a[1]), (a[2] - beta, (alpha, 0), a[2]),
                                      (a[3], (0, gamma), a[3]), (a[4], (gamma, 0), a[4])):
            rows.append(np.array([ck, cb]) / scale)
            rhs.append(coef / scale)
    return np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]


def fit_eq4(observed, constants, start=None, weights=None, method="Nelder-Mead") -> np.ndarray:
    """``(k_s, b_s)`` minimising :func:`eq4`.

    ``weights``: ``None`` (the paper's eq. 4), ``"scatter"`` (:func:`scatter_weights` of
    ``observed``) or 4 numbers.  ``method="Nelder-Mead"`` (the paper's downhill simplex,
    ``scipy.optimize.minimize``, over ``(ln k_s, ln b_s)``, relative tolerance 1e-7) or
    ``"least_squares"`` (``scipy.optimize.least_squares`` on the ``4 n`` weighted differences:
    the same minimum in a few evaluations, used for the hundreds of refits of :func:`estimate`).
    Start: ``start`` if given, else the best of :func:`linear_start` and a coarse grid where eq. 1
    holds."""
    observed = np.asarray(observed, float)
    if isinstance(weights, str):
        if weights != "scatter":
            raise ValueError(f"weights must be None, 'scatter' or 4 numbers; got {weights!r}")
        weights = scatter_weights(observed)
    w = np.ones(4) if weights is None else np.asarray(weights, float)
    f = lambda u: eq4(np.exp(u), observed, constants, w)
    if start is not None:
        u0 = np.log(np.abs(np.asarray(start, float)))
    else:
        candidates = [np.abs(linear_start(observed, constants))]
        candidates += [np.array([k, b]) for k in np.geomspace(5e3, 2e5, 7) for b in np.geomspace(100.0, 5e3, 7)]
        values = [f(np.log(c)) for c in candidates]
        u0 = np.log(candidates[int(np.argmin(values))])
    f0 = f(u0)
    if not np.isfinite(f0):
        raise ValueError("no start found where eq. 1 holds (one complex pair and two real eigenvalues)")
    if method == "least_squares":
        consts = constant_values(constants)
        root_w = np.sqrt(w)

        def residual(u):
            model = model_eigen(*np.exp(u), *consts, strict=False)
            if model is None:                     # outside eq. 1's region: a wall
                return np.full(observed.size, 1e6)
            return (root_w * (model - observed)).ravel()

        sol = least_squares(residual, u0, diff_step=1e-8, xtol=1e-10, ftol=1e-12, gtol=1e-12)
        if np.isfinite(f(sol.x)) and f(sol.x) <= f0:
            return np.exp(sol.x)
        method = "Nelder-Mead"                    # fall back to the simplex
    if method != "Nelder-Mead":
        raise ValueError(f"method must be 'Nelder-Mead' or 'least_squares'; got {method!r}")
    res = minimize(f, u0, method="Nelder-Mead",
                   options={"xatol": 1e-7, "fatol": 1e-12 * f0, "maxiter": 4000, "initial_simplex":
                            np.array([u0, u0 + [0.05, 0.0], u0 + [0.0, 0.05]])})
    return np.exp(res.x)


def draw_constants(constants: dict, rng) -> dict:
    """One Monte Carlo draw of the known constants from their stated ``value`` and ``sd``."""
    return {k: {"value": float(rng.normal(v["value"], v["sd"])), "sd": v["sd"]} for k, v in constants.items()}


@dataclass
class ShoulderEstimate:
    """``k_s`` (N/m), ``b_s`` (N s/m) by eq. 4 and their uncertainties.

    ``se_trials``: SD of the bootstrap over trials (the trial-to-trial scatter of the eigenvalues;
    with ``weights="scatter"`` the weights are recomputed in every resample); ``se_constants``: SD
    of the refits with the known constants drawn from their stated uncertainties (independent
    normals); ``se``: both in quadrature.  ``per_trial``: the same fit to one trial at a time
    (``n x 2``), a look at the scatter behind ``se_trials``.  ``boot`` and ``const`` hold the
    refits (``n_boot x 2``, ``n_const x 2``)."""

    k_s: float
    b_s: float
    se_trials: np.ndarray
    se_constants: np.ndarray
    se: np.ndarray
    per_trial: np.ndarray
    boot: np.ndarray
    const: np.ndarray
    n_trials: int
    weights: str | None = None

    @property
    def correlation(self) -> float:
        """Correlation of ``k_s`` and ``b_s`` from the sum of the two refits' covariances."""
        cov = np.cov(self.boot.T) + np.cov(self.const.T)
        return float(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]))

    def to_json(self) -> dict:
        """The chapter's result file: ``shoulder`` in the ``model.json`` keys and units, with
        standard errors; the swing chapter copies ``shoulder`` into its ``model.json``."""
        # every value to two digits beyond what its standard error supports, every standard error
        # to one (gymbar.precision.guarded): the last digits of a fit are noise, and they differ
        # from one CPU to the next
        k, b = guarded(self.k_s, self.se[0]), guarded(self.b_s, self.se[1])
        r = lambda x: guarded(x, x, 1)
        k_se, b_se = r(self.se[0]), r(self.se[1])
        how = "unweighted, as the paper" if self.weights is None else "each term / its trial-to-trial variance"
        return {
            "about": "Shoulder stiffness and damping from the eigenvalue fit (eq. 4) of book/04_shoulder.ipynb.",
            "shoulder": {"stiffness": k, "damping": b},
            "standard_error": {"stiffness": k_se, "damping": b_se},
            "correlation": round(self.correlation, 2),
            "standard_error_parts": {
                "trials_bootstrap": {"stiffness": r(self.se_trials[0]), "damping": r(self.se_trials[1])},
                "known_constants": {"stiffness": r(self.se_constants[0]), "damping": r(self.se_constants[1])},
            },
            "units": {"stiffness": "N/m", "damping": "N s/m"},
            "n_trials": self.n_trials,
            "method": f"eq. 1 least squares per trial, then eq. 4 ({how}) by Nelder-Mead over all trials",
        }


def estimate(fits, constants: dict, n_boot: int = 200, n_const: int = 200, seed: int = 0,
             weights="scatter") -> ShoulderEstimate:
    """Eq. 4 over all trials (``fits``: ``{name: TrialFit}`` or an ``(n, 4)`` array) by Nelder-Mead,
    with a bootstrap over trials (``n_boot`` resamples with replacement) and a Monte Carlo over the
    known constants (``n_const`` draws), each refitted by least squares from the estimate; seeded.
    ``weights`` as :func:`fit_eq4`."""
    observed = np.array([f.eigen for f in fits.values()]) if isinstance(fits, dict) else np.asarray(fits, float)
    x = fit_eq4(observed, constants, weights=weights)
    rng = np.random.default_rng(seed)
    n = len(observed)
    boot = []
    while len(boot) < n_boot:
        sample = observed[rng.integers(0, n, n)]
        if len(np.unique(sample[:, 0])) > 1:          # scatter weights need two different trials
            boot.append(fit_eq4(sample, constants, start=x, weights=weights, method="least_squares"))
    boot = np.array(boot)
    const = np.array([fit_eq4(observed, draw_constants(constants, rng), start=x, weights=weights,
                              method="least_squares") for _ in range(n_const)])
    fixed = scatter_weights(observed) if isinstance(weights, str) else weights
    per_trial = np.array([fit_eq4(observed[i:i + 1], constants, start=x, weights=fixed, method="least_squares")
                          for i in range(n)])
    se_t, se_c = boot.std(axis=0, ddof=1), const.std(axis=0, ddof=1)
    return ShoulderEstimate(k_s=float(x[0]), b_s=float(x[1]), se_trials=se_t, se_constants=se_c,
                            se=np.hypot(se_t, se_c), per_trial=per_trial, boot=boot, const=const, n_trials=n,
                            weights=weights if isinstance(weights, str) or weights is None else "given")


def write_result(path, est: ShoulderEstimate) -> Path:
    """Write :meth:`ShoulderEstimate.to_json` to ``path`` (indent 2, trailing newline)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(est.to_json(), indent=2) + "\n")
    return path
