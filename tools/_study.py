"""What the study scripts of this folder share (``pull_basis.py``, ``damping_law.py``,
``rerun_cases.py``, ``absorption.py``): a command line ``SEED ... --out FILE [--force] [--jobs N]``,
one line printed per session in seed order, one JSON file written at the end (atomically,
stamped, never over another program's file).  A tool's own options are added to the same parser
(``options``) and read before any session runs (``configure``), so that ``--help`` lists them
and a bad value ends the run with a message naming the option, before anything is written.  ``--jobs N`` runs N sessions at once, one forked
process each (a session's own Jacobians then run in that process alone:
``gymbar.analysis.fitting.workers``); the rows are those of one at a time, in the same order."""
import argparse
import json
import sys
from pathlib import Path
from typing import Callable

from gymbar.files import OutputError, check_output, write_json_atomic


#: the session function of a run with --jobs, for the forked workers (:func:`_call`)
_SESSION = None


def _call(seed: int) -> dict:
    return _SESSION(seed)


class UsageError(Exception):
    """A tool's own option given a value it cannot take; the message names the option (or the
    file) and what was expected."""


def add_records(ap: argparse.ArgumentParser) -> None:
    """Add ``--records FILE`` (required, repeatable): the sweep files holding the seeds' records."""
    ap.add_argument("--records", type=Path, action="append", required=True, metavar="FILE",
                    help="a sweep file holding the seeds' committed records (repeat for several)")


def rows_by_seed(paths, field: str, option: str, seeds) -> dict:
    """Seed -> row, from the ``field`` list (``"cases"`` of a sweep file, ``"sessions"`` of a study
    file) of every file in ``paths`` (a later file's row of a seed replaces an earlier one's),
    checked to hold every seed of ``seeds``; a file without that list, or a seed in none of them,
    raises :class:`UsageError` naming ``option`` and the file."""
    out = {}
    for path in paths:
        try:
            rows = json.loads(Path(path).read_text(encoding="utf-8"))[field]
            out.update({r["seed"]: r for r in rows})
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise UsageError(f"{option} {path}: expected a file with '{field}' ({err})") from None
    missing = [seed for seed in seeds if seed not in out]
    if missing:
        raise UsageError(f"{option}: seeds {missing} are in none of the files given")
    return out


def records_of(a: argparse.Namespace) -> dict:
    """Seed -> committed record, from the ``cases`` of every ``--records`` sweep file, checked to
    hold every seed asked for (:func:`rows_by_seed`)."""
    return rows_by_seed(a.records, "cases", "--records", a.seeds)


def run(doc: str, stamp: str, session: Callable[[int], dict], line: Callable[[dict], str], argv=None,
        extra: Callable[[], dict] | None = None,
        options: Callable[[argparse.ArgumentParser], None] | None = None,
        configure: Callable[[argparse.Namespace], None] | None = None) -> int:
    """Parse ``SEED ... --out FILE [--force] [--jobs N]`` and the tool's own options (added to the
    parser by ``options(parser)``, then given to ``configure(namespace)``, which may raise
    :class:`UsageError`), call ``session(seed)`` for each seed (N at a time in forked processes),
    print ``line(row)`` after each in seed order, and write ``{"about": doc's first line, **extra(),
    "sessions": rows}`` to ``--out`` with ``stamp``; return the exit code (2 for a bad option, 1 for
    an output that may not be written)."""
    name = Path(stamp).stem
    ap = argparse.ArgumentParser(prog=name, description=doc.splitlines()[0])
    ap.add_argument("seeds", nargs="+", type=int, metavar="SEED")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--force", action="store_true", help="replace a previous --out of this tool")
    ap.add_argument("--jobs", type=int, default=1, metavar="N", help="sessions run at once (default 1)")
    if options is not None:
        options(ap)
    try:
        a = ap.parse_intermixed_args(argv)   # seeds before, between or after the options
    except SystemExit as stop:          # --help (0), or a usage error with argparse's message (2)
        return int(stop.code or 0)
    if a.jobs < 1:
        print(f"{name}: --jobs: expected a count of at least 1, got {a.jobs}", file=sys.stderr)
        return 2
    if configure is not None:
        try:
            configure(a)
        except UsageError as err:
            print(f"{name}: {err}", file=sys.stderr)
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
