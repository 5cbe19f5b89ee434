"""What each robot can touch: a sphere that holds its collision geometry in every pose.

Random poses are drawn per group of robots that can touch each other (assets.poses):
two robots whose reach spheres do not meet never touch, whatever their positions, so
their draws are independent and each group's draw stays exact and cheap. A sphere is
centred on the origin of the robot's first body (its base) as the plant sets it by
default, and its radius bounds, by the triangle inequality along the kinematic chain
from the world, how far a corner of any collision geometry's bounding box (Drake's
``CalcObb``) gets from there: a joint adds the offsets of its two frames, and a
prismatic joint its largest travel. A joint that can travel without bound (planar,
floating, a prismatic joint without limits), or geometry without a bounding box (a
half space), makes the robot's reach infinite: it is grouped with every robot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Role, SceneGraphInspector
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body, Joint, ModelInstanceIndex

from drake_occl.perception.geometry_bounds import bounding_sphere

# Joints whose child frame M keeps its origin on the parent frame F's origin.
_TURNING = {"revolute", "ball_rpy", "universal", "weld"}


def _travel(joint: Joint) -> float:
    """The most |p_FM| [m] a joint's positions within their limits give (inf: unbounded)."""
    if joint.type_name() in _TURNING:
        return 0.0
    if joint.type_name() == "prismatic":
        return float(np.max(np.abs([joint.position_lower_limits()[0],
                                    joint.position_upper_limits()[0]])))
    return float("inf")


class ReachBound:
    """Bounds on how far each body's origin gets from a point, over all positions."""

    def __init__(self, plant: MultibodyPlant) -> None:
        self.plant = plant
        self._context = plant.CreateDefaultContext()
        self._inboard = {int(plant.get_joint(j).child_body().index()): plant.get_joint(j)
                         for j in plant.GetJointIndices()}

    def _static(self, body: Body) -> bool:
        """Whether no joint between the world and ``body`` has positions."""
        while int(body.index()) in self._inboard:
            joint = self._inboard[int(body.index())]
            if joint.num_positions() > 0:
                return False
            body = joint.parent_body()
        return True

    def distance(self, body: Body, p_W: NDArray[np.float64]) -> float:
        """An upper bound [m] on |p_WBo - p_W| over all positions within limits: exact
        for a body welded to the world, else the parent's bound plus the joint's
        frame offsets and travel."""
        if self._static(body):
            return float(np.linalg.norm(
                self.plant.EvalBodyPoseInWorld(self._context, body).translation() - p_W))
        joint = self._inboard[int(body.index())]
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        X_BM = joint.frame_on_child().GetFixedPoseInBodyFrame()
        return (self.distance(joint.parent_body(), p_W) + np.linalg.norm(X_PF.translation())
                + _travel(joint) + np.linalg.norm(X_BM.translation()))

    def sphere(self, inspector: SceneGraphInspector, instance: ModelInstanceIndex
               ) -> tuple[NDArray[np.float64], float]:
        """(centre (3,) float64 in W, radius [m]) of a sphere that holds every collision
        geometry of the model instance in every pose (radius 0 without geometry)."""
        bodies = [self.plant.get_body(b) for b in self.plant.GetBodyIndices(instance)]
        centre = self.plant.EvalBodyPoseInWorld(self._context, bodies[0]).translation()
        radius = 0.0
        for body in bodies:
            frame = self.plant.GetBodyFrameIdIfExists(body.index())
            geometries = [] if frame is None else inspector.GetGeometries(frame, Role.kProximity)
            for geometry in geometries:
                sphere = bounding_sphere(inspector, geometry)
                if sphere is None:
                    return centre, float("inf")
                p_BO, r = sphere
                radius = max(radius, self.distance(body, centre) + np.linalg.norm(p_BO) + r)
        return centre, float(radius)


def reach_groups(plant: MultibodyPlant, inspector: SceneGraphInspector,
                 instances: Sequence[ModelInstanceIndex]) -> list[list[ModelInstanceIndex]]:
    """``instances`` split into groups of robots linked by meeting reach spheres (two
    robots in different groups can never touch), in the order of each group's first
    robot, each group in the order given."""
    bound = ReachBound(plant)
    spheres = [bound.sphere(inspector, instance) for instance in instances]
    group = list(range(len(instances)))  # union-find: index -> a member closer to its root

    def root(k: int) -> int:
        while group[k] != k:
            k = group[k]
        return k

    for i, (centre_i, radius_i) in enumerate(spheres):
        for j in range(i):
            centre_j, radius_j = spheres[j]
            if np.linalg.norm(centre_i - centre_j) <= radius_i + radius_j:
                group[max(root(i), root(j))] = min(root(i), root(j))
    groups: dict[int, list[ModelInstanceIndex]] = {}
    for k, instance in enumerate(instances):
        groups.setdefault(root(k), []).append(instance)
    return list(groups.values())
