"""How fast a robot moves along a path: the speed of its fastest point.

Speed and separation monitoring scales a motion by the speed v of the robot's
fastest point toward a person (issue 32; ISO/TS 15066, 5.5.4). Its points are
body-fixed: the 8 corners of each collision geometry's bounding box (Drake's
``CalcObb``, meshes included), which bound how fast any point of that geometry
moves. Speeds are finite differences between path samples at the planned timing.
The cycle-time evaluator and the simulated separation monitor both read them here,
so that the time they predict and the time a run takes share one nominal speed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Role, SceneGraphInspector
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from drake_occl.perception.geometry_bounds import BOX_CORNERS, bounding_box


class RobotPoints:
    """The body-fixed points of one robot whose speed bounds its geometry's speed."""

    def __init__(self, plant: MultibodyPlant, inspector: SceneGraphInspector,
                 robot: str) -> None:
        """``plant``: the finalized plant (its own context is used, not the caller's);
        ``robot``: the model instance name. A robot without collision geometry has
        its bodies' origins as points."""
        self.plant = plant
        self._context = plant.CreateDefaultContext()
        instance = plant.GetModelInstanceByName(robot)
        points: dict[int, list[NDArray[np.float64]]] = {}
        for geometry_id in inspector.GetAllGeometryIds(Role.kProximity):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
            if body is None or body.model_instance() != instance:
                continue
            box = bounding_box(inspector, geometry_id)  # None: a half space
            if box is None:
                continue
            X_BO, half_width = box
            corners = (X_BO @ (BOX_CORNERS * half_width).T).T
            points.setdefault(int(body.index()), []).append(corners)
        if not points:
            points = {int(b): [np.zeros((1, 3))] for b in plant.GetBodyIndices(instance)}
        self._bodies = [(plant.get_body(BodyIndex(index)), np.vstack(p).T)
                        for index, p in points.items()]
        self.count = sum(p.shape[1] for _, p in self._bodies)

    def in_world(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """(count, 3) float64: the points in the world with the plant at ``q``
        ((num_positions,) float64)."""
        self.plant.SetPositions(self._context, q)
        return np.vstack([(self.plant.EvalBodyPoseInWorld(self._context, body) @ p_B).T
                          for body, p_B in self._bodies])

    def path_speeds(self, path: NDArray[np.float64], duration: float) -> NDArray[np.float64]:
        """(K,) float64 [m/s]: the fastest point's speed at each of the K >= 2 rows of
        ``path`` ((K, num_positions), equally spaced in time over ``duration`` [s]):
        the larger of the finite differences over the two intervals next to it (on
        the safe side: a larger nominal speed slows a motion more)."""
        path = np.asarray(path, dtype=np.float64)
        if path.ndim != 2 or path.shape[0] < 2:
            raise ValueError(f"path must be (K >= 2, num_positions), got {path.shape}")
        if not duration > 0:
            raise ValueError(f"duration must be positive, got {duration}")
        world = np.array([self.in_world(q) for q in path])  # (K, count, 3)
        interval = duration / (len(path) - 1)
        steps = np.linalg.norm(np.diff(world, axis=0), axis=2).max(axis=1) / interval
        return np.maximum(np.append(steps, steps[-1]), np.insert(steps, 0, steps[0]))
