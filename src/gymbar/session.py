"""Read, validate and write swing *sessions* (see ``session-format.md``, the contract).

A session is a directory::

    SESSION/
      model.json        base-model parameters
      trials/<name>.csv one swing per file, at least two files

Units and conventions
---------------------
* Everything is SI: metres, seconds, kilograms, newtons, radians.  Nothing is ever converted:
  a file in millimetres is *rejected* (with a hint), not rescaled.
* Frame: planar, the sagittal plane of the swing.  Origin at the centre of the **unloaded** bar,
  ``x`` horizontal in the plane of the swing, ``y`` vertically up; gravity is ``-g`` along ``y``.
* Trial CSV: comma-separated, header row then one row per frame, columns exactly
  :data:`TRIAL_COLUMNS` (any order in a file; :func:`read_trial` returns them in this order,
  as ``float64``, with a default ``RangeIndex``).  Time strictly increasing with a uniform step
  (tolerance: a step may deviate from the median step by ``1e-3 * median + 1e-9 s``), rate
  ``>= 60 Hz``, at least 10 frames, every cell a finite number.
* ``model.json``: exactly the keys of the contract (:data:`MODEL_SCHEMA`), all finite numbers;
  lengths, masses, inertias, stiffnesses, gravity and radius ``> 0``; ``hand.friction_coefficient``
  and ``shoulder.damping`` ``>= 0``; ``com`` in ``[0, length]``; the segment masses add up to
  ``subject.mass`` within 1 %.

Line numbers in messages are those of the file: 1-based, the header is line 1, so the first
frame is line 2.  For an in-memory DataFrame (:func:`write_session`) they are the lines the
row would occupy in the file to be written (row ``i`` -> line ``i + 2``).

Writing (:func:`write_session`): every float is written with Python's shortest round-trip
``repr``, so reading a written session gives back bit-identical ``float64`` values (``t`` at any
offset and positions, far better than the 1e-9 m required).  ``model.json`` is written with
indent 2, keys in the order of the contract.  The session is built in a temporary sibling
directory and renamed into place.

Reading never modifies anything: files are only opened read-only (``"rb"``).
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import difflib
import io as _stdio
import json
import math
import numbers
import os
import re
import shutil
import sys
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from gymbar.core.markers import MARKERS, TRIAL_COLUMNS

__all__ = [
    "TRIAL_COLUMNS",
    "MARKERS",
    "MODEL_SCHEMA",
    "MIN_RATE_HZ",
    "MIN_FRAMES",
    "MIN_TRIALS",
    "SessionError",
    "Session",
    "validate_model",
    "validate_trial",
    "read_trial",
    "read_model",
    "validate_session",
    "read_session",
    "write_session",
    "main_validate",
]

POSITION_COLUMNS = TRIAL_COLUMNS[1:]

MIN_RATE_HZ = 60.0
MIN_FRAMES = 10
MIN_TRIALS = 2
#: A step may deviate from the median step by ``STEP_RTOL * median + STEP_ATOL`` seconds.
STEP_RTOL = 1e-3
STEP_ATOL = 1e-9
#: Positions beyond this (m), or a median bar->ankle distance beyond it, look like millimetres.
MAX_POSITION_M = 20.0
#: Segment masses must add up to ``subject.mass`` within this relative tolerance.
MASS_SUM_RTOL = 0.01
#: At most this many cell problems of one kind are listed per column; the rest are counted.
MAX_CELL_REPORTS = 5

_MODEL_NAME = "model.json"
_TRIALS_NAME = "trials"

# Leaf = (constraint, unit).  constraint: "pos" (> 0), "nonneg" (>= 0), "com" (0 <= com <= length).
# Key order here is the order of the contract; model.json is written in this order.
_SEGMENT = {"length": ("pos", "m"), "mass": ("pos", "kg"), "com": ("com", "m"), "inertia": ("pos", "kg m^2")}
MODEL_SCHEMA: dict[str, Any] = {
    "gravity": ("pos", "m/s^2"),
    "subject": {"mass": ("pos", "kg"), "height": ("pos", "m")},
    "segments": {"arms": dict(_SEGMENT), "torso": dict(_SEGMENT), "legs": dict(_SEGMENT)},
    "bar": {"stiffness": ("pos", "N/m"), "mass": ("pos", "kg"), "radius": ("pos", "m")},
    "hand": {"friction_coefficient": ("nonneg", "")},
    "shoulder": {"stiffness": ("pos", "N/m"), "damping": ("nonneg", "N s/m")},
}


# --------------------------------------------------------------------------- errors, data


class DataError(ValueError):
    """A data file is not as expected.  ``.problems`` lists every problem found (one message each,
    naming the file, the column or key and what was expected); ``str()`` gives them one per line.
    The measurement chapters' readers raise subclasses of it."""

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


class SessionError(DataError):
    """A session (or part of it) violates the contract.  ``.problems`` lists every problem."""


@dataclass
class Session:
    """A validated session: ``model`` as in model.json, ``trials`` by file stem, sorted by name."""

    path: Path
    model: dict
    trials: dict[str, pd.DataFrame] = field(default_factory=dict)


# --------------------------------------------------------------------------- model


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _describe(v: Any) -> str:
    if isinstance(v, str):
        return f"string {v!r}"
    if v is None:
        return "null"
    if isinstance(v, (bool, np.bool_)):
        return f"boolean {str(bool(v)).lower()}"
    if isinstance(v, dict):
        return "an object"
    if isinstance(v, (list, tuple)):
        return "a list"
    return f"{type(v).__name__} {v!r}"


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def validate_model(model: dict, source: str) -> list[str]:
    """Every problem of a model.json dict (``source`` names the file in the messages)."""
    src = str(source)
    problems: list[str] = []
    if not isinstance(model, dict):
        return [f"{src}: the top level must be a JSON object with keys {', '.join(MODEL_SCHEMA)}; got {_describe(model)}"]

    numbers_ok: dict[str, float] = {}

    def walk(obj: dict, schema: dict, prefix: str) -> None:
        where = f"at '{prefix[:-1]}'" if prefix else "at the top level"
        for key, sub in schema.items():
            dotted = prefix + key
            if key not in obj:
                if isinstance(sub, dict):
                    problems.append(f"{src}: missing key '{dotted}'; expected an object with keys {', '.join(sub)}")
                else:
                    problems.append(f"{src}: missing key '{dotted}'; expected a number{_unit(sub[1])}")
                continue
            value = obj[key]
            if isinstance(sub, dict):
                if isinstance(value, dict):
                    walk(value, sub, dotted + ".")
                else:
                    problems.append(
                        f"{src}: key '{dotted}' must be an object with keys {', '.join(sub)}; got {_describe(value)}"
                    )
                continue
            constraint, unit = sub
            if not _is_number(value):
                problems.append(f"{src}: key '{dotted}' must be a number{_unit(unit)}; got {_describe(value)}")
                continue
            x = float(value)
            if not math.isfinite(x):
                problems.append(f"{src}: key '{dotted}' must be a finite number{_unit(unit)}; got {x!r}")
                continue
            if constraint == "pos" and not x > 0:
                kind = "zero" if x == 0 else "negative"
                problems.append(f"{src}: key '{dotted}' must be > 0{_unit(unit)}; got {value!r} ({kind})")
                continue
            if constraint == "com" and x < 0:
                problems.append(
                    f"{src}: key '{dotted}' must be >= 0 and <= the segment length{_unit(unit)}; got {value!r} (negative)"
                )
                continue
            if constraint == "nonneg" and x < 0:
                problems.append(f"{src}: key '{dotted}' must be >= 0{_unit(unit)}; got {value!r} (negative)")
                continue
            numbers_ok[dotted] = x
        for key in obj:
            if key not in schema:
                problems.append(
                    f"{src}: unknown key '{prefix}{key}' is not part of the contract; "
                    f"expected only {', '.join(schema)} {where}"
                )

    walk(model, MODEL_SCHEMA, "")

    # com within [0, length] (only when both are valid numbers)
    for seg in MODEL_SCHEMA["segments"]:
        ck, lk = f"segments.{seg}.com", f"segments.{seg}.length"
        if ck in numbers_ok and lk in numbers_ok:
            com, length = numbers_ok[ck], numbers_ok[lk]
            if not 0.0 <= com <= length:
                problems.append(
                    f"{src}: key '{ck}' = {com!r} m lies outside [0, {lk} = {length!r}] m; "
                    f"expected 0 <= com <= length (distance of the mass centre from the proximal end)"
                )

    # segment masses add up to subject.mass
    mass_keys = [f"segments.{seg}.mass" for seg in MODEL_SCHEMA["segments"]]
    if "subject.mass" in numbers_ok and all(k in numbers_ok for k in mass_keys):
        total = sum(numbers_ok[k] for k in mass_keys)
        subject = numbers_ok["subject.mass"]
        if abs(total - subject) > MASS_SUM_RTOL * subject:
            rel = abs(total - subject) / subject * 100.0
            problems.append(
                f"{src}: the segment masses ({' + '.join(mass_keys)}) add up to {total:.6g} kg but "
                f"'subject.mass' is {subject:.6g} kg (differ by {rel:.3g} %); expected equal within "
                f"{MASS_SUM_RTOL * 100:g} %"
            )
    return problems


def _load_model_file(path: Path) -> tuple[list[str], dict | None]:
    src = str(path)
    if not path.exists():
        return [f"{src}: missing; expected the base-model parameters file {_MODEL_NAME}"], None
    if path.is_dir():
        return [f"{src}: is a directory; expected a JSON file"], None
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        return [f"{src}: cannot read file ({exc.strerror or exc}); expected a readable JSON file"], None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        return [f"{src}: unreadable, not UTF-8 text (byte {exc.start}); expected a JSON file"], None
    if not text.strip():
        return [f"{src}: is empty; expected a JSON object with keys {', '.join(MODEL_SCHEMA)}"], None

    duplicates: list[str] = []

    def pairs(items: list[tuple[str, Any]]) -> dict:
        out: dict = {}
        for k, v in items:
            if k in out:
                duplicates.append(k)
            out[k] = v
        return out

    try:
        model = json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as exc:
        return [f"{src}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno}); expected a JSON object"], None
    problems = [f"{src}: key '{k}' appears more than once; expected each key once" for k in dict.fromkeys(duplicates)]
    problems += validate_model(model, src)
    return problems, (model if isinstance(model, dict) else None)


def read_model(path: str | os.PathLike) -> dict:
    """Read and validate one model.json; raises :class:`SessionError` listing every problem."""
    problems, model = _load_model_file(Path(path))
    if problems:
        raise SessionError(problems)
    assert model is not None
    return model


# --------------------------------------------------------------------------- trials

_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_GAP_TOKENS = {"", "nan", "-nan", "+nan", "na", "n/a", "null", "none"}
_INF_TOKENS = {"inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


def _check_columns(src: str, names: Sequence[str]) -> list[str]:
    problems: list[str] = []
    expected = ", ".join(TRIAL_COLUMNS)
    seen: set[str] = set()
    for name in names:
        if name in seen and name in TRIAL_COLUMNS:
            problems.append(f"{src}: duplicate column '{name}'; expected each column once")
        seen.add(name)
    present = set(names)
    unknown = [n for n in dict.fromkeys(names) if n not in TRIAL_COLUMNS]
    missing = [c for c in TRIAL_COLUMNS if c not in present]
    if names and all(_NUMBER_RE.fullmatch(n) for n in names):
        problems.append(f"{src}: line 1 looks like data, not a header; expected the header row {','.join(TRIAL_COLUMNS)}")
        return problems
    if len(names) == 1 and any(d in names[0] for d in ";\t|"):
        problems.append(f"{src}: line 1: the header has a single column {names[0]!r}; expected comma-separated columns {expected}")
        return problems
    explained: set[str] = set()
    lowered = {n.lower().strip(): n for n in unknown}
    for col in missing:
        hint = ""
        candidates = [n for n in lowered if lowered[n] not in explained]
        match = difflib.get_close_matches(col, candidates, n=1, cutoff=0.6)
        if match:
            original = lowered[match[0]]
            explained.add(original)
            hint = f" (found unknown column {original!r}: did you mean '{col}'?)"
        problems.append(f"{src}: missing column '{col}'{hint}; expected columns {expected}")
    for name in unknown:
        if name in explained:
            continue
        problems.append(f"{src}: unknown column {name!r} is not part of the contract; expected only {expected}")
    return problems


class _CellReport:
    """Collects cell problems of one column, listing at most MAX_CELL_REPORTS per kind."""

    def __init__(self, src: str, col: str, problems: list[str]):
        self.src, self.col, self.problems = src, col, problems
        self.counts: dict[str, int] = {}

    def add(self, kind: str, line: int, text: str) -> None:
        n = self.counts.get(kind, 0) + 1
        self.counts[kind] = n
        if n <= MAX_CELL_REPORTS:
            self.problems.append(f"{self.src}: line {line}, column '{self.col}': {text}")

    def close(self) -> None:
        labels = {"nonnum": "non-numeric", "gap": "empty/NaN (gap)", "inf": "infinite"}
        for kind, n in self.counts.items():
            if n > MAX_CELL_REPORTS:
                self.problems.append(
                    f"{self.src}: column '{self.col}': ... and {n - MAX_CELL_REPORTS} more {labels[kind]} cells "
                    f"({n} in all); expected a finite number in every cell"
                )


def _parse_cells(src: str, col: str, cells: Sequence[Any], lines: Sequence[int], problems: list[str]) -> np.ndarray:
    """Parse one column of text or objects into float64 (NaN where a cell is bad), reporting problems."""
    out = np.full(len(cells), np.nan)
    report = _CellReport(src, col, problems)
    for i, cell in enumerate(cells):
        line = lines[i]
        if cell is None:
            report.add("gap", line, "empty cell (gap); expected a finite number")
            continue
        if isinstance(cell, str):
            text = cell.strip()
            if _NUMBER_RE.fullmatch(text):
                out[i] = float(text)
                continue
            low = text.lower()
            if low in _GAP_TOKENS:
                what = "empty cell" if not text else f"NaN value {text!r}"
                report.add("gap", line, f"{what} (gap); expected a finite number")
            elif low in _INF_TOKENS:
                report.add("inf", line, f"infinite value {text!r}; expected a finite number")
            else:
                shown = text if len(text) <= 40 else text[:37] + "..."
                report.add("nonnum", line, f"non-numeric value {shown!r}; expected a number")
            continue
        if _is_number(cell):
            x = float(cell)
            if math.isnan(x):
                report.add("gap", line, "NaN value (gap); expected a finite number")
            elif math.isinf(x):
                report.add("inf", line, f"infinite value {x!r}; expected a finite number")
            else:
                out[i] = x
            continue
        if cell is pd.NA or cell is pd.NaT:
            report.add("gap", line, "missing value (gap); expected a finite number")
            continue
        report.add("nonnum", line, f"non-numeric value {_describe(cell)}; expected a number")
    report.close()
    return out


def _check_values(src: str, data: Mapping[str, np.ndarray], lines: np.ndarray, n: int) -> list[str]:
    """Frame count, time base and unit plausibility of parsed columns (NaN = already-reported bad cell)."""
    problems: list[str] = []
    if n < MIN_FRAMES:
        problems.append(f"{src}: has {n} frames; expected at least {MIN_FRAMES}")

    t = data.get("t")
    if t is not None and n >= 2:
        prev, cur = t[:-1], t[1:]
        both = np.isfinite(prev) & np.isfinite(cur)
        steps = cur - prev
        bad = np.flatnonzero(both & ~(steps > 0))
        for k in bad[:MAX_CELL_REPORTS]:
            problems.append(
                f"{src}: line {lines[k + 1]}, column 't': time {float(cur[k])!r} s is not greater than "
                f"{float(prev[k])!r} s at line {lines[k]}; expected strictly increasing time"
            )
        if len(bad) > MAX_CELL_REPORTS:
            problems.append(
                f"{src}: column 't': ... and {len(bad) - MAX_CELL_REPORTS} more non-increasing steps; "
                f"expected strictly increasing time"
            )
        good = steps[both]
        if good.size:
            median = float(np.median(good))
            if median > 0:
                if len(bad) == 0:
                    tol = STEP_RTOL * median + STEP_ATOL
                    off = np.flatnonzero(both & (np.abs(steps - median) > tol))
                    if off.size:
                        k = off[0]
                        problems.append(
                            f"{src}: line {lines[k + 1]}, column 't': time step {steps[k]:.9g} s differs from the "
                            f"median step {median:.9g} s (by more than {STEP_RTOL:g} of it + {STEP_ATOL:g} s; "
                            f"{off.size} such step(s)); expected uniform sampling"
                        )
                rate = 1.0 / median
                if rate < MIN_RATE_HZ:
                    problems.append(
                        f"{src}: column 't': sampling rate {rate:.4g} Hz (median step {median:.6g} s) is below "
                        f"the minimum; expected >= {MIN_RATE_HZ:g} Hz"
                    )

    # positions that look like millimetres
    worst_col, worst_val, worst_line = None, 0.0, 0
    for col in POSITION_COLUMNS:
        v = data.get(col)
        if v is None or not np.isfinite(v).any():
            continue
        a = np.abs(np.where(np.isfinite(v), v, 0.0))
        k = int(np.argmax(a))
        if a[k] > worst_val:
            worst_col, worst_val, worst_line = col, float(a[k]), int(lines[k])
    reasons = []
    if worst_col is not None and worst_val > MAX_POSITION_M:
        reasons.append(f"|{worst_col}| = {worst_val:.6g} at line {worst_line}")
    if all(c in data for c in ("bar_x", "bar_y", "ankle_x", "ankle_y")):
        d = np.hypot(data["ankle_x"] - data["bar_x"], data["ankle_y"] - data["bar_y"])
        d = d[np.isfinite(d)]
        if d.size and float(np.median(d)) > MAX_POSITION_M:
            reasons.append(f"median bar->ankle distance {float(np.median(d)):.6g}")
    if reasons:
        problems.append(
            f"{src}: columns {', '.join(POSITION_COLUMNS)}: values look ~1000x too large ({'; '.join(reasons)}); "
            f"positions must be metres (expected |position| <= {MAX_POSITION_M:g} m)"
        )
    return problems


def _load_trial_file(path: Path) -> tuple[list[str], pd.DataFrame | None]:
    src = str(path)
    if not path.exists():
        return [f"{src}: missing; expected a trial CSV file"], None
    if path.is_dir():
        return [f"{src}: unreadable: is a directory, not a file; expected a trial CSV file"], None
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        return [f"{src}: unreadable ({exc.strerror or exc}); expected a readable trial CSV file"], None
    if not raw.strip():
        return [f"{src}: is empty; expected a header row ({','.join(TRIAL_COLUMNS)}) and at least {MIN_FRAMES} frames"], None
    if b"\x00" in raw:
        return [f"{src}: unreadable: contains NUL bytes (binary data?); expected a UTF-8 text CSV file"], None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        return [f"{src}: unreadable: not UTF-8 text (invalid byte at offset {exc.start}); expected a text CSV file"], None

    problems: list[str] = []
    try:
        reader = csv.reader(_stdio.StringIO(text, newline=""), strict=True)
        records: list[tuple[int, list[str]]] = []
        for row in reader:
            if not row or all(not c.strip() for c in row):
                continue  # blank line
            records.append((reader.line_num, row))
    except csv.Error as exc:
        return [f"{src}: unreadable CSV ({exc}) near line {reader.line_num}; expected comma-separated values"], None
    if not records:
        return [f"{src}: is empty; expected a header row ({','.join(TRIAL_COLUMNS)}) and at least {MIN_FRAMES} frames"], None

    header_line, header = records[0]
    names = [h.strip() for h in header]
    problems += _check_columns(src, names)

    index = {}
    for j, name in enumerate(names):
        if name in TRIAL_COLUMNS and name not in index:
            index[name] = j
    body = records[1:]
    ncols = len(names)
    bad_width = 0
    lines: list[int] = []
    cells: dict[str, list[Any]] = {c: [] for c in index}
    for line, row in body:
        lines.append(line)
        if len(row) != ncols:
            bad_width += 1
            if bad_width <= MAX_CELL_REPORTS:
                problems.append(
                    f"{src}: line {line}: {len(row)} fields but the header has {ncols}; expected one value per column "
                    f"(comma as separator, '.' as decimal point)"
                )
            for c in index:
                cells[c].append(_SKIP)
            continue
        for c, j in index.items():
            cells[c].append(row[j])
    if bad_width > MAX_CELL_REPORTS:
        problems.append(f"{src}: ... and {bad_width - MAX_CELL_REPORTS} more lines with a wrong number of fields")

    line_arr = np.asarray(lines, dtype=int)
    data: dict[str, np.ndarray] = {}
    for c in TRIAL_COLUMNS:
        if c not in cells:
            continue
        col = cells[c]
        keep = [i for i, v in enumerate(col) if v is not _SKIP]
        parsed = np.full(len(col), np.nan)
        if keep:
            parsed[keep] = _parse_cells(src, c, [col[i] for i in keep], [lines[i] for i in keep], problems)
        data[c] = parsed
    problems += _check_values(src, data, line_arr, len(body))
    if problems:
        return problems, None
    return [], pd.DataFrame({c: data[c] for c in TRIAL_COLUMNS})


_SKIP = object()


def _check_frame(src: str, df: Any) -> list[str]:
    """Every problem of an in-memory trial DataFrame (lines as in the file it would be written to)."""
    if not isinstance(df, pd.DataFrame):
        return [f"{src}: expected a pandas DataFrame with columns {', '.join(TRIAL_COLUMNS)}; got {type(df).__name__}"]
    names = [str(c) for c in df.columns]
    problems = _check_columns(src, names)
    n = len(df)
    lines = np.arange(2, n + 2)
    data: dict[str, np.ndarray] = {}
    for c in TRIAL_COLUMNS:
        if c not in names:
            continue
        col = df.loc[:, [c]].iloc[:, 0] if names.count(c) > 1 else df[c]
        if pd.api.types.is_float_dtype(col.dtype) or pd.api.types.is_integer_dtype(col.dtype):
            values = col.to_numpy(dtype=float, na_value=np.nan)
            report = _CellReport(src, c, problems)
            for i in np.flatnonzero(~np.isfinite(values)):
                if np.isnan(values[i]):
                    report.add("gap", int(lines[i]), "NaN value (gap); expected a finite number")
                else:
                    report.add("inf", int(lines[i]), f"infinite value {float(values[i])!r}; expected a finite number")
            report.close()
            values = np.where(np.isfinite(values), values, np.nan)
        else:
            values = _parse_cells(src, c, list(col.astype(object)), list(lines), problems)
        data[c] = values
    problems += _check_values(src, data, lines, n)
    return problems


def _frame_for_writing(df: pd.DataFrame) -> np.ndarray:
    return np.column_stack([pd.to_numeric(df[c]).to_numpy(dtype=float) for c in TRIAL_COLUMNS]) if len(df) else np.empty((0, len(TRIAL_COLUMNS)))


def validate_trial(path: str | os.PathLike) -> list[str]:
    """Every problem of one trial CSV file (empty list if it is valid)."""
    return _load_trial_file(Path(path))[0]


def read_trial(path: str | os.PathLike) -> pd.DataFrame:
    """Read one trial CSV: float64 columns :data:`TRIAL_COLUMNS`; raises :class:`SessionError`."""
    problems, df = _load_trial_file(Path(path))
    if problems:
        raise SessionError(problems)
    assert df is not None
    return df


# --------------------------------------------------------------------------- sessions


def _trial_files(trials_dir: Path) -> tuple[list[Path], list[str]]:
    entries = sorted(trials_dir.iterdir(), key=lambda p: p.name)
    csvs = [p for p in entries if p.suffix == ".csv" and not p.name.startswith(".")]
    others = [p.name for p in entries if p not in csvs and not p.name.startswith(".")]
    return csvs, others


def _load_session(path: Path) -> tuple[list[str], dict | None, dict[str, pd.DataFrame]]:
    src = str(path)
    if not path.exists():
        return [f"{src}: session directory does not exist; expected a directory with {_MODEL_NAME} and {_TRIALS_NAME}/"], None, {}
    if not path.is_dir():
        return [f"{src}: is not a directory; expected a session directory with {_MODEL_NAME} and {_TRIALS_NAME}/"], None, {}
    problems, model = _load_model_file(path / _MODEL_NAME)
    trials: dict[str, pd.DataFrame] = {}
    tdir = path / _TRIALS_NAME
    if not tdir.exists():
        problems.append(f"{tdir}: missing; expected a directory of trial CSV files ({_TRIALS_NAME}/<name>.csv)")
        return problems, model, trials
    if not tdir.is_dir():
        problems.append(f"{tdir}: is not a directory; expected a directory of trial CSV files")
        return problems, model, trials
    try:
        files, others = _trial_files(tdir)
    except OSError as exc:
        problems.append(f"{tdir}: cannot list directory ({exc.strerror or exc}); expected a readable directory")
        return problems, model, trials
    if len(files) < MIN_TRIALS:
        extra = f" (ignored other entries: {', '.join(others)})" if others else ""
        problems.append(
            f"{tdir}: found {len(files)} trial CSV file(s){extra}; expected at least {MIN_TRIALS} files named <name>.csv"
        )
    for f in files:
        p, df = _load_trial_file(f)
        problems += p
        if df is not None:
            trials[f.stem] = df
    return problems, model, trials


def validate_session(path: str | os.PathLike) -> list[str]:
    """Every problem of a session directory at once (empty list if it is valid)."""
    return _load_session(Path(path))[0]


def read_session(path: str | os.PathLike) -> Session:
    """Read a session; raises :class:`SessionError` listing every problem.  Never modifies the input."""
    p = Path(path)
    problems, model, trials = _load_session(p)
    if problems:
        raise SessionError(problems)
    assert model is not None
    return Session(path=p, model=model, trials=dict(sorted(trials.items())))


# --------------------------------------------------------------------------- writing


def _ordered_model(model: dict, schema: dict) -> dict:
    out: dict = {}
    for key, sub in schema.items():
        v = model[key]
        if isinstance(sub, dict):
            out[key] = _ordered_model(v, sub)
        elif isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
            out[key] = int(v)
        else:
            out[key] = float(v)
    return out


def _trial_name_problem(dest: Path, name: Any) -> str | None:
    if not isinstance(name, str) or not name or name.startswith(".") or name.strip() != name or \
            any(ch in name for ch in '/\\\x00') or name in (".", ".."):
        return (
            f"{dest / _TRIALS_NAME}: invalid trial name {name!r}; expected a non-empty file stem without "
            f"path separators, leading dot or surrounding spaces"
        )
    return None


def _write_csv(path: Path, values: np.ndarray) -> None:
    with open(path, "x", encoding="utf-8", newline="") as fh:
        fh.write(",".join(TRIAL_COLUMNS) + "\n")
        # repr(float) is the shortest string that round-trips exactly to the same float64.
        fh.writelines(",".join(map(repr, row)) + "\n" for row in values.tolist())
        fh.flush()
        os.fsync(fh.fileno())


def _write_json(path: Path, obj: dict) -> None:
    with open(path, "x", encoding="utf-8", newline="\n") as fh:
        fh.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux ``renameat2(RENAME_EXCHANGE)``); False if unavailable."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    return fn(AT_FDCWD, os.fsencode(str(a)), AT_FDCWD, os.fsencode(str(b)), RENAME_EXCHANGE) == 0


def _sibling(dest: Path, tag: str) -> Path:
    return dest.parent / f".{dest.name}.{tag}-{uuid.uuid4().hex[:12]}"


def write_session(
    path: str | os.PathLike,
    model: dict,
    trials: Mapping[str, pd.DataFrame],
    *,
    overwrite: bool = False,
) -> Path:
    """Validate, then atomically write a session directory; returns its path.

    Raises :class:`SessionError` (before touching the file system) if the model or any trial is
    invalid, and :class:`FileExistsError` if ``path`` is a file, or a non-empty directory and
    ``overwrite`` is false.  With ``overwrite=True`` an existing session directory (one that
    contains model.json or trials/) is replaced: atomically by ``renameat2(RENAME_EXCHANGE)`` on
    Linux, otherwise by two renames (old -> hidden sibling, new -> path).  A non-empty directory
    that does not look like a session is never replaced.
    """
    dest = Path(path)
    problems: list[str] = list(validate_model(model, str(dest / _MODEL_NAME)))
    if not isinstance(trials, Mapping):
        problems.append(f"{dest / _TRIALS_NAME}: trials must be a dict of name -> DataFrame; got {type(trials).__name__}")
        trials = {}
    if len(trials) < MIN_TRIALS:
        problems.append(f"{dest / _TRIALS_NAME}: {len(trials)} trial(s) given; expected at least {MIN_TRIALS}")
    names_ok: list[str] = []
    for name in trials:
        bad = _trial_name_problem(dest, name)
        if bad:
            problems.append(bad)
        else:
            names_ok.append(name)
    for name in sorted(names_ok):
        problems += _check_frame(str(dest / _TRIALS_NAME / f"{name}.csv"), trials[name])
    if problems:
        raise SessionError(problems)

    if dest.exists() or dest.is_symlink():
        if not dest.is_dir() or dest.is_symlink():
            raise FileExistsError(f"{dest}: exists and is not a directory; refusing to replace it")
        nonempty = any(dest.iterdir())
        if nonempty and not overwrite:
            raise FileExistsError(f"{dest}: directory exists and is not empty; pass overwrite=True to replace it")
        if nonempty and not ((dest / _MODEL_NAME).exists() or (dest / _TRIALS_NAME).exists()):
            raise FileExistsError(
                f"{dest}: directory is not empty and does not look like a session (no {_MODEL_NAME} or "
                f"{_TRIALS_NAME}/); refusing to replace it"
            )

    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(dest, "tmp")
    os.mkdir(tmp)
    try:
        _write_json(tmp / _MODEL_NAME, _ordered_model(model, MODEL_SCHEMA))
        tdir = tmp / _TRIALS_NAME
        os.mkdir(tdir)
        for name in sorted(names_ok):
            _write_csv(tdir / f"{name}.csv", _frame_for_writing(trials[name]))
        _fsync_dir(tdir)
        _fsync_dir(tmp)

        if dest.is_dir() and any(dest.iterdir()):
            if _exchange(tmp, dest):
                shutil.rmtree(tmp, ignore_errors=True)  # tmp now holds the old session
            else:
                backup = _sibling(dest, "old")
                os.rename(dest, backup)
                try:
                    os.rename(tmp, dest)
                except BaseException:
                    os.rename(backup, dest)
                    raise
                shutil.rmtree(backup, ignore_errors=True)
        else:
            try:
                os.replace(tmp, dest)  # also replaces an empty directory (POSIX)
            except OSError as exc:
                if dest.exists() and dest.is_dir() and any(dest.iterdir()):
                    raise FileExistsError(f"{dest}: directory appeared while writing; not replaced") from exc
                raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _fsync_dir(dest.parent)
    return dest


# --------------------------------------------------------------------------- CLI


def _rate(df: pd.DataFrame) -> float:
    return 1.0 / float(np.median(np.diff(df["t"].to_numpy())))


def main_validate(argv: list[str]) -> int:
    """``python -m gymbar validate SESSION`` (``argv`` excludes the sub-command).

    Prints ``SESSION: OK (N trials, F frames, rate R Hz)`` and returns 0, or every problem (one per
    line) then a count and returns 1; usage errors return 2.
    """
    parser = argparse.ArgumentParser(
        prog="python -m gymbar validate",
        description="Check a swing session directory against the session format contract.",
    )
    parser.add_argument("session", help="session directory (model.json + trials/*.csv)")
    try:
        args = parser.parse_args(list(argv))
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else 2
    path = Path(args.session)
    problems, model, trials = _load_session(path)
    if problems:
        for p in problems:
            print(p)
        print(f"{path}: {len(problems)} problem{'s' if len(problems) != 1 else ''} found")
        return 1
    frames = sum(len(df) for df in trials.values())
    rates = sorted(_rate(df) for df in trials.values())
    lo, hi = rates[0], rates[-1]
    rate = f"{lo:.6g}" if f"{lo:.6g}" == f"{hi:.6g}" else f"{lo:.6g}-{hi:.6g}"
    print(f"{path}: OK ({len(trials)} trials, {frames} frames, rate {rate} Hz)")
    return 0
