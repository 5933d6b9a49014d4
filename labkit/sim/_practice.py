"""The loop of a :class:`~labkit.controllers.PracticePID` around a plant, with a manual mode.

The same loop as :func:`labkit.sim.closed_loop` (unity feedback, an input disturbance at the
plant input, the plant stepped exactly on the grid through :func:`~labkit.sim.stepper`),
one run at a time, with the reference and measurement given to the controller separately
(setpoint weights need both) and an operator's manual output where ``manual`` is not NaN.
"""

from __future__ import annotations

import numpy as np

from .._base import validate as check
from ..controllers import PracticePID
from ._loop import Response, whole_steps
from ._plant import LoopPlant, stepper

__all__ = ["practice_loop"]


def practice_loop(plant, pid: PracticePID, t, r=1.0, *, Ts: float | None = None, manual=None,
                  disturbance=0.0, output: str = "speed", label: str = "") -> Response:
    """Simulate ``pid`` (sampled every ``Ts``) around ``plant``.

    Parameters
    ----------
    plant : DCMotor, control.TransferFunction or control.StateSpace
        As for :func:`labkit.sim.closed_loop` (a DCMotor keeps its voltage limit and
        friction).
    pid : PracticePID
        The controller.
    t : array_like, shape (n,)
        Uniform time grid (s).
    r : float or array_like, shape (n,)
        Reference.
    Ts : float, optional
        Controller sample time (s), a whole number of grid steps; default the grid step.
    manual : array_like, shape (n,), optional
        The operator's output (plant-input unit) where not NaN: manual mode there,
        automatic where NaN. None: automatic throughout.
    disturbance : float or array_like, shape (n,)
        Added to the controller output at the plant input.
    output : {"speed", "position"}
        For a DCMotor: the fed-back output.
    label : str
        For legends.

    Returns
    -------
    Response
        ``stable`` False (and NaN from there on) if the output diverged.

    Raises
    ------
    ValueError
        If ``pid`` is not a PracticePID, ``t`` is not a uniform grid, ``Ts`` is not a whole
        number of its steps, or a signal is not numbers of the right length (``manual``: an
        infinite output), each named.
    """
    if not isinstance(pid, PracticePID):
        raise ValueError(f"practice_loop: a PracticePID is needed, got {type(pid).__name__}")
    t = check.time_vector(t)
    dt = check.uniform_step(t)
    r = check.signal("r", r, t.size)
    dist = check.signal("disturbance", disturbance, t.size)
    manual = np.full(t.size, np.nan) if manual is None else _manual(manual)
    if manual.shape != t.shape:
        raise ValueError(f"practice_loop: manual must have one value per time ({t.size}), "
                         f"got shape {manual.shape}")
    bad = np.flatnonzero(np.isinf(manual))
    if bad.size:
        raise ValueError(f"practice_loop: manual[{bad[0]}] is {manual[bad[0]]}: an output is "
                         "a finite number (NaN: automatic)")
    ts = dt if Ts is None else check.positive("Ts", Ts, where="practice_loop")
    hold = whole_steps(ts, dt, "the controller's Ts")
    loop = LoopPlant.of(plant, output)
    law = pid.law(ts)
    plant_steps = stepper(loop, 1, dt)
    y, u_out = np.full(t.size, np.nan), np.full(t.size, np.nan)
    u, stable, message = 0.0, True, ""
    scale = 1e6 * max(1.0, float(np.max(np.abs(r))))
    for k in range(t.size):
        yk = float(plant_steps.output()[0])
        if not np.isfinite(yk) or abs(yk) > scale:
            stable, message = False, f"the output diverged at t = {t[k]:.4g} s"
            break
        y[k] = yk
        if k % hold == 0:
            u = law.update(float(r[k]), yk, float(manual[k]))
        u_out[k] = u
        plant_steps.advance(np.array([u + dist[k]]))
    return Response(t, r, y, u_out, stable, message, label or "PracticePID", loop.y_label,
                    loop.u_label)


def _manual(manual) -> np.ndarray:
    """The operator's outputs as floats, or a ValueError naming ``manual``."""
    try:
        if isinstance(manual, str | bytes) or np.asarray(manual).dtype.kind in "SUV":
            raise TypeError
        return np.asarray(manual, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("practice_loop: manual must be an array of outputs (NaN: automatic), "
                         f"got {manual!r}") from None
