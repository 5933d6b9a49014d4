"""Internal Model Control of the high-precision linear slide (Mekid & Olejniczak 2000).

The names of the IMC lesson in one place: the plant :class:`~labkit.models.LinearSlide`, the
controller :class:`~labkit.controllers.IMC` and the loop :func:`~labkit.sim.simulate_slide`
(whose docstring states the law, its units and its conventions).
"""

from .controllers.imc import IMC, SLOW_CORNER, SPEED_CROSSOVER, speed_pi
from .models import LinearSlide
from .sim.slide import SlideResponse, simulate_slide

__all__ = ["LinearSlide", "IMC", "SlideResponse", "simulate_slide", "speed_pi", "SPEED_CROSSOVER",
           "SLOW_CORNER"]
