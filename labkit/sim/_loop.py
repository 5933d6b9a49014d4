"""The unity-feedback loop of a plant under a PID or NPID: one loop or a whole batch of gain sets.

The loop is the standard unity-feedback one::

    r ──▶(+)── e ──▶ C ── u ──▶(+)──▶ G ──┬──▶ y
          ▲−                    ▲ d         │
          └─────────────────────┴───────────┘

with an optional input disturbance ``d`` added to the controller output at the
plant input (a load, in volts for a motor).

Two ways to simulate, chosen by ``method``:

``"exact"``
    A continuous controller on a linear plant: the closed loop is linear and
    is solved exactly on the time grid, with the reference and disturbance held
    constant between samples (exact for steps; for smooth references use a
    fine grid, or compare with ``control.forced_response``, which interpolates
    linearly).
``"sampled"``
    What a rig does: the controller is the discrete law of
    :mod:`labkit.controllers`, updating every ``Ts`` seconds and holding its
    output in between, with its output limits and anti-windup; the plant is
    stepped exactly on the time grid (zero-order hold), including a
    :class:`~labkit.models.DCMotor`'s voltage limit, friction and dead zone.
    ``Ts`` must be a whole number of grid steps.

``"auto"`` (default) picks ``"exact"`` when the loop is linear and continuous
and ``"sampled"`` otherwise. A nonlinear PID (:class:`~labkit.controllers.NPID`)
is always sampled: its gains change with the error at every tick.

A loop that diverges is not returned as overflowing numbers: its
:class:`Response` has ``stable = False`` and a ``message`` saying why (the
closed-loop poles, or where the output blew up), the divergent samples are
masked, and :meth:`Response.metrics` raises :class:`UnstableLoopError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._base import validate as check
from .._base.linalg import zoh
from ..controllers import NPID, PID, SampledLaw
from ..errors import UnstableLoopError
from ..metrics import StepMetrics, integral_errors, step_metrics
from ._exact import exact_closed_loops, exact_ideal_derivative, lti_response
from ._plant import DIVERGED, DivergenceWatch, LoopPlant, mask_diverged, stepper
from ._stability import stability_from_poles

__all__ = ["Response", "BatchResponse", "closed_loop", "closed_loop_batch", "open_loop"]


@dataclass
class Response:
    """A closed-loop time response.

    Attributes
    ----------
    t, r, y, u : numpy.ndarray
        Time (s), reference (``None`` for an open-loop run), output and plant
        input (the controller output after limits). A constant reference is a
        read-only broadcast view (no memory; ``r.copy()`` to change it).
    stable : bool
        False when the loop diverged; then ``message`` says why and samples
        after the divergence are NaN.
    message : str
        Why the loop is unstable, or notes on the simulation (empty if none).
    label : str
        A short name for legends and tables.
    y_label, u_label : str
        Axis labels with units.
    """

    t: np.ndarray
    r: np.ndarray | None
    y: np.ndarray
    u: np.ndarray
    stable: bool = True
    message: str = ""
    label: str = ""
    y_label: str = "output"
    u_label: str = "control u"

    def metrics(self, **kwargs) -> StepMetrics:
        """Step metrics of ``y`` against ``r`` (see :func:`labkit.metrics.step_metrics`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`labkit.metrics.step_metrics` (``y_final``, ``y0``,
            ``settling_band``, ``rise_limits``).

        Returns
        -------
        StepMetrics

        Raises
        ------
        UnstableLoopError
            If the loop is unstable: its metrics would be meaningless.
        """
        if not self.stable:
            raise UnstableLoopError(f"no step metrics: {self.message}")
        return step_metrics(self.t, self.y, self.r, **kwargs)

    def plot(self, axes=None, **line_kw):
        """Plot output and reference (top) and control signal (bottom).

        Parameters
        ----------
        axes : pair of matplotlib Axes, optional
            Where to draw; a new two-panel figure by default.
        **line_kw
            Passed to :func:`labkit.plots.response_figure`: its ``title`` and
            ``show_reference``, or properties of the lines (e.g. ``lw``).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plots import response_figure

        return response_figure([self], axes=axes, **line_kw)


@dataclass
class BatchResponse:
    """Responses of one loop structure under many gain sets (one row each).

    Attributes
    ----------
    t, r : numpy.ndarray, shape (n_t,)
        Time (s) and reference, shared by all rows; a constant reference is a
        read-only broadcast view (no memory; ``r.copy()`` to change it).
    gains : numpy.ndarray, shape (n, 3)
        The (kp, ki, kd) of each row.
    y, u : numpy.ndarray, shape (n, n_t)
        Outputs and controller outputs; in rows of unstable loops the samples
        from the divergence on are NaN.
    stable : numpy.ndarray of bool, shape (n,)
        Per row: False when the loop diverged.
    messages : list of str
        Per row: why it is unstable, or "".
    y_label, u_label : str
        Axis labels with units.
    """

    t: np.ndarray
    r: np.ndarray
    gains: np.ndarray
    y: np.ndarray
    u: np.ndarray
    stable: np.ndarray
    messages: list[str] = field(default_factory=list)
    y_label: str = "output"
    u_label: str = "control u"

    def __len__(self) -> int:
        return self.y.shape[0]

    def response(self, i: int) -> Response:
        """Row ``i`` as a :class:`Response`.

        Parameters
        ----------
        i : int
            Row index (gain set) in the batch.

        Returns
        -------
        Response
            Labelled with the row's gains.
        """
        kp, ki, kd = self.gains[i]
        return Response(self.t, self.r, self.y[i], self.u[i], bool(self.stable[i]),
                        self.messages[i], f"kp={kp:.4g}, ki={ki:.4g}, kd={kd:.4g}",
                        self.y_label, self.u_label)

    def integral_errors(self) -> dict[str, np.ndarray]:
        """IAE, ISE, ITAE per row (inf for unstable rows).

        Returns
        -------
        dict of str to numpy.ndarray
            ``{"iae": ..., "ise": ..., "itae": ...}``, each of shape (n,), of e = r − y
            (see :func:`labkit.metrics.integral_errors`).
        """
        costs = integral_errors(self.t, self.r - self.y)
        return {k: np.where(self.stable, v, np.inf) for k, v in costs.items()}


# --------------------------------------------------------------------------- API
def closed_loop(plant, controller: PID | NPID, t, r=1.0, *, disturbance=0.0,
                output: str = "speed", method: str = "auto", label: str = "") -> Response:
    """Simulate the unity-feedback loop of ``controller`` around ``plant``.

    Parameters
    ----------
    plant : DCMotor, control.TransferFunction or control.StateSpace
        A SISO continuous-time plant. A :class:`~labkit.models.DCMotor` brings
        its nonlinearities (voltage limit, friction, dead zone) to the sampled
        method; the exact method needs them absent.
    controller : PID or NPID
        The controller; its ``Ts``, limits and anti-windup are honoured. An NPID
        runs its sampled law (at ``Ts``, or the grid step when ``Ts`` is None).
    t : array_like, shape (n,)
        Uniformly spaced times (s), starting at the step.
    r : float or array_like, shape (n,)
        Reference (default a unit step at ``t[0]``).
    disturbance : float or array_like, shape (n,)
        Input disturbance added at the plant input (plant-input unit).
    output : {"speed", "position"}
        For a DCMotor plant: which output is fed back.
    method : {"auto", "exact", "sampled"}
        See the module docstring.
    label : str
        Name for plots and tables.

    Returns
    -------
    Response
    """
    _check_controller(controller)
    batch = closed_loop_batch(plant, controller, np.array([controller.gains]), t, r,
                              disturbance=disturbance, output=output, method=method)
    return Response(batch.t, batch.r, batch.y[0], batch.u[0], bool(batch.stable[0]),
                    batch.messages[0], label or str(controller), batch.y_label, batch.u_label)


def closed_loop_batch(plant, controller: PID | NPID, gains, t, r=1.0, *, disturbance=0.0,
                      output: str = "speed", method: str = "auto") -> BatchResponse:
    """Simulate the same loop for many (kp, ki, kd) gain sets at once.

    This is the tuners' hot path: the exact method builds all closed loops as
    stacked array, discretises them with batched matrix exponentials and runs
    them by blocks of samples (:func:`labkit.sim._exact.lti_response`), so 50
    gain sets × 1000 samples take a few milliseconds; the sampled method runs one
    time loop with every candidate in each numpy operation.

    Parameters
    ----------
    plant, t, r, disturbance, output, method
        As for :func:`closed_loop`.
    controller : PID or NPID
        Template giving the structure (N, Ts, limits, anti-windup, and an NPID's
        rates and band); its own gains are ignored.
    gains : array_like, shape (n, 3)
        One (kp, ki, kd) per row.

    Returns
    -------
    BatchResponse
    """
    t = check.time_vector(t)
    dt = check.uniform_step(t)
    r = check.signal("r", r, t.size)
    d = check.signal("disturbance", disturbance, t.size)
    gains = check.rows("gains", gains, ("kp", "ki", "kd"), promote=False)
    _check_controller(controller)
    loop = LoopPlant.of(plant, output)
    method = _choose_method(method, loop, controller)
    if method == "exact":
        if controller.N is None and np.any(gains[:, 2] != 0):
            y, u, stable, msgs = exact_ideal_derivative(loop, gains, t, r, d)
        else:
            y, u, stable, msgs = exact_closed_loops(loop, controller, gains, dt, r, d)
    else:
        y, u, stable, msgs = _sampled(loop, controller, gains, t, dt, r, d)
    return BatchResponse(t, r, gains, y, u, stable, msgs, loop.y_label, loop.u_label)


def open_loop(plant, t, u=1.0, *, output: str = "speed", label: str = "") -> Response:
    """Response of the plant alone to an input held between samples (default a unit step).

    A linear plant is solved exactly; a :class:`~labkit.models.DCMotor` with
    nonlinearities goes through :meth:`~labkit.models.DCMotor.simulate`.
    The returned :class:`Response` has ``r = None``.

    Parameters
    ----------
    plant : DCMotor, control.TransferFunction or control.StateSpace
        A SISO plant (see :func:`closed_loop`).
    t : array_like, shape (n,)
        Uniformly spaced times (s), starting at the step.
    u : float or array_like, shape (n,)
        Plant input (plant-input unit, V for a motor); default a unit step.
    output : {"speed", "position"}
        For a DCMotor plant: which output is returned.
    label : str
        Name for plots and tables.

    Returns
    -------
    Response
        ``r = None``; ``stable`` False (with a message) if the output overflowed.
    """
    t = check.time_vector(t)
    dt = check.uniform_step(t)
    u = check.signal("u", u, t.size)
    loop = LoopPlant.of(plant, output)
    if loop.linear:
        phi, gam = zoh(loop.a[None], loop.b[None], dt)
        y = lti_response(phi, gam, loop.c[None], np.full((1, 1, 1), loop.d), u[None])[0, 0]
    else:
        run = plant.simulate(t, u)
        y = run.omega if output == "speed" else run.theta
    stable = bool(np.all(np.isfinite(y)))
    return Response(t, None, y, u, stable, "" if stable else "the plant output overflowed",
                    label, loop.y_label, "voltage v (V)" if loop.motor else "input u")


def _check_controller(controller) -> None:
    if not isinstance(controller, PID | NPID):
        raise TypeError("controller must be a labkit PID or NPID, got "
                        f"{type(controller).__name__}")


def _choose_method(method: str, loop: LoopPlant, controller: PID | NPID) -> str:
    if isinstance(controller, NPID):
        if method == "exact":
            raise ValueError(f"method='exact' needs a linear controller; {controller} changes "
                             "its gains with the error (use method='sampled', or "
                             "controller.linear() for its linear part)")
        if method not in ("auto", "sampled"):
            raise ValueError(f"method must be 'auto', 'exact' or 'sampled', got {method!r}")
        return "sampled"
    linear_continuous = loop.linear and controller.Ts is None and not controller.is_limited
    if loop.discrete:
        if method == "exact":
            raise ValueError(f"the plant is discrete-time (dt = {loop.dt:g} s): it can only be "
                             "simulated with a sampled controller (method='sampled')")
        return "sampled"
    if method == "auto":
        return "exact" if linear_continuous else "sampled"
    if method == "exact":
        if not loop.linear:
            raise ValueError("method='exact' needs a linear plant; this DCMotor has a voltage "
                             "limit, friction or dead zone (use method='sampled', or "
                             "motor.linear())")
        if controller.Ts is not None or controller.is_limited:
            raise ValueError("method='exact' needs a continuous, unlimited controller; this one "
                             f"is {controller} (use method='sampled')")
        return method
    if method == "sampled":
        return method
    raise ValueError(f"method must be 'auto', 'exact' or 'sampled', got {method!r}")


# --------------------------------------------------------------- sampled method
def _sampled(loop: LoopPlant, pid: PID | NPID, gains: np.ndarray, t, dt: float, r, dist):
    """Fixed-step simulation: the (N)PID's sampled law every Ts, the plant stepped on the grid."""
    ts = pid.Ts if pid.Ts is not None else dt
    if loop.discrete:
        if loop.d != 0:
            raise ValueError("the discrete plant has direct feedthrough (D != 0, e.g. an ARX "
                             "model with nk=0): in a sampled loop that is an algebraic loop; "
                             "identify it with nk >= 1")
        if abs(dt - loop.dt) > 1e-9 * loop.dt or abs(ts - loop.dt) > 1e-9 * loop.dt:
            raise ValueError(f"the plant is discrete with dt = {loop.dt:g} s: the time grid "
                             f"step ({dt:g} s) and the controller's Ts ({ts:g} s) must both "
                             "equal it")
    hold = whole_steps(ts, dt, "the controller's Ts")
    n, K = gains.shape[0], t.size
    kp, ki, kd = gains.T
    law = pid.law(ts, kp=kp, ki=ki, kd=kd, shape=(n,))
    plant = stepper(loop, n, dt)
    if loop.linear and not pid.is_limited and not isinstance(pid, NPID):
        stable, msgs = _sampled_linear_stability(loop, law, gains, ts)
    else:
        stable, msgs = np.ones(n, bool), [""] * n
    y = np.empty((n, K))
    u_out = np.empty((n, K))
    watch = DivergenceWatch(n, DIVERGED * max(1.0, float(np.max(np.abs(r))),
                                              float(np.max(np.abs(dist)))))
    u = np.zeros(n)
    with np.errstate(all="ignore"):
        for k in range(K):
            yk = plant.output()
            y[:, k] = yk
            if k % hold == 0:
                u = law.update(r[k] - yk)
            u_out[:, k] = u
            plant.advance(u + dist[k])
            watch.check(plant, t[k], yk)
    for i in np.flatnonzero(~watch.alive):
        stable[i], msgs[i] = False, watch.messages[i]
    return mask_diverged(y, u_out, r, stable, msgs)


def whole_steps(ts: float, dt: float, what: str) -> int:
    """``ts`` as a whole number of grid steps ``dt``, or a ``ValueError`` saying how to fix it.

    Parameters
    ----------
    ts : float
        A sample time (s), e.g. a controller's ``Ts``.
    dt : float
        The time grid's step (s).
    what : str
        What ``ts`` is, for the error message.

    Returns
    -------
    int
        round(ts/dt), at least 1.

    Raises
    ------
    ValueError
        If ``ts`` is not (to 1e-6 relative) a whole number >= 1 of steps ``dt``.
    """
    ratio = ts / dt
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-6 * ratio:
        raise ValueError(f"{what} = {ts:g} s must be a whole number of time steps "
                         f"(dt = {dt:g} s); choose t with a step that divides it")
    return hold


def _sampled_linear_stability(loop: LoopPlant, law: SampledLaw, gains, ts: float):
    """Eigenvalues of the sampled linear loop (plant ZOH at Ts + the discrete PID law).

    State z = (x_plant, I, D_prev, e_prev); with r = 0 the PID law of
    :mod:`labkit.controllers` is linear in z, so its spectral radius decides.
    """
    n = gains.shape[0]
    phi, gam = (loop.a, loop.b) if loop.discrete else zoh(loop.a, loop.b, ts)
    c = loop.c[0]
    nx = phi.shape[0]
    kp, ki, _ = gains.T
    a_d, c_d = law.a, np.broadcast_to(law.c, (n,))
    g = gam[:, 0]
    M = np.zeros((n, nx + 3, nx + 3))
    # u = −(kp + c)·C x + I + a·D − c·e_prev   (then x⁺ = Φx + Γu)
    M[:, :nx, :nx] = phi[None] - np.einsum("i,j,n->nij", g, c, kp + c_d)
    M[:, :nx, nx] = g
    M[:, :nx, nx + 1] = a_d * g
    M[:, :nx, nx + 2] = -np.outer(c_d, g)
    M[:, nx, :nx] = -(ki * ts)[:, None] * c
    M[:, nx, nx] = np.where(ki == 0, 0.0, 1.0)  # ki = 0: I stays 0, not a loop mode
    M[:, nx + 1, :nx] = -c_d[:, None] * c
    M[:, nx + 1, nx + 1] = a_d
    M[:, nx + 1, nx + 2] = -c_d
    M[:, nx + 2, :nx] = -c
    return stability_from_poles(np.linalg.eigvals(M), continuous=False)
