"""Tests of labkit._base.validate: each check returns the value it promises, and refuses a bad
one with a ValueError that names the argument, what was wrong and where."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from labkit._base import validate as check


@pytest.mark.parametrize("value", [2, 2.5, np.float32(2.5), np.int64(-3), "2", True, np.bool_(1),
                                   None, [1.0], math.nan, math.inf, -math.inf])
def test_finite_takes_numbers_only(value):
    if isinstance(value, str | bool | np.bool_ | list) or value is None:
        with pytest.raises(ValueError) as info:
            check.finite("kp", value, where="PID")
        assert str(info.value) == f"PID: kp must be a number, got {value!r}"
    elif not math.isfinite(value):
        with pytest.raises(ValueError) as info:
            check.finite("kp", value, where="PID")
        assert str(info.value) == f"PID: kp must be finite, got {float(value)}"
    else:
        out = check.finite("kp", value)
        assert type(out) is float and out == float(value)


def test_positive_and_nonnegative_draw_their_line_at_zero():
    assert check.positive("Ts", 1e-300) == 1e-300
    for bad in (0.0, -0.0, -1e-300):
        with pytest.raises(ValueError) as info:
            check.positive("Ts", bad)
        assert str(info.value) == f"Ts must be > 0, got {bad}"
    assert check.nonnegative("b", 0.0) == 0.0 and check.nonnegative("b", -0.0) == 0.0
    with pytest.raises(ValueError, match=r"^motor: b must be >= 0, got -1e-300$"):
        check.nonnegative("b", -1e-300, where="motor")
    with pytest.raises(ValueError, match=r"^b must be finite, got nan$"):
        check.nonnegative("b", math.nan)                  # not "must be >= 0"


def test_count_takes_whole_numbers_in_range():
    assert check.count("n", np.int64(3), 1, 5) == 3 and type(check.count("n", np.int64(3))) is int
    for bad in (2.0, True, np.bool_(0), "2", math.nan, None):
        with pytest.raises(ValueError, match=rf"^ga: n must be a whole number, got {bad!r}$"):
            check.count("n", bad, where="ga")
    with pytest.raises(ValueError, match=r"^n must be >= 1 and <= 3, got 4$"):
        check.count("n", 4, 1, 3)
    with pytest.raises(ValueError, match=r"^n must be >= 1, got 0$"):
        check.count("n", 0, 1)


def test_frequencies_are_finite_numbers_of_the_right_sign_and_the_first_bad_one_is_named():
    np.testing.assert_array_equal(check.frequencies("w", [0.0, 1, 2.5]), [0.0, 1.0, 2.5])
    assert check.frequencies("w", 3).shape == ()
    with pytest.raises(ValueError, match=r"^bode: w must be finite and >= 0, got -2.0 \(element "
                                         r"1\)$"):
        check.frequencies("w", [1.0, -2.0, -3.0], where="bode")
    with pytest.raises(ValueError, match=r"^w must be finite and >= 0, got -1.0$"):
        check.frequencies("w", -1.0)
    with pytest.raises(ValueError, match=r"^k must be finite, got inf \(element 2\)$"):
        check.frequencies("k", [-1.0, 0.0, math.inf], signed=True)
    np.testing.assert_array_equal(check.frequencies("k", [-1.0], signed=True), [-1.0])
    for bad in ("10", True, [1.0, [2.0, 3.0]], np.array([1 + 1j]), np.array([True]), None):
        with pytest.raises(ValueError, match=r"^gain must be a number or an array of them, got "):
            check.frequencies("gain", bad, what="a number")


def test_a_time_vector_is_one_dimensional_finite_and_strictly_increasing():
    np.testing.assert_array_equal(check.time_vector([0, 1, 2]), [0.0, 1.0, 2.0])
    cases = [(np.zeros((2, 2)), r"t must be a 1-D array of times \(s\), got shape \(2, 2\)"),
             ([0.0], r"t needs at least 2 samples, got 1"),
             ([0.0, math.nan, 1.0], r"t\[1\] is nan: times must be finite"),
             ([0.0, 0.2, 0.1], r"t must be strictly increasing, but t\[2\] = 0.1 s follows "
                               r"t\[1\] = 0.2 s"),
             ([0.0, 0.0], r"t must be strictly increasing, but t\[1\] = 0 s follows t\[0\]")]
    for t, match in cases:
        with pytest.raises(ValueError, match=match):
            check.time_vector(t)
    with pytest.raises(ValueError, match=r"^time needs at least 3 samples, got 2$"):
        check.time_vector([0.0, 1.0], name="time", min_len=3)


def test_the_uniform_step_is_the_mean_step_and_an_uneven_one_is_named():
    assert check.uniform_step(np.arange(11) * 0.1) == pytest.approx(0.1)
    t = np.arange(11) * 0.1
    t[4] += 1e-9                                          # within 1e-6 of the step: fine
    assert check.uniform_step(t) == pytest.approx(0.1)
    t[6] += 0.01
    with pytest.raises(ValueError, match=r"^t must be uniformly sampled: step 5 is 0.11 s but "
                                         r"the mean step is 0.1 s$"):
        check.uniform_step(t)


def test_a_signal_is_a_scalar_broadcast_or_one_finite_value_per_sample():
    np.testing.assert_array_equal(check.signal("r", 2, 3), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(check.signal("r", [1, 2, 3], 3), [1.0, 2.0, 3.0])
    for value, match in [(np.ones(4), r"^r must be a scalar or have one value per time sample "
                                      r"\(3\), got shape \(4,\)$"),
                         ([0.0, -math.inf, 0.0], r"^r\[1\] is -inf: signals must be finite$"),
                         ("1.0", r"^r must be a number or an array of numbers, got '1.0'$"),
                         (True, r"^r must be a number or an array of numbers, got True$"),
                         ([1.0, "a", 2.0], r"^r must be a number or an array of numbers")]:
        with pytest.raises(ValueError, match=match):
            check.signal("r", value, 3)


def test_a_constant_signal_costs_no_memory_and_a_non_finite_one_is_refused():
    r = check.signal("r", 2.5, 1_000_000)
    assert r.shape == (1_000_000,) and r.strides == (0,) and not r.flags.writeable
    assert r[-1] == 2.5
    for value in (math.nan, math.inf, np.float64(-math.inf)):
        with pytest.raises(ValueError, match=rf"^disturbance is {float(value)}: signals must be "
                                             r"finite$"):
            check.signal("disturbance", value, 10)


def test_a_long_time_vectors_bad_sample_is_named_past_the_first_buffer_of_steps():
    """The steps are checked through a 65 536-sample buffer: a fault in a later one is found
    and named as before."""
    t = np.arange(200_000) * 1e-3
    late = t.copy()
    late[150_001] = late[150_000]
    with pytest.raises(ValueError, match=r"t\[150001\] = 150 s follows t\[150000\]"):
        check.time_vector(late)
    late = t.copy()
    late[-1] = math.inf
    with pytest.raises(ValueError, match=r"^t\[199999\] is inf: times must be finite$"):
        check.time_vector(late)
    uneven = t.copy()
    uneven[140_000:] += 1e-4
    with pytest.raises(ValueError, match=r"^t must be uniformly sampled: step 139999 is "):
        check.uniform_step(uneven)
    assert check.uniform_step(check.time_vector(t)) == pytest.approx(1e-3)


def test_rows_are_a_two_dimensional_table_and_a_non_finite_entry_is_named_by_row_and_column():
    columns = ("kp", "ki", "kd")
    assert check.rows("gains", [1.0, 2.0, 3.0], columns).shape == (1, 3)
    with pytest.raises(ValueError, match=r"^gains must have shape \(n, 3\) for a PID \(kp, ki, "
                                         r"kd\), got \(3,\)$"):
        check.rows("gains", [1.0, 2.0, 3.0], columns, what="a PID", promote=False)
    with pytest.raises(ValueError, match=r"^gains must have shape \(n, 3\) for \(kp, ki, kd\), "
                                         r"got \(2, 2\)$"):
        check.rows("gains", np.ones((2, 2)), columns)
    with pytest.raises(ValueError, match=r"^gains\[1\] has a non-finite kd: nan$"):
        check.rows("gains", [[1.0, 1.0, 1.0], [1.0, 1.0, math.nan], [math.inf, 0, 0]], columns)


def test_a_pair_is_two_numbers_each_checked():
    assert check.pair("band", (1, 2.5)) == (1.0, 2.5)
    assert check.pair("band", np.array([1.0, 2.0]), each=check.positive) == (1.0, 2.0)
    for value in (1.0, "ab", (1.0, 2.0, 3.0), {"a": 1, "b": 2}, None):
        with pytest.raises(ValueError, match=r"^f: band must be a pair \(low, high\), got "):
            check.pair("band", value, where="f")
    with pytest.raises(ValueError, match=r"^f: band must be a number, got \[1.0, 2.0\]$"):
        check.pair("band", ([1.0, 2.0], 3.0), where="f")   # ragged: no numpy error
    with pytest.raises(ValueError, match=r"^band must be > 0, got 0.0$"):
        check.pair("band", (0.0, 1.0), each=check.positive)


def test_a_flag_is_true_or_false_not_a_truthy_string():
    assert check.flag("download", np.bool_(True)) is True
    for value in ("no", 1, None, "False"):
        with pytest.raises(ValueError, match=rf"^f: download must be True or False, got "
                                             rf"{re.escape(repr(value))}$"):
            check.flag("download", value, where="f")


def test_a_list_of_frequencies_holding_a_bool_or_a_numeral_is_refused():
    # numpy makes [True, 2.0] an array of floats, and [1.0, "2"] one of strings
    for value in ([True, 2.0], [1.0, "2"], [[1.0], 2.0]):
        with pytest.raises(ValueError, match=r"^w must be a frequency or an array of them"):
            check.frequencies("w", value)
    np.testing.assert_array_equal(check.frequencies("w", [1, 2.5]), [1.0, 2.5])
