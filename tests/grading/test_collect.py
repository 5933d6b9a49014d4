"""``labkit collect``: a class's notebooks from the students' homes into the layout ``labkit
grade`` names its rows by — and nothing a student links, swaps or inflates gets in."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

from labkit.cli import main
from labkit.grading import collect

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK = json.dumps({"cells": [], "metadata": {}, "nbformat": 4, "nbformat_minor": 5})


def _home(tmp: Path, student: str, files: dict[str, str]) -> Path:
    folder = tmp / "home" / f"jupyter-{student}" / "labkit" / "exercises"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def test_every_students_notebooks_land_in_their_folder(tmp_path):
    _home(tmp_path, "ada", {"01_modelling.ipynb": NOTEBOOK, "03_ziegler_nichols.ipynb": NOTEBOOK})
    _home(tmp_path, "bo", {"01_modelling.ipynb": NOTEBOOK + " "})
    (tmp_path / "home" / "someone-else").mkdir()          # not matched by the pattern
    got = collect(f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb",
                  tmp_path / "submissions")
    assert got.refused == []
    assert got.students == ["ada", "bo"]
    assert sorted(p.relative_to(tmp_path / "submissions").as_posix() for p in got.files) == [
        "ada/01_modelling.ipynb", "ada/03_ziegler_nichols.ipynb", "bo/01_modelling.ipynb"]
    assert (tmp_path / "submissions" / "bo" / "01_modelling.ipynb").read_text() == NOTEBOOK + " "


def test_a_linked_notebook_or_folder_is_refused_and_the_class_still_collected(tmp_path):
    solution = ROOT / "solutions" / "01_modelling.ipynb"
    _home(tmp_path, "honest", {"01_modelling.ipynb": NOTEBOOK})
    linked = _home(tmp_path, "linker", {})
    (linked / "01_modelling.ipynb").symlink_to(solution)
    folder = tmp_path / "home" / "jupyter-folder" / "labkit"
    folder.mkdir(parents=True)
    (folder / "exercises").symlink_to(ROOT / "solutions", target_is_directory=True)
    device = _home(tmp_path, "device", {})
    (device / "01_modelling.ipynb").symlink_to("/dev/zero")
    got = collect(f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/01_modelling.ipynb",
                  tmp_path / "out")
    assert got.students == ["honest"]
    reasons = dict(got.refused)
    assert len(reasons) == 3
    assert all("symbolic link" in r for r in reasons.values()), reasons
    assert not (tmp_path / "out" / "linker").exists()
    assert not (tmp_path / "out" / "folder").exists()


def test_a_huge_notebook_or_a_fifo_is_refused(tmp_path):
    big = _home(tmp_path, "big", {})
    with open(big / "01_modelling.ipynb", "wb") as f:
        f.truncate(3 * 2**20)                    # sparse: 3 MB on paper, nothing on disk
    fifo = _home(tmp_path, "fifo", {})
    os.mkfifo(fifo / "01_modelling.ipynb")       # would block a reader that waits for data
    got = collect(f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb",
                  tmp_path / "out", max_bytes=2**20)
    reasons = {Path(p).parts[-4]: r for p, r in got.refused}
    assert "larger than 1 MB" in reasons["jupyter-big"]
    assert reasons["jupyter-fifo"] == "not a regular file"
    assert got.files == []


def test_collecting_again_takes_the_late_submission(tmp_path):
    home = _home(tmp_path, "ada", {"01_modelling.ipynb": "first"})
    pattern = f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb"
    collect(pattern, tmp_path / "out")
    (home / "01_modelling.ipynb").write_text("late")
    collect(pattern, tmp_path / "out")
    assert (tmp_path / "out" / "ada" / "01_modelling.ipynb").read_text() == "late"
    assert sorted(p.name for p in (tmp_path / "out" / "ada").iterdir()) == ["01_modelling.ipynb"]


def test_the_command_says_what_it_collected_and_refused(tmp_path, capsys):
    _home(tmp_path, "ada", {"01_modelling.ipynb": NOTEBOOK})
    (_home(tmp_path, "eve", {}) / "01_modelling.ipynb").symlink_to("/etc/passwd")
    pattern = f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb"
    assert main(["collect", pattern, "--out", str(tmp_path / "out")]) == 0
    out, err = capsys.readouterr()
    assert "collected 1 notebook(s) of 1 student(s)" in out and "refused 1" in out
    assert "jupyter-eve" in err and "symbolic link" in err
    assert main(["collect", f"{tmp_path}/nowhere/{{student}}/x.ipynb"]) == 1
    assert "no file matches" in capsys.readouterr().err
    assert main(["collect", f"{tmp_path}/home/*/x.ipynb"]) == 1
    assert "labkit collect: the pattern" in capsys.readouterr().err


def test_two_files_of_one_name_are_not_collected_over_each_other(tmp_path):
    home = _home(tmp_path, "ada", {})
    for week in ("week1", "week2"):
        (home / week).mkdir()
        (home / week / "01_modelling.ipynb").write_text(week)
    got = collect(f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*/01_modelling.ipynb",
                  tmp_path / "out")
    assert (tmp_path / "out" / "ada" / "01_modelling.ipynb").read_text() == "week1"
    ((source, reason),) = got.refused
    assert "week2" in source and "week1" in reason and "same name" in reason


def test_a_full_disk_stops_with_one_line_and_leaves_no_half_copy(tmp_path, capsys, monkeypatch):
    _home(tmp_path, "ada", {"01_modelling.ipynb": NOTEBOOK})
    _home(tmp_path, "bo", {"01_modelling.ipynb": NOTEBOOK})
    real = Path.write_bytes

    def full_after_one(self, data):
        if self.parent.name == "bo":
            real(self, data[:10])                  # the disk fills while it writes
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", full_after_one)
    pattern = f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb"
    assert main(["collect", pattern, "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("labkit collect: ") and "No space left on device" in err, err
    assert (tmp_path / "out" / "ada" / "01_modelling.ipynb").read_text() == NOTEBOOK
    assert sorted(p.name for p in (tmp_path / "out" / "bo").iterdir()) == []


def test_a_name_that_would_leave_out_is_refused_and_nothing_is_written_outside(tmp_path):
    """``jupyter-..`` once wrote ``out/../01_modelling.ipynb``; a name holding a backslash or
    a newline is not one folder name either; a link planted in ``out`` leads nowhere."""
    for student in ("..", "back\\slash", "new\nline", "ada", "eve"):
        _home(tmp_path, student, {"01_modelling.ipynb": NOTEBOOK})
    out = tmp_path / "out" / "inner"
    (out / "eve").parent.mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    (out / "eve").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    got = collect(f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb", out)
    assert got.students == ["ada"]
    reasons = {Path(p).parts[-4]: r for p, r in got.refused}
    assert "'..' is not a name" in reasons["jupyter-.."], reasons
    assert "holds '\\\\'" in reasons["jupyter-back\\slash"], reasons
    assert "holds '\\n'" in reasons["jupyter-new\nline"], reasons
    assert "is a link" in reasons["jupyter-eve"] and "nothing is written outside" in \
        reasons["jupyter-eve"], reasons
    written = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.ipynb")
                     if "home" not in p.relative_to(tmp_path).parts)
    assert written == ["out/inner/ada/01_modelling.ipynb"], written


def test_a_name_is_one_nfc_path_component():
    import pytest

    from labkit.grading import student_name

    assert student_name("zoe\u0308") == "zo\u00eb" == student_name("zo\u00eb")
    for bad, says in (("a/b", "holds '/'"), ("a\\b", "holds '\\\\'"), ("a\tb", "holds '\\t'"),
                      ("..", "is not a name"), ("", "is not a name")):
        with pytest.raises(ValueError, match=says.replace("\\", "\\\\")):
            student_name(bad)


def test_names_that_normalise_alike_are_one_student_and_a_clash_is_named(tmp_path):
    """macOS writes ``zoë`` decomposed (NFD), a Linux keyboard composed (NFC): one student,
    and two files of one name from the two spellings are a conflict the output names."""
    nfc, nfd = "zo\u00eb", "zoe\u0308"
    _home(tmp_path, nfc, {"01_modelling.ipynb": "composed"})
    _home(tmp_path, nfd, {"01_modelling.ipynb": "decomposed", "03_ziegler_nichols.ipynb": "x"})
    got = collect(f"{tmp_path}/home/jupyter-{{student}}/labkit/exercises/*.ipynb",
                  tmp_path / "out")
    assert got.students == [nfc]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [nfc]
    assert sorted(p.name for p in (tmp_path / "out" / nfc).iterdir()) == [
        "01_modelling.ipynb", "03_ziegler_nichols.ipynb"]
    ((source, reason),) = got.refused
    assert "same name" in reason and "differ only in Unicode form: one student" in reason
