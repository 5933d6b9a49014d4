"""Tests of labkit.sim._slide: the linear slide (Mekid & Olejniczak 2000) under PID alone and PID +
IMC (the plant is tested in tests/models/test_slide.py, the controller in
tests/controllers/test_imc.py)."""

from __future__ import annotations

import numpy as np
import pytest

from labkit.controllers import IMC, PID
from labkit.models import LinearSlide
from labkit.sim import Response, SlideResponse, simulate_slide

TS = 1 / 330
T = np.arange(0.0, 2.0, TS)          # 2 s at the paper's 330 Hz
T0 = 0.5                             # disturbance step time (s)
LOAD = np.where(T >= T0, 0.05, 0.0)  # 0.05 N·m = 5 N at the table, 2.5× the rolling friction
IDEAL = LinearSlide(tau_c=0.0, resolution=0.0)  # the model is perfect: J·θ̈ = Km·i
DEFAULT = IMC()


def recovery_time(resp: Response, band: float, t0: float = 0.0) -> float:
    """Last time (s, after t0) the position error |r − θ| exceeds ``band``, counted from t0."""
    late = resp.t >= t0
    out = np.flatnonzero((np.abs(resp.r - resp.y) > band) & late)
    return float(resp.t[out[-1]] - t0) if out.size else 0.0


def both(slide: LinearSlide, r, controller: IMC = DEFAULT, **kw) -> tuple[SlideResponse, ...]:
    """(PID alone, PID + IMC) responses of the same loop."""
    return tuple(simulate_slide(slide, controller.replace(enabled=en), T, r, **kw)
                 for en in (False, True))


# ---------------------------------------------------------------- the paper's claims
def test_imc_recovers_from_a_load_step_much_faster_than_pid_alone():
    """A 0.05 N·m load step at 0.5 s while holding θ = 0, band 20 µrad (0.2 µm of table).

    Numbers obtained: recovery 1.01 s with the PID alone, 0.32 s with IMC
    (f_c = 10 Hz); peak deviation 0.39 mrad vs 0.22 mrad. The estimate τ̂ ends
    on the torque actually acting (friction + load).
    """
    pid, imc = both(LinearSlide(), 0.0, disturbance=LOAD)
    assert pid.stable and imc.stable
    t_pid, t_imc = recovery_time(pid, 2e-5, T0), recovery_time(imc, 2e-5, T0)
    assert t_imc < 0.5 * t_pid
    assert np.abs(imc.y).max() < 0.7 * np.abs(pid.y).max()
    assert imc.tau_hat[-1] == pytest.approx(imc.tau_r[-1], rel=0.02)
    assert imc.i_imc[-1] == pytest.approx(imc.tau_hat[-1] / 0.5)
    assert np.all(pid.i_imc == 0)  # disabled: estimated, not fed back
    assert pid.tau_hat[-1] == pytest.approx(pid.tau_r[-1], rel=0.02)


def test_with_a_perfect_model_and_no_disturbance_imc_changes_nothing():
    pid, imc = both(IDEAL, 1e-4)
    assert np.abs(imc.tau_hat).max() < 1e-12
    np.testing.assert_allclose(imc.y, pid.y, rtol=0, atol=1e-15)
    np.testing.assert_allclose(imc.u, pid.u, rtol=0, atol=1e-12)
    m = imc.metrics()
    assert m.overshoot < 1.0 and m.settling_time < 0.15


def test_filter_cut_off_trades_current_noise_for_compensation_speed():
    """Position noise of one encoder count (1.6 µrad) rms, seeded; holding θ = 0.

    Numbers obtained (std of the current after 0.2 s without load; recovery
    from the load step, band 20 µrad): f_c = 2 Hz: 4.0 mA, 0.75 s;
    5 Hz: 4.4 mA, 0.49 s; 20 Hz: 6.0 mA, 0.21 s; 40 Hz: 7.8 mA, 0.05 s.
    """
    noisy = LinearSlide(noise_std=1.6e-6)
    stds, recs = [], []
    for f_c in (2.0, 5.0, 20.0):
        c = IMC(f_c=f_c)
        quiet = simulate_slide(noisy, c, T, 0.0, rng=1)
        loaded = simulate_slide(noisy, c, T, 0.0, disturbance=LOAD, rng=1)
        stds.append(quiet.u[T > 0.2].std())
        recs.append(recovery_time(loaded, 2e-5, T0))
    assert stds[0] < stds[1] < stds[2]
    assert stds[2] > 1.3 * stds[0]
    assert recs[0] > recs[1] > recs[2]
    assert recs[2] < 0.5 * recs[0]


def test_imc_compensates_prerolling_friction_almost_at_once():
    """A 0.1 mrad step (1 µm of table), inside the 0.4 mrad prerolling range; 5 % band.

    The paper: the PID needs about 0.8 s to overcome the resistant torque,
    IMC takes it into account almost immediately. Numbers obtained: PID alone
    0.57 s, PID + IMC 0.09 s (the same loop on the ideal slide: 0.06 s).
    """
    step = 1e-4
    pid, imc = both(LinearSlide(), step)
    t_pid, t_imc = recovery_time(pid, 0.05 * step), recovery_time(imc, 0.05 * step)
    assert t_pid > 0.4
    assert t_imc < 0.25 * t_pid
    # the friction is what slows the PID: without it the same loop is fast
    assert recovery_time(simulate_slide(IDEAL, IMC(enabled=False), T, step), 0.05 * step) < 0.1


# ---------------------------------------------------------------- simulation mechanics
def test_finer_output_grid_gives_the_same_run():
    fine = np.arange(0.0, 0.5, TS / 4)
    a = simulate_slide(LinearSlide(), IMC(), fine, 1e-4)
    b = simulate_slide(LinearSlide(), IMC(), T[T < 0.5], 1e-4)
    np.testing.assert_allclose(a.y[::4], b.y, rtol=0, atol=1e-12)
    assert isinstance(a, Response) and a.y_label.startswith("position")


def test_noise_is_reproducible_from_the_seed():
    noisy = LinearSlide(noise_std=1e-6)
    a = simulate_slide(noisy, IMC(), T[:200], 1e-4, rng=3)
    b = simulate_slide(noisy, IMC(), T[:200], 1e-4, rng=np.random.default_rng(3))
    c = simulate_slide(noisy, IMC(), T[:200], 1e-4, rng=4)
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)


def test_encoder_reading_is_whole_counts():
    resp = simulate_slide(LinearSlide(), IMC(), T[:200], 1e-4)
    counts = resp.y_measured / 1.6e-6
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_current_is_limited_and_a_diverging_loop_is_flagged():
    big = simulate_slide(LinearSlide(i_max=1.0), IMC(), T[:300], 0.05)
    assert np.abs(big.u).max() == pytest.approx(1.0)
    wild = IMC(pid=PID(100.0, 0.0, Ts=TS))
    bad = simulate_slide(LinearSlide(i_max=1e12), wild, T, 1e-4)
    assert not bad.stable and "diverged" in bad.message
    assert np.isnan(bad.y[-1]) and np.isfinite(bad.y[0])


def test_a_move_that_saturates_the_drive_does_not_wind_up_the_pid():
    """A 5 rad move keeps the current at ±i_max for a third of the run. The speed PI has no
    limits of its own, so only the drive's clip, passed to its anti-windup, stops its
    integral winding up (which made this move swing to 51 rad and never settle)."""
    slide = LinearSlide()
    for run in both(slide, 5.0):
        saturated = np.abs(run.u) >= slide.i_max - 1e-9
        assert 0.2 < saturated.mean() < 0.5
        m = run.metrics()
        assert m.peak < 8.0 and m.settling_time < 1.0 and abs(m.steady_state_error) < 1e-3


def test_the_pid_is_limited_to_what_the_drive_leaves_after_the_imc_share():
    from labkit.sim._slide import pid_limits as _pid_limits

    free, capped = PID(1.0), PID(1.0, u_min=-2.0, u_max=2.0)
    assert _pid_limits(free, -6.0 - 1.5, 6.0 - 1.5) == (-7.5, 4.5)
    assert _pid_limits(capped, -7.5, 4.5) == (-2.0, 2.0)
    assert _pid_limits(capped, -16.0, -4.0) == (-2.0, -2.0)  # room below: its own minimum
    assert _pid_limits(capped, 4.0, 16.0) == (2.0, 2.0)


# ---------------------------------------------------------------- errors name the argument
def test_bad_simulation_arguments_name_the_argument():
    with pytest.raises(ValueError, match=r"\br\b"):
        simulate_slide(LinearSlide(), IMC(), T, np.zeros(3))
    with pytest.raises(ValueError, match=r"\bdisturbance\b"):
        simulate_slide(LinearSlide(), IMC(), T, 0.0, disturbance=np.full(T.size, np.nan))
    with pytest.raises(ValueError, match=r"\bTs\b"):
        simulate_slide(LinearSlide(), IMC(), np.arange(0.0, 1.0, 1e-3), 0.0)
    with pytest.raises(ValueError, match=r"\bt\b"):
        simulate_slide(LinearSlide(), IMC(), [0.0, 0.1, 0.05], 0.0)
    with pytest.raises(TypeError, match="IMC"):
        simulate_slide(LinearSlide(), PID(1.0), T, 0.0)
    with pytest.raises(TypeError, match="PID"):
        IMC(pid=1.0)


def test_a_conventional_pi_is_the_fair_baseline_and_the_compensation_still_helps_it():
    """The paper's PID has a slow integral (corner 5 rad/s against a 188 rad/s crossover); a PI
    with its corner at ω_c/5 recovers from the load faster than the paper's PID + IMC, and the
    compensation still shortens its load recovery and halves its prerolling settling."""
    from labkit.controllers import SLOW_CORNER, SPEED_CROSSOVER, speed_pi
    from labkit.course.papers.slide_imc import FAIR_PI, LOAD_AT, slide_load_runs, slide_step_runs

    slow = speed_pi(0.01, 0.5, 1 / 330)
    fair = speed_pi(0.01, 0.5, 1 / 330, corner=SPEED_CROSSOVER / 5)
    assert slow.ki / slow.kp == pytest.approx(SLOW_CORNER)
    assert fair.ki / fair.kp == pytest.approx(SPEED_CROSSOVER / 5) and fair.kp == slow.kp
    loads, steps = slide_load_runs(), slide_step_runs()
    rec = {n: r.recovery_time(after=LOAD_AT) for n, r in loads.items()}
    settle = {n: r.metrics(settling_band=0.05).settling_time for n, r in steps.items()}
    assert rec[FAIR_PI] < rec["PID + IMC"] < rec["PID alone"]
    assert rec[f"{FAIR_PI} + IMC"] < rec[FAIR_PI]
    assert settle[f"{FAIR_PI} + IMC"] < 0.75 * settle[FAIR_PI] < settle["PID alone"]
    with pytest.raises(ValueError, match="corner"):
        speed_pi(0.01, 0.5, 1 / 330, corner=0.0)
