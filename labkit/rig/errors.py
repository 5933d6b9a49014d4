"""The rig's errors and warning, shared by the host, the recording and the offline board."""

from __future__ import annotations

from . import protocol as p

__all__ = ["RigError", "RigWarning", "FIRMWARE_HINT"]

FIRMWARE_HINT = ("flash the labkit firmware in firmware/ of this repository "
                 f"(protocol {p.PROTOCOL_MAJOR}.x)")


class RigError(RuntimeError):
    """The rig cannot be used: not found, wrong firmware, refused command, unplugged."""


class RigWarning(UserWarning):
    """The link misbehaved but the recording was kept (e.g. samples lost on the way)."""
