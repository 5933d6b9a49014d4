"""Loading a long recording: a 200 MB labkit dataset, time and peak memory.

A 1 kHz recording of an hour is 3.6 million rows, about 200 MB of CSV. ``labkit.data.load``
checks every line (value counts, numbers, uniform time) and names the line of the first
problem; the peer is what a user would type instead, ``pandas.read_csv`` with
``comment="#"`` (which checks nothing: a stray value in one line shifts every column).
Each load runs in a fresh process, so peak memory (ru_maxrss) is its own; the aim is
≤ 20 s and ≤ 1.5 GB for labkit.

    python benchmarks/bench_dataset_load.py [--megabytes 200]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from labkit.data import DatasetWriter

_MEASURE = """
import json, resource, sys, time
t0 = time.perf_counter()
if sys.argv[1] == "labkit":
    from labkit.data import load
    n = len(load(sys.argv[2]))
else:
    import pandas as pd
    n = len(pd.read_csv(sys.argv[2], comment="#"))
seconds = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"rows": n, "seconds": seconds, "peak_bytes": peak}))
"""


def make_recording(path: Path, megabytes: float) -> int:
    """A recording like the rig's (t, u, y, r at 1 kHz, lost samples as nan) of about
    ``megabytes`` MB; returns its rows."""
    rng = np.random.default_rng(0)
    header = {"labkit-dataset": 1, "name": "long", "description": "benchmark",
              "sample_time": 1e-3, "units": {"t": "s", "u": "V", "y": "rad/s", "r": "rad/s"}}
    rows, block = 0, 100_000
    with DatasetWriter(path, ["t", "u", "y", "r"], header) as writer:
        while path.stat().st_size < megabytes * 1e6:
            k = np.arange(rows, rows + block)
            u = np.where(rng.random(block) < 0.5, 3.0, 9.0)
            y = 200 + 20 * rng.standard_normal(block)
            y[rng.random(block) < 1e-4] = np.nan
            writer.write_block(np.column_stack([k * 1e-3, u, y, np.full(block, 200.0)]))
            rows += block
    return rows


def measure(kind: str, path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _MEASURE, kind, str(path)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=200.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="labkit-bench-") as folder:
        path = Path(folder) / "long.csv"
        t0 = time.perf_counter()
        rows = make_recording(path, args.megabytes)
        size = path.stat().st_size
        print(f"recording: {rows} rows, {size / 1e6:.0f} MB (written in "
              f"{time.perf_counter() - t0:.1f} s)")
        results = {kind: measure(kind, path) for kind in ("labkit", "pandas")}
    for kind, r in results.items():
        print(f"  {kind:7s} {r['seconds']:6.2f} s   peak {r['peak_bytes'] / 2**30:5.2f} GiB   "
              f"{r['rows']} rows")
    lk, pd_ = results["labkit"], results["pandas"]
    print(f"labkit / pandas.read_csv: time ×{lk['seconds'] / pd_['seconds']:.2f}, "
          f"peak memory ×{lk['peak_bytes'] / pd_['peak_bytes']:.2f}")
    ok = lk["seconds"] <= 20 and lk["peak_bytes"] <= 1.5 * 2**30
    print(f"aim ≤ 20 s and ≤ 1.5 GiB: {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
