"""Tests of labkit.sim._stability: the verdict on each row of closed-loop poles, and the
message that names the worst pole."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from labkit.sim._stability import (
    _fmt_pole,
    _routh_hurwitz,
    continuous_verdicts,
    stability_from_poles,
)


def test_continuous_rows_are_stable_only_with_every_pole_left_of_the_axis():
    poles = np.array([[-1.0, -2.0 + 3j, -2.0 - 3j],
                      [0.5, -1.0, -3.0],
                      [1j, -1j, -1.0],
                      [-1e-12, -4.0, -5.0]])
    stable, msgs = stability_from_poles(poles, continuous=True)
    assert stable.tolist() == [True, False, False, False]
    assert msgs[0] == ""
    assert msgs[1] == ("the closed loop is unstable: pole at 0.5 rad/s (right half-plane or on "
                       "the imaginary axis)")
    assert msgs[2].startswith("the closed loop is marginally stable: pole at 0 + 1j rad/s")
    assert "marginally stable: pole at -1e-12 rad/s" in msgs[3]     # within rounding of 0


def test_the_margin_scales_with_the_fastest_pole():
    """−1e-6 is clearly left of the axis beside poles of order 1, within rounding of it
    beside a pole at −1e4 (the tolerance is 1e-9 of the largest |pole|, at least 1e-9)."""
    slow, fast = [[-1e-6, -1.0]], [[-1e-6, -1e4]]
    assert stability_from_poles(np.array(slow), True)[0].tolist() == [True]
    assert stability_from_poles(np.array(fast), True)[0].tolist() == [False]


def test_sampled_rows_are_stable_only_inside_the_unit_circle():
    poles = np.array([[0.5, -0.3 + 0.2j], [1.2, 0.1 + 0j], [1.0, 0.2], [-0.6 - 0.8j, 0.0]])
    stable, msgs = stability_from_poles(poles, continuous=False)
    assert stable.tolist() == [True, False, False, False]
    assert msgs[1] == ("the sampled closed loop is unstable: pole at z = 1.2 (|z| = 1.2, "
                       "outside or on the unit circle)")
    assert msgs[2].startswith("the sampled closed loop is marginally stable: pole at z = 1 ")
    assert "pole at z = -0.6 − 0.8j (|z| = 1," in msgs[3]


def test_the_verdict_is_python_controls_on_random_loops():
    rng = np.random.default_rng(28)
    loops = [ct.feedback(k * ct.tf([1.0], [1.0, 2.0, 1.0, 0.0]), 1)
             for k in rng.uniform(0.1, 4.0, 12)]                    # stable for K < 2
    poles = np.array([np.sort_complex(g.poles()) for g in loops])
    stable, msgs = stability_from_poles(poles, continuous=True)
    assert stable.tolist() == [bool(np.all(g.poles().real < 0)) for g in loops]
    assert 0 < stable.sum() < len(loops)
    assert all((m == "") == s for m, s in zip(msgs, stable, strict=True))


@pytest.mark.parametrize("pole, text", [(0.5 - 2j, "0.5 − 2j"), (-1.25 + 0.5j, "-1.25 + 0.5j"),
                                        (3.0 + 1e-14j, "3"), (1234567.0, "1.235e+06")])
def test_a_pole_is_written_to_four_significant_digits(pole, text):
    assert _fmt_pole(complex(pole)) == text


def _with_poles(poles, rng):
    """A real matrix with the given (conjugate-closed) poles, in scrambled coordinates."""
    m = len(poles)
    D = np.zeros((m, m))
    i = 0
    while i < m:
        p = poles[i]
        if abs(p.imag) > 0:
            D[i:i + 2, i:i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
            i += 2
        else:
            D[i, i] = p.real
            i += 1
    T = rng.normal(size=(m, m)) + 3 * np.eye(m)
    return T @ D @ np.linalg.inv(T)


def test_the_routh_screen_gives_the_poles_verdicts_and_messages_on_random_batches():
    """Every order 1–8, stable and unstable rows mixed: the same flags and messages as the
    poles' test, and Routh–Hurwitz alone agrees with the poles on every row."""
    rng = np.random.default_rng(31)
    for m in range(1, 9):
        A = rng.normal(size=(3000, m, m)) - rng.uniform(0, 2, size=(3000, 1, 1)) * np.eye(m)
        poles = np.linalg.eigvals(A)
        assert np.array_equal(_routh_hurwitz(A), poles.real.max(axis=1) < 0)
        flags, msgs = continuous_verdicts(A)
        want_flags, want_msgs = stability_from_poles(poles, continuous=True)
        assert flags.tolist() == want_flags.tolist() and msgs == want_msgs
        assert 0 < flags.sum() < len(flags)


@pytest.mark.parametrize("poles", [[-1e-12, -4.0, -5.0], [1e-7, -1.0], [1j, -1j, -2.0],
                                   [-1e-6 + 2j, -1e-6 - 2j, -1e4], [-2.0, -2.0, -2.0, -2.0],
                                   [0.0, -3.0], [-1.0 + 1e3j, -1.0 - 1e3j]])
def test_loops_near_the_axis_are_judged_by_their_poles(poles):
    """Within the screen's margin of the axis (or a repeated pole, whose coefficients are
    sensitive) the verdict is the poles' own, message and all; so is a small batch's."""
    one = _with_poles(np.array(poles, complex), np.random.default_rng(5))
    A = np.stack([one] + [-np.eye(len(poles))] * 39)          # a batch large enough to screen
    flags, msgs = continuous_verdicts(A)
    want = stability_from_poles(np.linalg.eigvals(A), continuous=True)
    assert flags.tolist() == want[0].tolist() and msgs == want[1]
    assert continuous_verdicts(A[:1])[1] == want[1][:1]


def test_overflowing_or_nan_coefficients_are_not_proven_stable():
    A = np.array([[[-1e200, 1e200], [-1e200, -1e200]], [[np.nan, 0.0], [0.0, -1.0]]])
    assert not _routh_hurwitz(A).any()
