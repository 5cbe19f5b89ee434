import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_occl.coverage import CoverageCalculator
from drake_occl.deployed_cell import build_deployed_cell
from drake_occl.evaluation import LayoutEvaluator
from drake_occl.layout import CameraPose, Layout, camera_transform
from drake_occl.occlusion_kernel import OUT_OF_SIGHT

CELL = """
directives:
  - add_model: {name: arm, file: package://drake_occl_models/industrial_arm.sdf}
  - add_weld: {parent: world, child: arm::base, X_PC: {translation: [1.0, 1.0, 0]}}
workspace: {min: [0, 0, 0], max: [2.0, 2.0, 1.6], voxel_size: 0.05}
critical_regions: [{name: front, min: [1.2, 0.8, 0], max: [1.8, 1.2, 0.5]}]
named_poses:
  reach: {arm: [0.4, 0.6, 0.2, 0, 0.5, 0]}
scenarios: [{name: s, poses: [reach]}]
"""

LAYOUT = Layout([
    CameraPose("north", [1.0, 2.3, 2.0], -90, 40, 0),
    CameraPose("west", [-0.3, 0.5, 2.0], 20, 35, 0),
])


@pytest.fixture
def scenario(load_cell):
    return load_cell(CELL)


def test_detector_in_a_simulated_cell_matches_the_kernel(scenario):
    cell, detector = build_deployed_cell(scenario, LAYOUT)
    simulator = Simulator(cell.diagram)
    context = simulator.get_mutable_context()
    evaluator = LayoutEvaluator(scenario, len(LAYOUT.cameras))
    q = evaluator.poses["s"][0].q
    cell.set_positions(context, q)
    simulator.AdvanceTo(0.2)
    detector_context = detector.GetMyContextFromRoot(context)
    labels = detector.labels_output_port().Eval(detector_context)

    X_WCs = [camera_transform(c) for c in LAYOUT.cameras]
    expected = evaluator.labels(evaluator.classifier(X_WCs), q)
    np.testing.assert_array_equal(labels, expected)
    assert np.all(labels[detector.out_of_sight] == OUT_OF_SIGHT)

    stats = CoverageCalculator(evaluator.grid, scenario.critical_regions).stats(expected)
    np.testing.assert_allclose(
        detector.statistics_output_port().Eval(detector_context), stats.as_vector())
    assert detector.region_names == ["front"]


def test_labels_are_cached_until_a_depth_image_changes(scenario):
    cell, detector = build_deployed_cell(scenario, LAYOUT)
    context = cell.create_context()
    detector_context = detector.GetMyContextFromRoot(context)
    first = detector.labels_output_port().Eval(detector_context).copy()
    detector.statistics_output_port().Eval(detector_context)
    detector.labels_output_port().Eval(detector_context)
    assert detector.classify_count == 1
    context.SetTime(1.0)  # time alone changes no image
    detector.labels_output_port().Eval(detector_context)
    assert detector.classify_count == 1
    evaluator_q = LayoutEvaluator(scenario, 2).poses["s"][0].q
    cell.set_positions(context, evaluator_q)  # the arm moves: images change
    moved = detector.labels_output_port().Eval(detector_context)
    assert detector.classify_count == 2
    assert not np.array_equal(first, moved)
