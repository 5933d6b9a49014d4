"""Feedback controllers: what each law computes, independent of any plant or simulator.

* :mod:`~labkit.controllers.pid` — :class:`PID` and :class:`NPID`, their transfer functions
  and the sampled law a rig runs (:func:`pid_update`, :func:`npid_update`); its docstring
  states the conventions (parallel form, derivative filter, anti-windup).
* :mod:`~labkit.controllers.cascade` — :class:`Cascade`: an outer PD/NPD on position feeding
  an inner PID/NPID on speed, and its parameter rows.
* :mod:`~labkit.controllers.imc` — :class:`IMC`: position/speed control with internal model
  control at acceleration level.

The loops they close are simulated by :mod:`labkit.sim`, :mod:`labkit.cascade` and
:mod:`labkit.imc`.
"""

from .cascade import COLUMNS, DEFAULT_BOUNDS, Cascade, default_template
from .imc import IMC
from .pid import NPID, PID, PIDState, npid_update, pid_update

__all__ = ["PID", "NPID", "PIDState", "pid_update", "npid_update", "Cascade", "IMC",
           "COLUMNS", "DEFAULT_BOUNDS", "default_template"]
