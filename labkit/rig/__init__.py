"""labkit.rig — the lab rig over USB serial, or a simulated one on a local socket.

>>> with labkit.rig.connect("virtual") as rig:            # doctest: +SKIP
...     data = rig.step_test(6.0, 0.5, path="step.csv")
...     relay = rig.relay_test(2.0, 200.0, 1.0, hysteresis=2.0, bias=6.0)
...     with rig.streaming() as frames:                    # the raw 1 kHz stream
...         first = list(frames.take(100))

Every experiment is an :class:`~labkit.rig.experiments.Experiment` (``rig.run(experiment)``;
the ``*_test`` methods build one, with the builders' settings and defaults);
:func:`labkit.rig.offline.run_offline` runs the same one on the virtual board in this
process, tick after tick. The wire protocol is
``firmware/PROTOCOL.md`` (:mod:`labkit.rig.protocol`); the simulated board is
:class:`labkit.rig.virtual.VirtualRig` (the firmware twin :class:`labkit.rig.board.Board` in
a process of its own, :mod:`labkit.rig.board_server`), the same on Windows, macOS and Linux.
Most notebooks reach the rig through :func:`labkit.sources.source`.
"""

from ._host import USB_IDS, Rig, SampleStream, connect, find_port

__all__ = ["connect", "find_port", "Rig", "SampleStream", "USB_IDS"]
