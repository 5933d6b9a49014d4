"""Tests of labkit.metrics: step metrics by hand, against control.step_info, and the paper."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.controllers import PID
from labkit.errors import MetricsError
from labkit.metrics import integral_errors, step_metrics, step_metrics_batch
from labkit.models import DCMotor
from labkit.sim import closed_loop

s = ct.tf("s")
SE = DCMotor.preset("separately_excited")

# Table IV of 'GA-tuned PID speed control of a separately excited DC motor': PI control of
# the "separately_excited" preset, unit step, continuous controller.
PAPER_TABLE_IV = [
    # (kp, ki), rise time (s), settling time (s), overshoot (%), peak
    dict(kp=100.0, ki=100.0, rise_time=0.00542, settling_time=0.121, overshoot=59.2, peak=1.59),
    dict(kp=2.182, ki=35.81, rise_time=0.0663, settling_time=0.257, overshoot=10.5, peak=1.11),
]


def _first_order(tau: float, t: np.ndarray) -> np.ndarray:
    return 1.0 - np.exp(-t / tau)


def _second_order(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    wd = wn * math.sqrt(1 - zeta**2)
    return 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                           + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


# --------------------------------------------------------------------- hand cases
@pytest.mark.parametrize("tau", [0.01, 0.5, 2.0])
def test_first_order_rise_settling_overshoot(tau):
    t = np.linspace(0.0, 15 * tau, 15001)
    m = step_metrics(t, _first_order(tau, t))
    assert m.rise_time == pytest.approx(tau * math.log(9), rel=1e-3)
    assert m.settling_time == pytest.approx(tau * math.log(50), rel=1e-3)
    assert m.settling_time == pytest.approx(3.912 * tau, rel=1e-3)
    assert m.overshoot == 0.0
    assert m.undershoot == 0.0
    assert m.y_final == pytest.approx(1.0, abs=1e-6)
    assert math.isnan(m.steady_state_error)  # no reference given


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7, 0.9])
@pytest.mark.parametrize("wn", [1.0, 40.0])
def test_second_order_overshoot_and_peak_time(zeta, wn):
    t_end = 14.0 / (zeta * wn)  # e^-14: settled far below the tolerances
    t = np.linspace(0.0, t_end, 40001)
    dt = t[1] - t[0]
    m = step_metrics(t, _second_order(zeta, wn, t))
    os_expected = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    tp_expected = math.pi / (wn * math.sqrt(1 - zeta**2))
    assert m.overshoot == pytest.approx(os_expected, abs=0.05)
    assert abs(m.peak_time - tp_expected) <= dt
    assert m.peak == pytest.approx(1.0 + os_expected / 100.0, abs=5e-4)


def test_second_order_from_python_control_step_response():
    zeta, wn = 0.4, 3.0
    t = np.linspace(0.0, 15.0, 30001)
    y = ct.step_response(wn**2 / (s**2 + 2 * zeta * wn * s + wn**2), t).outputs
    m = step_metrics(t, y)
    assert m.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)),
                                        abs=0.05)


@pytest.mark.parametrize("tau", [0.2, 1.0, 3.0])
def test_integral_errors_first_order(tau):
    # Unit step into 1/(τs+1): e = exp(−t/τ); IAE = τ, ISE = τ/2, ITAE = τ².
    t = np.linspace(0.0, 40 * tau, 40001)
    y = _first_order(tau, t)
    m = step_metrics(t, y, r=1.0)
    assert m.iae == pytest.approx(tau, rel=1e-4)
    assert m.ise == pytest.approx(tau / 2, rel=1e-4)
    assert m.itae == pytest.approx(tau**2, rel=1e-4)
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-12)
    costs = integral_errors(t, 1.0 - y)
    assert float(costs["iae"]) == m.iae and float(costs["itae"]) == m.itae


def test_integral_errors_batched_and_time_offset():
    t = np.linspace(5.0, 15.0, 10001)  # ITAE weights by t − t[0]
    tau = np.array([0.5, 1.0, 2.0])
    e = np.exp(-(t - t[0])[None, :] / tau[:, None])
    costs = integral_errors(t, e)
    assert costs["iae"].shape == (3,)
    np.testing.assert_allclose(costs["iae"], tau * (1 - np.exp(-10 / tau)), rtol=1e-4)
    np.testing.assert_allclose(costs["ise"], tau / 2 * (1 - np.exp(-20 / tau)), rtol=1e-4)
    itae = tau**2 * (1 - np.exp(-10 / tau) * (1 + 10 / tau))
    np.testing.assert_allclose(costs["itae"], itae, rtol=1e-4)


def test_error_without_reference_is_against_final_value():
    t = np.linspace(0.0, 30.0, 30001)
    y = 2.0 * _first_order(1.0, t)  # final value 2: e = y_final − y
    m = step_metrics(t, y)
    assert m.iae == pytest.approx(2.0, rel=1e-4)
    m_r = step_metrics(t, y, r=2.5)  # with r: e = r − y, and an offset of 0.5
    assert m_r.steady_state_error == pytest.approx(0.5, rel=1e-6)
    assert m_r.iae == pytest.approx(2.0 + 0.5 * 30.0, rel=1e-3)


# ------------------------------------------------- steps down and from non-zero
def test_step_down_from_nonzero_first_order():
    tau = 0.7
    t = np.linspace(0.0, 15 * tau, 15001)
    y = 5.0 - 3.0 * _first_order(tau, t)  # 5 → 2
    m = step_metrics(t, y)
    assert m.rise_time == pytest.approx(tau * math.log(9), rel=1e-3)
    assert m.settling_time == pytest.approx(tau * math.log(50), rel=1e-3)
    assert m.overshoot == 0.0 and m.undershoot == 0.0
    assert m.y_final == pytest.approx(2.0, abs=1e-5)


@pytest.mark.parametrize("y0, y1", [(0.0, 1.0), (3.0, 1.0), (-2.0, -6.0), (10.0, 12.5)])
def test_any_step_matches_the_normalised_step(y0, y1):
    zeta, wn = 0.3, 2.0
    t = np.linspace(0.0, 30.0, 20001)
    unit = _second_order(zeta, wn, t)
    ref = step_metrics(t, unit)
    m = step_metrics(t, y0 + (y1 - y0) * unit)
    assert m.rise_time == pytest.approx(ref.rise_time, rel=1e-9)
    assert m.settling_time == pytest.approx(ref.settling_time, rel=1e-9)
    assert m.overshoot == pytest.approx(ref.overshoot, rel=1e-9)
    assert m.peak_time == ref.peak_time
    assert m.peak == pytest.approx(y0 + (y1 - y0) * ref.peak, rel=1e-12)
    # The peak is beyond the final value in the step's direction.
    assert (m.peak - y1) * (y1 - y0) > 0


def test_known_final_and_initial_values():
    tau = 1.0
    t = np.linspace(0.0, 2.0, 2001)  # truncated: y[-1] is only 0.86
    y = 1.0 + _first_order(tau, t)
    m = step_metrics(t, y, y_final=2.0, y0=1.0)
    assert m.rise_time == math.inf  # 90 % (1.9) never reached within 2 s
    assert m.settling_time == math.inf
    t = np.linspace(0.0, 10.0, 10001)
    m = step_metrics(t, 1.0 + _first_order(tau, t), y_final=2.0, y0=1.0)
    assert m.rise_time == pytest.approx(math.log(9), rel=1e-3)


def test_instant_step_has_zero_rise_and_settling():
    t = np.linspace(0.0, 1.0, 11)
    m = step_metrics(t, np.ones(11), y0=0.0)
    assert m.rise_time == 0.0 and m.settling_time == 0.0 and m.overshoot == 0.0


def test_times_measured_from_first_sample():
    tau = 0.5
    t = np.linspace(0.0, 10.0, 10001)
    a = step_metrics(t, _first_order(tau, t))
    b = step_metrics(t + 100.0, _first_order(tau, t))
    assert b.rise_time == pytest.approx(a.rise_time, rel=1e-9)
    assert b.settling_time == pytest.approx(a.settling_time, rel=1e-9)
    assert b.peak_time == pytest.approx(a.peak_time, rel=1e-9)
    assert b.itae == pytest.approx(a.itae, rel=1e-9)


def test_nonminimum_phase_undershoot():
    t = np.linspace(0.0, 20.0, 20001)
    y = ct.step_response((1 - 2 * s) / (s + 1) ** 2, t).outputs
    m = step_metrics(t, y)
    assert m.undershoot > 10.0
    assert m.undershoot == pytest.approx(-100 * y.min() / y[-1], rel=1e-12)


def test_settling_band_and_rise_limits_options():
    tau = 1.0
    t = np.linspace(0.0, 15.0, 15001)
    y = _first_order(tau, t)
    m = step_metrics(t, y, settling_band=0.05, rise_limits=(0.05, 0.95))
    assert m.settling_time == pytest.approx(math.log(20), rel=1e-3)
    assert m.rise_time == pytest.approx(math.log(0.95 / 0.05), rel=1e-3)
    with pytest.raises(ValueError, match="rise_limits"):
        step_metrics(t, y, rise_limits=(0.9, 0.1))


# ------------------------------------------------------------------- bad inputs
def test_constant_response_raises_metrics_error():
    t = np.linspace(0.0, 1.0, 101)
    with pytest.raises(MetricsError, match="no step"):
        step_metrics(t, np.full(101, 3.0))
    with pytest.raises(MetricsError):
        step_metrics(t, np.sin(2 * np.pi * t))  # starts and ends at 0
    assert issubclass(MetricsError, ValueError)


@pytest.mark.parametrize("t, y, match", [
    (np.linspace(0, 1, 10), np.ones(11), r"\by must be a scalar or have one value"),
    (np.linspace(0, 1, 10), np.ones((10, 2)), r"\by must be"),
    (np.array([0.0, 0.2, 0.1]), np.array([0.0, 1.0, 1.0]), "strictly increasing"),
    (np.linspace(0, 1, 3), np.array([0.0, math.nan, 1.0]), r"y\[1\] is nan"),
])
def test_malformed_inputs_raise_value_error(t, y, match):
    with pytest.raises(ValueError, match=match):
        step_metrics(t, y)


def test_reference_length_mismatch_raises():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match=r"\br must be"):
        step_metrics(t, _first_order(0.1, t), r=np.ones(5))


def test_as_dict_and_str():
    t = np.linspace(0.0, 10.0, 1001)
    m = step_metrics(t, _first_order(1.0, t), r=1.0)
    d = m.as_dict()
    assert d["rise_time"] == m.rise_time and set(d) >= {"overshoot", "iae", "itae"}
    assert "rise" in str(m) and "overshoot" in str(m)


# ------------------------------------------------------- against control.step_info
def _systems():
    systems = {
        "first_order": 1 / (s + 1),
        "first_order_fast": 1 / (0.05 * s + 1),
        "first_order_gain3": 3 / (s + 2),
    }
    for zeta in (0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0, 1.5, 2.0):
        systems[f"second_order_zeta{zeta}"] = 4 / (s**2 + 4 * zeta * s + 4)
    systems["third_order"] = 1 / (s + 1) ** 3
    systems["third_order_oscillatory"] = 8 / ((s + 2) * (s**2 + 2 * s + 4))
    systems["lhp_zero"] = 1.25 * (s + 2) / ((s + 1) * (s + 2.5))
    systems["lhp_zero_overshoot"] = 4 * (0.5 * s + 1) / (s**2 + 1.2 * s + 4)
    systems["nonminimum_phase"] = (1 - 0.5 * s) / ((s + 1) * (0.5 * s + 1))
    return systems


def _table_iv_loops():
    return {f"table_iv_kp{row['kp']}": (row["kp"], row["ki"]) for row in PAPER_TABLE_IV}


STEP_INFO_CASES = sorted(_systems()) + sorted(_table_iv_loops())


def _response(name: str, n: int = 20001):
    systems = _systems()
    if name in systems:
        sys = systems[name]
        t_end = 12.0 / np.min(np.abs(sys.poles().real))
        t = np.linspace(0.0, t_end, n)
        return t, np.asarray(ct.step_response(sys, t).outputs)
    kp, ki = _table_iv_loops()[name]
    t = np.linspace(0.0, 3.0, n)
    res = closed_loop(SE, PID(kp, ki), t)
    assert res.stable
    return t, res.y


def test_step_info_case_list_is_broad():
    assert len(STEP_INFO_CASES) >= 15


@pytest.mark.parametrize("name", STEP_INFO_CASES)
def test_agrees_with_step_info(name):
    t, y = _response(name)
    dt = t[1] - t[0]
    info = ct.step_info(y, t)  # data: final value = last sample, as labkit's default
    m = step_metrics(t, y)
    assert abs(m.rise_time - info["RiseTime"]) <= dt * (1 + 1e-9)
    assert abs(m.settling_time - info["SettlingTime"]) <= dt * (1 + 1e-9)
    assert m.overshoot == pytest.approx(info["Overshoot"], abs=0.1)
    assert m.undershoot == pytest.approx(info["Undershoot"], abs=0.1)
    assert m.peak == pytest.approx(info["Peak"], rel=1e-12)
    assert m.peak_time == pytest.approx(info["PeakTime"], rel=1e-12, abs=1e-15)
    assert m.y_final == info["SteadyStateValue"]


# ------------------------------------------------------------- paper reproduction
@pytest.mark.parametrize("row", PAPER_TABLE_IV, ids=lambda row: f"kp={row['kp']}")
def test_reproduces_paper_table_iv(row):
    t = np.linspace(0.0, 3.0, 300001)  # 10 µs grid
    res = closed_loop(SE, PID(row["kp"], row["ki"]), t)
    m = res.metrics()
    assert m.rise_time == pytest.approx(row["rise_time"], rel=0.03)
    assert m.settling_time == pytest.approx(row["settling_time"], rel=0.03)
    assert m.overshoot == pytest.approx(row["overshoot"], abs=1.0)
    assert m.peak == pytest.approx(row["peak"], rel=0.01)


@pytest.mark.parametrize("name", ["y_final", "y0"])
@pytest.mark.parametrize("bad, said", [("1.0", "must be a number"), (True, "must be a number"),
                                       ([1.0, 2.0, 3.0], "shape (3,)"),
                                       ([[1.0], [1.0]], "shape (2, 1)"),
                                       (float("nan"), "must be finite"),
                                       ([1.0, float("inf")], "must be finite"),
                                       (object(), "must be a number")])
def test_batch_levels_that_are_not_numbers_per_row_are_refused_by_name(name, bad, said):
    t = np.linspace(0, 1, 101)
    Y = np.vstack([1 - np.exp(-5 * t), 1 - np.exp(-8 * t)])
    with pytest.raises(ValueError, match="step_metrics") as info:
        step_metrics_batch(t, Y, **{name: bad})
    assert name in str(info.value) and said in str(info.value)


def test_batch_levels_per_row_are_each_rows_own():
    t = np.linspace(0, 2, 2001)
    Y = np.vstack([2 * (1 - np.exp(-5 * t)), 3 * (1 - np.exp(-5 * t))])
    rows = step_metrics_batch(t, Y, y_final=[2.0, 3.0], y0=0.0)
    one = step_metrics_batch(t, Y)
    np.testing.assert_allclose(rows["rise_time"], one["rise_time"], rtol=1e-3)  # final ≈ level
    shifted = step_metrics_batch(t, Y, y_final=[2.0, 1.5], y0=0.0)
    assert shifted["overshoot"][1] == pytest.approx(100.0, rel=1e-3)   # 3 against 1.5: +100 %
