"""Keep each lesson's two files in step, and store only the outputs nbval checks.

A lesson is a pair in ``notebooks/``: ``NN_name.ipynb``, what students open, and
``NN_name.py``, the same cells in Jupytext's "percent" format (a line ``# %% [markdown]``
starts a markdown cell, whose lines are ``# ``-prefixed comments, and ``# %%`` a code cell; no
header), which reviews diff and VS Code, Spyder or any editor open. ``notebooks/jupytext.toml``
pairs them (``formats = "ipynb,py:percent"``), so JupyterLab (``make lab``) saves both files
whenever a lesson is saved, and ``jupytext --sync`` takes the newer file's cells into the other.

This script is the post-step before a commit. It runs a lesson once and keeps the outputs of
cells marked ``# NBVAL_CHECK_OUTPUT`` only (the text nbval compares), so the committed
notebooks carry no figures:

- ``python tools/nbbuild.py [notebooks/NN_name.py ...]``: the ``.py`` is the source: the
  ``.ipynb`` is built from its cells, run and stripped (default: every lesson);
- ``python tools/nbbuild.py notebooks/NN_name.ipynb``: the notebook is the source (edited
  without the pairing: another Jupyter, VS Code, a copy): its cells go into the ``.py``
  first, then the same;
- ``--no-run``: no kernel: the other file takes the cells, unchanged cells keep their outputs
  and the unchecked ones are stripped (``jupytext --sync``, plus the stripping);
- ``--check``: say which pairs differ and the command that brings each in step (exit 1).
"""

from __future__ import annotations

import argparse
import ast
import difflib
import json
import os
import sys
from pathlib import Path

import jupytext
import nbformat
from jupytext.config import load_jupytext_config

ROOT = Path(__file__).resolve().parent.parent
LESSONS = ROOT / "notebooks"
TEXT = "py:percent"
PAIRING = "ipynb,py:percent"
CHECKED = "NBVAL_CHECK_OUTPUT"
KERNELSPEC = {"name": "python3", "display_name": "Python 3", "language": "python"}


class PairError(Exception):
    """A lesson's pair cannot be read or built; the message says what to do."""


def shown(path: Path) -> str:
    """``path`` as a command would name it: relative to the project when inside it."""
    path = Path(path).absolute()
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def pair(path: Path) -> tuple[Path, Path]:
    """The ``(.py, .ipynb)`` of the lesson that ``path`` (either file) belongs to."""
    path = Path(path)
    if path.suffix not in (".py", ".ipynb"):
        raise PairError(f"{shown(path)}: a lesson is a .py or an .ipynb file")
    return path.with_suffix(".py"), path.with_suffix(".ipynb")


def config(path: Path):
    """Jupytext's configuration for the lesson at ``path`` (its folder's ``jupytext.toml``)."""
    found = load_jupytext_config(str(Path(path).absolute()))
    if found is None or list(found.formats or []) != [PAIRING]:
        raise PairError(f"{shown(path)}: no jupytext.toml pairs it as {PAIRING!r} (the one in "
                        "notebooks/ does; a lesson lives there)")
    return found


def read_source(py: Path) -> nbformat.NotebookNode:
    """The cells of a lesson's ``.py`` (a Python syntax error is refused, naming its line)."""
    if not py.exists():
        raise PairError(f"{shown(py)} missing: python tools/nbbuild.py "
                        f"{shown(py.with_suffix('.ipynb'))} writes it from the notebook")
    text = py.read_text(encoding="utf-8")
    _check_syntax(text, py, "fix the .py: its code cells are Python")
    return jupytext.reads(text, fmt=TEXT, config=config(py))


def _check_syntax(text: str, py: Path, what_to_do: str) -> None:
    """Refuse a ``.py`` that is not Python (its markdown cells are comments), naming the line."""
    try:
        ast.parse(text, filename=shown(py))
    except SyntaxError as exc:
        line = (exc.text or "").strip()
        raise PairError(f"{shown(py)}:{exc.lineno}: SyntaxError: {exc.msg}"
                        + (f" in {line!r}" if line else "") + f" ({what_to_do})") from None


def read_notebook(ipynb: Path) -> nbformat.NotebookNode:
    if not ipynb.exists():
        raise PairError(f"{shown(ipynb)} missing: python tools/nbbuild.py "
                        f"{shown(ipynb.with_suffix('.py'))} builds it from the .py")
    try:
        return nbformat.read(ipynb, as_version=4)
    except (json.JSONDecodeError, nbformat.reader.NotJSONError, UnicodeDecodeError) as exc:
        raise PairError(f"{shown(ipynb)} is not a notebook ({exc}): python tools/nbbuild.py "
                        f"{shown(ipynb.with_suffix('.py'))} builds it again from the .py") from None


def cells(nb) -> list[tuple[str, str]]:
    """What the two files of a pair must agree on: each cell's type and text."""
    return [(c.cell_type, c.source) for c in nb.cells]


def text_of(nb, py: Path) -> str:
    """The ``.py`` that Jupytext (so JupyterLab) writes for ``nb``'s cells."""
    return jupytext.writes(nb, fmt=TEXT, config=config(py))


def _first_line(source: str) -> str:
    line = source.strip().split("\n", 1)[0]
    return repr(line if len(line) <= 60 else line[:57] + "...")


def _difference(ours, theirs, py: Path, ipynb: Path) -> str:
    """Where the ``.py``'s cells (``ours``) and the notebook's first differ; how to mend it."""
    at = next((i for i, (a, b) in enumerate(zip(ours, theirs, strict=False)) if a != b),
              min(len(ours), len(theirs)))

    def what(cs):
        return f"{cs[at][0]} {_first_line(cs[at][1])}" if at < len(cs) else "no cell"

    newer = ".ipynb" if ipynb.stat().st_mtime > py.stat().st_mtime else ".py"
    return (f"{shown(ipynb)} and its .py differ from cell {at} on (the notebook: "
            f"{what(theirs)}; the .py: {what(ours)}); the {newer} is newer.\n"
            f"  edited the notebook without the pairing? python tools/nbbuild.py {shown(ipynb)}\n"
            f"  edited the .py?                          python tools/nbbuild.py {shown(py)}\n"
            "  (--no-run: without running it; jupytext --sync takes the newer file's cells)")


def problems(path: Path) -> list[str]:
    """What is wrong with the lesson's pair, each with the command that mends it ([] if none)."""
    py, ipynb = pair(path)
    try:
        source, notebook = read_source(py), read_notebook(ipynb)
    except PairError as exc:
        return [str(exc)]
    found = []
    ours, theirs = cells(source), cells(notebook)
    if ours != theirs:
        found.append(_difference(ours, theirs, py, ipynb))
    elif py.read_text(encoding="utf-8") != text_of(source, py):
        found.append(f"{shown(py)} is not written as Jupytext writes it (JupyterLab would "
                     f"rewrite it at the next save): python tools/nbbuild.py --no-run {shown(py)}")
    stripped = nbformat.from_dict(json.loads(json.dumps(notebook)))
    _strip(stripped)
    if stripped != notebook:
        found.append(f"{shown(ipynb)} keeps what a save in JupyterLab leaves (outputs of "
                     "unchecked cells, cell metadata or ids, Jupytext's settings): "
                     f"python tools/nbbuild.py {shown(py)} runs and strips it (--no-run: "
                     "strips only)")
    for i, cell in enumerate(notebook.cells):
        if (cell.cell_type == "code" and CHECKED in cell.source
                and (cell.get("execution_count") is None or not cell.get("outputs"))):
            found.append(f"{shown(ipynb)} cell {i} is marked {CHECKED} but stores no output "
                         f"(nbval would check nothing): python tools/nbbuild.py {shown(py)}")
    return found


def _strip(nb) -> None:
    """Keep the outputs of checked cells only (nbval compares a checked cell only if it looks
    run: execution_count set); stable ids, so rebuilding an unchanged notebook changes nothing."""
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:03d}"
        cell.metadata = {}
        if cell.cell_type == "code" and CHECKED not in cell.source:
            cell.outputs = []
            cell.execution_count = None
    nb.metadata.pop("widgets", None)
    nb.metadata.pop("jupytext", None)


def _fresh(cells_of) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    for kind, source in cells(cells_of):
        nb.cells.append(nbformat.v4.new_markdown_cell(source) if kind == "markdown"
                        else nbformat.v4.new_code_cell(source) if kind == "code"
                        else nbformat.v4.new_raw_cell(source))
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.metadata["language_info"] = {"name": "python"}
    return nb


def _kept_outputs(source, old) -> nbformat.NotebookNode:
    """``source``'s cells, each unchanged one with its outputs from ``old``."""
    nb = _fresh(source)
    if old is None:
        return nb
    nb.metadata = old.metadata
    matcher = difflib.SequenceMatcher(a=cells(old), b=cells(nb), autojunk=False)
    for block in matcher.get_matching_blocks():
        for k in range(block.size):
            was, cell = old.cells[block.a + k], nb.cells[block.b + k]
            if cell.cell_type == "code":
                cell.outputs = was.get("outputs", [])
                cell.execution_count = was.get("execution_count")
    return nb


def _execute(nb, folder: Path) -> None:
    from nbclient import NotebookClient

    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(folder)}}).execute()


def build(path: Path, *, run: bool = True) -> Path:
    """Bring the lesson's pair in step with ``path`` (its ``.py`` or its ``.ipynb``), run it
    unless ``run`` is false, and keep only the checked outputs; return the ``.ipynb``."""
    py, ipynb = pair(path)
    if Path(path).suffix == ".ipynb":
        edited = read_notebook(ipynb)
        text = text_of(edited, py)
        _check_syntax(text, py, f"a code cell of {shown(ipynb)} is not Python: fix it there")
        if not py.exists() or py.read_text(encoding="utf-8") != text:
            py.write_text(text, encoding="utf-8")
    source = read_source(py)
    if run:
        nb = _fresh(source)
        _execute(nb, ipynb.parent)
    else:
        nb = _kept_outputs(source, read_notebook(ipynb) if ipynb.exists() else None)
    _strip(nb)
    nbformat.write(nb, ipynb)
    text = text_of(source, py)
    if py.read_text(encoding="utf-8") != text:
        py.write_text(text, encoding="utf-8")
    # Jupytext's contents manager (JupyterLab) refuses to open a pair whose .ipynb is newer
    # than its .py if they differ: the .py is the newer file after a build.
    stamp = max(ipynb.stat().st_mtime_ns, py.stat().st_mtime_ns)
    os.utime(py, ns=(stamp, stamp))
    return ipynb


def lessons(folder: Path = LESSONS) -> list[Path]:
    """Every lesson in ``folder``, as its ``.py`` path (a lone ``.ipynb`` counts too)."""
    stems = {p.stem for p in folder.glob("*.py")} | {p.stem for p in folder.glob("*.ipynb")}
    return [folder / f"{stem}.py" for stem in sorted(stems)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="nbbuild.py", description="Build the lessons' notebooks from their .py (or the "
        ".py from an edited notebook), run them and keep only the checked outputs.")
    parser.add_argument("paths", nargs="*", type=Path, metavar="LESSON",
                        help="notebooks/NN_name.py (the .py is the source) or .ipynb (the "
                             "notebook is); default: every lesson's .py")
    parser.add_argument("--no-run", action="store_true",
                        help="no kernel: the other file takes the cells, unchanged cells keep "
                             "their outputs")
    parser.add_argument("--check", action="store_true",
                        help="only say which pairs differ, and how to bring each in step")
    args = parser.parse_args(argv)
    paths = args.paths or lessons()
    try:
        if args.check:
            found = [p for path in paths for p in problems(path)]
            for problem in found:
                print(problem)
            return 1 if found else 0
        for path in paths:
            print(shown(build(path, run=not args.no_run)))
    except PairError as exc:
        print(f"nbbuild: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
