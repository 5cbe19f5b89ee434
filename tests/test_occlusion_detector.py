import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_occl.coverage import CoverageCalculator
from drake_occl.deployed_cell import build_deployed_cell
from drake_occl.evaluation import LayoutEvaluator
from drake_occl.layout import CameraPose, Layout, camera_transform
from drake_occl.occlusion_kernel import OUT_OF_SIGHT

LAYOUT = Layout([
    CameraPose("north", [1.0, 2.3, 2.0], -90, 40, 0),
    CameraPose("west", [-0.3, 0.5, 2.0], 20, 35, 0),
])


@pytest.fixture
def scenario(load_cell, cell_yaml):
    return load_cell(cell_yaml(scenarios="[{name: s, poses: [reach]}]"))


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
    assert detector.region_names == ["east"]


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
