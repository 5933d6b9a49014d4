"""The rig link to the virtual board: sustained frame rate and host CPU.

The board is labkit's VirtualRig in a separate process (so the host's CPU time is the
host's alone), speaking the real protocol over a local TCP socket (pyserial's
``socket://``); the host is labkit.rig's Rig, the same code that drives a real Arduino. Two runs:

* **1 kHz** — the board's real-time tick, as in a lab: frames per second received, frames
  lost (by sequence number) and rejected (bad CRC/COBS), host CPU as a share of one core;
* **flat out** — the board simulated as fast as it can (`speed` 50). The simulated board,
  not the host, is the limit there (about 10 000 frames/s); the host's CPU share at that
  rate is the number to read.

``--seconds 60`` makes the first run the issue's 60 s soak (default 10 s here); the test
suite runs that soak too (tests/system/test_rig_soak.py, virtual and firmware boards at once).
Peers: a text-line protocol cannot even carry 1 kHz at 115200 or 250000 baud (see
shared/notes/rig-link.md); this measures what labkit's binary frames need of the host.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import time

from labkit.rig import connect


def _board(speed: float, ports, stop) -> None:
    from labkit.rig.virtual import VirtualRig

    with VirtualRig(speed=speed, seed=0) as board:
        ports.put(board.port)
        stop.wait()


def _cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_SELF)
    return use.ru_utime + use.ru_stime


def run(speed: float, seconds: float) -> dict:
    ctx = mp.get_context("spawn")
    ports, stop = ctx.Queue(), ctx.Event()
    board = ctx.Process(target=_board, args=(speed, ports, stop), daemon=True)
    board.start()
    try:
        with connect(ports.get(timeout=30)) as rig:
            rig.set_voltage(6.0)
            rig.set_mode(1)
            n = int(seconds * rig.tick_hz * speed)
            with rig.streaming(decimation=1) as frames:  # the raw stream, not a recording
                wall0, cpu0 = time.perf_counter(), _cpu()
                received = sum(1 for _ in frames.take(n, timeout=5.0))
                wall, cpu = time.perf_counter() - wall0, _cpu() - cpu0
            return {"frames": received, "rate": received / wall, "lost": frames.lost,
                    "rejected": frames.rejected, "cpu": 100 * cpu / wall, "wall": wall}
    finally:
        stop.set()
        board.join(timeout=10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    print(__doc__.splitlines()[0])
    for label, speed, seconds in (("1 kHz (real time)", 1.0, args.seconds),
                                  ("flat out (speed 50)", 50.0, 2.0)):
        r = run(speed, seconds)
        print(f"  {label:22s} {r['frames']:7d} frames in {r['wall']:6.2f} s = "
              f"{r['rate']:8.0f} frames/s; lost {r['lost']}, rejected {r['rejected']}; "
              f"host CPU {r['cpu']:5.1f} % of a core")


if __name__ == "__main__":
    main()
