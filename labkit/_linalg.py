"""Small linear-algebra helpers shared by the simulators and the identification code."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["zoh"]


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
