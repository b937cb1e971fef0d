"""How the virtual lab measures a swing as a real lab would: skin markers, camera sampling and
noise, a low-pass filter, a window at any phase, and a ``model.json`` whose values are off by the
errors of the experiments that measured them.

* :class:`SkinMarkers` -- the shoulder, hip and ankle markers are skin markers, not joint centres:
  each sits a constant few millimetres from its joint centre, fixed in a segment's frame (shoulder:
  the (upper) torso; hip: the thigh; ankle: the shank), and the skin slides a few millimetres per
  radian of the joint it crosses (shoulder angle, hip angle).  The bar marker is the bar centre
  (from markers on the bar's ends).
* :func:`reported_model` -- the values a lab writes in ``model.json``: the true ones plus a normal
  error with the standard error :data:`LAB_SE` (the errors the measurement chapters report, as the
  contract's example block states them); the segment masses keep their sum (the scale weighs the
  whole gymnast), lengths and the subject's mass are exact.
* :class:`Measurement` / :func:`measure` -- sampling at ``rate``, Gaussian noise of ``noise`` m per
  coordinate, an optional zero-lag 4th-order Butterworth low-pass at ``cutoff`` Hz (applied to a
  longer recording, then cropped), a window starting at any phase, a clock offset, either direction.

Units: SI (m, s, rad).  Frames follow :mod:`gymbar.lab.truth`: a segment's axis ``d`` (proximal to
distal) and lateral vector ``n`` (``d`` turned 90 degrees counter-clockwise).
"""
from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from gymbar.core.markers import MARKER_COLUMNS

__all__ = ["LAB_SE", "SkinMarkers", "draw_skin", "skin_positions", "reported_model", "uncertainty_block",
           "Measurement", "measure"]

#: standard errors of the reported values (the measurement chapters' errors, as the contract's
#: example ``uncertainty`` block gives them); keys as in model.json
LAB_SE = {
    "segments": {"arms": {"mass": 0.2, "com": 0.01, "inertia": 0.013},
                 "torso": {"mass": 1.0, "com": 0.009, "inertia": 0.08},
                 "legs": {"mass": 0.6, "com": 0.011, "inertia": 0.07}},
    "bar": {"stiffness": 225.0, "mass": 0.5},
    "hand": {"friction_coefficient": 0.008},
    "shoulder": {"stiffness": 2250.0, "damping": 60.0},
}

#: marker -> (segment it is fixed to: first or last of a part, joint angle it slides with or None)
SKIN_FRAMES = {"shoulder": ("torso", 0, "phi_s"), "hip": ("legs", 0, "phi_h"), "ankle": ("legs", -1, None)}


@dataclass
class SkinMarkers:
    """Offsets (m) of the skin markers from their joint centres in their segment's frame
    ``(along d, along n)``, and slides (m per rad of the joint angle) in the same frame."""

    offsets: dict = field(default_factory=dict)     # marker -> (along, lateral), m
    slides: dict = field(default_factory=dict)      # marker -> (along, lateral), m/rad

    def to_json(self) -> dict:
        return {"offsets_m": {k: list(v) for k, v in self.offsets.items()},
                "slides_m_per_rad": {k: list(v) for k, v in self.slides.items()}}


def draw_skin(rng, offset_mm=(2.0, 10.0), slide_mm=(1.0, 3.0)) -> SkinMarkers:
    """Skin markers of one session: each offset of a size drawn in ``offset_mm``, each slide in
    ``slide_mm`` per rad, in random directions."""
    def vec(lo, hi):
        r, a = 1e-3 * rng.uniform(lo, hi), rng.uniform(0, 2 * np.pi)
        return (float(r * np.cos(a)), float(r * np.sin(a)))
    offsets = {m: vec(*offset_mm) for m in SKIN_FRAMES}
    slides = {m: vec(*slide_mm) for m, (_, _, joint) in SKIN_FRAMES.items() if joint}
    return SkinMarkers(offsets, slides)


def _segment_angle(frame: pd.DataFrame, part: str, which: int) -> np.ndarray:
    names = {"arms": ("forearm", "upper_arm"), "torso": ("upper_torso", "lower_torso"), "legs": ("thigh", "shank")}
    if f"angle_{part}" in frame:
        return frame[f"angle_{part}"].to_numpy()
    return frame[f"angle_{names[part][which]}"].to_numpy()


def skin_positions(frame: pd.DataFrame, skin: SkinMarkers | None) -> np.ndarray:
    """The eight marker coordinates (n x 8, m) of a truth frame: joint centres moved by ``skin``."""
    M = frame[list(MARKER_COLUMNS)].to_numpy(dtype=float).copy()
    if skin is None:
        return M
    for i, (marker, (part, which, joint)) in enumerate(SKIN_FRAMES.items(), start=1):
        a = _segment_angle(frame, part, which)
        d = np.column_stack([np.sin(a), -np.cos(a)])
        n = np.column_stack([np.cos(a), np.sin(a)])
        along, lateral = skin.offsets.get(marker, (0.0, 0.0))
        if joint is not None and marker in skin.slides:
            phi = frame[joint].to_numpy()
            along = along + skin.slides[marker][0] * phi
            lateral = lateral + skin.slides[marker][1] * phi
        M[:, 2 * i:2 * i + 2] += np.asarray(along)[..., None] * d + np.asarray(lateral)[..., None] * n
    return M


def reported_model(true_model: dict, rng, se: dict = LAB_SE) -> dict:
    """``true_model`` (model.json form) with every value of ``se`` off by a normal error of that
    standard error; the segment masses' errors are made to sum to zero (the scale weighs the whole
    gymnast), a mass centre stays inside its segment, every value stays positive."""
    out = copy.deepcopy(true_model)
    segs = list(se["segments"])
    mass_se = np.array([se["segments"][s]["mass"] for s in segs])
    err = rng.normal(0.0, mass_se)
    err -= mass_se ** 2 / np.sum(mass_se ** 2) * np.sum(err)        # conditioned on a zero sum
    for s, e in zip(segs, err):
        out["segments"][s]["mass"] = float(true_model["segments"][s]["mass"] + e)
    for s in segs:
        seg = out["segments"][s]
        for key in ("com", "inertia"):
            value = true_model["segments"][s][key] + rng.normal(0.0, se["segments"][s][key])
            if key == "com":
                value = min(max(value, 0.05 * seg["length"]), 0.95 * seg["length"])
            seg[key] = float(max(value, 0.2 * true_model["segments"][s][key]))
    for group in ("bar", "hand", "shoulder"):
        for key, sd in se[group].items():
            out[group][key] = float(max(true_model[group][key] + rng.normal(0.0, sd), 0.2 * true_model[group][key]))
    return out


def uncertainty_block(rng, se: dict = LAB_SE, fraction: float = 0.7) -> dict:
    """A contract-version-2 ``uncertainty`` block stating ``se`` for a random subset (about
    ``fraction``) of the values; the rest fall back on the analysis's documented defaults."""
    out: dict = {}
    for group, entries in se.items():
        if group == "segments":
            for seg, keys in entries.items():
                for key, sd in keys.items():
                    if rng.random() < fraction:
                        out.setdefault("segments", {}).setdefault(seg, {})[key] = sd
        else:
            for key, sd in entries.items():
                if rng.random() < fraction:
                    out.setdefault(group, {})[key] = sd
    return out


@dataclass
class Measurement:
    rate: float = 200.0            # Hz
    noise: float = 0.002           # m, standard deviation per coordinate
    cutoff: float | None = None    # Hz, zero-lag low-pass; None = raw
    duration: float = 1.5          # s of the window
    start: float = 0.3             # s after release at which the window starts
    clock_offset: float = 0.0      # s added to the time column
    mirror: bool = False           # swing in the -x direction

    def to_json(self) -> dict:
        return asdict(self)


def measure(t: np.ndarray, markers: np.ndarray, m: Measurement, rng) -> pd.DataFrame:
    """Sampled, noisy, optionally filtered and cropped marker data in the contract's columns, from
    marker positions ``markers`` (n x 8, m) at the sampling times ``t`` (s, at ``m.rate``)."""
    data = np.array(markers, dtype=float)
    if m.mirror:
        data[:, 0::2] *= -1.0
    data += rng.normal(0.0, m.noise, size=data.shape)
    if m.cutoff:
        sos = butter(4, m.cutoff / (0.5 * m.rate), output="sos")
        data = sosfiltfilt(sos, data, axis=0)
    keep = (t >= m.start - 1e-9) & (t <= m.start + m.duration + 1e-9)
    out = pd.DataFrame(np.round(data[keep], 6), columns=list(MARKER_COLUMNS))
    n = int(keep.sum())
    out.insert(0, "t", np.round(m.clock_offset + np.arange(n) / m.rate, 9))
    return out
