"""What a newcomer meets first: a light ``import labkit`` and ``labkit --help``, and the
README's library snippet doing what its comments say."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("control", "scipy.signal", "matplotlib.pyplot", "pandas", "ipywidgets")


def _heavy_modules_after(code: str) -> list[str]:
    """The heavy modules imported after ``code`` in a fresh interpreter. labkit imports them in
    the functions that use them (ARCHITECTURE.md, "Imports at the top"): in ``sys.modules``
    means imported and run."""
    probe = (f"{code}\nimport sys\n"
             f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, check=True).stdout.strip().splitlines()
    return eval(out[-1])  # a list of names printed by the probe above


def test_import_labkit_loads_nothing_heavy_until_a_name_is_used():
    assert _heavy_modules_after("import labkit") == []
    assert _heavy_modules_after("import labkit\ndir(labkit)") == []
    assert "control" in _heavy_modules_after("from labkit.controllers import PID\n"
                                             "PID(1.0, 2.0).tf()")


def test_the_rig_host_and_board_load_neither_control_nor_scipy_signal():
    """A student's rig script, ``labkit rig record`` and the rig's safety checks start in
    about 1 s instead of 3: the models and the PID they use import python-control and
    scipy.signal in the methods that need them (``speed_tf``, ``PID.tf`` …), which still work."""
    assert _heavy_modules_after("from labkit.rig import connect\n"
                                "from labkit.rig.virtual import VirtualRig\n"
                                "import labkit.rig.offline") == ["pandas"]
    code = ("from labkit.rig.virtual import VirtualRig\nimport control as ct\n"
            "model = VirtualRig().linear_model()\n"
            "assert isinstance(model, ct.TransferFunction), type(model)")
    assert {"control", "scipy.signal"} <= set(_heavy_modules_after(code))


def test_the_labkit_command_answers_help_without_the_heavy_modules():
    code = ("import contextlib, io\nfrom labkit.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass")
    assert _heavy_modules_after(code) == []


def test_import_labkit_imports_no_module_of_its_own():
    """The package's root names only its version: each name has its module's path (one public
    path per name), so ``import labkit`` loads nothing but itself."""
    probe = ("import sys, labkit\n"
             "print(sorted(m for m in sys.modules if m.startswith('labkit.')), labkit.__all__)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, check=True).stdout.strip()
    assert out == "[] ['__version__']"


def test_the_readme_library_snippet_prints_what_its_comments_promise(tmp_path):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## The library"):]
    snippet = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    run = subprocess.run([sys.executable, "-c", snippet], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300, env={"MPLBACKEND": "Agg",
                                                         "PATH": "/usr/bin:/bin"})
    assert run.returncode == 0, run.stderr
    assert "rise" in run.stdout and "overshoot" in run.stdout and "IAE" in run.stdout
    assert (tmp_path / "step.png").stat().st_size > 10_000
