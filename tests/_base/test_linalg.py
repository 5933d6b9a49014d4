"""Tests of labkit._base.linalg: the batched matrix exponential and its balancing, the exact
zero-order hold of a state space (batched) and of a transfer function with a delay, against
scipy, python-control and closed forms."""

from __future__ import annotations

from types import SimpleNamespace

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete, lfilter

from labkit._base.linalg import (
    _balance,
    _power_of_two,
    clip,
    expm_stack,
    siso_polynomials,
    split_delay,
    zoh,
    zoh_filter,
)
from labkit.models import PRESETS, DCMotor
from labkit.sim import open_loop

RNG = np.random.default_rng(20261219)
EQ8 = ct.tf([1000.0], [1.0, 11.0, 1010.0])   # the data-driven paper's eq. 8 (V → rad/s)


@pytest.mark.parametrize("scale", [1e-6, 1e-2, 1.0, 8.0, 300.0])
def test_the_batched_exponential_equals_scipys_matrix_by_matrix(scale):
    A = RNG.normal(size=(40, 5, 5)) * scale
    A -= scale * 4 * np.eye(5)                       # decaying, so e^A is well scaled
    ours, ref = expm_stack(A), expm(A)
    assert np.max(np.abs(ours - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref)))


def test_the_batched_exponential_scales_each_matrix_by_its_own_norm():
    small, large = np.diag([-1e-3, -2e-3]), np.array([[-400.0, 50.0], [0.0, -300.0]])
    both = expm_stack(np.stack([small, large]))
    np.testing.assert_allclose(both[0], expm(small), rtol=1e-15, atol=0)
    np.testing.assert_allclose(both[1], expm(large), rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_one_motor_matrix_is_exponentiated_as_scipy_does(preset):
    """zoh of one system (a DCMotor's step, friction or not: the rig, data/, the notebooks)
    takes the stack's exponential, not scipy's (whose import a first simulation would pay):
    on each motor's ZOH matrix, from the rig's substeps to a slow 10 ms grid, the two agree to
    double rounding: 4.4e-16 of the largest entry at most here, 2e-15 allowed (other CPUs)."""
    a, b, _ = PRESETS[preset]._abc(with_position=True, output="speed")
    n = a.shape[0]
    for h in (1e-4, 1e-3 / 8, 1e-3, 1e-2):
        big = np.zeros((n + b.shape[1],) * 2)
        big[:n, :n], big[:n, n:] = a * h, b * h
        ours, ref = expm_stack(big), expm(big)
        assert ours.shape == big.shape
        assert np.max(np.abs(ours - ref)) <= 2e-15 * np.max(np.abs(ref)), (preset, h)
        phi, gam = zoh(a, b, h)
        assert np.array_equal(phi, ours[:n, :n]) and np.array_equal(gam, ours[:n, n:])


def test_a_few_matrices_are_balanced_and_exponentiated_as_in_a_stack_bit_for_bit():
    """A few loops take a pure-Python balancing (numpy's overhead is most of their cost); a
    harmony search must still give the same numbers as before, so the two agree exactly —
    on companion forms spanning many decades, zeros, 1×1, and sums past numpy's 8-way split."""
    rng = np.random.default_rng(7)
    for trial in range(60):
        m = int(rng.integers(1, 20))
        a = rng.standard_normal((m, m)) * 10.0 ** rng.uniform(-8, 8, (m, m))
        a[rng.random((m, m)) < 0.3] = 0.0
        if trial % 5 == 0:
            a = np.round(a)
        if trial % 3 == 0:       # zero rows, as the input rows of zoh's augmented matrix
            a[m // 2:] = 0.0
        # a stack of 40 takes numpy's path, each matrix alone the Python one
        others = rng.standard_normal((39, m, m)) * 10.0 ** rng.uniform(-4, 4, (39, m, m))
        stack = np.concatenate([a[None], others])
        many, one = _balance(stack), _balance(a[None])
        assert np.array_equal(many[0][0], one[0][0]) and np.array_equal(many[1][0], one[1][0])
        small = -1e-3 * stack @ stack.transpose(0, 2, 1) - np.eye(m)
        assert np.array_equal(expm_stack(small)[:5], expm_stack(small[:5]))
    # a wild candidate's loop: entries from 1e-300 to 1e300, infinities, NaN
    wild = np.array([[1e300, 1e-300, 0.0], [1e-300, -1e300, 1e300], [3.0, 1e-300, 1.0]])
    for a in (wild, wild.T, np.where(wild > 1e299, np.inf, wild), np.full((3, 3), np.nan)):
        with np.errstate(all="ignore"):
            many, one = _balance(np.concatenate([a[None]] * 40)), _balance(a[None])
        assert np.array_equal(many[0][0], one[0][0], equal_nan=True)
        assert np.array_equal(many[1][0], one[1][0], equal_nan=True)


def test_the_balancings_power_of_two_is_numpys_for_every_ratio():
    """math's log2 decides only away from half-integers of log2(r)/2; exact powers of two
    (which land on them), extremes, 0, inf and NaN take numpy's own expression."""
    rng = np.random.default_rng(3)
    ratios = np.concatenate([10.0 ** rng.uniform(-300, 300, 5000),
                             2.0 ** np.arange(-1074, 1024, dtype=float),
                             np.nextafter(2.0 ** np.arange(-60, 61, dtype=float), np.inf),
                             np.nextafter(2.0 ** np.arange(-60, 61, dtype=float), 0.0),
                             [0.0, np.inf, np.nan, 5e-324, 1.7e308]])
    with np.errstate(all="ignore"):
        expected = 2.0 ** np.round(0.5 * np.log2(ratios))
    got = np.array([_power_of_two(float(r)) for r in ratios])
    assert np.array_equal(got, expected, equal_nan=True)


def test_an_ill_scaled_companion_form_is_discretised_as_scipy_does():
    """A 5th-order Padé at 10 ms: companion-form entries spanning 17 decades. The batched
    exponential balances each matrix first; the discretised system's step response (what a
    simulation sees) equals scipy's."""
    g = DCMotor.preset("datadriven_pmdc").speed_tf() * ct.tf(*ct.pade(0.01, 5))
    sys = ct.ss(g)
    a, b, c = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C))
    assert np.ptp(np.log10(np.abs(a[a != 0]))) > 15          # the trap is there
    h = np.array([1e-4, 1e-3, 1e-2])
    big = np.zeros((3, 8, 8))
    big[:, :7, :7], big[:, :7, 7] = a * h[:, None, None], b[:, 0] * h[:, None]
    ours, ref = expm_stack(big), expm(big)
    for e_ours, e_ref in zip(ours, ref, strict=True):
        steps = []
        for e in (e_ours, e_ref):
            x, y = np.zeros(7), []
            for _ in range(300):
                y.append(float(c[0] @ x))
                x = e[:7, :7] @ x + e[:7, 7]
            steps.append(np.array(y))
        np.testing.assert_allclose(steps[0], steps[1], rtol=1e-7, atol=1e-8)  # scale ~1


def test_zoh_filter_is_exact_for_fractional_delays():
    # Reference: the same held input on a 10× finer grid, delayed by a whole number of
    # fine samples, simulated by labkit.sim.open_loop and sampled back.
    rng = np.random.default_rng(5)
    ts, fine = 0.01, 10
    u = np.repeat(rng.choice([-1.0, 1.0], 30), 10)
    t_fine = np.arange(u.size * fine) * ts / fine
    for delay_fine in (0, 20, 37):
        u_fine = np.r_[np.zeros(delay_fine), np.repeat(u, fine)][:t_fine.size]
        ref = open_loop(EQ8, t_fine, u_fine).y[::fine]
        b, a = zoh_filter([1000.0], [1.0, 11.0, 1010.0], ts, delay=delay_fine * ts / fine)
        np.testing.assert_allclose(lfilter(b, a, u), ref, atol=1e-9)


def test_zoh_is_scipys_for_one_system_and_for_each_of_a_stack():
    a = np.array([[0.0, 1.0], [-1010.0, -11.0]])
    b = np.array([[0.0], [1000.0]])
    phi, gam = zoh(a, b, 0.01)
    ref = cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), 0.01, method="zoh")
    np.testing.assert_allclose(phi, ref[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(gam, ref[1], rtol=1e-12, atol=1e-15)
    stack_a = np.stack([a, 2 * a, 0.5 * a])
    stack_b = np.stack([b, b, 3 * b])
    phis, gams = zoh(stack_a, stack_b, 0.01)
    assert phis.shape == (3, 2, 2) and gams.shape == (3, 2, 1)
    for k in range(3):
        one = cont2discrete((stack_a[k], stack_b[k], np.eye(2), np.zeros((2, 1))), 0.01)
        np.testing.assert_allclose(phis[k], one[0], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(gams[k], one[1], rtol=1e-10, atol=1e-14)


def test_the_batched_exponential_keeps_a_stack_of_any_shape():
    a = RNG.normal(size=(2, 3, 4, 4)) - 4 * np.eye(4)
    e = expm_stack(a)
    assert e.shape == a.shape
    np.testing.assert_allclose(e[1, 2], expm(a[1, 2]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(expm_stack(np.zeros((1, 3, 3)))[0], np.eye(3), rtol=1e-15, atol=0)


def test_a_pure_gain_with_a_fractional_delay_is_the_input_three_samples_late():
    """2·e^(−0.025 s) at Ts = 10 ms: at each sample the output is 2× the value held from
    the interval 2.5 samples back, i.e. u(k − 3)."""
    b, a = zoh_filter([2.0], [1.0], 0.01, delay=0.025)
    u = np.random.default_rng(3).standard_normal(40)
    np.testing.assert_allclose(lfilter(b, a, u), 2 * np.r_[np.zeros(3), u[:-3]], atol=1e-15)
    b, a = zoh_filter([2.0], [1.0], 0.01, delay=0.03)            # a whole number: u(k − 3)
    np.testing.assert_allclose(lfilter(b, a, u), 2 * np.r_[np.zeros(3), u[:-3]], atol=1e-15)


def test_a_biproper_transfer_function_passes_its_feedthrough_at_once():
    """(s + 2)/(s + 1) = 1 + 1/(s + 1): a unit step gives 2 − e^(−t) at the samples, 1 at t = 0."""
    b, a = zoh_filter([1.0, 2.0], [1.0, 1.0], 0.1)
    k = np.arange(30)
    np.testing.assert_allclose(lfilter(b, a, np.ones(30)), 2 - np.exp(-0.1 * k), atol=1e-12)


@pytest.mark.parametrize("args, match", [
    (([1.0, 0.0, 0.0], [1.0, 1.0], 0.01), "num has a higher degree than den"),
    (([1.0], [1.0, 1.0], 0.0), r"Ts must be > 0 \(s\), got 0.0"),
    (([1.0], [1.0, 1.0], float("nan")), r"Ts must be > 0 \(s\), got nan"),
    (([1.0], [1.0, 1.0], 0.01, -0.1), r"delay must be finite and >= 0 \(s\), got -0.1"),
    (([1.0], [1.0, 1.0], 0.01, float("inf")), r"delay must be finite and >= 0 \(s\), got inf"),
])
def test_zoh_filter_names_what_it_refuses(args, match):
    with pytest.raises(ValueError, match=match):
        zoh_filter(*args)


def test_a_delay_is_split_into_whole_samples_and_a_remainder_despite_rounding():
    assert split_delay(0.03, 0.01) == (3, 0.0)           # 0.03 / 0.01 = 2.9999999999999996
    d, f = split_delay(0.025, 0.01)
    assert d == 2 and f == pytest.approx(0.005)
    assert split_delay(0.0, 0.01) == (0, 0.0)


def test_siso_polynomials_trim_leading_zeros_and_keep_a_zero_numerator():
    sys = SimpleNamespace(num=[[np.array([0.0, 0.0, 3.0])]], den=[[np.array([0.0, 1.0, 2.0])]])
    num, den = siso_polynomials(sys)
    assert num.tolist() == [3.0] and den.tolist() == [1.0, 2.0]
    zero, _ = siso_polynomials(SimpleNamespace(num=[[np.zeros(2)]], den=[[np.ones(2)]]))
    assert zero.tolist() == [0.0]
    num, den = siso_polynomials(ct.tf([2.0, 4.0], [1.0, 3.0, 0.0]))
    assert num.tolist() == [2.0, 4.0] and den.tolist() == [1.0, 3.0, 0.0]


def test_clip_is_numpys():
    x = np.array([-3.0, -1.0, 0.0, 0.5, 2.0, np.inf, -np.inf])
    np.testing.assert_array_equal(clip(x, -1.5, 1.0), np.clip(x, -1.5, 1.0))
    assert float(clip(np.float64(7.0), -1.0, 1.0)) == 1.0
