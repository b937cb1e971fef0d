"""Bar stiffness and hand friction from the two bench experiments of the source paper (chapter 3).

1. **Static test**: known loads at the bar centre, measured deflections ->  the bar stiffness
   ``k`` (N/m) with a confidence interval (:func:`fit_stiffness`, ordinary least squares with
   ``statsmodels``).
2. **Pendulum with a leather grip**: a rigid pendulum hangs on the bar through a grip and swings
   freely; the grip's Coulomb friction torque ``-mu r N sign(theta')`` (``N`` the grip-bar contact
   force) makes the swing decay.  ``mu`` is found, as the paper did, by varying it until simulated
   and measured amplitude decays match (:func:`fit_trial`, :func:`combine_trials`); a viscous
   torque ``-c theta'`` is fitted to the same data for comparison (:func:`compare_laws`,
   :func:`decay_fits`).

Units and conventions
---------------------
SI throughout (m, s, kg, N, rad).  Static test: deflection positive downwards, load positive
(a weight hung on the bar).  Pendulum: angle ``theta`` from the downward vertical,
counter-clockwise; mass ``m``, mass centre at ``l`` from the bar axis, moment of inertia ``I_c``
about the mass centre, ``J = I_c + m l^2``; bar radius ``r``; the bar is taken as rigid (the
pendulum's loads are tens of newtons).

Data files (read with :func:`gymbar.files.read_table`: every problem at once, each message naming the
file, the line and column or key, and what was expected; nothing is ever rescaled):

* static CSV: columns ``load_N`` (>= 0), ``deflection_m`` (m; ``|value| < 0.5 m``), optionally
  ``repeat`` (integer) and ``direction`` (``loading``/``unloading``);
* pendulum folder: ``pendulum.json`` (:data:`APPARATUS_KEYS`) and ``trial_*.csv`` with columns
  ``t_s`` (uniform steps) and ``angle_rad`` (``|value| < pi``).

Simulation: each half swing is integrated with ``scipy.integrate.solve_ivp`` (DOP853) with the
sign of the sliding velocity fixed, and stops at the turning point ``theta' = 0`` (an *event*);
the next half swing starts from rest there, unless the static friction torque can hold the pendulum
(``|sin theta| <= mu r / l``), in which case it stays put.  This is exact Coulomb friction with
stick-slip, no smoothing of ``sign`` (the book's swing model smooths it as ``tanh(omega/1e-3)``,
which gives the same turning points to far better than the measurement noise; see the exercises).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from gymbar.files import (DataError, max_abs, min_rows, min_value, one_of, read_table, strictly_increasing,
                          uniform_step, whole_numbers, write_json_atomic)
from gymbar.precision import guarded

__all__ = [
    "BarDataError", "APPARATUS_KEYS", "read_static", "read_apparatus", "read_pendulum_trial",
    "read_pendulum", "StiffnessFit", "fit_stiffness", "hysteresis_test", "derive_pendulum",
    "PendulumModel", "turning_points", "amplitudes", "TrialFit", "fit_trial", "combine_trials",
    "decay_fits", "compare_laws", "residual_autocorrelation",
]

STATIC_COLUMNS = ("load_N", "deflection_m")
STATIC_OPTIONAL = ("repeat", "direction")
TRIAL_COLUMNS = ("t_s", "angle_rad")
#: key -> (meaning, unit) of the apparatus file ``pendulum.json``; all must be finite and > 0
APPARATUS_KEYS = {
    "mass_kg": ("pendulum mass", "kg"),
    "com_distance_m": ("distance of the mass centre from the bar axis", "m"),
    "inertia_com_kg_m2": ("moment of inertia about the mass centre", "kg m^2"),
    "bar_radius_m": ("bar radius (the grip's friction radius)", "m"),
    "gravity_m_s2": ("gravitational acceleration", "m/s^2"),
}
#: a deflection beyond this (m) is taken for millimetres
MAX_DEFLECTION_M = 0.5
#: time steps may deviate from the median step by this fraction
STEP_RTOL = 1e-3


# --------------------------------------------------------------------------- errors and reading


class BarDataError(DataError):
    """A data file of the bar experiments is not as expected.  ``.problems`` lists every problem."""


_UNIT_HINTS = {
    "deflection_mm": "give the deflection in metres as 'deflection_m' (divide by 1000)",
    "deflection_cm": "give the deflection in metres as 'deflection_m' (divide by 100)",
    "load_kN": "give the load in newtons as 'load_N' (multiply by 1000)",
    "load_kg": "give the load as a force in newtons as 'load_N' (mass times g)",
    "angle_deg": "give the angle in radians as 'angle_rad'",
    "t_ms": "give the time in seconds as 't_s'",
}


def _three_loads(table):
    """At least three distinct loads: a line needs them."""
    load = table.data.get("load_N")
    if load is None or not len(load):
        return []
    n = np.unique(load[np.isfinite(load)]).size
    if n >= 3:
        return []
    return [f"{table.src}: column 'load_N': only {n} distinct load(s); expected at least 3 to fit a line"]


def read_static(path: str | os.PathLike) -> pd.DataFrame:
    """Read the static test (``load_N``, ``deflection_m`` [, ``repeat``, ``direction``]); raises
    :class:`BarDataError` listing every problem.  Deflections must be in metres (a bar that sags
    by more than 0.5 m is taken for a file in millimetres and rejected, not rescaled)."""
    out = read_table(
        path, STATIC_COLUMNS, optional=STATIC_OPTIONAL, text_columns=("direction",),
        units={"load_N": "N", "deflection_m": "m"}, hints=_UNIT_HINTS, what="the static test's CSV file",
        rules=(min_rows(1, "readings"), min_value("load_N", 0.0, why=" (a weight hung on the bar)"),
               max_abs("deflection_m", MAX_DEFLECTION_M, "they look like millimetres (1000x too big for metres: "
                                                         "a bar does not sag that far)"),
               _three_loads, whole_numbers("repeat"), one_of("direction", ("loading", "unloading"))),
        error=BarDataError)
    if "repeat" in out:
        out["repeat"] = out["repeat"].astype(int)
    return out


def read_apparatus(path: str | os.PathLike) -> dict:
    """Read ``pendulum.json``: exactly the keys of :data:`APPARATUS_KEYS`, finite numbers > 0."""
    src = str(path)
    path = Path(path)
    expected = ", ".join(APPARATUS_KEYS)
    if not path.is_file():
        raise BarDataError(f"{src}: no such file; expected the pendulum's apparatus JSON with keys {expected}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BarDataError(f"{src}: not valid JSON ({exc}); expected an object with keys {expected}") from None
    if not isinstance(data, dict):
        raise BarDataError(f"{src}: expected a JSON object with keys {expected}; got {type(data).__name__}")
    problems = []
    for key, (meaning, unit) in APPARATUS_KEYS.items():
        if key not in data:
            problems.append(f"{src}: missing key '{key}' ({meaning}); expected a number in {unit}")
            continue
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            problems.append(f"{src}: key '{key}' ({meaning}) = {v!r}; expected a finite number > 0 in {unit}")
    for key in data:
        if key not in APPARATUS_KEYS:
            problems.append(f"{src}: unknown key '{key}'; expected only {expected}")
    if problems:
        raise BarDataError(problems)
    return {k: float(data[k]) for k in APPARATUS_KEYS}


def read_pendulum_trial(path: str | os.PathLike) -> pd.DataFrame:
    """Read one pendulum trial (``t_s``, ``angle_rad``); raises :class:`BarDataError`.  Time must
    increase in uniform steps; angles must be in radians (``|value| > pi`` looks like degrees)."""
    return read_table(
        path, TRIAL_COLUMNS, units={"t_s": "s", "angle_rad": "rad"}, hints=_UNIT_HINTS,
        what="a pendulum trial CSV file",
        rules=(min_rows(10, "samples"), strictly_increasing("t_s"), uniform_step("t_s", STEP_RTOL),
               max_abs("angle_rad", math.pi, "they look like degrees, not radians")),
        error=BarDataError)


def read_pendulum(folder: str | os.PathLike) -> tuple[dict, dict[str, pd.DataFrame]]:
    """Read a pendulum folder: ``pendulum.json`` and every ``trial_*.csv`` (by file stem, sorted).
    Every problem of every file is collected before raising :class:`BarDataError`."""
    folder = Path(folder)
    problems, trials, app = [], {}, None
    try:
        app = read_apparatus(folder / "pendulum.json")
    except BarDataError as err:
        problems += err.problems
    files = sorted(folder.glob("trial_*.csv"))
    if not files:
        problems.append(f"{folder}: no trial_*.csv files; expected at least one pendulum trial")
    for f in files:
        try:
            trials[f.stem] = read_pendulum_trial(f)
        except BarDataError as err:
            problems += err.problems
    if problems:
        raise BarDataError(problems)
    return app, trials


# --------------------------------------------------------------------------- static test


@dataclass
class StiffnessFit:
    """Result of :func:`fit_stiffness`.  ``compliance`` (m/N) is the fitted slope, ``stiffness``
    (N/m) its inverse; ``ci`` is the interval of the stiffness at ``level`` (the inverted interval
    of the slope); ``offset`` (m) is the gauge's zero; ``residuals`` (m) in the file's row order."""

    stiffness: float
    ci: tuple[float, float]
    se: float
    compliance: float
    compliance_se: float
    offset: float
    residual_sd: float
    residuals: np.ndarray
    fitted: np.ndarray
    n: int
    level: float
    result: object = field(repr=False)


def fit_stiffness(data: pd.DataFrame, level: float = 0.95) -> StiffnessFit:
    """Fit ``deflection = offset + load / k`` by ordinary least squares (``statsmodels``).

    The load is known exactly and the gauge reading carries the noise, so deflection is regressed
    on load (not the other way round).  The slope is the compliance ``1/k``; its t-interval at
    ``level`` is inverted into the interval of ``k`` (exact, as ``1/x`` is monotonic), and the
    standard error of ``k`` is ``se(slope) / slope^2`` (delta method).
    """
    import statsmodels.api as sm

    X = sm.add_constant(data["load_N"].to_numpy(float))
    y = data["deflection_m"].to_numpy(float)
    res = sm.OLS(y, X).fit()
    slope, slope_se = float(res.params[1]), float(res.bse[1])
    lo, hi = (float(v) for v in res.conf_int(alpha=1 - level)[1])
    if lo <= 0:
        raise ValueError("the deflection does not increase clearly with the load: the compliance's interval "
                         f"[{lo:g}, {hi:g}] m/N includes 0, so the stiffness is unbounded")
    return StiffnessFit(stiffness=1 / slope, ci=(1 / hi, 1 / lo), se=slope_se / slope**2, compliance=slope,
                        compliance_se=slope_se, offset=float(res.params[0]), residual_sd=float(np.sqrt(res.scale)),
                        residuals=np.asarray(res.resid), fitted=np.asarray(res.fittedvalues), n=int(res.nobs),
                        level=level, result=res)


def hysteresis_test(data: pd.DataFrame) -> dict:
    """Do unloading readings differ from loading ones?  OLS ``deflection ~ load + unloading``:
    returns the unloading shift (m), its standard error and the two-sided p-value."""
    import statsmodels.api as sm

    if "direction" not in data:
        raise ValueError("the static data have no 'direction' column: cannot compare loading and unloading")
    X = np.column_stack([np.ones(len(data)), data["load_N"], (data["direction"] == "unloading").astype(float)])
    res = sm.OLS(data["deflection_m"].to_numpy(float), X).fit()
    return {"shift_m": float(res.params[2]), "se_m": float(res.bse[2]), "p_value": float(res.pvalues[2])}


# --------------------------------------------------------------------------- pendulum: derivation


@dataclass
class PendulumEquations:
    """The pendulum's equations as SymPy derives them (:func:`derive_pendulum`).

    ``kane``: the ``KanesMethod`` object (with auxiliary speeds at the pivot, so that the contact
    force appears); ``fr_frstar``: Kane's equations ``Fr + Fr* = 0`` (first row: the motion; the
    others: the contact force); ``theta_dd``: ``theta''`` in terms of the friction torque ``tau_f``;
    ``R``: the contact force of the bar on the grip in the pendulum's frame, ``(R_t, R_n)``, in
    terms of ``theta, omega, alpha = theta''``: tangential (along the pendulum's ``x``, the
    direction of increasing ``theta``) and normal (along its ``y``, from the mass centre towards the
    bar axis); ``N_squared``: ``|R|^2 = R_t^2 + R_n^2``
    in terms of ``theta, omega, tau_f``; ``quadratic``: the coefficients ``(a, b, c)`` of
    ``a N^2 + b N + c = 0``, from ``N^2 = |R|^2`` with ``tau_f = -mu r s N`` and ``s^2 = 1``; ``N_root``: its positive
    root; ``accel``: ``theta''`` for each friction law (``"coulomb"``: parameter ``mu``, sign ``s``;
    ``"viscous"``: parameter ``c``, torque ``-c omega``); ``symbols``: name -> symbol.
    """

    kane: object
    fr_frstar: object
    theta_dd: object
    R: object
    N_squared: object
    quadratic: tuple
    N_root: object
    accel: dict
    symbols: dict


@lru_cache(maxsize=1)
def derive_pendulum() -> PendulumEquations:
    """Derive the grip pendulum with ``sympy.physics.mechanics`` (Kane's method).

    The pendulum turns about the bar axis ``O``; its mass centre ``G`` is at ``l`` along the
    body-fixed ``-y`` axis, so ``r_G = l (sin theta, -cos theta)``.  Loads: gravity at ``G``, the
    contact force ``R_t x_A + R_n y_A`` of the bar at ``O`` (components in the pendulum's frame
    ``A``) and the friction torque ``tau_f``.  ``O`` gets two *auxiliary* generalised speeds (zero in
    the motion) so that Kane's method also returns the
    equations that determine the non-contributing contact force.
    """
    import sympy as sm
    import sympy.physics.mechanics as me

    theta, omega = me.dynamicsymbols("theta omega")
    u_t, u_n = me.dynamicsymbols("u_t u_n")
    m, l, I_c, g, r, mu, c_v = sm.symbols("m l I_c g r mu c", positive=True)
    s = sm.Symbol("s", real=True)                      # sign of the sliding velocity, +-1
    R_t, R_n, tau_f, N, alpha = sm.symbols("R_t R_n tau_f N alpha")
    ground = me.ReferenceFrame("N")
    body = ground.orientnew("A", "Axis", (theta, ground.z))
    body.set_ang_vel(ground, omega * ground.z)
    O = me.Point("O")
    O.set_vel(ground, u_t * body.x + u_n * body.y)
    G = O.locatenew("G", -l * body.y)
    G.v2pt_theory(O, ground, body)
    pendulum = me.RigidBody("pendulum", G, body, m, (me.inertia(body, 0, 0, I_c), G))
    loads = [(G, -m * g * ground.y), (O, R_t * body.x + R_n * body.y), (body, tau_f * ground.z)]
    kane = me.KanesMethod(ground, q_ind=[theta], u_ind=[omega], kd_eqs=[theta.diff() - omega],
                          u_auxiliary=[u_t, u_n])
    fr, frstar = kane.kanes_equations([pendulum], loads)
    eqs = fr + frstar

    plain = {omega.diff(): alpha}
    theta_dd = sm.factor(kane.forcing[0] / kane.mass_matrix[0, 0])          # theta'' = f / M
    A_R, b_R = sm.linear_eq_to_matrix([e.subs(plain) for e in kane.auxiliary_eqs], [R_t, R_n])
    R = A_R.LUsolve(b_R)
    # tangential part with theta'' eliminated: linear in tau_f, R_t = R_t0 + R_t1 tau_f
    R_tau = R[0].subs(alpha, theta_dd)
    R_t0, R_t1 = sm.factor(R_tau.subs(tau_f, 0)), sm.factor(R_tau.diff(tau_f))
    N_squared = (R_t0 + R_t1 * tau_f) ** 2 + R[1] ** 2
    # N^2 = (R_t0 - R_t1 mu r s N)^2 + R_n^2 with s^2 = 1:  a N^2 + b N + c = 0
    a = 1 - (mu * r * R_t1) ** 2
    b = 2 * mu * r * s * R_t0 * R_t1
    c = -(R_t0**2 + R[1] ** 2)
    N_root = (-b + sm.sqrt(b**2 - 4 * a * c)) / (2 * a)    # a > 0 > c: the one positive root
    accel = {"coulomb": theta_dd.subs(tau_f, -mu * r * s * N_root), "viscous": theta_dd.subs(tau_f, -c_v * omega)}
    symbols = dict(theta=theta, omega=omega, alpha=alpha, m=m, l=l, I_c=I_c, g=g, r=r, mu=mu, c=c_v, s=s,
                   R_t=R_t, R_n=R_n, tau_f=tau_f, N=N, ground=ground, body=body)
    return PendulumEquations(kane, eqs, theta_dd, R, N_squared, (a, b, c), N_root, accel, symbols)


# --------------------------------------------------------------------------- pendulum: numbers


class PendulumModel:
    """Numerical pendulum from :func:`derive_pendulum` for one apparatus (``pendulum.json`` dict).

    ``law`` is ``"coulomb"`` (parameter ``mu``, torque ``-mu r N sign(theta')``) or ``"viscous"``
    (parameter ``c`` in N m s/rad, torque ``-c theta'``).  SymPy also differentiates ``theta''``
    with respect to ``theta``, ``theta'`` and the friction parameter, so that the sensitivities of
    the turning points to the parameters (the Jacobian of a fit) are integrated with the motion.
    """

    LAWS = ("coulomb", "viscous")

    def __init__(self, apparatus: dict, rtol: float = 1e-9):
        import sympy as sm

        self.app = dict(apparatus)
        self.rtol = rtol
        eq = derive_pendulum()
        S = eq.symbols
        th, om, p = sm.symbols("theta omega p")
        values = {S["m"]: self.app["mass_kg"], S["l"]: self.app["com_distance_m"],
                  S["I_c"]: self.app["inertia_com_kg_m2"], S["g"]: self.app["gravity_m_s2"],
                  S["r"]: self.app["bar_radius_m"]}
        plain = {S["theta"]: th, S["omega"]: om}
        self._f = {}
        for law, name in (("coulomb", "mu"), ("viscous", "c")):
            f = eq.accel[law].subs(plain).subs({S[name]: p}).subs(values)
            # theta'', d/dtheta, d/domega, d/dp
            self._f[law] = sm.lambdify((th, om, p, S["s"]), [f, f.diff(th), f.diff(om), f.diff(p)], "math", cse=True)
        N_num = eq.N_root.subs(plain).subs({S["mu"]: p}).subs(values)
        self._N = sm.lambdify((th, om, p, S["s"]), N_num, "math", cse=True)
        R_num = eq.R.subs(plain).subs(values)
        self._R = sm.lambdify((th, om, S["alpha"]), list(R_num), "math", cse=True)
        m, l, ic, g = (self.app[k] for k in ("mass_kg", "com_distance_m", "inertia_com_kg_m2", "gravity_m_s2"))
        self.J = ic + m * l * l
        #: small-amplitude period of the frictionless pendulum, s
        self.period = 2 * math.pi * math.sqrt(self.J / (m * g * l))

    def acceleration(self, theta: float, omega: float, law: str, value: float, s: float = 1.0) -> float:
        """theta'' (rad/s^2); for Coulomb friction ``s`` is the sign of the sliding velocity."""
        if law not in self.LAWS:
            raise ValueError(f"friction law must be one of {self.LAWS}; got {law!r}")
        return self._f[law](theta, omega, value, s)[0]

    def contact_force(self, theta: float, omega: float, law: str, value: float, s: float = 1.0) -> float:
        """Magnitude of the grip-bar contact force N (newtons)."""
        if law == "coulomb":
            return self._N(theta, omega, value, s)
        return math.hypot(*self._R(theta, omega, self.acceleration(theta, omega, law, value)))

    def holds(self, theta: float, law: str, value: float) -> bool:
        """Can the grip hold the pendulum at rest at ``theta``?  (Coulomb: ``|sin theta| <= mu r / l``.)"""
        r, l = self.app["bar_radius_m"], self.app["com_distance_m"]
        return law == "coulomb" and abs(math.sin(theta)) <= value * r / l

    def _half_swings(self, law, value, theta_start, n_turns=None, t_end=None, dense=False, sensitivities=False):
        """Integrate half swing by half swing from rest at ``theta_start``.  Returns the turning
        angles, their times, the dense pieces (if ``dense``) and, if ``sensitivities``, the
        derivatives of each turning angle with respect to the friction parameter and the start
        amplitude ``|theta_start|`` (an array of shape (n, 2))."""
        if law not in self.LAWS:
            raise ValueError(f"friction law must be one of {self.LAWS}; got {law!r}")
        f = self._f[law]
        t, theta = 0.0, float(theta_start)
        sens = [0.0, math.copysign(1.0, theta)]        # d theta / d value, d theta / d |theta_start|
        turns, times, pieces, dturns = [theta], [0.0], [], [list(sens)]
        while (n_turns is None or len(turns) < n_turns) and (t_end is None or t < t_end):
            if self.holds(theta, law, value):
                break
            s = -math.copysign(1.0, theta)
            if sensitivities:
                def rhs(_t, y, s=s):
                    acc, f_th, f_om, f_p = f(y[0], y[1], value, s)
                    return [y[1], acc, y[3], f_th * y[2] + f_om * y[3] + f_p, y[5], f_th * y[4] + f_om * y[5]]
                y0 = [theta, 0.0, sens[0], 0.0, sens[1], 0.0]
            else:
                def rhs(_t, y, s=s):
                    return [y[1], f(y[0], y[1], value, s)[0]]
                y0 = [theta, 0.0]

            def turn(_t, y):
                return y[1]
            turn.terminal, turn.direction = True, -s
            horizon = (t if t_end is None else max(t_end, t)) + 2 * self.period
            sol = solve_ivp(rhs, (t, horizon), y0, method="DOP853", rtol=self.rtol, atol=1e-11,
                            events=turn, dense_output=dense)
            if sol.t_events[0].size == 0:
                raise RuntimeError(f"pendulum ({law}, {value:g}): a half swing from {theta:g} rad did not end")
            if dense:
                pieces.append((t, sol.sol))
            y = sol.y_events[0][0]
            t, theta = float(sol.t_events[0][0]), float(y[0])
            if sensitivities:
                # at the turn theta' = 0, so the turning angle's derivative is the state's; the next
                # half swing starts from rest whatever the parameters: its speed sensitivity is 0
                sens = [float(y[2]), float(y[4])]
            turns.append(theta)
            times.append(t)
            dturns.append(list(sens))
        return np.array(turns), np.array(times), pieces, np.array(dturns)

    def turning_angles(self, law: str, value: float, theta_start: float, n: int, sensitivities: bool = False):
        """Signed angles (rad) of the first ``n`` turning points of a swing released from rest at
        ``theta_start`` (the start included).  If the grip stops the pendulum earlier, the rest
        angle is repeated (the swing's amplitude stays where it stuck).  With ``sensitivities``,
        also their derivatives with respect to the friction parameter and ``|theta_start|``,
        shape (n, 2)."""
        turns, _, _, d = self._half_swings(law, value, theta_start, n_turns=n, sensitivities=sensitivities)
        if turns.size < n:
            turns = np.concatenate([turns, np.full(n - turns.size, turns[-1])])
            d = np.concatenate([d, np.repeat(d[-1:], n - d.shape[0], axis=0)])
        return (turns, d) if sensitivities else turns

    def simulate(self, law: str, value: float, theta_start: float, t) -> np.ndarray:
        """Angle (rad) at times ``t`` (s, from the release at rest at ``theta_start``)."""
        t = np.asarray(t, float)
        turns, times, pieces, _ = self._half_swings(law, value, theta_start, t_end=float(t.max()), dense=True)
        out = np.full(t.shape, turns[-1])          # at rest where no half swing covers t
        for i, (start, piece) in enumerate(pieces):
            sel = (t >= start) & (t <= times[i + 1])
            out[sel] = piece(t[sel])[0]
        return out


def turning_points(t, angle, period: float, half_window: float = 0.1):
    """Measured turning points of a free swing: ``(times, angles)`` (s, rad; signed, alternating).

    1. Candidates: the maxima and minima of a Savitzky-Golay-smoothed copy (``scipy.signal``;
       window 0.2 ``period``), at least 0.7 ``period`` apart on each side, kept alternating (of
       two maxima in a row the higher one, of two minima the lower).
    2. The sequence is cut at the first gap between consecutive turns outside 0.3-0.7 ``period``
       (a missed or spurious turn would shift the count of half swings).
    3. Each turning point comes from a linear least-squares fit of ``a + b cos(W s) + c sin(W s)``
       (``W = 2 pi / period``, ``s`` the time from the window's centre) to the *raw* samples within
       ``half_window * period`` of where its neighbours put it (midway between the previous and the
       next candidate; a window centred where its own noise peaks would read every turning point too
       far out): the turning angle is ``a +- sqrt(b^2 + c^2)``, its time ``atan2(c, b) / W`` from the
       centre.  Near a turning point a lightly damped swing is nearly such a sinusoid, so a window
       this wide (a fifth of a period) costs next to no bias (under 1e-4 of mu, checked on
       noise-free lab swings in ``tests/test_bar.py``) and averages the noise of ~17 samples.
       The sequence ends at the first turn whose fit has no extreme of the right kind in its window.
    """
    from scipy.signal import find_peaks, savgol_filter

    t = np.asarray(t, float)
    y = np.asarray(angle, float)
    dt = float(np.median(np.diff(t)))
    W = 2 * math.pi / period
    w = max(2, int(round(half_window * period / dt)))
    ws = max(2, int(round(0.1 * period / dt)))
    smooth = savgol_filter(y, 2 * ws + 1, 2)
    gap = max(1, int(0.7 * period / dt))
    cand = sorted([(i, 1) for i in find_peaks(smooth, distance=gap)[0]] +
                  [(i, -1) for i in find_peaks(-smooth, distance=gap)[0]])
    idx, kinds = [], []
    for i, kind in cand:
        if kinds and kinds[-1] == kind:
            if kind * smooth[i] > kind * smooth[idx[-1]]:
                idx[-1] = i
            continue
        idx.append(i)
        kinds.append(kind)
    tc = t[np.array(idx, dtype=int)] if idx else np.array([])
    if tc.size > 1:
        ok = (np.diff(tc) > 0.3 * period) & (np.diff(tc) < 0.7 * period)
        n = int(np.argmin(ok)) + 1 if not ok.all() else tc.size
        tc, kinds = tc[:n], kinds[:n]
    times, values = [], []
    for k, kind in enumerate(kinds):
        if 0 < k < tc.size - 1:
            centre = 0.5 * (tc[k - 1] + tc[k + 1])
        elif tc.size >= 3:
            centre = 2 * tc[1] - tc[2] if k == 0 else 2 * tc[k - 1] - tc[k - 2]
        else:
            centre = tc[k]
        i = int(round((centre - t[0]) / dt))
        if i - w < 0 or i + w >= y.size:
            if k == 0:
                continue           # the record starts too close to the first turn
            break
        sl = slice(i - w, i + w + 1)
        phase = W * (t[sl] - t[i])
        basis = np.column_stack([np.ones_like(phase), np.cos(phase), np.sin(phase)])
        a, b, c = np.linalg.lstsq(basis, y[sl], rcond=None)[0]
        shift = math.atan2(kind * c, kind * b) / W
        if kind * b <= 0 or abs(shift) > w * dt:
            break
        times.append(t[i] + shift)
        values.append(a + kind * math.hypot(b, c))
    return np.array(times), np.array(values)


def amplitudes(turns, min_amplitude: float = math.radians(1.5)):
    """Zero offset (rad) and amplitudes (rad) from signed, alternating turning angles.

    The angle sensor's zero may be off by ``o``: each turning angle is ``+-A_k + o``.  Averaging
    three consecutive ones with weights 1/4, 1/2, 1/4 cancels the alternating ``A_k`` whenever the
    decay is locally linear, so ``o`` is the mean of those averages (over the turns above
    ``min_amplitude``).  Returns ``(offset, A)`` with ``A_k = |turn_k - offset|`` for the leading
    turns whose amplitude is at least ``min_amplitude`` (rad); the rest are noise-dominated.
    """
    def leading(keep):
        return int(np.argmin(keep)) if not keep.all() else keep.size

    def enough(k):
        if k < 4:
            raise ValueError(f"only {k} turning points above {math.degrees(min_amplitude):.2g} deg; "
                             "expected at least 4 to measure a decay")

    e = np.asarray(turns, float)
    e = e[:leading(np.abs(e) >= min_amplitude)]
    enough(e.size)
    offset = float(np.mean((e[:-2] + 2 * e[1:-1] + e[2:]) / 4))
    A = np.abs(e - offset)
    A = A[:leading(A >= min_amplitude)]
    enough(A.size)
    return offset, A


@dataclass
class TrialFit:
    """One trial's fit of a friction law (:func:`fit_trial`).  ``value``: mu (Coulomb, -) or c
    (viscous, N m s/rad), with standard error ``se`` (from the Jacobian and the residual
    variance); ``start``: the fitted amplitude (rad) of the first measured turning point;
    ``offset``: the fitted zero offset of the angle sensor (rad); ``measured``/``simulated``: the
    amplitudes (rad, measured ones about the fitted zero); ``sse`` in rad^2; ``n`` amplitudes;
    ``nfev``: simulations run; ``unscaled_var``: the parameter's entry of ``(J^T J)^-1`` (rad^-2),
    which times a noise variance gives its variance (:func:`combine_trials` pools the noise)."""

    law: str
    value: float
    se: float
    start: float
    offset: float
    measured: np.ndarray
    simulated: np.ndarray
    sse: float
    n: int
    nfev: int
    unscaled_var: float = float("nan")

    @property
    def residuals(self) -> np.ndarray:
        return self.measured - self.simulated

    @property
    def aic(self) -> float:
        """Gaussian AIC with 3 fitted parameters (the noise variance's +2, common to all, left out)."""
        return self.n * math.log(self.sse / self.n) + 2 * 3


def initial_guess(model: PendulumModel, A: np.ndarray, law: str) -> float:
    """A first value from the decay per half swing: Coulomb, ``mu ~ (A_0 - A_1) l / (2 r)``;
    viscous, ``c ~ 2 J ln(A_0 / A_1) omega_n / pi``."""
    k = np.arange(A.size)
    if law == "coulomb":
        slope = -np.polyfit(k, A, 1)[0]
        return max(slope, 1e-6) * model.app["com_distance_m"] / (2 * model.app["bar_radius_m"])
    rate = -np.polyfit(k, np.log(A), 1)[0]
    return max(rate, 1e-6) * 2 * model.J * (2 * math.pi / model.period) / math.pi


def fit_trial(model: PendulumModel, turns, law: str = "coulomb", min_amplitude: float = math.radians(1.5)) -> TrialFit:
    """Fit one friction law to one trial's measured turning angles (signed, rad).

    The simulated pendulum is released from rest at the first measured turning point and its
    turning points are compared with the measured ones (turning points whose amplitude is below
    ``min_amplitude`` are left out, see :func:`amplitudes`).  Three parameters are varied with
    ``scipy.optimize.least_squares`` until the squared differences are least: the friction
    parameter, the start amplitude (measured with noise too) and the sensor's zero offset.  The
    Jacobian is exact: the sensitivities of the turning points come with the simulation
    (:meth:`PendulumModel.turning_angles`), the offset enters linearly.
    """
    from scipy.optimize import least_squares

    offset0, A0 = amplitudes(turns, min_amplitude)
    e = np.asarray(turns, float)[:A0.size]
    sides = np.sign(e - offset0)                  # which side each turning point is on
    v0 = initial_guess(model, A0, law)
    last = {}

    def run(x):
        key = (float(x[0]), float(x[1]))
        if key not in last:
            last.clear()
            last[key] = model.turning_angles(law, key[0], sides[0] * key[1], A0.size, sensitivities=True)
        return last[key]

    def residuals(x):
        return np.abs(run(x)[0]) - sides * (e - x[2])

    def jacobian(x):
        turns_sim, d = run(x)
        return np.column_stack([np.sign(turns_sim)[:, None] * d, sides])

    sol = least_squares(residuals, [v0, A0[0], offset0], jac=jacobian, x_scale=[v0, 0.01, 0.01], method="trf",
                        bounds=([0.0, 0.0, -0.1], [np.inf, math.pi, 0.1]))
    A = sides * (e - sol.x[2])
    n = A.size
    sse = float(np.sum(sol.fun**2))
    unscaled = np.linalg.inv(sol.jac.T @ sol.jac)
    return TrialFit(law=law, value=float(sol.x[0]), se=float(math.sqrt(unscaled[0, 0] * sse / (n - 3))),
                    start=float(sol.x[1]), offset=float(sol.x[2]), measured=A, simulated=A + sol.fun, sse=sse, n=n,
                    nfev=int(sol.nfev), unscaled_var=float(unscaled[0, 0]))


def combine_trials(fits, level: float = 0.95) -> dict:
    """Combine per-trial estimates of the friction parameter into one, with an honest uncertainty.

    All trials are measured by the same sensor, so the noise variance is pooled over them
    (``sum SSE / sum (n - 3)``) and each trial's variance is that times its ``unscaled_var``; the
    estimate is the inverse-variance weighted mean, with standard error ``1 / sqrt(sum w)``.  Then
    the trials are checked against each other: the chi-square of their spread about the mean, with
    ``n - 1`` degrees of freedom.  If they scatter more than their errors allow (Birge ratio
    ``sqrt(chi2 / (n - 1)) > 1``), the standard error is scaled up by that ratio.

    Returns ``value, se, ci`` (normal interval at ``level``), ``birge, chi2, dof, p_value, n``,
    ``noise_sd`` (rad, the pooled residual SD), ``trial_se`` (each trial's pooled-noise standard
    error) and ``spread_sd`` (the plain SD of the per-trial values).
    """
    from scipy import stats

    v = np.array([f.value for f in fits])
    dof_noise = sum(f.n - 3 for f in fits)
    noise_var = sum(f.sse for f in fits) / dof_noise
    se = np.sqrt(noise_var * np.array([f.unscaled_var for f in fits]))
    w = 1 / se**2
    mean = float(np.sum(w * v) / np.sum(w))
    se_mean = float(1 / math.sqrt(np.sum(w)))
    chi2 = float(np.sum(w * (v - mean) ** 2))
    dof = len(fits) - 1
    birge = math.sqrt(chi2 / dof) if dof > 0 else 1.0
    se_rep = se_mean * max(1.0, birge)
    z = stats.norm.ppf(0.5 + level / 2)
    return {"value": mean, "se": se_rep, "ci": (mean - z * se_rep, mean + z * se_rep), "birge": birge,
            "chi2": chi2, "dof": dof, "p_value": float(stats.chi2.sf(chi2, dof)) if dof > 0 else 1.0,
            "n": len(fits), "noise_sd": math.sqrt(noise_var), "trial_se": se.tolist(),
            "spread_sd": float(np.std(v, ddof=1)) if len(fits) > 1 else 0.0}


def decay_fits(A) -> dict:
    """Fit a straight line ``A_0 - beta k`` and an exponential ``A_0 exp(-lambda k)`` to the
    amplitudes ``A_k`` (k = half swings) by least squares (``scipy.optimize.curve_fit``).
    Returns, for each (``"linear"``, ``"exponential"``): the parameters, ``sse`` and Gaussian
    ``aic`` (2 parameters each), and ``delta_aic = aic_exponential - aic_linear`` (> 0: the line
    is better; > 10 is decisive)."""
    from scipy.optimize import curve_fit

    A = np.asarray(A, float)
    k = np.arange(A.size, dtype=float)
    n = A.size

    def line(k, a0, beta):
        return a0 - beta * k

    def expo(k, a0, lam):
        return a0 * np.exp(-lam * k)

    out = {}
    beta0 = max((A[0] - A[-1]) / max(n - 1, 1), 1e-9)
    for name, f, p0 in (("linear", line, [A[0], beta0]), ("exponential", expo, [A[0], beta0 / A.mean()])):
        p, _ = curve_fit(f, k, A, p0=p0)
        sse = float(np.sum((A - f(k, *p)) ** 2))
        out[name] = {"params": tuple(float(x) for x in p), "sse": sse, "aic": n * math.log(sse / n) + 4,
                     "fitted": f(k, *p)}
    out["delta_aic"] = out["exponential"]["aic"] - out["linear"]["aic"]
    out["n"] = n
    return out


def compare_laws(coulomb_fits, viscous_fits) -> dict:
    """Compare two friction laws fitted to the same trials (same amplitudes, 3 parameters each).
    Returns the summed SSEs (rad^2), RMS residuals (rad), ``delta_aic = AIC_viscous -
    AIC_coulomb`` summed over trials (> 0: Coulomb is better; > 10 is decisive) and each law's
    pooled lag-1 autocorrelation of the residuals (:func:`residual_autocorrelation`)."""
    coulomb_fits, viscous_fits = list(coulomb_fits), list(viscous_fits)
    sse_c = sum(f.sse for f in coulomb_fits)
    sse_v = sum(f.sse for f in viscous_fits)
    n = sum(f.n for f in coulomb_fits)
    return {"sse_coulomb": sse_c, "sse_viscous": sse_v, "rms_coulomb": math.sqrt(sse_c / n),
            "rms_viscous": math.sqrt(sse_v / n), "n": n,
            "delta_aic": float(sum(v.aic - c.aic for c, v in zip(coulomb_fits, viscous_fits))),
            "autocorrelation_coulomb": residual_autocorrelation(coulomb_fits),
            "autocorrelation_viscous": residual_autocorrelation(viscous_fits)}


def residual_autocorrelation(fits) -> float:
    """Lag-1 autocorrelation of the residuals, pooled over trials (pairs of consecutive turning
    points within a trial).  Near 0: random errors; near 1: a systematic misfit."""
    a = np.concatenate([f.residuals[:-1] for f in fits])
    b = np.concatenate([f.residuals[1:] for f in fits])
    return float(np.corrcoef(a, b)[0, 1])


# --------------------------------------------------------------------------- the result file


def result(fit: "StiffnessFit", mu: dict, apparatus: dict, sources: dict) -> dict:
    """The chapter's result in the shape of the contract's ``model.json`` (keys ``bar.stiffness``,
    ``bar.radius``, ``hand.friction_coefficient``) with the uncertainties: ``fit`` from
    :func:`fit_stiffness`, ``mu`` from :func:`combine_trials` (``value``, ``se``, ``ci``).  Values
    are stored to two digits beyond what their standard errors support (:func:`gymbar.precision.guarded`):
    the digits after those depend on the CPU that ran the fit."""
    k, k_se = fit.stiffness, fit.se
    m, m_se = mu["value"], mu["se"]
    return {
        "about": "Bar stiffness and hand friction measured by book/03_bar.ipynb (virtual-lab data)",
        "bar": {"stiffness": guarded(k, k_se), "radius": apparatus["bar_radius_m"]},
        "hand": {"friction_coefficient": guarded(m, m_se)},
        "uncertainty": {
            "bar.stiffness": {"se": guarded(k_se, k_se, 1), "ci95": [guarded(v, k_se) for v in fit.ci]},
            "hand.friction_coefficient": {"se": guarded(m_se, m_se, 1), "ci95": [guarded(v, m_se) for v in mu["ci"]]},
        },
        "units": {"bar.stiffness": "N/m", "bar.radius": "m", "hand.friction_coefficient": "1"},
        "sources": {k_: str(v) for k_, v in sources.items()},
    }


def write_result(path, obj: dict) -> Path:
    """Write a :func:`result` to ``path`` (JSON, atomically)."""
    return write_json_atomic(path, obj)
