"""labkit.analysis.state_space: every design against python-control and the closed forms."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from labkit.analysis.state_space import (
    bryson,
    lqr_design,
    observer_closed_loop,
    observer_gain,
    place_poles,
    plant_input_loop,
    rank_test,
    reference_gain,
    state_feedback_loop,
)
from labkit.models import DCMotor

MOTOR = DCMotor.preset("lab_pmdc_12v")
SPEED = MOTOR.ss()
POSITION = MOTOR.ss("position")
TS = 1e-3                                          # the rig's sample time (s)


def _sorted(p) -> np.ndarray:
    return np.sort_complex(np.asarray(p, dtype=complex))


def test_the_motor_is_controllable_and_observable_and_a_hidden_state_is_not():
    assert rank_test(SPEED).controllable and rank_test(SPEED).observable
    assert rank_test(POSITION).n == 3 and rank_test(POSITION).observable
    # θ added but measured nowhere: ω is the output, θ cannot be told from it
    blind = ct.ss(POSITION.A, POSITION.B, [[0.0, 1.0, 0.0]], 0.0)
    test = rank_test(blind)
    assert test.controllable and not test.observable and test.observable_rank == 2


@pytest.mark.parametrize("method", ["place", "acker"])
def test_placed_poles_are_the_closed_loops_and_equal_python_controls_gains(method):
    poles = [-40 + 30j, -40 - 30j]
    law = place_poles(SPEED, poles, method=method)
    np.testing.assert_allclose(law.K, ct.acker(SPEED.A, SPEED.B, poles).ravel(), rtol=1e-6)
    loop = state_feedback_loop(SPEED, law)
    np.testing.assert_allclose(_sorted(loop.poles()), _sorted(poles), rtol=1e-8)
    assert ct.dcgain(loop)[0] == pytest.approx(1.0, rel=1e-9)        # N̄: no offset


def test_nbar_is_ctms_formula_and_the_inverse_of_the_loops_dc_gain():
    law = place_poles(SPEED, [-60, -80])
    a, b, c = SPEED.A, SPEED.B, SPEED.C
    k = law.K[None, :]
    nbar = -1.0 / (c @ np.linalg.inv(a - b @ k) @ b)[0, 0]            # CTMS's rscale
    assert reference_gain(SPEED, law.K) == pytest.approx(nbar, rel=1e-12)
    unity = ct.ss(a - b @ k, b, c, 0)
    assert law.nbar * ct.dcgain(unity) == pytest.approx(1.0, rel=1e-12)


def test_integral_action_tracks_a_step_on_a_plant_the_design_did_not_see():
    law = place_poles(SPEED, [-40 + 30j, -40 - 30j, -60], integral=True)
    assert law.integral and law.nbar == 0.0
    loaded = DCMotor.preset("lab_pmdc_12v", b=20 * MOTOR.b).ss()      # a viscous load
    with_integral = state_feedback_loop(loaded, law)
    nbar_only = state_feedback_loop(loaded, place_poles(SPEED, [-40 + 30j, -40 - 30j]))
    assert ct.dcgain(with_integral)[0] == pytest.approx(1.0, rel=1e-9)
    assert ct.dcgain(nbar_only)[0] < 0.95                               # N̄ is only nominal


def test_the_observer_places_a_minus_lc_and_the_separation_principle_holds():
    law = place_poles(SPEED, [-40 + 30j, -40 - 30j, -60], integral=True)
    L = observer_gain(SPEED, [-3000, -3500])
    a_lc = SPEED.A - L[:, None] @ SPEED.C
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(a_lc)), [-3500, -3000], rtol=1e-8)
    loop = observer_closed_loop(SPEED, law, L)
    np.testing.assert_allclose(_sorted(loop.poles()),
                               _sorted([-40 + 30j, -40 - 30j, -60, -3000, -3500]), rtol=1e-6)
    # from rest the estimate starts right, so r → y is the state-feedback loop's
    t = np.linspace(0, 0.3, 3001)
    y_obs = ct.step_response(loop, t).outputs[0]
    y_sf = ct.step_response(state_feedback_loop(SPEED, law), t).outputs[0]
    np.testing.assert_allclose(y_obs, y_sf, atol=1e-9)


def test_bryson_weights_and_lqr_equal_python_controls():
    Q, R = bryson([2.0, 50.0], 12.0)
    np.testing.assert_allclose(np.diag(Q), [1 / 4, 1 / 2500])
    assert R[0, 0] == pytest.approx(1 / 144)
    law = lqr_design(SPEED, Q, R)
    np.testing.assert_allclose(law.K, ct.lqr(SPEED, Q, R)[0].ravel(), rtol=1e-9)
    assert ct.dcgain(state_feedback_loop(SPEED, law))[0] == pytest.approx(1.0, rel=1e-9)


def test_lqr_with_measured_states_keeps_its_guaranteed_margins_and_an_observer_loses_them():
    """Kalman's guarantee: PM ≥ 60° and GM infinite at the plant input; a slow observer in
    the loop (Doyle 1978) leaves much less."""
    Q, R = bryson([2.0, 50.0, 5.0], 12.0)
    law = lqr_design(SPEED, Q, R, integral=True)
    gm, pm, *_ = ct.margin(plant_input_loop(SPEED, law))
    assert pm >= 60.0 and (np.isinf(gm) or gm > 1e3)
    slow = observer_gain(SPEED, [-200, -250])
    gm_o, pm_o, *_ = ct.margin(plant_input_loop(SPEED, law, slow))
    assert pm_o < pm / 3


def test_the_plant_input_loop_closes_to_the_designed_poles():
    law = place_poles(SPEED, [-40 + 30j, -40 - 30j, -60], integral=True)
    L = observer_gain(SPEED, [-3000, -3500])
    for loop, expected in [(plant_input_loop(SPEED, law), [-40 + 30j, -40 - 30j, -60]),
                           (plant_input_loop(SPEED, law, L),
                            [-40 + 30j, -40 - 30j, -60, -3000, -3500])]:
        closed = ct.feedback(loop, 1)                 # 1 + L(s) = 0
        found = [p for p in _sorted(closed.poles()) if abs(p) < 1e5]
        np.testing.assert_allclose(_sorted(found), _sorted(expected), rtol=1e-5)


def test_the_discrete_design_at_the_rigs_sample_time():
    plant = ct.c2d(SPEED, TS, "zoh")
    z = np.exp(np.array([-40 + 30j, -40 - 30j, -60]) * TS)
    law = place_poles(plant, z, integral=True)
    assert law.dt == TS
    loop = state_feedback_loop(plant, law)
    np.testing.assert_allclose(_sorted(loop.poles()), _sorted(z), rtol=1e-9)
    assert ct.dcgain(loop)[0] == pytest.approx(1.0, rel=1e-9)
    Q, R = bryson([2.0, 50.0, 5.0], 12.0)
    np.testing.assert_allclose(lqr_design(plant, Q[:2, :2], R).K,
                               ct.dlqr(plant.A, plant.B, Q[:2, :2], R)[0].ravel(), rtol=1e-9)
    with pytest.raises(ValueError, match="state_feedback_loop: the law was designed for "
                                         "dt = 0.001 s, the plant has dt = 0.0 s"):
        state_feedback_loop(SPEED, law)
    with pytest.raises(ValueError, match="observer_closed_loop: the law was designed for"):
        observer_closed_loop(SPEED, law, [1.0, 1.0])


@pytest.mark.parametrize("call, said", [
    (lambda: place_poles(SPEED, [-1, -2, -3]), "must hold 2 poles"),
    (lambda: place_poles(SPEED, [-1 + 1j, -2]), "conjugate pairs"),
    (lambda: place_poles(SPEED, [np.nan, -2]), "must be finite"),
    (lambda: place_poles(SPEED, [-1, -2], method="magic"), "method must be"),
    (lambda: place_poles(MOTOR.speed_tf(), [-1, -2]), "control.StateSpace plant is needed"),
    (lambda: place_poles(ct.ss([[0, 1], [0, 0]], [[0], [0]], [[1, 0]], 0), [-1, -2]),
     "not controllable"),
    (lambda: observer_gain(ct.ss(POSITION.A, POSITION.B, [[0, 1, 0]], 0), [-1, -2, -3]),
     "not observable"),
    (lambda: bryson([1.0, 0.0], 12.0), "positive finite"),
    (lambda: bryson([1.0, 2.0], float("nan")), "max_input"),
    (lambda: lqr_design(SPEED, np.eye(3), 1.0), "Q must be 2×2"),
    (lambda: lqr_design(SPEED, np.eye(2), 0.0), "R positive"),
    (lambda: lqr_design(SPEED, [[1.0, 2.0], [0.0, 1.0]], 1.0), "symmetric"),
    (lambda: reference_gain(POSITION, place_poles(POSITION, [-1, -2, -3]).K * 0), "s = 0"),
])
def test_bad_designs_say_what_is_wrong(call, said):
    with pytest.raises(ValueError, match=said.replace("(", r"\(")):
        call()
