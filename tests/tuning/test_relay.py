"""labkit.tuning's relay experiments: the simulated relay test and the analysis of a record."""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np
import pytest

from labkit.models import DCMotor
from labkit.tuning import relay_from_data, relay_test, ultimate_gain

CUBIC = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0])       # 1/(s+1)^3: Ku = 8, ωu = √3
MOTOR = DCMotor.preset("datadriven_pmdc")         # 1000/(s² + 11 s + 1010)


def test_relay_from_data_matches_relay_test_and_explains_what_it_cannot_use():
    plant = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0])  # 1/(s+1)^3
    sim = relay_test(plant, amplitude=1.0, hysteresis=0.05)
    got = relay_from_data((sim.t, sim.y, sim.u), hysteresis=0.05)
    assert got.Tu == pytest.approx(sim.Tu, rel=1e-12)
    assert got.amplitude == pytest.approx(sim.amplitude, rel=1e-12)
    a, eps = sim.amplitude, 0.05
    assert got.Ku == pytest.approx(4 / (np.pi * np.sqrt(a * a - eps * eps)), rel=1e-12)
    assert got.Ku == pytest.approx(sim.Ku, rel=1e-12)  # one estimate for model and record
    assert got.Ku > 4 / (np.pi * a)  # the hysteresis correction raises Ku a little
    assert got.relay_amplitude == pytest.approx(1.0) and got.bias == pytest.approx(0.0)
    # Under two full periods: a clear error.
    k = np.flatnonzero(np.diff((sim.u > 0).astype(int)) == 1)[1] + 2
    with pytest.raises(ValueError, match=r"1 full period\(s\).*fewer than the 2"):
        relay_from_data((sim.t[:k], sim.y[:k], sim.u[:k]), hysteresis=0.05)
    with pytest.raises(ValueError, match="hysteresis"):
        relay_from_data((sim.t, sim.y, sim.u))
    with pytest.raises(ValueError, match="Dataset or a tuple"):
        relay_from_data(sim)
    # A relay chattering every other sample is the sampling's cycle, not the loop's.
    t = np.arange(40) * 1e-3
    u = np.where(np.arange(40) % 2 == 0, 1.0, -1.0)
    chatter = relay_from_data((t, 0.1 * u[::-1], u), hysteresis=0.0)
    assert not chatter.oscillating and "samples long" in chatter.message


@pytest.mark.parametrize("plant, delay", [(MOTOR, 0.01), (CUBIC, 0.0)])
def test_relay_test_is_within_5_percent_of_the_model(plant, delay):
    model = ultimate_gain(plant, delay=delay)
    res = relay_test(plant, amplitude=2.0, delay=delay)
    assert res.oscillating and res.converged
    assert res.Ku == pytest.approx(model.Ku, rel=0.05)
    assert res.Ku < model.Ku                                 # the describing function's bias
    assert res.Tu == pytest.approx(model.Tu, rel=0.03)
    assert res.Ku == pytest.approx(4 * 2.0 / (math.pi * res.amplitude))
    assert res.ziegler_nichols("PID").kp == pytest.approx(0.6 * res.Ku)


def test_relay_test_without_an_ultimate_gain_says_so():
    res = relay_test(MOTOR)
    assert not res.oscillating
    assert math.isnan(res.Ku) and math.isnan(res.Tu)
    assert "no sustained oscillation" in res.message
    with pytest.raises(ValueError, match="no sustained oscillation"):
        res.ziegler_nichols()


def test_relay_test_with_a_sampled_relay_oscillates():
    res = relay_test(MOTOR, Ts=0.002, delay=0.01)
    assert res.oscillating
    assert res.dt <= 0.002
    assert np.all(np.diff(np.flatnonzero(np.diff(res.u) != 0)) % round(0.002 / res.dt) == 0)


def test_relay_test_that_never_switches():
    res = relay_test(ct.tf([-1.0], [1.0, 3.0, 3.0, 1.0]))    # negative gain: runs away
    assert not res.oscillating
    assert "switched up only 0" in res.message


def test_relay_hysteresis_and_a_nonlinear_motor_run():
    plain = relay_test(MOTOR, delay=0.01)
    hyst = relay_test(MOTOR, delay=0.01, hysteresis=0.05)
    assert hyst.oscillating and hyst.Tu > plain.Tu         # later switching: slower cycle
    rig = relay_test(DCMotor.preset("lab_pmdc_12v"), amplitude=3.0, bias=6.0, setpoint=150.0,
                     delay=0.002)
    assert rig.t.size == rig.y.size == rig.u.size
    assert set(np.unique(rig.u)) <= {3.0, 9.0}


def test_a_relay_record_of_a_short_noisy_cycle_says_so_not_record_longer():
    """On the rig's 14-tick cycle the periods differ by a tick and the amplitude by ADC steps
    long after the transient: the message says that, and does not ask for a longer record."""
    from labkit.sources import RecordedSource
    from labkit.tuning import relay_from_data

    data = RecordedSource().relay()
    message = relay_from_data(data).message
    assert "record longer" not in message
    if "differ" in message:
        assert "noise, on a cycle only 14 samples long" in message
    short = relay_from_data(data.window(0.0, 0.15), periods=2)
    assert short.oscillating


# ------------------------------------------------------------------ what is refused
def test_a_record_with_lost_samples_is_refused_not_misread():
    """Frames lost on the rig link leave NaN rows. Read as they were, a NaN in a high stretch
    of u looked like a switch of the relay: Tu came out halved (6.5 ms for the record's
    13.75 ms cycle) and the message blamed the bias. Refused, saying how to fill them; filled,
    the estimate is the clean record's."""
    from labkit.sources import RecordedSource

    data = RecordedSource().relay()
    clean = relay_from_data(data)
    high = np.flatnonzero(data.u > 6.0)
    lost = high[-40:-1:6]                      # seven samples of the last periods' highs
    u, y = data.u.copy(), data.y.copy()
    u[lost] = y[lost] = np.nan
    lossy = dataclasses.replace(data, u=u, y=y)
    with pytest.raises(ValueError, match=rf"relay_from_data: y has 7 missing sample\(s\) \(NaN, "
                                         rf"the first at t = {data.t[lost[0]]:.6g} s.*"
                                         r"data\.fill_missing\(\)"):
        relay_from_data(lossy)
    with pytest.raises(ValueError, match=r"u has 7 missing"):
        relay_from_data((data.t, data.y, u), hysteresis=3.0)
    filled = relay_from_data(lossy.fill_missing())
    assert filled.oscillating
    assert filled.Tu == pytest.approx(clean.Tu, abs=data.sample_time)
    assert filled.Ku == pytest.approx(clean.Ku, rel=0.05)


@pytest.mark.parametrize("kwargs, says", [
    ({"amplitude": 0.0}, "amplitude must be > 0"),
    ({"amplitude": math.nan}, "amplitude must be finite"),
    ({"hysteresis": -0.1}, "hysteresis must be >= 0"),
    ({"bias": math.inf}, "bias must be finite"),
    ({"setpoint": math.nan}, "setpoint must be finite"),
    ({"periods": 1}, "periods must be"),
    ({"periods": 2.5}, "periods must be a whole number"),
    ({"Ts": 0.0}, "Ts must be > 0"),
    ({"delay": -0.01}, "delay must be >= 0"),
])
def test_a_relay_setting_out_of_range_is_refused_naming_it(kwargs, says):
    with pytest.raises(ValueError, match=f"relay_test: {says}"):
        relay_test(CUBIC, **kwargs)


def test_a_record_whose_swing_is_within_the_hysteresis_is_no_limit_cycle():
    sim = relay_test(CUBIC, amplitude=1.0, hysteresis=0.05)
    with pytest.raises(ValueError, match=r"relay_from_data: the output amplitude a = .* does not "
                                         r"exceed the hysteresis ε = 5"):
        relay_from_data((sim.t, sim.y, sim.u), hysteresis=5.0)
    with pytest.raises(ValueError, match=r"relay_from_data: y has shape \(3,\), t has"):
        relay_from_data((sim.t, sim.y[:3], sim.u), hysteresis=0.05)
