"""Stage 3's library growth: neighbours of the best layouts' cameras join NSGA-II's
library (``optimizer.densify_cameras`` in all), DENSIFY_ROUNDS times during the run,
each third of the rounds closer, so that the offspring, moved to the nearest library
camera, can come nearer the optimum than the first library's spacing allows.

A round is left out, its cameras not rendered, where the front has not moved over
the last STALE_ROUNDS rounds' generations (the same best figures and hypervolume):
NSGA-II then found no use for the neighbours added before, and more of them around
the same layouts are unlikely to be used either. On a line of cells that is the rule (the
seeds hold the front, NSGA-II's offspring of 24 cameras fall behind them, and the
refinement does the line's work: docs/performance.md); in the default cell the front
moves between rounds and every round is rendered.
"""

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.individual import Individual

from drake_occl.config.optimizer_config import OptimizerConfig
from drake_occl.optimization.layout_search import neighbour_cameras
from drake_occl.optimization.move_scoring import chebyshev_score
from drake_occl.optimization.placement import CameraPlacementProblem

# The library grows this many times during NSGA-II, with neighbours closer each third.
DENSIFY_ROUNDS = 10
# A round is left out where the front has not moved since this many rounds before.
STALE_ROUNDS = 2


def densify_generations(generations: int) -> list[int]:
    """The generations after which the library grows: DENSIFY_ROUNDS of them (at most
    one per generation), evenly spaced, the last one the run's last."""
    rounds = min(DENSIFY_ROUNDS, generations)
    return [round(k * generations / rounds) for k in range(1, rounds + 1)]


def densify(problem: CameraPlacementProblem, algorithm: Algorithm, config: OptimizerConfig,
            generation: int, progress: Callable[[str], None],
            history: Sequence[Mapping[str, Any]], figures: Mapping[str, float]) -> None:
    """Adds neighbours of the best layouts' cameras to NSGA-II's library, rendered in
    one batch, after each of the densify_generations, unless the front is stale.
    ``history``: the rows of the generations before this one (run_progress.history_row);
    ``figures``: this generation's front figures (run_progress.front_figures)."""
    when = densify_generations(config.generations)
    rounds = len(when)
    if not config.budget("densify_cameras") or generation not in when:
        return
    round_index = when.index(generation)
    since = front_stale_since(when, round_index, history, figures)
    if since is not None:
        progress(f"library: not grown after generation {generation}, the front has not "
                 f"moved since generation {since}")
        return
    ranked = sorted(algorithm.pop, key=lambda ind: member_score(problem, ind))
    cameras = np.concatenate([np.asarray(ind.X, float).reshape(-1, problem.width)
                              for ind in ranked])
    _, first = np.unique(cameras, axis=0, return_index=True)
    scale = 0.5 ** (3 * round_index // rounds)
    near = neighbour_cameras(problem, cameras[np.sort(first)],
                             config.budget("densify_cameras") // rounds, scale,
                             known=algorithm.repair.cameras)
    new = algorithm.repair.add(near)
    problem.evaluator.library.ensure(problem.layout(new.ravel()).cameras)
    progress(f"library: {len(new)} cameras added next to the best layouts' (steps x{scale:g}), "
             f"{len(algorithm.repair.cameras)} in all")


def front_stale_since(when: Sequence[int], round_index: int,
                      history: Sequence[Mapping[str, Any]],
                      figures: Mapping[str, float]) -> int | None:
    """The generation STALE_ROUNDS rounds before round ``round_index`` (of the
    generations ``when``) where the front's ``figures`` now are those of its history
    row (history[g - 1] is generation g's), so the round is left out; None where the
    front moved (a NaN figure, no feasible layout, counts as moved) and for the first
    STALE_ROUNDS rounds."""
    if round_index < STALE_ROUNDS:
        return None
    since = when[round_index - STALE_ROUNDS]
    row = history[since - 1]
    return since if all(row.get(key) == value for key, value in figures.items()) else None


def member_score(problem: CameraPlacementProblem, individual: Individual) -> float:
    """chebyshev_score of a population member, on its uncovered percents."""
    return chebyshev_score(individual.F, individual.G, None, len(problem.objective_names))
