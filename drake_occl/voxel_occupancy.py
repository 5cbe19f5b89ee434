"""Which voxels a robot's geometry fills, or comes within a margin of.

Used for swept volumes (the voxels within a margin of a robot anywhere along a
motion) and for the space solid geometry fills at an instant. Distances are
computed exactly from each collision shape's own frame for boxes, cylinders,
spheres and capsules; an ellipsoid counts as the box around it and a mesh as the
box around its convex hull (larger, so on the safe side). A half space fills no
voxel of a bounded work space's interest and is left out.
"""

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, HalfSpace, Role, Sphere


class VoxelOccupancy:
    """The collision geometry of some model instances, voxelized on a grid."""

    def __init__(self, grid, plant, inspector, instance_names=None):
        """``instance_names``: the models whose geometry counts; None: every model."""
        self.grid = grid
        self.plant = plant
        self._context = plant.CreateDefaultContext()
        instances = (set(range(plant.num_model_instances())) if instance_names is None else
                     {int(plant.GetModelInstanceByName(n)) for n in instance_names})
        self._geometries = []  # (body, X_BG, shape kind, half sizes)
        for geometry_id in inspector.GetAllGeometryIds(Role.kProximity):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
            if body is None or int(body.model_instance()) not in instances:
                continue
            shape = inspector.GetShape(geometry_id)
            if isinstance(shape, HalfSpace):
                continue
            self._geometries.append((body, inspector.GetPoseInFrame(geometry_id),
                                     *_shape_extent(shape)))

    def near(self, q, margin, among=None) -> np.ndarray:
        """(grid.count,) bool: voxel centres within ``margin`` [m] of the geometry at ``q``
        (inside it when ``margin`` is 0); only voxels in ``among`` ((grid.count,) bool)
        are tested when it is given."""
        mask = np.zeros(self.grid.count, dtype=bool)
        self.plant.SetPositions(self._context, q)
        for body, X_BG, kind, half in self._geometries:
            X_WG = self.plant.EvalBodyPoseInWorld(self._context, body) @ X_BG
            reach = np.linalg.norm(half) + margin
            indices = self._indices_in_box(X_WG.translation() - reach, X_WG.translation() + reach)
            if among is not None:
                indices = indices[among[indices]]
            if indices.size == 0:
                continue
            p_G = (self.grid.centres_of(indices) - X_WG.translation()) @ X_WG.rotation().matrix()
            mask[indices[_distance(kind, half, p_G) <= margin]] = True
        return mask

    def _indices_in_box(self, lo, hi):
        """Indices of the voxels whose centres lie in the box [lo, hi]."""
        ranges = []
        for k in range(3):
            first = int(np.ceil((lo[k] - self.grid.min[k]) / self.grid.size - 0.5))
            last = int(np.floor((hi[k] - self.grid.min[k]) / self.grid.size - 0.5))
            first, last = max(first, 0), min(last, self.grid.shape[k] - 1)
            if first > last:
                return np.zeros(0, dtype=np.int64)
            ranges.append(np.arange(first, last + 1))
        ix, iy, iz = np.meshgrid(*ranges, indexing="ij")
        return np.ravel_multi_index((ix.ravel(), iy.ravel(), iz.ravel()), self.grid.shape)


def _shape_extent(shape):
    """(kind, half sizes (3,)) of a shape: the parameters _distance needs."""
    if isinstance(shape, Box):
        return "box", np.array([shape.width(), shape.depth(), shape.height()]) / 2
    if isinstance(shape, Sphere):
        return "sphere", np.full(3, shape.radius())
    if isinstance(shape, Cylinder):
        return "cylinder", np.array([shape.radius(), shape.radius(), shape.length() / 2])
    if isinstance(shape, Capsule):
        return "capsule", np.array([shape.radius(), shape.radius(),
                                    shape.length() / 2 + shape.radius()])
    if isinstance(shape, Ellipsoid):
        return "box", np.array([shape.a(), shape.b(), shape.c()])
    vertices = shape.GetConvexHull().vertices()
    corners = np.array([vertices[i] for i in range(len(vertices))])
    return "box", np.abs(corners).max(axis=0)


def _distance(kind, half, p):
    """(K,) distance from points p (K, 3) in the shape's frame to the shape (0 inside)."""
    if kind == "box":
        return np.linalg.norm(np.maximum(np.abs(p) - half, 0.0), axis=1)
    if kind == "sphere":
        return np.maximum(np.linalg.norm(p, axis=1) - half[0], 0.0)
    radial = np.linalg.norm(p[:, :2], axis=1)
    if kind == "cylinder":
        return np.hypot(np.maximum(radial - half[0], 0.0),
                        np.maximum(np.abs(p[:, 2]) - half[2], 0.0))
    segment = half[2] - half[0]  # capsule: distance to the axis segment, less the radius
    axial = np.maximum(np.abs(p[:, 2]) - segment, 0.0)
    return np.maximum(np.hypot(radial, axial) - half[0], 0.0)
