"""What a newcomer meets first: a light ``import labkit`` and ``labkit --help``, and the
README's library snippet doing what its comments say."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("control", "scipy.signal", "matplotlib.pyplot", "pandas", "ipywidgets")


def _heavy_modules_after(code: str, heavy: tuple[str, ...] = HEAVY) -> list[str]:
    """The heavy modules imported after ``code`` in a fresh interpreter. labkit imports them in
    the functions that use them (ARCHITECTURE.md, "Imports at the top"): in ``sys.modules``
    means imported and run."""
    probe = (f"{code}\nimport sys\n"
             f"print(sorted(m for m in {heavy!r} if m in sys.modules))")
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


def test_a_first_closed_loop_simulation_loads_no_heavy_module():
    """A loop of a DCMotor, one at a time, as a batch of gain sets or with an NPID, and its
    step metrics, need no control object: python-control (about 1 s to import, scipy.signal
    and matplotlib with it) is imported only where a transfer function is built. Before: 1.6 s
    for ``from labkit.sim import closed_loop_batch``, all of it python-control's import.

    Nor any scipy: the preset's own loop (dead zone, friction, 12 V limit; the "labkit,
    friction" row of benchmarks/bench_first_use.py) steps the motor by the ZOH of one matrix,
    numpy's exponential as a batch's. scipy.linalg's import alone was 0.26 s of its 0.58 s."""
    code = ("import numpy as np\nfrom labkit.sim import closed_loop, closed_loop_batch\n"
            "from labkit.models import DCMotor\nfrom labkit.controllers import NPID, PID\n"
            "m = DCMotor.preset('lab_pmdc_12v')\nt = np.arange(0.0, 0.5, 1e-3)\n"
            "r = closed_loop(m, PID(0.02, 1.0, Ts=1e-3), t, r=100.0)\n"
            "assert np.isfinite(r.metrics().rise_time), r.metrics()\n"
            "b = closed_loop_batch(m.linear(), PID(0.0), [[0.02, 1.0, 0.0], [0.05, 2.0, 0.0]], t)\n"
            "assert b.y.shape == (2, t.size) and np.isfinite(b.y).all()\n"
            "closed_loop_batch(m, NPID(0.02, 1.0, 0.0, e_max=100.0, Ts=1e-3),\n"
            "                  [[0.02, 1.0, 0.0]], t)")
    assert _heavy_modules_after(code, HEAVY + ("scipy",)) == []
    # The linear loop of the continuous PID (the exact path) needs no scipy either: 0.26 s
    # from interpreter start to the response here, against 0.45 s with scipy.linalg's import.
    linear = ("import numpy as np\nfrom labkit.sim import closed_loop\n"
              "from labkit.models import DCMotor\nfrom labkit.controllers import PID\n"
              "closed_loop(DCMotor.preset('lab_pmdc_12v').linear(), PID(0.02, 1.0),\n"
              "            np.arange(0.0, 0.5, 1e-3), r=100.0).metrics()")
    assert _heavy_modules_after(linear, ("scipy", "control")) == []
    # and the same loop reached through python-control still is one (the lazy path's other side)
    code = ("import numpy as np, control as ct\nfrom labkit.sim import closed_loop\n"
            "from labkit.models import DCMotor\nfrom labkit.controllers import PID\n"
            "t = np.arange(0.0, 0.5, 1e-3)\nm = DCMotor.preset('lab_pmdc_12v').linear()\n"
            "a = closed_loop(m, PID(0.02, 1.0), t).y\n"
            "b = closed_loop(m.speed_tf(), PID(0.02, 1.0), t).y\n"
            "assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * abs(a).max()), abs(a - b).max()")
    assert "control" in _heavy_modules_after(code)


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
