"""Closed-loop simulation of a plant under a controller: one loop or a whole batch of gain sets.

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

import control as ct
import numpy as np
from scipy.signal import fftconvolve

from . import _validate as check
from ._linalg import zoh
from .controllers import NPID, PID, npid_update, pid_update
from .metrics import StepMetrics, integral_errors, step_metrics
from .models import DCMotor

__all__ = ["Response", "BatchResponse", "UnstableLoopError", "closed_loop", "closed_loop_batch",
           "open_loop"]

# An output this many times larger than the reference scale counts as diverged.
_DIVERGED = 1e6


class UnstableLoopError(RuntimeError):
    """Raised when step metrics are asked of a loop that is unstable."""


@dataclass
class Response:
    """A closed-loop time response.

    Attributes
    ----------
    t, r, y, u : numpy.ndarray
        Time (s), reference (``None`` for an open-loop run), output and plant
        input (the controller output after limits).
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

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import response_figure

        return response_figure([self], axes=axes, **line_kw)


@dataclass
class BatchResponse:
    """Responses of one loop structure under many gain sets (one row each).

    Attributes
    ----------
    t, r : numpy.ndarray, shape (n_t,)
        Time (s) and reference, shared by all rows.
    gains : numpy.ndarray, shape (n, 3)
        The (kp, ki, kd) of each row.
    y, u : numpy.ndarray, shape (n, n_t)
        Outputs and controller outputs; in rows of unstable loops the samples
        from the divergence on are NaN.
    stable : numpy.ndarray of bool, shape (n,)
    messages : list of str
        Per row: why it is unstable, or "".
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
        """Row ``i`` as a :class:`Response`."""
        kp, ki, kd = self.gains[i]
        return Response(self.t, self.r, self.y[i], self.u[i], bool(self.stable[i]),
                        self.messages[i], f"kp={kp:.4g}, ki={ki:.4g}, kd={kd:.4g}",
                        self.y_label, self.u_label)

    def integral_errors(self) -> dict[str, np.ndarray]:
        """IAE, ISE, ITAE per row (inf for unstable rows)."""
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
    one stacked array, discretises them with one batched matrix exponential and
    obtains every impulse response by repeated squaring, so 50 gain sets × 1000
    samples take a few milliseconds; the sampled method runs one time loop with
    every candidate in each numpy operation.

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
    loop = _Plant.of(plant, output)
    method = _choose_method(method, loop, controller)
    if method == "exact":
        if controller.N is None and np.any(gains[:, 2] != 0):
            y, u, stable, msgs = _exact_ideal_derivative(loop, gains, t, r, d)
        else:
            y, u, stable, msgs = _exact(loop, controller, gains, dt, r, d)
    else:
        y, u, stable, msgs = _sampled(loop, controller, gains, t, dt, r, d)
    return BatchResponse(t, r, gains, y, u, stable, msgs, loop.y_label, loop.u_label)


def open_loop(plant, t, u=1.0, *, output: str = "speed", label: str = "") -> Response:
    """Response of the plant alone to an input held between samples (default a unit step).

    A linear plant is solved exactly; a :class:`~labkit.models.DCMotor` with
    nonlinearities goes through :meth:`~labkit.models.DCMotor.simulate`.
    The returned :class:`Response` has ``r = None``.
    """
    t = check.time_vector(t)
    dt = check.uniform_step(t)
    u = check.signal("u", u, t.size)
    loop = _Plant.of(plant, output)
    if loop.linear:
        phi, gam = zoh(loop.a[None], loop.b[None], dt)
        y = _lti_batch(phi, gam, loop.c[None], np.full((1, 1, 1), loop.d), u[None])[0, 0]
    else:
        run = plant.simulate(t, u)
        y = run.omega if output == "speed" else run.theta
    stable = bool(np.all(np.isfinite(y)))
    return Response(t, None, y, u, stable, "" if stable else "the plant output overflowed",
                    label, loop.y_label, "voltage v (V)" if loop.motor else "input u")


# ------------------------------------------------------------------ plant forms
@dataclass
class _Plant:
    """A plant reduced to what the simulators need."""

    a: np.ndarray
    b: np.ndarray          # (nx, 1): input u (+ disturbance)
    c: np.ndarray          # (1, nx)
    d: float
    motor: DCMotor | None  # set when the plant has DCMotor nonlinearities to honour
    output: str
    y_label: str
    u_label: str
    dt: float | None = None  # discrete-time plant: a, b are Φ, Γ at this sample time
    model: object = None     # identified discrete model with one_step(y_past, u_past)

    @property
    def linear(self) -> bool:
        return self.model is None and (self.motor is None or self.motor.is_linear)

    @property
    def discrete(self) -> bool:
        return self.dt is not None

    @classmethod
    def of(cls, plant, output: str) -> _Plant:
        if isinstance(plant, DCMotor):
            a, b, c = plant._abc(with_position=output == "position", output=output)
            label = "speed ω (rad/s)" if output == "speed" else "angle θ (rad)"
            return cls(a, b[:, :1], c, 0.0, plant, output, label, "voltage u (V)")
        if isinstance(plant, ct.TransferFunction | ct.StateSpace):
            if not plant.issiso():
                raise ValueError("plant must be single-input single-output, got "
                                 f"{plant.ninputs} inputs and {plant.noutputs} outputs")
            if isinstance(plant, ct.TransferFunction):
                num, den = plant.num[0][0], plant.den[0][0]
                if np.count_nonzero(np.trim_zeros(num, "f")) and \
                        len(np.trim_zeros(num, "f")) > len(np.trim_zeros(den, "f")):
                    raise ValueError("plant transfer function is improper (more zeros than "
                                     "poles); a physical plant cannot be")
            sys = ct.ss(plant)
            dt = None if plant.isctime() else plant.dt
            if dt is True:
                raise ValueError("a discrete plant needs a numeric sample time (dt=True given)")
            return cls(np.asarray(sys.A, float), np.asarray(sys.B, float),
                       np.asarray(sys.C, float), float(np.asarray(sys.D).item()), None,
                       output, "output y", "control u", dt=dt)
        if not hasattr(plant, "one_step") and callable(getattr(plant, "tf", None)):
            # An identified continuous model (transfer-function or step fit): its LTI form.
            return cls.of(plant.tf(), output)
        if hasattr(plant, "one_step") and hasattr(plant, "max_lag"):
            units = getattr(plant, "units", None) or {}
            return cls(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 0.0, None, output,
                       f"output y ({units.get('y', '')})".replace(" ()", ""),
                       f"input u ({units.get('u', '')})".replace(" ()", ""),
                       dt=float(plant.Ts), model=plant)
        raise TypeError("plant must be a labkit DCMotor, a python-control TransferFunction or "
                        "StateSpace, or an identified discrete model (labkit.identify), got "
                        f"{type(plant).__name__}")


def _check_controller(controller) -> None:
    if not isinstance(controller, PID | NPID):
        raise TypeError("controller must be a labkit PID or NPID, got "
                        f"{type(controller).__name__}")


def _choose_method(method: str, loop: _Plant, controller: PID | NPID) -> str:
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


# ----------------------------------------------------------------- exact method
def _exact(loop: _Plant, pid: PID, gains: np.ndarray, dt: float, r: np.ndarray,
           dist: np.ndarray):
    """All closed loops with a filtered (or no) derivative, exactly, in one batch.

    Closed-loop state (x_plant, ξ = ∫e, x_f = filtered e), with e = r − y::

        u = (kp + kd·N)·e + ki·ξ − kd·N·x_f       ẋ_f = N·(e − x_f)
    """
    n = gains.shape[0]
    a, b, c, dp = loop.a, loop.b, loop.c, loop.d
    if dp != 0:
        raise ValueError("the exact method needs a strictly proper plant (no direct "
                         "feedthrough D); use method='sampled'")
    nx = a.shape[0]
    kp, ki, kd = gains.T
    big_n = pid.N if pid.N is not None else 1.0  # unused when kd == 0
    ke = kp + kd * big_n                          # gain on e
    m = nx + 2
    A = np.zeros((n, m, m))
    A[:, :nx, :nx] = a - (b * c)[None] * ke[:, None, None]
    A[:, :nx, nx] = b[:, 0] * ki[:, None]
    A[:, :nx, nx + 1] = -b[:, 0] * (kd * big_n)[:, None]
    A[:, nx, :nx] = -c[0]
    A[:, nx + 1, :nx] = -big_n * c[0]
    A[:, nx + 1, nx + 1] = -big_n
    # Inputs (r, d); outputs (y, u).
    B = np.zeros((n, m, 2))
    B[:, :nx, 0] = b[:, 0] * ke[:, None]
    B[:, :nx, 1] = b[:, 0]
    B[:, nx, 0] = 1.0
    B[:, nx + 1, 0] = big_n
    C = np.zeros((n, 2, m))
    C[:, 0, :nx] = c[0]
    C[:, 1, :nx] = -ke[:, None] * c[0]
    C[:, 1, nx] = ki
    C[:, 1, nx + 1] = -kd * big_n
    D = np.zeros((n, 2, 2))
    D[:, 1, 0] = ke

    # With ki = 0 the integrator state ξ feeds nothing (zero column): its pole at 0 is not
    # a mode of the loop, so move it off the axis for the stability test.
    A_modes = A.copy()
    A_modes[ki == 0, nx, nx] = -1.0
    poles = np.linalg.eigvals(A_modes)
    stable, msgs = _stability_from_poles(poles, continuous=True)
    phi, gam = zoh(A, B, dt)
    out = _lti_batch(phi, gam, C, D, np.stack([r, dist]))
    return _mask_diverged(out[:, 0], out[:, 1], r, stable, msgs)


def _lti_batch(phi, gam, C, D, u):
    """Outputs of stacked discrete systems x⁺ = Φx + Γu, y = Cx + Du from rest.

    ``u`` has shape (m, K) and is shared by the batch. The Markov parameters
    C Φ^k Γ are built by repeated squaring (log2 K batched matrix products) and
    then summed (step inputs) or FFT-convolved with the input: no Python loop
    over time. Returns shape (n, outputs, K).
    """
    n, nx, _ = gam.shape
    K = u.shape[1]
    y = np.einsum("npm,mk->npk", D, u)
    used = [j for j in range(u.shape[0]) if np.any(u[j])]
    if not used:
        return y
    g = gam[:, :, used]
    m = len(used)
    S = np.empty((n, nx, K, m))  # S[:, :, k] = Φ^k Γ
    S[:, :, 0] = g
    power, filled = phi, 1
    with np.errstate(all="ignore"):
        while filled < K:
            take = min(filled, K - filled)
            block = power @ S[:, :, :take].reshape(n, nx, take * m)
            S[:, :, filled:filled + take] = block.reshape(n, nx, take, m)
            filled += take
            if filled < K:
                power = power @ power
        H = (C @ S.reshape(n, nx, K * m)).reshape(n, -1, K, m)  # (n, outputs, K, inputs)
        for col, j in enumerate(used):
            uj = u[j]
            h = H[..., : K - 1, col]
            if np.all(uj == uj[0]):
                # Step input: the convolution is a running sum (exact, cheaper than FFT).
                conv = np.cumsum(h, axis=-1) * uj[0]
            else:
                conv = fftconvolve(h, uj[None, None, : K - 1], axes=-1)[..., : K - 1]
            y[:, :, 1:] += conv
    return y


def _exact_ideal_derivative(loop: _Plant, gains, t, r, dist):
    """Exact loop for an ideal derivative (improper C) through closed-loop polynomials.

    y = (C G r + G d)/(1 + C G) is proper when G is strictly proper; the
    controller output u = C (r − y) contains impulses at reference steps, which
    are left out of ``u`` (noted in the message).
    """
    sys = ct.ss2tf(ct.ss(loop.a, loop.b, loop.c, loop.d))
    ng, dg = np.atleast_1d(sys.num[0][0]), np.atleast_1d(sys.den[0][0])
    if len(np.trim_zeros(ng, "f")) >= len(dg):
        raise ValueError("an ideal derivative (N=None, kd != 0) needs a strictly proper "
                         "plant; give the PID a derivative filter N")
    ys, us, stables, msgs = [], [], [], []
    for kp, ki, kd in gains:
        nc, dc = np.array([kd, kp, ki]), np.array([1.0, 0.0])
        den = np.polyadd(np.polymul(dc, dg), np.polymul(nc, ng))
        # ki = 0: den has a root at 0 that cancels with the numerators (not a loop mode).
        modes = np.roots(den if ki != 0 else den[:-1])
        stable, msg = _stability_from_poles(modes[None], continuous=True)
        y = _lsim_tf(np.polymul(nc, ng), den, t, r) + _lsim_tf(np.polymul(dc, ng), den, t, dist)
        u_r = _lsim_tf(np.polymul(nc, dg), den, t, r, drop_impulse=True)
        u_d = _lsim_tf(-np.polymul(nc, ng), den, t, dist)
        ys.append(y)
        us.append(u_r + u_d)
        stables.append(stable[0])
        msgs.append(msg[0] or "ideal derivative: u omits the impulse kd·δ(t) at reference steps")
    return _mask_diverged(np.array(ys), np.array(us), r, np.array(stables), msgs)


def _lsim_tf(num, den, t, u, drop_impulse=False):
    """Response of num/den to ``u`` held between samples; improper parts only if asked."""
    if not np.any(u):
        return np.zeros_like(t)
    q, rem = np.polydiv(num, den)
    q = np.trim_zeros(q, "f") if q.size > 1 else q
    if len(q) > 2 or (len(q) == 2 and not drop_impulse):
        raise ValueError("transfer function is improper beyond a derivative")
    direct = q[-1] if q.size else 0.0
    if not np.any(rem):
        return direct * u
    sys = ct.ss(ct.tf(rem, den))
    phi, gam = zoh(np.asarray(sys.A)[None], np.asarray(sys.B)[None], t[1] - t[0])
    out = _lti_batch(phi, gam, np.asarray(sys.C)[None], np.zeros((1, 1, 1)), u[None])
    return out[0, 0] + direct * u


# --------------------------------------------------------------- sampled method
def _sampled(loop: _Plant, pid: PID | NPID, gains: np.ndarray, t, dt: float, r, dist):
    """Fixed-step simulation: discrete (N)PID every Ts, plant stepped exactly on the grid."""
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
    ratio = ts / dt
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-6 * ratio:
        raise ValueError(f"the controller's Ts = {ts:g} s must be a whole number of time "
                         f"steps (dt = {dt:g} s); choose t with a step that divides Ts")
    n, K = gains.shape[0], t.size
    kp, ki, kd = gains.T
    state = pid.initial_state((n,))
    a_d, _ = pid.with_gains(1, 1, 1).discretization(ts)
    c_d = np.array([pid.with_gains(0, 0, g).discretization(ts)[1] for g in kd])
    motor = loop.motor if loop.motor is not None and not loop.motor.is_linear else None
    model = loop.model
    if motor is not None:
        step = motor.discretize(dt)
        x = np.zeros((n, 3))
        stuck = np.full(n, motor.static > 0)
        out_index = 1 if loop.output == "speed" else 2
    elif model is not None:
        lags = max(int(model.max_lag), 1)
        y_past, u_past = np.zeros((n, lags)), np.zeros((n, lags))
    else:
        phi, gam = (loop.a, loop.b) if loop.discrete else zoh(loop.a, loop.b, dt)
        phiT, gamT = phi.T, gam[:, 0]
        x = np.zeros((n, loop.a.shape[0]))
        c_row = loop.c[0]
    nonlinear_pid = isinstance(pid, NPID)
    stable, msgs = _sampled_linear_stability(loop, pid, gains, ts) \
        if loop.linear and not pid.is_limited and not nonlinear_pid \
        else (np.ones(n, bool), [""] * n)
    y = np.empty((n, K))
    u_out = np.empty((n, K))
    scale = _DIVERGED * max(1.0, float(np.max(np.abs(r))), float(np.max(np.abs(dist))))
    alive = np.ones(n, bool)
    u = np.zeros(n)
    with np.errstate(all="ignore"):
        for k in range(K):
            if motor is not None:
                yk = x[:, out_index]
            elif model is not None:
                yk = model.one_step(y_past, u_past)
            else:
                yk = x @ c_row + loop.d * u
            y[:, k] = yk
            if k % hold == 0 and nonlinear_pid:
                u = npid_update(state, r[k] - yk, kp, ki, ts, a_d, c_d, pid.w1, pid.w2, pid.w3,
                                pid.e_max, pid.u_min, pid.u_max, pid.anti_windup)
            elif k % hold == 0:
                u = pid_update(state, r[k] - yk, kp, ki, ts, a_d, c_d, pid.u_min, pid.u_max,
                               pid.anti_windup)
            u_out[:, k] = u
            if motor is not None:
                x, stuck = step.step(x, motor.drive(u + dist[k]), stuck)
            elif model is not None:
                y_past = np.column_stack([yk, y_past[:, :-1]])
                u_past = np.column_stack([u + dist[k], u_past[:, :-1]])
            else:
                x = x @ phiT + np.multiply.outer(u + dist[k], gamT)
            blown = alive & ~(np.abs(yk) < scale)
            if blown.any():
                alive &= ~blown
                if model is not None:
                    y_past[blown], u_past[blown] = 0.0, 0.0
                else:
                    x[blown] = 0.0
                for i in np.flatnonzero(blown):
                    stable[i] = False
                    msgs[i] = (f"the output diverged: |y| passed {scale:.3g} at "
                               f"t = {t[k]:.4g} s")
    return _mask_diverged(y, u_out, r, stable, msgs, alive=alive)


def _sampled_linear_stability(loop: _Plant, pid: PID, gains, ts: float):
    """Eigenvalues of the sampled linear loop (plant ZOH at Ts + discrete PID).

    State z = (x_plant, I, D_prev, e_prev); with r = 0 the PID law of
    :mod:`labkit.controllers` is linear in z, so its spectral radius decides.
    """
    n = gains.shape[0]
    phi, gam = (loop.a, loop.b) if loop.discrete else zoh(loop.a, loop.b, ts)
    c = loop.c[0]
    nx = phi.shape[0]
    kp, ki, kd = gains.T
    a_d, _ = pid.with_gains(1, 1, 1).discretization(ts)
    c_d = np.array([pid.with_gains(0, 0, g).discretization(ts)[1] for g in kd])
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
    return _stability_from_poles(np.linalg.eigvals(M), continuous=False)


# ------------------------------------------------------------------- stability
def _stability_from_poles(poles: np.ndarray, continuous: bool):
    """Per row: stable flag and, if not, a message naming the worst pole."""
    if continuous:
        scale = np.maximum(1.0, np.abs(poles).max(axis=1))
        worst_i = np.argmax(poles.real, axis=1)
        margin = poles.real.max(axis=1)
        stable = margin < -1e-9 * scale
    else:
        worst_i = np.argmax(np.abs(poles), axis=1)
        margin = np.abs(poles).max(axis=1)
        stable = margin < 1 - 1e-9
    msgs = []
    for i, ok in enumerate(stable):
        if ok:
            msgs.append("")
            continue
        p = poles[i, worst_i[i]]
        if continuous:
            kind = "unstable" if p.real > 0 else "marginally stable"
            msgs.append(f"the closed loop is {kind}: pole at {_fmt_pole(p)} rad/s "
                        "(right half-plane or on the imaginary axis)")
        else:
            kind = "unstable" if abs(p) > 1 else "marginally stable"
            msgs.append(f"the sampled closed loop is {kind}: pole at z = {_fmt_pole(p)} "
                        f"(|z| = {abs(p):.4g}, outside or on the unit circle)")
    return stable, msgs


def _mask_diverged(y, u, r, stable, msgs, alive=None):
    """Replace overflowing samples of unstable rows by NaN so nothing plots garbage."""
    scale = _DIVERGED * max(1.0, float(np.max(np.abs(r))))
    bad_rows = ~np.asarray(stable)
    if bad_rows.any():
        blown = bad_rows[:, None] & ~(np.abs(y) < scale)
        # Once diverged, everything after is meaningless too.
        blown = np.maximum.accumulate(blown, axis=1)
        y = np.where(blown, np.nan, y)
        u = np.where(blown, np.nan, u)
    return y, u, np.asarray(stable, bool), list(msgs)


def _fmt_pole(p: complex) -> str:
    if abs(p.imag) < 1e-12 * max(1.0, abs(p)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g} {'+' if p.imag >= 0 else '−'} {abs(p.imag):.4g}j"
