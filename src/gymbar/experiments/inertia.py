"""Subject-specific segment inertia: Yeadon (1990) solids lumped into the model's three segments.

The source paper estimated "body segment moments of inertia, masses, and mass centers with the
inertia model of Yeadon (1990) using 95 measurements" and corrected the total to the measured body
mass "by scaling all limb masses equally".  This module does the same with the ``yeadon`` package
(which builds the 40 stadium solids and the head's semi-ellipsoid and sums their inertia):

1. :func:`read_measurements` reads and validates a Yeadon measurement file (YAML ``name: value``
   lines, the 95 names of ``yeadon.Human.measnames`` plus ``measurementconversionfactor``);
   :func:`read_subject` reads the scale and stadiometer readings (``subject.json``).
2. :func:`build_human` makes the ``yeadon.Human`` (Dempster's densities by default, left and right
   limbs averaged), capturing the stadia yeadon had to repair.
3. :func:`lump_segments` combines yeadon's segments into the planar model's three
   (``yeadon.Human.combine_inertia``): ``arms`` = both arms A1, A2, B1, B2 (upper arms,
   forearm-hands); ``torso`` = pelvis, thorax and chest-head P, T, C; ``legs`` = both legs J1, J2,
   K1, K2 (thighs, shank-feet).
4. :func:`correct_limb_masses` scales arms and legs by one factor so the total equals the measured
   mass (head and trunk unchanged).

Units and conventions
---------------------
* SI throughout: m, kg, kg m^2.  Measurement files may be in any length unit: every value is
  multiplied by the file's ``measurementconversionfactor`` (0.01 for centimetres) to get metres.
* yeadon's frame: origin at the centre of the lowest trunk stadium Ls0, which is at the level of
  the hip joint centres; ``z`` up the body, ``x`` to the subject's left, ``y`` front-to-back.
  The sagittal plane of the swing is the ``y-z`` plane, so a segment's **in-plane moment of
  inertia** is its ``I_xx`` (about the left-right axis through its own mass centre).
* The default yeadon posture (every joint angle zero) is the straight body with the arms hanging
  by the sides and the feet pointed (the foot solids continue the leg line beyond the ankle, as a
  gymnast's pointed toes do).  All three lumped mass centres then lie on the body's long axis.
* Segment lines (the contract's ``length`` and ``com``, measured from the proximal end):
  arms from the bar centre to the shoulder joint centre (the midpoint of the two shoulder joint
  centres), torso from the shoulder to the hip joint centre (midpoint of the two hip joint
  centres), legs from the hip to the ankle joint centre.  Lengths come straight from the
  measurements: shoulder to wrist ``La4L``/``Lb4L`` plus wrist to bar centre (default: the
  knuckle level ``La6L``/``Lb6L``, where the bar lies across the palm at the base of the fingers),
  hip to shoulder ``Ls4L``, hip to ankle ``Lj5L``/``Lk5L`` (left and right averaged).
* Feet: the model's legs end at the ankle marker, but the feet are part of the swinging body; their
  mass is lumped into ``legs`` at their yeadon position (beyond the ankle, toes pointed), which
  moves the legs' mass centre and adds to their inertia.  Hands are likewise part of ``arms``,
  straight (fingers not curled round the bar).

yeadon 2.0.1 quirks this module works around
--------------------------------------------
* ``Human(path)`` with a positive ``totalmass`` in the file scales the *class-level* density table,
  so every later ``Human`` would be scaled too; and its reader's errors do not name the file.  Here
  the file is read by :func:`read_measurements` and yeadon gets a dict of metres (``totalmass`` is
  never passed; the measured mass comes from ``subject.json``).
* Its right-arm solids are built from the left arm's stadia; with the limbs averaged (the default,
  ``symmetric=True``, always used here) the two are identical anyway.
* Where a perimeter and a width are inconsistent (perimeter/width outside [2, pi]) yeadon warns,
  prints, and replaces the stadium by a circle of the given perimeter; :func:`build_human` captures
  these repairs and returns them instead.
"""
from __future__ import annotations

import contextlib
import io as _stdio
import json
import math
import numbers
import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd
import yaml
import yeadon

from gymbar.files import DataError, capped, closest, read_text, write_json_atomic

__all__ = [
    "MEASUREMENT_NAMES",
    "SEGMENTS",
    "YEADON_PARTS",
    "MeasurementError",
    "Segment",
    "read_measurements",
    "read_subject",
    "build_human",
    "lump_segments",
    "correct_limb_masses",
    "chain_inertia",
    "segments_table",
    "model_segments",
    "write_segments",
    "draw_solids",
    "draw_chain",
]

#: the 95 Yeadon measurement names, in yeadon's order
MEASUREMENT_NAMES: tuple[str, ...] = tuple(yeadon.Human.measnames)
#: the model's segments, proximal to distal from the bar
SEGMENTS = ("arms", "torso", "legs")
#: yeadon segments lumped into each model segment
YEADON_PARTS = {
    "arms": ("A1", "A2", "B1", "B2"),
    "torso": ("P", "T", "C"),
    "legs": ("J1", "J2", "K1", "K2"),
}
#: which model segments are limbs (scaled by the mass correction)
LIMBS = ("arms", "legs")
#: yeadon's default density set (Yeadon 1990 tabulates Dempster's, Clauser's and Chandler's; the
#: source paper does not say which it used)
DENSITY_SET = "Dempster"
#: a converted measurement longer than this (m) means a wrong conversion factor
MAX_MEASUREMENT_M = 2.5
#: at most this many too-long measurements are listed (the rest are counted)
MAX_REPORTS = 3
#: plausible ranges for the subject file, to catch unit slips (g, cm)
SUBJECT_RANGES = {"mass_kg": (15.0, 200.0, "kg"), "height_m": (0.8, 2.5, "m")}
#: a lumped mass centre farther than this (m) from the body's long axis breaks the planar lumping
MAX_OFF_AXIS_M = 1e-9


class MeasurementError(DataError):
    """A measurement or subject file is unusable.  ``.problems`` lists every problem found."""


@dataclass(frozen=True)
class Segment:
    """One planar segment, as in the contract's ``model.json``.

    ``length`` (m) proximal joint to distal joint; ``mass`` (kg); ``com`` (m) from the proximal
    end along the segment line; ``inertia`` (kg m^2) in-plane, about the segment's own mass centre.
    """

    length: float
    mass: float
    com: float
    inertia: float


# --------------------------------------------------------------------------- reading


def _describe(v) -> str:
    if v is None:
        return "empty"
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, str):
        return f"text {v!r}"
    if isinstance(v, (list, dict)):
        return f"a {'list' if isinstance(v, list) else 'mapping'}"
    return f"{type(v).__name__} {v!r}"


def _as_number(v):
    """A finite float, or None if ``v`` is not a number (text that reads as a number counts)."""
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, numbers.Real):
        x = float(v)
    elif isinstance(v, str):
        try:
            x = float(v.strip())
        except ValueError:
            return None
    else:
        return None
    return x


def _load_pairs(src: str, text: str):
    """``[(key, value, line), ...]`` of a flat YAML mapping, or raise MeasurementError."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise MeasurementError(
            f"{src}: not a readable measurement file ({problem}{where}); expected one 'name: value' per line"
        ) from None
    if root is None:
        raise MeasurementError(f"{src}: is empty; expected the 95 Yeadon measurements as 'name: value' lines")
    if not isinstance(root, yaml.MappingNode):
        raise MeasurementError(f"{src}: is not a list of 'name: value' lines; expected the 95 Yeadon measurements")
    pairs = []
    for knode, vnode in root.value:
        line = knode.start_mark.line + 1
        key = knode.value if isinstance(knode, yaml.ScalarNode) else str(knode.value)
        if isinstance(vnode, yaml.ScalarNode):
            if vnode.tag.endswith((":int", ":float", ":null", ":bool")):
                value = yaml.safe_load(vnode.value) if vnode.value.strip() else None
            else:
                value = vnode.value
        elif isinstance(vnode, yaml.SequenceNode):
            value = []
        else:
            value = {}
        pairs.append((str(key), value, line))
    return pairs


def read_measurements(path: str | os.PathLike) -> dict[str, float]:
    """Read a Yeadon measurement file; return the 95 measurements in **metres**, keyed by name.

    The file (yeadon's format, YAML) has one ``name: value`` per line: the 95 names of
    :data:`MEASUREMENT_NAMES`, ``measurementconversionfactor`` (file unit -> metres: 0.01 for
    centimetres, 1 for metres) and optionally ``totalmass`` (ignored here: the measured mass comes
    from the subject file, see :func:`read_subject`).  Every measurement must be a finite number
    ``> 0``; a missing, repeated or unknown name, text, a zero or negative value, or a converted
    length beyond :data:`MAX_MEASUREMENT_M` is an error.  Raises :class:`MeasurementError` listing
    every problem, each naming the file, the line and the measurement.
    """
    src = str(path)
    text = read_text(path, "a Yeadon measurement file (95 'name: value' lines)", MeasurementError)
    pairs = _load_pairs(src, text)
    problems: list[str] = []
    seen: dict[str, int] = {}
    raw: dict[str, float] = {}
    factor = None
    unit = "in the file's unit"
    known = set(MEASUREMENT_NAMES) | {"measurementconversionfactor", "totalmass"}
    unknown: list[tuple[str, str]] = []
    for key, value, line in pairs:
        where = f"{src}: line {line}"
        if key in seen:
            problems.append(f"{where}: '{key}' appears again (first at line {seen[key]}); expected each measurement once")
            continue
        seen[key] = line
        if key not in known:
            unknown.append((key, where))
            continue
        x = _as_number(value)
        if key == "totalmass":
            if x is None or not math.isfinite(x):
                problems.append(f"{where}: 'totalmass' is {_describe(value)}; expected a number in kg "
                                "(or -1; it is not used: the measured mass comes from the subject file)")
            continue
        if x is None:
            problems.append(f"{where}: '{key}' is {_describe(value)}; expected a positive number {unit}")
        elif not math.isfinite(x):
            problems.append(f"{where}: '{key}' is {value!r}; expected a finite positive number {unit}")
        elif x <= 0:
            kind = "zero" if x == 0 else "negative"
            problems.append(f"{where}: '{key}' is {x!r} ({kind}); expected a positive number {unit}")
        elif key == "measurementconversionfactor":
            factor = x
        else:
            raw[key] = x
    absent = [k for k in known if k not in seen]
    for key, where in unknown:
        # a name that differs only in case, else the closest name the file lacks, else any close name
        close = closest(key, sorted(absent)) or closest(key, sorted(known))
        hint = f" (did you mean '{close}'?)" if close else ""
        problems.append(f"{where}: unknown measurement '{key}'{hint}; expected only the 95 Yeadon names, "
                        "measurementconversionfactor and totalmass")
    if "measurementconversionfactor" not in seen:
        problems.append(f"{src}: 'measurementconversionfactor' is missing; expected the factor from the file's "
                        "unit to metres (0.01 for centimetres, 1 for metres)")
    missing = [k for k in MEASUREMENT_NAMES if k not in seen]
    if missing:
        shown = ", ".join(f"'{k}'" for k in missing[:12])
        more = f" and {len(missing) - 12} more" if len(missing) > 12 else ""
        problems.append(f"{src}: missing measurement{'s' if len(missing) > 1 else ''} {shown}{more}; "
                        f"expected all {len(MEASUREMENT_NAMES)} Yeadon measurements")
    if factor is not None:
        too_long = [f"{src}: line {seen[k]}: '{k}' = {x!r} x measurementconversionfactor {factor!r} = "
                    f"{x * factor:.3g} m, longer than a person; is the conversion factor right "
                    "(0.01 for centimetres, 0.001 for millimetres)?"
                    for k, x in raw.items() if x * factor > MAX_MEASUREMENT_M]
        problems += capped(too_long, src, f"measurements longer than {MAX_MEASUREMENT_M:g} m after conversion",
                           f"lengths up to {MAX_MEASUREMENT_M:g} m (check measurementconversionfactor)", MAX_REPORTS)
    if problems:
        raise MeasurementError(problems)
    return {k: raw[k] * factor for k in MEASUREMENT_NAMES}


def read_subject(path: str | os.PathLike) -> dict[str, float]:
    """Read ``subject.json``: ``{"mass_kg": scale reading, "height_m": stadiometer reading}``.

    Both must be finite numbers within :data:`SUBJECT_RANGES` (which catches grams and centimetres);
    no other keys.  Raises :class:`MeasurementError` naming the file and key.
    """
    src = str(path)
    text = read_text(path, "a JSON object with keys mass_kg, height_m", MeasurementError)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MeasurementError(f"{src}: not valid JSON ({exc.msg} at line {exc.lineno}); "
                               "expected a JSON object with keys mass_kg, height_m") from None
    if not isinstance(data, dict):
        raise MeasurementError(f"{src}: expected a JSON object with keys mass_kg, height_m; got {_describe(data)}")
    problems = []
    out = {}
    for key, (lo, hi, unit) in SUBJECT_RANGES.items():
        if key not in data:
            problems.append(f"{src}: missing key '{key}'; expected a number in {unit}")
            continue
        v = data[key]
        x = None if isinstance(v, (bool, str)) else _as_number(v)
        if x is None or not math.isfinite(x):
            problems.append(f"{src}: key '{key}' is {_describe(v)}; expected a finite number in {unit}")
        elif not lo <= x <= hi:
            problems.append(f"{src}: key '{key}' is {x!r}; expected {lo:g} to {hi:g} {unit} (is the unit right?)")
        else:
            out[key] = x
    for key in data:
        if key not in SUBJECT_RANGES:
            problems.append(f"{src}: unknown key '{key}'; expected only mass_kg, height_m")
    if problems:
        raise MeasurementError(problems)
    return out


# --------------------------------------------------------------------------- yeadon


def build_human(measurements: Mapping[str, float], posture: Mapping[str, float] | None = None,
                density_set: str = DENSITY_SET):
    """The ``yeadon.Human`` of ``measurements`` (metres), and the stadia yeadon repaired.

    ``density_set``: yeadon's ``"Dempster"`` (default, as Yeadon 1990), ``"Chandler"`` or
    ``"Clauser"`` segment densities.  Left and right limbs averaged.  ``posture`` optionally sets some of
    yeadon's joint angles (rad, names of ``yeadon.Human.CFGnames``; default all zero: the straight
    body, arms by the sides).  Returns ``(human, repairs)`` where ``repairs`` lists the stadium
    labels whose perimeter and width were inconsistent, which yeadon replaced by circles of the
    measured perimeter.  yeadon's own warnings and prints are captured, not shown.
    """
    meas = {k: float(measurements[k]) for k in MEASUREMENT_NAMES}
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(_stdio.StringIO()):
        warnings.simplefilter("always")
        human = yeadon.Human(meas, symmetric=True, density_set=density_set)
        if posture:
            cfg = dict(human.CFG)
            for name, angle in posture.items():
                if name not in cfg:
                    raise ValueError(f"posture: unknown yeadon joint angle '{name}'; expected one of "
                                     f"{', '.join(yeadon.Human.CFGnames)}")
                cfg[name] = float(angle)
            human.set_CFG_dict(cfg)
    repairs = []
    for w in caught:
        msg = str(w.message)
        if msg.startswith("Stadium '"):
            label = msg.split("'")[1]
            if label not in repairs:
                repairs.append(label)
    return human, repairs


def _mean_lr(meas: Mapping[str, float], left: str) -> float:
    right = {"a": "b", "j": "k"}[left[1]]
    return 0.5 * (meas[left] + meas[left[0] + right + left[2:]])


def lump_segments(human, grip: float | None = None) -> dict[str, Segment]:
    """The three planar segments of ``human`` (default posture), before any mass correction.

    Masses, mass centres and inertia tensors of each group of yeadon segments
    (:data:`YEADON_PARTS`) are combined by ``human.combine_inertia`` (parallel axes, in yeadon's
    frame); the in-plane moment of inertia is the ``I_xx`` of the group about its own mass centre.
    Segment lines and lengths are as in the module docstring; ``grip`` (m) is the distance from
    the wrist joint centre to the bar centre along the arm (default: the knuckle level, the mean of
    ``La6L`` and ``Lb6L``).  The lengths are read from ``human.meas`` (metres, left and right
    already averaged by yeadon).  ``human`` must be in the default posture (all joint angles zero).
    """
    measurements = human.meas
    if any(abs(a) > 0 for a in human.CFG.values()):
        raise ValueError("lump_segments needs the default yeadon posture (all joint angles zero)")
    if grip is None:
        grip = _mean_lr(measurements, "La6L")
    z_shoulder = measurements["Ls4L"]           # shoulder joint centres above the hip joint centres
    lengths = {
        "arms": _mean_lr(measurements, "La4L") + grip,
        "torso": z_shoulder,
        "legs": _mean_lr(measurements, "Lj5L"),
    }
    # z of each segment's proximal end in yeadon's frame (arms by the sides: the bar centre is below
    # the shoulder; the segment runs up from it to the shoulder)
    proximal = {"arms": z_shoulder - lengths["arms"], "torso": z_shoulder, "legs": 0.0}
    direction = {"arms": +1.0, "torso": -1.0, "legs": -1.0}     # +z or -z from the proximal end
    out = {}
    for name, parts in YEADON_PARTS.items():
        mass, com, inertia = human.combine_inertia(parts)
        com = np.asarray(com, dtype=float).ravel()
        off_axis = math.hypot(com[0], com[1])
        if off_axis > MAX_OFF_AXIS_M:
            raise ValueError(f"{name}: yeadon's mass centre is {off_axis:.3g} m off the body axis; "
                             "the planar lumping assumes the straight, symmetric posture")
        out[name] = Segment(
            length=float(lengths[name]),
            mass=float(mass),
            com=float(direction[name] * (com[2] - proximal[name])),
            inertia=float(np.asarray(inertia)[0, 0]),
        )
    return out


def correct_limb_masses(segments: Mapping[str, Segment], measured_mass: float):
    """Scale arms and legs by one factor so the masses add up to ``measured_mass`` (kg).

    As in the source paper: "the total estimated mass was corrected to match the actual gymnast
    mass by scaling all limb masses equally".  Implemented as a uniform change of the limb solids'
    density: limb masses and in-plane inertias are multiplied by
    ``k = (measured_mass - m_torso) / (m_arms + m_legs)``; lengths and mass centres are unchanged;
    the torso (head and trunk) is untouched.  Returns ``(corrected segments, k)``.
    """
    limbs = sum(segments[n].mass for n in LIMBS)
    k = (measured_mass - segments["torso"].mass) / limbs
    if not k > 0:
        raise ValueError(f"measured mass {measured_mass} kg is not more than the torso's "
                         f"{segments['torso'].mass:.3f} kg: cannot correct by scaling the limbs")
    out = {n: (replace(s, mass=s.mass * k, inertia=s.inertia * k) if n in LIMBS else s)
           for n, s in segments.items()}
    return out, float(k)


def chain_inertia(segments: Mapping[str, Segment], arms: str = "down"):
    """Whole-body mass, mass-centre height and in-plane inertia of the straight planar chain.

    An independent check of the lumping: the segments are put on one vertical line (hip at 0,
    shoulder at ``torso.length``), the arms either ``"down"`` by the sides (yeadon's default
    posture) or ``"up"`` overhead (the straight hang on the bar), and the parallel-axis theorem
    sums each segment's inertia about the whole body's mass centre.  Returns
    ``(mass kg, z_com m, inertia kg m^2)``.
    """
    t, a, g = segments["torso"], segments["arms"], segments["legs"]
    z_s = t.length
    if arms == "down":
        z_arms = z_s - a.length + a.com
    elif arms == "up":
        z_arms = z_s + a.length - a.com
    else:
        raise ValueError(f"arms must be 'down' or 'up', got {arms!r}")
    zs = np.array([z_arms, z_s - t.com, -g.com])
    ms = np.array([a.mass, t.mass, g.mass])
    js = np.array([a.inertia, t.inertia, g.inertia])
    m = ms.sum()
    zc = float(ms @ zs / m)
    return float(m), zc, float(js.sum() + ms @ (zs - zc) ** 2)


# --------------------------------------------------------------------------- tables, files


def segments_table(before: Mapping[str, Segment], after: Mapping[str, Segment]) -> pd.DataFrame:
    """Before/after table of the mass correction (one row per segment plus the total)."""
    rows = []
    for n in SEGMENTS:
        b, c = before[n], after[n]
        rows.append({"segment": n, "length_m": b.length, "com_m": b.com,
                     "mass_yeadon_kg": b.mass, "mass_corrected_kg": c.mass,
                     "inertia_yeadon_kg_m2": b.inertia, "inertia_corrected_kg_m2": c.inertia})
    df = pd.DataFrame(rows).set_index("segment")
    total = df[["mass_yeadon_kg", "mass_corrected_kg"]].sum()
    df.loc["total"] = [np.nan, np.nan, total.iloc[0], total.iloc[1], np.nan, np.nan]
    df["share_corrected_pct"] = 100 * df["mass_corrected_kg"] / total.iloc[1]
    return df


def model_segments(segments: Mapping[str, Segment], subject: Mapping[str, float], digits: int = 6) -> dict:
    """The ``subject`` and ``segments`` parts of a contract ``model.json``, rounded to ``digits``."""
    return {
        "subject": {"mass": round(float(subject["mass_kg"]), digits), "height": round(float(subject["height_m"]), digits)},
        "segments": {n: {k: round(float(getattr(segments[n], k)), digits) for k in ("length", "mass", "com", "inertia")}
                     for n in SEGMENTS},
    }


def write_segments(path: str | os.PathLike, segments: Mapping[str, Segment], subject: Mapping[str, float]) -> Path:
    """Write :func:`model_segments` as JSON (indent 2, contract key order, trailing newline)."""
    path = Path(path)
    data = model_segments(segments, subject)
    total = sum(s["mass"] for s in data["segments"].values())
    if abs(total - data["subject"]["mass"]) > 0.01 * data["subject"]["mass"]:
        raise ValueError(f"{path}: segment masses add up to {total:.3f} kg, not the subject's "
                         f"{data['subject']['mass']} kg; correct the limb masses first")
    return write_json_atomic(path, data)


# --------------------------------------------------------------------------- figures


def _solid_outline(solid, rot, view: str):
    """Projected outline (2 x N) of one yeadon solid in the front (x-z) or side (y-z) view."""
    axis = 0 if view == "front" else 1
    ez = rot[:, 2]
    eh = rot[:, axis]                      # the local axis across the view
    base = np.asarray(solid.pos, dtype=float).ravel()
    if isinstance(solid, yeadon.solid.Semiellipsoid):
        th = np.linspace(0.0, np.pi, 25)
        pts = [base + solid.radius * np.cos(t) * eh + solid.height * np.sin(t) * ez for t in th]
    else:
        half = []
        for st in solid.stads:
            long_ = st.thickness + st.radius
            across_long = (solid.alignment == "ML") == (view == "front")
            half.append(long_ if across_long else st.radius)
        top = base + solid.height * ez
        pts = [base - half[0] * eh, base + half[0] * eh, top + half[1] * eh, top - half[1] * eh]
    pts = np.array(pts)
    return pts[:, axis], pts[:, 2]


def draw_solids(ax, human, view: str = "front", colors: Mapping[str, str] | None = None):
    """Draw yeadon's solids of ``human`` (its current posture), projected on ``ax``.

    ``view``: ``"front"`` (x to the subject's left, z up) or ``"side"`` (y, z).  Solids are coloured
    by the model segment they are lumped into.  Coordinates in m, yeadon's frame.
    """
    colors = colors or {"arms": "tab:orange", "torso": "tab:blue", "legs": "tab:green"}
    for name, parts in YEADON_PARTS.items():
        for p in parts:
            seg = getattr(human, p)
            rot = np.asarray(seg.rot_mat, dtype=float)
            for solid in seg.solids:
                u, v = _solid_outline(solid, rot, view)
                ax.fill(u, v, facecolor=colors[name], edgecolor="k", lw=0.4, alpha=0.45)
    ax.set_aspect("equal")
    ax.set_xlabel(("x, to the subject's left" if view == "front" else "y, front to back") + " (m)")
    ax.set_ylabel("z, up the body (m)")


def draw_chain(ax, segments: Mapping[str, Segment], colors: Mapping[str, str] | None = None, bar_radius: float = 0.02):
    """Draw the straight planar chain hanging with the arms overhead, hips at the origin.

    Joint centres (bar centre, shoulder, hip, ankle) on the body axis, each segment's mass centre
    as a dot of area proportional to its mass, and its radius of gyration about the mass centre as
    a bar (in m, the same frame as :func:`draw_solids` in the side view with the arms up).
    """
    from matplotlib.patches import Circle

    colors = colors or {"arms": "tab:orange", "torso": "tab:blue", "legs": "tab:green"}
    t, a, g = segments["torso"], segments["arms"], segments["legs"]
    z = {"bar": t.length + a.length, "shoulder": t.length, "hip": 0.0, "ankle": -g.length}
    ax.plot([0, 0], [z["ankle"], z["bar"]], "k-", lw=1)
    for name, zz in z.items():
        ax.plot(0, zz, "ks", ms=4)
        ax.annotate(name, (0, zz), xytext=(6, 0), textcoords="offset points", va="center", fontsize=8)
    ax.add_patch(Circle((0, z["bar"]), bar_radius, fc="0.6", ec="k"))
    com = {"arms": z["bar"] - a.com, "torso": z["shoulder"] - t.com, "legs": -g.com}
    for name, s in segments.items():
        k = math.sqrt(s.inertia / s.mass)
        ax.plot([-k, k], [com[name]] * 2, color=colors[name], lw=2)
        ax.scatter([0], [com[name]], s=8 * s.mass, color=colors[name], edgecolor="k", zorder=3,
                   label=f"{name}: {s.mass:.1f} kg")
    ax.set_aspect("equal")
