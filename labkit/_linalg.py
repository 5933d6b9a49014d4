"""Small linear-algebra helpers shared by the simulators, the identification and the tuning code:
the exact zero-order hold of a state-space system (batched) and of a transfer function with a
delay."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from scipy.signal import ss2tf, tf2ss

__all__ = ["zoh", "zoh_filter"]


def zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Φ, Γ) by one matrix exponential.

    scipy's ``cont2discrete`` does the same for one system; this form also takes
    stacked (batch, n, n) matrices, which the batched simulator needs.
    """
    n, m = a.shape[-1], b.shape[-1]
    big = np.zeros(a.shape[:-2] + (n + m, n + m))
    big[..., :n, :n] = a * h
    big[..., :n, n:] = b * h
    e = expm(big)
    return e[..., :n, :n], e[..., :n, n:]


# ---------------------------------------------- exact discretisation of a transfer function
def _split_delay(delay: float, Ts: float) -> tuple[int, float]:
    """Whole samples d and remainder f (0 <= f < Ts) of a delay τ = d·Ts + f."""
    d = int(np.floor(delay / Ts + 1e-9))
    f = delay - d * Ts
    if f < 1e-9 * Ts:
        f = 0.0
    return d, f


def _zoh_ss_filters(A, B, C, D, Ts: float, delay: float = 0.0):
    """lfilter coefficients of each output of (A, B, C, D) under ZOH with an input delay.

    ``C`` has one row per output, ``D`` one value per output. Returns
    ``(nums, den)``: ``nums`` shape (outputs, L) and ``den`` shape (L,), both in
    powers of z⁻¹, so ``lfilter(nums[i], den, u)`` is output i sampled at the
    sample instants, exactly, for ``u`` held constant over each sample.

    With τ = d·Ts + f the state update is
    ``x[k+1] = Φ x[k] + Γ₀ u[k−d] + Γ₁ u[k−d−1]``, where Γ₀ integrates the
    last ``Ts − f`` of the interval and Γ₁ = e^{A(Ts−f)} Γ(f) the first ``f``.
    """
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float).reshape(-1, 1)
    C = np.atleast_2d(np.asarray(C, float))
    D = np.atleast_1d(np.asarray(D, float))
    n = A.shape[0]
    d, f = _split_delay(delay, Ts)
    shift = 1 if f > 0 else 0     # feedthrough: y(k) gets D·u(k − d − [f > 0])
    if n == 0:
        nums = np.zeros((D.size, 2))
        nums[:, shift] = D
        den = np.array([1.0, 0.0])
    else:
        phi, _ = zoh(A, B, Ts)
        phi_rest, gam0 = zoh(A, B, Ts - f)
        zeros_d = np.zeros((C.shape[0], 1))
        num0, den = ss2tf(phi, gam0, C, zeros_d)  # may carry a leading zero
        num0 = np.atleast_2d(num0)
        nums = np.zeros((C.shape[0], n + 2))
        nums[:, :n + 1] += num0
        if f > 0:
            _, gam_f = zoh(A, B, f)
            num1, _ = ss2tf(phi, phi_rest @ gam_f, C, zeros_d)   # Γ₁ = e^{A(Ts−f)} Γ(f)
            nums[:, 1:] += np.atleast_2d(num1)
        nums[:, shift:shift + n + 1] += D[:, None] * den[None, :]
        den = np.concatenate([den, [0.0]])
    if d:
        nums = np.concatenate([np.zeros((nums.shape[0], d)), nums], axis=1)
        den = np.concatenate([den, np.zeros(d)])
    return nums, den


def zoh_filter(num, den, Ts: float, delay: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``num(s)/den(s)·e^{−delay·s}`` as lfilter (b, a).

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients in s, highest power first (``len(num) <= len(den)``).
    Ts : float
        Sample time (s).
    delay : float, default 0
        Input delay τ (s), ``>= 0``; need not be a whole number of samples.

    Returns
    -------
    b, a : ndarray
        Coefficients in powers of z⁻¹ for :func:`scipy.signal.lfilter`: the
        output at the sample instants for an input held over each sample.
    """
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    den = np.trim_zeros(den, "f")
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    if num.size > den.size:
        raise ValueError("num has a higher degree than den: the transfer function is improper")
    if not (np.isfinite(Ts) and Ts > 0):
        raise ValueError(f"Ts must be > 0 (s), got {Ts}")
    if not (np.isfinite(delay) and delay >= 0):
        raise ValueError(f"delay must be finite and >= 0 (s), got {delay}")
    if den.size == 1:
        A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [num[-1] / den[0]]
    else:
        A, B, C, D = tf2ss(num, den)
        D = np.atleast_1d(D).ravel()
    nums, a = _zoh_ss_filters(A, B, C, D, Ts, delay)
    return nums[0], a
