"""A first closed-loop simulation in a fresh process: import to result, wall clock.

What a student meets first in a script or a fresh kernel: the lab motor's speed loop under a
PI, 0.5 s on a 1 ms grid. labkit's goal is ≤ 0.5 s from interpreter start to the response,
with no python-control import when no control object is involved (python-control alone takes
about 1 s to import, scipy.signal and matplotlib with it). The peers are what a user would
type instead: python-control (``feedback`` and ``forced_response`` of the linear loop) and
scipy.signal (``lsim`` of the closed-loop polynomials). Each run is a fresh interpreter,
timed from outside (so start-up and every import count), the three interleaved round by
round so that a busy machine slows all alike.

    python benchmarks/bench_first_use.py [--rounds 9]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

_MOTOR = "R, L, J, b, K = 2.5, 1.0e-3, 5.0e-6, 1.0e-6, 0.024   # DCMotor.preset('lab_pmdc_12v')\n"

RUNS = {
    "labkit": (
        "import numpy as np\n"
        "from labkit.sim import closed_loop\n"
        "from labkit.models import DCMotor\n"
        "from labkit.controllers import PID\n"
        "t = np.arange(0.0, 0.5, 1e-3)\n"
        "y = closed_loop(DCMotor.preset('lab_pmdc_12v').linear(), PID(0.02, 1.0), t, r=100.0).y\n"
        "assert 'control' not in __import__('sys').modules\n"
        "print(float(y[-1]))\n"),
    "labkit, friction": (   # the preset itself: dead zone, friction, 12 V limit (no scipy)
        "import numpy as np\n"
        "from labkit.sim import closed_loop\n"
        "from labkit.models import DCMotor\n"
        "from labkit.controllers import PID\n"
        "t = np.arange(0.0, 0.5, 1e-3)\n"
        "y = closed_loop(DCMotor.preset('lab_pmdc_12v'), PID(0.02, 1.0, Ts=1e-3), t, r=100.0).y\n"
        "assert 'control' not in __import__('sys').modules\n"
        "print(float(y[-1]))\n"),
    "python-control": (
        "import numpy as np\nimport control as ct\n" + _MOTOR +
        "G = ct.tf([K], [L * J, R * J + L * b, R * b + K * K])\n"
        "C = ct.tf([0.02, 1.0], [1.0, 0.0])\n"
        "t = np.arange(0.0, 0.5, 1e-3)\n"
        "y = ct.forced_response(ct.feedback(C * G), t, 100.0 * np.ones_like(t)).outputs\n"
        "print(float(y[-1]))\n"),
    "scipy.signal": (
        "import numpy as np\nfrom scipy import signal\n" + _MOTOR +
        "num = np.polymul([0.02, 1.0], [K])\n"
        "den = np.polyadd(np.polymul([1.0, 0.0], [L * J, R * J + L * b, R * b + K * K]), num)\n"
        "t = np.arange(0.0, 0.5, 1e-3)\n"
        "y = signal.lsim((num, den), 100.0 * np.ones_like(t), t)[1]\n"
        "print(float(y[-1]))\n"),
}
GOAL_S = 0.5


def run_once(code: str) -> tuple[float, float]:
    """(wall seconds from start to exit, the printed final speed in rad/s) of one fresh run."""
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return time.perf_counter() - start, float(out.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=9)
    rounds = parser.parse_args().rounds
    seconds = {name: [] for name in RUNS}
    finals = {}
    for code in RUNS.values():   # one untimed round: the OS's file cache, as a user has
        run_once(code)
    for _ in range(rounds):
        for name, code in RUNS.items():
            s, finals[name] = run_once(code)
            seconds[name].append(s)
    linear = [v for name, v in finals.items() if name != "labkit, friction"]
    spread = max(linear) - min(linear)
    print(f"first closed-loop simulation in a fresh process, {rounds} interleaved rounds "
          f"(the linear loops' final speeds agree within {spread:.1e} rad/s; with friction "
          f"{finals['labkit, friction']:.1f} rad/s)")
    lab = np.array(seconds["labkit"])
    print(f"{'':16s} {'min s':>7s} {'median s':>9s}  peer ÷ labkit (min, median)")
    for name, values in seconds.items():
        v = np.array(values)
        ratio = "" if name.startswith("labkit") else (f"  {v.min() / lab.min():5.2f}×  "
                                             f"{np.median(v) / np.median(lab):5.2f}×")
        print(f"{name:16s} {v.min():7.3f} {np.median(v):9.3f}{ratio}")
    for name in ("labkit", "labkit, friction"):
        median = float(np.median(seconds[name]))
        verdict = "holds" if median <= GOAL_S else "MISSED"
        print(f"goal: {name}'s median ≤ {GOAL_S} s — {verdict} ({median:.3f} s)")


if __name__ == "__main__":
    main()
