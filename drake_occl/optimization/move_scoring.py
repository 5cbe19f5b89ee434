"""Scores of the layouts the searches try (layout_search): one camera moved or added.

The searches minimize :func:`chebyshev_score`, the weighted worst objective plus the
penalized constraint violation. Their trials differ from a base layout in one camera,
so :class:`MoveScorer` counts a trial on the words that camera's old and new frusta
reach only (MoveEvaluator), with the scores of a full count, and screens most trials
without counting them: it knows what each camera's addition and each camera's
removal change, and bounds how far the two interact.
"""

import dataclasses
from collections.abc import Sequence

import numpy as np

from drake_occl.config.layout import CameraPose, Layout
from drake_occl.evaluation.layout_counts import LayoutCounts, frustum_overlaps
from drake_occl.evaluation.visibility_library import camera_key
from drake_occl.optimization.placement import CameraPlacementProblem

# How far a screened score (MoveScorer.screen) may lie from the counted one: rounding
# leaves about 1e-13 in sums of volumes in float64; one voxel changes a score by 1e-4.
SCREEN_TOLERANCE = 1e-9
# Score added per unit of summed constraint violation (G > 0, covered ratio short of
# min_covered): 1 % of a region missing outweighs 10 % of the work space uncovered.
VIOLATION_PENALTY = 1000.0


def chebyshev_score(F: np.ndarray, G: np.ndarray, weights: np.ndarray | None = None,
                    num_coverage: int | None = None) -> float:
    """The score a seeding or refinement search minimizes: the weighted worst
    objective (uncovered percent), plus the penalized constraint violation. Only the
    first ``num_coverage`` objectives count (all by default): a ``cost`` after them
    is left to NSGA-II's front."""
    return float(chebyshev_scores(np.asarray(F, dtype=float)[None],
                                  np.asarray(G, dtype=float)[None], weights, num_coverage)[0])


def chebyshev_scores(F: np.ndarray, G: np.ndarray, weights: np.ndarray | None = None,
                     num_coverage: int | None = None) -> np.ndarray:
    """(L,) float64: :func:`chebyshev_score` of each row of F (L, n_obj) and G (L,
    n_ieq_constr)."""
    F = np.asarray(F, dtype=float)[:, :num_coverage]
    weights = (np.ones(F.shape[1]) if weights is None
               else np.asarray(weights, dtype=float)[:F.shape[1]])
    return (np.max(weights * F, axis=1) + 1e-3 * F.sum(axis=1)
            + VIOLATION_PENALTY * np.clip(G, 0.0, None).sum(axis=1))


def score_of(problem: CameraPlacementProblem, x: np.ndarray,
             weights: np.ndarray | None = None) -> float:
    """:func:`chebyshev_score` of layout ``x`` (width * M,), by a full count."""
    F, G = problem.objectives_of(problem.layout(x))
    return chebyshev_score(F, G, weights, len(problem.objective_names))


class MoveScorer:
    """Scores of layouts next to a base layout ``x`` (width * M,): with one camera moved,
    or one camera added at the end, counted on the words that camera's old and new
    frusta reach (MoveEvaluator.moved_pose_figures, from the base's coverage
    counts); any other layout, and every layout of the drop_one and cycle_time
    objectives, by a full count. The scores are exactly :func:`score_of`'s.

    It also screens trials without counting them (:meth:`screen`): what each camera's
    addition and each camera's removal change in the base's figures is counted once
    per base, and a trial's figures are their sum where the two cameras' frusta
    share no voxel; elsewhere the two interact only on the voxels the removed camera
    alone covers, so the sum plus what the trial's frustum holds of those bounds the
    trial's score from below. A scorer made with ``previous`` keeps its additions:
    as they were where the camera's frustum holds no voxel whose count changed
    between the two bases, else with a slack (what the camera may add on the voxels
    the new base no longer covers). The searches count exactly only the trials a
    screen leaves in doubt (layout_search._argmin, _first_below), so they choose as
    with exact scores, and the trials they count stay near the moved camera however
    long the line.
    """

    def __init__(self, problem: CameraPlacementProblem, x: np.ndarray,
                 weights: np.ndarray | None = None, previous: "MoveScorer | None" = None
                 ) -> None:
        self.problem, self.weights = problem, weights
        self.cameras = problem.layout(x).cameras
        self.keys = [camera_key(c) for c in self.cameras]
        self.moves = problem.moves
        self.counts = (self.moves.layout_counts(self.cameras)
                       if problem.objective == "uncovered" else None)
        self._base: np.ndarray | None = None  # (D,) the base's pose figures
        # camera key -> (camera, (D,) what adding it changes in the base's figures, None
        # where counted on this base's counts, else (D,) how much more it may change)
        self._gains: dict = {} if previous is None else previous._kept_gains(self.counts)
        self._losses: dict[int, np.ndarray] = {}  # index -> (D,) what removing it changes
        self._soles: dict[int, tuple] = {}  # index -> its sole_sets

    def score(self, trial: np.ndarray) -> float:
        """The score of layout ``trial`` (width * M,) or (width * (M + 1),)."""
        layout = self.problem.layout(trial)
        cameras = layout.cameras
        index = self._moved(cameras)
        if self.counts is None or index is None:
            return score_of(self.problem, trial, self.weights)
        return float(self.scores(index, cameras[index:index + 1])[0])

    def scores(self, index: int, cameras: Sequence[CameraPose]) -> np.ndarray:
        """(L,) float64: the scores of the base layout with camera ``index`` replaced by
        each of ``cameras`` (``index`` M: each added), counted together (the library
        must hold them together); exactly :meth:`score`'s of those layouts."""
        trials = self._renamed(index, cameras)
        problem, count = self.problem, len(self.problem.objective_names)
        if self.counts is None:
            return np.array([chebyshev_score(*problem.objectives_of(layout), self.weights, count)
                             for layout in self._layouts(index, trials)])
        return self._scores_of(self.moves.moved_pose_figures(
            self.counts, self.cameras, index, trials, problem.scenario_names))

    def screen(self, index: int, cameras: Sequence[CameraPose],
               threshold: float | None = np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(scores, exact, lower), each (L,): what is known of :meth:`scores` of the
        trials without counting them; ``lower`` is at most the counted score. A trial
        that adds a camera is the base changed by what the camera adds, counted once
        per base (``exact`` where counted for this base) or kept from an earlier one:
        ``scores`` off by at most SCREEN_TOLERANCE. A trial camera whose frustum shares
        no voxel with the camera it replaces changes the base by what it adds plus
        what the removal takes: the same. Where the frusta meet, ``scores`` is inf:
        the two interact only on the voxels the replaced camera alone covers, and
        ``lower`` is the score of the sum with MoveEvaluator.interaction_bounds added.
        An addition kept from a base whose counts differ inside the camera's frustum
        is known up to a slack (:meth:`_kept_gains`): counted again where ``lower``
        lies below ``threshold`` (None: the least score known without them, plus the
        tolerance, where the least score is sought), else the trial's ``scores`` is
        inf and ``lower`` takes the slack. ``lower`` is ``scores`` less the tolerance
        where not exact. Needs the library to hold the base and the trials; drop_one and cycle_time
        count all."""
        if self.counts is None:
            scores = self.scores(index, cameras)
            return scores, np.ones(len(cameras), dtype=bool), scores
        cameras = list(cameras)
        keys = [camera_key(camera) for camera in cameras]
        exact = np.zeros(len(cameras), dtype=bool)
        counted = self._add_gains(cameras, [k for k in range(len(cameras))
                                            if keys[k] not in self._gains])
        exact[counted] = index == len(self.cameras)  # these are the trials themselves
        meet = np.zeros(len(cameras), dtype=bool)
        if index < len(self.cameras):
            library = self.problem.evaluator.library
            slots = library.slots([self.cameras[index], *cameras])
            meet = library.frusta_meet(int(slots[0]), slots[1:])
        scores, lower = self._bounds(index, cameras, meet)
        if threshold is None:
            known = np.isfinite(scores)
            threshold = (scores[known].min() if known.any() else np.inf) + SCREEN_TOLERANCE
        stale = np.flatnonzero(np.array([self._gains[key][2] is not None for key in keys],
                                        dtype=bool) & (lower < threshold))
        if len(stale):
            self._add_gains(cameras, stale)
            scores[stale], lower[stale] = self._bounds(index, [cameras[k] for k in stale],
                                                       meet[stale])
            exact[stale] = index == len(self.cameras)
        lower[exact] = scores[exact]
        return scores, exact, lower

    def _add_gains(self, cameras: Sequence[CameraPose], which: Sequence[int] | np.ndarray
                   ) -> list[int]:
        """Counts what adding each of ``cameras[which]`` changes in the base's figures
        (in one count), and keeps it exact. Returns ``which``."""
        which = [int(k) for k in which]
        if which and self.counts is not None:
            added = self.moves.moved_pose_figures(
                self.counts, self.cameras, len(self.cameras),
                self._renamed(len(self.cameras), [cameras[k] for k in which]),
                self.problem.scenario_names)
            for k, row in zip(which, added):
                self._gains[camera_key(cameras[k])] = (cameras[k], row - self.base, None)
        return which

    def _bounds(self, index: int, cameras: Sequence[CameraPose], meet: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """(scores, lower) of :meth:`screen` from the kept additions (all of them kept)."""
        entries = [self._gains[camera_key(camera)] for camera in cameras]
        optimistic = self.base + np.array([gain for _, gain, _ in entries]).reshape(
            len(cameras), -1)
        stale = np.array([slack is not None for _, _, slack in entries], dtype=bool)
        if stale.any():
            optimistic[stale] += np.array([slack for _, _, slack in entries
                                           if slack is not None])
        added = optimistic
        if index < len(self.cameras):
            optimistic = optimistic + self._loss(index)
            if meet.any():
                optimistic[meet] = np.minimum(  # both at least the counted figures
                    optimistic[meet] + self.moves.interaction_bounds(
                        self._sole(index), [c for c, m in zip(cameras, meet) if m],
                        self.problem.scenario_names), added[meet])
        with np.errstate(invalid="ignore"):  # an inf slack: no bound
            scores = self._scores_of(optimistic)
        lower = scores - SCREEN_TOLERANCE
        scores[meet | stale] = np.inf
        return scores, lower

    def _sole(self, index: int) -> tuple[int, np.ndarray, np.ndarray]:
        """MoveEvaluator.sole_sets of camera ``index``, once per base."""
        if index not in self._soles:
            assert self.counts is not None
            self._soles[index] = self.moves.sole_sets(self.counts, self.cameras, index,
                                                       self.problem.scenario_names)
        return self._soles[index]

    @property
    def base(self) -> np.ndarray:
        """(D,) float64: the base layout's figures pose by pose (moved_pose_figures)."""
        if self._base is None:
            self._base = self._without(len(self.cameras))
        return self._base

    def _loss(self, index: int) -> np.ndarray:
        """(D,): what removing camera ``index`` changes in the base's figures."""
        if index not in self._losses:
            self._losses[index] = self._without(index) - self.base
        return self._losses[index]

    def _without(self, index: int) -> np.ndarray:
        """(D,): the pose figures of the base without camera ``index`` (M: the base)."""
        if self.counts is None:
            raise ValueError(f"the {self.problem.objective} objective counts every trial "
                             "in full")
        return self.moves.moved_pose_figures(
            self.counts, self.cameras, index, None, self.problem.scenario_names)[0]

    def _kept_gains(self, counts: LayoutCounts | None) -> dict:
        """This scorer's additions as they hold for a base counted as ``counts``: as
        they are where the camera's frustum holds no voxel whose count differs between
        the two bases (LayoutCounts.changed_since), else with a slack (D,): what the
        camera can add on the voxels the new base no longer covers
        (MoveEvaluator.interaction_bounds of LayoutCounts.lost_since), summed over the
        bases since it was counted."""
        library = self.problem.evaluator.library
        kept = [(key, entry) for key, entry in self._gains.items() if entry[0] in library]
        if not kept or counts is None or self.counts is None:
            return {}
        slots = library.slots([camera for _, (camera, _, _) in kept])
        changed = frustum_overlaps(library, 0, counts.changed_since(self.counts)[None],
                                   slots)[:, 0] > 0
        gains = dict(kept)
        if changed.any():
            names = self.problem.scenario_names
            poses = self.moves.pose_indices(names)
            moved = [kept[k] for k in np.flatnonzero(changed)]
            slacks = self.moves.interaction_bounds(
                (0, counts.lost_since(self.counts, poses), poses),
                [camera for _, (camera, _, _) in moved], names)
            for (key, (camera, gain, slack)), more in zip(moved, slacks):
                gains[key] = (camera, gain, more if slack is None else slack + more)
        return gains

    def _scores_of(self, figures: np.ndarray) -> np.ndarray:
        """(L,) float64: the scores of layouts from their (L, D) pose figures."""
        problem = self.problem
        names = problem.scenario_names
        uncovered, critical = self.moves.figures_of(figures, names)
        sets = [pose_set.name for pose_set in problem.evaluator.pose_sets(names)]
        F, G = problem.coverage_objectives(uncovered, critical, sets)
        return chebyshev_scores(F, G, self.weights, len(names))

    def _renamed(self, index: int, cameras: Sequence[CameraPose]) -> list[CameraPose]:
        name = f"cam{index}"  # the name decoding the trial's vector gives it
        return [dataclasses.replace(camera, name=name) for camera in cameras]

    def _layouts(self, index: int, trials: Sequence[CameraPose]) -> list[Layout]:
        return [Layout([*self.cameras[:index], trial, *self.cameras[index + 1:]])
                for trial in trials]

    def _moved(self, cameras) -> int | None:
        """The index of the one camera ``cameras`` moved or added, else None."""
        keys = [camera_key(c) for c in cameras]
        if len(keys) == len(self.keys) + 1 and keys[:-1] == self.keys:
            return len(self.keys)
        if len(keys) != len(self.keys):
            return None
        moved = [i for i, (a, b) in enumerate(zip(keys, self.keys)) if a != b]
        return moved[0] if len(moved) == 1 else None
