"""check_state_feedback, check_lqr_weights and check_observer (exercise 09): a right answer
passes in every form it may take, each typical miss names what the grader measured against
the target, a hostile answer never raises, and noise at the level of the arithmetic changes
no verdict."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest

from labkit.analysis.state_space import (
    StateFeedback,
    bryson,
    observer_gain,
    place_poles,
    state_feedback_loop,
)
from labkit.grading import (
    NOT_ANSWERED,
    check_lqr_weights,
    check_observer,
    check_state_feedback,
    grading_context,
)
from labkit.grading import _answers as answers
from labkit.grading._answers import Unreadable
from labkit.metrics import step_metrics
from labkit.models import DCMotor

MOTOR = DCMotor.preset("lab_pmdc_12v")
SPEED = MOTOR.ss()
LOADED = DCMotor.preset("lab_pmdc_12v", b=20 * MOTOR.b).ss()
SPEC = dict(r=200.0, max_settling=0.025, max_overshoot=5.0, loaded=LOADED, max_error=1.0,
            loaded_name="the loaded motor", unit="rad/s")
LQR_SPEC = dict(r=200.0, max_settling=0.025, max_voltage=12.0)
GOOD = place_poles(SPEED, [-200 + 120j, -200 - 120j, -2500], integral=True)


def _grade(fn, *args, **kwargs):
    with grading_context(seed=1) as book:
        fn(*args, **kwargs)
    (result,) = book.values()
    return result


# ---------------------------------------------------------------------------- state feedback

def test_a_law_meeting_the_spec_passes_as_a_law_or_as_its_gains():
    # what the check measures is what the lesson measures: the step of state_feedback_loop
    t = np.arange(0.0, 0.3 + 5e-5, 1e-4)
    y = ct.forced_response(state_feedback_loop(SPEED, GOOD), t, np.full(t.size, 200.0)).outputs[0]
    settling = step_metrics(t, y, 200.0, y_final=200.0, y0=0.0).settling_time
    for answer in (GOOD, [*GOOD.K, GOOD.ki], np.r_[GOOD.K, GOOD.ki][:, None]):
        r = _grade(check_state_feedback, "q", answer, SPEED, **SPEC)
        assert r.correct, r.message
        assert f"settles in {1e3 * settling:.3g} ms" in r.message
        assert "on the loaded motor it holds 200 rad/s" in r.message


def test_a_law_without_integral_action_is_told_why_the_loaded_motor_falls_short():
    nbar = place_poles(SPEED, [-200, -2500])
    for answer in (nbar, list(nbar.K)):      # two gains: the law u = N̄ r − K x
        r = _grade(check_state_feedback, "q", answer, SPEED, **SPEC)
        assert not r.correct
        assert "on the loaded motor a steady state of 196 rad/s, 2.01 % short of 200 rad/s " \
               "(target within 1 %; without integral action (ki = 0)" in r.message
        assert "settling" not in r.message   # it meets the rest of the spec


def test_a_slow_law_gets_its_settling_time_against_the_target():
    lesson = place_poles(SPEED, [-100 + 75j, -100 - 75j, -2500], integral=True)
    r = _grade(check_state_feedback, "q", lesson, SPEED, **SPEC, hint="move the poles")
    assert not r.correct
    assert "gives settling time 30.5 ms (target under 25 ms). Hint: move the poles" in r.message
    lazy = place_poles(SPEED, [-2, -3, -2500], integral=True)
    assert "settling time more than 300 ms" in _grade(check_state_feedback, "q", lazy, SPEED,
                                                      **SPEC).message


def test_an_oscillating_law_gets_its_overshoot_and_an_unstable_one_its_pole():
    ringing = place_poles(SPEED, [-100 + 300j, -100 - 300j, -2500], integral=True)
    r = _grade(check_state_feedback, "q", ringing, SPEED, **SPEC)
    assert not r.correct and "overshoot" in r.message and "(target under 5 %)" in r.message
    r = _grade(check_state_feedback, "q", [-1.0, -2.0, 3.0], SPEED, **SPEC)
    assert not r.correct
    assert "makes the loop unstable: a closed-loop pole at s = 2419 rad/s, in the right " \
           "half-plane" in r.message


def test_a_peak_voltage_limit_is_checked_when_asked():
    fast = place_poles(SPEED, [-400 + 200j, -400 - 200j, -2500], integral=True)
    r = _grade(check_state_feedback, "q", fast, SPEED, r=200.0, max_voltage=12.0)
    assert not r.correct and "(target at most 12 V, the supply)" in r.message
    assert _grade(check_state_feedback, "q", GOOD, SPEED, r=200.0, max_voltage=12.0).correct


@pytest.mark.parametrize("answer, words", [
    ([1.0], "has 1 gain; give 3 gains (the 2 state gains K, then ki"),
    ([1.0, 2.0, 3.0, 4.0], "has 4 gains; give 3 gains"),
    ("0.2, 0.1, 20", "(str) is neither a state-feedback law nor gains"),
    ({"K": [1, 2]}, "(dict) is neither"),
    (Unreadable("MyLaw"), "(MyLaw) is neither"),
    ([0.4, math.nan, 28.0], "not all finite"),
    (StateFeedback(K=np.array([0.4, 0.2, 0.1]), ki=1.0, nbar=0.0, dt=0.0),
     "has 3 state gains; the plant has 2 states"),
    (StateFeedback(K=GOOD.K, ki=GOOD.ki, nbar=0.0, dt=1e-3),
     "was designed for dt = 0.001 s; this plant is continuous"),
    ([0.0, 0.0], "gives settling time"),         # no feedback: the open-loop motor, N̄
])
def test_what_is_not_a_law_of_this_plant_fails_with_a_reason(answer, words):
    r = _grade(check_state_feedback, "q", answer, SPEED, **SPEC)
    assert not r.correct and words in r.message, r.message


def test_nothing_is_not_yet_answered():
    assert _grade(check_state_feedback, "q", None, SPEED, **SPEC).message == NOT_ANSWERED


def test_a_discrete_law_is_simulated_at_its_sample_time():
    plant = ct.c2d(SPEED, 1e-3, "zoh")
    law = place_poles(plant, np.exp(np.array([-200 + 120j, -200 - 120j, -2500]) * 1e-3),
                      integral=True)
    r = _grade(check_state_feedback, "q", law, plant, r=200.0, max_settling=0.025)
    assert r.correct, r.message
    r = _grade(check_state_feedback, "q", GOOD, plant, r=200.0, max_settling=0.025)
    assert "designed for dt = 0 s; this plant is discrete with dt = 0.001 s" in r.message


def test_noise_in_the_last_digits_changes_no_verdict_and_no_message():
    for law in (GOOD, place_poles(SPEED, [-200, -2500])):
        messages = {_grade(check_state_feedback, "q",
                           StateFeedback(K=law.K * (1 + eps), ki=law.ki * (1 - eps),
                                         nbar=law.nbar * (1 + eps), dt=0.0),
                           SPEED, **SPEC).message
                    for eps in (0.0, 1e-12, -1e-12, 1e-10)}
        assert len(messages) == 1, messages


def test_a_law_crosses_from_the_sandbox_as_its_numbers():
    back = answers.decode(json.loads(json.dumps(answers.encode(GOOD))))
    assert isinstance(back, StateFeedback) and np.array_equal(back.K, GOOD.K)
    assert (back.ki, back.nbar, back.dt) == (GOOD.ki, GOOD.nbar, GOOD.dt)
    forged = answers.encode(GOOD)
    forged["fields"]["K"] = answers.encode(np.zeros(500))
    assert isinstance(answers.decode(forged), Unreadable)


# ---------------------------------------------------------------------------- LQR weights

def test_weights_meeting_the_spec_pass_and_the_message_gives_the_lqr():
    Q, R = bryson([2.0, 50.0, 0.2], 12.0)
    for answer in ((Q, R), (Q.tolist(), float(R[0, 0]))):
        r = _grade(check_lqr_weights, "q", *answer, SPEED, **LQR_SPEC)
        assert r.correct, r.message
        assert r.message.startswith("correct: the LQR of your Q and R (K = [4.327, 0.4541], "
                                    "ki = 60) settles in 18.9 ms")


def test_weights_too_fast_for_the_supply_or_too_slow_are_told_what_was_measured():
    r = _grade(check_lqr_weights, "q", *bryson([2.0, 50.0, 0.05], 12.0), SPEED, **LQR_SPEC)
    assert not r.correct and "gives a peak voltage of 21.2 V (target at most 12 V" in r.message
    r = _grade(check_lqr_weights, "q", *bryson([2.0, 50.0, 0.5], 12.0), SPEED, **LQR_SPEC)
    assert not r.correct and "gives settling time 41.7 ms (target under 25 ms)" in r.message


@pytest.mark.parametrize("Q, R, words", [
    (np.diag([0.25, 4e-4]), 1 / 144, "your Q is 2 × 2; the LQR weighs the plant's 2 states and "
                                     "the integrator: give a 3 × 3 Q"),
    ([0.25, 4e-4, 25.0], 1 / 144, "your Q is 3; the LQR weighs"),
    (-np.eye(3), 1 / 144, "your Q must be symmetric and positive semi-definite"),
    (np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), 1.0, "symmetric"),
    (np.eye(3), 0.0, "R positive"),
    (np.eye(3), -1.0, "R positive"),
    (np.eye(3), [1.0, 2.0], "your R has 2 entries"),
    (np.diag([1.0, math.inf, 1.0]), 1.0, "must be finite"),
    ("diag", 1.0, "your Q (str) is not a matrix of numbers"),
    (np.eye(3), Unreadable("Weight"), "your R (Weight) is not a matrix"),
])
def test_weights_that_cannot_make_an_lqr_fail_with_a_reason(Q, R, words):
    r = _grade(check_lqr_weights, "q", Q, R, SPEED, **LQR_SPEC)
    assert not r.correct and words in r.message, r.message


def test_missing_weights_are_not_yet_answered():
    Q, R = bryson([2.0, 50.0, 0.2], 12.0)
    assert _grade(check_lqr_weights, "q", None, R, SPEED, **LQR_SPEC).message == NOT_ANSWERED
    assert _grade(check_lqr_weights, "q", Q, None, SPEED, **LQR_SPEC).message == NOT_ANSWERED


# ---------------------------------------------------------------------------- observer

REASON = "3 × the loop's fastest pole, at -2500 rad/s"


def test_an_observer_fast_enough_passes_in_any_shape_and_at_the_bound_itself():
    for poles in ([-7500, -8750], [-8000 + 500j, -8000 - 500j], [-7500, -7600]):
        gain = observer_gain(SPEED, poles)
        for answer in (gain, gain[:, None], list(gain), gain[None, :]):
            r = _grade(check_observer, "q", answer, SPEED, min_speed=7500.0, reason=REASON)
            assert r.correct, (poles, r.message)
    # a bound computed from poles carries noise in its last digits: it is not a wall
    r = _grade(check_observer, "q", observer_gain(SPEED, [-7500, -8000]), SPEED,
               min_speed=7500.0 * (1 + 1e-9))
    assert r.correct


def test_a_slow_observer_is_told_its_slowest_pole_against_the_bound():
    r = _grade(check_observer, "q", observer_gain(SPEED, [-3000, -3500]), SPEED,
               min_speed=7500.0, reason=REASON, hint="move them left")
    assert not r.correct
    assert r.message == ("your observer's slowest pole is at s = -3000 rad/s; every pole's real "
                         "part must be at -7500 rad/s or below (3 × the loop's fastest pole, at "
                         "-2500 rad/s) (its poles: -3000, -3500). Hint: move them left")
    one_slow = _grade(check_observer, "q", observer_gain(SPEED, [-9000, -600]), SPEED,
                      min_speed=7500.0)
    assert "slowest pole is at s = -600 rad/s" in one_slow.message


@pytest.mark.parametrize("answer, words", [
    (observer_gain(SPEED, [100, -8000]), "your observer is unstable: A - L C has a pole at "
                                         "s = 100 rad/s"),
    ([1.0, 2.0, 3.0], "your L has 3 gains; the observer estimates the plant's 2 states"),
    ([1.0], "your L has 1 gain;"),
    ([1.0, math.nan], "not finite"),
    ("L", "your L (str) is not 2 numbers"),
    (Unreadable("Observer"), "your L (Observer) is not 2 numbers"),
])
def test_what_is_not_a_fast_stable_observer_fails_with_a_reason(answer, words):
    r = _grade(check_observer, "q", answer, SPEED, min_speed=7500.0)
    assert not r.correct and words in r.message, r.message
    assert _grade(check_observer, "q", None, SPEED, min_speed=7500.0).message == NOT_ANSWERED
