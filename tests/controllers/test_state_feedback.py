"""Tests of labkit.controllers.StateFeedbackLaw: the documented equations, the closed loop on
the lab motor's zero-order-hold model, the clamp, and refused arguments."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import control as ct
import numpy as np
import pytest

from labkit.analysis.state_space import bryson, lqr_design, observer_gain
from labkit.controllers import StateFeedbackLaw
from labkit.models import DCMotor

TS = 1e-3


@pytest.fixture(scope="module")
def design():
    """The lab motor's discrete speed model, notebook 01e's dlqr design and an observer."""
    plant = ct.c2d(DCMotor.preset("lab_pmdc_12v").ss(), TS, "zoh")
    q, r = bryson([2.0, 50.0, 0.5], 12.0)
    law = lqr_design(plant, q, r, integral=True)
    obs = observer_gain(plant, np.exp(np.array([-3000.0, -3500.0]) * TS))
    return plant, law, obs


def _reference_run(a, b, c, k, ki, l_gain, ts, r, y, lo=-np.inf, hi=np.inf, clamp=True):
    """An independent numpy run of the equations of the module notes (matrix form)."""
    x, z = np.zeros(a.shape[0]), 0.0
    out = []
    for rk, yk in zip(r, y, strict=True):
        v = ki * z - k @ x
        u = float(np.clip(v, lo, hi))
        dz = ts * (rk - yk)
        if clamp and u != v and np.sign(ki * dz) == np.sign(v - u):
            dz = 0.0
        z += dz
        x = a @ x + b * u + l_gain * (yk - c @ x)
        out.append(u)
    return np.array(out)


def _closed_loop(plant, law, r, steps, noise=0.0, x0=None, seed=0):
    a, b, c = plant.A, plant.B[:, 0], plant.C[0]
    x = np.zeros(a.shape[0]) if x0 is None else np.asarray(x0, dtype=float)
    rng = np.random.default_rng(seed)
    ys, us = [], []
    for _ in range(steps):
        y = float(c @ x) + noise * rng.standard_normal()
        u = law.update(r, y)
        ys.append(y)
        us.append(u)
        x = a @ x + b * u
    return np.array(ys), np.array(us)


def test_the_law_follows_an_independent_numpy_run_of_its_equations(design):
    plant, sf, obs = design
    law = StateFeedbackLaw.from_design(plant, sf, obs, u_min=-6.0, u_max=6.0)
    rng = np.random.default_rng(3)
    r = np.r_[np.full(150, 250.0), np.full(150, -250.0)]
    ys, us = [], []
    x = np.zeros(2)
    for rk in r:                     # a saturating loop, so the clamp acts
        y = float(plant.C[0] @ x) + 0.5 * rng.standard_normal()
        u = law.update(rk, y)
        ys.append(y)
        us.append(u)
        x = plant.A @ x + plant.B[:, 0] * u
    ref = _reference_run(plant.A, plant.B[:, 0], plant.C[0], sf.K, sf.ki, obs, TS, r, ys,
                         -6.0, 6.0)
    assert np.any(np.abs(us) == 6.0)
    np.testing.assert_allclose(us, ref, rtol=1e-9, atol=1e-9)


def test_the_closed_loop_on_the_zoh_motor_reaches_the_reference(design):
    plant, sf, obs = design
    law = StateFeedbackLaw.from_design(plant, sf, obs, u_min=-12.0, u_max=12.0)
    y, u = _closed_loop(plant, law, 200.0, 400)
    assert abs(y[-1] - 200.0) < 0.5
    assert np.all(np.abs(u) <= 12.0)
    # The integrator holds the steady voltage; the estimate is the plant's speed.
    assert math.isclose(law.integral - float(sf.K @ np.asarray(law.estimate)), u[-1],
                        rel_tol=1e-6)
    assert abs(law.estimate[1] - 200.0) < 0.5


def test_the_observer_pulls_in_an_estimate_that_starts_away(design):
    plant, sf, obs = design
    law = StateFeedbackLaw.from_design(plant, sf, obs, u_min=-12.0, u_max=12.0)
    a, b, c = plant.A, plant.B[:, 0], plant.C[0]
    x = np.array([0.8, 60.0])          # the motor turns; the observer starts at 0
    errors = []
    for _ in range(30):
        u = law.update(100.0, float(c @ x))
        x = a @ x + b * u
        errors.append(np.abs(np.asarray(law.estimate) - x))
    assert errors[0][1] > 1.0 and np.all(errors[-1] < 1e-6 * 60.0)


def test_the_clamp_holds_the_integrator_at_a_limit_and_none_winds_up():
    args = ([[1.0]], [0.0], [1.0], [0.0], 100.0, [0.0], 1e-3)
    clamp = StateFeedbackLaw(*args, u_min=-1.0, u_max=1.0)
    none = StateFeedbackLaw(*args, u_min=-1.0, u_max=1.0, anti_windup="none")
    for _ in range(100):
        assert clamp.update(5.0, 0.0) <= 1.0
        none.update(5.0, 0.0)
    assert clamp.integral == 1.5 and none.integral > 49.0
    for _ in range(2):
        clamp.update(-5.0, 0.0)
        none.update(-5.0, 0.0)
    assert clamp.update(-5.0, 0.0) == 0.5
    assert none.update(-5.0, 0.0) == 1.0


def test_a_limit_on_one_side_only():
    law = StateFeedbackLaw([[1.0]], [0.0], [1.0], [0.0], 1000.0, [0.0], 1e-3, u_max=2.0)
    out = [law.update(-5.0 if k > 20 else 5.0, 0.0) for k in range(60)]
    assert max(out) == 2.0 and min(out) < -2.0


def test_reset_returns_to_rest_or_to_a_given_estimate(design):
    plant, sf, obs = design
    law = StateFeedbackLaw.from_design(plant, sf, obs)
    first = [law.update(50.0, 0.0) for _ in range(5)]
    law.reset()
    assert law.integral == 0.0 and law.estimate == (0.0, 0.0)
    assert [law.update(50.0, 0.0) for _ in range(5)] == first
    law.reset([0.1, 10.0])
    assert law.estimate == (0.1, 10.0)


@pytest.mark.parametrize("field, where", [("Ad", "Ad[1][0]"), ("Bd", "Bd[1]"), ("C", "C[0]"),
                                          ("K", "K[1]"), ("L", "L[0]"), ("ki", "ki")])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_coefficient_is_named(field, where, bad):
    kw = dict(Ad=[[0.9, 0.0], [0.1, 0.9]], Bd=[0.1, 0.0], C=[0.0, 1.0], K=[0.1, 0.2], ki=1.0,
              L=[0.0, 0.5], Ts=1e-3)
    if field == "Ad":
        kw["Ad"] = [[0.9, 0.0], [bad, 0.9]]
    elif field == "ki":
        kw["ki"] = bad
    else:
        index = int(where[-2])
        kw[field] = [bad if i == index else v for i, v in enumerate(kw[field])]
    with pytest.raises(ValueError, match=rf"StateFeedbackLaw: {re.escape(where)} must be finite"):
        StateFeedbackLaw(**kw)


@pytest.mark.parametrize("kwargs, message", [
    (dict(Ad=[[1.0, 0.0]]), "must hold 1 numbers"),
    (dict(Ad=[[1.0]] * 4), "1 to 3 states"),
    (dict(Bd=[0.1, 0.2]), "Bd must hold 1"),
    (dict(Ts=0.0), "Ts must be > 0"),
    (dict(u_min=2.0, u_max=1.0), "u_min must be < u_max"),
    (dict(anti_windup="back"), "anti_windup must be"),
    (dict(ki=1e300, Ts=1e10), r"ki·Ts must be finite"),
    (dict(K="a"), r"K\[0\] must be a number"),
    (dict(K=3.0), "K must be a sequence"),
])
def test_bad_arguments_are_refused(kwargs, message):
    kw = dict(Ad=[[1.0]], Bd=[0.1], C=[1.0], K=[0.1], ki=1.0, L=[0.5], Ts=1e-3)
    kw.update(kwargs)
    with pytest.raises(ValueError, match=message):
        StateFeedbackLaw(**kw)


def test_from_design_wants_a_discrete_plant_of_the_designs_sample_time(design):
    plant, sf, obs = design
    with pytest.raises(ValueError, match="must be discrete"):
        StateFeedbackLaw.from_design(DCMotor.preset("lab_pmdc_12v").ss(), sf, obs)
    with pytest.raises(ValueError, match="the design is for dt"):
        StateFeedbackLaw.from_design(ct.c2d(DCMotor.preset("lab_pmdc_12v").ss(), 2e-3), sf,
                                     obs)


def test_the_shared_vectors_replay_bit_for_bit():
    doc = json.loads((Path(__file__).resolve().parents[2] / "firmware" / "test" / "vectors"
                      / "state_feedback.json").read_text())
    for case in doc["cases"]:
        law = StateFeedbackLaw(case["Ad"], case["Bd"], case["C"], case["K"], case["ki"],
                               case["L"], case["Ts"], u_min=case["u_min"], u_max=case["u_max"],
                               anti_windup=case["anti_windup"])
        assert [law.update(r, y) for r, y in zip(case["r"], case["y"], strict=True)] == case["u"]
        assert law.integral == case["final_integral"]
