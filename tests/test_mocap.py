"""Motion-capture import (``gymbar.experiments.mocap``, ``gymbar import``): the lab's C3D recordings of
a session come back as that session, and every kind of bad recording gets one clear message."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gymbar import cli
from gymbar.core.markers import MARKERS
from gymbar.experiments import mocap as mc
from gymbar.lab.mocap import BAR_CENTRE, HALF_WIDTHS, LABELS, record_session
from gymbar.session import read_session

DATA = Path(__file__).resolve().parent.parent / "data"
SESSION = DATA / "sessions" / "swing_none"
TILT_DEG = 0.3


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """``swing_none`` recorded by the lab as C3D (3-D, both sides, mm, gaps, tilted), imported back."""
    root = tmp_path_factory.mktemp("mocap")
    done = record_session(SESSION, root / "c3d", seed=3, tilt_deg=TILT_DEG)
    out = root / "imported"
    rc = cli.main(["import", *map(str, sorted((root / "c3d").glob("swing_*.c3d"))),
                   "--markers", str(root / "c3d" / "markers.json"), "--unloaded", str(root / "c3d" / "static.c3d"),
                   "--trials", "whole", "--model", str(SESSION / "model.json"), "--out", str(out)])
    assert rc == 0
    return root, done, read_session(out)


def _gap_frames(gaps, n):
    mask = np.zeros(n, bool)
    for _, start, length in gaps:
        mask[start:start + length] = True
    return mask


def test_round_trip_gives_back_the_session(recorded):
    root, done, imported = recorded
    original = read_session(SESSION)
    noise = json.loads((DATA / "truth" / "swing_none.json").read_text())["spec"]["noise"]
    assert sorted(imported.trials) == sorted(original.trials)
    signs = set()
    for name, a in original.trials.items():
        b = imported.trials[name]
        A, B = a.to_numpy(), b.to_numpy()
        assert np.allclose(B[:, 0], A[:, 0] - A[0, 0], atol=1e-6)          # times from the first frame
        # the plane's x may come out either way round (the contract allows either direction)
        sign = 1.0 if np.abs(A[:, 1] - B[:, 1]).max() < np.abs(A[:, 1] + B[:, 1]).max() else -1.0
        signs.add(sign)
        B = B.copy()
        B[:, 1::2] *= sign
        err = np.abs(A[:, 1:] - B[:, 1:])
        gap = _gap_frames(done["trials"][name], len(A))
        # frames with every marker seen: float32 storage (well below 1 um) and the tilt, which
        # shortens the in-plane height y by y (1 - cos tilt)
        tilt_bound = np.abs(A[:, 2::2]).max() * (1 - np.cos(np.radians(TILT_DEG))) + 1e-6
        assert err[~gap].max() <= tilt_bound, name
        # filled frames: the spline cannot know the lost sample's own noise; the point is the mean of
        # a filled and a seen marker, so its error is about half the noise
        hit = err[gap] > 1e-4
        assert np.sqrt(np.mean(err[gap][hit] ** 2)) <= noise, name
    assert len(signs) == 1                     # one plane, one orientation for every trial


@pytest.mark.slow
def test_round_trip_keeps_the_diagnosis(recorded):
    from gymbar.analysis.diagnosis import diagnose

    _, _, imported = recorded
    committed = json.loads((DATA / "diagnosis" / "swing_none.json").read_text())
    d = diagnose(imported, quiet=True)
    assert d.result["causes"] == committed["causes"]
    assert d.result["unexplained"] == committed["unexplained"]


def _giants(n_turns=4.2, rate=200.0, omega=2 * np.pi / 1.6, wobble=0.35, t=None):
    """Synthetic giant swings in session coordinates at times ``t`` (default: uniform at ``rate``):
    the arm angle from the handstand 0.3 + omega t + wobble sin(omega t), a rigid straight body."""
    if t is None:
        t = np.arange(0.0, n_turns * 2 * np.pi / omega, 1.0 / rate)
    th = 0.3 + omega * t + wobble * np.sin(omega * t)
    bar = np.zeros((len(t), 2))
    pts = {"bar": bar}
    L = {"shoulder": 0.6, "hip": 1.15, "ankle": 2.0}
    for p, r in L.items():
        pts[p] = np.column_stack([r * np.sin(th), r * np.cos(th)])
    return t, th, pts


def test_split_finds_every_handstand():
    t, th, pts = _giants()
    spans = mc.split_swings(t, pts["bar"], pts["shoulder"])
    crossings = [k for k in range(1, len(t)) if np.floor(th[k] / (2 * np.pi)) != np.floor(th[k - 1] / (2 * np.pi))]
    assert len(spans) == len(crossings) - 1 == 3
    for (a, b), c0, c1 in zip(spans, crossings[:-1], crossings[1:]):
        assert (a, b - 1) == (c0, c1)
        assert th[a] >= 2 * np.pi * round(th[a] / (2 * np.pi)) and th[a - 1] < 2 * np.pi * round(th[a] / (2 * np.pi))


def _recording(t, pts, azimuth=0.7, up="+z", unit_scale=1.0, labels=None):
    ex = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    n0 = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    lab = [x for p in MARKERS for x in LABELS[p]]
    xyz = np.zeros((len(t), len(lab), 3))
    j = 0
    for p in MARKERS:
        c = BAR_CENTRE + np.outer(pts[p][:, 0], ex) + np.outer(pts[p][:, 1], ez)
        for side in (-1, 1):
            xyz[:, j] = c + side * HALF_WIDTHS[p] * n0
            j += 1
    return mc.Recording("synthetic", labels or lab, t, xyz, up)


def test_a_long_recording_is_split_into_swings_and_projected(tmp_path):
    t, th, pts = _giants()
    rec = _recording(t, pts)
    mc.write_trc(tmp_path / "giants.trc", rec)
    back = mc.read_trc(tmp_path / "giants.trc")
    assert back.labels == rec.labels and np.allclose(back.xyz, rec.xyz, atol=1e-12)
    mmap = mc.MarkerMap({p: list(v) for p, v in LABELS.items()})
    trials, rep = mc.import_recordings([back], mmap, origin=BAR_CENTRE, up="+z", trials="all")
    assert list(trials) == ["swing_01", "swing_02", "swing_03"]
    assert rep.out_of_plane_rms_m < 1e-9
    # the projection returns the planar points (up to the plane's orientation)
    spans = mc.split_swings(t, pts["bar"], pts["shoulder"])
    for (a, b), df in zip(spans, trials.values()):
        sign = np.sign(df["ankle_x"].to_numpy() @ pts["ankle"][a:b, 0])
        assert np.allclose(sign * df["ankle_x"], pts["ankle"][a:b, 0], atol=1e-9)
        assert np.allclose(df["ankle_y"], pts["ankle"][a:b, 1], atol=1e-9)
    first, _ = mc.import_recordings([back], mmap, origin=BAR_CENTRE, up="+z", trials=2)
    assert list(first) == ["swing_01", "swing_02"]


def test_non_uniform_times_are_resampled():
    t, _, _ = _giants(n_turns=1.2)
    rng = np.random.default_rng(0)
    tt = t + rng.uniform(-0.2, 0.2, len(t)) / 200.0
    tt[0] = t[0]
    _, _, pts = _giants(t=tt)
    rec = _recording(tt, pts)
    mmap = mc.MarkerMap({p: list(v) for p, v in LABELS.items()})
    trials, rep = mc.import_recordings([rec], mmap, origin=BAR_CENTRE, up="+z", trials="whole")
    df = trials["swing_01"]
    assert rep.recordings[0]["resampled"]
    step = np.diff(df["t"])
    assert np.ptp(step) < 1e-12 and abs(step[0] * 200.0 - 1.0) < 1e-3
    # the positions at the new times: the synthetic motion evaluated there (spline error only)
    omega, wobble = 2 * np.pi / 1.6, 0.35
    tn = df["t"].to_numpy() + tt[0]
    th_n = 0.3 + omega * tn + wobble * np.sin(omega * tn)
    sign = np.sign(df["ankle_x"].to_numpy() @ np.sin(th_n))
    assert np.allclose(sign * df["ankle_x"], 2.0 * np.sin(th_n), atol=1e-5)
    assert np.allclose(df["ankle_y"], 2.0 * np.cos(th_n), atol=1e-5)


# ------------------------------------------------------------------------------------------------ bad files
def _run(args, capsys):
    rc = cli.main(["import", *map(str, args)])
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err
    return err


@pytest.fixture()
def lab_files(recorded, tmp_path):
    root, _, _ = recorded
    c3d = root / "c3d"
    return c3d, ["--markers", c3d / "markers.json", "--unloaded", c3d / "static.c3d", "--trials", "whole",
                 "--model", SESSION / "model.json", "--out", tmp_path / "session"]


def test_truncated_c3d(lab_files, tmp_path, capsys):
    c3d, args = lab_files
    data = (c3d / "swing_01.c3d").read_bytes()
    bad = tmp_path / "cut.c3d"
    bad.write_bytes(data[: len(data) // 2])
    err = _run([bad, c3d / "swing_02.c3d", *args], capsys)
    assert "cut.c3d" in err and "truncated" in err
    assert not (tmp_path / "session").exists()


def test_missing_labels(lab_files, tmp_path, capsys):
    c3d, args = lab_files
    m = json.loads((c3d / "markers.json").read_text())
    m["hip"] = ["LGTR", "RGTX"]
    (tmp_path / "map.json").write_text(json.dumps(m))
    args[1] = tmp_path / "map.json"
    err = _run([c3d / "swing_01.c3d", c3d / "swing_02.c3d", *args], capsys)
    assert "swing_01.c3d" in err and "RGTX" in err and "did you mean RGTR" in err


def test_unknown_units(lab_files, tmp_path, capsys):
    c3d, args = lab_files
    rec = mc.read_c3d(c3d / "swing_01.c3d")
    mc.write_trc(tmp_path / "furlongs.trc", rec, unit="mm")
    text = (tmp_path / "furlongs.trc").read_text().splitlines()
    vals = text[2].split("\t")
    vals[4] = "furlong"
    text[2] = "\t".join(vals)
    (tmp_path / "furlongs.trc").write_text("\n".join(text) + "\n")
    err = _run([tmp_path / "furlongs.trc", c3d / "swing_02.c3d", *args], capsys)
    assert "furlongs.trc" in err and "Units" in err and "'furlong'" in err


def test_too_far_out_of_plane(lab_files, tmp_path, capsys):
    c3d, args = lab_files
    rec = mc.read_c3d(c3d / "swing_01.c3d")
    rng = np.random.default_rng(1)
    rec.xyz[:, :, 1] += rng.normal(0.0, 0.05, rec.xyz.shape[:2])     # 5 cm of sideways scatter
    mc.write_c3d(tmp_path / "wobbly.c3d", rec)
    err = _run([tmp_path / "wobbly.c3d", *args], capsys)
    assert "wobbly.c3d" in err and "out of their best vertical plane" in err and "mm accepted" in err


def test_too_long_a_gap(lab_files, tmp_path, capsys):
    c3d, args = lab_files
    rec = mc.read_c3d(c3d / "swing_01.c3d")
    rec.xyz[100:160, rec.labels.index("LSHO"), :] = np.nan             # 0.3 s at 200 Hz
    mc.write_c3d(tmp_path / "gappy.c3d", rec)
    err = _run([tmp_path / "gappy.c3d", *args], capsys)
    assert "gappy.c3d" in err and "LSHO" in err and "frames 101-160" in err and "60 frames" in err


def test_no_swing_found(lab_files, capsys):
    c3d, args = lab_files
    args = [a if a != "whole" else "all" for a in args]
    err = _run([c3d / "swing_01.c3d", *args], capsys)       # 1.5 s from mid-swing: no handstand-to-handstand
    assert "swing_01.c3d" in err and "no swing found" in err


def test_no_origin(lab_files, capsys):
    c3d, args = lab_files
    i = args.index("--unloaded")
    args = args[:i] + args[i + 2:]
    err = _run([c3d / "swing_01.c3d", *args], capsys)
    assert "--unloaded" in err and "--origin" in err


def test_no_vertical_axis(lab_files, tmp_path, capsys):
    c3d, args = lab_files
    mc.write_trc(tmp_path / "a.trc", mc.read_c3d(c3d / "swing_01.c3d"))
    err = _run([tmp_path / "a.trc", *args], capsys)
    assert "a.trc" in err and "--up" in err


def test_help_shows_an_example(capsys):
    with pytest.raises(SystemExit):
        cli.main(["import", "--help"])
    out = capsys.readouterr().out
    assert "example:" in out and "gymbar import" in out and "--markers" in out


def test_gap_filling_does_not_depend_on_the_last_bits():
    """A gap filled from noisy samples (GCV on mocap.GCV_GRID) moves by less than a nanometre when
    the samples change in their last bits, as another CPU's rounding changes them.  (scipy's own
    continuous GCV search, lam=None, moves this fill by 1.8 nm and the book's chapter 10 fills by
    up to 7.6 mm.)  And the fill lies within the noise of the noise-free curve."""
    from gymbar.experiments.mocap import _smoothing_fill

    rng = np.random.default_rng(8)
    t = np.arange(60) / 240.0
    y = np.column_stack([0.3 * np.sin(4 * t), 0.1 * np.cos(7 * t), 0.02 * t]) + rng.normal(0, 0.002, (60, 3))
    seen = np.r_[0:25, 35:60]
    base = _smoothing_fill(t[seen], y[seen], t[25:35])
    for _ in range(20):
        wiggle = y[seen] * (1.0 + rng.choice([-1.0, 1.0], y[seen].shape) * 2.0 ** -52)
        assert np.max(np.abs(_smoothing_fill(t[seen], wiggle, t[25:35]) - base)) < 1e-9
    # the fill lies near the truth (the noise-free curve), within the noise
    truth = np.column_stack([0.3 * np.sin(4 * t), 0.1 * np.cos(7 * t), 0.02 * t])[25:35]
    assert np.sqrt(np.mean((base - truth) ** 2)) < 0.002
