"""Batched closed-loop simulation vs what a student would write with python-control / scipy.

Task: the unit-step response of 1000/(s²+11s+1010) (the PMDC motor of the
data-driven paper) under 50 different PID gain sets (derivative filter
N = 100 rad/s), 1000 samples at 10 ms — one generation of the GA of
notebook 05. Peers, in one run:

* ``control.forced_response`` on ``control.feedback(C*G, 1)``, looped over the 50;
* ``scipy.signal.lsim`` on the same closed loops, looped;
* ``labkit.sim.closed_loop_batch`` (all 50 at once).

Prints wall time per call (median and p95 of repeats), the speed ratio, and the
largest difference between labkit's and python-control's responses.
Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_batch_sim.py``.
"""

from __future__ import annotations

import control as ct
import numpy as np
from _timing import summary, timed
from scipy import signal

from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import closed_loop_batch

motor = DCMotor.preset("datadriven_pmdc")
G = motor.speed_tf()
t = np.arange(1000) * 0.01
rng = np.random.default_rng(2025)
gains = rng.uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], size=(50, 3))
template = PID(0, 0, 0, N=100.0)
step = np.ones_like(t)


def with_python_control():
    return [ct.forced_response(ct.feedback(template.with_gains(*g).tf() * G, 1), t, step).outputs
            for g in gains]


def with_scipy_lsim():
    out = []
    for g in gains:
        loop = ct.feedback(template.with_gains(*g).tf() * G, 1)
        out.append(signal.lsim((loop.num[0][0], loop.den[0][0]), step, t)[1])
    return out


def with_labkit():
    return closed_loop_batch(motor, template, gains, t)


def main() -> None:
    reference = np.array(with_python_control())
    batch = with_labkit()
    worst = np.max(np.abs(batch.y - reference))
    results = {
        "python-control forced_response ×50": timed(with_python_control, repeats=5, warmup=1),
        "scipy.signal.lsim ×50": timed(with_scipy_lsim, repeats=5, warmup=1),
        "labkit closed_loop_batch (50 at once)": timed(with_labkit, repeats=50),
    }
    print(__doc__.splitlines()[0])
    print(f"50 gain sets × {t.size} samples; all stable: {bool(batch.stable.all())}; "
          f"max |labkit − python-control| = {worst:.2e}")
    for name, secs in results.items():
        print(f"  {name:40s} {summary(secs)}")
    ours = np.median(results["labkit closed_loop_batch (50 at once)"])
    for name, secs in results.items():
        if not name.startswith("labkit"):
            print(f"  labkit is {np.median(secs) / ours:6.1f}× faster than {name}")
    print(f"  aim: at least 50× faster than python-control and a few ms for all 50 "
          f"(measured {ours * 1e3:.2f} ms)")


if __name__ == "__main__":
    main()
