"""The virtual board's firmware run in this process, one tick after another: no link, no clock.

:func:`run_offline` gives an :class:`~labkit.rig.experiments.Experiment` to the same board
code as :class:`~labkit.rig.virtual.VirtualRig` (:class:`~labkit.rig.board.Board`: the rules of
``firmware/core/board.cpp``, the motor, the tachometer chain, the seeded noise), feeds it
the frames a host would send, runs its ticks back to back and records the samples it sends
with the host's own :class:`~labkit.rig.recording.Recording`. The result is the dataset a
host would record from that board over the link — the same columns, header and checks —
but it takes only as long as the arithmetic (20 s of 1 kHz in about 2 s on a quiet 2-core
machine), and it is the same to the bit on every run and every machine, because nothing in
it depends on the wall clock. That is how ``data/generate.py`` makes the shipped
recordings, and how the recorded source (:mod:`labkit.sources`) runs a closed loop with
gains nobody recorded.
"""

from __future__ import annotations

from ..data import Dataset
from ..errors import RigError
from . import protocol as p
from .board import Board
from .experiments import Experiment
from .recording import PlanCheck, Recording
from .virtual import VirtualRig

__all__ = ["run_offline", "OFFLINE_PORT"]

OFFLINE_PORT = "offline"
"""The ``rig["port"]`` of a recording made by :func:`run_offline`."""


class _OfflineBoard(Board):
    """The virtual board with its output kept as frames (no link, no output log).

    Every frame goes through the wire format both ways (:func:`~labkit.rig.protocol.encode`
    then :func:`~labkit.rig.protocol.decode`), so that the board sees and sends the 32-bit
    floats a link carries, exactly."""

    def __init__(self, rig: VirtualRig) -> None:
        super().__init__(rig)
        self.sent: list = []

    def _send(self, frame) -> None:
        self.sent.append(_wire(frame))

    def _log_output(self, u: float) -> None:
        pass

    def command(self, frame) -> None:
        """Handle one host frame; RigError unless the board acknowledges it with OK."""
        before = len(self.sent)
        self.handle(_wire(frame))
        acks = [f for f in self.sent[before:] if isinstance(f, p.Ack)]
        if not acks or acks[-1].status != p.ACK_OK:
            status = acks[-1].status if acks else None
            raise RigError(f"the virtual board refused {type(frame).__name__} (status "
                           f"{status}): {frame}")
        del self.sent[before:]


def _wire(frame):
    """The frame as the other end of a link decodes it (f32 floats)."""
    return p.decode(p.encode(frame))


def run_offline(experiment: Experiment, *, board: VirtualRig | None = None, path=None,
                live=None) -> Dataset:
    """Run ``experiment`` on the virtual board, offline, and return its recording.

    Parameters
    ----------
    experiment : Experiment
        What to run (:mod:`labkit.rig.experiments`).
    board : VirtualRig, optional
        The simulated board (motor, tachometer, seed, tick rate); ``VirtualRig()`` by
        default — the lab's 12 V motor, bidirectional tachometer, seed 0, 1 kHz. It is not
        started: only its settings are used. The board starts at rest for every run.
    path : path, optional
        A labkit dataset file the rows are written to as they are made.
    live : callable, optional
        Called as ``live(t, u, y, r)`` with each row.

    Returns
    -------
    Dataset
        t (s), u (V), y (rad/s), r (rad/s), with the header a host records from a rig:
        ``rig["port"]`` is ``"offline"``, ``rig["experiment"]`` the settings.

    Raises
    ------
    RigError
        If the board refuses a setting or the experiment needs a newer protocol than the
        board's ``minor``.
    ValueError
        For a setting the board's tick cannot express.
    """
    rig = board or VirtualRig()
    if (rig.major, rig.minor) < (p.PROTOCOL_MAJOR, experiment.minor):
        raise RigError(f"{experiment.name} needs protocol 1.{experiment.minor}; the virtual "
                       f"board was made to speak {rig.major}.{rig.minor}")
    tick_hz = rig.tick_hz
    plan = experiment.plan(tick_hz)
    chip = _OfflineBoard(rig)
    for frame in [*experiment.setup(), *plan.frames(), p.RunPlan()]:
        chip.command(frame)
    motor = rig.motor.name or "DCMotor"
    header = experiment.header(plan, tick_hz, {
        "port": OFFLINE_PORT, "baud": None, "protocol": f"{rig.major}.{rig.minor}",
        "board": {"name": rig.name, "motor": motor, "seed": rig.seed,
                  "tachometer": repr(rig.tachometer)}},
        f"labkit virtual rig {rig.name!r} (motor {motor!r}, seed {rig.seed}), run offline by "
        "labkit.rig.offline.run_offline: the board's ticks in sequence, no link")
    recording = Recording(plan.rows, plan.decimation / tick_hz, header, path=path, live=live)
    check = PlanCheck(plan)
    try:
        k = 0
        while chip.plan_state != p.PLAN_DONE:
            due = k / tick_hz
            chip.last_command_at = due  # a host that keeps the board alive
            chip.tick(due)
            k += 1
            for frame in chip.sent:
                if isinstance(frame, p.PlanEvent) and frame.state == p.PLAN_RUNNING:
                    recording.origin_us = frame.start_us
                elif isinstance(frame, p.Sample) and frame.flags & p.FLAG_PLAN:
                    check.see(recording.add(frame), frame)
            chip.sent.clear()
    finally:
        recording.close()
    check.raise_if_not_applied(path)
    return recording.dataset()
