"""An exclusive lock on an open file, on every OS: ``fcntl.flock`` on POSIX, ``msvcrt.locking``
on Windows (where ``fcntl`` does not exist). Both are released when the file is closed or the
process dies, so a crashed holder never leaves a lock behind.
"""

from __future__ import annotations

import time
from typing import IO

__all__ = ["lock_exclusive", "try_lock_exclusive"]

try:
    import fcntl
except ModuleNotFoundError:  # Windows (tests/windows_like stands in an msvcrt for it)
    import msvcrt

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
        file.seek(0)
        while True:  # LK_LOCK gives up after 10 s; wait as long as flock does
            try:
                msvcrt.locking(file.fileno(), msvcrt.LK_NBLCK, 1)
                return
            except OSError:
                time.sleep(0.05)

    def try_lock_exclusive(file: IO) -> bool:
        """Take the lock on ``file`` if no other holder has it (released on close).

        Parameters
        ----------
        file : file object
            Open for writing or appending.

        Returns
        -------
        bool
            True if this process now holds it, False if another does.
        """
        file.seek(0)
        try:
            msvcrt.locking(file.fileno(), msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
else:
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
        fcntl.flock(file, fcntl.LOCK_EX)


    def try_lock_exclusive(file: IO) -> bool:
        """Take the lock on ``file`` if no other holder has it (released on close).

        Parameters
        ----------
        file : file object
            Open for writing or appending.

        Returns
        -------
        bool
            True if this process now holds it, False if another does.
        """
        try:
            fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True
