"""What the simulation gets wrong, and why: fit, compare with the null, name the missing effect -- or
say that it is none of the candidates.

The method (the book's diagnosis chapter explains each step and measures it):

1. **Prepare** the trials (:func:`gymbar.analysis.fitting.prepare_trials`: mirrored to one facing,
   the bottom of each swing found) and **estimate the noise** from the data alone: its level and
   whether, and how, it was low-pass filtered (:mod:`gymbar.analysis.noise`).
2. **Fit the base model** with its nuisances: every trial's initial state, the base values within
   their uncertainty, the skin markers (:mod:`gymbar.analysis.fitting`).  First the initial states
   alone, trial by trial and from several starts (a trial that starts just before the handstand goes
   over the top or falls back depending on a sliver of initial velocity); then everything; then once
   more.  The joint angles follow the skin markers' estimate (they are computed from the corrected
   markers).  A fit that ends far above
   the noise, or does not converge, is retried; if it still fails the result says so
   (``unexplained``, ``fit_failed``) and names no cause.  So does a fit with no cause named that
   needs a base value more than :data:`FAIL_SHIFT` standard errors from its reported value (with a
   cause named, such an extended model is called not adequate: ``unexplained``).
3. **Each candidate** (:data:`gymbar.analysis.fitting.CANDIDATES`) is fitted on top, and
   cross-validated across trials (:mod:`gymbar.analysis.crossval`): its *held-out gain* over the
   base model is measured on trials its parameters were not fitted to.
4. **The null**: what each candidate gains when nothing is missing, with this session's trials,
   rates, noise level and filter -- by linearisation around the base fit, a few hundred noise draws
   through the same cross-validation (:mod:`gymbar.analysis.null`).  A candidate is **significant**
   if its held-out gain exceeds the null's threshold: its median plus a scale times the distance to
   its :data:`NULL_QUANTILE` quantile, :data:`NULL_SCALE` (:data:`FIRST_STATISTIC` can make the
   first round judge the *trimmed* gain instead: the trial the candidate predicts worst left out,
   for the observed gain and every null draw alike, scale :data:`TRIMMED_SCALE`).  The scales are
   chosen on the calibration sweeps, and frozen before the test sweep.  The significant
   candidate with the largest gain is a cause -- but a winner must also explain the residual's
   structure (step 5's tests on its extended model), so the significant candidates that leave no
   unexplained structure come first (if none does, the one whose extended model leaves the least
   structure is named: :func:`_left_excess`); then the same test is repeated for a second cause on
   top of the first, with the null recomputed around the extended fit, beyond its
   :data:`SECOND_QUANTILE` quantile, by the pooled gain (a second cause must also have been
   significant on its own, on the base model, by the pooled gain, keep on top of the first at
   least :data:`SECOND_RETAIN` of the gain it had alone, and leave at most
   :data:`SECOND_STRUCTURE` of the structure the first cause left; one held back by the retain
   test alone is named all the same if it leaves at most :data:`SECOND_HELD` of it).  Before the
   second round, a first cause with a time profile (a pull, a spine's bend) may be fitted again with
   a key of each trial's own, by which its profile moves in that trial, if the keys' held-out gain
   passes their own null, linearised at the named cause's fit (:data:`KEY_FIRST`, :func:`_key_first`).
   The same rules re-applied to
   a recorded result, with other thresholds: :func:`replay`.  A candidate whose fitted
   parameters are unphysical (a bar damping whose work along the fitted motion feeds energy in,
   along either of the bar's axes, by more than two standard errors, or takes out none beyond two)
   is never significant.
5. **Is anything left?**  The extended (or base) model's residual is tested for structure the null
   does not explain: the power of its slow part (below 2.5 Hz) overall, and the rigidity of each
   segment the markers span (hip-ankle, shoulder-hip, bar-shoulder distances against the model's),
   each against its own null.  If structure remains, ``unexplained`` is true, and any named cause
   carries the warning that the extended model is still not adequate -- unless the named causes
   removed all but :data:`REMAIN_SHARE` of the base model's excess in that test (their law is then
   inexact, and the report says so, but nothing outside the vocabulary is indicated).  The final
   model is also not adequate if it needs the hands' friction coefficient more than
   :data:`FRICTION_DEFICIT` standard errors below its measurement: the grip then loses less energy
   than measured, which no candidate explains (``friction_check``).

Nothing here reads anything but the session (``model.json`` and ``trials/*.csv``).  Units: SI; the
statistics are in units of the noise's white level unless stated.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from gymbar.analysis import crossval, null
from gymbar.analysis.fitting import (CANDIDATES, NUISANCE, SKIN, Problem, SPINE_OFFSET_BOUND, damping_work, fit, prepare_trials, spine_shape,
                                     with_keys)
from gymbar.analysis.noise import estimate_noise
from gymbar.precision import pm1, sig, whole

__all__ = ["NULL_QUANTILE", "NULL_SCALE", "FIRST_STATISTIC", "TRIMMED_SCALE", "STRUCTURE_QUANTILE", "SLOW_HZ",
           "RIGID_PAIRS", "Diagnosis", "deciding_gain", "diagnose", "diagnose_folder", "fit_base", "model_variants", "replay", "report"]

#: a candidate is significant if its held-out gain exceeds its null's median plus NULL_SCALE times
#: the distance from that median to the null's NULL_QUANTILE quantile.  The null is linearised
#: around the fit (:mod:`gymbar.analysis.null`); where the fit is strongly nonlinear (a trial that
#: starts near the handstand) it is narrower than the truth, and so it is where a real lab's errors
#: (skin that slides, values off by their uncertainty) leave a misfit the linearised noise does not
#: contain.  NULL_SCALE widens it: the smallest tenth above the largest margin (g - median) /
#: (q99 - median) of the 30 ``none`` sessions of the two calibration sweeps, diagnosed with the pull's
#: nine pulses (1.84, a pull, seed 30019; ``data/sweep/current/calibration_nine.json``,
#: ``calibration2_nine.json``, chapter 7).  It was 1.0, chosen on the first calibration sweep's 10,
#: until the second's 20 showed three false alarms at that value, then 1.8 (the largest margin 1.73)
#: while the pull had five pulses
NULL_QUANTILE = 0.99
NULL_SCALE = 1.9
#: the first round's statistic (:func:`first_round` says what each means): ``"pooled"``, the held-out
#: gain over every trial (:func:`gymbar.analysis.crossval.gain`), or ``"trimmed"``, the gain with the
#: trial the candidate predicts worst left out (:func:`gymbar.analysis.crossval.trimmed_gain`),
#: against its own null at :data:`TRIMMED_SCALE`.  A trial that starts near the handstand can be
#: predicted ten times worse than the base model predicts it by a candidate that fits every trial
#: better (an exact refit of the fold diverges too), and that one fold decides the pooled gain: 9
#: true causes over six splits were dropped so.  On the two calibration splits the trimmed first
#: round, the rest of the rules unchanged, named the right causes in 94 of 104 and 49 of 54
#: sessions (pooled: 93 and 49), 57 of 61 and 27 of 30 at a signature of twice the noise or more
#: (55 and 27), with no false alarm in 30 ``none`` sessions.  It stays off: on the book's
#: ``swing_torque_spine`` (a spine below the detection limit) it names a stiffening shoulder, at a
#: trimmed margin of 2.50 beyond every calibration ``none`` session's (2.03), where the pooled rule
#: names nothing; and on the calibration splits its one loss is the same (a spine at a signature of
#: 1.1 named a stiffening).  A weak real effect mimicked by a wrong candidate is what its scale has
#: to be calibrated against, not only sessions with nothing hidden (chapter 7)
FIRST_STATISTIC = "pooled"
#: the largest trimmed margin ``(g - median) / (q99 - median)`` of the 30 ``none`` sessions of the two
#: calibration splits is 2.03 (seed 30012); at least a tenth above it, as :data:`NULL_SCALE` is for
#: the pooled gain (2.1 and 2.2 name the same causes in every calibration session both can replay)
TRIMMED_SCALE = 2.2
#: structure beyond this quantile of the null (and :data:`STRUCTURE_FLOOR` beyond its median) is
#: "unexplained"
STRUCTURE_QUANTILE = 0.999
#: ... and only if the slow residual's RMS exceeds the null's median by this much (noise units)
STRUCTURE_FLOOR = 0.15
#: a flagged structure test of the extended model is not "unexplained" if the named causes removed
#: all but this share of the base model's excess in it (the excess slow RMS over the null's median):
#: on the calibration sweep the correctly named causes left at most half of it in their worst
#: flagged test (0.50; 0.41 in the re-run with converged fits), the effects outside the vocabulary
#: more than all of it (1.08 and up; 1.05 in the re-run; chapter 7).  It was 0.7, in the middle of
#: the two calibration splits' gap (0.41-0.75), until the former test split of seeds 110000+
#: (``development4``, the same code's fits) narrowed it: there a correctly named pull left 0.48 of
#: its slow test, and an elbow named as a pull 0.56 and 0.63 of two tests.  0.52 lies in the middle
#: of the gap the three splits leave test by test (0.48-0.56; by each session's worst flagged test,
#: which decides, 0.48-0.63); frozen before the test split of seeds 130000+
REMAIN_SHARE = 0.52
#: a second cause must exceed this quantile of its null (it is the best of three, after a first) ...
SECOND_QUANTILE = 0.999
SECOND_SCALE = 1.0
#: ... and keep, on top of the first cause, at least this share of the held-out gain it had alone on
#: the base model.  A genuine second effect is not the first's: the first cause takes little of its
#: gain.  A candidate that gained alone only by mimicking the first effect (a pull at the bottom for
#: a bending spine) loses most of it once the first is in the model.  On the calibration sweep, in
#: the sessions with one effect hidden, the candidates that passed the other two tests on top of a
#: correct first cause kept at most 0.41 of their gain alone (a stiffening after a spine); the true
#: seconds of the two-effect sessions kept at least 0.55.  The threshold lies in that gap, and was
#: frozen before the test sweep (chapter 7).  It replaced a rule on the share of the *first* cause's
#: gain (0.2), which on the same sessions both named a false second and missed a true one.  The true
#: seconds it holds back are not told from the false ones by the structure they remove either: on
#: 52 read sessions (``data/sweep/current/below_retain.json``) the 8 such candidates that were a
#: hidden effect kept 0.26-1.01 of the first cause's structure, 5 of the 52 that were not kept less
#: (0.00-0.14); admitting them by it changed three verdicts for the better and three for the worse
#: under the rules of their code (five pulses, a linear damping; chapter 7).  On the records of the
#: current code it does better: :data:`SECOND_HELD`
SECOND_RETAIN = 0.47
#: ... unless its extended model leaves at most this share of the structure the first cause's left
#: (:func:`_left_excess`; None: not applied): a second held back by :data:`SECOND_RETAIN` alone is
#: then named all the same.  The structure of such a candidate was recorded (``below_retain``) from
#: 2026-12-21 on, and no rule read it.  On the current code's two calibration splits
#: (``data/sweep/current/calibration3_mixed.json``, ``calibration4_mixed.json``, 158 sessions) 6
#: such candidates were a hidden effect (a stiffening after a pull, a pull after a spine): they kept
#: 0.06, 0.29, 0.39, 0.40, 0.66 and 0.88 of the first cause's structure; of the 17 that were not,
#: one kept 0.35, the others 0.50 and up.  0.45 lies in the middle of the gap 0.40-0.50; replayed
#: there it makes four verdicts right and one wrong (a false second on a single stiffening), no
#: false alarm; frozen before the test split of seeds 230000+ (chapter 7)
SECOND_HELD = 0.45
#: ... and at least this share of the first cause's held-out gain alone (0: not applied)
SECOND_SHARE = 0.0
#: ... and its extended model must leave at most this share of the structure (:func:`_left_excess`)
#: that the first cause's extended model left.  A genuine second effect leaves structure of its
#: own, which it removes; a candidate that gains on top of the first only by mending the first's
#: inexact law (a stiffening that bends a pull's profile) shrinks the RMS but leaves the structure.
#: On the two calibration sweeps, 9 of the 12 true seconds kept at most 0.42 of it; the 6 false
#: seconds of single-effect sessions that passed the gain tests kept at least 0.63 (chapter 7).
#: Frozen before the test sweep
SECOND_STRUCTURE = 0.5
#: a candidate that was *not* significant alone on the base model may still be a second cause if it
#: passes the second round's null (:data:`SECOND_QUANTILE`) and its extended model leaves at most this
#: share of the structure the first cause's left (None: such a candidate is never named).  An effect
#: the first cause's candidate mimics on the base model (a spine taken for a pull, a damping for a
#: stiffening) can be masked there and show only once the first is in the model; the structure test,
#: not the gain alone, then tells it from a candidate that mends the first's law.  Its structure is
#: computed, with its own null draws (a generator of its own, so that the other tests' draws are
#: those they would be without it), and recorded whatever this value.  On the two calibration
#: splits and the former test split of seeds 110000+ (``development4``), run again on the code that
#: records it (``data/sweep/current/second_unseen.json``), the 19 such candidates that were no hidden
#: effect kept at least 0.59 of the first cause's structure; the three that were a hidden second
#: effect (all on ``development4``) kept 0.12, 0.41 and 0.49.  0.54 lies in the middle of that gap;
#: frozen before the test split of seeds 130000+
SECOND_UNSEEN = 0.54
#: the first cause's model is fitted once, from the base fit; before its second round is judged it
#: is fitted again from each second-round model's point (that model's values of the shared
#: parameters and initial states, the second cause dropped), and if one of these fits ends with a
#: cost lower by more than this share, it replaces the first cause's fit and the second round is run
#: again on top of it.  A first fit left in a poorer minimum makes every second candidate gain
#: alike, by letting the fit escape, not by its law: on a session with a spine alone (seed 230072)
#: the three candidates gained 0.26-0.27 on top of it and a pull was named second; the spine's model
#: fitted again from the pull's point went from 0.50 to 0.35 noise units, and against that fit
#: every candidate gained nothing (-0.01 to 0.00).  The true seconds of the two-effect sessions kept
#: their gains.  (No threshold is chosen here: the share only keeps a rounding-sized change from
#: deciding; chapter 7)
REFIT_MARGIN = 1e-3
#: a first cause with a time profile (a pull, a spine's bend) is, before its second round, fitted
#: again with a key of each trial's own (:func:`gymbar.analysis.fitting.with_keys`: the profile
#: moves by it in that trial), and the keyed model replaces it if the keys' held-out gain on it lies
#: beyond their own null's threshold (:data:`NULL_QUANTILE`, :data:`NULL_SCALE`).  That null is
#: linearised at the named cause's fit, where its profile is not zero and a key's column is live;
#: the keys never name a cause (a candidate keyed from the start was tested against a null taken
#: where its keys' columns are zero, which cannot see them: 2 false alarms in 20 ``none``
#: sessions, ``data/sweep/current/keyed_none5.json``).  The lab times an action by a clock that
#: moves against the data's bottom by tens of ms from trial to trial; a first cause fitted on the
#: data's clock leaves a misfit that a second candidate then reads as the first's law mended
#: (chapter 7).  On the 100 calibration sessions whose first cause was a pull or a spine
#: (``data/sweep/current/key_first_45.json``, ``key_first_3.json``) the keys were kept in 40, and
#: four verdicts changed: three two-effect sessions with a spine named first became right (190084,
#: 190090, 270091: the second named), one with a pull named first became wrong (170045: a
#: stiffening beside it, which the keyed pull takes up more of, no longer named second); right at a
#: signature of twice the noise 134 of 151 against 132.  No threshold was chosen; a session with
#: nothing named never reaches the keys, so no ``none`` verdict can change.  On since the test split
#: of seeds 290000+
KEY_FIRST = True
#: draws of the linearised null
NULL_DRAWS = 300
#: Hz: the residuals' "slow" part, which the structure tests weigh, lies below this frequency
SLOW_HZ = 2.5
#: the marker pairs (columns of MARKER_COLUMNS' x coordinates) whose distance each rigidity test
#: follows: hip-ankle (legs), shoulder-hip (torso), bar-shoulder (arms)
RIGID_PAIRS = {"legs": (4, 6), "torso": (2, 4), "arms": (0, 2)}
#: a base fit whose residual RMS exceeds this many times the noise has failed
FAIL_RATIO = 5.0
# every fit whose held-out gain is reported runs to convergence (a step that lowers the cost by less
# than FIT_TOL, relative, ends it) or to FIT_MAX_ITER iterations; its record says which
# (``converged``, ``iterations``, ``last_decrease``).  A held-out gain is a function of the fitted
# point; an unconverged fit's point depends on the optimiser's path, hence on the CPU's rounding
# (chapter 7 measured 0.6 percentage points between two machines with a 10-iteration candidate
# fit; on frozen integrator steps two CPUs' held-out gains agree to about 1e-7, chapter 7)
FIT_TOL = 1e-9
FIT_MAX_ITER = 40
#: the grip: a final model (base or extended) that needs the hands' friction coefficient more than
#: this many standard errors *below* its measurement is not adequate (``unexplained``).  The hands
#: then lose less energy on the bar than the friction measured for this grip allows, and no candidate
#: of the vocabulary accounts for it (a named cause that did would have returned the coefficient to
#: its measurement: in one calibration session an active pull that feeds the swing moved it by
#: -14.2 SE on the base model, by -1.4 SE once named).  A grip that slips round the bar under load
#: does so: the friction coefficient absorbs the slip, and no residual test sees it (chapter 7).  Only the low side is
#: tested: an extended model whose law is inexact compensates with *more* friction.  Chosen with
#: the damping candidate that has a quadratic drag (:data:`gymbar.analysis.fitting.MIXED_DAMPING`;
#: the linear one left a quadratic damping's loss to the hands, up to 5.2 SE on the calibration
#: splits, and the threshold was 6) on the three splits diagnosed with it (``calibration``,
#: ``calibration3``, ``calibration4``: 212 sessions, chapter 7): no ``none`` or vocabulary session
#: named right needed more than 2.7 SE less friction, three misnamed ones 4.0, 5.5 and 6.9 (the
#: last two flagged by a structure test as well); the slips with a signature of 2 or more needed
#: 4.8, 6.4, 6.5, 8.3, 17.4 and 17.6 SE less.  The threshold lies in the gap between 4.0 and 4.8;
#: frozen before the test sweep
FRICTION_DEFICIT = 4.5
FRICTION_KEY = "hand.friction_coefficient"
#: ... and so has a fit with no cause named that reaches the data only by moving a base value more
#: than this many standard errors from its reported value (the reported values are measurements of
#: this subject: a fit that needs one 10 SE away has fitted some other body, e.g. with two marker
#: labels swapped); with a cause named, the extended model is then "not adequate" (unexplained)
FAIL_SHIFT = 10.0


def _say(msg, quiet):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


@dataclass
class Model:
    """A fitted model with its cross-validation."""

    problem: Problem
    fit: object
    cv: crossval.CrossValidation

    @property
    def causes(self):
        return self.problem.causes


@dataclass
class Diagnosis:
    result: dict                 # the contract's RESULT.json content
    trials: list
    noise: object
    base: Model
    models: dict = field(default_factory=dict)     # tuple of causes -> Model
    final: Model = None
    seconds: float = 0.0
    nulls: dict = field(default_factory=dict)      # cause -> the null's draws of the first round's statistic
    thresholds: dict = field(default_factory=dict)  # cause -> its threshold (FIRST_STATISTIC, its scale)

    def _trial_residual(self, causes, k: int):
        """Trial ``k`` (prepared) and its marker residuals (simulated - measured, m; (n, 8)) under
        the model with ``causes`` (default: the final one)."""
        m = self.final if causes is None else self.models[tuple(causes)]
        tr = m.problem.trials[k]
        return tr, m.problem.trial_residual(tr, m.fit.z, k).reshape(-1, 8) / m.problem.weight

    def residuals(self, causes: tuple = None, k: int = 0):
        """Marker residuals (simulated - measured, m) of trial ``k`` under the model with ``causes``
        (default: the final one): a DataFrame with ``t`` (s from the trial's first frame) and
        ``r_<marker column>``."""
        import pandas as pd

        from gymbar.core.markers import MARKER_COLUMNS

        tr, r = self._trial_residual(causes, k)
        out = pd.DataFrame(r, columns=[f"r_{c}" for c in MARKER_COLUMNS])
        out.insert(0, "t", tr.t[tr.rows])
        return out

    def distance_misfit(self, segment: str = "legs", causes: tuple = None, k: int = 0):
        """What the rigidity test of ``segment`` (:data:`RIGID_PAIRS`: ``legs`` hip-ankle, ``torso``
        shoulder-hip, ``arms`` bar-shoulder) sees in trial ``k`` under the model with ``causes``
        (default: the final one): a DataFrame with ``t`` (s from the trial's first frame),
        ``t_from_bottom`` (s from the bottom of the swing), ``misfit_m`` (simulated less measured
        distance between the two markers, along the measured line, m) and ``slow_m`` (its part
        below :data:`SLOW_HZ`, less its mean: what the test weighs against its null)."""
        import pandas as pd

        tr, r = self._trial_residual(causes, k)
        d = _distance_residual(tr.markers[tr.rows], r[:, :, None], *RIGID_PAIRS[segment])
        rate = 1.0 / float(np.median(np.diff(tr.t)))
        t = tr.t[tr.rows]
        return pd.DataFrame({"t": t, "t_from_bottom": t - tr.t_ref, "misfit_m": d[:, 0],
                             "slow_m": _slow_part(d, rate)[:, 0]})


def _embed(src: Problem, z_src: np.ndarray, dst: Problem) -> np.ndarray:
    """``z`` of ``dst`` with the nuisances, skin, shared causes and initial states of ``z_src``; a
    cause that ``src`` lacks starts at zero."""
    z = dst.z0()
    n_ns = src.n_nuis + src.n_skin
    z[:n_ns] = z_src[:n_ns]
    i_src, i_dst = n_ns, n_ns
    src_c = {c.cause: c for c in src.cand}
    offs = {}
    for c in src.cand:
        offs[c.cause] = i_src
        i_src += len(c.names)
    for c in dst.cand:
        if c.cause in src_c:
            z[i_dst:i_dst + len(c.names)] = z_src[offs[c.cause]:offs[c.cause] + len(c.names)]
        i_dst += len(c.names)
    z[dst.n_shared:] = dst.embed_states(src, z_src)
    return z


def _embed_rows(src: Problem, M: np.ndarray, dst: Problem) -> np.ndarray:
    """Rows of ``src``'s residual layout (data, then priors) moved to ``dst``'s: the data rows and
    the nuisance, skin and shared causes' prior rows kept, an added cause's prior rows zero."""
    n_data = src.row_blocks()[-1].start
    out = np.zeros((n_data + dst.n_prior,) + M.shape[1:])
    out[:n_data] = M[:n_data]
    n_ns = src.n_nuis + src.n_skin
    out[n_data:n_data + n_ns] = M[n_data:n_data + n_ns]
    i_src, i_dst = n_data + n_ns, n_data + n_ns
    src_c = {c.cause for c in src.cand}
    for c in dst.cand:
        k = len(c.names)
        if c.cause in src_c:
            out[i_dst:i_dst + k] = M[i_src:i_src + k]
            i_src += k
        i_dst += k
    return out


def _embed_jacobian(src: Problem, J_src: np.ndarray, dst: Problem, new_cols, J_new: np.ndarray) -> np.ndarray:
    """The Jacobian of ``dst`` at the point embedded from ``src``: ``src``'s columns where the two
    share a parameter, the newly computed ``new_cols`` (of ``J_new``) for the added cause (and for
    the trials' keys, if ``dst`` has them and ``src`` has not: :func:`_new_columns`)."""
    J_src = _embed_rows(src, J_src, dst)
    J = np.zeros((J_src.shape[0], dst.n))
    n_ns = src.n_nuis + src.n_skin
    J[:, :n_ns] = J_src[:, :n_ns]
    i_src, i_dst = n_ns, n_ns
    src_c = {c.cause for c in src.cand}
    for c in dst.cand:
        k = len(c.names)
        if c.cause in src_c:
            J[:, i_dst:i_dst + k] = J_src[:, i_src:i_src + k]
            i_src += k
        i_dst += k
    per = min(src.per_trial, dst.per_trial)
    for k in range(len(dst.trials)):
        J[:, dst.trial_columns(k)[:per]] = J_src[:, src.trial_columns(k)[:per]]
    J[:, new_cols] = J_new[:, new_cols]
    dst.set_prior_jacobian(J)
    return J


def _new_columns(src: Problem, dst: Problem, cols) -> np.ndarray:
    """The columns of ``dst`` that :func:`_embed_jacobian` cannot take from ``src``: the added
    cause's ``cols``, and the trials' keys if only ``dst`` has them."""
    return np.concatenate([cols, dst.key_columns()]) if dst.keyed and not src.keyed else np.asarray(cols)


def _fit_states(problem: Problem, z: np.ndarray, quiet: bool) -> np.ndarray:
    """Initial states alone, trial by trial, from several starts of the arm's angular velocity (a
    trial near the handstand goes over the top or falls back on a sliver of it)."""
    z = z.copy()
    blocks = problem.row_blocks()
    for k, tr in enumerate(problem.trials):
        cols = problem.trial_columns(k)[:8]
        best = None
        for du in (0.0, 0.15, -0.15, 0.4, -0.4):
            zk = z.copy()
            zk[cols[6]] += du / problem.STATE_SCALE[6]
            f = fit(problem, zk, free=cols, max_iter=6, final_jacobian=False)
            ss = float(np.sum(f.residual[blocks[k]] ** 2))
            if best is None or ss < best[0] * (1 - 1e-9):
                best = (ss, f.z)
            if ss / (blocks[k].stop - blocks[k].start) < 4.0:       # within 2x the noise: keep it
                break
        z[cols] = best[1][cols]
    return z


def _fit_model(problem: Problem, z0: np.ndarray, quiet: bool, label: str):
    """Fit everything from ``z0``: first the initial states with the skin markers (the nuisance base
    values held), then everything."""
    skin_states = np.concatenate([np.arange(problem.n_nuis, problem.n_nuis + problem.n_skin),
                                  problem.state_columns()])
    f = fit(problem, z0, free=skin_states, max_iter=8, final_jacobian=False)
    f = fit(problem, f.z, max_iter=FIT_MAX_ITER, refresh=2, tol=FIT_TOL)
    _say(f"  {label}: RMS {f.rms:.3f} noise units after {f.iterations} iterations"
         f"{'' if f.converged else ' (not converged)'}", quiet)
    return f


def _refit_first(current: Model, extended: list, quiet: bool):
    """The first cause's model ``current`` fitted again from the point of each model in ``extended``
    (second-round models: their shared parameters and initial states, the added cause dropped;
    :data:`REFIT_MARGIN`).  Returns ``(model, record)``: the refitted model with the lowest cost and
    its record if that cost is below ``current``'s by more than the margin, else ``(None, record)``;
    ``record`` lists each start's RMS (noise units)."""
    p = current.problem
    fits = {}
    for m in extended:
        added = [c for c in m.causes if c not in current.causes]
        fits[added[0]] = fit(p, _embed(m.problem, m.fit.z, p), max_iter=FIT_MAX_ITER, refresh=4, tol=FIT_TOL)
    lower = {c: f for c, f in fits.items() if f.cost < current.fit.cost * (1.0 - REFIT_MARGIN)}
    record = {"rms_before": float(current.fit.rms), "rms_from": {c: float(f.rms) for c, f in fits.items()},
              "refitted": bool(lower)}
    if not lower:
        return None, record
    # the lowest; of starts that reach one minimum (costs within 1e-6, relative), the first in
    # order, so that which one is named does not turn on rounding
    least = min(f.cost for f in lower.values())
    cause = next(c for c, f in lower.items() if f.cost <= least * (1.0 + 1e-6))
    f = lower[cause]
    refit_ = Model(p, f, crossval.cross_validate(p, f))
    record.update({"from": cause, "rms": float(f.rms), "converged": bool(f.converged),
                   "heldout_gain_over_before": crossval.gain(refit_.cv, current.cv)})
    _say(f"    the first cause's model fitted again from the {cause} model's point: RMS "
         f"{current.fit.rms:.3f} -> {f.rms:.3f} noise units; the second round is run again on top of it", quiet)
    return refit_, record


def _key_first(current: Model, trials, cause: str, e: np.ndarray, noise_around, gen, rate: float, quiet: bool):
    """The first cause's model ``current`` (its cause ``cause`` time-profiled) fitted again with a
    key per trial (:data:`KEY_FIRST`), from its fit, the keys at zero.  The keys' held-out gain on
    ``current`` is tested against their linearised null at ``current``'s fit, for the null draws
    ``e`` around it.  Returns ``(model, draws, record)``: the keyed model and the null draws around
    it (of ``gen``) if the keys pass, else ``(None, None, record)``; ``record`` holds the gain, the
    null's median, quantile and threshold, the fit's convergence and each trial's key (ms)."""
    spec = with_keys(CANDIDATES[cause])
    src = current.problem
    p = Problem(src.model, trials, tuple(spec if c == cause else c for c in src.causes), src.noise)
    z0 = _embed(src, current.fit.z, p)
    keys = p.key_columns()
    J0 = _embed_jacobian(src, current.fit.jacobian, p, keys, p.jacobian(z0, columns=keys))
    blocks = p.row_blocks()
    n_tr = len(p.trials)
    with_key = [p.trial_columns(k) for k in range(n_tr)]
    without = [cols[:8] for cols in with_key]
    e_p = _embed_rows(src, e, p)
    shared = np.arange(p.n_shared)
    gains0 = crossval.gain_ss(crossval.heldout_ss(J0, blocks, shared, with_key, e_p),
                              crossval.heldout_ss(J0, blocks, shared, without, e_p))
    f = fit(p, z0, max_iter=FIT_MAX_ITER, jacobian=J0, refresh=4, tol=FIT_TOL)
    m = Model(p, f, crossval.cross_validate(p, f))
    g = crossval.gain(m.cv, current.cv)
    q = _threshold(gains0, NULL_QUANTILE, NULL_SCALE)
    passed = bool(g > q)
    record = {"cause": cause, "heldout_gain": float(g), "threshold": float(q),
              "null_median": float(np.median(gains0)),
              "null_quantiles": {str(NULL_QUANTILE): float(np.quantile(gains0, NULL_QUANTILE))},
              "rms_before": float(current.fit.rms), "rms": float(f.rms), "converged": bool(f.converged),
              "iterations": int(f.iterations),
              "keys_ms": {tr.name: 1e3 * p.key_of(f.z, k) for k, tr in enumerate(p.trials)}, "keyed": passed}
    _say(f"    the first cause keyed per trial: held-out gain {g:.3f} against its null's {q:.3f} -> "
         + ("kept; the second round is run on top of it" if passed else "not kept"), quiet)
    if not passed:
        return None, None, record
    draws: list = []
    record.update(_structure_entry(m, noise_around, gen, rate, draws), shifts_se=p.shifts_se(f.z))
    return m, draws[0], record


def fit_base(problem: Problem, quiet: bool = True):
    """The base model's fit as the diagnosis makes it: the initial states alone from several starts,
    then the skin markers with them, then everything; retried from other starts if it ends far
    above the noise or unconverged.  Returns ``(fit, failed)``: ``failed`` if the residual RMS still
    exceeds :data:`FAIL_RATIO` times the noise."""
    z = _fit_states(problem, problem.z0(), quiet)
    f = _fit_model(problem, z, quiet, "base model")
    failed = (not f.converged and f.rms > 1.5) or f.rms > FAIL_RATIO
    if failed:
        _say("  the base fit ended far above the noise: retrying from other starts", quiet)
        z = _fit_states(problem, f.z, quiet)
        retry = _fit_model(problem, z, quiet, "base model (retry)")
        if retry.cost < f.cost:
            f = retry
        failed = f.rms > FAIL_RATIO
    return f, bool(failed)


def _null_gains(problem: Problem, J: np.ndarray, cand_cols, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The null's held-out gains of a candidate (columns ``cand_cols`` of ``problem``) for the noise
    draws ``e``: the pooled gain the rules use (:func:`gymbar.analysis.crossval.gain_ss`) and the
    trimmed one that is recorded beside it (:func:`gymbar.analysis.crossval.trimmed_gain_ss`)."""
    blocks = problem.row_blocks()
    n_tr = len(problem.trials)
    shared = np.array([j for j in range(problem.n_shared) if j not in set(cand_cols)])
    states = [problem.trial_columns(k) for k in range(n_tr)]
    base, ext = null.heldout_ss_pair(J, blocks, shared, states, np.asarray(cand_cols), e)
    return crossval.gain_ss(ext, base), crossval.trimmed_gain_ss(ext, base)


def _threshold(gains0: np.ndarray, quantile: float, scale: float) -> float:
    """The null's median plus ``scale`` times its distance to the null's ``quantile`` quantile."""
    med = float(np.median(gains0))
    return med + scale * (float(np.quantile(gains0, quantile)) - med)


def _recorded_threshold(null_record: dict, scale: float) -> float:
    """:func:`_threshold` from a recorded null (``null_median``, ``null_quantiles``: a candidate's
    record, or its ``trimmed`` entry) rather than from the draws."""
    med = null_record["null_median"]
    return med + scale * (null_record["null_quantiles"][str(NULL_QUANTILE)] - med)


def _cause_columns(problem: Problem, cause: str) -> np.ndarray:
    i = problem.n_nuis + problem.n_skin
    for c in problem.cand:
        if c.cause == cause:
            return np.arange(i, i + len(c.names))
        i += len(c.names)
    raise KeyError(cause)


def _structure(problem: Problem, fit_, e: np.ndarray, rate: float) -> dict:
    """Slow residual power and segment rigidity of a fitted model, each against its null."""
    n_data = problem.row_blocks()[-1].start
    r = fit_.residual[:n_data]
    r0 = null.fitted(fit_.jacobian, e, n_data)
    out = {}
    obs = float(null.smooth_power(r, problem.trials, rate, f_max=SLOW_HZ)[0])
    nul = null.smooth_power(r0, problem.trials, rate, f_max=SLOW_HZ)
    out["slow"] = _exceed(obs, nul)
    for name, (a, b) in RIGID_PAIRS.items():
        obs_l = _rigidity(problem, r[:, None], a, b)
        nul_l = _rigidity(problem, r0, a, b)
        out[name] = _exceed(float(obs_l[0]), nul_l)
    return out


def _left_excess(structure: dict) -> float:
    """The structure a model leaves, in one number: the sum over the tests of :func:`_structure` of
    their slow residual's RMS above the null's median (noise units; a test below its median counts
    zero)."""
    return float(sum(max(v["excess_rms"], 0.0) for v in structure.values()))


def _distance_residual(M: np.ndarray, block: np.ndarray, a: int, b: int) -> np.ndarray:
    """The residual of the distance between the markers at columns ``a`` and ``b`` of one trial:
    their residuals' difference projected on the measured line ``M[:, b] - M[:, a]`` (``M``: the
    measured markers, (n, 8); ``block``: residuals (n, 8, draws)) -> (n, draws), m."""
    v = M[:, b:b + 2] - M[:, a:a + 2]
    u = v / np.linalg.norm(v, axis=1)[:, None]
    diff = block[:, b:b + 2] - block[:, a:a + 2]
    return np.einsum("nk,nkd->nd", u, diff)


def _slow_part(d: np.ndarray, rate: float) -> np.ndarray:
    """``d`` (n, draws) less its mean, with every frequency above :data:`SLOW_HZ` removed (FFT)."""
    f = np.fft.rfftfreq(len(d), 1.0 / rate)
    F = np.fft.rfft(d - d.mean(axis=0), axis=0)
    F[f > SLOW_HZ] = 0.0
    return np.fft.irfft(F, n=len(d), axis=0)


def _rigidity(problem: Problem, r: np.ndarray, a: int, b: int) -> np.ndarray:
    """Slow power of the residual of the distance between markers at columns ``a`` and ``b``
    (projection of their residual difference on the measured line), per draw."""
    i, parts = 0, []
    for tr in problem.trials:
        m = len(tr.rows)
        block = r[i:i + 8 * m].reshape(m, 8, -1)
        i += 8 * m
        parts.append(_distance_residual(tr.markers[tr.rows], block, a, b))
    rate = 1.0 / float(np.median(np.diff(problem.trials[0].t)))
    total = np.zeros(r.shape[1])
    count = 0
    for d in parts:
        slow = _slow_part(d, rate)
        total += np.sum(slow * slow, axis=0)
        count += len(d)
    return total / count


def _passes_second(gain: float, threshold: float, gain_alone, first_gain: float, physical: bool,
                   retain: float | None = None, share: float | None = None) -> bool:
    """The second round's tests of a candidate on top of the first cause: physical, its held-out
    ``gain`` beyond its null's ``threshold`` (:data:`SECOND_QUANTILE`), significant alone on the
    base model (``gain_alone`` not None), keeping at least ``retain`` (:data:`SECOND_RETAIN`) of
    that gain, and at least ``share`` (:data:`SECOND_SHARE`) of the first cause's gain alone
    (``first_gain``); None takes the module's value, 0 does not apply the rule."""
    retain = SECOND_RETAIN if retain is None else retain
    share = SECOND_SHARE if share is None else share
    if not physical or gain <= threshold or gain_alone is None:
        return False
    if retain and gain < retain * gain_alone:
        return False
    return not (share and gain < share * first_gain)


def _removes_structure(left_second: float, left_first: float, kept: float | None = None) -> bool:
    """Whether a second cause's extended model leaves at most ``kept`` (:data:`SECOND_STRUCTURE`) of
    the structure the first cause's left (:func:`_left_excess` of each)."""
    kept = SECOND_STRUCTURE if kept is None else kept
    return bool(left_second <= kept * left_first)


def _unseen_second(gain: float, threshold: float, gain_alone, physical: bool) -> bool:
    """Whether a second-round candidate is one for :data:`SECOND_UNSEEN`'s test: physical, its
    held-out ``gain`` beyond its null's ``threshold``, and not significant alone on the base model
    (``gain_alone`` None)."""
    return bool(physical and gain > threshold and gain_alone is None)


#: a keyword's default that means "the module's value" where None already means "not applied"
MODULE_VALUE = object()


def _second_gated(records: list, alone: dict, first_gain: float, retain: float | None = None,
                  share: float | None = None) -> tuple[set, set]:
    """The second round's gain tests on its candidates' ``records``: the causes that pass them
    (:func:`_passes_second`; ``alone``: cause -> its held-out gain on the base model, for those
    significant there; ``first_gain``: the first cause's) and those for :data:`SECOND_UNSEEN`'s test
    (:func:`_unseen_second`).  Both sets still need :func:`_second_kept`'s structure test."""
    passed = {r["cause"] for r in records
              if _passes_second(r["heldout_gain"], r["second_threshold"], alone.get(r["cause"]), first_gain,
                                r["physical"], retain, share)}
    unseen = {r["cause"] for r in records
              if _unseen_second(r["heldout_gain"], r["second_threshold"], alone.get(r["cause"]), r["physical"])}
    return passed, unseen


def _second_kept(records: list, passed: set, unseen: set, first_left: float, structure: float | None = None,
                 unseen_share=MODULE_VALUE) -> set:
    """Of the candidates that passed :func:`_second_gated`, those whose extended model removes the
    structure the first cause left (``first_left``, :func:`_left_excess`): at most ``structure``
    (:data:`SECOND_STRUCTURE`; None: the module's value) of it for ``passed``, at most
    ``unseen_share`` (:data:`SECOND_UNSEEN` unless given; None: the rule not applied) for
    ``unseen``.  Each tested record must have ``structure_left``."""
    share = SECOND_UNSEEN if unseen_share is MODULE_VALUE else unseen_share
    left = {r["cause"]: r.get("structure_left") for r in records}
    kept = {c for c in passed if _removes_structure(left[c], first_left, structure)}
    if share is not None:
        kept |= {c for c in unseen if _removes_structure(left[c], first_left, share)}
    return kept


def _name(gains: dict, explains, leftover: dict) -> str:
    """The cause named among the significant candidates (``gains``: cause -> held-out gain): the
    largest gain among those that explain the residual's structure (``explains``); if none does, the
    one that leaves the least (``leftover``: :func:`_left_excess`), the larger gain breaking ties."""
    if explains:
        return max(explains, key=lambda c: gains[c])
    return min(gains, key=lambda c: (leftover[c], -gains[c]))


def _implausible(shifts: dict, limit: float | None = None) -> dict:
    """The base values shifted beyond ``limit`` (:data:`FAIL_SHIFT`) standard errors."""
    limit = FAIL_SHIFT if limit is None else limit
    return {k: v for k, v in shifts.items() if abs(v) > limit}


def _friction_check(shifts: dict, failed: bool, deficit: float | None = None) -> dict:
    """``friction_check`` of the result: the final model's shift of the hands' friction coefficient
    (SE), the limit ``-deficit`` (:data:`FRICTION_DEFICIT`) and whether it lies below it."""
    deficit = FRICTION_DEFICIT if deficit is None else deficit
    v = shifts.get(FRICTION_KEY)
    return {"shift_se": v, "limit_se": -deficit, "flag": bool(not failed and v is not None and v < -deficit)}


def _unexplained(failed: bool, implausible: dict, friction: dict, structure: dict) -> bool:
    """``unexplained``: the fit failed, or the final model needs base values beyond
    :data:`FAIL_SHIFT`, or less friction than measured (:func:`_friction_check`), or leaves a
    structure flagged and not mended (:func:`_mended`)."""
    return bool(failed or implausible or friction["flag"]
                or any(v["flag"] and not v["mended"] for v in structure.values()))


def _mended(structure: dict, base_structure, named: bool, remain: float | None = None) -> None:
    """Mark each test of ``structure`` (the final model's) ``mended`` if it is flagged but the named
    causes removed more than ``1 - REMAIN_SHARE`` of the base model's excess in it (and record the
    ``remaining_share``): the remainder is then the candidates' law being inexact, not an effect
    outside the vocabulary.  A test is never mended when no cause is named."""
    remain = REMAIN_SHARE if remain is None else remain
    for name, v in structure.items():
        b = (base_structure or {}).get(name, {}).get("excess_rms")
        share = float(v["excess_rms"] / b) if named and b is not None and b > 0 else None
        v["remaining_share"] = share
        v["mended"] = bool(v["flag"] and share is not None and share <= remain)


def _exceed(obs: float, nul: np.ndarray) -> dict:
    q = float(np.quantile(nul, STRUCTURE_QUANTILE))
    med = float(np.median(nul))
    excess = float(np.sqrt(max(obs, 0.0)) - np.sqrt(max(med, 0.0)))
    return {"observed": obs, "null_median": med, "null_quantile": q,
            "p": float((np.sum(nul >= obs) + 1) / (len(nul) + 1)), "excess_rms": excess,
            "flag": bool(obs > q and excess > STRUCTURE_FLOOR)}


def model_variants(max_causes: int = 2) -> list:
    """The model variants (:class:`gymbar.core.options.ModelOptions`) a diagnosis may need: the base
    model and the base model with every set of at most ``max_causes`` candidates."""
    from itertools import combinations

    return [Problem.options_for(key) for n in range(max_causes + 1) for key in combinations(CANDIDATES, n)]


def diagnose(session, quiet: bool = False, max_causes: int = 2, draws: int = NULL_DRAWS, seed: int = 0) -> Diagnosis:
    """Run the whole diagnosis on a :class:`gymbar.session.Session`."""
    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    rng_unseen = np.random.default_rng([seed, 1])     # the null draws of SECOND_UNSEEN's candidates
    rng_trimmed = np.random.default_rng([seed, 2])    # ... and of those significant by the trimmed gain only
    rng_retain = np.random.default_rng([seed, 3])     # ... and of the seconds held back by SECOND_RETAIN alone
    rng_refit = np.random.default_rng([seed, 4])      # ... and of the first cause's model fitted again (REFIT_MARGIN)
    rng_keys = np.random.default_rng([seed, 5])       # ... and of the first cause's model keyed (KEY_FIRST)
    decided_by = {"statistic": FIRST_STATISTIC, "scale": _first_scale(FIRST_STATISTIC)}   # the first round's rule
    model = session.model
    trials = prepare_trials(session)
    noise = estimate_noise(trials)
    rate = noise.rate
    _say(f"diagnose: {len(trials)} trials, {sum(tr.n for tr in trials)} frames; noise {noise.describe()}", quiet)

    # -- the base model -------------------------------------------------------------------------
    base_p = Problem(model, trials, (), noise)
    base_f, failed = fit_base(base_p, quiet)
    base_cv = crossval.cross_validate(base_p, base_f)
    base = Model(base_p, base_f, base_cv)

    # the null's noise: marker noise and its path through the joint angles, around the base fit
    maps = [null.angle_noise_map(tr) for tr in base_p.trials]
    def noise_around(m_problem, m_fit, gen=rng):
        """``draws`` of the session's noise through the model around a fit (the null's residuals)."""
        return null.draw_noise(m_problem, noise, gen, draws, maps,
                               [null.angle_jacobian(m_problem, m_fit.z, k) for k in range(len(trials))])

    e = noise_around(base_p, base_f)

    rounds, models = [[] for _ in range(max_causes)], {(): base}
    nulls, thresholds = {}, {}
    base_structure = None if failed else _structure(base_p, base_f, e, rate)
    causes: tuple = ()
    current = base
    alone: dict = {}        # cause -> its held-out gain on the base model, if significant there by the pooled gain (_alone)
    first_gain = 0.0        # the first cause's held-out gain on the base model
    first_left = 0.0        # ... and the structure its extended model leaves (_left_excess)
    first_refit = None      # the first cause's model fitted again before its second round (_refit_first)
    first_keyed = None      # the first cause's model keyed per trial before its second round (_key_first)
    spec_of: dict = {}      # cause -> the form its model takes from the second round on (a keyed first cause)
    if not failed:
        for round_ in range(max_causes):
            todo = [c for c in CANDIDATES if c not in causes]
            # the first cause's model, fitted once from the base fit, is fitted again from each
            # second-round model's point before its second round is judged (REFIT_MARGIN)
            refitted = round_ != 1
            while True:
                round_res = {}
                rounds[round_] = []
                for cause in todo:
                    key = causes + (cause,)
                    p = Problem(model, trials, tuple(spec_of.get(c, c) for c in key), noise)
                    z0 = _embed(current.problem, current.fit.z, p)
                    cols = _cause_columns(p, cause)
                    new = _new_columns(current.problem, p, cols)
                    J0 = _embed_jacobian(current.problem, current.fit.jacobian, p, new, p.jacobian(z0, columns=new))
                    gains0, trimmed0 = _null_gains(p, J0, cols, _embed_rows(current.problem, e, p))
                    f = fit(p, z0, max_iter=FIT_MAX_ITER, jacobian=J0, refresh=4, tol=FIT_TOL)
                    cv = crossval.cross_validate(p, f)
                    g = crossval.gain(cv, current.cv)
                    q = _threshold(gains0, NULL_QUANTILE, NULL_SCALE)
                    models[key] = Model(p, f, cv)
                    phys = _physical(models[key], cause)
                    round_res[cause] = (g, q, gains0, phys)
                    rec = _candidate_record(cause, models[key], g, q, gains0, noise, phys, ref_cv=current.cv,
                                            trimmed0=trimmed0)
                    rounds[round_].append(rec)
                    if round_ == 0:
                        # the first round's rule (FIRST_STATISTIC)
                        rec["significant"] = _first_gain(rec, decided_by["statistic"], decided_by["scale"]) is not None
                    _say(f"    {' + '.join(key):40s} " + _gain_text(rec, decided_by if round_ == 0 else None)
                         + f" -> {'significant' if (rec['significant'] if round_ == 0 else g > q and phys) else 'not significant'}"
                         + ("" if phys else " (unphysical: a damping that feeds energy in, or takes out none beyond its error)")
                         + _diverged_text(rec["diverged_folds"], current.causes), quiet)
                    if round_ > 0:
                        # the second round's own tests, recorded (alone: the first round's significant gains)
                        q2 = _threshold(gains0, SECOND_QUANTILE, SECOND_SCALE)
                        kept = g / alone[cause] if cause in alone else None
                        rounds[round_][-1].update({
                            "second_threshold": q2, "gain_alone": alone.get(cause), "retained": kept,
                            "share_of_first": g / first_gain if first_gain > 0 else None,
                            "passes_second": _passes_second(g, q2, alone.get(cause), first_gain, phys),
                            "unseen_second": _unseen_second(g, q2, alone.get(cause), phys)})
                    if round_ == 0:
                        # the null and threshold of the statistic that decides (FIRST_STATISTIC)
                        nulls[cause] = trimmed0 if FIRST_STATISTIC == "trimmed" else gains0
                        thresholds[cause] = _threshold(nulls[cause], NULL_QUANTILE, _first_scale(FIRST_STATISTIC))
                if not refitted:
                    refitted = True
                    better, first_refit = _refit_first(current, [models[causes + (c,)] for c in todo], quiet)
                    if better is not None:
                        current = models[causes] = better
                        # its null draws and structure, from a generator of their own
                        refit_draws: list = []
                        first_refit.update(_structure_entry(better, noise_around, rng_refit, rate, refit_draws),
                                           shifts_se=better.problem.shifts_se(better.fit.z))
                        e, first_left = refit_draws[0], first_refit["structure_left"]
                        continue
                break
            unseen: set = set()
            if round_ == 0:
                found = _first_significant(rounds[0], FIRST_STATISTIC, _first_scale(FIRST_STATISTIC))
                significant = {c: round_res[c] for c in found}
                rank = {c: v[0] for c, v in found.items()}      # what the first cause is named by
                alone = _alone(rounds[0], FIRST_STATISTIC, _first_scale(FIRST_STATISTIC))
                _record_trimmed_structure(rounds[0], models, noise_around, rng_trimmed, rate)
            else:
                # a second cause: beyond the null's SECOND_QUANTILE; significant on its own, on the
                # base model (round one: a genuine second effect shows by itself, a candidate that
                # gains only on top of the first is mending the first's law); and keeping at least
                # SECOND_RETAIN of that gain on top of the first (one that gained alone by mimicking
                # the first effect loses most of it)
                # (the tests recorded with each candidate, ``passes_second`` and ``unseen_second``;
                # _second_gated and _second_kept, which replay uses too)
                # ... or, not significant alone, beyond the null and removing structure (SECOND_UNSEEN)
                passed, unseen = _second_gated(rounds[round_], alone, first_gain)
                # ... or, held back by SECOND_RETAIN alone, removing most of the first's structure (SECOND_HELD)
                held_tests = _record_retain_structure(rounds[round_], passed, alone, first_gain, first_left, models,
                                                      causes, noise_around, rng_retain, rate)
                held = _held_seconds(rounds[round_])
                significant = {c: v for c, v in round_res.items() if c in passed}
                rank = {c: v[0] for c, v in round_res.items()}
            if not significant and not unseen and not (round_ > 0 and held):
                break
            # a winner must explain the residual's structure, not just shrink its RMS: of the
            # significant candidates, those whose extended model leaves no structure the null does
            # not explain come first, and the largest held-out gain among them is named; if none
            # does, the one whose extended model leaves the least structure is named (a candidate
            # that gains by bending the model where the data do not bend leaves more of it)
            left = {}
            for cause in [*significant, *sorted(unseen - set(significant))]:
                m = models[causes + (cause,)]
                e_c = noise_around(m.problem, m.fit, rng if cause in significant else rng_unseen)
                left[cause] = (_structure(m.problem, m.fit, e_c, rate), e_c)
            if round_ > 0:
                left.update({c: held_tests[c] for c in sorted(held)})     # tested with their own draws
            explains = [c for c in left if not any(v["flag"] for v in left[c][0].values())]
            leftover = {c: _left_excess(left[c][0]) for c in left}
            for rec in rounds[round_]:
                if rec["cause"] in left:
                    rec["explains_structure"] = rec["cause"] in explains
                    rec["structure"] = left[rec["cause"]][0]
                    rec["structure_left"] = leftover[rec["cause"]]
                    if round_ > 0:
                        rec["structure_kept"] = (leftover[rec["cause"]] / first_left if first_left > 0 else None)
            if round_ > 0:
                # a second cause must also remove structure the first cause left: a genuine second
                # effect leaves its own; a candidate that mends the first's inexact law shrinks the RMS
                # but leaves the structure (SECOND_STRUCTURE; SECOND_UNSEEN for the unseen ones)
                kept = _second_kept(rounds[round_], passed, unseen, first_left) | held
                for rec in rounds[round_]:
                    if rec["cause"] in left:
                        rec["passes_second"] = rec["cause"] in kept
                significant = {c: round_res[c] for c in left if c in kept}
                explains = [c for c in explains if c in significant]
                if not significant:
                    if passed:
                        _say(f"    no second cause: no candidate that passes the gain tests removes "
                             f"{100 * (1 - SECOND_STRUCTURE):.0f} % of the structure the first cause left", quiet)
                    if unseen and SECOND_UNSEEN is not None:
                        _say(f"    no second cause among those not significant alone: none removes "
                             f"{100 * (1 - SECOND_UNSEEN):.0f} % of the structure the first cause left", quiet)
                    break
            best = _name({c: rank[c] for c in significant}, explains, leftover)
            if round_ == 0:
                first_gain, first_left = significant[best][0], leftover[best]
            _say(f"    named {best}" + (" (its extended model explains the residual's structure)" if explains else
                                       " (no significant candidate explains the residual's structure; "
                                       "its extended model leaves the least)"), quiet)
            causes = causes + (best,)
            current = models[causes]
            # the null of the next round lives around the extended fit
            e = left[best][1]
            if round_ == 0 and max_causes > 1 and KEY_FIRST and CANDIDATES[best].basis and not current.problem.keyed:
                keyed, draws_k, first_keyed = _key_first(current, trials, best, e, noise_around, rng_keys, rate, quiet)
                if keyed is not None:
                    spec_of[best] = keyed.problem.cand[0]
                    current = models[causes] = keyed
                    e, first_left = draws_k, first_keyed["structure_left"]

    # -- a fit that needs another body is no fit of this subject ------------------------------------
    shifts = {k: v["shift_se"] for k, v in _parameters(current).items()}
    implausible = _implausible(shifts)
    if implausible and not failed and not causes:
        # "nothing missing" would rest on a fit of some other body
        _say(f"  the fit needs base values far from their reported ones ({_shifts_text(implausible)}): "
             "the fit failed", quiet)
        failed = True

    # -- is anything left? -------------------------------------------------------------------------
    final = current
    e_final = noise_around(final.problem, final.fit)
    structure = _structure(final.problem, final.fit, e_final, rate)
    # structure the named causes mostly removed is their law's inexactness, not another effect
    _mended(structure, base_structure, bool(causes))
    # a named cause whose extended model still needs another body: named, but not adequate; and a
    # grip that loses less energy than its measured friction allows (nothing in the vocabulary does)
    friction = _friction_check(shifts, failed)
    unexplained = _unexplained(failed, implausible, friction, structure)
    sd = noise.white_sd
    result = {
        "causes": list(causes),
        "baseline": {"rms_m": base_f.rms * sd, "parameters": _parameters(base),
                     "heldout_rms_by_trial_m": {k: v * sd for k, v in base_cv.heldout_rms_by_trial().items()}},
        "extended": {"rms_m": final.fit.rms * sd},
        "heldout_gain": crossval.gain(final.cv, base_cv) if causes else 0.0,
        "candidates": rounds[0],
        "first_round": decided_by,
        "second_round": ({"given": list(causes[:1]), "candidates": rounds[1], "first_refit": first_refit,
                          "first_keyed": first_keyed}
                         if len(rounds) > 1 and rounds[1] else None),
        "unexplained": unexplained,
        "fit_failed": bool(failed),
        "structure": structure,
        "base_structure": base_structure,
        "friction_check": friction,
        "parameters": _parameters(final),
        "skin_markers_m": {name: float(v) for (name, *_), v in zip(SKIN, final.problem.skin_values(final.fit.z))},
        "noise": noise.to_json(),
        "noise_m": noise.sd,
        "extension_parameters": _cause_values(final),
        "extension_standard_errors": _cause_errors(final),
        "residual_rms_over_noise": final.fit.rms,
        "warnings": _warnings(causes, unexplained, failed, structure, implausible, friction)
        + _undecided_warnings(rounds, causes, max_causes),
    }
    seconds = time.perf_counter() - t_start
    result["seconds"] = seconds
    return Diagnosis(result, trials, noise, base, models, final, seconds, nulls, thresholds)


def replay(result: dict, null_scale: float | None = None, second_retain: float | None = None,
           second_share: float | None = None, friction_deficit: float | None = None,
           fail_shift: float | None = None, remain_share: float | None = None,
           second_structure: float | None = None, second_unseen=MODULE_VALUE,
           first_statistic: str | None = None, second_held=MODULE_VALUE,
           pooled_scale: float | None = None) -> dict | None:
    """What the decision rules give on a diagnosis ``result`` (``RESULT.json``'s content, or a sweep
    record, which has the same keys) with other thresholds, without fitting anything again: the
    thresholds' sensitivity, read off recorded cases.  Each keyword that is None takes the module's
    value (:data:`NULL_SCALE`, :data:`SECOND_RETAIN`, :data:`SECOND_SHARE`,
    :data:`FRICTION_DEFICIT`, :data:`FAIL_SHIFT`, :data:`REMAIN_SHARE`, :data:`SECOND_STRUCTURE`);
    ``second_unseen`` is :data:`SECOND_UNSEEN` unless given (its default, :data:`MODULE_VALUE`;
    None there means the rule not applied).  ``first_statistic``: the first round's statistic
    (:func:`first_round`; :data:`FIRST_STATISTIC` unless given), ``null_scale`` that statistic's
    scale (:func:`_first_scale` unless given); the second round's ``gain_alone`` (:func:`_alone`)
    and the first cause's gain stay the pooled gains.  ``pooled_scale``: the pooled gain's scale
    wherever it judges (:data:`NULL_SCALE` unless given), the first round's too when that is judged
    by the pooled gain and ``null_scale`` is not given: to replay a record under the null scale of
    the rules that made it (its ``first_round.scale``, recorded since that key was).
    ``second_held``: :data:`SECOND_HELD` unless given (None: not applied): the second-round
    candidates held back by :data:`SECOND_RETAIN` alone whose recorded
    ``below_retain.structure_kept`` is at most this are admitted, tested by that entry's structure
    (the set recorded under the module's thresholds; records made before 2026-12-21 have none).

    Returns ``{"causes", "unexplained", "fit_failed"}``, or None when the outcome would need a fit
    or a structure test the diagnosis never ran (another first cause, whose second round was not
    run; a candidate significant now that was not then).  The structure of the final model is that
    recorded with its candidate (its own null draws, not the final ones: a test at the edge of its
    threshold can come out otherwise in a full run).  Where the first cause's model was fitted again
    before its second round (``second_round.first_refit``, :data:`REFIT_MARGIN`), the second round's
    structure tests and a first-only verdict's final tests are that fit's; where it was keyed per
    trial and the keys were kept (``second_round.first_keyed``, :data:`KEY_FIRST`) and not fitted
    again after, the keyed model's."""
    import copy

    statistic = FIRST_STATISTIC if first_statistic is None else first_statistic
    scale = _given_scale(statistic, null_scale, pooled_scale)
    if result.get("fit_failed") and not result.get("causes") and not result.get("base_structure"):
        return {"causes": [], "unexplained": True, "fit_failed": True}      # the base fit failed
    found = _first_significant(result["candidates"], statistic, scale, pooled_scale)
    if found is None:
        return None
    causes, final = [], None
    if found:
        if any("structure" not in src for _, src, _ in found.values()):
            return None
        first = _name({c: g for c, (g, _, _) in found.items()},
                      [c for c, (_, src, _) in found.items() if src["explains_structure"]],
                      {c: src["structure_left"] for c, (_, src, _) in found.items()})
        if result["causes"][:1] != [first]:
            return None
        _, src, rec = found[first]
        causes = [first]
        final = {"structure": src["structure"], "shifts_se": rec.get("shifts_se")}
        second_round = result.get("second_round") or {}
        keyed = second_round.get("first_keyed") or {}
        if keyed.get("keyed"):
            # the first cause's model keyed per trial before its second round (KEY_FIRST): its tests
            src = final = keyed
        refit = second_round.get("first_refit") or {}
        if refit.get("refitted"):
            # the first cause's model fitted again before its second round (REFIT_MARGIN, after the
            # keys: of the keyed model if they were kept): its tests
            src = final = refit
        alone = _alone(result["candidates"], statistic, scale, pooled_scale)
        seconds = second_round.get("candidates") or []
        passed, unseen = _second_gated(seconds, alone, rec["heldout_gain"], second_retain, second_share)
        if (SECOND_UNSEEN if second_unseen is MODULE_VALUE else second_unseen) is None:
            unseen = set()
        if any("structure" not in r for r in seconds if r["cause"] in passed | unseen):
            return None
        kept = _second_kept(seconds, passed, unseen, src["structure_left"], second_structure, second_unseen)
        # each admitted second's structure test: its own, or for one held back by SECOND_RETAIN alone
        # and admitted by SECOND_HELD, the test recorded for it (below_retain)
        tested = {r["cause"]: r for r in seconds if r["cause"] in kept}
        held = _held_seconds(seconds, second_held) - set(tested)
        tested.update({r["cause"]: {**r["below_retain"], "heldout_gain": r["heldout_gain"],
                                    "shifts_se": r.get("shifts_se")}
                       for r in seconds if r["cause"] in held})
        if tested:
            second = _name({c: t["heldout_gain"] for c, t in tested.items()},
                           [c for c, t in tested.items() if t["explains_structure"]],
                           {c: t["structure_left"] for c, t in tested.items()})
            causes.append(second)
            final = tested[second]
    if causes == list(result["causes"]):
        structure = copy.deepcopy(result["structure"])
        shifts = {k: v["shift_se"] for k, v in result["parameters"].items()}
    elif not causes:
        # the final model is the base model: its tests are the base model's (the same null draws)
        base_parameters = (result.get("baseline") or {}).get("parameters") or result.get("baseline_parameters")
        if not result.get("base_structure") or not base_parameters:
            return None
        structure = copy.deepcopy(result["base_structure"])
        shifts = {k: v["shift_se"] for k, v in base_parameters.items()}
    else:
        structure = copy.deepcopy(final["structure"])
        if final.get("shifts_se") is None:
            return None
        shifts = final["shifts_se"]
    implausible = _implausible(shifts, fail_shift)
    failed = bool(implausible and not causes)
    _mended(structure, result.get("base_structure"), bool(causes), remain_share)
    friction = _friction_check(shifts, failed, friction_deficit)
    return {"causes": causes, "unexplained": _unexplained(failed, implausible, friction, structure),
            "fit_failed": failed}


#: the first round's statistics :func:`first_round` can replay
FIRST_ROUND_STATISTICS = ("pooled", "trimmed", "rescued")


def _first_scale(statistic: str) -> float:
    """The module's scale of the first round's ``statistic``: :data:`NULL_SCALE` for the pooled gain,
    :data:`TRIMMED_SCALE` for the trimmed one (``"rescued"``: its trimmed gains)."""
    return NULL_SCALE if statistic == "pooled" else TRIMMED_SCALE


def _given_scale(statistic: str, scale: float | None, pooled_scale: float | None) -> float:
    """The first round's scale for ``statistic``: ``scale`` if given, else ``pooled_scale`` for the
    pooled gain if given, else the module's (:func:`_first_scale`)."""
    if scale is not None:
        return scale
    if statistic == "pooled" and pooled_scale is not None:
        return pooled_scale
    return _first_scale(statistic)


def _deciding(r: dict, statistic: str, scale: float, pooled_scale: float | None = None) -> tuple:
    """``(entry, scale)``: what judges a first-round candidate's record ``r`` under ``statistic`` at
    ``scale`` (:func:`first_round` says what each means): its ``trimmed`` entry for the trimmed
    statistic, and for the rescued one when a fold diverged, else the record itself (the pooled
    gain; for the rescued statistic at ``pooled_scale``, :data:`NULL_SCALE` unless given).  Raises
    KeyError when the statistic needs the ``trimmed`` entry and the record lacks it."""
    if statistic == "trimmed" or (statistic == "rescued" and bool(r.get("diverged_folds"))):
        return r["trimmed"], scale
    if statistic == "rescued":
        return r, (NULL_SCALE if pooled_scale is None else pooled_scale)
    return r, scale


def _first_gain(r: dict, statistic: str, scale: float, pooled_scale: float | None = None):
    """The gain a first-round candidate's record ``r`` is ranked by if it is significant by
    ``statistic`` at ``scale`` (:func:`_deciding`: physical, and beyond that entry's threshold), else
    None; raises KeyError when the statistic needs the ``trimmed`` entry and the record lacks it."""
    src, s = _deciding(r, statistic, scale, pooled_scale)
    return src["heldout_gain"] if r["physical"] and src["heldout_gain"] > _recorded_threshold(src, s) else None


def _alone(records: list, statistic: str, scale: float, pooled_scale: float | None = None) -> dict:
    """``{cause: pooled held-out gain}`` of the first-round candidates (records) that are
    significant *alone* as the second round means it: by the pooled gain, at ``scale`` if the first
    round's ``statistic`` is the pooled gain, else at ``pooled_scale`` (:data:`NULL_SCALE` unless
    given).  The second round's tests (:data:`SECOND_RETAIN`, :data:`SECOND_UNSEEN`) were chosen on
    pooled gains; whichever statistic names the first cause, they keep them."""
    s = scale if statistic == "pooled" else (NULL_SCALE if pooled_scale is None else pooled_scale)
    return {r["cause"]: r["heldout_gain"] for r in records if _first_gain(r, "pooled", s) is not None}


def deciding_gain(candidate: dict, result: dict) -> tuple:
    """``(gain, threshold)`` of a first-round ``candidate`` record of ``result`` by the statistic that
    decided it (``result["first_round"]``; a result from before that key was recorded was judged by
    the pooled gain at :data:`NULL_SCALE`): the trimmed or the pooled held-out gain, and the
    threshold it had to exceed."""
    fr = result.get("first_round") or {"statistic": "pooled", "scale": NULL_SCALE}
    src, scale = _deciding(candidate, fr["statistic"], fr["scale"])
    return src["heldout_gain"], _recorded_threshold(src, scale)


def _first_significant(records: list, statistic: str, scale: float, pooled_scale: float | None = None) -> dict | None:
    """The first-round candidates (their records) significant by ``statistic`` at ``scale``
    (:func:`first_round` says what each means): ``{cause: (gain it is ranked by, where its structure
    test is recorded, record)}``; None when a record lacks the ``trimmed`` entry the statistic needs.
    The structure test is the rules' own (the record itself) if the candidate was significant in the
    run, else the one recorded for the trimmed gain (``record["trimmed"]``, which may lack it)."""
    if statistic not in FIRST_ROUND_STATISTICS:
        raise ValueError(f"statistic: expected one of {', '.join(FIRST_ROUND_STATISTICS)}, got {statistic!r}")
    out = {}
    for r in records:
        try:
            gain = _first_gain(r, statistic, scale, pooled_scale)
        except KeyError:
            return None
        if gain is not None:
            out[r["cause"]] = (gain, r if r.get("significant") else r.get("trimmed", {}), r)
    return out


def first_round(result: dict, statistic: str = "pooled", scale: float | None = None,
                pooled_scale: float | None = None) -> tuple | None:
    """The first cause a diagnosis ``result`` (or sweep record) names with the first round judged by
    another held-out statistic, from the recorded numbers: ``(cause or None, significant)``, where
    ``significant`` maps each significant candidate to ``(gain, explains_structure, structure_left)``
    and the cause is named among them as the diagnosis names it (:func:`_name`).  None when a
    significant candidate's structure was not recorded.

    ``statistic``: ``"pooled"``, the gain the rules use (:func:`gymbar.analysis.crossval.gain`);
    ``"trimmed"``, the gain with each candidate's worst fold left out
    (:func:`gymbar.analysis.crossval.trimmed_gain`), against its own null; ``"rescued"``, the pooled
    gain, except that a candidate with a diverged fold (``diverged_folds``) is judged, and ranked,
    by its trimmed gain (a fold that diverged is no evidence against it).  ``scale`` multiplies the
    null's distance to its :data:`NULL_QUANTILE` quantile for the statistic judged (unless given,
    :data:`NULL_SCALE` for the pooled gain, :data:`TRIMMED_SCALE` for the trimmed; with
    ``"rescued"``, for the trimmed gains only: the pooled keep ``pooled_scale``).  ``pooled_scale``
    is the pooled gain's scale (:data:`NULL_SCALE` unless given; it is also the pooled statistic's
    when ``scale`` is not given): the scale of the rules a record was made by, to read it under them.
    Records keep the trimmed statistic's structure from a scale of :data:`TRIMMED_RECORD_SCALE` up.
    For choosing a rule on calibration records: the diagnosis itself uses :data:`FIRST_STATISTIC`."""
    found = _first_significant(result["candidates"], statistic, _given_scale(statistic, scale, pooled_scale),
                               pooled_scale)
    if found is None or any("structure_left" not in src for _, src, _ in found.values()):
        return None
    sig = {c: (gain, src["explains_structure"], src["structure_left"]) for c, (gain, src, _) in found.items()}
    if not sig:
        return None, sig
    return _name({c: v[0] for c, v in sig.items()}, [c for c, v in sig.items() if v[1]],
                 {c: v[2] for c, v in sig.items()}), sig


def diagnose_folder(folder) -> dict:
    """``RESULT.json``'s content for the session in ``folder`` (stamped ``written_by: gymbar
    diagnose``): the worker function of ``gymbar diagnose S1 S2 ... --out-dir DIR``
    (:func:`gymbar.batch.run_many`), quiet, with the default seed, so a session gives the same
    result on a cluster as alone."""
    from gymbar.files import STAMP_KEY
    from gymbar.session import read_session

    d = diagnose(read_session(folder), quiet=True)
    return {STAMP_KEY: "gymbar diagnose", **d.result}


def _physical(m: Model, cause: str) -> bool:
    """Whether a damping candidate (:attr:`gymbar.analysis.fitting.CandidateSpec.dissipative`) takes
    energy out of the swing: the work its fitted force does along the fitted motion
    (:func:`gymbar.analysis.fitting.damping_work`), along each of the bar's axes, is on neither axis
    negative by more than two of its standard errors (from the fit's covariance of the candidate's
    parameters), and on one positive by more than two.  A bar that feeds energy into the swing is no
    bar damping, however much it gains; nor is a gain whose damping is indistinguishable from zero.
    For a law of one term per axis this is the test of each coefficient's sign; for the mixed law
    it allows a viscous term below zero that the quadratic one outweighs at the speeds reached."""
    spec = next(c for c in m.problem.cand if c.cause == cause)
    if not spec.dissipative:
        return True
    cols = _cause_columns(m.problem, cause)
    b = m.problem.n_nuis + m.problem.n_skin
    scale = m.problem._cause_scale[cols - b]
    W = damping_work(m.problem, m.fit.z, cause) * scale            # J per unit of scaled z
    work = W @ m.fit.z[cols]
    se = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", W, _cause_cov_scaled(m)[np.ix_(cols - b, cols - b)], W), 0.0))
    return bool(np.all(work >= -2.0 * se) and np.any(work > 2.0 * se))


def _gain_text(rec: dict, decided_by: dict | None) -> str:
    """A candidate's gain and threshold as the log and :func:`report` print them: the pooled gain
    against its threshold (``null_quantile``); when ``decided_by`` (a result's ``first_round``
    entry: statistic and scale; None for a second-round candidate) is the trimmed statistic, the
    pooled gain, then the trimmed gain against its own threshold (:func:`deciding_gain`)."""
    text = f"held-out gain {100 * rec['heldout_gain']:+6.2f} %  "
    if decided_by is not None and decided_by["statistic"] == "trimmed":
        return (text + f"without its worst trial {100 * rec['trimmed']['heldout_gain']:+6.2f} %  "
                f"threshold {100 * deciding_gain(rec, {'first_round': decided_by})[1]:+6.2f} %")
    return text + f"null {100 * rec['null_quantile']:+6.2f} %"


def _diverged_text(diverged: dict, reference: tuple) -> str:
    """What a message says of a candidate's diverged folds (:func:`gymbar.analysis.crossval.diverged_folds`):
    the trials, not their ratios (a diverged prediction's error is as sensitive as the trial is: it
    moves by factors with the rounding)."""
    if not diverged:
        return ""
    ref = "the base model" if not reference else " + ".join(reference)
    return (f" (held-out prediction diverged on {', '.join(diverged)}: squared error over "
            f"{crossval.DIVERGED:g}x {ref}'s; the gain is dominated by {'that trial' if len(diverged) == 1 else 'those trials'})")


def _trimmed_significant(rec: dict, scale: float) -> bool:
    """Whether a first-round candidate's record is significant by its trimmed gain at ``scale``
    (:func:`_first_gain`: physical, and beyond the threshold of the trimmed gain's own null); False
    for a record without the ``trimmed`` entry."""
    return "trimmed" in rec and _first_gain(rec, "trimmed", scale) is not None


#: the first round records the structure of the candidates beyond this scale of their trimmed gain's
#: null (:func:`_record_trimmed_structure`): any rule of a scale from this up can be replayed
TRIMMED_RECORD_SCALE = 1.0


def _record_trimmed_structure(records: list, models: dict, noise_around, gen, rate: float) -> None:
    """Test and record the structure of the first-round candidates that are significant by their
    trimmed gain (:func:`_trimmed_significant` at :data:`TRIMMED_RECORD_SCALE`) but not by the
    pooled one, whose structure the rules never test: ``trimmed.structure``,
    ``trimmed.structure_left``, ``trimmed.explains_structure``, from null draws of ``gen``, a
    generator of their own (every other test draws what it drew before).  Recorded for choosing a
    rule on calibration; no rule reads them."""
    for rec in records:
        if rec["significant"] or not _trimmed_significant(rec, TRIMMED_RECORD_SCALE):
            continue
        rec["trimmed"].update(_structure_entry(models[(rec["cause"],)], noise_around, gen, rate))


def _structure_entry(m: Model, noise_around, gen, rate: float, draws: list | None = None) -> dict:
    """The structure test of a candidate's extended model ``m`` that the rules do not run, with null
    draws of ``gen``: ``structure``, ``structure_left`` (:func:`_left_excess`) and
    ``explains_structure`` (no test flagged), as the tested candidates record them.  The null draws
    are appended to ``draws`` if given."""
    e_c = noise_around(m.problem, m.fit, gen)
    if draws is not None:
        draws.append(e_c)
    st = _structure(m.problem, m.fit, e_c, rate)
    return {"structure": st, "structure_left": _left_excess(st),
            "explains_structure": not any(v["flag"] for v in st.values())}


def _record_retain_structure(records: list, passed: set, alone: dict, first_gain: float, first_left: float,
                             models: dict, causes: tuple, noise_around, gen, rate: float) -> dict:
    """Test and record the structure of the second-round candidates that pass every gain test but
    :data:`SECOND_RETAIN`'s (:func:`_passes_second` with the retain rule not applied):
    ``below_retain`` holds :func:`_structure_entry`'s test and ``structure_kept`` (its
    ``structure_left`` over ``first_left``, the structure the first cause's extended model left;
    None if it left none), from null draws of ``gen``, a generator of their own (every other test
    draws what it drew before).  :data:`SECOND_HELD` reads them (:func:`_held_seconds`).  Returns
    cause -> (its structure test, its null draws) for each candidate tested."""
    tested = {}
    for rec in records:
        c = rec["cause"]
        if c in passed or not _passes_second(rec["heldout_gain"], rec["second_threshold"], alone.get(c),
                                             first_gain, rec["physical"], retain=0):
            continue
        draws: list = []
        entry = _structure_entry(models[causes + (c,)], noise_around, gen, rate, draws)
        entry["structure_kept"] = entry["structure_left"] / first_left if first_left > 0 else None
        rec["below_retain"] = entry
        tested[c] = (entry["structure"], draws[0])
    return tested


def _held_seconds(records: list, share=MODULE_VALUE) -> set:
    """The second-round candidates held back by :data:`SECOND_RETAIN` alone that are named all the
    same: those whose recorded ``below_retain.structure_kept`` is at most ``share``
    (:data:`SECOND_HELD` unless given; None: none is)."""
    share = SECOND_HELD if share is MODULE_VALUE else share
    if share is None:
        return set()
    return {r["cause"] for r in records
            if (r.get("below_retain") or {}).get("structure_kept") is not None
            and r["below_retain"]["structure_kept"] <= share}


def _candidate_record(cause, m: Model, g, q, gains0, noise, physical: bool, *, ref_cv, trimmed0=None) -> dict:
    """A candidate's entry in ``candidates`` (or ``second_round.candidates``) of the result; ``ref_cv``
    the cross-validation of the model it extends (its ``diverged_folds`` are judged against it);
    ``trimmed0``: the null's trimmed gains (``trimmed``: recorded, no rule uses it yet)."""
    rec = {"cause": cause, "rms_m": m.fit.rms * noise.white_sd, "score": 100.0 * g,
            "heldout_gain": g, "heldout_rms_m": m.cv.heldout_rms * noise.white_sd,
            "heldout_rms_by_trial_m": {k: v * noise.white_sd for k, v in m.cv.heldout_rms_by_trial().items()},
            "diverged_folds": crossval.diverged_folds(m.cv, ref_cv),
            "null_quantile": q, "null_median": float(np.median(gains0)), "significant": bool(g > q and physical),
            "physical": bool(physical),
            "null_quantiles": {str(p): float(np.quantile(gains0, p)) for p in (0.9, 0.95, 0.99, 0.995, 0.999)},
            "null_sd": float(np.std(gains0)),
            "parameters": _cause_values(m),
            "shifts_se": m.problem.shifts_se(m.fit.z),
            "converged": bool(m.fit.converged), "iterations": int(m.fit.iterations),
            "last_decrease": m.fit.last_decrease}
    if trimmed0 is not None:
        rec["trimmed"] = {"heldout_gain": crossval.trimmed_gain(m.cv, ref_cv),
                          "null_median": float(np.median(trimmed0)),
                          "null_quantiles": {str(p): float(np.quantile(trimmed0, p))
                                             for p in (0.9, 0.95, 0.99, 0.995, 0.999)}}
    return rec


def _cause_values(m: Model) -> dict:
    """The extended model's fitted cause parameters (physical units, :data:`CANDIDATE_UNITS`), by
    name; with the spine, also ``spine_offset``: the joint's offset itself (m, negative behind the
    shoulder-hip line), which the fit reaches from its start as ``spine_offset_bounded`` (held
    within :data:`gymbar.analysis.fitting.SPINE_OFFSET_BOUND`, the spine candidate's) or as
    ``spine_offset_change`` (unbounded, :data:`gymbar.analysis.fitting.FIXED_SPLIT_SPINE`), and, if the
    candidate fits the torso's split, ``spine_length_fraction`` and ``spine_mass_fraction``: the
    upper part's shares of the torso's length and mass (:func:`gymbar.analysis.fitting.spine_shape`),
    reached as ``spine_split_change`` and ``spine_mass_change``."""
    p = m.problem
    out = {}
    for c, v in p.per_cause(p.split(m.fit.z)[2]):
        out.update({n: float(x) for n, x in zip(c.names, v)})
        if c.cause == "two_segment_torso":
            shape = spine_shape(v, c)
            out["spine_offset"] = shape["offset"]
            if "spine_split_change" in c.names:
                out["spine_length_fraction"] = shape["length_fraction"]
                out["spine_mass_fraction"] = p.torso_mass_fraction + shape["mass_change"]
    return out


def _cause_se_scaled(m: Model) -> np.ndarray:
    """Standard errors of every cause parameter of ``m``, in the fit's scaled units (the causes' block
    of ``z``): the fit's Gauss-Newton covariance (its Jacobian, prior rows included, residuals in
    units of the noise's white level).  For a low-pass filtered session the samples are correlated
    and these are too small by about the square root of the samples per filter period."""
    return np.sqrt(np.maximum(np.diag(_cause_cov_scaled(m)), 0.0))


def _cause_cov_scaled(m: Model) -> np.ndarray:
    """The covariance of the causes' block of ``z`` (scaled units) that :func:`_cause_se_scaled`
    takes the diagonal of."""
    p = m.problem
    J = m.fit.jacobian
    b = p.n_nuis + p.n_skin
    return np.linalg.pinv(J.T @ J)[b:p.n_shared, b:p.n_shared]


def _cause_errors(m: Model) -> dict:
    """Standard errors (physical units) of :func:`_cause_values`, by the same names
    (:func:`_cause_se_scaled`)."""
    p = m.problem
    if not p.n_cause:
        return {}
    se = _cause_se_scaled(m) * p._cause_scale
    out = {}
    for c, s in p.per_cause(se):
        out.update({n: float(x) for n, x in zip(c.names, s)})
        if c.cause == "two_segment_torso":
            if "spine_offset_bounded" in out:
                # the bounded offset's slope at the fit: sech^2 of the parameter over the bound
                x = _cause_values(m)["spine_offset_bounded"]
                out["spine_offset"] = out["spine_offset_bounded"] / np.cosh(x / SPINE_OFFSET_BOUND) ** 2
            else:
                out["spine_offset"] = out["spine_offset_change"]
            if "spine_split_change" in out:
                out["spine_length_fraction"] = out["spine_split_change"]
                out["spine_mass_fraction"] = out["spine_mass_change"]
    return out


#: the unit of every name :func:`_cause_values` reports
CANDIDATE_UNITS = {**{n: u for c in CANDIDATES.values() for n, u in zip(c.names, c.units)}, "spine_offset": "m",
                   "spine_length_fraction": "-", "spine_mass_fraction": "-"}


def _parameters(m: Model) -> dict:
    """Every base value the fit moved: reported, fitted, shift in standard errors."""
    p = m.problem
    fitted = p.nuisance_values(m.fit.z)
    shifts = p.shifts_se(m.fit.z)
    return {key: {"reported": p.reported[name], "fitted": fitted[name], "shift_se": shifts[key],
                  "standard_error": p.se[name]} for key, name in NUISANCE}


def _se_text(shift: float) -> str:
    """A base value's shift in standard errors, as the report prints it: to the whole standard error.
    The fit knows it to its posterior standard error (a fifth of a standard error or more), and
    two CPUs agree on it to about 1/200 of one: a tenth would flip one printed shift in a few dozen."""
    return f"{whole(shift)} SE"


def _shifts_text(shifts: dict) -> str:
    return ", ".join(f"{k} {_se_text(v)}" for k, v in sorted(shifts.items(), key=lambda kv: -abs(kv[1])))


def _warnings(causes, unexplained, failed, structure, implausible=None, friction=None) -> list:
    w = []
    if friction and friction["flag"]:
        w.append(f"the hands lose less energy on the bar than their measured friction allows: the fit needs the "
                 f"friction coefficient {_se_text(friction['shift_se'])} from its reported value (more than "
                 f"{-friction['limit_se']:g} SE below it), which no candidate explains (a grip that slips?)"
                 + (f"; the extended model ({' + '.join(causes)}) is not adequate" if causes else ""))
    if implausible and causes:
        w.append(f"the extended model ({' + '.join(causes)}) reaches the data only with base values far beyond "
                 f"their stated uncertainty ({_shifts_text(implausible)}; more than {FAIL_SHIFT:g} SE): it is "
                 "not adequate")
    elif failed and implausible:
        w.append(f"the fit reaches the data only with base values far beyond their stated uncertainty "
                 f"({_shifts_text(implausible)}; more than {FAIL_SHIFT:g} SE): it has fitted some other body. "
                 "No cause is named; check the session (marker labels, units, the reported values)")
    elif failed:
        w.append("the base model could not be fitted to these data (its residual stays far above the noise): "
                 "no cause is named; check the session (units, marker labels, a swing the model can make)")
    if unexplained and causes and not failed and any(v.get("flag") and not v.get("mended") for v in structure.values()):
        w.append(f"the extended model ({' + '.join(causes)}) is still not adequate: structure remains in its "
                 f"residual that the noise does not explain")
    where = {"legs": "the legs are not rigid: the hip-ankle distance varies beyond the noise",
             "torso": "the torso is not rigid: the shoulder-hip distance varies beyond the noise",
             "arms": "the bar-shoulder distance varies beyond what the shoulder spring allows",
             "slow": "slow, structured misfit remains beyond what the noise explains"}
    for name, text in where.items():
        v = structure.get(name, {})
        if v.get("flag") and v.get("mended"):
            w.append(f"{text} (slow residual {v['excess_rms']:.2f} noise units above the null's median), but the "
                     f"named cause removed {100 * (1 - v['remaining_share']):.0f} % of the base model's excess there: "
                     "its law is not exact")
        elif v.get("flag"):
            w.append(f"{text} (slow residual {v['excess_rms']:.2f} noise units above the null's median)")
    return w


def _undecided_warnings(rounds: list, causes: tuple, max_causes: int) -> list:
    """The candidates of the round that ended the search (the round after the last cause named, if
    there was one) whose held-out prediction diverged on some trial (``diverged_folds``): their
    held-out gain is that failed fold's, not evidence against them, and the warning says so.  (The
    rules judge them by that gain all the same; this only says what the verdict rests on.)"""
    k = len(causes)
    if k >= max_causes or k >= len(rounds):
        return []
    on = f"on top of {' + '.join(causes)}" if causes else "on the base model"
    return [f"{rec['cause']} was not judged {on}: its held-out prediction diverged on "
            f"{', '.join(rec['diverged_folds'])} (a fit that failed there, not evidence against it), so "
            f"{'a further' if causes else 'a'} cause may be missing"
            for rec in rounds[k] if rec.get("diverged_folds")]


def report(d: Diagnosis, timing: bool = False) -> str:
    """A short report of a diagnosis: every line true of the numbers in ``d.result``."""
    r = d.result
    sd = d.noise.white_sd
    fr = r.get("first_round") or {"statistic": "pooled", "scale": NULL_SCALE}
    trimmed = fr["statistic"] == "trimmed"
    lines = [f"trials: {len(d.trials)}; noise estimated from the data: {d.noise.describe()}",
             f"base model RMS: {1e3 * r['baseline']['rms_m']:.2f} mm ({r['baseline']['rms_m'] / sd:.2f} x the noise's white level)",
             "candidates (fitted on all trials; held-out gain over the base model"
             + (", then without the trial the candidate predicts worst, which decides," if trimmed else ",")
             + " and the threshold of what the candidate gains by chance: the null's median + "
             f"{fr['scale']:g} x its distance to the null's {100 * NULL_QUANTILE:.0f} % quantile):"]
    for c in r["candidates"]:
        lines.append(f"  {c['cause']:20s} RMS {1e3 * c['rms_m']:6.2f} mm  {_gain_text(c, fr)}  "
                     f"{'significant' if c['significant'] else '-'}"
                     + {True: ", explains the structure", False: ", leaves structure"}.get(c.get("explains_structure"), "")
                     + _diverged_text(c.get("diverged_folds") or {}, ()))
    if r["fit_failed"]:
        lines.append("verdict: the fit failed (see the warning); no cause is named")
    elif r["causes"]:
        lines.append(f"verdict: missing effect(s): {', '.join(r['causes'])}")
        lines.append(f"extended model RMS: {1e3 * r['extended']['rms_m']:.2f} mm; held-out gain {100 * r['heldout_gain']:.1f} %")
        errors = r.get("extension_standard_errors") or {}
        for k, v in r["extension_parameters"].items():
            unit = CANDIDATE_UNITS.get(k, "")
            unit = "" if unit in ("", "-") else unit
            text = pm1(v, errors[k], unit) if k in errors else f"{sig(v, 2)} {unit}".rstrip()
            lines.append(f"  {k} = {text}")
    else:
        lines.append("verdict: nothing the candidates describe is missing: no candidate's held-out gain exceeds "
                     "what it gains by chance")
    lines.append(f"unexplained: {'yes' if r['unexplained'] else 'no'}")
    for w in r["warnings"]:
        lines.append(f"  warning: {w}")
    moved = [f"{k} {_se_text(v['shift_se'])}" for k, v in r["parameters"].items() if abs(v["shift_se"]) >= 2.0]
    if moved:
        lines.append("base values moved by 2 SE or more: " + ", ".join(moved))
    lines.append(f"remaining RMS / noise: {r['residual_rms_over_noise']:.2f}" + (f"; time {d.seconds:.1f} s" if timing else ""))
    return "\n".join(lines)


