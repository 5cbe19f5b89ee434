"""A deployed cell: the cell diagram with mounted cameras wired to an OcclusionDetector.

The cell built here has dynamics switched off (gravity off, nothing actuated), so
a Simulator advancing the diagram keeps every robot where its positions were set;
the simulation of a plan (cell_simulation) drives a kinematic cell instead.
"""

from pydrake.systems.framework import DiagramBuilder

from drake_occl.cell_diagram import build_cell_diagram
from drake_occl.layout import camera_transform
from drake_occl.occlusion_detector import OcclusionDetector
from drake_occl.voxel_grid import VoxelGrid


def add_occlusion_detector(builder, cell, layout):
    """Mounts the layout's cameras in ``cell`` and wires them to a new OcclusionDetector."""
    X_WCs = [camera_transform(c) for c in layout.cameras]
    cell.set_default_camera_poses(X_WCs)
    scenario = cell.scenario
    detector = builder.AddNamedSystem("occlusion_detector", OcclusionDetector(
        VoxelGrid.from_workspace(scenario.workspace), cell.camera_model,
        list(zip(cell.camera_names, X_WCs)), scenario.critical_regions))
    for i, sensor in enumerate(cell.sensors):
        builder.Connect(sensor.depth_image_32F_output_port(), detector.depth_image_input_port(i))
    return detector


def build_deployed_cell(scenario, layout):
    """The built diagram of a cell with the layout's cameras and a detector.

    Returns (cell, detector); the diagram is ``cell.diagram``.
    """
    builder = DiagramBuilder()
    cell = build_cell_diagram(scenario, [c.name for c in layout.cameras], builder)
    cell.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    detector = add_occlusion_detector(builder, cell, layout)
    cell.finish(builder.Build())
    return cell, detector
