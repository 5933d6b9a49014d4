"""labkit — a teaching and lab-report toolkit for DC-motor and servomechanism control.

The data flow, one call per arrow::

    source ─▶ Dataset ─▶ model ─▶ tuning ─▶ controller ─▶ run (simulate | rig) ─▶ Response
           ─▶ metrics

The package's folders are its layers (``ARCHITECTURE.md``); each name has one public path::

    labkit.errors          every error and warning labkit raises
    labkit.models          plants (DC motor, lead-screw table, linear slide) and their sensors
    labkit.controllers     control laws (PID, NPID, practice PID, cascade, IMC)
    labkit.metrics         step metrics and integral costs
    labkit.data            recordings: the file format, the shipped ones, public benchmarks
    labkit.sim             closed-loop simulation
    labkit.identify        data-driven models
    labkit.tuning          Ziegler–Nichols, relay, GA, harmony search, cost functions
    labkit.analysis        frequency response, root locus, digital control
    labkit.rig             the lab rig and its virtual twin
    labkit.plots           report-style figures
    labkit.widgets         slider dashboards
    labkit.sources         where a notebook's measurements come from (``source(SOURCE)``)
    labkit.course          the source papers' set-ups and tables, the lab's set-ups, demos
    labkit.report          every figure and table of the lab report
    labkit.grading         exercise checks, ``labkit assign``, ``labkit grade``
    labkit.cli             the ``labkit`` command

``import labkit`` imports none of them, so the ``labkit`` command and a script that needs one
module do not pay for python-control, scipy.signal and matplotlib.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
