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
import ctypes
import json
import math
import numbers
import os
import shutil
import sys
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from gymbar.core.markers import MARKERS, TRIAL_COLUMNS
from gymbar.files import (MAX_REPORTS, DataError, Table, check_frame, min_rate, min_rows, read_json, read_table,
                          read_text, strictly_increasing, uniform_step)

__all__ = [
    "TRIAL_COLUMNS",
    "MARKERS",
    "MODEL_SCHEMA",
    "MIN_RATE_HZ",
    "MIN_FRAMES",
    "MIN_TRIALS",
    "DataError",
    "SessionError",
    "Session",
    "read_json",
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
MAX_CELL_REPORTS = MAX_REPORTS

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

# DataError and read_json live in gymbar.files (one error policy for every reader); imported above,
# so `from gymbar.session import DataError` keeps working.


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


#: the values a contract-version-2 ``uncertainty`` block may qualify (any subset): key -> unit
UNCERTAIN = {
    "segments": {seg: {"mass": "kg", "com": "m", "inertia": "kg m^2"} for seg in ("arms", "torso", "legs")},
    "bar": {"stiffness": "N/m", "mass": "kg"},
    "hand": {"friction_coefficient": ""},
    "shoulder": {"stiffness": "N/m", "damping": "N s/m"},
}


def validate_uncertainty(unc, source: str) -> list[str]:
    """Every problem of a version-2 ``uncertainty`` block: the same nesting and units as the values
    it qualifies (any subset of :data:`UNCERTAIN`), each a standard error > 0."""
    src = str(source)
    problems: list[str] = []

    def walk(obj, schema, prefix):
        if not isinstance(obj, dict):
            problems.append(f"{src}: key '{prefix[:-1]}' must be an object (keys {', '.join(schema)}); got {_describe(obj)}")
            return
        for key, value in obj.items():
            dotted = prefix + key
            if key not in schema:
                problems.append(f"{src}: unknown key '{dotted}'; an uncertainty block qualifies only "
                                f"{', '.join(prefix + k for k in schema)}")
                continue
            sub = schema[key]
            if isinstance(sub, dict):
                walk(value, sub, dotted + ".")
            elif not _is_number(value) or not math.isfinite(float(value)) or not float(value) > 0:
                problems.append(f"{src}: key '{dotted}' must be a standard error > 0{_unit(sub)}; got {_describe(value)}")

    walk(unc, UNCERTAIN, "uncertainty.")
    return problems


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

    unc = model.get("uncertainty", None) if isinstance(model, dict) else None
    walk({k: v for k, v in model.items() if k != "uncertainty"}, MODEL_SCHEMA, "")
    if "uncertainty" in model:
        problems += validate_uncertainty(unc, src)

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
    try:
        text = read_text(path, f"the base-model parameters file {_MODEL_NAME}, a JSON object with keys "
                               f"{', '.join(MODEL_SCHEMA)}", SessionError)
    except SessionError as err:
        return err.problems, None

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

#: every position column is in metres, time in seconds (quoted in the messages; nothing is converted)
_UNITS = {"t": "s", **{c: "m" for c in POSITION_COLUMNS}}


def _positions_in_metres(table: Table) -> list[str]:
    """The millimetre check: a position beyond :data:`MAX_POSITION_M`, or a median bar->ankle
    distance beyond it, means the file is not in metres (one message for all the columns)."""
    data, reasons = table.data, []
    worst = [(float(np.nanmax(np.abs(data[c]))), c, int(np.nanargmax(np.abs(data[c]))))
             for c in POSITION_COLUMNS if c in data and np.isfinite(data[c]).any()]
    if worst:
        value, col, k = max(worst, key=lambda w: w[0])
        if value > MAX_POSITION_M:
            reasons.append(f"|{col}| = {value:.6g} at line {table.lines[k]}")
    if all(c in data for c in ("bar_x", "bar_y", "ankle_x", "ankle_y")):
        d = np.hypot(data["ankle_x"] - data["bar_x"], data["ankle_y"] - data["bar_y"])
        d = d[np.isfinite(d)]
        if d.size and float(np.median(d)) > MAX_POSITION_M:
            reasons.append(f"median bar->ankle distance {float(np.median(d)):.6g}")
    if not reasons:
        return []
    return [f"{table.src}: columns {', '.join(POSITION_COLUMNS)}: values look ~1000x too large "
            f"({'; '.join(reasons)}); positions must be metres (expected |position| <= {MAX_POSITION_M:g} m)"]


#: the trial CSV of the contract, for :func:`gymbar.files.read_table` and :func:`gymbar.files.check_frame`
_TRIAL = dict(columns=TRIAL_COLUMNS, units=_UNITS,
              rules=(min_rows(MIN_FRAMES, "frames"), strictly_increasing("t"), uniform_step("t", STEP_RTOL, STEP_ATOL),
                     min_rate("t", MIN_RATE_HZ), _positions_in_metres))


def _check_frame(src: str, df: Any) -> list[str]:
    """Every problem of an in-memory trial DataFrame (lines as in the file it would be written to)."""
    return check_frame(df, src=src, **_TRIAL)


def _frame_for_writing(df: pd.DataFrame) -> np.ndarray:
    return np.column_stack([pd.to_numeric(df[c]).to_numpy(dtype=float) for c in TRIAL_COLUMNS]) if len(df) else np.empty((0, len(TRIAL_COLUMNS)))


def validate_trial(path: str | os.PathLike) -> list[str]:
    """Every problem of one trial CSV file (empty list if it is valid)."""
    try:
        read_trial(path)
    except SessionError as err:
        return err.problems
    return []


def read_trial(path: str | os.PathLike) -> pd.DataFrame:
    """Read one trial CSV: float64 columns :data:`TRIAL_COLUMNS`; raises :class:`SessionError`."""
    return read_table(path, what="a trial CSV file", error=SessionError, **_TRIAL)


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
        try:
            trials[f.stem] = read_trial(f)
        except SessionError as err:
            problems += err.problems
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


def _ordered_uncertainty(unc: dict, schema: dict) -> dict:
    out: dict = {}
    for key, sub in schema.items():
        if key in unc:
            out[key] = _ordered_uncertainty(unc[key], sub) if isinstance(sub, dict) else float(unc[key])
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
        ordered = _ordered_model(model, MODEL_SCHEMA)
        if "uncertainty" in model:
            ordered["uncertainty"] = _ordered_uncertainty(model["uncertainty"], UNCERTAIN)
        _write_json(tmp / _MODEL_NAME, ordered)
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
