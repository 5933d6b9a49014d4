"""labkit.sources.source: one setting for where measurements come from (issue: one source
switch)."""

from __future__ import annotations

import inspect
import os
import shlex

import numpy as np
import pytest

import labkit
import labkit.controllers
import labkit.sources
from labkit.cli import main
from labkit.controllers import PID
from labkit.data import load, read_header
from labkit.errors import RigError, SourceError
from labkit.rig import experiments as ex
from labkit.rig.offline import run_offline
from labkit.rig.recipes import RIG_RECORDINGS
from labkit.sources import ENVIRONMENT, RecordedSource, RigSource, response_of, source

PID_1MS = PID(0.05, 1.5, Ts=1e-3, u_min=0.0, u_max=12.0)
HEADER_KEYS = {"name", "description", "sample_time", "units", "source", "how", "rig"}
RIG_KEYS = {"port", "baud", "protocol", "tick_hz", "decimation", "experiment", "plan"}


@pytest.fixture(autouse=True)
def _no_environment(monkeypatch):
    monkeypatch.delenv(ENVIRONMENT, raising=False)


def _same_shape(a, b):
    """Two recordings of one experiment: same columns, units, header keys and settings."""
    assert (a.r is None) == (b.r is None) and len(a) == len(b)
    assert a.units == b.units and a.sample_time == pytest.approx(b.sample_time)
    assert RIG_KEYS <= set(a.rig) and RIG_KEYS <= set(b.rig)
    assert a.rig["experiment"] == b.rig["experiment"]


# --------------------------------------------------------------------------- choosing a source
def test_the_spec_picks_the_source_and_the_environment_overrides_it(monkeypatch, tmp_path):
    assert isinstance(source(), RecordedSource) and source().kind == "recorded"
    assert isinstance(labkit.sources.source("recorded"), RecordedSource)
    folder = source(tmp_path)
    assert folder.kind == "folder" and not folder.runs_experiments
    monkeypatch.setenv(ENVIRONMENT, str(tmp_path))
    assert source("recorded").kind == "folder"  # LABKIT_SOURCE wins over SOURCE
    monkeypatch.setenv(ENVIRONMENT, "virtual")
    with source("recorded", speed=5) as lab:
        assert isinstance(lab, RigSource) and lab.rig.info.name == "labkit-virtual"
    assert lab.rig._closing.is_set()  # leaving the block closed the rig


def test_a_bad_spec_says_what_it_is_and_where_it_came_from(monkeypatch, tmp_path):
    with pytest.raises(SourceError, match=r"SOURCE = 'recrded' is not a source.*'recorded'"):
        source("recrded")
    monkeypatch.setenv(ENVIRONMENT, str(tmp_path / "missing"))
    with pytest.raises(SourceError, match=r"LABKIT_SOURCE=.*missing.* \(from the environment\)"
                                          r".*no folder"):
        source("recorded")
    monkeypatch.delenv(ENVIRONMENT)
    with pytest.raises(SourceError, match=r"options \['speed'\] only apply to a rig"):
        source("recorded", speed=5)
    with pytest.raises(RigError, match="cannot open the rig port /dev/labkit-no-such-port"):
        source("/dev/labkit-no-such-port")


def test_the_experiment_methods_have_the_builders_settings():
    lab = source()
    for name in ("step", "prbs", "relay", "closed_loop"):
        method = getattr(lab, name)
        builder = getattr(ex, name)
        params = inspect.signature(method).parameters
        assert list(params)[:-2] == list(inspect.signature(builder).parameters)
        assert list(params)[-2:] == ["path", "live"]
        assert "Returns\n-------\nDataset" in method.__doc__


# ----------------------------------------------------------------------- the shipped recordings
def test_the_shipped_recordings_are_the_default_experiments_on_the_virtual_board():
    """Each shipped file is what run_offline gives for the experiment's defaults, to the bit."""
    lab = source()
    for kind, name in RIG_RECORDINGS.items():
        shipped = getattr(lab, kind)()
        assert shipped.name == name
        assert shipped.rig["experiment"] == getattr(ex, kind)().settings
        assert shipped.rig["port"] == "offline" and np.all(np.isfinite(shipped.y))
    step = lab.step()
    assert np.all(step.u[step.t < 0.1 - 1e-9] == 0) and np.all(step.u[step.t >= 0.1] == 6.0)
    prbs = lab.prbs()
    np.testing.assert_array_equal(np.unique(prbs.u), [0, 2, 4, 6, 8, 10, 12])
    assert prbs.duration == pytest.approx(20.0)


def test_recorded_has_only_what_was_recorded_and_says_how_to_get_the_rest():
    lab = source()
    with pytest.raises(SourceError, match=r"no recording of the step experiment \(open-loop "
                                          r"step of 5 V.*data/.*pmdc_step.csv \(amplitude: "
                                          r"recorded 6, asked 5\).*SOURCE = 'virtual'"):
        lab.step(5.0)
    with pytest.raises(SourceError, match=r"prbs.*levels: recorded 7, asked 2"):
        lab.prbs(levels=2)


def test_a_closed_loop_on_recorded_runs_on_the_virtual_board_offline_and_says_so():
    lab = source()
    data = lab.closed_loop(PID_1MS, 200.0, 0.3)
    again = lab.closed_loop(PID_1MS, 200.0, 0.3)
    np.testing.assert_array_equal(data.y, again.y)  # deterministic: the board's clock only
    assert "run offline" in data.source and data.rig["port"] == "offline"
    assert data.rig["experiment"]["pid"]["kp"] == 0.05
    run = response_of(data, label="PI")
    assert run.t[0] == 0 and np.all(run.r == np.float32(200.0))
    assert run.metrics().overshoot < 20 and abs(run.y[-50:].mean() - 200) < 5


def test_a_state_feedback_run_on_recorded_runs_on_the_virtual_board_offline():
    import control as ct

    from labkit.analysis.state_space import bryson, lqr_design, observer_gain
    from labkit.controllers import StateFeedbackLaw
    from labkit.models import DCMotor

    plant = ct.c2d(DCMotor.preset("lab_pmdc_12v").ss(), 1e-3, "zoh")
    law = StateFeedbackLaw.from_design(
        plant, lqr_design(plant, *bryson([2.0, 50.0, 0.5], 12.0), integral=True),
        observer_gain(plant, np.exp(np.array([-3000.0, -3500.0]) * 1e-3)),
        u_min=-12.0, u_max=12.0)
    lab = source()
    data, again = lab.state_feedback(law, 200.0, 0.3), lab.state_feedback(law, 200.0, 0.3)
    np.testing.assert_array_equal(data.y, again.y)
    assert data.rig["port"] == "offline" and data.rig["experiment"]["law"]["ki"] == law.ki
    assert abs(data.y[-50:].mean() - 200.0) < 5 and np.all(np.abs(data.u) <= 12.0)


def test_a_broken_shipped_recording_is_named(tmp_path, monkeypatch):
    (tmp_path / "pmdc_step.csv").write_text("t,u,y\n0,0,0\n")
    lab = RecordedSource()
    monkeypatch.setattr(lab, "folder", tmp_path)
    with pytest.raises(SourceError, match=r"cannot use .*pmdc_step.csv for the step experiment"
                                          r".*labkit-dataset"):
        lab.step()


# ----------------------------------------------------------------------------------- a folder
def test_a_folder_made_by_labkit_rig_record_gives_the_same_recordings(tmp_path, capsys):
    """`labkit rig record` with the command an error message gives makes the file the folder
    source then finds; every source gives the same columns and header. Each recording starts
    a board at rest, so the live virtual board gives what run_offline gives, to the bit (each
    plan draws its noise from the board's seed)."""
    lab = source(tmp_path)
    experiments = [ex.step(duration=0.3), ex.prbs(duration=0.5, hold=0.05),
                   ex.relay(duration=0.3), ex.closed_loop(PID_1MS, 200.0, 0.2, pre=0.05)]
    for experiment in experiments:
        with pytest.raises(SourceError, match=r"labkit rig record") as missing:
            lab.run(experiment)
        command = str(missing.value).split("Record it on the rig with:")[1].strip()
        assert main(shlex.split(command)[1:] + ["--port", "virtual"]) == 0
    capsys.readouterr()
    for experiment in experiments:
        mine = lab.run(experiment)
        offline = run_offline(experiment, path=tmp_path / "offline" / "o.csv")
        _same_shape(mine, offline)
        on_disk = load(tmp_path / "offline" / "o.csv")
        for column in ("t", "u", "y", "r"):
            assert np.array_equal(getattr(mine, column), getattr(on_disk, column),
                                  equal_nan=True), (experiment.kind, column)
        assert mine.source.startswith("labkit rig 'labkit-virtual' on socket://127.0.0.1:")
        assert set(read_header(tmp_path / f"{experiment.kind}.csv")) == \
            set(read_header(tmp_path / "offline" / "o.csv")) >= HEADER_KEYS
    with pytest.raises(SourceError, match=r"step.csv \(duration: recorded 0\.3, asked 1\).*"
                                          r"labkit rig record step --amplitude 6 --duration 1"):
        lab.step()


def test_a_folder_skips_foreign_files_and_names_them(tmp_path):
    (tmp_path / "notes.csv").write_text("not, a, dataset\n")
    load("pmdc_step").save(tmp_path / "my_step.csv")  # a labkit dataset, the step's settings
    lab = source(tmp_path)
    assert lab.step().rig["experiment"] == ex.step().settings  # found under another name
    with pytest.raises(SourceError, match=r"my_step.csv \(a step experiment\); notes.csv "
                                          r"\(not a labkit dataset\)"):
        lab.relay()
    with pytest.raises(SourceError, match=r"closed_loop.*labkit rig record closed-loop --kp "
                                          r"0.05 --ki 1.5"):
        lab.closed_loop(PID_1MS, 200.0, 0.2)


def test_recorded_rows_reach_a_live_plot_and_a_copy(tmp_path):
    seen = []

    class Live:
        finished = False

        def __call__(self, *row):
            seen.append(row)

        def finish(self):
            Live.finished = True

    data = source().step(path=tmp_path / "copy.csv", live=Live())
    assert len(seen) == len(data) and Live.finished
    np.testing.assert_array_equal(load(tmp_path / "copy.csv").y, data.y)


# ---------------------------------------------------------------------------- the experiments
def test_a_recording_cut_short_is_refused_with_how_to_redo_it(tmp_path):
    """A student's rig was unplugged mid-run: the file has the right settings, half the rows."""
    whole = run_offline(ex.step(duration=0.4))
    whole.window(0.0, 0.2).save(tmp_path / "step.csv")
    with pytest.raises(SourceError, match=r"step.csv holds 200 of the 401 samples .*cut short"
                                          r".*labkit rig record step --amplitude 6 "
                                          r"--duration 0.4"):
        source(tmp_path).step(duration=0.4)


def test_labkit_rig_record_closed_loop_says_what_is_missing(tmp_path, capsys):
    out = ["--out", str(tmp_path / "c.csv")]
    assert main(["rig", "record", "closed-loop", *out]) == 1
    assert "closed-loop needs the gains: --kp" in capsys.readouterr().err
    assert main(["rig", "record", "closed-loop", "--kp", "0.05", "--steps", "0:0,fast", *out]) == 1
    assert "--steps must be t:value pairs" in capsys.readouterr().err
    assert not (tmp_path / "c.csv").exists()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this OS (Windows)")
@pytest.mark.parametrize("make, what", [
    (lambda p: os.mkfifo(p), "a FIFO"),
    (lambda p: os.symlink("/dev/zero", p), "a character device"),
    (lambda p: p.mkdir(), "a folder"),
])
def test_a_folder_reads_regular_files_only(tmp_path, make, what):
    """A FIFO, a device or a link to one named *.csv hung source(folder).step() for ever (the
    open of a FIFO blocks; /dev/zero never ends): each is refused by what it is, at once."""
    import threading

    make(tmp_path / "step.csv")
    result = {}

    def step():
        try:
            source(tmp_path).step()
        except SourceError as exc:
            result["error"] = str(exc)

    worker = threading.Thread(target=step, daemon=True)
    worker.start()
    worker.join(20.0)  # a busy machine; the check itself reads no byte
    assert not worker.is_alive(), "source(folder).step() hangs on step.csv"
    assert "step.csv" in result["error"] and f"it is {what}" in result["error"]
    # under another name, beside a recording of the step, it is skipped and named
    other = tmp_path / "other"
    other.mkdir()
    make(other / "notes.csv")
    load("pmdc_step").save(other / "my_step.csv")
    assert source(other).step().rig["experiment"] == ex.step().settings
    with pytest.raises(SourceError, match=f"notes.csv \\(it is {what}"):
        source(other).relay()
