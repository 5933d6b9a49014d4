"""Deferred imports, the one way labkit has them (ARCHITECTURE.md, "Imports at the top"): a heavy
or optional package is imported in the function that uses it, and a missing optional one fails
with a message that names what to install, as httpx does for h2 ("install httpx[http2]").

Each case runs in a fresh interpreter, the package hidden (``sys.modules[name] = None`` makes
``import name`` raise ImportError, as on a machine without it). tests/system/test_first_run.py
checks which entry points stay light; tests/system/test_architecture.py that there is no other
way.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(code: str, *hidden: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    hide = "".join(f"sys.modules[{name!r}] = None\n" for name in hidden)
    return subprocess.run([sys.executable, "-c", f"import sys\n{hide}{code}"],
                          capture_output=True, text=True, cwd=cwd, timeout=300,
                          env={"PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg",
                               "PYTHONPATH": str(ROOT)})


def test_without_nbformat_labkit_assign_says_what_to_install(tmp_path):
    solution = ROOT / "solutions" / "01_modelling.ipynb"
    run = _run("from labkit.cli import main\n"
               f"sys.exit(main(['assign', {str(solution)!r}, {str(tmp_path)!r}]))", "nbformat")
    assert run.returncode == 1, (run.stdout, run.stderr)
    assert "pip install nbformat" in run.stderr and "Traceback" not in run.stderr, run.stderr
    assert not list(tmp_path.iterdir())


def test_without_nbformat_the_demos_work_and_only_their_pages_say_what_to_install(tmp_path):
    """The dashboards (notebooks 05 and 07 build them from labkit.course.demos) do not need
    nbformat; writing the Voilà pages does, and says so."""
    run = _run("from labkit.course import demos\n"
               "try:\n"
               f"    demos.write_pages({str(tmp_path)!r})\n"
               "except ImportError as exc:\n"
               "    print(exc)\n", "nbformat", "nbformat.sign")
    assert run.returncode == 0, run.stderr
    assert "nbformat" in run.stdout and "pip install voila" in run.stdout, run.stdout


def test_without_pyserials_port_list_auto_says_to_install_it_or_name_the_port():
    """pyserial has no port list for some platforms (ImportError from list_ports_posix);
    connect("auto") then says so, and what to do, in labkit's own RigError."""
    run = _run("from labkit.cli import main\n"
               "sys.exit(main(['rig', 'check', '--port', 'auto']))", "serial.tools.list_ports")
    assert run.returncode == 1, (run.stdout, run.stderr)
    assert "pip install pyserial" in run.stderr and "connect('/dev/ttyACM0')" in run.stderr
    assert "Traceback" not in run.stderr, run.stderr


def test_without_pyserial_the_rig_names_the_package_not_its_module():
    """The module is ``serial``; ``pip install serial`` is another package."""
    run = _run("import labkit.rig", "serial")
    assert run.returncode == 1
    assert "ImportError: labkit.rig needs pyserial: pip install pyserial" in run.stderr, \
        run.stderr

