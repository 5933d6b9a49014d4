"""Tests of labkit._base.filelock: one holder at a time, released when the file is closed, on
POSIX (flock) and in the Windows branch (msvcrt, retried until it is free). The Windows branch
against a second process is tests/system/test_portable_imports.py's."""

from __future__ import annotations

import threading

import pytest

from conftest import eventually
from labkit._base import filelock
from labkit._base.filelock import lock_exclusive

fcntl = pytest.importorskip("fcntl", reason="flock is POSIX's")


def _free(path) -> bool:
    """Whether another open file description could take the lock now (without waiting)."""
    with open(path, "a") as other:
        try:
            fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True


def test_the_lock_is_exclusive_until_its_file_is_closed(tmp_path):
    path = tmp_path / "rig.lock"
    holder = open(path, "a")
    lock_exclusive(holder)
    assert not _free(path)
    holder.close()
    assert _free(path)


def test_a_second_holder_waits_for_the_first_and_then_gets_it(tmp_path):
    path = tmp_path / "rig.lock"
    got = threading.Event()
    first = open(path, "a")
    lock_exclusive(first)

    def second():
        with open(path, "a") as f:
            lock_exclusive(f)
            got.set()

    waiter = threading.Thread(target=second, daemon=True)
    waiter.start()
    try:
        assert not got.wait(0.1)           # cannot have it while the first holds it
    finally:
        first.close()
    assert eventually(got.is_set)
    waiter.join(5)


class _Msvcrt:
    """msvcrt.locking stand-in: busy ``busy`` times, then granted."""

    LK_NBLCK = 2

    def __init__(self, busy: int):
        self.busy, self.calls = busy, []

    def locking(self, fd, mode, nbytes):
        self.calls.append((fd, mode, nbytes))
        if len(self.calls) <= self.busy:
            raise OSError(36, "Resource deadlock avoided")


def test_the_windows_branch_locks_the_first_byte_and_retries_until_it_is_free(tmp_path,
                                                                             monkeypatch):
    fake, naps = _Msvcrt(busy=3), []
    monkeypatch.setattr(filelock, "fcntl", None)
    monkeypatch.setattr(filelock, "msvcrt", fake, raising=False)
    monkeypatch.setattr(filelock.time, "sleep", naps.append)
    with open(tmp_path / "rig.lock", "a+") as f:
        f.write("x")
        lock_exclusive(f)
        assert f.tell() == 0                                  # byte 0 is the one locked
        assert fake.calls == [(f.fileno(), _Msvcrt.LK_NBLCK, 1)] * 4
    assert naps == [0.05] * 3                                 # waited, never gave up
