"""The Routh–Hurwitz test, row by row, and the gains K for which D(s) + K·N(s) is stable.

Conventions
-----------
* A polynomial is its coefficients, highest power first (numpy's order), real.
* :func:`routh_table` builds the array as a textbook does: the first two rows are the even-
  and odd-indexed coefficients; each next entry is ``(a·d − b·c)/a`` of the two rows above
  (written out here, since the rows are the lesson). A zero that appears first in a row is
  replaced by a small ε > 0 (the limit argument); a row of zeros is replaced by the
  derivative of the auxiliary polynomial of the row above, which marks roots symmetric about
  the origin (a pair on the imaginary axis: marginal stability).
* Roots at the origin (trailing zero coefficients) are factored out first and counted
  (:attr:`RouthTable.roots_at_origin`). The number of sign changes in the first column is the
  number of roots in the right half-plane (:attr:`RouthTable.unstable_roots`, equal to
  ``sum(np.roots(p).real > 0)`` when no root lies on the imaginary axis).
* :func:`stable_gains` carries K through the table as a polynomial ratio, so each first-column
  entry is a rational function of K: the loop is stable where all are positive, and the
  interval ends are roots of their numerators — the gains at which the root locus
  (:func:`labkit.analysis.locus.locus_geometry`) crosses the imaginary axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._base.linalg import siso_polynomials

__all__ = ["RouthTable", "routh_table", "stable_gains"]

#: The ε that stands for a zero first entry, and below which an entry counts as zero (both
#: relative to the polynomial's largest coefficient: rounding leaves ~1e-15 where a textbook
#: has 0).
EPSILON = 1e-9


def _coefficients(poly, where: str) -> np.ndarray:
    if isinstance(poly, str | bytes):
        raise ValueError(f"{where}: a polynomial of degree ≥ 1 is needed (coefficients, highest "
                         f"power first), got {poly!r}")
    p = np.atleast_1d(np.asarray(poly, dtype=float))
    if p.ndim != 1 or p.size < 2:
        raise ValueError(f"{where}: a polynomial of degree ≥ 1 is needed (coefficients, highest "
                         f"power first), got {np.asarray(poly).tolist()}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{where}: the coefficients must be finite, got {p.tolist()}")
    p = np.trim_zeros(p, "f")
    if p.size < 2:
        raise ValueError(f"{where}: the polynomial is a constant: no roots to test")
    return p


@dataclass(frozen=True)
class RouthTable:
    """The Routh array of a polynomial.

    Attributes
    ----------
    polynomial : numpy.ndarray
        The coefficients tested, highest power first.
    rows : tuple of numpy.ndarray
        One row per power, sⁿ first, padded with zeros to one length.
    epsilon_rows : tuple of int
        Rows whose zero first entry was replaced by ε.
    auxiliary_rows : tuple of int
        Rows of zeros replaced by the derivative of the auxiliary polynomial above them.
    roots_at_origin : int
        Roots at s = 0 (trailing zero coefficients), factored out before the array is built.
    """

    polynomial: np.ndarray
    rows: tuple
    epsilon_rows: tuple
    auxiliary_rows: tuple
    roots_at_origin: int = 0

    @property
    def first_column(self) -> np.ndarray:
        """The first entry of each row, sⁿ first."""
        return np.array([row[0] for row in self.rows])

    @property
    def unstable_roots(self) -> int:
        """Sign changes down the first column: the roots in the right half-plane."""
        signs = np.sign(self.first_column)
        return int(np.sum(signs[1:] != signs[:-1]))

    @property
    def stable(self) -> bool:
        """All roots in the open left half-plane: every first entry of one sign, and no row
        of zeros (which marks roots on the imaginary axis)."""
        return (self.unstable_roots == 0 and not self.auxiliary_rows and not self.epsilon_rows
                and self.roots_at_origin == 0)


def routh_table(polynomial) -> RouthTable:
    """The Routh array of a polynomial, with the ε and auxiliary-polynomial rules.

    Parameters
    ----------
    polynomial : array_like of float
        Coefficients, highest power first (e.g. ``[1, 6, 11, 6]`` for s³ + 6s² + 11s + 6).

    Returns
    -------
    RouthTable
        The rows, and which special rules were used.

    Raises
    ------
    ValueError
        If the polynomial is not finite or is a constant.

    Examples
    --------
    >>> routh_table([1, 2, 3, 10]).unstable_roots      # s³ + 2s² + 3s + 10: two RHP roots
    2
    """
    full = _coefficients(polynomial, "routh_table")
    p = np.trim_zeros(full, "b")                   # s^m factored out: m roots at the origin
    origin = full.size - p.size
    n = p.size - 1
    if n == 0:
        return RouthTable(polynomial=full, rows=(p.copy(),), epsilon_rows=(), auxiliary_rows=(),
                          roots_at_origin=origin)
    width = n // 2 + 1
    rows = [np.zeros(width), np.zeros(width)]
    rows[0][:len(p[0::2])] = p[0::2]
    rows[1][:len(p[1::2])] = p[1::2]
    eps_rows, aux_rows = [], []
    scale = float(np.max(np.abs(p)))
    for k in range(2, n + 1):
        above, top = rows[-1], rows[-2]
        above[np.abs(above) <= EPSILON * scale] = 0.0
        if np.all(above == 0):
            # the auxiliary polynomial of the row before, in powers s^(n-k+2), s^(n-k), …
            power = n - k + 2
            aux = np.zeros(width)
            for j in range(width):
                if power - 2 * j >= 0:
                    aux[j] = top[j] * (power - 2 * j)
            rows[-1] = above = aux
            aux_rows.append(k - 1)
        if above[0] == 0:
            above = above.copy()
            above[0] = EPSILON * scale
            rows[-1] = above
            eps_rows.append(k - 1)
        new = np.zeros(width)
        for j in range(width - 1):
            new[j] = (above[0] * top[j + 1] - top[0] * above[j + 1]) / above[0]
        rows.append(new)
    return RouthTable(polynomial=full, rows=tuple(rows), epsilon_rows=tuple(eps_rows),
                      auxiliary_rows=tuple(aux_rows), roots_at_origin=origin)


def _first_column_in_k(den: np.ndarray, num: np.ndarray) -> list[tuple[np.poly1d, np.poly1d]]:
    """The first column of the Routh array of D(s) + K·N(s), each entry a ratio of
    polynomials in K (numerator, denominator)."""
    n = den.size - 1
    num = np.r_[np.zeros(den.size - num.size), num]
    coeff = [np.poly1d([num[i], den[i]]) for i in range(den.size)]   # a_i(K) = N_i K + D_i
    width = n // 2 + 1
    one, zero = np.poly1d([1.0]), np.poly1d([0.0])
    rows = [[(coeff[i], one) if i < len(coeff) else (zero, one) for i in range(0, 2 * width, 2)],
            [(coeff[i], one) if i < len(coeff) else (zero, one) for i in range(1, 2 * width, 2)]]
    for _ in range(2, n + 1):
        top, above = rows[-2], rows[-1]
        a_num, a_den = above[0]
        new = []
        for j in range(width - 1):
            # (a·t_{j+1} − t₀·a_{j+1}) / a, each a ratio: combine numerators over denominators
            t1n, t1d = top[j + 1]
            t0n, t0d = top[0]
            a1n, a1d = above[j + 1]
            num_ = (a_num * t1n * t0d * a1d - t0n * a1n * a_den * t1d) * a_den
            den_ = a_den * t1d * t0d * a1d * a_num
            new.append((num_, den_))
        new.append((zero, one))
        rows.append(new)
    return [row[0] for row in rows]


def stable_gains(loop, *, k_max: float = 1e9) -> list[tuple[float, float]]:
    """The gains K > 0 for which the closed loop 1 + K·L(s) = 0 has every root in the left
    half-plane, from the Routh array carried through with K.

    Parameters
    ----------
    loop : control.TransferFunction or control.StateSpace
        L(s) = N(s)/D(s), continuous, single-input single-output, proper.
    k_max : float
        The largest gain searched (an interval open to infinity ends here, as ``inf``).

    Returns
    -------
    list of (float, float)
        The stable intervals of K, in increasing order (``inf`` as the end of an unbounded
        one); empty when no positive gain stabilises the loop.

    Raises
    ------
    ValueError
        If the loop is discrete, improper or its numerator is zero.
    """
    if loop.isdtime(strict=True):
        raise ValueError("stable_gains: a continuous loop L(s) is needed (Routh tests the "
                         "left half-plane; for z use the Jury test)")
    num, den = siso_polynomials(loop)
    num, den = np.trim_zeros(np.asarray(num, float), "f"), np.trim_zeros(np.asarray(den, float),
                                                                         "f")
    if num.size == 0 or not np.any(num):
        raise ValueError("stable_gains: the loop's numerator is zero")
    if num.size > den.size:
        raise ValueError("stable_gains: the loop is improper (more zeros than poles)")
    column = _first_column_in_k(den, num)
    ends = {0.0, float(k_max)}
    for n_k, d_k in column:
        for poly in (n_k, d_k):
            if poly.order >= 1 and np.any(poly.coeffs):
                for r in np.roots(poly.coeffs):
                    if abs(r.imag) < 1e-9 * max(1.0, abs(r.real)) and 0 < r.real < k_max:
                        ends.add(float(r.real))
    ends = sorted(ends)

    def stable_at(k: float) -> bool:
        return routh_table(np.polyadd(den, k * num)).stable

    intervals: list[tuple[float, float]] = []
    for lo, hi in zip(ends[:-1], ends[1:], strict=True):
        mid = lo + (hi - lo) / 2 if hi < k_max else lo * 2 + 1.0
        if stable_at(mid):
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    return [(lo, float("inf") if hi == k_max else hi) for lo, hi in intervals]
