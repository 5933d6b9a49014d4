"""Tests of labkit.models.LeadScrewServo: rigid and four-inertia models, nonlinear simulate."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.models import DCMotor, LeadScrewServo
from labkit.models._leadscrew import INCH

SERVO = LeadScrewServo()
LOW_W = np.array([1.0, 2.0, 5.0, 10.0])  # rad/s, well below every pole but the slow one


def _freq(sys, w):
    return np.array([complex(sys(1j * wk)) for wk in w])


def _steady_speed(servo: LeadScrewServo, u: float) -> float:
    """Screw speed (rad/s) at a constant command, by hand from the armature and Newton."""
    v = servo.drive_gain * (min(u, servo.u_max) - servo.dead_zone)  # armature volts
    # Ra i = v - Km w  and  Km i = D_eq w + coulomb_eq
    return (servo.Km * v / servo.Ra - servo.coulomb_eq) / (servo.D_eq + servo.Km ** 2 / servo.Ra)


# ---------------------------------------------------------------- linear models
def test_derived_quantities():
    r = SERVO.lead / (2 * math.pi)
    assert SERVO.screw_ratio == pytest.approx(r)
    assert SERVO.lead == pytest.approx(0.2 * INCH)
    assert SERVO.J_eq == pytest.approx(SERVO.Jm + SERVO.Jb + SERVO.Mt * r ** 2)
    assert SERVO.D_eq == pytest.approx(SERVO.Dm + SERVO.Db + SERVO.Ct * r ** 2)
    assert SERVO.coulomb_eq == pytest.approx(SERVO.screw_friction + SERVO.guide_friction * r)


def test_as_motor_takes_the_drive_command():
    m = SERVO.as_motor()
    assert isinstance(m, DCMotor)
    assert m.v_max == SERVO.u_max and m.dead_zone == SERVO.dead_zone
    assert m.static == pytest.approx(SERVO.stiction * SERVO.coulomb_eq)
    np.testing.assert_allclose(m.drive([-9.0, -0.3, 0.3, 2.5, 9.0]), [-4.5, 0, 0, 2.0, 4.5])


def test_speed_tf_dc_gain_is_motor_steady_state_times_screw_ratio():
    lin = SERVO.as_motor().linear()
    # steady state of the linear motor: K / (b R + K Kb), in screw rad/s per command volt
    omega_per_volt = lin.K / (lin.b * lin.R + lin.K * lin.Kb)
    assert ct.dcgain(lin.speed_tf()) == pytest.approx(omega_per_volt, rel=1e-12)
    gain = ct.dcgain(SERVO.speed_tf())
    assert gain == pytest.approx(omega_per_volt * SERVO.screw_ratio, rel=1e-12)
    # the same in the plant's own terms: G Km / (Ra D_eq + Km²)
    by_hand = SERVO.drive_gain * SERVO.Km / (SERVO.Ra * SERVO.D_eq + SERVO.Km ** 2)
    assert gain == pytest.approx(by_hand * SERVO.screw_ratio, rel=1e-12)


def test_position_tf_integrates_speed_tf():
    w = np.array([0.5, 5.0, 50.0, 500.0])
    np.testing.assert_allclose(_freq(SERVO.position_tf(), w) * 1j * w,
                               _freq(SERVO.speed_tf(), w), rtol=1e-12)


def test_four_inertia_agrees_with_rigid_model_at_low_frequency():
    four = SERVO.four_inertia_ss()
    assert four.output_labels == ["theta_m", "theta_b", "X_b", "X_t"]
    h = four(1j * LOW_W)  # (outputs, inputs, frequencies)
    table_speed = 1j * LOW_W * h[3, 0, :]
    rigid = _freq(SERVO.speed_tf(), LOW_W)
    np.testing.assert_allclose(np.abs(table_speed / rigid), 1.0, atol=0.01)
    np.testing.assert_allclose(np.angle(table_speed / rigid), 0.0, atol=0.01)
    # the rotor and the screw turn together: the coupling and nut barely deflect
    np.testing.assert_allclose(h[0, 0, :] / h[1, 0, :], 1.0, atol=0.01)
    np.testing.assert_allclose(SERVO.screw_ratio * h[1, 0, :] / h[3, 0, :], 1.0, atol=0.01)


def test_four_inertia_resonances_lie_above_1000_rad_s():
    poles = np.linalg.eigvals(SERVO.four_inertia_ss().A)
    oscillatory = poles[np.abs(poles.imag) > 1e-6]
    assert oscillatory.size >= 4, "coupling, screw and nut modes"
    assert np.all(np.abs(oscillatory) > 1000.0)
    assert np.all(-oscillatory.real / np.abs(oscillatory) < 0.2), "lightly damped"
    assert np.all(poles.real <= 1e-6), "stable (one rigid-body integrator)"
    # the slow real poles are the rigid model's
    slow = np.sort(poles[(np.abs(poles.imag) <= 1e-6) & (np.abs(poles) > 1e-3)].real)
    np.testing.assert_allclose(slow, np.sort(SERVO.as_motor().poles().real), rtol=0.01)


# ------------------------------------------------------------------ simulation
def test_full_drive_gives_the_designed_table_speed():
    t = np.arange(5000) * 1e-4  # 0.5 s, more than ten mechanical time constants
    run = SERVO.simulate(t, 5.0)
    table_speed = (run.table[-1] - run.table[-101]) / (100 * 1e-4)  # m/s over the last 10 ms
    assert 5.0 < table_speed / INCH < 6.5, "about 6 in/s: 1800 rpm with a 0.2-inch lead"
    assert run.omega[-1] * 60 / (2 * math.pi) == pytest.approx(1800, rel=0.15)
    assert run.omega[-1] == pytest.approx(_steady_speed(SERVO, 5.0), rel=1e-3)
    assert table_speed == pytest.approx(SERVO.screw_ratio * run.omega[-1], rel=1e-3)
    # beyond the drive limit nothing changes
    np.testing.assert_array_equal(SERVO.simulate(t, 9.0).table, run.table)


@pytest.mark.parametrize("u", [0.0, 0.3, 0.5, -0.45])
def test_command_inside_dead_zone_gives_no_motion(u):
    t = np.arange(2000) * 1e-4
    run = SERVO.simulate(t, u)
    assert np.all(run.u_applied == 0.0)
    assert np.all(run.omega == 0.0) and np.all(run.table == 0.0) and np.all(run.counts == 0)


def test_command_above_dead_zone_moves_both_ways():
    t = np.arange(3000) * 1e-4
    fwd, back = SERVO.simulate(t, 2.5), SERVO.simulate(t, -2.5)
    assert fwd.table[-1] > 0 and fwd.counts[-1] > 0
    np.testing.assert_allclose(back.table, -fwd.table, atol=1e-15)


def test_backlash_table_follows_nut_and_lags_on_reversal():
    dt = 1e-4
    t = np.arange(6000) * dt
    u = np.where(t < 0.3, 5.0, -5.0)
    run = SERVO.simulate(t, u)
    half = SERVO.backlash / 2
    gap = run.nut - run.table
    assert np.all(np.abs(gap) <= half + 1e-12), "the table stays within the gap of the nut"
    # forward: the nut pushes the table, which trails it by half the backlash
    fwd = slice(1000, 2900)
    np.testing.assert_allclose(gap[fwd], half, rtol=0, atol=1e-12)
    # backward, after reversal: the other face of the gap
    np.testing.assert_allclose(gap[-500:], -half, rtol=0, atol=1e-12)
    # reversal: the table stands still while the nut crosses the whole gap
    k_top = int(np.argmax(run.nut))
    assert 3000 <= k_top < 4000
    top = run.table[k_top]
    assert top == pytest.approx(run.nut[k_top] - half, abs=1e-12)
    k_go = k_top + int(np.flatnonzero(run.table[k_top:] < top)[0])  # table moves again
    np.testing.assert_array_equal(run.table[k_top:k_go], top)
    step = abs(run.nut[k_go] - run.nut[k_go - 1])  # nut travel in one sample there
    assert run.nut[k_top] - run.nut[k_go - 1] <= SERVO.backlash
    assert run.nut[k_top] - run.nut[k_go] == pytest.approx(SERVO.backlash, abs=step)
    assert k_go - k_top > 5, "the lag lasts several samples"


def test_backlash_starts_centred_and_zero_backlash_is_rigid():
    t = np.arange(3000) * 1e-4
    run = SERVO.simulate(t, 5.0)
    first = int(np.flatnonzero(run.table > 0)[0])
    assert run.nut[first - 1] <= SERVO.backlash / 2 < run.nut[first]
    rigid = LeadScrewServo(backlash=0.0).simulate(t, 5.0)
    np.testing.assert_array_equal(rigid.table, rigid.nut)
    np.testing.assert_allclose(rigid.table_inches, rigid.table / INCH)


def test_encoder_counts_are_floor_of_screw_revolutions():
    dt = 1e-4
    t = np.arange(6000) * dt
    run = SERVO.simulate(t, np.where(t < 0.3, 4.0, -5.0))
    exact = run.theta / (2 * math.pi) * SERVO.encoder_counts
    clear = np.abs(exact - np.round(exact)) > 1e-6  # away from a count's edge
    assert clear.mean() > 0.99
    np.testing.assert_array_equal(run.counts[clear], np.floor(exact[clear]).astype(np.int64))
    assert run.counts.min() < 0 < run.counts.max(), "counts go negative when reversing past 0"
    assert SERVO.encoder.counts_per_rev == 100


def test_simulate_substeps_converge():
    t = np.arange(200) * 1e-3
    coarse = SERVO.simulate(t, 5.0, substeps=10)
    fine = SERVO.simulate(np.arange(2000) * 1e-4, 5.0)
    np.testing.assert_allclose(coarse.table, fine.table[::10], rtol=0, atol=1e-6)


@pytest.mark.parametrize("kw, name", [
    ({"Ra": 0.0}, "Ra"), ({"Km": -0.1}, "Km"), ({"Jm": 0.0}, "Jm"), ({"lead": -1e-3}, "lead"),
    ({"Mt": 0.0}, "Mt"), ({"drive_gain": float("nan")}, "drive_gain"),
    ({"u_max": 0.0}, "u_max"), ({"Kg": 0.0}, "Kg"), ({"Kn": -1.0}, "Kn"),
    ({"dead_zone": -0.1}, "dead_zone"), ({"backlash": -1e-4}, "backlash"),
    ({"guide_friction": -1.0}, "guide_friction"), ({"Ct": -1.0}, "Ct"),
    ({"stiction": 0.9}, "stiction"), ({"encoder_counts": 0}, "encoder_counts"),
    ({"encoder_counts": 99.5}, "encoder_counts"), ({"stroke": 0.0}, "stroke"),
])
def test_invalid_parameters_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        LeadScrewServo(**kw)
