"""First-principles plant models.

* :class:`DCMotor` — the armature-controlled DC motor (:mod:`labkit.models.dcmotor`),
  with :data:`PRESETS` from the source papers.
* :class:`LeadScrewServo` — the one-stage lead-screw table of the NPID paper
  (:mod:`labkit.models.leadscrew`).

Conventions (SI units, state order) are stated in each module's docstring.
"""

from .dcmotor import PRESETS, DCMotor, DiscreteMotor, MotorRun
from .leadscrew import LeadScrewServo, ServoRun

__all__ = ["DCMotor", "DiscreteMotor", "MotorRun", "PRESETS", "LeadScrewServo", "ServoRun"]
