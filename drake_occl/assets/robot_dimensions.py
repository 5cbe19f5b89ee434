"""A robot's size for import-robot: how far its geometry rises above its base and sinks
below it at the zero configuration, and how far it reaches from the base's z axis over
sampled configurations.

Each body's perception geometry is a set of points whose hull holds it (a mesh's
distinct vertices, a primitive's box corners). The reach poses only the points that
could lie farther out than the farthest found so far: a link of a 400,000-triangle
mesh over 1,000 sampled poses took 20 s posed whole in each.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Convex, Mesh, Role, Shape
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body
from pydrake.systems.framework import Context

from drake_occl.assets.mesh_conversion import distinct_rows, load_mesh
from drake_occl.perception.geometry_bounds import BOX_CORNERS
from drake_occl.perception.voxel_occupancy import primitive_extent

# How much less than the farthest sampled point the reach may be [m]: far below the
# millimetres import-robot prints, and what lets it pass over the points that cannot
# be farther (on a sphere around the axis, all of them).
REACH_TOLERANCE = 1e-5


def height_depth_reach(plant: MultibodyPlant, context: Context, root: Body,
                       positions: NDArray[np.float64]) -> tuple[float, float, float]:
    """(top of the geometry above the root body's frame, its bottom below it, at the
    default configuration; largest distance of the geometry from the root's z axis
    over ``positions``, (P, num_positions of the root's model) float64) [m]. The
    model's positions in ``context`` are left at the last of ``positions``."""
    instance = root.model_instance()
    points = _body_points(plant, context, instance)
    if not points:
        return 0.0, 0.0, 0.0
    plant.SetPositions(context, instance, plant.GetDefaultPositions(instance))
    z = np.concatenate([_posed(plant, context, root, body, p)[:, 2] for body, p in points])
    poses = []  # per configuration, (bodies, 4, 4) X_RB
    for q in positions:
        plant.SetPositions(context, instance, q)
        poses.append([_X_RB(plant, context, root, body) for body, _ in points])
    by_body = np.array(poses).reshape(len(positions), len(points), 4, 4).swapaxes(0, 1)
    reach = max(_farthest_from_axis(X_RB, p) for X_RB, (_, p) in zip(by_body, points))
    return float(z.max()), max(0.0, -float(z.min())), reach


def _body_points(plant, context, instance):
    """[(body, (k, 3) distinct points of its perception geometry in its frame)]."""
    inspector = plant.get_geometry_query_input_port().Eval(context).inspector()
    points = []
    for body_index in plant.GetBodyIndices(instance):
        frame_id = plant.GetBodyFrameIdIfExists(body_index)
        geometries = inspector.GetGeometries(frame_id, Role.kPerception) if frame_id else []
        if geometries:
            local = [(inspector.GetPoseInFrame(g) @ _shape_points(inspector.GetShape(g)).T).T
                     for g in geometries]
            points.append((plant.get_body(body_index), distinct_rows(np.vstack(local))[0]))
    return points


def _X_RB(plant, context, root, body):
    """(4, 4) pose of ``body`` in the root body's frame."""
    X_WR = plant.EvalBodyPoseInWorld(context, root)
    return (X_WR.inverse() @ plant.EvalBodyPoseInWorld(context, body)).GetAsMatrix4()


def _posed(plant, context, root, body, p_B):
    """(k, 3) points ``p_B`` of ``body`` in the root's frame, as ``context`` poses them."""
    X_RB = _X_RB(plant, context, root, body)
    return p_B @ X_RB[:3, :3].T + X_RB[:3, 3]


def _farthest_from_axis(X_RB, p_B):
    """The largest distance [m] from the z axis of the points ``p_B`` (k, 3) posed by
    each of ``X_RB`` (P, 4, 4), to REACH_TOLERANCE. A point ``rho`` from the points'
    centre (of their bounding box) is at most ``rho`` farther from the axis than the
    centre is: the poses are taken by their centre's distance, farthest first, and in
    each only the points that could be farther than the farthest so far are posed
    (often none)."""
    centre = (p_B.min(axis=0) + p_B.max(axis=0)) / 2
    rho = np.linalg.norm(p_B - centre, axis=1)
    order = np.argsort(-rho)
    p_B, rho = p_B[order], rho[order]
    R_xy, p_xy = X_RB[:, :2, :3], X_RB[:, :2, 3]  # (P, 2, 3), (P, 2)
    centre_distance = np.linalg.norm(R_xy @ centre + p_xy, axis=1)
    farthest = 0.0
    for k in np.argsort(-centre_distance):
        slack = farthest + REACH_TOLERANCE - centre_distance[k]
        if rho[0] <= slack:
            break  # this pose and every one after it
        n = int(np.searchsorted(-rho, -slack))  # the points with rho > slack
        xy = p_B[:n] @ R_xy[k].T + p_xy[k]
        farthest = max(farthest, float(np.sqrt(np.einsum("ij,ij->i", xy, xy).max())))
    return farthest


def _shape_points(shape: Shape) -> NDArray[np.float64]:
    """(k, 3) points in a shape's frame whose hull holds it (a mesh's vertices, a
    primitive's bounding box corners). Mesh vertices come from the file: Drake's
    own convex hull takes seconds on a mesh of many thousand triangles."""
    if isinstance(shape, Mesh | Convex):
        return load_mesh(shape.source().path()).vertices * np.asarray(shape.scale3())
    try:
        _, half = primitive_extent(shape)
    except TypeError:  # a half space or another unbounded shape
        return np.zeros((1, 3))
    return half * BOX_CORNERS
