"""Self-checks for the exercises, ``labkit assign`` and ``labkit grade``.

A *solution* notebook (``solutions/*.ipynb``) marks its cells in one of two ways, a cell tag
or a comment on the cell's first line:

``# SOLUTION`` (tag ``solution``)
    The whole cell is the answer. In the student version every top-level assignment becomes
    ``name = None  # your answer here`` and every function keeps its signature with a
    ``return None`` body, so later cells and the checks still find the names.
``### BEGIN SOLUTION`` … ``### END SOLUTION``
    Only the region is replaced, the same way, keeping its indentation.
``# CHECK q1`` (tag ``check``, the question id on the first line)
    A check cell calling :func:`check`, :func:`check_close`, :func:`check_between`,
    :func:`check_function` or :func:`check_step_response`. Kept in the student version.
    A check cell must be self-contained (its own imports) and must compute the expected
    value from labkit (``DCMotor.preset(...).speed_tf().dcgain()``), never store it as a
    number a student could read off. ``# CHECK q3 points=2`` declares a question's points
    for when its check cannot run at all (default 1; the check call's ``points`` is used
    otherwise). One check call per question id: a re-run replaces the earlier result.

Each check accepts any answer within tolerance, answers ``None`` with "not yet answered",
never raises, prints feedback that names the measured quantity ("your gains give 54 %
overshoot; the target is under 15 %") and records (question, points, max, message) in the
module-level gradebook that :func:`summary` prints.

**The anti-tamper rule.** ``labkit grade`` ignores the check cells of a submission: it runs
the submitted notebook in a fresh kernel, then runs the ORIGINAL check cells of the solution
notebook in that kernel against the student's namespace, so editing a check cell (or its
tolerance, or the expected value) changes only what the student sees, never the grade. This
guards against edited checks and hard-coded answers, not against code written to subvert
the grader from inside the kernel (monkeypatching labkit); for that you need a sandbox.

**Moving to a full tool.** This module is the few hundred lines the course needs. For
hidden tests, manual grading of free-text answers, an LMS or a web submission flow move to:

* nbgrader: rename the markers to its own (``### BEGIN SOLUTION`` regions and the
  ``# SOLUTION`` idea are already nbgrader's; add its cell metadata with
  ``nbgrader generate_assignment``-style tags), turn each ``# CHECK`` cell into an
  autograder-tests cell whose body asserts (``assert check_close(...).correct``), and use
  ``nbgrader generate_assignment`` / ``autograde`` in place of ``labkit assign`` / ``grade``.
* otter-grader: move each ``# CHECK`` cell body into a test file ``tests/qN.py`` (OK-format)
  calling the same check functions, put the reference solution under otter's
  ``# BEGIN SOLUTION`` markers and run ``otter assign`` / ``otter grade`` (Docker sandbox).
"""

from __future__ import annotations

import ast
import csv
import json
import math
import re
import secrets
import tempfile
import textwrap
import time
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = ["Result", "check", "check_close", "check_between", "check_function",
           "check_step_response", "summary", "results", "reset", "assign", "assign_notebook",
           "grade", "grade_notebook", "write_gradebook",
           "check_model_fit", "check_cascade_step",
           "check_gains", "check_tuning"]

NOT_ANSWERED = "not yet answered"
STUB = "None  # your answer here"
_CHECK = re.compile(r"^\s*#\s*CHECK\s+(?P<qid>[\w.-]+)(?:\s+points\s*=\s*(?P<pts>[\d.]+))?",
                    re.IGNORECASE)
_SOLUTION = re.compile(r"^\s*#\s*SOLUTION\b", re.IGNORECASE)
_BEGIN = re.compile(r"^(?P<indent>\s*)###\s*BEGIN SOLUTION\s*$")
_END = re.compile(r"^\s*###\s*END SOLUTION\s*$")


# ---------------------------------------------------------------------------- checks

@dataclass
class Result:
    """One question's outcome."""

    question: str
    points: float
    max: float
    message: str

    @property
    def correct(self) -> bool:
        return self.points >= self.max

    def __str__(self) -> str:
        return f"{self.question}: {self.message} ({self.points:g}/{self.max:g})"

    def _ipython_display_(self) -> None:  # already printed by the check
        pass


GRADEBOOK: dict[str, Result] = {}


def _record(question: str, ok: bool | None, points: float, message: str) -> Result:
    result = Result(str(question), float(points) if ok else 0.0, float(points), message)
    GRADEBOOK[result.question] = result
    print(result)
    return result


def _fmt(x) -> str:
    return f"{x:.4g}" if isinstance(x, (int, float)) else repr(x)


def _number(value) -> float | None:
    """A real number from a float, an int, a 0-d/1-element array; ``None`` if not one."""
    try:
        import numpy as np

        arr = np.asarray(value, dtype=float)
        if arr.size != 1:
            return None
        x = float(arr.reshape(()))
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def check(question: str, value, expected, *, rel_tol: float = 1e-3, abs_tol: float = 0.0,
          hint: str = "", name: str = "value", unit: str = "", points: float = 1.0) -> Result:
    """Is ``value`` within ``rel_tol``/``abs_tol`` of ``expected`` (numbers or arrays)?

    The message says how far off the answer is and in which direction, not the expected value.
    """
    if value is None:
        return _record(question, None, points, NOT_ANSWERED)
    try:
        import numpy as np

        v = np.asarray(value, dtype=float)
        e = np.asarray(expected, dtype=float)
        if v.shape != e.shape and v.size != e.size:
            return _record(question, False, points,
                           f"your {name} has shape {v.shape}; it should have shape {e.shape}")
        v = v.reshape(e.shape)
    except (TypeError, ValueError):
        return _record(question, False, points,
                       f"your {name} ({type(value).__name__}) is not a number")
    if not np.all(np.isfinite(v)):
        return _record(question, False, points, f"your {name} is not finite ({_fmt(value)})")
    close = np.abs(v - e) <= np.maximum(abs_tol, rel_tol * np.abs(e))
    if np.all(close):
        return _record(question, True, points, f"correct: your {name} {_short(v)}{_u(unit)}")
    if e.size == 1:
        diff = float(v.reshape(()) - e.reshape(()))
        ref = abs(float(e.reshape(())))
        if ref:
            how = f"{100 * abs(diff) / ref:.3g} % too {'high' if diff > 0 else 'low'}"
        else:
            how = f"off by {abs(diff):.3g}{_u(unit)}"
        msg = f"your {name} is {_fmt(float(v.reshape(())))}{_u(unit)}, {how}"
    else:
        bad = int(np.size(close) - np.count_nonzero(close))
        msg = f"your {name}: {bad} of {e.size} entries are outside the tolerance"
    return _record(question, False, points, msg + (f". Hint: {hint}" if hint else ""))


def _short(v) -> str:
    return _fmt(float(v.reshape(()))) if v.size == 1 else f"(shape {v.shape})"


def _u(unit: str) -> str:
    return f" {unit}" if unit else ""


check_close = check


def check_between(question: str, value, low: float | None = None, high: float | None = None,
                  *, hint: str = "", name: str = "value", unit: str = "",
                  points: float = 1.0) -> Result:
    """Is ``low <= value <= high`` (either bound may be ``None``)?"""
    if value is None:
        return _record(question, None, points, NOT_ANSWERED)
    x = _number(value)
    if x is None:
        return _record(question, False, points, f"your {name} ({_fmt(value)}) is not a number")
    u = _u(unit)
    if low is not None and x < low:
        msg = f"your {name} is {_fmt(x)}{u}; it should be at least {_fmt(low)}{u}"
    elif high is not None and x > high:
        msg = f"your {name} is {_fmt(x)}{u}; it should be at most {_fmt(high)}{u}"
    else:
        return _record(question, True, points, f"correct: your {name} is {_fmt(x)}{u}")
    return _record(question, False, points, msg + (f". Hint: {hint}" if hint else ""))


def check_function(question: str, student_fn, reference_fn, inputs, *, rel_tol: float = 1e-6,
                   abs_tol: float = 1e-12, hint: str = "", points: float = 1.0) -> Result:
    """Does ``student_fn(x)`` match ``reference_fn(x)`` for every ``x`` in ``inputs``?

    Each input is one argument, or a tuple of arguments.
    """
    if student_fn is None:
        return _record(question, None, points, NOT_ANSWERED)
    name = getattr(student_fn, "__name__", "your function")
    if not callable(student_fn):
        return _record(question, False, points, f"{name} is not a function")
    import numpy as np

    for x in inputs:
        args = x if isinstance(x, tuple) else (x,)
        call = f"{name}({', '.join(_fmt(a) for a in args)})"
        try:
            got = student_fn(*args)
        except Exception as exc:  # the student's code: report, never raise
            return _record(question, False, points, f"{call} raised {type(exc).__name__}: {exc}")
        want = reference_fn(*args)
        if got is None:
            return _record(question, False, points, f"{call} returns None ({NOT_ANSWERED}?)")
        try:
            ok = np.allclose(np.asarray(got, float), np.asarray(want, float), rtol=rel_tol,
                             atol=abs_tol)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            return _record(question, False, points, f"{call} gives {_fmt(got)}; expected "
                           f"{_fmt(want)}" + (f". Hint: {hint}" if hint else ""))
    return _record(question, True, points, f"correct on all {len(list(inputs))} inputs")


def check_step_response(question: str, plant, kp, ki=0.0, kd=0.0, *, max_overshoot=None,
                        max_settling=None, t_end: float = 2.0, dt: float = 1e-3,
                        hint: str = "", points: float = 1.0) -> Result:
    """Simulate the unit-step loop of PID(kp, ki, kd) around ``plant``; check its metrics.

    Reports the measured overshoot (%) and 2 % settling time (s) against the targets.
    """
    if kp is None or ki is None or kd is None:
        return _record(question, None, points, NOT_ANSWERED)
    gains = [_number(g) for g in (kp, ki, kd)]
    if any(g is None for g in gains):
        return _record(question, False, points, "your gains must be numbers")
    import numpy as np

    from .controllers import PID
    from .metrics import step_metrics
    from .sim import closed_loop

    label = f"kp = {gains[0]:.4g}, ki = {gains[1]:.4g}" + (f", kd = {gains[2]:.4g}"
                                                           if gains[2] else "")
    t = np.arange(0.0, t_end + dt / 2, dt)
    try:
        resp = closed_loop(plant, PID(*gains), t, 1.0)
        m = step_metrics(resp.t, resp.y, 1.0, y_final=1.0)
    except Exception:  # unstable loops give non-finite outputs
        return _record(question, False, points, f"your gains ({label}) make the loop unstable")
    problems, measured = [], []
    if max_overshoot is not None:
        measured.append(f"{m.overshoot:.3g} % overshoot")
        if not m.overshoot < max_overshoot:
            problems.append(f"overshoot {m.overshoot:.3g} % (target under {max_overshoot:g} %)")
    if max_settling is not None:
        settled = math.isfinite(m.settling_time) and m.settling_time < t[-1] - dt
        st = f"{m.settling_time:.3g} s" if settled else f"more than {t_end:g} s"
        measured.append(f"settling in {st}")
        if not (settled and m.settling_time < max_settling):
            problems.append(f"settling time {st} (target under {max_settling:g} s)")
    if problems:
        return _record(question, False, points, f"your gains ({label}) give "
                       + " and ".join(problems) + (f". Hint: {hint}" if hint else ""))
    return _record(question, True, points, f"correct: your gains ({label}) give "
                   + " and ".join(measured))


def results() -> list[Result]:
    """The gradebook, in question order."""
    return [GRADEBOOK[q] for q in sorted(GRADEBOOK, key=_natural)]


def reset() -> None:
    """Empty the gradebook."""
    GRADEBOOK.clear()


def summary() -> float:
    """Print one line per checked question and the total; returns the points scored."""
    rows = results()
    for r in rows:
        print(f"  {r}")
    got, top = sum(r.points for r in rows), sum(r.max for r in rows)
    print(f"total: {got:g}/{top:g}")
    return got


def _natural(s: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s)]


# ---------------------------------------------------------------------------- cells

def cell_kind(cell) -> tuple[str, str | None, float]:
    """('solution'|'check'|'region'|'plain', question id, points) of a notebook cell."""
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
    """The student stub for a piece of solution code: names kept, values ``None``."""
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
            names = [n.id for n in ast.walk(target) if isinstance(n, ast.Name)]
            lines += [f"{n} = {STUB}" for n in names if f"{n} = {STUB}" not in lines]
    lines = lines or ["# your code here"]
    return "\n".join(indent + line for line in lines)


def student_source(src: str, kind: str) -> str:
    """The student version of a solution or region cell's source."""
    if kind == "solution":
        body = src.lstrip("\n").split("\n", 1)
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
    """Write the student version of one solution notebook (deterministic)."""
    import nbformat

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
    """Student versions of every ``*.ipynb`` in ``solutions`` written to ``exercises``."""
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


# ---------------------------------------------------------------------------- grading

def _checks(solution: Path) -> list[tuple[str, float, str]]:
    import nbformat

    nb = nbformat.read(str(solution), as_version=4)
    out = []
    for cell in nb.cells:
        kind, qid, pts = cell_kind(cell)
        if kind == "check":
            out.append((qid, pts, _source(cell)))
    return out


def _run_check_cell(question: str, source: str, points: float = 1.0) -> None:
    """Run one original check cell in the user namespace (called inside the kernel)."""
    import __main__

    try:
        from IPython import get_ipython

        ns = get_ipython().user_ns
    except Exception:
        ns = __main__.__dict__
    try:
        exec(compile(source, f"<check {question}>", "exec"), ns)
    except NameError as exc:
        _record(question, False, points, f"{NOT_ANSWERED}: {exc}")
    except Exception as exc:
        _record(question, False, points, f"could not check: {type(exc).__name__}: {exc}")
    if question not in GRADEBOOK:
        _record(question, False, points, "the check did not run")


def _error_note(i: int, cell) -> str | None:
    for out in cell.get("outputs", []):
        if out.get("output_type") == "error":
            return f"cell {i + 1} raised {out.get('ename')}: {out.get('evalue', '')}"[:200]
    return None


def grade_notebook(path, solution, *, timeout: float = 60.0,
                   cell_timeout: float | None = None) -> dict:
    """Grade one submission in a fresh kernel; always returns a row, never raises.

    The submission's cells run first (each answer cell for at most ``cell_timeout`` s, all of
    them for at most ``timeout`` s, in a temporary working directory), then the solution's
    original check cells (for at most ``timeout`` s). Returns ``{"scores": {q: points},
    "max": {q: max}, "notes": [...]}``.
    """
    import nbformat
    from nbclient import NotebookClient

    path, solution = Path(path), Path(solution)
    checks = _checks(solution)
    # The exercise's own cells, unchanged (the setup's `import labkit`, slow on a loaded
    # machine), have only the notebook's limit; every other cell also the per-cell one.
    given = {_source(c).strip() for c in nbformat.read(str(solution), as_version=4).cells
             if cell_kind(c)[0] == "plain"}
    row = {"scores": {q: 0.0 for q, _, _ in checks}, "max": {q: p for q, p, _ in checks},
           "notes": []}
    try:
        nb = nbformat.read(str(path), as_version=4)
    except Exception as exc:
        row["notes"].append(f"could not read the notebook: {type(exc).__name__}: {exc}"[:200])
        return row
    numbers = [n for n, c in enumerate(nb.cells) if c.get("cell_type") == "code"]
    cells = [nb.cells[n] for n in numbers]
    nonce = secrets.token_hex(8)
    tail = [nbformat.v4.new_code_cell(
        "import importlib, labkit.grading as _lg\n_lg = importlib.reload(_lg)\n_lg.reset()")]
    tail += [nbformat.v4.new_code_cell(f"_lg._run_check_cell({q!r}, {s!r}, {p!r})")
             for q, p, s in checks]
    tail.append(nbformat.v4.new_code_cell(
        f"print({nonce!r} + __import__('json').dumps(_lg._export()))"))
    run = nbformat.v4.new_notebook(cells=cells + tail)
    cell_timeout = cell_timeout or timeout
    with tempfile.TemporaryDirectory(prefix="labkit-grade-") as cwd:
        client = NotebookClient(run, timeout=cell_timeout, kernel_name="python3",
                                allow_errors=True, interrupt_on_timeout=True,
                                resources={"metadata": {"path": cwd}})
        try:
            with client.setup_kernel():
                deadline = time.monotonic() + timeout
                for i, cell in enumerate(cells):
                    left = deadline - time.monotonic()
                    if left <= 0:
                        row["notes"].append(f"time limit {timeout:g} s reached: cells from "
                                            f"{numbers[i] + 1} on were not run")
                        break
                    if cell_kind(cell)[0] == "check":
                        continue  # the grade uses the solution's checks, not these
                    per_cell = left if _source(cell).strip() in given else cell_timeout
                    client.timeout = limit = max(1, int(min(per_cell, left) + 0.999))
                    start = time.monotonic()
                    client.execute_cell(cell, i)
                    if time.monotonic() - start >= limit:
                        row["notes"].append(f"cell {numbers[i] + 1} ran longer than {limit} s: "
                                            "stopped")
                    elif note := _error_note(numbers[i], cell):
                        row["notes"].append(note)
                client.timeout = max(1, int(timeout))
                for j, cell in enumerate(tail, start=len(cells)):
                    client.execute_cell(cell, j)
                    if note := _error_note(j - len(cells), cell):
                        row["notes"].append(f"grader: {note}")
        except Exception as exc:  # dead kernel, startup failure
            row["notes"].append(f"the kernel failed: {type(exc).__name__}: {exc}"[:200])
            return row
    text = "".join(o.get("text", "") for o in tail[-1].get("outputs", [])
                   if o.get("output_type") == "stream")
    found = [line[len(nonce):] for line in text.splitlines() if line.startswith(nonce)]
    if not found:
        row["notes"].append("the checks produced no results")
        return row
    for r in json.loads(found[-1]):
        row["scores"][r["question"]] = r["points"]
        row["max"][r["question"]] = r["max"]
        if not r["points"] >= r["max"]:
            row["notes"].append(f"{r['question']}: {r['message']}")
    return row


def _export() -> list[dict]:
    return [asdict(r) for r in results()]


def _solution_for(path: Path, solutions: list[Path]) -> Path:
    if len(solutions) == 1:
        return solutions[0]
    try:
        name = json.loads(path.read_text())["metadata"]["labkit"]["assignment"]
        return next(s for s in solutions if s.stem == name)
    except Exception:
        pass
    for s in solutions:
        if s.stem in path.stem or s.stem in path.parent.name:
            return s
    raise ValueError(f"{path}: cannot tell which of {[s.name for s in solutions]} it answers")


def grade(submissions, solutions, *, timeout: float = 60.0,
          cell_timeout: float | None = None, jobs: int = 1) -> list[dict]:
    """Grade every submission; one row each, in the order given.

    Parameters
    ----------
    submissions : iterable of path
        Submitted notebooks; each is matched to its exercise by its metadata or file name.
    solutions : path
        A solution notebook, or a folder of them.
    timeout, cell_timeout : float
        Seconds for a whole submission (and again for its checks) and for one cell.
    jobs : int
        Submissions graded at once, each in its own kernel (1: one after another). More
        than the machine's cores only makes each one slower, and the time limits are
        wall-clock.

    Returns
    -------
    list of dict
        ``student``, one column per question, ``total``, ``max``, ``notes``. The student is
        the file stem (its folder when the stem is the assignment's).
    """
    from concurrent.futures import ThreadPoolExecutor

    solutions = Path(solutions)
    sols = sorted(solutions.glob("*.ipynb")) if solutions.is_dir() else [solutions]
    if not sols:
        raise ValueError(f"{solutions}: no solution notebooks (*.ipynb)")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a whole number >= 1, got {jobs!r}")

    def one(sub: Path) -> dict:
        try:
            sol = _solution_for(sub, sols)
        except ValueError as exc:  # one unreadable or unnamed file must not stop the rest
            return {"student": sub.stem, "total": 0.0, "max": 0.0,
                    "notes": f"{exc}: name the file after its exercise (e.g. "
                             f"{sols[0].name}) or keep the notebook's metadata"}
        res = grade_notebook(sub, sol, timeout=timeout, cell_timeout=cell_timeout)
        prefix = f"{sol.stem}:" if len(sols) > 1 else ""
        student = sub.parent.name if sub.stem == sol.stem and sub.parent.name else sub.stem
        row = {"student": student}
        row.update({prefix + q: res["scores"][q] for q in sorted(res["scores"], key=_natural)})
        row["total"] = sum(res["scores"].values())
        row["max"] = sum(res["max"].values())
        row["notes"] = "; ".join(res["notes"])
        return row

    # Threads are enough: each submission runs in its own kernel process.
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(one, map(Path, submissions)))


def write_gradebook(rows: list[dict], out) -> None:
    """Write the rows as CSV (columns in first-seen order)."""
    fields: list[str] = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    fields = [f for f in fields if f not in ("total", "max", "notes")] + ["total", "max", "notes"]
    with open(out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval=0)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:g}" if isinstance(v, float) else v for k, v in row.items()})


# ---------------------------------------------------------------------------- checks for
# exercises 05 (NPID) and 06 (rig data): an identified model's fit, a cascade's step

def check_model_fit(question: str, model, data, *, min_fit: float, name: str = "model",
                    what: str = "the recording", hint: str = "",
                    points: float = 1.0) -> Result:
    """Does ``model.simulate(data)`` (free run) fit ``data.y`` by at least ``min_fit`` %?

    Parameters
    ----------
    question : str
        Question id.
    model : labkit.identify.Model or None
        The student's model: anything with ``simulate(data)`` returning one output per sample.
    data : labkit.data.Dataset
        The record the model must predict (not necessarily the one it was identified from).
    min_fit : float
        Lowest accepted fit (%), System Identification Toolbox definition
        (:func:`labkit.identify.fit_percent`: 100 is perfect, 0 no better than the mean).
    name, what : str
        How the message names the model and the record.
    hint : str
        Appended to a miss.
    points : float
        Points for a pass.

    Returns
    -------
    Result
        The message gives the measured fit (%) and the target.
    """
    if model is None:
        return _record(question, None, points, NOT_ANSWERED)
    simulate = getattr(model, "simulate", None)
    if not callable(simulate):
        return _record(question, False, points, f"your {name} ({type(model).__name__}) has no "
                       "simulate(data): identify it with labkit.identify (arx, tfest, fit_fopdt …)")
    import numpy as np

    from .identify import fit_percent

    try:
        y_hat = np.asarray(simulate(data), dtype=float).ravel()
        y = np.asarray(data.y, dtype=float)
        if y_hat.shape != y.shape:
            return _record(question, False, points, f"your {name} gives {y_hat.size} samples "
                           f"for {what}, which has {y.size}")
        if not np.all(np.isfinite(y_hat)):
            return _record(question, False, points, f"your {name}'s prediction of {what} is not "
                           "finite (is the model unstable?)")
        fit = fit_percent(y, y_hat)
    except Exception as exc:  # the student's model: report, never raise
        return _record(question, False, points, f"your {name} could not simulate {what}: "
                       f"{type(exc).__name__}: {exc}"[:300])
    if fit >= min_fit:
        return _record(question, True, points, f"correct: your {name} predicts {what} with "
                       f"{fit:.1f} % fit (target at least {min_fit:g} %)")
    return _record(question, False, points, f"your {name} predicts {what} with {fit:.1f} % fit; "
                   f"the target is at least {min_fit:g} %" + (f". Hint: {hint}" if hint else ""))


def check_cascade_step(question: str, cascade, servo, baseline, *, r: float, t_end: float,
                       faster_by: float = 0.0, max_overshoot: float | None = None,
                       same_linear_part: bool = False, name: str = "cascade",
                       baseline_name: str = "baseline", hint: str = "",
                       points: float = 1.0) -> Result:
    """Does ``cascade`` settle a position step faster than ``baseline``, within an overshoot?

    Both cascades move the lead-screw table by ``r`` inches (:func:`labkit.cascade.
    simulate_cascade`, ``t_end`` s at the cascade's own sample time); settling is the 2 % band
    around the reference ``r``, overshoot is measured against ``r``.

    Parameters
    ----------
    question : str
        Question id.
    cascade : labkit.cascade.Cascade or None
        The student's cascade.
    servo : labkit.models.LeadScrewServo
        The plant.
    baseline : labkit.cascade.Cascade
        The cascade to beat.
    r : float
        Step size (in).
    t_end : float
        Record length (s).
    faster_by : float
        Required fractional reduction of the settling time (0.1: at least 10 % faster).
    max_overshoot : float, optional
        Highest accepted overshoot (%).
    same_linear_part : bool
        The student may change only the NPID rates and bands: kp, ki, kd, N, Ts and limits of
        both loops must equal the baseline's.
    name, baseline_name : str
        How the message names the two cascades.
    hint : str
        Appended to a miss.
    points : float
        Points for a pass.

    Returns
    -------
    Result
        The message gives both settling times (s), the speed-up (%) and the overshoot (%).
    """
    if cascade is None:
        return _record(question, None, points, NOT_ANSWERED)
    import numpy as np

    from .cascade import Cascade, simulate_cascade
    from .metrics import step_metrics

    if not isinstance(cascade, Cascade):
        return _record(question, False, points, f"your {name} is a {type(cascade).__name__}, "
                       "not a labkit Cascade(outer, inner)")
    if same_linear_part:
        for loop in ("outer", "inner"):
            mine, theirs = (_linear_part(getattr(c, loop)) for c in (cascade, baseline))
            if mine != theirs:
                return _record(question, False, points, f"the linear part of your {name}'s "
                               f"{loop} loop is {mine}; keep the {baseline_name}'s {theirs} "
                               "and change only the nonlinear rates w and the band e_max")

    def settle(c):
        t = np.arange(0.0, t_end + c.Ts / 2, c.Ts)
        resp = simulate_cascade(servo, c, t, r)
        if not resp.stable:
            return None, None, resp.message
        m = step_metrics(resp.t, resp.y, resp.r, y_final=r, y0=0.0)
        settled = math.isfinite(m.settling_time) and m.settling_time < t[-1] - c.Ts
        return (m.settling_time if settled else math.inf), m.overshoot, ""

    try:
        base_time, _, _ = settle(baseline)
        my_time, overshoot, why = settle(cascade)
    except Exception as exc:  # the student's controllers: report, never raise
        return _record(question, False, points, f"could not simulate your {name}: "
                       f"{type(exc).__name__}: {exc}"[:300])
    if my_time is None:
        return _record(question, False, points, f"your {name} makes the loop unstable ({why})")
    target = (1.0 - faster_by) * base_time
    problems = []
    if math.isinf(my_time):
        problems.append(f"does not settle within {t_end:g} s")
        measured = "never settles"
    else:
        gain = 100.0 * (1.0 - my_time / base_time)
        measured = (f"settles in {my_time:.3g} s, {abs(gain):.3g} % "
                    f"{'faster' if gain >= 0 else 'slower'} than the {baseline_name} "
                    f"({base_time:.3g} s)")
        if not my_time <= target:
            problems.append(f"{measured}; the target is at least {100 * faster_by:g} % faster "
                            f"(under {target:.3g} s)")
    if max_overshoot is not None and not overshoot < max_overshoot:
        problems.append(f"overshoots by {overshoot:.1f} %; the target is under "
                        f"{max_overshoot:g} %")
    if problems:
        return _record(question, False, points, f"your {name} " + " and ".join(problems)
                       + (f". Hint: {hint}" if hint else ""))
    over = f" with {overshoot:.1f} % overshoot" if max_overshoot is not None else ""
    return _record(question, True, points, f"correct: your {name} {measured}{over}")


def _linear_part(controller):
    """The :class:`PID` of a PID or NPID (the NPID with every rate w set to 0)."""
    return controller.linear() if hasattr(controller, "linear") else controller


# ---------------------------------------------------------------------------- checks for
# exercises 02–04 (identification, Ziegler–Nichols, GA/HS): gains against a rule, a tuned loop

_GAIN_NAMES = ("kp", "ki", "kd")


def _gain_values(gains, names) -> tuple[list[float] | None, str]:
    """``(values, "")`` of the gains named ``names``, or ``(None, why not)``.

    Takes an optimiser's result (its ``.x``), a :class:`~labkit.controllers.PID` (its
    ``.gains``, picked by name), :class:`~labkit.tuning.PIDGains` or any sequence of numbers.
    """
    if hasattr(gains, "x"):
        gains = gains.x
    elif hasattr(gains, "gains") and not isinstance(gains, (list, tuple)):
        by_name = dict(zip(_GAIN_NAMES, gains.gains, strict=False))
        gains = [by_name.get(n, 0.0) for n in names]
    try:
        import numpy as np

        values = np.asarray(gains, dtype=float).ravel()
    except (TypeError, ValueError):
        return None, f"your gains ({_fmt(gains)}) are not numbers"
    if values.size != len(names):
        return None, (f"your gains have {values.size} value{'s' * (values.size != 1)}; "
                      f"give {len(names)}: {', '.join(names)}")
    if not np.all(np.isfinite(values)):
        return None, f"your gains are not all finite ({_fmt(list(values))})"
    return [float(v) for v in values], ""


def _gain_label(names, values) -> str:
    return ", ".join(f"{n} = {v:.4g}" for n, v in zip(names, values, strict=True))


def check_gains(question: str, gains, expected, *, rel_tol: float = 0.01,
                abs_tol: float = 1e-9, names=_GAIN_NAMES, what: str = "", hint: str = "",
                points: float = 1.0) -> Result:
    """Are controller gains within tolerance of the ones a rule gives, gain by gain?

    Parameters
    ----------
    question : str
        Question id.
    gains : sequence of float, PIDGains, PID, OptimResult or None
        The student's gains, in the order of ``names`` (a PID gives its own).
    expected : sequence of float
        The rule's gains, same order and units (e.g. kp in V per rad/s, ki in V/rad,
        kd in V·s²/rad).
    rel_tol, abs_tol : float
        Accepted error of each gain: ``max(abs_tol, rel_tol·|expected|)``.
    names : sequence of str
        The gains' names, for the message.
    what : str
        What the expected gains are ("the classic Ziegler–Nichols PID of your Ku and Tu").
    hint : str
        Appended to a miss.
    points : float
        Points for a pass.

    Returns
    -------
    Result
        A miss names each wrong gain, its value and how far (%) and which way it is off,
        not the expected value.
    """
    names = tuple(names)
    if gains is None:
        return _record(question, None, points, NOT_ANSWERED)
    values, why = _gain_values(gains, names)
    if values is None:
        return _record(question, False, points, why)
    wrong = []
    for name, got, want in zip(names, values, expected, strict=True):
        want = float(want)
        if abs(got - want) <= max(abs_tol, rel_tol * abs(want)):
            continue
        if want == 0:
            wrong.append(f"your {name} is {got:.4g}; it should be 0")
        else:
            off = 100 * abs(got - want) / abs(want)
            wrong.append(f"your {name} is {got:.4g}, {off:.3g} % too "
                         f"{'high' if got > want else 'low'}")
    label = _gain_label(names, values)
    if wrong:
        tail = f" for {what}" if what else ""
        return _record(question, False, points, "; ".join(wrong) + tail
                       + (f". Hint: {hint}" if hint else ""))
    return _record(question, True, points, f"correct: your gains ({label})"
                   + (f" are {what}" if what else ""))


def check_tuning(question: str, gains, objective, *, max_overshoot: float | None = None,
                 max_settling: float | None = None, best_cost: float | None = None,
                 within: float = 0.25, budget: int | None = None, hint: str = "",
                 points: float = 1.0) -> Result:
    """Do PID gains meet a step-response spec and/or come close enough to the best cost?

    The gains run in the loop that ``objective`` (from :func:`labkit.tuning.pid_objective`)
    describes — its plant, controller template (derivative filter, sample time, limits),
    time grid and reference — so the spec is checked on exactly the problem the student
    was given.

    Parameters
    ----------
    question : str
        Question id.
    gains : OptimResult, sequence of float, PIDGains, PID or None
        The student's gains, one per ``objective.names`` (kp, ki, kd for a PID). An
        optimiser's result also brings its number of evaluations, for ``budget``.
    objective : labkit.tuning.Objective
        The loop and the cost (IAE, ISE, ITAE or eq. 20) it is scored with.
    max_overshoot : float, optional
        Overshoot (%) must be below this (overshoot against the reference's final value).
    max_settling : float, optional
        2 % settling time (s) must be below this.
    best_cost : float, optional
        The best known cost of ``objective`` (computed by the check, e.g. by a local
        search from a rule's gains); the gains' cost must be at most ``(1 + within)``
        times it.
    within : float
        Accepted excess over ``best_cost`` as a fraction (0.25: at most 25 % above).
    budget : int, optional
        Most objective evaluations the search may use; ``gains`` must then be an
        optimiser's result (with ``.evaluations``).
    hint : str
        Appended to a miss.
    points : float
        Points for a pass.

    Returns
    -------
    Result
        The message gives what was measured — overshoot (%), settling time (s), the cost
        and its excess over the best (%), the evaluations used — against each target.
    """
    if gains is None:
        return _record(question, None, points, NOT_ANSWERED)
    names = tuple(objective.names)
    values, why = _gain_values(gains, names)
    if values is None:
        return _record(question, False, points, why)
    label = f"your gains ({_gain_label(names, values)})"
    problems, measured, search = [], [], ""
    if budget is not None:
        used = _number(getattr(gains, "evaluations", None))
        if used is None:
            return _record(question, False, points, f"{label} do not say how many evaluations "
                           "found them: store the result of labkit's ga(...) or "
                           "harmony_search(...) itself")
        search = f"found with {used:g} objective evaluations"
        if not used <= budget:
            search += f" (budget {budget:g})"
    try:
        import numpy as np

        evaluation = objective.evaluate(np.asarray([values]))
        status = str(evaluation.status[0])
        response = evaluation.batch.response(0)
        if status != "unstable":
            m = response.metrics(y_final=float(response.r[-1]))
    except Exception as exc:  # the student's gains: report, never raise
        return _record(question, False, points, f"could not simulate {label}: "
                       f"{type(exc).__name__}: {exc}"[:300])
    if status == "unstable":
        return _record(question, False, points, f"{label} make the loop unstable"
                       + (f". Hint: {hint}" if hint else ""))
    t = response.t
    t_end = float(t[-1] - t[0])
    if max_overshoot is not None:
        measured.append(f"{m.overshoot:.3g} % overshoot")
        if not m.overshoot < max_overshoot:
            problems.append(f"overshoot {m.overshoot:.3g} % (target under {max_overshoot:g} %)")
    if max_settling is not None:
        settled = math.isfinite(m.settling_time) and m.settling_time < t[-1] - (t[1] - t[0])
        st = f"{m.settling_time:.3g} s" if settled else f"more than {t_end:g} s"
        measured.append(f"settling in {st}")
        if not (settled and m.settling_time < max_settling):
            problems.append(f"settling time {st} (target under {max_settling:g} s)")
    if best_cost is not None:
        cost_name = "eq. 20 cost" if objective.cost == "eq20" else objective.cost.upper()
        if status != "ok":
            problems.append(f"a loop that does not settle within {t_end:g} s (no {cost_name})")
        else:
            cost = float(evaluation.cost[0])
            excess = 100.0 * (cost / best_cost - 1.0)
            where = (f"{excess:.3g} % above" if excess >= 0 else f"{-excess:.3g} % below")
            text = f"{cost_name} {cost:.4g}, {where} the best known {best_cost:.4g}"
            measured.insert(0, text)
            if not cost <= (1.0 + within) * best_cost:
                problems.insert(0, f"{text} (target at most {100 * within:g} % above)")
    over_budget = budget is not None and not used <= budget
    if problems or over_budget:
        parts = [f"give {' and '.join(problems)}"] if problems else []
        parts += [f"were {search}"] if over_budget else []
        return _record(question, False, points, f"{label} " + " and ".join(parts)
                       + (f". Hint: {hint}" if hint else ""))
    return _record(question, True, points, f"correct: {label} give " + ", ".join(measured)
                   + (f", {search}" if search else ""))
