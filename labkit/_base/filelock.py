"""An exclusive lock on an open file, on every OS: ``fcntl.flock`` on POSIX, ``msvcrt.locking``
on Windows (where ``fcntl`` does not exist). Both are released when the file is closed or the
process dies, so a crashed holder never leaves a lock behind.
"""

from __future__ import annotations

import time
from typing import IO

__all__ = ["lock_exclusive"]

try:
    import fcntl
except ModuleNotFoundError:  # Windows (tests/windows_like stands in an msvcrt for it)
    import msvcrt

    fcntl = None


def lock_exclusive(file: IO) -> None:
    """Block until this process holds the lock on ``file`` (released on close).

    Parameters
    ----------
    file : file object
        Open for writing or appending.

    Returns
    -------
    None
    """
    if fcntl is not None:
        fcntl.flock(file, fcntl.LOCK_EX)
        return
    file.seek(0)
    while True:  # msvcrt's LK_LOCK gives up after 10 s; wait as long as flock does
        try:
            msvcrt.locking(file.fileno(), msvcrt.LK_NBLCK, 1)
            return
        except OSError:
            time.sleep(0.05)
