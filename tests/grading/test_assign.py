"""labkit.grading's solution markers and ``labkit assign``: a solution notebook's student
version (no bubblewrap needed: nothing of a student's runs here)."""

from __future__ import annotations

import json
from pathlib import Path

from labkit import grading
from labkit.cli import main

ROOT = Path(__file__).resolve().parents[2]
SOLUTION = ROOT / "solutions" / "01_modelling.ipynb"


def _cells(path: Path) -> list[tuple[str, str]]:
    return [(c["cell_type"], "".join(c["source"])) for c in json.loads(path.read_text())["cells"]]


def test_exercises_are_in_sync_with_solutions(tmp_path, capsys):
    assert main(["assign", str(ROOT / "solutions"), str(tmp_path)]) == 0
    generated = sorted(p.name for p in tmp_path.glob("*.ipynb"))
    assert generated == sorted(p.name for p in (ROOT / "exercises").glob("*.ipynb"))
    for name in generated:
        assert _cells(tmp_path / name) == _cells(ROOT / "exercises" / name), \
            f"exercises/{name} is stale: run `labkit assign solutions/ exercises/`"
    first = (tmp_path / "01_modelling.ipynb").read_bytes()
    grading.assign(ROOT / "solutions", tmp_path)
    assert (tmp_path / "01_modelling.ipynb").read_bytes() == first  # deterministic


def test_the_student_version_keeps_checks_and_drops_answers():
    student = "\n".join(src for _, src in _cells(ROOT / "exercises" / "01_modelling.ipynb"))
    assert "dc_gain = None  # your answer here" in student
    assert "kp = None  # your answer here" in student and "ki = None" in student
    assert "ki = 20.0" not in student and "G.dcgain())\n" not in student.split("# CHECK")[0]
    assert student.count("# CHECK q") == 3


def test_stubs_keep_names_and_indentation():
    src = "x = 1\n    ### BEGIN SOLUTION\n    a, b = 2, 3\n    ### END SOLUTION\ny = a"
    assert grading.student_source(src, "region") == (
        "x = 1\n    a = None  # your answer here\n    b = None  # your answer here\ny = a")
    whole = "# SOLUTION\ndef f(x, k=2):\n    return k * x\nz: float = 1.0"
    assert grading.student_source(whole, "solution") == (
        "def f(x, k=2):\n    return None  # your code here\nz = None  # your answer here")


def test_a_stub_never_erases_an_object_its_cell_only_changes():
    """``gains[i] = …`` and ``rig.kp = …`` change objects made in earlier cells: stubbing
    ``gains``, ``i`` or ``rig`` to None would break the student's notebook from there on."""
    src = "# SOLUTION\ngains[i] = 2.0\nrig.kp = 1.0\na, (b, *c) = 1, (2, 3)\nn += 1"
    assert grading.student_source(src, "solution") == "\n".join(
        f"{name} = None  # your answer here" for name in "abcn")
    assert grading.student_source("# SOLUTION\ngains[0] = 1.0", "solution") == \
        "# your code here"


def test_a_solution_cell_marked_by_its_tag_only_loses_no_line():
    from labkit.grading import student_source

    stubbed = student_source("K = 2.0\nT = 0.5", "solution")
    assert "K = " in stubbed and "T = " in stubbed and "2.0" not in stubbed
    marked = student_source("# SOLUTION\nK = 2.0", "solution")
    assert "K = " in marked and "SOLUTION" not in marked and "2.0" not in marked
