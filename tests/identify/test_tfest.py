"""Tests of labkit.identify._tfest: continuous transfer functions fitted by output error
(TFModel, tfest), against the data-driven paper's eq. 8 and closed forms."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.signal import lfilter

from labkit.identify import TFModel, fit_percent, tfest
from labkit.identify._tfest import with_initial_state, zoh_filter
from tests.identify.test_arx import EQ8_POLES, _data, _eq8_data, step_levels


def test_tfest_recovers_eq8_from_noisy_data():
    data = _eq8_data(seed=11)
    model = tfest(data, poles=2, zeros=0)
    poles = model.poles()
    poles = poles[np.argsort(poles.imag)]
    err = np.abs(poles - EQ8_POLES[::-1]) / np.abs(EQ8_POLES)
    assert np.all(err < 0.05), f"pole errors {err}"
    assert model.dcgain() == pytest.approx(1000 / 1010, rel=0.05)
    g = model.tf()
    assert isinstance(g, ct.TransferFunction) and g.isctime()
    assert g.den[0][0][0] == pytest.approx(1.0)                     # monic
    assert model.n_params == 3
    # Noise is 2 % of the output's spread, so the best possible fit is about 98 %.
    assert 96.0 < model.fit_percent < 99.0
    # On fresh validation data (another input realisation) the model still fits.
    val = _eq8_data(seed=12)
    assert model.compare(val)["fit_percent"] > 96.0
    np.testing.assert_array_equal(model.predict(val, 5), model.simulate(val))


def test_tfest_with_zero_and_estimated_initial_state():
    data = _eq8_data(seed=13)
    model = tfest(data[300:], poles=2, zeros=1, initial="estimate")   # starts mid-motion
    poles = np.sort_complex(model.poles())
    np.testing.assert_allclose(poles, np.sort_complex(EQ8_POLES), rtol=0.05)
    assert model.fit_percent > 96.0
    with_x0 = model.simulate(data[300:], initial="estimate")
    at_rest = model.simulate(data[300:])
    assert fit_percent(data[300:].y, with_x0) > fit_percent(data[300:].y, at_rest)


def test_tfest_with_known_delay():
    rng = np.random.default_rng(21)
    t = np.arange(1000) * 0.01
    u = step_levels(21, t.size, 20)
    b, a = zoh_filter([1000.0], [1.0, 11.0, 1010.0], 0.01, delay=0.037)
    y = lfilter(b, a, u)
    data = _data(t, u, y + 0.02 * np.std(y) * rng.standard_normal(t.size))
    model = tfest(data, 2, delay=0.037)
    np.testing.assert_allclose(np.sort_complex(model.poles()), np.sort_complex(EQ8_POLES),
                               rtol=0.05)
    assert model.delay == 0.037
    # The delay is in tf() as a Padé approximation, or left out with pade_order=0.
    assert len(model.tf().poles()) == 2 + 5
    assert len(model.tf(pade_order=0).poles()) == 2


def test_tfest_bad_inputs():
    data = _eq8_data(seed=1)
    with pytest.raises(ValueError, match="poles must be >= 1"):
        tfest(data, 0)
    with pytest.raises(ValueError, match="zeros must be >= 0"):
        tfest(data, 2, -1)
    with pytest.raises(ValueError, match=r"zeros \(3\) must not exceed poles \(2\)"):
        tfest(data, 2, 3)
    with pytest.raises(ValueError, match="delay must be finite and >= 0"):
        tfest(data, 2, delay=-0.1)
    with pytest.raises(ValueError, match="initial must be one of"):
        tfest(data, 2, initial="guess")
    with pytest.raises(ValueError, match="too few for poles=4"):
        tfest(data[:15], 4, 2)
    with pytest.raises(ValueError, match="zero throughout"):
        tfest(_data(data.t, np.zeros(len(data)), data.y), 2)
    bad = _eq8_data(seed=1)
    bad.u[3] = np.inf
    with pytest.raises(ValueError, match=r"data\.u\[3\] is inf"):
        tfest(bad, 2)


def test_tf_model_dc_gain_cancels_a_common_s_and_keeps_an_integrator():
    assert TFModel([2.0, 0.0], [1.0, 3.0, 0.0]).dcgain() == pytest.approx(2 / 3)  # s·2/(s(s+3))
    assert TFModel([2.0], [1.0, 3.0, 0.0]).dcgain() == float("inf")
    assert TFModel([2.0], [1.0, 4.0]).dcgain() == pytest.approx(0.5)


def test_tf_model_is_normalised_monic_and_refuses_an_improper_or_empty_one():
    model = TFModel([4.0], [0.0, 2.0, 6.0])       # a leading zero is no pole
    np.testing.assert_array_equal(model.num, [2.0])
    np.testing.assert_array_equal(model.den, [1.0, 3.0])
    assert model.order == (1, 0) and model.n_params == 2 and model.zeros().size == 0
    assert model.poles().tolist() == [-3.0]
    assert str(model).splitlines() == ["Continuous transfer function (1 pole, 0 zeros)",
                                       "  G(s) = (2) / (s + 3)",
                                       "  poles: -3 rad/s;  DC gain 0.6667"]
    with pytest.raises(ValueError, match="improper"):
        TFModel([1.0, 0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="den is zero"):
        TFModel([1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="not estimated from data"):
        _ = model.fit_percent
    with pytest.raises(ValueError, match="pade_order must be >= 0"):
        TFModel([1.0], [1.0, 1.0], delay=0.1).tf(pade_order=-1)


def test_tf_model_simulate_is_python_controls_zoh_response():
    g = TFModel([1000.0], [1.0, 11.0, 1010.0])
    t = np.arange(300) * 0.01
    u = step_levels(4, t.size, 15)
    ref = ct.forced_response(ct.sample_system(g.tf(), 0.01, "zoh"), t, u).outputs
    np.testing.assert_allclose(g.simulate(_data(t, u, np.zeros_like(t))), ref, atol=1e-9)
    with pytest.raises(ValueError, match="initial must be one of"):
        g.simulate(_data(t, u, np.zeros_like(t)), initial="rest")


def test_the_estimated_initial_state_reproduces_a_record_that_starts_in_motion():
    b, a = zoh_filter([1000.0], [1.0, 11.0, 1010.0], 0.01)
    u = step_levels(9, 200, 10)
    zi = np.array([0.7, -0.4, 0.0])               # lfilter's state: any the record starts in
    moving = lfilter(b, a, u, zi=zi)[0]
    from_rest = lfilter(b, a, u)
    assert np.max(np.abs(moving - from_rest)) > 0.1
    np.testing.assert_allclose(with_initial_state(from_rest, a, moving), moving, atol=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(poles=True), "poles must be an integer, got True"),
    (dict(poles=2, delay="0.01"), "delay must be a number of seconds, got '0.01'"),
    (dict(poles=2, delay=float("nan")), r"delay must be finite and >= 0 \(s\), got nan"),
    (dict(poles=2, zeros=1.0), "zeros must be an integer, got 1.0"),
])
def test_tfest_names_the_argument_it_refuses(kwargs, match):
    with pytest.raises(ValueError, match=match):
        tfest(_eq8_data(seed=2), **kwargs)


def test_tfest_of_a_noise_free_record_fits_to_rounding():
    t = np.arange(600) * 0.01
    u = step_levels(17, t.size, 12)
    b, a = zoh_filter([30.0], [1.0, 6.0], 0.01)          # 30/(s + 6): K = 5, τ = 1/6 s
    model = tfest(_data(t, u, lfilter(b, a, u)), 1)
    np.testing.assert_allclose(model.den, [1.0, 6.0], rtol=1e-6)
    np.testing.assert_allclose(model.num, [30.0], rtol=1e-6)
    assert model.fit_percent > 99.999
