"""A geometry's bounding box and sphere in its frame's body, from Drake's ``CalcObb``.

The renderer's frustum test (a sphere per geometry), a robot's reach sphere and the
points whose speed bounds a robot's (a box's corners) all start from the same oriented
bounding box. A shape without one (a half space) has None. Where Drake cannot compute it
(a mesh file that can no longer be read), the box raises Drake's RuntimeError: the points
that bound a robot's speed must not lose a part of it. The sphere is None then, and its
users (a frustum test and a reach) take the geometry as unbounded.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import CalcObb, GeometryId, SceneGraphInspector
from pydrake.math import RigidTransform

# The 8 corners of the cube of half-width 1 about the origin, (8, 3) float64.
BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def bounding_box(inspector: SceneGraphInspector, geometry: GeometryId
                 ) -> tuple[RigidTransform, NDArray[np.float64]] | None:
    """(X_BO, half widths (3,) float64): the geometry's oriented bounding box in the
    frame it is attached to, or None where it has none (a half space). Raises Drake's
    RuntimeError where the box cannot be computed."""
    obb = CalcObb(inspector.GetShape(geometry))
    if obb is None:
        return None
    return inspector.GetPoseInFrame(geometry) @ obb.pose(), np.asarray(obb.half_width())


def bounding_sphere(inspector: SceneGraphInspector, geometry: GeometryId
                    ) -> tuple[NDArray[np.float64], float] | None:
    """(centre (3,) float64 in the frame it is attached to, radius [m]) of the sphere
    around the geometry's bounding box, or None where it has none or it cannot be
    computed."""
    try:
        box = bounding_box(inspector, geometry)
    except RuntimeError:
        return None
    if box is None:
        return None
    X_BO, half_width = box
    return np.asarray(X_BO.translation(), dtype=np.float64), float(np.linalg.norm(half_width))
