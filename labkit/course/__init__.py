"""The course around the library: what the notebooks and the report compute, in one place.

* :mod:`labkit.course.papers` — one module per source paper: its numbers and the tables that
  set labkit's reproduction beside them.
* :mod:`labkit.course.setups` — the lab's own set-ups (the delayed PMDC of the tuning lessons,
  their budgets, the β sweep, tuning on the rig, the rig's frequency response).
* :mod:`labkit.course.tables` — a table shown in a notebook with the digits it supports.
* :mod:`labkit.course.demos` — the lecture demos (Voilà pages).

Nothing is re-exported here: each name has its module's path.
"""

__all__: list[str] = []
