"""Evaluating camera layouts: coverage of every pose of every scenario (Algorithm 2).

One :class:`LayoutEvaluator` per process builds the cell diagram once, resolves
the scenario poses once, and then, per layout, moves the cameras in its context,
projects the voxels into each camera once (the projection depends on the
cameras, not on the robots) and renders and classifies every pose.
"""

import dataclasses

import numpy as np

from drake_occl.cell_diagram import build_cell_diagram
from drake_occl.coverage import CoverageCalculator, CoverageStats
from drake_occl.layout import camera_transform
from drake_occl.occlusion_kernel import FixedCameraClassifier
from drake_occl.poses import PoseResolver, RandomPoseSampler, random_poses, scenario_poses
from drake_occl.scenario import RandomPoses
from drake_occl.voxel_grid import VoxelGrid
from drake_occl.voxel_occupancy import VoxelOccupancy


@dataclasses.dataclass
class PoseResult:
    """A pose's coverage; ``labels`` (grid.count,) uint8 when they were asked for."""

    pose: str
    stats: CoverageStats
    labels: np.ndarray | None = None


@dataclasses.dataclass
class ScenarioResult:
    """A scenario's poses and their aggregate (``worst``: the least covered pose)."""

    name: str
    aggregate: str
    poses: list[PoseResult]

    @property
    def worst_pose(self) -> PoseResult:
        """The pose with the least covered volume."""
        return min(self.poses, key=lambda p: p.stats.covered_m3)

    @property
    def summary(self) -> CoverageStats:
        if self.aggregate == "worst":
            return self.worst_pose.stats
        stats = [p.stats for p in self.poses]
        return CoverageStats(
            covered_m3=float(np.mean([s.covered_m3 for s in stats])),
            occluded_m3=float(np.mean([s.occluded_m3 for s in stats])),
            out_of_sight_m3=float(np.mean([s.out_of_sight_m3 for s in stats])),
            workspace_m3=stats[0].workspace_m3,
            critical={k: float(np.mean([s.critical[k] for s in stats])) for k in stats[0].critical})


class LayoutEvaluator:
    """Coverage of camera layouts on a scenario file's cell and poses."""

    def __init__(self, scenario, num_cameras):
        self.scenario = scenario
        self.cell = build_cell_diagram(scenario, [f"camera_{i}" for i in range(num_cameras)])
        self.context = self.cell.create_context()
        self.grid = VoxelGrid.from_workspace(scenario.workspace)
        self.tolerance = 0.5 * self.grid.size
        self.coverage = CoverageCalculator(self.grid, scenario.critical_regions)
        self.poses = scenario_poses(self.cell, scenario)
        self._solids = VoxelOccupancy(self.grid, self.cell.plant,
                                      self.cell.scene_graph.model_inspector())
        self._region_voxels = [indices for _, indices in self.coverage.region_voxels()]
        self._in_regions = np.zeros(self.grid.count, dtype=bool)
        for indices in self._region_voxels:
            self._in_regions[indices] = True
        self._occupancy = {}

    def pose_sets(self, names=None):
        """(name, aggregate, poses) of the scenarios, all or those named."""
        return [(s.name, s.aggregate, self.poses[s.name]) for s in self.scenario.scenarios
                if names is None or s.name in names]

    def classifier(self, X_WCs) -> FixedCameraClassifier:
        """Moves the cameras to X_WCs and projects the voxels into them."""
        self.cell.set_camera_poses(self.context, X_WCs)
        return FixedCameraClassifier(self.grid, self.cell.camera_model, X_WCs, self.tolerance)

    def labels(self, classifier, q) -> np.ndarray:
        """(grid.count,) uint8 labels with the robots at plant positions ``q``."""
        self.cell.set_positions(self.context, q)
        return classifier.classify(self.cell.pooled_depths(self.context))

    def occupied(self, q):
        """Per critical region, which of its voxels hold solid geometry at positions ``q``.

        A voxel is occupied when its centre lies inside some collision geometry
        (VoxelOccupancy, as the PathGuard counts it). Poses do not depend on the
        cameras, so this is computed once per pose.
        """
        key = q.tobytes()
        if key not in self._occupancy:
            solid = self._solids.near(q, 0.0, among=self._in_regions)
            self._occupancy[key] = [solid[indices] for indices in self._region_voxels]
        return self._occupancy[key]

    def evaluate(self, X_WCs, keep_labels=False, pose_sets=None) -> list[ScenarioResult]:
        """Coverage with cameras at X_WCs (one per sensor) of each scenario's poses.

        ``pose_sets``: other poses to evaluate, as ScenarioResult-like (name,
        aggregate, list of LabeledPose) triples; the scenario file's by default.
        """
        classifier = self.classifier(X_WCs)
        if pose_sets is None:
            pose_sets = self.pose_sets()

        def pose_result(pose):
            labels, occupied = self.labels(classifier, pose.q), self.occupied(pose.q)
            self.coverage.check_free_space(occupied, pose.name, self.scenario.source)
            return PoseResult(pose.name, self.coverage.stats(labels, occupied),
                              labels if keep_labels else None)
        return [ScenarioResult(name, aggregate, [pose_result(pose) for pose in poses])
                for name, aggregate, poses in pose_sets]

    def evaluate_layout(self, layout, keep_labels=False, pose_sets=None) -> list[ScenarioResult]:
        return self.evaluate([camera_transform(c) for c in layout.cameras], keep_labels, pose_sets)


def unseen_random_poses(evaluator, count, seed):
    """``count`` valid random poses with every robot moving, drawn from ``seed``:
    poses that belong to no scenario, to test layouts on (Table I, last column)."""
    cell, scenario = evaluator.cell, evaluator.scenario
    return random_poses(PoseResolver(cell, scenario.source), RandomPoseSampler(cell), scenario,
                        RandomPoses(count=count, moving="all", seed=seed), "--random-poses")
