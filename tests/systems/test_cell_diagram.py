import numpy as np
import pytest

from drake_occl.config.layout import camera_pose_in_world
from drake_occl.systems.cell_diagram import build_cell_diagram

TOP = 0.6  # the box's top face [m]


@pytest.fixture
def cell(load_cell, box_model):
    box = box_model([0.8, 0.8, 2 * TOP])
    scenario = load_cell(f"""
        directives:
          - add_model: {{name: box, file: {box}}}
          - add_weld: {{parent: world, child: box::base}}
        """)
    return build_cell_diagram(scenario, ["down", "side"])


def test_depth_of_a_box_seen_from_above(cell):
    context = cell.create_context()
    height = 2.5
    cell.set_camera_poses(context, [
        camera_pose_in_world([0, 0, height], 0.0, np.pi / 2),
        camera_pose_in_world([-3, 0, TOP / 2], 0.0, 0.0)])
    depth = cell.render_depth(context, 0)
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    assert depth[240, 320] == pytest.approx(height - TOP, abs=1e-3)
    assert np.isinf(depth[0, 0])  # nothing there: beyond the range
    # The square top's width in pixels follows the focal lengths, which differ
    # (80 x 58 degrees on 640 x 480): w = 2 a f / d.
    fx = 320 / np.tan(np.radians(40))
    fy = 240 / np.tan(np.radians(29))
    assert np.isfinite(depth[240]).sum() == pytest.approx(0.8 * fx / (height - TOP), abs=2)
    assert np.isfinite(depth[:, 320]).sum() == pytest.approx(0.8 * fy / (height - TOP), abs=2)
    side = cell.render_depth(context, 1)
    assert side[240, 320] == pytest.approx(3 - 0.4, abs=1e-3)


def test_moving_a_camera_in_the_context_reuses_the_diagram(cell):
    context = cell.create_context()
    diagram = cell.diagram
    for height in (1.5, 2.0, 3.0):
        cell.set_camera_poses(context, [camera_pose_in_world([0, 0, height], 0.0, np.pi / 2)] * 2)
        assert cell.render_depth(context, 0)[240, 320] == pytest.approx(height - TOP, abs=1e-3)
    assert cell.diagram is diagram
    pooled = cell.pooled_depths(context)
    assert [p.shape for p in pooled] == [(87, 116)] * 2
    assert pooled[0].min() == pytest.approx(3.0 - TOP, abs=1e-3)


def test_cameras_may_take_the_names_of_the_diagrams_systems(load_cell, cell_yaml):
    # Each RgbdSensor is named sensor_name(camera): a camera called
    # "occlusion_detector" was connected to the detector itself.
    from drake_occl.config.layout import CameraPose, Layout
    from drake_occl.systems.station import make_occlusion_cell
    scenario = load_cell(cell_yaml())

    def labels(names):
        layout = Layout([CameraPose(name=n, position=[1.0 + k, 1.0, 2.0], yaw_deg=0,
                                    pitch_deg=80) for k, n in enumerate(names)])
        station = make_occlusion_cell(scenario, layout)
        context = station.CreateDefaultContext()
        station.GetInputPort("positions").FixValue(context, [3.1, 0, 0, 0, 1.57, 0])
        station.ExecuteForcedEvents(context)
        return station.GetOutputPort("labels").Eval(context)
    reserved = labels(["occlusion_detector", "plant", "scene_graph"])
    np.testing.assert_array_equal(reserved, labels(["a", "b", "c"]))
    assert (reserved == 2).any()  # some voxels covered


@pytest.mark.parametrize("distance, seen", [(4.98, True), (5.02, False), (5.2, False)])
def test_the_far_clipping_plane_lies_just_past_the_depth_range(cell, distance, seen):
    """z_far is 5 m: a face 4.98 m away reads its depth, one past the range reads too far
    whether the clipping plane (5.05 m) cuts it or not."""
    context = cell.create_context()
    cell.set_camera_poses(context, [camera_pose_in_world([-distance - 0.4, 0, TOP / 2], 0, 0)] * 2)
    depth = cell.render_depth(context, 0)[240, 320]
    assert depth == pytest.approx(distance, abs=1e-3) if seen else np.isinf(depth)
    sensor = cell.diagram.GetSubsystemByName(cell.sensors[0].get_name())
    assert sensor.default_depth_render_camera().core().clipping().far() == pytest.approx(5.05)
