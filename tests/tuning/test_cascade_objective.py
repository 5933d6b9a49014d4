"""labkit.tuning.cascade_objective: the batched cost of the lead-screw cascade's parameters."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import COLUMNS, NPID, PID, Cascade
from labkit.models import LeadScrewServo
from labkit.tuning import UNSETTLED_COST, UNSTABLE_COST, cascade_objective, harmony_search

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
