"""labkit — a teaching and lab-report toolkit for DC-motor and servomechanism control.

The data flow, one call per arrow::

    Dataset ─▶ model ─▶ tuning ─▶ controller ─▶ run (simulate | rig) ─▶ Response ─▶ metrics

Modules: :mod:`labkit.models` (first-principles plants: DC motor, lead-screw
table), :mod:`labkit.controllers` (PID, NPID; Cascade and IMC from
:mod:`labkit.cascade` and :mod:`labkit.imc`), :mod:`labkit.sim` (closed-loop
simulation), :mod:`labkit.metrics` (step metrics and integral costs),
:mod:`labkit.data` (recordings), :mod:`labkit.identify` (data-driven models),
:mod:`labkit.tuning` (Ziegler–Nichols, GA, harmony search, cost functions),
:mod:`labkit.plots` (report-style figures) and :mod:`labkit.widgets` (slider
dashboards).
"""

from .controllers import NPID, PID
from .metrics import StepMetrics, step_metrics
from .models import PRESETS, DCMotor
from .sim import BatchResponse, Response, closed_loop, closed_loop_batch

__version__ = "0.1.0"

__all__ = ["DCMotor", "PRESETS", "PID", "NPID", "closed_loop", "closed_loop_batch", "Response",
           "BatchResponse", "step_metrics", "StepMetrics", "__version__"]
