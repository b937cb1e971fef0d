"""The diagnosis's least-squares problem: a session's trials, the base model with its nuisances, the
candidate extensions, and a Levenberg-Marquardt fit with structured finite-difference Jacobians.

What is fitted (a *model* is the base model plus a set of causes):

* every trial's **initial state** (bar position and velocity, arm-line angle and rate, shoulder
  elongation and rate: 8 numbers per trial);
* the **base values** of ``model.json`` (:data:`NUISANCE`: segment masses, mass centres and inertias,
  bar stiffness and mass, hand friction, shoulder stiffness and damping), each free to move with a
  normal prior at the reported value with its standard error (the session's ``uncertainty`` block,
  else :data:`DEFAULT_UNCERTAINTY`): an effect is named only if it explains the data better than any
  change of the base values within their uncertainty;
* the **skin markers** (:data:`SKIN`): a constant offset of the shoulder, hip and ankle markers from
  their joint centres in their segment's frame, and a slide of the shoulder and hip markers with
  their joint angle; they move the markers, not the body (priors: 5 mm, 3 mm per rad);
* the **causes'** parameters (:data:`CANDIDATES`), shared by every trial.

The joint angles are prescribed from the markers (angle drive): from the skin-corrected marker lines,
by least-squares quintic splines (knots every 50 ms; no penalty, which would round every fast
movement the same way in every trial, a bias a candidate could take for an effect).  A spline's
derivatives at a trial's first and last frames rest on a handful of noisy samples, so each trial is
simulated from :data:`FIRST_SKIP` s in, and its last :data:`LAST_SKIP` s are simulated but left out
of the residual.  A candidate's changes to the prescribed channels are fitted on the same knots, so
at zero it is the base model to rounding.  The angles follow the skin parameters: a
change of the skin markers' estimate changes the angles (:meth:`Problem.set_skin`), and the skin
columns of the Jacobian carry both paths, through the markers and through the angles.  For a filtered session the simulated
markers pass through the same zero-lag low-pass as the data (:mod:`gymbar.analysis.noise`), and the
frames within half a filter period of either end are left out.  Residuals are in units of the
noise's white level, the prior rows in standard errors, so the sum of squares is a log-likelihood.

Units: SI (m, s, kg, N, rad).
"""
from __future__ import annotations

import copy

from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit
from scipy.interpolate import BSpline, PPoly
from scipy.signal import butter, sosfiltfilt

from gymbar.core.channels import Channels
from gymbar.core.codegen import fit_model
from gymbar.core.markers import MARKER_COLUMNS, line_angle, lsq_spline, marker_lines, smoother, spline_basis
from gymbar.core.model import BAR_DRY_SPEED, ModelOptions
from gymbar.core.options import PER_AXIS_DAMPING, QUADRATIC_DAMPING
from gymbar.core.parameters import (default_split_offline, model_parameters, parameter_vector, spine_joint,
                                    split_torso_offline)
from gymbar.core.simulate import simulate_arrays

__all__ = ["NUISANCE", "DEFAULT_UNCERTAINTY", "SKIN", "CANDIDATES", "CandidateSpec", "pulse_candidate", "with_pulses", "MIXED_DAMPING", "DRY_DAMPING", "ANISOTROPIC_DAMPING", "bar_work_basis", "damping_work", "spine_shape", "spine_offset", "WIDE_SPINE", "FIXED_SPLIT_SPINE", "BOUNDED_SPINE", "Trial", "prepare_trials",
           "facing", "Problem", "Fit", "fit"]

KNOT_SPACING = 0.05       # s, knots of the angle-smoothing splines
RTOL, ATOL = 1e-7, 1e-9   # integration tolerances of the fits
# forward-difference step of the Jacobian, in scaled parameter units.  1e-3 left a truncation error
# that moves with the point: two fits converged to the same minimum within 1e-5 of their cost gave
# held-out gains 0.14 percentage points apart; at 1e-4 they agree to 0.013 (the integrator's error,
# rtol 1e-7, is still 1e3 times below the step's effect)
JACOBIAN_STEP = 1e-4
MAX_STEPS = 20_000        # a swing takes a few hundred steps: beyond this the simulation has failed
#: s of each trial before the simulation starts: however the angles are smoothed, their derivatives
#: at a trial's first frames rest on a handful of noisy samples, and a wrong joint acceleration there
#: kicks the whole body; from a few frames in, the data on both sides determine them
FIRST_SKIP = 0.1
#: s at each trial's end whose frames are simulated but left out of the residual, for the same reason
LAST_SKIP = 0.1
#: s at each end over which the angle splines' coefficients are penalised (0: plain least squares)
SMOOTH_ENDS = 0.0
FAIL_RESIDUAL = 50.0      # residual (noise units) of a frame whose simulation failed
E_REF = 0.05              # m, elongation at which a shoulder's stiffening is expressed

#: the base values that may move within their uncertainty: (model.json key, parameter name)
NUISANCE = (("segments.arms.mass", "m_a"), ("segments.arms.com", "c_a"), ("segments.arms.inertia", "I_a"),
            ("segments.torso.mass", "m_t"), ("segments.torso.com", "c_t"), ("segments.torso.inertia", "I_t"),
            ("segments.legs.mass", "m_l"), ("segments.legs.com", "c_l"), ("segments.legs.inertia", "I_l"),
            ("bar.stiffness", "k_bar"), ("bar.mass", "m_bar"), ("hand.friction_coefficient", "mu"),
            ("shoulder.stiffness", "k_s"), ("shoulder.damping", "b_s"))
#: the analysis's documented default uncertainty (standard error) of each base value, used for any
#: value the session's ``uncertainty`` block does not give (the errors of the book's measurement
#: chapters, as the contract's example block states them)
DEFAULT_UNCERTAINTY = {"segments.arms.mass": 0.2, "segments.arms.com": 0.01, "segments.arms.inertia": 0.013,
                       "segments.torso.mass": 1.0, "segments.torso.com": 0.009, "segments.torso.inertia": 0.08,
                       "segments.legs.mass": 0.6, "segments.legs.com": 0.011, "segments.legs.inertia": 0.07,
                       "bar.stiffness": 225.0, "bar.mass": 0.5, "hand.friction_coefficient": 0.008,
                       "shoulder.stiffness": 2250.0, "shoulder.damping": 60.0}
#: skin-marker parameters: (name, marker, kind, component), with their prior SD (m or m/rad)
SKIN = (("shoulder_offset_along", "shoulder", "offset", 0), ("shoulder_offset_lateral", "shoulder", "offset", 1),
        ("shoulder_slide_along", "shoulder", "slide", 0), ("shoulder_slide_lateral", "shoulder", "slide", 1),
        ("hip_offset_along", "hip", "offset", 0), ("hip_offset_lateral", "hip", "offset", 1),
        ("hip_slide_along", "hip", "slide", 0), ("hip_slide_lateral", "hip", "slide", 1),
        ("ankle_offset_along", "ankle", "offset", 0), ("ankle_offset_lateral", "ankle", "offset", 1))
SKIN_PRIOR = {"offset": 0.005, "slide": 0.003}
#: the causes' parameters have a weak normal prior at zero of this SD in their scale units
#: (:class:`CandidateSpec`: 500 N s/m of bar damping, 0.5 of stiffening, 15 mm of shoulder shift,
#: 0.25 rad of bend): far beyond any effect a swing shows, it changes no fit of a real effect, but it
#: bounds the directions the data leave flat (a shift that the initial states undo), where a fold of
#: the cross-validation would otherwise step far on a rounding error
CAUSE_PRIOR = 5.0
#: the segment whose frame each marker's offset lives in, and the joint angle it slides with
SKIN_FRAME = {"shoulder": ("torso", "phi_s"), "hip": ("legs", "phi_h"), "ankle": ("legs", None)}

#: the active shoulder's shift, and the spine's bend, are sums of these basis functions of the time
#: from the bottom of the swing (s), their amplitudes shared by every trial: for the shift, nine
#: pulses every 0.1 s from -0.4 to 0.4 s, 0.08 s wide.  It was five, 0.2 s apart and 0.12 s wide,
#: until noise-free fits of read lab sessions showed them unable to follow the lab's narrower pulls:
#: they left 0.07-0.74 of the noise unfitted (median 0.26 on 11 pulls), nine leave 0.03-0.25
#: (median 0.11; ``tools/pull_basis.py``, ``data/sweep/current/pull_basis.json``), and three pulls
#: of the test split of seeds 130000+ named a stiffening were the five pulses' doing.  Both
#: calibration splits were then diagnosed with nine (``data/sweep/current/calibration_nine.json``,
#: ``calibration2_nine.json``; chapter 7) and :data:`gymbar.analysis.diagnosis.NULL_SCALE` chosen
#: again on them.  An earlier trial of the spine's 13 pulses for the shift too, under the rules of
#: that time, had cost detections on the calibration sweep (43 of 47 correct against 46 of 47)
SHIFT_CENTRES = tuple(i / 10 for i in range(-4, 5))
SHIFT_WIDTH = 0.08
#: ... and the spine's bend a sum of these (13, every 0.1 s, 0.08 s wide).  Five pulses 0.12 s wide
#: follow a lab spine profile (an arch then a hollow, one bend, an offline bend) with a median
#: largest error of 18-28 % of its peak, and the misfit then goes into the base values (one
#: arch-and-hollow session needed the hands' friction 21.7 SE off, and was flagged "unexplained");
#: these follow it within 1.2-1.5 % (median; 5.7-5.9 % when one set of amplitudes serves trials
#: whose bottoms are 10 ms apart; ``make bench``, ``bench/bench_basis.py``)
SPINE_CENTRES = tuple(i / 10 for i in range(-6, 7))
SPINE_WIDTH = 0.08
#: the spine candidate's joint starts this far (m) off the shoulder-hip line, behind it (the lumbar
#: spine): the chord then changes to first order with the bend, and grows as well as shrinks.  The
#: offset is fitted (the candidate's parameter ``spine_offset_bounded``, its change from this
#: start held within :data:`SPINE_OFFSET_BOUND`; the offset itself is :func:`spine_offset`, what
#: the diagnosis reports as ``spine_offset``):
#: one fixed offset cannot be both a spine on the line (the chord shrinks either way) and one behind
#: it, and a wrong one leaves a chord misfit the torso's rigidity test flags
SPINE_OFFSET = -0.02
#: the upper part's share of the torso's length in the spine candidate (the diagnosis's default
#: split, :func:`gymbar.core.parameters.default_split_offline`), from which the what-if
#: :data:`WIDE_SPINE` fits its change
SPINE_LENGTH_FRACTION = 0.5
#: the limits :func:`spine_shape` holds a fitted split within: the upper part's share of the
#: length, and the change of its share of the mass
SPINE_LENGTH_LIMITS = (0.25, 0.75)
SPINE_MASS_CHANGE_LIMIT = 0.2
#: m: how far from its start (:data:`SPINE_OFFSET`) the spine candidate (:data:`BOUNDED_SPINE`) lets the
#: spine joint's offset go, smoothly (``SPINE_OFFSET + SPINE_OFFSET_BOUND * tanh(x /
#: SPINE_OFFSET_BOUND)`` for its parameter ``x``): a lumbar spine lies a few centimetres behind the
#: shoulder-hip line, not tens (the lab draws 1-3 cm behind it, or on it)
SPINE_OFFSET_BOUND = 0.04


@dataclass(frozen=True)
class CandidateSpec:
    """A candidate cause: the model law it switches on and its shared parameters (names, scales for
    the fit, units, which must be non-negative).  Parameters start at zero (the base model)."""

    cause: str
    law: str
    names: tuple
    scale: tuple
    units: tuple
    #: a damping: the work its fitted force does along the fitted motion must take energy out of the
    #: swing (:func:`damping_work`, tested by ``gymbar.analysis.diagnosis``), whatever the signs of
    #: its separate terms
    dissipative: bool = False
    #: a time-profiled candidate's basis, ``(centres, width)`` (s) for :func:`shift_basis`: its first
    #: ``len(centres) + 1`` parameters are the pulses' amplitudes and the held step's; ``()`` for a
    #: candidate with constant parameters
    basis: tuple = ()
    #: a time-profiled candidate whose profile each trial times by a key of its own: the model then
    #: has one more parameter per trial, its key (s, :data:`KEY_SCALE`, prior SD :data:`KEY_PRIOR`),
    #: by which every time-profiled candidate's profile is moved in that trial (:func:`with_keys`)
    keyed: bool = False


def pulse_candidate(cause: str, law: str, prefix: str, scale: float, unit: str, centres, width: float,
                    extra=()) -> CandidateSpec:
    """A time-profiled candidate: one amplitude (``unit``, fit scale ``scale``) per pulse of
    :func:`shift_basis` at ``centres`` (s from the bottom) of ``width`` (s), named
    ``{prefix}_{centre:+.1f}s``, one for the held step (``{prefix}_held``), then the ``extra``
    parameters, ``((name, scale, unit), ...)``."""
    centres = tuple(float(c) for c in centres)
    n = len(centres) + 1
    return CandidateSpec(cause, law,
                         tuple(f"{prefix}_{c:+.1f}s" for c in centres) + (f"{prefix}_held",) + tuple(e[0] for e in extra),
                         (scale,) * n + tuple(e[1] for e in extra), (unit,) * n + tuple(e[2] for e in extra),
                         basis=(centres, float(width)))


#: s, the scale of a trial's key in the fit (:attr:`CandidateSpec.keyed`) ...
KEY_SCALE = 0.01
#: ... and the SD of its normal prior at zero (the data's bottom): the same action, timed a few tens
#: of ms apart from one swing to the next
KEY_PRIOR = 0.03


def with_keys(spec: CandidateSpec) -> CandidateSpec:
    """The time-profiled candidate ``spec`` with a key of each trial's own
    (:attr:`CandidateSpec.keyed`): a what-if for a study (``tools/timing_study.py``), passed to
    :class:`Problem` in place of the cause's name.  The lab times a pull or a spine's bend by a
    clock that moves against the data's bottom by tens of ms from trial to trial (chapter 7)."""
    if not spec.basis:
        raise ValueError(f"candidate {spec.cause!r} has no time profile to key")
    return replace(spec, keyed=True)


def with_pulses(spec: CandidateSpec, centres, width: float) -> CandidateSpec:
    """The time-profiled candidate ``spec`` with another basis (pulses at ``centres``, s from the
    bottom, of ``width``, s), its other parameters as they are: a what-if for a study
    (``tools/pull_basis.py``), passed to :class:`Problem` in place of the cause's name."""
    if not spec.basis:
        raise ValueError(f"candidate {spec.cause!r} has no time profile to change")
    n = len(spec.basis[0]) + 1
    extra = tuple(zip(spec.names[n:], spec.scale[n:], spec.units[n:]))
    prefix = spec.names[n - 1].removesuffix("_held")       # pulse_candidate's name of the held step
    return replace(pulse_candidate(spec.cause, spec.law, prefix, spec.scale[0], spec.units[0],
                                   centres, width, extra), keyed=spec.keyed)


#: the bar-damping candidate: a quadratic drag besides the anisotropic viscous terms (the core's
#: ``"mixed"`` law).  The linear candidate (:data:`ANISOTROPIC_DAMPING`) left the lab's quadratic
#: dampings' loss to the hands' friction (the test split of seeds 150000+ needed it 6.3-7.6 SE below
#: its measurement, chapter 7), which the friction check then read as a slipping grip.  Scale
#: 300 N s^2/m^2: 90 N s/m at a bar speed of 0.3 m/s.  Its viscous and quadratic terms trade off over
#: the swing's speeds (a quadratic damping fitted -7.8 and -5.3 N s/m with +29.6 N s^2/m^2), so it
#: is judged physical by its work along the motion (:func:`damping_work`), not by each term's sign.
#: On the first calibration split it kept all 54 verdicts of the linear candidate and took the
#: quadratic dampings' loss off the friction (``data/sweep/current/calibration_mixed.json``); it
#: was then calibrated on the splits whose lab also has a damping law outside it, the bar's dry
#: friction in its fittings (``gymbar.lab.sweep.FITTINGS_FROM``; chapter 7)
MIXED_DAMPING = CandidateSpec("bar_damping", "mixed", ("damping_x", "damping_y", "damping_quadratic"),
                              (100.0, 100.0, 300.0), ("N s/m", "N s/m", "N s^2/m^2"), dissipative=True)
#: the mixed candidate with a dry friction of constant magnitude besides (the core's ``"dry"`` law,
#: a force that levels off with the bar's speed, smoothed below
#: :data:`gymbar.core.model.BAR_DRY_SPEED`): a what-if for the studies of the lab's dry friction in
#: the bar's fittings, which the mixed candidate fits with a negative drag whose ``|v|`` couples
#: the axes (chapter 7), passed to :class:`Problem` in place of the cause's name.  Scale 30 N: the
#: mixed candidate's viscous scale at a bar speed of 0.3 m/s.  As the damping candidate on 18 read
#: sessions (``data/sweep/current/dry_damping.json``) it changed no verdict's correctness: not adopted
DRY_DAMPING = CandidateSpec("bar_damping", "dry", ("damping_x", "damping_y", "damping_quadratic", "damping_dry"),
                            (100.0, 100.0, 300.0, 30.0), ("N s/m", "N s/m", "N s^2/m^2", "N"), dissipative=True)
#: the former bar-damping candidate, one viscous coefficient per axis (the core's
#: ``"anisotropic"`` law): a what-if for the studies that compare it with :data:`MIXED_DAMPING`
#: (``tools/damping_law.py``, chapter 7), passed to :class:`Problem` in place of the cause's name
ANISOTROPIC_DAMPING = CandidateSpec("bar_damping", "anisotropic", ("damping_x", "damping_y"), (100.0, 100.0),
                                    ("N s/m", "N s/m"), dissipative=True)


#: the spine candidate before the joint was bounded (:data:`BOUNDED_SPINE`): a bend profile (:data:`SPINE_CENTRES`,
#: amplitudes ``bend_*``, scale 0.05 rad) and the joint's offset from the shoulder-hip line
#: (``spine_offset_change``, scale 1 cm, from :data:`SPINE_OFFSET`, unbounded), the torso split at
#: half its length (:data:`SPINE_LENGTH_FRACTION`) with the default split's mass shares
#: (:func:`spine_shape`); its sweep records are those of the splits up to seeds 290000+
FIXED_SPLIT_SPINE = pulse_candidate("two_segment_torso", "spine", "bend", 0.05, "rad", SPINE_CENTRES, SPINE_WIDTH,
                                    extra=(("spine_offset_change", 0.01, "m"),))
#: a what-if: the spine candidate with the torso's split fitted too, the upper part's share of the
#: length (``spine_split_change``, scale 0.05, from :data:`SPINE_LENGTH_FRACTION`) and of the mass
#: (``spine_mass_change``, scale 0.05, from the default split's), passed to :class:`Problem` in
#: place of the cause's name.  The lab splits its torsos at 40-60 % of the length with 50-65 % of
#: the mass above (:mod:`gymbar.lab.effects`).  As the spine candidate on 25 read sessions
#: (``data/sweep/current/wide_spine.json``, chapter 7) it mended six verdicts and broke one; but
#: 22 of its 25 fits ran to a share's limit (:func:`spine_shape`), not to the lab's split, and five
#: of the six it mended reached bodies no gymnast has (a lower torso whose mass centre lies
#: outside it, or a part of negative inertia); given the lab's own split, the candidate mends two
#: of the six: freedom, not the split found.  Not adopted
WIDE_SPINE = pulse_candidate("two_segment_torso", "spine", "bend", 0.05, "rad", SPINE_CENTRES, SPINE_WIDTH,
                             extra=(("spine_offset_change", 0.01, "m"), ("spine_split_change", 0.05, "-"),
                                    ("spine_mass_change", 0.05, "-")))
#: the spine candidate (:data:`CANDIDATES`): :data:`FIXED_SPLIT_SPINE` with the joint's offset
#: held within :data:`SPINE_OFFSET_BOUND` of its start (``spine_offset_bounded``, scale 1 cm: the
#: offset's change is ``SPINE_OFFSET_BOUND * tanh(x / SPINE_OFFSET_BOUND)``, the same as
#: ``spine_offset_change`` to first order).  The unbounded fit of a large bend could leave the bend
#: small and move the joint 9-51 cm off the shoulder-hip line, a torso no gymnast has, and stop
#: unconverged (chapter 7: 16 of 137 spine fits moved it over 5 cm, and 9 of those 16 were wrong).
#: On 19 read sessions (``data/sweep/current/bounded_spine.json``) it mended four verdicts against
#: the unbounded candidate and broke none; checked on the calibration split's spine and ``none``
#: sessions (``data/sweep/current/bounded_calibration5.json``) before the blind split (seeds
#: 310000+) was run
BOUNDED_SPINE = pulse_candidate("two_segment_torso", "spine", "bend", 0.05, "rad", SPINE_CENTRES, SPINE_WIDTH,
                                extra=(("spine_offset_bounded", 0.01, "m"),))

CANDIDATES = {
    "bar_damping": MIXED_DAMPING,
    "nonlinear_shoulder": CandidateSpec("nonlinear_shoulder", "poly", ("stiffening_quadratic", "stiffening_cubic"),
                                        (0.1, 0.1), ("-", "-")),
    "active_shoulder": pulse_candidate("active_shoulder", "shift", "shift", 0.003, "m", SHIFT_CENTRES, SHIFT_WIDTH),
    "two_segment_torso": BOUNDED_SPINE,
}


def bar_work_basis(law: str, vx, vy, ts) -> np.ndarray:
    """The energy (J) one unit of each parameter of a bar-damping law takes out of the swing along
    each of the bar's axes, for bar velocities ``vx``, ``vy`` (m/s, horizontal and vertical) sampled
    at times ``ts`` (s): a matrix ``W`` (rows: x, y; columns: the law's parameters, in
    :class:`CandidateSpec` order), so that a damping with parameters ``c`` takes ``W @ c`` out along
    each axis, by the trapezoid rule.  ``"anisotropic"``: force ``-(c_x v_x, c_y v_y)`` (``c``: N s/m),
    ``W = [[int v_x^2 dt, 0], [0, int v_y^2 dt]]``; ``"mixed"``: besides, ``-c_q |v| v`` (N s^2/m^2),
    a third column ``[int |v| v_x^2 dt, int |v| v_y^2 dt]``; ``"dry"``: besides, ``-F_d v /
    sqrt(|v|^2 + v_d^2)`` (N), a fourth column ``[int v_x^2 / sqrt(|v|^2 + v_d^2) dt, ...]``
    (``v_d``: :data:`gymbar.core.model.BAR_DRY_SPEED`; the core's laws,
    :class:`gymbar.core.model.ModelOptions`)."""
    vx, vy, ts = (np.asarray(a, float) for a in (vx, vy, ts))
    if law not in PER_AXIS_DAMPING:
        raise ValueError(f"bar damping law {law!r}: expected one of {PER_AXIS_DAMPING}")
    x2, y2 = vx ** 2, vy ** 2
    cols = [[x2, 0.0 * x2], [0.0 * y2, y2]]
    if law in QUADRATIC_DAMPING:
        speed = np.hypot(vx, vy)
        cols = [row + [speed * v2] for row, v2 in zip(cols, (x2, y2))]
    if law == "dry":
        level = 1.0 / np.sqrt(vx ** 2 + vy ** 2 + BAR_DRY_SPEED ** 2)
        cols = [row + [level * v2] for row, v2 in zip(cols, (x2, y2))]
    return np.array([[np.trapezoid(f, ts) for f in row] for row in cols])


def damping_work(problem: "Problem", z, cause: str = "bar_damping") -> np.ndarray:
    """:func:`bar_work_basis` summed over the trials of ``problem`` along its motion at ``z`` (each
    trial simulated over its times; a trial whose simulation fails is left out): the energy (J) one
    unit of each of the damping candidate's parameters takes out along x and y over the trials."""
    spec = next(c for c in problem.cand if c.cause == cause)
    iu = len(problem.cm.q_names)
    W = np.zeros((2, len(spec.names)))
    for k, trial in enumerate(problem.trials):
        X, Y, status = problem.simulate(trial, z, k)
        if _succeeded(Y, status):
            W += bar_work_basis(spec.law, X[:, iu], X[:, iu + 1], trial.ts)
    return W


def _spec(cause) -> CandidateSpec:
    """A cause's candidate: ``cause`` itself if it is a CandidateSpec, else its :data:`CANDIDATES` entry."""
    return cause if isinstance(cause, CandidateSpec) else CANDIDATES[cause]


def spine_shape(values, spec: CandidateSpec | None = None) -> dict:
    """The spine candidate's geometry from its parameter values (physical units, in the order of
    ``spec``, by default :data:`CANDIDATES`'s): ``bend`` (the profile's amplitudes, rad),
    ``offset`` (the joint's offset, m, along the upper torso's lateral vector; negative: behind the
    shoulder-hip line: :data:`SPINE_OFFSET` plus ``spine_offset_change``, or plus
    :data:`SPINE_OFFSET_BOUND` times the tanh of ``spine_offset_bounded`` over it, if ``spec``
    fits that), ``length_fraction`` (the upper part's share of the torso's length:
    :data:`SPINE_LENGTH_FRACTION` plus ``spine_split_change``, if ``spec`` fits it) and
    ``mass_change`` (the change of the upper part's share of the torso's mass from the diagnosis's
    default split, ``spine_mass_change``, if ``spec`` fits it; else 0); the two are held within
    :data:`SPINE_LENGTH_LIMITS` and +-:data:`SPINE_MASS_CHANGE_LIMIT`, so that a far step of a fit
    stays a body.  At zero bend any split and offset is the straight torso
    (:func:`gymbar.core.parameters.split_torso_offline`), so the candidate at zero is the base model
    whatever they are."""
    spec = spec if spec is not None else CANDIDATES["two_segment_torso"]
    n = len(spec.basis[0]) + 1
    named = dict(zip(spec.names[n:], (float(x) for x in values[n:])))
    return {"bend": np.asarray(values[:n], float),
            "offset": SPINE_OFFSET + named.get("spine_offset_change", 0.0)
            + SPINE_OFFSET_BOUND * float(np.tanh(named.get("spine_offset_bounded", 0.0) / SPINE_OFFSET_BOUND)),
            "length_fraction": float(np.clip(SPINE_LENGTH_FRACTION + named.get("spine_split_change", 0.0),
                                             *SPINE_LENGTH_LIMITS)),
            "mass_change": float(np.clip(named.get("spine_mass_change", 0.0),
                                         -SPINE_MASS_CHANGE_LIMIT, SPINE_MASS_CHANGE_LIMIT))}


def spine_offset(values, spec: CandidateSpec | None = None) -> float:
    """The spine candidate's joint offset (m, along the upper torso's lateral vector; negative:
    behind the shoulder-hip line) from its parameter values (:func:`spine_shape`)."""
    return spine_shape(values, spec)["offset"]


def facing(M) -> int:
    """+1 if the gymnast's front is on the counter-clockwise side (the model's convention), -1 if on
    the clockwise side, from this trial alone: a body bends to its front, so over a whole swing the
    shoulder and hip angles swing further positive than negative with the front counter-clockwise.
    A window that sees only part of a swing (the arched fall from the handstand) can mislead it:
    :func:`session_facing` pools the evidence of a session's trials."""
    return 1 if _bend_score(M) >= 0 else -1


def _bend_score(M) -> float:
    """``max + min`` of the shoulder and hip angles (rad), summed: positive if the body bends further
    to the counter-clockwise side."""
    lines = marker_lines(M)
    score = 0.0
    for phi in (lines["phi_s"], lines["phi_h"]):
        phi = phi - 2 * np.pi * np.round(np.median(phi) / (2 * np.pi))
        score += float(np.max(phi) + np.min(phi))
    return score


def _rotation(M) -> int:
    """The sign of the arm line's net rotation over the trial (+1 counter-clockwise), 0 if it turns
    by less than a quarter turn (a swing back and forth)."""
    B, S = M[:, 0:2], M[:, 2:4]
    theta = np.unwrap(line_angle(*(S - B).T))
    turn = float(theta[-1] - theta[0])
    return 0 if abs(turn) < 0.5 * np.pi else (1 if turn > 0 else -1)


def session_facing(markers: list) -> list:
    """The facing (+1/-1, as :func:`facing`) of each of a session's trials (marker arrays n x 8).

    A session's trials are one skill: the gymnast rotates the same way relative to his front in
    every trial, so a trial recorded from the other side (mirrored) also rotates the other way.
    The bend evidence of every trial that turns by more than a quarter turn is pooled, each trial's
    score signed by its rotation, and the pooled sign gives each such trial's facing from its own
    rotation; a trial that does not turn (a swing back and forth) keeps its own evidence."""
    scores = [_bend_score(M) for M in markers]
    turns = [_rotation(M) for M in markers]
    pooled = sum(d * s for d, s in zip(turns, scores))
    return [(1 if pooled * d >= 0 else -1) if d else (1 if s >= 0 else -1) for d, s in zip(turns, scores)]


@dataclass
class Trial:
    """One trial, prepared (times from the first frame; mirrored if the gymnast faces clockwise)."""

    name: str
    t: np.ndarray
    markers: np.ndarray              # (n, 8) in MARKER_COLUMNS order, m
    mirrored: bool
    t_ref: float                     # s, bottom of the swing (lowest shoulder relative to the bar)
    x0: np.ndarray                   # initial-state guess
    phi_s: BSpline = None            # smoothed joint angles, rad (from the skin-corrected markers)
    phi_h: BSpline = None
    phi_at: tuple = None             # (splines' key, {phi_s, phi_h at ``ts``, rad}): see Problem.markers
    rows: np.ndarray = None          # frames that enter the residual
    knots: np.ndarray = None         # knots of the angle splines
    smoothing: dict = None           # angle -> (penalty, hat matrix samples -> spline coefficients)
    first: int = 0                   # the simulation starts at frame ``first`` (see FIRST_SKIP)
    lsq: np.ndarray = None           # least-squares map: samples at ``ts`` -> angle-spline coefficients
    lines: tuple = None              # (markers, marker_lines(markers)): the uncorrected lines, see Problem.set_skin
    basis: dict = None               # {(t_ref, ts, centres, width): shift_basis at ``ts``}: see Problem._basis

    @property
    def ts(self) -> np.ndarray:
        """Times of the simulated frames (s)."""
        return self.t[self.first:]

    @property
    def n(self):
        return len(self.t)


def prepare_trials(session) -> list:
    """The session's trials (sorted by name), mirrored to face counter-clockwise
    (:func:`session_facing`)."""
    trials = []
    L_a = session.model["segments"]["arms"]["length"]
    faces = session_facing([df[list(MARKER_COLUMNS)].to_numpy(float) for df in session.trials.values()])
    for (name, df), face in zip(session.trials.items(), faces):
        t = df["t"].to_numpy(float)
        t = t - t[0]
        M = df[list(MARKER_COLUMNS)].to_numpy(float).copy()
        mirrored = face < 0
        if mirrored:
            M[:, 0::2] *= -1.0
        B, S = M[:, 0:2], M[:, 2:4]
        rel = lsq_spline(t, S[:, 1] - B[:, 1], spacing=0.1, k=3)(t)
        t_ref = float(t[int(np.argmin(rel))])
        th_a = line_angle(*(S - B).T)
        e = np.hypot(*(S - B).T) - L_a
        first = int(np.searchsorted(t, FIRST_SKIP - 1e-9))
        m0 = max(int(np.searchsorted(t, t[first] + 0.06)) - first, 6)
        x0 = np.zeros(8)
        for i, y in enumerate([B[:, 0], B[:, 1], th_a, e]):
            c = np.polyfit(t[first:first + m0] - t[first], y[first:first + m0], 2)
            x0[i], x0[4 + i] = c[2], c[1]
        # the angles' smoothing is chosen once per trial and angle, from the uncorrected markers, and
        # then held: the angles stay linear in the markers
        lines = marker_lines(M)
        smoothing = {a: smoother(t, lines[a], KNOT_SPACING, ends=SMOOTH_ENDS)[1:] for a in ("phi_s", "phi_h")}
        trial = Trial(name, t, M, mirrored, t_ref, x0,
                      rows=np.flatnonzero((t >= t[first]) & (t <= t[-1] - LAST_SKIP + 1e-9)),
                      knots=spline_basis(t, KNOT_SPACING)[0], smoothing=smoothing, first=first)
        trials.append(trial)
    return trials


def skin_displacement(M, phi, skin: np.ndarray) -> np.ndarray:
    """Marker displacements (n x 8, m) of the skin parameters ``skin`` (:data:`SKIN` order) for
    marker lines ``M`` (segment frames) and joint angles ``phi`` (dict ``phi_s``, ``phi_h``).

    Each marker's offset and slide live in its segment's frame (:data:`SKIN_FRAME`): the unit
    vector along the torso line (shoulder -> hip) or the leg line (hip -> ankle) of ``M``, and that
    vector turned +90 deg (lateral); a slide is that many m per rad of its joint angle."""
    M = np.ascontiguousarray(M, dtype=float)
    n = M.shape[0]
    phi_s, phi_h = _series(phi["phi_s"], n), _series(phi["phi_h"], n)
    return _skin_kernel(M, phi_s, phi_h, np.asarray(skin, float), *_SKIN_LAYOUT)


def _series(x, n: int) -> np.ndarray:
    """``x`` as a C-contiguous float array of ``n`` values (a scalar is repeated)."""
    a = np.asarray(x, float)
    if a.shape == (n,) and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(np.broadcast_to(a, (n,)))


def _skin_layout():
    """:data:`SKIN` as arrays for :func:`_skin_kernel`: each parameter's marker column, segment
    (0 torso, 1 legs), component (0 along, 1 lateral) and the joint it slides with (0 none, 1 the
    shoulder, 2 the hip)."""
    col = {"shoulder": 2, "hip": 4, "ankle": 6}
    cols, parts, comps, joints = [], [], [], []
    for _, marker, kind, comp in SKIN:
        part, joint = SKIN_FRAME[marker]
        cols.append(col[marker])
        parts.append(0 if part == "torso" else 1)
        comps.append(comp)
        joints.append(0 if kind != "slide" else (1 if joint == "phi_s" else 2))
    return tuple(np.array(a, dtype=np.int64) for a in (cols, parts, comps, joints))


_SKIN_LAYOUT = _skin_layout()
#: each skin parameter's prior SD (m, m/rad): z -> physical units
_SKIN_SCALE = np.array([SKIN_PRIOR[k] for _, _, k, _ in SKIN])


@njit(cache=True, error_model="numpy")
def _skin_kernel(M, phi_s, phi_h, skin, cols, parts, comps, joints):
    # the operations, and their order, of the vectorised form: a unit vector by its norm
    # sqrt(x*x + y*y), each parameter's displacement added in SKIN order.  A segment of zero length
    # gives NaN, as numpy would, not an exception: a trial step of the fit whose simulation blew up
    # (finite, but markers 1e28 m away, where the segment's ends round to one point) is then
    # rejected as any non-finite cost is (lab seed 10025 stopped a sweep with ZeroDivisionError)
    n = M.shape[0]
    out = np.zeros_like(M)
    for r in range(n):
        tx = M[r, 4] - M[r, 2]
        ty = M[r, 5] - M[r, 3]
        nt = np.sqrt(tx * tx + ty * ty)
        lx = M[r, 6] - M[r, 4]
        ly = M[r, 7] - M[r, 5]
        nl = np.sqrt(lx * lx + ly * ly)
        for i in range(skin.shape[0]):
            value = skin[i]
            if value == 0.0:
                continue
            if parts[i] == 0:
                dx, dy = tx / nt, ty / nt
            else:
                dx, dy = lx / nl, ly / nl
            if comps[i] == 0:
                ax, ay = dx, dy
            else:
                ax, ay = -dy, dx
            if joints[i] == 1:
                amount = value * phi_s[r]
            elif joints[i] == 2:
                amount = value * phi_h[r]
            else:
                amount = value * 1.0
            c = cols[i]
            out[r, c] += amount * ax
            out[r, c + 1] += amount * ay
    return out


@dataclass
class Fit:
    """A fitted model: its causes, the parameter vector (layout of :class:`Problem`), the residual
    vector (noise units) with the data rows' sum of squares per trial, and the optimiser's record."""

    causes: tuple
    z: np.ndarray
    residual: np.ndarray
    ss: dict                  # trial -> data sum of squares (noise units)
    n: dict                   # trial -> number of data rows
    iterations: int
    converged: bool
    jacobian: np.ndarray = field(default=None, repr=False)
    #: the relative cost decrease of the last step taken (None: no step lowered the cost); an
    #: unconverged fit's tells how far from its convergence test (``tol``) it stopped
    last_decrease: float | None = None

    @property
    def rms(self) -> float:
        """RMS of the data residuals, in noise units."""
        return float(np.sqrt(sum(self.ss.values()) / sum(self.n.values())))

    @property
    def cost(self) -> float:
        return float(np.sum(self.residual ** 2))


class Problem:
    """The base model plus ``causes`` applied to a session's prepared trials (each cause named by
    its :data:`CANDIDATES` key, or given as a :class:`CandidateSpec`: a candidate of another form,
    :func:`with_pulses`).

    Parameter vector ``z`` (all scaled to be of order one): nuisance base values in standard
    errors from the reported value (:data:`NUISANCE`), skin parameters in prior SDs (:data:`SKIN`),
    the causes' parameters in their scales, then 8 initial-state numbers per trial (scaled by
    :data:`STATE_SCALE`, offset from each trial's guess), followed, if a candidate is keyed
    (:attr:`CandidateSpec.keyed`), by the trial's key (in :data:`KEY_SCALE`): :attr:`per_trial`
    numbers per trial.
    """

    STATE_SCALE = np.array([0.002, 0.002, 0.01, 0.002, 0.02, 0.02, 0.1, 0.02])

    def __init__(self, model: dict, trials, causes=(), noise=None):
        self.model = model
        # each problem its own copies: the prescribed angles follow this problem's skin estimate
        self.trials = [copy.copy(tr) for tr in trials]
        # a cause is named (its :data:`CANDIDATES` entry) or given as a CandidateSpec (a what-if)
        self.cand = [_spec(c) for c in causes]
        self.causes = tuple(c.cause for c in self.cand)
        self.options = self.options_for(self.cand)
        self.cm = fit_model(self.options)
        self.noise = noise
        self.weight = 1.0 / (noise.white_sd if noise is not None else 0.002)
        extra = {}
        if "two_segment_torso" in self.causes:
            extra = default_split_offline(model["segments"]["torso"], SPINE_OFFSET)
            extra.pop("rest")
            self.torso_mass_fraction = extra["m_u"] / float(model["segments"]["torso"]["mass"])
        self.reported = model_parameters(model, **extra)
        unc = model.get("uncertainty", {}) or {}
        self.se = {}
        for key, pname in NUISANCE:
            node = unc
            for part in key.split("."):
                node = node.get(part, {}) if isinstance(node, dict) else {}
            self.se[pname] = float(node) if isinstance(node, (int, float)) and node > 0 else DEFAULT_UNCERTAINTY[key]
        self.n_nuis = len(NUISANCE)
        self.n_skin = len(SKIN)
        self.n_cause = sum(len(c.names) for c in self.cand)
        self._cause_scale = np.array([s for cs in self.cand for s in cs.scale])
        self.n_shared = self.n_nuis + self.n_skin + self.n_cause
        self.keyed = any(c.keyed for c in self.cand)
        self.per_trial = 9 if self.keyed else 8
        self.n = self.n_shared + self.per_trial * len(self.trials)
        self.skin = np.zeros(self.n_skin)
        self._skin_key = None
        self._channels = {}       # (trial, causes' parameters) -> prescribed channels, see channels()
        self._ppolys = {}         # (trial, channel, spline coefficients) -> PPoly, see _ppoly()
        self.frozen = {}          # trial index -> the integrator's step sizes (s), see freeze()
        self.sos = None
        if noise is not None and noise.cutoff is not None:
            self.sos = butter(noise.order, noise.cutoff / (0.5 * noise.rate), output="sos")
            edge = 0.5 / noise.cutoff
            for tr in self.trials:
                tr.rows = np.flatnonzero((tr.t >= tr.t[tr.first] + edge) & (tr.t <= tr.t[-1] - max(edge, LAST_SKIP)))
        self.set_skin(self.skin)

    @staticmethod
    def options_for(causes) -> ModelOptions:
        """The model variant of the base model with ``causes`` (names of :data:`CANDIDATES`, or
        CandidateSpecs)."""
        return ModelOptions(**{c.cause: c.law for c in map(_spec, causes)})

    # -- layout ----------------------------------------------------------------------------------
    def split(self, z):
        """(nuisance z, skin z, cause values (physical units), list of initial states)."""
        z = np.asarray(z, float)
        a, b, c = self.n_nuis, self.n_nuis + self.n_skin, self.n_shared
        cause = z[b:c] * self._cause_scale if self.n_cause else np.zeros(0)
        return z[:a], z[a:b], cause, [self.x0_of(z, k) for k in range(len(self.trials))]

    def per_cause(self, cause) -> list:
        """``cause`` (the causes' values, :meth:`split` order) cut into each candidate's block:
        ``[(CandidateSpec, its values), ...]`` in :attr:`causes` order."""
        out, i = [], 0
        for c in self.cand:
            out.append((c, cause[i:i + len(c.names)]))
            i += len(c.names)
        return out

    def x0_of(self, z, k: int) -> np.ndarray:
        """Trial ``k``'s initial state from ``z`` (``split(z)[3][k]``)."""
        c = self.n_shared + self.per_trial * k
        return self.trials[k].x0 + np.asarray(z, float)[c:c + 8] * self.STATE_SCALE

    def key_of(self, z, k: int) -> float:
        """Trial ``k``'s key (s: its time-profiled candidates' profiles move by it), 0 if none is keyed."""
        return float(np.asarray(z, float)[self.n_shared + self.per_trial * k + 8]) * KEY_SCALE if self.keyed else 0.0

    def key_columns(self) -> np.ndarray:
        """The columns of ``z`` that hold the trials' keys (none if no candidate is keyed)."""
        n_tr = len(self.trials)
        return self.n_shared + self.per_trial * np.arange(n_tr) + 8 if self.keyed else np.zeros(0, int)

    def trial_columns(self, k: int) -> np.ndarray:
        """The columns of ``z`` that only trial ``k`` sees: its initial state (and its key)."""
        return np.arange(self.n_shared + self.per_trial * k, self.n_shared + self.per_trial * (k + 1))

    def embed_states(self, src: "Problem", z_src) -> np.ndarray:
        """This problem's per-trial part of ``z`` from ``src``'s ``z_src``: every trial's initial
        state, and its key where both have one (zero where only this problem has)."""
        out = np.zeros(self.n - self.n_shared)
        per = min(self.per_trial, src.per_trial)
        for k in range(len(self.trials)):
            a, b = self.per_trial * k, src.n_shared + src.per_trial * k
            out[a:a + per] = np.asarray(z_src, float)[b:b + per]
        return out

    def skin_values(self, z) -> np.ndarray:
        """Skin parameters (m, m/rad) from ``z``."""
        return np.asarray(z[self.n_nuis:self.n_nuis + self.n_skin]) * _SKIN_SCALE

    def nuisance_values(self, z) -> dict:
        """Base values (parameter names) from ``z``."""
        return {p: self.reported[p] + self.se[p] * v for (_, p), v in zip(NUISANCE, z[:self.n_nuis])}

    def shifts_se(self, z) -> dict:
        """Each base value's shift from its reported value in ``z``, in its standard errors, by its
        key in ``model.json`` (``"hand.friction_coefficient"``, as the diagnosis's ``parameters``)."""
        return {key: float(v) for (key, _), v in zip(NUISANCE, z[:self.n_nuis])}

    def z0(self) -> np.ndarray:
        return np.zeros(self.n)

    # -- angles from the skin-corrected markers -----------------------------------------------------
    def set_skin(self, skin: np.ndarray) -> None:
        """Prepare every trial's prescribed joint angles (and spine profile) for the skin parameters
        ``skin`` (m, m/rad): the angles of the markers corrected by them.  Cached: recomputed only
        when the skin parameters change."""
        skin = np.asarray(skin, float)
        if self._skin_key is not None and np.array_equal(skin, self._skin_key):
            return
        self._skin_key = skin.copy()
        self.skin = skin
        self._channels = {}        # the prescribed channels follow the angles: computed afresh
        for tr in self.trials:
            if tr.lines is None or tr.lines[0] is not tr.markers:
                tr.lines = (tr.markers, marker_lines(tr.markers))
            Mc = tr.markers - skin_displacement(tr.markers, tr.lines[1], skin)
            lc = marker_lines(Mc)
            tr.phi_s = BSpline(tr.knots, tr.smoothing["phi_s"][1] @ lc["phi_s"], 5)
            tr.phi_h = BSpline(tr.knots, tr.smoothing["phi_h"][1] @ lc["phi_h"], 5)
            tr.corrected = Mc

    # -- simulation --------------------------------------------------------------------------------
    def params(self, z) -> np.ndarray:
        nuis, _, cause, _ = self.split(z)
        values = dict(self.reported)
        values.update(self.nuisance_values(z))
        for c, v in self.per_cause(cause):
            if c.cause == "two_segment_torso":
                # the torso's fitted values, split the way the reported ones were, at the fitted offset
                torso = {"length": values["L_t"], "mass": values["m_t"], "com": values["c_t"], "inertia": values["I_t"]}
                shape = spine_shape(v, c)
                split = split_torso_offline(torso, shape["offset"], length_fraction=shape["length_fraction"],
                                            mass_fraction=self.torso_mass_fraction + shape["mass_change"],
                                            strict=False)
                split.pop("rest")
                values.update(split)
            elif c.cause == "bar_damping":
                values["bar_damping"], values["bar_damping_y"] = v[:2]
                if c.law in QUADRATIC_DAMPING:
                    values["bar_damping_q"] = v[2]
                if c.law == "dry":
                    values["bar_damping_dry"] = v[3]
            elif c.cause == "nonlinear_shoulder":
                values["shoulder_k2"] = v[0] * values["k_s"] / E_REF
                values["shoulder_k3"] = v[1] * values["k_s"] / E_REF ** 2
        return parameter_vector(self.cm.param_names, values)

    def channels(self, trial: Trial, z) -> Channels:
        """The prescribed channels of ``trial``: the joint angles' splines exactly, plus what the
        candidates add (the spine's bend and its effect on the measured chord angles, the shoulder's
        shift), least-squares fitted on the angle splines' own knots, so that every channel is a
        spline on the same breakpoints and a candidate at zero is the base model to rounding."""
        _, _, cause, _ = self.split(z)
        shift = self.key_of(z, next(k for k, tr in enumerate(self.trials) if tr is trial)) if self.keyed else 0.0
        # the channels depend on the skin parameters (through the angles, see set_skin), on the
        # causes' parameters and on the trial's key only: a Jacobian column of an initial state or a
        # base value reuses them (keyed on the angle splines' coefficients: null.angle_jacobian
        # perturbs them directly)
        key = (id(trial), trial.phi_s.c.tobytes(), trial.phi_h.c.tobytes(), np.asarray(cause, float).tobytes(), shift)
        hit = self._channels.get(key)
        if hit is not None:
            return hit
        splines = {"phi_s": trial.phi_s, "phi_h": trial.phi_h}
        if "two_segment_torso" in self.causes or "active_shoulder" in self.causes:
            t = trial.ts
            if trial.lsq is None:
                trial.lsq = np.linalg.pinv(BSpline.design_matrix(t, trial.knots, 5).toarray())
            add = {}
            for c, v in self.per_cause(cause):
                if c.cause == "two_segment_torso":
                    # the spine bends from its rest angle (the straight torso's, at the fitted offset);
                    # the measured (chord) joint angles become the model's relative angles through the
                    # chord's angle beta to the upper torso's axis
                    shape = spine_shape(v, c)
                    off = shape["offset"]
                    L_u = shape["length_fraction"] * self.reported["L_t"]
                    L_lower = self.reported["L_t"] - L_u            # along the chord, joint to hip
                    L_w, rest = spine_joint(L_lower, off)
                    phi_p = rest + self._basis(trial, *c.basis, shift) @ shape["bend"]
                    beta = np.arctan2(off + L_w * np.sin(phi_p), L_u + L_w * np.cos(phi_p))
                    add["phi_s"] = -beta
                    add["phi_p"] = phi_p
                    add["phi_h"] = beta - phi_p
                elif c.cause == "active_shoulder":
                    add["u_s"] = self._basis(trial, *c.basis, shift) @ v
            for name, values in add.items():
                coef = trial.lsq @ values
                if name in splines:
                    coef = splines[name].c + coef
                splines[name] = BSpline(trial.knots, coef, 5)
        names = list(self.cm.channels)
        out = Channels.from_ppolys(names, [self._ppoly(trial, n, splines[n]) for n in names])
        if len(self._channels) > 8 * len(self.trials):
            self._channels.clear()
        self._channels[key] = out
        return out

    @staticmethod
    def _basis(trial: Trial, centres: tuple, width: float, shift: float = 0.0) -> np.ndarray:
        """:func:`shift_basis` with ``centres`` and ``width`` at the trial's simulated frames, its
        times counted from the trial's bottom moved by ``shift`` (s, the trial's key; computed once
        per trial and basis when there is none: a key moves with every step of a fit)."""
        if shift:
            return shift_basis(trial.ts - trial.t_ref - shift, centres, width)
        key = (trial.t_ref, trial.ts.tobytes(), centres, width)
        if trial.basis is None or key not in trial.basis:
            # a new dict, not an update: Problem's trials are shallow copies that share it
            trial.basis = {**(trial.basis or {}), key: shift_basis(trial.ts - trial.t_ref, centres, width)}
        return trial.basis[key]

    def _ppoly(self, trial: Trial, name: str, spline: BSpline) -> PPoly:
        """``spline`` as a piecewise polynomial, remembered by its coefficients: a Jacobian column
        that moves one channel (an angle's spline coefficient, a cause's shift) leaves the others'
        conversions to be reused."""
        key = (id(trial), name, spline.k, spline.t.tobytes(), spline.c.tobytes())
        hit = self._ppolys.get(key)
        if hit is None:
            if len(self._ppolys) > 32 * len(self.trials):
                self._ppolys.clear()
            hit = self._ppolys[key] = PPoly.from_spline(spline)
        return hit

    def simulate(self, trial: Trial, z, k: int, record: bool = False):
        """(state X, outputs Y, status) of trial ``k`` for parameters ``z`` (the prescribed angles
        follow the skin parameters in ``z``), with the trial's frozen step sizes if it has them;
        ``record``: adaptive steps instead, and their sizes returned as a fourth item."""
        self.set_skin(self.skin_values(z))
        x0 = self.x0_of(z, k)
        return simulate_arrays(self.cm, self.params(z), np.asarray(x0, float), trial.ts,
                               self.channels(trial, z), RTOL, ATOL, MAX_STEPS, dense=True,
                               steps=None if record else self.frozen.get(k), record=record)

    def freeze(self, z, trials=None) -> dict:
        """Freeze the integrator's step sizes of ``trials`` (indices; default all) at those an
        adaptive integration takes at ``z``: until the next freeze, the residual is a smooth function
        of the parameters (:func:`gymbar.core.simulate.simulate_arrays`, ``steps``).  The fit freezes
        at every fresh Jacobian, so its difference quotients, its steps and its convergence test all
        see one smooth function, and where it ends no longer depends on the CPU's rounding.  At the
        freezing point the residual equals the adaptive one exactly (the same steps are taken).
        Returns the frozen trials' residual rows at ``z`` (trial index -> rows, for :meth:`residual`)."""
        rows = {}
        for k in (range(len(self.trials)) if trials is None else trials):
            trial = self.trials[k]
            _, Y, status, taken = self.simulate(trial, z, k, record=True)
            if _succeeded(Y, status):
                self.frozen[k] = taken
                rows[k] = self.trial_residual(trial, z, k, Y=Y)
            else:
                self.frozen.pop(k, None)
                rows[k] = np.full(len(trial.rows) * 8, FAIL_RESIDUAL)
        return rows

    def markers(self, trial: Trial, Y, z) -> np.ndarray:
        """Simulated skin markers (m, one row per simulated frame), through the session's filter if it
        has one."""
        self.set_skin(self.skin_values(z))
        key = (trial.phi_s.c.tobytes(), trial.phi_h.c.tobytes())
        if trial.phi_at is None or trial.phi_at[0] != key:
            trial.phi_at = (key, {"phi_s": trial.phi_s(trial.ts), "phi_h": trial.phi_h(trial.ts)})
        sim = Y[:, :8] + skin_displacement(Y[:, :8], trial.phi_at[1], self.skin_values(z))
        return self.filtered(sim)

    def filtered(self, sim):
        if self.sos is None:
            return sim
        return sosfiltfilt(self.sos, sim, axis=0)

    def trial_residual(self, trial: Trial, z, k: int, Y=None) -> np.ndarray:
        """Data residual rows of trial ``k`` (simulated - measured, noise units)."""
        if Y is None:
            _, Y, status = self.simulate(trial, z, k)
            if not _succeeded(Y, status):
                return np.full(len(trial.rows) * 8, FAIL_RESIDUAL)
        return ((self.markers(trial, Y, z) - trial.markers[trial.first:])[trial.rows - trial.first]
                * self.weight).ravel()

    def prior_rows(self, z) -> np.ndarray:
        """The prior rows: the nuisances' and skin parameters' ``z`` (standard errors, prior SDs),
        then the causes' ``z / CAUSE_PRIOR`` (a weak prior at zero, see :data:`CAUSE_PRIOR`), then
        the trials' keys, if any, in their prior SDs (:data:`KEY_PRIOR`)."""
        z = np.asarray(z, float)
        return np.concatenate([z[:self.n_nuis + self.n_skin], z[self.n_nuis + self.n_skin:self.n_shared] / CAUSE_PRIOR,
                               z[self.key_columns()] * (KEY_SCALE / KEY_PRIOR)])

    @property
    def n_prior(self) -> int:
        return self.n_shared + len(self.key_columns())

    def prior_scale(self) -> np.ndarray:
        """d(prior row)/dz of each shared parameter: 1, or 1/CAUSE_PRIOR for a cause's."""
        return np.concatenate([np.ones(self.n_nuis + self.n_skin), np.full(self.n_cause, 1.0 / CAUSE_PRIOR)])

    def set_prior_jacobian(self, J: np.ndarray) -> None:
        """Write the prior rows of the Jacobian ``J`` (rows of :meth:`residual`, columns of ``z``)."""
        pr = self.row_blocks()[-1]
        J[pr] = 0.0
        J[pr.start + np.arange(self.n_shared), np.arange(self.n_shared)] = self.prior_scale()
        keys = self.key_columns()
        J[pr.start + self.n_shared + np.arange(len(keys)), keys] = KEY_SCALE / KEY_PRIOR

    def residual(self, z, cache=None, known=None) -> np.ndarray:
        """Residual rows at ``z``: every trial's data rows, then the priors'; ``known``: trial index ->
        rows already computed at ``z`` (e.g. by :meth:`freeze`)."""
        rows = []
        for k, tr in enumerate(self.trials):
            rows.append(known[k] if known is not None and k in known else self.trial_residual(tr, z, k))
            if cache is not None:
                cache[k] = rows[-1]
        return np.concatenate(rows + [self.prior_rows(z)])

    def row_blocks(self):
        """Row slices of each trial in :meth:`residual`, then the prior rows' slice."""
        out, i = [], 0
        for tr in self.trials:
            m = len(tr.rows) * 8
            out.append(slice(i, i + m))
            i += m
        out.append(slice(i, i + self.n_prior))
        return out

    # -- Jacobian ------------------------------------------------------------------------------------
    def state_columns(self) -> np.ndarray:
        return np.arange(self.n_shared, self.n)

    def jacobian(self, z, r=None, step: float = JACOBIAN_STEP, columns=None) -> np.ndarray:
        """Forward-difference Jacobian (rows of :meth:`residual`, columns of ``z``; only ``columns``
        if given, the others zero), exploiting the structure: a trial's initial state touches only
        its rows; the shared parameters (nuisance base values, skin markers -- which move the markers
        and, through the corrected marker lines, the prescribed angles -- and the causes'
        parameters) touch every trial.  The columns are shared out over :func:`workers` processes.

        The differences are those of a smooth function: of the residual with the integrator's step
        sizes frozen (:meth:`freeze`).  Without ``r``, the steps are frozen at ``z`` first; with
        ``r``, it must be the residual at ``z`` under the steps frozen now.  (Differences of the
        adaptive integration would jump with every change of its step sequence: a column then
        depends on where, to the last bit, the fit ended -- measured: 2e-3 relative in a candidate
        column for a 1.3e-4 move of the end point along a flat direction.)"""
        z = np.asarray(z, float)
        if r is None:
            r = self.residual(z, known=self.freeze(z))
        wanted = list(range(self.n)) if columns is None else sorted(int(c) for c in columns)
        n_workers = workers()
        # shared columns cost a simulation per trial, state columns one
        cost = [len(self.trials) if j < self.n_shared else 1 for j in wanted]
        if n_workers > 1 and sum(cost) >= PARALLEL_MIN_SIMULATIONS:
            import multiprocessing as mp

            global _JOB
            # deal the columns out evenly by cost
            order = np.argsort(cost)[::-1]
            parts, load = [[] for _ in range(n_workers)], [0] * n_workers
            for i in order:
                w = int(np.argmin(load))
                parts[w].append(wanted[i])
                load[w] += cost[i]
            _JOB = (self, z, r, step)
            with mp.get_context("fork").Pool(n_workers) as pool:
                pieces = pool.map(_jacobian_worker, parts)
            _JOB = None
            J = np.zeros((len(r), self.n))
            for cols, block in zip(parts, pieces):
                J[:, cols] = block
        else:
            J = np.zeros((len(r), self.n))
            J[:, wanted] = self._columns(z, r, step, wanted)
        self.set_prior_jacobian(J)
        self.set_skin(self.skin_values(z))
        return J

    def _columns(self, z, r, step, cols) -> np.ndarray:
        """The Jacobian's data-row columns ``cols`` by forward differences.  Where a trial's forward
        step gives a residual that is not finite (its simulation fails a step beyond the fit's point:
        a swing that no longer gets over the top), that trial's rows take the backward difference;
        if that fails too, zero (a direction the trial cannot see, which the fits and the
        cross-validation's least squares leave alone).  Every finite forward column is as before."""
        blocks = self.row_blocks()
        out = np.zeros((len(r), len(cols)))
        for i, j in enumerate(cols):
            zj = z.copy()
            zj[j] += step
            trials = range(len(self.trials)) if j < self.n_shared else [(j - self.n_shared) // self.per_trial]
            for k in trials:
                col = (self.trial_residual(self.trials[k], zj, k) - r[blocks[k]]) / step
                if not np.all(np.isfinite(col)):
                    zb = z.copy()
                    zb[j] -= step
                    col = (r[blocks[k]] - self.trial_residual(self.trials[k], zb, k)) / step
                    if not np.all(np.isfinite(col)):
                        col = np.zeros_like(col)
                out[blocks[k], i] = col
        return out


def _succeeded(Y, status) -> bool:
    """A simulation that ran to its end (``status`` 0) with finite markers."""
    return status == 0 and Y is not None and bool(np.all(np.isfinite(Y[:, :8])))


_JOB = None
#: a Jacobian is shared out over worker processes only if it needs at least this many trial
#: simulations.  Measured on the 2-core machine (swing_none): a fork pool of 2 processes costs
#: 84 ms, one trial's simulation and residual 4.5 ms, so two processes pay only beyond about
#: 2 x 84 / 4.5 = 38 simulations (one trial's initial state alone, 8, is faster here).  Either way
#: every column is the same computation: the Jacobian does not depend on where it was made.
PARALLEL_MIN_SIMULATIONS = 40


def _jacobian_worker(cols):
    problem, z, r, step = _JOB
    return problem._columns(z, r, step, cols)


def workers() -> int:
    """Processes for a Jacobian: ``$GYMBAR_WORKERS``, else up to 2 (the machine's cores); 1 in a
    daemonic process (a Dask worker, a pool's worker), which may not start processes of its own."""
    import multiprocessing
    import os

    if multiprocessing.current_process().daemon:
        return 1
    value = os.environ.get("GYMBAR_WORKERS")
    return max(1, int(value)) if value else max(1, min(2, os.cpu_count() or 1))


def shift_basis(tau, centres: tuple, width: float) -> np.ndarray:
    """The candidates' basis functions of time at ``tau`` (s from the bottom): Gaussian pulses at
    ``centres`` (s) of width ``width`` (s; each candidate's pair is its :attr:`CandidateSpec.basis`), then a smooth
    step at the bottom (a shift or bend that is held)."""
    tau = np.asarray(tau, float)
    cols = [np.exp(-((tau - c) / width) ** 2) for c in centres]
    cols.append(0.5 * (1.0 + np.tanh(tau / 0.1)))
    return np.column_stack(cols)


def fit(problem: Problem, z0=None, free=None, max_iter: int = 25, tol: float = 1e-6, lam0: float = 1e-3,
        jacobian=None, refresh: int = 1, final_jacobian: bool = True) -> Fit:
    """Levenberg-Marquardt on :meth:`Problem.residual` over the parameters ``free`` (indices; default
    all), from ``z0``.  Converged when a step lowers the cost by less than ``tol`` relative, or no
    step lowers it.  The integrator's step sizes are frozen (:meth:`Problem.freeze`) at the start and
    at every fresh Jacobian, so that between two freezes the residual is a smooth function.  The
    Jacobian is computed afresh every ``refresh`` iterations and updated by
    Broyden's rank-one formula in between; ``jacobian`` is a first one to start from (e.g. a nearby
    fit's, with new columns added); ``final_jacobian``: the returned fit carries a fresh Jacobian at
    its end point (what the cross-validation and the null need)."""
    z = problem.z0() if z0 is None else np.array(z0, float)
    free = np.arange(problem.n) if free is None else np.asarray(free)
    touched = (None if np.any(free < problem.n_shared)
               else sorted({int(j - problem.n_shared) // problem.per_trial for j in free}))
    r = problem.residual(z, known=problem.freeze(z, touched))
    cost = float(r @ r)
    lam = lam0
    radius = 2.0              # trust region: no scaled parameter moves more than this in one step
    converged = False
    J = None if jacobian is None else np.array(jacobian, float)
    fresh = False
    it = 0
    since = 0
    last = None
    for it in range(1, max_iter + 1):
        if J is None or since >= refresh:
            if it > 1:                         # one smooth residual until the next fresh Jacobian
                r = problem.residual(z, known=problem.freeze(z, touched))
                cost = float(r @ r)
            J = problem.jacobian(z, r, columns=free)
            fresh, since = True, 0
        A = J[:, free]
        g = A.T @ r
        H = A.T @ A
        improved = False
        for _ in range(10):
            D = np.diag(np.diag(H)) + 1e-9 * np.eye(len(free))
            try:
                dz = -np.linalg.solve(H + lam * D, g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            big = float(np.max(np.abs(dz)))
            if big > radius:
                dz *= radius / big
            zt = z.copy()
            zt[free] += dz
            rt = problem.residual(zt)
            ct = float(rt @ rt)
            if np.isfinite(ct) and ct < cost:
                rel = (cost - ct) / max(cost, 1e-300)
                # Broyden: J += (dr - J dz) dz' / dz'dz on the free columns
                step_z = zt[free] - z[free]
                J[:, free] += np.outer(rt - r - J[:, free] @ step_z, step_z) / float(step_z @ step_z)
                fresh = False
                z, r, cost = zt, rt, ct
                last = rel
                lam = max(lam / 3.0, 1e-9)
                radius = min(2.0 * radius, 20.0)
                improved = True
                break
            lam *= 5.0
            radius = max(radius / 2.0, 1e-3)
        since += 1
        if not improved:
            if not fresh:             # the updated Jacobian may be stale: try a fresh one first
                since = refresh
                continue
            converged = True          # no downhill step: a minimum (to the Jacobian's accuracy)
            break
        if rel < tol:
            converged = True
            break
    if final_jacobian and not fresh:
        # frozen afresh at the end point: the returned Jacobian is that of the residual there, not
        # of the step sizes of wherever the last fresh Jacobian was made
        r = problem.residual(z, known=problem.freeze(z, touched))
        J = problem.jacobian(z, r)
    blocks = problem.row_blocks()
    ss = {tr.name: float(np.sum(r[blocks[k]] ** 2)) for k, tr in enumerate(problem.trials)}
    n = {tr.name: int(blocks[k].stop - blocks[k].start) for k, tr in enumerate(problem.trials)}
    return Fit(problem.causes, z, r, ss, n, it, converged, J, last)
