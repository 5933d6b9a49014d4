"""Residual analysis: is what the model leaves over white, and unrelated to the input?

For a model that has captured the dynamics, the one-step prediction errors
``e(k) = y(k) − ŷ(k | k−1)`` should be

* **white** — their autocorrelation r_ee(τ) ≈ 0 for every lag τ ≠ 0
  (otherwise the past of e predicts its future: a noise model is missing or
  the orders are too low);
* **independent of the input** — the cross-correlation r_eu(τ) ≈ 0 for
  τ >= 0 (otherwise part of the input's effect was not modelled).

Correlations are normalised (r_ee(0) = 1, r_eu divided by the standard
deviations of e and u, both with their means removed). For white e and N
residuals each one is approximately N(0, 1/N), so ±2.58/√N is the 99 %
confidence band drawn in :meth:`ResidualTest.plot`, and lags outside it are
flagged one by one.

Judging 25 lags one at a time at 1 % each would reject a perfect model about
one time in five (1 − 0.99²⁵ ≈ 0.22), so the pass/fail verdict uses one joint
test per property at the 1 % level:

* whiteness — the Ljung–Box statistic ``Q = N(N+2) Σ_{τ=1}^{M} r_ee(τ)²/(N−τ)``,
  χ² with M degrees of freedom;
* independence — ``S = N r̂ᵀ R_u⁻¹ r̂ / λ`` over lags τ = 0…M (Ljung, *System
  Identification*, 2nd ed., §16.6), which accounts for a coloured input:
  χ² with M + 1 degrees of freedom (the rank of the lagged-input matrix if less).

Negative lags of r_eu (e before u) are shown but not tested: in closed-loop
data the controller makes u depend on past e, so they are nonzero even for a
perfect model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from ._base import check_io, check_order

__all__ = ["residual_test", "ResidualTest"]

_Z99 = 2.58  # two-sided 99 % point of the standard normal


@dataclass
class ResidualTest:
    """Result of :func:`residual_test`.

    Attributes
    ----------
    residuals : ndarray
        One-step prediction errors ``y − ŷ`` used (output unit), after the
        model's first ``max_lag`` samples.
    lags : ndarray
        0…M (samples) for :attr:`autocorr`.
    autocorr : ndarray
        Normalised autocorrelation r_ee(τ) of the residuals (1).
    cross_lags : ndarray
        −M…M (samples) for :attr:`crosscorr`; positive: the input leads.
    crosscorr : ndarray
        Normalised cross-correlation r_eu(τ) = corr(e(k+τ), u(k)) (1).
    bound : float
        The 99 % band ±2.58/√N.
    acf_outside, ccf_outside : ndarray of bool
        Per lag, outside the band (autocorrelation lags 1…M, cross lags −M…M).
    white, independent, passed : bool
        Joint tests at the 1 % level (see the module docstring); ``passed`` is both.
    q_white, p_white : float
        Ljung–Box statistic and its p-value.
    s_independent, p_independent : float
        Input-independence statistic and its p-value.
    Ts : float
        Sample time (s), for the plot's time axis.
    level : float
        Significance level of :attr:`white` and :attr:`independent` (0.01: 1 %).
    """

    residuals: np.ndarray = field(repr=False)
    lags: np.ndarray = field(repr=False)
    autocorr: np.ndarray = field(repr=False)
    cross_lags: np.ndarray = field(repr=False)
    crosscorr: np.ndarray = field(repr=False)
    bound: float
    acf_outside: np.ndarray = field(repr=False)
    ccf_outside: np.ndarray = field(repr=False)
    q_white: float
    p_white: float
    s_independent: float
    p_independent: float
    Ts: float
    level: float = 0.01

    @property
    def n(self) -> int:
        """Number of residuals N."""
        return self.residuals.size

    @property
    def white(self) -> bool:
        """The residuals pass the whiteness (Ljung–Box) test at the 1 % level."""
        return bool(self.p_white > self.level)

    @property
    def independent(self) -> bool:
        """The residuals pass the input-independence test at the 1 % level."""
        return bool(self.p_independent > self.level)

    @property
    def passed(self) -> bool:
        """Both tests passed."""
        return self.white and self.independent

    def __str__(self) -> str:
        m = self.lags[-1]
        verdict = "PASSED" if self.passed else "FAILED"
        return (f"Residual test over {m} lags, N = {self.n} ({verdict}, 1 % level)\n"
                f"  whiteness:    Ljung-Box Q = {self.q_white:.3g}, p = {self.p_white:.3g} "
                f"({'white' if self.white else 'NOT white'}); "
                f"{int(self.acf_outside.sum())} of {m} lags outside ±{self.bound:.3g}\n"
                f"  independence: S = {self.s_independent:.3g}, p = {self.p_independent:.3g} "
                f"({'independent' if self.independent else 'correlated with u'}); "
                f"{int(self.ccf_outside[m:].sum())} of {m + 1} lags >= 0 outside the band")

    def plot(self, axes=None):
        """Autocorrelation (top) and input cross-correlation (bottom) with the 99 % band.

        Lags outside the band are marked in red, and a failed test's title too.

        Parameters
        ----------
        axes : pair of matplotlib.axes.Axes, optional
            Axes for the autocorrelation and the cross-correlation; default: a new
            two-row figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure holding the axes.
        """
        from ..plots import figure

        if axes is None:
            fig, grid = figure(2, 1, figsize=(8, 5))
            ax_e, ax_u = grid[:, 0]
        else:
            ax_e, ax_u = axes
            fig = ax_e.figure
        for ax, lags, values, ok, title in (
                (ax_e, self.lags[1:], self.autocorr[1:], self.white,
                 f"autocorrelation of residuals — {'white' if self.white else 'NOT white'} "
                 f"(Ljung–Box p = {self.p_white:.2g})"),
                (ax_u, self.cross_lags, self.crosscorr, self.independent,
                 f"cross-correlation residuals–input — "
                 f"{'independent' if self.independent else 'NOT independent'} "
                 f"(p = {self.p_independent:.2g})")):
            ax.axhspan(-self.bound, self.bound, color="C0", alpha=0.15,
                       label=f"99 % band ±{self.bound:.3g}")
            outside = np.abs(values) > self.bound
            ax.vlines(lags, 0, values, color="C0", lw=1.2)
            ax.plot(lags[~outside], values[~outside], "o", color="C0", ms=4)
            ax.plot(lags[outside], values[outside], "o", color="C3", ms=5,
                    label="outside the band")
            ax.axhline(0, color="k", lw=0.8)
            ax.set_title(title, color="k" if ok else "#B00020")
            ax.set_ylabel("correlation (1)")
            ax.legend(loc="best", fontsize=8)
        ax_e.set_xlabel("lag τ (samples)")
        ax_u.set_xlabel(f"lag τ (samples, Ts = {self.Ts:g} s; τ > 0: input leads)")
        return fig


def residual_test(model, data, lags: int = 25) -> ResidualTest:
    """Whiteness and input-independence tests of a model's one-step residuals.

    Parameters
    ----------
    model : labkit.identify.Model
        Any identified model; its ``predict(data, 1)`` gives the residuals
        (for an output-error model that is its simulation error).
    data : labkit.data.Dataset
        Data to test on — ideally validation data not used in the fit.
    lags : int, default 25
        Number of lags M (samples), ``>= 1``.

    Returns
    -------
    ResidualTest
        Correlations, the ±2.58/√N band, ``.white``, ``.independent``,
        ``.passed`` and ``.plot()``.

    Raises
    ------
    ValueError
        If ``lags`` is not an integer >= 1, there are too few samples for
        the lags (N must exceed 4·M), the data is not finite, or ``data.u``
        is constant (no cross-correlation to test).
    """
    m = check_order("lags", lags, minimum=1)
    u, y, ts = check_io(data)
    start = int(getattr(model, "max_lag", 0))
    e = (y - np.asarray(model.predict(data, 1), dtype=float))[start:]
    u = u[start:]
    n = e.size
    if n <= 4 * m:
        raise ValueError(f"data leaves {n} residuals, too few for lags={m} (need more than "
                         f"{4 * m}); use fewer lags or more data")
    if not np.all(np.isfinite(e)):
        raise ValueError("the model's predictions on data are not finite")
    e_c = e - e.mean()
    u_c = u - u.mean()
    var_e, var_u = float(e_c @ e_c) / n, float(u_c @ u_c) / n
    if var_u <= 1e-24 * max(1.0, float(np.max(np.abs(u))) ** 2):
        raise ValueError("data.u is constant: the cross-correlation test needs a varying input")
    if var_e == 0:
        var_e = np.finfo(float).tiny  # a perfect model: every correlation is 0
    full = np.correlate(e_c, e_c, mode="full")[n - 1:n + m] / n
    acf = full / var_e
    ccf = np.array([_xcorr(e_c, u_c, tau) for tau in range(-m, m + 1)]) / np.sqrt(var_e * var_u)
    bound = _Z99 / np.sqrt(n)
    taus = np.arange(1, m + 1)
    q = float(n * (n + 2) * np.sum(acf[1:] ** 2 / (n - taus)))
    # Independence: S = ‖projection of e onto the span of u(k), …, u(k−M)‖² / λ.
    phi = np.column_stack([u_c[m - tau:n - tau] for tau in range(m + 1)])
    et = e_c[m:]
    coef, _, rank, _ = np.linalg.lstsq(phi, et, rcond=None)
    s_stat = float(np.sum((phi @ coef) ** 2) / (var_e * 1.0))
    return ResidualTest(residuals=e, lags=np.arange(m + 1), autocorr=acf,
                        cross_lags=np.arange(-m, m + 1), crosscorr=ccf, bound=float(bound),
                        acf_outside=np.abs(acf[1:]) > bound, ccf_outside=np.abs(ccf) > bound,
                        q_white=q, p_white=float(chi2.sf(q, m)), s_independent=s_stat,
                        p_independent=float(chi2.sf(s_stat, max(int(rank), 1))), Ts=ts)


def _xcorr(e: np.ndarray, u: np.ndarray, tau: int) -> float:
    """(1/N) Σ_k e(k+τ) u(k): τ > 0 correlates e with earlier inputs."""
    n = e.size
    if tau >= 0:
        return float(e[tau:] @ u[:n - tau]) / n
    return float(e[:n + tau] @ u[-tau:]) / n
