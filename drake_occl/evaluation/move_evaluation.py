"""Evaluating moves: a layout with one camera moved or added, from its counts.

The searches (optimization/layout_search.py) try layouts that differ from a base
layout in one camera. A :class:`MoveEvaluator` on a LayoutEvaluator counts such a
trial on the base's coverage counts (layout_counts.LayoutCounts), on the words
the old and the new camera's frusta reach only, with exactly the figures of a
full count (LayoutEvaluator.layout_figures). Kept apart from the evaluator,
which evaluates whole layouts.
"""

from collections.abc import Collection, Sequence

import numpy as np

from drake_occl.config.layout import CameraPose
from drake_occl.evaluation.layout_counts import LayoutCounts, frustum_overlaps
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.evaluation.layout_queries import region_bits
from drake_occl.evaluation.visibility_library import camera_key
from drake_occl.evaluation.voxel_bitsets import word_count


class MoveEvaluator:
    """The figures of layouts one camera away from a counted layout, on ``evaluator``'s
    pose sets, critical regions and camera library.

    Example::

        moves = MoveEvaluator(evaluator)
        counts = moves.layout_counts(cameras)
        uncovered, critical = moves.moved_figures(counts, cameras, 0, camera)
    """

    def __init__(self, evaluator: LayoutEvaluator) -> None:
        self.evaluator = evaluator
        # Per region, its voxels as bits over the words they lie in (region_bits).
        self._region_bits = [region_bits(indices) for _, indices, _, _ in evaluator.regions]

    def layout_counts(self, cameras: Sequence[CameraPose]) -> LayoutCounts:
        """The coverage counts of a layout's cameras (any number, none included), from
        which :meth:`moved_figures` evaluates one camera moved or added."""
        evaluator = self.evaluator
        levels = 1 + max([1, *(region.min_cameras
                               for region in evaluator.scenario.critical_regions)])
        return LayoutCounts(evaluator.library, evaluator.library.slots(cameras), levels,
                            len(evaluator.pose_list), word_count(evaluator.grid.count))

    def moved_figures(self, counts: LayoutCounts, cameras: Sequence[CameraPose], index: int,
                      camera: CameraPose, names: Collection[str] | None = None
                      ) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
        """LayoutEvaluator.layout_figures of the layout ``cameras`` (whose ``counts``
        these are) with camera ``index`` replaced by ``camera`` (``index`` equal to
        ``len(cameras)``: ``camera`` added), counted on the words the two cameras'
        frusta reach only; exactly the figures of a full count. The counts hold no
        library slot: they stay valid while the library gives up and computes
        cameras again."""
        return self.moved_figures_many(counts, cameras, index, [camera], names)[0]

    def moved_figures_many(self, counts: LayoutCounts, cameras: Sequence[CameraPose],
                           index: int, trials: Sequence[CameraPose],
                           names: Collection[str] | None = None
                           ) -> list[tuple[dict[str, float], dict[str, dict[str, float]]]]:
        """:meth:`moved_figures` for each camera of ``trials`` in turn at ``index``,
        counted in one pass per pose set and region for all of them (the trials
        must be in the library)."""
        uncovered, critical = self.figures_of(
            self.moved_pose_figures(counts, cameras, index, trials, names), names)
        sets = [pose_set.name for pose_set in self.evaluator.pose_sets(names)]
        regions = [name for name, _, _, _ in self.evaluator.regions]
        return [({name: float(u) for name, u in zip(sets, row_u)},
                 {name: {region: float(c) for region, c in zip(regions, row_c)}
                  for name, row_c in zip(sets, rows_c)})
                for row_u, rows_c in zip(uncovered, critical)]

    def moved_pose_figures(self, counts: LayoutCounts, cameras: Sequence[CameraPose],
                           index: int, trials: Sequence[CameraPose] | None,
                           names: Collection[str] | None = None) -> np.ndarray:
        """(L, D) float64: per trial of :meth:`moved_figures_many`, its figures pose by
        pose before aggregation (:meth:`figures_of` aggregates them): per pose set
        (pose_sets order), its K poses' covered volumes [m3], then per region its K
        poses' covered ratios. ``trials`` None: the (1, D) figures of the counted
        layout ``cameras`` without camera ``index`` (``index`` M: the layout
        itself). Where two moves change cameras whose frusta share no voxel, the
        figures of both change by the sum of each one's changes (a voxel's count
        depends on the cameras that see it only)."""
        evaluator, library = self.evaluator, self.evaluator.library
        trials = [] if trials is None else list(trials)
        slots = library.slots([*trials, *cameras[index:index + 1]])  # kept together
        news = slots[:len(trials)] if trials else np.array([-1])
        old = int(slots[len(trials)]) if index < len(cameras) else -1
        # Per region, the trials whose frusta hold none of its voxels share one figure:
        # the base's without the old camera (or the base's, where that holds none).
        # Which frusta hold one is the same in every pose set.
        reaches = [(library.frusta_meet_words(*bits, news),
                    bool(library.frusta_meet_words(*bits, np.array([old]))[0]))
                   for bits in self._region_bits]
        old_key = camera_key(cameras[index]) if index < len(cameras) else None
        columns = []
        for pose_set in evaluator.pose_sets(names):
            indices = pose_set.indices
            columns.append(counts.moved_volumes_many(library, old, news, evaluator.weights,
                                                     indices))
            for (name, region_indices, _, min_cameras), weights, (reaching, with_old) in zip(
                    evaluator.regions, evaluator.region_weights(pose_set), reaches):
                region = (region_indices, weights, indices, min_cameras)
                ratios = np.empty((len(news), len(indices)))
                if not reaching.all():
                    ratios[~reaching] = counts.unmoved_ratios(
                        (pose_set.name, name, old_key if with_old else None), library,
                        old if with_old else -1, *region)
                if reaching.any():
                    ratios[reaching] = counts.moved_ratios_many(library, old, news[reaching],
                                                                *region)
                columns.append(ratios)
        return np.concatenate(columns, axis=1)

    def pose_indices(self, names: Collection[str] | None = None) -> np.ndarray:
        """(K,) int64: the poses of the pose sets ``names``, ascending."""
        return np.unique(np.concatenate([pose_set.indices
                                         for pose_set in self.evaluator.pose_sets(names)]))

    def sole_sets(self, counts: LayoutCounts, cameras: Sequence[CameraPose], index: int,
                  names: Collection[str] | None = None) -> tuple[int, np.ndarray, np.ndarray]:
        """LayoutCounts.sole_sets of camera ``index`` of the counted layout ``cameras``
        on the poses of the pose sets ``names``: (first, (K, n) uint64 words, (K,) int64
        those poses' indices, ascending)."""
        library = self.evaluator.library
        poses = self.pose_indices(names)
        first, words = counts.sole_sets(
            library, int(library.slots(cameras[index:index + 1])[0]), poses)
        return first, words, poses

    def interaction_bounds(self, sole: tuple[int, np.ndarray, np.ndarray],
                           trials: Sequence[CameraPose], names: Collection[str] | None = None
                           ) -> np.ndarray:
        """(L, D) float64, each >= 0 or inf: per trial of :meth:`moved_pose_figures`
        that replaces a camera whose :meth:`sole_sets` are ``sole``, how far its
        figures may lie above the base's changed by the trial camera's addition and
        the other camera's removal, each alone. The two interact only on the voxels
        the removed camera alone covers: per covered volume, those the trial's
        frustum holds in that pose; per ratio of a region that one camera covers
        enough, those of its voxels in any pose, by their weights; inf for a region
        that asks for more cameras. The trials must be in the library."""
        evaluator, library = self.evaluator, self.evaluator.library
        first, words, poses = sole
        slots = library.slots(trials)
        volumes = evaluator.weights.full * frustum_overlaps(library, first, words, slots)
        union = np.bitwise_or.reduce(words, axis=0) if len(words) else words.sum(axis=0)
        inside = []  # per region: its sole voxels (S,), and (L, S) which frusta hold them
        for _, region_indices, _, min_cameras in evaluator.regions:
            sole_voxels = np.flatnonzero(_bits_at(
                union, np.zeros(1, np.int64), np.array([first]), np.array([len(union)]),
                region_indices)[0])
            inside.append((sole_voxels, None if min_cameras > 1 else _bits_at(
                library.arena, *library.blocks(np.asarray(slots, dtype=np.int64)),
                region_indices[sole_voxels]).astype(float)))
        columns = []
        for pose_set in evaluator.pose_sets(names):
            shape = (len(trials), len(pose_set.poses))
            columns.append(volumes[:, np.searchsorted(poses, pose_set.indices)])
            for weights, (sole_voxels, held) in zip(evaluator.region_weights(pose_set), inside):
                if held is None:
                    columns.append(np.full(shape, np.inf))
                    continue
                total = weights.sum(axis=1)
                columns.append(held @ weights[:, sole_voxels].T
                               / np.where(total > 0, total, np.inf))
        return np.concatenate(columns, axis=1)

    def figures_of(self, pose_figures: np.ndarray, names: Collection[str] | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(uncovered (L, S), critical (L, S, R)) float64 from :meth:`moved_pose_figures`'
        (L, D): per pose set (pose_sets order) the uncovered percent aggregated as
        the set says, and per region (the scenario's order) its lowest ratio."""
        sets, regions = self.evaluator.pose_sets(names), len(self.evaluator.regions)
        uncovered = np.empty((len(pose_figures), len(sets)))
        critical = np.empty((len(pose_figures), len(sets), regions))
        column = 0
        for s, pose_set in enumerate(sets):
            k = len(pose_set.poses)
            uncovered[:, s] = pose_set.uncovered_pct(pose_figures[:, column:column + k],
                                                     self.evaluator.grid.volume)
            for r in range(regions):
                start = column + (1 + r) * k
                critical[:, s, r] = pose_figures[:, start:start + k].min(axis=1)
            column += (1 + regions) * k
        return uncovered, critical


def _bits_at(words: np.ndarray, offsets: np.ndarray, firsts: np.ndarray, lengths: np.ndarray,
             indices: np.ndarray) -> np.ndarray:
    """(L, R) bool: whether set l, the words ``words[offsets[l]:offsets[l] + lengths[l]]``
    (uint64) over the grid's words [firsts[l], firsts[l] + lengths[l]), holds each voxel
    of ``indices`` (R,) int64 (each (L,) int64: a library's blocks, or one set)."""
    indices = np.asarray(indices, dtype=np.int64)
    w = (indices >> 6)[None, :] - firsts[:, None]
    inside = (w >= 0) & (w < lengths[:, None])
    if not len(words):  # no words: no voxel held (and none to index)
        return inside
    held = words[np.where(inside, offsets[:, None] + w, 0)]
    return inside & (((held >> (indices & 63).astype(np.uint64)[None, :]) & np.uint64(1)) > 0)
