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
