"""Timing for the benchmarks: the median of repeated calls and the memory-bandwidth floor
measured on the spot (a large NumPy copy). Shared by ``rif bench gpu``, ``rif bench viewer``
and ``rif bench report``."""

from __future__ import annotations

import statistics
import time

import numpy as np

COPY_BYTES = 256 * 2**20  # the bandwidth probe: large against every cache level
COPY_REPEATS = 7


def median_ms(step, frames: int, warmup: int) -> float:
    """Median milliseconds of ``frames`` calls of ``step`` after ``warmup`` untimed calls."""
    for _ in range(warmup):
        step()
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def copy_bandwidth() -> float:
    """Bytes per second of a large NumPy copy (read + write counted), median of runs."""
    src = np.ones(COPY_BYTES // 4, np.float32)
    dst = np.empty_like(src)
    np.copyto(dst, src)  # fault the pages in
    times = []
    for _ in range(COPY_REPEATS):
        t = time.perf_counter()
        np.copyto(dst, src)
        times.append(time.perf_counter() - t)
    return 2 * src.nbytes / statistics.median(times)
