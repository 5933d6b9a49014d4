"""The board's sine sweep (protocol 1.4) end to end: the arithmetic, the plan, the virtual
board offline and over the link, the shipped recording. The frequency response measured from
it (the Welch estimate against the board's model, the fitted transfer function) is tested in
tests/identify/test_frf.py."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
import labkit.sources
from labkit.cli import main
from labkit.data import load
from labkit.errors import RigError, SourceError
from labkit.rig import connect
from labkit.rig import experiments as ex
from labkit.rig import protocol as p
from labkit.rig.offline import run_offline
from labkit.rig.plan import Plan
from labkit.rig.sweep import Sweep, sine_of_phase
from labkit.rig.virtual import VirtualRig


@pytest.fixture(scope="module")
def shipped():
    return labkit.sources.source("recorded").sine_sweep()


def test_the_boards_sine_is_a_sine_to_a_millionth():
    phase = np.arange(0, 2 ** 32, 2 ** 16 + 7, dtype=np.int64)
    err = sine_of_phase(phase) - np.sin(2 * np.pi * phase / 2 ** 32)
    assert np.max(np.abs(err)) < 1e-6
    assert sine_of_phase(np.array([0, 2 ** 30, 2 ** 31, 3 * 2 ** 30])).tolist() == \
        pytest.approx([0.0, 1.0, 0.0, -1.0], abs=1e-6)


def test_sweep_frequencies_rise_exponentially_from_f0_to_f1():
    s = Sweep.between(1.0, 100.0, duration=20.0, tick_hz=1000, amplitude=3.0, offset=6.0)
    f = s.frequency_hz(20000, 1000)
    assert f[0] == pytest.approx(1.0, rel=1e-6) and f[-1] == pytest.approx(100.0, rel=2e-3)
    # equal time per decade: 1 → 10 Hz takes half the sweep
    assert np.searchsorted(f, 10.0) == pytest.approx(10000, abs=20)


def test_the_sweep_never_passes_nyquist():
    s = Sweep.between(100.0, 499.0, duration=0.5, tick_hz=1000, amplitude=1.0)
    f = s.frequency_hz(3000, 1000)                 # run three times as long as asked
    assert f.max() < 500.0 and np.all(np.diff(f) >= 0)


@pytest.mark.parametrize("kwargs, match", [
    ({"f0": 0.0, "f1": 10.0}, "0 < f0"), ({"f0": 10.0, "f1": 5.0}, "f0 ≤ f1"),
    ({"f0": 1.0, "f1": 500.0}, "half the tick"), ({"f0": float("nan"), "f1": 5.0}, "f0"),
])
def test_bad_sweeps_are_refused_with_the_reason(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Sweep.between(duration=1.0, tick_hz=1000, amplitude=1.0, **kwargs)
    with pytest.raises(ValueError, match="amplitude"):
        Sweep(0, 1000.0, 1.0, -1.0, 0.0)
    with pytest.raises(ValueError, match="ratio"):
        Sweep(0, 1000.0, 0.5, 1.0, 0.0)


def test_the_plan_sends_a_sweep_and_predicts_its_targets():
    sweep = Sweep.between(2.0, 50.0, duration=1.0, tick_hz=1000, amplitude=2.0, offset=5.0,
                          start=100)
    plan = Plan(p.MODE_OPEN_LOOP, 1101, 1, sweep=sweep)
    head, body = plan.frames()
    assert isinstance(head, p.SetPlan) and head.levels == 0 and head.prbs_hold == 0
    assert isinstance(body, p.SetSweep) and body.start == 100
    targets = plan.targets()
    assert np.all(targets[:100] == np.float32(5.0))
    assert targets.max() <= 7.0 + 1e-6 and targets.min() >= 3.0 - 1e-6
    assert "sweeping 2 … 50" in plan.describe(1000)
    with pytest.raises(ValueError, match="past the end"):
        Plan(p.MODE_OPEN_LOOP, 100, 1, sweep=sweep)
    with pytest.raises(ValueError, match="no levels"):
        Plan(p.MODE_OPEN_LOOP, 1101, 1, levels=((0, 1.0),), sweep=sweep)


def test_the_experiment_checks_its_settings():
    e = ex.sine_sweep()
    assert e.settings == {"experiment": "sine_sweep", "f0": 1.0, "f1": 100.0, "amplitude": 3.0,
                          "offset": 6.0, "pre": 1.0, "duration": 21.0, "decimation": 1}
    assert e.minor == p.SWEEP_MINOR
    assert e.command("s.csv").startswith("labkit rig record sine-sweep --f0 1 --f1 100")
    with pytest.raises(ValueError, match="f1 .* must not be below f0"):
        ex.sine_sweep(10.0, 5.0)
    with pytest.raises(ValueError, match="pre"):
        ex.sine_sweep(duration=1.0, pre=2.0)
    with pytest.raises(ValueError, match="f0"):
        ex.sine_sweep(float("nan"))
    with pytest.raises(ValueError, match="half the board's tick"):
        ex.sine_sweep(1.0, 600.0).plan(1000)


def test_offline_board_applies_exactly_the_planned_sweep():
    e = ex.sine_sweep(5.0, 40.0, 0.6, pre=0.1)
    data = run_offline(e)
    plan = e.plan(1000)
    np.testing.assert_array_equal(data.u.astype(np.float32), plan.targets()[::plan.decimation])
    assert data.rig["experiment"]["experiment"] == "sine_sweep"


def test_over_the_link_and_an_older_board_says_which_firmware():
    with connect("virtual", speed=5) as rig:
        data = rig.run(ex.sine_sweep(5.0, 40.0, 0.4, pre=0.1))
        assert len(data) == 401 and data.u.max() <= 9.0 and data.u.min() >= 3.0
    with connect("virtual", speed=5, minor=3) as rig:  # a 1.3 board: no sweeps
        with pytest.raises(RigError, match=r"1\.4.*speaks 1\.3"):
            rig.run(ex.sine_sweep(5.0, 40.0, 0.4, pre=0.1))


def test_the_shipped_sweep_is_the_experiments_defaults(shipped):
    assert shipped.name == "pmdc_sweep" and len(shipped) == 21001
    assert shipped.rig["experiment"] == ex.sine_sweep().settings


def test_a_folder_without_a_sweep_names_the_command(tmp_path):
    with pytest.raises(SourceError, match="labkit rig record sine-sweep"):
        labkit.sources.source(str(tmp_path)).sine_sweep()


def test_the_continuous_model_of_the_board_is_its_sampled_one_below_100_hz():
    board = VirtualRig()
    w = 2 * np.pi * np.logspace(0, 2, 200)
    ratio = board.continuous_model()(1j * w) / board.linear_model()(np.exp(1j * w * 1e-3))
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.05
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1.5


def test_cli_records_a_sine_sweep(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert main(["rig", "record", "sine-sweep", "--out", str(out), "--duration", "0.5",
                 "--pre", "0.1", "--f0", "5", "--f1", "50"]) == 0
    data = load(out)
    assert len(data) == 501 and data.rig["experiment"]["f1"] == 50.0
