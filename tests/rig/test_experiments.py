"""labkit.rig.experiments: the experiments as values — their settings, plans, set-up frames,
headers and the command line that records each."""

from __future__ import annotations

import pytest

from labkit.controllers import PID
from labkit.rig import experiments as ex

PID_1MS = PID(0.05, 1.5, Ts=1e-3, u_min=0.0, u_max=12.0)


@pytest.mark.parametrize("bad, message", [
    (lambda: ex.step(float("nan")), "amplitude"),
    (lambda: ex.prbs(levels=1), "levels must be a whole number in 2 … 16"),
    (lambda: ex.prbs(levels=2.5), "levels must be a whole number"),
    (lambda: ex.prbs(hold=1e-5).plan(1000), "hold must be 1 … 65535 board ticks"),
    (lambda: ex.closed_loop("pid", 200.0, 1.0), "pid must be a labkit.controllers.PID"),
    (lambda: ex.closed_loop(PID_1MS, [(0.0, "fast")], 1.0), "reference must be a number"),
    (lambda: ex.closed_loop(PID(1, 1, Ts=0.01), 200.0, 1.0).plan(1000),
     "runs the PID at 1000 Hz, but pid.Ts = 0.01"),
    (lambda: ex.relay(amplitude=0.0), "amplitude"),
    (lambda: ex.step(decimation=0), "decimation must be a whole number"),
])
def test_bad_settings_are_named(bad, message):
    with pytest.raises(ValueError, match=message):
        bad()


def test_an_experiment_knows_its_differences_and_its_command():
    six, five = ex.step(6.0), ex.step(5.0)
    assert six.differences(six.settings) == []
    assert six.differences(five.settings) == ["amplitude: recorded 5, asked 6"]
    assert six.differences({**six.settings, "pre": 0.1 + 1e-12}) == []  # JSON round-off
    cmd = ex.closed_loop(PID_1MS, [(0.0, 0.0), (0.1, 200.0)], 0.5).command("x.csv")
    assert "--steps 0:0,0.1:200" in cmd and cmd.endswith("--out x.csv")


def test_an_experiment_of_an_unknown_kind_is_refused_not_run_as_another():
    with pytest.raises(ValueError, match=r"kind must be one of .*'sine'"):
        ex.Experiment("sine", {"experiment": "sine", "duration": 1.0, "decimation": 1})
    with pytest.raises(ValueError, match="match settings"):
        ex.Experiment("relay", ex.step().settings)
