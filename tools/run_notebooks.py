#!/usr/bin/env python3
"""Execute the book's notebooks headless with papermill, reproducibly.

    python tools/run_notebooks.py                      # every notebook in book/_toc.yml, in place
    python tools/run_notebooks.py book/01_model.ipynb  # just one, in place
    python tools/run_notebooks.py book/01_model.ipynb -p session ../data/mine -o _run
    python tools/run_notebooks.py --list               # the toc's notebooks, one a line
    python tools/run_notebooks.py --force              # every toc notebook, even the unchanged ones

With no notebook named (what ``make book`` runs), a toc notebook is re-executed only if something
it depends on changed since its last successful in-place run: the notebook file itself, any file of
the repository its kernel opened (the library's modules it imported, the data files it read; the
data folders it listed, by their listing), ``environment.txt`` or this script.  The kernel records
what it opens through a Python audit hook installed by an IPython startup file in a temporary
``IPYTHONDIR``; the records, one hash per file, are kept in ``book/_build/run_stamps.json``
(``make clean`` removes it).  Worker processes a chapter starts are not followed: they run the
library modules their parent imported.  A notebook named on the command line always runs.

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
import hashlib
import json
import os
import shlex
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BOOK = REPO / "book"
TOC = BOOK / "_toc.yml"
KERNEL = "python3"
STAMPS = BOOK / "_build" / "run_stamps.json"
# what every notebook depends on besides the files its kernel opens
GLOBAL_DEPS = (REPO / "environment.txt", Path(__file__).resolve())
# paths under the repository that are not dependencies: caches, the build, the environment
IGNORED_PARTS = {".venv", ".git", ".cache", "__pycache__", "_build", ".ipynb_checkpoints"}
# the IPython startup file that records, in the kernel, every repository file opened and every data
# folder listed (sys.addaudithook; the record is appended to $GYMBAR_BOOK_DEPS, one path a line)
DEPS_STARTUP = r"""
import os as _os, sys as _sys


def _gymbar_book_deps():
    out, root = _os.environ.get("GYMBAR_BOOK_DEPS"), _os.environ.get("GYMBAR_BOOK_ROOT")
    if not out or not root:
        return
    seen, busy = set(), [False]

    def hook(event, args):
        if busy[0] or event not in ("open", "os.listdir", "os.scandir") or not args:
            return
        path = args[0]
        if path is None:
            path = "."
        if not isinstance(path, (str, bytes, _os.PathLike)):
            return
        busy[0] = True
        try:
            full = _os.path.abspath(_os.fsdecode(path))
            if full.startswith(root) and (event, full) not in seen:
                seen.add((event, full))
                with open(out, "a", encoding="utf-8") as f:
                    f.write(("dir" if event != "open" else "file") + "\t" + full + "\n")
        except Exception:
            pass
        finally:
            busy[0] = False

    _sys.addaudithook(hook)


_gymbar_book_deps()
del _gymbar_book_deps
"""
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


def toc_files(toc: Path | None = None) -> list[str]:
    """Every ``file:`` entry of a jb-book toc (default ``book/_toc.yml``; root, parts, chapters,
    nested sections), in order."""
    import yaml

    toc = TOC if toc is None else toc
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


def toc_notebooks(toc: Path | None = None) -> list[Path]:
    """The ``.ipynb`` files of the toc (entries may be written with or without the extension)."""
    toc = TOC if toc is None else toc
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


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def dep_hash(kind: str, path: Path) -> str | None:
    """A file's content hash, or a folder's listing hash (``kind`` "dir"); None if it is gone."""
    try:
        if kind == "dir":
            return _sha("\n".join(sorted(os.listdir(path))).encode())
        return _sha(path.read_bytes())
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        return None


def read_deps(record: Path, notebook: Path) -> dict:
    """``{"file:REL" or "dir:REL": hash}`` from a kernel's record of what it opened: repository
    paths only, bytecode mapped to its source, caches and the build left out (``IGNORED_PARTS``)."""
    deps = {}
    lines = record.read_text(encoding="utf-8").splitlines() if record.is_file() else []
    for line in lines:
        kind, _, full = line.partition("\t")
        path = Path(full)
        if path.suffix == ".pyc" and path.parent.name == "__pycache__":
            path = path.parent.parent / (path.name.split(".")[0] + ".py")
        try:
            relp = path.relative_to(REPO)
        except ValueError:
            continue
        if IGNORED_PARTS.intersection(relp.parts) or path == notebook:
            continue
        if kind == "dir" and relp.parts[:1] != ("data",):
            continue   # the import system lists the library's folders; a data folder's listing matters
        if kind == "file" and path.is_dir():
            continue
        deps[f"{kind}:{relp.as_posix()}"] = dep_hash(kind, path)
    return deps


def _global_hash() -> str:
    return _sha(b"".join((dep_hash("file", p) or "-").encode() for p in GLOBAL_DEPS))


def load_stamps() -> dict:
    try:
        return json.loads(STAMPS.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def changed(nb: Path, stamps: dict) -> str | None:
    """Why ``nb`` must run again (a short reason), or None if nothing it depends on changed."""
    st = stamps.get(rel_repo(nb))
    if not st:
        return "no record of a previous run"
    if st.get("global") != _global_hash():
        return "environment.txt or the runner changed"
    if st.get("notebook") != dep_hash("file", nb):
        return "the notebook changed"
    for key, h in st.get("deps", {}).items():
        kind, _, relp = key.partition(":")
        if dep_hash(kind, REPO / relp) != h:
            return f"{relp} changed"
    return None


def rel_repo(path: Path) -> str:
    return path.resolve().relative_to(REPO).as_posix()


def resolve_value(text: str):
    """Convert a ``-p`` value exactly as the papermill command line does."""
    from papermill.cli import _resolve_type

    return _resolve_type(text)


def run_one(notebook: Path, output: Path, parameters: dict, timeout: float | None,
            deps_record: Path | None = None) -> tuple[Path, float, str | None]:
    """Execute ``notebook`` into ``output``; with ``deps_record``, the kernel records there the
    repository files it opens (``DEPS_STARTUP``; the caller has set ``IPYTHONDIR``)."""
    import papermill as pm

    start = time.perf_counter()
    output.parent.mkdir(parents=True, exist_ok=True)
    if deps_record is not None:
        deps_record.unlink(missing_ok=True)
        os.environ["GYMBAR_BOOK_DEPS"] = str(deps_record)
        os.environ["GYMBAR_BOOK_ROOT"] = str(REPO) + os.sep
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
    parser.add_argument("--force", action="store_true",
                        help="run every toc notebook, even those whose dependencies did not change")
    args = parser.parse_args(argv)

    if args.list:
        for nb in toc_notebooks():
            print(rel(nb))
        return 0

    named = bool(args.notebooks)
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

    # stamps: only for in-place runs with the notebooks' own parameters (what the book shows)
    stamping = not parameters and args.output_dir is None
    stamps = load_stamps() if stamping else {}
    if stamping and not named and not args.force:
        todo = []
        for nb in notebooks:
            why = changed(nb, stamps)
            if why is None:
                print(f"  unchanged  {rel(nb)}  (nothing it read changed since its last run)", flush=True)
            else:
                todo.append(nb)
                print(f"  to run     {rel(nb)}  ({why})", flush=True)
        notebooks = todo
        if not notebooks:
            print("run_notebooks: every notebook is up to date (make book FORCE=1 runs them all)")
            return 0
    ipython_dir = Path(tempfile.mkdtemp(prefix="gymbar-book-")) if stamping else None
    records = {}
    if ipython_dir is not None:
        startup = ipython_dir / "profile_default" / "startup"
        startup.mkdir(parents=True)
        (startup / "00-gymbar-book-deps.py").write_text(DEPS_STARTUP, encoding="utf-8")
        os.environ["IPYTHONDIR"] = str(ipython_dir)
        records = {nb: ipython_dir / f"deps-{i}.txt" for i, nb in enumerate(notebooks)}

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
            [records.get(nb) for nb in notebooks],
        )
        for nb, (output, seconds, error) in zip(notebooks, results):
            if error is None:
                print(f"  ok      {rel(nb)}  ({seconds:.1f} s) -> {rel(output)}", flush=True)
                if stamping:
                    stamps[rel_repo(nb)] = {"notebook": dep_hash("file", nb), "global": _global_hash(),
                                            "deps": read_deps(records[nb], nb)}
            else:
                print(f"  FAILED  {rel(nb)}  ({seconds:.1f} s)\n{error}", file=sys.stderr, flush=True)
                failures.append(nb)
                stamps.pop(rel_repo(nb), None)
    finally:
        if pool:
            pool.shutdown()
        if stamping:
            STAMPS.parent.mkdir(parents=True, exist_ok=True)
            tmp = STAMPS.with_suffix(".tmp")
            tmp.write_text(json.dumps(stamps, indent=1, sort_keys=True), encoding="utf-8")
            tmp.replace(STAMPS)
        if ipython_dir is not None:
            shutil.rmtree(ipython_dir, ignore_errors=True)
    print(f"run_notebooks: done in {time.perf_counter() - total:.1f} s", flush=True)
    if failures:
        print("run_notebooks: FAILED notebook(s): " + " ".join(rel(p) for p in failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
