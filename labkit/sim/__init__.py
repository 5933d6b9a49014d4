"""Simulated loops: one plant adapter and stepper, the loops around it, the exact linear path.

* :mod:`labkit.sim._loop` — the unity-feedback loop of a plant under a PID/NPID:
  :func:`closed_loop`, :func:`closed_loop_batch` (the tuners' hot path), :func:`open_loop`;
  its docstring states the conventions (exact and sampled methods, divergence).
* :mod:`labkit.sim._exact` — the exact path: batched closed loops solved on the grid.
* :mod:`labkit.sim._plant` — :class:`LoopPlant` (any plant labkit takes, reduced to what the
  simulators need) and :func:`stepper`, which every sampled loop steps its plant through.
* :mod:`labkit.sim._cascade` — the lead-screw table's cascade position loop.
* :mod:`labkit.sim._slide` — the linear slide under IMC.
* :mod:`labkit.sim._practice` — a :class:`~labkit.controllers.PracticePID` loop with a manual
  mode (:func:`practice_loop`).
"""

from ._cascade import CascadeBatch, CascadeResponse, simulate_cascade, simulate_cascade_batch
from ._loop import (
    BatchResponse,
    Response,
    closed_loop,
    closed_loop_batch,
    open_loop,
)
from ._plant import LoopPlant, stepper
from ._practice import practice_loop
from ._slide import SlideResponse, simulate_slide

__all__ = ["Response", "BatchResponse", "closed_loop", "closed_loop_batch",
           "open_loop", "LoopPlant", "stepper", "CascadeResponse", "CascadeBatch",
           "simulate_cascade", "simulate_cascade_batch", "SlideResponse", "simulate_slide",
           "practice_loop"]
