"""labkit.analysis.steady_state: the error constants against simulated final errors."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from labkit.analysis.steady_state import steady_state_errors, system_type
from labkit.controllers import PID
from labkit.models import DCMotor

MOTOR = DCMotor.preset("lab_pmdc_12v")


def _final_error(loop, r_of_t, t_end: float = 40.0) -> float:
    t = np.linspace(0, t_end, 40001)
    r = r_of_t(t)
    y = ct.forced_response(ct.feedback(loop, 1), t, r).outputs
    return float(r[-1] - y[-1])


@pytest.mark.parametrize("loop, kind", [
    (ct.tf([10], [1, 3, 2]), 0), (ct.tf([5], [1, 3, 2, 0]), 1),
    (ct.tf([10, 5], [1, 3, 0, 0]), 2), (ct.tf([1, 0], [1, 1]), -1),
    (ct.tf([1, 0], [1, 1, 0, 0]), 1),                        # a zero cancels one integrator
])
def test_the_type_counts_uncancelled_integrators(loop, kind):
    assert system_type(loop) == kind


def test_type_0_1_and_2_errors_equal_the_simulated_ones():
    type0 = steady_state_errors(ct.tf([10], [1, 3, 2]))
    assert (type0.Kp, type0.step, type0.ramp) == (5.0, pytest.approx(1 / 6), float("inf"))
    assert _final_error(ct.tf([10], [1, 3, 2]), np.ones_like) == pytest.approx(1 / 6, rel=1e-4)
    type1 = steady_state_errors(ct.tf([2], [1, 3, 2, 0]))
    assert type1.step == 0.0 and type1.Kv == pytest.approx(1.0) and type1.parabola == np.inf
    assert _final_error(ct.tf([2], [1, 3, 2, 0]), lambda t: t) == pytest.approx(1.0, rel=1e-3)
    type2 = steady_state_errors(ct.tf([10, 5], [1, 3, 0, 0]))
    assert type2.ramp == 0.0 and type2.Ka == pytest.approx(5 / 3)
    assert _final_error(ct.tf([10, 5], [1, 3, 0, 0]), lambda t: t**2 / 2) == \
        pytest.approx(0.6, rel=1e-3)


def test_the_motors_speed_loop_under_p_and_pi():
    """P on speed leaves a step error 1/(1 + Kp·G(0)); the PI's integrator removes it."""
    g = MOTOR.speed_tf()
    p = steady_state_errors(PID(0.05).tf() * g)
    assert p.type == 0 and p.step == pytest.approx(1 / (1 + 0.05 * ct.dcgain(g)), rel=1e-9)
    pi = steady_state_errors(PID(0.05, 5.0).tf() * g)
    assert pi.type == 1 and pi.step == 0.0 and pi.ramp == pytest.approx(
        1 / (5.0 * ct.dcgain(g)), rel=1e-9)


def test_an_unstable_loop_has_no_steady_state_and_says_so():
    with pytest.raises(ValueError, match="not stable"):
        steady_state_errors(ct.tf([10], [1, 3, 2, 0]))       # K = 10 > 6: the loop diverges
    with pytest.raises(ValueError, match="continuous"):
        steady_state_errors(ct.tf([1], [1, -0.5], 0.1))
    with pytest.raises(ValueError, match="numerator is zero"):
        system_type(ct.tf([0], [1, 1]))
