"""Slider dashboards for the notebooks.

* :mod:`~labkit.widgets._dashboards` — :class:`Dashboard` (one figure, blitted: the base of
  every dashboard and the reason a slider step costs milliseconds, not a new figure),
  :class:`MotorDashboard` (notebook 01), :class:`ResponseDashboard`, :class:`LivePlot`.
* :mod:`~labkit.widgets._loop_shaping` — :class:`LoopShapingDashboard` (Bode, Nyquist and the
  step response of one loop, with its margins) and :class:`RootLocusDashboard`.
* :mod:`~labkit.widgets._static` — a dashboard as a few precomputed frames, for the course
  website (``make book`` sets ``LABKIT_STATIC_FRAMES``; a live kernel computes none).
* :mod:`~labkit.widgets._inbrowser` — notebook 01's and 01a's dashboards drawn in the browser
  (an anywidget evaluates the loop on each slider move); ``LABKIT_DASHBOARD=kernel``, no
  anywidget, or a page that does not draw the widget (``with_fallback``) draws them in the kernel.
"""

from ._dashboards import Dashboard, LivePlot, MotorDashboard, ResponseDashboard
from ._loop_shaping import LoopShapingDashboard, RootLocusDashboard

__all__ = ["Dashboard", "MotorDashboard", "ResponseDashboard", "LivePlot",
           "LoopShapingDashboard", "RootLocusDashboard"]
