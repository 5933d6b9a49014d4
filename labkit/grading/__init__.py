"""Self-checks for the exercises, ``labkit assign`` and ``labkit grade``.

* :mod:`~labkit.grading._assign` — the solution markers (``# SOLUTION``, ``### BEGIN
  SOLUTION`` … ``### END SOLUTION``, ``# CHECK q1``) and the student version of a solution
  notebook.
* :mod:`~labkit.grading._checks` — the check functions a check cell calls: in a student's
  notebook they give feedback at once; when grading they run in the grader's process.
* :mod:`~labkit.grading._batch` — ``labkit grade``: each submission in a sandbox, its answers
  pulled out as data (:mod:`~labkit.grading._answers`, by :mod:`~labkit.grading._runner`),
  the solution's original checks run on them out of the student's reach, each row written
  as soon as it is graded.

**Moving to a full tool.** This package is the few hundred lines the course needs. For
hidden tests, manual grading of free-text answers, an LMS or a web submission flow move to:

* nbgrader: rename the markers to its own (``### BEGIN SOLUTION`` regions and the
  ``# SOLUTION`` idea are already nbgrader's; add its cell metadata with
  ``nbgrader generate_assignment``-style tags), turn each ``# CHECK`` cell into an
  autograder-tests cell whose body asserts (``assert check_close(...).correct``), and use
  ``nbgrader generate_assignment`` / ``autograde`` in place of ``labkit assign`` / ``grade``
  (its checks then run in the student's kernel: keep a sandbox around it).
* otter-grader: move each ``# CHECK`` cell body into a test file ``tests/qN.py`` (OK-format)
  calling the same check functions, put the reference solution under otter's
  ``# BEGIN SOLUTION`` markers and run ``otter assign`` / ``otter grade`` (Docker sandbox).
"""

from ._assign import STUB, assign, assign_notebook, cell_kind, stub, student_source
from ._batch import (
    DEFAULT_CELL_CPU,
    DEFAULT_LIMITS,
    Gradebook,
    failed,
    grade,
    grade_notebook,
    write_gradebook,
)
from ._checks import (
    GRADEBOOK,
    NOT_ANSWERED,
    Result,
    check_between,
    check_cascade_step,
    check_close,
    check_frequency_response,
    check_function,
    check_gains,
    check_loop_shape,
    check_lqr_weights,
    check_model_fit,
    check_observer,
    check_state_feedback,
    check_step_response,
    check_tuning,
    grading_context,
    held_out,
    reset,
    results,
    summary,
)
from ._collect import Collected, collect, student_name

__all__ = ["Result", "check_close", "check_between", "check_function", "check_step_response",
           "check_model_fit", "check_cascade_step", "check_gains", "check_tuning",
           "check_loop_shape", "check_frequency_response", "check_state_feedback",
           "check_lqr_weights", "check_observer", "held_out", "summary", "results",
           "reset", "grading_context", "assign", "assign_notebook", "cell_kind", "student_source",
           "stub", "grade", "grade_notebook", "write_gradebook", "Gradebook", "failed",
           "DEFAULT_LIMITS", "DEFAULT_CELL_CPU", "collect", "Collected", "student_name",
           "GRADEBOOK", "NOT_ANSWERED", "STUB"]
