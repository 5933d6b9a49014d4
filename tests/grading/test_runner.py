"""labkit.grading._runner: a submission's cells run in one shell, its answers leave as data.

The runner is started as the sandbox starts it (``python -m labkit.grading._runner``, the
request on standard input), here without the sandbox: what is tested is the protocol and
the CPU share, not the confinement (tests/grading/test_sandbox.py).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from labkit.grading._answers import SHARE_USED, call_key, decode, encode

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="the runner runs in the "
                                "Linux sandbox only (sandbox.require_linux)")


def _run(request: dict, timeout: float = 120.0) -> list[dict]:
    done = subprocess.run([sys.executable, "-m", "labkit.grading._runner"],
                          input=json.dumps(request).encode(), capture_output=True,
                          timeout=timeout, check=True)
    return [json.loads(line) for line in done.stdout.decode().splitlines()]


def test_cells_run_in_order_in_one_namespace_and_answers_are_sent_when_they_change():
    events = _run({"cells": [[1, "a = 2\nprint('to /dev/null')"], [2, "b = a * 3"],
                             [3, "a = a"], [4, "1/0"], [5, "%time c = [a, b]"]],
                   "names": ["a", "b", "c", "never"]})
    assert events[0] == {"cell": 1}
    assert [e["cell"] for e in events if "cell" in e] == [1, 2, 3, 4, 5]
    sent = [e["answers"] for e in events if "answers" in e]
    # a after cell 1, b after 2, nothing after 3 (a unchanged) or 4, c after the magic cell
    assert [sorted(s) for s in sent] == [["a"], ["b"], ["c"]]
    assert decode(sent[0]["a"]) == 2 and decode(sent[1]["b"]) == 6
    assert decode(sent[2]["c"]) == [2, 6]
    error = next(e for e in events if "error" in e)
    assert error == {"error": 4, "ename": "ZeroDivisionError", "evalue": "division by zero"}
    assert events[-1] == {"done": True}
    assert not any("to /dev/null" in json.dumps(e) for e in events)  # print is not the channel


def test_calls_of_function_answers_report_outputs_and_errors_keyed_by_their_arguments():
    args = [encode((3,)), encode((-1,)), encode(("x",))]
    events = _run({"cells": [[1, "def f(x):\n    if x < 0:\n        raise ValueError('neg')\n"
                                  "    return x * x\ng = 5"]],
                   "names": ["f"], "calls": {"f": args, "g": [encode((1,))]}})
    outcomes = [e["calls"] for e in events if "calls" in e]
    f_rows = [row for o in outcomes for row in o.get("f", [])]
    assert [row[0] for row in f_rows] == [call_key((3,)), call_key((-1,)), call_key(("x",))]
    assert decode(f_rows[0][1]) == 9 and f_rows[0][2] == ""
    assert f_rows[1][1] is None and f_rows[1][2] == "ValueError: neg"
    assert f_rows[2][2].startswith("TypeError")
    g_rows = [row for o in outcomes for row in o.get("g", [])]
    assert g_rows[0][2] == "TypeError: g is not a function"
    assert events[-1] == {"done": True}


def test_a_cell_that_spins_is_stopped_at_its_cpu_share_and_the_next_cell_still_runs():
    events = _run({"cells": [[1, "while True:\n    pass"], [2, "after = 1"]],
                   "names": ["after"], "cell_cpu": 1.0})
    assert {"cpu": 1} in events
    assert not any(e.get("error") == 1 for e in events)   # a stop, not the student's error
    assert any(decode(e["answers"]["after"]) == 1 for e in events if "answers" in e)


def test_an_except_exception_in_student_code_does_not_swallow_the_stop():
    cell = "try:\n    while True:\n        pass\nexcept Exception:\n    caught = 1"
    events = _run({"cells": [[1, cell]], "names": ["caught"], "cell_cpu": 1.0})
    assert {"cpu": 1} in events
    assert not any("answers" in e for e in events)


def test_a_function_answer_that_spins_is_reported_as_having_used_its_share():
    events = _run({"cells": [[1, "def f():\n    while True:\n        pass"]],
                   "names": ["f"], "calls": {"f": [encode(())]}, "cell_cpu": 1.0})
    rows = [row for e in events if "calls" in e for row in e["calls"]["f"]]
    assert rows and rows[0][1] is None and rows[0][2] == SHARE_USED
