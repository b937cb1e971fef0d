"""Source of book/07_diagnosis.ipynb (run: python tools/chapters/ch07.py, then make notebooks; see source.py)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from source import code, md, write  # noqa: E402

md(r'''
# What the simulation gets wrong, and why

```{admonition} What you will learn
:class: tip
- how to fit the base model to every trial of a measured session **with a real lab's errors**: the
  reported body values off by their uncertainty, skin markers that sit off the joint centres and
  slide, noise of unknown level that may have been low-pass filtered;
- how to tell, from the data alone, whether the simulation lacks something: candidate extensions
  judged on trials they were **not** fitted to, against what each candidate gains **by chance**
  with this session's own trials, rate, noise and filter (the *null*);
- when the honest answer is "none of the candidates" (*unexplained*), and when it is "the fit
  failed", which is never "nothing is missing";
- how often the rule is right on a blind sweep of sessions made by an **independent** simulator,
  with confidence intervals, and where it fails.
```

The source paper fitted its swing to 2.15 cm RMS, found the errors *correlated*, and could only
suggest causes: "a nonlinear shoulder model with active translational control and a two-segment
torso". This chapter decides such a question from data. It runs the machinery behind
`gymbar diagnose` (`gymbar.analysis.diagnosis`) on one session, step by step.

The session here, like every data set in this book, comes from the project's **virtual lab**
(`gymbar.lab`, `data/README.md`). The chapter treats it as a reader's data: it reads only the
session folder, and opens the lab's truth file only in the appendix, after the verdict. Point the
`session` parameter at your own session (check it first with `gymbar validate SESSION`).
''')

code(r'''
session = "../data/sessions/swing_mystery"   # a session directory: model.json + trials/*.csv
outside_session = "../data/sessions/swing_knee"   # a session with an effect outside the vocabulary
committed = "../data/diagnosis"               # `make diagnoses`: the book sessions' committed results
calibration_file = "../data/sweep/calibration.json"   # `make sweep`: the calibration sweep
calibration2_file = "../data/sweep/calibration2.json" # `make sweep`: the second calibration sweep
sweep_file = "../data/sweep/sweep.json"               # `make sweep`: the test sweep
current_dir = "../data/sweep/current"                # the calibration re-run on the current code (data/README.md)
''', tags=["parameters"])

code(r'''
from pathlib import Path
import json
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt

from gymbar.session import read_session
from gymbar.analysis import diagnosis as dg
from gymbar.analysis import fitting, plots
from gymbar.core.markers import MARKER_COLUMNS
from gymbar.precision import decimals_one, sd, whole

plt.rcParams.update({"figure.dpi": 110})
# every sweep record this chapter replays, but those of development6 (seeds 150000+), of the
# *_mixed.json splits and of the test split (seeds 210000+), was fitted while the pull candidate had five pulses, and judged at that time's null scale (1.8); a replay of such a
# record applies that scale (the last section tells why the pull now has nine, and NULL_SCALE is 1.9)
FIVE_PULSES = {"pooled_scale": 1.8}
# ... and every one but the *_mixed.json sweeps' was fitted with the linear damping candidate and
# judged with the friction check at 6 SE: a replay of such a record keeps that check (the section on
# the damping law tells why the candidate has a quadratic drag now and FRICTION_DEFICIT is 4.5)
LINEAR_DAMPING = {"friction_deficit": 6.0}
# ... and every one but the last two test splits' (seeds 230000+ and 250000+) was judged without SECOND_HELD (a second
# held back by SECOND_RETAIN named by the structure it removes; its section, near the end): a replay
# of the rules its code had keeps that rule off
NO_HELD = {"second_held": None}


def fmt(w):
    """a rate with its Wilson 95 % interval and counts (gymbar.lab.sweep.wilson's dict)"""
    return "n/a" if not w or not w["n"] else f"{w['rate']:.2f} [{w['lo']:.2f}, {w['hi']:.2f}] ({w['k']}/{w['n']})"


def load(path):
    """a committed JSON file (a sweep's records), or None if it is not there"""
    p = Path(path)
    return json.loads(p.read_text()) if p.exists() else None


S = read_session(session)
print(f"{len(S.trials)} trials; model.json version {S.model.get('version', 1)}; "
      f"uncertainty block: {'yes' if S.model.get('uncertainty') else 'no (the analysis uses its defaults)'}")
''')

md(r'''
## The measured swings

Each trial is a swing from near the handstand down through the bottom of the bar. Trials may start
at any phase, run either way, and carry any clock: the analysis uses only times from each trial's
first frame and angles from its own marker lines, and mirrors every trial to one facing.
''')

code(r'''
fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
for ax, (name, frame) in zip(axes, S.trials.items()):
    plots.stick_figures(ax, frame, n=10, label_times=False)
    ax.set_title(name)
fig.suptitle("Measured stick figures (bar - shoulder - hip - ankle markers), earliest dark")
fig.tight_layout()
plt.show()
''')

md(r'''
## Step 1: the noise, from what must be rigid

Whatever the model lacks, the legs are one rigid segment: the hip–ankle marker distance changes only
by noise (and by skin sliding, which is slow). Its spectrum above 3 Hz therefore shows the noise,
and its *shape* shows whether the data were low-pass filtered before they reached us. The analysis
fits a white level through a zero-lag Butterworth low-pass of order 1, 2 or 4 (or no filter) to
the periodograms by Whittle's likelihood, chooses by BIC, and does the same for the shoulder–hip
distance: a spine that bends only adds power, so the distance that shows less is believed
(`gymbar.analysis.noise.estimate_noise`). A filtered session's residuals are coloured even when the
model is right; the analysis puts its simulations through the same filter and draws its null from
the same coloured noise.
''')

code(r'''
trials = fitting.prepare_trials(S)
noise = dg.estimate_noise(trials)
print("noise:", noise.describe())
fig, ax = plt.subplots(figsize=(8, 3.8))
plots.noise_spectrum(ax, trials, noise)
ax.set_title("Hip-ankle distance: the noise seen through a rigid segment")
plt.show()
''')

md(r'''
## Step 2: the base model with a real lab's errors, and the candidates

The diagnosis (`dg.diagnose`) fits the base model to all trials at once. Besides each trial's
initial state (8 numbers) it estimates the session's **nuisances**:

- the 14 base values of `model.json` (segment masses, mass centres, inertias; bar stiffness and
  mass; friction; shoulder stiffness and damping) may move, each penalised by its standard error
  (the session's `uncertainty` block, or the analysis's defaults, which are this book's measurement
  chapters' errors);
- the **skin markers**: a constant offset of the shoulder, hip and ankle markers from their joint
  centres, and a slide of the shoulder and hip markers with their joint angle. They move the
  *markers*, not the body: the joint angles that drive the model are computed from the corrected
  markers, and the simulated joint centres are moved by the same amounts before they are compared.

The fit starts with the initial states alone, trial by trial and from several starts of the arm's
angular velocity (a swing that begins just before the handstand goes over the top or falls back
on a sliver of it), then adds the skin markers, then everything. A fit that ends far above the
noise or does not converge is retried from other starts; if it still fails, the verdict is
"the fit failed", never "nothing is missing".

Then each candidate (`fitting.CANDIDATES`) is fitted on top, with the parameters shared by all
trials:

| candidate | what it adds | its parameters |
| --- | --- | --- |
| `bar_damping` | viscous damping of the bar, horizontal and vertical apart, and a quadratic drag | two damping coefficients (N s/m) and a drag coefficient (N s^2/m^2) |
| `nonlinear_shoulder` | the shoulder spring stiffens: $k_2 e\lvert e\rvert + k_3 e^3$ on top of $k_s e$ | extra tension at 5 cm, as fractions of the linear spring's |
| `active_shoulder` | the spring's rest length is pulled in or let out over the swing | 9 pulses (0.08 s wide, every 0.1 s from −0.4 s to +0.4 s) and a held step, m |
| `two_segment_torso` | a spine joint off the shoulder–hip line bends over the swing | 13 narrower pulses (0.08 s wide, every 0.1 s from −0.6 s to +0.6 s) and a held step, rad; the joint's offset from the line (m, from 2 cm behind it) |

The pulses are what a candidate can represent. `bench/bench_basis.py` (`make bench`) fits each lab
law's profile with its candidate's basis: the shoulder's nine pulses leave a largest error of 4 %
of the peak on a lab pulse (median over 200 draws; 2 % on a ramp; 11 % when one set of amplitudes
serves trials whose bottoms are 10 ms apart), the spine's thirteen about 1.5 % of an
arch-and-hollow. Both candidates had five pulses 0.12 s wide at first. On a lab pulse those leave
about a quarter of the peak (27 %), and with them one calibration session's arch-and-hollow could
only be fitted by moving the hands' friction 22 standard errors, and the session was flagged
unexplained. The shoulder kept five longer: thirteen for it as well cost correct verdicts on the
calibration sweep of that time (43 of 47, against 46): a freer pulse also gains more on the null
draws (in one session its threshold rose to its gain), and in cross-validation it gains less on
held-out trials (in another, 0.036 alone instead of 0.087). Nine were measured, noise-free and on
both calibration splits, before they replaced the five (the last section).

Only what changes the dynamics may be named: a skin marker's slide is a nuisance, not an effect.

The whole diagnosis takes about a minute on two cores:
''')

code(r'''
d = dg.diagnose(S, quiet=True)
r = d.result
base = d.base
print(f"base model: RMS {1e3 * r['baseline']['rms_m']:.2f} mm = {base.fit.rms:.2f} x the noise's white level, "
      f"{'converged' if base.fit.converged else 'NOT converged'}")
''')

md(r'''
What the fit did with the nuisances. A base value that moved by two standard errors or more is worth
a second look in the lab (the report lists them); the skin markers are estimated to about a
millimetre. Values are shown to their standard error's leading digit, and shifts to a whole standard
error: the fit knows a value to about its posterior standard error (a third of the reported one or
more), and two machines' fits of this session agree to about 1/200 of a standard error, so a finer
digit would carry only the CPU's rounding (`gymbar.precision.pm1`).
''')

code(r'''
def quoted(x, se):
    """x to its standard error's leading digit (gymbar.precision.decimals_one)"""
    return f"{round(x, decimals_one(se)):.{max(decimals_one(se), 0)}f}"

params = pd.DataFrame({name: {"reported": quoted(v["reported"], v["standard_error"]),
                              "fitted": quoted(v["fitted"], v["standard_error"]),
                              "standard error": sd(v["standard_error"]),
                              "shift (SE)": whole(v["shift_se"])}
                       for name, v in r["parameters"].items()}).T
skin = pd.Series(r["skin_markers_m"], name="fitted (mm or mm/rad)") * 1e3
display(params)
display(skin.round(1).to_frame())
''')

md(r'''
## Step 3: the held-out gain, and what a candidate gains by chance

A candidate always fits a little better on the trials it was fitted to: it has more parameters.
What counts is whether its **shared** parameters predict **other** trials. For each trial in turn
the shared parameters are refitted on the other trials, the held-out trial's own initial state is
refitted, and its residual is kept (`gymbar.analysis.crossval`). The **held-out gain** is
$1 - \mathrm{RMS}_\text{held-out}(\text{candidate}) / \mathrm{RMS}_\text{held-out}(\text{base})$.

But even a held-out gain can come from chance: noise and skin that happen to look like the
candidate's signature in all trials, the reported values' own errors (shared by every trial), the
noise in the joint angles that drive the model. How much, depends on this session: its trials,
rate, noise level and filter. So the diagnosis computes it: a few hundred draws of this session's
noise (its fitted spectrum, through the joint angles into the model, and the reported values'
errors into the priors), each put through the same cross-validation, linearised around the base fit
(`gymbar.analysis.null`). That is each candidate's **null distribution**. A candidate is
significant if its gain exceeds the null's median by more than a scale times the distance from the
median to the 99 % quantile. The scale was chosen on the calibration sweeps (below) and frozen
before the test sweep; it widens the linearised null where the fit is strongly nonlinear and where
the lab's errors (skin that slides, values off by their uncertainty) leave a misfit the linearised
noise does not contain.

The table also gives the **trimmed** gain, with the trial the candidate predicts worst left out
(section "A fold that diverged is no evidence" below says why it is recorded, and why it does not
decide yet: `dg.FIRST_STATISTIC`). The figure shows the statistic that decides and its null.
''')

code(r'''
print(f"NULL_QUANTILE = {dg.NULL_QUANTILE}; first round judged by the {r['first_round']['statistic']} gain, "
      f"scale {r['first_round']['scale']}")
fig, axes = plt.subplots(1, len(d.nulls), figsize=(13, 3.4), sharey=True)
for ax, rec in zip(axes, r["candidates"]):
    cause = rec["cause"]
    ax.hist(100 * d.nulls[cause], bins=30, color="0.7", label="null: gains by chance")
    ax.axvline(100 * d.thresholds[cause], color="k", ls="--", label="threshold")
    ax.axvline(100 * dg.deciding_gain(rec, r)[0], color="C3" if rec["significant"] else "C0", lw=2.5,
               label="this session")
    ax.set(title=cause, xlabel=f"{r['first_round']['statistic']} held-out gain (%)")
    ax.grid(alpha=0.3)
axes[0].set_ylabel("null draws")
axes[0].legend(fontsize=7)
fig.tight_layout()
plt.show()
''')

code(r'''
table = pd.DataFrame([{"candidate": c["cause"], "RMS, all trials (mm)": 1e3 * c["rms_m"],
                       "held-out gain (%)": 100 * c["heldout_gain"],
                       "null median (%)": 100 * c["null_median"], "threshold (%)": 100 * c["null_quantile"],
                       "without the worst trial (%)": 100 * c["trimmed"]["heldout_gain"],
                       "significant": c["significant"]} for c in r["candidates"]]).set_index("candidate")
table.round(2)
''')

md(r'''
Which significant candidate is named? Shrinking the RMS is not enough: a shoulder that stiffens and
a shoulder that is pulled in at the bottom both shorten the arm line where the load peaks, and
either can win on gain. The named cause must also **explain the residual's structure**: each
significant candidate's extended model goes through the structure tests of step 4 (below), and
the candidates whose model leaves no structure the null does not explain come first; among them,
the largest held-out gain wins. If none explains the structure, the one whose model leaves the
*least* of it wins: the sum over the tests of how far each slow residual lies above its null's
median (`structure_left` in each candidate's record). A candidate can gain by bending the model
where the data do not bend: a spine that folds to follow a pull at the shoulder shrinks the RMS,
but the shoulder–hip distance it then predicts is wrong, and its structure shows it. Physics has a vote too: a bar damping whose fitted force feeds
energy into the swing along either of the bar's axes by two standard errors, or takes out none by
two, is never significant, whatever it gains.

A second round then tries the other candidates on top of the first cause, with the null recomputed
around the extended fit. A second cause must pass three tests:

- it exceeds the null's 99.9 % threshold (the best of three after a first is a multiple comparison);
- it was significant **on its own** in the first round (a candidate that gains only on top of the
  first is mending the first one's law);
- on top of the first, it **keeps** at least `SECOND_RETAIN` (0.47) of the gain it had alone. A
  genuine second effect is not the first one, so the first cause takes little of its gain. A
  candidate that gained alone only by mimicking the first effect (a pull at the bottom where the
  spine bends) loses most of it once the first cause is in the model.

And, since 2026-12-20, a fourth, on structure rather than gain: its extended model must leave at most
`SECOND_STRUCTURE` (half) of the structure the first cause's model left (`structure_left`). A
genuine second effect leaves structure of its own in the first cause's residual, and removes it. A
candidate that gains on top of the first only by mending the first's inexact law (a stiffening that
bends the profile of a pull that was not quite a candidate's pulse) shrinks the RMS but leaves the
structure where it was.

And, since 2026-12-21, a second way in. A candidate that was **not** significant on its own may
still be named second, if it exceeds the null's 99.9 % threshold on top of the first cause and its
extended model leaves at most `SECOND_UNSEEN` (0.54) of the structure the first cause's model left.
An effect that the first cause's candidate mimics on the base model can be masked there, and show
only once the first cause is in the model: a damping taken up by a pull, a spine by a damping.
What tells it apart from a candidate that mends the first's law is the structure it removes, not
its gain. Such a candidate's structure is tested with null draws of its own (`unseen_second` in its
record), so that every other test draws what it drew before.

And, since 2026-12-24, a third: a candidate held back by the retain test alone (it passes every
other gain test but keeps less than `SECOND_RETAIN` of its gain alone) is named all the same if its
extended model leaves at most `SECOND_HELD` (0.45) of the structure the first cause's model left
(its `below_retain` test, again with null draws of its own). The cases it was made for are a
stiffening under a pull and a pull under a bending spine: the first cause takes much of what the
second gained alone, yet the second still removes most of the structure the first leaves (the
section on `SECOND_HELD`, near the end).

Every test of the second round compares a model with the first cause's model, so that model must
be at its best. Since 2026-12-24 it is fitted again, before the second round is judged, from each
second-round model's point (the added cause dropped); if one of these fits ends more than
`REFIT_MARGIN` (0.1 %) lower, it replaces the first cause's fit and the second round is run again
on top of it. Otherwise a second candidate can "gain" only by letting the fit leave a poorer
minimum, and every candidate then gains alike (the section on `REFIT_MARGIN`, near the end).

## Step 4: is anything left?

Naming the best candidate is not the end: the extended model may still be wrong (the true law is
never exactly a candidate's), or the cause may be outside the vocabulary altogether: a knee that
bends, an elbow that gives. The residual of the final model is tested for what the null does not
explain: the power of its slow part (below 2.5 Hz) over all markers, and the rigidity of each
segment the markers span (hip–ankle, shoulder–hip, bar–shoulder), each against its own null
(99.9 % quantile, and 0.15 noise units above the null's median). Structure that remains makes the
verdict **unexplained**: "something is missing that none of the candidates describes". A bent
knee shows as legs that are not rigid; the diagnosis then says so instead of naming the candidate
that mimics it best.

One refinement keeps "unexplained" for what it means. A named cause's law is never exactly the
truth's (a spine joint a centimetre elsewhere, a pulse of another shape), so its extended model
often leaves *some* structure. If the named causes removed all but `REMAIN_SHARE` (0.52) of the
base model's excess in a test, the remainder is reported as the named law's inexactness, not as an
effect outside the vocabulary; a test no candidate touches (a bending knee's hip–ankle distance)
keeps its flag. `REMAIN_SHARE` was chosen on the calibration sweeps and a former test split, below.

One effect outside the vocabulary leaves no structure at all: hands that slip round the bar under
load. The slip removes less energy than the grip's friction would, and the fitted friction
coefficient, free within its measurement's uncertainty, absorbs it. What it leaves is in the
*values*: the fit needs the friction coefficient well below what the friction experiment measured
for this grip. No candidate explains that (a named cause that feeds or drains energy returns the
coefficient to its measurement; the sweeps below show it), so a final model that needs the
coefficient more than `FRICTION_DEFICIT` standard errors below its measurement is also not
adequate: `unexplained`, with a warning that says why (`friction_check` in the result).
''')

code(r'''
st = pd.DataFrame(r["structure"]).T[["observed", "null_median", "null_quantile", "excess_rms", "flag"]]
st.columns = ["observed", "null median", "null 99.9 %", "excess RMS (noise units)", "flag"]
display(st.astype({c: float for c in st.columns[:4]}).round(3))
print(dg.report(d))
''')

code(r'''
fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
labels = {(): "base model"}
keys = [()] + ([tuple(r["causes"])] if r["causes"] else [])
for key in keys:
    res = d.residuals(key, 0)
    for ax, marker in zip(axes, ["bar", "shoulder", "hip", "ankle"]):
        ax.plot(res.t, 1e3 * np.hypot(res[f"r_{marker}_x"], res[f"r_{marker}_y"]), lw=1,
                label=labels.get(key, "extended: " + " + ".join(key)))
for ax, marker in zip(axes, ["bar", "shoulder", "hip", "ankle"]):
    ax.axhline(1e3 * noise.sd * np.sqrt(2), color="0.4", ls=":", lw=1, label="noise (2-D RMS)")
    ax.set_ylabel(f"{marker} error (mm)")
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=8, loc="upper right")
axes[-1].set_xlabel("t from the trial's first frame (s)")
fig.suptitle(f"Marker errors of trial {d.trials[0].name}, before and after the extension")
fig.tight_layout()
plt.show()
''')

md(r'''
The numbers above were computed just now. `make diagnoses` commits the same diagnosis of each book
session (`data/diagnosis/`); a re-run must name the same causes and agree with it within 0.01
percentage points of held-out gain, on any machine. That is possible because every fit runs with the
integrator's step sizes frozen between Jacobians (`fitting.fit`, `Problem.freeze`), to convergence
or to its limit of `dg.FIT_MAX_ITER` iterations: the residual the optimiser sees is then a smooth
function of the parameters, and where the fit ends does not depend on the CPU's rounding. (With a 10-iteration candidate fit
and adaptive steps, two CPUs gave gains 0.6 percentage points apart; now they agree to about 1e-7.)
''')

code(r'''
def check_committed(folder, res):
    """a re-run's result res of the session folder against its committed result, if there is one:
    the same verdict, and every candidate's held-out gain within 0.01 percentage points"""
    ref_file = Path(committed) / (Path(folder).name + ".json")
    if not ref_file.exists():
        print("no committed result for this session (a reader's own): nothing to compare")
        return
    ref = json.loads(ref_file.read_text())
    assert ref["causes"] == res["causes"] and ref["unexplained"] == res["unexplained"], (ref["causes"], res["causes"])
    worst = max(abs(a["heldout_gain"] - b["heldout_gain"]) for a, b in zip(ref["candidates"], res["candidates"]))
    assert worst < 1e-4, worst
    print(f"committed result {ref_file.name}: same verdict; held-out gains agree within 0.01 percentage points")


check_committed(session, r)
''')

md(r'''
## The book's other sessions

`swing_none` has nothing hidden; `swing_knee` is the next section's. `swing_torque_none` and `swing_torque_spine` are chapter 6's
sessions, made with a torque-driven model of the measurement chapters' gymnast; the second has a
passive spine that bends by up to 0.29 rad. Their committed diagnoses (`make diagnoses`):
''')

code(r'''
rows = []
for name in ["swing_none", "swing_mystery", "swing_knee", "swing_torque_none", "swing_torque_spine"]:
    f = Path(committed) / f"{name}.json"
    if not f.exists():
        continue
    res = json.loads(f.read_text())
    # the gain that decided the first round (dg.deciding_gain: trimmed or pooled) and its threshold
    best = (max(res["candidates"], key=lambda c: np.subtract(*dg.deciding_gain(c, res)))
            if res["candidates"] else None)
    gain, threshold = dg.deciding_gain(best, res) if best else (np.nan, np.nan)
    rows.append({"session": name, "causes named": ", ".join(res["causes"]) or "-",
                 "unexplained": res["unexplained"], "fit failed": res["fit_failed"],
                 "base RMS / noise": res["baseline"]["rms_m"] / res["noise"]["white_sd_m"],
                 "closest candidate": best["cause"] if best else "-",
                 "its deciding gain (%)": 100 * gain, "its threshold (%)": 100 * threshold})
pd.DataFrame(rows).set_index("session").round(2)
''')

md(r'''
A bend of 0.29 rad sounds large, so why does the diagnosis not name the spine in
`swing_torque_spine`? Because what matters is not how far the bend moves the markers, but how much of
that the base model **cannot absorb**: fitted with its nuisances (each trial's initial state, the
base values within their uncertainty, the skin markers), a rigid torso reproduces most of a passive
spine's effect. The lab measures this directly (`gymbar.lab.swing.residual_signature`): it makes
the session again without noise and fits the base model to it. What is left, over the noise, is the
*residual signature*, the same quantity the sweep's second detection curve (below) is drawn against:
''')

code(r'''
from gymbar.lab.swing import BOOK_SESSIONS, residual_signature

resid = {name: residual_signature(spec) / spec.noise for name, spec in BOOK_SESSIONS.items()}
for name, v in resid.items():
    print(f"{name}: residual signature {v:.2f} x the noise")
''')

md(r'''
About a fifth of the noise: per sample, the spine leaves the base model a twentieth of the noise's
power to explain. The sweep below measures how often the diagnosis detects an effect at such a level;
the row of the `two_segment_torso` detection table for this residual signature is the answer to
"could this session have been diagnosed?". On `swing_torque_spine` the candidates' gains are a few
tenths of a percent, below their thresholds, and no cause is named; had one crossed its threshold,
the verdict would have carried no information about the spine, and the chapter's last section says
so.
''')

md(r'''
## Outside the vocabulary: a knee that bends, diagnosed live

`swing_knee` comes from the same lab, with an effect that none of the four candidates describes:
in every swing the gymnast bends the knees, by up to 0.6 rad (34°) around the bottom (a form
fault; the lab's legs are a thigh and a shank for it, `gymbar.lab.effects`). That is a large bend,
but the base model, driven by the joint angles measured from the markers, follows most of it (its
rigid legs turn with the hip–ankle line); what it still gets wrong, given the true initial state
and values, the effect's *signature*, is about three times the noise (the truth file's
`signature_over_noise`, printed in the appendix). What should the diagnosis say? Not the name
of the candidate that mimics the bend best, but "something is missing, and it is none of these",
and where. It runs here as it ran on the mystery session (about 40 s on two cores):
''')

code(r'''
K = read_session(outside_session)
dk = dg.diagnose(K, quiet=True)
rk = dk.result
print(dg.report(dk))
''')

md(r'''
Three candidates pass their gain tests, and one is named; but the verdict is `unexplained: yes`,
and the first warning says that the named model is not adequate. The structure tests say why, before
the extension (the base model) and after it (the final model). Each entry is the slow residual's
RMS above its null's median, in noise units; "share left" is how much of the base model's excess
the final model keeps:
''')

code(r'''
tests = pd.DataFrame({
    "base model: excess": {k: v["excess_rms"] for k, v in rk["base_structure"].items()},
    "final model: excess": {k: v["excess_rms"] for k, v in rk["structure"].items()},
    "share left": {k: v["remaining_share"] for k, v in rk["structure"].items()},
    "flag": {k: v["flag"] for k, v in rk["structure"].items()},
})
tests.index = [{"slow": "slow misfit, all markers", "legs": "legs (hip-ankle)", "torso": "torso (shoulder-hip)",
                "arms": "arms (bar-shoulder)"}[k] for k in tests.index]
display(tests.round(2))
# the structure each significant candidate's extended model leaves, in one number (dg._left_excess:
# the sum of the tests' excesses), against the base model's
print(f"structure left by the base model: {dg._left_excess(rk['base_structure']):.2f} noise units")
for c in rk["candidates"]:
    if c.get("structure_left") is not None:
        print(f"  extended by {c['cause']:20s} held-out gain {100 * c['heldout_gain']:+6.2f} %, "
              f"structure left {c['structure_left']:.2f}")
''')

code(r'''
fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
for ax, segment, what in zip(axes, ["legs", "torso"], ["hip-ankle", "shoulder-hip"]):
    for k, tr in enumerate(dk.trials):
        m = dk.distance_misfit(segment, k=k)
        ax.plot(m.t_from_bottom, 1e3 * m.slow_m, lw=1.2, label=tr.name)
    # what noise alone leaves in this test: the RMS of the null's median slow power
    band = 1e3 * np.sqrt(rk["structure"][segment]["null_median"]) * dk.noise.white_sd
    ax.axhspan(-band, band, color="0.85", label="noise alone (null's median RMS)")
    ax.axvline(0.0, color="0.5", lw=0.8, ls=":")
    ax.set_ylabel(f"{what} misfit,\nslow part (mm)")
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=8, ncol=3, loc="upper left")
axes[-1].set_xlabel("t from the bottom of the swing (s)")
fig.suptitle(f"What the rigidity tests see in {Path(outside_session).name}: the final model's simulated "
             "less measured distance (below 2.5 Hz)", fontsize=10)
fig.tight_layout()
plt.show()
''')

md(r'''
The figure is `Diagnosis.distance_misfit` (the projection on the measured marker line that the
rigidity test weighs, `gymbar.analysis.diagnosis`). The model's legs are rigid, the data's are not:
in every trial, just before the bottom, the measured hip–ankle distance is 11–17 mm shorter than
the simulated one, which is the bend; the fit, whose legs cannot shorten, spreads the misfit over
the swing (the trough before it). The legs' test stands about four noise units above its null, the
largest excess of the four. The shoulder–hip distance, one segment up, is missed by a third as much.

**Is the named cause really the cause?** No, and the numbers say so. Each significant candidate
shrinks the held-out RMS, because a bend changes the swing's dynamics and a free pull or a
stiffening shoulder can make up part of that; but each leaves at least as much structure as the
base model did, and the final model keeps all of the legs' excess (share left 1.00). No
candidate explains the structure; the rule then names the one whose extended model leaves the least
(here not the one that gains most), and warns that it is not adequate. A reader should read this
result as "unexplained: the legs are not rigid", not as "a stiffening shoulder". The committed
result of `make diagnoses` is checked as before:
''')

code(r'''
check_committed(outside_session, rk)
''')

md(r'''
One session shows what the verdict looks like; the sweeps below measure how often it comes. On the
blind test split (its own section, at the end of the chapter), the out-of-vocabulary sessions with
a signature of twice the noise or more were flagged `unexplained`, and the `none` and vocabulary
sessions were not, at these rates (Wilson 95 % intervals); then each kind outside the vocabulary,
at any signature, with the verdicts of the sessions not flagged:
''')

code(r'''
def outside_by_kind(sw):
    """Print, for each kind outside the vocabulary, how many sessions were flagged and the others' verdicts."""
    out_rows = [rec for rec in sw["cases"] if rec["kind"] == "outside" and "error" not in rec]
    for kind in sorted({rec["outside"][0] for rec in out_rows}):
        rs = [rec for rec in out_rows if rec["outside"][0] == kind]
        print(f"{kind}: flagged {sum(rec['unexplained'] for rec in rs)} of {len(rs)}; not flagged: "
              + (", ".join(f"{rec['seed']} ({' + '.join(rec['causes']) or 'nothing named'})"
                           for rec in rs if not rec["unexplained"]) or "none"))


blind_split = load(sweep_file)
if blind_split is None:
    print("the test sweep has not been run (make sweep)")
else:
    s_ = blind_split["summary"]
    print(f"outside the vocabulary, signature >= 2x the noise, flagged: {fmt(s_['unexplained_outside_ge_2'])}")
    print(f"none and inside the vocabulary, flagged: {fmt(s_['unexplained_inside'])}")
    outside_by_kind(blind_split)
''')

md(r'''
## How often is the rule right? A blind sweep on an independent lab

A diagnosis tested only on data made by the model it fits is tested on the one kind of data it will
never meet: there, apart from the hidden effect, the base model is exactly right, the markers sit
on the joint centres and `model.json` holds the generator's exact values. The first version of this
chapter's rule scored 40 of 40 on such data, then 7 of 10 on sessions from an independent
simulator, and 4 of 10 when those sessions carried a real lab's errors.

So the sweep's sessions come from **the lab's own simulator** (`gymbar.lab.truth`): a separate
Newton–Euler formulation of the contract's physics, written without `gymbar.core` (a test checks it
against the project's model to 1e-6 m on the base physics). Its effect laws come from families
wider than the candidates': linear, quadratic or anisotropic bar damping and a dry friction in the
bar's fittings that grows with its load; an exponential, piecewise
or asymmetric shoulder; one or two pulls, ramps; a spine with another joint position, stiffness,
profile and mass split. And each session is recorded as a real lab records: `model.json` values
off by the measurement chapters' errors (half the sessions state an `uncertainty` block), skin
markers (offsets of 2–10 mm, slides of 1–3 mm per rad), 100–250 Hz, 1–3 mm noise, a third low-pass
filtered at 6–15 Hz, any start phase, either direction. Outside the vocabulary, some sessions have
a knee that bends, an elbow that gives or hands that slip.

What the lab is **not**: real. It has no marker dropouts or mislabelled frames, its gymnast is
planar and symmetric, its noise is Gaussian, and its effects, however varied, were written by the
same people who wrote the candidates. A real session can fail in ways no sweep here measures.

The thresholds (`NULL_SCALE`, `REMAIN_SHARE`, `SECOND_RETAIN`, `SECOND_STRUCTURE`,
`SECOND_UNSEEN`, `FRICTION_DEFICIT`, `SECOND_HELD`) are chosen on the **calibration** sweeps (the last two changes
also on a former test split, told below), then frozen; a **test** sweep, with seeds no version of
the rules was chosen on, measures them. `make sweep` makes all three (about
three hours on two cores): `calibration` (seeds 10000 and up, 54 sessions), `calibration2` (seeds
30000 and up, 104 sessions, added on 2026-12-20) and `test` (seeds 310000 and up, 104 sessions).
This chapter reads their committed results. The first calibration's records come from the code of
commit `d6fa24d`, the second's from `dd4b3c6` (the same rules, with more numbers recorded); the
test split's, once it has run, from `881ba15` (the rules frozen in `e2d370c`, the lab mended as told next, the three
changes told further below, the two thresholds chosen after them, the pull's nine pulses with
`NULL_SCALE` chosen again for them, the damping candidate's quadratic drag with
`FRICTION_DEFICIT` chosen again for it, `SECOND_HELD`, the first cause's model fitted again
before its second round and, once a pull or a spine is named, keyed per trial, and the spine's
joint held within 4 cm of its start: the last sections). Every
fit there runs on frozen integrator steps, to convergence or to its limit of `dg.FIT_MAX_ITER`
iterations (each candidate's record says which: `converged`, `iterations`), so that no verdict
depends on the CPU.

**A fault in the lab, found before the test split was read.** Every pair of an active shoulder with
a bending spine in the sweeps had a signature of 100 to 400 times the noise, although each effect
had been set to 2–6 times the noise alone, and its base fit failed. The lab was wrong, not the
diagnosis: its laws are Python closures, and two of them read the effect's magnitude late, when
the loop over the session's effects had moved on. The shoulder's rest point then moved by the
spine's bend (0.37 m instead of 9 mm), with bar forces of 8 body weights. A second fault of the
same code: an active shoulder paired with a stiffening shoulder replaced the stiffening law, so
those sessions held one effect, not two (their signatures were the active shoulder's alone). Both
are mended in `ec3377d` (`gymbar.lab.effects.build_truth`; `tests/test_lab_effects.py` builds every
pair, in both orders, and checks that each effect acts as it does alone). The calibration splits'
six such pairs were made again with the mended lab and diagnosed by the code of `ec3377d` (the
frozen rules: their "as run" rows below mix two versions of the rules for these six sessions; the
replayed rows apply one); the former test split's four (`development2`) were not, and still carry
the fault. The test split ran on the
mended lab from its first pair.

**Why the test seeds are new.** Until 2026-12-20 the test split was seeds 50000 and up. Its records
were read case by case while the diagnosis was being changed. The last two changes were chosen on
the calibration sweep: the second-cause rule, and naming the candidate that leaves the least
structure. But their effect on those records was also looked at before they were frozen. A split
that has been looked at no longer measures the diagnosis blind. So the test split moved to fresh
seeds, never run before these rules were frozen. The old one is kept as `development` (`gymbar
sweep --split development`). On it, the code before these two changes was right on 84 of the 104
sessions, with no false alarm in 20 and 49 of 60 right at a signature of at least twice the noise.

**And why they are new again.** The rules frozen on 2026-12-20 were measured once on seeds 70000
and up: right on 86 of 104, one false alarm in 20, 49 of 58 right at a signature of at least twice
the noise. Those records showed that a gap seen on 54 calibration sessions did not hold, so the
calibration was enlarged by 104 new sessions (`calibration2`), run with the same rules. There the
rules gave three false alarms in 20 `none` sessions, where the first calibration split had none in
10, and false second causes came back. Three thresholds were then chosen again, on the 158
calibration sessions alone: `NULL_SCALE` (1 to 1.8), the new `SECOND_STRUCTURE` and the new
`FRICTION_DEFICIT`. The records of seeds 70000 and up had been read by then, so they became
`development2`, and the test split moved once more, to seeds 90000 and up. It was run once, on the
code of `ec3377d` (the frozen rules): right on 89 of 104, no false alarm in 20, 52 of 60 right at a
signature of at least twice the noise.

**And a third time.** Those records were then read case by case: nine of their in-vocabulary
sessions were flagged `unexplained`, five of them spine sessions named right, and the fifteen it
got wrong or flagged were run again on changed code (`data/sweep/current/development3_rerun.json`). What they
showed led to the spine candidate's fitted joint offset and its denser basis (both told below). A
split that has been read can no longer measure the code it shaped, so it became `development3`
(`gymbar sweep --split development3`), and the test split moved to seeds 110000 and up. It was run
once, on the code of `1c059f3`, with no threshold changed.

**And a fourth time.** Those records were read in turn (their misses are listed further below), and
two thresholds were then chosen on them together with the two calibration splits' records, all
three made by the same fits: the new `SECOND_UNSEEN`, and `REMAIN_SHARE`, lowered from 0.7 to 0.52.
Twenty of their sessions were run again first, on code that records what the old code never
tested (`data/sweep/current/second_unseen.json`). Having shaped the rules, the split of seeds
110000 and up became `development4` (`gymbar sweep --split development4`), and the test split moved
to seeds 130000 and up. It was run once, on the code of `73e8783`: the blind measurement of the
diagnosis as it was then, with the pull candidate's five pulses.

**And a fifth time.** Those records were read in turn, and they showed the five pulses short (the
last sections): the pull now has nine, and `NULL_SCALE` was chosen again for them on the
calibration splits alone (1.9). The split of seeds 130000 and up became `development5` (`gymbar
sweep --split development5`), and the test split moved to seeds 150000 and up. It was run once, on
the code of `34f46ce`, before any of its records was read (its figures near the end of the chapter,
after the nine pulses are told).

**And a sixth time.** Those records were read in turn: two of their quadratic bar dampings were
flagged by the friction check, which led to the damping candidate's quadratic drag and a stricter
`FRICTION_DEFICIT`, both chosen on calibration splits (the last section). The split of seeds 150000
and up became `development6` (`gymbar sweep --split development6`), and the test split moved to
seeds 210000 and up, drawn like the calibration split of seeds 190000 and up, with the bar's dry
friction among the lab's damping laws. It was run once, on the code of `84109f5`, before any of its
records was read: its figures were the blind measurement of the diagnosis before `SECOND_HELD`
(near the end).

**And a seventh time.** Those records were read in turn: four of their five misses at a signature
of twice the noise or more were two-effect sessions whose second effect was held back. The
structure test of such a held-back second had been recorded since 2026-12-21 (`below_retain`) and
no rule read it; on the current code's two calibration splits it tells most true seconds from the
false, which gave the rule `SECOND_HELD` (chosen there alone, the section before the last). The
split of seeds 210000 and up became `development7` (`gymbar sweep --split development7`), and the
test split moved to seeds 230000 and up, drawn by the same plan. It was run once, on the code of
`1b87c4d`, before any of its records was read: its figures were the blind measurement of the
diagnosis with `SECOND_HELD` (near the end).

**And an eighth time.** Those records were read in turn: three of their four false seconds on a
single effect were on top of a spine whose model had been fitted once, from the base fit, and left
in a poorer minimum; every candidate then gained alike on top of it, by letting the fit escape.
The first cause's model is now fitted again from each second-round model's point before the second
round is judged (`REFIT_MARGIN`, told near the end: no threshold was chosen for it). The split of
seeds 230000 and up became `development8` (`gymbar sweep --split development8`), and the test split
moved to seeds 250000 and up, drawn by the same plan. It was run once, on the code of `1618047`,
before any of its records was read: its figures are the blind measurement of the diagnosis
before `KEY_FIRST` (its section, near the end).

**And a ninth time.** Its four misses at twice the noise were read, with the calibration splits'
two-effect misses, and most of what a pull's or a spine's model leaves there is a clock of each
trial's own that the lab times them by (the section "What the pair leaves"). A named pull or
spine is now fitted again with a key per trial before its second round (`KEY_FIRST`, the section
after it: no threshold was chosen for it). The split of seeds 250000 and up became `development9`
(`gymbar sweep --split development9`), and the test split moved to seeds 290000 and up, drawn by
the same plan. It was run once, on the code of `cae4a95`, before any of its records was read: its
figures are the blind measurement of the diagnosis before the spine's joint was bounded (its
section, near the end).

**And a tenth time.** Its seven misses at twice the noise were read: three were single spines
given a stiffening beside them, and on two of those the spine's fit had kept the bend small and
moved the joint 9 and 21 cm off the shoulder–hip line. Over seven splits, a fit whose joint ran
off that far was wrong far more often than the others (the section "What the spine's fits did").
The spine candidate now holds its joint within 4 cm of its start (`BOUNDED_SPINE`, a bound from
the body, not a number chosen on data), checked on the `none` and spine sessions of a calibration
split before it was adopted (no threshold was chosen). The split of seeds 290000 and up became
`development10` (`gymbar sweep --split development10`), and the test split moved to seeds 310000
and up, drawn by the same plan. It is to be run once, on the code of `881ba15`, before any of its
records is read; its first run was stopped unfinished (it resumes from its finished cases,
`gymbar sweep --split test --cases-dir DIR`), so the blind measurement of the diagnosis as it
is has not been made yet (the last section before the truth appendix says so; the figures above
and below are those of the splits before it).
For every other split the chapter also shows what the
rules of its fits give when they are replayed on its records (`gymbar.analysis.diagnosis.replay`);
on the former test splits that replay is **not** a blind measurement.
''')

code(r'''
cal, cal2, test = load(calibration_file), load(calibration2_file), load(sweep_file)
former = load(Path(sweep_file).with_name("development2.json"))   # a former test split (seeds 70000+)
former3 = load(Path(sweep_file).with_name("development3.json"))  # a former test split (seeds 90000+)
former4 = load(Path(sweep_file).with_name("development4.json"))  # a former test split (seeds 110000+)
former5 = load(Path(sweep_file).with_name("development5.json"))  # a former test split (seeds 130000+)
former6 = load(Path(sweep_file).with_name("development6.json"))  # a former test split (seeds 150000+)
former7 = load(Path(sweep_file).with_name("development7.json"))  # a former test split (seeds 210000+)
former8 = load(Path(sweep_file).with_name("development8.json"))  # a former test split (seeds 230000+)
former9 = load(Path(sweep_file).with_name("development9.json"))  # a former test split (seeds 250000+)
former10 = load(Path(sweep_file).with_name("development10.json"))  # the last former test split (seeds 290000+)


def fitted_mixed(sw):
    """whether a split's records were made with the mixed damping candidate and nine pulses: the test
    split (310000+) and the four former test splits before it (210000+, 230000+, 250000+, 290000+)"""
    return any(sw is split for split in (test, former7, former8, former9, former10) if split is not None)
pooled = {"cases": [rec for c in (cal, cal2) if c is not None for rec in c["cases"]]}
# the plots below show the test sweep once it has been run on the frozen rules, else the former one
view, view_name = ((test, "test sweep") if test is not None else
                   (former, "former test split (seeds 70000+, the earlier rules)"))
print("the verdicts of the code that ran each sweep:")
# every split, in the order they were made (the former test splits were read: not blind)
splits = [("calibration", cal), ("calibration2", cal2), ("former test (70000+), read", former),
          ("former test (90000+), read", former3), ("former test (110000+), read", former4),
          ("former test (130000+), read", former5), ("former test (150000+), read", former6),
          ("former test (210000+), read", former7), ("former test (230000+), read", former8),
          ("former test (250000+), read", former9), ("former test (290000+), read", former10),
          ("test (310000+), blind", test)]
for name, sw in splits:
    if sw is None:
        print(f"{name}: not run (make sweep)")
        continue
    s = sw["summary"]
    print(f"{name}: {s['n']} sessions; accuracy {fmt(s['accuracy'])}; false alarms {fmt(s['false_alarm_rate'])}; "
          f"correct at signature >= 2x noise {fmt(s['accuracy_signature_ge_2'])}")
''')

md(r'''
**What changed between the test splits of seeds 90000+ and 110000+.** Three changes came after the
split of seeds 90000 and up was run, and none touches a threshold:

* the null's Jacobian columns are now differences of the residual with the integrator's steps
  frozen, as the fit's always were (`gymbar.analysis.fitting.Problem.jacobian`). Differences of the
  adaptive integration jumped with its step sequence, so that where a fit ended, to the last bit,
  moved a printed null threshold: chapter 10's `nonlinear_shoulder` threshold read +2.08 % with one
  BLAS thread and +2.20 % with two;
* the spine candidate fits its joint's offset from the shoulder–hip line (`spine_offset`, reached as
  `spine_offset_change` from its start 2 cm behind). One fixed offset cannot be both a spine on the line, whose chord shrinks
  whichever way it bends, and one behind it, whose chord grows as well. With the wrong one the
  torso's rigidity test kept its flag after the spine was named (five of that split's nine
  in-vocabulary sessions flagged `unexplained` were spine sessions named right);
* the spine's bend is a sum of 13 pulses 0.08 s wide, every 0.1 s, instead of the five 0.12 s wide
  that the shoulder then had as well (`fitting.SPINE_CENTRES`, `SPINE_WIDTH`; the candidate table
  above says why).

What the changes do is measured twice. On calibration seeds: both calibration splits (54 and 104
sessions), run again on that code (`b3f89d9`, whose fits are still today's) and compared, seed by
seed, with their records above.
And blind: the test split of seeds 110000 and up (now `development4`) ran on that code.
''')

code(r'''
# the rules of the code that made the re-runs (1c059f3's; the last two thresholds came after them)
RERUN_RULES = {"remain_share": 0.7, "second_unseen": None, **FIVE_PULSES, **LINEAR_DAMPING, **NO_HELD}

def compare(old, new_file):
    """Seed by seed: the re-runs' rules replayed on the old record (its verdict as run where the
    replay cannot decide), against the verdict of the re-run."""
    from gymbar.lab.sweep import judge, verdict_text

    new = load(new_file)
    if old is None or new is None:
        return None
    before = {r["seed"]: r for r in old["cases"]}
    rows = []
    for r in new["cases"]:
        o = before[r["seed"]]
        rp = dg.replay(o, **RERUN_RULES)
        b = rp if rp is not None else o
        jb = judge(o["kind"], o["hidden"], b["causes"], b["unexplained"])
        rows.append({"seed": r["seed"], "hidden": " + ".join(r["hidden"]) or r["kind"], "kind": r["kind"],
                     "before": verdict_text(b), "before is": "replayed" if rp is not None else "as run",
                     "now": verdict_text(r), "right before": jb["correct"], "right now": r["correct"],
                     "flagged before": jb["flagged_unexplained"], "flagged now": r["flagged_unexplained"],
                     "alarm before": jb["false_alarm"], "alarm now": r["false_alarm"]})
    return pd.DataFrame(rows).set_index("seed")

cmp_ = [c for c in (compare(cal, Path(current_dir) / "calibration.json"),
                    compare(cal2, Path(current_dir) / "calibration2.json")) if c is not None]
if cmp_:
    cmp_ = pd.concat(cmp_)
    inside = cmp_["kind"].isin(["none", "single", "two"])
    none = cmp_["kind"] == "none"
    alarms = lambda when: int(cmp_[f"alarm {when}"].sum())
    print(f"{len(cmp_)} calibration sessions re-run on the code of b3f89d9 (before: its rules replayed on "
          f"the old records, {int((cmp_['before is'] == 'as run').sum())} of them as run, the replay needing a "
          f"test the old code never ran; -> now):")
    print(f"  right:           {int(cmp_['right before'].sum())} -> {int(cmp_['right now'].sum())}")
    print(f"  false alarms:    {alarms('before')} -> {alarms('now')}, in {int(none.sum())} 'none' sessions")
    print(f"  inside flagged:  {int(cmp_.loc[inside, 'flagged before'].sum())} -> "
          f"{int(cmp_.loc[inside, 'flagged now'].sum())}, of {int(inside.sum())} none/vocabulary sessions")
    print(f"  outside flagged: {int(cmp_.loc[~inside, 'flagged before'].sum())} -> "
          f"{int(cmp_.loc[~inside, 'flagged now'].sum())}, of {int((~inside).sum())}")
    changed = cmp_[cmp_["before"] != cmp_["now"]]
    print(f"verdicts that changed: {len(changed)}")
    display(changed.drop(columns=["kind", "flagged before", "flagged now", "alarm before", "alarm now"]))
else:
    print("the calibration re-run on the current code is not there (data/README.md names its commands)")
''')

md(r'''
Seed by seed, on the committed re-runs. Right: 49 of 54 on the first split either way, 93 of 104
on the second against 90; flagged `unexplained` inside the vocabulary: 3 of 48 against 5, and 3 of
92 against 7; outside it, 4 of 6 either way and 10 of 12 against 9; no false alarm in 30 `none`
sessions either way. Two code changes lie between the records and the re-runs, the fitted offset
and the spine's denser basis. On the first split an earlier re-run with the offset alone tells them
apart; on the second, records of the offset alone exist for seeds 30000-30064, and there the
denser basis changed no verdict. What moved:

* **Spine sessions named right and no longer flagged**: 10041, 30072, 30073 and 30077. 10041 is the
  denser basis's doing (with five pulses its arch-and-hollow could only be followed by moving the
  hands' friction 21.7 standard errors, and what was left looked like structure); the three others
  are seeds the offset-alone run did not reach.
* **Two-effect sessions now named in full and not flagged**: 30090 (a stiffening and a spine) and
  30091 (a pull and a spine), each of which named one cause and was flagged.
* **One spine session broke**: 30076 (an offline bend, signature 4.6) is now `active_shoulder`,
  flagged. The spine's held-out gain fell from 20 % to -77 %, all of it on one fold: its fifth trial,
  which starts 0.24 s before the bottom and runs 1.15 s past it (the other four end 0.76-0.95 s
  after it), was predicted with a held-out RMS of 12.9 mm, against 2.6-2.9 mm on the others
  (`diverged_folds` in its record). Thirteen pulses and a held step, fitted on four trials that end
  earlier, leave the late bend less determined than five did.
* **A false second**: 10036 (a spine, signature 2.7) now also names the stiffening shoulder, which
  gains 5.5 % on top of the spine against a threshold of 2.4 %, though it gained 0.7 % alone. A rule
  against it was looked for and not found: the true seconds of the calibration two-effect sessions
  gain more on top than alone as well (10043's pull: 34 % against 9 %), and their margins alone
  overlap 10036's.
* **The spine named at a signature below 2**: 10034 (by the fitted offset) and 30066 (1.3), which
  the records left to `active_shoulder`.
* **Outside the vocabulary**: 30098, an elbow named `active_shoulder`, is now flagged (it names the
  stiffening, with the warning); 10053, 30097 and 30103 are flagged either way.
* 10045 (a stiffening and a pull) now names one of its causes, the stiffening, where it named the
  spine; it is still a miss and still flagged. 30051 and 30054 (pulls at signatures 1.5 and 2.4) are
  missed either way.

**And on sessions nobody had looked at.** The split of seeds 110000 and up (now `development4`)
ran once on this code, as the test split, before any of its records was read. It was right on 91 of its 104 sessions and on 53 of the 60 at a signature of at least twice
the noise, against 89 and 52 of 60 for the code of `ec3377d` on seeds 90000 and up. It flagged 4 of
its 92 `none` and vocabulary sessions `unexplained`, against 9 of 92, and none of its 15 spine
sessions, where five spine sessions named right had been flagged on seeds 90000 and up. It named
the spine in 14 of 15; the miss, 110065, has a signature of 1.2. No false alarm came in 20 `none`
sessions, either time. Outside the vocabulary it did worse: 6 of the 9 sessions at a signature of
at least twice the noise were flagged, against 7 of 9. It missed two elbows, 110097 (nothing named)
and 110099 (named `active_shoulder`), and a hand slip, 110102.
''')

md(r'''
The fitted offset serves the spine's law; it is not a measurement of where the joint is. On
`swing_mystery`, diagnosed at the top of this chapter, the fit puts the joint about half a centimetre
*in front of* the shoulder–hip line (printed below: the report's `spine_offset`, reached from
the start 2 cm behind through `spine_offset_bounded`, which holds the change within 4 cm), where the lab's joint lies on the line (the
appendix opens the truth). The candidate's other choices (the joint halfway down the torso, the
mass split) differ from the truth's, and the offset takes up some of that.
''')

code(r'''
ext = r["extension_parameters"]
if "spine_offset" in ext:
    print(f"the fitted spine joint: {100 * ext['spine_offset']:+.1f} cm from the shoulder-hip line (negative: behind it), "
          f"a change of {100 * (ext['spine_offset'] - fitting.SPINE_OFFSET):+.1f} cm from its start")
else:
    print("the spine is not named in this session: no fitted joint offset")
''')

md(r'''
How `NULL_SCALE` was chosen. For every candidate of every calibration session with nothing hidden,
the margin $(g - m)/(q_{99} - m)$ of its held-out gain $g$ over the null's median $m$, in units of
the distance to the null's 99 % quantile: a candidate is named when its margin exceeds
`NULL_SCALE`. The largest margin of each `none` session decides whether it would have been a false
alarm. On the first calibration split (10 sessions) no margin reached 0.8, and `NULL_SCALE` was 1.
The second split's 20 added three margins between 1.2 and 1.8: the linearised null is too narrow
for what a real lab's errors leave. `NULL_SCALE` became the smallest tenth above the largest margin
of the 30 calibration `none` sessions: 1.8, on the records below (the eight largest are shown),
fitted while the pull candidate had five pulses. With its nine pulses the same rule, on both
calibration splits diagnosed again, gives 1.9 (the last section). The sweeps' detection costs
little at that scale: the table of the frozen rules, further below, counts it.
''')

code(r'''
def margin(null_record):
    """(g - median) / (q99 - median) of a candidate's record, or of its `trimmed` entry: the null
    scale at which its gain would just reach its threshold."""
    med = null_record["null_median"]
    return (null_record["heldout_gain"] - med) / (null_record["null_quantiles"]["0.99"] - med)

def margins(sweep, kind="none"):
    out = []
    for rec in sweep["cases"]:
        if rec["kind"] != kind:
            continue
        m = [margin(c) for c in rec["candidates"]]
        out.append({"seed": rec["seed"], "filtered": rec["cutoff_hz"] is not None, "largest margin": max(m),
                    "candidate": rec["candidates"][int(np.argmax(m))]["cause"]})
    return pd.DataFrame(out).set_index("seed")

if pooled["cases"]:
    cm = margins(pooled)
    display(cm.sort_values("largest margin", ascending=False).head(8).round(2))
    print(f"{len(cm)} calibration 'none' sessions (five-pulse pull); largest margin {cm['largest margin'].max():.2f}; "
          f"NULL_SCALE {FIVE_PULSES['pooled_scale']:g} with these fits, {dg.NULL_SCALE:g} now")
''')

md(r'''
How `REMAIN_SHARE` was chosen. A named cause whose law is not exactly the truth's leaves some
structure behind; an effect outside the vocabulary leaves structure that no candidate removes. For
every calibration session in which a cause was named, the share of the base model's excess that
the extended model still shows, in its worst flagged test (a session is "unexplained" if any
flagged test keeps more than `REMAIN_SHARE`). On the two calibration splits the groups lay far
apart, and `REMAIN_SHARE` was 0.7. The former test split of seeds 110000 and up (second table)
narrowed the gap: a pull named right left 0.48 of its slow test, and an elbow named as a pull
(110099) 0.56 and 0.63 of two tests, so that at 0.7 it counted as the pull law's inexactness.
`REMAIN_SHARE` is now 0.52, in the gap that the three splits leave test by test (0.48–0.56):
''')

code(r'''
def remaining(sweep):
    rows = []
    for rec in sweep["cases"]:
        if not rec["causes"] or not rec.get("base_structure"):
            continue
        group = ("outside the vocabulary" if rec["kind"] == "outside" else
                 "in the vocabulary, named right" if rec["correct"] else "in the vocabulary, named wrong")
        for test_name, v in rec["structure"].items():
            b = rec["base_structure"][test_name]["excess_rms"]
            if v["flag"] and b > 0:
                rows.append({"seed": rec["seed"], "group": group, "test": test_name,
                             "remaining share": v["excess_rms"] / b})
    return pd.DataFrame(rows).groupby(["group", "seed"])["remaining share"].max().reset_index()

for name, sw in (("calibration splits", pooled), ("former test (110000+)", former4)):
    if sw is not None and sw["cases"]:
        print(f"{name}:")
        rem = remaining(sw)
        display(rem.groupby("group")["remaining share"].describe()[["count", "min", "max"]].round(2))
if pooled["cases"]:
    print(f"REMAIN_SHARE = {dg.REMAIN_SHARE}: a flagged test whose remaining share is at most this is the named "
          "law's inexactness (reported), not 'unexplained'")
''')

md(r'''
How `SECOND_RETAIN` was chosen. Take every calibration session whose first cause was named
correctly, and every second-round candidate that passed the other two tests (its null's 99.9 %
threshold, and significant alone). For each, the table gives the share of its gain alone that it
keeps on top of the first cause, in three groups:

- in a session with one effect hidden (a false second);
- the other hidden effect of a two-effect session (a true second);
- neither hidden effect of a two-effect session. These compete with the true second, and the
  largest gain is named.

The threshold lies in the gap between the first two groups, and was frozen before the test sweep.
The rule it replaced asked for a fifth of the *first* cause's gain. On the calibration sweep that
rule named one false second and missed one true one.
''')

code(r'''
def seconds(sweep):
    rows = []
    for rec in sweep["cases"]:
        sr = rec.get("second_round")
        if rec["kind"] == "outside" or not sr:
            continue
        if sr["given"][0] not in rec["hidden"]:
            continue                                   # a wrong first cause: its second round is moot
        for c in sr["candidates"]:
            if c.get("gain_alone") is None or not c["physical"] or c["heldout_gain"] <= c["second_threshold"]:
                continue
            group = ("one effect hidden: false second" if len(rec["hidden"]) == 1 else
                     "two hidden: the other one" if c["cause"] in rec["hidden"] else "two hidden: neither")
            first = next(x for x in rec["candidates"] if x["cause"] == sr["given"][0])
            kept = (c["structure_left"] / first["structure_left"]
                    if "structure_left" in c and first.get("structure_left") else np.nan)
            rows.append({"seed": rec["seed"], "first": sr["given"][0], "candidate": c["cause"], "group": group,
                         "retained": c["retained"], "structure kept": kept, "named": c["cause"] in rec["causes"]})
    return pd.DataFrame(rows)

for name, sw in splits:
    if sw is not None and sw is not test:          # the rules were chosen on these; the test split is apart
        print(f"{name} sweep:")
        display(seconds(sw).groupby("group")[["retained", "structure kept"]].agg(["count", "min", "max"]).round(2))
print(f"SECOND_RETAIN = {dg.SECOND_RETAIN}: a second cause keeps at least this share of its gain alone")
print(f"SECOND_STRUCTURE = {dg.SECOND_STRUCTURE}: ... and leaves at most this share of the first cause's structure")
''')

md(r'''
The gap did not hold on new seeds. On the former test split, and again on the second calibration
split, false seconds kept *more* than their gain alone: a candidate that gained little on the base
model gained more once the first cause was in. `SECOND_RETAIN` names those, and no value of it
separates the groups on 158 sessions. What separates them better is the structure
(`structure kept`: the second cause's `structure_left` over the first cause's; recorded only for
the candidates that passed the gain tests, hence the smaller counts). On the two calibration
splits, nine of the twelve true seconds kept at most 0.42 of the structure the first cause left;
the six false seconds of single-effect sessions that passed the gain tests kept at least 0.63.
`SECOND_STRUCTURE` = 0.5 lies in that gap (the table of the frozen rules below counts what it
changes); the two rules are applied together, and the three true seconds above the gap are missed.
''')

md(r'''
How `SECOND_UNSEEN` was chosen. The table above leaves out every second-round candidate that was
not significant alone (`gain_alone` is None): the rules never named one, and the code never tested
its structure. On the test split of seeds 110000 and up, three two-effect sessions were missed that
way: 110087 (a damping and a pull, named the pull alone), 110088 (a damping and a spine, the damping
alone) and 110090 (a stiffening and a spine, the spine alone). In each, the second hidden effect
gained well beyond its null on top of the first, although it had not been significant on the base
model. The first cause had taken it up there. Every session of the two calibration splits and of
that split in which such a candidate appeared was run again (20 sessions), on code that tests and
records its structure, with null draws of its own so that nothing else moved (the verdicts came out
as before, seed by seed). The candidates, with the share of the first cause's structure that each
extended model kept:
''')

code(r'''
unseen_runs = load(Path(current_dir) / "second_unseen.json")
if unseen_runs is not None:
    rows = []
    for rec in unseen_runs["cases"]:
        for c in rec["second_round"]["candidates"]:
            if c.get("unseen_second"):
                rows.append({"seed": rec["seed"], "split": rec["split"], "hidden": " + ".join(rec["hidden"]),
                             "first cause": rec["second_round"]["given"][0], "candidate": c["cause"],
                             "a hidden effect": c["cause"] in rec["hidden"],
                             "gain on top (%)": 100 * c["heldout_gain"],
                             "its null (%)": 100 * c["second_threshold"], "structure kept": c["structure_kept"],
                             "named now": c["cause"] in dg.replay(rec, **FIVE_PULSES, **LINEAR_DAMPING, **NO_HELD)["causes"]})
    unseen_tab = pd.DataFrame(rows).set_index("seed")
    display(unseen_tab.sort_values("structure kept").round(2))
    print(f"SECOND_UNSEEN = {dg.SECOND_UNSEEN}: such a candidate is named second if its structure kept is at most this")
else:
    print("data/sweep/current/second_unseen.json is not there (data/README.md names its commands)")
''')

md(r'''
The 19 candidates that were no hidden effect kept 0.59 or more of the first cause's structure; the
three hidden ones kept 0.12–0.49. `SECOND_UNSEEN` = 0.54 lies in the middle of that gap. On the
calibration splits it changes no verdict: all their such candidates were false, and none kept less
than 0.59. The three true ones all come from the split of seeds 110000 and up, which had been read,
so the test split moved once more (above); how the rule does on unseen seeds is its blind figure.

**Blind, on seeds 130000 and up (now `development5`).** The test split ran once on the code of `73e8783`, with both
thresholds frozen (its rows in the tables above and below). It did worse than the split before it,
and mostly not where the two new rules act:

* no false alarm in 20 `none` sessions, again;
* single effects: 52 of 60 right, against 58. Five pulls were named a stiffening shoulder or nothing
  (130051, 130053, 130057, 130062 and 130064, at signatures 1.6–5.8): the first round's choice
  between two candidates that both act at the shoulder, which neither new rule touches. Two spines
  got a false second cause. In 130068 that was the new rule's doing: a damping not significant alone
  that kept 0.09 of the spine's structure, below every false candidate of the three splits it was
  chosen on. A third spine, 130076, was named a stiffening and flagged;
* two effects: 5 of 12 right, against 6. One of the five, 130088 (a damping and a spine), was
  found by the new rule: its damping had not been significant alone. The seven misses each named
  one cause; in 130081 (a damping and a pull) it was neither hidden effect;
* outside the vocabulary: by kind in the cell below;
* flagged `unexplained` inside the vocabulary: 7 of 92, above the goal of 5 %. The cell below
  splits them by the verdict: none of the sessions whose causes were right was flagged, and 7 of the
  15 whose causes were wrong were. The flag warned where the named model was indeed not adequate;
  the goal counts it all the same, and it stays unmet.

The cell also replays the same records with the rules before these two changes (`REMAIN_SHARE`
0.7, no `SECOND_UNSEEN`): what the two rules changed on these seeds, apart from what the seeds
themselves did. Two splits of 104 sessions drawn the same way can differ by as much as these two
do; their intervals, wide as they are, say so.
''')

code(r'''
from gymbar.lab import sweep as lab_sweep

def inside_flagged_by_verdict(sw):
    st = lab_sweep.summarize(sw["cases"])
    print(f"inside flagged, by the verdict: right {fmt(st['unexplained_inside_right'])}, "
          f"wrong {fmt(st['unexplained_inside_wrong'])}")

if former5 is not None:
    outside_by_kind(former5)
    before, lost = [], 0
    for rec in former5["cases"]:
        rp = dg.replay(rec, remain_share=0.7, second_unseen=None, **FIVE_PULSES, **LINEAR_DAMPING, **NO_HELD) if "error" not in rec else None
        if rp is None:
            lost += 1
        else:
            before.append({**rec, "causes": rp["causes"], "unexplained": rp["unexplained"]})
    sb = lab_sweep.summarize(before)
    print(f"the rules before the two changes, replayed ({lost} not replayable): accuracy {fmt(sb['accuracy'])}; "
          f"false alarms {fmt(sb['false_alarm_rate'])}; right at signature >= 2 {fmt(sb['accuracy_signature_ge_2'])}; "
          f"outside flagged (sig >= 2) {fmt(sb['unexplained_outside_ge_2'])}; inside flagged {fmt(sb['unexplained_inside'])}")
    inside_flagged_by_verdict(former5)
''')

md(r"""
How `FRICTION_DEFICIT` was chosen. For every calibration session, the shift of the hands' friction
coefficient that the final model (base or extended) needed, in standard errors of its measurement,
by what was hidden. A slipping grip needs less friction; an effect of the vocabulary, once named,
returns the coefficient close to its measurement, and an inexact named law compensates with *more*
friction, if anything. The threshold lay below what any `none` or vocabulary session needed. The
table is of the two calibration splits as run, with the linear damping candidate, when the threshold
was 6; it is 4.5 since the candidate with a quadratic drag was adopted and the threshold chosen again
on the splits diagnosed with it (the section on the damping law, below):
""")

code(r"""
def friction(sweep):
    rows = []
    for rec in sweep["cases"]:
        if "error" in rec:
            continue
        group = rec["outside"][0] if rec["kind"] == "outside" else ("none" if rec["kind"] == "none" else "vocabulary")
        rows.append({"seed": rec["seed"], "group": group, "signature": rec["signature_over_noise"],
                     "quadratic damping": rec["laws"].get("bar_damping") == "quadratic",
                     "damping law": rec["laws"].get("bar_damping"),
                     "friction shift (SE)": rec["parameters"]["hand.friction_coefficient"]["shift_se"]})
    return pd.DataFrame(rows)

if pooled["cases"]:
    fr = friction(pooled)
    display(fr.groupby("group")["friction shift (SE)"].describe()[["count", "min", "50%", "max"]].round(1))
    print(f"FRICTION_DEFICIT = {dg.FRICTION_DEFICIT:g}: a final model that needs the friction coefficient more "
          "than this many SE below its measurement is not adequate")
""")

md(r"""
**The frozen rules, replayed.** Each threshold above was chosen on the calibration records; their
combined effect on every split's records, without refitting anything
(`gymbar.analysis.diagnosis.replay`: the recorded gains, nulls and structure tests through the
frozen rules). A case whose outcome would need a fit the diagnosis never ran is counted apart
(`not replayable`): another first cause, for instance, would have had another second round. On the
calibration splits this is where the values were chosen; on the former test splits it is a
replay on records that were read, **not** a blind measurement. The blind one is the test sweep,
run on the frozen rules: its two rows agree, since the replay applies the rules that ran it.
""")

code(r"""
from gymbar.lab import sweep as lab_sweep

#: the rules each split's code judged by, as `dg.replay` takes them, by the split's name in `splits`:
#: the test split (310000+) was fitted with nine pulses and the mixed damping candidate, and judged
#: with SECOND_HELD, as the diagnosis is now (a named pull or spine keyed per trial, KEY_FIRST, the
#: first causes' models fitted again, REFIT_MARGIN, and the spine's joint bounded, BOUNDED_SPINE:
#: fits, recorded, which the replay reads); development10 (290000+) the same, before BOUNDED_SPINE;
#: development9 (250000+) before KEY_FIRST; development8 (230000+) before REFIT_MARGIN;
#: development7 (210000+) the same, without SECOND_HELD; development6 (150000+) with nine pulses and
#: the linear candidate; every other split with five pulses
RULES_OF_SPLIT = {"test (310000+), blind": {}, "former test (290000+), read": {}, "former test (250000+), read": {},
                  "former test (230000+), read": {},
                  "former test (210000+), read": NO_HELD,
                  "former test (150000+), read": {**LINEAR_DAMPING, **NO_HELD}}
OLDEST_RULES = {**FIVE_PULSES, **LINEAR_DAMPING, **NO_HELD}
assert set(RULES_OF_SPLIT) <= {name for name, _ in splits}, "RULES_OF_SPLIT names a split that `splits` has not"


def replayed(name, sw):
    recs, lost = [], 0
    rules = RULES_OF_SPLIT.get(name, OLDEST_RULES)
    for rec in sw["cases"]:
        if "error" in rec:
            continue
        r = dg.replay(rec, **rules)
        if r is None:
            lost += 1
        else:
            recs.append({**rec, "causes": r["causes"], "unexplained": r["unexplained"]})
    return lab_sweep.summarize(recs), lost

rows = {}
for name, sw in splits:
    if sw is None:
        continue
    for rules, (s_, lost) in (("as run", (lab_sweep.summarize(sw["cases"]), 0)), ("frozen rules, replayed", replayed(name, sw))):
        rows[(name, rules)] = {"sessions": s_["n"], "not replayable": lost, "accuracy": fmt(s_["accuracy"]),
                               "false alarms": fmt(s_["false_alarm_rate"]),
                               "right at signature >= 2": fmt(s_["accuracy_signature_ge_2"]),
                               "outside flagged (sig >= 2)": fmt(s_["unexplained_outside_ge_2"]),
                               "inside flagged": fmt(s_["unexplained_inside"])}
pd.DataFrame(rows)
""")

code(r'''
if view is not None:
    print(f"{view_name}: the verdicts of the code that ran it")
    conf = pd.DataFrame(view["summary"]["confusion"]).T
    conf.index.name = "hidden"
    conf.columns.name = "named"
    display(conf)
''')

code(r'''
if view is not None:
    cases = pd.DataFrame(view["cases"])
    single = cases[cases.kind == "single"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    for ax, column, edges, xlabel in (
            (axes[0], "signature_over_noise", np.array([1, 1.5, 2, 3, 4, 6.5]), "effect signature / marker noise"),
            (axes[1], "residual_signature_over_noise", np.array([0, 0.1, 0.2, 0.4, 0.8, 2.0]),
             "residual signature / marker noise (what the base model cannot absorb)")):
        for eff in dg.CANDIDATES:
            sub = single[single.hidden.apply(lambda h: h == [eff])]
            x = sub[column].to_numpy(float)
            hit = sub.causes.apply(lambda c: eff in c).to_numpy()
            mids, frac = [], []
            for lo, hi in zip(edges[:-1], edges[1:]):
                m = (x >= lo) & (x < hi)
                if m.any():
                    mids.append(0.5 * (lo + hi)); frac.append(hit[m].mean())
            ax.plot(mids, frac, "o-", label=eff)
        ax.set(xlabel=xlabel, ylabel="fraction detected", ylim=(-0.05, 1.05))
        ax.grid(alpha=0.3)
    axes[1].axvline(resid["swing_torque_spine"], color="k", ls=":", label="swing_torque_spine")
    axes[1].legend(fontsize=8)
    fig.suptitle(f"Detection curves, {view_name} (single-effect sessions)")
    fig.tight_layout()
    plt.show()
    det = pd.DataFrame({eff: {b: f"{v['k']}/{v['n']}" for b, v in bins.items()}
                        for eff, bins in view["summary"]["detection_residual"].items()})
    det.index.name = "residual signature / noise"
    display(det)
''')

md(r'''
The *signature* of an effect (left) is the error an angle-driven base model makes on the lab's
noise-free trials when it is given the true start: how far the effect moves the markers, in units
of the noise. The *residual signature* (right) is what is left of it after the base model's
nuisances have absorbed what they can; it is what a diagnosis can see at all.

Every case's record (the candidates' gains, their nulls' quantiles, the structure tests) is in the
sweep file; the cases it got wrong:
''')

code(r'''
if view is not None:
    wrong = cases[~cases.correct][["seed", "kind", "effect", "signature_over_noise", "cutoff_hz", "causes", "unexplained"]]
    display(wrong.round(2))
''')

md(r'''
The effects outside the vocabulary, with what the base model could not absorb of each (the
residual signature) and the structure tests that fired:
''')

code(r'''
if view is not None:
    out = cases[cases.kind == "outside"].copy()
    out["flagged tests"] = out.structure.apply(lambda st: ", ".join(k for k, v in (st or {}).items() if v["flag"]) or "-")
    display(out[["seed", "effect", "signature_over_noise", "residual_signature_over_noise", "causes", "unexplained",
                 "flagged tests"]].round(2))
''')

md(r'''
### A fold that diverged is no evidence: the trimmed gain (recorded, not the rule)

Of the wrong verdicts on the earlier splits (seeds 130000 and up, five pulses, above all), several
have one thing in common: the true
cause fitted all trials better than the base model, yet its held-out gain was far below zero
(-0.74 for the pull of seed 130057). One trial did it. Its fold, the candidate's parameters
fitted on the other trials, predicted it more than ten times worse than the base model did (the
`diverged_folds` of its record); it was the trial that starts 18 degrees from the handstand, where a
small change in the fitted energy decides when the body leaves it and how far it swings. An exact refit of that fold
diverges as well, so this is not the linearisation (`tools/refit_fold.py 130057 active_shoulder`
refits every fold of the base and of the extended model exactly and prints both beside the
linearised ones, a few minutes on 2 cores). The pooled gain, a sum over the trials, is
then decided by that one trial, and the candidate is dropped: a failed fold reported as a verdict.

The diagnosis therefore also records each candidate's **trimmed gain**: the same held-out gain with
the fold the candidate predicts worst (relative to the base model) left out, against the null of
the same statistic, every noise draw trimmed alike (`crossval.trimmed_gain_ss`; `trimmed` in each
candidate's record). One lone trial cannot decide it. `dg.FIRST_STATISTIC` can make it decide the
first round (scale `dg.TRIMMED_SCALE`; the second round keeps the pooled gain either way, and
"significant alone" there still means by the pooled gain, `dg._alone`); `first_round` in the
result says which one decided. It is not the default, for the reason at the end of this section.

The second calibration split was run on the pooled rules by code that records the trimmed gain
(`data/sweep/current/calibration2_trimmed.json`); replayed on it, `dg.first_round` gives the first
cause under three statistics: the pooled gain, the trimmed gain for every candidate, and the
*rescued* gain (the pooled one, except that a candidate with a diverged fold is judged by its
trimmed gain), each at a few scales of its null:
''')

code(r'''
trimmed_runs = load(Path(current_dir) / "calibration2_trimmed.json")
if trimmed_runs is not None:
    recs = [r for r in trimmed_runs["cases"] if "error" not in r]
    rows, changes = [], {}
    for stat, scale in [("pooled", None), ("trimmed", 1.8), ("trimmed", 2.2), ("trimmed", 2.6), ("rescued", 1.0), ("rescued", 1.8)]:
        right = right2 = n_in = n2 = alarms = outside_named = unknown = 0
        for r in recs:
            got = dg.first_round(r, stat, scale, **FIVE_PULSES)
            if got is None:
                unknown += 1
                continue
            cause, hidden = got[0], set(r["hidden"])
            if r["kind"] == "none":
                alarms += cause is not None
            elif r["kind"] == "outside":
                outside_named += cause is not None
            else:
                n_in += 1
                right += cause in hidden
                if r["signature_over_noise"] >= 2:
                    n2 += 1
                    right2 += cause in hidden
            if stat != "pooled" and cause != dg.first_round(r, "pooled", **FIVE_PULSES)[0]:
                changes.setdefault(f"{stat} x{scale:g}", []).append(
                    f"{r['seed']} ({' + '.join(r['hidden']) or r['kind']}): "
                    f"{dg.first_round(r, 'pooled', **FIVE_PULSES)[0] or 'nothing'} -> {cause or 'nothing'}")
        rows.append({"statistic": stat, "null scale": FIVE_PULSES["pooled_scale"] if scale is None else scale,
                     "first cause right": f"{right}/{n_in}", "right at signature >= 2": f"{right2}/{n2}",
                     "'none' sessions naming a cause": alarms, "outside sessions naming a cause": outside_named,
                     "not replayable": unknown})
    display(pd.DataFrame(rows).set_index("statistic"))
    for k, v in changes.items():
        print(f"{k}: " + "; ".join(v))
else:
    print("data/sweep/current/calibration2_trimmed.json is not there (data/README.md names its command)")
''')

md(r'''
The trimmed gain for every candidate changes the null as well as the observed gains (leaving out
the worst fold of a noise draw makes the null narrower), so it needs its own scale. The largest
margin `(g - median) / (q99 - median)` of a `none` session's candidate is 2.03 on the two
calibration splits (seed 30012): `TRIMMED_SCALE`, 2.2, lies at least a tenth above it, as
`NULL_SCALE` does for the pooled gain. A first round replayed tells nothing of the second round
after a first cause that changed (it ran after the pooled rule's first cause); those sessions were
run again with the trimmed rule (`data/sweep/current/calibration2_trimmed_reruns.json`), and the
first calibration split was run on it whole (`data/sweep/current/calibration_trimmed.json`). The
whole rules, pooled and trimmed first round, on both calibration splits (each record replayed;
where replay cannot tell, that seed's verdict in a run of that rule):
''')

code(r'''
def verdicts(records, statistic, runs=(), **replay_options):
    """Each record's verdict under the rules with `statistic` deciding the first round (and any
    other `dg.replay` option): replayed, or, where replay cannot tell, that seed's verdict in a run
    of those rules."""
    by_seed = {r["seed"]: r for run in runs if run is not None for r in run["cases"] if "error" not in r}
    out, from_runs, lost = [], [], []
    for rec in records:
        v = dg.replay(rec, first_statistic=statistic, **replay_options)
        if v is None and rec["seed"] in by_seed:
            v = by_seed[rec["seed"]]
            from_runs.append(rec["seed"])
        if v is None:
            lost.append(rec["seed"])
            continue
        out.append({**rec, "causes": v["causes"], "unexplained": v["unexplained"],
                    **lab_sweep.judge(rec["kind"], rec["hidden"], v["causes"], v["unexplained"])})
    return lab_sweep.summarize(out), from_runs, lost, {r["seed"]: r for r in out}

def summary_row(s_):
    """A rule's figures on a split (a `lab_sweep.summarize` summary), as the tables below show them."""
    return {"sessions": s_["n"], "accuracy": fmt(s_["accuracy"]), "false alarms": fmt(s_["false_alarm_rate"]),
            "right at signature >= 2": fmt(s_["accuracy_signature_ge_2"]),
            "outside flagged (sig >= 2)": fmt(s_["unexplained_outside_ge_2"]),
            "inside flagged": fmt(s_["unexplained_inside"])}

cal_trimmed = load(Path(current_dir) / "calibration_trimmed.json")
cal2_reruns = load(Path(current_dir) / "calibration2_trimmed_reruns.json")
cal_pooled = load(Path(current_dir) / "calibration.json")
rule_rows, by_rule = {}, {}
for split, base, runs in (("calibration2", trimmed_runs, {"pooled": (), "trimmed": (cal2_reruns,)}),
                          ("calibration", cal_trimmed, {"pooled": (cal_pooled,), "trimmed": ()})):
    if base is None:
        continue
    recs = [r for r in base["cases"] if "error" not in r]
    for stat in ("pooled", "trimmed"):
        s_, from_runs, lost, by_rule[(split, stat)] = verdicts(recs, stat, runs[stat], **FIVE_PULSES, **LINEAR_DAMPING, **NO_HELD)
        rule_rows[(split, stat)] = {**summary_row(s_), "from a run": len(from_runs), "not known": len(lost)}
display(pd.DataFrame(rule_rows).T)
for split in ("calibration2", "calibration"):
    if (split, "trimmed") in by_rule:
        a, b = by_rule[(split, "pooled")], by_rule[(split, "trimmed")]
        moved = [f"{s} ({' + '.join(a[s]['hidden']) or a[s]['kind']}): {a[s]['causes'] or '[]'} -> {b[s]['causes'] or '[]'}"
                 + ("" if a[s]["correct"] == b[s]["correct"] else (" (now right)" if b[s]["correct"] else " (now wrong)"))
                 for s in sorted(set(a) & set(b))
                 if a[s]["causes"] != b[s]["causes"] or a[s]["unexplained"] != b[s]["unexplained"]]
        print(f"{split}, pooled -> trimmed: " + ("; ".join(moved) or "no verdict moves"))
''')

md(r'''
Read it as a calibration table, not as a result: these are the seeds the rules were chosen on. On
them the trimmed first round gains a little and names no cause in a `none` session (the lines under
the table list every verdict that moves). But the book's own sessions, diagnosed with it
(`data/sweep/current/book_trimmed.json`: `make diagnoses` with `FIRST_STATISTIC = "trimmed"`), show
what the `none` sessions cannot:
''')

code(r'''
book_trimmed = load(Path(current_dir) / "book_trimmed.json")
if book_trimmed is not None:
    rows = []
    for name, res in book_trimmed["sessions"].items():
        f = Path(committed) / f"{name}.json"
        pooled_res = json.loads(f.read_text()) if f.exists() else None
        for c in res["candidates"]:
            rows.append({"session": name, "candidate": c["cause"],
                         "trimmed margin": margin(c["trimmed"]), "pooled margin": margin(c),
                         "named, trimmed rule": c["cause"] in res["causes"],
                         "named, pooled rule": bool(pooled_res) and c["cause"] in pooled_res["causes"]})
    table_bt = pd.DataFrame(rows).set_index(["session", "candidate"])
    display(table_bt[table_bt["named, trimmed rule"] | table_bt["named, pooled rule"]
                     | (table_bt["trimmed margin"] > 1.0)].round(2))
    print(f"TRIMMED_SCALE = {dg.TRIMMED_SCALE:g}, NULL_SCALE = {dg.NULL_SCALE:g}")
else:
    print("data/sweep/current/book_trimmed.json is not there (data/README.md names its command)")
''')

md(r'''
On `swing_torque_spine`, whose spine bend is below the detection limit, the trimmed rule names a
stiffening shoulder: its trimmed margin is 2.5, beyond every calibration `none` session's (2.03),
where the pooled rule names nothing, the honest answer at that level. The calibration splits' one
loss is the same kind (a spine at a signature of 1.1 named a stiffening). Leaving out the worst
fold narrows the null, and a wrong candidate that mimics a weak real effect gains on the four
remaining trials as much as on five: the scale must be calibrated against such sessions, not only
against sessions with nothing hidden. So the diagnosis still judges the first round by the pooled
gain; the test figures above are that rule's.

A larger trimmed scale would not name the stiffening there: it must exceed 2.5. What it costs on
the calibration splits, replayed (the sessions replay cannot tell are left out, so the counts are
of fewer sessions than the table above):
''')

code(r'''
scale_rows = {}
for split, base in (("calibration2", trimmed_runs), ("calibration", cal_trimmed)):
    if base is None:
        continue
    recs = [r for r in base["cases"] if "error" not in r]
    for stat, scale in (("pooled", FIVE_PULSES["pooled_scale"]), ("trimmed", dg.TRIMMED_SCALE), ("trimmed", 2.6), ("trimmed", 3.0)):
        out = []
        for rec in recs:
            v = dg.replay(rec, first_statistic=stat, null_scale=scale, **FIVE_PULSES, **LINEAR_DAMPING, **NO_HELD)
            if v is not None:
                out.append(lab_sweep.judge(rec["kind"], rec["hidden"], v["causes"], v["unexplained"])["correct"])
        scale_rows[(split, stat, scale)] = {"replayed": len(out), "right": sum(out), "not known": len(recs) - len(out)}
display(pd.DataFrame(scale_rows).T)
''')

md(r'''
Each step up loses a session or two on each split: true causes whose trimmed margins are
2.46–2.84 (a spine, 30066; a stiffening, 30035; a damping, 10011; a pull, 10026) go unnamed, at
the margin of the wrong one on `swing_torque_spine` (2.50). No scale keeps them and drops it.
''')

md(r'''
### A true second held back by `SECOND_RETAIN`: does its structure tell it apart? (recorded, not the rule)

The commonest miss of two-effect sessions, on every split, is a true second cause that passes its
null on top of the first and was significant alone, but keeps less than `SECOND_RETAIN` (0.47) of
its gain alone: a stiffening after a pull, a pull after a spine. False seconds do the same, and far
more often. `SECOND_STRUCTURE` and `SECOND_UNSEEN` tell a genuine second from a mimic by the
structure it removes; could the same test rescue these? The code never tested their structure.
Every session of the two calibration splits, of the former test split of seeds 110000 up, and of
the former test split of seeds 130000 up (`development5`, read after its blind figures; the next
test split drew new seeds) in which such a candidate appeared was run again on code that tests and records
it (`below_retain`), with null draws of its own, so that nothing else moved (on the second
calibration split the records are bit-identical to `calibration2_trimmed.json`'s, made by the same
rules; the split of seeds 90000 up was not run again). Each such candidate, with the share of the first cause's structure its extended
model keeps:
''')

code(r'''
def held_back(sw, measured=False):
    """Every second-round candidate of a split's records held back by SECOND_RETAIN alone whose
    structure was tested (`below_retain`): its session, whether it was a hidden effect, the share of
    the first cause's structure it keeps (None where the first cause left none; `measured`: those
    rows left out)."""
    rows = []
    for rec in sw["cases"]:
        for c in (rec.get("second_round") or {}).get("candidates") or []:
            b = c.get("below_retain")
            if b is None or (measured and b.get("structure_kept") is None):
                continue
            rows.append({"seed": rec["seed"], "split": rec["split"], "hidden": rec["effect"],
                         "first cause": rec["second_round"]["given"][0], "candidate": c["cause"],
                         "a hidden effect": c["cause"] in rec["hidden"], "retained": c["retained"],
                         "structure kept": b["structure_kept"], "explains the structure": b["explains_structure"]})
    return pd.DataFrame(rows).set_index("seed")


below_runs = load(Path(current_dir) / "below_retain.json")
if below_runs is not None:
    below_tab = held_back(below_runs)
    display(below_tab.groupby("a hidden effect")["structure kept"].agg(["count", "min", "median", "max"]).round(2))
    display(below_tab[below_tab["a hidden effect"]].sort_values("structure kept").round(2))
    n_false = int((~below_tab["a hidden effect"]).sum())
    for share in (dg.SECOND_STRUCTURE, dg.SECOND_UNSEEN):
        true_in = int((below_tab["a hidden effect"] & (below_tab["structure kept"] <= share)).sum())
        false_in = int((~below_tab["a hidden effect"] & (below_tab["structure kept"] <= share)).sum())
        print(f"structure kept at most {share:g}: {true_in} of {len(below_tab) - n_false} hidden effects, "
              f"{false_in} of {n_false} others")

    def with_below(rec, share):
        # the causes if the candidates held back by SECOND_RETAIN alone were admitted when their
        # extended model keeps at most `share` of the first cause's structure (dg.replay's what-if)
        return dg.replay(rec, second_held=share, **FIVE_PULSES, **LINEAR_DAMPING)["causes"]

    for share in (0.3, dg.SECOND_STRUCTURE):
        moved = [(rec["seed"], sorted(rec["causes"]) == sorted(rec["hidden"]),
                  sorted(with_below(rec, share)) == sorted(rec["hidden"]))
                 for rec in below_runs["cases"] if rec["kind"] != "outside" and rec.get("second_round")]
        print(f"admitted at a structure kept of at most {share:g}: right now "
              + ", ".join(str(s) for s, old, new in moved if new and not old)
              + "; wrong now " + ", ".join(str(s) for s, old, new in moved if old and not new))
else:
    print("data/sweep/current/below_retain.json is not there (data/README.md names its command)")
''')

md(r'''
It does not. The hidden effects held back kept 0.26–1.01 of the first cause's structure (one
cannot be measured: its first cause left none); five candidates that were no hidden effect kept
less than the smallest of them (0.00–0.14). Admitting the held-back candidates by their structure,
at 0.3 or at `SECOND_STRUCTURE`'s 0.5, makes three verdicts right (a pull and a spine together,
named as one of them) and three wrong (a false second in a single-effect session): no gain, on data
that were read. The three rescued are all pairs of a pull and a spine, and the three lost are
pulls or spines taken as a second on top of a single effect; a rule for that pair alone would be
chosen on three sessions. The rules stayed as they were, and the recorded tests (`below_retain`)
were kept for the next calibration: on the records of today's fits they tell more (the section on
`SECOND_HELD` near the end). What is left was put down, in an earlier version of this chapter,
to what these trials cannot tell apart (a pull at set times and a stiffening, over swings that all
start near the handstand and so load the shoulder alike). That was not measured; the next section
measures it, and finds the pull candidate itself short.
''')

md(r'''
### Can the pull candidate follow the lab's pulls? (noise-free fits)

Whether two candidates can be told apart on these trials is a question about the data without
their noise. Each session below was made again without noise (the same trials, errors, skin
markers and filter) and fitted by the base model and by the base model with one candidate at a
time, each from the base fit as the diagnosis fits it (`gymbar.lab.sessions.candidate_residuals`).
What a candidate leaves there no amount of such data removes. The pull was fitted three times:
with the basis it had then (five pulses 0.2 s apart, 0.12 s wide, then a held step), and with two
denser ones (nine pulses every 0.1 s from -0.4 to 0.4 s, 0.08 s wide, its basis now; the spine's
thirteen, from -0.6 to 0.6 s), by `tools/pull_basis.py` (`data/sweep/current/pull_basis.json`;
read sessions of the second calibration split and four misses of the former test split of seeds 130000
up). Residual RMS over the session's noise:
''')

code(r'''
pull_basis = load(Path(current_dir) / "pull_basis.json")
if pull_basis is not None:
    # each pull column by its basis as the file records it ("present": the pull's basis when it was made)
    pulls = sorted(pull_basis["bases_s"].items(), key=lambda kv: len(kv[1][0]))
    cols = {"base": "base model", "nonlinear_shoulder": "stiffening", "two_segment_torso": "spine",
            **{("active_shoulder" if name == "present" else f"active_shoulder_{name}"): f"pull, {len(centres)} pulses"
               for name, (centres, width) in pulls}}
    rows = []
    for pb in pull_basis["sessions"]:
        row = {"seed": pb["seed"], "hidden": " + ".join(pb["hidden"]) or pb["kind"]}
        row.update({label: pb["residual_over_noise"][k] for k, label in cols.items()})
        row["fits not converged"] = ", ".join(cols[k] for k, ok in pb["converged"].items() if not ok) or "-"
        rows.append(row)
    table_pb = pd.DataFrame(rows).set_index(["hidden", "seed"]).sort_index()
    display(table_pb.round(3))
else:
    print("data/sweep/current/pull_basis.json is not there (data/README.md names its command)")
''')

md(r'''
On the eleven single pulls the five pulses leave 0.07–0.74 of the noise (median 0.26) that no
amount of these data removes; nine pulses leave 0.03–0.25 (median 0.11), and thirteen hardly less.
The lab's pulls are 0.08–0.22 s wide, at up to 0.15 s from the bottom, with a skew: five Gaussians
0.2 s apart and 0.12 s wide cannot follow the narrow ones. On the three misses of the test split
(130053, 130057, 130064, pulls named a stiffening) the five pulses leave 0.44–0.72, about what the
stiffening leaves (0.49–0.60; less than the pull, in 130064) and more than the spine does; nine
leave 0.075–0.214. So these
misses were not what the trials cannot tell apart: the pull candidate could not fit the pull.
The cost is on the other side: on the three stiffening sessions the nine-pulse pull comes closer to
the true stiffening (0.05–0.15 against its 0.03–0.07) than the five did (0.07–0.26), and a more
flexible candidate has a wider null. On the three spine sessions every pull stays far from the
spine. Numbers of a fit that did not converge in `FIT_MAX_ITER` iterations (the last column) are
where it stopped: the candidate can leave that much or less.

An earlier measurement kept the coarse basis: with the spine's thirteen pulses for the shoulder as
well, the calibration sweep of that time lost detections (43 of 47 right against 46 of 47, under
the rules of that time; the comment on `SHIFT_CENTRES` in `gymbar.analysis.fitting`). That was a measure of the
verdicts, not of the fit; the one below asks again, with nine pulses and the rules of today.
''')

md(r'''
### Nine pulses on both calibration splits, and the null scale chosen again

Both calibration splits were diagnosed again with the nine-pulse basis and nothing else changed
(`data/sweep/current/calibration_nine.json`, `calibration2_nine.json`: the rules of the time,
`NULL_SCALE` 1.8, as run). Beside them, the same splits diagnosed with five pulses
(`data/sweep/current/calibration.json`, `calibration2.json`), and the nine-pulse records replayed
at larger null scales (`dg.replay(rec, null_scale=...)`; a session whose first cause would change
to one whose second round was never run cannot be replayed and is left out). `NULL_SCALE` is then
chosen again as it was before: the smallest tenth above the largest margin of a candidate in the 30
`none` sessions.
''')

code(r'''
nine_runs = {"calibration": load(Path(current_dir) / "calibration_nine.json"),
             "calibration2": load(Path(current_dir) / "calibration2_nine.json")}
five_runs = {"calibration": load(Path(current_dir) / "calibration.json"),
             "calibration2": load(Path(current_dir) / "calibration2.json")}
if all(v is not None for v in (*nine_runs.values(), *five_runs.values())):
    basis_rows, worst = {}, []
    for split in ("calibration", "calibration2"):
        nine, five = nine_runs[split], five_runs[split]
        basis_rows[(split, "5 pulses, 1.8 (as run)")] = summary_row(lab_sweep.summarize(five["cases"]))
        basis_rows[(split, "9 pulses, 1.8 (as run)")] = summary_row(lab_sweep.summarize(nine["cases"]))
        for scale in (dg.NULL_SCALE, 2.0, 2.2):
            s_, _, lost, _ = verdicts(nine["cases"], "pooled", null_scale=scale, **LINEAR_DAMPING, **NO_HELD)
            label = f"9 pulses, {scale:g} (replayed" + ("; the diagnosis)" if scale == dg.NULL_SCALE else ")")
            basis_rows[(split, label)] = {**summary_row(s_), "not replayable": ", ".join(map(str, lost)) or "-"}
        worst += [(margin(c), x["seed"], c["cause"]) for x in nine["cases"] if x["kind"] == "none"
                  for c in x["candidates"]]
        by_seed5 = {x["seed"]: x for x in five["cases"]}
        moved = [f"{x['seed']} ({' + '.join(x['hidden']) or x['kind']}): {lab_sweep.verdict_text(by_seed5[x['seed']])} -> {lab_sweep.verdict_text(x)}"
                 + ("" if by_seed5[x["seed"]]["correct"] == x["correct"] else (" (now right)" if x["correct"] else " (now wrong)"))
                 for x in nine["cases"] if lab_sweep.verdict_text(x) != lab_sweep.verdict_text(by_seed5[x["seed"]])]
        print(f"{split}, verdicts that move, 5 -> 9 pulses as run: " + ("; ".join(moved) or "none"))
    display(pd.DataFrame(basis_rows).T.fillna(""))
    top = sorted(worst, reverse=True)[:3]
    print(f"largest margins of a candidate in the 30 'none' sessions with 9 pulses: "
          + "; ".join(f"{m:.2f} (seed {seed}, {cause})" for m, seed, cause in top)
          + f"; NULL_SCALE = {dg.NULL_SCALE:g}")
else:
    print("a nine- or five-pulse calibration run is not there (data/README.md names their commands)")
''')

md(r'''
On the 158 calibration sessions together, nine pulses at `NULL_SCALE` 1.9 name the right causes
in 144 (five pulses at 1.8: 142) and in 84 of 91 at a signature of twice the noise or more (82),
with no false alarm in 30 `none` sessions (none), and they flag 2 of the 140 in-vocabulary
sessions `unexplained` instead of 6. What moves, as run (the lines above the table): on the first
split a pull at a signature of 1.9 (10027) is no longer flagged, an elbow that gives (10050,
outside the vocabulary), named a pull and not flagged, is now flagged, and a stiffening with a pull
(10045) is named its pull instead of its stiffening, one of its two causes either way. On the second, a pull named nothing (30054) and the
pull of a pull-and-damping pair (30081, whose pooled gain the five pulses had sunk to -0.79 by one
fold) are now named; a spine at a signature of 1.3 (30066) gets a false second pull; and a `none`
session (30019) got a pull at a margin of 1.84. That is the largest margin of the 30 `none`
sessions, so `NULL_SCALE` is now the smallest tenth above it, 1.9, by the rule it was chosen by
before; replayed at 1.9 the alarm goes and nothing else moves on either split. Larger scales cost:
at 2.0 a spine at a signature of 1.1 (30065) and a stiffening at 5.6 (10025), both right, would
change their first cause to one whose second round never ran (left out of the count), and at 2.2
(as at 2.1) a right verdict of the first split is lost.

The pull that stiffens looked like the risk (noise-free, nine pulses come closer to a stiffening);
on the calibration splits no session with a stiffening alone moved. These are read sessions and the choice was
made on them, so no rate here is a test figure. That is the next section's.
''')

md(r'''
### Blind, on seeds 150000 and up: nine pulses

The test split of seeds 150000 and up (now `development6`) ran once on the code of `34f46ce` (nine
pulses, `NULL_SCALE` 1.9, every other rule as on seeds 130000 and up), and its figures were printed
before any of its records was read. Beside it, the split of seeds 130000 and up, the five-pulse diagnosis's blind
figures (now `development5`): two draws of 104 sessions by the same plan, each measured by its own
code.
''')

code(r'''
def blind_row(s_):
    """A blind split's figures (a `lab_sweep.summarize` summary): `summary_row`'s, and the share right by kind."""
    return {**summary_row(s_), **{f"right, {k}": fmt(s_["accuracy_by_kind"][k]) for k in ("single", "two", "outside")}}


def wrong_at_2(sw):
    """The sessions of a split wrong at a signature of twice the noise or more: what was hidden, and named."""
    miss = [rec for rec in sw["cases"] if "error" not in rec and not rec["correct"]
            and rec["signature_over_noise"] >= 2.0]
    print(f"wrong at a signature of twice the noise or more: {len(miss)}")
    if miss:
        display(pd.DataFrame([{"seed": rec["seed"], "hidden": rec["effect"], "signature": rec["signature_over_noise"],
                               "residual signature": rec["residual_signature_over_noise"],
                               "named": lab_sweep.verdict_text(rec)} for rec in miss]).set_index("seed").round(2))

if former6 is not None and former5 is not None:
    blind = {}
    for name, sw in (("seeds 130000+, five pulses", former5), ("seeds 150000+, nine pulses", former6)):
        blind[name] = blind_row(sw["summary"])
    display(pd.DataFrame(blind))
    print("seeds 150000+, outside the vocabulary:")
    outside_by_kind(former6)
    inside_flagged_by_verdict(former6)
    ft = friction(former6)
    slips = ft[ft.group == "hand_slip"]
    print("friction shift (SE) of the hand slips: "
          + ", ".join(f"{seed}: {v:.1f}" for seed, v in zip(slips["seed"], slips["friction shift (SE)"]))
          + f"; FRICTION_DEFICIT when it ran: {LINEAR_DAMPING['friction_deficit']:g} (now {dg.FRICTION_DEFICIT:g})")
''')

md(r'''
What the nine pulses did, on seeds no rule was chosen on:

* **single effects: 58 of 60 right** [0.89, 0.99], against 52 of 60 with five pulses. Every pull
  was named (15 of 15), none as a stiffening. The first round missed one session, a stiffening at
  a signature of 1.3 named nothing (150035); a spine got a false second stiffening (150078);
* **no false alarm in 20 `none` sessions**, for the third blind split running;
* **two effects: 5 of 12 right, as before**: each of the seven misses names one of its two hidden
  effects and not the other. The second round's gates, which the pulses do not touch, held the
  second back;
* **outside the vocabulary: worse.** Every knee bend is flagged (4 of 4), but two of the four
  elbows are named a stiffening shoulder and not flagged (150097, 150098), where on seeds 130000
  and up all four were flagged; and three of the four hand slips pass unseen, their friction shifts
  short of `FRICTION_DEFICIT` (on seeds 130000 and up two of four did). Flagged at a signature of
  twice the noise or more: 5 of 9 [0.27, 0.81], against the goal of 90 %;
* **flagged `unexplained` inside the vocabulary: 9 of 92** [0.05, 0.18], against the goal of 5 %:
  4 of the 83 sessions whose causes were right (a pull and a spine by a remainder their nulls do
  not explain, two dampings by the friction check, next), 5 of the 9 whose causes were wrong.

So the denser pull fixed what it was made for, on sessions it had never seen. The goals that stay
unmet are the second cause of two-effect sessions and the flag: an elbow that a stiffening shoulder
mimics, a slip that the friction coefficient absorbs. With four sessions per kind outside the
vocabulary the intervals are wide, and the two splits differ there by about what one draw differs
from another.
''')

md(r'''
**Why the friction check cannot be stricter: the damping candidate is linear.** Two of the four
sessions named right and flagged all the same (150032, 150033) are bar dampings, flagged by no
structure test but by the friction check: their final models needed the hands' friction 6.3 and 6.5
standard errors below its measurement, beyond `FRICTION_DEFICIT`. Both hide a *quadratic* damping
(force growing with the bar's speed squared); the candidate's law is linear in the bar's velocity
(anisotropic), and the hands' friction, the model's other loss, makes up the difference. Every split,
by the law of the hidden damping (vocabulary sessions only):
''')

code(r'''
def friction_by_damping_law(sw):
    voc = friction(sw).query("group == 'vocabulary'")
    quad = voc["quadratic damping"]
    return {name: (f"{len(v)}: {v.min():.1f} to {v.max():.1f}, median {v.median():.1f}" if len(v) else "-")
            for name, v in (("quadratic damping", voc.loc[quad, "friction shift (SE)"]),
                            ("other vocabulary sessions", voc.loc[~quad, "friction shift (SE)"]))}

nine = {name: load(Path(current_dir) / f"{name}_nine.json") for name in ("calibration", "calibration2")}
# the splits diagnosed with the linear candidate (those of seeds 210000+ and up were not)
laws_tab = {name: friction_by_damping_law(sw) for name, sw in
            [(f"{k} (nine pulses)", v) for k, v in nine.items()] + splits[2:]
            if sw is not None and not fitted_mixed(sw)}
display(pd.DataFrame(laws_tab).T.rename_axis("friction shift (SE): sessions, range"))
''')

md(r'''
The other laws needed at most 3.5 standard errors less friction on the calibration splits (4.3 on
any split); quadratic dampings needed up to 5.2 there and 7.6 on the split of seeds 150000 and up (the positive
shifts, models needing *more* friction, come from other laws). `FRICTION_DEFICIT` (6) was chosen
beyond every calibration session, and even so that split's quadratic dampings crossed it,
while slips that needed less passed unseen: 150101 and 150103 needed -4.4 and -5.5. A damping
candidate with a quadratic term would take that loss where it belongs; the threshold could then
move towards the other laws' 3.5-4.3, within reach of such slips, though not of a slip as mild as
150100's -1.7. Would it? Ten read sessions made again without noise (`tools/damping_law.py`,
`data/sweep/current/damping_law.json`; five quadratic dampings, two linear or anisotropic ones and
three slips), each fitted by the base model and by the damping candidate twice: as the diagnosis has
it, and with a quadratic drag besides (`fitting.MIXED_DAMPING`, the core's `"mixed"` law, checked
against the lab's own quadratic drag to 1e-9 m), with the friction coefficient's shift each fit
needed:
''')

code(r'''
damping_runs = load(Path(current_dir) / "damping_law.json")
if damping_runs is not None:
    rows = []
    for run in damping_runs["sessions"]:
        what = run["outside"][0] if run["outside"] else run["laws"]["bar_damping"] + " damping"
        rows.append({"seed": run["seed"], "hidden": what,
                     **{f"{k}: residual / noise": v for k, v in run["residual_over_noise"].items()},
                     **{f"{k}: friction shift (SE)": v for k, v in run["friction_shift_se"].items()}})
    display(pd.DataFrame(rows).set_index("seed").round(2))
else:
    print("data/sweep/current/damping_law.json is not there (data/README.md names its command)")
''')

md(r'''
Noise-free, on the quadratic dampings the linear candidate leaves 0.20-0.28 of the noise and needs
the friction 3.6-5.7 standard errors low; with the drag it leaves 0.02-0.15 and needs 0.1-1.6. On
the linear and anisotropic dampings the drag changes nothing, and on the slips nothing either: a
drag on the bar cannot take up a slip's loss at the hands (they still need 4.0-8.6 standard errors
less friction). So the drag would take from the friction check exactly what it should. Adopting it
changes every damping fit: the calibration splits must be diagnosed again with it, `FRICTION_DEFICIT`
and `NULL_SCALE` chosen on them, and a new test split run.

**The drag as the candidate, on the first calibration split.** Tried so on the first 19 sessions,
the mixed candidate lost two real dampings: its viscous and quadratic terms trade off over the
speeds a swing reaches, so a quadratic damping was fitted with viscous terms a little below zero
(-7.8 and -5.3 N s/m, with +29.6 N s^2/m^2 of drag), and the physical test of the time, each
coefficient at least two standard errors above zero, called that a bar feeding energy in. What
physics forbids is the *sum* feeding energy in. The test now judges a damping by its work along the
fitted motion (`gymbar.analysis.fitting.damping_work`, checked against the generated code's energy
to 1e-4): along each of the bar's axes, the energy it takes out over the trials may fall below zero
by no more than two of its standard errors, and must exceed two on one of them. For the anisotropic
law, one coefficient per axis, this is the old test exactly. The whole first calibration split,
diagnosed again with the mixed candidate and that test (`data/sweep/current/calibration_mixed.json`,
beside the same split with the linear candidate, `calibration_nine.json`):
''')

code(r'''
mixed = load(Path(current_dir) / "calibration_mixed.json")
if mixed is not None and nine["calibration"] is not None:
    lin = {rec["seed"]: rec for rec in nine["calibration"]["cases"] if "error" not in rec}
    same = sum(lab_sweep.verdict_text(rec) == lab_sweep.verdict_text(lin[rec["seed"]]) for rec in mixed["cases"] if rec["seed"] in lin)
    print(f"verdicts as with the linear candidate: {same} of {len(mixed['cases'])} sessions")
    rows = []
    for rec in mixed["cases"]:
        if rec["hidden"] != ["bar_damping"]:
            continue
        fit_ = next(c for c in rec["candidates"] if c["cause"] == "bar_damping")
        old = lin[rec["seed"]]
        rows.append({"seed": rec["seed"], "law": rec["laws"]["bar_damping"], "signature": rec["signature_over_noise"],
                     "named (mixed)": lab_sweep.verdict_text(rec), "named (linear)": lab_sweep.verdict_text(old),
                     **{f"{k} ({u})": fit_["parameters"][k] for k, u in
                        zip(fitting.MIXED_DAMPING.names, fitting.MIXED_DAMPING.units)},
                     "friction shift (SE), mixed": rec["parameters"]["hand.friction_coefficient"]["shift_se"],
                     "linear": old["parameters"]["hand.friction_coefficient"]["shift_se"]})
    display(pd.DataFrame(rows).set_index("seed").round(1))
    display(pd.DataFrame({"linear candidate": friction_by_damping_law(nine["calibration"]),
                          "mixed candidate": friction_by_damping_law(mixed)}).T
            .rename_axis("first calibration split, friction shift (SE): sessions, range"))
else:
    print("data/sweep/current/calibration_mixed.json is not there (data/README.md names its command)")
''')

md(r'''
Every session keeps its verdict, every damping is named, and the quadratic dampings no longer lean
on the hands: the largest friction deficit of a vocabulary session falls from 5.2 to 2.5 standard
errors. The fitted terms lean the way the hidden laws do: the three quadratic dampings put their
loss in the drag (16-101 N s^2/m^2, viscous terms -7.8 to +3.5 N s/m), the linear and anisotropic
ones in the viscous terms (15-47 N s/m, drag -7.9 to +17.7 N s^2/m^2), though no one number tells
the two kinds apart.

That candidate, though, holds every law the lab's bar damping had (linear, anisotropic, quadratic):
tested on such sessions it would meet its own formula, which is what the lab exists to prevent. So
the lab's bar got a law outside it, a dry friction in the bar's fittings that grows with the load
they carry (`gymbar.lab.effects.FittingsFriction`: it does not vanish at low speed as a drag does,
and it follows the bar's load), and two new calibration splits draw it among the others
(`--split calibration3`, seeds 170000+, and `--split calibration4`, seeds 190000+); the splits
made before keep their cases.

**The candidate adopted, and the friction check made stricter.** Both new splits were diagnosed with
the mixed candidate (`calibration3_mixed.json`, 54 sessions, and `calibration4_mixed.json`, 104
sessions with the test split's composition; `data/README.md` names the code and the command). The
friction shift each final model needed, by the loss the session hides, on the three splits
diagnosed with the mixed candidate; then each split's figures as run (`FRICTION_DEFICIT` 6) and
replayed with other values of it (`gymbar.analysis.diagnosis.replay`; the friction check changes
only the flag, so every record replays):
''')

code(r'''
def replayed_now(sw, **rules):
    """The records of a split diagnosed with the mixed candidate, through the rules of its code (each
    at the null scale it was judged by; without SECOND_HELD, which came after; ``rules``: other
    thresholds, as `dg.replay` takes them, ``second_held=dg.SECOND_HELD`` today's rules); the
    records that cannot be replayed are left out."""
    done = [rec for rec in sw["cases"] if "error" not in rec]
    got = [(rec, dg.replay(rec, pooled_scale=rec["first_round"]["scale"], **{**NO_HELD, **rules})) for rec in done]
    return [{**rec, **v} for rec, v in got if v is not None]

mixed_splits = {name: load(Path(current_dir) / f"{name}_mixed.json") for name in ("calibration", "calibration3", "calibration4")}
if any(sw is not None for sw in mixed_splits.values()):
    shifts = pd.concat([friction(sw).assign(split=name) for name, sw in mixed_splits.items() if sw is not None])
    # which loss a session hides, for the friction check: a kind of bar damping, a slip, or neither
    shifts["hidden"] = (shifts["damping law"] + " bar damping").fillna(shifts["group"].replace("vocabulary", "other vocabulary"))
    display(shifts.groupby(["hidden", "split"])["friction shift (SE)"].agg(["count", "min", "median", "max"]).round(1))
    rows = {}
    for name, sw in mixed_splits.items():
        if sw is None:
            continue
        done = [rec for rec in sw["cases"] if "error" not in rec]
        rows[(name, "as run: 6")] = summary_row(lab_sweep.summarize(done))
        for fd in (2.5, 3.0, 4.0, 4.5, 5.0):
            recs = replayed_now(sw, friction_deficit=fd)
            label = f"replayed: {fd:g}" + (" (the diagnosis)" if fd == dg.FRICTION_DEFICIT else "")
            rows[(name, label)] = {**summary_row(lab_sweep.summarize(recs)), "not replayable": len(done) - len(recs)}
    display(pd.DataFrame(rows).T.rename_axis(["split", "FRICTION_DEFICIT"]).fillna(""))
else:
    print("the *_mixed.json sweeps are not there (data/README.md names their commands)")
''')

md(r'''
The fittings' dry friction, the law outside the candidate, is named as a bar damping on most
sessions and needs *more* friction at the hands, not less (the hands' Coulomb friction grows with
the load too and takes what the drag cannot). No `none` or vocabulary session named right needed
more than 2.7 standard errors less friction; three misnamed ones needed 4.0 (190066, a spine named a
pull), 5.5 (190058, an active ramp named nothing) and 6.9 (190085, a pull and a spine named as the
spine), the last two flagged by a structure test anyway. The slips at a signature of 2 or more
needed 4.8 to 17.6. Every value from 4.0 to 4.5 gives the same verdicts on the three splits; 5 and
6 leave the slip 190101 (-4.8) unflagged. `FRICTION_DEFICIT` is therefore 4.5, in the gap between
4.0 and 4.8, and the mixed candidate is `CANDIDATES["bar_damping"]` (`fitting.MIXED_DAMPING`; the
linear one stays as a what-if, `fitting.ANISOTROPIC_DAMPING`). The largest margin of a `none`
session's physical candidate on the new splits is 1.09 times the null's distance to its 99 %
quantile (a stiffening shoulder, 190009), below `NULL_SCALE` (1.9), which stays. These are
calibration figures, chosen on the records they are shown on; the split of seeds 150000+ above
ran with the linear candidate and `FRICTION_DEFICIT` 6. The rules as they are now were measured on
a new test split, run once with them frozen: the next section.
''')

md(r'''
### Blind, on seeds 210000 and up: the mixed damping candidate

The test split of seeds 210000 and up (now `development7`) is drawn by the plan of the calibration
split of seeds 190000 and up (the bar's dry friction among the lab's damping laws), on seeds no
rule was chosen on. It ran once on the code of `84109f5` (the mixed damping candidate,
`FRICTION_DEFICIT` 4.5, every other rule as on seeds 150000 and up), and its figures were printed
before any of its records was read. Beside it: the split of seeds 150000 and up, blind for the
rules before the drag (now `development6`), and the calibration split of seeds 190000 and up with
the rules of `84109f5` replayed on it, which is where `FRICTION_DEFICIT` was chosen and so no test
figure.
''')

code(r'''
def blind_report(columns, sw, label):
    """A blind split's figures beside others (`columns`: (name, records or None) pairs), then what the
    split `sw` (called `label`) did outside the vocabulary, its flags inside it and its friction shifts."""
    display(pd.DataFrame({name: blind_row(lab_sweep.summarize(recs)) for name, recs in columns if recs is not None}))
    print(f"{label}, outside the vocabulary:")
    outside_by_kind(sw)
    inside_flagged_by_verdict(sw)
    ft = friction(sw)
    for group in ("hand_slip", "none", "vocabulary"):
        v = ft.loc[ft.group == group, "friction shift (SE)"]
        print(f"friction shift (SE), {group}: {len(v)} sessions, {v.min():.1f} to {v.max():.1f}, median {v.median():.1f}")


if former7 is not None:
    cal4 = mixed_splits.get("calibration4")
    blind_report((("seeds 150000+, linear candidate (blind then)", former6["cases"] if former6 else None),
                  ("seeds 190000+, calibration (its rules replayed)", replayed_now(cal4) if cal4 else None),
                  ("seeds 210000+, test then (blind)", former7["cases"])), former7, "seeds 210000+")
    print(f"FRICTION_DEFICIT: {dg.FRICTION_DEFICIT:g}")
    wrong_at_2(former7)
else:
    print("data/sweep/development7.json is not there (gymbar sweep --split development7)")
''')

md(r'''
What the rules of `84109f5` did on seeds no rule was chosen on:

* **no false alarm in 20 `none` sessions**, for the fourth blind split running;
* **right at a signature of twice the noise or more: 55 of 60** (0.92 [0.82, 0.96]), against the
  goal of 95 %, which stays unmet. The five misses are of the kinds the calibration splits showed
  (their "Findings"): three two-effect sessions whose second effect was missed or named as the
  other shoulder effect (210083 and 210089, a stiffening and a pull named as the pull alone; 210090,
  a stiffening and a spine named as the spine and a pull), one whose pull was missed behind the
  spine and flagged (210091), and a spine with a false second pull (210076). Two effects were named
  in full in 8 of 12 sessions, against 5 of 12 on each of the earlier splits: a draw of twelve
  sessions moves that much, so this is not yet a gain;
* **outside the vocabulary, flagged at a signature of twice the noise or more: 9 of 9** (1.00 [0.70,
  1.00]), against the goal of 90 %. Every knee bend and every hand slip was flagged; the one elbow
  not flagged had a signature of 1.8 (210096, named a bar damping). The four slips needed the hands'
  friction 4.9 to 16.3 standard errors below its measurement, all beyond `FRICTION_DEFICIT` 4.5, the
  mildest by only 0.4: a slip a little milder would pass unseen, as on seeds 150000 and up, and the
  interval, from nine sessions, is wide;
* **flagged `unexplained` inside the vocabulary: 1 of 92** (0.01 [0.00, 0.06]), against the goal of
  5 %: none of the 83 sessions whose causes were right, and one of the nine whose causes were wrong
  (210091, where the flag was due). No `none` or vocabulary session needed more than 3.2 standard
  errors less friction than measured.

The calibration split drawn by the same plan (seeds 190000 and up, middle column) was right at a
signature of twice the noise on 49 of 60; the test split's 55 of 60 lies within its interval, and
the two intervals overlap widely: the figures of one draw of 104 sessions say no more than their
intervals.
''')

md(r'''
### `SECOND_HELD`: a held-back second named by the structure it removes

On seeds 210000 and up, four of the five misses at a signature of twice the noise or more were
two-effect sessions whose second effect was not named or not chosen. In three of them the true
second passed its null on top of the first cause and was held back: by `SECOND_RETAIN` (210089,
210091) or by the structure test, the first cause having left little structure to remove (210083);
in the fourth a false second gained more than the true one (210090). The earlier section on
`below_retain` found the structure such a held-back candidate removes useless for telling true
seconds from false, but on records of older fits (five pulses, the linear damping candidate). Read
again on the records of today's fits, the two calibration splits of the lab with the bar's dry
friction (seeds 170000 and up and 190000 and up, 158 sessions, `*_mixed.json`): every held-back
candidate, whether it was a hidden effect, and the share of the first cause's structure its
extended model keeps (`dg._held_seconds` reads the same entry):
''')

code(r'''
def held_moves(sw, share):
    """The sessions of a split whose causes move when SECOND_HELD is `share` instead of off (the
    rules of its code otherwise): (seed, right now, the verdict now)."""
    off = {rec["seed"]: rec for rec in replayed_now(sw)}
    on = {rec["seed"]: rec for rec in replayed_now(sw, second_held=share)}
    return [(seed, lab_sweep.judge(r["kind"], r["hidden"], r["causes"], r["unexplained"])["correct"],
             lab_sweep.verdict_text(r))
            for seed, r in on.items() if seed in off and sorted(r["causes"]) != sorted(off[seed]["causes"])]


calibration_held = [mixed_splits[name] for name in ("calibration3", "calibration4") if mixed_splits.get(name)]
if calibration_held:
    held_tab = pd.concat([held_back(sw, measured=True) for sw in calibration_held])
    display(held_tab.groupby("a hidden effect")["structure kept"].agg(["count", "min", "median", "max"]).round(2))
    display(held_tab.sort_values("structure kept").round(2))
    rows = {}
    for share in (None, 0.3, 0.35, 0.4, dg.SECOND_HELD, 0.5, 0.6):
        for name in ("calibration3", "calibration4"):
            sw = mixed_splits.get(name)
            if sw is None:
                continue
            recs = replayed_now(sw, second_held=share)
            label = "off" if share is None else f"{share:g}" + (" (the diagnosis)" if share == dg.SECOND_HELD else "")
            rows[(name, label)] = summary_row(lab_sweep.summarize(recs))
    display(pd.DataFrame(rows).T.rename_axis(["split", "SECOND_HELD"]))
else:
    print("data/sweep/current/calibration3_mixed.json and calibration4_mixed.json are not there (data/README.md names their commands)")
''')

md(r'''
Here, unlike on the older records, the structure does tell them apart, if not perfectly: of the six
held-back candidates that were a hidden effect, four kept at most 0.40 of the first cause's
structure (a stiffening after a pull, a pull after a spine: the two-effect sessions' commonest
misses); of the seventeen that were not, one kept 0.35 (a pull on top of a single stiffening,
170023) and the others 0.50 and up. `SECOND_HELD` = 0.45 lies in the middle of that gap: a
candidate held back by `SECOND_RETAIN` alone is named second all the same when its extended model
keeps at most 0.45 of the structure the first cause left. On the two calibration splits that makes
four verdicts right and one wrong, with no false alarm; any value above 0.40 up to 0.50 does the
same there, and 0.35 makes two right and none wrong. It was frozen, with every other rule, before the test split of seeds 230000
and up was run. The same replay on the first calibration split with the mixed candidate (seeds
10000 and up, not used for this choice) and on the former test split of seeds 210000 and up (whose
misses prompted the look: read, so no blind figure):
''')

code(r'''
for name, sw in (("calibration (10000+), mixed candidate", mixed_splits.get("calibration")),
                 ("former test (210000+)", former7)):
    if sw is None:
        continue
    moved = held_moves(sw, dg.SECOND_HELD)
    print(f"{name}: verdicts that move with SECOND_HELD {dg.SECOND_HELD:g}: "
          + ("; ".join(f"{seed} now {'right' if ok else 'wrong'} ({v})" for seed, ok, v in moved) or "none"))
''')

md(r'''
The replay reads each second's structure test off its record; a full run draws its own nulls and,
since `REFIT_MARGIN`, may fit the first cause again before its second round, which no replay can
do. So both calibration splits of the current lab (seeds 170000 and up, 190000 and up) were run
again whole on the test split's code (`data/sweep/current/calibration3_current.json`,
`calibration4_current.json`; data/README.md names the commands, 40 and 60 minutes on two cores):
for each, its records as the code of the choice made them, those records replayed under today's
rules, and today's code run in full, then the sessions whose verdicts differ:
''')

code(r'''
# the two calibration splits run in full on today's code (read here, and by the last sections)
current_now = {name: load(Path(current_dir) / f"{name}_current.json") for name in ("calibration3", "calibration4")}
current_runs = list(current_now.values())


def three_ways(name):
    """A calibration split's records as made (code eb9cb97), replayed under today's rules, and run
    again in full on today's code (``{name}_current.json``): the summary of each, and the sessions
    whose verdicts differ between them."""
    now, made_sw = current_now[name], mixed_splits.get(name)
    if now is None or made_sw is None:
        print(f"data/sweep/current/{name}_current.json is not there (data/README.md names its command)")
        return
    made = {rec["seed"]: rec for rec in made_sw["cases"]}
    replay_now = {rec["seed"]: rec for rec in replayed_now(made_sw, second_held=dg.SECOND_HELD)}
    full = {rec["seed"]: rec for rec in now["cases"]}
    display(pd.DataFrame({"as made (code eb9cb97)": summary_row(lab_sweep.summarize(list(made.values()))),
                          "replayed, today's rules": summary_row(lab_sweep.summarize(list(replay_now.values()))),
                          "run in full, today's code": summary_row(lab_sweep.summarize(list(full.values())))},
                         ).T.rename_axis(name))
    rows = []
    for seed, rec in full.items():
        verdicts = {"as made": made[seed], "replayed": replay_now.get(seed), "run in full": rec}
        texts = {k: (lab_sweep.verdict_text(v) if v is not None else "(not replayable)") for k, v in verdicts.items()}
        if len(set(texts.values())) > 1:
            refit = ((rec.get("second_round") or {}).get("first_refit") or {}).get("refitted", False)
            rows.append({"seed": seed, "hidden": rec["effect"], **texts, "first cause fitted again": refit,
                         "right in full": lab_sweep.judge(rec["kind"], rec["hidden"], rec["causes"], rec["unexplained"])["correct"]})
    display(pd.DataFrame(rows).set_index("seed") if rows else "every verdict the same three ways")


for name in ("calibration3", "calibration4"):
    three_ways(name)
''')

md(r'''
On seeds 170000 and up the full run agrees with the replay in every session but one, and there
the difference is the refit's: in 170041 (a spine alone) the spine's model fitted again from the
pull's point left the pull nothing to gain, and the false second the replay keeps is gone.
`SECOND_HELD`'s moves on this split (right in 170045 and 170047, wrong in 170023, a pull named on
top of a single stiffening) happen in the full run as in the replay. On seeds 190000 and up the
two differ in two sessions, both by the refit. In 190079 (a spine alone) it is 170041 again: the
spine's model fitted again from the pull's point went from 1.59 to 1.07 noise units, and on top of
that fit the pull gained 0.008, below its threshold of 0.020, where it had gained 0.057 on the
first fit; the false second is gone. In 190091 (a pull and a spine) the refit moved the spine's
model by a tenth of a percent (from the damping's point), and on top of it the second round's pull
*diverged* in one held-out trial (swing 3 predicted at 10.4 mm against 2.5 mm for the others): a
held-out gain of -0.95, decided by one failed fold, and so no second is named where the records as
made named a false one (a stiffening). Both are wrong; the full run's miss is a failed fit taken as
a verdict, which the first round guards against (the trimmed statistic, above) and the second does
not yet. (Judged by its trimmed gain, 0.019 against a null of 0.007, the pull would still be held
back by `SECOND_RETAIN`: it keeps 0.03 of the 0.55 it gained alone.) The split's other three rows
differ only from the records as made, the same in the replay and in full: `SECOND_HELD` named the
true second in 190083 and 190085, and the friction check (`FRICTION_DEFICIT`, 4.5 SE now, 6 then)
flagged the grip's slip in 190101. In none of the 30 sessions
with nothing hidden was a cause named. These are calibration splits, not blind ones: the rules were
chosen on them.
''')

md(r'''
### Blind, on seeds 230000 and up: `SECOND_HELD`

The test split of seeds 230000 and up (now `development8`) was drawn by the same plan (the bar's
dry friction among the lab's damping laws), on seeds no rule was chosen on. It ran once on the code
of `1b87c4d` (every rule as on seeds 210000 and up, and `SECOND_HELD` 0.45), and its figures were
printed before any of its records was read. Beside it: the split of seeds 210000 and up, blind for the rules before
`SECOND_HELD` (now `development7`), and the two calibration splits of the same lab with today's
rules replayed on them, where `SECOND_HELD` was chosen and so no test figure.
''')

code(r'''
def held_named(sw):
    """The seconds a split's diagnosis named by SECOND_HELD (held back by SECOND_RETAIN, named all the
    same): (seed, cause, whether it was a hidden effect)."""
    return [(rec["seed"], c["cause"], c["cause"] in rec["hidden"]) for rec in sw["cases"] if "error" not in rec
            for c in (rec.get("second_round") or {}).get("candidates") or []
            if c["cause"] in rec["causes"][1:] and c["cause"] in dg._held_seconds([c])]


def print_held_named(sw):
    print("named second by SECOND_HELD: " + (", ".join(f"{seed} {cause} ({'a hidden effect' if hid else 'not hidden'})"
                                                       for seed, cause, hid in held_named(sw)) or "none"))


if former8 is not None:
    now = {name: replayed_now(mixed_splits[name], second_held=dg.SECOND_HELD) if mixed_splits.get(name) else None
           for name in ("calibration3", "calibration4")}
    blind_report((("seeds 170000+, calibration (1b87c4d's rules replayed)", now["calibration3"]),
                  ("seeds 190000+, calibration (1b87c4d's rules replayed)", now["calibration4"]),
                  ("seeds 210000+, without SECOND_HELD (blind then)", former7["cases"] if former7 else None),
                  ("seeds 230000+, test then (blind)", former8["cases"])), former8, "seeds 230000+")
    print_held_named(former8)
    wrong_at_2(former8)
else:
    print("data/sweep/development8.json is not there (gymbar sweep --split development8)")
''')

md(r'''
What the rules of `1b87c4d` did on seeds no rule was chosen on:

* **no false alarm in 20 `none` sessions**, for the fifth blind split running;
* **right at a signature of twice the noise or more: 50 of 59** (0.85 [0.73, 0.92]), against the
  goal of 95 %, which stays unmet, and below the 55 of 60 of the split before (0.92 [0.82, 0.96]):
  the two intervals overlap widely, and the two calibration splits with those rules replayed
  were right on 26 of 31 and 51 of 60 (0.84 and 0.85), as here. `SECOND_HELD` moved three verdicts here: two right (230085 and 230091, a pull under
  a bending spine, named in full) and one wrong (230063, a single pull given a false second
  stiffening); without it the split would have been right on 49 of 59. Four of the nine misses are
  false seconds on a single effect (a stiffening or a pull on top of a spine or a pull), four are
  two-effect sessions named as one of their effects (a damping under a spine, twice; a stiffening
  under a pull, twice), and one pull was named a stiffening (230053, at 2.2);
* **one diagnosis crashed** on the run: on 230075 (a spine, filtered at 9.3 Hz) the damping
  candidate's last Jacobian held a column that was not finite, and the cross-validation's least
  squares raised. The Jacobian now takes a backward difference where a forward step fails
  (`8a3ba77`), and the case was run again with that change alone (`gymbar sweep` resumes only the
  failed case): a spine with a false second stiffening, wrong. The other 103 records were made
  before the change; it alters a Jacobian only where a column was not finite, which a fit that went
  on could still have met mid-way, so they are the frozen code's records, not the mended code's;
* **outside the vocabulary, flagged at a signature of twice the noise or more: 10 of 10** (1.00
  [0.72, 1.00]), against the goal of 90 %; the one elbow not flagged had a signature of 1.3;
* **flagged `unexplained` inside the vocabulary: 4 of 92** (0.04 [0.02, 0.11]), two of them on
  sessions whose causes were wrong.

So the rule did on blind data what it did on calibration, a small net gain on two-effect sessions
bought with a false second now and then, and the figure that matters most here is still short of
its goal by more than one draw's luck: the misses are second-round decisions that neither the gain
nor the structure tests tell apart on these trials.
''')

md(r'''
### `REFIT_MARGIN`: the first cause's model fitted again before its second round

On seeds 230000 and up, four of the nine misses at a signature of twice the noise or more were a
false second on a single effect. In three of them (230072, 230075 and 230077, a spine alone) every
second-round candidate gained alike on top of the spine: a damping, a stiffening and a pull each
took 0.14 to 0.27 off the held-out error, which no one law would do. The spine's model had been
fitted once, from the base fit's point, and it had converged in a poorer minimum. Each second-round
model, with more freedom, left that minimum, and its "gain" was the escape, not its law. Fitted
again from a second-round model's point (that model's shared parameters and initial states, the
added cause dropped), the spine's model reaches the lower minimum by itself.

So the diagnosis now does this before each second round is judged (`dg._refit_first`): the first
cause's model is fitted again from every second-round model's point. If one of these fits ends with
a cost more than `REFIT_MARGIN` (0.1 %) lower, it replaces the first cause's fit, and the second
round is run again on top of it (`second_round.first_refit` records each start's RMS, and the new
fit's structure, which the second round's structure tests use). No threshold was chosen for it:
the margin only keeps a rounding-sized change from deciding. Here are the sessions whose misses
prompted it, with a true two-effect session and two earlier false seconds, run again on this code.
They are read sessions, not a blind test (`tools/rerun_cases.py`, a few minutes a session):
''')

code(r'''
def refit_rows(rows):
    """Sessions diagnosed again on today's code: the verdict of the committed record, today's, and
    the first cause's model fitted again (RMS in noise units, before and after) where it was."""
    out = []
    for row in rows:
        after = row["after"]
        fr = (after.get("second_round") or {}).get("first_refit") or {}
        out.append({"seed": row["seed"], "hidden": " + ".join(row["hidden"]) or row["kind"],
                    "signature": row["signature_over_noise"],
                    "named before": lab_sweep.verdict_text(row["before"]),
                    "right before": row["before"]["correct"],
                    "named now": lab_sweep.verdict_text(after), "right now": after["correct"],
                    "first RMS": fr.get("rms_before"), "refitted RMS": fr.get("rms") if fr.get("refitted") else None})
    return pd.DataFrame(out).set_index("seed")


rerun_refit = load(Path(current_dir) / "rerun_refit.json")
if rerun_refit is not None:
    display(refit_rows(rerun_refit["sessions"]).round(3))
else:
    print("data/sweep/current/rerun_refit.json is not there (data/README.md names its command)")
''')

md(r'''
Each of the five spines alone given a false second is now named the spine alone: fitted again from
a second-round model's point, its first fit fell from 0.50 to 0.35, 0.51 to 0.36, 1.16 to 1.04,
1.22 to 1.01 and 1.60 to 1.07 noise units, and against that fit no candidate passed the second
round's tests. The true stiffening under a spine (230084) stays named: its first fit moved a little
(0.515 to 0.510) and the stiffening's gain was its own. What `REFIT_MARGIN` cannot mend is a false
second that gains on top of a first fit that *is* at its best (230063, a pull given a stiffening),
or a second effect whose gain the first cause's model takes (a damping under a spine, a stiffening
under a pull).

### Blind, on seeds 250000 and up: the diagnosis before `KEY_FIRST`

The test split of seeds 250000 and up (now `development9`) was drawn by the same plan, on seeds no
rule had been chosen on. It ran once on the code of `1618047` (every rule as on seeds 230000 and up, and the first cause's
model fitted again before its second round), and its figures were printed before any of its
records was read. Beside it, the split of seeds 230000 and up, blind for the code before
`REFIT_MARGIN` (now `development8`). The calibration splits cannot be replayed with the new rule:
it is a fit, not a threshold on recorded numbers.
''')

code(r'''
def refitted(sw):
    """The sessions of a split whose first cause's model was fitted again before its second round:
    what was hidden, the verdict, and the RMS (noise units) before and after."""
    rows = [{"seed": rec["seed"], "hidden": rec["effect"], "signature": rec["signature_over_noise"],
             "first cause": rec["second_round"]["given"][0], "first RMS": fr["rms_before"], "refitted RMS": fr["rms"],
             "named": lab_sweep.verdict_text(rec), "right": rec["correct"]}
            for rec in sw["cases"] if "error" not in rec
            for fr in [((rec.get("second_round") or {}).get("first_refit") or {})] if fr.get("refitted")]
    return pd.DataFrame(rows).set_index("seed") if rows else None


if former9 is not None:
    blind_report((("seeds 230000+, before REFIT_MARGIN (blind then)", former8["cases"] if former8 else None),
                  ("seeds 250000+, test then (blind)", former9["cases"])), former9, "seeds 250000+")
    print_held_named(former9)
    tab = refitted(former9)
    print(f"first causes' models fitted again before the second round: {0 if tab is None else len(tab)}")
    if tab is not None:
        display(tab.round(3))
    wrong_at_2(former9)
else:
    print("data/sweep/development9.json is not there (gymbar sweep --split development9)")
''')

md(r'''
What the rules of `1618047` did on seeds no rule was chosen on:

* **no false alarm in 20 `none` sessions**, for the sixth blind split running;
* **right at a signature of twice the noise or more: 56 of 60** (0.93 [0.84, 0.97]), against the
  goal of 95 %, which stays unmet by one session, and against 50 of 59 on the split before. Every
  single effect at that signature was named right (48 of 48); the four misses are all two-effect
  sessions named as one of their effects (250080: a damping and a stiffening named a pull; 250082:
  a damping under a spine; 250087: a damping under a pull; 250089: a pull under a stiffening). The
  first cause's model was fitted again in nine sessions, and all nine were named right;
* **outside the vocabulary, flagged at a signature of twice the noise or more: 6 of 9** (0.67
  [0.35, 0.88]), against the goal of 90 %, where the split before flagged 10 of 10: two elbows
  (250097, at 3.2, nothing named; 250098, at 4.1, a pull named) and a slip whose grip needed its
  friction only 3.8 standard errors below its measurement (250102, `FRICTION_DEFICIT` is 4.5) went
  unflagged. None of the three had its first cause's model fitted again (two had no cause named
  at all), so the refit did not make these misses; the tests that flag them are as before, and
  these three left little the base model's nuisances cannot absorb (residual signatures of 0.25,
  0.38 and 0.08 of the noise);
* **flagged `unexplained` inside the vocabulary: 2 of 92** (0.02 [0.01, 0.08]).

So the refit did on blind data what it did on the read sessions: the false seconds on a single
effect are gone. What is left at twice the noise is the second effect of a pair, which the first
cause's model takes up or which keeps too little of its gain on top of it, and, outside the
vocabulary, elbows and slips mild enough to pass every test.
''')

md(r'''
### What the damping's physical test saves, and what it costs

In one of the four misses above (250082, a damping under a spine) the hidden damping's candidate
gained beyond its null on the base model and was turned away by the physical test (a bar damping
must take energy out of the swing, `dg._physical`): the lab's dry friction in the bar's fittings,
fitted by the viscous-and-drag candidate, took a drag below zero (a force that levels off with
speed: +54 N s/m horizontally, -7 N s/m vertically and -19 N s^2/m^2 of drag), and as the drag's
|v| couples the axes, along the vertical the fitted force fed energy in. Would a looser test name
more real dampings than false ones? On the five splits of the lab with that
friction (seeds 170000 and up, records as their code made them), every session whose damping
candidate gained beyond its null in the first round (`dg.deciding_gain`), by whether a damping was
hidden:
''')

code(r'''
def damping_beyond(sw):
    """The sessions of a split whose bar-damping candidate gained beyond its first-round threshold
    (`dg.deciding_gain`): what was hidden, whether a damping was, whether the physical test passed it,
    and the verdict."""
    rows = []
    for rec in sw["cases"]:
        c = next(c for c in rec["candidates"] if c["cause"] == "bar_damping")
        gain, threshold = dg.deciding_gain(c, rec)
        if gain > threshold:
            rows.append({"seed": rec["seed"], "hidden": rec["effect"],
                         "a damping hidden": "bar_damping" in rec["hidden"], "physical": c["physical"],
                         "gain": gain, "threshold": threshold, "verdict": lab_sweep.verdict_text(rec),
                         "right": rec["correct"]})
    return pd.DataFrame(rows)


dry_friction = [("calibration3", mixed_splits.get("calibration3")), ("calibration4", mixed_splits.get("calibration4")),
                ("development7", former7), ("development8", former8), ("development9", former9)]
beyond = pd.concat([damping_beyond(sw).assign(split=name) for name, sw in dry_friction if sw is not None])
display(pd.crosstab(beyond["a damping hidden"], beyond["physical"], margins=True))
print("where no damping was hidden, the candidate beyond its null came with:")
display(beyond[~beyond["a damping hidden"]]["hidden"].value_counts())
print("hidden dampings turned away by the physical test:")
display(beyond[beyond["a damping hidden"] & ~beyond["physical"]]
        .drop(columns=["a damping hidden", "physical"]).set_index("seed").round(3))
''')

md(r'''
The test does far more good than harm. Where no damping was hidden, the candidate gained beyond
its null in 42 sessions, 39 of them with a pull or a spine hidden (a time profile that a damping
partly mimics), and the physical test turned away 41: without it, each could have been a damping
named falsely. The one it let through (210096, outside the vocabulary) was named a damping. Where a damping was hidden it gained beyond its null in 80 sessions and
the test turned away 6, three of which were named right all the same (by the second round, whose
fit on top of the first cause was physical). A looser test would buy back at most three verdicts
and risk forty. What the model seemed to lack here is a candidate of the dry friction's form (a
force that levels off with speed); the drag stands in for it, and on the vertical it does so
badly. The next section tries one.
''')

md(r'''
### A candidate with a dry friction: tried, not adopted

The core has the law (`ModelOptions(bar_damping="dry")`: the mixed candidate's viscous and
quadratic terms plus a dry friction of constant magnitude against the bar's velocity,
$-F_d\,\mathbf v/\sqrt{|\mathbf v|^2 + v_d^2}$ with $v_d$ = 0.05 m/s; its work per newton is a
fourth column of `fitting.bar_work_basis`, tested against the generated code's own energy) and
the candidate (`fitting.DRY_DAMPING`). The lab's friction is not of this form: it grows with the
load on the fittings and its smoothing speed is drawn per session. Eighteen read sessions were
diagnosed again with it as the damping candidate, the rest of the rules as they are: the seven
whose hidden dry friction was missed at a signature of 2 and more in the five splits above, three
it was named in, two other dampings, three sessions with nothing hidden and one of each other
single effect (`data/sweep/current/dry_damping.json`; data/README.md names the command). The
first-round damping candidate before (the mixed candidate, as the committed record has it) and
after, with the shift of the hands' friction it needed:
''')

code(r'''
dry_runs = load(Path(current_dir) / "dry_damping.json")
if dry_runs is not None:
    # the committed record of each session, from the five splits of the lab with the dry friction
    records = {rec["seed"]: rec for _, sw in dry_friction if sw is not None for rec in sw["cases"]}
    FRICTION = "hand.friction_coefficient"

    def first_damping(rec):
        """the first-round bar-damping candidate's gain, threshold, physical test, friction shift (SE)
        and dry term (N; None for the mixed candidate) of a record"""
        c = next(c for c in rec["candidates"] if c["cause"] == "bar_damping")
        gain, threshold = dg.deciding_gain(c, rec)
        return gain, threshold, c["physical"], c["shifts_se"][FRICTION], c["parameters"].get("damping_dry")

    rows = []
    for run in dry_runs["sessions"]:
        old, new = records[run["seed"]], {**records[run["seed"]], **run["after"]}
        g0, t0, p0, f0, _ = first_damping(old)
        g1, t1, p1, f1, dry = first_damping(new)
        rows.append({"seed": run["seed"], "hidden": old["effect"], "damping law": old["laws"].get("bar_damping", ""),
                     "gain mixed": g0, "gain dry": g1, "threshold dry": t1, "physical mixed": p0, "physical dry": p1,
                     "friction shift mixed (SE)": f0, "friction shift dry (SE)": f1, "F_d (N)": dry,
                     "verdict mixed": lab_sweep.verdict_text(old), "verdict dry": lab_sweep.verdict_text(new),
                     "right": new["correct"]})
    dry_table = pd.DataFrame(rows).set_index("seed")
    display(dry_table.round(3))
    same = (dry_table["verdict mixed"] == dry_table["verdict dry"]).sum()
    print(f"verdicts unchanged: {same} of {len(dry_table)}; right with the mixed candidate "
          f"{sum(records[s]['correct'] for s in dry_table.index)}, with the dry one {int(dry_table['right'].sum())}")
    print(f"dry term fitted below zero in {(dry_table['F_d (N)'] < 0).sum()} of {len(dry_table)} sessions")
    fit = dry_table[dry_table["damping law"] == "fittings"]
    nothing = dry_table[dry_table["hidden"] == "none"]
    for name in ("mixed", "dry"):
        shift = fit[f"friction shift {name} (SE)"]
        print(f"the lab's dry friction hidden, {name} candidate: the hands' friction more than 3 SE above its "
              f"measurement in {(shift > 3).sum()} of {len(fit)} sessions (median {shift.median():+.1f} SE); "
              f"nothing hidden: {nothing[f'friction shift {name} (SE)'].min():+.1f} to "
              f"{nothing[f'friction shift {name} (SE)'].max():+.1f} SE")
else:
    print("data/sweep/current/dry_damping.json is not there (data/README.md names its command)")
''')

md(r'''
No verdict's correctness changed: the seven misses stay misses and nothing right was lost
(250033 lost its `unexplained` flag, which does not enter correctness). Two things in the table
say why. The dry term is hardly a new direction over these swings: fitted alongside the viscous
and quadratic terms it trades against them (below zero in half the sessions, above in the
others, the viscous and quadratic terms moving the other way), and the first-round gains of the
single dampings move by a few thousandths to three hundredths; where another effect was hidden
with the damping (250087, 210081) the larger model lost gain on held-out trials. And where the
lab's dry friction was hidden, both candidates mostly leave the hands' friction several standard
errors above its measurement, where with nothing hidden it stays within two: the fittings'
friction grows with the load, as the grip's Coulomb friction does ($\mu N r$), so the base
model's friction coefficient can stand in for it whatever the bar's law is, and what is left for a
bar candidate is small and partly mimicked by the other effect hidden with it. A candidate whose friction grows with
the load would be the lab's own law (only its smoothing speed differs); the lab's families would
then no longer be wider than the candidates', so it is not tried. The candidate stays a what-if
in `fitting` (as `ANISOTROPIC_DAMPING` does); the diagnosis keeps the mixed one.
''')

md(r'''
### Why a second effect hides: how much of it the first cause's model takes up

The commonest miss on every split is a stiffening together with a pull, named as the pull alone:
the stiffening on top of the pull keeps too little of its gain alone to pass `SECOND_RETAIN`, as
false seconds do. Is that a threshold set too high, or can the pull's model itself do what a
stiffening does? Linearised around the pair model's fit, the question has an answer that needs
no noise draw: of what a candidate fitted alone on the base model does to the markers that the
base model cannot mimic, the *unabsorbed share* is the fraction the first cause's model cannot
mimic either (`gymbar.analysis.absorption`; 1: the first cause takes none of it, 0: all). A genuine
second effect of a kind whose share is small gains little on top of that first cause, whatever
the rules. Measured on read sessions diagnosed again (`data/sweep/current/absorption.json`,
`tools/absorption.py`; the two-effect sessions of seeds 230000 and 250000 up, and the single
stiffenings and pulls of seeds 250000 up), by first cause and candidate:
''')

code(r'''
absorb_runs = load(Path(current_dir) / "absorption.json")
if absorb_runs is not None:
    absorb_tab = pd.DataFrame([
        {"seed": s["seed"], "hidden": " + ".join(s["hidden"]) or s["kind"], "first cause": s["first_cause"],
         "candidate": r["cause"], "a hidden effect": r["a hidden effect"], "unabsorbed share": r["unabsorbed_share"],
         "significant alone": r["significant_alone"], "retained": r["retained"], "gain on top": r["heldout_gain"],
         "threshold": r["second_threshold"], "named": r["cause"] in s["causes"]}
        for s in absorb_runs["sessions"] for r in s["seconds"]])
    display(absorb_tab.groupby(["first cause", "candidate"])["unabsorbed share"]
            .agg(["count", "min", "median", "max"]).round(2))
    print("the hidden second effects, by their unabsorbed share:")
    display(absorb_tab[absorb_tab["a hidden effect"]].drop(columns=["a hidden effect"])
            .set_index("seed").sort_values("unabsorbed share").round(3))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    alone_tab = absorb_tab[absorb_tab["significant alone"]]
    for hidden_, style in ((False, dict(marker="o", color="0.6", label="no such effect hidden")),
                           (True, dict(marker="*", s=140, color="C3", label="a hidden effect"))):
        sub = alone_tab[alone_tab["a hidden effect"] == hidden_]
        ax.scatter(sub["unabsorbed share"], sub["retained"].clip(-0.5, 2.0), **style)
    ax.axhline(dg.SECOND_RETAIN, color="k", lw=0.8, ls="--", label=f"SECOND_RETAIN ({dg.SECOND_RETAIN:g})")
    ax.set_xlabel("unabsorbed share of the candidate's signal (-)")
    ax.set_ylabel("gain on top of the first cause / gain alone (-)\n(clipped to [-0.5, 2])")
    ax.set_title("second-round candidates significant alone (read sessions)")
    ax.legend(fontsize=8)
    plt.show()
else:
    print("data/sweep/current/absorption.json is not there (data/README.md names its command)")
''')

md(r'''
The answer is the model, not the threshold. On top of a pull, a stiffening keeps 0.05-0.17 of
its signal (median 0.10, 21 sessions): the pull's model reproduces about nine tenths of what a
stiffening does to the markers. The three stiffenings hidden under a pull (230083, 230089, and
250080, where a pull was named first in place of the damping) kept 0.08-0.10, and none was
named. The converse is milder (a pull on top of a stiffening keeps 0.05-0.39; the two hidden
there, 0.21 and 0.35, one named). A damping and a stiffening hardly overlap (0.95-1.00 either
way round, and every such hidden second was named), nor does a spine on top of a stiffening
(0.65-1.00). The pull is a shift of the shoulder at set times from the bottom, the stiffening a
force that grows with the shoulder's stretch; on swings that reach their largest stretch at the
same moment of each swing the two move the markers alike, and five such trials cannot tell them
apart however the rules are set: a stiffening beside a pull is below what these sessions resolve,
at any signature of the pair. What would resolve it is data in which time and stretch part: trials
of different amplitude, where a stiffening changes with the stretch and a pull does not.

The dampings missed under a spine (230082, 230088, 250082) are another matter: they kept 0.55-0.69
of their signal, not far below the one named (250088, 0.77). Their misses are in the tests, not
the geometry: two were turned away as unphysical in the first round (the section above) and, on
top of the spine, one fell just short of its threshold (250082) while the other removed too little
of the spine's structure (230082); the third lost its gain on one trial's fold (230088).
The share shown here is a diagnostic of the vocabulary, recorded for read sessions only; no
decision rule uses it.
''')

md(r'''
### Would trials of different amplitude part them? (noise-free fits, a what-if)

The claim just made can be measured. The lab releases every trial 0.08-0.3 rad below the handstand
(`gymbar.lab.sessions.START_BELOW`): the trials of a session reach much the same bar force and
shoulder stretch, at the same moment from the bottom. `SessionSpec.start_below` draws the
releases from another range, every other draw of the session the same (the window placed so that
the bottom lies where the lab's release of the same draw has it). The single stiffenings and
single pulls of the calibration split of seeds 190000 and up were made again without noise twice,
with the lab's releases and with releases 0.08-1.8 rad below the handstand (down to below the
horizontal: swings of every amplitude from a giant's down), and fitted by the base model, the
stiffening and the pull, one at a time (`tools/amplitude_study.py`,
`data/sweep/current/amplitude.json`; data/README.md names the command, 12 minutes on two cores).
Noise-free, what a candidate leaves no amount of such data removes. For each session, the share
of the base model's residual power (its mean square) each candidate removes:
''')

code(r'''
amp_runs = load(Path(current_dir) / "amplitude.json")
if amp_runs is not None:
    amp_rows = []
    for run in amp_runs["sessions"]:
        true_c = run["hidden"][0]
        other = "active_shoulder" if true_c == "nonlinear_shoulder" else "nonlinear_shoulder"
        row = {"seed": run["seed"], "hidden": true_c, "law": run["laws"][true_c]}
        for trials in ("lab", "wide"):
            r = run[trials]["residual_over_noise"]
            row[f"base, {trials}"] = r["base"]
            row[f"removed by the true candidate, {trials}"] = 1 - (r[true_c] / r["base"]) ** 2
            row[f"removed by the other, {trials}"] = 1 - (r[other] / r["base"]) ** 2
            row[f"all converged, {trials}"] = all(run[trials]["converged"].values())
        amp_rows.append(row)
    amp_tab = pd.DataFrame(amp_rows).set_index("seed")
    display(amp_tab.round(3))
    print("median share of the base model's residual power removed:")
    display(amp_tab.groupby("hidden")[[c for c in amp_tab.columns if c.startswith("removed")]].median().round(2).T)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for hidden_, marker in (("nonlinear_shoulder", "o"), ("active_shoulder", "^")):
        sub = amp_tab[amp_tab["hidden"] == hidden_]
        other = "the pull" if hidden_ == "nonlinear_shoulder" else "the stiffening"
        ax.scatter(sub["removed by the other, lab"], sub["removed by the other, wide"], marker=marker,
                   label=f"{hidden_} hidden: what {other} removes")
    ax.plot([0, 1], [0, 1], color="0.5", lw=0.8)
    ax.set_xlim(-0.05, 1.0)
    ax.set_ylim(-0.05, 1.0)
    ax.set_xlabel("lab's trials (released 0.08-0.3 rad below the handstand): share removed (-)")
    ax.set_ylabel("trials released 0.08-1.8 rad below: share removed (-)")
    ax.set_title("how much of one effect the other candidate mimics (noise-free)")
    ax.legend(fontsize=8)
    plt.show()
else:
    print("data/sweep/current/amplitude.json is not there (data/README.md names its command)")
''')

md(r'''
The lab's trials are where the pair hides. With its releases, a pull fitted to a session with a
single stiffening removes 0.87 of the base model's residual power (median of 15; 0.77-0.93),
nearly the 0.97 the stiffening itself removes; with releases spread from near the handstand to
below the horizontal (peak bar forces of 2.4 to 4.2 body weights, the trials of one session a
median 1.1 apart, where the lab's trials reach 3.8 to 4.4 and differ by 0.2 within a session;
measured on ten of these sessions) it removes 0.46 (0.36-0.68), and the stiffening still 0.98.
The converse gap widens too: a stiffening fitted to a single pull removes 0.29 (0.00-0.85) with the
lab's trials and 0.10 (0.01-0.29) with the spread ones, the pull itself 0.97 and 0.96. The other
candidate mimics less with the spread trials in 27 of the 30 sessions; the three exceptions are
ramps to a held pull that the stiffening hardly mimics either way (0.00-0.07 of them with the
lab's trials, 0.02-0.10 with the spread ones). In four of
the pull sessions one fit of the six stopped at the iteration limit (the table's last columns);
without them the stiffening removes 0.28 and 0.08. A stiffening is a force of the shoulder's
stretch and a pull a shift at times from the bottom: only trials whose stretch differs at the same
moment of the swing let the data say which. This is a what-if on noise-free data, one split's
sessions: it says what such trials would make *possible*, not what the diagnosis would then name
(its thresholds were chosen on the lab's trials). For a lab recording a gymnast, it says what to
ask for: swings of different amplitude in one session, not five alike.
''')

md(r'''
And the diagnosis itself? The nine sessions of the five splits of this lab that hide a stiffening
with a pull, and six single stiffenings and pulls of seeds 190000 and up, were made again with
releases 0.08-1.8 rad below the handstand (their effects' magnitudes as drawn for the lab's trials,
every other draw the same) and diagnosed as a user would, by the rules as they are
(`tools/rerun_cases.py --start-below 0.08 1.8`, `data/sweep/current/amplitude_diagnosis.json`;
data/README.md names the command), beside their verdicts with the lab's trials on the same code
(the calibration splits run on the code of that time, the former test split of seeds 250000 and up, and the four sessions of older splits
diagnosed again: `amplitude_diagnosis_lab.json`):
''')

code(r'''
amp_diag, amp_lab = (load(Path(current_dir) / f"{name}.json") for name in ("amplitude_diagnosis", "amplitude_diagnosis_lab"))
if amp_diag is not None and amp_lab is not None and all(sw is not None for sw in current_runs):
    # each session with the lab's trials under the code of that time: the calibration splits run on
    # it, the former test split of seeds 250000+ (its code decided as that time's), and the sessions
    # of older splits diagnosed again
    lab_records = {rec["seed"]: rec for sw in (*current_runs, former9) for rec in sw["cases"]}
    lab_records.update({run["seed"]: {**run["after"], "signature_over_noise": run["signature_over_noise"]}
                        for run in amp_lab["sessions"]})
    rows = []
    for run in amp_diag["sessions"]:
        old = lab_records[run["seed"]]
        rows.append({"seed": run["seed"], "hidden": " + ".join(run["hidden"]),
                     "signature, lab's trials": old["signature_over_noise"],
                     "signature, spread trials": run["signature_over_noise"],
                     "named, lab's trials": lab_sweep.verdict_text(old), "right, lab": old["correct"],
                     "named, spread trials": lab_sweep.verdict_text(run["after"]), "right, spread": run["after"]["correct"]})
    amp_diag_tab = pd.DataFrame(rows).set_index("seed")
    display(amp_diag_tab.round(1))
    for kind, sub in amp_diag_tab.groupby(amp_diag_tab["hidden"].str.contains("+", regex=False)):
        label = "a stiffening with a pull" if kind else "a single stiffening or pull"
        print(f"{label}: right with the lab's trials {int(sub['right, lab'].sum())} of {len(sub)}, "
              f"with the spread trials {int(sub['right, spread'].sum())} of {len(sub)}")
else:
    print("data/sweep/current/amplitude_diagnosis.json or amplitude_diagnosis_lab.json is not there "
          "(data/README.md names their commands)")
''')

md(r'''
With the lab's trials the diagnosis names both effects in 3 of the 9 pairs; with the spread trials,
on the same code and thresholds, in 7, and the six single effects stay named right, with no second
added. The four sessions of the older splits stay wrong when diagnosed again with the lab's trials
(so the gain is the trials', not the code's), and all four are right with the spread ones. In
the two misses left (190089, 250089) one effect alone was named, the other one than before; their
signatures fell with the lower releases, from 4.2 to 3.4 and from 4.9 to 3.7 (a lower swing
stretches the shoulder less, so a stiffening shows less; 250083 fell further, to 2.7, and was
named right). Fifteen read sessions and
a what-if, not a test figure; but it turns the section's conclusion into a measured one: the pair
the sweeps miss most is missed for want of information in the trials, which trials of different
amplitude supply, not for want of a better threshold.
''')

md(r'''
### Is the goal within reach of the thresholds? A replay grid

The goal is 95 % right at a signature of twice the noise; the blind split of seeds 250000 and up
gave 93 %, both calibration splits run in full on today's code 87 %. Could other second-round
thresholds close the gap? The records of the two calibration splits run in full on today's code
(`calibration3_current.json`, `calibration4_current.json`: the splits thresholds are chosen on)
replayed on a grid of the three that decide a second cause, `SECOND_RETAIN` (the share of its gain
alone a second must keep), `SECOND_HELD` (the structure share that admits one held back by it;
None: not applied) and `SECOND_STRUCTURE` (the structure share a second may leave), every other
rule as it is. A session the replay cannot judge (it would need a structure test the diagnosis
never ran) keeps its verdict as run, and is counted:
''')

code(r'''
import itertools

GRID = {"second_retain": (0.25, 0.35, dg.SECOND_RETAIN, 0.6), "second_held": (None, 0.35, dg.SECOND_HELD, 0.55, 0.65),
        "second_structure": (0.4, dg.SECOND_STRUCTURE, 0.6, 0.7)}


def grid_replay(records, **rules):
    """A split's records replayed under ``rules`` (`dg.replay`'s keywords): the summary, and how many
    sessions kept their verdict as run because the replay could not judge them."""
    out, lost = [], 0
    for rec in records:
        v = dg.replay(rec, **rules)
        if v is None:
            lost, v = lost + 1, rec
        out.append({**rec, "causes": v["causes"], "unexplained": v["unexplained"],
                    "correct": lab_sweep.judge(rec["kind"], rec["hidden"], v["causes"], v["unexplained"])["correct"]})
    return lab_sweep.summarize(out), lost


def grid_table(records):
    """Every combination of GRID replayed on ``records``: the sessions right at a signature >= 2 (of
    how many), the false alarms, and the sessions the replay could not judge."""
    rows = []
    for values in itertools.product(*GRID.values()):
        rules = dict(zip(GRID, values))
        s_, lost = grid_replay(records, **rules)
        rows.append({**rules, "right at signature >= 2": s_["accuracy_signature_ge_2"]["k"],
                     "of": s_["accuracy_signature_ge_2"]["n"], "false alarms": s_["false_alarm_rate"]["k"],
                     "not replayable": lost})
    return pd.DataFrame(rows)


def today_of(tab):
    """The row of today's rules in a `grid_table`."""
    return tab[(tab.second_retain == dg.SECOND_RETAIN) & (tab.second_held == dg.SECOND_HELD)
               & (tab.second_structure == dg.SECOND_STRUCTURE)].iloc[0]


if all(sw is not None for sw in current_runs):
    cal_now = [rec for sw in current_runs for rec in sw["cases"] if "error" not in rec]
    grid_tab = grid_table(cal_now)
    today = today_of(grid_tab)
    n_ge2 = int(today["of"])
    print(f"{len(grid_tab)} combinations on {len(cal_now)} sessions ({n_ge2} in the vocabulary at a signature >= 2):")
    print(f"  right at signature >= 2: {grid_tab['right at signature >= 2'].min()}-{grid_tab['right at signature >= 2'].max()} "
          f"of {n_ge2} (today's rules {int(today['right at signature >= 2'])}); 95 % would be "
          f"{int(np.ceil(0.95 * n_ge2))}")
    fa = (f"{grid_tab['false alarms'].min()} in every combination" if grid_tab["false alarms"].nunique() == 1
          else f"{grid_tab['false alarms'].min()}-{grid_tab['false alarms'].max()}")
    print(f"  false alarms: {fa}, of {sum(rec['kind'] == 'none' for rec in cal_now)} sessions with nothing hidden")
    display(grid_tab.groupby("right at signature >= 2").size().rename("combinations").to_frame().T)
    display(grid_tab.sort_values("right at signature >= 2", ascending=False).head(7).set_index(list(GRID)))
else:
    print("the calibration splits run on today's code are not there (data/README.md names their commands)")
''')

md(r'''
No combination comes near the goal. Over the 80 the calibration splits are right on 77 to 80 of
91 sessions at twice the noise (0.85-0.88), today's rules on 79, and 95 % would take 87; none
gives a false alarm. The best gain one session (190088, a damping under a spine, whose second
damping left 0.56 of the spine's structure), and the seven combinations that do all have a
structure share of 0.6 or 0.7 and the held rule at 0.35 or 0.45: a plateau, not a peak. Two other
changes were looked at on the records of the five splits of this lab (the two calibration splits
above and the former test splits of seeds 210000, 230000 and 250000 up, read) and not kept.
Admitting a second damping whatever structure it leaves (a damping and a spine hardly overlap, the
section above), replayed, made 190088 and 230082 right and 230057 and 210073 wrong. A lower
threshold for the damping would buy as much as it cost: the physical damping candidates that fell
short of their threshold by less than 15 % were no hidden damping in two sessions (210019, with
nothing hidden, and 210075, a spine) and a missed hidden one in two (170015 and 250082; a third,
190081, was named all the same by its second round). What is missed at twice the noise is missed
for the reasons the sections above measured: a pair the sessions cannot resolve (a stiffening and
a pull), effects the base model's nuisances absorb (residual signatures of 0.15 to 0.48 of the
noise in four of the six single-effect sessions among the twelve calibration misses: two ramps to
a held pull, one more filtered at 6.6 Hz, and a dry friction in the fittings), and second effects the first cause's model takes up.
Closing the gap needs sessions that carry more information about these effects, or
candidates that the lab's families cannot mimic one with another, not other thresholds.
''')

md(r'''
### Trials of different amplitude on a whole calibration split (seeds 270000 and up)

The what-if above took fifteen read sessions. Would trials of different amplitude move the goal?
A calibration split, `calibration5` (seeds 270000 and up, the test split's composition), releases
every trial 0.08-1.8 rad below the handstand (`lab_sweep.RELEASES`; each effect's magnitude set
on the session's own trials, as in every split). It was diagnosed on today's code
(`gymbar sweep --split calibration5`, 72 minutes on two cores; data/README.md names the code and
the command), beside the calibration split of seeds 190000 and up, with the lab's releases, run
on the same rules. What would be done with it was written down before any of its records was read:
if today's second-round thresholds were within one session of the best of the grid above on it,
they would stay; otherwise they would be chosen on the three calibration splits pooled; then a
blind split of such trials would measure them.
''')

code(r'''
# seeds 270000+: every trial released 0.08-1.8 rad below the handstand (lab_sweep.RELEASES)
spread = load(Path(sweep_file).with_name("calibration5.json"))
lab_now = current_now["calibration4"]           # seeds 190000+: the lab's releases, the same rules
if spread is not None and lab_now is not None:
    assert all(rec["case"]["start_below"] == list(lab_sweep.RELEASES["calibration5"]) for rec in spread["cases"])
    blind_report((("seeds 190000+, the lab's releases", lab_now["cases"]),
                  ("seeds 270000+, releases 0.08-1.8 rad", spread["cases"])), spread, "seeds 270000+")
    wrong_at_2(spread)
    absorbed = {}
    for name, sw in (("lab's releases (190000+)", lab_now), ("releases 0.08-1.8 rad (270000+)", spread)):
        singles = [rec for rec in sw["cases"] if rec["kind"] == "single"]
        absorbed[name] = pd.Series([rec["residual_signature_over_noise"] for rec in singles],
                                   index=[rec["hidden"][0] for rec in singles]).groupby(level=0).median()
    print("median residual signature of the single effects (x the noise; what no base-model fit absorbs):")
    display(pd.DataFrame(absorbed).round(2))
    spread_grid = grid_table([rec for rec in spread["cases"] if "error" not in rec])
    pooled_grid = grid_table([rec for sw in (*current_runs, spread) for rec in sw["cases"] if "error" not in rec])
    for name, tab in (("seeds 270000+", spread_grid), ("the three calibration splits pooled", pooled_grid)):
        k = tab["right at signature >= 2"]
        print(f"the grid on {name}: right at signature >= 2 {k.min()}-{k.max()} of {int(tab['of'].iloc[0])} "
              f"(today's rules {int(today_of(tab)['right at signature >= 2'])}; the most in "
              f"{int((k == k.max()).sum())} of {len(tab)} combinations), false alarms at most {tab['false alarms'].max()}")
    display(pooled_grid.sort_values("right at signature >= 2", ascending=False).head(4).set_index(list(GRID)))
else:
    print("data/sweep/calibration5.json or data/sweep/current/calibration4_current.json is not there "
          "(data/README.md names their commands)")
''')

md(r'''
The spread trials leave more of each effect for the candidates: the median residual signature of
the single dampings rises from 0.48 to 0.75 of the noise and of the pulls from 0.40 to 0.51 (the
stiffenings and spines hardly move). Single effects at twice the noise or more are named right in
47 of 48 sessions, against 45 of 48 with the lab's releases. **But the goal does not move:** right
at twice the noise 53 of 60 (0.88) against 52 of 60, no false alarm on either. What is left is the
sessions with two effects, 6 of 12 right (7 of 12 with the lab's releases), and in four of the six
misses the diagnosis says `unexplained` (one of five with the lab's releases): it sees that the
first cause does not account for the data, and the second-round tests turn the true second away.
(The flag comes more often with these trials: on 7 of the 92 sessions with nothing or vocabulary
effects hidden, five wrong verdicts and two right ones, against 2 of 92; and one elbow of four at
twice the noise, 270099, was named a pull unflagged.) They turn it away by the rules built against
mimicry. In 270080 (a dry friction in the fittings
and a stiffening) the damping gained 0.21 on top of the stiffening, far beyond its null, and left
0.64 of the structure the stiffening left (`SECOND_STRUCTURE` admits 0.5): the candidate's viscous
law is not the fittings' friction. In 270090 and 270091 (a spine with a stiffening, a spine with
a pull) the spine's model took up the other effect, which kept 0.36 and 0.02 of its gain alone
(`SECOND_RETAIN` asks 0.47). In 270083 the ramp to a held pull gained 0.006 on top of the
stiffening against a threshold of 0.007, and in 270087 (a damping and a ramp, filtered at 6.3 Hz)
a spine stood in for the ramp.

By the plan written before the run, today's rules are two sessions short of the grid's best on
this split (53 against 55, which three combinations reach), so the grid was read on the three
calibration splits pooled: 130 to 134 of 151, today's rules 132, one combination 134
(`SECOND_RETAIN` 0.6, `SECOND_HELD` 0.45, `SECOND_STRUCTURE` 0.7). That plan would adopt it; it is
not adopted, and this is a departure from the plan, said here: two sessions of 151 (1.3 %) at a
single point of an 80-point grid is the grid's noise, not a finding, and no blind split of 60
sessions at twice the noise could tell it from today's rules (its interval is about 13 points
wide). No combination reaches 0.90 on the three calibration splits pooled (134 of 151 is 0.89).
So the question the last sections left open has an answer: trials of different amplitude make
single effects stand out more and part a stiffening from a pull where nothing else is hidden, but
they do not carry the diagnosis to 95 % at twice the noise. The gap is the two-effect sessions,
and there it is the model, not the recording: a candidate whose law is not the lab's leaves
structure that the mimicry guards read as mending the first cause's law.
''')

md(r"""
### What the pair leaves, and a clock the data do not show (noise-free fits, read sessions)

Where do the two-effect misses come from? Two questions can be answered without any noise draw.
First, how much of the second effect is there to see at all, beyond what the better of the two
candidates alone takes up? Every two-effect session of the three calibration splits at twice the
noise or more (30: 18 right, 12 missed) was made again without noise and fitted by the base model,
by each hidden effect's candidate alone and by the two together, from the better single's fit as
the second round starts (`tools/pair_residuals.py`, `data/sweep/current/pair_residuals.json`;
data/README.md names the command, 9 minutes on two cores). What the pair removes beyond the
better single, `sqrt(single^2 - pair^2)`, is the most any rule could see of the second effect;
what the pair leaves is what the two candidates' laws miss of the lab's, noise-free.
""")

code(r"""
pair_runs = load(Path(current_dir) / "pair_residuals.json")
verdicts_by_seed = {rec["seed"]: rec for sw in (*current_runs, spread) if sw for rec in sw["cases"]}
if pair_runs is not None and verdicts_by_seed:
    pair_tab = pd.DataFrame([
        {"seed": r["seed"], "hidden": " + ".join(r["hidden"]), "laws": " + ".join(r["laws"][h] for h in r["hidden"]),
         "right": verdicts_by_seed[r["seed"]]["correct"], "named": ", ".join(verdicts_by_seed[r["seed"]]["causes"]) or "-",
         "better single": r["better_single"], "single leaves": r["residual_over_noise"][r["better_single"]],
         "beyond the single": r["beyond_first_over_noise"], "pair leaves": r["residual_over_noise"]["pair"]}
        for r in pair_runs["sessions"]])
    print("noise-free, in noise units; by verdict (median, and the range):")
    display(pair_tab.groupby("right")[["beyond the single", "pair leaves"]].agg(["count", "median", "min", "max"]).round(2))
    display(pair_tab[~pair_tab["right"]].drop(columns="right").set_index("seed").sort_values("beyond the single").round(2))

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for right_, style in ((True, dict(marker="o", color="C0", label="named right")),
                          (False, dict(marker="x", s=60, color="C3", label="missed"))):
        sub = pair_tab[pair_tab["right"] == right_]
        ax.scatter(sub["beyond the single"], sub["pair leaves"], **style)
    ax.set_xlabel("what the pair removes beyond the better single (x the noise)")
    ax.set_ylabel("what the pair leaves (x the noise)")
    ax.set_title("two-effect calibration sessions at signature >= 2, noise-free")
    ax.legend(fontsize=8)
    plt.show()
else:
    print("data/sweep/current/pair_residuals.json or a calibration split's records are not there "
          "(data/README.md names their commands)")
""")

md(r"""
The misses are of two kinds. In three the second effect is barely there beyond the first, and
the pair fits: the better single candidate leaves less than a fifth of the noise for the pair to
remove (190089, a ramp beside a stiffening, 0.09; 270083, 0.16; 170042, 0.18). No rule names such
a second at these noise levels. In the other nine the pair itself leaves about a quarter to a half
of the noise, noise-free (0.23-0.47: 190084, 190088, 190090, 190091, 270080, 270081, 270087,
270090, 270091): the two candidates cannot reproduce the lab's pair, and that remainder is the
structure the guards against mimicry read as the first cause's law being mended. The sessions
named right mostly have a pair that fits (the median it leaves is about half the misses').

Why would a pull and a spine, whose profiles are free sums of pulses, not fit? The lab keys every
time-profiled effect to the bottom of the trial's *straight-body* swing from its release
(`bottom_time_s` in its truth file), and the gymnast's joint actions to that time plus the
trial's own timing (`gymbar.core.technique`). The candidates key theirs to each trial's bottom as
the data show it (the lowest shoulder relative to the bar), with one profile for every trial. The
two clocks differ by an amount that changes from trial to trial. For 16 read calibration sessions
with a spine or a pull (`tools/timing_study.py --keyed`, `data/sweep/current/timing_keyed.json`;
data/README.md names the command) the same noise-free fits were made three times: keyed as the
diagnosis keys them; with every trial's key moved to the lab's own clock (plus the session's mean
difference), an oracle no analysis of measured data has; and with a key of each trial's own,
fitted from the data with everything else (`fitting.with_keys`: one more number per trial, with a
normal prior of 30 ms at the data's bottom):
""")

code(r"""
timing_runs = load(Path(current_dir) / "timing_keyed.json")
if timing_runs is not None:
    def timed_label(r):
        return "pair" if "pair" in r["residual_over_noise"]["data"] else next(
            h for h in r["hidden"] if fitting.CANDIDATES[h].basis)
    timing_rows, done = [], {}        # done: seed -> (converged keyed to the data's bottom, with fitted keys)
    for r in timing_runs["sessions"]:
        k = timed_label(r)
        timing_rows.append({
            "seed": r["seed"], "hidden": " + ".join(r["hidden"]), "laws": " + ".join(r["laws"][h] for h in r["hidden"]),
            "clocks' spread over the trials (ms)": 1e3 * r["key_spread_s"], "fitted": k,
            "leaves, keyed to the data's bottom": r["residual_over_noise"]["data"][k],
            "leaves, keyed to the lab's clock": r["residual_over_noise"]["lab"][k],
            "leaves, with a key per trial fitted": r["keyed"][k]})
        done[r["seed"]] = (r["converged"]["data"][k], r["keyed_converged"][k])
    timing_tab = pd.DataFrame(timing_rows).set_index("seed")
    timing_tab["share of its power the clock explains"] = 1 - (timing_tab["leaves, keyed to the lab's clock"]
                                                               / timing_tab["leaves, keyed to the data's bottom"]) ** 2
    display(timing_tab.round(3))
    share = timing_tab["share of its power the clock explains"]
    print(f"the clock explains a median {share.median():.2f} of what the candidates leave "
          f"({share.min():.2f}-{share.max():.2f}, {len(share)} sessions)")
    ratio = timing_tab["leaves, with a key per trial fitted"] / timing_tab["leaves, keyed to the lab's clock"]
    print(f"with a key per trial fitted, the candidates leave {ratio.min():.2f}-{ratio.max():.2f} times "
          f"(median {ratio.median():.2f}) what they leave keyed to the lab's clock")
    print(f"fits converged: keyed to the data's bottom {sum(a for a, _ in done.values())} of {len(done)}, with fitted keys "
          f"{sum(b for _, b in done.values())} of {len(done)} (the others stopped at {dg.FIT_MAX_ITER} iterations; a "
          "descent that stops leaves at most what it shows)")

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    x = timing_tab["leaves, keyed to the data's bottom"]
    ax.scatter(x, timing_tab["leaves, keyed to the lab's clock"], marker="o", color="C0", label="keyed to the lab's clock (an oracle)")
    ax.scatter(x, timing_tab["leaves, with a key per trial fitted"], marker="x", s=50, color="C3",
               label="a key per trial, fitted from the data")
    top = 1.05 * float(x.max())
    ax.plot([0, top], [0, top], color="0.5", lw=0.8, ls="--", label="no change")
    ax.set_xlabel("what the candidates leave keyed to the data's bottom (x the noise)")
    ax.set_ylabel("what they leave keyed otherwise (x the noise)")
    ax.set_title("pulls and spines, noise-free (read calibration sessions)")
    ax.legend(fontsize=8)
    plt.show()
else:
    print("data/sweep/current/timing_keyed.json is not there (data/README.md names its command)")
""")

md(r"""
The clocks differ by 9 to 54 ms over a session's five trials, and that alone accounts for most
of what the pull and the spine leave: a median of about three quarters of its power. Keyed to the
lab's clock, a single spine fitted to 0.60 of the noise falls to 0.09 (270076), a single pull from
0.27 to 0.04 (270062), and the five pairs with a spine missed on the calibration splits (190084,
190090, 190091, 270090, 270091) leave 0.04-0.29 instead of 0.30-0.47. (The misses whose pair holds
a dry friction in the bar's fittings have no clock to blame: that law is not the candidate's, the
section on the dry friction above.) A real gymnast's actions are no better timed: the same arch or
pull comes a few tens of milliseconds earlier or later from one swing to the next, against any
event the markers show. So this is what the candidates lack: **a clock of each trial's own.**

And the data carry it. With a key per trial fitted beside everything else (`fitting.with_keys`),
the candidates leave about what they leave keyed to the lab's clock (0.54-1.5 times it, median
0.95; the fitted keys can also take up a little of a law's misfit, and most of the spine's keyed
fits stopped at the iteration limit, so their figures are upper bounds), and the keys it finds are
the lab's own differences
(within 4 ms on a session the tests make, `tests/test_lab.py`). It is not the diagnosis's candidate
yet, and none of this chapter's rates is of it. Its keys are invisible at zero amplitude, where the
null is linearised, so the null does not see the freedom they give a candidate fitted to noise
alone. Measured: the 20 `none` sessions of seeds 270000 and up, diagnosed with the pull and the
spine keyed and every rule as it is (`data/sweep/current/keyed_none5.json`, data/README.md names
the command), kept every candidate's threshold to the digit while the keyed gains rose, and two
of them were false alarms (270001, a pull and a spine; 270013, a spine), against none unkeyed and
a goal of at most one. So a keyed candidate may not name anything against that null. The keys
can enter elsewhere, where their null is live: after a cause is named (the next section).
""")

md(r"""
### A named first cause keyed per trial (`KEY_FIRST`)

The keys' null is blind only where the profile is zero. Once a pull or a spine has been **named**
by the unkeyed test (whose null holds: no false alarm in the 50 `none` sessions of the three
calibration splits), its model has a profile, and each trial's key then has a column of its own:
moving the profile moves the markers. So the keys can be tested where they act. Before its second
round, a named first cause with a time profile is fitted again with a key per trial (from its fit,
the keys at zero; `dg._key_first`), and the keyed model replaces it if the keys' held-out gain over
it lies beyond their own null's threshold, linearised at the named cause's fit (the first round's
quantile and scale, `NULL_QUANTILE`, `NULL_SCALE`: no new threshold). The keys never name a cause,
and a session with nothing named never reaches them, so no `none` verdict can change. The second
round, its null and the structure the first cause leaves are then those of the keyed model. Each
result records the test (`second_round.first_keyed`: gain, threshold, the keys in ms).

Only the sessions whose first cause is a pull or a spine can change. Those of the three
calibration splits (100; `data/sweep/current/key_first_45.json` for seeds 190000+ and 270000+,
`key_first_3.json` for seeds 170000+ with two of 270000+ again; data/README.md names the command,
80 minutes on two cores) were diagnosed again with the rule on, every other rule as it is:
""")

code(r"""
key_first_runs = [load(Path(current_dir) / f) for f in ("key_first_45.json", "key_first_3.json")]
if all(r is not None for r in key_first_runs):
    kf_by_seed = {row["seed"]: row for run in key_first_runs for row in run["sessions"]}
    kf_rows = []
    for seed, row in sorted(kf_by_seed.items()):
        b, a = row["before"], row["after"]
        test_ = (a.get("second_round") or {}).get("first_keyed") or {}
        kf_rows.append({"seed": seed, "effects": " + ".join(row["hidden"] + row["outside"]) or row["kind"],
                        "signature": row["signature_over_noise"], "first cause": test_.get("cause"),
                        "keys' gain": test_.get("heldout_gain"), "their threshold": test_.get("threshold"),
                        "keyed": test_.get("keyed"), "keys' spread (ms)": (np.ptp(list(test_["keys_ms"].values()))
                                                                          if test_ else None),
                        "before": lab_sweep.verdict_text(b), "right before": b["correct"],
                        "after": lab_sweep.verdict_text(a), "right after": a["correct"]})
    kf_tab = pd.DataFrame(kf_rows).set_index("seed")
    print(f"{len(kf_tab)} sessions whose first cause has a time profile; the keys tested on "
          f"{kf_tab['keyed'].notna().sum()}, kept on {int(kf_tab['keyed'].fillna(False).sum())}")
    moved = kf_tab[(kf_tab["before"] != kf_tab["after"]) | (kf_tab["right before"] != kf_tab["right after"])]
    print(f"verdicts changed: {len(moved)}; wrong -> right {int((~moved['right before'] & moved['right after']).sum())}, "
          f"right -> wrong {int((moved['right before'] & ~moved['right after']).sum())}")
    display(moved.round(3))

    # each calibration split's rates with the re-run verdicts (a session not re-run keeps its
    # verdict: its first cause has no time profile, or it named none, and the rule cannot act);
    # lab_sweep.summarize judges every verdict again
    def with_key_first(sw):
        return [{**rec, **{k: kf_by_seed[rec["seed"]]["after"][k] for k in ("causes", "unexplained")}}
                if rec["seed"] in kf_by_seed else rec for rec in sw["cases"]]

    kf_split_rows = {}
    for name, sw in (("calibration3", current_now["calibration3"]), ("calibration4", current_now["calibration4"]),
                     ("calibration5", spread)):
        if sw is None:
            continue
        s0, s1 = lab_sweep.summarize(sw["cases"]), lab_sweep.summarize(with_key_first(sw))
        at_two = lambda s_: f"{s_['accuracy_signature_ge_2']['k']}/{s_['accuracy_signature_ge_2']['n']}"
        kf_split_rows[name] = {"right at signature >= 2, as run": at_two(s0), "with KEY_FIRST": at_two(s1),
                               "false alarms (none sessions)": s1["false_alarm_rate"]["k"]}
    display(pd.DataFrame(kf_split_rows).T)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    tested = kf_tab[kf_tab["keyed"].notna()]
    for kept_, style in ((True, dict(marker="o", color="C0", label="kept")),
                         (False, dict(marker="x", s=50, color="C3", label="not kept"))):
        sub = tested[tested["keyed"] == kept_]
        ax.scatter(sub["their threshold"], sub["keys' gain"], **style)
    top = float(max(tested["their threshold"].max(), tested["keys' gain"].max()))
    ax.plot([0, top], [0, top], color="0.5", lw=0.8, ls="--", label="gain = threshold")
    ax.set_xlabel("the keys' null threshold (held-out gain, fraction)")
    ax.set_ylabel("the keys' held-out gain over the unkeyed model (fraction)")
    ax.set_title("a named pull or spine keyed per trial (calibration sessions)")
    ax.legend(fontsize=8)
    plt.show()
else:
    print("data/sweep/current/key_first_45.json or key_first_3.json is not there (data/README.md names their commands)")
""")

md(r"""
The keys were kept in 40 of the 100 sessions, and four verdicts changed. Three were two-effect
sessions with a spine named first, whose second effect the unkeyed spine's misfit had hidden:
190084 and 190090 (a stiffening beside it) and 270091 (a pull) are now named whole. That is the
clock's remainder measured noise-free above, removed where the data can show it. The fourth went
the other way: on 170045 a pull was named first and a stiffening second; keyed, the pull takes up
more of the stiffening (its keys moved every trial's profile 30-53 ms later, more than their 30 ms
prior, so part of what they do is the common shift of the profile, not a trial's own clock), and
the stiffening on top kept too little of its gain and of the pull's structure to be named. So the
keys deepen the mimicry of a stiffening by a pull that the section on amplitudes measured, in one
session of three such pairs here. At twice the noise 134 of the 151 calibration sessions are right
with the keys, against 132 without; the other misses there are untouched: the dry friction in the
bar's fittings, the ramps the base model absorbs, and two spine pairs (190091, 270090) whose keys
did not pass. No threshold was chosen for `KEY_FIRST`, and a session with nothing named never
reaches it, so the false alarms cannot change. It was adopted for the test split of seeds 290000
and up (the next section).
""")

md(r'''
### Blind, on seeds 290000 and up: the diagnosis with `KEY_FIRST`

The test split of seeds 290000 and up (now `development10`) was drawn by the same plan as the three
before it, on seeds no rule was chosen on. It ran once, on the code of `cae4a95` (every rule as on
seeds 250000 and up, and a named pull or spine keyed per trial before its second round), and its
figures were printed before any of its records was read. Beside it, the split of seeds 250000 and
up, blind for the code before `KEY_FIRST` (now `development9`):
''')

code(r'''
def keyed_first(sw):
    """The sessions of a split whose named first cause was keyed per trial before its second round
    (`KEY_FIRST`): what was hidden, the keys' held-out gain and threshold, whether they were kept,
    the keys' range (ms) and the verdict."""
    rows = [{"seed": rec["seed"], "hidden": rec["effect"], "signature": rec["signature_over_noise"],
             "first cause": kf["cause"], "keys' gain": kf["heldout_gain"], "their threshold": kf["threshold"],
             "kept": kf["keyed"], "keys (ms)": f"{min(kf['keys_ms'].values()):.0f} to {max(kf['keys_ms'].values()):.0f}",
             "named": lab_sweep.verdict_text(rec), "right": rec["correct"]}
            for rec in sw["cases"] if "error" not in rec
            for kf in [((rec.get("second_round") or {}).get("first_keyed") or {})] if kf]
    return pd.DataFrame(rows).set_index("seed") if rows else None


def blind_split(before, title, sw, name):
    """What every blind split's section opens with: ``blind_report`` of the split before it
    (``(title, its cases)``) and this one (under ``title``), the seconds named by ``SECOND_HELD``, the first causes'
    models fitted again and the named pulls or spines keyed per trial (their table returned, None
    if there is none)."""
    blind_report((before, (title, sw["cases"])), sw, name)
    print_held_named(sw)
    tab = refitted(sw)
    print(f"first causes' models fitted again before the second round: {0 if tab is None else len(tab)}")
    kf = keyed_first(sw)
    print("named pulls or spines keyed per trial: " + ("none" if kf is None else
          f"tested {len(kf)}, kept {int(kf['kept'].sum())}"))
    return kf


if former10 is not None:
    kf_test = blind_split(("seeds 250000+, before KEY_FIRST (blind then)", former9["cases"] if former9 else None),
                          "seeds 290000+, test then (blind)", former10, "seeds 290000+")
    if kf_test is not None:
        print("the kept ones:")
        display(kf_test[kf_test["kept"]].drop(columns="kept").round(3))
    keys_off = load(Path(current_dir) / "key_first_test_off.json")
    if keys_off is not None and kf_test is not None:
        # the sessions whose keys were kept, diagnosed again with KEY_FIRST off (read, after the run)
        off = {run["seed"]: run["after"] for run in keys_off["sessions"]}
        moved = [seed for seed in kf_test.index[kf_test["kept"]]
                 if seed in off and lab_sweep.verdict_text(off[seed]) != kf_test.loc[seed, "named"]]
        print(f"kept keys' sessions diagnosed again without KEY_FIRST: {sum(s_ in off for s_ in kf_test.index[kf_test['kept']])}"
              f" of {int(kf_test['kept'].sum())}; verdicts that differ: {moved or 'none'}")
    wrong_at_2(former10)
else:
    print("data/sweep/development10.json is not there (gymbar sweep --split development10)")
''')

md(r'''
What the rules of `cae4a95` did on seeds no rule was chosen on:

* **no false alarm in 20 `none` sessions** (0.00 [0.00, 0.16]), for the seventh blind split
  running: the goal of at most one in 20 is met again;
* **right at a signature of twice the noise or more: 52 of 59** (0.88 [0.77, 0.94]), against the
  goal of 95 %, which is **not met**, and against 56 of 60 on the split before (0.93 [0.84,
  0.97]). The two intervals overlap widely, and the calibration splits with the keys were right on
  134 of 151 (0.89): this split is where the calibration said the rules are, and the split before
  lay at the upper end of its interval. The single effects were right on 44 of 48 at that
  signature (48 of 48 before), the two-effect sessions on 8 of 11 (8 of 12). Five of the seven
  misses confuse a stiffening shoulder with a spine or a pull: three single spines given a
  stiffening beside them (290071 with the stiffening named first, 290077 flagged `unexplained`,
  290079; on the last two the stiffening's extended model keeps only 0.34 and 0.14 of the
  structure the spine's leaves): the lab's wider spine laws leave what the candidate's law cannot
  take, and a stiffening takes it; a single stiffening whose first name was a pull, the true stiffening
  named beside it by `SECOND_HELD` (290046); and a stiffening under a spine named a pull and the
  spine (290084). The other two are the pair the trials cannot resolve (290089, a stiffening and
  a pull named as the pull alone) and a stiffening under a spine turned away (290090: it kept 0.65
  of the spine's structure; flagged `unexplained`);
* **`KEY_FIRST`**: the keys were tested on the 37 sessions whose first name was a pull or a spine
  and kept on 13. All 13 were diagnosed again with the rule off (`tools/rerun_cases.py` on a copy
  of the code with `KEY_FIRST = False`, `data/sweep/current/key_first_test_off.json`; data/README.md
  names the command) and gave the same verdicts: on this split the keys changed none. Its one
  wrong verdict among them (290079) was wrong without them too;
* **outside the vocabulary, flagged at a signature of twice the noise or more: 6 of 9** (0.67
  [0.35, 0.88]), as on the split before: the knees all flagged, two elbows named a stiffening or a
  pull unflagged, one slip passing the friction check;
* **flagged `unexplained` inside the vocabulary: 3 of 92** (0.03 [0.01, 0.09]), one of them on a
  verdict that was right.

So the goal of 95 % right at twice the noise was not reached by those rules: the four blind splits
of this lab (seeds 210000 and up to 290000 and up: 55 of 60, 50 of 59, 56 of 60, 52 of 59, each on
the code of its time) and every calibration split put them near 0.9. What is missed there is what
the sections above measured, in other proportions on each draw of a hundred sessions: a
stiffening that a pull or a spine's model partly mimics, effects of a law wider than the
candidate's, and pairs that five trials alike cannot part.
''')

md(r"""
### A what-if on the spine's torso split: freedom, not the cause

Three of the misses above are single spines given a stiffening beside them (290071, 290077,
290079), and two of the split of seeds 230000 and up were the same; each bent by 0.6–0.8 rad, most
of the lab's range. The lab splits its torsos at 40–60 % of their length with 50–65 % of the mass
above (`gymbar.lab.effects`); the candidate splits at half the length with the default split's
mass shares. So a large bend of a torso split otherwise could leave a misfit that a stiffening
takes up. The what-if `fitting.WIDE_SPINE` fits both shares besides the bend and the joint's
offset; at zero bend any split is the straight torso, so it is the base model there
(`tests/test_fitting.py`). It was the spine candidate of a copy of the code for 25 read sessions
(`tools/rerun_cases.py`: 14 spine misses of the splits from seeds 130000 on, five spines named right,
three stiffenings, two pulls and one `none`; `data/sweep/current/wide_spine.json`). The sessions of
the splits before seeds 290000 were also diagnosed again on the code of that day with the split fixed,
since their records come from older code (`wide_spine_fixed.json`). Then, for each fit, the
torso it reached (`tools/spine_split.py`, `wide_spine_bodies.json`): the upper part's shares, whether
a share sits at its limit (0.25–0.75 of the length, ±0.2 of the mass), and whether that split of
the reported torso is a body (the lower part's mass centre inside it, both inertias positive):
""")

code(r"""
wide = load(Path(current_dir) / "wide_spine.json")
wide_fixed = load(Path(current_dir) / "wide_spine_fixed.json")
bodies = load(Path(current_dir) / "wide_spine_bodies.json")
if wide is None or wide_fixed is None or bodies is None:
    print("the what-if's files are not there (data/README.md names the commands)")
else:
    fixed_now = {r["seed"]: r["after"] for r in wide_fixed["sessions"]}
    body_of = {r["seed"]: r for r in bodies["sessions"]}
    rows = []
    for r in wide["sessions"]:
        # the code of that day (62db483) with the split fixed: the re-run for the older splits, the
        # run itself for seeds 290000+ (made on the code of cae4a95, whose diagnosis decided as 62db483's)
        now = fixed_now.get(r["seed"], r["before"])
        b = body_of[r["seed"]]
        rows.append({"seed": r["seed"], "hidden": " + ".join(r["hidden"]) or "none",
                     "signature": r["signature_over_noise"],
                     "split fixed": lab_sweep.verdict_text(now), "right": now["correct"],
                     "split fitted": lab_sweep.verdict_text(r["after"]), "right ": r["after"]["correct"],
                     "length share": b.get("length_fraction"), "mass share": b.get("mass_fraction"),
                     "at a limit": b.get("at_limit"),
                     "a body": bool(b.get("lower_centre_inside") and b.get("inertias_positive")),
                     "lab's length share": b.get("lab_length_fraction"), "lab's mass share": b.get("lab_mass_fraction")})
    wt = pd.DataFrame(rows).set_index("seed")
    display(wt.round(2))
    mended = wt[~wt["right"] & wt["right "]]
    broken = wt[wt["right"] & ~wt["right "]]
    print(f"sessions: {len(wt)}; right with the split fixed {int(wt['right'].sum())}, with it fitted {int(wt['right '].sum())}")
    print(f"mended by fitting the split: {len(mended)} ({', '.join(map(str, mended.index))}); "
          f"of them fitted to a body: {int(mended['a body'].sum())}")
    print(f"broken by it: {len(broken)} ({', '.join(map(str, broken.index)) or 'none'})")
    print(f"fits with a share at its limit: {int(wt['at a limit'].sum())} of {len(wt)}; "
          f"fits that are not a body: {int((~wt['a body']).sum())} of {len(wt)}")
""")

md(r"""
Fitting the split mended six verdicts and broke one. But the fits did not find the lab's split:
22 of the 25 ran to a share's limit, and five of the six sessions it mended did so with a torso
no gymnast has, its lower part's mass centre outside it or a part of negative inertia (fitted on
a stiffening or a pull, too, it reaches such bodies). Only where the data pin the split does the
fit find it: on 230075 (right either way) it reached 0.46 of the length and 0.57 of the mass, the
lab's 0.46 and 0.58. So the shares are freedom the fit spends on whatever the spine leaves, not the
missing physics. The test of that reading is an oracle: give the candidate the lab's own split of
the six sessions it mended and of the one it broke (the shares `tools/spine_split.py` prints, on a copy of the code whose candidate
takes them from the environment; `data/sweep/current/spine_oracle.json`):
""")

code(r"""
oracle = load(Path(current_dir) / "spine_oracle.json")
if oracle is None or wide is None:
    print("the oracle's file is not there (data/README.md names the command)")
else:
    rows = [{"seed": r["seed"], "hidden": " + ".join(r["hidden"]),
             "lab's shares": f"{r['oracle_length_fraction']:.2f}, {r['oracle_mass_fraction']:.2f}",
             "split fixed": lab_sweep.verdict_text(fixed_now.get(r["seed"], r["before"])),
             "the lab's split given": lab_sweep.verdict_text(r["after"]), "right": r["after"]["correct"]}
            for r in oracle["sessions"]]
    display(pd.DataFrame(rows).set_index("seed"))
""")

md(r"""
Given the lab's own split, four of the six stay wrong (290071 and 150078 keep their stiffening,
290079 trades it for a pull, 290084 keeps its pull), two are mended (290077, 230074), and 210076
stays right. So the torso's split is at most a small part of what these spines leave for a
stiffening to take: the free shares mended the others by fitting bodies no gymnast has. `WIDE_SPINE` was not
adopted, and no blind split was run for it. What a large bend of the lab's spine holds that the
candidate lacks is still open; on these sessions the torso's split is ruled out as its cause.
""")

md(r"""
### What the spine's fits did: a joint tens of centimetres off the line

The records say more than the verdicts. On two of the three spines above given a stiffening
(290071, 290079) the spine candidate's fit left the bend small (its pulses at most 0.08 rad where
the lab bent by 0.8) and moved the joint 9 and 21 cm off the shoulder–hip line, a torso no gymnast
has, and stopped at its iteration limit; on the third (290077) its pulses reached 0.2 rad of the
lab's 0.6, the joint in place, and it stopped at the limit too. The spine candidate's fits on every spine session
of the last seven splits, by how far the joint moved:
""")

code(r"""
def spine_fits(sw, name):
    rows = []
    for rec in sw["cases"]:
        if "error" in rec or "two_segment_torso" not in rec["effects"]:
            continue
        c = next(c for c in rec["candidates"] if c["cause"] == "two_segment_torso")
        moved = c["parameters"]["spine_offset"] - fitting.SPINE_OFFSET    # from its start, bounded or not
        rows.append({"split": name, "seed": rec["seed"], "runaway": abs(moved) > 0.05,
                     "converged": c["converged"], "right": rec["correct"]})
    return rows


fit_rows = []
for name, sw in (("calibration3", current_now["calibration3"]), ("calibration4", current_now["calibration4"]),
                 ("calibration5", spread),
                 ("development7", former7), ("development8", former8), ("development9", former9),
                 ("development10", former10)):
    if sw is not None:
        fit_rows += spine_fits(sw, name)
ft = pd.DataFrame(fit_rows)
if len(ft):
    for runaway, g in ft.groupby("runaway"):
        print(f"joint moved {'more' if runaway else 'less'} than 5 cm from its start: {len(g)} sessions, "
              f"converged {int(g['converged'].sum())}, right {int(g['right'].sum())} ({g['right'].mean():.2f})")
""")

md(r"""
As recorded, a session whose spine fit ran off was wrong in 9 of 16, the others in 16 of 121, and
the fits that ran off converged in 3 of 16. The what-if `fitting.BOUNDED_SPINE` holds the joint within 4 cm of its start, smoothly
(`SPINE_OFFSET_BOUND`: the offset's change is 4 cm times the tanh of its parameter over 4 cm, the
same to first order near the start; a lumbar spine lies a few centimetres behind the line, and the
lab draws 1–3 cm behind it, or on it). It was the spine candidate of a copy of the code for 19 read
sessions (`data/sweep/current/bounded_spine.json`): 15 of the 16 whose joint ran off (eight wrong,
seven right; not 230077, whose 5.01 cm the scan that picked them rounded to 5.00, and which is
right on the code of that day) and four other spines, three right and one a miss (290077). The
sessions of the older splits that it made right were diagnosed again on the code of that day
(`d3c8014`, the joint unbounded), whose keys
(`KEY_FIRST`) came after their records (`bounded_spine_fixed.json`):
""")

code(r"""
bounded = load(Path(current_dir) / "bounded_spine.json")
bounded_fixed = load(Path(current_dir) / "bounded_spine_fixed.json")
if bounded is None or bounded_fixed is None:
    print("the what-if's files are not there (data/README.md names the commands)")
else:
    today = {r["seed"]: r["after"] for r in bounded_fixed["sessions"]}
    rows = []
    for r in bounded["sessions"]:
        # the code before the bound (d3c8014): the re-run where the record is older code's and the
        # verdict changed, else the record (seeds 290000+: the code of cae4a95, which decided as d3c8014's)
        now = today.get(r["seed"], r["before"])
        c = next(c for c in r["after"]["candidates"] if c["cause"] == "two_segment_torso")
        rows.append({"seed": r["seed"], "hidden": " + ".join(r["hidden"]), "signature": r["signature_over_noise"],
                     "joint unbounded": lab_sweep.verdict_text(now), "right": now["correct"],
                     "joint bounded": lab_sweep.verdict_text(r["after"]), "right ": r["after"]["correct"],
                     "spine fit converged": c["converged"]})
    bt = pd.DataFrame(rows).set_index("seed")
    display(bt.round(2))
    print(f"sessions: {len(bt)}; right with the joint unbounded {int(bt['right'].sum())}, bounded {int(bt['right '].sum())}")
    print("mended: " + (", ".join(map(str, bt.index[~bt["right"] & bt["right "]])) or "none")
          + "; broken: " + (", ".join(map(str, bt.index[bt["right"] & ~bt["right "]])) or "none"))
""")

md(r"""
With the joint held near the line, the three single spines of the blind split given a stiffening
(290071, 290077, 290079) are named right, and so is one spine with a pull (190091); no verdict of
the 19 turned wrong. The bounded fits still stop at their iteration limit in 17 of the 19 (they
are not yet fits to convergence), and the three it leaves wrong are pairs (a stiffening or a damping under a spine). This is a what-if on read
sessions, not a measurement: the bound is physics, not a number chosen on them (from 6 cm behind the
line to 2 cm in front of it: wider than the lab's 0–3 cm behind, a fraction of a torso's depth),
but the sessions were picked because the
fits ran off. Before it could be the spine candidate it had to leave a calibration split's
verdicts and false alarms as they were. The split of seeds 270000 and up (`calibration5`) was
diagnosed again with it, every session with nothing hidden and every session with a spine hidden
or named (`data/sweep/current/bounded_calibration5.json`), against that split's verdicts on the
code before it (its records, or their re-runs with `KEY_FIRST` where the keys came after them):
""")

code(r"""
check5 = load(Path(current_dir) / "bounded_calibration5.json")
keyed_runs = [load(Path(current_dir) / f) for f in ("key_first_45.json", "key_first_3.json")]
if check5 is None or any(k is None for k in keyed_runs):
    print("the check's files are not there (data/README.md names the commands)")
else:
    # the code before the bound: the keyed re-run where there is one, else the split's record
    before_bound = {r["seed"]: r["after"] for k in keyed_runs for r in k["sessions"]}
    rows = []
    for r in check5["sessions"]:
        now = before_bound.get(r["seed"], r["before"])
        c = next(c for c in r["after"]["candidates"] if c["cause"] == "two_segment_torso")
        rows.append({"seed": r["seed"], "hidden": " + ".join(r["hidden"] + r["outside"]) or "none",
                     "signature": r["signature_over_noise"],
                     "joint unbounded": lab_sweep.verdict_text(now), "right": now["correct"],
                     "joint bounded": lab_sweep.verdict_text(r["after"]), "right ": r["after"]["correct"],
                     "spine fit converged": c["converged"]})
    ct = pd.DataFrame(rows).set_index("seed")
    moved = ct[ct["joint unbounded"] != ct["joint bounded"]]
    print(f"sessions: {len(ct)}; verdicts that moved: {len(moved)}")
    display(moved.round(2))
    nones = ct[ct["hidden"] == "none"]
    print(f"none sessions: {len(nones)}; a cause named with the joint unbounded {int((nones['joint unbounded'] != 'nothing').sum())}, "
          f"bounded {int((nones['joint bounded'] != 'nothing').sum())}")
    spines = ct[[("two_segment_torso" in h) for h in ct["hidden"]]]
    print(f"spine sessions: {len(spines)}; right with the joint unbounded {int(spines['right'].sum())}, bounded {int(spines['right '].sum())}")
    print(f"spine fits converged, bounded: {int(ct['spine fit converged'].sum())} of {len(ct)}")
""")

md(r"""
One verdict of the 45 moved, and from wrong to wrong (270090, a stiffening under a spine, now named
the stiffening instead of the spine); no `none` session was given a cause, and the spine sessions
were right as often. So the bound was adopted as the spine candidate (`fitting.CANDIDATES`), and
the book's five sessions diagnosed again (`make diagnoses`): their verdicts are the same. The
spine's fits still stop at their iteration limit often, as in the read sessions above: that the
joint can no longer run off makes them plausible bodies, not converged fits.
""")

md(r"""
### Blind, on seeds 310000 and up: the spine's joint bounded

The test split of seeds 310000 and up is drawn by the same plan as the four before it, on seeds no
rule was chosen on. It is to run once, on the code of `881ba15` (every rule as on seeds 290000 and
up, and the spine candidate's joint held within 4 cm of its start), its figures printed before
any of its records is read, beside the split of seeds 290000 and up, blind for the code before
the bound (now `development10`). It has not been run to its end yet:
""")

code(r'''
def spine_offsets(sw):
    """The spine candidate's fits on a split's spine sessions: the joint's offset (m, negative
    behind the shoulder-hip line), whether the fit converged, and whether the verdict was right."""
    rows = []
    for rec in sw["cases"]:
        if "error" in rec or "two_segment_torso" not in rec["effects"]:
            continue
        c = next(c for c in rec["candidates"] if c["cause"] == "two_segment_torso")
        rows.append({"seed": rec["seed"], "offset (m)": c["parameters"]["spine_offset"],
                     "converged": c["converged"], "right": rec["correct"]})
    return pd.DataFrame(rows).set_index("seed")


if test is not None:
    blind_split(("seeds 290000+, before the bound (blind then)", former10["cases"] if former10 else None),
                "seeds 310000+, test (blind)", test, "seeds 310000+")
    so = spine_offsets(test)
    if len(so):
        print(f"spine sessions: {len(so)}; the fitted joint {so['offset (m)'].min():+.3f} to {so['offset (m)'].max():+.3f} m "
              f"from the line; fits converged {int(so['converged'].sum())}; right {int(so['right'].sum())}")
    wrong_at_2(test)
    s_test = test["summary"]
    print(f"sweep_accuracy: {fmt(s_test['accuracy'])}")
    print(f"sweep_false_alarm_rate: {fmt(s_test['false_alarm_rate'])}")
    print(f"sweep_accuracy_signature_ge_2: {fmt(s_test['accuracy_signature_ge_2'])}")
else:
    print("the test split is not there (make sweep)")
''')

md(r'''
## Truth appendix (the analysis above never read this)

The lab keeps what it hid in `data/truth/`. Only now, after the verdict, does the chapter open it,
when there is one (a reader's own session has none).
''')

code(r'''
# d.result and dk.result, not r and rk: cells above reuse such short names in their loops
for folder, res in ((session, d.result), (outside_session, dk.result)):
    truth_file = Path(folder).parent.parent / "truth" / (Path(folder).name + ".json")
    print(f"{Path(folder).name}:")
    if not truth_file.exists():
        print("  no truth file: this is a reader's own session")
        continue
    truth = json.loads(truth_file.read_text())
    print("  hidden:", [f"{e['name']} ({e['law']} law, magnitude {e['magnitude']:.3g})" for e in truth["spec"]["effects"]] or "nothing")
    print("  signature / noise:", round(truth["signature_over_noise"], 1))
    for e in truth["spec"]["effects"]:
        if e["name"] == "two_segment_torso":      # where the lab's spine joint is (its law "offline": behind the line)
            sh = e["shape"]
            where = (f"{100 * sh['offset']:.1f} cm behind the shoulder-hip line" if e["law"] == "offline"
                     else "on the shoulder-hip line")
            print(f"  the spine joint: {where}; the split drawn at {sh['length_fraction']:.2f} of the torso's "
                  f"length and {sh['mass_fraction']:.2f} of its mass above the joint")
    print(f"  diagnosis named: {res['causes'] or 'nothing'}; unexplained: {res['unexplained']}")
''')

md(r'''
## What the diagnosis gets wrong

- It can only **name** what it has a candidate for. Outside the vocabulary, the best it can do is
  "unexplained", and only when the missing effect leaves structure the null does not explain: a
  small elbow give that looks like a shoulder effect is named as one (the sweep's `outside` rows; on
  seeds 150000 and up two of the four elbows were named a stiffening shoulder, unflagged, and on
  seeds 210000 and up one, at a signature of 1.8, a bar damping; on seeds 250000 and up one, at
  4.1, a pull, and another, at 3.2, passed with nothing named and no flag).
  A knee that bends is caught by the legs' rigidity test, but a candidate that mimics part of it
  is still named beside the flag (`swing_knee`: a stiffening shoulder, under the warning that it
  is not adequate); the flag, not the name, is the verdict there. Hands that slip round the bar leave no
  structure at all: the fitted friction coefficient absorbs nearly all of a slip (the four slips
  of the test split of seeds 110000 and up left residual signatures of 0.05-0.27 of the noise, where
  their signatures were 1.8-5.5 times it). Only the friction check sees them (on seeds 150000 and
  up, at 6 standard errors, it saw one slip of four; on seeds 210000 and up, at 4.5, all four, the
  mildest by 0.4), and only when the slip needs the coefficient
  more than `FRICTION_DEFICIT` standard errors below its measurement: a mild slip, or a grip whose
  friction was measured loosely (a large standard error), passes unseen.
- The null is **linearised** around the fit. Where the fit is strongly nonlinear (a trial that
  starts just before the handstand) it is too narrow; `NULL_SCALE` widens it by a factor chosen on
  the calibration sweep, which is an empirical patch, not a derivation.
- The candidates' laws are simple and their time profiles fixed (pulses at set times from the
  bottom, one profile for every trial). When the true law differs, the extended model leaves a
  remainder above the noise, and the structure tests may then call the session unexplained even
  though the cause was named. The largest such remainder is the clock: the lab times a pull or a
  spine's bend by the bottom of a straight-body swing, which moves by 9-54 ms against the data's
  bottom from trial to trial, and keyed to the lab's clock the candidates leave a median of about a
  quarter of the power they leave now (the section "What the pair leaves"); in two-effect sessions
  that remainder is as large as the second effect's own trace, and the second is turned away. A
  key of each trial's own finds that clock from the data, but it cannot name a cause: its null is
  blind where the profile is zero. It enters only once a pull or a spine is named (`KEY_FIRST`),
  where it mended three two-effect sessions of the calibration splits and broke one of 100 (a
  keyed pull that takes up a stiffening beside it); it does nothing for a pull or a spine named
  second, nor for a first cause the unkeyed test missed, and on the blind split of seeds 290000
  and up it changed no verdict (kept in 13 of 37 sessions, each diagnosed again without it). The
  damping candidate is viscous with a quadratic drag: a quadratic damping's loss no longer falls to
  the hands' friction, so the friction check could be made stricter (`FRICTION_DEFICIT` 4.5, was
  6), but a damping of another law, the lab's dry friction in the bar's fittings, is named on most
  sessions with *more* hand friction than was measured, and on some (170015, 190088) not named at
  all.
- The spine is seen through the shoulder–hip marker distance and the legs' orientation; a small bend
  that keeps the chord length is below what five trials resolve.
- Below the detection limit the verdict is "nothing the candidates describe is missing" although
  something is: on `swing_torque_spine` (residual signature about 0.2 x the noise) every gain stays
  below its threshold, and the spine goes unnamed. That is the honest answer at that level, and the
  detection table says how rare a detection there is. With the earlier `NULL_SCALE` of 1 the verdict
  was worse, not emptier: a stiffening shoulder gained a few tenths of a percent, just beyond its
  narrower null, and was named. The null makes such a name rare when *nothing* is missing; it cannot
  say *which* effect a barely visible remainder belongs to.
- Two effects at once are its weakest case: the second cause must pass a stricter test, and a
  first cause that partly mimics the second (a stiffening shoulder and a pull at the bottom) can
  hide it. On the test split of seeds 110000 and up it named one of the two hidden effects in all
  twelve two-effect sessions and missed the other in six, six of its seven errors at a signature of
  twice the noise or more (on the single-effect sessions there it was right on 47 of 48); on seeds
  130000 and up, and again on 150000 and up, it missed the other in seven, on seeds 210000 and
  up in four, four of its five errors at that signature, and on seeds 230000 and up, with
  `SECOND_HELD`, in four again, and on seeds 250000 and up, with the first cause's model fitted
  again before its second round, in four (all four of its misses at that signature), and on seeds
  290000 and up, with the keys, in three of twelve. A stiffening
  together with a pull named as the pull alone (110089, 230083, 230089) is the commonest such miss, on every split: the stiffening on top of the pull
  keeps too little of its gain alone to pass `SECOND_RETAIN`, as false seconds do, and the share of
  the pull's structure it removes is often no larger than theirs (`SECOND_HELD` names it only when
  it removes at least 55 % of it). That is no threshold's fault: linearised, the pull's model
  reproduces about nine tenths of a stiffening's signal on these swings (the unabsorbed share,
  0.05-0.17), so the pair is below what five such trials resolve; trials of different amplitude
  would part them (noise-free, a pull removes 0.87 of a stiffening's residual power with the
  lab's releases and 0.46 with releases spread to below the horizontal: the section "Would trials
  of different amplitude part them?"). Such trials do not mend two effects in general, though: on
  a whole calibration split of them (seeds 270000 and up) 6 of the 12 two-effect sessions were
  right, four of the misses flagged `unexplained`, the true second turned away by the guards
  against mimicry (a damping law not the candidate's that leaves structure, a spine's model that
  takes up a pull). The converse was as common: a false second stiffening or pull on
  top of a single spine or pull (four of the nine misses on seeds 230000 and up). Most of those came
  from a first cause's model left in a poorer minimum, which `REFIT_MARGIN` now mends; on seeds
  250000 and up no single effect at twice the noise was given a false second, but on seeds 290000
  and up three spines were given a stiffening (once named first), whose extended model took most
  of the structure the spine's candidate left: a spine law wider than the candidate's, which a
  stiffening stands in for. Which part of the law is not known. It is not the torso's split:
  given the lab's own split, three of four such spines stayed wrong, and a candidate that fits
  the split mends them only with torsos no gymnast has (the what-if `WIDE_SPINE`, not adopted).
  What the records show instead, on two of the three, is a failed fit: the spine's model kept the
  bend small and moved its joint 9–21 cm off the shoulder–hip line, unconverged. Held within 4 cm of its start
  (`BOUNDED_SPINE`, a what-if on 19 read sessions), it names all three right and breaks none.
  It is now the spine candidate (on the 45 `none` and spine sessions of `calibration5` it moved one
  verdict, wrong to wrong, and gave no false alarm), but no blind split has measured it yet, and
  its fits still stop at their iteration limit often: a joint that cannot run off makes them
  plausible bodies, not converged fits.
- The lab can be wrong too. Its pairs of an active shoulder with a bending spine were absurd until
  the fault above was found (the diagnosis answered "the fit failed", which was honest), and its
  pairs of an active and a stiffening shoulder held one effect. A sweep measures the diagnosis only
  as well as the lab makes its sessions; the lab's own tests (energy, statics, the independent
  derivations, every pair against its parts) are what make the figures worth reading.
- The sweep measures the rule on the lab, not on the world (see above).

## Exercises

1. Diagnose `../data/sessions/swing_none` (re-run this chapter with `-p session
   ../data/sessions/swing_none`). How far below their thresholds are the four candidates' gains?
2. Make a session whose elbows give under load (`gymbar lab --out /tmp/E --truth /tmp/E.json
   --effect elbow --seed 3 --magnitude 0.4`) and diagnose it (`gymbar diagnose /tmp/E`). Which
   structure test fires now, and which stays quiet that fired for `swing_knee`? What is named?
3. How low could `NULL_SCALE` go before the calibration sweeps' `none` sessions give two false
   alarms (use `margins(pooled)`)? Replay the rules at that value (`dg.replay(rec, null_scale=...)`
   for every record of `pooled`): how many single-effect sessions does it gain?
4. Run `seconds(former)`: does the former test split keep the gap that `SECOND_RETAIN` was placed
   in? Does `structure kept` separate its groups better?
5. Replay the blind split's records (`test["cases"]`) with `grid_replay` at the grid's best
   structure share (`second_structure=0.6`, the rest as they are). Which verdicts move? Why would
   choosing the share there, rather than on the calibration splits, not be a test of it?

```{admonition} Solutions
:class: dropdown

1. All four gains sit below their thresholds, the structure tests stay within their nulls and the
   remaining RMS is at the noise: "nothing the candidates describe is missing".
2. The arms' test: the bar–shoulder distance varies beyond what the shoulder spring allows (about
   1.5 noise units above its null's median), while the legs' test, the knee's, stays quiet. The
   verdict is `unexplained: yes`. A free pull of the shoulders mimics arms that lengthen and
   shorten, so `active_shoulder` is named, with the warning that its extended model is still not
   adequate; as with the knee, the name is not the cause, and the flag and the test that fired
   say where to look.
3. Sort `margins(pooled)["largest margin"]` in descending order: below its second value, two `none`
   sessions are named. Replaying at a lower scale names more causes; count, with
   `lab_sweep.summarize`, what the single-effect rows gain and the `none` rows lose. Lowering the
   scale trades false alarms for detections, and the calibration sweeps, not the test sweep, are
   where that trade may be made. (`replay` returns None where the lower scale would make a candidate
   significant whose structure was never tested: those cases cannot be replayed.)
4. No: on the former test split false seconds kept up to 1.85 of their gain alone, above the
   threshold. Their `structure kept` is not recorded for all of them (only the candidates that
   passed the gain tests have it); where it is, compare the groups. A gap seen on 54 calibration
   sessions was not a law; a larger calibration set, not a number read off a test split, is where a
   rule is chosen.
5. None: every record replays, and the split stays at 52 of 59 right at twice the noise (no false
   alarm; the former test split of seeds 250000 and up, `former9`, stays at 56 of 60). A share picked because it looks best on the split that is then reported has been fitted
   to that split: its figure would no longer estimate what the rule does on sessions it was not
   chosen on. That is why every rule here is chosen on the calibration splits and frozen before a
   new test split is run.
```
''')

write("07_diagnosis.ipynb")
