"""make.py, the set-up and test commands on every OS: the Makefile and the README use it, and
its plan of each command is right for Windows, macOS and Linux."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = importlib.util.spec_from_file_location("labkit_make", ROOT / "make.py")
make = importlib.util.module_from_spec(SPEC)
sys.modules[SPEC.name] = make  # dataclasses look their module up
SPEC.loader.exec_module(make)


def test_the_makefile_runs_make_py_for_the_two_commands():
    """One way, not two: make lab and make test are make.py's lab and test."""
    text = (ROOT / "Makefile").read_text()
    for target in ("lab", "test"):
        body = text.split(f"\n{target}:", 1)[1].split("\n\n", 1)[0]
        assert f"$(MAKEPY) {target}" in body, f"make {target} does not call make.py {target}"


def test_the_readme_gives_the_two_commands_for_each_os():
    readme = (ROOT / "README.md").read_text()
    for command in ("make lab", "make test", "py -3.11 make.py lab", "py -3.11 make.py test",
                    "python3 make.py lab", "python3 make.py test"):
        assert command in readme, f"README.md does not say {command!r}"


@pytest.mark.parametrize("platform, program", [("win32", ".venv/Scripts/python.exe"),
                                               ("darwin", ".venv/bin/python"),
                                               ("linux", ".venv/bin/python")])
def test_each_os_runs_the_venvs_own_python(platform, program):
    (step,) = make.plan("test", platform=platform, jobs=3)
    assert Path(step.argv[0]) == ROOT / program
    assert step.argv[1:3] == ["-m", "pytest"] and ["-n", "3"] == step.argv[
        step.argv.index("-n"):step.argv.index("-n") + 2]
    assert step.env["LABKIT_SOURCE"] == ""      # nbval checks the recorded outputs
    # Windows has no fork: its kernels start as nbval starts them
    assert ("--fork-kernels" in step.argv) == (platform != "win32" and make.can_fork_kernels())


def test_lab_needs_allow_root_only_as_root():
    (as_root,) = make.plan("lab", is_root=True)
    (as_user,) = make.plan("lab", is_root=False)
    assert "--allow-root" in as_root.argv and "--allow-root" not in as_user.argv
    assert as_user.argv[-1] == "notebooks/"


def test_the_cpu_variants_run_only_on_x86_64():
    steps = make.plan("test-cpus", machine="x86_64")
    assert [s.env["OPENBLAS_CORETYPE"] for s in steps] == ["Nehalem", "Haswell"]
    assert all("solutions" in s.argv and "notebooks" in s.argv for s in steps)
    (arm,) = make.plan("test-cpus", machine="aarch64")
    assert "aarch64" in " ".join(arm.argv)


def test_test_all_is_every_part_in_order():
    parts = [s for name in ("test-long", "test-load", "test-sources", "test-cpus",
                            "test-windows", "test-arm64") for s in make.plan(name, jobs=2)]
    assert [s.argv for s in make.plan("test-all", jobs=2)] == [s.argv for s in parts]


def test_an_unknown_command_is_named():
    with pytest.raises(ValueError, match="unknown command 'tset'.*test"):
        make.plan("tset")
    out = subprocess.run([sys.executable, str(ROOT / "make.py"), "tset"], capture_output=True,
                         text=True, cwd=ROOT)
    assert out.returncode == 2 and "invalid choice: 'tset'" in out.stderr


def test_make_py_needs_only_the_standard_library_and_runs_on_a_windows_like_python():
    env = {**os.environ, "PYTHONPATH": str(ROOT / "tests" / "windows_like")}
    out = subprocess.run([sys.executable, "-S", str(ROOT / "make.py"), "--help"],
                         capture_output=True, text=True, cwd=ROOT, env=env)
    assert out.returncode == 0 and "test-windows" in out.stdout, out.stderr


def test_the_environment_drops_the_no_bytecode_setting(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    env = make.base_environment()
    assert env["PYTHONDONTWRITEBYTECODE"] is None and env["OPENBLAS_NUM_THREADS"] == "4"
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert make.base_environment()["OMP_NUM_THREADS"] == "1"
