"""The virtual lab's motion-capture files: a session's swings as a real lab would record them.

:func:`record_session` takes a session of the contract's format (planar, metres, the unloaded bar at
the origin) and writes what a motion-capture system would have written for it: one C3D file per
trial (a lab that saves each trial to its own file) and a static recording of the bar without the
gymnast, with

* **3-D markers on both sides**: each contract point becomes a left and a right marker
  (:data:`HALF_WIDTHS`: the bar's two ends, both shoulders, hips and ankles), whose mean is the point;
* **the lab's own axes**: ``z`` up (``POINT:Y_SCREEN`` = ``+Z``), the swing plane turned by an
  azimuth about the vertical, the unloaded bar centre at :data:`BAR_CENTRE` in the lab's frame;
* **an out-of-plane tilt**: the body's plane leans ``tilt_deg`` about the bar's horizontal line;
* **millimetres**, float points;
* **gaps**: short runs of frames where one marker is unseen (at most ``max_gap`` s each).

The recording is exact otherwise, so that :func:`gymbar.experiments.mocap.import_recordings` can be
checked against the session it came from (``tests/test_mocap.py``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gymbar.core.markers import MARKERS
from gymbar.experiments.mocap import Recording, write_c3d
from gymbar.session import read_session

__all__ = ["HALF_WIDTHS", "BAR_CENTRE", "LABELS", "record_session", "marker_map"]

#: half the distance between a point's left and right markers (m)
HALF_WIDTHS = {"bar": 0.40, "shoulder": 0.19, "hip": 0.16, "ankle": 0.06}
#: the unloaded bar centre in the lab's frame (m; z up)
BAR_CENTRE = np.array([1.85, -0.62, 2.55])
#: the lab's marker labels: point -> (left, right)
LABELS = {"bar": ("BAR_L", "BAR_R"), "shoulder": ("LSHO", "RSHO"), "hip": ("LGTR", "RGTR"), "ankle": ("LANK", "RANK")}


def marker_map() -> dict:
    """The marker map (``gymbar import --markers``) of the lab's labels."""
    return {"_about": "gymbar import marker map: each contract point is the mean of these marker labels",
            **{p: list(v) for p, v in LABELS.items()}}


def _frame(azimuth: float, tilt: float):
    """The lab's unit vectors for the session's x (horizontal), the body plane's up, and the plane
    normal, for a swing plane turned by ``azimuth`` about the vertical and leaning ``tilt``."""
    ex = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    n0 = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    up = np.cos(tilt) * ez + np.sin(tilt) * n0
    normal = np.cross(ex, up)
    return ex, up, normal


def record_session(session_dir, out_dir, seed: int = 0, azimuth_deg: float | None = None, tilt_deg: float = 0.3,
                   max_gap: float = 0.05, gaps_per_trial: int = 3) -> dict:
    """Write ``out_dir/<trial>.c3d`` for each trial of the session in ``session_dir``, the static
    ``out_dir/static.c3d`` and ``out_dir/markers.json`` (the marker map); returns what was done
    (the azimuth, tilt and, per trial, the gaps as (marker, first frame, frames))."""
    rng = np.random.default_rng(seed)
    session = read_session(session_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    az = np.radians(rng.uniform(0, 360) if azimuth_deg is None else azimuth_deg)
    ex, up, normal = _frame(az, np.radians(tilt_deg))
    labels = [lab for p in MARKERS for lab in LABELS[p]]
    done = {"azimuth_deg": float(np.degrees(az)), "tilt_deg": tilt_deg, "trials": {}}
    for name, df in session.trials.items():
        n = len(df)
        xyz = np.zeros((n, len(labels), 3))
        j = 0
        for p in MARKERS:
            centre = (BAR_CENTRE + np.outer(df[f"{p}_x"].to_numpy(), ex) + np.outer(df[f"{p}_y"].to_numpy(), up))
            for side in (-1.0, 1.0):
                xyz[:, j, :] = centre + side * HALF_WIDTHS[p] * normal
                j += 1
        gaps = []
        rate = 1.0 / float(np.median(np.diff(df["t"].to_numpy())))
        longest = max(1, int(np.floor(max_gap * rate + 1e-9)))
        for _ in range(gaps_per_trial):
            m = int(rng.integers(len(labels)))
            length = int(rng.integers(1, longest + 1))
            start = int(rng.integers(5, n - 5 - length))
            xyz[start:start + length, m, :] = np.nan
            gaps.append((labels[m], start, length))
        t = df["t"].to_numpy() - float(df["t"].iloc[0])
        write_c3d(out / f"{name}.c3d", Recording(name, labels, t, xyz, "+z"))
        done["trials"][name] = gaps
    # the bar without the gymnast: its two end markers at rest, one second
    n = 100
    static = np.zeros((n, 2, 3))
    static[:, 0, :] = BAR_CENTRE - HALF_WIDTHS["bar"] * normal
    static[:, 1, :] = BAR_CENTRE + HALF_WIDTHS["bar"] * normal
    write_c3d(out / "static.c3d", Recording("static", list(LABELS["bar"]), np.arange(n) / 100.0, static, "+z"))
    (out / "markers.json").write_text(json.dumps(marker_map(), indent=2) + "\n", encoding="utf-8")
    return done
