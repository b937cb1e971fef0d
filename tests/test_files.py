"""Safe writing, the numeric comparison of regenerated data, and the one reader of data files
with its error policy (``gymbar.files``)."""
import json

import numpy as np
import pandas as pd
import pytest

from gymbar.files import (MAX_REPORTS, DataError, OutputError, capped, check_frame, check_output, closest,
                          compare_files, compare_trees, last_place, max_abs, min_duration, min_rate, min_rows,
                          min_value, one_of, read_json, read_table, read_text, strictly_increasing, uniform_step,
                          whole_numbers, write_json_atomic, written_by)


def test_last_place_is_one_unit_of_the_last_written_digit():
    assert last_place("0.0169") == pytest.approx(1e-4)
    assert last_place("1.5e-05") == pytest.approx(1e-6)
    assert last_place("250") == 1.0
    assert last_place("-3.25") == pytest.approx(1e-2)
    assert last_place("swing") == 0.0


def test_a_rounding_flip_passes_and_a_real_change_is_named(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (b / "t.csv").write_text("t,x\n0.0,0.123456\n0.01,0.200000\n")
    (a / "t.csv").write_text("t,x\n0.0,0.123457\n0.01,0.200000\n")       # one unit in the last place
    assert compare_files(a / "t.csv", b / "t.csv") == []
    (a / "t.csv").write_text("t,x\n0.0,0.123456\n0.01,0.200003\n")       # three units: a real change
    problems = compare_files(a / "t.csv", b / "t.csv")
    assert len(problems) == 1 and "t.csv" in problems[0] and "line 3" in problems[0] and "'x'" in problems[0]
    (b / "r.json").write_text(json.dumps({"k": 1.0, "nested": {"v": 3.1642480616900395}, "s": "a"}))
    (a / "r.json").write_text(json.dumps({"k": 1.0, "nested": {"v": 3.1642480616900386}, "s": "a"}))
    assert compare_trees(a, b, ["r.json", "t.csv"])[0].startswith("t.csv")
    assert compare_trees(a, b, ["r.json"]) == []
    (a / "r.json").write_text(json.dumps({"k": 1.0, "nested": {"v": 3.1643}, "s": "a"}))
    problems = compare_trees(a, b, ["r.json"])
    assert len(problems) == 1 and "r.json" in problems[0] and "nested.v" in problems[0]
    (a / "r.json").write_text(json.dumps({"k": 1.0, "nested": {"v": 3.1642480616900395}, "s": "b"}))
    assert "s" in compare_trees(a, b, ["r.json"])[0]


def test_json_is_written_whole_with_its_stamp(tmp_path):
    path = write_json_atomic(tmp_path / "r.json", {"x": 1.0}, stamp="gymbar diagnose")
    assert json.loads(path.read_text()) == {"written_by": "gymbar diagnose", "x": 1.0}
    assert written_by(path) == "gymbar diagnose"
    with pytest.raises(ValueError):
        write_json_atomic(tmp_path / "bad.json", {"x": float("nan")})
    assert not (tmp_path / "bad.json").exists()
    assert list(tmp_path.iterdir()) == [path]           # no temporary file left behind


def test_check_output_refuses_inputs_foreign_files_and_needs_force_for_its_own(tmp_path):
    session = tmp_path / "S"
    (session / "trials").mkdir(parents=True)
    trial = session / "trials" / "T001.csv"
    trial.write_text("t\n")
    with pytest.raises(OutputError, match="inside"):
        check_output(trial, "gymbar diagnose", reads=[session])
    with pytest.raises(OutputError, match="inside"):
        check_output(session / "result.json", "gymbar diagnose", reads=[session])
    foreign = tmp_path / "notes.json"
    foreign.write_text('{"mine": true}')
    for force in (False, True):
        with pytest.raises(OutputError, match="not written by this command"):
            check_output(foreign, "gymbar diagnose", reads=[session], force=force)
    own = write_json_atomic(tmp_path / "r.json", {}, stamp="gymbar diagnose")
    with pytest.raises(OutputError, match="--force"):
        check_output(own, "gymbar diagnose", reads=[session])
    assert check_output(own, "gymbar diagnose", reads=[session], force=True) == own.resolve()
    with pytest.raises(OutputError, match="written by 'gymbar diagnose'"):
        check_output(own, "gymbar kip", force=True)
    assert check_output(tmp_path / "new.json", "gymbar diagnose", reads=[session]) == (tmp_path / "new.json").resolve()
    assert trial.read_text() == "t\n" and foreign.read_text() == '{"mine": true}'


# --------------------------------------------------------------------------- read_table: one reader, one error policy

COLS = ("t_s", "x_m")
UNITS = {"t_s": "s", "x_m": "m"}
RULES = (min_rows(5, "frames"), strictly_increasing("t_s"), uniform_step("t_s", 1e-3, 1e-9), min_rate("t_s", 50.0),
         max_abs("x_m", 2.0, "they look like millimetres"))


def table_file(tmp_path, text, name="trial.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def problems_of(path, **kw):
    kw = {"units": UNITS, "rules": RULES, **kw}
    with pytest.raises(DataError) as info:
        read_table(path, kw.pop("columns", COLS), **kw)
    return info.value.problems


def good_text(n=8, rate=100.0, scale=1.0):
    return "t_s,x_m\n" + "".join(f"{i / rate!r},{scale * (0.3 + 0.01 * i)!r}\n" for i in range(n))


def test_read_table_returns_float64_columns_in_the_given_order(tmp_path):
    path = table_file(tmp_path, "x_m, t_s ,mode\n" + "".join(f"{0.1 * i},{i / 100},{'ab'[i % 2]}\n" for i in range(8)))
    df = read_table(path, COLS, optional=("mode", "absent"), text_columns=("mode",), units=UNITS, rules=RULES)
    assert list(df.columns) == ["t_s", "x_m", "mode"] and list(df["mode"]) == list("abababab")
    assert df["t_s"].dtype == np.float64 and df["x_m"].dtype == np.float64
    assert df["t_s"].tolist() == [i / 100 for i in range(8)]            # parsed exactly as float()
    assert isinstance(df.index, pd.RangeIndex)


def test_a_bad_cell_is_named_by_file_line_column_and_expectation(tmp_path):
    lines = good_text().splitlines()
    lines[3] = lines[3].split(",")[0] + ",abc"
    path = table_file(tmp_path, "\n".join(lines) + "\n")
    assert problems_of(path) == [f"{path}: line 4, column 'x_m': 'abc' is not a finite number (non-numeric); "
                                 f"expected a number in m"]


def test_gaps_nan_and_infinity_are_cell_problems_too(tmp_path):
    lines = good_text().splitlines()
    lines[2] = lines[2].split(",")[0] + ","           # empty
    lines[5] = lines[5].split(",")[0] + ",NaN"
    lines[6] = "inf," + lines[6].split(",")[1]
    path = table_file(tmp_path, "\n".join(lines) + "\n")
    problems = problems_of(path)
    assert f"{path}: line 3, column 'x_m': empty is not a finite number (a gap); expected a finite number in m" in problems
    assert f"{path}: line 6, column 'x_m': 'NaN' is not a finite number (a gap); expected a finite number in m" in problems
    assert f"{path}: line 7, column 't_s': 'inf' is not a finite number (infinite); expected a finite number in s" \
        in problems
    assert len(problems) == 3                     # the rules skip the bad cells: nothing is reported twice


def test_line_numbers_are_the_files_own_lines(tmp_path):
    # a blank line and a quoted field spanning two lines: every row is named by the line it starts
    # on in the file (header = line 1)
    text = 't_s,x_m\n0.0,0.3\n\n0.01,"0.31"\n0.02,"0.3\n2"\n0.03,oops\n0.04,0.34\n0.05,0.35\n'
    path = table_file(tmp_path, text)
    assert problems_of(path) == [
        f"{path}: line 5, column 'x_m': '0.3\\n2' is not a finite number (non-numeric); expected a number in m",
        f"{path}: line 7, column 'x_m': 'oops' is not a finite number (non-numeric); expected a number in m"]
    path = table_file(tmp_path, "\r\n".join(good_text().replace("0.04,", "0.035,").splitlines()) + "\r\n\r\n")
    msg = [p for p in problems_of(path) if "median step" in p]
    assert len(msg) == 1 and msg[0].startswith(f"{path}: line 6, column 't_s': step 0.005 s")


def test_a_missing_column_gets_a_did_you_mean_hint_and_its_misspelling_is_not_reported_again(tmp_path):
    path = table_file(tmp_path, good_text().replace("x_m", "X_m", 1))
    assert problems_of(path) == [f"{path}: missing column 'x_m' (found column 'X_m': did you mean 'x_m'?); "
                                 f"expected columns t_s, x_m"]
    path = table_file(tmp_path, good_text().replace("x_m", "x_mm", 1))
    problems = problems_of(path, hints={"x_mm": "give x in metres as 'x_m' (divide by 1000)"})
    assert problems == [f"{path}: missing column 'x_m' (found column 'x_mm': give x in metres as 'x_m' (divide by "
                        f"1000)); expected columns t_s, x_m"]
    path = table_file(tmp_path, good_text().replace("x_m", "x_m,t_s,extra", 1).replace("\n", ",1,2\n")
                      .replace("extra,1,2", "extra"))
    problems = problems_of(path)
    assert f"{path}: duplicate column 't_s'; expected each column once" in problems
    assert f"{path}: unknown column 'extra'; expected only t_s, x_m" in problems


def test_a_unit_rule_rejects_millimetres_without_rescaling(tmp_path):
    path = table_file(tmp_path, good_text(scale=1000.0))
    assert problems_of(path) == [f"{path}: column 'x_m': values up to 370 (line 9); they look like millimetres; "
                                 f"expected |value| <= 2 m"]


def test_every_problem_of_the_file_is_reported_at_once(tmp_path):
    lines = good_text(n=12, rate=20.0, scale=1000.0).splitlines()
    lines[0] = "t_s,x_m,note"
    lines[1:] = [l + ",a" for l in lines[1:]]
    lines[4] = "0.1,x,a"                           # a bad cell and a non-increasing time (0.1 after 0.1)
    lines[8] = "0.4,0.37,a,surplus"                # too many fields
    path = table_file(tmp_path, "\n".join(lines) + "\n")
    problems = problems_of(path)
    assert all(p.startswith(f"{path}: ") for p in problems)
    needles = ["unknown column 'note'", "line 9: 4 fields but the header has 3",
               "line 5, column 'x_m': 'x' is not a finite number", "line 5, column 't_s': time 0.1 s is not greater "
               "than 0.1 s at line 4; expected strictly increasing time", "sampling rate 20 Hz",
               "line 6, column 't_s': step 0.1 s differs from the median step 0.05 s",
               "column 'x_m': values up to"]
    for needle in needles:
        assert sum(needle in p for p in problems) == 1, (needle, problems)
    assert len(problems) == len(needles)


def test_many_bad_cells_are_capped_and_counted(tmp_path):
    lines = good_text(n=20).splitlines()
    lines[1:] = [l.split(",")[0] + ",?" for l in lines[1:]]
    path = table_file(tmp_path, "\n".join(lines) + "\n")
    problems = problems_of(path)
    assert len(problems) == MAX_REPORTS + 1
    assert [p.split(",")[0] for p in problems[:MAX_REPORTS]] == [f"{path}: line {n}" for n in range(2, 7)]
    assert problems[-1] == (f"{path}: column 'x_m': ... and 15 more non-numeric cells (20 in all); "
                            f"expected a number in every cell")


@pytest.mark.parametrize("content, needle", [
    (None, "missing (file not found); expected a CSV file with columns t_s, x_m"),
    (b"", "is empty; expected a header row (t_s,x_m)"), (b"\n \n", "is empty"),
    (b"t_s,x_m\n0\x00,1\n", "contains NUL bytes"), (b"t_s,x_m\n\xff,1\n", "not UTF-8 text (invalid byte at offset 8)"),
    (b"t_s;x_m\n0;1\n", "line 1: the header has a single column 't_s;x_m'; expected comma-separated columns"),
    (b"0.0,0.3\n0.01,0.31\n", "line 1 looks like data, not a header; expected the header row t_s,x_m"),
])
def test_unreadable_files_and_headers_are_reported_alone(tmp_path, content, needle):
    path = tmp_path / "f.csv"
    if content is not None:
        path.write_bytes(content)
    problems = problems_of(path)
    assert len(problems) == 1 and problems[0].startswith(f"{path}: ") and needle in problems[0], problems


def test_time_rules(tmp_path):
    def check(text, *rules):
        with pytest.raises(DataError) as info:
            read_table(table_file(tmp_path, text), COLS, units=UNITS, rules=rules)
        return info.value.problems
    assert check(good_text(n=3), min_rows(5, "frames")) == [f"{tmp_path / 'trial.csv'}: has 3 frames; expected at least 5"]
    assert "0.07 s of data; expected at least 1 s" in check(good_text(), min_duration("t_s", 1.0))[0]
    assert "sampling rate 10 Hz (median step 0.1 s) is below the minimum; expected >= 50 Hz" in \
        check(good_text(rate=10.0), min_rate("t_s", 50.0))[0]
    swapped = good_text().splitlines()
    swapped[3], swapped[4] = swapped[4], swapped[3]
    problems = check("\n".join(swapped) + "\n", strictly_increasing("t_s"))
    assert problems == [f"{tmp_path / 'trial.csv'}: line 5, column 't_s': time 0.02 s is not greater than 0.03 s at "
                        f"line 4; expected strictly increasing time"]


def test_value_and_text_rules(tmp_path):
    path = table_file(tmp_path, "n,mode\n1,up\n-2,down\n2.5,sideways\n3,sideways\n")
    with pytest.raises(DataError) as info:
        read_table(path, ("n", "mode"), text_columns=("mode",), rules=(
            min_value("n", 0.0, why=" (a count)"), whole_numbers("n"), one_of("mode", ("up", "down"))))
    assert info.value.problems == [
        f"{path}: line 3, column 'n': -2 is negative; expected >= 0 (a count)",
        f"{path}: line 4, column 'n': 2.5 is not a whole number; expected whole numbers",
        f"{path}: line 4, column 'mode': 'sideways' is not allowed (here and on 1 more line); expected 'up' or 'down'"]


def test_a_rule_is_any_callable_and_an_error_class_can_be_chosen(tmp_path):
    class MyError(DataError):
        pass

    def even_rows(table):
        return [] if len(table) % 2 == 0 else [f"{table.src}: has {len(table)} rows; expected an even number"]
    path = table_file(tmp_path, good_text(n=7))
    with pytest.raises(MyError, match=r"trial\.csv: has 7 rows; expected an even number"):
        read_table(path, COLS, rules=(even_rows,), error=MyError)


def test_check_frame_gives_the_messages_read_table_gives(tmp_path):
    df = pd.DataFrame({"t_s": np.arange(8) / 100, "x_m": 0.3 + 0.01 * np.arange(8)})
    assert check_frame(df, COLS, src="f.csv", units=UNITS, rules=RULES) == []
    df.loc[3, "x_m"] = np.nan
    df.loc[5, "t_s"] = df.loc[4, "t_s"]
    df = df.assign(extra=1)
    path = tmp_path / "f.csv"
    df.to_csv(path, index=False, na_rep="NaN")
    from_file = problems_of(path)
    from_frame = check_frame(df, COLS, src=str(path), units=UNITS, rules=RULES)
    assert [p.replace("'NaN'", "NaN") for p in from_file] == from_frame
    assert f"{path}: line 5, column 'x_m': NaN is not a finite number (a gap); expected a finite number in m" in from_frame
    assert check_frame([1, 2], COLS, src="f.csv")[0].startswith("f.csv: expected a pandas DataFrame")


def test_shared_message_helpers_and_the_error_classes(tmp_path):
    assert capped(["a", "b", "c"], "f.csv: column 'x'", "bad cells", "numbers", limit=2) == \
        ["a", "b", "f.csv: column 'x': ... and 1 more bad cells (3 in all); expected numbers"]
    assert closest("Lk6D", ["Lk6d", "Lk5d"]) == "Lk6d" and closest("sholder_x", ["shoulder_x"]) == "shoulder_x"
    assert closest("t_s", ["time"]) is None
    with pytest.raises(DataError, match=r"nothere\.txt: missing \(file not found\); expected notes"):
        read_text(tmp_path / "nothere.txt", "notes")
    from gymbar import session
    from gymbar.analysis.kip import KipDataError
    from gymbar.experiments.bar import BarDataError
    from gymbar.experiments.dynamometer import TorqueDataError
    from gymbar.experiments.inertia import MeasurementError
    from gymbar.experiments.shoulder import ShoulderDataError
    assert session.DataError is DataError and session.read_json is read_json
    for cls in (session.SessionError, BarDataError, ShoulderDataError, TorqueDataError, KipDataError, MeasurementError):
        assert issubclass(cls, DataError), cls
