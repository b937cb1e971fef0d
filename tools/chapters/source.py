"""What every chapter source (``tools/chapters/chNN.py``) shares: markdown and code cells collected
in order, then written as ``book/<name>.ipynb``.

A chapter is written from such a file so that its cells can be reviewed as code; the executed
outputs are made by ``tools/run_notebooks.py`` like every other chapter's.  A source uses the
module-level ``md``, ``code`` and ``write`` (one chapter per process)."""
import hashlib
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

BOOK = Path(__file__).resolve().parents[2] / "book"


class Chapter:
    """The cells of one chapter: ``md(text)``, ``code(source, tags=())``, then ``write(name)``."""

    def __init__(self):
        self.cells = []

    def md(self, text: str) -> None:
        self.cells.append(new_markdown_cell(text.strip("\n")))

    def code(self, source: str, tags=()) -> None:
        self.cells.append(new_code_cell(source.strip("\n"), metadata={"tags": list(tags)}))

    def write(self, name: str) -> Path:
        for i, cell in enumerate(self.cells):
            # ids from the cell's place and text, not random: the same source makes the same notebook
            digest = hashlib.sha1(f"{i}\n{cell.cell_type}\n{cell.source}".encode()).hexdigest()[:8]
            cell["id"] = f"c{i:03d}-{digest}"
        nb = new_notebook(cells=self.cells, metadata={
            "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
            "language_info": {"name": "python"}})
        out = BOOK / name
        nbformat.write(nb, out)
        print(f"wrote {out}")
        return out


_default = Chapter()
md, code, write = _default.md, _default.code, _default.write
