"""Tests of labkit.sim._exact: the exact path (stacked closed loops under a continuous PID,
zero-order hold on the grid) and its block recursion, against the sample-by-sample
recursion and python-control."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import labkit.sim._exact as exact
from labkit._base.linalg import zoh
from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import LoopPlant

RNG = np.random.default_rng(20261219)
G = DCMotor.preset("datadriven_pmdc").speed_tf()          # 1000/(s² + 11 s + 1010)


def _stable_stack(n, nx, m, p):
    A = RNG.normal(size=(n, nx, nx))
    A -= 3 * np.eye(nx) * np.abs(A).sum(axis=-1, keepdims=True)
    return A, RNG.normal(size=(n, nx, m)), RNG.normal(size=(n, p, nx)), RNG.normal(size=(n, p, m))


def _recursion(phi, gam, C, D, u):
    """x⁺ = Φx + Γu, y = Cx + Du, one sample at a time: the definition."""
    n, nx, _ = gam.shape
    x, out = np.zeros((n, nx)), np.empty((n, C.shape[1], u.shape[1]))
    for k in range(u.shape[1]):
        out[:, :, k] = np.einsum("npx,nx->np", C, x) + np.einsum("npm,m->np", D, u[:, k])
        x = np.einsum("nij,nj->ni", phi, x) + np.einsum("nim,m->ni", gam, u[:, k])
    return out


@pytest.mark.parametrize("L", [1, 2, 8, 16, 64])
def test_block_recursion_equals_the_sample_by_sample_recursion(monkeypatch, L):
    A, B, C, D = _stable_stack(6, 4, 2, 3)
    phi, gam = zoh(A, B, 1e-2)
    K = 123                                         # not a multiple of any block length
    u = np.stack([np.sin(np.arange(K) / 7.0), np.where(np.arange(K) > 40, 0.3, 0.0)])
    monkeypatch.setattr(exact, "_block_length", lambda n, k: L)
    got = exact.lti_response(phi, gam, C, D, u)
    np.testing.assert_allclose(got, _recursion(phi, gam, C, D, u), rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("floats", [1, 500, 5_000])
def test_the_rows_in_groups_and_time_in_windows_give_the_same_bits(monkeypatch, floats):
    """A batch is worked a group of rows and a window of blocks at a time, to bound the
    working memory; down to one row and one block at a time, the result is bit for bit that
    of the whole batch at once, and the sample-by-sample recursion's to rounding."""
    A, B, C, D = _stable_stack(37, 4, 2, 2)
    phi, gam = zoh(A, B, 1e-2)
    u = np.stack([np.ones(301), np.where(np.arange(301) > 90, -0.5, 0.0)])
    whole = exact.lti_response(phi, gam, C, D, u)
    monkeypatch.setattr(exact, "_working_floats", lambda n: floats)
    got = exact.lti_response(phi, gam, C, D, u)
    assert got.shape == (37, 2, 301)
    np.testing.assert_array_equal(got, whole)
    np.testing.assert_allclose(got, _recursion(phi, gam, C, D, u), rtol=1e-10, atol=1e-11)


@pytest.mark.parametrize("floats", [1, 64, 1 << 17])
def test_a_large_batch_under_changing_inputs_runs_sample_by_sample(monkeypatch, floats):
    """Past ``_RECURSION_ROWS`` rows a sine's response is the recursion's own, gathered a few
    samples at a time (down to one) into the rows-first output; a step's stays blocked."""
    A, B, C, D = _stable_stack(9, 3, 2, 2)
    phi, gam = zoh(A, B, 1e-2)
    u = np.stack([np.sin(np.arange(211) / 5.0), np.where(np.arange(211) > 60, 0.3, 0.0)])
    calls = []
    monkeypatch.setattr(exact, "_RECURSION_ROWS", 4)
    monkeypatch.setattr(exact, "_working_floats", lambda n: floats)
    monkeypatch.setattr(exact, "_respond_by_recursion", lambda *a: calls.append(1) or
                        _by_recursion(*a))
    got = exact.lti_response(phi, gam, C, D, u)
    assert calls and got.shape == (9, 2, 211)
    np.testing.assert_allclose(got, _recursion(phi, gam, C, D, u), rtol=1e-11, atol=1e-12)
    calls.clear()
    exact.lti_response(phi, gam, C, D, np.ones((2, 211)))
    assert not calls


_by_recursion = exact._respond_by_recursion


def test_block_recursion_skips_zero_inputs_and_keeps_the_shape():
    A, B, C, D = _stable_stack(3, 2, 2, 2)
    phi, gam = zoh(A, B, 1e-2)
    u = np.zeros((2, 9))
    assert exact.lti_response(phi, gam, C, D, u).shape == (3, 2, 9)
    assert not exact.lti_response(phi, gam, C, D, u).any()


def _zoh_step(sys, t, r):
    return ct.forced_response(ct.c2d(ct.ss(sys), t[1] - t[0], "zoh"), t, r).outputs


def test_the_exact_loops_are_python_controls_row_by_row():
    t = np.arange(500) * 1e-3
    r, dist = np.where(t < 0.25, 1.0, -0.5), np.where(t > 0.1, 0.2, 0.0)
    gains = np.array([[1.0, 0.5, 0.05], [2.0, 0.0, 0.0], [-3.0, 1.0, 0.0]])
    y, u, stable, msgs = exact.exact_closed_loops(LoopPlant.of(G), PID(0.0, N=50.0), gains,
                                                  1e-3, r, dist)
    assert stable.tolist() == [True, True, False]              # P only: no pole at s = 0
    assert msgs[:2] == ["", ""] and "unstable: pole at" in msgs[2]
    for i in (0, 1):
        c = PID(*gains[i], N=50.0).tf()
        np.testing.assert_allclose(y[i], _zoh_step(ct.feedback(c * G, 1), t, r)
                                   + _zoh_step(ct.feedback(G, c), t, dist), atol=1e-9)
        np.testing.assert_allclose(u[i], _zoh_step(ct.feedback(c, G), t, r)
                                   - _zoh_step(ct.feedback(c * G, 1), t, dist), atol=1e-8)
    worst = max(ct.feedback(PID(*gains[2], N=50.0).tf() * G, 1).poles(), key=lambda p: p.real)
    assert f"{worst.real:.4g}" in msgs[2]


def test_the_ideal_derivative_path_leaves_out_the_impulse_and_needs_a_strictly_proper_plant():
    t = np.arange(400) * 1e-3
    y, u, stable, msgs = exact.exact_ideal_derivative(
        LoopPlant.of(G), np.array([[1.5, 2.0, 0.05]]), t, np.ones_like(t), np.zeros_like(t))
    c = PID(1.5, 2.0, 0.05).tf()                               # kd·s: improper on its own
    step = ct.forced_response(ct.feedback(c * G, 1), t, np.ones_like(t)).outputs
    np.testing.assert_allclose(y[0], step, atol=1e-9)
    assert stable[0] and "omits the impulse kd·δ(t)" in msgs[0]
    with pytest.raises(ValueError, match="needs a strictly proper plant"):
        exact.exact_ideal_derivative(LoopPlant.of(ct.tf([1.0, 1.0], [1.0, 2.0])),
                                     np.array([[1.0, 1.0, 0.1]]), t, np.ones_like(t),
                                     np.zeros_like(t))


def test_a_plant_with_feedthrough_is_sent_to_the_sampled_method():
    with pytest.raises(ValueError, match=r"strictly proper plant \(no direct feedthrough D\); "
                                         r"use method='sampled'"):
        exact.exact_closed_loops(LoopPlant.of(ct.tf([1.0, 1.0], [1.0, 2.0])), PID(0.0),
                                 np.array([[1.0, 1.0, 0.0]]), 1e-3, np.ones(10), np.zeros(10))


@pytest.mark.parametrize("k", [0, 1, 2, 5, 16, 33])
def test_the_stacked_matrix_power_is_numpys(k):
    a = RNG.normal(size=(4, 3, 3)) / 3
    np.testing.assert_allclose(exact._power(a, k), np.linalg.matrix_power(a, k), rtol=1e-12,
                               atol=1e-15)


def test_the_block_length_follows_the_batch_size_and_is_at_most_an_eighth_of_the_record():
    lengths = {(n, K): exact._block_length(n, K) for n in (1, 64, 65, 5000)
               for K in (1, 2, 7, 100, 100_000)}
    assert all(L & (L - 1) == 0 for L in lengths.values())           # powers of two
    assert lengths[1, 100_000] == 64 and lengths[5000, 100_000] == 32
    assert lengths[1, 100] == 8 and lengths[1, 7] == 1 and lengths[5000, 1] == 1


def test_lsim_of_a_transfer_function_keeps_a_derivative_only_when_asked():
    t = np.arange(50) * 1e-2
    step = np.ones_like(t)
    assert not exact._lsim_tf(np.array([1.0]), np.array([1.0, 1.0]), t, np.zeros_like(t)).any()
    np.testing.assert_allclose(exact._lsim_tf(np.array([3.0]), np.array([1.5]), t, step), 2.0)
    # (s + 2)/(s + 1) = 1 + 1/(s + 1)
    np.testing.assert_allclose(exact._lsim_tf(np.array([1.0, 2.0]), np.array([1.0, 1.0]), t,
                                              step), 2 - np.exp(-t), atol=1e-12)
    with pytest.raises(ValueError, match="improper beyond a derivative"):
        exact._lsim_tf(np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0]), t, step)
    # s²/(s + 1) = s − 1 + 1/(s + 1): its impulse dropped when asked, kept out of the rest
    dropped = exact._lsim_tf(np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0]), t, step,
                             drop_impulse=True)
    np.testing.assert_allclose(dropped, -1 + (1 - np.exp(-t)), atol=1e-12)


@pytest.mark.parametrize("r", ["step", "sine"])
def test_a_large_batch_holds_its_output_and_a_bounded_working_budget(r):
    """1000 loops × 2000 samples (a 32 MB output): at its peak the call holds the output and
    at most 3 MB more (the working budget is 2 MB), for a step and for a changing input."""
    import tracemalloc

    t = np.arange(2000) * 1e-3
    ref = np.ones_like(t) if r == "step" else np.sin(2 * np.pi * 3 * t)
    gains = np.random.default_rng(3).uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], (1000, 3))
    loop = LoopPlant.of(G)
    tracemalloc.start()
    try:
        y, u, stable, _ = exact.exact_closed_loops(loop, PID(0.0, N=100.0), gains, 1e-3, ref,
                                                   np.zeros_like(t))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    output = y.nbytes + u.nbytes
    assert y.shape == (1000, 2000) and stable.any()
    assert output <= peak <= output + 3e6, (peak - output) / 1e6


def _padded_run_starts(inputs, L):
    """The blocks whose inputs differ from the block before, from a zero-padded copy."""
    K = len(inputs[0])
    padded = np.zeros((len(inputs), -(-K // L) * L))
    padded[:, :K] = inputs
    U = padded.reshape(len(inputs), -1, L).transpose(1, 2, 0)
    return np.flatnonzero(np.r_[True, np.any(U[1:] != U[:-1], axis=(1, 2))])


@pytest.mark.parametrize("K, L", [(5, 1), (100, 8), (128, 16), (1000, 64), (20_000, 64)])
def test_the_runs_of_equal_blocks_are_found_without_copying_the_inputs(K, L):
    k = np.arange(K)
    cases = [[np.ones(K)], [np.broadcast_to(2.0, (K,))], [np.where(k >= K // 3, 1.0, 0.0)],
             [np.where(k >= 2 * L, 1.0, 0.5), np.where(k >= K - L // 2, -1.0, 0.0)],
             [np.sin(k / 7.0)], [np.ones(K), np.zeros(K)], [np.ones(2 * K)[::2]]]
    for inputs in cases:
        np.testing.assert_array_equal(exact._run_starts(inputs, L, K),
                                      _padded_run_starts(np.array(inputs), L))


def test_a_long_record_of_one_loop_holds_its_output_and_a_few_kb_more():
    """One loop × 100 000 samples under a step: the reference, the disturbance, the time
    checks and the blocked inputs copy nothing of the record's length (each such copy
    would be 0.8 MB)."""
    import tracemalloc

    from labkit.sim import closed_loop_batch

    t = np.arange(100_000) * 1e-3
    tracemalloc.start()
    try:
        batch = closed_loop_batch(G, PID(0.0, N=100.0), [[20.0, 30.0, 0.1]], t)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    output = batch.y.nbytes + batch.u.nbytes
    assert batch.stable[0] and np.isfinite(batch.y).all()
    assert output <= peak <= output + 0.25e6, (peak - output) / 1e6


def test_the_group_does_not_change_a_rows_bits_with_another_cpus_kernels():
    """As on an SSE4.2 CPU (numpy's dispatch turned down, OpenBLAS's Nehalem kernels, whose
    sums depend on a product's rows): one row at a time or the whole batch, the same bits."""
    import os
    import subprocess
    import sys

    script = (
        "import numpy as np\n"
        "import labkit.sim._exact as ex\n"
        "from labkit._base.linalg import zoh\n"
        "rng = np.random.default_rng(1)\n"
        "A = rng.normal(size=(37, 4, 4)) - 12 * np.eye(4)\n"
        "phi, gam = zoh(A, rng.normal(size=(37, 4, 2)), 1e-2)\n"
        "C, D = rng.normal(size=(37, 2, 4)), rng.normal(size=(37, 2, 2))\n"
        "for u in (np.stack([np.ones(301), np.where(np.arange(301) > 90, -0.5, 0.0)]),\n"
        "          np.stack([np.sin(np.arange(301) / 7.0), np.zeros(301)])):\n"
        "    whole = ex.lti_response(phi, gam, C, D, u)\n"
        "    assert np.array_equal(ex.lti_response(phi, gam, C, D, u, floats=1), whole)\n"
        "print('same bits')\n")
    env = {**os.environ, "OPENBLAS_CORETYPE": "Nehalem", "OMP_NUM_THREADS": "1",
           "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"}
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and "same bits" in run.stdout, run.stderr[-2000:]
