"""Every lesson is a pair in step (notebooks/NN_name.ipynb and .py), storing only checked outputs.

The pairing is Jupytext's (``notebooks/jupytext.toml``): JupyterLab saves both files, and
``tools/nbbuild.py`` is the post-step that runs a lesson and strips its outputs, from either
file. The tests below edit copies of lesson 01 in ``tmp_path`` to show each way an edit takes.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import urllib.request
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import nbbuild  # noqa: E402

LESSONS = nbbuild.lessons()
NOTEBOOK_DIRS = ("notebooks", "exercises", "solutions")
LESSON = "01_first_principles"
EDIT = "print('a line added')"


def test_there_are_lessons():
    assert len(LESSONS) >= 10, f"notebooks/ has {len(LESSONS)} lessons"


@pytest.mark.parametrize("py", LESSONS, ids=lambda p: p.stem)
def test_each_lesson_is_a_pair_in_step(py):
    found = nbbuild.problems(py)
    assert not found, "\n".join(found)


@pytest.mark.parametrize("py", LESSONS, ids=lambda p: p.stem)
def test_a_round_trip_leaves_the_py_byte_identical(py):
    """ipynb → py is the committed .py, byte for byte, and py → ipynb gives its cells back:
    a save in JupyterLab rewrites nothing it did not change."""
    text = py.read_text(encoding="utf-8")
    notebook = nbformat.read(py.with_suffix(".ipynb"), as_version=4)
    assert nbbuild.text_of(notebook, py) == text
    assert nbbuild.cells(nbbuild.read_source(py)) == nbbuild.cells(notebook)
    assert not text.startswith("# ---"), "no Jupytext header in a lesson's .py"


def _committed_notebooks():
    for d in NOTEBOOK_DIRS:
        yield from sorted((ROOT / d).glob("*.ipynb"))


@pytest.mark.parametrize("path", list(_committed_notebooks()), ids=lambda p: p.name)
def test_only_checked_cells_store_outputs(path):
    for i, cell in enumerate(json.loads(path.read_text())["cells"]):
        if cell["cell_type"] != "code" or not cell.get("outputs"):
            continue
        source = "".join(cell["source"])
        assert "NBVAL_CHECK_OUTPUT" in source, f"{path.name} cell {i} stores unchecked outputs"
        for out in cell["outputs"]:
            assert "image/png" not in out.get("data", {}), f"{path.name} cell {i} stores a PNG"


def test_the_lessons_are_paired_and_nothing_else():
    config = nbbuild.config(ROOT / "notebooks" / f"{LESSON}.ipynb")
    assert config.formats == ["ipynb,py:percent"]
    assert config.notebook_metadata_filter == "-all" and config.cell_metadata_filter == "-all"
    from jupytext.config import find_jupytext_configuration_file
    for folder in ("exercises", "solutions"):  # graded and handed out as notebooks alone
        found = find_jupytext_configuration_file(str(ROOT / folder))
        assert found is None or ROOT not in Path(found).resolve().parents, (folder, found)
    settings = json.loads((ROOT / "deploy/jupyter/jupyter_server_config.json").read_text())
    assert settings["ServerApp"]["jpserver_extensions"]["jupyterlab_jupytext"] is True
    assert any(line.startswith("jupytext==")
               for line in (ROOT / "environment.txt").read_text().splitlines())


# --- edits, on a copy of lesson 01 -------------------------------------------------------------

@pytest.fixture
def lesson(tmp_path) -> Path:
    """A copy of lesson 01's pair and the pairing, as in notebooks/; its .py path."""
    folder = tmp_path / "notebooks"
    folder.mkdir()
    for name in ("jupytext.toml", f"{LESSON}.py", f"{LESSON}.ipynb"):
        shutil.copy(ROOT / "notebooks" / name, folder / name)
    return folder / f"{LESSON}.py"


def _code_cell(nb, *, checked: bool) -> int:
    return next(i for i, c in enumerate(nb.cells)
                if c.cell_type == "code" and ("NBVAL_CHECK_OUTPUT" in c.source) == checked)


def _checked_outputs(ipynb: Path) -> list:
    nb = nbformat.read(ipynb, as_version=4)
    return [(c.source, c.outputs, c.execution_count) for c in nb.cells
            if c.cell_type == "code" and "NBVAL_CHECK_OUTPUT" in c.source]


def _newer(path: Path, than: Path) -> None:
    stamp = than.stat().st_mtime + 5
    os.utime(path, (stamp, stamp))


def _edit_notebook(ipynb: Path, cell: int) -> None:
    """What another Jupyter (no pairing) does: the .ipynb alone changes."""
    nb = nbformat.read(ipynb, as_version=4)
    nb.cells[cell].source += "\n" + EDIT
    nbformat.write(nb, ipynb)
    _newer(ipynb, than=ipynb.with_suffix(".py"))


def _edit_py(py: Path, after: str) -> None:
    text = py.read_text()
    assert text.count(f"\n{after}\n") == 1
    py.write_text(text.replace(f"\n{after}\n", f"\n{after}\n{EDIT}\n"))
    _newer(py, than=py.with_suffix(".ipynb"))


def test_a_notebook_edited_without_the_pairing_is_reported_with_the_command(lesson):
    ipynb = lesson.with_suffix(".ipynb")
    cell = _code_cell(nbformat.read(ipynb, as_version=4), checked=False)
    _edit_notebook(ipynb, cell)
    (problem,) = nbbuild.problems(ipynb)
    assert f"differ from cell {cell} on" in problem and "the .ipynb is newer" in problem
    assert f"python tools/nbbuild.py {ipynb}\n" in problem          # the notebook's side
    assert f"python tools/nbbuild.py {lesson}\n" in problem         # and the .py's
    assert nbbuild.main(["--check", str(lesson)]) == 1


def test_nbbuild_takes_an_edited_notebooks_cells_into_its_py(lesson):
    ipynb = lesson.with_suffix(".ipynb")
    checked = _checked_outputs(ipynb)
    _edit_notebook(ipynb, _code_cell(nbformat.read(ipynb, as_version=4), checked=False))
    assert nbbuild.main(["--no-run", str(ipynb)]) == 0
    assert f"\n{EDIT}\n" in lesson.read_text()
    assert nbbuild.problems(lesson) == []
    assert _checked_outputs(ipynb) == checked            # nbval's outputs untouched
    assert lesson.stat().st_mtime >= ipynb.stat().st_mtime   # as Jupytext's manager wants


def test_nbbuild_takes_an_edited_pys_cells_into_its_notebook(lesson):
    ipynb = lesson.with_suffix(".ipynb")
    checked = _checked_outputs(ipynb)
    _edit_py(lesson, after="use_style()")
    (problem,) = nbbuild.problems(lesson)
    assert "the .py is newer" in problem
    assert nbbuild.main(["--no-run", str(lesson)]) == 0
    assert any(EDIT in c.source for c in nbformat.read(ipynb, as_version=4).cells)
    assert nbbuild.problems(lesson) == []
    assert _checked_outputs(ipynb) == checked


@pytest.mark.parametrize("edited", ["ipynb", "py"])
def test_jupytext_sync_takes_the_newer_files_cells(lesson, edited):
    """`jupytext --sync` (README) goes either way, by the files' times."""
    ipynb = lesson.with_suffix(".ipynb")
    checked = _checked_outputs(ipynb)
    if edited == "ipynb":
        _edit_notebook(ipynb, _code_cell(nbformat.read(ipynb, as_version=4), checked=False))
    else:
        _edit_py(lesson, after="use_style()")
    done = subprocess.run([sys.executable, "-m", "jupytext", "--sync", str(ipynb)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"\n{EDIT}\n" in lesson.read_text()
    assert nbbuild.problems(lesson) == []
    assert _checked_outputs(ipynb) == checked


def test_a_checked_cell_changed_without_running_is_reported(lesson):
    """--no-run cannot make a changed checked cell's output: the pair says to run it."""
    nb = nbformat.read(lesson.with_suffix(".ipynb"), as_version=4)
    first_line = nb.cells[_code_cell(nb, checked=True)].source.split("\n")[1]
    _edit_py(lesson, after=first_line)
    assert nbbuild.main(["--no-run", str(lesson)]) == 0
    (problem,) = nbbuild.problems(lesson)
    assert "marked NBVAL_CHECK_OUTPUT but stores no output" in problem
    assert problem.endswith(f"python tools/nbbuild.py {lesson}")


def test_a_py_with_a_syntax_error_is_refused_naming_its_line(lesson, capsys):
    ipynb = lesson.with_suffix(".ipynb")
    before = ipynb.read_bytes()
    lines = lesson.read_text().split("\n")
    at = lines.index("use_style()")
    lines[at] = "use_style(("
    lesson.write_text("\n".join(lines))
    (problem,) = nbbuild.problems(lesson)
    assert problem.startswith(f"{lesson}:{at + 1}: SyntaxError: ")
    assert "fix the .py" in problem
    assert nbbuild.main([str(lesson)]) == 2           # refused before any kernel starts
    assert f"nbbuild: {lesson}:{at + 1}: SyntaxError" in capsys.readouterr().err
    assert ipynb.read_bytes() == before


def test_a_notebook_cell_that_is_not_python_leaves_the_py_alone(lesson, capsys):
    ipynb, before = lesson.with_suffix(".ipynb"), lesson.read_bytes()
    nb = nbformat.read(ipynb, as_version=4)
    nb.cells[_code_cell(nb, checked=False)].source += "\ndef broken(:"
    nbformat.write(nb, ipynb)
    assert nbbuild.main(["--no-run", str(ipynb)]) == 2
    err = capsys.readouterr().err
    assert "SyntaxError" in err and f"a code cell of {ipynb} is not Python: fix it there" in err
    assert lesson.read_bytes() == before


@pytest.mark.parametrize("missing", [".ipynb", ".py"])
def test_a_lesson_missing_one_file_says_which_command_makes_it(lesson, missing):
    lesson.with_suffix(missing).unlink()
    (problem,) = nbbuild.problems(lesson)
    other = lesson.with_suffix(".py" if missing == ".ipynb" else ".ipynb")
    assert problem == (f"{lesson.with_suffix(missing)} missing: python tools/nbbuild.py "
                       f"{other} " + ("builds it from the .py" if missing == ".ipynb"
                                      else "writes it from the notebook"))
    assert nbbuild.lessons(lesson.parent) == [lesson]    # still listed: --check reports it


def test_a_lesson_outside_the_pairing_is_refused(tmp_path):
    py = tmp_path / "lesson.py"
    py.write_text("# %%\nx = 1\n")
    (problem,) = nbbuild.problems(py)
    assert "no jupytext.toml pairs it" in problem


@pytest.mark.skipif(sys.platform == "win32",
                    reason="tools/browser.py starts JupyterLab in a POSIX process group")
def test_jupyterlab_saves_both_files_of_a_lesson(lesson, tmp_path):
    """A real JupyterLab from this environment, with the server settings make lab installs
    (deploy/jupyter/), saving a lesson as its editor does (PUT /api/contents): the .py takes
    the edit; a .py edited on disk is what JupyterLab then opens; nbbuild strips what the
    save left in the notebook."""
    import browser

    work = tmp_path / "lab"
    config = work / "jupyter-home" / "config"   # browser.lab_session's JUPYTER_CONFIG_DIR
    config.mkdir(parents=True)
    shutil.copy(ROOT / "deploy/jupyter/jupyter_server_config.json", config)
    served = work / "served"
    shutil.copytree(lesson.parent, served / "notebooks")
    py, path = served / "notebooks" / lesson.name, f"/api/contents/notebooks/{LESSON}.ipynb"
    with browser.lab_session(work) as lab:
        nb = lab.api(path)["content"]
        cell = _code_cell(nbformat.from_dict(nb), checked=False)
        nb["cells"][cell]["source"] += "\n" + EDIT
        request = urllib.request.Request(
            lab.url + path, method="PUT",
            data=json.dumps({"type": "notebook", "format": "json", "content": nb}).encode(),
            headers={"Authorization": f"token {lab.token}", "Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=60) as response:
            assert response.status == 200
        assert f"\n{EDIT}\n" in py.read_text()
        assert nbbuild.cells(nbbuild.read_source(py)) == nbbuild.cells(
            nbformat.read(py.with_suffix(".ipynb"), as_version=4))
        # the other way: the .py edited in a text editor, then the notebook opened
        py.write_text(py.read_text().replace(f"\n{EDIT}\n", "\nprint('edited as text')\n"))
        reopened = lab.api(path)["content"]["cells"][cell]["source"]
        assert reopened.endswith("print('edited as text')")
    assert "Loaded Jupytext configuration file at notebooks/jupytext.toml" in (
        work / "jupyterlab.log").read_text()
    assert any("keeps what a save in JupyterLab leaves" in p for p in nbbuild.problems(py))
    assert nbbuild.main(["--no-run", str(py)]) == 0
    assert nbbuild.problems(py) == []


GUARD = """
import pytest

@pytest.hookimpl(tryfirst=True)
def pytest_collect_file(file_path, parent):
    if file_path.suffix == ".py" and file_path.parent.name == "notebooks":
        pytest.exit(f"collected {file_path}", returncode=9)
"""


def test_pytest_collects_no_lessons_py(tmp_path):
    """notebooks/NN_name.py runs a whole lesson when imported: never collected as tests, even
    if python_files took every .py (conftest.py's collect_ignore_glob). A plugin stops the run
    at the first such file, before it is imported."""
    (tmp_path / "lesson_guard.py").write_text(GUARD)
    env = {k: v for k, v in os.environ.items() if k != "LABKIT_BUSY"}   # no busy processes
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), *filter(None, [env.get("PYTHONPATH")])])
    done = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p",
                           "lesson_guard", "-p", "no:nbval", "-p", "no:cacheprovider",
                           "-o", "python_files=*.py", "notebooks"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 5 and "no tests collected" in done.stdout, done.stdout[-2000:]
