#!/usr/bin/env python3
"""Execute the book's notebooks headless with papermill, reproducibly.

    python tools/run_notebooks.py                      # every notebook in book/_toc.yml, in place
    python tools/run_notebooks.py book/01_model.ipynb  # just one, in place
    python tools/run_notebooks.py book/01_model.ipynb -p session ../data/mine -o _run
    python tools/run_notebooks.py --list               # the toc's notebooks, one a line

Each notebook runs with the ``python3`` kernel of the interpreter running this script, with the
notebook's own directory as working directory (so relative paths in a notebook, and in ``-p``
values, are relative to ``book/``).  ``-p NAME VALUE`` overrides a variable of the cell tagged
``parameters`` (papermill's rules: ``True``/``False``/``None``/ints/floats are converted, anything
else stays a string).

Afterwards the metadata that papermill and nbclient add and that change on every run (timestamps,
durations, environment) is removed, so that a notebook with deterministic outputs is byte-identical
after a re-run and diffs stay readable.

Exit status is non-zero if any notebook fails; each failure is reported with the notebook's name.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BOOK = REPO / "book"
TOC = BOOK / "_toc.yml"
KERNEL = "python3"
ERROR_MARKER_TAG = "papermill-error-cell-tag"

# Keys of the notebook-level ``metadata.papermill`` that differ from run to run or machine to machine.
VOLATILE_NB_KEYS = (
    "start_time",
    "end_time",
    "duration",
    "exception",
    "environment_variables",
    "input_path",
    "output_path",
)


def toc_files(toc: Path = TOC) -> list[str]:
    """Every ``file:`` entry of a jb-book toc (root, parts, chapters, nested sections), in order."""
    import yaml

    data = yaml.safe_load(toc.read_text(encoding="utf-8")) or {}
    out: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            if "file" in node:
                out.append(str(node["file"]))
            for key in ("parts", "chapters", "sections"):
                for child in node.get(key, []) or []:
                    walk(child)
        elif isinstance(node, list):
            for child in node:
                walk(child)

    if "root" in data:
        out.append(str(data["root"]))
    walk(data)
    return out


def toc_notebooks(toc: Path = TOC) -> list[Path]:
    """The ``.ipynb`` files of the toc (entries may be written with or without the extension)."""
    notebooks = []
    for entry in toc_files(toc):
        path = toc.parent / entry
        if path.suffix != ".ipynb":
            path = path.with_name(path.name + ".ipynb") if path.suffix == "" else path
        if path.suffix == ".ipynb" and path.is_file():
            notebooks.append(path)
    return notebooks


def strip_volatile_metadata(path: Path) -> None:
    """Remove what papermill/nbclient wrote into ``path`` that changes from run to run (in place)."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    # papermill's red "An Exception was encountered" marker cells: the traceback stays in the failing
    # cell's output and is printed on the console, so the markers would only pollute the source.
    nb.cells = [c for c in nb.cells if ERROR_MARKER_TAG not in c.metadata.get("tags", [])]
    for cell in nb.cells:
        cell.metadata.pop("papermill", None)
        cell.metadata.pop("execution", None)
        if cell.cell_type == "code":
            cell.outputs = merge_streams(cell.outputs)
    pm = nb.metadata.get("papermill")
    if pm is not None:
        for key in VOLATILE_NB_KEYS:
            pm.pop(key, None)
    nbformat.write(nb, path)


def merge_streams(outputs: list) -> list:
    """Consecutive stream outputs of the same stream as one: where the kernel happens to flush
    stdout splits the text into pieces, which would make a re-run differ in structure only."""
    merged: list = []
    for out in outputs:
        if (out.get("output_type") == "stream" and merged and merged[-1].get("output_type") == "stream"
                and merged[-1].get("name") == out.get("name")):
            merged[-1]["text"] = merged[-1]["text"] + out["text"]
        else:
            merged.append(out)
    return merged


def resolve_value(text: str):
    """Convert a ``-p`` value exactly as the papermill command line does."""
    from papermill.cli import _resolve_type

    return _resolve_type(text)


def run_one(notebook: Path, output: Path, parameters: dict, timeout: float | None) -> tuple[Path, float, str | None]:
    import papermill as pm

    start = time.perf_counter()
    output.parent.mkdir(parents=True, exist_ok=True)
    try:
        pm.execute_notebook(
            str(notebook),
            str(output),
            parameters=parameters or None,
            kernel_name=KERNEL,
            cwd=str(notebook.parent),
            progress_bar=False,
            execution_timeout=timeout,
        )
    except Exception as exc:  # PapermillExecutionError, kernel death, missing file, ...
        message = f"{type(exc).__name__}: {exc}".strip()
        if output.is_file():
            strip_volatile_metadata(output)
        return output, time.perf_counter() - start, message
    strip_volatile_metadata(output)
    return output, time.perf_counter() - start, None


def rel(path: Path) -> str:
    try:
        return os.path.relpath(path)
    except ValueError:
        return str(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("notebooks", nargs="*", type=Path, help="notebooks to run (default: all in book/_toc.yml)")
    parser.add_argument(
        "-p", "--parameter", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
        help="override a variable of the notebook's 'parameters' cell (repeatable)",
    )
    parser.add_argument(
        "-P", "--parameters", default="", metavar="'NAME VALUE ...'",
        help="several overrides in one shell-quoted string (what `make chapter P=...` passes)",
    )
    parser.add_argument(
        "-o", "--output-dir", type=Path, default=None,
        help="write executed notebooks here instead of overwriting them in place",
    )
    parser.add_argument("-j", "--jobs", type=int, default=1, help="notebooks to run at once (default 1)")
    parser.add_argument("--timeout", type=float, default=None, help="per-cell timeout in seconds (default: none)")
    parser.add_argument("--list", action="store_true", help="print the toc's notebooks and exit")
    parser.add_argument("--strip-only", action="store_true", help="only strip volatile metadata, do not execute")
    args = parser.parse_args(argv)

    if args.list:
        for nb in toc_notebooks():
            print(rel(nb))
        return 0

    notebooks = [p.resolve() for p in args.notebooks] or toc_notebooks()
    missing = [p for p in notebooks if not p.is_file()]
    if missing:
        for p in missing:
            print(f"run_notebooks: no such notebook: {rel(p)}", file=sys.stderr)
        return 2
    if not notebooks:
        print("run_notebooks: no notebooks listed in book/_toc.yml; nothing to run")
        return 0

    if args.strip_only:
        for nb in notebooks:
            strip_volatile_metadata(nb)
        return 0

    pairs = list(args.parameter)
    words = shlex.split(args.parameters)
    if len(words) % 2:
        parser.error(f"--parameters needs NAME VALUE pairs, got an odd number of words: {words}")
    pairs += list(zip(words[0::2], words[1::2]))
    parameters = {name: resolve_value(value) for name, value in pairs}

    # Same hash seed in every kernel, so set/dict-of-str orders in outputs do not change between runs.
    os.environ.setdefault("PYTHONHASHSEED", "0")

    def target(nb: Path) -> Path:
        return (args.output_dir.resolve() / nb.name) if args.output_dir else nb

    print(f"run_notebooks: {len(notebooks)} notebook(s), kernel {KERNEL}"
          + (f", parameters {parameters}" if parameters else "")
          + (f", output in {rel(args.output_dir)}" if args.output_dir else ", in place"), flush=True)
    failures = []
    total = time.perf_counter()
    # Separate processes, not threads: papermill changes the process's working directory.
    jobs = max(1, min(args.jobs, len(notebooks)))
    pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
    try:
        results = (pool.map if pool else map)(
            run_one, notebooks, map(target, notebooks),
            [parameters] * len(notebooks), [args.timeout] * len(notebooks),
        )
        for nb, (output, seconds, error) in zip(notebooks, results):
            if error is None:
                print(f"  ok      {rel(nb)}  ({seconds:.1f} s) -> {rel(output)}", flush=True)
            else:
                print(f"  FAILED  {rel(nb)}  ({seconds:.1f} s)\n{error}", file=sys.stderr, flush=True)
                failures.append(nb)
    finally:
        if pool:
            pool.shutdown()
    print(f"run_notebooks: done in {time.perf_counter() - total:.1f} s", flush=True)
    if failures:
        print("run_notebooks: FAILED notebook(s): " + " ".join(rel(p) for p in failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
