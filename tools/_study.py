"""What the study scripts of this folder share (``pull_basis.py``, ``damping_law.py``): a command
line ``SEED ... --out FILE [--force]``, one session at a time, one line printed per session, one
JSON file written at the end (atomically, stamped, never over another program's file)."""
import argparse
import sys
from pathlib import Path
from typing import Callable

from gymbar.files import OutputError, check_output, write_json_atomic


def run(doc: str, stamp: str, session: Callable[[int], dict], line: Callable[[dict], str], argv=None,
        extra: Callable[[], dict] | None = None) -> int:
    """Parse ``SEED ... --out FILE [--force]``, call ``session(seed)`` for each seed, print
    ``line(row)`` after each, and write ``{"about": doc's first line, **extra(), "sessions": rows}``
    to ``--out`` with ``stamp``; return the exit code."""
    name = Path(stamp).stem
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("seeds", nargs="+", type=int, metavar="SEED")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--force", action="store_true", help="replace a previous --out of this tool")
    a = ap.parse_args(argv)
    try:
        check_output(a.out, stamp, force=a.force)
    except OutputError as err:
        print(f"{name}: {err}", file=sys.stderr)
        return 1
    rows = []
    for seed in a.seeds:
        rows.append(session(seed))
        print(line(rows[-1]), flush=True)
    write_json_atomic(a.out, {"about": doc.splitlines()[0], **(extra() if extra else {}), "sessions": rows},
                      stamp=stamp)
    print(f"wrote {a.out}")
    return 0
