"""The book's data sets, remade by the lab: ``gymbar lab --book DATA_DIR``.

Every data set under ``data/`` that the lab makes is listed here explicitly (:data:`EXPERIMENTS`,
:data:`gymbar.lab.sessions.BOOK_DATASETS`), with the checksum manifest ``MANIFEST.sha256`` of every
file written plus the vendored inputs (:data:`MANIFEST_EXTRA`).  ``tests/test_lab.py`` remakes them
and compares them with the committed files number by number.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from gymbar.lab import bar, dynamometer, inertia, kip, shoulder, swing
from gymbar.lab.sessions import BOOK_DATASETS, make_session

__all__ = ["EXPERIMENTS", "MANIFEST_EXTRA", "sha256", "make_book_data"]

#: the lab's other experiments, each with ``make_data(root) -> list[Path]``
EXPERIMENTS = (inertia, bar, shoulder, dynamometer, swing, kip)
#: files under data/ that are inputs from elsewhere (vendored, with their licence), not made by the
#: lab: checked by the manifest, not regenerated
MANIFEST_EXTRA = ("inertia/female1_measurements.txt", "inertia/LICENSE-yeadon.txt")


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def make_book_data(root: Path, names=None) -> list[Path]:
    """(Re)make the book's data sets under ``root``: swing sessions (``sessions/NAME``,
    ``truth/NAME.json``) and each experiment of :data:`EXPERIMENTS`; write the checksum manifest
    ``MANIFEST.sha256`` of everything the lab writes plus :data:`MANIFEST_EXTRA`.  Returns the files
    written."""
    root = Path(root)
    names = list(BOOK_DATASETS) if names is None else list(names)
    files = []
    for name in names:
        make_session(BOOK_DATASETS[name], root / "sessions" / name, root / "truth" / f"{name}.json",
                     overwrite=True)
    files += sorted(p for sub in ("sessions",) for p in (root / sub).rglob("*") if p.is_file())
    files += [root / "truth" / f"{name}.json" for name in names]
    for experiment in EXPERIMENTS:
        files += [Path(p) for p in experiment.make_data(root)]
    listed = sorted({p.resolve() for p in files} | {(root / e).resolve() for e in MANIFEST_EXTRA if (root / e).exists()})
    lines = [f"{sha256(p)}  {p.relative_to(root.resolve()).as_posix()}" for p in listed]
    (root / "MANIFEST.sha256").write_text("\n".join(lines) + "\n")
    return files
