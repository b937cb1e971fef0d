"""What the study scripts of this folder share (``pull_basis.py``, ``damping_law.py``,
``rerun_cases.py``, ``absorption.py``): a command line ``SEED ... --out FILE [--force] [--jobs N]``,
one line printed per session in seed order, one JSON file written at the end (atomically,
stamped, never over another program's file).  ``--jobs N`` runs N sessions at once, one forked
process each (a session's own Jacobians then run in that process alone:
``gymbar.analysis.fitting.workers``); the rows are those of one at a time, in the same order."""
import argparse
import sys
from pathlib import Path
from typing import Callable

from gymbar.files import OutputError, check_output, write_json_atomic


#: the session function of a run with --jobs, for the forked workers (:func:`_call`)
_SESSION = None


def _call(seed: int) -> dict:
    return _SESSION(seed)


def run(doc: str, stamp: str, session: Callable[[int], dict], line: Callable[[dict], str], argv=None,
        extra: Callable[[], dict] | None = None) -> int:
    """Parse ``SEED ... --out FILE [--force] [--jobs N]``, call ``session(seed)`` for each seed (N
    at a time in forked processes), print ``line(row)`` after each in seed order, and write
    ``{"about": doc's first line, **extra(), "sessions": rows}`` to ``--out`` with ``stamp``;
    return the exit code."""
    name = Path(stamp).stem
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("seeds", nargs="+", type=int, metavar="SEED")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--force", action="store_true", help="replace a previous --out of this tool")
    ap.add_argument("--jobs", type=int, default=1, metavar="N", help="sessions run at once (default 1)")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        print(f"{name}: --jobs: expected a count of at least 1, got {a.jobs}", file=sys.stderr)
        return 2
    try:
        check_output(a.out, stamp, force=a.force)
    except OutputError as err:
        print(f"{name}: {err}", file=sys.stderr)
        return 1
    rows = []
    if a.jobs > 1 and len(a.seeds) > 1:
        import multiprocessing as mp

        global _SESSION
        _SESSION = session
        with mp.get_context("fork").Pool(min(a.jobs, len(a.seeds))) as pool:
            for row in pool.imap(_call, a.seeds):      # in seed order, as each is done
                rows.append(row)
                print(line(row), flush=True)
        _SESSION = None
    else:
        for seed in a.seeds:
            rows.append(session(seed))
            print(line(rows[-1]), flush=True)
    write_json_atomic(a.out, {"about": doc.splitlines()[0], **(extra() if extra else {}), "sessions": rows},
                      stamp=stamp)
    print(f"wrote {a.out}")
    return 0
