"""Feedback controllers: what each law computes, independent of any plant or simulator.

* :mod:`~labkit.controllers.pid` — :class:`PID` and :class:`NPID`, their transfer functions
  and the sampled law a rig runs (:class:`SampledLaw`, from ``controller.law()``); its docstring
  states the conventions (parallel form, derivative filter, anti-windup).
* :mod:`~labkit.controllers.cascade` — :class:`Cascade`: an outer PD/NPD on position feeding
  an inner PID/NPID on speed, and its parameter rows.
* :mod:`~labkit.controllers.imc` — :class:`IMC`: position/speed control with internal model
  control at acceleration level.
* :mod:`~labkit.controllers.practice` — :class:`PracticePID`: derivative on the measurement,
  setpoint weighting, anti-windup by clamping or back-calculation, bumpless transfer.

The loops they close are simulated by :mod:`labkit.sim`.
"""

from .cascade import COLUMNS, DEFAULT_BOUNDS, Cascade, default_template
from .imc import IMC
from .pid import NPID, PID, PIDState, SampledLaw
from .practice import PracticeLaw, PracticePID

__all__ = ["PID", "NPID", "PIDState", "SampledLaw", "PracticePID", "PracticeLaw", "Cascade", "IMC",
           "COLUMNS", "DEFAULT_BOUNDS", "default_template"]
