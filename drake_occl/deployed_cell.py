"""A deployed cell: the cell diagram with mounted cameras wired to an OcclusionDetector.

The cell is kinematic: gravity is off and nothing is actuated, so a Simulator
advancing the diagram keeps every robot where its positions were set.
"""

from pydrake.systems.framework import DiagramBuilder

from drake_occl.cell_diagram import build_cell_diagram
from drake_occl.layout import camera_transform
from drake_occl.occlusion_detector import OcclusionDetector
from drake_occl.voxel_grid import VoxelGrid


def build_deployed_cell(scenario, layout, builder=None):
    """Adds the cell, its layout's cameras and an OcclusionDetector to ``builder``.

    Returns (cell, detector). Without a ``builder`` the diagram is built and
    recorded on ``cell.diagram``; with one, the caller adds more and calls
    ``cell.finish(builder.Build())``.
    """
    owns_builder = builder is None
    builder = builder or DiagramBuilder()
    cell = build_cell_diagram(scenario, [c.name for c in layout.cameras], builder)
    cell.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    X_WCs = [camera_transform(c) for c in layout.cameras]
    cell.set_default_camera_poses(X_WCs)
    detector = builder.AddNamedSystem("occlusion_detector", OcclusionDetector(
        VoxelGrid.from_workspace(scenario.workspace), cell.camera_model,
        list(zip(cell.camera_names, X_WCs)), scenario.critical_regions))
    for i, sensor in enumerate(cell.sensors):
        builder.Connect(sensor.depth_image_32F_output_port(), detector.depth_image_input_port(i))
    if owns_builder:
        cell.finish(builder.Build())
    return cell, detector
