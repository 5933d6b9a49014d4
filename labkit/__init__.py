"""labkit — a teaching and lab-report toolkit for DC-motor and servomechanism control.

The data flow, one call per arrow::

    Dataset ─▶ model ─▶ tuning ─▶ controller ─▶ run (simulate | rig) ─▶ Response ─▶ metrics

Modules: :mod:`labkit.models` (first-principles plants: DC motor, lead-screw
table), :mod:`labkit.controllers` (PID, NPID; Cascade and IMC from
:mod:`labkit.cascade` and :mod:`labkit.imc`), :mod:`labkit.sim` (closed-loop
simulation), :mod:`labkit.metrics` (step metrics and integral costs),
:mod:`labkit.data` (recordings), :mod:`labkit.identify` (data-driven models),
:mod:`labkit.tuning` (Ziegler–Nichols, GA, harmony search, cost functions),
:mod:`labkit.frequency`, :mod:`labkit.locus`, :mod:`labkit.digital` (margins, root locus,
the sampled loop), :mod:`labkit.plots` (report-style figures), :mod:`labkit.widgets`
(slider dashboards) and :func:`labkit.source` (where measurements come from: the shipped
recordings, a folder of one's own, or a rig; :mod:`labkit.sources`).

``import labkit`` imports none of them: each short name below is loaded on first use
(PEP 562), so the ``labkit`` command and a script that needs one module do not pay for
python-control, scipy.signal and matplotlib (several seconds on a busy laptop).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: Short name → (module, attribute): the package's one lazy-loading mechanism.
_LAZY = {
    "DCMotor": ("labkit.models", "DCMotor"),
    "PRESETS": ("labkit.models", "PRESETS"),
    "PID": ("labkit.controllers", "PID"),
    "NPID": ("labkit.controllers", "NPID"),
    "closed_loop": ("labkit.sim", "closed_loop"),
    "closed_loop_batch": ("labkit.sim", "closed_loop_batch"),
    "Response": ("labkit.sim", "Response"),
    "BatchResponse": ("labkit.sim", "BatchResponse"),
    "step_metrics": ("labkit.metrics", "step_metrics"),
    "StepMetrics": ("labkit.metrics", "StepMetrics"),
    "source": ("labkit.sources", "source"),
}

__all__ = ["DCMotor", "PRESETS", "PID", "NPID", "closed_loop", "closed_loop_batch", "Response",
           "BatchResponse", "step_metrics", "StepMetrics", "source", "__version__"]

if TYPE_CHECKING:  # for type checkers and IDEs: the same names, eagerly
    from .controllers import NPID, PID
    from .metrics import StepMetrics, step_metrics
    from .models import PRESETS, DCMotor
    from .sim import BatchResponse, Response, closed_loop, closed_loop_batch
    from .sources import source


def __getattr__(name: str):
    try:
        module, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'labkit' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # loaded once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
