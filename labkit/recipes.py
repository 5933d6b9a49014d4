"""How each recording shipped in ``data/`` is made: a simulated rig, an input, a seed.

Every function returns a :class:`~labkit.data.Dataset` whose ``how`` and
``source`` say exactly this, and ``python data/generate.py`` writes them all;
the same pinned environment gives the same bytes (``tests/test_data_files.py``
checks it). These are simulations — labkit's own plant models with the
imperfections of a real bench (dead zone, friction, saturation, sensor noise,
quantisation, backlash) — not measurements of a physical machine; the real
benchmark data is :func:`labkit.data.load` ``("emps")``.
"""

from __future__ import annotations

import numpy as np

from .data import Dataset
from .models import DCMotor, LeadScrewServo
from .models.leadscrew import INCH
from .sensors import Tachometer

__all__ = ["RECIPES", "random_levels", "pmdc_step", "pmdc_prbs", "datadriven_pmdc_id",
           "leadscrew_random"]


def random_levels(t: np.ndarray, levels: tuple[float, float], hold: tuple[float, float] | float,
                  rng: np.random.Generator, *, start: float = 0.0) -> np.ndarray:
    """A piecewise-constant random input: uniform levels held for random (or fixed) times.

    Parameters
    ----------
    t : array, shape (n,)
        Sample times (s).
    levels : (low, high)
        Range of the uniform levels.
    hold : (shortest, longest) or float
        How long each level is held (s): uniform in the range, or fixed.
    rng : numpy.random.Generator
        The seeded generator.
    start : float
        Time before which the input is 0 (s).

    Returns
    -------
    numpy.ndarray, shape (n,)
        The input at each time in ``t``: 0 before ``start``, then one level per hold.
    """
    u = np.zeros_like(t)
    edge = start
    while edge < t[-1] + 1e-12:
        dur = hold if np.isscalar(hold) else rng.uniform(*hold)
        mask = (t >= edge - 1e-12) & (t < edge + dur - 1e-12)
        u[mask] = rng.uniform(*levels)
        edge += dur
    return u


def _tach_run(motor: DCMotor, t, u, seed: int, tach: Tachometer, substeps: int = 1):
    rng = np.random.default_rng(seed)
    run = motor.simulate(t, u, substeps=substeps)
    return tach.measure(t, run.omega, rng=rng)


_PMDC = "lab_pmdc_12v"
_PMDC_RIG = {"board": "Arduino Mega 2560 (simulated)", "driver": "L293D H-bridge, PWM",
             "sensor": "tachometer 1.9 V/1000 rpm, level shifter 0-8.5 V to 0-5 V, RC filter "
                       "2 ms, 10-bit ADC", "sample_time_s": 0.001}


def pmdc_step(seed: int = 1) -> Dataset:
    """A 6 V open-loop step of the lab PMDC motor, 1 s at 1 ms (reaction-curve data).

    Parameters
    ----------
    seed : int
        Seed of the tachometer noise.

    Returns
    -------
    Dataset
        ``pmdc_step``: the step at 0.1 s, u in V, y (tachometer reading) in rad/s.
    """
    t = np.round(np.arange(1000) * 1e-3, 9)
    u = np.where(t >= 0.1 - 1e-12, 6.0, 0.0)
    y = _tach_run(DCMotor.preset(_PMDC), t, u, seed, Tachometer())
    return Dataset(
        t=t, u=u, y=y, units={"t": "s", "u": "V", "y": "rad/s"}, name="pmdc_step",
        description="open-loop 0 → 6 V step of a small 12 V PMDC motor, speed by tachometer",
        source=f"labkit simulated rig: DCMotor.preset('{_PMDC}') with its dead zone, Coulomb "
               "and static friction, read by labkit.sensors.Tachometer()",
        how=f"labkit.recipes.pmdc_step(seed={seed})", rig=_PMDC_RIG)


def pmdc_prbs(seed: int = 2) -> Dataset:
    """Multi-level pseudo-random voltage (0–12 V, 50–400 ms holds), 20 s at 1 ms.

    Parameters
    ----------
    seed : int
        Seed of the input levels and holds; the tachometer noise uses ``seed + 1000``.

    Returns
    -------
    Dataset
        ``pmdc_prbs``: u in V (0 before 0.1 s), y (tachometer reading) in rad/s.
    """
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(20000) * 1e-3, 9)
    u = random_levels(t, (0.0, 12.0), (0.05, 0.4), rng, start=0.1)
    y = _tach_run(DCMotor.preset(_PMDC), t, u, seed + 1000, Tachometer())
    return Dataset(
        t=t, u=u, y=y, units={"t": "s", "u": "V", "y": "rad/s"}, name="pmdc_prbs",
        description="multi-level pseudo-random voltage on a small 12 V PMDC motor, speed by "
                    "tachometer (identification data)",
        source=f"labkit simulated rig: DCMotor.preset('{_PMDC}') with its dead zone, Coulomb "
               "and static friction, read by labkit.sensors.Tachometer()",
        how=f"labkit.recipes.pmdc_prbs(seed={seed}): levels U(0, 12) V held U(0.05, 0.4) s",
        rig=_PMDC_RIG)


def datadriven_pmdc_id(seed: int = 3, noise: float = 0.02) -> Dataset:
    """The data-driven paper's set-up: its Table 2 motor, 10 s at 10 ms, varying voltage.

    The paper recorded its Simscape model (an ideal linear motor) for 10 s at
    0.01 s; here the same motor's exact response to random voltage levels, with
    white measurement noise of ``noise`` × the output's standard deviation.

    Parameters
    ----------
    seed : int
        Seed of the input levels, holds and noise.
    noise : float
        Standard deviation of the measurement noise, as a fraction of the noise-free
        output's standard deviation.

    Returns
    -------
    Dataset
        ``datadriven_pmdc_id``: u in V (levels in ±10 V), y in rad/s.
    """
    rng = np.random.default_rng(seed)
    t = np.round(np.arange(1000) * 0.01, 9)
    u = random_levels(t, (-10.0, 10.0), (0.2, 1.0), rng)
    motor = DCMotor.preset("datadriven_pmdc")
    clean = motor.simulate(t, u).omega
    y = clean + rng.normal(0.0, noise * clean.std(), size=t.size)
    return Dataset(
        t=t, u=u, y=y, units={"t": "s", "u": "V", "y": "rad/s"}, name="datadriven_pmdc_id",
        description="identification data of the data-driven paper's PMDC motor (Table 2; "
                    "eq. 8: 1000/(s²+11s+1010)), random voltage levels",
        source="labkit simulation of DCMotor.preset('datadriven_pmdc') (linear, like the "
               f"paper's Simscape model) plus white noise of {noise:.0%} of the output std",
        how=f"labkit.recipes.datadriven_pmdc_id(seed={seed}, noise={noise}): levels "
            "U(-10, 10) V held U(0.2, 1) s", rig={"sample_time_s": 0.01})


def leadscrew_random(seed: int = 7, duration: float = 40.0) -> Dataset:
    """The NPID paper's identification test: random ±5 V drive, a new level every 50 ms.

    Recorded every 10 ms: the table speed (in/s) from the 100-count screw encoder
    (count difference per sample) as ``y``, the encoder position (in) as an
    extra column, counted from the start (mid-stroke). The plant is simulated
    at 1 ms with friction, dead zone and backlash (see
    :class:`~labkit.models.LeadScrewServo`). A random ±5 V input makes the table
    wander; the default seed is one whose walk stays within ±4.5 in of the
    start, i.e. inside the 9-inch stroke.

    Parameters
    ----------
    seed : int
        Seed of the input levels. The model has no end stops, so another seed or a
        longer ``duration`` may take the table past the stroke.
    duration : float
        Length of the recording (s).

    Returns
    -------
    Dataset
        ``leadscrew_random``: u in V, y in in/s and the extra column ``position`` in in.
    """
    rng = np.random.default_rng(seed)
    dt, sub = 0.01, 10
    t = np.round(np.arange(int(round(duration / dt))) * dt, 9)
    u = random_levels(t, (-5.0, 5.0), 0.05, rng)
    servo = LeadScrewServo()
    run = servo.simulate(t, u, substeps=sub)
    per_count = servo.lead / servo.encoder_counts / INCH  # inches per count
    position = run.counts * per_count
    speed = np.diff(position, prepend=position[0]) / dt
    return Dataset(
        t=t, u=u, y=speed, units={"t": "s", "u": "V", "y": "in/s", "position": "in"},
        extra={"position": position}, name="leadscrew_random",
        description="one-stage lead-screw table under a random ±5 V drive (50 ms levels): "
                    "table speed and position from the 100-count screw encoder",
        source="labkit simulated rig: LeadScrewServo() reduced model (Coulomb and static "
               "friction, drive dead zone and limit, nut backlash), simulated at 1 ms",
        how=f"labkit.recipes.leadscrew_random(seed={seed}, duration={duration})",
        rig={"drive": "±5 V command, 18 V/V amplifier", "encoder_counts_per_rev": 100,
             "lead_in": 0.2, "sample_time_s": dt, "input_hold_s": 0.05})


RECIPES = {f.__name__: f for f in (pmdc_step, pmdc_prbs, datadriven_pmdc_id, leadscrew_random)}
"""Dataset name → function making it (with its default seed)."""
