"""Build a notebook from a plain-Python description (cells separated by markers).

Notebooks are written as ``tools/notebooks/NN_name.py`` files where a line
``# %% [markdown]`` starts a markdown cell (its lines are ``# ``-prefixed
comments) and ``# %%`` starts a code cell — the "percent" format that
Jupytext, VS Code and Spyder read. ``python tools/nbbuild.py`` regenerates
``notebooks/*.ipynb`` from them and runs each once, keeping the outputs of
cells marked ``# NBVAL_CHECK_OUTPUT`` only (the text nbval compares), so the
committed notebooks carry no figures and reviews diff plain text.

Usage: ``python tools/nbbuild.py [tools/notebooks/NN_name.py ...]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ROOT / "tools" / "notebooks"


def parse(text: str) -> list:
    cells, kind, lines = [], None, []

    def flush():
        if kind is None:
            return
        body = "\n".join(lines).strip("\n")
        if kind == "markdown":
            body = "\n".join(line[2:] if line.startswith("# ") else line.lstrip("#")
                             for line in body.splitlines())
            cells.append(nbformat.v4.new_markdown_cell(body))
        elif body:
            cells.append(nbformat.v4.new_code_cell(body))

    for line in text.splitlines():
        if line.startswith("# %% [markdown]"):
            flush()
            kind, lines = "markdown", []
        elif line.startswith("# %%"):
            flush()
            kind, lines = "code", []
        elif kind is not None:
            lines.append(line)
    flush()
    return cells


def build(source: Path, target_dir: Path) -> Path:
    nb = nbformat.v4.new_notebook()
    nb.cells = parse(source.read_text())
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:03d}"  # stable ids: rebuilding an unchanged notebook changes nothing
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    target = target_dir / (source.stem + ".ipynb")
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(target_dir)}}).execute()
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        cell.metadata = {}
        # nbval compares checked cells only if they look run (execution_count set).
        if "NBVAL_CHECK_OUTPUT" not in cell.source:
            cell.outputs = []
            cell.execution_count = None
    nb.metadata.pop("widgets", None)
    nbformat.write(nb, target)
    return target


def main(argv: list[str]) -> int:
    sources = [Path(a) for a in argv] or sorted(SOURCES.glob("*.py"))
    for src in sources:
        print(build(src, ROOT / "notebooks"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
