"""One function over many items, on a Dask cluster, resumable: :func:`run_many`.

``run_many(func, items, keys, out_dir)`` runs ``func(item) -> dict`` (a JSON-ready result) for every
item on ``dask.distributed`` workers and keeps each result, as soon as it arrives, in
``out_dir/<key>.json`` (written atomically by :func:`gymbar.files.write_json_atomic`, so a file is
there in full or not at all).  An item whose file is already there is not run again: an interrupted
run (Ctrl-C, a lost machine, a killed job) resumes where it stopped when it is started again with
the same keys.  A failing item does not stop the others: its file holds ``{"error": traceback}``.

Where it runs (one code path: the items go to a ``dask.distributed.Client`` either way):

* ``scheduler=None`` -- a ``LocalCluster`` of ``n_workers`` worker processes with one thread each,
  started for this run and shut down after it;
* ``scheduler="tcp://host:8786"`` -- an existing cluster (``dask scheduler`` / ``dask worker``, or a
  job-queue cluster): every worker needs this package installed; the result files are written by
  the process that calls :func:`run_many`, so only it needs to see ``out_dir``;
* ``scheduler="serial"`` -- no Dask at all: the items run one after the other in this process (for
  tests, and to check that the cluster gives the same results).

Progress goes to stderr as one ``tqdm`` line: items done / total (those found done count from the
start), elapsed time and the estimated time left, and the number of failures.

The command-line helpers :func:`add_arguments` and :func:`where` give a command the options
``--scheduler`` and ``--workers`` with one wording.

A worker's item that runs a command of its own (the sweep's ``gymbar diagnose``) passes it its
process id in :data:`PARENT_ENV`; the command then calls :func:`watch_parent` and ends when that
process does, so a run killed outright leaves no orphans computing for nobody.  Temporary folders
made by :func:`workdir` carry their process's id, and :func:`remove_stale_workdirs` deletes those
whose process is gone (a killed worker cannot delete its own).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
import threading
import time
import traceback
import uuid
from contextlib import ExitStack
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from gymbar.files import write_json_atomic

__all__ = ["SERIAL", "PARENT_ENV", "run_many", "is_error", "add_arguments", "where", "watch_parent", "workdir",
           "remove_stale_workdirs"]

#: the ``scheduler`` value that runs everything in this process, without Dask
SERIAL = "serial"
#: what a key may look like: it becomes a file name
KEY = re.compile(r"[A-Za-z0-9][A-Za-z0-9._=+-]*")
_MISSING = object()
_TICK = 0.25            # s between checks for finished items


#: the environment variable in which a worker passes its process id to a command it starts
PARENT_ENV = "GYMBAR_PARENT_PID"
_WATCH_S = 1.0          # s between looks at the parent


def watch_parent(poll_s: float = _WATCH_S) -> bool:
    """If :data:`PARENT_ENV` names a process id, end this process (exit status 143, as for SIGTERM)
    as soon as its parent is no longer that process (it died: the orphan is handed to another
    parent), checked every ``poll_s`` seconds by a daemon thread.  Returns whether it watches."""
    pid = os.environ.get(PARENT_ENV)
    if not pid or not pid.isdigit():
        return False
    pid = int(pid)
    if os.getppid() != pid:
        os._exit(143)

    def look():
        while True:
            time.sleep(poll_s)
            if os.getppid() != pid:
                os._exit(143)

    threading.Thread(target=look, name="watch-parent", daemon=True).start()
    return True


def workdir(prefix: str) -> tempfile.TemporaryDirectory:
    """A temporary folder ``<prefix><pid>-<random>`` in the system's temporary directory, deleted when
    its ``with`` block ends; :func:`remove_stale_workdirs` deletes it if its process dies first."""
    return tempfile.TemporaryDirectory(prefix=f"{prefix}{os.getpid()}-")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # another user's process: alive
        return True
    return True


def remove_stale_workdirs(prefix: str, root=None) -> list:
    """Delete the folders :func:`workdir` made with ``prefix`` (in ``root``, default the system's
    temporary directory) whose process is no longer alive; returns the paths deleted."""
    root = Path(tempfile.gettempdir() if root is None else root)
    pattern = re.compile(re.escape(prefix) + r"(\d+)-")
    gone = []
    for path in sorted(root.glob(prefix + "*")):
        m = pattern.match(path.name)
        if m and path.is_dir() and not _alive(int(m.group(1))):
            shutil.rmtree(path, ignore_errors=True)
            gone.append(path)
    return gone


def is_error(result: Any) -> bool:
    """Whether ``result`` is the record of a failed item (``{"error": traceback}``)."""
    return isinstance(result, dict) and set(result) == {"error"}


def _call(func: Callable, item: Any) -> Any:
    """``func(item)`` as it will be read back from its file (JSON round trip), or ``{"error": traceback}``."""
    try:
        return json.loads(json.dumps(func(item), allow_nan=False))
    except Exception:
        return {"error": traceback.format_exc()}


def _stored(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return _MISSING


def _outcomes(func: Callable, todo: list, scheduler: str | None, n_workers: int) -> Iterator[tuple | None]:
    """``(key, result)`` for every ``(key, item)`` of ``todo`` as each finishes; ``None`` now and
    then while waiting (so that the progress line's clock moves)."""
    if scheduler == SERIAL:
        for key, item in todo:
            yield key, _call(func, item)
        return
    from dask.distributed import Client, LocalCluster, as_completed

    with ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                                       dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler))
        run = uuid.uuid4().hex[:8]
        futures = {client.submit(_call, func, item, key=f"run_many-{key}-{run}", pure=False): key
                   for key, item in todo}
        finished = as_completed(futures)
        while not finished.is_empty():
            if not finished.has_ready():
                yield None
                time.sleep(_TICK)
                continue
            for future in finished.next_batch(block=False):
                key = futures.pop(future)
                try:
                    result = future.result()
                except Exception:          # the task never ran to the end (a worker died, ...)
                    result = {"error": traceback.format_exc()}
                future.release()
                yield key, result


def run_many(func: Callable[[Any], dict], items: Sequence, keys: Sequence[str], out_dir, scheduler: str | None = None,
             n_workers: int = 2, progress: bool = True, retry_errors: bool = False, desc: str = "run_many") -> dict:
    """Run ``func(item)`` for every item not yet done; return ``{key: result}`` for all ``keys``.

    ``func`` must be importable by the workers (a module-level function of an installed package)
    and return something JSON can hold without NaN (normally a dict); ``keys`` (one per item,
    distinct, letters, digits and ``._=+-``) name the result files ``out_dir/<key>.json``.  A key
    whose file holds readable JSON is skipped and its stored result returned; with
    ``retry_errors`` a stored failure (``{"error": ...}``) is run again.  ``scheduler``:
    ``None`` (a local cluster of ``n_workers`` processes, one thread each), a scheduler address,
    or ``"serial"`` (in this process).  Every result is returned as it reads back from its file
    (a JSON round trip: tuples become lists), so a resumed run returns the same as a fresh one.
    """
    from tqdm import tqdm

    items, keys = list(items), [str(k) for k in keys]
    if len(items) != len(keys):
        raise ValueError(f"run_many: {len(items)} items but {len(keys)} keys; expected one key per item")
    bad = [k for k in keys if not KEY.fullmatch(k)]
    if bad:
        raise ValueError(f"run_many: keys {bad[:3]} are not usable as file names; expected letters, digits "
                         f"and ._=+- (not first)")
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ValueError(f"run_many: keys {twice[:3]} occur more than once; expected distinct keys")
    if n_workers < 1:
        raise ValueError(f"run_many: n_workers={n_workers}; expected at least 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results, todo = {}, []
    for key, item in zip(keys, items):
        stored = _stored(out_dir / f"{key}.json")
        if stored is _MISSING or (retry_errors and is_error(stored)):
            todo.append((key, item))
        else:
            results[key] = stored
    failed = sum(is_error(r) for r in results.values())
    bar = tqdm(total=len(keys), initial=len(results), desc=desc, unit="item", file=sys.stderr,
               disable=not progress, dynamic_ncols=True, smoothing=0.1)
    # while waiting, the line's clock moves every second on a terminal, every minute in a log file
    every = 1.0 if getattr(sys.stderr, "isatty", lambda: False)() else 60.0
    shown = time.monotonic()
    outcomes = _outcomes(func, todo, scheduler, n_workers) if todo else iter(())
    try:
        with bar:
            if failed:
                bar.set_postfix(failed=failed)
            for outcome in outcomes:
                if outcome is None:
                    if time.monotonic() - shown >= every:
                        bar.refresh()
                        shown = time.monotonic()
                    continue
                key, result = outcome
                write_json_atomic(out_dir / f"{key}.json", result)
                results[key] = result
                if is_error(result):
                    failed += 1
                    last = result["error"].strip().splitlines()[-1:] or [""]
                    bar.write(f"{desc}: {key} failed: {last[0]}", file=sys.stderr)
                    bar.set_postfix(failed=failed)
                bar.update(1)
    finally:
        close = getattr(outcomes, "close", None)
        if close is not None:
            close()                     # shuts the local cluster down at once, also on Ctrl-C
    return {k: results[k] for k in keys}


# ------------------------------------------------------------------------------------------------
def add_arguments(parser, workers: int = 2) -> None:
    """Add ``--scheduler ADDRESS`` and ``--workers N`` (the arguments of :func:`run_many`) to an
    ``argparse`` parser."""
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="a running Dask scheduler (tcp://host:8786) to send the work to; default: a local "
                             f"cluster of --workers processes started for this run; '{SERIAL}': one after the "
                             "other in this process")
    parser.add_argument("--workers", metavar="N", type=int, default=workers,
                        help=f"worker processes of the local cluster (default {workers}; ignored with --scheduler)")


def where(scheduler: str | None, n_workers: int) -> str:
    """Where :func:`run_many` runs, in words (for a command's report)."""
    if scheduler == SERIAL:
        return "in this process"
    if scheduler is None:
        return f"on a local Dask cluster of {n_workers} worker process{'es' if n_workers != 1 else ''}"
    return f"on the Dask cluster at {scheduler}"
