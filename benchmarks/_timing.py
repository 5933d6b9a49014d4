"""Shared timing helper for the benchmarks: median and 95th percentile of repeats."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def timed(fn: Callable[[], object], repeats: int = 20, warmup: int = 2) -> np.ndarray:
    """Seconds per call of ``fn`` over ``repeats`` calls, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - start
    return out


def summary(seconds: np.ndarray) -> str:
    """'median / p95' in milliseconds."""
    median, p95 = np.median(seconds) * 1e3, np.percentile(seconds, 95) * 1e3
    return f"{median:8.2f} ms median, {p95:8.2f} ms p95"
