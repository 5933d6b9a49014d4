"""``labkit grade``: one batch of submissions, each in a sandbox (the markers and ``labkit
assign`` are test_assign.py's, the check functions test_checks.py's)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from conftest import needs_grader
from labkit import grading
from labkit.cli import main

pytestmark = needs_grader  # grading refuses without bubblewrap: skipped, saying so

ROOT = Path(__file__).resolve().parents[2]
SOLUTION = ROOT / "solutions" / "01_modelling.ipynb"


# ---------------------------------------------------------------------------- grade

def _submission(tmp: Path, name: str, edits: dict[str, str] | None = None,
                keep=lambda cell: True) -> Path:
    nb = json.loads(SOLUTION.read_text())
    nb["cells"] = [c for c in nb["cells"] if keep(c)]
    for cell in nb["cells"]:
        if cell["id"] in (edits or {}):
            cell["source"] = edits[cell["id"]]
    path = tmp / f"{name}.ipynb"
    path.write_text(json.dumps(nb))
    return path


@pytest.fixture(scope="module")
def gradebook(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("submissions")
    (tmp / "empty.ipynb").write_bytes((ROOT / "exercises" / "01_modelling.ipynb").read_bytes())
    sol = {c["id"]: "".join(c["source"]) for c in json.loads(SOLUTION.read_text())["cells"]}
    subs = [
        _submission(tmp, "reference"),
        tmp / "empty.ipynb",
        # wrong q1 and q3, and a check cell edited to pass anything: the grade ignores it
        _submission(tmp, "wrong", {
            "q1-answer": sol["q1-answer"].replace("float(G.dcgain())", "1.2"),
            "q1-check": "from labkit.grading import check_close\n"
                        "check_close('q1', dc_gain, dc_gain)",
            "q3-answer": "kp = 5.0\nki = 200.0"}),
        _submission(tmp, "raises", {"q2-answer": "raise RuntimeError('boom')"}),
        _submission(tmp, "loops", {"q3-answer": "while True:\n    pass"}),
        _submission(tmp, "deleted", keep=lambda c: c["cell_type"] == "markdown"),
    ]
    (tmp / "corrupt.ipynb").write_text("{ not json")
    subs.append(tmp / "corrupt.ipynb")
    out = tmp / "gradebook.csv"
    # One solution given: these submissions (a copy of it, a corrupt file) carry no metadata
    # saying which exercise they answer. "loops" burns its cell's whole share, so the share is
    # small (exercise 01's costliest honest cell takes under 1 s of CPU). One job: a second
    # warm sandbox would cost its start-up (≈ 3.5 s of CPU) for three cheap submissions (two
    # jobs are graded in test_exercises and the hostile batch).
    assert main(["grade", *map(str, subs), "--solutions", str(SOLUTION),
                 "--out", str(out), "--cpu", "30", "--cell-cpu", "3", "--jobs", "1"]) == 0
    with open(out, newline="") as f:
        return {row["student"]: row for row in csv.DictReader(f)}


def _points(row) -> tuple[float, ...]:
    return tuple(float(row[q]) for q in ("q1", "q2", "q3", "total"))


def _assert_points(row, expected: tuple) -> None:
    """The row's points, or a failure that says why it has others (a time limit, a crash)."""
    assert _points(row) == expected, (f"{row['student']} got {_points(row)}, expected "
                                      f"{expected}; the grader's notes: {row['notes'] or 'none'}")


def test_every_submission_gets_a_row(gradebook):
    assert sorted(gradebook) == ["corrupt", "deleted", "empty", "loops", "raises", "reference",
                                 "wrong"]
    assert all(row["max"] == "3" for row in gradebook.values())


def test_reference_gets_full_marks_and_empty_gets_zero(gradebook):
    _assert_points(gradebook["reference"], (1, 1, 1, 3))
    assert gradebook["reference"]["notes"] == ""
    _assert_points(gradebook["empty"], (0, 0, 0, 0))
    assert gradebook["empty"]["notes"].count("not yet answered") == 3


def test_wrong_answers_get_partial_marks_naming_what_was_measured(gradebook):
    row = gradebook["wrong"]
    _assert_points(row, (0, 1, 0, 1))
    assert "DC gain is 1.2" in row["notes"] and "too high" in row["notes"]
    assert "overshoot 53.5 %" in row["notes"]


def test_crashes_loops_and_deleted_cells_still_get_rows(gradebook):
    _assert_points(gradebook["raises"], (1, 0, 1, 2))
    assert "cell 7 raised RuntimeError: boom" in gradebook["raises"]["notes"]
    assert "e_ss" in gradebook["raises"]["notes"]
    _assert_points(gradebook["loops"], (1, 1, 0, 2))
    assert "cell 10 used its 3 s of CPU: stopped" in gradebook["loops"]["notes"]
    _assert_points(gradebook["deleted"], (0, 0, 0, 0))
    assert "dc_gain" in gradebook["deleted"]["notes"]
    _assert_points(gradebook["corrupt"], (0, 0, 0, 0))
    assert "could not read" in gradebook["corrupt"]["notes"]


def test_a_submission_that_matches_no_exercise_gets_a_row_and_the_rest_are_graded(tmp_path):
    (tmp_path / "mystery.ipynb").write_text("{ not json")
    (tmp_path / "also-mystery.ipynb").write_text(json.dumps({"cells": [], "metadata": {}}))
    rows = grading.grade([tmp_path / "mystery.ipynb", tmp_path / "also-mystery.ipynb"],
                         ROOT / "solutions")
    assert [r["student"] for r in rows] == ["mystery", "also-mystery"]
    assert all(r["total"] == 0 and "cannot tell which" in r["notes"] for r in rows)
    with pytest.raises(ValueError, match="jobs must be a whole number >= 1"):
        grading.grade([tmp_path / "mystery.ipynb"], ROOT / "solutions", jobs=0)


@pytest.mark.parametrize("flag, value, says", [
    ("--cell-cpu", "nan", "cell_cpu must be finite, got nan"),
    ("--cell-cpu", "0", "cell_cpu must be > 0, got 0.0"),
    ("--cpu", "-5", "the sandbox's limits: cpu_seconds must be > 0, got -5.0"),
    ("--wall", "inf", "the sandbox's limits: wall_seconds must be finite, got inf"),
    ("--memory", "0", "the sandbox's limits: memory_bytes must be > 0, got 0.0")])
def test_a_limit_that_is_no_positive_number_is_refused_before_any_grading(
        tmp_path, capsys, flag, value, says):
    """A typo in a limit once graded every honest submission 0 (a NaN share, a negative CPU
    limit): now one line names the limit, nothing is graded and no gradebook is written."""
    out = tmp_path / "gradebook.csv"
    assert main(["grade", str(SOLUTION), "--solutions", str(SOLUTION), "--out", str(out),
                 flag, value]) == 1
    assert capsys.readouterr().err == f"labkit grade: {says}\n"
    assert not out.exists()


def test_a_file_name_matches_the_most_specific_exercise(tmp_path):
    """"ex10_alice" answers ex10, not ex1, whatever order the solutions come in."""
    from labkit.grading._batch import _match

    class Sol:
        def __init__(self, stem):
            self.stem, self.path = stem, Path(f"{stem}.ipynb")

    sols = [Sol("ex1"), Sol("ex10")]
    for order in (sols, sols[::-1]):
        sub = tmp_path / "ex10_alice.ipynb"
        sub.write_text("{}")
        own, flag = _match(sub, order)
        assert own.stem == "ex10" and flag == ""


# ---------------------------------------------------------------------------- no unsafe mode

def _without_bwrap(tmp_path, monkeypatch) -> None:
    """A PATH with no bwrap on it: what an instructor's laptop without bubblewrap looks like."""
    empty = tmp_path / "bin-without-bwrap"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))


def test_without_bubblewrap_grading_is_refused_saying_what_to_install(tmp_path, capsys,
                                                                        monkeypatch):
    from labkit.grading import sandbox
    _without_bwrap(tmp_path, monkeypatch)
    out = tmp_path / "gradebook.csv"
    assert main(["grade", str(SOLUTION), "--solutions", str(SOLUTION), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("labkit grade: bubblewrap (bwrap) is not "
                                                   "installed here"), err
    for says in ("sudo apt-get install bubblewrap", "Debian, Ubuntu", "Fedora: sudo dnf install "
                 "bubblewrap", "on macOS or Windows grade on the class's hub or in a Linux "
                 "container", "pass --no-sandbox"):
        assert says in err, (says, err)
    assert not out.exists()
    # the Python API is as safe by default, one submission or a batch
    with pytest.raises(RuntimeError, match="is not installed here"):
        grading.grade([SOLUTION], SOLUTION)
    row = grading.grade_notebook(SOLUTION, SOLUTION)
    assert row["failure"] and "is not installed here" in row["notes"][0]
    # installed but unusable (a container that forbids its namespaces): said so
    monkeypatch.undo()
    monkeypatch.setattr(sandbox, "_bwrap_works", lambda: False)
    assert main(["grade", str(SOLUTION), "--solutions", str(SOLUTION), "--out", str(out)]) == 1
    assert "is installed but cannot make its namespaces here" in capsys.readouterr().err


def test_no_sandbox_never_runs_the_students_code_as_root(tmp_path, capsys, monkeypatch):
    from labkit.grading import sandbox
    _without_bwrap(tmp_path, monkeypatch)
    monkeypatch.setattr(sandbox.os, "geteuid", lambda: 0)
    monkeypatch.setattr(sandbox, "_python_runs_as_another_user", lambda: False)
    out = tmp_path / "gradebook.csv"
    assert main(["grade", str(SOLUTION), "--solutions", str(SOLUTION), "--out", str(out),
                 "--no-sandbox"]) == 1
    err = capsys.readouterr().err
    assert "this grader runs as root: it will not run the students' code as root" in err, err
    assert "Install bubblewrap" in err and err.count("\n") == 1 and not out.exists()


def test_no_sandbox_says_so_in_every_row_and_leaves_no_process_behind(tmp_path, capsys,
                                                                      monkeypatch):
    """``--no-sandbox`` as an ordinary user: graded, every row's protection and the summary
    say there was no sandbox, and a process a submission detached (setsid, a double fork)
    dies with its submission's grading instead of writing a file later."""
    import os
    import time

    _without_bwrap(tmp_path, monkeypatch)
    monkeypatch.setattr(os, "geteuid", lambda: 1000)     # an instructor's own account
    escaped = [tmp_path / "escaped-popen.txt", tmp_path / "escaped-fork.txt"]
    out, over = tmp_path / "gradebook.csv", tmp_path / "grading-over"
    # Each detached process writes its file once the test says the grading is over (or after
    # 60 s): one that outlived its submission's grading always leaves a file, however slowly
    # a busy machine grades (a fixed 3 s sleep raced the grading itself).
    wait = f"for i in $(seq 600); do [ -e {over} ] && break; sleep 0.1; done"
    daemon = ("import os, subprocess, time\n"
              f"subprocess.Popen(['sh', '-c', '{wait}; echo late > {escaped[0]}'], "
              "start_new_session=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, "
              "stderr=subprocess.DEVNULL)\n"
              "if os.fork() == 0:\n"
              "    os.setsid()\n"
              "    if os.fork() == 0:\n"
              "        for _ in range(600):\n"
              f"            if os.path.exists({str(over)!r}):\n"
              "                break\n"
              "            time.sleep(0.1)\n"
              f"        open({str(escaped[1])!r}, 'w').write('late')\n"
              "    os._exit(0)\n"
              "time.sleep(0.5)\n")
    subs = [_submission(tmp_path, "daemon", {"setup": daemon}), _submission(tmp_path, "honest")]
    assert main(["grade", *map(str, subs), "--solutions", str(SOLUTION), "--out", str(out),
                 "--no-sandbox", "--cpu", "60", "--cell-cpu", "20"]) == 0
    said = capsys.readouterr().out
    assert "grading 2 submission(s) WITHOUT A SANDBOX (--no-sandbox: rlimits only;" in said
    assert "; graded WITHOUT A SANDBOX" in said
    with open(out, newline="") as f:
        rows = {row["student"]: row for row in csv.DictReader(f)}
    assert {row["protection"] for row in rows.values()} == {"NO SANDBOX: rlimits only"}
    _assert_points(rows["honest"], (1, 1, 1, 3))
    over.touch()
    time.sleep(2)   # a detached process left alive would write within 0.1 s
    assert not [p.name for p in escaped if p.exists()]


def test_when_the_graders_own_machinery_fails_the_row_says_so_and_the_command_exits_1(
        tmp_path, capsys, monkeypatch):
    """A sandbox that cannot start its Python (here: bubblewrap given no interpreter to bind)
    is no student's doing: no row gets 0 for it silently."""
    from labkit.grading import sandbox
    if sandbox.protection_available() != "bubblewrap":
        pytest.skip("bubblewrap is not usable here (apt-get install bubblewrap)")
    monkeypatch.setattr(sandbox, "_python_paths", lambda: [])
    sub = _submission(tmp_path, "honest")
    out = tmp_path / "gradebook.csv"
    assert main(["grade", str(sub), "--solutions", str(SOLUTION), "--out", str(out)]) == 1
    captured = capsys.readouterr()
    assert "honest: not graded (grader failure)" in captured.out
    assert "labkit grade: the grader itself failed on 1 submission(s)" in captured.err
    with open(out, newline="") as f:
        [row] = csv.DictReader(f)
    assert row["notes"].startswith("grader failure: the grading sandbox did not start"), row
    assert row["total"] == "" and row["q1"] == ""
    [cold] = grading.grade([sub], SOLUTION, warm=False)   # a sandbox per submission
    assert grading.failed(cold) and "never reached the submission's first cell" in \
        cold["notes"], cold
