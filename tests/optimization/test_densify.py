"""densify: the library grows around the front's cameras while the front moves."""

import csv
import io
import math

import pytest

from drake_occl.optimization.densify import STALE_ROUNDS, densify_generations, front_stale_since
from tests.optimization.runs import front, optimize


def figures(hypervolume, best=2.5):
    return {"best_ready_pct": best, "hypervolume": hypervolume}


def test_a_round_is_left_out_where_the_front_stood_still_for_two_rounds():
    when = [2, 4, 6, 8]
    # history[g - 1] is generation g's row: the front moves in generation 5.
    history = [figures(10.0)] * 4 + [figures(11.0)] * 3
    assert STALE_ROUNDS == 2
    for first in range(STALE_ROUNDS):  # never before there are two rounds to look back on
        assert front_stale_since(when, first, history[:when[first] - 1], figures(10.0)) is None
    assert front_stale_since(when, 2, history[:5], figures(10.0)) == 2  # as in generation 2
    assert front_stale_since(when, 3, history[:7], figures(11.0)) is None  # moved since 4
    assert front_stale_since(when, 2, history[:5], figures(10.0, best=2.4)) is None
    assert front_stale_since(when, 2, history[:5], figures(math.nan)) is None  # no feasible one


SETTINGS = dict(population=4, generations=10, seed=0, candidates=12, densify_cameras=40,
                refine_cameras=0)


def history(run):
    return list(csv.DictReader(io.StringIO((run / "history.csv").read_text())))


def test_a_run_renders_the_rounds_whose_front_moved(small_cell, tmp_path):
    lines = []
    pareto = optimize(small_cell, tmp_path / "run", progress=lines.append, **SETTINGS)
    rows = history(tmp_path / "run")
    keys = [key for key in rows[0] if key.startswith("best_") or key == "hypervolume"]
    figures = [tuple(float(row[key]) for key in keys) for row in rows]
    rendered = [int(row["cameras_rendered"]) for row in rows]
    when = densify_generations(10)
    left_out = []
    for k, generation in enumerate(when):
        if generation == 1:  # its growth joins the first library's in the row
            continue
        grown = rendered[generation - 1] - rendered[generation - 2]
        stale = (k >= STALE_ROUNDS
                 and figures[generation - 1] == figures[when[k - STALE_ROUNDS] - 1])
        assert (grown == 0) == stale, (generation, grown, stale)
        if stale:
            left_out.append(f"library: not grown after generation {generation}, the front has "
                            f"not moved since generation {when[k - STALE_ROUNDS]}")
    assert left_out and len(left_out) < len(when) - STALE_ROUNDS  # both kinds of round
    assert [line for line in lines if "not grown" in line] == left_out

    # The rule reads only the checkpoint's history: a run cut just before the first
    # round left out resumes to the same rounds and the same front.
    first = int(left_out[0].split()[5].rstrip(","))

    def interrupt(line):
        if line.startswith(f"generation {first - 1}/"):
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        optimize(small_cell, tmp_path / "cut", progress=interrupt, **SETTINGS)
    later = []
    resumed = optimize(small_cell, tmp_path / "cut", resume=True, progress=later.append,
                       **SETTINGS)
    assert [line for line in later if "not grown" in line] == left_out
    assert [tuple(float(row[key]) for key in keys)
            for row in history(tmp_path / "cut")] == figures
    assert front(resumed) == front(pareto)
