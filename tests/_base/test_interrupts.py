"""Tests of labkit._base.interrupts: inside the block every Ctrl-C (SIGINT) calls the clean-up
at once, only the first interrupts the program, so a ``finally`` runs to its end; outside the
main thread the block runs as is."""

from __future__ import annotations

import signal
import threading

import pytest

from labkit._base.interrupts import first_interrupt_raises


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test (KeyboardInterrupt), and the one before back."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_the_first_ctrl_c_raises_and_the_second_cannot_cut_the_clean_up_short(python_sigint):
    calls, cleaned = [], []
    with pytest.raises(KeyboardInterrupt):
        with first_interrupt_raises(lambda: calls.append("stop")):
            try:
                signal.raise_signal(signal.SIGINT)          # the student's first Ctrl-C
                pytest.fail("the first Ctrl-C did not interrupt")
            finally:
                signal.raise_signal(signal.SIGINT)          # the second, during the clean-up
                cleaned.append("motor off")                 # ... which still runs to its end
    assert calls == ["stop", "stop"] and cleaned == ["motor off"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # handler restored


def test_the_handler_installed_before_is_the_one_the_first_ctrl_c_runs():
    seen = []

    def own(signum, frame):
        seen.append(signum)

    before = signal.signal(signal.SIGINT, own)
    try:
        with first_interrupt_raises(lambda: seen.append("clean-up")):
            signal.raise_signal(signal.SIGINT)
            signal.raise_signal(signal.SIGINT)
        assert seen == ["clean-up", signal.SIGINT, "clean-up"]
        assert signal.getsignal(signal.SIGINT) is own
    finally:
        signal.signal(signal.SIGINT, before)


def test_an_ignored_ctrl_c_still_calls_the_clean_up_but_raises_nothing():
    calls = []
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with first_interrupt_raises(lambda: calls.append(1)):
            signal.raise_signal(signal.SIGINT)
        assert calls == [1] and signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def test_outside_the_main_thread_the_block_runs_as_is(python_sigint):
    ran, errors = [], []

    def worker():
        try:
            with first_interrupt_raises(lambda: None):
                ran.append(signal.getsignal(signal.SIGINT))
        except BaseException as exc:  # noqa: BLE001 — reported below
            errors.append(exc)

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join(10)
    assert not errors and ran == [signal.default_int_handler]   # nothing installed


def test_an_exception_in_the_block_passes_and_the_handler_is_restored(python_sigint):
    with pytest.raises(RuntimeError, match="rig unplugged"):
        with first_interrupt_raises(lambda: None):
            raise RuntimeError("rig unplugged")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
