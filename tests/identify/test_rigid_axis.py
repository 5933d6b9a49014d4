"""The grey-box rigid-axis model (labkit.identify.fit_rigid_axis) on a known axis."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.data import Dataset
from labkit.identify import fit_rigid_axis
from labkit.identify._rigid_axis import _free_run

TRUE = np.array([2.0, 15.0, 3.0, 0.5])  # M (kg), Fv (N·s/m), Fc (N), offset (N)


def _closed_loop_record(seed=0, n=8000, ts=1e-3, noise=0.0):
    """A PD loop moves the axis between random targets; the record is (u, q)."""
    rng = np.random.default_rng(seed)
    targets = np.repeat(rng.uniform(-0.1, 0.1, -(-n // 400)), 400)[:n]
    gtau, kp, kv = 10.0, 30.0, 1.0
    q, u = np.empty(n), np.empty(n)
    x = v = 0.0
    for k in range(n):
        q[k] = x
        u[k] = np.clip(kp * (targets[k] - x) - kv * v, -5, 5)
        force = gtau * u[k]
        friction = TRUE[1] * v + np.sign(v) * TRUE[2] + TRUE[3]
        v += ts * (force - friction) / TRUE[0]
        x += ts * v
    return Dataset(t=np.arange(n) * ts, u=u, y=q + noise * rng.standard_normal(n)), gtau


def test_a_known_axis_is_recovered():
    data, gtau = _closed_loop_record()
    model = fit_rigid_axis(data, gtau=gtau)
    np.testing.assert_allclose(model.params, TRUE, rtol=0.05, atol=0.05)
    assert model.fit_percent > 99
    fresh, _ = _closed_loop_record(seed=1)
    assert model.compare(fresh)["fit_percent"] > 95  # an integrator: small errors drift


def test_the_free_run_is_the_model_and_starts_at_the_first_position():
    data, gtau = _closed_loop_record(n=2000)
    model = fit_rigid_axis(data, gtau=gtau)
    y = model.simulate(data)
    assert y[0] == data.y[0]
    np.testing.assert_array_equal(y, _free_run(model.params, gtau * data.u, data.y[0], 1e-3))
    np.testing.assert_array_equal(model.predict(data, 5), y)


@pytest.mark.parametrize("kwargs, message", [
    ({"gtau": 0.0}, "gtau"), ({"gtau": 1.0, "cutoff": 600.0}, "below the Nyquist"),
    ({"gtau": 1.0, "cutoff": -1.0}, "cutoff"),
])
def test_bad_settings_are_named(kwargs, message):
    data, _ = _closed_loop_record(n=1000)
    with pytest.raises(ValueError, match=message):
        fit_rigid_axis(data, **kwargs)


def test_a_record_that_does_not_move_says_so():
    n = 1000
    still = Dataset(t=np.arange(n) * 1e-3, u=np.sin(np.arange(n) / 50.0), y=np.zeros(n))
    with pytest.raises(ValueError, match="mass"):
        fit_rigid_axis(still, gtau=1.0)
