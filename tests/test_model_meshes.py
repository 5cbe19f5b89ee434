"""Models with STL, COLLADA and PLY meshes in a scenario: converted once, seen by the cameras."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from drake_occl.cell_diagram import build_cell_diagram
from drake_occl.cli import main
from drake_occl.errors import InputError
from drake_occl.layout import camera_pose_in_world
from drake_occl.scenario import load_scenario

DESCRIPTION = Path(__file__).parents[1] / "scenarios" / "mesh_arm_description"
ARM_TOP = 0.2 + 0.25 + 0.5 + 0.4 + 0.08  # joint offsets and the wrist's length [m]
ARM_DIRECTIVES = """
    directives:
      - add_model: {name: arm, file: package://mesh_arm_description/urdf/mesh_arm.urdf}
      - add_weld: {parent: world, child: arm::base_link}
    """
ARM_CELL = "\n    package_xmls: [mesh_arm_description/package.xml]" + ARM_DIRECTIVES


@pytest.fixture
def load_cell(write_cell):
    """load_cell(yaml) -> a Scenario loaded from a file, for paths relative to it."""
    return lambda text: load_scenario(filename=write_cell(text))


@pytest.fixture
def vendor_folder(tmp_path):
    shutil.copytree(DESCRIPTION, tmp_path / "mesh_arm_description")
    return tmp_path / "mesh_arm_description"


def test_a_vendor_urdf_is_converted_once_and_rendered(load_cell, vendor_folder, capsys):
    scenario = load_cell(ARM_CELL)
    said = capsys.readouterr().err
    assert said.count("converted 10 meshes") == 1 and "mesh_arm.urdf" in said
    assert load_cell(ARM_CELL).directives[0].add_model.file == \
        scenario.directives[0].add_model.file
    assert capsys.readouterr().err == ""  # the second time, from the cache, silently
    cell = build_cell_diagram(scenario, ["down"])
    context = cell.create_context()
    height = 2.5
    cell.set_camera_poses(context, [camera_pose_in_world([0, 0, height], 0.0, np.pi / 2)])
    depth = cell.render_depth(context, 0)
    assert depth[240, 320] == pytest.approx(height - ARM_TOP, abs=2e-3)


def test_a_changed_mesh_is_converted_again(load_cell, vendor_folder, capsys):
    load_cell(ARM_CELL)
    capsys.readouterr()
    stl = vendor_folder / "meshes" / "collision" / "link_4.stl"
    mesh = trimesh.load(str(stl))
    mesh.apply_scale(1.1)
    mesh.export(str(stl))
    load_cell(ARM_CELL)
    assert "converted 10 meshes" in capsys.readouterr().err


def test_an_unknown_package_names_the_mesh_and_the_remedy(load_cell, vendor_folder):
    (vendor_folder / "package.xml").unlink()
    with pytest.raises(InputError, match="directives\\[0\\].add_model.file"):
        load_cell("\n    package_xmls: []" + ARM_DIRECTIVES)


def test_package_option_and_ros_package_path(write_cell, vendor_folder, tmp_path, capsys,
                                             monkeypatch):
    (vendor_folder / "package.xml").unlink()
    cell = write_cell(ARM_DIRECTIVES + "scenarios: [{name: s, poses: [{}]}]\n")
    layout = tmp_path / "layout.yaml"
    layout.write_text("cameras: [{name: c, position: [2, 0, 1], yaw_deg: 180, pitch_deg: 0}]\n")
    assert main(["detect", str(cell), "--layout", str(layout)]) == 2
    assert "mesh_arm_description" in capsys.readouterr().err
    monkeypatch.delenv("DRAKE_OCCL_PACKAGES", raising=False)
    assert main(["detect", str(cell), "--layout", str(layout),
                 "--package", f"mesh_arm_description={vendor_folder}"]) == 0
    monkeypatch.delenv("DRAKE_OCCL_PACKAGES")
    (vendor_folder / "package.xml").write_text(
        (DESCRIPTION / "package.xml").read_text())
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path))
    assert main(["detect", str(cell), "--layout", str(layout)]) == 0
    assert main(["detect", str(cell), "--layout", str(layout), "--package", "nodir"]) == 2
    assert "expected NAME=DIR" in capsys.readouterr().err


def test_collision_geometry_the_cameras_cannot_see_is_an_error(load_cell, tmp_path):
    (tmp_path / "ghost.urdf").write_text("""<?xml version="1.0"?>
        <robot name="ghost"><link name="post">
          <visual><geometry><mesh filename="post.vtk"/></geometry></visual>
          <collision><geometry><box size="0.1 0.1 1"/></geometry></collision>
        </link></robot>""")
    (tmp_path / "post.vtk").write_text("")
    scenario = load_cell("""
        directives:
          - add_model: {name: ghost, file: ghost.urdf}
          - add_weld: {parent: world, child: ghost::post}
        """)
    with pytest.raises(InputError, match="model 'ghost' body 'post' has collision geometry but "
                       "nothing the cameras render"):
        build_cell_diagram(scenario, ["c"])


CRATE_CELL = """
    directives:
      - add_model: {{name: crate, file: {file}}}
      - add_weld:
          parent: world
          child: crate::{body}
          X_PC: {{translation: [1.0, 1.0, 0.25], rotation: !Rpy {{deg: [0, 0, 20]}}}}
    workspace: {{min: [0, 0, 0], max: [2, 2, 1.2], voxel_size: 0.04}}
    scenarios: [{{name: still, poses: [{{}}]}}]
    """


def test_an_stl_crate_hides_what_the_same_primitive_box_hides(write_cell, tmp_path, box_model,
                                                              capsys):
    size = [0.6, 0.4, 0.5]
    trimesh.creation.box(size).export(str(tmp_path / "crate.stl"))
    box_model(size, "crate.sdf")
    layout = tmp_path / "layout.yaml"
    layout.write_text("cameras: [{name: c, position: [0, 0.3, 2], yaw_deg: 30, pitch_deg: 40}]\n")
    figures = {}
    for file, body in (("crate.stl", "crate"), ("crate.sdf", "base")):
        cell = write_cell(CRATE_CELL.format(file=file, body=body), name=f"{body}.yaml")
        assert main(["detect", str(cell), "--layout", str(layout), "--json"]) == 0
        figures[file] = json.loads(capsys.readouterr().out)["scenarios"][0]
    mesh, primitive = figures["crate.stl"], figures["crate.sdf"]
    assert primitive["occluded_m3"] > 0.1 and primitive["out_of_sight_m3"] > 0.1
    for key in ("occluded_m3", "out_of_sight_m3"):
        assert mesh[key] == pytest.approx(primitive[key], rel=0.01)


def test_an_sdf_with_stl_meshes_and_a_missing_package_xml(load_cell, tmp_path):
    trimesh.creation.box([0.4, 0.4, 1.0]).export(str(tmp_path / "post.stl"))
    (tmp_path / "post.sdf").write_text("""<?xml version="1.0"?>
        <sdf version="1.9"><model name="post"><link name="body">
          <visual name="v"><geometry><mesh><uri>post.stl</uri></mesh></geometry></visual>
          <collision name="c"><geometry><mesh><uri>post.stl</uri></mesh></geometry></collision>
        </link></model></sdf>""")
    scenario = load_cell("""
        directives:
          - add_model: {name: post, file: post.sdf}
          - add_weld: {parent: world, child: post::body, X_PC: {translation: [0, 0, 0.5]}}
        """)
    assert scenario.directives[0].add_model.file.endswith("/post.sdf")
    assert "post.stl" not in Path(scenario.directives[0].add_model.file[7:]).read_text()
    cell = build_cell_diagram(scenario, ["down"])
    context = cell.create_context()
    cell.set_camera_poses(context, [camera_pose_in_world([0, 0, 2.0], 0.0, np.pi / 2)])
    assert cell.render_depth(context, 0)[240, 320] == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(InputError, match=r"package_xmls\[0\]: no such file"):
        load_cell("package_xmls: [nowhere/package.xml]\n")


def test_an_intruder_given_as_stl_is_converted(tmp_path):
    from drake_occl.plan import load_plan
    worker = trimesh.creation.cylinder(radius=0.25, height=1.75)
    worker.apply_translation([0, 0, 0.875])
    worker.export(str(tmp_path / "worker.stl"))
    (tmp_path / "plan.yaml").write_text(
        "intruders: [{name: worker, model: worker.stl, waypoints: [{time: 0, xy: [0, 0]}]}]\n")
    model = load_plan(tmp_path / "plan.yaml").intruders[0].model
    assert model.startswith("file://") and model.endswith("/worker.obj")
    assert trimesh.load(model[len("file://"):]).bounds[1][2] == pytest.approx(1.75)


def test_mesh_colours_are_kept_unless_the_urdf_gives_its_own(tmp_path):
    # Drake draws a mesh's own materials over the model's <material> (and warns), so
    # a visual with a <material> gets an uncoloured mesh; one without keeps the file's.
    from drake_occl.model_meshes import drake_ready_model
    from tests.test_mesh_conversion import collada_of_boxes

    for name, rgb in (("red", (0.8, 0.1, 0.1)), ("blue", (0.1, 0.2, 0.9))):
        (tmp_path / f"{name}.dae").write_text(collada_of_boxes(
            [(name, [0.2, 0.2, 0.2], [0, 0, 0], rgb), ("grey", [0.1] * 3, [0, 0, 0.2],
                                                      (0.5, 0.5, 0.5))]))
    (tmp_path / "two.urdf").write_text("""<robot name="two">
  <link name="a"><visual><geometry><mesh filename="red.dae"/></geometry></visual></link>
  <link name="b"><visual><geometry><mesh filename="blue.dae"/></geometry>
    <material name="green"><color rgba="0 1 0 1"/></material></visual></link>
  <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>
</robot>""")
    url = drake_ready_model("file://two.urdf", tmp_path / "two.urdf")
    meshes = Path(url.removeprefix("file://")).parent / "meshes"
    assert sorted(p.name for p in meshes.iterdir()) == ["000_red.mtl", "000_red.obj",
                                                        "001_blue.obj"]
    assert "Kd 0.8 0.102 0.102" in (meshes / "000_red.mtl").read_text()  # 8-bit colours
