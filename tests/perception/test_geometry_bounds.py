"""The bounding box and sphere of a geometry, against boxes and spheres measured by hand."""

import numpy as np
import pytest
from pydrake.geometry import Box, GeometryInstance, HalfSpace, Mesh, SceneGraph, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

from drake_occl.perception.geometry_bounds import BOX_CORNERS, bounding_box, bounding_sphere


def inspector_with(*shapes_and_poses):
    scene_graph = SceneGraph()
    source = scene_graph.RegisterSource("test")
    ids = [scene_graph.RegisterAnchoredGeometry(source, GeometryInstance(X, shape, f"g{i}"))
           for i, (shape, X) in enumerate(shapes_and_poses)]
    return scene_graph.model_inspector(), ids


def test_a_turned_box_has_its_pose_and_half_widths_and_the_sphere_through_its_corners():
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.5, -1.0, 2.0])
    inspector, [box] = inspector_with((Box(0.2, 0.4, 1.0), X))
    X_BO, half = bounding_box(inspector, box)
    corners = (X_BO @ (BOX_CORNERS * half).T).T
    expected = (X @ (BOX_CORNERS * [0.1, 0.2, 0.5]).T).T  # the box's own corners
    np.testing.assert_allclose(sorted(map(tuple, corners)), sorted(map(tuple, expected)),
                               atol=1e-9)
    centre, radius = bounding_sphere(inspector, box)
    np.testing.assert_allclose(centre, X.translation(), atol=1e-12)
    assert radius == pytest.approx(np.sqrt(0.1**2 + 0.2**2 + 0.5**2))


def test_a_sphere_is_held_by_its_sphere_and_a_half_space_has_no_bound():
    inspector, [ball, floor] = inspector_with((Sphere(0.3), RigidTransform([1, 2, 3])),
                                              (HalfSpace(), RigidTransform()))
    centre, radius = bounding_sphere(inspector, ball)
    np.testing.assert_allclose(centre, [1, 2, 3], atol=1e-12)
    assert 0.3 <= radius <= 0.3 * np.sqrt(3) + 1e-9  # the sphere's cube, corner to centre
    assert bounding_box(inspector, floor) is None and bounding_sphere(inspector, floor) is None


def test_a_box_that_cannot_be_computed_raises_and_its_sphere_is_unbounded(tmp_path):
    # A mesh whose file is gone (a model folder moved away after it was written).
    inspector, [part] = inspector_with((Mesh(str(tmp_path / "gone.obj")), RigidTransform()))
    with pytest.raises(RuntimeError):
        bounding_box(inspector, part)  # a robot's speed points must not lose the part
    assert bounding_sphere(inspector, part) is None  # unbounded, for the frustum and reach
