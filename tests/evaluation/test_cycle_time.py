"""Cycle time with hidden space: a hand-computed slider, the schedule, the penalty and
the property that a camera less never makes a motion faster."""

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from drake_occl.assets.model_resolution import load_scenario
from drake_occl.common.errors import InputError
from drake_occl.config.layout import Layout, load_layout, mountable_camera
from drake_occl.config.plan import Motion, Plan, RobotPlan
from drake_occl.config.separation import RobotSeparation, Separation
from drake_occl.evaluation.cycle_time import (
    CycleTimeEvaluator,
    MotionTime,
    PlanSamples,
    _schedule,
    cycle_time,
    penalized,
)
from drake_occl.evaluation.layout_evaluator import LayoutEvaluator
from drake_occl.evaluation.layout_queries import layout_labels
from drake_occl.perception.occlusion_kernel import COVERED
from drake_occl.perception.separation_distance import (
    SeparationLimits,
    nearest_hidden,
    possible_person,
)
from drake_occl.perception.voxel_occupancy import VoxelOccupancy
from tests.cells import BOX_SDF, D435, DOWNSAMPLE, slider_sdf

ROOT = Path(__file__).parents[2]

# A 0.2 x 0.2 x 0.1 m box on the floor, on a prismatic joint along x.
SLIDER_SDF = slider_sdf("0.2 0.2 0.1", "slide", -5, 5)
# The slider's cell: a wall at x 2.0 .. 2.1, as tall as the camera is high, hides
# everything behind it (x > 2.1) from a camera above the slider's path.
SLIDER = """\
  - add_model: {name: slider, file: slider.sdf}
  - add_weld: {parent: world, child: slider::base, X_PC: {translation: [0, 0, 0.05]}}
"""
WALL = """\
  - add_model: {name: wall, file: wall.sdf}
  - add_weld: {parent: world, child: wall::base, X_PC: {translation: [2.05, 0, 1.45]}}
"""
SLIDER_CELL = """\
directives:
{models}workspace: {{min: [0, -0.5, 0], max: [3.0, 0.5, 0.5], voxel_size: 0.05}}
named_poses: {{start: {{slider: [0.3]}}}}
scenarios: [{{name: start, poses: [start]}}]
"""
SLIDER_CAMERA = "\n" + D435 + DOWNSAMPLE
# The box's centre goes from x 0.3 to 0.9 in a second: 0.6 m/s, its front face from
# 0.4 to 1.0 m, 1.7 to 1.1 m before the hidden space.
PUSH = Plan(robots={"slider": RobotPlan(start=[0.3], motions=[
    Motion(name="push", start=0.0, duration=1.0, to=[0.9])])})
ABOVE_PATH = mountable_camera("above_path", [1.5, 0.0, 3.0], 90, 90)
BEHIND_WALL = mountable_camera("behind_wall", [2.6, 0.0, 3.0], 90, 90)
HIDDEN_FROM_X = 2.1  # where the hidden space begins [m]
SIZE = 0.05


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    """The slider's CycleTimeEvaluator on PUSH."""
    folder = tmp_path_factory.mktemp("slider")
    (folder / "slider.sdf").write_text(SLIDER_SDF)
    (folder / "wall.sdf").write_text(BOX_SDF.format(sx=0.1, sy=4.0, sz=2.9))
    (folder / "cell.yaml").write_text(SLIDER_CELL.format(models=SLIDER + WALL))
    scenario = load_scenario(filename=folder / "cell.yaml", data=SLIDER_CAMERA)
    return CycleTimeEvaluator(scenario, PUSH)


@pytest.fixture(scope="module")
def bare_slider(tmp_path_factory):
    """The slider alone (no wall), D455s allowed, its CycleTimeEvaluator on PUSH."""
    folder = tmp_path_factory.mktemp("bare_slider")
    (folder / "slider.sdf").write_text(SLIDER_SDF)
    (folder / "cell.yaml").write_text(SLIDER_CELL.format(models=SLIDER) + "sensors: [d455]\n")
    return CycleTimeEvaluator(load_scenario(filename=folder / "cell.yaml", data=SLIDER_CAMERA),
                              PUSH)


def hand_distances(front_faces):
    """d at each front face position x [m], by hand: the shell's voxel centres lie
    within a voxel of the box, so the farthest is the last centre 0.025 + 0.05 i at
    most a voxel past the face; the nearest hidden centre is 2.125 (the first voxel
    behind the wall); d is their distance less a voxel."""
    last = np.floor((front_faces + SIZE - SIZE / 2) / SIZE) * SIZE + SIZE / 2
    # No face lies where a float could put a centre either side of the shell's edge.
    assert np.all(np.abs((front_faces + SIZE - SIZE / 2) / SIZE % 1 - 0.5) < 0.5 - 1e-6)
    return (HIDDEN_FROM_X + SIZE / 2) - last - SIZE


def planned_scaled_duration(distances, speed=0.6, duration=1.0):
    """The formula: the duration times the mean of 1 / min(1, v_allowed(d) / v)."""
    limits = SeparationLimits.of_robot(Separation(), "slider", fps=10.0)
    scale = np.minimum(1.0, limits.allowed_speed(np.asarray(distances)) / speed)
    return duration * float(np.mean(1.0 / scale))


def test_the_slider_slows_as_the_hidden_space_comes_near_as_the_formula_says(slider):
    result = slider.evaluate(Layout([ABOVE_PATH]))
    (motion,) = result.motions
    samples = motion.speed_scale.size
    fronts = 0.4 + 0.6 * np.linspace(0.0, 1.0, samples)
    expected = hand_distances(fronts)
    assert np.allclose(motion.distances, expected, atol=1e-9)
    assert motion.duration_s == pytest.approx(planned_scaled_duration(expected), rel=1e-9)
    # The formula's integral over the true gap bounds it: the voxel distance is at most
    # one and a half voxels short of the gap, never longer (the safe side).
    gap = HIDDEN_FROM_X - fronts
    assert np.all(gap - 1.5 * SIZE <= motion.distances) and np.all(motion.distances < gap)
    exact = np.linspace(0.0, 1.0, 2001)
    exact_gap = HIDDEN_FROM_X - (0.4 + 0.6 * exact)
    assert planned_scaled_duration(exact_gap) < motion.duration_s
    assert motion.duration_s < planned_scaled_duration(exact_gap - 1.5 * SIZE)
    # It slows only near the end, and never stops.
    assert 1.0 < motion.duration_s < 1.5 and not motion.protective_stop
    assert motion.speed_scale[0] == 1.0 and motion.min_speed_scale == motion.speed_scale[-1] < 1
    assert motion.nearest_hidden_m == pytest.approx(expected[-1])
    assert motion.nearest_hidden_xyz[0] == pytest.approx(HIDDEN_FROM_X + SIZE / 2)
    assert result.cycle_s == motion.duration_s and result.nominal_cycle_s == 1.0
    assert slider.penalized_cycle(Layout([ABOVE_PATH])) == result.cycle_s


def test_a_camera_behind_the_wall_gives_the_planned_duration(slider):
    result = slider.evaluate(Layout([ABOVE_PATH, BEHIND_WALL]))
    (motion,) = result.motions
    assert motion.duration_s == 1.0 and motion.min_speed_scale == 1.0
    assert result.cycle_s == 1.0
    assert json.loads(json.dumps(result.as_json())) == result.as_json()  # strict JSON


def test_the_precomputed_distances_are_nearest_hidden_of_possible_person(slider):
    """The evaluator's shortcut (a distance field per sample) gives what the shared
    functions give, sample by sample."""
    evaluator = slider.evaluator
    plant, grid = evaluator.cell.plant, evaluator.grid
    shell = VoxelOccupancy(grid, plant, evaluator.cell.scene_graph.model_inspector(),
                           ["slider"])
    solid = VoxelOccupancy(grid, plant, evaluator.cell.scene_graph.model_inspector())
    (motion,) = slider.evaluate(Layout([ABOVE_PATH])).motions
    labels_of = evaluator.library.slots([ABOVE_PATH])
    for k in (0, 10, motion.distances.size - 1):
        pose = evaluator.pose_list[evaluator.extra_first + k]
        labels = layout_labels(evaluator.library, labels_of, evaluator.extra_first + k,
                               grid.count)
        ring = shell.near(pose.q, grid.size)
        hidden = (labels != COVERED) & ~solid.near(pose.q, 0.0) & ~ring
        d, xyz = nearest_hidden(possible_person(hidden, grid, 0.1), ring, grid)
        assert motion.distances[k] == pytest.approx(d, abs=1e-12)


def test_a_stop_where_the_hidden_space_is_nearer_than_a_standstill_needs(slider):
    near = dataclasses.replace(PUSH, robots={"slider": RobotPlan(start=[0.3], motions=[
        Motion(name="push", start=0.0, duration=1.0, to=[1.6])])})
    evaluator = CycleTimeEvaluator(slider.scenario, near)
    result = evaluator.evaluate(Layout([ABOVE_PATH]))
    (motion,) = result.motions
    assert motion.protective_stop and motion.duration_s is None and result.cycle_s is None
    assert motion.min_speed_scale == 0.0
    # The front face ends 0.4 m before the wall's back: 0.35 m of voxel distance,
    # 0.928 - 0.35 short of a standstill's protective distance.
    assert motion.deficit_m == pytest.approx(0.928 - hand_distances(np.array([1.7]))[0])
    # The samples nearer than 0.928 m stop it, each by its share of those 0.928 m.
    inside = motion.distances <= 0.928
    assert 0 < motion.stopped_samples == inside.sum() < motion.distances.size
    assert motion.shortfall == pytest.approx(np.sum(1 - motion.distances[inside] / 0.928))
    penalty = evaluator.penalized_cycle(Layout([ABOVE_PATH]))
    assert penalty == pytest.approx(10 + 1 + motion.shortfall / motion.distances.size)
    # Alone, the camera behind the wall sees nothing of the slider's side: hidden space
    # next to it all along, a stop too, but a worse one.
    (blind,) = evaluator.evaluate(Layout([BEHIND_WALL])).motions
    assert blind.protective_stop and np.all(blind.distances == 0.0)
    assert evaluator.penalized_cycle(Layout([BEHIND_WALL])) == pytest.approx(12.0)
    assert evaluator.penalized_cycle(Layout([ABOVE_PATH, BEHIND_WALL])) == 1.0 < penalty < 12


def test_a_sensors_margin_about_the_robot_is_its_shell_not_a_stop(bare_slider):
    """A D455 4.5 m above the slider leaves the space just above the box uncovered (its
    margin there, about 0.2 m, is more than a voxel): under a one-voxel shell that
    hidden space touches the box and stops it; the shell widened by the margin at the
    box's range counts it as the depth error (Z_d) it is, and with nothing else hidden
    the push runs as planned. The ideal camera's figures are the one-voxel shell's."""
    evaluator, grid = bare_slider.evaluator, bare_slider.grid
    high = mountable_camera("high", [1.5, 0.0, 4.5], 90, 90)
    for camera in (dataclasses.replace(high, sensor="d455"), high):
        (motion,) = bare_slider.evaluate(Layout([camera])).motions
        assert motion.duration_s == 1.0 and np.all(motion.distances == np.inf)
    inspector = evaluator.cell.scene_graph.model_inspector()
    box = VoxelOccupancy(grid, evaluator.cell.plant, inspector, ["slider"])
    slots = evaluator.library.slots([dataclasses.replace(high, sensor="d455")])
    row = evaluator.extra_first
    hidden = layout_labels(evaluator.library, slots, row, grid.count) != COVERED
    q = evaluator.pose_list[row].q
    ring = box.near(q, grid.size)
    d, xyz = nearest_hidden(possible_person(hidden & ~box.near(q, 0.0) & ~ring, grid, 0.1),
                            ring, grid)
    assert d == 0.0 and xyz[2] > 0.1  # above the box's top
    ideal = layout_labels(evaluator.library, evaluator.library.slots([high]), row, grid.count)
    assert not np.any((ideal != COVERED) & ~box.near(q, 0.0) & ~ring)


def test_a_layouts_last_result_is_kept(slider):
    """The optimizer's figure and pareto.json's result of one layout: one evaluation."""
    layout = Layout([ABOVE_PATH])
    result = slider.evaluate(layout)
    assert slider.penalized_cycle(Layout([dataclasses.replace(ABOVE_PATH)])) == result.cycle_s
    assert slider.evaluate(layout) is result
    other = slider.evaluate(Layout([ABOVE_PATH, BEHIND_WALL]))
    assert other is not result and other.cycle_s == 1.0
    again = slider.evaluate(layout)
    assert again is not result and again.cycle_s == result.cycle_s


def stopped_motion(robot, distances, needed=0.928):
    """A MotionTime that stops at each of ``distances`` [m] nearer than ``needed`` [m]
    (the figures _motion_time gives it) and runs elsewhere."""
    distances = np.asarray(distances, dtype=float)
    inside = distances <= needed
    return MotionTime(robot, "m", 1.0, None if inside.any() else 1.0, 0.0, bool(inside.any()),
                      float(distances.min()), [0.0, 0.0, 0.0], None, None,
                      np.where(inside, 0.0, 1.0), distances,
                      float(np.max(needed - distances[inside], initial=0.0)), int(inside.sum()),
                      float(np.sum(1 - distances[inside] / needed)))


def test_the_penalty_climbs_toward_clearance_while_every_layout_stops():
    """Where every layout stops a motion next to hidden space (d = 0 somewhere: the
    deficit is a whole standstill's distance in each), fewer stopped samples and more
    clearance at them still score lower; a motion more stopped scores higher than any
    clearance makes up, and any feasible cycle lower than any stop."""
    def figure(*motions):
        return penalized(_schedule(list(motions), [0.0] * len(motions), 2.0))
    running = stopped_motion("b", [2.0, 2.0, 2.0, 2.0])
    worst = figure(stopped_motion("a", [0.0, 0.0, 0.0, 0.0]), running)
    fewer = figure(stopped_motion("a", [0.0, 0.0, 1.0, 2.0]), running)
    farther = figure(stopped_motion("a", [0.0, 0.5, 1.0, 2.0]), running)
    assert farther < fewer < worst == pytest.approx(2.0 * (10 + 1 + 4 / 8))
    both = figure(stopped_motion("a", [0.9, 2.0, 2.0, 2.0]), stopped_motion("b", [0.9] + [2] * 3))
    assert worst < both
    slowest_feasible = figure(MotionTime("a", "m", 1.0, 1e6, 1e-6, False, 0.9, None, None,
                                         None, np.full(4, 1e-6), np.full(4, 0.93)), running)
    assert 2.0 < slowest_feasible < 20.0 < farther


def test_the_schedule_waits_for_the_robots_previous_motion():
    def motion(robot, duration):
        return MotionTime(robot, "m", 1.0, duration, 1.0, duration is None, None, None, None,
                          None, np.ones(2), np.full(2, math.inf))
    result = _schedule([motion("a", 1.5), motion("b", 1.0), motion("a", 2.0)], [0.0, 0.5, 1.0],
                       2.0)
    # a's second motion was planned at 1 s; the first ends at 1.5 s.
    assert [(m.start_s, m.end_s) for m in result.motions] == [(0.0, 1.5), (0.5, 1.5),
                                                                (1.5, 3.5)]
    assert result.cycle_s == 3.5
    stopped = _schedule([motion("a", None), motion("a", 1.0)], [0.0, 2.0], 3.0)
    assert stopped.cycle_s is None and stopped.motions[1].start_s is None
    assert stopped.stops == 1


def test_an_evaluator_without_the_plans_samples_is_refused(slider):
    plain = LayoutEvaluator(slider.scenario)
    with pytest.raises(ValueError, match="do not hold this plan's path samples"):
        CycleTimeEvaluator(slider.scenario, PUSH, evaluator=plain)
    shared = LayoutEvaluator(slider.scenario,
                             extra_poses=PlanSamples(slider.scenario, PUSH, "<plan>"))
    assert CycleTimeEvaluator(slider.scenario, PUSH, evaluator=shared).evaluate(
        Layout([ABOVE_PATH, BEHIND_WALL])).cycle_s == 1.0
    # The samples are no pose set: the scenario's figures are as before.
    assert [s.name for s in shared.pose_sets()] == ["start"]


def test_unknown_robots_of_the_separation_block_and_bad_arguments_are_refused(slider):
    scenario = copy.copy(slider.scenario)
    scenario.separation = Separation(robots={"arm_x": RobotSeparation(stopping_s=0.5)})
    with pytest.raises(InputError, match=r"separation.robots.arm_x: unknown robot 'arm_x'"):
        CycleTimeEvaluator(scenario, PUSH)
    with pytest.raises(TypeError, match="plan must be a plan file or a Plan"):
        CycleTimeEvaluator(slider.scenario, 3)
    with pytest.raises(TypeError, match="layout must be a Layout"):
        slider.evaluate("layout.yaml")


@pytest.mark.slow
def test_a_camera_less_never_shortens_a_motion():
    """Random layouts of the default cell: each camera dropped in turn, no motion
    gets faster (a stop counts as endless) and the cycle never gets shorter. With
    the standard's figures every motion of the cell stops (hidden space lies within
    0.93 m of each arm), so a slow walker and a quick stop let some motions run."""
    scenario = load_scenario(filename=ROOT / "scenarios" / "three_arm_cell.yaml", data="""
scenarios: [{name: ready, poses: [ready]}]
separation: {human_speed_mps: 0.5, stopping_s: 0.05, latency_s: 0, intrusion_m: 0,
             min_body_part_m: 0.3}
""")
    evaluator = CycleTimeEvaluator(scenario, ROOT / "scenarios" / "plans" /
                                   "person_hides_path.yaml")
    rng = np.random.default_rng(32)
    def endless(seconds):
        return math.inf if seconds is None else seconds
    finite = 0
    for _ in range(2):
        cameras = [mountable_camera(f"c{i}", [rng.uniform(0, 4), rng.uniform(0, 3.35), 2.28],
                                    rng.uniform(-180, 180), rng.uniform(20, 90))
                   for i in range(4)]
        full = evaluator.evaluate(Layout(cameras))
        finite += sum(m.duration_s is not None for m in full.motions)
        for drop in range(len(cameras)):
            fewer = evaluator.evaluate(Layout(cameras[:drop] + cameras[drop + 1:]))
            for a, b in zip(full.motions, fewer.motions):
                assert endless(b.duration_s) >= endless(a.duration_s) - 1e-9
            assert endless(fewer.cycle_s) >= endless(full.cycle_s) - 1e-9
    manual = evaluator.evaluate(load_layout(ROOT / "scenarios" / "layouts" / "manual_6.yaml"))
    finite += sum(m.duration_s is not None for m in manual.motions)
    assert finite  # the property is tested on motions that run, not only on stops


def test_cycle_time_of_a_shipped_plan_names_every_motion():
    scenario = load_scenario(filename=ROOT / "scenarios" / "three_arm_cell.yaml",
                             data="scenarios: [{name: ready, poses: [ready]}]")
    result = cycle_time(scenario, load_layout(ROOT / "scenarios" / "layouts" / "manual_4.yaml"),
                        ROOT / "scenarios" / "plans" / "person_hides_path.yaml")
    assert [(m.robot, m.motion) for m in result.motions] == [("arm_a", "swing_left"),
                                                             ("arm_b", "to_table")]
    assert result.nominal_cycle_s == 5.5
    for motion in result.motions:
        assert motion.nominal_s == 1.5
        assert (motion.duration_s is None) == motion.protective_stop
