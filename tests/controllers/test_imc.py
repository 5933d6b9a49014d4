"""Tests of labkit.controllers._imc: the linear-slide paper's controller (its parameters, the
default speed PI tuned for the model and the sample time, the modelling-error filter) and
speed_pi, against closed forms and python-control."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.controllers import IMC, PID, SLOW_CORNER, SPEED_CROSSOVER, speed_pi


@pytest.mark.parametrize("kw, name", [
    ({"J": -1.0}, "J"), ({"Km": 0.0}, "Km"), ({"kp_pos": 0.0}, "kp_pos"),
    ({"f_c": 0.0}, "f_c"), ({"f_c": 200.0}, "f_c"), ({"Ts": 0.0}, "Ts"),
    ({"pid": PID(1.0, 1.0, Ts=1e-3)}, "Ts"), ({"enabled": "yes"}, "enabled"),
])
def test_bad_controller_parameters_name_the_parameter(kw, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        IMC(**kw)


def test_the_default_speed_pid_follows_the_model_and_the_sample_time():
    fast = IMC(Ts=1e-3)                          # was: "pid.Ts (0.0030303 s) must equal Ts"
    assert fast.pid.Ts == 1e-3
    heavy = IMC(J=0.04)
    assert heavy.pid.kp == pytest.approx(4 * IMC().pid.kp)
    assert IMC().replace(Ts=1e-3).pid.Ts == 1e-3
    own = IMC(pid=PID(1.0, 2.0, Ts=1 / 330))
    assert own.replace(J=0.02).pid == own.pid   # a PID the user chose is kept


def test_speed_pi_crosses_over_at_30_hz_on_the_inertia():
    """kp·Km/(J·s) has |L(jω_c)| = 1 at ω_c = 2π·30 rad/s; the integral adds ki/kp = corner."""
    pi = speed_pi(0.01, 0.5, 1 / 330)
    assert SPEED_CROSSOVER == pytest.approx(2 * math.pi * 30)
    assert pi.kp == pytest.approx(0.01 * SPEED_CROSSOVER / 0.5)
    assert pi.ki / pi.kp == pytest.approx(SLOW_CORNER) and pi.kd == 0 and pi.Ts == 1 / 330
    inertia = ct.tf([0.5], [0.01, 0.0])
    gm, pm, wpc, wgc = ct.margin(PID(pi.kp).tf() * inertia)
    assert wgc == pytest.approx(SPEED_CROSSOVER, rel=1e-9)
    with pytest.raises(ValueError, match="speed_pi: corner must be > 0, got -1.0"):
        speed_pi(0.01, 0.5, 1 / 330, corner=-1.0)


def test_the_filter_pole_is_the_exact_discretisation_of_the_cut_off():
    imc = IMC(f_c=10.0)
    w = 2 * math.pi * 10.0
    z = ct.sample_system(ct.tf([w], [1.0, w]), imc.Ts, "zoh").poles()
    assert imc.alpha == pytest.approx(float(z[0].real), rel=1e-12)
    assert IMC(f_c=1e-3).alpha == pytest.approx(1.0, abs=1e-4) and 0 < IMC(f_c=160).alpha < 0.1


def test_the_controller_says_what_it_is_and_takes_a_numpy_bool():
    assert str(IMC()) == "PID + IMC (f_c=10 Hz)"
    assert str(IMC(enabled=np.bool_(False))).startswith("PID alone (kp_pos=40, ")
    assert IMC(J=1).J == 1.0 and type(IMC(J=1).J) is float
    with pytest.raises(ValueError, match=r"IMC: pid\.Ts \(0\.001 s\) must equal Ts"):
        IMC(pid=PID(1.0, Ts=1e-3))
    with pytest.raises(ValueError, match=r"IMC: f_c \(165 Hz\) must be below the Nyquist "
                                         r"frequency \(165 Hz\)"):
        IMC(f_c=165.0)
