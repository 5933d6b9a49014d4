"""Verdicts on a batch of closed loops from their poles: stable or not, and which pole says so."""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def stability_from_poles(poles: np.ndarray, continuous: bool) -> tuple[np.ndarray, list[str]]:
    """Per row: a stable flag and, if not stable, a message naming the worst pole.

    Parameters
    ----------
    poles : numpy.ndarray, shape (n, m)
        Closed-loop poles of each row (rad/s, or z for a sampled loop).
    continuous : bool
        Poles in the s-plane (True) or the z-plane (False).

    Returns
    -------
    stable : numpy.ndarray of bool, shape (n,)
    messages : list of str
    """
    if continuous:
        scale = np.maximum(1.0, np.abs(poles).max(axis=1))
        worst_i = np.argmax(poles.real, axis=1)
        stable = poles.real.max(axis=1) < -1e-9 * scale
    else:
        worst_i = np.argmax(np.abs(poles), axis=1)
        stable = np.abs(poles).max(axis=1) < 1 - 1e-9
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


def _fmt_pole(p: complex) -> str:
    if abs(p.imag) < 1e-12 * max(1.0, abs(p)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g} {'+' if p.imag >= 0 else '−'} {abs(p.imag):.4g}j"


def continuous_verdicts(A: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """:func:`stability_from_poles` of continuous system matrices (n, m, m), without
    computing the poles of the loops that are clearly stable.

    LAPACK's eigenvalues cost some 5 µs a small matrix, as much as simulating the loop;
    the Routh–Hurwitz test of A + σI (σ = 10⁻⁶·max(1, ‖A‖₁), so every pole's real part is
    below −σ, a thousand times the margin the poles' test asks for) proves most loops of a
    batch stable with a few array operations. The others, and any whose coefficients
    overflow, get their poles and the poles' verdict and message; so does every row of a
    batch smaller than :data:`_ROUTH_FROM`.
    """
    n, m, _ = A.shape
    if n < _ROUTH_FROM:
        return stability_from_poles(np.linalg.eigvals(A), continuous=True)
    stable = np.zeros(n, bool)
    msgs = [""] * n
    with np.errstate(all="ignore"):
        sigma = 1e-6 * np.maximum(1.0, np.abs(A).sum(axis=-2).max(axis=-1))
    proven = _routh_hurwitz(A + sigma[:, None, None] * np.eye(m))
    stable[proven] = True
    rest = np.flatnonzero(~proven)
    if rest.size:
        verdicts, why = stability_from_poles(np.linalg.eigvals(A[rest]), continuous=True)
        stable[rest] = verdicts
        for i, text in zip(rest, why, strict=True):
            msgs[i] = text
    return stable, msgs


_ROUTH_FROM = 32   # rows; below, the test's fixed cost (some 0.15 ms) is more than the poles'


@np.errstate(all="ignore")   # an overflow gives inf or nan, which fail the test
def _routh_hurwitz(A: np.ndarray) -> np.ndarray:
    """Rows whose characteristic polynomial passes the Routh–Hurwitz test (every pole in the
    open left half-plane). The coefficients by Faddeev–LeVerrier (m products), the Routh
    array's first column by its recurrence; a zero, negative or non-finite entry fails."""
    n, m, _ = A.shape
    eye = np.eye(m)
    coeffs = np.empty((n, m + 1))                    # s^m + c₁ s^(m−1) + … + c_m
    coeffs[:, 0] = 1.0
    M = np.broadcast_to(eye, A.shape)
    for k in range(1, m + 1):
        AM = A @ M
        coeffs[:, k] = -np.trace(AM, axis1=1, axis2=2) / k
        M = AM + coeffs[:, k, None, None] * eye
    ok = np.all(coeffs > 0, axis=1)
    upper, lower = coeffs[:, 0::2], coeffs[:, 1::2]
    for _ in range(m):
        if lower.shape[1] == 0:
            break
        ok &= lower[:, 0] > 0
        pad = np.zeros((n, max(0, upper.shape[1] - lower.shape[1] + 1)))
        below = np.concatenate([lower, pad], axis=1)
        nxt = (lower[:, :1] * upper[:, 1:] - upper[:, :1] * below[:, 1:upper.shape[1]]) \
            / lower[:, :1]
        upper, lower = lower, nxt
    return ok & np.isfinite(coeffs).all(axis=1)
