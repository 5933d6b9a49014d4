"""A Windows-like CPython, for tests: on ``PYTHONPATH``, this runs at every interpreter start.

It makes a Linux CPython refuse what Windows lacks, so that labkit code which would fail on a
student's Windows laptop fails here too (``../shared/notes/portability.md``):

- labkit cannot import the POSIX-only modules (``fcntl``, ``termios``, ``tty``, ``pty``,
  ``resource``, ``grp``, ``pwd``): ``import fcntl`` in a ``labkit`` module (or in a notebook
  cell, ``__main__``) raises ModuleNotFoundError. Other packages keep theirs: on Windows they
  take their own Windows paths (pyserial's ``serialwin32``), which a Linux CPython cannot;
- ``os`` has no ``fork``, ``forkpty``, ``openpty``, ``setsid``, ``killpg``, …, for everyone;
- multiprocessing starts its processes by ``spawn``, Windows' only method;
- ``import msvcrt`` in labkit gives a stand-in of Windows' file locks (``msvcrt.locking``,
  made of ``fcntl.lockf``), so labkit's Windows branch of a lock runs here.

What it cannot imitate (designed for on paper): ``select`` on sockets only, no SIGKILL,
one process per COM port, path separators and case-insensitive names. ``LABKIT_WINDOWS_LIKE``
is set to 1 for the processes it reaches, so a test can tell.
"""

import builtins
import importlib
import os
import sys

BLOCKED_MODULES = frozenset(("fcntl", "termios", "tty", "pty", "resource", "grp", "pwd"))
REMOVED_OS_FUNCTIONS = ("fork", "forkpty", "openpty", "setsid", "killpg", "getpgid",
                        "setpgrp", "wait3", "wait4")
CHECKED_IMPORTERS = ("labkit", "__main__")  # module names whose imports are refused


def _checked(importer):
    return importer is not None and \
        any(importer == p or importer.startswith(p + ".") for p in CHECKED_IMPORTERS)


def _refused(name, importer):
    return name.partition(".")[0] in BLOCKED_MODULES and _checked(importer)


def _error(name, importer):
    return ModuleNotFoundError(f"No module named {name!r} (a Windows-like Python: "
                               f"{importer} may not import a POSIX-only module)", name=name)


_import = builtins.__import__
_import_module = importlib.import_module


def _checked_import(name, globals=None, locals=None, fromlist=(), level=0):
    importer = (globals or {}).get("__name__")
    if level == 0 and _refused(name, importer):
        raise _error(name, importer)
    if level == 0 and name == "msvcrt" and _checked(importer):
        return _Msvcrt  # for labkit only: the standard library would take this for Windows
    return _import(name, globals, locals, fromlist, level)


def _checked_import_module(name, package=None):
    importer = sys._getframe(1).f_globals.get("__name__")
    if _refused(name, importer):
        raise _error(name, importer)
    return _import_module(name, package)


builtins.__import__ = _checked_import
importlib.import_module = _checked_import_module
for _name in REMOVED_OS_FUNCTIONS:
    if hasattr(os, _name):
        delattr(os, _name)
os.environ["LABKIT_WINDOWS_LIKE"] = "1"

import multiprocessing  # noqa: E402 — after the above, so its children get the same

multiprocessing.set_start_method("spawn", force=True)


class _Msvcrt:
    """The part of Windows' ``msvcrt`` that labkit uses (``locking``), made of ``fcntl.lockf``
    here, so that labkit's Windows branch runs (``import msvcrt`` in labkit gives it):
    byte-range locks of ``nbytes`` from the current position, released on close or at the
    process's end, as on Windows."""

    LK_UNLCK, LK_LOCK, LK_NBLCK, LK_RLCK, LK_NBRLCK = 0, 1, 2, 3, 4

    @staticmethod
    def locking(fd, mode, nbytes):
        import fcntl

        start = os.lseek(fd, 0, os.SEEK_CUR)
        if mode == _Msvcrt.LK_UNLCK:
            fcntl.lockf(fd, fcntl.LOCK_UN, nbytes, start)
        elif mode in (_Msvcrt.LK_NBLCK, _Msvcrt.LK_NBRLCK):
            try:
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB, nbytes, start)
            except BlockingIOError:
                raise PermissionError(13, "Permission denied") from None  # as msvcrt's
        else:
            fcntl.lockf(fd, fcntl.LOCK_EX, nbytes, start)


# Only labkit (and notebook cells) find it: in sys.modules, the standard library's own probes
# (``subprocess``, ``getpass``: ``try: import msvcrt``) would take this for Windows.
