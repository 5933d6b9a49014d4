"""What a student's kernel needs: the peak resident memory and the time of a kernel running
each notebook on the shipped recordings (nbclient, as JupyterLab's "Run All" does), sampled
every 50 ms over the kernel and its children. The JupyterHub limits in
``deploy/jupyterhub/jupyterhub_config.py`` come from these and from the five-student run of
``tests/system/test_jupyterhub.py`` (a server and a kernel together).

Resident memory counts shared libraries in full in every process, so it is an upper bound on
what a cgroup (systemd, Kubernetes) charges a student.

    python benchmarks/bench_kernel_memory.py [notebook ...]
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import nbformat
import psutil
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent


def kernel_peak(path: Path) -> tuple[float, float, str]:
    """(peak resident MiB, seconds, "ok" or the error's name) of ``path`` run top to bottom."""
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    peak, stop = [0], threading.Event()

    def watch() -> None:
        while not stop.is_set():
            manager = client.km
            try:
                if manager is not None and manager.has_kernel:
                    kernel = psutil.Process(manager.provisioner.process.pid)
                    peak[0] = max(peak[0], sum(p.memory_info().rss for p in
                                               [kernel, *kernel.children(recursive=True)]))
            except (psutil.Error, AttributeError):
                pass                                  # starting or gone: next sample
            stop.wait(0.05)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    start = time.perf_counter()
    try:
        client.execute()
        status = "ok"
    except Exception as exc:  # noqa: BLE001 — reported in the table
        status = type(exc).__name__
    stop.set()
    watcher.join()
    return peak[0] / 2**20, time.perf_counter() - start, status


def main(names: list[str]) -> int:
    os.environ["LABKIT_SOURCE"] = "recorded"
    paths = [ROOT / "notebooks" / n for n in names] if names else \
        sorted((ROOT / "notebooks").glob("*.ipynb"))
    print(f"{'notebook':38s} {'peak (MiB)':>10s} {'time (s)':>9s}")
    worst = 0.0
    for path in paths:
        mib, seconds, status = kernel_peak(path)
        worst = max(worst, mib)
        print(f"{path.name:38s} {mib:10.0f} {seconds:9.1f}" + ("" if status == "ok" else
                                                              f"  {status}"), flush=True)
    print(f"heaviest kernel: {worst:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
