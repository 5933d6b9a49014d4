"""The issue's 60 s soak: 1 kHz streaming for 60 s with zero lost frames, against the
VirtualRig and the host-built firmware (``connect("firmware")``) at once.

The two boards stream side by side, each to its own :class:`labkit.rig.Rig` in its own
thread, so the two minutes of streaming cost one minute of wall time. Nothing here is
timed: the assertions are on what arrived — every one of the 60 001 samples of 60 s
(both ends included), none lost by sequence number, none rejected, and board times
exactly 1000 µs apart.

Robust to a loaded CI machine without weakening that: neither board drops a frame when
the host stalls (their transmit buffers hold about 40 s of frames, the pty holds more,
and a board that falls behind replays its ticks rather than skipping them), the host's
frame queue is unbounded, and a frame may take up to 10 s to come before the test gives
up. The board-side drop path is tested in firmware/test (a 64-byte buffer).
"""

from __future__ import annotations

import shutil
import threading

import numpy as np
import pytest

from labkit.rig import connect

# A long run: make test-all (and CI), not make test.
pytestmark = pytest.mark.long

SECONDS = 60
TICK_HZ = 1000
N = SECONDS * TICK_HZ + 1


def _soak(port: str, results: dict) -> None:
    """Stream N samples from a fresh board on ``port``; store what came, or the error."""
    try:
        with connect(port) as rig:
            with rig.streaming(decimation=1) as frames:
                times = np.fromiter((f.time_us for f in frames.take(N, timeout=10.0)),
                                    dtype=np.int64, count=N)
            results[port] = {"times": times, "lost": frames.lost,
                             "rejected": frames.rejected, "tick_hz": rig.tick_hz}
    except BaseException as exc:  # noqa: BLE001 — reported by the test thread below
        results[port] = exc


@pytest.mark.skipif(shutil.which("g++") is None or shutil.which("make") is None,
                    reason="the firmware board needs g++ and make to build")
def test_one_khz_for_60_s_loses_nothing_on_virtual_and_firmware_boards():
    from labkit.rig.firmware import build

    build()  # before the clock starts, so both soaks run side by side
    results: dict = {}
    threads = [threading.Thread(target=_soak, args=(port, results), name=f"soak-{port}")
               for port in ("virtual", "firmware")]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for port in ("virtual", "firmware"):
        got = results[port]
        if isinstance(got, BaseException):
            raise AssertionError(f"the {port} soak failed: {got}") from got
        assert got["tick_hz"] == TICK_HZ
        times = got["times"]
        assert times.size == N, f"{port}: {times.size} samples"
        assert got["lost"] == 0 and got["rejected"] == 0, f"{port}: {got}"
        gaps = np.diff(times) % (1 << 32)  # the board clock wraps at 2**32 µs
        assert np.all(gaps == 1000), f"{port}: gaps {np.unique(gaps)} µs"
