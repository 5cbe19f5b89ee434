"""Stage 3's library growth: neighbours of the best layouts' cameras join NSGA-II's
library (``optimizer.densify_cameras`` in all), DENSIFY_ROUNDS times during the run,
each third of the rounds closer, so that the offspring, moved to the nearest library
camera, can come nearer the optimum than the first library's spacing allows.
"""

from collections.abc import Callable

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.individual import Individual

from drake_occl.config.optimizer_config import OptimizerConfig
from drake_occl.optimization.layout_search import neighbour_cameras
from drake_occl.optimization.move_scoring import chebyshev_score
from drake_occl.optimization.placement import CameraPlacementProblem

# The library grows this many times during NSGA-II, with neighbours closer each third.
DENSIFY_ROUNDS = 10


def densify_generations(generations: int) -> list[int]:
    """The generations after which the library grows: DENSIFY_ROUNDS of them (at most
    one per generation), evenly spaced, the last one the run's last."""
    rounds = min(DENSIFY_ROUNDS, generations)
    return [round(k * generations / rounds) for k in range(1, rounds + 1)]


def densify(problem: CameraPlacementProblem, algorithm: Algorithm, config: OptimizerConfig,
            generation: int, progress: Callable[[str], None]) -> None:
    """Adds neighbours of the best layouts' cameras to NSGA-II's library, rendered in
    one batch, after each of the densify_generations."""
    when = densify_generations(config.generations)
    rounds = len(when)
    if not config.budget("densify_cameras") or generation not in when:
        return
    round_index = when.index(generation)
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


def member_score(problem: CameraPlacementProblem, individual: Individual) -> float:
    """chebyshev_score of a population member, on its uncovered percents."""
    return chebyshev_score(individual.F, individual.G, None, len(problem.objective_names))
