"""Writing files safely, and comparing regenerated data with committed data numerically.

* :func:`write_json_atomic` -- a JSON file written in full or not at all (temporary sibling, then
  ``os.replace``), with a ``written_by`` stamp that names the command, so that a later run can tell
  its own previous result from a file it did not write.
* :func:`check_output` -- the guard every command with ``--out`` calls before it computes anything:
  it refuses to write inside a directory it reads (a session), over an input, or over a file it did
  not write itself, and over its own previous result only with ``--force``.
* :func:`compare_trees` -- regenerated data against committed data, number by number with a stated
  tolerance (CSV cells and JSON numbers), because the last digits of a simulation depend on the CPU
  that ran it.  Every difference is reported with the file, the key or the line and column, and the
  size of the difference.
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Iterable

__all__ = ["OutputError", "STAMP_KEY", "write_text_atomic", "write_json_atomic", "write_table_atomic", "written_by", "check_output",
           "compare_files", "compare_trees", "compare_with_file", "agreement"]

#: the key of the stamp :func:`write_json_atomic` adds to a JSON object
STAMP_KEY = "written_by"


class OutputError(ValueError):
    """A command was asked to write where it must not (its message says where and why)."""


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically: a temporary file in the same folder, renamed
    into place, so that a reader never sees half a file and an interrupted write leaves the old one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path, obj, stamp: str | None = None, indent: int = 2) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (a temporary file in the same folder, renamed
    into place); with ``stamp`` (e.g. ``"gymbar diagnose"``) a top-level ``written_by`` key is
    added to a dict.  NaN and infinity are refused (they are not JSON).  Returns the path."""
    path = Path(path)
    if stamp is not None and isinstance(obj, dict):
        obj = {STAMP_KEY: stamp, **{k: v for k, v in obj.items() if k != STAMP_KEY}}
    return write_text_atomic(path, json.dumps(obj, indent=indent, allow_nan=False) + "\n")


def write_table_atomic(path, columns, rows, formats=None) -> Path:
    """Write a CSV table atomically: a header of ``columns``, then one line per row of ``rows``
    (sequences of values in column order).  ``formats`` maps a column to a ``str.format`` pattern
    (``"{:.5f}"``); a column without one is written with Python's shortest round-trip ``repr`` for
    floats and ``str`` otherwise, so that a reader gets the same float64 back."""
    formats = dict(formats or {})
    fmt = [formats.get(c) for c in columns]

    def cell(f, v):
        if f is not None:
            return f.format(v)
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = [",".join(columns)] + [",".join(cell(f, v) for f, v in zip(fmt, row)) for row in rows]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def written_by(path) -> str | None:
    """The ``written_by`` stamp of a JSON file, or ``None`` (not JSON, not an object, no stamp)."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    value = obj.get(STAMP_KEY) if isinstance(obj, dict) else None
    return value if isinstance(value, str) else None


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def check_output(out, command: str, reads: Iterable = (), force: bool = False,
                 directory: bool = False) -> Path:
    """Refuse (:class:`OutputError`) to write ``out`` where a typo would destroy data.

    ``command`` is the stamp of the files this command writes (``"gymbar diagnose"``); ``reads``
    the files and folders the command reads (a session folder, input files).  Refused:

    * ``out`` inside, or equal to, anything in ``reads`` (a result written into the session it
      describes would change the session);
    * ``out`` an existing file that this command did not write (no matching ``written_by`` stamp):
      never overwritten, ``force`` or not;
    * ``out`` this command's own previous result: only with ``force``;
    * with ``directory=True`` (the output is a folder), ``out`` an existing file, or a non-empty
      folder (a command that replaces a folder it wrote checks that itself).

    Returns ``out`` resolved.  Nothing is created or changed.
    """
    out_r = Path(out).expanduser().resolve()
    for r in reads:
        r = Path(r).expanduser().resolve()
        if out_r == r or (r.is_dir() and _inside(out_r, r)):
            raise OutputError(f"{out}: refusing to write inside {r}, which this command reads; "
                              f"choose an output outside it")
    if directory:
        if out_r.exists() and not out_r.is_dir():
            raise OutputError(f"{out}: exists and is a file; expected a new or empty folder")
        return out_r
    if out_r.is_dir():
        raise OutputError(f"{out}: is a folder; expected a file name (e.g. {Path(out) / 'result.json'})")
    if out_r.exists():
        stamp = written_by(out_r)
        if stamp != command:
            who = f"was written by {stamp!r}" if stamp else "was not written by this command"
            raise OutputError(f"{out}: exists and {who}; refusing to overwrite it (choose another --out)")
        if not force:
            raise OutputError(f"{out}: exists (a previous result of {command}); pass --force to replace it")
    return out_r


# ------------------------------------------------------------------------------------------------
# numeric comparison of regenerated and committed data
# ------------------------------------------------------------------------------------------------
def last_place(text: str) -> float:
    """One unit in the last written digit of a number's text: ``"0.0169"`` -> 1e-4,
    ``"1.5e-05"`` -> 1e-6, ``"250"`` -> 1.  A value rounded when it was written can differ from
    a regenerated one by that much when the rounding falls on the other side of a boundary."""
    m = re.fullmatch(r"\s*[+-]?(\d*)(?:\.(\d*))?(?:[eE]([+-]?\d+))?\s*", text)
    if not m or not (m.group(1) or m.group(2)):
        return 0.0
    decimals = len(m.group(2) or "")
    exponent = int(m.group(3) or 0)
    return 10.0 ** (exponent - decimals)


def _close(a: float, b: float, rtol: float, atol: float, place: float = 0.0) -> bool:
    return abs(a - b) <= max(atol, place * (1 + 1e-9)) + rtol * max(abs(a), abs(b))


def _compare_json(a, b, where: str, rtol: float, atol: float, out: list) -> None:
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None or isinstance(a, str):
        if a != b:
            out.append(f"{where}: {a!r} != {b!r}")
        return
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if not _close(float(a), float(b), rtol, atol, last_place(repr(b))):
            out.append(f"{where}: {a!r} != {b!r} (differ by {abs(float(a) - float(b)):.3g}, "
                       f"tolerance {rtol:g} x value + one unit in the last place)")
        return
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a) != list(b):
            out.append(f"{where}: keys {sorted(set(a) ^ set(b)) or 'in another order'} differ")
        for k in a:
            if k in b:
                _compare_json(a[k], b[k], f"{where}.{k}" if where else k, rtol, atol, out)
        return
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{where}: {len(a)} items != {len(b)} items")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _compare_json(x, y, f"{where}[{i}]", rtol, atol, out)
        return
    out.append(f"{where}: {type(a).__name__} {a!r} != {type(b).__name__} {b!r}")


def _number(text: str):
    try:
        x = float(text)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _compare_csv(a: Path, b: Path, rtol: float, atol: float, out: list) -> None:
    with open(a, newline="", encoding="utf-8") as fa, open(b, newline="", encoding="utf-8") as fb:
        ra, rb = list(csv.reader(fa)), list(csv.reader(fb))
    if len(ra) != len(rb):
        out.append(f"{a.name}: {len(ra)} lines != {len(rb)} lines")
        return
    header = ra[0] if ra else []
    for line, (x, y) in enumerate(zip(ra, rb), start=1):
        if len(x) != len(y):
            out.append(f"{a.name}: line {line}: {len(x)} fields != {len(y)} fields")
            continue
        for j, (u, v) in enumerate(zip(x, y)):
            if u == v:
                continue
            nu, nv = _number(u), _number(v)
            col = header[j] if j < len(header) else str(j + 1)
            if nu is None or nv is None:
                out.append(f"{a.name}: line {line}, column '{col}': {u!r} != {v!r}")
            elif not _close(nu, nv, rtol, atol, last_place(v)):
                out.append(f"{a.name}: line {line}, column '{col}': {u} != {v} (differ by {abs(nu - nv):.3g}, "
                           f"tolerance {rtol:g} x value + one unit in the last place)")


def compare_files(a, b, rtol: float = 1e-8, atol: float = 1e-12, max_problems: int = 20) -> list[str]:
    """Differences between two data files beyond ``max(atol, last place) + rtol * |value|`` for
    every number, where *last place* is one unit in the last digit the committed file ``b`` writes
    (:func:`last_place`): a number rounded when it was written may land one unit apart.

    ``.json`` files are compared value by value (same keys in the same order, same strings);
    ``.csv`` files cell by cell (same shape, same text where a cell is not a number); any other
    file byte for byte.  Returns at most ``max_problems`` messages (plus a count of the rest),
    each naming the file and the key or line and column; ``[]`` if they agree.
    """
    a, b = Path(a), Path(b)
    out: list[str] = []
    if not b.exists():
        return [f"{b}: missing"]
    if not a.exists():
        return [f"{a}: missing"]
    if a.suffix == ".json":
        try:
            ja, jb = json.loads(a.read_text(encoding="utf-8")), json.loads(b.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            return [f"{a.name}: not valid JSON ({exc})"]
        _compare_json(ja, jb, "", rtol, atol, out)
        out = [f"{a.name}: {m}" for m in out]
    elif a.suffix == ".csv":
        _compare_csv(a, b, rtol, atol, out)
    elif a.read_bytes() != b.read_bytes():
        out.append(f"{a.name}: the bytes differ")
    if len(out) > max_problems:
        out = out[:max_problems] + [f"... and {len(out) - max_problems} more differences"]
    return out


def compare_trees(regenerated, committed, relative_paths, tolerances=None) -> list[str]:
    """:func:`compare_files` for each of ``relative_paths`` under the two roots.  ``tolerances``
    maps a path suffix (``".csv"``, ``".json"`` or a whole relative path) to ``(rtol, atol)``;
    the longest matching key wins; default ``(1e-8, 1e-12)``."""
    tolerances = dict(tolerances or {})
    problems = []
    for rel in relative_paths:
        rel = Path(rel).as_posix()
        keys = [k for k in tolerances if rel.endswith(k)]
        rtol, atol = tolerances[max(keys, key=len)] if keys else (1e-8, 1e-12)
        problems += [f"{rel}: {m.split(': ', 1)[1] if ': ' in m else m}"
                     for m in compare_files(Path(regenerated) / rel, Path(committed) / rel, rtol, atol)]
    return problems


def compare_with_file(obj, path, rtol: float = 1e-8) -> list[str]:
    """:func:`compare_files` of a JSON-ready object (as it would be written) against the file
    ``path``: how a chapter checks that its result agrees with the committed one without writing."""
    path = Path(path)
    if not path.exists():
        return [f"{path}: missing"]
    out: list[str] = []
    try:
        committed = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        return [f"{path}: not valid JSON ({exc})"]
    if isinstance(committed, dict):
        committed = {k: v for k, v in committed.items() if k != STAMP_KEY}
    _compare_json(json.loads(json.dumps(obj)), committed, "", rtol, 0.0, out)
    return [f"{path.name}: {m}" for m in out]


def agreement(obj, path, rtol: float = 1e-8) -> str:
    """One line for a chapter: does ``obj`` agree with the committed file ``path``?"""
    problems = compare_with_file(obj, path, rtol)
    if not problems:
        return (f"agrees with the committed {Path(path).name} (every number within {rtol:.0e} relative "
                f"or one unit of its last digit)").replace("e-0", "e-")
    return "differs from the committed " + Path(path).name + ":\n  " + "\n  ".join(problems)
