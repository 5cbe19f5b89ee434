"""Writes the example vendor-style robot description: a 4-axis arm of STL, COLLADA and
PLY meshes, the way robot vendors ship them (scenarios/mesh_arm_description/), and the
example cell's CAD fixture (scenarios/mesh_cell/crate.stl).

Made for this project, not downloaded. The COLLADA visuals use three different
``<unit>`` and ``<up_axis>`` settings (millimetres z-up, metres y-up, centimetres
x-up) so that a converter that ignores them draws the arm wrong; the STL
collision meshes are in metres, z-up, as URDF expects. The base's collision mesh
is an L (pedestal and cable tower): Drake collides its convex hull, which meets
the upper arm at the zero configuration, as real vendor meshes do.

    python tools/make_mesh_arm.py [--out DIR] [--sections N]

The imported package of the example cell (scenarios/mesh_cell/mesh_arm/) is then
made by ``drake-occl import-robot`` (see scenarios/mesh_cell/cell.yaml).

``--sections`` sets the facets of each round part (24 for the committed files; a
few thousand give the ~50k-triangle arm of tools/bench_mesh_cell.py).
"""

import argparse
import datetime
import io
import re
from pathlib import Path

import collada
import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]
FILE_DATE = datetime.datetime(2026, 1, 1)  # in every COLLADA <asset>, for stable files
PACKAGE = "mesh_arm_description"

# File units and axes of each COLLADA visual: (metres per unit, up axis).
COLLADA_FRAMES = {"base": (0.001, "Z_UP"), "link_1": (1.0, "Y_UP"), "link_2": (0.01, "X_UP")}
# From z-up metres to each up axis (the inverse of what a reader applies).
_FROM_Z_UP = {"Z_UP": np.eye(3),
              "Y_UP": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
              "X_UP": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])}

URDF = """\
<?xml version="1.0"?>
<robot name="mesh_arm">
  <material name="orange"><color rgba="0.95 0.45 0.1 1"/></material>
  <material name="grey"><color rgba="0.35 0.35 0.38 1"/></material>
{links}
  <link name="tool0"/>
  <joint name="joint_1" type="continuous">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.25"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="100" velocity="2"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2.4" upper="2.4" effort="100" velocity="2"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="20" velocity="3"/>
  </joint>
  <joint name="joint_tool0" type="fixed">
    <parent link="link_4"/><child link="tool0"/>
    <origin xyz="0 0 0.08"/>
  </joint>
</robot>
"""

LINK = """\
  <link name="{name}">
    <inertial>
      <mass value="{mass}"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://{package}/meshes/visual/{visual}"/></geometry>
      <material name="{material}"/>
    </visual>
    <collision>
      <geometry><mesh filename="package://{package}/meshes/collision/{name}.stl"/></geometry>
    </collision>
  </link>"""

PACKAGE_XML = f"""\
<?xml version="1.0"?>
<package format="2">
  <name>{PACKAGE}</name>
  <version>0.1.0</version>
  <description>A 4-axis example arm with STL, COLLADA and PLY meshes (drake-occl).</description>
  <maintainer email="drake-occl@example.com">drake-occl</maintainer>
  <license>BSD-3-Clause</license>
</package>
"""


def arm_meshes(sections):
    """Per link: the z-up, metre mesh of its visual and of its collision (trimesh)."""
    def cylinder(radius, z0, z1):
        mesh = trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=sections)
        mesh.apply_translation([0, 0, (z0 + z1) / 2])
        return mesh

    def box(size, centre):
        mesh = trimesh.creation.box(size)
        mesh.apply_translation(centre)
        return mesh

    base = trimesh.util.concatenate([cylinder(0.12, 0.0, 0.2),
                                     box([0.08, 0.12, 0.5], [-0.16, 0.0, 0.25])])
    link_1 = cylinder(0.1, 0.0, 0.25)
    link_2 = trimesh.util.concatenate([box([0.09, 0.08, 0.58], [0, 0, 0.25]),
                                       cylinder(0.05, -0.05, 0.05)])
    link_3 = box([0.07, 0.07, 0.44], [0, 0, 0.2])
    link_4 = cylinder(0.045, 0.0, 0.08)
    return {"base_link": base, "link_1": link_1, "link_2": link_2, "link_3": link_3,
            "link_4": link_4}


def write_collada(mesh, path, unit, up_axis):
    """Writes a z-up metre mesh as COLLADA in ``unit`` metres per file unit, ``up_axis``."""
    local = mesh.copy()
    local.apply_scale(1.0 / unit)
    transform = np.eye(4)
    transform[:3, :3] = _FROM_Z_UP[up_axis]
    local.apply_transform(transform)
    document = collada.Collada(io.BytesIO(trimesh.exchange.dae.export_collada(local)))
    document.assetInfo.unitmeter = unit
    document.assetInfo.unitname = {0.001: "millimeter", 0.01: "centimeter"}.get(unit, "meter")
    document.assetInfo.upaxis = up_axis
    document.assetInfo.created = document.assetInfo.modified = FILE_DATE
    document.assetInfo.save()
    document.write(str(path))
    # trimesh names COLLADA elements by random UUIDs: stable names keep the files stable.
    text = Path(path).read_text()
    for k, uid in enumerate(dict.fromkeys(re.findall(r"[0-9a-f]{32}", text))):
        text = text.replace(uid, f"part_{k}")
    Path(path).write_text(text)


def write_description(out, sections=24):
    """Writes ``out``/package.xml, urdf/mesh_arm.urdf and meshes/{visual,collision}."""
    out = Path(out)
    (out / "urdf").mkdir(parents=True, exist_ok=True)
    (out / "meshes" / "visual").mkdir(parents=True, exist_ok=True)
    (out / "meshes" / "collision").mkdir(parents=True, exist_ok=True)
    links = []
    for name, mesh in arm_meshes(sections).items():
        mesh.export(str(out / "meshes" / "collision" / f"{name}.stl"))
        key = name.replace("_link", "")
        if key in COLLADA_FRAMES:
            visual = f"{name}.dae"
            write_collada(mesh, out / "meshes" / "visual" / visual, *COLLADA_FRAMES[key])
        elif name == "link_3":
            visual = f"{name}.ply"
            mesh.export(str(out / "meshes" / "visual" / visual))
        else:
            visual = f"{name}.stl"
            mesh.export(str(out / "meshes" / "visual" / visual))
        links.append(LINK.format(name=name, package=PACKAGE, visual=visual, mass=5.0,
                                 material="grey" if name == "base_link" else "orange"))
    (out / "urdf" / "mesh_arm.urdf").write_text(URDF.format(links="\n".join(links)))
    (out / "package.xml").write_text(PACKAGE_XML)


def write_crate(path):
    """A closed 0.6 x 0.4 x 0.4 m crate, origin at its centre, as CAD exports it: STL."""
    trimesh.creation.box([0.6, 0.4, 0.4]).export(str(path))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "scenarios" / PACKAGE))
    parser.add_argument("--sections", type=int, default=24)
    args = parser.parse_args()
    write_description(args.out, args.sections)
    print(f"wrote {args.out}")
    if args.out == parser.get_default("out"):
        write_crate(ROOT / "scenarios" / "mesh_cell" / "crate.stl")


if __name__ == "__main__":
    main()
