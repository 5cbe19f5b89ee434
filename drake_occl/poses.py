"""Robot poses: named, inline and random valid ones, as plant position vectors.

A pose maps model instance names to joint positions; instances left out keep
their default positions. Random valid poses are drawn uniformly inside the joint
limits and rejected while any robot body touches another robot, itself (links
that are not neighbours), a fixture or the floor, as SceneGraph's collision query
reports it.
"""

import dataclasses

import numpy as np
from pydrake.multibody.tree import ModelInstanceIndex

from drake_occl.errors import InputError

MAX_TRIES_PER_POSE = 2000


@dataclasses.dataclass
class LabeledPose:
    """A full plant position vector ``q`` (num_positions,) float64, and its name."""

    name: str
    q: np.ndarray


def instance_limits(plant, instance):
    """(lower, upper) joint position limits of one model instance, (n,) float64 each."""
    return (plant.GetPositionsFromArray(instance, plant.GetPositionLowerLimits()),
            plant.GetPositionsFromArray(instance, plant.GetPositionUpperLimits()))


def robot_names(plant):
    """The model instances that are robots: they have positions, all within finite
    limits (free bodies such as a walking person are not robots)."""
    names = []
    for i in range(plant.num_model_instances()):
        instance = ModelInstanceIndex(i)
        if plant.num_positions(instance) == 0:
            continue
        lo, hi = instance_limits(plant, instance)
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            names.append(plant.GetModelInstanceName(instance))
    return names


class PoseResolver:
    """Turns poses of a scenario into plant position vectors, checking each value."""

    def __init__(self, cell, source):
        """``cell``: a CellDiagram; ``source``: the file named in error messages."""
        self.cell = cell
        self.plant = cell.plant
        self.source = source
        self.default_q = self.plant.GetPositions(self.plant.CreateDefaultContext()).copy()

    def positions(self, pose, field, base=None) -> np.ndarray:
        """(num_positions,) float64: ``base`` (or the defaults) with ``pose`` applied."""
        q = (self.default_q if base is None else base).copy()
        for name, values in pose.items():
            if not self.plant.HasModelInstanceNamed(name):
                raise InputError(self.source, f"{field}.{name}",
                                 f"unknown model instance '{name}' (robots: {self.cell.robots})")
            self.plant.SetPositionsInArray(
                self.plant.GetModelInstanceByName(name),
                self.joints(name, values, f"{field}.{name}"), q)
        return q

    def joints(self, name, values, field) -> np.ndarray:
        """One instance's joint positions, checked for count and limits: (n,) float64."""
        instance = self.plant.GetModelInstanceByName(name)
        n = self.plant.num_positions(instance)
        if len(values) != n:
            raise InputError(self.source, field, f"expected {n} joint positions, got {len(values)}")
        lo, hi = instance_limits(self.plant, instance)
        for k, value in enumerate(values):
            if not lo[k] <= value <= hi[k]:
                raise InputError(self.source, f"{field}[{k}]",
                                 f"joint position {value:.4g} is outside the limits "
                                 f"[{lo[k]:.4g}, {hi[k]:.4g}]")
        return np.asarray(values, dtype=float)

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
        instances = [self.plant.GetModelInstanceByName(name) for name in moving]
        limits = [instance_limits(self.plant, instance) for instance in instances]
        for _ in range(MAX_TRIES_PER_POSE):
            q = base_q.copy()
            for instance, (lo, hi) in zip(instances, limits):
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

