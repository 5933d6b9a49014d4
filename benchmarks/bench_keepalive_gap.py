"""The keep-alive's longest PING gap while the host draws a large matplotlib figure.

The keep-alive thread (:class:`labkit.rig.keepalive.KeepAliveThread`, Windows and macOS)
shares the host's interpreter: C code that holds the GIL holds its PINGs back, and a gap over
the board's 200 ms watchdog stops the experiment. This connects to the virtual rig, turns
the motor on (the keep-alive pings every 25 ms), draws and saves a figure with Agg —
``--points`` points in lines plus a ``--pixels``² image, at ``--pixels`` pixels square —
``--repeats`` times, and prints each draw's time, the longest PING gap and whether the
board's watchdog fired; then records notebook 09's step (6 V, 1 s) with its
:class:`~labkit.widgets.LivePlot` ``--repeats`` times, with the same
numbers. On Linux the keep-alive is a process of its own; run it in the
Windows-like Python to measure the thread::

    PYTHONPATH=tests/windows_like:. .venv/bin/python benchmarks/bench_keepalive_gap.py
"""

from __future__ import annotations

import argparse
import io
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_200_000)
    parser.add_argument("--pixels", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from labkit.rig import connect
    from labkit.rig import protocol as p

    rng = np.random.default_rng(0)
    x = np.linspace(0, 1, args.points // 4)
    image = rng.random((args.pixels, args.pixels))
    with connect("virtual") as rig:
        keepalive = rig._keepalive
        rig.set_mode(p.MODE_OPEN_LOOP)
        rig.set_voltage(1.0)
        time.sleep(0.5)
        print(f"keep-alive: {type(keepalive).__name__}, every {keepalive.period * 1e3:g} ms")
        for run in range(args.repeats):
            if hasattr(keepalive, "longest_gap"):
                keepalive.longest_gap = 0.0
            rig.clear_watchdog()  # a trip in the last draw latched it: on again
            rig.set_mode(p.MODE_OPEN_LOOP)
            rig.set_voltage(1.0)
            tripped_before = rig.board.watchdog_tripped_at
            start = time.perf_counter()
            fig, (left, right) = plt.subplots(1, 2, figsize=(args.pixels / 100,) * 2, dpi=100)
            for k in range(4):
                left.plot(x, np.sin(2 * np.pi * (k + 1) * x) + rng.normal(0, 0.1, x.size))
            right.imshow(image)
            fig.savefig(io.BytesIO(), format="png")
            plt.close(fig)
            drawn = time.perf_counter() - start
            time.sleep(0.1)  # a PING after the draw closes its gap
            gap = getattr(keepalive, "longest_gap", None)
            print(f"draw {run}: {drawn * 1e3:.0f} ms; longest PING gap "
                  f"{'n/a (a process)' if gap is None else f'{gap * 1e3:.1f} ms'}; "
                  f"watchdog fired: {rig.board.watchdog_tripped_at != tripped_before}")
        rig.stop()
        from labkit.widgets import LivePlot

        for run in range(args.repeats):
            if hasattr(keepalive, "longest_gap"):
                keepalive.longest_gap = 0.0
            live = LivePlot(1.0)
            try:
                rig.step_test(6.0, 1.0, live=live)
                outcome = "recorded"
            except Exception as exc:  # noqa: BLE001 — a measurement: say what happened
                outcome = f"stopped: {exc}"
            gap = getattr(rig._keepalive, "longest_gap", None)
            print(f"LivePlot step {run}: {live.draws} draws; longest PING gap "
                  f"{'n/a (a process)' if gap is None else f'{gap * 1e3:.1f} ms'}; {outcome}")


if __name__ == "__main__":
    main()
