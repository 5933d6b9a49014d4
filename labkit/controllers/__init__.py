"""Feedback controllers: what each law computes, independent of any plant or simulator.

* :mod:`~labkit.controllers._pid` — :class:`PID` and :class:`NPID`, their transfer functions
  and the sampled law a rig runs (:class:`SampledLaw`, from ``controller.law()``); its docstring
  states the conventions (parallel form, derivative filter, anti-windup).
* :mod:`~labkit.controllers._cascade` — :class:`Cascade`: an outer PD/NPD on position feeding
  an inner PID/NPID on speed, and its parameter rows.
* :mod:`~labkit.controllers._imc` — :class:`IMC`: position/speed control with internal model
  control at acceleration level.
* :mod:`~labkit.controllers._practice` — :class:`PracticePID`: derivative on the measurement,
  setpoint weighting, anti-windup by clamping or back-calculation, bumpless transfer.
* :mod:`~labkit.controllers._state_feedback` — :class:`StateFeedbackLaw`: the sampled
  state-feedback law with an integrator and an observer that the board runs (protocol 1.5).

The loops they close are simulated by :mod:`labkit.sim`.
"""

from ._cascade import COLUMNS, DEFAULT_BOUNDS, Cascade, default_template
from ._imc import IMC, SLOW_CORNER, SPEED_CROSSOVER, speed_pi
from ._pid import NPID, PID, PIDState, SampledLaw
from ._practice import PracticeLaw, PracticePID
from ._state_feedback import StateFeedbackLaw

__all__ = ["PID", "NPID", "PIDState", "SampledLaw", "PracticePID", "PracticeLaw",
           "StateFeedbackLaw", "Cascade", "IMC", "speed_pi", "SPEED_CROSSOVER", "SLOW_CORNER",
           "COLUMNS", "DEFAULT_BOUNDS", "default_template"]
