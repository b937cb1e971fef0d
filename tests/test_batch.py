"""What a killed run leaves (:mod:`gymbar.batch`): a command started by a worker ends with it
(:func:`watch_parent`), and the temporary folders of dead processes are deleted
(:func:`remove_stale_workdirs`) while those of live ones are kept."""
import os
import subprocess
import sys
import time

from gymbar import batch

#: the worker: starts a command that watches it and sleeps, prints the command's pid, then waits
WORKER = """
import os, subprocess, sys, time
env = {**os.environ, %r: str(os.getpid())}
child = subprocess.Popen([sys.executable, "-c",
    "from gymbar.batch import watch_parent; import time; assert watch_parent(0.05); time.sleep(60)"], env=env)
print(child.pid, flush=True)
time.sleep(60)
""" % batch.PARENT_ENV


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by init) counts as gone
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"
    except FileNotFoundError:
        return False


def test_a_command_started_by_a_worker_ends_when_the_worker_is_killed():
    worker = subprocess.Popen([sys.executable, "-c", WORKER], stdout=subprocess.PIPE, text=True)
    try:
        child = int(worker.stdout.readline())
        time.sleep(1.0)                       # the command is up and watching
        assert _alive(child)
        worker.kill()                         # SIGKILL: the worker cannot clean up after itself
        worker.wait()
        deadline = time.monotonic() + 10.0
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), "the orphaned command kept running"
    finally:
        worker.kill()


def test_without_the_variable_nothing_is_watched(monkeypatch):
    monkeypatch.delenv(batch.PARENT_ENV, raising=False)
    assert batch.watch_parent() is False


def test_stale_workdirs_are_removed_and_live_ones_kept(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()                               # a process id that no longer runs
    stale = tmp_path / f"gymbar-x-{gone.pid}-abc"
    live = tmp_path / f"gymbar-x-{os.getpid()}-def"
    other = tmp_path / "gymbar-x-notapid"
    for d in (stale, live, other):
        d.mkdir()
        (d / "f.txt").write_text("x")
    assert batch.remove_stale_workdirs("gymbar-x-", tmp_path) == [stale]
    assert not stale.exists() and live.exists() and other.exists()
    with batch.workdir("gymbar-x-") as d:
        assert os.path.basename(d).startswith(f"gymbar-x-{os.getpid()}-")
