"""How much of one candidate's signal another candidate's model takes up, linearised around a fit.

A second effect is named only if its candidate gains on top of the first cause's model.  When the
first cause's model can itself reproduce most of what the second candidate does to the markers,
a genuine second effect gains little there, and no threshold on that gain can tell it from a
candidate that gains alone only by mimicking the first effect.  This module measures that share.

For a second-round candidate B on top of a first cause A, with the pair model's Jacobian ``J`` at
its fit (rows: every trial's marker residuals in noise units, then the prior rows; columns: the
scaled parameters ``z``):

* B's *signal* is what its parameters fitted alone on the base model, ``theta_B``, do to the
  markers: ``s = J[data rows, B columns] @ theta_B`` (zero on the prior rows);
* the base model takes up the part of ``s`` in the span of its own columns (nuisance base values,
  skin markers, the trials' initial states), paying their priors as a fit does (least squares over
  every row); A's model takes up the part in the span of those columns and A's;
* the **unabsorbed share** is ``|s - P_A s|^2 / |s - P_base s|^2``: of what B does that the base
  model cannot mimic, the fraction that A's model cannot mimic either.  1: A takes up none of it;
  0: A reproduces B entirely, so a genuine B gains nothing on top of A, in the linear limit.

Linearised, like the cross-validation (:mod:`gymbar.analysis.crossval`): a statement about the
directions the two models can move the markers in around the fit, not about a refit."""
from __future__ import annotations

import numpy as np

__all__ = ["unabsorbed_share", "second_unabsorbed"]


def _left_over(J: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``s`` minus its least-squares projection on the columns of ``J`` (a rank-deficient ``J``
    projects on its range)."""
    if J.shape[1] == 0:
        return s
    coef = np.linalg.lstsq(J, s, rcond=None)[0]
    return s - J @ coef


def unabsorbed_share(J: np.ndarray, signal_cols, theta, first_cols, n_data: int) -> float:
    """The share of a candidate's signal (columns ``signal_cols`` of ``J`` times ``theta``, on the
    first ``n_data`` rows) that neither the other columns of ``J`` outside ``first_cols`` nor, with
    them, ``first_cols`` can reproduce, relative to what the former alone cannot (module docstring).
    ``J``: rows x scaled parameters, data rows first; returns NaN when the base model's columns
    reproduce the signal entirely (there is nothing to share)."""
    J = np.asarray(J, float)
    signal_cols = np.asarray(signal_cols, int)
    first_cols = np.asarray(first_cols, int)
    if not 0 < n_data <= J.shape[0]:
        raise ValueError(f"n_data: expected 1 to {J.shape[0]} rows, got {n_data}")
    if np.intersect1d(signal_cols, first_cols).size:
        raise ValueError("signal_cols and first_cols overlap: the first cause's columns cannot carry the signal")
    s = np.zeros(J.shape[0])
    s[:n_data] = J[:n_data][:, signal_cols] @ np.asarray(theta, float)
    base_cols = np.setdiff1d(np.arange(J.shape[1]), np.concatenate([signal_cols, first_cols]))
    r_base = _left_over(J[:, base_cols], s)
    r_first = _left_over(J[:, np.concatenate([base_cols, first_cols])], s)
    den = float(r_base @ r_base)
    if den <= 1e-24 * max(float(s @ s), 1e-300):
        return float("nan")
    return float(r_first @ r_first) / den


def second_unabsorbed(d, second: str) -> float:
    """:func:`unabsorbed_share` of second-round candidate ``second`` on top of the first cause a
    :class:`gymbar.analysis.diagnosis.Diagnosis` ``d`` named: its signal is its fit alone on the
    base model (``d.models[(second,)]``), the Jacobian the pair model's at its fit.  Raises KeyError
    when the diagnosis fitted no such pair (no first cause, or ``second`` was the first)."""
    from gymbar.analysis.diagnosis import _cause_columns

    given = ((d.result.get("second_round") or {}).get("given") or [None])[0]
    if given is None or (given, second) not in d.models:
        raise KeyError(f"no pair model of {given!r} and {second!r} in this diagnosis")
    pair, alone = d.models[(given, second)], d.models[(second,)]
    p = pair.problem
    theta = alone.fit.z[_cause_columns(alone.problem, second)]
    return unabsorbed_share(pair.fit.jacobian, _cause_columns(p, second), theta, _cause_columns(p, given),
                            p.row_blocks()[-1].start)
