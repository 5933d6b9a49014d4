"""How the closed-loop engine scales: labkit against a plain numpy ZOH recursion, batch 1 → 5000,
horizon 1 s → 100 s.

Task: unit-step responses (output y and controller output u) of the PMDC motor of the
data-driven paper, 1000/(s²+11s+1010), under n PID gain sets (derivative filter N = 100 rad/s),
on a 1 ms grid. Side by side in one run:

* **plain numpy recursion** — what a student who knows the ZOH would write: the n closed loops
  stacked, discretised with ``scipy.linalg.expm`` (one batched call), then
  ``x = Φx + Γr`` for every sample with ``np.einsum`` over the batch;
* **labkit** — ``labkit.sim.closed_loop_batch`` (which also checks the inputs, computes every
  loop's poles for its stability verdict and masks divergent rows).

Prints seconds per call (median of repeats) and the ratio plain / labkit for every cell; the
issue's bar is a ratio >= 1 in every cell. Cells whose output would exceed 5·10⁷ samples per
array (400 MB) are not run and are printed as such. The largest difference between the two
responses is printed too (they must agree to rounding).

Run: ``.venv/bin/python benchmarks/bench_engine_scaling.py`` (about 2 minutes).
"""

from __future__ import annotations

import numpy as np
from _timing import timed
from scipy.linalg import expm

from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import closed_loop_batch

MOTOR = DCMotor.preset("datadriven_pmdc")
TEMPLATE = PID(0, 0, 0, N=100.0)
DT = 1e-3
BATCHES = (1, 10, 50, 500, 5000)
HORIZONS = (1.0, 10.0, 100.0)
MAX_SAMPLES = 5e7


def plain_recursion(gains: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray]:
    """Step responses (y, u), shape (n, K), by stacking the loops and stepping them."""
    sys = MOTOR.ss()
    a, b, c = np.asarray(sys.A), np.asarray(sys.B)[:, :1], np.asarray(sys.C)
    n, nx, big_n = gains.shape[0], a.shape[0], TEMPLATE.N
    kp, ki, kd = gains.T
    ke = kp + kd * big_n
    m = nx + 2                                   # plant, ∫e, filtered e
    A = np.zeros((n, m, m))
    A[:, :nx, :nx] = a - (b @ c)[None] * ke[:, None, None]
    A[:, :nx, nx] = b[:, 0] * ki[:, None]
    A[:, :nx, nx + 1] = -b[:, 0] * (kd * big_n)[:, None]
    A[:, nx, :nx] = -c[0]
    A[:, nx + 1, :nx] = -big_n * c[0]
    A[:, nx + 1, nx + 1] = -big_n
    B = np.zeros((n, m))
    B[:, :nx] = b[:, 0] * ke[:, None]
    B[:, nx], B[:, nx + 1] = 1.0, big_n
    C = np.zeros((n, 2, m))
    C[:, 0, :nx] = c[0]
    C[:, 1, :nx] = -ke[:, None] * c[0]
    C[:, 1, nx], C[:, 1, nx + 1] = ki, -kd * big_n
    Dr = np.stack([np.zeros(n), ke], axis=1)
    aug = np.zeros((n, m + 1, m + 1))           # ZOH: expm([[A, B], [0, 0]]·dt)
    aug[:, :m, :m], aug[:, :m, m] = A * DT, B * DT
    E = expm(aug)
    phi, gam = E[:, :m, :m], E[:, :m, m]
    x = np.zeros((n, m))
    out = np.empty((n, 2, K))
    for k in range(K):
        out[:, :, k] = np.einsum("npm,nm->np", C, x) + Dr
        x = np.einsum("nij,nj->ni", phi, x) + gam
    return out[:, 0], out[:, 1]


def main() -> None:
    rng = np.random.default_rng(2025)
    print(__doc__.splitlines()[0])
    print(f"{'batch':>6} {'horizon':>8} {'samples':>8}  {'plain (s)':>10} {'labkit (s)':>10} "
          f"{'plain/labkit':>12}  max |Δy|")
    worst_ratio = np.inf
    for horizon in HORIZONS:
        K = int(round(horizon / DT))
        t = np.arange(K) * DT
        for n in BATCHES:
            if n * K > MAX_SAMPLES:
                print(f"{n:6d} {horizon:7.0f}s {K:8d}  not run: {n * K:.1e} samples per array "
                      f"is more than {MAX_SAMPLES:.0e}")
                continue
            gains = rng.uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], size=(n, 3))
            repeats = 3 if n * K >= 5e6 else 7
            ours = timed(lambda g=gains, t=t: closed_loop_batch(MOTOR, TEMPLATE, g, t),
                         repeats=repeats, warmup=1)
            plain = timed(lambda g=gains, k=K: plain_recursion(g, k), repeats=repeats, warmup=1)
            batch = closed_loop_batch(MOTOR, TEMPLATE, gains, t)
            y_plain, _ = plain_recursion(gains, K)
            ok = batch.stable
            diff = float(np.max(np.abs(batch.y[ok] - y_plain[ok]))) if ok.any() else np.nan
            ratio = np.median(plain) / np.median(ours)
            worst_ratio = min(worst_ratio, ratio)
            print(f"{n:6d} {horizon:7.0f}s {K:8d}  {np.median(plain):10.4f} "
                  f"{np.median(ours):10.4f} {ratio:11.1f}×  {diff:.1e}")
    verdict = "at least as fast everywhere" if worst_ratio >= 1 else "SLOWER somewhere"
    print(f"smallest ratio plain/labkit over the grid: {worst_ratio:.2f}× (labkit {verdict})")


if __name__ == "__main__":
    main()
