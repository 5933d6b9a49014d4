"""make test's forked notebook kernels (tests/forked_kernels.py): a kernel is its own process
with the launcher's working directory and environment, and none outlives its launcher."""

from __future__ import annotations

import os
import sys
import time

import pytest
from jupyter_client.kernelspec import KernelSpec
from jupyter_client.manager import KernelManager

import conftest


@pytest.fixture(scope="module")
def zygote():
    process, folder = conftest._start_zygote()
    yield process, folder
    process.terminate()
    process.wait()


@pytest.fixture
def kernel(zygote, tmp_path, monkeypatch):
    zygote, folder = zygote
    spec = KernelSpec(argv=[sys.executable, str(conftest._ZYGOTE), "launch", "-f",
                            "{connection_file}"],
                      language="python", env={"LABKIT_KERNEL_ZYGOTE": str(folder / "zygote"),
                                              "PROBE": "from the launcher"})
    km = KernelManager()
    monkeypatch.setattr(type(km), "kernel_spec", property(lambda self: spec))
    km.start_kernel(cwd=str(tmp_path))
    kc = km.client()
    kc.start_channels()
    kc.wait_for_ready(timeout=60)
    yield km, kc, zygote
    kc.stop_channels()
    if km.is_alive():
        km.shutdown_kernel(now=True)


def _run(kc, code: str) -> str:
    reply = kc.execute_interactive(code, timeout=60, output_hook=lambda msg: None,
                                   user_expressions={"out": "_out"})
    assert reply["content"]["status"] == "ok", reply["content"]
    return reply["content"]["user_expressions"]["out"]["data"]["text/plain"]


def test_a_forked_kernel_runs_where_and_as_its_launcher_says(kernel, tmp_path):
    km, kc, zygote = kernel
    out = _run(kc, "import os, sys\n_out = (os.getcwd(), os.environ['PROBE'], os.getpid(), "
                   "'numpy' in sys.modules)")
    cwd, probe, pid, warm = eval(out)
    assert cwd == str(tmp_path) and probe == "from the launcher" and warm
    assert pid not in (os.getpid(), zygote.pid, km.provisioner.process.pid)


def test_a_killed_launcher_leaves_no_kernel_behind(kernel):
    km, kc, _ = kernel
    pid = eval(_run(kc, "import os\n_out = os.getpid()"))
    km.provisioner.process.kill()  # what Jupyter does to a kernel that will not shut down
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"the forked kernel {pid} outlived its launcher")
