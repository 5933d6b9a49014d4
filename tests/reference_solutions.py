"""Every exercise's reference solution graded to full marks, and nothing else: the part of
``test_exercises.py`` and ``test_grading.py`` that must hold on another CPU (``make test-arm64``
runs it under qemu-user, ``tools/arm64.sh``).

Not collected by ``make test`` (its name does not start with ``test_``; the reference
solutions are graded there already); run it by path: ``pytest tests/reference_solutions.py``.

The submissions are made as ``test_exercises.py`` makes its reference ones (its
``_submission``), all nine exercises, 01 too (which ``test_grading.py`` grades), in ONE
``labkit grade`` call with ``test_exercises.py``'s limits. Those limits are CPU seconds:
``LABKIT_CPU_SCALE`` (default 1) multiplies them, and the wall-clock backstop, for an
emulated CPU (qemu-user runs this code about ten times slower). Each row must have no notes,
its total equal to its maximum and every question above zero, as there.
"""

from __future__ import annotations

import csv
import os
import time

import pytest

from labkit.cli import main
from labkit.grading import sandbox
from tests.system.test_exercises import SOLUTIONS, _points, _row, _submission

STEMS = sorted(p.stem for p in SOLUTIONS.glob("*.ipynb"))


def _scale() -> float:
    raw = os.environ.get("LABKIT_CPU_SCALE", "1")
    try:
        scale = float(raw)
    except ValueError:
        scale = 0.0
    if not scale >= 1:
        raise pytest.UsageError(f"LABKIT_CPU_SCALE must be a number >= 1, not {raw!r}")
    return scale


@pytest.fixture(scope="module")
def gradebook(tmp_path_factory, request):
    scale = _scale()
    tmp = tmp_path_factory.mktemp("references")
    subs = [_submission(tmp, stem, "reference") for stem in STEMS]
    out = tmp / "gradebook.csv"
    # Under qemu-user bubblewrap cannot make its namespaces, and labkit grade refuses to go on
    # without it unless told by name: these are the project's own reference solutions, and
    # what is checked here is the arithmetic of the checks on this CPU, not the sandbox.
    unsandboxed = [] if sandbox.protection_available() == "bubblewrap" else ["--no-sandbox"]
    start = time.monotonic()
    assert main(["grade", *map(str, subs), "--solutions", str(SOLUTIONS), "--out", str(out),
                 "--cpu", f"{120 * scale:g}", "--cell-cpu", f"{60 * scale:g}",
                 "--wall", f"{600 * scale:g}", "--jobs", "2", *unsandboxed]) == 0
    elapsed = time.monotonic() - start
    plugins = request.config.pluginmanager
    reporter, capture = plugins.get_plugin("terminalreporter"), plugins.get_plugin("capturemanager")
    if reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():
            reporter.write_line(f"\nreference_solutions: graded {len(subs)} reference "
                                f"solutions in {elapsed:.1f} s (CPU limits x{scale:g}, "
                                f"sandbox: {sandbox.protection_available()})")
    with open(out, newline="") as f:
        return {row["student"]: row for row in csv.DictReader(f)}


def test_every_solution_is_graded():
    assert "01_modelling" in STEMS and len(STEMS) > 1, f"solutions/ holds {STEMS}"


@pytest.mark.parametrize("stem", STEMS)
def test_reference_solution_gets_full_marks(gradebook, stem):
    row = _row(gradebook, stem, "reference")
    points = _points(row, stem)
    assert row["notes"] == "", f"{stem}: {row['notes']} (points {points})"
    assert float(row["total"]) == float(row["max"]) > 0, f"{stem}: {points}"
    assert all(p > 0 for p in points.values()), f"{stem}: {points}"
