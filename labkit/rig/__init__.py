"""labkit.rig — the lab rig over USB serial, or a simulated one behind a pty.

>>> with labkit.rig.connect("virtual") as rig:            # doctest: +SKIP
...     data = rig.step_test(6.0, 0.5, path="step.csv")

The wire protocol is ``firmware/PROTOCOL.md`` (:mod:`labkit.rig.protocol`); the simulated
board is :class:`labkit.rig.virtual.VirtualRig`.
"""

from .host import USB_IDS, Rig, RigError, connect, find_port
from .protocol import ProtocolError
from .virtual import VirtualRig

__all__ = ["connect", "find_port", "Rig", "RigError", "ProtocolError", "VirtualRig", "USB_IDS"]
