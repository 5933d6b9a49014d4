"""Internal Model Control of a high-precision linear slide (seed ``003``): the
prerolling-friction result (PID needs 0.8 s, IMC recovers at once) and the IMC lesson's runs.

Its tables follow :mod:`labkit.course.papers`' convention (the paper's value, labkit's, the
difference).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from ...controllers import IMC, SPEED_CROSSOVER, speed_pi
from ...models import LinearSlide
from ...sim import Response, SlideResponse, simulate_slide
from .comparison import _step_values, comparison

__all__ = ["PREROLLING_PID_SECONDS", "imc_prerolling_table", "SLIDE_RATE", "LOAD_AT", "LOAD_TORQUE",
           "SMALL_STEP", "FAIR_PI", "slide_controllers", "slide_load_runs", "slide_step_runs",
           "load_recovery_table"]


PREROLLING_PID_SECONDS = 0.8
"""The slide paper: its PID "needs around 0.8 s" to overcome the prerolling friction; its IMC
compensates "almost immediately" (no number)."""


def imc_prerolling_table(pid: Response, imc: Response, band: float = 0.05) -> pd.DataFrame:
    """The slide paper's prerolling result beside labkit: time to overcome the friction.

    Parameters
    ----------
    pid, imc : Response
        The small position step (inside the prerolling regime) under PID alone and
        under PID + IMC.
    band : float
        Settling band (fraction of the step) that counts as "overcome".

    Returns
    -------
    pandas.DataFrame
        :func:`comparison` of the settling time; the paper gives a number for
        the PID only.
    """
    name = f"time to overcome friction: settling to {100 * band:g} % (s)"
    paper = {"PID alone": {"settling_time": PREROLLING_PID_SECONDS},
             "PID + IMC": {"settling_time": np.nan}}
    ours = {row: _step_values(resp.metrics(settling_band=band))
            for row, resp in (("PID alone", pid), ("PID + IMC", imc))}
    return comparison(paper, ours, {"settling_time": name})


SLIDE_RATE = 3300
"""Simulation grid of the slide runs (Hz): ten steps per 330 Hz controller tick."""
LOAD_AT, LOAD_TORQUE = 0.5, 0.05
"""The load step of notebook 08: when (s) and how large (N·m)."""


SMALL_STEP = 1e-4
"""The prerolling step of notebook 08: 0.1 mrad of roller angle (1 µm of table travel)."""


FAIR_PI = "PI, conventional integral"
"""The fair baseline of notebook 08: the speed PI with its integral corner at ω_c/5."""


def slide_controllers(slide: LinearSlide) -> dict[str, IMC]:
    """The paper's pair and the fair baseline for ``slide`` (its J and Km known to the model).

    Parameters
    ----------
    slide : LinearSlide
        The plant whose inertia J (kg·m²) and torque constant Km (N·m/A) the IMC's
        model takes.

    Returns
    -------
    dict of str to IMC
        ``"PID alone"`` and ``"PID + IMC"``: the paper's kind of speed PI, with its slow
        integral (corner 5 rad/s), without and with the compensation; :data:`FAIR_PI` and
        ``FAIR_PI + " + IMC"``: the same with a conventional integral (corner ω_c/5,
        :func:`labkit.controllers.speed_pi`).
    """
    fair = speed_pi(slide.J, slide.Km, IMC.Ts, corner=SPEED_CROSSOVER / 5)
    return {"PID alone": IMC(J=slide.J, Km=slide.Km, enabled=False),
            "PID + IMC": IMC(J=slide.J, Km=slide.Km, enabled=True),
            FAIR_PI: IMC(J=slide.J, Km=slide.Km, pid=fair, enabled=False),
            f"{FAIR_PI} + IMC": IMC(J=slide.J, Km=slide.Km, pid=fair, enabled=True)}


def slide_load_runs(slide: LinearSlide | None = None) -> dict[str, SlideResponse]:
    """Both controllers holding position while :data:`LOAD_TORQUE` appears at :data:`LOAD_AT`.

    Parameters
    ----------
    slide : LinearSlide, optional
        Default ``LinearSlide()``.

    Returns
    -------
    dict of str → SlideResponse
        2 s at :data:`SLIDE_RATE`, one per controller of :func:`slide_controllers`.
    """
    slide = LinearSlide() if slide is None else slide
    t = np.arange(0, 2.0, 1 / SLIDE_RATE)
    load = np.where(t >= LOAD_AT, LOAD_TORQUE, 0.0)
    return {name: simulate_slide(slide, c, t, 0.0, disturbance=load, label=name)
            for name, c in slide_controllers(slide).items()}


def slide_step_runs(slide: LinearSlide | None = None) -> dict[str, SlideResponse]:
    """Both controllers on a :data:`SMALL_STEP` inside the prerolling regime (1.5 s).

    Parameters
    ----------
    slide : LinearSlide, optional
        Default ``LinearSlide()``.

    Returns
    -------
    dict of str → SlideResponse
    """
    slide = LinearSlide() if slide is None else slide
    t = np.arange(0, 1.5, 1 / SLIDE_RATE)
    step = np.full(t.size, SMALL_STEP)
    return {name: simulate_slide(slide, c, t, step, label=name)
            for name, c in slide_controllers(slide).items()}


def load_recovery_table(runs: Mapping[str, SlideResponse]) -> pd.DataFrame:
    """Per controller: the load step's peak error (µrad), recovery to ±20 µrad (s) and the
    final torque estimate (N·m), from :func:`slide_load_runs`.

    Parameters
    ----------
    runs : mapping of str to SlideResponse
        Runs holding position 0 with the load step at :data:`LOAD_AT`, as from
        :func:`slide_load_runs`.

    Returns
    -------
    pandas.DataFrame
        One row per controller; columns peak error (µrad), recovery time (s) and final
        torque estimate τ̂ (N·m).
    """
    return pd.DataFrame({name: {"peak error (µrad)": 1e6 * np.max(np.abs(r.y[r.t >= LOAD_AT])),
                                "recovery to ±20 µrad (s)": r.recovery_time(after=LOAD_AT),
                                "final torque estimate (N·m)": r.tau_hat[-1]}
                         for name, r in runs.items()}).T
