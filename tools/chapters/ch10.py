"""Source of book/10_own_data.ipynb (run: python tools/chapters/ch10.py, then make notebooks; see source.py)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from source import code, md, write  # noqa: E402

md(r'''
# Bringing your own data

```{admonition} What you will learn
:class: tip
- what a motion-capture recording holds that the session format does not: three dimensions, a
  marker on each side, the lab's own axes and unit, gaps where a camera lost a marker;
- how `gymbar import` makes a session of it, step by step: the marker map, the gap filling, the
  vertical swing plane, the origin at the *unloaded* bar, one trial per swing;
- how to check an import: the out-of-plane residual, the filled gaps, and a diagnosis that must
  agree with the one of the session the recording was made from.
```

Every chapter so far read sessions in the contract's planar CSV format (`docs/session-format.md`).
A lab does not record that. It records **C3D** (or TRC) files: skin markers in millimetres, in the
lab's coordinate frame, left and right, with gaps. This chapter takes such recordings through
`gymbar import` (`gymbar.experiments.mocap`) and then diagnoses the result.

The recordings here come from the virtual lab (`gymbar.lab.mocap.record_session`): it takes the
session `swing_mystery` of chapter 7 and records it as a motion-capture system would: one C3D file
per trial, eight markers (both bar ends, both shoulders, hips and ankles), `z` up, the swing plane
turned by an azimuth about the vertical and leaning 0.3° out of the vertical, the bar centre at
(1.85, −0.62, 2.55) m in the lab's frame, three short gaps per trial, and a static recording of the
bar without the gymnast. Give `recordings`, `markers` and `unloaded` to run the chapter on your own
files.
''')

code(r'''
recordings = None        # list of C3D/TRC files; None: the virtual lab records `session` (below)
markers = None           # marker map (JSON); None: the lab's (docs/marker_map.example.json has the same labels)
unloaded = None          # static recording of the bar without the gymnast
model = "../data/sessions/swing_mystery/model.json"   # the session's model.json
session = "../data/sessions/swing_mystery"            # what the lab records when recordings is None
committed = "../data/diagnosis/swing_mystery.json"    # `make diagnoses`: that session's committed diagnosis
''', tags=["parameters"])

code(r'''
import json
import shutil
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from gymbar.experiments import mocap
from gymbar.core.markers import MARKERS
from gymbar.session import read_session, validate_session, write_session, read_model

plt.rcParams.update({"figure.dpi": 110})
work = Path(tempfile.mkdtemp(prefix="gymbar-ch10-"))
if recordings is None:
    from gymbar.lab.mocap import record_session
    made = record_session(session, work / "c3d", seed=10)
    recordings = sorted(str(p) for p in (work / "c3d").glob("swing_*.c3d"))
    markers, unloaded = str(work / "c3d" / "markers.json"), str(work / "c3d" / "static.c3d")
recs = [mocap.read_recording(p) for p in recordings]
mmap = mocap.read_marker_map(markers)
for r in recs:
    gaps = {lab: int(np.isnan(r.marker(lab)[:, 0]).sum()) for lab in r.labels}
    print(f"{Path(r.source).name}: {len(r.t)} frames at {r.rate:.0f} Hz, {len(r.labels)} markers, "
          f"vertical axis {r.up}; unseen frames: " + ", ".join(f"{k} {v}" for k, v in gaps.items() if v))
''')

md(r'''
## What the cameras saw

A recording is 3-D. The figure shows one trial's markers in the lab's frame, every 15th frame:
each point of the contract is *two* markers here, left and right of the swing plane. The swing
plane is not one of the lab's coordinate planes.
''')

code(r'''
r = recs[0]
fig = plt.figure(figsize=(7, 6))
ax = fig.add_subplot(projection="3d")
for k in range(0, len(r.t), 15):
    for side in (0, 1):
        chain = [mmap.points[p][side] for p in MARKERS]
        xyz = np.array([r.marker(lab)[k] for lab in chain]) * 1e3
        ax.plot(*xyz.T, "-o", ms=2, lw=0.8, color="tab:blue" if side == 0 else "tab:orange")
seen = r.xyz[np.all(np.isfinite(r.xyz), axis=2)]
ax.set_box_aspect(np.ptp(seen, axis=0))          # equal scales: the plane's azimuth shows as it is
ax.set_xlabel("lab X (mm)"); ax.set_ylabel("lab Y (mm)"); ax.set_zlabel("lab Z (mm)")
ax.set_title(f"{Path(r.source).name}: left (blue) and right (orange) markers")
plt.show()
''')

md(r'''
## From a recording to a session

`mocap.import_recordings` does each step of `gymbar import`. The **gaps** are filled first: a
gap of at most 0.1 s by a cubic smoothing spline through the marker's seen samples near it (its
smoothing chosen by generalised cross-validation; an interpolating spline would carry the noise's
slope across the gap), a longer one is refused. Each contract point is then the **mean** of its
markers. The **swing plane** is the vertical plane that fits the points best: `y` is the file's
vertical axis and the normal is the horizontal direction of least spread (an SVD). Last, the
**origin** is the bar centre in the static recording, where the bar carries no load.
''')

code(r'''
trials, rep = mocap.import_recordings(recs, mmap, unloaded=mocap.read_recording(unloaded), trials="whole")
for line in rep.lines():
    print(line.replace(str(work) + "/", ""))
''')

md(r'''
How flat is the swing? The out-of-plane distance of each point over all frames shows what the
projection drops. A bilateral mean sits in the sagittal plane; what is left is the plane's lean
and, in a real lab, the skin's motion.
''')

code(r'''
plane_points = {p: np.concatenate([np.mean([rr.marker(lab) for lab in mmap.points[p]], axis=0) for rr in recs])
                for p in MARKERS}
cloud = np.concatenate([v[np.all(np.isfinite(v), axis=1)] for v in plane_points.values()])
plane = mocap.swing_plane(cloud, rep.up)
fig, ax = plt.subplots(figsize=(7, 3.4))
for p, v in plane_points.items():
    v = v[np.all(np.isfinite(v), axis=1)]
    ax.hist(1e3 * (v - plane.centre) @ plane.normal, bins=40, histtype="step", label=p)
ax.set_xlabel("distance from the fitted vertical plane (mm)"); ax.set_ylabel("frames")
ax.legend(); plt.show()
print(f"plane normal in the lab's frame: {np.round(plane.normal, 4)}; out-of-plane RMS "
      f"{1e3 * plane.out_of_plane_rms:.1f} mm (the limit is {1e3 * mocap.MAX_OUT_OF_PLANE_M:.0f} mm)")
''')

md(r'''
The higher a point, the farther out of the vertical plane a leaning swing takes it: the ankles
spread most. A lean of 0.3° moves a point 2 m from the bar by 10 mm out of the plane, but shortens
its in-plane height by only 2 m × (1 − cos 0.3°) = 0.03 mm, which is what the projection costs.

A filled gap, next to the samples the spline saw:
''')

code(r'''
best = None                     # the longest single gap of any marker
for rr in recs:
    for lab in rr.labels:
        for a, b in mocap.gap_runs(np.isnan(rr.marker(lab)[:, 0])):
            if best is None or b - a > best[3] - best[2]:
                best = (rr, lab, a, b)
rr, lab, a, b = best
filled, _ = mocap.fill_gaps(rr, [lab], mocap.MAX_GAP_S)
k = np.arange(a, b)
win = slice(max(0, a - 25), b + 25)
fig, ax = plt.subplots(figsize=(7, 3.4))
ax.plot(rr.t[win], 1e3 * rr.marker(lab)[win, 2], "o", ms=3, label="seen samples")
ax.plot(rr.t[k], 1e3 * filled.xyz[k, 0, 2], "x", color="tab:red", label="filled")
ax.set_xlabel("time in the recording (s)"); ax.set_ylabel(f"{lab}, lab Z (mm)")
ax.set_title(f"{Path(rr.source).name}: a gap of {len(k)} frames"); ax.legend(); plt.show()
''')

md(r'''
## The imported session, diagnosed

The import writes a session like any other (`write_session` validates it first). The diagnosis
cannot tell it from a session written directly: it must reach the same verdict as chapter 7's
diagnosis of `swing_mystery`.
''')

code(r'''
out = work / "imported"
write_session(out, read_model(model), trials)
print("validate:", validate_session(out) or "OK")
from gymbar.analysis.diagnosis import diagnose, report
d = diagnose(read_session(out), quiet=True)
print(report(d))
''')

code(r'''
ref = json.loads(Path(committed).read_text())
print(f"imported:  causes {d.result['causes']}, unexplained {d.result['unexplained']}")
print(f"committed: causes {ref['causes']}, unexplained {ref['unexplained']}  ({committed})")
assert d.result["causes"] == ref["causes"] and d.result["unexplained"] == ref["unexplained"]
shutil.rmtree(work)          # the chapter's scratch folder (its recordings, the imported session) is not kept
''')

md(r'''
## The same thing from the command line

```bash
gymbar import trial_*.c3d --markers docs/marker_map.example.json --unloaded bar_static.c3d \
    --trials whole --model model.json --out sessions/anna
gymbar diagnose sessions/anna --out anna.json
```

One long recording with several giants in it is split into one trial per swing, handstand to
handstand, from the arm angle (`--trials all`, the default, or `--trials N`). Without `--model`,
`model.json` is assembled from the measurement chapters' result files (`--results data/`, with
their standard errors; `--bar-mass` gives the one value no chapter measures). A recording that
cannot be used gets one message naming the file and the marker, key or frames: a truncated C3D,
labels the map names but the file lacks, an unknown unit, a swing too far out of its plane, a gap
too long to fill, no complete swing.

## What the import gets wrong

- **The swing plane is assumed vertical.** A swing that leans is projected onto the vertical plane;
  its heights shrink by the cosine of the lean (negligible below a few degrees), and its
  out-of-plane RMS grows with the lean until the import refuses it.
- **A filled sample is an estimate.** The spline cannot know a lost sample's own noise: a filled
  point is off by about the noise, and the diagnosis does not know which frames were filled.
- **`x` may come out either way round.** Nothing in four points says which side the gymnast faces in
  the plane's normal; the contract allows either direction and the diagnosis mirrors every trial to
  one facing.
- **Bilateral means hide asymmetry.** A gymnast who swings with one shoulder ahead of the other
  lands in the plane as their mean.

## Exercises

1. Record `swing_none` with a lean of 2° (`record_session(..., tilt_deg=2.0)`) and import it. How
   far out of the plane is it, and how much does the projection shorten the ankle's height?
2. Make a gap longer than 0.1 s in one recording and import it. What does the message say? Which
   option lets the import fill it, and why might that be unwise?
3. Write a recording as TRC (`mocap.write_trc`) and import it. What does the import need that the
   C3D file gave by itself?

```{admonition} Solutions
:class: dropdown

1. The out-of-plane RMS grows about in proportion to the lean: roughly the RMS height of the
   points times sin 2°, a few centimetres, which is above the 20 mm limit, so the import refuses
   unless `--max-out-of-plane` is raised. The height shrinks by 2 m × (1 − cos 2°) ≈ 1.2 mm at the
   ankle.
2. It names the marker, the frames (1-based, as in the file) and the gap's length; `--max-gap`
   raises the limit. Across a long gap the spline guesses a swing phase it never saw: at the bottom
   of a giant a marker moves 10 m/s, so a 0.2 s gap is a 2 m arc.
3. The vertical axis: TRC has no field for it, so `--up` (for example `--up +z`) is required.
```
''')

write("10_own_data.ipynb")
