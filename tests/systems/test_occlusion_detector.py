"""The OcclusionDetector inside the station: its ports, its state in the Context,
and recorded images against rendered ones."""

import numpy as np
import pytest

from drake_occl.assets.poses import scenario_poses
from drake_occl.common.errors import InputError
from drake_occl.config.layout import CameraPose, Layout, camera_transform
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.perception.coverage import CoverageCalculator
from drake_occl.perception.occlusion_kernel import OUT_OF_SIGHT
from drake_occl.systems.cell_diagram import build_cell_diagram
from drake_occl.systems.station import make_occlusion_cell

LAYOUT = Layout([
    CameraPose("north", [1.0, 2.3, 2.0], -90, 40, 0),
    CameraPose("west", [-0.3, 0.5, 2.0], 20, 35, 0),
])


@pytest.fixture
def scenario(load_cell, cell_yaml):
    return load_cell(cell_yaml(scenarios="[{name: s, poses: [ready, reach]}]"))


@pytest.fixture
def poses(scenario):
    """Plant positions of the ready and the reach pose."""
    return [p.q for p in scenario_poses(build_cell_diagram(scenario, []), scenario)["s"]]


def frame(station, context, q):
    """Poses the cell and makes the detector take a frame; returns the labels."""
    station.GetInputPort("positions").FixValue(context, q)
    station.ExecuteForcedEvents(context)
    return station.GetOutputPort("labels").Eval(context)


def test_ports_of_the_station(scenario):
    rendered = make_occlusion_cell(scenario, LAYOUT)
    recorded = make_occlusion_cell(scenario, LAYOUT, depth_source="recorded")

    def names(station, kind):
        ports = (station.get_input_port(i) if kind == "in" else station.get_output_port(i)
                 for i in range(getattr(station, f"num_{kind}put_ports")()))
        return {port.get_name() for port in ports}
    assert rendered.get_name() == recorded.get_name() == "occlusion_cell"
    assert names(rendered, "in") == {"positions"}
    assert names(rendered, "out") == {"north.depth_image", "west.depth_image", "labels",
                                      "coverage", "statistics", "query_object"}
    assert names(recorded, "in") == {"positions", "north.depth_image", "west.depth_image"}
    assert names(recorded, "out") == {"labels", "coverage", "statistics", "query_object"}


def test_the_query_object_poses_the_geometry_where_the_positions_put_the_plant(scenario,
                                                                              poses):
    station = make_occlusion_cell(scenario, LAYOUT, depth_source="recorded")
    plant = station.plant()
    context = station.CreateDefaultContext()
    station.GetInputPort("positions").FixValue(context, poses[1])
    query = station.GetOutputPort("query_object").Eval(context)
    # Forward kinematics in a context of the plant's own, against the scene graph's pose.
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, poses[1])
    moved = 0
    for index in plant.GetBodyIndices(plant.GetModelInstanceByName("arm")):
        body = plant.get_body(index)
        frame_id = plant.GetBodyFrameIdIfExists(index)
        if frame_id is None:
            continue
        X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
        assert query.GetPoseInWorld(frame_id).IsNearlyEqualTo(X_WB, 1e-12)
        moved += not X_WB.IsNearlyEqualTo(
            plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), body), 1e-6)
    assert moved > 0  # the pose moved some link away from its default


def test_labels_and_statistics_match_a_plain_render(scenario, poses, plain_labels):
    station = make_occlusion_cell(scenario, LAYOUT)
    context = station.CreateDefaultContext()
    detector = station.GetSubsystemByName("occlusion_detector")
    # Before any frame nothing is measured: no voxel is covered.
    before = station.GetOutputPort("labels").Eval(context)
    assert not np.any(before == 2) and np.all(before[detector.out_of_sight] == OUT_OF_SIGHT)
    labels = frame(station, context, poses[1])
    expected = plain_labels(scenario, LAYOUT, poses[1])
    np.testing.assert_array_equal(labels, expected)
    stats = CoverageCalculator(detector.grid, scenario.critical_regions).stats(expected)
    np.testing.assert_allclose(station.GetOutputPort("statistics").Eval(context),
                               stats.as_vector())
    assert station.GetOutputPort("coverage").Eval(context).as_dict() == stats.as_dict()
    assert detector.region_names == ["east"]


def test_two_contexts_never_see_each_others_labels(scenario, poses, plain_labels):
    station = make_occlusion_cell(scenario, LAYOUT)
    detector = station.GetSubsystemByName("occlusion_detector")
    ready, reach = (station.CreateDefaultContext() for _ in range(2))
    ready_labels = frame(station, ready, poses[0]).copy()
    reach_labels = frame(station, reach, poses[1])
    assert not np.array_equal(ready_labels, reach_labels)
    np.testing.assert_array_equal(station.GetOutputPort("labels").Eval(ready), ready_labels)
    np.testing.assert_array_equal(ready_labels, plain_labels(scenario, LAYOUT, poses[0]))
    # A frame in one context changes nothing in the other.
    frame(station, ready, poses[0])
    np.testing.assert_array_equal(station.GetOutputPort("labels").Eval(reach), reach_labels)
    states = [detector.state(detector.GetMyContextFromRoot(c)) for c in (ready, reach)]
    assert [s.frames_classified for s in states] == [1, 1]  # the repeated frame changed nothing
    # A copy of a context carries its labels on its own. It shares the stream of
    # frames until one of them takes a frame; the one left behind starts its own.
    copy = reach.Clone()
    copied = detector.state(detector.GetMyContextFromRoot(copy))
    assert copied.frame is states[1].frame
    frame(station, copy, poses[0])
    np.testing.assert_array_equal(station.GetOutputPort("labels").Eval(copy), ready_labels)
    np.testing.assert_array_equal(station.GetOutputPort("labels").Eval(reach), reach_labels)
    np.testing.assert_array_equal(frame(station, reach, poses[0]), ready_labels)
    left_behind = detector.state(detector.GetMyContextFromRoot(reach)).frame
    assert left_behind is not copied.frame and left_behind.changed_pixels is None  # in full
    np.testing.assert_array_equal(frame(station, copy, poses[1]), reach_labels)
    went_on = detector.state(detector.GetMyContextFromRoot(copy)).frame
    assert went_on is copied.frame and went_on.changed_pixels  # event-driven, on its stream
    np.testing.assert_array_equal(frame(station, reach, poses[1]), reach_labels)


def test_recorded_images_give_the_labels_of_rendered_ones(scenario, poses, plain_labels):
    rendered = make_occlusion_cell(scenario, LAYOUT)
    recorded = make_occlusion_cell(scenario, LAYOUT, depth_source="recorded")
    source, sink = rendered.CreateDefaultContext(), recorded.CreateDefaultContext()
    rendered.GetInputPort("positions").FixValue(source, poses[1])
    recorded.GetInputPort("positions").FixValue(sink, poses[1])
    for camera in LAYOUT.cameras:
        image = rendered.GetOutputPort(f"{camera.name}.depth_image").Eval(source)
        recorded.GetInputPort(f"{camera.name}.depth_image").FixValue(sink, image)
    recorded.ExecuteForcedEvents(sink)
    np.testing.assert_array_equal(recorded.GetOutputPort("labels").Eval(sink),
                                  plain_labels(scenario, LAYOUT, poses[1]))


def test_cameras_of_different_sensors_give_the_evaluators_labels(load_cell, cell_yaml,
                                                                plain_labels):
    """A D435, a Femto Bolt and the scenario's camera in one station: each rendered
    and pooled at its own size, classified with its range and margin; the event-driven
    detector equals the evaluator's per-camera library and its all-at-once reference."""
    scenario = load_cell(cell_yaml(scenarios="[{name: s, poses: [ready, reach]}]")
                         + "sensors: [d435, femto_bolt]\n")
    layout = Layout([
        CameraPose("north", [1.0, 2.3, 2.0], -90, 40, 0, sensor="d435"),
        CameraPose("west", [-0.3, 0.5, 2.0], 20, 35, 0, sensor="femto_bolt"),
        CameraPose("east", [2.6, 1.0, 2.2], 180, 45, 0),
    ])
    station = make_occlusion_cell(scenario, layout)
    detector = station.GetSubsystemByName("occlusion_detector")
    assert [(m.width, m.height) for m in detector.camera_models] == [(232, 130), (116, 104),
                                                                    (116, 87)]
    evaluator = LayoutEvaluator(scenario)
    results = evaluator.evaluate_layout(layout, keep_labels=True)[0]
    context = station.CreateDefaultContext()
    X_WCs = [camera_transform(c) for c in layout.cameras]
    for pose, result in zip(evaluator.poses["s"], results.poses):
        labels = frame(station, context, pose.q)
        np.testing.assert_array_equal(labels, result.labels)
        np.testing.assert_array_equal(labels, plain_labels(scenario, layout, pose.q))
        np.testing.assert_array_equal(
            labels, evaluator.reference_labels(X_WCs, pose.q, [c.sensor for c in layout.cameras]))


def test_a_layout_camera_of_a_sensor_the_scenario_does_not_allow_is_refused(scenario):
    layout = Layout([CameraPose("c", [1.0, 2.3, 2.0], -90, 40, 0, sensor="d455")])
    with pytest.raises(InputError, match=r"cameras\[0\].sensor: sensor 'd455' is not allowed"):
        make_occlusion_cell(scenario, layout)
