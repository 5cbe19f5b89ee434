"""Mesh conversion: COLLADA units and up axes, glTF's y-up, decimation, bad files."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Mesh

from drake_occl.errors import InputError
from drake_occl.mesh_conversion import convert_mesh, load_mesh

MESHES = Path(__file__).parents[1] / "scenarios" / "mesh_arm_description" / "meshes"


def drake_hull_bounds(path):
    """(min, max) of Drake's own convex hull of a mesh file: how Drake reads it."""
    hull = Mesh(str(path)).GetConvexHull()
    vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    return vertices.min(axis=0), vertices.max(axis=0)


@pytest.mark.parametrize("link", ["base_link", "link_1", "link_2"])
def test_collada_units_and_up_axis_are_applied(tmp_path, link):
    # The example's COLLADA visuals are in mm z-up, m y-up and cm x-up; their STL
    # collision twins are the same shapes in metres, z-up.
    converted = convert_mesh(MESHES / "visual" / f"{link}.dae", tmp_path / f"{link}.obj")
    reference = trimesh.load(str(MESHES / "collision" / f"{link}.stl"))
    lo, hi = drake_hull_bounds(converted.path)
    np.testing.assert_allclose(lo, reference.bounds[0], atol=1e-6)
    np.testing.assert_allclose(hi, reference.bounds[1], atol=1e-6)
    assert converted.triangles_out == converted.triangles_in == len(reference.faces)


def test_gltf_is_written_y_up_and_read_z_up(tmp_path):
    tall = trimesh.creation.box([0.1, 0.2, 0.6])
    tall.apply_translation([0, 0, 0.3])
    tall.export(str(tmp_path / "tall.stl"))
    convert_mesh(tmp_path / "tall.stl", tmp_path / "tall.gltf")
    lo, hi = drake_hull_bounds(tmp_path / "tall.gltf")  # Drake turns glTF z-up itself
    np.testing.assert_allclose(lo, [-0.05, -0.1, 0.0], atol=1e-6)
    np.testing.assert_allclose(hi, [0.05, 0.1, 0.6], atol=1e-6)
    np.testing.assert_allclose(load_mesh(tmp_path / "tall.gltf").bounds, [lo, hi], atol=1e-6)


def test_ply_and_obj_inputs_keep_their_coordinates(tmp_path):
    converted = convert_mesh(MESHES / "visual" / "link_3.ply", tmp_path / "link_3.obj")
    np.testing.assert_allclose(drake_hull_bounds(converted.path),
                               [[-0.035, -0.035, -0.02], [0.035, 0.035, 0.42]], atol=1e-6)
    assert "vn " in converted.path.read_text()  # normals for the renderer


def test_decimation_keeps_the_budget_and_the_shape(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.2)  # 20480 triangles
    sphere.export(str(tmp_path / "ball.stl"))
    converted = convert_mesh(tmp_path / "ball.stl", tmp_path / "ball.obj", max_triangles=1000)
    assert converted.triangles_in == 20480
    assert 800 <= converted.triangles_out <= 1000
    lo, hi = drake_hull_bounds(converted.path)
    np.testing.assert_allclose(hi - lo, [0.4] * 3, atol=0.01)


def test_bad_mesh_files_name_the_file(tmp_path):
    (tmp_path / "broken.stl").write_text("solid nothing\nendsolid nothing\n")
    with pytest.raises(InputError, match="broken.stl"):
        load_mesh(tmp_path / "broken.stl")
    (tmp_path / "part.3ds").write_bytes(b"\0")
    with pytest.raises(InputError, match="unsupported mesh format '.3ds'"):
        load_mesh(tmp_path / "part.3ds")


def test_a_garbage_stl_is_named_as_not_an_stl(tmp_path):
    # 300 bytes whose header counts triangles the file does not hold, not starting with
    # 'solid': trimesh would guess a text encoding with a module it does not depend on.
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(bytes(range(256)) + b"\xff" * 44)
    with pytest.raises(InputError, match=r"garbage.stl: not a valid STL file: not binary "
                       r"\(its header counts \d+ triangles.*not ASCII"):
        load_mesh(garbage)


def test_an_ascii_stl_with_a_latin1_part_name_is_read(tmp_path):
    box = trimesh.creation.box([0.8, 0.6, 0.75])
    text = trimesh.exchange.stl.export_stl_ascii(box).replace("solid", "solid Bauteil_\xe4", 1)
    (tmp_path / "table.stl").write_bytes(text.encode("latin-1"))
    np.testing.assert_allclose(load_mesh(tmp_path / "table.stl").extents, [0.8, 0.6, 0.75])


def test_decimation_of_slivers_and_small_parts_keeps_every_part(tmp_path):
    # A finely faceted cylinder (long slivers, which quadric collapse will not thin)
    # and a small box on top: CAD output that the collapse alone gets wrong.
    cylinder = trimesh.creation.cylinder(radius=0.05, height=0.4, sections=1500)
    box = trimesh.creation.box([0.04, 0.04, 0.04])
    box.apply_translation([0, 0, 0.3])
    trimesh.util.concatenate([cylinder, box]).export(str(tmp_path / "part.stl"))
    converted = convert_mesh(tmp_path / "part.stl", tmp_path / "part.obj", max_triangles=300)
    assert converted.triangles_in == 6012 and converted.triangles_out <= 300
    lo, hi = drake_hull_bounds(converted.path)
    np.testing.assert_allclose(lo, [-0.05, -0.05, -0.2], atol=0.01)
    np.testing.assert_allclose(hi, [0.05, 0.05, 0.32], atol=0.01)
