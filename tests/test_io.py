"""Tests of gymbar.session: reading, validating and writing sessions (session-format.md)."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gymbar import session as sio
from gymbar.session import (
    MARKERS,
    TRIAL_COLUMNS,
    Session,
    SessionError,
    main_validate,
    read_session,
    read_trial,
    validate_model,
    validate_session,
    validate_trial,
    write_session,
)
from gymbar.core.parameters import example_model

# The contract's example model.json.
MODEL = example_model()


def make_trial(n: int = 50, rate: float = 200.0, t0: float = 0.0, phase: float = 0.0) -> pd.DataFrame:
    """A smooth, plausible swing: bar sags and sways slightly, three segments hang from it."""
    t = t0 + np.arange(n) / rate
    w = 2 * np.pi * 0.55
    arm = 1.2 * np.sin(w * (t - t0) + phase)  # arm angle from hanging
    hip_flex = 0.3 * np.sin(w * (t - t0) + phase + 0.4)
    bar_x = 0.004 * np.sin(w * (t - t0) + phase)
    bar_y = -0.04 - 0.01 * np.cos(2 * w * (t - t0) + phase)
    sh_x, sh_y = bar_x + 0.60 * np.sin(arm), bar_y - 0.60 * np.cos(arm)
    hip_x, hip_y = sh_x + 0.56 * np.sin(arm), sh_y - 0.56 * np.cos(arm)
    leg = arm + hip_flex
    an_x, an_y = hip_x + 0.84 * np.sin(leg), hip_y - 0.84 * np.cos(leg)
    return pd.DataFrame(
        {"t": t, "bar_x": bar_x, "bar_y": bar_y, "shoulder_x": sh_x, "shoulder_y": sh_y,
         "hip_x": hip_x, "hip_y": hip_y, "ankle_x": an_x, "ankle_y": an_y}
    )


def make_trials() -> dict[str, pd.DataFrame]:
    return {f"swing{i}": make_trial(phase=0.7 * i) for i in (1, 2, 3)}


@pytest.fixture
def session(tmp_path: Path) -> Path:
    """A valid session on disk: the contract's model and 3 trials of 50 frames at 200 Hz."""
    return write_session(tmp_path / "sess", MODEL, make_trials())


def trial_path(session: Path, name: str = "swing2") -> Path:
    return session / "trials" / f"{name}.csv"


def edit_lines(path: Path, fn) -> None:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(fn(lines)) + "\n")


def set_cell(path: Path, line: int, column: str, text: str) -> None:
    """Set the cell of ``column`` on file line ``line`` (1-based, header = 1) to ``text``."""
    def fn(lines):
        j = lines[0].split(",").index(column)
        cells = lines[line - 1].split(",")
        cells[j] = text
        lines[line - 1] = ",".join(cells)
        return lines
    edit_lines(path, fn)


def write_model(session: Path, model: dict) -> Path:
    p = session / "model.json"
    p.write_text(json.dumps(model))
    return p


def one(problems: list[str], *needles: str) -> str:
    """The single problem containing all needles (fails listing all problems otherwise)."""
    hits = [p for p in problems if all(n in p for n in needles)]
    assert len(hits) == 1, f"{needles} in {problems}"
    return hits[0]


# --------------------------------------------------------------------------- valid


def test_constants():
    assert TRIAL_COLUMNS == ("t", "bar_x", "bar_y", "shoulder_x", "shoulder_y", "hip_x", "hip_y", "ankle_x", "ankle_y")
    assert MARKERS == ("bar", "shoulder", "hip", "ankle")
    assert issubclass(SessionError, ValueError)


def test_valid_session_reads(session):
    assert validate_session(session) == []
    s = read_session(session)
    assert isinstance(s, Session)
    assert s.path == session
    assert s.model == MODEL
    assert list(s.trials) == ["swing1", "swing2", "swing3"]
    for df in s.trials.values():
        assert tuple(df.columns) == TRIAL_COLUMNS
        assert len(df) == 50
        assert all(df.dtypes == np.float64)


def test_written_files_format(session):
    text = (session / "model.json").read_text()
    assert text.startswith('{\n  "gravity": 9.81,\n  "subject": {\n    "mass": 60.6')
    assert list(json.loads(text)) == ["gravity", "subject", "segments", "bar", "hand", "shoulder"]
    assert list(json.loads(text)["segments"]) == ["arms", "torso", "legs"]
    assert trial_path(session).read_text().splitlines()[0] == ",".join(TRIAL_COLUMNS)


def test_round_trip_exact(tmp_path):
    trials = {"a": make_trial(t0=86400.123456789), "b": make_trial(n=30, rate=1000.0, t0=12345.6789)}
    model = copy.deepcopy(MODEL)
    model["bar"]["stiffness"] = 15000.123456789012
    write_session(tmp_path / "s", model, trials)
    s = read_session(tmp_path / "s")
    assert s.model == model
    for name, df in trials.items():
        got = s.trials[name]
        pos = list(TRIAL_COLUMNS[1:])
        assert np.max(np.abs(got[pos].to_numpy() - df[pos].to_numpy())) <= 1e-9
        pd.testing.assert_frame_equal(got, df, check_exact=True)  # bit-exact, t included


def test_reading_leaves_files_unchanged(session):
    def snapshot():
        out = {}
        for p in sorted(session.rglob("*")) + [session]:
            st = p.stat()
            out[str(p)] = (st.st_mtime_ns, p.read_bytes() if p.is_file() else None)
        return out

    past = 1_600_000_000_000_000_000
    for p in list(session.rglob("*")) + [session]:
        os.utime(p, ns=(past, past))
    before = snapshot()
    read_session(session)
    validate_session(session)
    read_trial(trial_path(session))
    assert main_validate([str(session)]) == 0
    assert snapshot() == before


# --------------------------------------------------------------------------- trial CSV problems


def test_missing_column(session):
    p = trial_path(session)
    edit_lines(p, lambda ls: [",".join(c for i, c in enumerate(l.split(",")) if i != 6) for l in ls])  # drop hip_y
    msg = one(validate_trial(p), "missing column 'hip_y'")
    assert str(p) in msg and "expected columns t, bar_x" in msg
    with pytest.raises(SessionError) as exc:
        read_trial(p)
    assert "hip_y" in str(exc.value)
    assert any("hip_y" in q for q in validate_session(session))


@pytest.mark.parametrize("wrong", ["shoulder_X", "sholder_x"])
def test_misspelt_column_did_you_mean(session, wrong):
    p = trial_path(session)
    edit_lines(p, lambda ls: [ls[0].replace("shoulder_x", wrong)] + ls[1:])
    problems = validate_trial(p)
    msg = one(problems, "missing column 'shoulder_x'")
    assert str(p) in msg and f"'{wrong}'" in msg and "did you mean 'shoulder_x'?" in msg
    assert len(problems) == 1  # the misspelt name is explained there, not reported twice


def test_unknown_extra_column(session):
    p = trial_path(session)
    edit_lines(p, lambda ls: [ls[0] + ",knee_x"] + [l + ",0.5" for l in ls[1:]])
    msg = one(validate_trial(p), "'knee_x'")
    assert str(p) in msg and "unknown column 'knee_x'" in msg and "expected only t, bar_x" in msg


def test_non_numeric_cell(session):
    p = trial_path(session)
    set_cell(p, 7, "hip_x", "abc")
    msg = one(validate_trial(p), "non-numeric")
    assert str(p) in msg and "line 7" in msg and "column 'hip_x'" in msg and "'abc'" in msg
    assert "expected a number" in msg


def test_gap_and_nan(session):
    p = trial_path(session)
    set_cell(p, 5, "ankle_y", "")
    set_cell(p, 12, "bar_x", "NaN")
    problems = validate_trial(p)
    a = one(problems, "line 5,")
    assert str(p) in a and "column 'ankle_y'" in a and "gap" in a and "expected a finite number" in a
    b = one(problems, "line 12,")
    assert "column 'bar_x'" in b and "'NaN'" in b and "gap" in b
    assert len(problems) == 2


def test_gap_in_time_reported_once(session):
    p = trial_path(session)
    set_cell(p, 10, "t", "")
    problems = validate_trial(p)
    assert len(problems) == 1 and "line 10, column 't'" in problems[0]


def test_time_not_strictly_increasing(session):
    p = trial_path(session)
    lines = p.read_text().splitlines()
    set_cell(p, 10, "t", lines[8].split(",")[0])  # line 10 repeats line 9's time
    msg = one(validate_trial(p), "strictly increasing")
    assert str(p) in msg and "line 10" in msg and "column 't'" in msg and "line 9" in msg


def test_non_uniform_time(session):
    p = trial_path(session)
    t20 = float(p.read_text().splitlines()[19].split(",")[0])
    set_cell(p, 20, "t", repr(t20 + 1e-4))  # step 5 ms, tolerance 5 us
    msg = one(validate_trial(p), "median step")
    assert str(p) in msg and "line 20" in msg and "column 't'" in msg and "0.005 s" in msg
    assert "uniform" in msg


def test_tiny_jitter_is_uniform(tmp_path):
    df = make_trial()
    df["t"] = df["t"] + 1e-9 * np.sin(np.arange(len(df)))  # far below 1e-3 * 5 ms
    assert write_session(tmp_path / "s", MODEL, {"a": df, "b": make_trial()}).is_dir()


def test_rate_below_60_hz(session):
    p = trial_path(session)
    df = make_trial(rate=50.0)
    df.to_csv(p, index=False, float_format="%.17g")
    msg = one(validate_trial(p), "sampling rate")
    assert str(p) in msg and "50 Hz" in msg and ">= 60 Hz" in msg and "column 't'" in msg


def test_positions_in_millimetres(session):
    p = trial_path(session)
    df = make_trial()
    pos = list(TRIAL_COLUMNS[1:])
    df[pos] = df[pos] * 1000.0
    df.to_csv(p, index=False, float_format="%.17g")
    msg = one(validate_trial(p), "1000x")
    assert str(p) in msg and "values look ~1000x too large" in msg and "positions must be metres" in msg
    assert "20 m" in msg


def test_fewer_than_10_frames(session):
    p = trial_path(session)
    make_trial(n=8).to_csv(p, index=False, float_format="%.17g")
    msg = one(validate_trial(p), "frames")
    assert str(p) in msg and "8 frames" in msg and "at least 10" in msg


def test_header_only(session):
    p = trial_path(session)
    edit_lines(p, lambda ls: ls[:1])
    assert "0 frames" in one(validate_trial(p), str(p))


def test_wrong_field_count(session):
    p = trial_path(session)
    edit_lines(p, lambda ls: ls[:4] + [ls[4] + ",1"] + ls[5:])
    msg = one(validate_trial(p), "fields")
    assert str(p) in msg and "line 5" in msg


def test_unreadable_binary(session):
    p = trial_path(session)
    p.write_bytes(bytes(range(256)) * 4)
    msg = one(validate_trial(p), "unreadable")
    assert str(p) in msg and "expected" in msg


def test_unreadable_directory_named_csv(session):
    d = trial_path(session, "x")
    d.mkdir()
    msg = one(validate_session(session), str(d))
    assert "directory" in msg and "expected a trial CSV file" in msg


def test_empty_trial_file(session):
    p = trial_path(session)
    p.write_bytes(b"")
    msg = one(validate_trial(p), "empty")
    assert str(p) in msg and "header row" in msg


def test_semicolon_separated(session):
    p = trial_path(session)
    edit_lines(p, lambda ls: [l.replace(",", ";") for l in ls])
    assert "comma-separated" in one(validate_trial(p), str(p))


def test_many_bad_cells_are_summarised(session):
    p = trial_path(session)
    for line in range(2, 40):
        set_cell(p, line, "hip_y", "x")
    problems = validate_trial(p)
    assert len(problems) == sio.MAX_CELL_REPORTS + 1
    assert "33 more non-numeric" in problems[-1]


# --------------------------------------------------------------------------- session-level problems


def test_fewer_than_2_trials(session):
    trial_path(session, "swing1").unlink()
    trial_path(session, "swing3").unlink()
    (session / "trials" / "notes.txt").write_text("hello")
    msg = one(validate_session(session), "at least 2")
    assert str(session / "trials") in msg and "found 1" in msg and "notes.txt" in msg


def test_missing_directory_parts(tmp_path):
    assert "does not exist" in one(validate_session(tmp_path / "nope"), str(tmp_path / "nope"))
    (tmp_path / "s").mkdir()
    problems = validate_session(tmp_path / "s")
    assert "missing" in one(problems, "model.json")
    assert "missing" in one(problems, str(tmp_path / "s" / "trials"))
    with pytest.raises(SessionError) as exc:
        read_session(tmp_path / "s")
    assert exc.value.problems == problems
    assert str(exc.value).splitlines() == problems


@pytest.mark.parametrize("content, needle", [(b"", "empty"), (b"  \n", "empty"), (b"{gravity: 9.81", "not valid JSON"),
                                             (b"\xff\xfe\x00garbage", "UTF-8"), (b"[1, 2]", "JSON object")])
def test_model_file_unreadable(session, content, needle):
    (session / "model.json").write_bytes(content)
    msg = one(validate_session(session), needle)
    assert str(session / "model.json") in msg


def test_several_files_at_once(session):
    m = copy.deepcopy(MODEL)
    del m["bar"]["radius"]
    write_model(session, m)
    set_cell(trial_path(session, "swing1"), 3, "bar_y", "oops")
    set_cell(trial_path(session, "swing3"), 4, "ankle_x", "")
    problems = validate_session(session)
    assert len(problems) == 3
    one(problems, str(session / "model.json"), "bar.radius")
    one(problems, str(trial_path(session, "swing1")), "bar_y")
    one(problems, str(trial_path(session, "swing3")), "ankle_x")
    with pytest.raises(SessionError) as exc:
        read_session(session)
    assert exc.value.problems == problems


# --------------------------------------------------------------------------- model.json problems


def test_model_missing_key(session):
    m = copy.deepcopy(MODEL)
    del m["segments"]["torso"]["inertia"]
    p = write_model(session, m)
    msg = one(validate_session(session), "segments.torso.inertia")
    assert str(p) in msg and "missing key" in msg and "expected a number" in msg


def test_model_extra_key(session):
    m = copy.deepcopy(MODEL)
    m["bar"]["damping"] = 3.0
    m["notes"] = "x"
    p = write_model(session, m)
    problems = validate_session(session)
    a = one(problems, "'bar.damping'")
    assert str(p) in a and "not part of the contract" in a and "stiffness, mass, radius" in a
    assert "not part of the contract" in one(problems, "'notes'")


def test_model_negative_value(session):
    m = copy.deepcopy(MODEL)
    m["bar"]["stiffness"] = -15000.0
    p = write_model(session, m)
    msg = one(validate_session(session), "bar.stiffness")
    assert str(p) in msg and "> 0" in msg and "-15000" in msg and "negative" in msg


def test_model_zero_allowed_only_where_sensible():
    m = copy.deepcopy(MODEL)
    m["hand"]["friction_coefficient"] = 0
    m["shoulder"]["damping"] = 0.0
    assert validate_model(m, "m.json") == []
    m["bar"]["radius"] = 0.0
    m["segments"]["arms"]["inertia"] = 0
    m["shoulder"]["damping"] = -1.0
    problems = validate_model(m, "m.json")
    assert "> 0" in one(problems, "bar.radius")
    assert "> 0" in one(problems, "segments.arms.inertia")
    assert ">= 0" in one(problems, "shoulder.damping")
    assert len(problems) == 3


def test_model_non_numeric_and_non_finite():
    m = copy.deepcopy(MODEL)
    m["gravity"] = "9.81"
    m["subject"]["height"] = float("nan")
    m["bar"]["mass"] = True
    m["segments"]["legs"] = [1, 2]
    problems = validate_model(m, "m.json")
    assert "must be a number" in one(problems, "'gravity'", "m.json")
    assert "finite" in one(problems, "'subject.height'")
    assert "boolean" in one(problems, "'bar.mass'")
    assert "must be an object" in one(problems, "'segments.legs'")


def test_model_nan_in_json_file(session):
    text = (session / "model.json").read_text().replace('"gravity": 9.81', '"gravity": NaN')
    (session / "model.json").write_text(text)
    assert "finite" in one(validate_session(session), "'gravity'")


def test_model_com_outside_segment():
    m = copy.deepcopy(MODEL)
    m["segments"]["legs"]["com"] = 0.9
    m["segments"]["arms"]["com"] = -0.1
    problems = validate_model(m, "m.json")
    assert "[0, segments.legs.length = 0.84]" in one(problems, "segments.legs.com")
    assert ">= 0" in one(problems, "segments.arms.com")


def test_segment_masses_not_adding_up(session):
    m = copy.deepcopy(MODEL)
    m["segments"]["legs"]["mass"] = 20.0  # 61.8 vs 60.6: 2 %
    p = write_model(session, m)
    msg = one(validate_session(session), "segment masses")
    assert str(p) in msg and "61.8 kg" in msg and "60.6 kg" in msg and "subject.mass" in msg and "1 %" in msg


def test_segment_masses_within_1_percent_accepted():
    m = copy.deepcopy(MODEL)
    m["segments"]["legs"]["mass"] = 19.2  # 61.0 vs 60.6: 0.66 %
    assert validate_model(m, "m.json") == []


# --------------------------------------------------------------------------- writing


def test_write_invalid_writes_nothing(tmp_path):
    bad = make_trials()
    bad["swing2"].loc[3, "hip_x"] = np.nan
    bad_model = copy.deepcopy(MODEL)
    bad_model["gravity"] = -9.81
    with pytest.raises(SessionError) as exc:
        write_session(tmp_path / "s", bad_model, bad)
    problems = exc.value.problems
    assert "gravity" in one(problems, str(tmp_path / "s" / "model.json"))
    assert "line 5, column 'hip_x'" in one(problems, str(tmp_path / "s" / "trials" / "swing2.csv"))
    with pytest.raises(SessionError, match="at least 2"):
        write_session(tmp_path / "s", MODEL, {"only": make_trial()})
    with pytest.raises(SessionError, match="invalid trial name"):
        write_session(tmp_path / "s", MODEL, {"a/b": make_trial(), "c": make_trial()})
    assert list(tmp_path.iterdir()) == []


def test_write_failure_midway_leaves_nothing(tmp_path, monkeypatch):
    def boom(path, values):
        raise OSError("disk full")
    monkeypatch.setattr(sio, "_write_csv", boom)
    with pytest.raises(OSError, match="disk full"):
        write_session(tmp_path / "s", MODEL, make_trials())
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("exchange", [True, False])
def test_overwrite(session, monkeypatch, exchange):
    if not exchange:
        monkeypatch.setattr(sio, "_exchange", lambda a, b: False)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        write_session(session, MODEL, make_trials())
    new = {"a": make_trial(n=20), "b": make_trial(n=30)}
    write_session(session, MODEL, new, overwrite=True)
    s = read_session(session)
    assert list(s.trials) == ["a", "b"] and len(s.trials["b"]) == 30
    assert sorted(p.name for p in session.parent.iterdir()) == ["sess"]  # no temp/backup left


def test_write_into_empty_dir_and_refusals(tmp_path):
    (tmp_path / "empty").mkdir()
    write_session(tmp_path / "empty", MODEL, make_trials())
    assert validate_session(tmp_path / "empty") == []
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError):
        write_session(tmp_path / "file", MODEL, make_trials(), overwrite=True)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "keep.txt").write_text("precious")
    with pytest.raises(FileExistsError, match="does not look like a session"):
        write_session(tmp_path / "other", MODEL, make_trials(), overwrite=True)
    assert (tmp_path / "other" / "keep.txt").read_text() == "precious"


# --------------------------------------------------------------------------- CLI


def test_main_validate_ok(session, capsys):
    assert main_validate([str(session)]) == 0
    out = capsys.readouterr().out.strip()
    assert out == f"{session}: OK (3 trials, 150 frames, rate 200 Hz)"


def test_main_validate_problems(session, capsys):
    set_cell(trial_path(session, "swing1"), 3, "bar_y", "oops")
    set_cell(trial_path(session, "swing2"), 3, "bar_y", "oops")
    assert main_validate([str(session)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3 and "'oops'" in lines[0] and "'oops'" in lines[1]
    assert lines[2] == f"{session}: 2 problems found"


def test_main_validate_usage(capsys):
    assert main_validate([]) == 2
    assert main_validate(["a", "b"]) == 2
    assert "usage" in capsys.readouterr().err


def test_crlf_bom_and_blank_trailing_lines_accepted(session):
    p = trial_path(session)
    text = p.read_text()
    p.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode() + b"\r\n\r\n")
    pd.testing.assert_frame_equal(read_trial(p), make_trials()["swing2"], check_exact=True)
    assert validate_session(session) == []
