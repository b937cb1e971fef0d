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

Reading data files, with one error policy (:class:`DataError`): every problem of a file is collected
and reported at once, each message naming the file, the line (the file's own line numbers: the header
is line 1) or the column or key, and what was expected.  Nothing is ever rescaled: a file in
millimetres is rejected with a hint.

* :func:`read_table` -- a CSV file with a header row -> a ``pandas.DataFrame``: the file, the header
  and every cell are checked, then the reader's *rules* (:func:`min_rows`, :func:`strictly_increasing`,
  :func:`uniform_step`, :func:`min_rate`, :func:`min_duration`, :func:`max_abs`, :func:`min_value`,
  :func:`whole_numbers`, :func:`one_of`, or any callable taking a :class:`Table`).
* :func:`check_frame` -- the same checks, with the same messages, of an in-memory DataFrame.
* :func:`read_json`, :func:`read_text` -- a JSON or text file, or a :class:`DataError` naming it.
* :func:`capped`, :func:`closest` -- the shared message helpers (at most :data:`MAX_REPORTS` of a
  kind, then a count; "did you mean").
"""
from __future__ import annotations

import csv
import difflib
import io
import json
import math
import numbers
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

__all__ = ["OutputError", "STAMP_KEY", "write_text_atomic", "write_json_atomic", "write_table_atomic", "written_by", "check_output",
           "compare_files", "compare_trees", "compare_with_file", "agreement",
           "DataError", "MAX_REPORTS", "Table", "read_json", "read_text", "read_table", "check_frame", "capped",
           "closest", "min_rows", "strictly_increasing", "uniform_step", "min_rate", "min_duration", "max_abs",
           "min_value", "whole_numbers", "one_of"]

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


# ------------------------------------------------------------------------------------------------
# reading data files: one error policy
# ------------------------------------------------------------------------------------------------
#: at most this many problems of one kind are listed per column (or file); the rest are counted
MAX_REPORTS = 5


class DataError(ValueError):
    """A data file is not as expected.  ``.problems`` lists every problem found (one message each,
    naming the file, the column or key and what was expected); ``str()`` gives them one per line.
    Every reader of the package raises a subclass of it (``SessionError``, ``BarDataError``, ...)."""

    def __init__(self, problems: Iterable[str] | str):
        if isinstance(problems, str):
            problems = [problems]
        self.problems: list[str] = list(problems)
        super().__init__("\n".join(self.problems))

    def __str__(self) -> str:
        return "\n".join(self.problems)


def read_json(path, missing: str = "file not found", error: type = DataError):
    """The JSON content of ``path``; ``error`` (a :class:`DataError`) naming the file if it is
    missing (message ``missing``) or not valid JSON.  Opens the file read-only."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {missing}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON ({exc})") from exc


def _text_of(path: Path, what: str, empty: str | None = None) -> tuple[str | None, str | None]:
    """``(text, None)`` or ``(None, problem)``: the file must exist, be readable, not be empty
    (``empty``: the expectation then, default ``what``), hold no NUL bytes and be UTF-8 (a byte-order
    mark is dropped).  Opened read-only."""
    src = str(path)
    if not path.exists():
        return None, f"{src}: missing (file not found); expected {what}"
    if path.is_dir():
        return None, f"{src}: unreadable: is a directory, not a file; expected {what}"
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        return None, f"{src}: unreadable ({exc.strerror or exc}); expected {what}"
    if not raw.strip():
        return None, f"{src}: is empty; expected {empty or what}"
    if b"\x00" in raw:
        return None, f"{src}: unreadable: contains NUL bytes (binary data, or UTF-16 text?); expected {what} in UTF-8"
    try:
        return raw.decode("utf-8-sig"), None
    except UnicodeDecodeError as exc:
        return None, f"{src}: unreadable: not UTF-8 text (invalid byte at offset {exc.start}); expected {what}"


def read_text(path, what: str = "a text file", error: type = DataError) -> str:
    """The text of ``path`` (UTF-8, byte-order mark dropped), or ``error`` naming the file if it is
    missing, a directory, unreadable, empty, binary (NUL bytes) or not UTF-8 (``what``: the
    expectation in the message, e.g. ``"a Yeadon measurement file"``)."""
    text, problem = _text_of(Path(path), what)
    if problem:
        raise error(problem)
    return text


def capped(messages: Sequence[str], where: str, what: str, expected: str, limit: int = MAX_REPORTS) -> list[str]:
    """The first ``limit`` of ``messages``, then one line counting the rest:
    ``"{where}: ... and {k} more {what} ({n} in all); expected {expected}"``."""
    n = len(messages)
    out = list(messages[:limit])
    if n > limit:
        out.append(f"{where}: ... and {n - limit} more {what} ({n} in all); expected {expected}")
    return out


def closest(name: str, candidates: Iterable[str], cutoff: float = 0.6) -> str | None:
    """The candidate that ``name`` probably stands for: the same name in another case, else the
    closest by ``difflib`` (ratio >= ``cutoff``, case ignored); ``None`` if none is close."""
    candidates = list(candidates)
    same = [c for c in candidates if c.lower() == name.lower()]
    if same:
        return same[0]
    lowered = {c.lower(): c for c in candidates}
    match = difflib.get_close_matches(name.lower(), list(lowered), n=1, cutoff=cutoff)
    return lowered[match[0]] if match else None


# ---------------------------------------------------------------- the parsed table, seen by rules


@dataclass(frozen=True)
class Table:
    """What a rule of :func:`read_table` sees.

    ``src``: the file's name for messages; ``data``: column -> ``numpy`` array, float64 for a
    numeric column (NaN where a cell was bad: that cell is already reported, a rule skips it) or
    object for a text column (stripped strings; ``None`` where the line was unusable); ``lines``:
    the file line of each row (header = line 1); ``units``: column -> unit, for messages.  Only the
    columns found in the file are in ``data``: a rule skips a column that is not there (its absence
    is already reported)."""

    src: str
    data: Mapping[str, np.ndarray]
    lines: np.ndarray
    units: Mapping[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.lines)

    def unit(self, column: str) -> str:
        """``" m"`` for a column in metres, ``""`` without a unit (to append to a number)."""
        u = self.units.get(column, "")
        return f" {u}" if u else ""

    def steps(self, column: str) -> tuple[np.ndarray, np.ndarray] | None:
        """``(steps, valid)``: the differences of consecutive values of ``column`` and where both
        values are finite; ``None`` if the column is absent or has fewer than two rows."""
        v = self.data.get(column)
        if v is None or len(v) < 2:
            return None
        prev, cur = v[:-1], v[1:]
        return cur - prev, np.isfinite(prev) & np.isfinite(cur)


Rule = Callable[[Table], Iterable[str]]


# ---------------------------------------------------------------- cells

_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_GAP_TOKENS = {"", "nan", "-nan", "+nan", "na", "n/a", "null", "none"}
_INF_TOKENS = {"inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
#: kind of bad cell -> (what the count line calls them, what was expected)
_CELL_KINDS = {"nonnum": ("non-numeric cells", "a number in every cell"),
               "gap": ("empty/NaN (gap) cells", "a finite number in every cell"),
               "inf": ("infinite cells", "a finite number in every cell")}
_SKIP = object()   # the cell of a line that could not be split into the header's columns


class _Cells:
    """The problems of one column's cells, at most MAX_REPORTS of each kind (then a count)."""

    def __init__(self, src: str, col: str, unit: str):
        self.src, self.col, self.unit = src, col, unit
        self.found: dict[str, list[str]] = {}

    def add(self, kind: str, line: int, shown: str) -> None:
        if kind == "nonnum":
            text = f"{shown} is not a finite number (non-numeric); expected a number{self.unit}"
        elif kind == "gap":
            text = f"{shown} is not a finite number (a gap); expected a finite number{self.unit}"
        else:
            text = f"{shown} is not a finite number (infinite); expected a finite number{self.unit}"
        self.found.setdefault(kind, []).append(f"{self.src}: line {line}, column '{self.col}': {text}")

    def problems(self) -> list[str]:
        return [m for kind, messages in self.found.items()
                for m in capped(messages, f"{self.src}: column '{self.col}'", *_CELL_KINDS[kind])]


def _describe(v: Any) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, (bool, np.bool_)):
        return f"boolean {str(bool(v)).lower()}"
    return f"{type(v).__name__} {v!r}"


def _parse_cells(src: str, col: str, cells: Sequence[Any], lines: Sequence[int], unit: str,
                 problems: list[str]) -> np.ndarray:
    """One column of text (a file) or objects (a DataFrame) -> float64, NaN where a cell is bad;
    every bad cell is reported (at most MAX_REPORTS of a kind, then a count)."""
    out = np.full(len(cells), np.nan)
    report = _Cells(src, col, unit)
    for i, cell in enumerate(cells):
        line = lines[i]
        if cell is _SKIP:
            continue
        if isinstance(cell, str):
            text = cell.strip()
            if _NUMBER_RE.fullmatch(text):
                out[i] = float(text)
                continue
            low = text.lower()
            if low in _GAP_TOKENS:
                report.add("gap", line, repr(text) if text else "empty")
            elif low in _INF_TOKENS:
                report.add("inf", line, repr(text))
            else:
                report.add("nonnum", line, repr(text if len(text) <= 40 else text[:37] + "..."))
        elif cell is None:
            report.add("gap", line, "empty")
        elif isinstance(cell, numbers.Real) and not isinstance(cell, (bool, np.bool_)):
            x = float(cell)
            if math.isnan(x):
                report.add("gap", line, "NaN")
            elif math.isinf(x):
                report.add("inf", line, repr(x))
            else:
                out[i] = x
        elif cell is pd.NA or cell is pd.NaT:
            report.add("gap", line, f"missing value {cell}")
        else:
            report.add("nonnum", line, _describe(cell))
    problems += report.problems()
    return out


# ---------------------------------------------------------------- the header


def _listing(columns: Sequence[str], optional: Sequence[str]) -> str:
    return ", ".join(columns) + (f" (optional: {', '.join(optional)})" if optional else "")


def _check_header(src: str, names: Sequence[str], columns: Sequence[str], optional: Sequence[str],
                  hints: Mapping[str, str], line: int = 1) -> tuple[list[str], bool]:
    """The problems of a header, and whether it is usable at all (not data, not one ';' column)."""
    allowed = list(columns) + [c for c in optional if c not in columns]
    if names and all(_NUMBER_RE.fullmatch(n) for n in names):
        return [f"{src}: line {line} looks like data, not a header; expected the header row {','.join(columns)}"], False
    if len(names) == 1 and len(allowed) > 1 and any(d in names[0] for d in ";\t|"):
        return [f"{src}: line {line}: the header has a single column '{names[0]}'; expected comma-separated "
                f"columns {_listing(columns, optional)}"], False
    problems = [f"{src}: duplicate column '{n}'; expected each column once"
                for n in dict.fromkeys(n for i, n in enumerate(names) if n in names[:i])]
    unknown = [n for n in dict.fromkeys(names) if n not in allowed]
    explained: set[str] = set()
    for col in (c for c in columns if c not in names):
        hint = ""
        left = [n for n in unknown if n not in explained]
        hinted = [n for n in left if n in hints and n.split("_")[0] == col.split("_")[0]]
        found = hinted[0] if hinted else closest(col, left)
        if found is not None:
            explained.add(found)
            hint = f" (found column '{found}': {hints.get(found) or f'did you mean {col!r}?'})"
        problems.append(f"{src}: missing column '{col}'{hint}; expected columns {_listing(columns, optional)}")
    problems += [f"{src}: unknown column '{n}'; expected only {_listing(columns, optional)}"
                 for n in unknown if n not in explained]
    return problems, True


# ---------------------------------------------------------------- reading


def _table(src: str, names: list[str], rows: Sequence[Sequence[Any]], lines: Sequence[int], columns, optional,
           text_columns, units, rules, hints, header_line: int = 1,
           width_problems: Sequence[str] = ()) -> tuple[list[str], pd.DataFrame | None]:
    """The checks shared by :func:`read_table` (text cells) and :func:`check_frame` (objects):
    the header, the cells, the rules; ``(problems, None)`` or ``([], frame)``."""
    columns, optional = tuple(columns), tuple(c for c in optional if c not in columns)
    units = dict(units or {})
    problems, usable = _check_header(src, names, columns, optional, dict(hints or {}), header_line)
    if not usable:
        return problems, None
    problems += width_problems
    index = {}
    for j, name in enumerate(names):
        if name in columns + optional and name not in index:
            index[name] = j
    present = [c for c in columns + optional if c in index]
    unit = {c: (f" in {units[c]}" if units.get(c) else "") for c in present}
    data: dict[str, np.ndarray] = {}
    line_arr = np.asarray(lines, dtype=int)
    for c in present:
        j = index[c]
        cells = [row[j] for row in rows]
        if c in text_columns:
            data[c] = np.array([None if v is _SKIP else str(v).strip() for v in cells], dtype=object)
        else:
            data[c] = _parse_cells(src, c, cells, lines, unit[c], problems)
    table = Table(src, data, line_arr, units)
    for rule in rules:
        problems += list(rule(table))
    if problems:
        return problems, None
    frame = pd.DataFrame({c: pd.Series(data[c], dtype=str) if c in text_columns else data[c] for c in present})
    return [], frame


def read_table(path, columns: Sequence[str], *, optional: Sequence[str] = (), text_columns: Sequence[str] = (),
               units: Mapping[str, str] | None = None, rules: Sequence[Rule] = (),
               hints: Mapping[str, str] | None = None, what: str = "a CSV file",
               error: type = DataError) -> pd.DataFrame:
    """Read a CSV file with a header row; raise ``error(problems)`` listing *every* problem of it.

    Contract:

    * the file: exists, is a readable file, is not empty, has no NUL bytes, is UTF-8 (a byte-order
      mark is dropped); comma-separated with ``"`` quotes; CRLF or LF line ends; blank lines are
      skipped.  ``what`` names the kind of file in these messages (``"a trial CSV file"``).
    * the header (its first non-blank line): names are stripped; every column of ``columns`` must be
      there, the ``optional`` ones may be, nothing else, each once (any order).  A missing column
      comes with a hint when the header has a close unknown name (``hints``: an unknown name ->
      advice such as ``"give the angle in radians as 'angle_rad'"``, used for a missing column
      whose name starts with the same word; else ``difflib``: "did you mean"), and that unknown
      name is not reported again.  A header that looks like data, or one single column holding
      ``;``, tab or ``|``, is reported alone.
    * the cells: a line with more fields than the header is reported (its cells are not used); a
      line with fewer has empty cells at the end.  Every cell of a numeric column must be a finite
      decimal number (``1``, ``-0.5``, ``2.5e-3``); empty and NaN cells (gaps), infinities and text
      are reported as ``"{file}: line {N}, column '{col}': ... is not a finite number (...);
      expected ..."`` with the file's own line ``N`` (header = line 1), at most
      :data:`MAX_REPORTS` of each kind per column, then a count.  The columns of
      ``text_columns`` hold text (stripped), checked only by rules.  ``units`` (column -> unit)
      is quoted in the messages; values are never converted.
    * ``rules``: callables ``rule(table: Table) -> iterable of messages``, run in order on the
      parsed columns (bad cells are NaN and skipped) even when cells or columns were bad, so
      that one run reports everything: see :func:`min_rows`, :func:`strictly_increasing`,
      :func:`uniform_step`, :func:`min_rate`, :func:`min_duration`, :func:`max_abs`,
      :func:`min_value`, :func:`whole_numbers`, :func:`one_of`.

    Returns a ``pandas.DataFrame`` with a ``RangeIndex``: the ``columns``, then the ``optional``
    columns present, in the order given; numeric ones float64 (values parsed exactly as Python's
    ``float``), text ones pandas' ``str``.  Never modifies the file.
    """
    path = Path(path)
    src = str(path)
    columns = tuple(columns)
    empty = f"a header row ({','.join(columns)}) and the data lines"
    text, problem = _text_of(path, f"{what} with columns {_listing(columns, optional)}", empty)
    if problem:
        raise error(problem)
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    records: list[tuple[int, list[str]]] = []      # (the line a record starts on, its fields)
    try:
        end = 0
        for row in reader:
            start, end = end + 1, reader.line_num
            if row and any(c.strip() for c in row):
                records.append((start, row))
    except csv.Error as exc:
        raise error(f"{src}: unreadable CSV ({exc}) near line {reader.line_num}; expected comma-separated "
                    f"values") from None
    if not records:
        raise error(f"{src}: is empty; expected {empty}")
    header_line, header = records[0]
    names = [h.strip() for h in header]
    width = len(names)
    rows, lines, long = [], [], []
    for line, row in records[1:]:
        lines.append(line)
        if len(row) > width:
            long.append(f"{src}: line {line}: {len(row)} fields but the header has {width}; expected one value "
                        f"per column (comma as separator, '.' as decimal point)")
            row = [_SKIP] * width
        rows.append(row + [""] * (width - len(row)))
    problems, frame = _table(src, names, rows, lines, columns, optional, set(text_columns), units, rules, hints,
                             header_line, capped(long, src, "lines with a wrong number of fields", "one value per column"))
    if problems:
        raise error(problems)
    return frame


def check_frame(df: Any, columns: Sequence[str], *, src: str, optional: Sequence[str] = (),
                text_columns: Sequence[str] = (), units: Mapping[str, str] | None = None,
                rules: Sequence[Rule] = (), hints: Mapping[str, str] | None = None) -> list[str]:
    """Every problem :func:`read_table` would report for ``df`` written as the CSV file ``src``
    (row ``i`` on line ``i + 2``), with the same messages; ``[]`` if it is valid.  Numeric cells may
    be numbers or number text; NaN, None and infinities are reported."""
    if not isinstance(df, pd.DataFrame):
        return [f"{src}: expected a pandas DataFrame with columns {', '.join(columns)}; got {type(df).__name__}"]
    names = [str(c) for c in df.columns]
    n = len(df)
    numeric = [j for j in range(len(names)) if pd.api.types.is_numeric_dtype(df.dtypes.iloc[j])
               and not pd.api.types.is_bool_dtype(df.dtypes.iloc[j])]
    cols = [df.iloc[:, j].to_numpy(dtype=float, na_value=np.nan) if j in numeric else df.iloc[:, j].to_numpy(dtype=object)
            for j in range(len(names))]
    rows = list(zip(*cols)) if names else [()] * n
    return _table(src, names, rows, range(2, n + 2), columns, optional, set(text_columns), units, rules, hints)[0]


# ---------------------------------------------------------------- rules


def min_rows(n: int, what: str = "rows", why: str = "") -> Rule:
    """At least ``n`` data lines: ``"{file}: has 8 frames; expected at least 10"`` (``what``: the
    plural noun of a row; ``why`` is appended to the expectation)."""
    def rule(table: Table):
        if len(table) < n:
            noun = what[:-1] if len(table) == 1 and what.endswith("s") else what
            yield f"{table.src}: has {len(table)} {noun}; expected at least {n}{why}"
    return rule


def strictly_increasing(column: str, name: str = "time") -> Rule:
    """Each value of ``column`` greater than the one on the line before (at most
    :data:`MAX_REPORTS` lines reported, then a count); ``name`` says what the values are."""
    def rule(table: Table):
        st = table.steps(column)
        if st is None:
            return []
        steps, valid = st
        v, u, lines = table.data[column], table.unit(column), table.lines
        bad = np.flatnonzero(valid & ~(steps > 0))
        messages = [f"{table.src}: line {lines[k + 1]}, column '{column}': {name} {float(v[k + 1])!r}{u} is not "
                    f"greater than {float(v[k])!r}{u} at line {lines[k]}; expected strictly increasing {name}"
                    for k in bad]
        return capped(messages, f"{table.src}: column '{column}'", "non-increasing steps",
                      f"strictly increasing {name}")
    return rule


def _median_step(table: "Table", column: str):
    """``(steps, ok, median)`` of ``column``'s increasing steps (``ok`` marks them), or None if the
    column has none."""
    st = table.steps(column)
    if st is None:
        return None
    steps, valid = st
    ok = valid & (steps > 0)
    if not ok.any():
        return None
    return steps, ok, float(np.median(steps[ok]))


def uniform_step(column: str, rtol: float, atol: float = 0.0) -> Rule:
    """Uniform sampling: no increasing step of ``column`` deviates from the median of those steps
    by more than ``rtol * median + atol`` (the first such step is reported, with their count;
    non-increasing steps are :func:`strictly_increasing`'s)."""
    def rule(table: Table):
        st = _median_step(table, column)
        if st is None:
            return
        steps, ok, median = st
        off = np.flatnonzero(ok & (np.abs(steps - median) > rtol * median + atol))
        if off.size:
            k, u = off[0], table.unit(column)
            tol = f"{rtol:g} of it" + (f" + {atol:g}{u}" if atol else "")
            yield (f"{table.src}: line {table.lines[k + 1]}, column '{column}': step {steps[k]:.9g}{u} differs from "
                   f"the median step {median:.9g}{u} (by more than {tol}; {off.size} such step(s)); expected "
                   f"uniform steps")
    return rule


def min_rate(column: str, hz: float, why: str = "") -> Rule:
    """A sampling rate (1 / the median increasing step of ``column``) of at least ``hz``."""
    def rule(table: Table):
        st = _median_step(table, column)
        if st is None:
            return
        median = st[2]
        if 1.0 / median < hz:
            yield (f"{table.src}: column '{column}': sampling rate {1.0 / median:.4g} Hz (median step "
                   f"{median:.6g}{table.unit(column)}) is below the minimum; expected >= {hz:g} Hz{why}")
    return rule


def min_duration(column: str, length: float, why: str = "") -> Rule:
    """The finite values of ``column`` span at least ``length`` (in its unit)."""
    def rule(table: Table):
        v = table.data.get(column)
        v = v[np.isfinite(v)] if v is not None else v
        if v is None or v.size < 2:
            return
        span, u = float(v.max() - v.min()), table.unit(column)
        if span < length:
            yield f"{table.src}: column '{column}': {span:.4g}{u} of data; expected at least {length:g}{u}{why}"
    return rule


def max_abs(columns: Sequence[str] | str, limit: float, hint: str = "") -> Rule:
    """No ``|value| > limit`` in each of ``columns``: the unit check (``hint``: why such values are
    wrong, e.g. ``"they look like millimetres"``); one message per column, naming its largest value."""
    columns = (columns,) if isinstance(columns, str) else tuple(columns)

    def rule(table: Table):
        for col in columns:
            v = table.data.get(col)
            if v is None or not np.isfinite(v).any():
                continue
            a = np.where(np.isfinite(v), np.abs(v), 0.0)
            k = int(np.argmax(a))
            if a[k] > limit:
                yield (f"{table.src}: column '{col}': values up to {a[k]:.6g} (line {table.lines[k]})"
                       f"{'; ' + hint if hint else ''}; expected |value| <= {limit:.6g}{table.unit(col)}")
    return rule


def min_value(column: str, lo: float, strict: bool = False, why: str = "") -> Rule:
    """Every value of ``column`` ``>= lo`` (``> lo`` if ``strict``); each line below is reported
    (``why`` is appended to the expectation)."""
    def rule(table: Table):
        v = table.data.get(column)
        if v is None:
            return []
        bad = np.flatnonzero(np.isfinite(v) & ((v <= lo) if strict else (v < lo)))
        sign = ">" if strict else ">="
        expected = f"{sign} {lo:g}{table.unit(column)}{why}"

        def kind(x):
            return ("negative" if x < 0 else "zero") if lo == 0 else f"not {sign} {lo:g}"
        messages = [f"{table.src}: line {table.lines[k]}, column '{column}': {v[k]:g} is {kind(v[k])}; "
                    f"expected {expected}" for k in bad]
        return capped(messages, f"{table.src}: column '{column}'", f"values not {sign} {lo:g}", expected)
    return rule


def whole_numbers(*columns: str) -> Rule:
    """Every value of each of ``columns`` a whole number (``3`` or ``3.0``, not ``2.5``)."""
    def rule(table: Table):
        out = []
        for col in columns:
            v = table.data.get(col)
            if v is None:
                continue
            bad = np.flatnonzero(np.isfinite(v) & (v != np.round(v)))
            out += capped([f"{table.src}: line {table.lines[k]}, column '{col}': {float(v[k])!r} is not a whole "
                           f"number; expected whole numbers" for k in bad],
                          f"{table.src}: column '{col}'", "values that are not whole numbers", "whole numbers")
        return out
    return rule


def one_of(column: str, values: Sequence[str]) -> Rule:
    """Every cell of the text column ``column`` one of ``values``; each wrong value is reported
    once, on the first line that has it, with the count of its other lines."""
    allowed = " or ".join(f"'{v}'" for v in values) if len(values) <= 2 else \
        "one of " + ", ".join(f"'{v}'" for v in values)

    def rule(table: Table):
        v = table.data.get(column)
        if v is None:
            return []
        wrong: dict[str, list[int]] = {}
        for x, line in zip(v, table.lines):
            if x is not None and x not in values:
                wrong.setdefault(x, []).append(int(line))
        def also(n):
            return f" (here and on {n} more line{'s' if n > 1 else ''})" if n else ""
        messages = [f"{table.src}: line {ls[0]}, column '{column}': {x!r} is not allowed{also(len(ls) - 1)}; "
                    f"expected {allowed}" for x, ls in wrong.items()]
        return capped(messages, f"{table.src}: column '{column}'", "values that are not allowed", allowed)
    return rule
