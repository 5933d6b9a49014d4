"""labkit.tuning.cascade_objective: the batched cost of the lead-screw cascade's parameters."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import COLUMNS, DEFAULT_BOUNDS, NPID, PID, Cascade, default_template
from labkit.models import LeadScrewServo
from labkit.sim import simulate_cascade
from labkit.tuning import (
    UNSETTLED_COST,
    UNSTABLE_COST,
    cascade_objective,
    harmony_search,
    step_cost,
)

SERVO = LeadScrewServo()
TS = 1e-3
T = np.arange(0.0, 3.0, TS)

# tests/sim/test_cascade.py's hand-picked PD–PI gains (outer kp (in/s)/in, kd s; inner kp
# V/(in/s), ki, kd): a 7-inch move that settles in about 1.3 s.
GAINS = [10.0, 0.05, 2.0, 20.0, 0.0]


def test_objective_ranks_every_row_with_finite_costs():
    servo = LeadScrewServo(u_max=1e12)
    tpl = Cascade(PID(0.0, Ts=TS), PID(0.0, Ts=TS))
    f = cascade_objective(servo, T, 7.0, template=tpl)
    ev = f.evaluate([GAINS, [0.0] * 5, [-50.0, 0.0, 50.0, 0.0, 0.0]])
    cost, status = ev.cost, ev.status
    assert status.tolist() == ["ok", "unsettled", "unstable"]
    assert np.all(np.isfinite(cost))
    assert cost[0] < 10 < UNSETTLED_COST <= cost[1] < UNSTABLE_COST <= cost[2]
    assert f.names == COLUMNS["PID"] and f.evaluations == 3


def test_harmony_search_on_the_cascade_objective():
    f = cascade_objective(SERVO, T[:2500], 7.0, kind="NPID")
    assert f.dim == 10 and f.bounds.shape == (10, 2)
    res = harmony_search(f, f.bounds, memory_size=6, improvisations=12, batch=6, seed=0)
    assert np.isfinite(res.cost) and res.evaluations == 18
    assert isinstance(f.cascade(res.x).inner, NPID)


def test_each_rows_cost_is_the_step_cost_of_its_own_cascade():
    """The batched cost of a row is ``step_cost`` of ``simulate_cascade`` on that row alone,
    IAE and ITAE alike; ``response`` is that run and is not counted."""
    t = T[:1600]
    rows = np.array([GAINS, [20.0, 0.094, 0.89, 39.8, 0.0]])     # both settle by 1.4 s
    template = default_template("PID", Ts=TS)
    alone = [simulate_cascade(SERVO, template.with_params(row), t, 7.0) for row in rows]
    for cost in ("iae", "itae"):
        f = cascade_objective(SERVO, t, 7.0, cost=cost, template=template)
        ev = f.evaluate(rows)
        assert ev.status.tolist() == ["ok", "ok"]
        for i, run in enumerate(alone):
            assert ev.base[i] == pytest.approx(float(step_cost(t, run.y, 7.0, cost)), rel=1e-9)
        np.testing.assert_array_equal(ev.cost, ev.base)           # the "ok" tier adds nothing
        assert np.isnan(ev.effort).all() and np.isnan(ev.saturation).all()
    np.testing.assert_allclose(f.response(rows[1]).y, alone[1].y, rtol=1e-12, atol=1e-12)
    assert (f.evaluations, f.calls) == (2, 1)                     # the response not counted


def test_the_searched_parameters_follow_the_kind_and_the_template():
    npid = cascade_objective(SERVO, T[:100], kind="NPID")
    assert npid.kind == "NPID" and npid.names == COLUMNS["NPID"] and npid.dim == 10
    np.testing.assert_array_equal(npid.bounds, [DEFAULT_BOUNDS[c] for c in COLUMNS["NPID"]])
    template = default_template("NPID", Ts=TS)
    as_pid = cascade_objective(SERVO, T[:100], kind="PID", template=template)
    assert as_pid.names == COLUMNS["PID"] and as_pid.template.kind == "PID"
    assert cascade_objective(SERVO, T[:100], template=template).kind == "NPID"
    assert repr(as_pid) == "CascadeObjective('eq20', kind='PID', 0 evaluations)"


@pytest.mark.parametrize("kwargs, error, says", [
    ({"template": PID(1.0, Ts=TS)}, TypeError, "template must be a labkit Cascade, got PID"),
    ({"bounds": [(0.0, 1.0)] * 4}, ValueError,
     r"bounds must have shape \(5, 2\): \(low, high\) for each of outer_kp, outer_kd, "
     r"inner_kp, inner_ki, inner_kd; got \(4, 2\)"),
    ({"bounds": [(0.0, 1.0)] * 4 + [(1.0, 1.0)]}, ValueError, "finite with low < high"),
    ({"cost": "mse"}, ValueError, "cost"),
    ({"beta": np.nan}, ValueError, "cascade_objective: beta must be finite"),
    ({"r": 0.0}, ValueError, r"the eq20 cost needs a nonzero reference step \(r\[-1\] = 0\)"),
])
def test_a_bad_setting_is_refused_naming_it(kwargs, error, says):
    with pytest.raises(error, match=says):
        cascade_objective(SERVO, T[:100], **kwargs)
