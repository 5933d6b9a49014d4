"""labkit — a teaching and lab-report toolkit for DC-motor and servomechanism control.

The data flow, one call per arrow::

    Dataset ─▶ model ─▶ tuning ─▶ controller ─▶ run (simulate | rig) ─▶ Response ─▶ metrics

Modules: :mod:`labkit.models` (first-principles plants: DC motor, lead-screw
table), :mod:`labkit.controllers` (PID, NPID; Cascade and IMC from
:mod:`labkit.cascade` and :mod:`labkit.imc`), :mod:`labkit.sim` (closed-loop
simulation), :mod:`labkit.metrics` (step metrics and integral costs),
:mod:`labkit.data` (recordings), :mod:`labkit.identify` (data-driven models),
:mod:`labkit.tuning` (Ziegler–Nichols, GA, harmony search, cost functions),
:mod:`labkit.plots` (report-style figures), :mod:`labkit.widgets` (slider
dashboards) and :func:`labkit.source` (where measurements come from: the shipped
recordings, a folder of one's own, or a rig; :mod:`labkit.sources`).
"""

from .controllers import NPID, PID
from .metrics import StepMetrics, step_metrics
from .models import PRESETS, DCMotor
from .sim import BatchResponse, Response, closed_loop, closed_loop_batch

__version__ = "0.1.0"

__all__ = ["DCMotor", "PRESETS", "PID", "NPID", "closed_loop", "closed_loop_batch", "Response",
           "BatchResponse", "step_metrics", "StepMetrics", "source", "__version__"]

#: Names loaded on first use (PEP 562): the rig and its recordings are not needed to build
#: a model, so ``import labkit`` does not pay for them.
_LAZY = {"source": ("labkit.sources", "source")}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'labkit' has no attribute {name!r}")
