"""Tests of labkit.sim._stability: the verdict on each row of closed-loop poles, and the
message that names the worst pole."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from labkit.sim._stability import _fmt_pole, stability_from_poles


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
