"""The book's runner (``tools/run_notebooks.py``): a notebook re-runs when, and only when, something
it read changed -- the notebook, a data file it opened, a data folder it listed."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

RUNNER = Path(__file__).resolve().parent.parent / "tools" / "run_notebooks.py"


@pytest.fixture()
def runner(tmp_path, monkeypatch):
    """The runner module pointed at a small repository in ``tmp_path``: a toc with one notebook that
    reads ``data/a.txt`` and lists ``data/folder``."""
    spec = importlib.util.spec_from_file_location("run_notebooks_under_test", RUNNER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    repo = tmp_path / "repo"
    (repo / "book").mkdir(parents=True)
    (repo / "data" / "folder").mkdir(parents=True)
    (repo / "data" / "a.txt").write_text("1\n")
    (repo / "data" / "unread.txt").write_text("not read\n")
    (repo / "data" / "folder" / "x.csv").write_text("t\n0\n")
    (repo / "book" / "_toc.yml").write_text("format: jb-book\nroot: nb\n")
    cells = [{"cell_type": "code", "execution_count": None, "id": "c1", "metadata": {}, "outputs": [],
              "source": ["import os\n", "print(open('../data/a.txt').read().strip(), sorted(os.listdir('../data/folder')))"]}]
    nb = {"cells": cells, "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
          "nbformat": 4, "nbformat_minor": 5}
    (repo / "book" / "nb.ipynb").write_text(json.dumps(nb))
    monkeypatch.setattr(mod, "REPO", repo)
    monkeypatch.setattr(mod, "BOOK", repo / "book")
    monkeypatch.setattr(mod, "TOC", repo / "book" / "_toc.yml")
    monkeypatch.setattr(mod, "STAMPS", repo / "book" / "_build" / "run_stamps.json")
    monkeypatch.chdir(repo)
    return mod, repo


def _output(repo: Path) -> str:
    nb = json.loads((repo / "book" / "nb.ipynb").read_text())
    text = [o.get("text", "") for o in nb["cells"][0]["outputs"]]
    return "".join("".join(t) if isinstance(t, list) else t for t in text)     # JSON keeps text as lines


def test_a_notebook_reruns_only_when_what_it_read_changed(runner, capsys):
    mod, repo = runner
    assert mod.main([]) == 0
    assert _output(repo).strip() == "1 ['x.csv']"
    deps = json.loads(mod.STAMPS.read_text())["book/nb.ipynb"]["deps"]
    # what the kernel read, and nothing it did not
    assert set(deps) == {"file:data/a.txt", "dir:data/folder"}
    capsys.readouterr()

    assert mod.main([]) == 0                                   # nothing changed: nothing runs
    out = capsys.readouterr().out
    assert "unchanged  book/nb.ipynb" in out and "ok      book/nb.ipynb" not in out

    (repo / "data" / "unread.txt").write_text("changed, but never read\n")
    assert mod.main([]) == 0
    assert "ok      book/nb.ipynb" not in capsys.readouterr().out

    (repo / "data" / "a.txt").write_text("2\n")                # a file it read
    assert mod.main([]) == 0
    out = capsys.readouterr().out
    assert "data/a.txt changed" in out and "ok      book/nb.ipynb" in out
    assert _output(repo).strip() == "2 ['x.csv']"

    (repo / "data" / "folder" / "y.csv").write_text("t\n0\n")  # a folder it listed
    assert mod.main([]) == 0
    assert "data/folder changed" in capsys.readouterr().out
    assert _output(repo).strip() == "2 ['x.csv', 'y.csv']"

    assert mod.main(["--force"]) == 0                          # --force runs it anyway
    assert "ok      book/nb.ipynb" in capsys.readouterr().out


def test_an_edited_notebook_reruns(runner, capsys):
    mod, repo = runner
    assert mod.main([]) == 0
    path = repo / "book" / "nb.ipynb"
    nb = json.loads(path.read_text())
    nb["cells"][0]["source"][-1] = nb["cells"][0]["source"][-1].replace("print(", "print('edited', ")
    path.write_text(json.dumps(nb))
    capsys.readouterr()
    assert mod.main([]) == 0
    assert "the notebook changed" in capsys.readouterr().out
    assert _output(repo).startswith("edited 1")


def test_bytecode_is_mapped_to_its_source_and_caches_are_ignored(runner, tmp_path):
    mod, repo = runner
    (repo / "src" / "pkg" / "__pycache__").mkdir(parents=True)
    (repo / "src" / "pkg" / "m.py").write_text("x = 1\n")
    record = tmp_path / "record.txt"
    record.write_text("\n".join([
        f"file\t{repo}/src/pkg/__pycache__/m.cpython-311.pyc",
        f"file\t{repo}/.cache/numba/thing.nbi",
        f"dir\t{repo}/src/pkg",                 # the import system's listing: not a dependency
        f"file\t{tmp_path}/outside.txt",        # outside the repository
        f"file\t{repo}/book/nb.ipynb",          # the notebook itself is hashed on its own
    ]) + "\n")
    deps = mod.read_deps(record, repo / "book" / "nb.ipynb")
    assert deps == {"file:src/pkg/m.py": mod.dep_hash("file", repo / "src" / "pkg" / "m.py")}
