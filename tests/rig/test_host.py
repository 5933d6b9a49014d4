"""The host (labkit.rig) against the VirtualRig, through the real pyserial path (socket://).

The 60 s soak at 1 kHz is tests/system/test_rig_soak.py (virtual and firmware boards at once).
"""

import time
import warnings

import control as ct
import numpy as np
import pytest

import labkit
import labkit.controllers
from conftest import eventually
from labkit.data import load
from labkit.errors import RigError, RigWarning
from labkit.identify import arx
from labkit.rig import connect
from labkit.rig import protocol as p
from labkit.rig.virtual import VirtualRig
from labkit.tuning import relay_from_data, relay_test, ultimate_gain


def test_handshake_and_info():
    with connect("virtual", speed=5) as rig:
        assert rig.info.major == 1 and rig.info.tick_hz == 1000
        assert rig.info.name == "labkit-virtual"


def test_streaming_yields_the_raw_frames_and_turns_the_stream_off():
    with connect("virtual", speed=5) as rig:
        with rig.streaming(decimation=2) as frames:
            got = list(frames.take(200))
            with pytest.raises(RigError, match="already streaming"):
                with rig.streaming():
                    pass
        assert frames.lost == 0 and frames.rejected == 0 and frames.decimation == 2
        assert all(isinstance(f, p.Sample) for f in got)
        assert np.all(np.diff([f.time_us for f in got]) == 2000)
        assert eventually(lambda: not rig.board.streaming)
        with pytest.raises(RigError, match="has ended"):
            frames.next()
        with pytest.raises(ValueError, match="decimation"):
            with rig.streaming(decimation=0):
                pass
        with rig.streaming() as again:  # a new block after the last one ended
            assert len(list(again.take(3))) == 3
            with pytest.raises(ValueError, match="whole number"):
                again.take(-1)


def test_corruption_is_rejected_and_counted_stream_continues():
    with connect("virtual", speed=4, corrupt=0.01, seed=3) as rig:
        with rig.streaming() as frames:
            got = list(frames.take(4000))
        assert frames.rejected > 100
        assert frames.lost >= frames.rejected * 0.9  # a rejected frame is a missing seq
        assert all(abs(f.u) <= 12 and f.flags < 8 for f in got)
        assert np.all(np.diff([f.time_us for f in got]) % 1000 == 0)
        assert got[-1].time_us > got[0].time_us


def test_watchdog_fires_and_latches_when_host_goes_silent():
    with connect("virtual", speed=1) as rig:
        board = rig.board
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(6.0)
        time.sleep(0.3)  # longer than the watchdog's 200 ms: the keep-alive holds it off
        assert board.applied == 6.0 and not board.watchdog_latched
        rig.keepalive(False)
        assert eventually(lambda: board.watchdog_latched and board.applied == 0.0)
        latency = board.watchdog_tripped_at - board.last_command_at
        assert 0.2 <= latency < 0.25
        rig.keepalive(True)
        with pytest.raises(RigError, match="watchdog"):
            rig.set_voltage(3.0)
        with pytest.raises(RigError, match="watchdog"):
            rig.set_mode(p.MODE_OPEN_LOOP)
        rig.clear_watchdog()
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(3.0)
        assert eventually(lambda: board.applied == 3.0) and not board.watchdog_latched


def test_unplug_mid_recording_keeps_partial_file(tmp_path):
    """The cable is pulled once 300 rows are in (by row count, not by a wall-clock time a
    loaded machine would stretch): the file holds what arrived, and loads."""
    path = tmp_path / "cut.csv"
    with connect("virtual", speed=2) as rig:
        def live(t, u, y, r):
            if round(t * 1000) == 300:
                rig.board.unplug()
        with pytest.raises(RigError, match=r"unplugged.*cut short after \d+ of 10001"):
            rig.step_test(6.0, 10.0, path=path, live=live)
    data = load(path)
    assert 300 < len(data) < 10001
    assert data.sample_time == pytest.approx(1e-3)


def test_version_mismatch_names_the_firmware():
    with pytest.raises(RigError, match=r"protocol 2\.0.*firmware/"):
        connect("virtual", major=2, minor=0, timeout=1.0)


def test_exit_always_stops_the_motor():
    with pytest.raises(RuntimeError, match="boom"):
        with connect("virtual", speed=2) as rig:
            board = rig.board
            board.stop = lambda: None  # keep the board alive to look at it afterwards
            rig.set_mode(p.MODE_OPEN_LOOP)
            rig.set_voltage(8.0)
            assert eventually(lambda: board.applied == 8.0)
            raise RuntimeError("boom")
    assert eventually(lambda: board.mode == p.MODE_OFF and board.voltage == 0.0)
    VirtualRig.stop(board)


def test_step_test_rises_after_the_step(tmp_path):
    """The host sends the step when it sees board time reach ``pre``: it lands one command
    round trip later (in board time, ``speed`` times the wall-clock latency), so the test
    finds the step where the board applied it."""
    path = tmp_path / "step.csv"
    with connect("virtual", speed=2) as rig:
        data = rig.step_test(6.0, 0.6, path=path, pre=0.1)
    assert len(data) == 601 and data.sample_time == pytest.approx(1e-3)
    k = int(np.flatnonzero(data.u != 0)[0])
    assert data.t[k] >= 0.1 - 1e-9                                 # never before `pre`
    assert np.all(data.u[:k] == 0) and np.all(data.u[k:] == 6.0)   # one clean step
    before, after = data[:k], data.window(data.t[k] + 0.15, 0.61)  # 6 time constants on
    assert len(after) >= 50, "the step came too late in the record to see the speed settle"
    assert abs(before.y.mean()) < 5 and after.y.mean() > 150
    assert len(load(path)) == len(data)


def test_closed_loop_test_tracks_reference():
    pid = labkit.controllers.PID(0.05, 2.0, u_min=-12, u_max=12)
    with connect("virtual", speed=2) as rig:  # the reference lands a round trip after `pre`
        data = rig.closed_loop_test(pid, 200.0, 0.6, pre=0.05)
    late = data.window(0.45, 0.61)
    assert np.all(late.r == 200.0)
    assert abs(late.y.mean() - 200) < 10


def test_lost_frames_leave_missing_rows_a_header_count_and_a_warning(tmp_path):
    """Frames lost on the link (the board's seeded ``drop``) no longer cost the recording."""
    path = tmp_path / "lossy.csv"
    with connect("virtual", speed=4, drop=0.01, seed=5) as rig:
        with pytest.warns(RigWarning, match=r"samples were lost.*lost_rows") as caught:
            data = rig.step_test(6.0, 1.0, path=path, pre=0.1)
        dropped_us = np.array(rig.board.dropped_at)
    assert len(caught) == 1
    assert len(data) == 1001 and data.sample_time == pytest.approx(1e-3)
    lost = data.meta["lost_rows"]
    assert data.meta["lost_frames"] == len(lost) > 0
    # The missing rows are exactly the samples the board dropped within the recording: some
    # board time of the first row puts every drop of the 1 s recording on a lost row.
    def rows_dropped(first_us):
        inside = dropped_us[(dropped_us >= first_us) & (dropped_us <= first_us + 1_000_000)]
        return sorted(int(d - first_us) // 1000 for d in inside)

    firsts = {int(d) - 1000 * lost[0] for d in dropped_us}
    assert [f for f in firsts if rows_dropped(f) == lost], \
        "the lost rows do not line up with the samples the board dropped"
    assert np.flatnonzero(data.missing).tolist() == lost  # NaN there, numbers elsewhere
    assert np.isnan(data.y[lost]).all() and np.isfinite(np.delete(data.y, lost)).all()
    on_disk = load(path)
    assert on_disk.meta == {"lost_frames": len(lost), "lost_rows": lost}
    np.testing.assert_allclose(on_disk.y, data.y, rtol=1e-9)  # NaN where data has NaN
    with pytest.raises(ValueError, match=r"missing samples.*fill_missing"):
        arx(data, 1, 1, 1)
    assert np.isfinite(arx(data.fill_missing(), 1, 1, 1).simulate(data.fill_missing())).all()


def test_a_clean_recording_says_it_lost_nothing(tmp_path):
    with connect("virtual", speed=5) as rig, warnings.catch_warnings():
        warnings.simplefilter("error", RigWarning)
        data = rig.step_test(3.0, 0.2, path=tmp_path / "clean.csv")
    assert data.meta == {"lost_frames": 0, "lost_rows": []}
    assert load(tmp_path / "clean.csv").meta["lost_frames"] == 0


# Relay on the virtual rig: d = 3 V about 6 V, hysteresis 3 rad/s (4× the tachometer's
# 0.75 rad/s rms noise, so noise cannot switch it), about 200 rad/s (the speed 6 V holds).
RELAY = dict(amplitude=3.0, hysteresis=3.0, bias=6.0)


def test_relay_test_on_the_virtual_rig_agrees_with_the_model():
    """The board's relay at 1 kHz against labkit.tuning on the board's own linear model.

    ``VirtualRig.linear_model()`` is the motor sampled at 1 kHz with the tachometer's RC
    filter; the dead zone and Coulomb friction are offsets at 200 rad/s. The same relay
    on that model from rest (``relay_test``) and the rig's record are analysed by the same
    ``relay_from_data`` (the rig's over its last 20 periods). Tolerances: Tu within one
    tick (1 ms) — a half period is a whole number of ticks and noise can move switches; Ku
    between 70 % and 105 % of the model's — noise can only widen the peak-to-peak
    a ≈ 12.7 rad/s (the largest of noisy peaks over 20 periods; 0.75 rad/s rms, 0.92 rad/s
    ADC steps), so Ku comes out low: over 300 noise realisations (the same relay offline,
    seeds 0–299) 0.72–0.95 of the model's, median 0.83 — which one a live run gets depends
    on the tick the plan starts at, so on how busy the machine is (0.78 was seen under
    load); 5 % high for an ADC step rounding the peaks down.
    Against the model's ultimate gain the sampled relay is coarse: its cycle is 14 ticks
    where the continuous phase crossover would be 11.2, so Tu is within 30 % and Ku
    within 55 % (the describing function's and the 1 kHz sampling's error, 31 % low here,
    times the noise's 0.72–0.95 above: 50–34 % low).
    """
    with connect("virtual", speed=4, seed=0) as rig:
        model = rig.board.linear_model()
        data = rig.relay_test(reference=200.0, duration=0.6, **RELAY)
    assert data.rig["relay"] == {**RELAY, "reference": 200.0}
    assert set(np.unique(data.u)) == {3.0, 9.0} and np.all(data.r == 200.0)
    # The mean of 20 periods: one period of the noisy 14-tick cycle may be 12 ticks (noise
    # moves a switch), so the mean of the default 4 can be 1.25 ms off on a busy machine.
    rig_result = relay_from_data(data, periods=20)
    assert rig_result.oscillating, rig_result.message
    bias = 200.0 / float(ct.dcgain(model))  # the model's input that holds 200 rad/s
    sim = relay_test(model, amplitude=3.0, hysteresis=3.0, bias=bias, setpoint=200.0)
    model_result = relay_from_data((sim.t, sim.y, sim.u), hysteresis=3.0)
    assert abs(rig_result.Tu - model_result.Tu) <= 1e-3 + 1e-9
    assert 0.70 <= rig_result.Ku / model_result.Ku <= 1.05
    ultimate = ultimate_gain(model)
    assert rig_result.Tu == pytest.approx(ultimate.Tu, rel=0.30)
    assert rig_result.Ku == pytest.approx(ultimate.Ku, rel=0.55)
    gains = rig_result.ziegler_nichols("PI")
    assert gains.kp > 0 and gains.ki > 0


def test_experiments_need_a_protocol_1_2_board_and_good_settings():
    """Before 1.2 the host timed the experiment: an older board gets a message naming the
    firmware to flash, before anything is sent; the rest of the link still works."""
    for minor in (0, 1):
        with connect("virtual", speed=5, minor=minor) as rig:
            assert (rig.info.major, rig.info.minor) == (1, minor)
            with pytest.raises(RigError, match=rf"relay_test needs .*1\.2.*speaks 1\.{minor}"
                                               r".*firmware/"):
                rig.relay_test(3.0, 200.0, 0.5)
            with pytest.raises(RigError, match=r"step_test needs .*1\.2.*firmware/"):
                rig.step_test(3.0, 0.1)
            assert rig.board.applied == 0.0 and rig.board.mode == p.MODE_OFF
            rig.command(p.SetVoltage(volts=0.0))
    with connect("virtual", speed=5) as rig:
        with pytest.raises(ValueError, match="amplitude must be > 0"):
            rig.relay_test(0.0, 200.0, 0.5)
        with pytest.raises(ValueError, match="hysteresis must be >= 0"):
            rig.relay_test(3.0, 200.0, 0.5, hysteresis=-1.0)
        with pytest.raises(ValueError, match="reference must be finite"):
            rig.relay_test(3.0, float("nan"), 0.5)
        with pytest.raises(RigError, match="rejected"):  # the board's own check, too
            rig.command(p.SetRelay(amplitude=-1.0, hysteresis=0.0, bias=0.0))


def test_prbs_and_auto_without_board(monkeypatch):
    with connect("virtual", speed=5) as rig:
        data = rig.prbs_test(6.0, 0.3, hold=0.02, offset=0.0, seed=1, levels=2)
    assert set(np.unique(data.u)) <= {-6.0, 6.0} and len(np.unique(data.u)) == 2
    with connect("virtual", speed=5) as rig:
        data = rig.prbs_test(1.5, 0.5, hold=0.01, offset=1.5, levels=4, seed=1)
    np.testing.assert_array_equal(np.unique(data.u), [0.0, 1.0, 2.0, 3.0])
    with connect("virtual", speed=5, minor=2) as rig:  # a 1.2 board: binary only
        with pytest.raises(RigError,
                           match=r"prbs_test needs .*1\.3.*speaks 1\.2.*levels=2, a binary one"):
            rig.prbs_test(1.5, 0.5, levels=4)
        with pytest.raises(ValueError, match="levels must be a whole number in 2 … 16"):
            rig.prbs_test(1.5, 0.5, levels=17)
        assert len(np.unique(rig.prbs_test(1.5, 0.2, hold=0.01, offset=0.0, seed=0,
                                           levels=2).u)) == 2
    from serial.tools import list_ports
    monkeypatch.setattr(list_ports, "comports", lambda: [])
    with pytest.raises(RigError, match=r"Arduino \(VID 2341\).*CH340.*FTDI"):
        connect("auto")


def test_a_live_callback_sees_every_sample_and_is_finished(tmp_path):
    """The ``live=`` hook of every experiment: called per row, then ``finish()``."""
    from labkit.rig import connect

    class Recorder:
        def __init__(self):
            self.rows, self.finished = [], False

        def __call__(self, t, u, y, r):
            self.rows.append((t, u, y, r))

        def finish(self):
            self.finished = True

    rec = Recorder()
    with connect("virtual", speed=5.0) as rig:
        data = rig.step_test(3.0, 0.3, live=rec)
    assert rec.finished
    assert len(rec.rows) == len(data)
    np.testing.assert_allclose(np.array(rec.rows)[:, 2], data.y)


# -------------------------------------------------------------- every experiment from rest
def _same_rows(a, b) -> bool:
    return all((getattr(a, c) is None and getattr(b, c) is None)
               or np.array_equal(getattr(a, c), getattr(b, c), equal_nan=True) for c in "tuyr")


def test_back_to_back_experiments_each_start_from_rest_and_record_what_offline_gives():
    """The host stops the motor and waits for it before each plan: a step started while the
    last one's motor still coasts (at 200 rad/s) records what the offline board gives from
    rest, to the bit; so does each experiment after it."""
    from labkit.rig import experiments as ex
    from labkit.rig.offline import run_offline

    runs = [ex.step(duration=0.3), ex.step(duration=0.3), ex.prbs(duration=0.5, hold=0.05),
            ex.closed_loop(labkit.controllers.PID(0.05, 1.0, 0.0, Ts=1e-3), 200.0, 0.2, pre=0.05),
            ex.relay(duration=0.3)]
    with connect("virtual") as rig:   # in real time: the motor needs its 40 ms to stop
        for experiment in runs:
            assert _same_rows(rig.run(experiment), run_offline(experiment)), experiment.kind


def test_a_heavy_rotor_is_waited_for_and_a_short_timeout_warns_and_starts_anyway():
    import dataclasses

    from labkit.models import DCMotor
    from labkit.rig import experiments as ex

    lab = DCMotor.preset("lab_pmdc_12v")
    heavy = dataclasses.replace(lab, J=50 * lab.J)      # coasts for seconds, not 40 ms
    with VirtualRig(motor=heavy, speed=5) as board, connect(board.port) as rig:
        spun = rig.run(ex.step(duration=1.0))
        assert spun.y[-1] > 50
        assert rig.wait_for_rest() > 0.5                   # s of board time, coasting
        first = rig.run(ex.step(duration=0.2))
        assert abs(first.y[0]) <= rig.rest_band            # this one started at rest
        rig.run(ex.step(duration=1.0))
        rig.rest_timeout = 0.3
        with pytest.warns(RigWarning, match=r"still turning \(\d+.*rad/s\) 0\.3 s after it "
                                            r"was stopped.*rig\.rest_timeout"):
            late = rig.run(ex.step(duration=0.2))
        assert late.y[0] > 20 and len(late) == 201         # from where it was, whole
        for name, value in (("rest_band", float("nan")), ("rest_timeout", 0.0)):
            setattr(rig, name, value)
            with pytest.raises(ValueError, match=f"wait_for_rest: rig.{name} must be"):
                rig.run(ex.step(duration=0.2))
            setattr(rig, name, getattr(type(rig), name))
        assert abs(rig.run(ex.step(duration=0.2)).y[0]) <= rig.rest_band   # still usable


def test_ctrl_c_while_waiting_for_rest_leaves_the_motor_off_and_the_rig_usable(monkeypatch):
    from labkit.rig import SampleStream
    from labkit.rig import experiments as ex

    take = SampleStream.take

    def interrupted(self, n, **kwargs):
        for i, frame in enumerate(take(self, n, **kwargs)):
            if i == 5:
                raise KeyboardInterrupt
            yield frame

    with connect("virtual", speed=5) as rig:
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(6.0)
        monkeypatch.setattr(SampleStream, "take", interrupted)
        with pytest.raises(KeyboardInterrupt):
            rig.run(ex.step(duration=0.2))
        assert eventually(lambda: rig.board.applied == 0.0 and not rig.board.streaming)
        monkeypatch.undo()
        assert len(rig.run(ex.step(duration=0.2))) == 201


def test_an_experiment_asked_for_inside_a_stream_is_refused_and_leaves_the_motor_alone():
    from labkit.rig import experiments as ex

    with connect("virtual", speed=5) as rig:
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(6.0)
        with rig.streaming() as frames:
            with pytest.raises(RigError, match="already streaming"):
                rig.run(ex.step(duration=0.2))
            assert next(frames.take(1)).u == 6.0 and rig.board.applied == 6.0
        rig.stop()


def test_state_feedback_needs_a_protocol_1_5_board_and_runs_on_one():
    """A 1.5 host asks a 1.4 board for no state feedback: the message names both versions
    and the firmware, before anything is sent."""
    from labkit.controllers import StateFeedbackLaw
    law = StateFeedbackLaw([[0.06908955, -0.0086578], [1.73156, 0.97087158]],
                           [0.3607919, 1.20544616], [0.0, 1.0], [0.35925828, 0.11748312],
                           8.894679, [-0.00822425, 0.95997668], 1e-3, u_min=-12.0, u_max=12.0)
    with connect("virtual", speed=5, minor=4) as rig:
        for call in (lambda: rig.set_state_feedback(law),
                     lambda: rig.set_mode(p.MODE_STATE_FEEDBACK)):
            with pytest.raises(RigError, match=r"state feedback needs a board with protocol "
                                               r"1\.5 or later.*speaks 1\.4.*firmware/"):
                call()
        assert rig.board.mode == p.MODE_OFF and rig.board.applied == 0.0
    with connect("virtual", speed=5) as rig:
        with pytest.raises(ValueError, match=r"runs the law at 1000 Hz, but the law's Ts"):
            rig.set_state_feedback(StateFeedbackLaw(law.Ad, law.Bd, law.C, law.K, law.ki,
                                                    law.L, 2e-3))
        rig.set_state_feedback(law)
        rig.set_reference(100.0)
        rig.set_mode(p.MODE_STATE_FEEDBACK)
        import time
        deadline = time.monotonic() + 2.0   # the board publishes its state after a tick
        while rig.board.applied == 0.0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert rig.board.mode == p.MODE_STATE_FEEDBACK and rig.board.applied > 0.0
        rig.stop()
        # The experiment: a plan the board runs, recorded and checked by the host.
        data = rig.state_feedback_test(law, 200.0, 0.5, pre=0.05)
        assert len(data) == 501 and np.all(np.abs(data.u) <= 12.0)
        assert abs(data.window(0.4, 0.51).y.mean() - 200.0) < 2.0
        assert data.rig["experiment"]["experiment"] == "state_feedback"
    with connect("virtual", speed=5, minor=4) as rig:
        with pytest.raises(RigError, match=r"state_feedback_test needs .*1\.5.*speaks 1\.4"):
            rig.state_feedback_test(law, 200.0, 0.5)
