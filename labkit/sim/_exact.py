"""The exact path: a linear plant under a continuous, unlimited PID, solved on the time grid.

The closed loops of a whole batch of gain sets are built as stacked state spaces, a group
at a time, discretised with batched matrix exponentials (zero-order hold: the reference and
the disturbance are held between samples, exact for steps) and run by :func:`lti_response`:
by blocks of samples (exact to rounding, faster than stepping sample by sample) or, for a
large batch under an input that changes every sample, by the recursion itself.
"""

from __future__ import annotations

import numpy as np

from .._base.linalg import zoh
from ..controllers import PID
from ._plant import LoopPlant, mask_diverged
from ._stability import continuous_verdicts, stability_from_poles

__all__: list[str] = []

def exact_closed_loops(loop: LoopPlant, pid: PID, gains: np.ndarray, dt: float, r: np.ndarray,
                       dist: np.ndarray):
    """All closed loops with a filtered (or no) derivative, exactly, in one batch.

    Closed-loop state (x_plant, ξ = ∫e, x_f = filtered e), with e = r − y::

        u = (kp + kd·N)·e + ki·ξ − kd·N·x_f       ẋ_f = N·(e − x_f)

    Parameters
    ----------
    loop : LoopPlant
        A linear, continuous, strictly proper plant.
    pid : PID
        Template giving the derivative filter ``N`` (rad/s; ``None`` only if every kd is 0);
        its own gains are ignored.
    gains : numpy.ndarray, shape (n, 3)
        One (kp, ki, kd) per row.
    dt : float
        Grid step (s).
    r, dist : numpy.ndarray, shape (K,)
        Reference and input disturbance (plant-input unit), held between samples.

    Returns
    -------
    y, u : numpy.ndarray, shape (n, K)
        Outputs and controller outputs (without the disturbance), NaN in unstable rows
        from the divergence on.
    stable : numpy.ndarray of bool, shape (n,)
        From the closed-loop poles.
    messages : list of str
        Per row: why it is unstable, or "".

    Raises
    ------
    ValueError
        If the plant has direct feedthrough (D != 0).
    """
    if loop.d != 0:
        raise ValueError("the exact method needs a strictly proper plant (no direct "
                         "feedthrough D); use method='sampled'")
    n, m = gains.shape[0], loop.a.shape[0] + 2
    phi, gam = np.empty((n, m, m)), np.empty((n, m, 2))
    C, D = np.empty((n, 2, m)), np.empty((n, 2, 2))
    stable, msgs = np.empty(n, bool), []
    # The loops' matrices a group at a time: the batched exponential's and the stability
    # test's work arrays (a dozen (m+2)² matrices a loop) stay within the budget, whatever
    # the batch; the discretised loops (36 floats each for the motor) are kept for all.
    group = max(1, _working_floats(n) // (16 * (m + 2) ** 2))
    for first in range(0, n, group):
        rows = slice(first, min(n, first + group))
        A, B, C[rows], D[rows], A_modes = _closed_loop_matrices(loop, pid, gains[rows])
        stable[rows], why = continuous_verdicts(A_modes)
        msgs += why
        phi[rows], gam[rows] = zoh(A, B, dt)
    out = lti_response(phi, gam, C, D, (r, dist))
    return mask_diverged(out[:, 0], out[:, 1], r, stable, msgs)


def _closed_loop_matrices(loop: LoopPlant, pid: PID, gains: np.ndarray):
    """The stacked closed loops' (A, B, C, D) for inputs (r, d) and outputs (y, u), and A
    with the unused integrator's pole moved off the axis (for the stability verdict)."""
    n = gains.shape[0]
    a, b, c = loop.a, loop.b, loop.c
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
    return A, B, C, D, A_modes


def lti_response(phi, gam, C, D, u, out=None, floats=None) -> np.ndarray:
    """Outputs of stacked discrete systems x⁺ = Φx + Γu, y = Cx + Du from rest, input shared.

    Parameters
    ----------
    phi, gam, C, D : numpy.ndarray, shapes (n, nx, nx), (n, nx, m), (n, p, nx), (n, p, m)
        One system per row.
    u : numpy.ndarray, shape (m, K), or a sequence of m arrays of shape (K,)
        Inputs, the same for every row (read a window at a time, never copied whole: a
        constant may be a broadcast view).
    out : numpy.ndarray, shape (n, p, K), optional
        Where to write the outputs (a caller working a batch a group of rows at a time).
    floats : int, optional
        The working arrays' budget in floats (default :func:`_working_floats` of ``n``).

    Returns
    -------
    numpy.ndarray, shape (n, p, K)
        ``out`` if given.

    Notes
    -----
    Time is cut into blocks of L samples (a power of two). A block's outputs are its free
    response C Φ^j x₀ (j < L) plus its forced response from rest to its own inputs, and the
    next block starts from Φ^L x₀ plus the forced response's end state. Only the block
    states x₀ need a Python loop (K/L steps, the whole batch in each); the rest are batched
    products, the free responses written straight into the output by one matrix product per
    row and output.

    Blocks whose inputs equal their predecessor's (a step's, after the step) share one
    forced response: it is computed once and joins the free response as one more column
    of the same product, so a step response costs the free part alone. Where the inputs
    change from block to block (a sine, a PRBS) each block's forced response is computed,
    a window of blocks at a time, by a prefix scan over the block (log₂ L products).

    Rows are worked a group at a time and time a window of blocks at a time (its length
    fixed, so a row's bits do not depend on the group it is in), so that the working arrays
    stay within a budget whatever the batch and horizon: the peak memory is the output's plus
    that (see :func:`_working_floats` and ``benchmarks/bench_engine_scaling.py``).
    """
    n, nx, _ = gam.shape
    p, K = C.shape[1], len(u[0])
    if out is None:
        out = np.empty((n, p, K))
    used = [j for j in range(len(u)) if np.any(u[j])]
    if not used:
        out[...] = 0.0
        return out
    gam, D = gam[:, :, used], D[:, :, used]
    inputs = [u[j] for j in used]                               # not copied: blocked as needed
    L = _block_length(n, K)
    starts = _run_starts(inputs, L, K)
    floats = _working_floats(n) if floats is None else floats
    if starts.size <= max(4, -(-K // L) // 16):                   # runs of equal blocks
        respond = _respond_runs
        per_row = L * (2 * p * nx + p + (p + 2 * nx) * starts.size) + _RUN_WINDOW * (3 * nx + 1)
    elif n >= _RECURSION_ROWS:   # changing inputs, a large batch: fewer operations a sample
        with np.errstate(all="ignore"):
            _respond_by_recursion(phi, gam, C, D, inputs, out, floats)
        return out
    else:
        respond = _respond_each
        per_row = L * (p * nx + 3 * (nx + p) * (1 + _EACH_WINDOW))
    group = max(1, min(n, floats // (per_row + 4 * nx * nx * L.bit_length())))
    with np.errstate(all="ignore"):   # an unstable row may overflow; masked by the caller
        for first in range(0, n, group):
            rows = slice(first, min(n, first + group))
            respond(phi[rows], gam[rows], C[rows], D[rows], inputs, L, starts, out[rows])
    return out


def _input_blocks(inputs, L: int, b0: int, b1: int) -> np.ndarray:
    """Blocks b0 … b1 − 1 of the inputs (each of shape (K,)) as (b1 − b0, L, m), zeros past
    the record's end: a window's worth at a time, never the whole record."""
    K = len(inputs[0])
    U = np.zeros((b1 - b0, L, len(inputs)))
    flat = U.reshape(-1, len(inputs))
    lo, hi = b0 * L, min(K, b1 * L)
    for i, x in enumerate(inputs):
        flat[:hi - lo, i] = x[lo:hi]
    return U


def _run_starts(inputs, L: int, K: int) -> np.ndarray:
    """The blocks (of L samples) whose inputs differ from the block before, block 0 first;
    the record's partial last block counts as padded with zeros. Compared a few thousand
    samples at a time, without copying the inputs."""
    full, chunk = K // L, max(1, 4096 // L)
    changed = np.zeros(-(-K // L), bool)
    changed[0] = True
    for x in inputs:
        for c0 in range(1, full, chunk):
            c1 = min(full, c0 + chunk)
            differ = x[c0 * L:c1 * L] != x[(c0 - 1) * L:(c1 - 1) * L]
            changed[c0:c1] |= differ.reshape(c1 - c0, L).any(axis=1)
        if 0 < full < changed.size:                               # the partial last block
            tail = np.zeros(L)
            tail[:K - full * L] = x[full * L:]
            changed[full] |= bool(np.any(tail != x[(full - 1) * L:full * L]))
    return np.flatnonzero(changed)


_RECURSION_ROWS = 128   # from this many rows, inputs that change from block to block are run
                        # sample by sample (measured on a sine, 1000 samples: the prefix scan
                        # 1.1× faster at 100 rows, the recursion 1.4× at 200, 1.7× at 300)


def _respond_by_recursion(phi, gam, C, D, u, out, floats) -> None:
    """:func:`lti_response` sample by sample, the batch as the last (contiguous) axis: for a
    large batch under inputs that change all the time, the block method's prefix scans cost
    more operations than the recursion's per-call overhead. The state carries the sample's
    inputs as extra rows, so that [Φ Γ] and [C D] are one product each, three numpy calls a
    sample. The outputs are gathered a few samples at a time, time first, and written into
    ``out`` (rows first) in one copy each."""
    n, nx, m = gam.shape
    p, K = C.shape[1], len(u[0])
    step = np.ascontiguousarray(np.concatenate([phi, gam], axis=2).transpose(1, 2, 0))
    output = np.ascontiguousarray(np.concatenate([C, D], axis=2).transpose(1, 2, 0))
    chunk = max(1, min(K, floats // (n * p) - 1))
    Y = np.empty((chunk, p, n))
    now, after = np.zeros((nx + m, n)), np.zeros((nx + m, n))  # (x, u_k) of every row
    for k0 in range(0, K, chunk):
        k1 = min(K, k0 + chunk)
        window = np.array([x[k0:k1] for x in u])                 # (m, k1 − k0)
        for k in range(k0, k1):
            now[nx:] = window[:, k - k0, None]
            np.einsum("ijn,jn->in", output, now, out=Y[k - k0])
            np.einsum("ijn,jn->in", step, now, out=after[:nx])
            now, after = after, now
        out[:, :, k0:k1] = Y[:k1 - k0].transpose(2, 1, 0)


# Blocks in a window of time, the same whatever the batch: the block products' shapes, and so
# the bits BLAS gives each row (its kernels' order of summation depends on a product's rows on
# some CPUs: OPENBLAS_CORETYPE=Nehalem), do not depend on how many rows share a group.
_RUN_WINDOW = 64    # for inputs in runs of equal blocks (a step)
_EACH_WINDOW = 8    # for inputs that change from block to block


def _working_floats(n: int) -> int:
    """The budget, in floats, of a group's or a window's working arrays for a batch of n rows:
    1 MiB, whatever the batch. Smaller groups cost more numpy calls than the memory is worth (a
    sample-by-sample recursion holds some 90 floats a row: 3.4 MB for 5000 loops); larger ones
    gain nothing once the products are as long as the cache."""
    return 1 << 17


def _powers(phi, C, L):
    """Φ^(2^k) for 2^k ≤ L (the last is Φ^L) and C Φ^j for j < L, as (rows, p, nx, L),
    by doubling: log₂ L products instead of L."""
    n, p, nx = C.shape
    obs = np.empty((n, L, p, nx))
    obs[:, 0] = C
    powers, filled = [phi], 1
    while filled < L:
        head = obs[:, :filled].reshape(n, filled * p, nx)   # one product a row, not a block
        obs[:, filled:2 * filled] = (head @ powers[-1]).reshape(n, filled, p, nx)
        filled *= 2
        powers.append(powers[-1] @ powers[-1])
    return powers, obs.transpose(0, 2, 3, 1)


def _forced(powers, gam, C, D, blocks):
    """Response from rest of every row to each input block: outputs (rows, p, B, L) and the
    states after the block (rows, nx, B), by a prefix scan (x_{j+1} = Σ_{i≤j} Φ^(j−i) Γ u_i
    in log₂ L passes, each adding Φ^d times the sums d samples earlier)."""
    B, L, m = blocks.shape
    n, nx, _ = gam.shape
    inputs = blocks.reshape(B * L, m).T                          # (m, B·L)
    s = (gam @ inputs).reshape(n, nx, B, L)                      # Γ u_j
    d = 1
    for power in powers[:-1]:                                     # Φ, Φ², Φ⁴, … Φ^(L/2)
        s[..., d:] += (power @ s.reshape(n, nx, B * L)).reshape(n, nx, B, L)[..., :-d]
        d *= 2
    y = (D @ inputs).reshape(n, -1, B, L)
    y[..., 1:] += (C @ s.reshape(n, nx, B * L)).reshape(n, -1, B, L)[..., :-1]  # x_j = s_{j−1}
    return y, s[..., -1]


def _state_steps(phi_L, x, drive, X):
    """Block states from ``x`` (nx, rows): X[k] = x, then x ← Φ^L x + drive[k], over the
    window (X, drive: (blocks, nx, rows)); returns the state after the window. The batch is
    the last axis, so each step is two numpy calls over contiguous rows."""
    for k in range(X.shape[0]):
        X[k] = x
        x = (phi_L * x).sum(axis=1) + drive[k]
    return x


def _respond_runs(phi, gam, C, D, inputs, L, starts, out):
    """:func:`lti_response` of a group of rows for inputs made of a few runs of equal blocks
    (``starts``: each run's first block): one forced response per run, folded into the free
    response's product as a column of ones against the forced outputs."""
    n, nx, _ = gam.shape
    K = out.shape[-1]
    blocks = -(-K // L)
    powers, obs = _powers(phi, C, L)
    run_inputs = np.concatenate([_input_blocks(inputs, L, b, b + 1) for b in starts])
    forced, ends = _forced(powers, gam, C, D, run_inputs)         # (n, p, runs, L), (n, nx, runs)
    stops = np.r_[starts[1:], blocks]
    run_of = np.repeat(np.arange(starts.size), stops - starts)
    phi_L = np.ascontiguousarray(powers[-1].transpose(1, 2, 0))  # (nx, nx, n): batch last
    drive = np.ascontiguousarray(ends.transpose(2, 1, 0))        # (runs, nx, n)
    full = K // L                                                # whole blocks in the record
    x = np.zeros((nx, n))
    operators = {}   # the current run's [C Φ^j; forced] (a run spans windows)
    for w0 in range(0, blocks, _RUN_WINDOW):
        w1 = min(blocks, w0 + _RUN_WINDOW)
        X = np.empty((w1 - w0, nx, n))
        x = _state_steps(phi_L, x, drive[run_of[w0:w1]], X)
        Xw = np.ones((n, 1, w1 - w0, nx + 1))                   # states, then a 1 for the run
        Xw[:, 0, :, :nx] = X.transpose(2, 0, 1)
        for r in np.unique(run_of[w0:w1]):
            b0, b1 = max(w0, starts[r]), min(w1, stops[r])
            if r not in operators:
                operators = {r: np.concatenate([obs, forced[:, :, r, None, :]], axis=2)}
            operator = operators[r]
            whole = min(b1, full)
            if whole > b0:
                view = np.reshape(out[:, :, b0 * L:whole * L], (n, -1, whole - b0, L),
                                  copy=False)
                _product(Xw[:, :, b0 - w0:whole - w0], operator, view)
            if b1 > full:                                        # the record's partial block
                last = np.empty((n, out.shape[1], 1, L))
                _product(Xw[:, :, full - w0:full - w0 + 1], operator, last)
                out[:, :, full * L:] = last[:, :, 0, :K - full * L]


def _product(a, b, out) -> None:
    """``out[...] = a @ b`` for stacks whose matrices ``a`` have one row or more, each row's
    result the same bits whatever the number of rows: BLAS computes a one-row product as a
    matrix-vector product, which sums in another order, so one row is computed as two (a
    row's bits must not depend on how a batch was cut into windows)."""
    if a.shape[-2] == 1:
        twice = np.empty(out.shape[:-2] + (2, out.shape[-1]))
        np.matmul(np.concatenate([a, a], axis=-2), b, out=twice)
        out[...] = twice[..., :1, :]
    else:
        np.matmul(a, b, out=out)


def _respond_each(phi, gam, C, D, inputs, L, starts, out):
    """:func:`lti_response` of a group of rows for inputs that change from block to block:
    each window's forced responses by :func:`_forced`, written into the output, then the
    free responses added."""
    n, nx, _ = gam.shape
    p, K = out.shape[1:]
    blocks = -(-K // L)
    powers, obs = _powers(phi, C, L)
    phi_L = np.ascontiguousarray(powers[-1].transpose(1, 2, 0))
    x = np.zeros((nx, n))
    for w0 in range(0, blocks, _EACH_WINDOW):
        w1 = min(blocks, w0 + _EACH_WINDOW)
        forced, ends = _forced(powers, gam, C, D, _input_blocks(inputs, L, w0, w1))
        X = np.empty((w1 - w0, nx, n))
        x = _state_steps(phi_L, x, np.ascontiguousarray(ends.transpose(2, 1, 0)), X)
        free = np.empty_like(forced)
        _product(X.transpose(2, 0, 1)[:, None], obs, free)
        forced += free
        lo, hi = w0 * L, min(K, w1 * L)
        out[:, :, lo:hi] = forced.reshape(n, p, -1)[:, :, :hi - lo]


def _block_length(n: int, K: int) -> int:
    """Block length L of :func:`lti_response`, a power of two: long blocks for a small batch
    (the Python loop over blocks dominates), shorter ones for a large batch (the products,
    which grow as log₂ L or, for changing inputs, as L per sample), and at most an eighth of
    the record (a block's set-up costs as much as its samples). Measured on 1 → 5000 rows
    and 10² → 10⁵ samples."""
    L = 64 if n <= 64 else 32
    return min(L, 1 << max(0, (K // 8).bit_length() - 1))


def _power(a: np.ndarray, k: int) -> np.ndarray:
    """a**k for a stack of square matrices, by repeated squaring."""
    out = np.broadcast_to(np.eye(a.shape[-1]), a.shape).copy()
    base = a
    while k:
        if k & 1:
            out = out @ base
        k >>= 1
        if k:
            base = base @ base
    return out


def exact_ideal_derivative(loop: LoopPlant, gains, t, r, dist):
    """Exact loop for an ideal derivative (improper C) through closed-loop polynomials.

    y = (C G r + G d)/(1 + C G) is proper when G is strictly proper; the
    controller output u = C (r − y) contains impulses at reference steps, which
    are left out of ``u`` (noted in the message).

    Parameters
    ----------
    loop : LoopPlant
        A linear, continuous, strictly proper plant.
    gains : numpy.ndarray, shape (n, 3)
        One (kp, ki, kd) per row; C(s) = kp + ki/s + kd·s.
    t : numpy.ndarray, shape (K,)
        Uniform time grid (s).
    r, dist : numpy.ndarray, shape (K,)
        Reference and input disturbance (plant-input unit), held between samples.

    Returns
    -------
    y, u : numpy.ndarray, shape (n, K)
        Outputs and controller outputs (impulses omitted), NaN in unstable rows from the
        divergence on.
    stable : numpy.ndarray of bool, shape (n,)
        From the closed-loop poles.
    messages : list of str
        Per row: why it is unstable, else the note on the omitted impulse.

    Raises
    ------
    ValueError
        If the plant is not strictly proper.
    """
    import control as ct  # imported here: only the ideal derivative needs polynomials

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
        stable, msg = stability_from_poles(modes[None], continuous=True)
        y = _lsim_tf(np.polymul(nc, ng), den, t, r) + _lsim_tf(np.polymul(dc, ng), den, t, dist)
        u_r = _lsim_tf(np.polymul(nc, dg), den, t, r, drop_impulse=True)
        u_d = _lsim_tf(-np.polymul(nc, ng), den, t, dist)
        ys.append(y)
        us.append(u_r + u_d)
        stables.append(stable[0])
        msgs.append(msg[0] or "ideal derivative: u omits the impulse kd·δ(t) at reference steps")
    return mask_diverged(np.array(ys), np.array(us), r, np.array(stables), msgs)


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
    import control as ct

    sys = ct.ss(ct.tf(rem, den))
    phi, gam = zoh(np.asarray(sys.A)[None], np.asarray(sys.B)[None], t[1] - t[0])
    out = lti_response(phi, gam, np.asarray(sys.C)[None], np.zeros((1, 1, 1)), u[None])
    return out[0, 0] + direct * u
