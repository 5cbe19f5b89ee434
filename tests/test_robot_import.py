"""import-robot: a vendor URDF folder into a Drake package with self-collision filters."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_occl.cli import main
from drake_occl.errors import InputError
from drake_occl.model_packages import add_model_packages
from drake_occl.robot_import import import_robot

DESCRIPTION = Path(__file__).parents[1] / "scenarios" / "mesh_arm_description"
VENDOR_URDF = DESCRIPTION / "urdf" / "mesh_arm.urdf"


@pytest.fixture
def vendor_packages(monkeypatch):
    monkeypatch.setenv("DRAKE_OCCL_PACKAGES", f"mesh_arm_description={DESCRIPTION}")


def penetrating_pairs(urdf, package_xml=None, q=None):
    """Link pairs at negative signed distance (Drake's distance query, not the
    penetration query import-robot uses), the URDF welded at its first link."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    add_model_packages(parser.package_map(), [package_xml] if package_xml else [])
    (instance,) = parser.AddModels(str(urdf))
    plant.WeldFrames(plant.world_frame(), plant.get_body(plant.GetBodyIndices(instance)[0])
                     .body_frame())
    plant.Finalize()
    diagram = builder.Build()
    context = plant.GetMyMutableContextFromRoot(diagram.CreateDefaultContext())
    if q is not None:
        plant.SetPositions(context, q)
    query = plant.get_geometry_query_input_port().Eval(context)
    inspector = query.inspector()
    return {tuple(sorted(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name()
                         for g in (p.id_A, p.id_B)))
            for p in query.ComputeSignedDistancePairwiseClosestPoints(0.0) if p.distance < 0}


def test_the_example_arm_becomes_a_package_with_its_filters(tmp_path, vendor_packages, capsys):
    out = tmp_path / "arm_pkg"
    assert main(["import-robot", str(VENDOR_URDF), "--out", str(out), "--name", "my_arm"]) == 0
    captured = capsys.readouterr()
    assert "10 meshes converted" in captured.err and "base_link - link_2" in captured.err
    assert "add_model: {name: my_arm, file: package://my_arm/my_arm.urdf}" in captured.out
    assert "child: my_arm::base_link" in captured.out and "joint_1 [-3.14, 3.14] continuous" \
        in captured.out
    assert (out / "package.xml").is_file() and (out / "my_arm.urdf").is_file()
    assert sorted(p.suffix for p in (out / "meshes").rglob("*.*")) == [".obj"] * 10
    # The base's L-shaped collision mesh: its hull meets the upper arm at zero, as
    # Drake's own distance query confirms on the unfiltered model; the import filters it.
    converted = tmp_path / "unfiltered_pkg"
    import_robot(VENDOR_URDF, converted, "unfiltered", samples=1)
    text = (converted / "unfiltered.urdf").read_text()
    (converted / "unfiltered.urdf").write_text(
        text.split("<drake:collision_filter_group")[0] + "</robot>\n")
    assert ("base_link", "link_2") in penetrating_pairs(converted / "unfiltered.urdf",
                                                        converted / "package.xml")
    assert ("base_link", "link_2") not in penetrating_pairs(out / "my_arm.urdf",
                                                            out / "package.xml")


def test_height_and_reach_follow_the_links(tmp_path, vendor_packages):
    robot = import_robot(VENDOR_URDF, tmp_path / "arm", samples=300)
    # Joint offsets 0.2 + 0.25 + 0.5 + 0.4 and a wrist of 0.08 m.
    assert robot.height == pytest.approx(1.43, abs=1e-6)
    # Laid flat (|joint_2| up to 1.6 rad), the arm from the shoulder is at most
    # 0.5 + 0.4 + 0.08 m plus the wrist's radius; sampled poses come close.
    assert 0.85 < robot.reach <= np.hypot(0.98, 0.045) + 0.01


ALWAYS_URDF = """<?xml version="1.0"?>
<robot name="knot">
  <link name="link_a"><visual><geometry><sphere radius="0.1"/></geometry></visual>
    <collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="link_b"><visual><origin xyz="0.6 0 0"/><geometry><box size="0.1 0.1 0.1"/>
    </geometry></visual><collision><origin xyz="0.6 0 0"/><geometry><box size="0.1 0.1 0.1"/>
    </geometry></collision></link>
  <link name="link_c"><visual><geometry><sphere radius="0.1"/></geometry></visual>
    <collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="link_d"><visual><origin xyz="0 0.6 0"/><geometry><box size="0.1 0.1 0.1"/>
    </geometry></visual><collision><origin xyz="0 0.6 0"/><geometry>
    <box size="0.1 0.1 0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="link_a"/><child link="link_b"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="link_b"/><child link="link_c"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="link_c"/><child link="link_d"/>
    <origin xyz="0 0 0.5"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1"
    velocity="1"/></joint>
</robot>
"""


def test_always_and_srdf_pairs_are_filtered(tmp_path):
    # link_c turns about the axis through link_a's centre: they always overlap.
    (tmp_path / "knot.urdf").write_text(ALWAYS_URDF)
    (tmp_path / "knot.srdf").write_text("""<robot name="knot">
        <disable_collisions link1="link_b" link2="link_d" reason="Never"/></robot>""")
    robot = import_robot(tmp_path / "knot.urdf", tmp_path / "out", srdf=tmp_path / "knot.srdf",
                         samples=200)
    assert ("link_a", "link_c") in robot.matrix.always
    assert robot.matrix.srdf == {("link_b", "link_d")}
    assert robot.matrix.pairs() == [("link_a", "link_c"), ("link_b", "link_d")]
    assert ("link_a", "link_c") in penetrating_pairs(tmp_path / "knot.urdf")
    assert not penetrating_pairs(tmp_path / "out" / "knot.urdf", tmp_path / "out" / "package.xml",
                                 q=[0.5, 1.0, 0.3])
    (tmp_path / "bad.srdf").write_text('<robot><disable_collisions link1="link_a" '
                                       'link2="nowhere"/></robot>')
    with pytest.raises(InputError, match="unknown link 'nowhere'"):
        import_robot(tmp_path / "knot.urdf", tmp_path / "out", srdf=tmp_path / "bad.srdf",
                     samples=1)


def test_max_triangles_decimates_visuals_only_and_gltf_keeps_the_pose(tmp_path, vendor_packages):
    robot = import_robot(VENDOR_URDF, tmp_path / "low", max_triangles=40, mesh_format="gltf",
                         samples=1)
    assert robot.triangles_out < robot.triangles_in
    # The glTF files are written y-up and read back z-up by Drake: same height.
    assert robot.height == pytest.approx(1.43, abs=1e-6)
    assert sorted(p.suffix for p in (tmp_path / "low" / "meshes").rglob("*.*")) == [".gltf"] * 10


def test_invisible_links_and_bad_folders_exit_2(tmp_path, vendor_packages, capsys):
    (tmp_path / "ghost.urdf").write_text("""<?xml version="1.0"?>
        <robot name="ghost"><link name="post">
          <collision><geometry><box size="0.1 0.1 1"/></geometry></collision>
        </link></robot>""")
    assert main(["import-robot", str(tmp_path / "ghost.urdf"), "--out", str(tmp_path / "g")]) == 2
    assert "model 'ghost' body 'post' has collision geometry but nothing the cameras render" in \
        capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    assert main(["import-robot", str(VENDOR_URDF), "--out", str(tmp_path / "full")]) == 2
    assert "holds other files" in capsys.readouterr().err
