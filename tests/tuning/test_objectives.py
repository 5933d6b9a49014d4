"""The batched PID objective: costs, penalties, failing candidates, structures."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.controllers import PID
from labkit.metrics import integral_errors, step_metrics
from labkit.models import DCMotor
from labkit.sim import closed_loop
from labkit.tuning import (
    UNSETTLED_COST,
    UNSTABLE_COST,
    eq20_score,
    eq20_weights,
    pid_objective,
    step_cost,
)

MOTOR = DCMotor.preset("datadriven_pmdc")
T_MOTOR = np.linspace(0.0, 1.0, 2001)
STABLE_PID = np.array([[2.0, 40.0, 0.05], [5.0, 60.0, 0.1], [1.0, 30.0, 0.02]])
LAG2 = ct.tf([1.0], [1.0, 2.0, 1.0])                     # 1/(s+1)²
T_LAG = np.linspace(0.0, 30.0, 3001)


def _direct(x, cost, plant=MOTOR, t=T_MOTOR, beta=0.7, **pid_kw):
    pid_kw.setdefault("N", 100.0)
    resp = closed_loop(plant, PID(*x, **pid_kw), t)
    assert resp.stable
    m = step_metrics(t, resp.y, resp.r)
    if cost == "eq20":
        w1, w2 = eq20_weights(beta)
        return (w1 * (m.overshoot / 100 + abs(m.steady_state_error))
                + w2 * (m.settling_time - m.rise_time)), resp
    return getattr(m, cost), resp


@pytest.mark.parametrize("cost", ["iae", "ise", "itae", "eq20"])
def test_costs_equal_direct_computation(cost):
    f = pid_objective(MOTOR, T_MOTOR, cost=cost)
    got = f(STABLE_PID)
    assert got.shape == (3,)
    for x, c in zip(STABLE_PID, got, strict=True):
        want, resp = _direct(x, cost)
        assert c == pytest.approx(want, rel=1e-9)
        if cost != "eq20":
            assert c == pytest.approx(integral_errors(resp.t, resp.r - resp.y)[cost][()],
                                      rel=1e-9)


def test_eq20_cost_is_the_reciprocal_of_the_papers_score():
    f = pid_objective(MOTOR, T_MOTOR, cost="eq20", beta=1.3)
    for x, c in zip(STABLE_PID, f(STABLE_PID), strict=True):
        m = closed_loop(MOTOR, PID(*x, N=100.0), T_MOTOR).metrics()
        assert 1.0 / eq20_score(m, beta=1.3) == pytest.approx(c, rel=1e-9)


def test_vectorised_metrics_match_step_metrics_on_a_population():
    rng = np.random.default_rng(1)
    X = rng.uniform([0.5, 5.0, 0.0], [10.0, 100.0, 0.1], (30, 3))
    ev = pid_objective(MOTOR, T_MOTOR, cost="eq20", settle_fraction=1.0).evaluate(X)
    ok = np.flatnonzero(ev.status == "ok")
    assert ok.size >= 5
    for i in ok[:10]:
        want, _ = _direct(X[i], "eq20")
        assert ev.base[i] == pytest.approx(want, rel=1e-9)


def test_eq20_beta_trades_overshoot_against_speed():
    fast = [4.0, 2.0, 0.0]          # 23 % overshoot, ts − tr ≈ 3.4 s
    slow = [1.0, 0.5, 0.0]          # no overshoot,  ts − tr ≈ 5.8 s
    X = np.array([fast, slow])
    template = PID(0.0)
    high = pid_objective(LAG2, T_LAG, cost="eq20", beta=5.0, template=template)(X)
    low = pid_objective(LAG2, T_LAG, cost="eq20", beta=0.01, template=template)(X)
    assert high[1] < high[0]        # β large: overshoot dominates → the slow loop wins
    assert low[0] < low[1]          # β small: ts − tr dominates → the fast loop wins
    assert eq20_weights(0.0) == (0.0, 1.0)
    w1, w2 = eq20_weights(math.log(2))
    assert w1 == pytest.approx(w2)
    w1, w2 = eq20_weights(10.0)
    assert w1 > 0.9999 and w2 < 1e-4


def test_unstable_rows_are_finite_worst_and_ranked_by_divergence_time():
    t = np.linspace(0.0, 40.0, 4001)
    f = pid_objective(ct.tf([1.0], [1.0, 3.0, 3.0, 1.0]), t, cost="itae", structure="P",
                      template=PID(0.0))
    X = np.array([[2.0], [25.0], [10.0], [4.0], [14.0]])
    ev = f.evaluate(X)
    c = ev.cost
    assert np.all(np.isfinite(c))
    assert ev.status.tolist() == ["ok", "unstable", "unstable", "ok", "unstable"]
    assert np.all(c[[1, 2, 4]] >= UNSTABLE_COST)
    assert c[[1, 2, 4]].min() > c[[0, 3]].max()
    # Faster divergence (larger gain here) → larger cost.
    assert c[1] > c[4] > c[2]


def test_random_population_never_gives_nan_or_inf():
    rng = np.random.default_rng(7)
    X = rng.uniform([-5.0, -50.0, -0.1], [150.0, 500.0, 10.0], (40, 3))
    for cost in ("iae", "eq20"):
        c = pid_objective(MOTOR, T_MOTOR, cost=cost)(X)
        assert c.shape == (40,) and np.all(np.isfinite(c))
    sampled = pid_objective(MOTOR, T_MOTOR, template=PID(0, N=100.0, Ts=1e-3, u_min=-12,
                                                           u_max=12))
    assert np.all(np.isfinite(sampled(X[:10])))


def test_stable_but_unsettled_candidate_is_penalised_between_tiers():
    f = pid_objective(MOTOR, np.linspace(0.0, 2.0, 2001))
    ev = f.evaluate(np.array([[1.0, 15.0, 0.0], [2.0, 40.0, 0.05]]))  # the PI rings at 2 s
    assert ev.status.tolist() == ["unsettled", "ok"]
    assert UNSETTLED_COST <= ev.cost[0] < UNSTABLE_COST
    assert ev.cost[1] < 1.0


def test_effort_penalty_adds_weight_times_integral_of_u_squared():
    X = np.array([[1.0, 30.0, 0.02], [5.0, 60.0, 0.1]])
    plain = pid_objective(MOTOR, T_MOTOR).evaluate(X)
    weighted = pid_objective(MOTOR, T_MOTOR, effort_weight=1e-3).evaluate(X)
    for i, x in enumerate(X):
        resp = closed_loop(MOTOR, PID(*x, N=100.0), T_MOTOR)
        effort = np.trapezoid(resp.u ** 2, resp.t)
        assert plain.effort[i] == pytest.approx(effort, rel=1e-9)
        assert weighted.cost[i] == pytest.approx(plain.cost[i] + 1e-3 * effort, rel=1e-9)
    assert plain.effort[1] > plain.effort[0]
    assert np.all(weighted.cost > plain.cost)


def test_saturation_penalty_counts_time_at_the_limit():
    template = PID(0.0, N=100.0, Ts=1e-3, u_min=-2.0, u_max=2.0)
    X = np.array([[0.5, 10.0, 0.0], [5.0, 60.0, 0.0]])
    plain = pid_objective(MOTOR, T_MOTOR, template=template).evaluate(X)
    pen = pid_objective(MOTOR, T_MOTOR, template=template, saturation_weight=0.5).evaluate(X)
    resp = closed_loop(MOTOR, template.with_gains(*X[1]), T_MOTOR)
    frac = np.mean(np.abs(resp.u) >= 2.0 - 1e-9)
    assert frac > 0
    assert pen.saturation[1] == pytest.approx(frac)
    assert pen.cost[1] == pytest.approx(plain.cost[1] + 0.5 * frac, rel=1e-9)
    with pytest.raises(ValueError, match="saturation_weight needs a limit"):
        pid_objective(MOTOR, T_MOTOR, saturation_weight=1.0)


@pytest.mark.parametrize("structure, X, gains", [
    ("PI", [[2.0, 40.0]], [[2.0, 40.0, 0.0]]),
    ("PD", [[2.0, 0.05]], [[2.0, 0.0, 0.05]]),
    ("P", [[2.0]], [[2.0, 0.0, 0.0]]),
    ("PID", [[2.0, 40.0, 0.05]], [[2.0, 40.0, 0.05]]),
])
def test_structures_map_columns(structure, X, gains):
    f = pid_objective(MOTOR, T_MOTOR, structure=structure)
    full = pid_objective(MOTOR, T_MOTOR, structure="PID")
    assert f.gains(X).tolist() == gains
    assert f.names == {"PI": ("kp", "ki"), "PD": ("kp", "kd"), "P": ("kp",),
                       "PID": ("kp", "ki", "kd")}[structure]
    assert f(np.array(X))[0] == pytest.approx(full(np.array(gains))[0], rel=1e-12)
    with pytest.raises(ValueError, match=rf"shape \(n, {len(f.names)}\)"):
        f(np.ones((2, 4)))


def test_counters_single_candidates_and_response():
    f = pid_objective(MOTOR, T_MOTOR, bounds=[[0, 10], [0, 100], [0, 0.2]])
    assert f.evaluations == 0 and f.calls == 0
    f(STABLE_PID)
    f(STABLE_PID[:2])
    assert f.evaluations == 5 and f.calls == 2
    one = f(STABLE_PID[0])
    assert isinstance(one, float)
    assert one == pytest.approx(f(STABLE_PID)[0])
    resp = f.response(STABLE_PID[0])
    assert np.allclose(resp.y, closed_loop(MOTOR, PID(*STABLE_PID[0], N=100.0), T_MOTOR).y)
    assert f.evaluations == 9                                  # response() is not counted
    assert f.pid(STABLE_PID[0]).N == 100.0
    assert f.bounds.shape == (3, 2)


def test_the_plant_is_fixed_when_the_objective_is_made():
    """Its state-space form is made once: a plant swapped afterwards would be simulated
    as the old one, so the swap is refused."""
    f = pid_objective(MOTOR, T_MOTOR)
    before = f(STABLE_PID)
    with pytest.raises(AttributeError):
        f.plant = DCMotor.preset("datadriven_pmdc", J=1.0)
    assert f.plant is MOTOR and np.array_equal(f(STABLE_PID), before)


def test_construction_errors():
    with pytest.raises(ValueError, match="cost must be one of"):
        pid_objective(MOTOR, T_MOTOR, cost="mse")
    with pytest.raises(ValueError, match="structure must be one of"):
        pid_objective(MOTOR, T_MOTOR, structure="PPI")
    with pytest.raises(ValueError, match="nonzero reference"):
        pid_objective(MOTOR, T_MOTOR, r=0.0, cost="eq20")
    with pytest.raises(ValueError, match="non-finite"):
        pid_objective(MOTOR, T_MOTOR)(np.array([[1.0, np.nan, 0.0]]))
    with pytest.raises(ValueError, match="bounds must have shape"):
        pid_objective(MOTOR, T_MOTOR, bounds=[[0, 1]])


def test_step_cost_conventions():
    t = np.linspace(0.0, 2.0, 201)
    y = np.vstack([1 - np.exp(-5 * t), 1 - np.exp(-2 * t), np.full_like(t, np.nan)])
    itae = step_cost(t, y, 1.0, "itae")
    assert itae[:2] == pytest.approx(integral_errors(t, 1.0 - y[:2])["itae"])
    assert itae[2] == math.inf
    assert step_cost(t, y[0], 1.0, "iae") == pytest.approx(
        step_metrics(t, y[0], 1.0).iae)
    with pytest.raises(ValueError, match="nonzero reference"):
        step_cost(t, y[0], 0.0, "eq20")


def test_eq20_score_needs_the_reference():
    t = np.linspace(0.0, 2.0, 201)
    y = 1 - np.exp(-5 * t)
    with pytest.raises(ValueError, match="steady-state error"):
        eq20_score(step_metrics(t, y))
    m = step_metrics(t, y, 1.0)
    w1, w2 = eq20_weights(0.7)
    den = w1 * abs(m.steady_state_error) + w2 * (m.settling_time - m.rise_time)
    assert eq20_score(m, 0.7) == pytest.approx(1 / den)
