"""Tests of labkit.identify._step: FOPDT and second-order fits to one recorded step, and the
StepModel they return, against closed forms and python-control."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

from labkit.identify import StepModel, fit_fopdt, fit_second_order
from labkit.identify._tfest import zoh_filter
from labkit.sim import open_loop
from tests.identify.test_arx import _data


def _fopdt_step(K=2.5, tau=0.4, L=0.137, u0=1.0, du=2.0, y0=0.3, t_step=0.5, n=300):
    t = np.arange(n) * 0.01
    u = np.where(t >= t_step - 1e-12, u0 + du, u0)
    x = t - t_step - L
    y = y0 + K * du * np.where(x > 0, 1 - np.exp(-np.maximum(x, 0) / tau), 0.0)
    return t, u, y


def test_fit_fopdt_noise_free_within_2_percent():
    t, u, y = _fopdt_step()
    model = fit_fopdt(_data(t, u, y))
    assert isinstance(model, StepModel) and model.kind == "fopdt"
    assert model.K == pytest.approx(2.5, rel=0.02)
    assert model.tau == pytest.approx(0.4, rel=0.02)
    assert model.L == pytest.approx(0.137, rel=0.02)
    assert (model.u0, model.du, model.t_step) == (1.0, 2.0, 0.5)
    # simulate() (exact ZOH with the delay) reproduces the record.
    np.testing.assert_allclose(model.simulate(_data(t, u, y)), y, atol=1e-6)
    g = model.tf()
    assert ct.dcgain(g) == pytest.approx(model.K)
    assert len(g.poles()) == 1 + 5                      # the dead time as a 5th-order Padé
    assert ct.dcgain(model.tf(pade_order=0)) == pytest.approx(model.K)


def test_fit_fopdt_noisy_and_from_t_y_pair():
    t, u, y = _fopdt_step()
    rng = np.random.default_rng(8)
    noisy = fit_fopdt(_data(t, u, y + 0.05 * rng.standard_normal(t.size)))
    assert noisy.K == pytest.approx(2.5, rel=0.03)
    assert noisy.tau == pytest.approx(0.4, rel=0.05)
    assert noisy.L == pytest.approx(0.137, rel=0.1)
    # (t, y) from the step instant, with the step size given.
    k = int(np.argmax(t >= 0.5))
    pair = fit_fopdt((t[k:] - 0.5, y[k:]), u_step=2.0)
    assert (pair.K, pair.tau, pair.L) == pytest.approx((2.5, 0.4, 0.137), rel=0.02)


@pytest.mark.parametrize("wn, zeta", [(8.0, 0.3), (8.0, 1.6)])
def test_fit_second_order_recovers_wn_zeta(wn, zeta):
    t = np.arange(400) * 0.01
    u = np.where(t >= 0.2, 2.0, 0.0)
    g = ct.tf([1.5 * wn ** 2], [1.0, 2 * zeta * wn, wn ** 2])
    y = open_loop(g, t, u).y
    model = fit_second_order(_data(t, u, y))
    assert model.kind == "second_order"
    assert model.K == pytest.approx(1.5, rel=0.02)
    assert model.wn == pytest.approx(wn, rel=0.02)
    assert model.zeta == pytest.approx(zeta, rel=0.02)
    assert model.L == 0.0
    np.testing.assert_allclose(model.simulate(_data(t, u, y)), y, atol=1e-6)


def test_fit_second_order_with_delay():
    t = np.arange(400) * 0.01
    u = np.where(t >= 0.2, 1.0, 0.0)
    b, a = zoh_filter([2.0 * 144], [1.0, 2 * 0.4 * 12, 144.0], 0.01, delay=0.155)
    y = lfilter(b, a, u)
    model = fit_second_order(_data(t, u, y), delay=True)
    assert (model.K, model.wn, model.zeta, model.L) == pytest.approx((2.0, 12.0, 0.4, 0.155),
                                                                     rel=0.02)


def test_step_fit_bad_inputs():
    t, u, y = _fopdt_step()
    with pytest.raises(ValueError, match="no step"):
        fit_fopdt(_data(t, np.ones_like(t), y))
    twice = np.where((t >= 0.5) & (t < 2.0), 3.0, 1.0)
    with pytest.raises(ValueError, match="more than once"):
        fit_second_order(_data(t, twice, y))
    with pytest.raises(ValueError, match="does not respond"):
        fit_fopdt(_data(t, u, np.full_like(t, 0.3)))
    with pytest.raises(ValueError, match="u_step must be nonzero"):
        fit_fopdt((t, y), u_step=0.0)
    with pytest.raises(ValueError, match="two 1-D arrays"):
        fit_fopdt((t, y[:-1]))
    bad_y = y.copy()
    bad_y[10] = np.nan
    with pytest.raises(ValueError, match=r"y has 1 missing sample \(NaN, row 10:"):
        fit_fopdt((t, bad_y))


def _model(kind, **params):
    return StepModel(kind, params, u0=1.0, y0=0.5, du=2.0, t_step=0.2, Ts=0.01, residuals=None,
                     y_est=None, units={"u": "V", "y": "rad/s"})


@pytest.mark.parametrize("kind, params, g", [
    ("fopdt", dict(K=1.5, tau=0.4, L=0.0), ct.tf([1.5], [0.4, 1.0])),
    ("second_order", dict(K=1.5, wn=8.0, zeta=0.3), ct.tf([96.0], [1.0, 4.8, 64.0])),
    ("second_order", dict(K=1.5, wn=8.0, zeta=1.0), ct.tf([96.0], [1.0, 16.0, 64.0])),
    ("second_order", dict(K=1.5, wn=8.0, zeta=1.6), ct.tf([96.0], [1.0, 25.6, 64.0])),
])
def test_the_analytic_step_response_is_python_controls(kind, params, g):
    model = _model(kind, **params)
    t = np.linspace(0.0, 2.0, 401)
    after = t >= 0.2
    ref = np.full_like(t, 0.5)
    ref[after] += 2.0 * ct.step_response(g, T=t[after] - 0.2).outputs
    np.testing.assert_allclose(model.step_response(t), ref, atol=1e-9)
    np.testing.assert_allclose(ct.dcgain(model.tf()), 1.5)


def test_the_second_order_response_is_continuous_across_critical_damping():
    t = np.linspace(0.0, 1.0, 201)
    critical = _model("second_order", K=1.0, wn=8.0, zeta=1.0).step_response(t + 0.2) - 0.5
    np.testing.assert_allclose(critical, 2.0 * (1 - np.exp(-8 * t) * (1 + 8 * t)), atol=1e-12)
    for zeta in (1 - 1e-9, 1 + 1e-9):
        near = _model("second_order", K=1.0, wn=8.0, zeta=zeta).step_response(t + 0.2) - 0.5
        np.testing.assert_allclose(near, critical, atol=1e-7)


def test_a_step_down_from_an_operating_point_gives_a_positive_gain():
    t, u, y = _fopdt_step(du=-1.5, y0=4.0)
    model = fit_fopdt(_data(t, u, y))
    assert model.du == -1.5 and model.u0 == 1.0
    assert (model.K, model.tau, model.L) == pytest.approx((2.5, 0.4, 0.137), rel=0.02)
    assert model.y0 == pytest.approx(4.0, abs=1e-6)
    np.testing.assert_array_equal(model.predict(_data(t, u, y), 3), model.simulate(_data(t, u, y)))
    with pytest.raises(ValueError, match="steps must be >= 1"):
        model.predict(_data(t, u, y), 0)
    assert str(model).startswith("FOPDT step model: K = 2.5 rad/s/V, tau = 0.4 s, L = 0.137 s")
    assert repr(model).startswith("StepModel('fopdt', K=2.5")


def test_a_step_too_close_to_the_end_and_a_u_step_of_zero_are_refused():
    t, u, y = _fopdt_step(t_step=2.965)                   # 3 samples after the step
    with pytest.raises(ValueError, match=r"leaves only 3 samples after it"):
        fit_fopdt(_data(t, u, y))
    t, u, y = _fopdt_step()
    with pytest.raises(ValueError, match="u_step must be nonzero"):
        fit_second_order(_data(t, u, y), u_step=0.0)
    with pytest.raises(ValueError, match="a Dataset or a \\(t, y\\) pair, got a sequence of 3"):
        fit_fopdt((t, u, y))
