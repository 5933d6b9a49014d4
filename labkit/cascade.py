"""Cascade position control of the lead-screw table: the NPID-cascade lesson's names in one place.

The controller :class:`~labkit.controllers.Cascade` (an outer PD/NPD on position, an inner
PID/NPID on speed, with the units of :mod:`labkit.controllers.cascade`), its loop on the
servo :func:`~labkit.sim.simulate_cascade` (conventions in :mod:`labkit.sim.cascade`) and
its tuning objective :func:`~labkit.tuning.cascade_objective`.
"""

from .controllers import COLUMNS, DEFAULT_BOUNDS, Cascade, default_template
from .sim.cascade import CascadeBatch, CascadeResponse, simulate_cascade, simulate_cascade_batch
from .tuning.cascade_objective import CascadeObjective, cascade_objective

__all__ = ["Cascade", "CascadeResponse", "CascadeBatch", "CascadeObjective", "COLUMNS",
           "DEFAULT_BOUNDS", "simulate_cascade", "simulate_cascade_batch", "cascade_objective",
           "default_template"]
