"""A motion-capture recording (C3D or TRC) made into a session of the contract's format.

A lab records 3-D skin markers: in millimetres (or whatever the file's header says), on both sides of
the body, with gaps where a camera lost a marker, and often one long recording with several swings
in it.  :func:`import_recordings` turns such recordings into a session (``docs/session-format.md``)
in these steps, each of which refuses with a :class:`MocapError` that names the file, and the marker,
key or frames concerned, when its input is not what it needs:

1. **Read** (:func:`read_recording`): C3D with the ``c3d`` package, TRC with ``pandas``.  Positions
   are converted to metres from the file's own unit (``POINT:UNITS``; the TRC header's ``Units``).
   Frames where a marker was not seen are NaN.
2. **Map** (:class:`MarkerMap`): each of the contract's points ``bar``, ``shoulder``, ``hip`` and
   ``ankle`` is the mean of one or more marker labels (left and right, or the two ends of the bar).
3. **Fill the gaps**: a gap of at most ``max_gap`` seconds inside the recording is filled by a cubic
   smoothing spline (``scipy.interpolate.make_smoothing_spline``, its smoothing chosen by
   generalised cross-validation on a fixed grid, :data:`GCV_GRID`) through the marker's seen
   samples near it; a longer gap is refused
   with its marker, frames and length.  Frames at either end where a mapped marker is unseen are dropped (nothing to interpolate
   from).
4. **Resample** to uniform time (cubic spline; as many frames over the same span) if the file's
   times are not uniform.
5. **The swing plane** (:func:`swing_plane`): ``y`` is the file's vertical axis (C3D's
   ``POINT:Y_SCREEN``, or ``up`` when the header does not say); the plane is the vertical plane that
   best fits the points (the SVD of their horizontal coordinates: its normal is the direction of
   least spread).  Its out-of-plane RMS is reported, and a recording farther than
   ``max_out_of_plane`` from it is refused.
6. **The origin** is the centre of the *unloaded* bar: the mean of the bar markers in a static
   recording without the gymnast, or a point given in the recording's coordinates and unit.
7. **Split** (:func:`split_swings`): one trial per swing, handstand to handstand, from the arm
   angle (bar to shoulder, measured from the vertical): ``trials="all"``, the first ``N``, or
   ``"whole"`` (each recording is one trial, as when a lab saves each trial to its own file).

Conventions: positions in metres, times in seconds, the session frame of the contract (origin at the
unloaded bar centre, ``x`` horizontal in the swing plane, ``y`` up).  The writers
(:func:`write_c3d`, :func:`write_trc`) are the readers' inverses, for tests and for the virtual lab.
"""
from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from gymbar.core.markers import MARKERS, TRIAL_COLUMNS
from gymbar.files import DataError

__all__ = ["MocapError", "Recording", "MarkerMap", "Plane", "ImportReport", "read_recording", "read_c3d",
           "read_trc", "write_c3d", "write_trc", "read_marker_map", "recording_unit", "gap_runs", "fill_gaps",
           "swing_plane", "split_swings", "import_recordings", "assemble_model", "UNITS", "MAX_GAP_S",
           "MAX_OUT_OF_PLANE_M"]

#: the length units a recording's header may name, in metres
UNITS = {"mm": 1e-3, "cm": 1e-2, "dm": 0.1, "m": 1.0, "millimeters": 1e-3, "millimetres": 1e-3,
         "meters": 1.0, "metres": 1.0}
#: the longest gap (s) filled by a spline; a longer one is refused
MAX_GAP_S = 0.1
#: the largest out-of-plane RMS (m) accepted: the contract is planar, and a bilateral mean that far
#: out of its plane is no planar swing (or a marker is mislabelled)
MAX_OUT_OF_PLANE_M = 0.02
#: a gap is filled from the seen samples within this many gap lengths (at least FILL_MIN frames) of it
FILL_WINDOW = 3
FILL_MIN = 10
#: the smoothing parameters the gap filler chooses among by generalised cross-validation: ``lam``
#: of ``scipy.interpolate.make_smoothing_spline`` (penalty ``lam * integral f''^2``), as multiples of
#: the cube of the samples' time span (from interpolation to a straight line), on a fixed grid of
#: quarter decades.  A grid, not a continuous search: scipy's own choice (``lam=None``) runs a
#: bounded scalar search on a linear scale over (0, n) whose end point depends on the last bits of
#: the arithmetic, and it moved filled markers by up to 7.6 mm between two CPUs' rounding.
GCV_GRID = 10.0 ** np.arange(-12.0, 2.01, 0.25)
#: times closer to uniform than this (relative to the step) are uniform
UNIFORM_TOL = 1e-3
AXES = {"x": 0, "y": 1, "z": 2}


class MocapError(DataError):
    """A recording, marker map or static recording that cannot be imported (the message says which
    file, which marker, key or frames, and what was expected)."""


@dataclass
class Recording:
    """One motion-capture recording: ``xyz`` (frames, markers, 3) in metres, NaN where a marker was
    not seen; ``t`` (s); ``up``: the file's vertical axis ("+z", "-y", ...) if its header says."""

    source: str
    labels: list
    t: np.ndarray
    xyz: np.ndarray
    up: str | None = None

    @property
    def rate(self) -> float:
        return float(1.0 / np.median(np.diff(self.t))) if len(self.t) > 1 else float("nan")

    def marker(self, label: str) -> np.ndarray:
        return self.xyz[:, self.labels.index(label), :]


# ------------------------------------------------------------------------------------------------ readers
def _unit_scale(unit: str, source: str, key: str) -> float:
    u = str(unit).strip().lower()
    if u not in UNITS:
        raise MocapError(f"{source}: {key}: unknown length unit {unit.strip()!r}; expected one of "
                         + ", ".join(sorted({'mm', 'cm', 'm'})))
    return UNITS[u]


def _axis(text: str | None, source: str, key: str) -> str | None:
    if text is None:
        return None
    s = str(text).strip().lower()
    if len(s) == 1:
        s = "+" + s
    if len(s) != 2 or s[0] not in "+-" or s[1] not in AXES:
        raise MocapError(f"{source}: {key}: {text!r} is not an axis; expected one of +x, -x, +y, -y, +z, -z")
    return s


def read_c3d(path) -> Recording:
    """A C3D file's 3-D points (``c3d`` package).  Invalid samples (a negative residual) are NaN.
    The vertical axis is ``POINT:Y_SCREEN`` if the file has it."""
    import warnings

    import c3d

    path = Path(path)
    src = str(path)
    try:
        with open(path, "rb") as handle, warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)     # "No analog data found in file."
            reader = c3d.Reader(handle)
            labels = [str(s).strip() for s in reader.point_labels]
            expected = int(reader.last_frame - reader.first_frame + 1)
            rate = float(reader.point_rate)
            try:
                unit = reader.get("POINT:UNITS").string_value
            except (AttributeError, KeyError):
                unit = None
            try:
                up = reader.get("POINT:Y_SCREEN").string_value
            except (AttributeError, KeyError):
                up = None
            frames = [points[:, :4].copy() for _, points, _ in reader.read_frames()]
    except FileNotFoundError:
        raise MocapError(f"{src}: no such file") from None
    except MocapError:
        raise
    except Exception as exc:     # the reader's struct/value errors on a damaged file
        raise MocapError(f"{src}: not a readable C3D file (truncated or damaged: {type(exc).__name__}: {exc})") from None
    if len(frames) != expected:
        raise MocapError(f"{src}: truncated C3D file: the header announces {expected} frames, "
                         f"the file holds {len(frames)}")
    if unit is None:
        raise MocapError(f"{src}: POINT:UNITS: missing; expected the points' length unit (mm, cm or m)")
    scale = _unit_scale(unit, src, "POINT:UNITS")
    if not labels or not frames:
        raise MocapError(f"{src}: no 3-D points in the file (POINT:USED is 0 or no frames)")
    data = np.stack(frames)                       # (n, markers, 4)
    xyz = data[:, :, :3] * scale
    xyz[data[:, :, 3] < 0] = np.nan
    t = np.arange(len(frames)) / rate
    return Recording(src, labels, t, xyz, _axis(up, src, "POINT:Y_SCREEN") if up and up.strip() else None)


def read_trc(path) -> Recording:
    """A TRC file (the OpenSim/Motion Analysis text format): header lines, then ``Frame#``, ``Time``
    and three columns per marker; empty cells are gaps.  TRC names no vertical axis."""
    path = Path(path)
    src = str(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise MocapError(f"{src}: no such file") from None
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise MocapError(f"{src}: not a TRC file (expected 'PathFileType' on line 1 and at least 5 header lines)")
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    meta = dict(zip([k.strip() for k in keys], [v.strip() for v in values]))
    if "Units" not in meta:
        raise MocapError(f"{src}: line 2: key 'Units' missing; expected the markers' length unit")
    scale = _unit_scale(meta["Units"], src, "line 3, Units")
    names = lines[3].split("\t")
    if len(names) < 3 or names[0].strip() != "Frame#" or names[1].strip() != "Time":
        raise MocapError(f"{src}: line 4: expected 'Frame#', 'Time', then the marker labels")
    labels = [n.strip() for n in names[2::3] if n.strip()]
    start = 5
    while start < len(lines) and not lines[start].strip():
        start += 1
    body = "\n".join(lines[start:])
    ncol = 2 + 3 * len(labels)
    try:
        df = pd.read_csv(io.StringIO(body), sep="\t", header=None, names=range(ncol),
                         usecols=range(ncol), dtype=float)
    except (ValueError, pd.errors.ParserError) as exc:
        raise MocapError(f"{src}: line {start + 1} on: not {ncol} numeric tab-separated columns ({exc})") from None
    if df.empty:
        raise MocapError(f"{src}: no frames after the header")
    if df[1].isna().any():
        bad = int(np.flatnonzero(df[1].isna().to_numpy())[0])
        raise MocapError(f"{src}: line {start + 1 + bad}: column Time: empty; every frame needs a time")
    xyz = df.iloc[:, 2:].to_numpy().reshape(len(df), len(labels), 3) * scale
    return Recording(src, labels, df[1].to_numpy(), xyz, None)


def recording_unit(path) -> float:
    """Metres per unit of a recording's coordinates, from its header (C3D ``POINT:UNITS``, TRC
    ``Units``)."""
    import warnings

    import c3d

    path = Path(path)
    if path.suffix.lower() == ".trc":
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()[:3]
        meta = dict(zip(*(ln.split("\t") for ln in lines[1:3]))) if len(lines) >= 3 else {}
        if "Units" not in meta:
            raise MocapError(f"{path}: line 2: key 'Units' missing; expected the markers' length unit")
        return _unit_scale(meta["Units"], str(path), "line 3, Units")
    try:
        with open(path, "rb") as handle, warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            unit = c3d.Reader(handle).get("POINT:UNITS").string_value
    except Exception as exc:
        raise MocapError(f"{path}: POINT:UNITS: cannot be read ({type(exc).__name__}: {exc})") from None
    return _unit_scale(unit, str(path), "POINT:UNITS")


def read_recording(path) -> Recording:
    """:func:`read_c3d` or :func:`read_trc`, by the file's suffix."""
    suffix = Path(path).suffix.lower()
    if suffix == ".c3d":
        return read_c3d(path)
    if suffix == ".trc":
        return read_trc(path)
    raise MocapError(f"{path}: unknown recording type {suffix!r}; expected a .c3d or .trc file")


# ------------------------------------------------------------------------------------------------ writers
def write_c3d(path, rec: Recording, unit: str = "mm") -> Path:
    """Write ``rec`` as a C3D file (float points in ``unit``; NaN samples written as invalid; the
    vertical axis as ``POINT:Y_SCREEN``).  Times must be uniform."""
    import warnings

    import c3d

    scale = UNITS[unit]
    w = c3d.Writer(point_rate=float(round(rec.rate, 6)), point_units=f"{unit:<4}")
    for frame in rec.xyz:
        pts = np.zeros((len(rec.labels), 5), dtype=np.float32)
        seen = np.all(np.isfinite(frame), axis=1)
        pts[seen, :3] = frame[seen] / scale
        pts[~seen, 3] = -1.0
        w.add_frames([(pts, np.zeros((0, 0), dtype=np.float32))])
    w.set_point_labels(list(rec.labels))
    if rec.up:
        other = "+X" if rec.up[1] != "x" else "+Y"
        w.set_screen_axis(X=other, Y=rec.up.upper())
    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    with open(tmp, "wb") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)         # "No analog data found in file."
        w.write(handle)
    tmp.replace(path)
    return path


def write_trc(path, rec: Recording, unit: str = "mm") -> Path:
    """Write ``rec`` as a TRC file in ``unit`` (gaps as empty cells)."""
    scale = UNITS[unit]
    n, m = len(rec.t), len(rec.labels)
    rate = rec.rate
    head = [f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
            f"{rate:g}\t{rate:g}\t{n}\t{m}\t{unit}\t{rate:g}\t1\t{n}",
            "Frame#\tTime\t" + "\t\t\t".join(rec.labels) + "\t\t",
            "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(m)),
            ""]
    rows = []
    for k in range(n):
        cells = [str(k + 1), repr(float(rec.t[k]))]
        for v in (rec.xyz[k] / scale).ravel():
            cells.append("" if not np.isfinite(v) else repr(float(v)))
        rows.append("\t".join(cells))
    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text("\n".join(head + rows) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


# ------------------------------------------------------------------------------------------------ marker map
@dataclass
class MarkerMap:
    """For each contract point (``bar``, ``shoulder``, ``hip``, ``ankle``), the marker labels whose
    mean it is."""

    points: dict

    def check(self, rec: Recording) -> None:
        missing = {p: [lab for lab in labs if lab not in rec.labels] for p, labs in self.points.items()}
        missing = {p: v for p, v in missing.items() if v}
        if missing:
            from gymbar.files import closest
            parts = []
            for p, v in missing.items():
                hints = [f"{lab} (did you mean {closest(lab, rec.labels)}?)" if closest(lab, rec.labels) else lab
                         for lab in v]
                parts.append(f"{p}: {', '.join(hints)}")
            raise MocapError(f"{rec.source}: marker labels of the map not in the recording ({'; '.join(parts)}); "
                             f"the recording has {', '.join(rec.labels)}")


def read_marker_map(path) -> MarkerMap:
    """A marker map file: a JSON object with the keys ``bar``, ``shoulder``, ``hip`` and ``ankle``,
    each a label or a list of labels (keys starting with ``_`` are comments)."""
    src = str(path)
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MocapError(f"{src}: no such file") from None
    except json.JSONDecodeError as exc:
        raise MocapError(f"{src}: not JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise MocapError(f"{src}: expected a JSON object with the keys {', '.join(MARKERS)}")
    problems, points = [], {}
    for key in MARKERS:
        v = obj.get(key)
        if isinstance(v, str):
            v = [v]
        if not (isinstance(v, list) and v and all(isinstance(s, str) and s for s in v)):
            problems.append(f"{src}: key '{key}': {'missing' if v is None else repr(v)}; "
                            "expected a marker label or a list of labels")
        else:
            points[key] = v
    extra = [k for k in obj if k not in MARKERS and not str(k).startswith("_")]
    if extra:
        problems.append(f"{src}: unknown key(s) {', '.join(map(repr, extra))}; expected {', '.join(MARKERS)}")
    if problems:
        raise MocapError(problems)
    return MarkerMap(points)


# ------------------------------------------------------------------------------------------------ cleaning
def gap_runs(mask: np.ndarray) -> list:
    """(start, stop) frame indices (stop exclusive) of each run of True in ``mask``: a marker's gaps
    from ``np.isnan(marker[:, 0])``."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def fill_gaps(rec: Recording, labels: list, max_gap: float) -> tuple[Recording, dict]:
    """Markers ``labels`` of ``rec`` with their interior gaps filled (a cubic smoothing spline through
    the seen samples near each gap; a gap longer than ``max_gap`` s is refused), the frames at either
    end where one of them is unseen dropped.  Returns the new recording (those markers only) and
    what was done (``trimmed_frames``, ``filled_frames`` per label)."""
    from scipy.interpolate import CubicSpline

    idx = [rec.labels.index(lab) for lab in labels]
    xyz = rec.xyz[:, idx, :].copy()
    seen_all = np.all(np.isfinite(xyz), axis=(1, 2))
    if not seen_all.any():
        raise MocapError(f"{rec.source}: no frame in which every mapped marker is seen")
    first, last = int(np.argmax(seen_all)), len(seen_all) - int(np.argmax(seen_all[::-1])) - 1
    xyz, t = xyz[first:last + 1], rec.t[first:last + 1]
    filled = {}
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    for j, lab in enumerate(labels):
        gone = ~np.all(np.isfinite(xyz[:, j, :]), axis=1)
        for a, b in gap_runs(gone):
            length = (b - a) * dt
            if length > max_gap + 1e-9:
                raise MocapError(f"{rec.source}: marker {lab}: gap of {b - a} frames ({length:.3f} s) at frames "
                                 f"{first + a + 1}-{first + b} (1-based), longer than the {max_gap:.3f} s "
                                 "a spline may fill (--max-gap)")
        for a, b in gap_runs(gone):
            # a cubic smoothing spline (its smoothing chosen by generalised cross-validation) through
            # the seen samples within FILL_WINDOW gap lengths either side: an interpolating spline
            # through noisy samples carries their noise's slope across the gap
            w = max(FILL_MIN, FILL_WINDOW * (b - a))
            lo, hi = max(0, a - w), min(len(t), b + w)
            near = np.arange(lo, hi)
            near = near[~gone[near]]
            if len(near) >= 5:
                xyz[a:b, j, :] = _smoothing_fill(t[near], xyz[near, j, :], t[a:b])
            else:
                for c in range(3):
                    xyz[a:b, j, c] = CubicSpline(t[near], xyz[near, j, c])(t[a:b])
        if gone.any():
            filled[lab] = int(gone.sum())
    return Recording(rec.source, list(labels), t, xyz, rec.up), {"trimmed_frames": int(len(rec.t) - len(t)),
                                                                  "filled_frames": filled}


def _smoothing_fill(t, y, t_new) -> np.ndarray:
    """Values at ``t_new`` of a cubic smoothing spline through samples ``y`` (n, k) at ``t`` (s), each
    column's smoothing chosen by generalised cross-validation on :data:`GCV_GRID`:
    ``GCV = n RSS / (n - tr H)^2`` with ``H`` the smoother's hat matrix (the spline is linear in the
    data, so ``H`` is the spline of the identity, the same for every column).  A tie is broken
    towards the smoother end of the grid."""
    from scipy.interpolate import make_smoothing_spline

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = len(t)
    span = float(t[-1] - t[0])
    eye = np.eye(n)
    best = [(np.inf, None)] * y.shape[1]
    for lam in GCV_GRID[::-1] * span ** 3:
        H = make_smoothing_spline(t, eye, lam=lam)(t)          # column j: the smooth of unit sample j
        dof = n - float(np.trace(H))
        if dof <= 1e-9:
            continue
        rss = np.sum((y - H @ y) ** 2, axis=0)
        for c in range(y.shape[1]):
            g = n * rss[c] / dof ** 2
            if g < best[c][0]:
                best[c] = (g, lam)
    out = np.empty((len(t_new), y.shape[1]))
    for c, (_, lam) in enumerate(best):
        out[:, c] = make_smoothing_spline(t, y[:, c], lam=lam)(t_new)
    return out


def _uniform(rec: Recording) -> tuple[Recording, bool]:
    """``rec`` on uniform times (cubic spline, the median step) if its times are not uniform."""
    from scipy.interpolate import CubicSpline

    d = np.diff(rec.t)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        raise MocapError(f"{rec.source}: times not increasing at frame {k + 2} ({rec.t[k]!r} then {rec.t[k + 1]!r} s)")
    step = float(np.median(d))
    if np.max(np.abs(d - step)) <= UNIFORM_TOL * step:
        return rec, False
    # the mean step: the same number of frames over the same span, uniformly
    n = len(rec.t)
    t = np.linspace(rec.t[0], rec.t[-1], n)
    xyz = CubicSpline(rec.t, rec.xyz.reshape(len(rec.t), -1), axis=0)(t).reshape(n, *rec.xyz.shape[1:])
    return Recording(rec.source, rec.labels, t, xyz, rec.up), True


# ------------------------------------------------------------------------------------------------ plane, origin, split
@dataclass
class Plane:
    """The vertical swing plane: unit vectors ``x`` (horizontal, in the plane), ``y`` (up) and
    ``normal``; ``centre`` a point of it (m, the recording's coordinates); ``out_of_plane_rms`` (m)."""

    x: np.ndarray
    y: np.ndarray
    normal: np.ndarray
    centre: np.ndarray
    out_of_plane_rms: float

    def project(self, p: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """Points ``p`` (..., 3) -> (..., 2) session coordinates about ``origin``."""
        d = p - origin
        return np.stack([d @ self.x, d @ self.y], axis=-1)


def _up_vector(up: str) -> np.ndarray:
    v = np.zeros(3)
    v[AXES[up[1]]] = 1.0 if up[0] == "+" else -1.0
    return v


def swing_plane(points: np.ndarray, up: str) -> Plane:
    """The vertical plane through ``points`` (n, 3) that fits them best: the SVD of the points'
    horizontal coordinates about their mean gives the horizontal direction of most spread (``x``)
    and of least (the normal).  Signs: the normal's largest component is positive."""
    y = _up_vector(up)
    c = points.mean(axis=0)
    d = points - c
    h = d - np.outer(d @ y, y)                      # horizontal parts
    _, _, vt = np.linalg.svd(h, full_matrices=False)
    normal = vt[2] if abs(vt[2] @ y) < 0.5 else vt[1]
    normal = normal - (normal @ y) * y
    normal /= np.linalg.norm(normal)
    if normal[np.argmax(np.abs(normal))] < 0:
        normal = -normal
    x = np.cross(y, normal)
    return Plane(x, y, normal, c, float(np.sqrt(np.mean((d @ normal) ** 2))))


def split_swings(t: np.ndarray, bar: np.ndarray, shoulder: np.ndarray) -> list:
    """(start, stop) frame ranges of the complete swings, handstand to handstand: the arm angle
    (bar to shoulder, from the vertical, unwrapped) crossing a multiple of 2 pi.  ``bar``,
    ``shoulder``: (n, 2) session coordinates.  A swing runs from the first frame at or past one
    crossing to the frame at or past the next (both frames included, so consecutive swings share it)."""
    rel = shoulder - bar
    th = np.unwrap(np.arctan2(rel[:, 0], rel[:, 1]))
    turns = th / (2 * np.pi)
    k = np.floor(turns)
    cross = np.flatnonzero(np.diff(k) != 0) + 1      # first frame of each new turn
    return [(int(a), int(b) + 1) for a, b in zip(cross[:-1], cross[1:])]


# ------------------------------------------------------------------------------------------------ import
@dataclass
class ImportReport:
    """What :func:`import_recordings` did, per recording and overall (printed by ``gymbar import``)."""

    out_of_plane_rms_m: float
    origin: list
    up: str
    recordings: list = field(default_factory=list)

    def lines(self) -> list:
        out = [f"swing plane: vertical ({self.up} up), out-of-plane RMS {1e3 * self.out_of_plane_rms_m:.1f} mm"]
        for r in self.recordings:
            filled = ", ".join(f"{k} {v}" for k, v in r["filled_frames"].items()) or "none"
            out.append(f"{r['source']}: {r['frames']} frames at {r['rate_hz']:.1f} Hz"
                       + (" (resampled to uniform time)" if r["resampled"] else "")
                       + f"; gap frames filled: {filled}; end frames dropped: {r['trimmed_frames']}; "
                       f"trials: {', '.join(r['trials']) or 'none'}")
        return out

    def to_json(self) -> dict:
        return {"out_of_plane_rms_m": self.out_of_plane_rms_m, "origin": self.origin, "up": self.up,
                "recordings": self.recordings}


def _parse_trials(trials) -> str | int:
    if trials in ("all", "whole"):
        return trials
    try:
        n = int(trials)
    except (TypeError, ValueError):
        raise MocapError(f"--trials {trials!r}: expected 'all', 'whole' or a number of swings") from None
    if n < 1:
        raise MocapError(f"--trials {trials!r}: expected a positive number of swings")
    return n


def import_recordings(recordings: list, marker_map: MarkerMap, *, unloaded: Recording | None = None,
                      origin=None, up: str | None = None, trials="all", max_gap: float = MAX_GAP_S,
                      max_out_of_plane: float = MAX_OUT_OF_PLANE_M) -> tuple[dict, ImportReport]:
    """Recordings -> ``({trial name: DataFrame of TRIAL_COLUMNS}, report)``.

    ``origin``: the unloaded bar centre, (3,) in the recordings' coordinates **in metres** (the
    command line converts from the file's unit), used if ``unloaded`` (a static recording of the
    bar without the gymnast) is not given; one of the two is required.  ``up``: the vertical axis
    ("+z", ...) when the files do not say it.  ``trials``: "all" swings, the first N, or "whole"."""
    mode = _parse_trials(trials)
    if not recordings:
        raise MocapError("no recording given")
    if unloaded is None and origin is None:
        raise MocapError("the origin is the centre of the unloaded bar: give a static recording of the bar "
                         "without the gymnast (--unloaded FILE) or its centre (--origin X,Y,Z)")
    # the vertical axis: the files' own, or the one given; all must agree
    axes = {r.source: r.up for r in recordings}
    given = _axis(up, "--up", "--up") if up else None
    found = {a for a in axes.values() if a}
    if given is None:
        if len(found) > 1:
            raise MocapError("the recordings name different vertical axes ("
                             + ", ".join(f"{s}: {a}" for s, a in axes.items()) + "); give --up")
        if not found:
            raise MocapError(", ".join(axes) + ": the header names no vertical axis (C3D POINT:Y_SCREEN; a TRC file "
                             "never does); give it with --up (+x, -x, +y, -y, +z, -z)")
        given = found.pop()
    labels = [lab for p in MARKERS for lab in marker_map.points[p]]
    labels = list(dict.fromkeys(labels))
    cleaned = []
    for rec in recordings:
        marker_map.check(rec)
        rec2, info = fill_gaps(rec, labels, max_gap)
        rec2, resampled = _uniform(rec2)
        cleaned.append((rec2, info, resampled))

    # each contract point: the mean of its markers (3-D, m), per recording
    points = [{p: np.mean([r.marker(lab) for lab in marker_map.points[p]], axis=0) for p in MARKERS}
              for r, _, _ in cleaned]
    cloud = np.concatenate([np.concatenate(list(pts.values())) for pts in points])
    plane = swing_plane(cloud, given)
    if plane.out_of_plane_rms > max_out_of_plane:
        raise MocapError(", ".join(r.source for r, _, _ in cleaned)
                         + f": the markers lie {1e3 * plane.out_of_plane_rms:.1f} mm (RMS) out of their best vertical "
                         f"plane, more than the {1e3 * max_out_of_plane:.1f} mm accepted (--max-out-of-plane): "
                         "not a planar swing, or a marker is mislabelled")
    if unloaded is not None:
        bar_labels = marker_map.points["bar"]
        missing = [lab for lab in bar_labels if lab not in unloaded.labels]
        if missing:
            raise MocapError(f"{unloaded.source}: the static recording lacks the bar marker(s) {', '.join(missing)}")
        o = np.nanmean(np.mean([unloaded.marker(lab) for lab in bar_labels], axis=0), axis=0)
        if not np.all(np.isfinite(o)):
            raise MocapError(f"{unloaded.source}: the bar markers are never seen in the static recording")
    else:
        o = np.asarray(origin, float)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise MocapError(f"--origin {origin!r}: expected three numbers X,Y,Z")
    report = ImportReport(plane.out_of_plane_rms, [float(v) for v in o], given)
    out, n_trial = {}, 0
    for (rec, info, resampled), pts in zip(cleaned, points):
        P = {p: plane.project(pts[p], o) for p in MARKERS}
        if mode == "whole":
            spans = [(0, len(rec.t))]
        else:
            spans = split_swings(rec.t, P["bar"], P["shoulder"])
            if not spans:
                rel = P["shoulder"] - P["bar"]
                th = np.degrees(np.unwrap(np.arctan2(rel[:, 0], rel[:, 1])))
                raise MocapError(f"{rec.source}: no swing found: the arm angle (from the handstand) runs "
                                 f"{th.min():.0f} to {th.max():.0f} deg, never handstand to handstand "
                                 "(--trials whole keeps the recording as one trial)")
            if mode != "all":
                spans = spans[:max(0, mode - n_trial)]
        names = []
        for a, b in spans:
            n_trial += 1
            name = f"swing_{n_trial:02d}"
            cols = {"t": rec.t[a:b] - rec.t[a]}
            for p in MARKERS:
                cols[f"{p}_x"], cols[f"{p}_y"] = P[p][a:b, 0], P[p][a:b, 1]
            out[name] = pd.DataFrame(cols)[list(TRIAL_COLUMNS)]
            names.append(name)
        report.recordings.append({"source": rec.source, "frames": int(len(rec.t)), "rate_hz": rec.rate,
                                  "resampled": bool(resampled), **info, "trials": names})
    if mode not in ("all", "whole") and n_trial < mode:
        raise MocapError(f"--trials {mode}: only {n_trial} complete swing(s) found in the recording(s)")
    return out, report


# ------------------------------------------------------------------------------------------------ model.json
def assemble_model(results_dir, bar_mass: float, gravity: float = 9.81) -> dict:
    """``model.json`` (contract version 2) from the measurement chapters' result files under
    ``results_dir`` (the layout of the repository's ``data/``): ``inertia/segments.json`` (subject
    and segments, chapter 2), ``bar/bar.json`` (bar stiffness and radius, hand friction, with their
    standard errors; chapter 3) and ``shoulder/shoulder.json`` (shoulder stiffness and damping, with
    their standard errors; chapter 4).  ``bar_mass`` (kg): the bar's effective mass, which no
    chapter measures; it keeps the analysis's default uncertainty."""
    from gymbar.files import read_json

    root = Path(results_dir)
    seg = read_json(root / "inertia" / "segments.json")
    bar = read_json(root / "bar" / "bar.json")
    sho = read_json(root / "shoulder" / "shoulder.json")
    problems = []

    def need(obj, keys, src):
        cur = obj
        for k in keys:
            if not isinstance(cur, dict) or k not in cur:
                problems.append(f"{src}: key '{'.'.join(keys)}': missing")
                return None
            cur = cur[k]
        return cur

    s_seg, s_bar, s_sho = (str(root / p) for p in ("inertia/segments.json", "bar/bar.json", "shoulder/shoulder.json"))
    model = {"gravity": float(gravity),
             "subject": need(seg, ["subject"], s_seg),
             "segments": need(seg, ["segments"], s_seg),
             "bar": {"stiffness": need(bar, ["bar", "stiffness"], s_bar), "mass": float(bar_mass),
                     "radius": need(bar, ["bar", "radius"], s_bar)},
             "hand": {"friction_coefficient": need(bar, ["hand", "friction_coefficient"], s_bar)},
             "shoulder": {"stiffness": need(sho, ["shoulder", "stiffness"], s_sho),
                          "damping": need(sho, ["shoulder", "damping"], s_sho)}}
    unc = {"bar": {"stiffness": need(bar, ["uncertainty", "bar.stiffness", "se"], s_bar)},
           "hand": {"friction_coefficient": need(bar, ["uncertainty", "hand.friction_coefficient", "se"], s_bar)},
           "shoulder": {"stiffness": need(sho, ["standard_error", "stiffness"], s_sho),
                        "damping": need(sho, ["standard_error", "damping"], s_sho)}}
    if problems:
        raise MocapError(problems)
    model["uncertainty"] = unc
    return model
