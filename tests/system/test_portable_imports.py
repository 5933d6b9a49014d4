"""labkit imports on every OS: no module imports a POSIX-only module where Windows would fail,
and under the Windows-like Python (tests/windows_like) every module imports.

The grader's sandbox is Linux's (bubblewrap, rlimits, /proc): there, and only there, the POSIX
modules are imported inside a ``try`` whose ``except ModuleNotFoundError`` leaves the module
importable, and grading itself refuses to start with a message (``sandbox.require_linux``).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LABKIT = ROOT / "labkit"
POSIX_ONLY = {"fcntl", "termios", "tty", "pty", "resource", "grp", "pwd", "posix"}
SHIM = ROOT / "tests" / "windows_like"


def _module_level_posix_imports(path: Path) -> list[str]:
    """``file:line name`` of each POSIX-only import run when the module is imported and not
    guarded by an ``except ImportError``/``ModuleNotFoundError`` (functions are not run)."""
    found = []

    def guarded(handlers) -> bool:
        names = set()
        for h in handlers:
            for node in ast.walk(h.type) if h.type is not None else ():
                if isinstance(node, ast.Name):
                    names.add(node.id)
        return bool(names & {"ImportError", "ModuleNotFoundError"})

    def visit(body, protected: bool) -> None:
        for node in body:
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                    else [node.module or ""]
                for name in names:
                    if name.partition(".")[0] in POSIX_ONLY and not protected:
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}")
            elif isinstance(node, ast.Try):
                visit(node.body, protected or guarded(node.handlers))
                for h in node.handlers:
                    visit(h.body, protected)
                visit(node.orelse, protected)
                visit(node.finalbody, protected)
            elif isinstance(node, ast.If | ast.With):
                visit(node.body, protected)
                visit(getattr(node, "orelse", []), protected)

    visit(ast.parse(path.read_text()).body, False)
    return found


def test_no_module_imports_a_posix_only_module_unguarded():
    found = [hit for path in sorted(LABKIT.rglob("*.py"))
             for hit in _module_level_posix_imports(path)]
    assert not found, ("imports that fail on Windows (move them into the function that runs "
                       "only on POSIX, or guard them): " + ", ".join(found))


def test_the_scan_finds_a_planted_import(tmp_path):
    planted = ROOT / "labkit" / "_planted_for_test.py"
    planted.write_text("import os\nimport fcntl\ntry:\n    import tty\nexcept OSError:\n"
                       "    pass\ntry:\n    import pty\nexcept ModuleNotFoundError:\n"
                       "    pty = None\ndef f():\n    import termios\n")
    try:
        assert _module_level_posix_imports(planted) == [
            "labkit/_planted_for_test.py:2 fcntl", "labkit/_planted_for_test.py:4 tty"]
    finally:
        planted.unlink()


def test_every_module_imports_on_a_windows_like_python():
    probe = ("import importlib, json, pkgutil, labkit\n"
             "bad = {}\n"
             "for m in pkgutil.walk_packages(labkit.__path__, 'labkit.'):\n"
             "    try:\n"
             "        importlib.import_module(m.name)\n"
             "    except Exception as exc:\n"
             "        bad[m.name] = repr(exc)\n"
             "import os\n"
             "print(json.dumps({'bad': bad, 'fork': hasattr(os, 'fork')}))\n")
    env = {**os.environ, "PYTHONPATH": f"{SHIM}{os.pathsep}{ROOT}"}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["fork"] is False, "the shim did not apply"
    assert report["bad"] == {}, f"modules that do not import on Windows: {report['bad']}"


def test_grading_says_it_runs_on_linux_only_on_a_windows_like_python(tmp_path):
    env = {**os.environ, "PYTHONPATH": f"{SHIM}{os.pathsep}{ROOT}"}
    code = ("import sys\nfrom labkit.cli import main\n"
            f"sys.exit(main(['grade', 'x.ipynb', '--out', {str(tmp_path / 'g.csv')!r}]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 1, (out.stdout, out.stderr)
    assert "grading runs on Linux only" in out.stderr and "Traceback" not in out.stderr
    # while a student's own checks import and run there
    code = ("from labkit.grading import check_close, summary\n"
            "print(check_close('q1', 1.0005, 1.0, rel_tol=1e-3).correct)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("True"), out.stderr


def test_the_windows_branch_of_the_file_lock_excludes_another_process(tmp_path):
    """labkit._base.filelock's msvcrt branch (the shim's msvcrt): a second process waits for the
    first to close its file, as flock does on POSIX."""
    env = {**os.environ, "PYTHONPATH": f"{SHIM}{os.pathsep}{ROOT}"}
    code = ("import sys, time\n"
            "from labkit._base import filelock as _filelock\n"
            "assert _filelock.fcntl is None, 'not the Windows branch'\n"
            "with open(sys.argv[1], 'a') as f:\n"
            "    _filelock.lock_exclusive(f)\n"
            "    print(f'{time.time():.3f} in', flush=True)\n"
            "    time.sleep(float(sys.argv[2]))\n"
            "    print(f'{time.time():.3f} out', flush=True)\n")
    lock = str(tmp_path / "x.lock")
    first = subprocess.Popen([sys.executable, "-c", code, lock, "1.5"], env=env, cwd=ROOT,
                             stdout=subprocess.PIPE, text=True)
    assert first.stdout.readline().endswith(" in\n")  # it holds the lock
    second = subprocess.run([sys.executable, "-c", code, lock, "0"], env=env, cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    out_first = float(first.stdout.readline().split()[0])
    first.wait(60)
    assert second.returncode == 0, second.stderr
    assert float(second.stdout.split()[0]) >= out_first, "both held the lock at once"
