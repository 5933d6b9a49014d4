"""Ctrl-C that cannot cut a clean-up short.

A student presses Ctrl-C twice: the first must start the clean-up (stop the motor, kill the
sandboxes) and interrupt the program; the second must not interrupt that clean-up halfway.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator

__all__ = ["first_interrupt_raises"]


@contextlib.contextmanager
def first_interrupt_raises(on_interrupt: Callable[[], None]) -> Iterator[None]:
    """Within the block, every SIGINT calls ``on_interrupt`` at once; the first also raises
    KeyboardInterrupt (or runs the handler that was installed), later ones are held back, so
    a clean-up in the block (a ``finally``) runs to its end.

    ``on_interrupt`` runs in the signal handler: it must be quick and safe to call twice.
    Outside the main thread (signals reach only the main thread) the block runs as is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    pressed = 0

    def on_signal(signum, frame):
        nonlocal pressed
        pressed += 1
        on_interrupt()
        if pressed == 1:
            if callable(previous):
                previous(signum, frame)
            elif previous != signal.SIG_IGN:
                raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGINT, on_signal)
    except ValueError:  # not the main interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
