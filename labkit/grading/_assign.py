"""The solution markers, and ``labkit assign``: a solution notebook's student version.

A *solution* notebook (``solutions/*.ipynb``) marks its cells in one of two ways, a cell tag
or a comment on the cell's first line:

``# SOLUTION`` (tag ``solution``)
    The whole cell is the answer. In the student version every top-level assignment becomes
    ``name = None  # your answer here`` and every function keeps its signature with a
    ``return None`` body, so later cells and the checks still find the names.
``### BEGIN SOLUTION`` … ``### END SOLUTION``
    Only the region is replaced, the same way, keeping its indentation.
``# CHECK q1`` (tag ``check``, the question id on the first line)
    A check cell calling the functions of :mod:`labkit.grading._checks`. Kept in the student
    version. A check cell must be self-contained (its own imports) and must compute the
    expected value from labkit (``DCMotor.preset(...).speed_tf().dcgain()``), never store
    it as a number a student could read off. ``# CHECK q3 points=2`` declares a question's
    points for when its check cannot run at all (default 1; the check call's ``points`` is
    used otherwise). One check call per question id: a re-run replaces the earlier result.
"""

from __future__ import annotations

import ast
import re
import textwrap
from pathlib import Path

__all__ = ["cell_kind", "stub", "student_source", "assign_notebook", "assign", "STUB"]

STUB = "None  # your answer here"
_CHECK = re.compile(r"^\s*#\s*CHECK\s+(?P<qid>[\w.-]+)(?:\s+points\s*=\s*(?P<pts>[\d.]+))?",
                    re.IGNORECASE)
_SOLUTION = re.compile(r"^\s*#\s*SOLUTION\b", re.IGNORECASE)
_BEGIN = re.compile(r"^(?P<indent>\s*)###\s*BEGIN SOLUTION\s*$")
_END = re.compile(r"^\s*###\s*END SOLUTION\s*$")

# ---------------------------------------------------------------------------- cells

def cell_kind(cell) -> tuple[str, str | None, float]:
    """('solution'|'check'|'region'|'plain', question id, points) of a notebook cell.

    Parameters
    ----------
    cell : dict
        A notebook cell (nbformat node or the raw JSON dict).

    Returns
    -------
    (str, str or None, float)
        The kind (module docstring; every markdown or raw cell is ``"plain"``), the question
        id of a check cell (from ``# CHECK qid``, else its ``question`` metadata, else
        ``"q?"``) or None, and its declared points (default 1).
    """
    if cell.get("cell_type") != "code":
        return "plain", None, 1.0
    src = _source(cell)
    tags = {t.lower() for t in cell.get("metadata", {}).get("tags", [])}
    first = src.lstrip("\n").split("\n", 1)[0]
    m = _CHECK.match(first)
    if m or "check" in tags:
        qid = m.group("qid") if m else str(cell.get("metadata", {}).get("question", "q?"))
        return "check", qid, float(m.group("pts")) if m and m.group("pts") else 1.0
    if _SOLUTION.match(first) or "solution" in tags:
        return "solution", None, 1.0
    if any(_BEGIN.match(line) for line in src.splitlines()):
        return "region", None, 1.0
    return "plain", None, 1.0


def _source(cell) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def stub(code: str, indent: str = "") -> str:
    """The student stub for a piece of solution code: names kept, values ``None``.

    Parameters
    ----------
    code : str
        The solution code (dedented first).
    indent : str
        Prefix of every stub line (a region's indentation).

    Returns
    -------
    str
        One ``name = None  # your answer here`` per name a top-level assignment binds and one
        ``def f(args): return None`` per function; ``# your code here`` if there is neither
        or the code does not parse.
    """
    code = textwrap.dedent(code)
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return f"{indent}# your code here"
    lines: list[str] = []
    for node in tree.body:
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets = [node.target]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = ast.unparse(node.args)
            lines += [f"def {node.name}({args}):", "    return None  # your code here"]
            continue
        for target in targets:
            lines += [f"{n} = {STUB}" for n in _bound_names(target)
                      if f"{n} = {STUB}" not in lines]
    lines = lines or ["# your code here"]
    return "\n".join(indent + line for line in lines)


def _bound_names(target: ast.expr) -> list[str]:
    """The names an assignment target binds: ``a``, ``a, (b, *c)``; none for ``x[i] = …`` or
    ``x.a = …``, which change an object made elsewhere (stubbing ``x`` would erase it)."""
    if isinstance(target, ast.Name):
        return [target.id]
    if isinstance(target, (ast.Tuple, ast.List)):
        return [name for element in target.elts for name in _bound_names(element)]
    if isinstance(target, ast.Starred):
        return _bound_names(target.value)
    return []


def student_source(src: str, kind: str) -> str:
    """The student version of a solution or region cell's source.

    Parameters
    ----------
    src : str
        The cell's source.
    kind : {"solution", "region"}
        As :func:`cell_kind` gives it: ``"solution"`` stubs the whole cell (after its first
        line when that is the ``# SOLUTION`` marker), ``"region"`` each ``### BEGIN/END
        SOLUTION`` region.

    Returns
    -------
    str
        The source with the solution replaced by :func:`stub`.

    Raises
    ------
    ValueError
        If a region has no ``### END SOLUTION``.
    """
    if kind == "solution":
        body = src.lstrip("\n").split("\n", 1)
        if not _SOLUTION.match(body[0]):      # marked by its tag only: every line is answer
            return stub(src)
        return stub(body[1] if len(body) > 1 else "")
    out, region, indent = [], None, ""
    for line in src.split("\n"):
        if region is None and (m := _BEGIN.match(line)):
            region, indent = [], m.group("indent")
        elif region is not None and _END.match(line):
            out.append(stub("\n".join(region), indent))
            region = None
        elif region is not None:
            region.append(line)
        else:
            out.append(line)
    if region is not None:
        raise ValueError("### BEGIN SOLUTION without ### END SOLUTION")
    return "\n".join(out)


def assign_notebook(solution: Path, exercise: Path) -> None:
    """Write the student version of one solution notebook (deterministic).

    Parameters
    ----------
    solution : Path
        The solution notebook.
    exercise : Path
        The student notebook to write (its folder is made); outputs are cleared and its
        metadata names the assignment (the solution's stem).

    Raises
    ------
    ImportError
        Without nbformat (Jupyter's; not needed by the rest of labkit), saying what to install.
    """
    try:
        import nbformat
    except ImportError:
        raise ImportError("writing the student notebooks needs nbformat (Jupyter's notebook "
                          "files): pip install nbformat") from None

    nb = nbformat.read(str(solution), as_version=4)
    for i, cell in enumerate(nb.cells):
        kind, _, _ = cell_kind(cell)
        if kind in ("solution", "region"):
            cell.source = student_source(_source(cell), kind)
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
        cell.setdefault("id", f"cell-{i}")
    nb.metadata["labkit"] = {"assignment": solution.stem}
    exercise.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, str(exercise))


def assign(solutions: Path, exercises: Path) -> list[Path]:
    """Student versions of every ``*.ipynb`` in ``solutions`` written to ``exercises``.

    Parameters
    ----------
    solutions : path
        A solution notebook, or a folder of them.
    exercises : path
        The output folder (each notebook keeps its file name), or an ``.ipynb`` path for a
        single notebook.

    Returns
    -------
    list of Path
        The notebooks written.

    Raises
    ------
    ValueError
        If ``solutions`` holds no notebook, or a region is not closed.
    """
    solutions, exercises = Path(solutions), Path(exercises)
    paths = sorted(solutions.glob("*.ipynb")) if solutions.is_dir() else [solutions]
    if not paths:
        raise ValueError(f"{solutions}: no solution notebooks (*.ipynb)")
    written = []
    for path in paths:
        out = exercises / path.name if exercises.suffix != ".ipynb" else exercises
        assign_notebook(path, out)
        written.append(out)
    return written


