"""Robot poses: named, inline and random valid ones, as plant position vectors.

A pose maps model instance names to joint positions; instances left out keep
their default positions. Random valid poses are drawn uniformly inside the joint
limits and rejected while any robot body touches another robot, itself (links
that are not neighbours), a fixture or the floor, as SceneGraph's collision query
reports it.
"""

import dataclasses

import numpy as np

from drake_occl.errors import InputError

MAX_TRIES_PER_POSE = 2000


@dataclasses.dataclass
class LabeledPose:
    """A full plant position vector ``q`` (num_positions,) float64, and its name."""

    name: str
    q: np.ndarray


class PoseResolver:
    """Turns poses of a scenario into plant position vectors, checking each value."""

    def __init__(self, cell, source):
        """``cell``: a CellDiagram; ``source``: the file named in error messages."""
        self.cell = cell
        self.plant = cell.plant
        self.source = source
        self.default_q = self.plant.GetPositions(self.plant.CreateDefaultContext()).copy()
        self._lower = self.plant.GetPositionLowerLimits()
        self._upper = self.plant.GetPositionUpperLimits()

    def positions(self, pose, field, base=None) -> np.ndarray:
        """(num_positions,) float64: ``base`` (or the defaults) with ``pose`` applied."""
        q = (self.default_q if base is None else base).copy()
        for name, values in pose.items():
            if not self.plant.HasModelInstanceNamed(name):
                raise InputError(self.source, f"{field}.{name}",
                                 f"unknown model instance '{name}' (robots: {self.cell.robots})")
            instance = self.plant.GetModelInstanceByName(name)
            n = self.plant.num_positions(instance)
            if len(values) != n:
                raise InputError(self.source, f"{field}.{name}",
                                 f"expected {n} joint positions, got {len(values)}")
            lo = self.plant.GetPositionsFromArray(instance, self._lower)
            hi = self.plant.GetPositionsFromArray(instance, self._upper)
            for k, value in enumerate(values):
                if not lo[k] <= value <= hi[k]:
                    raise InputError(
                        self.source, f"{field}.{name}[{k}]",
                        f"joint position {value:.4g} is outside the limits "
                        f"[{lo[k]:.4g}, {hi[k]:.4g}]")
            self.plant.SetPositionsInArray(instance, np.asarray(values, float), q)
        return q

    def named(self, scenario, name, field) -> np.ndarray:
        if name not in scenario.named_poses:
            raise InputError(self.source, field, f"unknown pose name '{name}'")
        return self.positions(scenario.named_poses[name], f"named_poses.{name}")


class RandomPoseSampler:
    """Draws valid random poses (uniform in joint limits, collision-free)."""

    def __init__(self, cell):
        self.cell = cell
        self.plant = cell.plant
        self._context = cell.create_context()
        self._plant_context = cell.plant_context(self._context)
        self._robot_instances = [self.plant.GetModelInstanceByName(r) for r in cell.robots]
        inspector = cell.scene_graph.model_inspector()
        robot_set = {int(i) for i in self._robot_instances}
        self._is_robot_geometry = {}
        for geometry_id in inspector.GetAllGeometryIds():
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
            self._is_robot_geometry[geometry_id] = (
                body is not None and int(body.model_instance()) in robot_set)

    def in_collision(self, q) -> bool:
        """Whether any robot geometry penetrates another geometry at ``q``."""
        self.plant.SetPositions(self._plant_context, q)
        query = self.plant.get_geometry_query_input_port().Eval(self._plant_context)
        for pair in query.ComputePointPairPenetration():
            if self._is_robot_geometry[pair.id_A] or self._is_robot_geometry[pair.id_B]:
                return True
        return False

    def sample(self, rng, base_q, moving, source, field) -> np.ndarray:
        """A valid pose: the instances named in ``moving`` drawn at random, the rest
        as in ``base_q``. Raises InputError after MAX_TRIES_PER_POSE failures."""
        lower = self.plant.GetPositionLowerLimits()
        upper = self.plant.GetPositionUpperLimits()
        for _ in range(MAX_TRIES_PER_POSE):
            q = base_q.copy()
            for name in moving:
                instance = self.plant.GetModelInstanceByName(name)
                lo = self.plant.GetPositionsFromArray(instance, lower)
                hi = self.plant.GetPositionsFromArray(instance, upper)
                self.plant.SetPositionsInArray(instance, rng.uniform(lo, hi), q)
            if not self.in_collision(q):
                return q
        raise InputError(
            source, field, f"found no collision-free pose for {list(moving)} in "
            f"{MAX_TRIES_PER_POSE} tries; check the cell layout and the joint limits")


def scenario_poses(cell, scenario) -> dict[str, list[LabeledPose]]:
    """Every pose of every scenario of a scenario file, by scenario name, in order.

    Random poses are reproducible from each scenario's seed.
    """
    resolver = PoseResolver(cell, scenario.source)
    sampler = None
    result = {}
    for i, entry in enumerate(scenario.scenarios):
        field = f"scenarios[{i}]"
        poses = []
        for j, pose in enumerate(entry.poses):
            where = f"{field}.poses[{j}]"
            if isinstance(pose, str):
                poses.append(LabeledPose(pose, resolver.named(scenario, pose, where)))
            else:
                poses.append(LabeledPose(f"pose_{j}", resolver.positions(pose, where)))
        if entry.random is not None:
            sampler = sampler or RandomPoseSampler(cell)
            poses.extend(random_poses(resolver, sampler, scenario, entry.random, f"{field}.random"))
        result[entry.name] = poses
    return result


def random_poses(resolver, sampler, scenario, spec, field) -> list[LabeledPose]:
    """``spec.count`` valid random poses of a RandomPoses block."""
    rng = np.random.default_rng(spec.seed)
    robots = resolver.cell.robots
    if not robots:
        raise InputError(resolver.source, field, "the cell has no robots to move")
    if spec.hold in scenario.named_poses:
        hold_q = resolver.positions(scenario.named_poses[spec.hold], f"named_poses.{spec.hold}")
    else:
        hold_q = resolver.default_q
    poses = []
    for k in range(spec.count):
        moving = [robots[rng.integers(len(robots))]] if spec.moving == "one" else robots
        q = sampler.sample(rng, hold_q, moving, resolver.source, field)
        label = f"random_{k:02d}" + (f"_{moving[0]}" if spec.moving == "one" else "")
        poses.append(LabeledPose(label, q))
    return poses

