"""Grading a class: 300 submissions of exercise 01 with ``--jobs 2``.

Three ways, side by side in one run, on the same submissions (the reference answers, an
empty notebook and a wrong one, in turn):

* ``labkit grade`` as shipped: a warm fork server per job (labkit imported once per
  sandbox, :mod:`labkit.grading._forkserver`);
* ``labkit grade`` with a new sandbox per submission (``warm=False``), which pays Python's
  start and ``import labkit`` every time;
* what a course would do without labkit's grader: each notebook executed in a fresh
  Jupyter kernel by nbclient (as nbgrader's ``autograde`` does), no sandbox, its checks
  in the student's kernel — on a tenth of the batch, as it is slow.

Reported: submissions per minute, seconds per submission (wall clock, two at a time), the
per-submission overhead (the empty notebook: sandbox, process start, imports, checks), and
peak memory (the sum of the proportional set sizes of the grader and everything under it,
sampled every 0.2 s). The aim: at most 3 s per submission on 2 cores.

    python benchmarks/bench_grading.py [--n 300] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from labkit import grading
from labkit.grading import sandbox

ROOT = Path(__file__).resolve().parent.parent
SOLUTION = ROOT / "solutions" / "01_modelling.ipynb"
EXERCISE = ROOT / "exercises" / "01_modelling.ipynb"


def _submissions(folder: Path, n: int) -> list[Path]:
    reference = json.loads(SOLUTION.read_text())
    reference["metadata"]["labkit"] = {"assignment": "01_modelling"}
    wrong = json.loads(json.dumps(reference))
    for cell in wrong["cells"]:
        if cell.get("id") == "q3-answer":
            cell["source"] = "kp = 5.0\nki = 200.0"
    kinds = [json.dumps(reference), EXERCISE.read_text(), json.dumps(wrong)]
    paths = []
    for i in range(n):
        path = folder / f"student{i:03d}" / "01_modelling.ipynb"
        path.parent.mkdir(parents=True)
        path.write_text(kinds[i % 3])
        paths.append(path)
    return paths


class _PeakMemory:
    """Peak of the summed PSS (bytes) of this process and all its descendants."""

    def __init__(self) -> None:
        self.peak, self._stop = 0, threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        while not self._stop.wait(0.2):
            tree = sandbox.descendants(os.getpid(), sandbox.process_table())
            self.peak = max(self.peak, sum(_pss(pid) for pid in tree))


def _pss(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            for line in f:
                if line.startswith("Pss:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _labkit(subs: list[Path], jobs: int, warm: bool) -> tuple[float, float, list[dict]]:
    with _PeakMemory() as memory:
        start = time.perf_counter()
        rows = grading.grade(subs, SOLUTION, jobs=jobs, warm=warm)
        elapsed = time.perf_counter() - start
    return elapsed, memory.peak, rows


def _nbclient(subs: list[Path], jobs: int) -> tuple[float, float]:
    import nbformat
    from nbclient import NotebookClient

    def one(path: Path) -> None:
        nb = nbformat.read(str(path), as_version=4)
        NotebookClient(nb, timeout=120, kernel_name="python3", allow_errors=True).execute()

    with _PeakMemory() as memory:
        start = time.perf_counter()
        with ThreadPoolExecutor(jobs) as pool:
            list(pool.map(one, subs))
        elapsed = time.perf_counter() - start
    return elapsed, memory.peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=300, help="submissions (default 300)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    print(f"protection: {sandbox.protection_available()}, {os.cpu_count()} cores, "
          f"{args.n} submissions of exercise 01, --jobs {args.jobs}")
    with tempfile.TemporaryDirectory() as tmp:
        subs = _submissions(Path(tmp), args.n)
        results = {}
        for name, warm, n in (("labkit grade (warm fork servers)", True, args.n),
                              ("labkit grade (a new sandbox each)", False, max(6, args.n // 10))):
            elapsed, peak, rows = _labkit(subs[:n], args.jobs, warm)
            totals = sorted({r["total"] for r in rows})
            results[name] = (elapsed / n, peak)
            print(f"{name:38s} {n:4d} in {elapsed:7.1f} s: {60 * n / elapsed:6.1f} per minute, "
                  f"{elapsed / n:5.2f} s each, peak {peak / 2**20:6.0f} MiB; totals {totals}")
            # the per-submission overhead: empty notebooks alone, the same way; the batch's
            # start-up (the grader's fork servers importing labkit) from a batch of one each
            empty = subs[1:n:3]
            e_elapsed, _, _ = _labkit(empty, args.jobs, warm)
            s_elapsed, _, _ = _labkit(empty[:args.jobs], args.jobs, warm)
            print(f"{'':38s} overhead: {e_elapsed / len(empty):5.2f} s per empty notebook in a "
                  f"batch of {len(empty)}; a batch of {args.jobs} takes {s_elapsed:4.1f} s")
        n = max(6, args.n // 10)
        elapsed, peak = _nbclient(subs[:n], args.jobs)
        results["nbclient"] = (elapsed / n, peak)
        print(f"{'nbclient, fresh kernel (no sandbox)':38s} {n:4d} in {elapsed:7.1f} s: "
              f"{60 * n / elapsed:6.1f} per minute, {elapsed / n:5.2f} s each, "
              f"peak {peak / 2**20:6.0f} MiB")
    warm = results["labkit grade (warm fork servers)"][0]
    for name, (each, _) in results.items():
        print(f"ratio {name}: {each / warm:5.2f} × the warm labkit grader's time per submission")


if __name__ == "__main__":
    main()
