"""labkit.course.setups: the lab's own set-ups shared by notebooks 01a and 04–06 and the
report, checked against closed forms and the physics they claim (the searches run with tiny
budgets here; the report's full runs are tests/test_report.py's)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.controllers import PID
from labkit.course import setups
from labkit.data import load
from labkit.models import DCMotor
from labkit.rig.virtual import VirtualRig
from labkit.sim import closed_loop
from labkit.sources import RecordedSource
from labkit.tuning import (
    eq20_score,
    harmony_search,
    pid_objective,
    reaction_curve,
    ultimate_gain,
)

MOTOR = DCMotor.preset("datadriven_pmdc").speed_tf()        # 1000/(s² + 11 s + 1010)


def test_the_delayed_pmdc_is_eq8_behind_a_pade_delay():
    plant = setups.delayed_pmdc()
    assert len(ct.poles(plant)) == 2 + 5                      # the motor's two, Padé's five
    assert float(ct.dcgain(plant)) == pytest.approx(1000 / 1010, rel=1e-12)
    # At 10 rad/s the delay is 0.1 rad of phase, which a 5th-order Padé gets to ~1e-12.
    w = 10.0
    lag = np.angle(ct.evalfr(plant, 1j * w)) - np.angle(ct.evalfr(MOTOR, 1j * w))
    assert lag == pytest.approx(-0.01 * w, abs=1e-9)
    assert abs(ct.evalfr(plant, 1j * w)) == pytest.approx(abs(ct.evalfr(MOTOR, 1j * w)),
                                                          rel=1e-12)
    gm, _, w180, _ = ct.margin(plant)
    model = ultimate_gain(MOTOR, delay=0.01)
    assert model.Ku == pytest.approx(gm, rel=1e-6)
    assert model.Tu == pytest.approx(2 * math.pi / w180, rel=1e-6)
    tpl = setups.tuning_template()
    assert (tpl.kp, tpl.ki, tpl.kd, tpl.N, tpl.Ts) == (0, 0, 0, 100.0, None)


def test_each_ziegler_nichols_rule_is_its_ratios_of_the_models_ku_and_tu():
    table, runs = setups.zn_rule_runs(np.linspace(0, 1, 1001))
    ku = ultimate_gain(MOTOR, delay=0.01)
    assert list(table.index) == [(rule, kind) for rule in ("classic", "paper", "tyreus-luyben")
                                 for kind in ("PI", "PID")]
    for (rule, kind), kp_ku, ti_tu, td_tu in [
            (("classic", "PID"), 0.6, 0.5, 0.125), (("classic", "PI"), 0.45, 1 / 1.2, 0.0),
            (("tyreus-luyben", "PI"), 1 / 3.2, 2.2, 0.0),
            (("tyreus-luyben", "PID"), 1 / 2.2, 2.2, 1 / 6.3),
            (("paper", "PID"), 1 / 1.7, 0.5, 0.125)]:
        row = table.loc[(rule, kind)]
        kp = kp_ku * ku.Ku
        assert row["kp"] == pytest.approx(kp, rel=1e-12)
        assert row["ki"] == pytest.approx(kp / (ti_tu * ku.Tu), rel=1e-12)
        assert row["kd"] == pytest.approx(kp * td_tu * ku.Tu, rel=1e-12, abs=1e-15)
    assert [r.label for r in runs] == ["ZN classic PI", "ZN classic PID",
                                       "ZN, GA paper's Table II PI", "ZN, GA paper's Table II PID",
                                       "Tyreus–Luyben PI", "Tyreus–Luyben PID"]
    assert all(r.stable for r in runs) and all(r.t[-1] == 1.0 for r in runs)


def test_the_reaction_curve_pis_run_on_the_board_and_reach_the_step():
    curve = reaction_curve(load("pmdc_step"))
    table, runs = setups.reaction_curve_pis(curve)
    zn, simc = curve.ziegler_nichols("PI"), curve.simc()
    assert table.loc["open-loop ZN PI", "kp"] == pytest.approx(zn.kp)
    assert table.loc["SIMC PI", "ki"] == pytest.approx(simc.ki)
    for run in runs:
        assert run.r[-1] == 200.0 and np.all((run.u >= 0.0) & (run.u <= 12.0))
        assert abs(np.mean(run.y[-50:]) - 200.0) < 10.0           # on the step, ±5 %
    assert table.loc["SIMC PI", "overshoot (%)"] == pytest.approx(runs[1].metrics().overshoot)


def test_tuning_on_the_lab_needs_a_known_method_and_a_source_that_runs_gains(tmp_path):
    with pytest.raises(ValueError, match="tune_on_lab: method must be 'ga' or 'hs', got 'de'"):
        setups.tune_on_lab(RecordedSource(), "de")
    folder = RecordedSource(tmp_path)                        # a student's folder: no new gains
    with pytest.raises(ValueError, match=r"tune_on_lab: .* cannot run new gains; use a rig or "
                                         r"'recorded'"):
        setups.tune_on_lab(folder)


def test_the_tunings_table_simulates_each_candidate_on_the_delayed_pmdc():
    gains = tuple(ultimate_gain(MOTOR, delay=0.01).ziegler_nichols("PID"))   # settles in 0.8 s
    table, runs = setups.tunings_table({"ZN": (gains, 1)})
    row = table.loc["ZN"]
    assert (row["kp"], row["ki"], row["kd"], row["simulations"]) == (*gains, 1)
    itae = pid_objective(setups.delayed_pmdc(), setups.TUNING_T, cost="itae",
                         template=setups.tuning_template())
    assert row["ITAE"] == pytest.approx(float(itae(np.array([gains]))[0]), rel=1e-6)
    direct = closed_loop(setups.delayed_pmdc(), PID(*gains, N=100.0), setups.TUNING_T)
    np.testing.assert_allclose(runs[0].y, direct.y, rtol=1e-9, atol=1e-12)


def test_the_beta_table_shows_what_each_optimum_trades():
    sweep = {}
    for beta in (0.2, 0.8):
        objective = pid_objective(setups.delayed_pmdc(), setups.TUNING_T, cost="eq20",
                                  beta=beta, template=setups.tuning_template())
        res = harmony_search(objective, setups.TUNING_BOUNDS, memory_size=4, improvisations=8,
                             seed=1)
        sweep[beta] = (res, closed_loop(setups.delayed_pmdc(),
                                        setups.tuning_template().with_gains(*res.x),
                                        setups.TUNING_T))
    table = setups.beta_table(sweep)
    assert list(table.index) == [0.2, 0.8] and table.index.name == "β"
    for beta, (res, resp) in sweep.items():
        row, m = table.loc[beta], resp.metrics()
        assert (row["kp"], row["ki"], row["kd"]) == tuple(res.x)
        assert row["ts − tr (ms)"] == pytest.approx(1e3 * (m.settling_time - m.rise_time))
        assert row["f (eq. 20)"] == pytest.approx(eq20_score(m, beta))
        assert 1.0 / row["f (eq. 20)"] == pytest.approx(res.cost, rel=1e-6)  # cost = 1/f


def test_the_rigs_frequency_response_finds_the_boards_physics():
    """The shipped sine sweep, fitted with two poles: within 5 % of the board's mechanical
    pole, its tachometer's RC pole (1/τ = 500 rad/s) and its DC gain (measured here −1.2 %,
    +3.6 % and −0.5 %)."""
    estimate, fit, table = setups.rig_frequency_response(RecordedSource().sine_sweep())
    board = VirtualRig()
    motor = board.motor.linear().speed_tf()
    assert len(ct.poles(fit)) == setups.SWEEP_FIT["poles"] == 2
    physical = table["physical"]
    assert physical["RC filter pole (rad/s)"] == pytest.approx(500.0)
    assert physical["mechanical pole (rad/s)"] == pytest.approx(
        float(np.min(-ct.poles(motor).real)))
    assert physical["DC gain ((rad/s)/V)"] == pytest.approx(float(ct.dcgain(motor)))
    np.testing.assert_allclose(table["difference (%)"],
                               100 * (table["fitted"] / table["physical"] - 1), rtol=1e-12)
    assert (table["difference (%)"].abs() < 5).all(), table
    assert estimate.omega.min() > 0 and estimate.segment == 2.0
