"""How the closed-loop engine scales: labkit against plain numpy ZOH recursions, batch 1 → 5000,
horizon 1 s → 100 s, on 1 ms and 10 ms grids.

Task: unit-step responses (output y and controller output u) of the PMDC motor of the
data-driven paper, 1000/(s²+11s+1010), under n PID gain sets (derivative filter N = 100 rad/s),
on a 1 ms and a 10 ms grid. Side by side in one run, the calls interleaved (labkit, peer,
labkit, …) so that a busy machine slows both alike:

* **plain numpy recursion, structure of arrays** (the strongest plain-numpy peer) — what a
  student who knows the ZOH and numpy would write: the n closed loops stacked and discretised
  with ``scipy.linalg.expm`` (one batched call), then for every sample ``x = Σ_j Φ[:, j]·x[j]
  + Γ`` with the batch as the last, contiguous axis (Φ as (m, m, n), x as (m, n)), the outputs
  stored a sample per row and returned as a transposed view (no copy);
* **plain numpy recursion, einsum** — the same with the batch first and ``np.einsum`` per
  sample (2–3× slower: kept as the row the earlier version of this benchmark compared with);
* **labkit** — ``labkit.sim.closed_loop_batch`` (which also checks the inputs, computes every
  loop's poles for its stability verdict and masks divergent rows).

A second table runs a 3 Hz sine reference, whose inputs change every sample (there labkit's
engine switches to its own sample-by-sample recursion for large batches).

Prints, per cell, seconds per call (min and median of the interleaved repeats), the ratios
peer / labkit (min and median; ≥ 1 means labkit is at least as fast) and the peak memory each
allocates in the call (tracemalloc: numpy reports its arrays), with their ratio; the time
vector labkit takes is built before the call, as the reference is (the recursion takes a
sample count). Cells whose output would exceed 5·10⁷ samples per array (400 MB) are not run
and are printed as such. The largest difference between labkit's and the peer's responses is
printed (they must agree to rounding). A last table measures what a working budget as small
as the recursion's would cost the block method.

Run: ``.venv/bin/python benchmarks/bench_engine_scaling.py [--quick]`` (about 5 minutes).
"""

from __future__ import annotations

import argparse
import contextlib
import time
import tracemalloc

import numpy as np
from scipy.linalg import expm

from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import _exact, closed_loop_batch

MOTOR = DCMotor.preset("datadriven_pmdc")
TEMPLATE = PID(0, 0, 0, N=100.0)
GRIDS = (1e-3, 1e-2)
BATCHES = (1, 10, 50, 500, 5000)
HORIZONS = (1.0, 10.0, 100.0)
MAX_SAMPLES = 5e7


def discretised_loops(gains: np.ndarray, dt: float):
    """The n closed loops (plant, ∫e, filtered e) under C = kp + ki/s + kd·s/(s/N + 1), by ZOH:
    Φ (n, m, m), Γ (n, m) for the unit step, C (n, 2, m) for (y, u), and u's direct term."""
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
    aug = np.zeros((n, m + 1, m + 1))           # ZOH: expm([[A, B], [0, 0]]·dt)
    aug[:, :m, :m], aug[:, :m, m] = A * dt, B * dt
    E = expm(aug)
    return E[:, :m, :m], E[:, :m, m], C, ke


def soa_recursion(gains: np.ndarray, K: int, dt: float,
                  r: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Responses (y, u), shape (n, K), batch as the last axis, a sample at a time; to a unit
    step, or to the reference ``r`` (K,) held between samples."""
    phi, gam, C, ke = discretised_loops(gains, dt)
    P = np.ascontiguousarray(phi.transpose(1, 2, 0))    # (m, m, n)
    G = np.ascontiguousarray(gam.T)                       # (m, n)
    Cy, Cu = np.ascontiguousarray(C[:, 0].T), np.ascontiguousarray(C[:, 1].T)
    x = np.zeros_like(G)
    Y, U = np.empty((K, gains.shape[0])), np.empty((K, gains.shape[0]))
    if r is None:
        for k in range(K):
            Y[k] = (Cy * x).sum(axis=0)
            U[k] = (Cu * x).sum(axis=0) + ke
            x = (P * x).sum(axis=1) + G
    else:
        for k in range(K):
            Y[k] = (Cy * x).sum(axis=0)
            U[k] = (Cu * x).sum(axis=0) + ke * r[k]
            x = (P * x).sum(axis=1) + G * r[k]
    return Y.T, U.T


def einsum_recursion(gains: np.ndarray, K: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The same, batch first, ``np.einsum`` per sample."""
    phi, gam, C, ke = discretised_loops(gains, dt)
    Dr = np.stack([np.zeros(gains.shape[0]), ke], axis=1)
    x = np.zeros_like(gam)
    out = np.empty((gains.shape[0], 2, K))
    for k in range(K):
        out[:, :, k] = np.einsum("npm,nm->np", C, x) + Dr
        x = np.einsum("nij,nj->ni", phi, x) + gam
    return out[:, 0], out[:, 1]


def labkit_loops(gains: np.ndarray, t: np.ndarray,
                 r: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    batch = closed_loop_batch(MOTOR, TEMPLATE, gains, t, r=r)
    return batch.y, batch.u


def peak_bytes(fn) -> int:
    """The most memory ``fn()`` holds at once, its result included (tracemalloc)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def interleaved(fns: dict, repeats: int) -> dict[str, np.ndarray]:
    """Seconds per call of each function, the functions called in turn, ``repeats`` rounds."""
    for fn in fns.values():
        fn()                                        # warm-up
    seconds = {name: np.empty(repeats) for name in fns}
    for i in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            seconds[name][i] = time.perf_counter() - start
    return seconds


def measure(gains: np.ndarray, K: int, dt: float, r: np.ndarray | None = None,
            name: str = "") -> dict:
    """One cell: interleaved seconds of labkit and the SoA recursion (and, for small cells
    under the step, the einsum one), their peak memory and the largest difference."""
    t = np.arange(K) * dt                 # the caller's time grid, as the reference is
    fns = {"labkit": lambda: labkit_loops(gains, t, 1.0 if r is None else r),
           "soa": lambda: soa_recursion(gains, K, dt, r)}
    n = gains.shape[0]
    if n * K <= 5e6 and r is None:
        fns["einsum"] = lambda: einsum_recursion(gains, K, dt)
    seconds = interleaved(fns, 5 if n * K >= 5e6 else 7)  # 0.8 GB cells: page faults vary
    lab, soa = seconds["labkit"], seconds["soa"]
    memory = {name: peak_bytes(fns[name]) for name in ("labkit", "soa")}
    y_lab, _ = fns["labkit"]()
    y_soa, _ = fns["soa"]()
    ok = np.isfinite(y_lab).all(axis=1)
    return {"name": name, "lab": lab, "soa": soa, "einsum": seconds.get("einsum"),
            "min": soa.min() / lab.min(), "median": np.median(soa) / np.median(lab),
            "mem_lab": memory["labkit"], "mem_soa": memory["soa"],
            "diff": float(np.max(np.abs(y_lab[ok] - y_soa[ok]))) if ok.any() else np.nan}


def row(dt: float, n: int, horizon: float, K: int, cell: dict) -> str:
    einsum = (f"{np.median(cell['einsum']) / np.median(cell['lab']):12.1f}×"
              if cell["einsum"] is not None else f"{'—':>13}")
    return (f"{dt * 1e3:3.0f}ms {n:5d} {horizon:6.0f}s {K:7d}  {np.median(cell['lab']):8.4f} "
            f"{np.median(cell['soa']):8.4f}  {cell['min']:5.2f}/{cell['median']:5.2f}×  "
            f"{einsum}  {cell['mem_lab'] / 1e6:14.2f} {cell['mem_soa'] / 1e6:7.2f} "
            f"{cell['mem_lab'] / cell['mem_soa']:5.2f}  {cell['diff']:.1e}")


HEADER = (f"{'grid':>5} {'batch':>5} {'horizon':>7} {'samples':>7}  {'labkit s':>8} "
          f"{'SoA s':>8}  {'SoA/labkit':>12}  {'einsum/labkit':>13}  "
          f"{'peak MB labkit':>14} {'SoA':>7} {'ratio':>5}  max |Δy|")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="horizons 1 and 10 s only")
    quick = parser.parse_args().quick
    rng = np.random.default_rng(2025)
    print(__doc__.splitlines()[0])
    print("unit step (the task above):")
    print(HEADER)
    cells = []
    for dt in GRIDS:
        for horizon in HORIZONS[:2] if quick else HORIZONS:
            K = int(round(horizon / dt))
            for n in BATCHES:
                if n * K > MAX_SAMPLES:
                    print(f"{dt * 1e3:3.0f}ms {n:5d} {horizon:6.0f}s {K:7d}  not run: "
                          f"{n * K:.1e} samples per array is more than {MAX_SAMPLES:.0e}")
                    continue
                gains = rng.uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], size=(n, 3))
                cells.append(measure(gains, K, dt, name=f"{n}×{horizon:g} s@{dt * 1e3:g} ms"))
                print(row(dt, n, horizon, K, cells[-1]))
    print("a 3 Hz sine reference (inputs that change every sample: the method switches to "
          f"the recursion from {_exact._RECURSION_ROWS} loops):")
    print(HEADER)
    for n, horizon in ((10, 1.0), (50, 10.0), (500, 1.0), (500, 10.0), (5000, 1.0)):
        K = int(round(horizon / 1e-3))
        gains = rng.uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], size=(n, 3))
        r = np.sin(2 * np.pi * 3.0 * np.arange(K) * 1e-3)
        cells.append(measure(gains, K, 1e-3, r, name=f"sine {n}×{horizon:g} s"))
        print(row(1e-3, n, horizon, K, cells[-1]))
    slowest_min = min(c["min"] for c in cells)
    slowest_median = min(c["median"] for c in cells)
    above = [c for c in cells if c["mem_lab"] > c["mem_soa"]]
    excess = max((c["mem_lab"] - c["mem_soa"] for c in above), default=0.0)
    holding = [c["name"] for c in cells if c["mem_lab"] <= c["mem_soa"]]
    budget = _exact._working_floats(1) * 8
    speed = "holds" if slowest_median >= 1 else "MISSED"
    print(f"over both tables: smallest SoA/labkit ratio {slowest_min:.2f}× (min) and "
          f"{slowest_median:.2f}× (median) — goal (median ≥ 1 in every cell): {speed}")
    print(f"peak memory: labkit's no larger than the SoA recursion's in {len(holding)} of "
          f"{len(cells)} cells ({', '.join(holding) or 'none'}); in the others at most "
          f"{excess / 1e6:.2f} MB more, the engine's working arrays — within its fixed budget "
          f"({budget / 2**20:.0f} MiB) in every cell: {'holds' if excess <= budget else 'MISSED'}; "
          f"no larger in every cell: {'holds' if not above else 'MISSED'} (the table below)")
    lean_budget(rng)


LEAN_FLOATS = 60   # a row: the recursion's own peak (~96 floats a loop) less the 36 labkit keeps


@contextlib.contextmanager
def engine_set(**attributes):
    """The engine's module attributes replaced for the duration (restored whatever happens)."""
    saved = {name: getattr(_exact, name) for name in attributes}
    for name, value in attributes.items():
        setattr(_exact, name, value)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(_exact, name, value)


def lean_budget(rng: np.random.Generator) -> None:
    """What "no more memory than the recursion" would cost, in the cells where the
    recursion's working memory is a few kB, against labkit's 1 MiB budget: (a) the block
    method in a budget as small as the recursion's (60 floats a row, 300 at least) — its
    groups become a few rows and its Python calls multiply; (b) labkit's own sample-by-sample
    recursion for every input, in that budget."""
    def lean(rows: int) -> int:
        return LEAN_FLOATS * rows + 300

    variants = {"lean blocks": dict(_working_floats=lean),
                "lean recursion": dict(_working_floats=lean, _RECURSION_ROWS=0,
                                       _run_starts=lambda inputs, L, K: np.arange(-(-K // L)))}
    print(f"the same cells with the engine's budget cut to the recursion's ({LEAN_FLOATS} "
          "floats a row): SoA/labkit (median) and peak memory over the output, kB")
    print(f"{'cell':>16}  {'1 MiB blocks':>19}   " + "   ".join(f"{v:>19}" for v in variants)
          + f"   {'SoA kB':>7}")
    for n, K, dt in ((1, 1000, 1e-3), (10, 100, 1e-2), (25, 1000, 1e-3), (50, 100, 1e-2),
                     (500, 1000, 1e-3)):
        gains = rng.uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], size=(n, 3))
        output = 2 * 8 * n * K
        cells = [measure(gains, K, dt)]
        for attributes in variants.values():
            with engine_set(**attributes):
                cells.append(measure(gains, K, dt))
        print(f"{n:5d} × {K:5d} @{dt * 1e3:2.0f}ms  " + "   ".join(
            f"{c['median']:9.2f}× {(c['mem_lab'] - output) / 1e3:7.1f} kB" for c in cells)
            + f"   {(cells[0]['mem_soa'] - output) / 1e3:7.1f}")


if __name__ == "__main__":
    main()
