"""Timing shared by the benchmark scripts in tools/: medians, since the machines are noisy."""

import statistics
import time


def median_seconds(function, repeats):
    """The median wall time [s] of ``repeats`` calls of ``function()``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
