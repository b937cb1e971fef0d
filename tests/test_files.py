"""Safe writing and the numeric comparison of regenerated data (``gymbar.files``)."""
import json

import pytest

from gymbar.files import (OutputError, check_output, compare_files, compare_trees, last_place,
                           write_json_atomic, written_by)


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
