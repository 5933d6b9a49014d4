"""First-principles plant models.

* :class:`DCMotor` — the armature-controlled DC motor (:mod:`labkit.models.dcmotor`),
  with :data:`PRESETS` from the source papers.
* :class:`LeadScrewServo` — the one-stage lead-screw table of the NPID paper
  (:mod:`labkit.models.leadscrew`).
* :class:`LinearSlide` — the high-precision linear slide of the IMC paper
  (:mod:`labkit.models.slide`).

Conventions (SI units, state order) are stated in each module's docstring.
"""

from .dcmotor import PRESETS, DCMotor, DiscreteMotor, MotorRun
from .leadscrew import LeadScrewServo, ServoRun
from .slide import LinearSlide

__all__ = ["DCMotor", "DiscreteMotor", "MotorRun", "PRESETS", "LeadScrewServo", "ServoRun",
           "LinearSlide"]
