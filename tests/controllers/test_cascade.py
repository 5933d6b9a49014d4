"""Tests of labkit.controllers._cascade: the lead-screw table's cascade controller (its
structure, its parameter rows and their columns, the sampled laws it hands the simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import COLUMNS, DEFAULT_BOUNDS, NPID, PID, Cascade, default_template
from labkit.sim import simulate_cascade, simulate_cascade_batch
from tests.sim.test_cascade import GAINS, SERVO, TS, T, _template


def test_outer_with_integral_raises():
    with pytest.raises(ValueError, match="no integral part"):
        Cascade(PID(1.0, 0.5, 0.0, Ts=TS), PID(1.0, 1.0, Ts=TS))
    with pytest.raises(ValueError, match="no integral part"):
        Cascade(NPID(1.0, 0.5, w1=0.2, Ts=TS), PID(1.0, 1.0, Ts=TS))
    with pytest.raises(ValueError, match="ki = 1e-09"):
        Cascade(PID(1.0, 1e-9, Ts=TS), PID(1.0, Ts=TS))


def test_sample_times_must_be_given_and_equal():
    with pytest.raises(ValueError, match="share one sample time"):
        Cascade(PID(1.0, Ts=1e-3), PID(1.0, 1.0, Ts=2e-3))
    with pytest.raises(ValueError, match="needs a sample time"):
        Cascade(PID(1.0), PID(1.0, 1.0, Ts=1e-3))
    with pytest.raises(TypeError, match="PID or NPID"):
        Cascade("PD", PID(1.0, Ts=1e-3))
    with pytest.raises(ValueError, match="whole number of time steps"):
        simulate_cascade(SERVO, _template().with_params(GAINS), np.arange(0, 1, 0.7e-3))


def test_params_round_trip_and_shape_errors():
    c = _template("NPID").with_params(np.arange(1.0, 11.0) / 10)
    np.testing.assert_array_equal(c.params(), np.arange(1.0, 11.0) / 10)
    assert c.outer.ki == 0 and c.inner.w2 == pytest.approx(0.9)
    assert c.as_kind("PID").params().tolist() == [0.1, 0.2, 0.5, 0.6, 0.7]
    with pytest.raises(ValueError, match=r"shape \(n, 5\)"):
        simulate_cascade_batch(SERVO, _template(), np.zeros((2, 10)), T[:10])
    with pytest.raises(ValueError, match="non-finite outer_kd"):
        simulate_cascade_batch(SERVO, _template(), [[1.0, np.nan, 1, 1, 0]], T[:10])


def test_the_default_template_is_the_documented_one():
    c = default_template("npid", Ts=2e-3, speed_limit=4.0, u_limit=3.0, e_max_inner=0.5)
    assert c.kind == "NPID" and c.Ts == 2e-3 and c.columns == COLUMNS["NPID"]
    assert (c.outer.N, c.outer.u_min, c.outer.u_max, c.outer.e_max) == (50.0, -4.0, 4.0, 1.0)
    assert (c.inner.N, c.inner.u_min, c.inner.u_max, c.inner.e_max) == (200.0, -3.0, 3.0, 0.5)
    assert c.inner.anti_windup == "clamp" and not np.any(c.params())
    assert set(DEFAULT_BOUNDS) == set(COLUMNS["NPID"]) >= set(COLUMNS["PID"])
    assert all(lo < hi for lo, hi in DEFAULT_BOUNDS.values())
    with pytest.raises(ValueError, match="kind must be 'PID' or 'NPID', got 'PIDD'"):
        default_template("PIDD")
    with pytest.raises(ValueError, match="default_template: speed_limit must be > 0, got 0.0"):
        default_template(speed_limit=0.0)


def test_a_row_of_the_wrong_length_names_the_columns():
    with pytest.raises(ValueError, match=r"a PID cascade row has 5 values \(outer_kp, outer_kd, "
                                         r"inner_kp, inner_ki, inner_kd\), got 4"):
        _template().with_params([1.0, 0.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="kind must be 'PID' or 'NPID'"):
        _template().as_kind("PD")
    same = _template()
    assert same.as_kind("pid") is same                       # already of that kind: itself


def test_the_gain_rows_of_an_npid_cascade_hold_its_rates():
    c = _template("NPID").with_params(np.arange(1.0, 11.0))
    assert c.gain_rows() == {"outer (position)": {"kp": 1.0, "kd": 2.0, "w1": 3.0, "w3": 4.0},
                             "inner (speed)": {"kp": 5.0, "ki": 6.0, "kd": 7.0, "w1": 8.0,
                                               "w2": 9.0, "w3": 10.0}}
    assert str(c).startswith("Cascade(outer=") and "inner=" in str(c)


@pytest.mark.parametrize("kind", ["PID", "NPID"])
def test_the_batched_laws_are_each_rows_own_laws(kind):
    rows = np.random.default_rng(8).uniform(0.0, 2.0, size=(3, len(COLUMNS[kind])))
    outer, inner = _template(kind).laws(rows)
    singles = [(c.outer.law(), c.inner.law())
               for c in (_template(kind).with_params(row) for row in rows)]
    for e in [0.5, 1.5, -0.2, 3.0, 0.0]:                # past the limits and back
        np.testing.assert_allclose(outer.update(np.full(3, e)),
                                   [float(o.update(e)) for o, _ in singles], rtol=1e-12)
        np.testing.assert_allclose(inner.update(np.full(3, -e)),
                                   [float(i.update(-e)) for _, i in singles], rtol=1e-12)
