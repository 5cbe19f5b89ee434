"""Timing shared by the benchmark scripts in tools/: medians, since the machines are noisy."""

import dataclasses
import statistics
import time


def run_times(function, repeats, warmup=0, clock=time.perf_counter):
    """The times [s] of ``repeats`` calls of ``function()`` after ``warmup`` calls left
    out, on ``clock`` (wall time; time.process_time: this process's CPU time)."""
    for _ in range(warmup):
        function()
    times = []
    for _ in range(repeats):
        start = clock()
        function()
        times.append(clock() - start)
    return times


def median_seconds(function, repeats, warmup=0, clock=time.perf_counter):
    """The median time [s] of ``repeats`` calls of ``function()`` (run_times)."""
    return statistics.median(run_times(function, repeats, warmup, clock))


@dataclasses.dataclass(frozen=True)
class Spread:
    """Wall times [s] of repeated runs: their median and interquartile range, which
    show how steady a figure is on a machine shared with other jobs."""

    median: float
    q25: float
    q75: float

    @staticmethod
    def of(times):
        """The Spread of a list of wall times [s] (at least two)."""
        q25, median, q75 = statistics.quantiles(times, n=4, method="inclusive")
        return Spread(median, q25, q75)

    def ms(self, digits=2):
        """'4.21 ms (IQR 4.02-4.60)'."""
        return (f"{1e3 * self.median:.{digits}f} ms (IQR {1e3 * self.q25:.{digits}f}-"
                f"{1e3 * self.q75:.{digits}f})")


def spread_seconds(function, repeats, warmup=2):
    """The Spread of ``repeats`` wall times of ``function()``, after ``warmup`` calls
    left out (caches and compiled code warm)."""
    return Spread.of(run_times(function, repeats, warmup))
