"""Small numerical helpers shared by the simulators, the identification and the tuning code:
the exact zero-order hold of a state-space system (batched) and of a transfer function with a
delay, and the per-tick clip.

scipy.signal is imported in the functions that use it: the rig's host and board import this
module and never need it (1.5 s; ``tests/system/test_first_run.py``)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["zoh", "zoh_filter", "expm_stack", "siso_polynomials", "clip"]

# clip: what numpy.clip computes for float arrays and two bounds (its own ufunc), without its
# Python wrapper: ≈3 µs a call, which the simulators' per-tick laws pay several times.
try:
    from numpy._core.umath import clip
except ImportError:  # another numpy's layout: its public wrapper, the same values
    clip = np.clip

# Padé(13) numerator coefficients and the norm below which it is accurate to double precision
# (Higham, "The scaling and squaring method for the matrix exponential revisited", 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152
# Lower degrees, as scipy (Higham 2005, table 2.3): degree, largest 1-norm, coefficients.
_PADE_LOW = ((3, 1.495585217958292e-2, (120.0, 60.0, 12.0, 1.0)),
             (5, 2.539398330063230e-1, (30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0)),
             (7, 9.504178996162932e-1, (17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0,
                                        1512.0, 56.0, 1.0)),
             (9, 2.097847961257068, (17643225600.0, 8821612800.0, 2075673600.0, 302702400.0,
                                     30270240.0, 2162160.0, 110880.0, 3960.0, 90.0, 1.0)))


def siso_polynomials(sys) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of a single-input single-output transfer function, leading
    zeros trimmed (highest power first, as :func:`numpy.polyval` takes them)."""
    num, den = (np.trim_zeros(np.atleast_1d(np.asarray(p, float)), "f")
                for p in (sys.num[0][0], sys.den[0][0]))
    return (num if num.size else np.zeros(1)), den


def zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Φ, Γ) by one matrix exponential.

    scipy's ``cont2discrete`` does the same for one system; this form also takes
    stacked (batch, n, n) matrices, which the batched simulator needs.

    Parameters
    ----------
    a : numpy.ndarray, shape (..., n, n)
        State matrix (1/s), one system or a stack.
    b : numpy.ndarray, shape (..., n, m)
        Input matrix (state units per input unit per s).
    h : float
        Hold (sample) time (s).

    Returns
    -------
    phi : numpy.ndarray, shape (..., n, n)
        e^(A·h), the state transition over one hold.
    gam : numpy.ndarray, shape (..., n, m)
        ∫₀ʰ e^(A·s) ds · B, the response to an input held over it.
    """
    n, m = a.shape[-1], b.shape[-1]
    big = np.zeros(a.shape[:-2] + (n + m, n + m))
    big[..., :n, :n] = a * h
    big[..., :n, n:] = b * h
    # One system too takes the stack's exponential (numpy only; scipy.linalg.expm's values to
    # double rounding, tests/_base/test_linalg.py): importing scipy.linalg was 0.26 s of a
    # first friction simulation's 0.58 s (tests/system/test_first_run.py).
    e = expm_stack(big)
    return e[..., :n, :n], e[..., :n, n:]


def expm_stack(a: np.ndarray) -> np.ndarray:
    """The matrix exponential of one matrix (n, n) or of each of a stack (..., n, n), batched.

    Higham's scaling and squaring with a degree-13 Padé approximant, or a lower degree when
    every matrix of the stack is small enough (the algorithm of :func:`scipy.linalg.expm`),
    each matrix scaled by its own power of two. Written here
    because scipy runs its algorithm once per matrix of a stack: for 5000 closed loops that
    loop costs more than simulating them; these batched products take a few milliseconds.

    Only a matrix that would need more than :data:`_SQUARINGS_UNBALANCED` squarings is
    balanced first (a companion form whose entries span many decades: dozens of squarings
    amplify rounding); below that balancing costs more than the squarings it saves and, as
    scipy's expm, the matrix is used as it is.
    """
    shape = a.shape
    a = np.asarray(a, float).reshape((-1,) + shape[-2:])
    s = _squarings(a)
    d = np.ones(a.shape[:2])
    skewed = np.flatnonzero(s > _SQUARINGS_UNBALANCED)
    if skewed.size:
        a = a.copy()
        a[skewed], d[skewed] = _balance(a[skewed])
        s[skewed] = _squarings(a[skewed])
    a = a / (2.0 ** s)[:, None, None]
    eye = np.broadcast_to(np.eye(shape[-1]), a.shape)
    largest = float(np.abs(a).sum(axis=-2).max(initial=0.0))
    low = [(b, degree) for degree, theta, b in _PADE_LOW if largest <= theta]
    if low:   # the whole stack small (a fine grid): a lower degree, as scipy picks one
        b, degree = low[0]
        powers = [eye, a @ a]                                     # I, A², A⁴, … A^(degree−1)
        while len(powers) < (degree + 1) // 2:
            powers.append(powers[-1] @ powers[1])
        u = a @ sum(b[2 * k + 1] * x for k, x in enumerate(powers))
        v = sum(b[2 * k] * x for k, x in enumerate(powers))
    else:
        b = _PADE13
        a2 = a @ a
        a4 = a2 @ a2
        a6 = a4 @ a2
        u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
                 + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
        v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 \
            + b[0] * eye
    e = np.linalg.solve(v - u, v + u)
    with np.errstate(over="ignore", invalid="ignore"):   # a wildly unstable loop: inf, flagged
        for j in range(int(s.max(initial=0))):            # by the caller, as scipy's would be
            more = s > j
            if more.all():                                # the same products, not gathered
                e = e @ e
            else:
                e[more] = e[more] @ e[more]
    if skewed.size:
        e *= d[:, :, None] / d[:, None, :]                        # undo the balancing
    return e.reshape(shape)


def _squarings(a: np.ndarray) -> np.ndarray:
    """How many times each matrix must be halved for the degree-13 Padé approximant
    (its 1-norm at most θ₁₃)."""
    norm = np.abs(a).sum(axis=-2).max(axis=-1)                 # 1-norm of each matrix
    with np.errstate(divide="ignore"):
        return np.maximum(0, np.ceil(np.log2(norm / _THETA13))).astype(int)


_SQUARINGS_UNBALANCED = 4   # up to this many squarings a matrix is not balanced first


def _balance(a: np.ndarray, sweeps: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal similarity D⁻¹AD of each matrix of a stack, rows and columns of one size.

    The Parlett–Reinsch iteration with powers of two (LAPACK's ``gebal`` without
    permutations; exact in floating point), vectorised over the stack. A companion form
    whose entries span many decades (a transfer function's) otherwise forces dozens of
    squarings, which amplify rounding; e^A = D e^(D⁻¹AD) D⁻¹. Returns (D⁻¹AD, diag D).
    """
    if a.shape[0] <= _FEW:   # a harmony search's batch, a Nelder–Mead step: faster one by one
        pairs = [_balance_one(matrix.tolist(), sweeps) for matrix in a]
        return np.array([b for b, _ in pairs]), np.array([d for _, d in pairs])
    a = a.copy()
    n, m, _ = a.shape
    d = np.ones((n, m))
    others = [np.flatnonzero(np.arange(m) != i) for i in range(m)]
    # A row that is zero in every matrix (zoh's input rows) is never scaled: skip it.
    scalable = np.flatnonzero(np.any(a != 0, axis=(0, 2)))
    for _ in range(sweeps):
        changed = False
        for i in scalable:
            c = np.abs(a[:, others[i], i]).sum(axis=1)          # column i without a_ii
            r = np.abs(a[:, i, others[i]]).sum(axis=1)          # row i without a_ii
            ok = (c > 0) & (r > 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                f = np.where(ok, 2.0 ** np.round(0.5 * np.log2(r / c)), 1.0)
            f = np.where(ok & ((c * f + r / f) < 0.95 * (c + r)), f, 1.0)
            if np.any(f != 1.0):
                changed = True
                a[:, :, i] *= f[:, None]
                a[:, i, :] /= f[:, None]
                d[:, i] *= f
        if not changed:
            break
    return a, d


_FEW = 16   # up to this many matrices, Python floats beat numpy's per-call cost (a sweep is
           # some 200 numpy calls; a 6×6 matrix in Python floats, some 30 µs)


def _balance_one(a: list[list[float]], sweeps: int) -> tuple[list[list[float]], list[float]]:
    """:func:`_balance` of one matrix in Python floats, bit for bit the same (tested): numpy's
    per-call overhead on a stack of a few matrices is most of their closed loops' simulation.

    A zero row (the input rows of :func:`zoh`'s augmented matrix) is never scaled, so its
    column is not summed; up to 8×8 the 7 off-diagonal terms are summed in order inline, as
    numpy sums fewer than 8 (1.7× faster than building the lists: a harmony search balances
    1250 matrices)."""
    m = len(a)
    d = [1.0] * m
    short = m <= 8
    for _ in range(sweeps):
        changed = False
        for i in range(m):
            a_i = a[i]
            if short:
                r = 0.0
                for j in range(m):
                    if j != i:
                        r += abs(a_i[j])
                if not r > 0:
                    continue
                c = 0.0
                for j in range(m):
                    if j != i:
                        c += abs(a[j][i])
            else:
                row_i = [abs(x) for x in a_i]
                del row_i[i]
                r = _numpy_sum(row_i)
                if not r > 0:
                    continue
                column_i = [abs(row[i]) for row in a]
                del column_i[i]
                c = _numpy_sum(column_i)
            if c > 0:
                f = _power_of_two(r / c)
                # an extreme ratio gives 0 or inf, which numpy's test refuses too
                if f != 1.0 and 0.0 < f < math.inf and (c * f + r / f) < 0.95 * (c + r):
                    changed = True
                    for row in a:
                        row[i] *= f
                    a[i] = [x / f for x in a_i]
                    d[i] *= f
        if not changed:
            break
    return a, d


def _power_of_two(ratio: float) -> float:
    """``2 ** round(log2(ratio) / 2)`` exactly as numpy computes it in :func:`_balance`.

    math's log2 may differ from numpy's in the last bit, which changes the rounded
    exponent only when log2(ratio)/2 lies within rounding of a half-integer: there (and
    for a ratio of 0, inf or NaN) numpy's own expression decides, elsewhere math's (6× faster).
    """
    if 0.0 < ratio < math.inf:
        half = 0.5 * math.log2(ratio)
        if abs(half) < 1000.0 and abs(half - math.floor(half) - 0.5) > 1e-9:
            return math.ldexp(1.0, round(half))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return float((2.0 ** np.round(0.5 * np.log2(np.array([ratio]))))[0])


def _numpy_sum(v: list[float]) -> float:
    """``numpy.sum`` of a short float64 vector in the same order: a plain sum below 8
    elements, 8 interleaved partial sums up to 128 (numpy's pairwise summation)."""
    n = len(v)
    if n < 8:
        total = 0.0
        for x in v:
            total += x
        return total
    if n < 16:  # the loops' usual size, written out
        total = ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))
        for x in v[8:]:
            total += x
        return total
    if n > 128:
        return float(np.sum(np.array(v)))
    r = v[:8]
    i = 8
    while i < n - n % 8:
        r = [r[j] + v[i + j] for j in range(8)]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for x in v[i:]:
        total += x
    return total


# ---------------------------------------------- exact discretisation of a transfer function
def split_delay(delay: float, Ts: float) -> tuple[int, float]:
    """Whole samples d and remainder f (0 <= f < Ts) of a delay τ = d·Ts + f."""
    d = int(np.floor(delay / Ts + 1e-9))
    f = delay - d * Ts
    if f < 1e-9 * Ts:
        f = 0.0
    return d, f


def zoh_ss_filters(A, B, C, D, Ts: float, delay: float = 0.0):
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
    d, f = split_delay(delay, Ts)
    shift = 1 if f > 0 else 0     # feedthrough: y(k) gets D·u(k − d − [f > 0])
    if n == 0:
        nums = np.zeros((D.size, 2))
        nums[:, shift] = D
        den = np.array([1.0, 0.0])
    else:
        from scipy.signal import ss2tf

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
        from scipy.signal import tf2ss

        A, B, C, D = tf2ss(num, den)
        D = np.atleast_1d(D).ravel()
    nums, a = zoh_ss_filters(A, B, C, D, Ts, delay)
    return nums[0], a
