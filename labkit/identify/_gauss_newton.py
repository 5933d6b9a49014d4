"""Gauss–Newton nonlinear least squares, written out by hand (the lesson of the NPID paper).

The servomechanism paper (``000_…``, eqs. 5–15) fits a model
``y_i = f(x_i; a₀ … a_m) + e_i`` that is nonlinear in its parameters by
repeating one linear least-squares step:

1. linearise f about the current guess j (Taylor, eq. 8):
   ``f(x_i)_{j+1} ≈ f(x_i)_j + Σ_k ∂f(x_i)_j/∂a_k · Δa_k``;
2. so the differences D_i = y_i − f(x_i)_j (eq. 12) satisfy the *linear* model
   ``{D} = [Z_j]{ΔA} + {E}`` (eq. 10), Z_j the matrix of partial derivatives
   (eq. 11);
3. solve it by linear least squares, ``{ΔA} = (Z_jᵀZ_j)⁻¹ Z_jᵀ{D}`` (eq. 14);
4. update ``a_{j+1} = a_j + ΔA`` (eq. 15) and repeat until the change is small.

Here ``residual(θ)`` returns D (any vector r(θ) whose ½‖r‖² is to be
minimised), so Z = −∂r/∂θ and the step is ``Δθ = −(JᵀJ)⁻¹Jᵀr`` with J = ∂r/∂θ.
It is solved with :func:`numpy.linalg.lstsq` (an orthogonal factorisation of J),
which gives the same Δθ as eq. 14 without squaring J's condition number.

Pure Gauss–Newton can overshoot far from the optimum, so one safeguard is
added: when a full step does not lower the cost, it is halved (up to
``max_halvings`` times). Near the optimum every step is a full one and
convergence is fast (quadratic for a zero-residual problem).

:func:`fit_second_order_gn` applies it to the paper's "second order model".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter

from .._base import validate as check
from ._arx import arx
from ._base import check_io
from ._tfest import TFModel, _stable_s_poles, zoh_filter

__all__ = ["gauss_newton", "GaussNewtonResult", "fit_second_order_gn"]


@dataclass
class GaussNewtonResult:
    """Outcome of :func:`gauss_newton`.

    Attributes
    ----------
    theta : ndarray
        Parameters at the end.
    cost : float
        ½‖r(θ)‖² at ``theta``.
    cost_history : ndarray
        Cost at the start and after every iteration (never increasing).
    iterations : int
        Gauss–Newton steps taken.
    converged : bool
        Whether a stopping test (``tol``) was met, rather than ``max_iter``
        running out or no step lowering the cost.
    message : str
        Why it stopped.
    jacobian : ndarray
        ∂r/∂θ at ``theta`` (rows: residuals, columns: parameters).
    n_fev : int
        Residual evaluations (including those for finite differences).
    step_halvings : int
        Total number of times a step was halved.
    """

    theta: np.ndarray
    cost: float
    cost_history: np.ndarray
    iterations: int
    converged: bool
    message: str
    jacobian: np.ndarray = field(repr=False)
    n_fev: int = 0
    step_halvings: int = 0

    @property
    def covariance(self) -> np.ndarray:
        """Parameter covariance σ²(JᵀJ)⁻¹, σ² = 2·cost/(N − p) (for white residuals)."""
        n, p = self.jacobian.shape
        if n <= p:
            raise ValueError("covariance needs more residuals than parameters")
        sigma2 = 2 * self.cost / (n - p)
        return sigma2 * np.linalg.pinv(self.jacobian.T @ self.jacobian)

    @property
    def std(self) -> np.ndarray:
        """Standard deviation of each parameter (same unit as it)."""
        return np.sqrt(np.diag(self.covariance))


def _finite_difference(residual, theta, r0):
    """Central-difference Jacobian ∂r/∂θ (2 evaluations per parameter)."""
    h = np.cbrt(np.finfo(float).eps) * np.maximum(np.abs(theta), 1.0)
    jac = np.empty((r0.size, theta.size))
    for j in range(theta.size):
        e = np.zeros_like(theta)
        e[j] = h[j]
        jac[:, j] = (np.asarray(residual(theta + e), float) -
                     np.asarray(residual(theta - e), float)) / (2 * h[j])
    return jac


def gauss_newton(residual: Callable[[np.ndarray], np.ndarray], theta0, *,
                 jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
                 max_iter: int = 50, tol: float = 1e-8,
                 max_halvings: int = 30) -> GaussNewtonResult:
    """Minimise ½‖r(θ)‖² by Gauss–Newton with step halving (eqs. 8–15 of the NPID paper).

    Parameters
    ----------
    residual : callable
        ``residual(theta) -> r``, a 1-D array of N residuals (e.g. measured
        minus modelled output, in the output's unit), N >= number of parameters.
    theta0 : array_like
        Start values (their units are the parameters' own).
    jacobian : callable, optional
        ``jacobian(theta) -> J`` with ``J[i, k] = ∂r_i/∂θ_k``, shape (N, p).
        Default: central finite differences with steps ε^{1/3}·max(|θ_k|, 1).
    max_iter : int, default 50
        Maximum Gauss–Newton steps.
    tol : float, default 1e-8
        Stop when the cost falls by less than ``tol`` (relative) in a step, or
        the step is smaller than ``tol·(‖θ‖ + tol)``.
    max_halvings : int, default 30
        How often a step may be halved before giving up.

    Returns
    -------
    GaussNewtonResult

    Raises
    ------
    ValueError
        If ``theta0`` is not a finite 1-D array, ``residual(theta0)`` is not a
        finite 1-D array with at least as many entries as parameters, or
        ``max_iter``/``tol``/``max_halvings`` are out of range or not numbers (the
        counts: whole numbers), each named.

    Examples
    --------
    The paper's eq. 5, ``f(x) = a₀(1 − e^{−a₁x})``:

    >>> x = np.array([0.25, 0.75, 1.25, 1.75, 2.25])
    >>> y = np.array([0.28, 0.57, 0.68, 0.74, 0.79])
    >>> fit = gauss_newton(lambda a: y - a[0] * (1 - np.exp(-a[1] * x)), [1.0, 1.0])
    >>> np.round(fit.theta, 4)
    array([0.7919, 1.6751])
    """
    theta = np.array(theta0, dtype=float)
    if theta.ndim != 1 or theta.size == 0 or not np.all(np.isfinite(theta)):
        raise ValueError(f"theta0 must be a non-empty 1-D array of finite numbers, got {theta0!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    check.positive("tol", tol, where="gauss_newton")
    max_halvings = check.count("max_halvings", max_halvings, 0, where="gauss_newton")
    r = np.asarray(residual(theta), dtype=float)
    n_fev = 1
    if r.ndim != 1:
        raise ValueError(f"residual must return a 1-D array, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("residual(theta0) is not finite: start from parameters at which the "
                         "model can be evaluated")
    if r.size < theta.size:
        raise ValueError(f"residual returns {r.size} values for {theta.size} parameters: "
                         "the problem is underdetermined")
    cost = 0.5 * float(r @ r)
    history = [cost]
    halvings = 0
    converged, message = False, f"stopped after max_iter = {max_iter} iterations"
    iterations = 0
    jac = None
    for iterations in range(1, max_iter + 1):
        if jacobian is None:
            jac = _finite_difference(residual, theta, r)
            n_fev += 2 * theta.size
        else:
            jac = np.asarray(jacobian(theta), dtype=float)
            if jac.shape != (r.size, theta.size):
                raise ValueError(f"jacobian must return shape {(r.size, theta.size)}, got "
                                 f"{jac.shape}")
        if cost == 0.0:
            converged, message = True, "the residual is exactly zero"
            iterations -= 1
            break
        # Eq. 14: ΔA = (ZᵀZ)⁻¹ZᵀD with Z = −J and D = r, solved as least squares.
        step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
        lam = 1.0
        for _ in range(max_halvings + 1):
            trial = theta + lam * step
            r_new = np.asarray(residual(trial), dtype=float)
            n_fev += 1
            with np.errstate(over="ignore", invalid="ignore"):
                cost_new = 0.5 * float(r_new @ r_new) if np.all(np.isfinite(r_new)) \
                    else np.inf
            if cost_new <= cost:
                break
            lam *= 0.5
            halvings += 1
        else:
            gradient = jac.T @ r
            converged = bool(np.linalg.norm(gradient, np.inf) <=
                             np.sqrt(tol) * max(1.0, cost))
            message = ("no step along the Gauss–Newton direction lowers the cost: at a "
                       "minimum to working precision" if converged else
                       "no step along the Gauss–Newton direction lowers the cost (try other "
                       "start values)")
            history.append(cost)
            break
        reduction = cost - cost_new
        moved = lam * np.linalg.norm(step)
        theta, r, cost = trial, r_new, cost_new
        history.append(cost)
        if reduction <= tol * history[-2]:
            converged, message = True, f"the cost fell by less than tol = {tol:g} (relative)"
            break
        if moved <= tol * (np.linalg.norm(theta) + tol):
            converged, message = True, f"the step was smaller than tol = {tol:g} (relative)"
            break
    if jacobian is None:
        jac = _finite_difference(residual, theta, r)
        n_fev += 2 * theta.size
    else:
        jac = np.asarray(jacobian(theta), dtype=float)
    return GaussNewtonResult(theta=theta, cost=cost, cost_history=np.asarray(history),
                             iterations=iterations, converged=converged, message=message,
                             jacobian=jac, n_fev=n_fev, step_halvings=halvings)


# ------------------------------------------------------- the paper's second-order model
def second_order_residual(data) -> Callable[[np.ndarray], np.ndarray]:
    """Residual ``θ = (k, a₁, a₀) ↦ y − ŷ`` of the model ``k/(s² + a₁s + a₀)``.

    ŷ is the free-run (output-error) simulation of the continuous model under
    a zero-order hold of ``data.u``, starting at rest; in ``data.y``'s unit.
    Trial parameters so unstable that the simulation overflows give an
    infinite residual (:func:`gauss_newton` then halves its step).

    Parameters
    ----------
    data : labkit.data.Dataset
        Input ``u`` and output ``y``, at least 4 samples; the record should start
        at rest.

    Returns
    -------
    callable
        ``residual(theta) -> ndarray`` of shape (len(data),): ``y − ŷ`` (output
        unit) for ``theta = (k, a₁, a₀)``, for :func:`gauss_newton`.

    Raises
    ------
    ValueError
        If the data is malformed, not finite or has fewer than 4 samples.
    """
    u, y, ts = check_io(data, min_samples=4)

    def residual(theta: np.ndarray) -> np.ndarray:
        k, a1, a0 = theta
        with np.errstate(all="ignore"):
            try:
                b, a = zoh_filter([k], [1.0, a1, a0], ts)
            except (np.linalg.LinAlgError, ValueError):   # overflowed: wildly unstable θ
                return np.full(y.size, np.inf)
            return y - lfilter(b, a, u)

    return residual


def _second_order_start(data) -> np.ndarray:
    """(k, a₁, a₀) from an ARX(2, 2, 1) fit, its poles mapped to s, k by linear LS."""
    u, y, ts = check_io(data, min_samples=8)
    model = arx(data, 2, 2, 1)
    s = _stable_s_poles(model.poles(), ts, y.size)
    den = np.real(np.poly(s))
    b, a = zoh_filter([1.0], den, ts)
    unit = lfilter(b, a, u)
    k = float(unit @ y / (unit @ unit)) if np.any(unit) else 1.0
    return np.array([k, den[1], den[2]])


def fit_second_order_gn(data, theta0=None, *, max_iter: int = 50,
                        tol: float = 1e-10) -> TFModel:
    """Fit the NPID paper's second-order model ``k/(s² + a₁s + a₀)`` by Gauss–Newton.

    Parameters
    ----------
    data : labkit.data.Dataset
        Input ``u`` (V) and output ``y`` (e.g. table speed, m/s or rad/s),
        any sample time (s); the record should start at rest.
    theta0 : array_like of 3, optional
        Start values ``(k, a₁, a₀)`` (units: y-unit·s⁻²/u-unit, s⁻¹, s⁻²).
        Default: from an ARX(2, 2, 1) fit mapped to continuous time.
    max_iter, tol
        Passed to :func:`gauss_newton`.

    Returns
    -------
    TFModel
        The fitted model, with the Gauss–Newton record in ``.gn``
        (:class:`GaussNewtonResult`: cost history, iterations, parameter ``.std``).

    Raises
    ------
    ValueError
        Non-finite data, too few samples, or a bad ``theta0``.

    Notes
    -----
    The paper writes the speed model as ``y(s)/u(s) = k/(a_n sⁿ + … + a₀)``
    (eq. 16) and, for its "second order model" of the lead-screw table
    (Table 2, MSE 0.1973 against 0.05912 for the nonlinear ARX), takes n = 2,
    fitted in MATLAB's System Identification Toolbox from a random ±5 V input
    held for 50 ms. Eq. 16's k, a₂, a₁, a₀ are only defined up to a common
    factor, so here a₂ = 1 (the toolbox's monic convention) and
    θ = (k, a₁, a₀). The paper does not say which error the toolbox
    minimised; we minimise the output (simulation) error — ``{D}`` of eq. 12
    is measured minus *simulated* output, ``[Z]`` the sensitivity of the
    simulation to θ — which is what the toolbox's ``tfest`` does for this
    structure, so the result equals ``tfest(data, poles=2, zeros=0)``; the
    difference is the hand-written solver and the raw parametrisation (no
    rescaling, no stability constraint), which is the lesson.
    """
    u, y, ts = check_io(data, min_samples=8)
    if not np.any(u):
        raise ValueError("data.u is zero throughout: nothing excites the plant")
    residual = second_order_residual(data)
    if theta0 is None:
        theta0 = _second_order_start(data)
    theta0 = np.asarray(theta0, dtype=float)
    if theta0.shape != (3,):
        raise ValueError(f"theta0 must hold 3 values (k, a1, a0), got shape {theta0.shape}")
    gn = gauss_newton(residual, theta0, max_iter=max_iter, tol=tol)
    k, a1, a0 = gn.theta
    units = getattr(data, "units", {}) or {}
    model = TFModel([k], [1.0, a1, a0], Ts=ts, residuals=residual(gn.theta), y_est=y,
                    units={c: units[c] for c in ("u", "y") if c in units}, n_params=3)
    model.gn = gn
    return model
