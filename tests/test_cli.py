"""The command line as a reader uses it: python -m gymbar {validate,lab,diagnose}."""
import json
import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "gymbar", *args], capture_output=True, text=True)


def test_lab_writes_a_session_and_its_truth_apart_and_validate_accepts_it(tmp_path):
    p = run("lab", "--out", str(tmp_path / "S"), "--truth", str(tmp_path / "truth.json"), "--seed", "2",
            "--effect", "bar_damping", "--magnitude", "200", "--trials", "2", "--rate", "120")
    assert p.returncode == 0, p.stderr
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["effects"] == ["bar_damping"] and truth["spec"]["rate"] == 120.0
    assert not any("truth" in f.name for f in (tmp_path / "S").rglob("*"))
    v = run("validate", str(tmp_path / "S"))
    assert v.returncode == 0 and "OK (2 trials" in v.stdout


def test_validate_reports_every_problem_and_exits_non_zero(tmp_path):
    assert run("lab", "--out", str(tmp_path / "S"), "--seed", "2", "--trials", "2").returncode == 0
    a = tmp_path / "S" / "trials" / "swing_01.csv"
    b = tmp_path / "S" / "trials" / "swing_02.csv"
    a.write_text(a.read_text().replace("ankle_x", "ankel_x", 1))
    lines = b.read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[3], "oops", 1)
    b.write_text("\n".join(lines) + "\n")
    v = run("validate", str(tmp_path / "S"))
    assert v.returncode == 1
    assert "swing_01.csv" in v.stdout and "ankle_x" in v.stdout
    assert "swing_02.csv" in v.stdout and "oops" in v.stdout


def test_usage_without_a_command():
    p = run()
    assert p.returncode == 2 and "validate" in p.stdout and "diagnose" in p.stdout


def test_every_command_has_help_with_an_example():
    from gymbar.cli import COMMANDS

    for name in COMMANDS:
        p = run(name, "--help")
        assert p.returncode == 0, (name, p.stderr)
        assert "example:" in p.stdout and f"gymbar {name}" in p.stdout, name


# --- no command writes inside what it reads, or over a file it did not write --------------------------
def _session(tmp_path):
    assert run("lab", "--out", str(tmp_path / "S"), "--seed", "2", "--trials", "2").returncode == 0
    return tmp_path / "S"


def _unchanged(paths):
    return {p: p.read_bytes() for p in paths}


def test_diagnose_refuses_to_write_into_the_session_or_over_a_foreign_file(tmp_path):
    s = _session(tmp_path)
    trial = s / "trials" / "swing_01.csv"
    foreign = tmp_path / "notes.json"
    foreign.write_text("{}\n")
    before = _unchanged([trial, s / "model.json", foreign])
    for out, extra, message in ((trial, [], "inside"), (s / "result.json", [], "inside"),
                                (foreign, [], "not written by"), (foreign, ["--force"], "not written by")):
        p = run("diagnose", str(s), "--out", str(out), *extra)
        assert p.returncode == 1 and message in p.stderr and "Traceback" not in p.stderr, (out, p.stderr)
    assert _unchanged(before) == before
    assert not (s / "result.json").exists()


def test_a_previous_result_is_replaced_only_with_force(tmp_path):
    from gymbar.files import write_json_atomic

    s = _session(tmp_path)
    previous = write_json_atomic(tmp_path / "r.json", {"causes": []}, stamp="gymbar diagnose")
    p = run("diagnose", str(s), "--out", str(previous))
    assert p.returncode == 1 and "--force" in p.stderr
    assert json.loads(previous.read_text()) == {"written_by": "gymbar diagnose", "causes": []}


@pytest.mark.slow
def test_lab_refuses_to_overwrite_a_foreign_truth_file_or_a_non_session_folder(tmp_path):
    foreign = tmp_path / "truth.json"
    foreign.write_text('{"mine": 1}\n')
    p = run("lab", "--out", str(tmp_path / "S"), "--truth", str(foreign), "--trials", "2", "--overwrite")
    assert p.returncode == 1 and "not written by" in p.stderr and foreign.read_text() == '{"mine": 1}\n'
    assert not (tmp_path / "S").exists()
    folder = tmp_path / "photos"
    folder.mkdir()
    (folder / "a.jpg").write_bytes(b"x")
    p = run("lab", "--out", str(folder), "--trials", "2", "--overwrite")
    assert p.returncode == 1 and "does not look like a session" in p.stderr and "Traceback" not in p.stderr
    assert (folder / "a.jpg").read_bytes() == b"x"
    s = _session(tmp_path)
    p = run("lab", "--out", str(s), "--trials", "2", "--truth", str(s / "trials" / "t.json"), "--overwrite")
    assert p.returncode == 1 and "inside" in p.stderr


@pytest.mark.slow
def test_fit_swing_kip_and_sweep_refuse_foreign_files_and_inputs(tmp_path):
    s = _session(tmp_path)
    foreign = tmp_path / "notes.json"
    foreign.write_text("{}\n")
    trial = s / "trials" / "swing_01.csv"
    before = trial.read_bytes()
    for args in (("fit-swing", str(s), "--out", str(trial)), ("fit-swing", str(s), "--out", str(foreign), "--force"),
                 ("kip", "--study", str(tmp_path), "--out", str(trial)),
                 ("kip", "--study", str(tmp_path), "--out", str(foreign), "--force"),
                 ("sweep", "--limit", "1", "--out", str(foreign), "--force")):
        p = run(*args)
        assert p.returncode == 1 and ("inside" in p.stderr or "not written by" in p.stderr), (args, p.stderr)
        assert "Traceback" not in p.stderr
    assert trial.read_bytes() == before and foreign.read_text() == "{}\n"


@pytest.mark.slow
def test_several_sessions_go_to_out_dir_one_result_each_the_same_as_alone(tmp_path):
    for name, seed in (("A", "4"), ("B", "5")):
        assert run("lab", "--out", str(tmp_path / name), "--seed", seed, "--trials", "2", "--duration", "1.0",
                   "--rate", "120").returncode == 0
    out = tmp_path / "results"
    p = run("diagnose", str(tmp_path / "A"), str(tmp_path / "B"), "--out-dir", str(out), "--scheduler", "serial",
            "--quiet")
    assert p.returncode == 0, p.stderr
    assert sorted(f.name for f in out.iterdir()) == ["A.json", "B.json"]
    many = json.loads((out / "A.json").read_text())
    assert many["written_by"] == "gymbar diagnose" and "A: " in p.stdout and "B: " in p.stdout
    alone = run("diagnose", str(tmp_path / "A"), "--out", str(tmp_path / "a.json"), "--quiet")
    assert alone.returncode == 0, alone.stderr
    one = json.loads((tmp_path / "a.json").read_text())
    assert many["causes"] == one["causes"] and many["unexplained"] == one["unexplained"]
    for x, y in zip(many["candidates"], one["candidates"]):
        assert abs(x["heldout_gain"] - y["heldout_gain"]) < 1e-9 and abs(x["null_quantile"] - y["null_quantile"]) < 1e-9
    # started again, a finished session is not run again
    stamp = (out / "A.json").stat().st_mtime_ns
    again = run("diagnose", str(tmp_path / "A"), "--out-dir", str(out), "--scheduler", "serial", "--quiet")
    assert again.returncode == 0 and (out / "A.json").stat().st_mtime_ns == stamp
    # one bad session: nothing runs, the message names the file and the column
    trial = tmp_path / "B" / "trials" / "swing_01.csv"
    trial.write_text(trial.read_text().replace("hip_y", "hipy", 1))
    bad = run("diagnose", str(tmp_path / "A"), str(tmp_path / "B"), "--out-dir", str(tmp_path / "r2"),
              "--scheduler", "serial")
    assert bad.returncode == 1 and "swing_01.csv" in bad.stderr and "hip_y" in bad.stderr
    assert not (tmp_path / "r2").exists() or not any((tmp_path / "r2").iterdir())
