"""``drake-occl import-robot``: a vendor's URDF (or MJCF) into a Drake-ready package.

The package folder gets ``package.xml``, ``NAME.urdf`` and ``meshes/``: every
mesh converted to OBJ (or glTF) with COLLADA units and axes applied
(drake_occl.mesh_conversion), visuals optionally decimated to a triangle
budget, and self-collision filters (drake_occl.self_collision) written as
Drake collision filter groups. :func:`import_robot` returns what it did and the
scenario lines to paste.
"""

import dataclasses
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
from pydrake.geometry import Convex, Mesh, Role
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_occl.atomic_files import write_atomic
from drake_occl.cell_diagram import check_visible_geometry
from drake_occl.errors import InputError
from drake_occl.mesh_conversion import convert_mesh, load_mesh
from drake_occl.mjcf_models import import_mjcf, is_mjcf
from drake_occl.model_meshes import DRAKE_NAMESPACE, mesh_references, parse_model, write_model
from drake_occl.model_packages import (
    add_model_packages,
    enclosing_package_xmls,
    make_package_map,
)
from drake_occl.poses import joint_positions, sampling_limits
from drake_occl.self_collision import (
    SAMPLES,
    CollisionMatrix,
    collision_matrix,
    srdf_disabled_pairs,
)
from drake_occl.voxel_occupancy import primitive_extent
from drake_occl.yaml_files import first_line

PACKAGE_XML = """\
<?xml version="1.0"?>
<package format="2">
  <name>{name}</name>
  <version>0.0.0</version>
  <description>{robot} for Drake, imported by drake-occl import-robot from {source}</description>
  <maintainer email="nobody@example.com">drake-occl import-robot</maintainer>
  <license>see {source}</license>
</package>
"""


@dataclasses.dataclass
class ImportedRobot:
    """What an import did: files, meshes, triangles, filtered pairs and dimensions."""

    name: str
    urdf: Path
    package_xml: Path
    root_link: str
    meshes: int
    triangles_in: int
    triangles_out: int
    matrix: CollisionMatrix
    height: float  # top of the geometry at the zero configuration [m]
    reach: float  # largest horizontal distance of the geometry from the base axis [m]
    joints: list  # (name, lower, upper, continuous): limits [rad or m], [-pi, pi] if continuous
    notes: list = dataclasses.field(default_factory=list)  # one line per change to the model


def import_robot(urdf, out, name=None, max_triangles=None, srdf=None, mesh_format="obj",
                 samples=SAMPLES) -> ImportedRobot:
    """Writes the package ``out`` for the URDF ``urdf``; see the module docstring.

    ``samples``: the configurations sampled for the self-collision filters.
    """
    urdf, out = Path(urdf), Path(out)
    if is_mjcf(urdf):  # MuJoCo XML
        return import_mjcf(urdf, out, name, max_triangles, srdf, mesh_format, samples)
    tree = parse_model(urdf)
    root = tree.getroot()
    if root.tag != "robot":
        raise InputError(urdf, None, f"expected a URDF <robot>, got <{root.tag}>")
    name = check_package_name(name or root.get("name") or urdf.stem)
    _check_out_folder(out, name)
    converted, triangles_in, triangles_out = {}, 0, 0
    package_map = make_package_map(enclosing_package_xmls(urdf))
    for reference in mesh_references(root, urdf, package_map):
        key = (reference.path, reference.role)
        if key not in converted:
            target = _mesh_target(reference, mesh_format, set(converted.values()))
            result = convert_mesh(reference.path, out / target,
                                  max_triangles if reference.role == "visual" else None,
                                  colors=reference.keeps_mesh_colors)
            triangles_in += result.triangles_in
            triangles_out += result.triangles_out
            converted[key] = target
        reference.set_uri(f"package://{name}/{converted[key]}")
    package_xml = out / "package.xml"
    write_atomic(package_xml, PACKAGE_XML.format(name=name, robot=root.get("name", name),
                                                 source=urdf.name))
    urdf_out = out / f"{name}.urdf"
    write_model(tree, urdf_out)

    root_link = _root_link(root)
    plant, context, instance, _owners = _load(urdf_out, package_xml, root_link)
    links = {plant.get_body(b).name() for b in plant.GetBodyIndices(instance)}
    srdf_pairs = srdf_disabled_pairs(srdf, links) if srdf is not None else []
    matrix, positions = collision_matrix(plant, context, instance, srdf_pairs, samples,
                                         source=str(urdf))
    _add_filter_groups(root, matrix.pairs())
    ElementTree.indent(tree, space="  ")
    write_model(tree, urdf_out)
    height, reach = _height_and_reach(plant, context, plant.GetBodyByName(root_link, instance),
                                      positions)
    return ImportedRobot(
        name=name, urdf=urdf_out, package_xml=package_xml, root_link=root_link,
        meshes=len(converted), triangles_in=triangles_in, triangles_out=triangles_out,
        matrix=matrix, height=height, reach=reach, joints=_joint_table(plant, instance, urdf))


def import_summary(robot) -> str:
    """What an import did, in a few lines."""
    matrix = robot.matrix
    always = matrix.always - matrix.default
    srdf = matrix.srdf - matrix.default - matrix.always
    pairs = "".join(f"\n  {a} - {b}" for a, b in matrix.pairs())
    notes = "".join(f"{note}\n" for note in robot.notes)
    return (notes + f"imported '{robot.name}' into {robot.urdf.parent}: {robot.meshes} meshes "
            "converted "
            f"({robot.triangles_in:,} triangles in, {robot.triangles_out:,} out)\n"
            f"{len(matrix.pairs())} link pairs filtered ({len(matrix.default)} in contact at "
            f"the zero configuration, {len(always)} more in nearly every sampled pose, "
            f"{len(srdf)} more from the SRDF; Drake filters each joint's parent and child "
            f"itself){pairs}\n"
            f"height {robot.height:.3f} m above the base at the zero configuration, reach "
            f"{robot.reach:.3f} m from the base axis\n"
            "scenario lines to paste (make package_xmls relative to your scenario file):")


def scenario_lines(robot, package_xml_path) -> str:
    """The YAML to paste into a scenario file for an imported robot."""
    joints = ", ".join(f"{n} [{lo:.3g}, {hi:.3g}]" + (" continuous" if free else "")
                       for n, lo, hi, free in robot.joints)
    ready = ", ".join(f"{n}: 0.0" for n, *_ in robot.joints)
    return (f"package_xmls: [{package_xml_path}]\n"
            "directives:\n"
            f"  - add_model: {{name: {robot.name}, file: package://{robot.name}/"
            f"{robot.urdf.name}}}\n"
            f"  - add_weld: {{parent: world, child: {robot.name}::{robot.root_link}, "
            "X_PC: {translation: [0, 0, 0]}}\n"
            f"# joints and limits [rad or m]: {joints}\n"
            "named_poses:\n"
            f"  ready: {{{robot.name}: {{{ready}}}}}\n")


def check_package_name(name) -> str:
    """``name`` when it can name a package (letters, digits and '_')."""
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise InputError("--name", None, f"a package name is letters, digits and '_', got "
                         f"'{name}'")
    return name


def _check_out_folder(out, name):
    """Refuses a folder that holds anything but an earlier import of the same name."""
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError("--out", None, f"'{out}' is not a folder")
    earlier = out / "package.xml"
    if any(out.iterdir()) and not (earlier.is_file() and f"<name>{name}</name>"
                                   in earlier.read_text()):
        raise InputError("--out", None, f"'{out}' holds other files: give an empty or new "
                         "folder (or that of an earlier import of the same robot)")


def _mesh_target(reference, mesh_format, taken):
    """A free relative path meshes/<role>/<stem>.<format> for a converted mesh."""
    stem, k = reference.path.stem, 1
    while True:
        target = f"meshes/{reference.role}/{stem}{'' if k == 1 else f'_{k}'}.{mesh_format}"
        if target not in taken:
            return target
        k += 1


def _load(urdf, package_xml, root_link):
    """(plant, plant context, instance, owners) of a URDF welded at its root link in
    a plant with a SceneGraph; keep ``owners`` (the diagram and its root context)
    while using the plant context."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    add_model_packages(parser.package_map(), [package_xml])
    try:
        (instance,) = parser.AddModels(str(urdf))
    except Exception as error:  # Drake's parse errors
        raise InputError(urdf, None, first_line(error)) from None
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root_link, instance))
    plant.Finalize()
    check_visible_geometry(plant, scene_graph.model_inspector(), urdf)
    diagram = builder.Build()
    root_context = diagram.CreateDefaultContext()
    return plant, plant.GetMyMutableContextFromRoot(root_context), instance, (diagram,
                                                                               root_context)


def _add_filter_groups(root, pairs):
    """Adds one Drake collision filter group per link pair, ignoring itself."""
    tag = f"{{{DRAKE_NAMESPACE}}}collision_filter_group"
    for old in root.findall(tag):
        if old.get("name", "").startswith("drake_occl_filter_"):
            root.remove(old)
    for a, b in pairs:
        group = ElementTree.SubElement(root, tag, name=f"drake_occl_filter_{a}__{b}")
        for link in (a, b):
            ElementTree.SubElement(group, f"{{{DRAKE_NAMESPACE}}}member", link=link)
        ElementTree.SubElement(group, f"{{{DRAKE_NAMESPACE}}}ignored_collision_filter_group",
                               name=group.get("name"))


def _root_link(root):
    children = {joint.find("child").get("link") for joint in root.iter("joint")
                if joint.find("child") is not None}
    roots = [link.get("name") for link in root.iter("link") if link.get("name") not in children]
    return roots[0] if roots else root.find("link").get("name")


def _joint_table(plant, instance, source):
    lo, hi = sampling_limits(plant, instance, source, "joints")
    true_lo = plant.GetPositionsFromArray(instance, plant.GetPositionLowerLimits())
    return [(joint.name(), float(lo[k]), float(hi[k]), not np.isfinite(true_lo[k]))
            for joint, k in joint_positions(plant, instance) if joint.num_positions() == 1]


def _height_and_reach(plant, context, root, positions):
    """(top of the geometry above the root link's frame at the default configuration,
    largest distance of the geometry from the root's z axis over ``positions``) [m]."""
    instance = root.model_instance()
    inspector = plant.get_geometry_query_input_port().Eval(context).inspector()
    points = []  # (body, (k, 3) points in the body frame)
    for body_index in plant.GetBodyIndices(instance):
        frame_id = plant.GetBodyFrameIdIfExists(body_index)
        if frame_id is None:
            continue
        for geometry_id in inspector.GetGeometries(frame_id, Role.kPerception):
            local = _shape_points(inspector.GetShape(geometry_id))
            X_BG = inspector.GetPoseInFrame(geometry_id)
            points.append((plant.get_body(body_index), (X_BG @ local.T).T))

    def world_points():
        X_WR_inv = plant.EvalBodyPoseInWorld(context, root).inverse()
        return np.vstack([(X_WR_inv @ plant.EvalBodyPoseInWorld(context, body) @ p.T).T
                          for body, p in points])

    plant.SetPositions(context, instance, plant.GetDefaultPositions(instance))
    height = float(world_points()[:, 2].max())
    reach = 0.0
    for q in positions:
        plant.SetPositions(context, instance, q)
        reach = max(reach, float(np.linalg.norm(world_points()[:, :2], axis=1).max()))
    return height, reach


def _shape_points(shape):
    """(k, 3) points in a shape's frame whose hull holds it (a mesh's vertices, a
    primitive's bounding box corners). Mesh vertices come from the file: Drake's
    own convex hull takes seconds on a mesh of many thousand triangles."""
    if isinstance(shape, Mesh | Convex):
        return load_mesh(shape.source().path()).vertices * np.asarray(shape.scale3())
    try:
        _, half = primitive_extent(shape)
    except TypeError:  # a half space or another unbounded shape
        return np.zeros((1, 3))
    return half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
