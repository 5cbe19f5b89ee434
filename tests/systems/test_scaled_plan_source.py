"""Plan clocks that advance at a speed scale: motions stretch, late motions start when
the previous one ends, idle clocks follow real time, intruders keep theirs."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_occl.assets.robot_speed import RobotPoints
from drake_occl.config.layout import CameraPose, Layout
from drake_occl.config.plan import Intruder, Motion, Plan, RobotPlan, Waypoint
from drake_occl.systems.scaled_plan_source import ScaledPlanSource, advance_clock
from drake_occl.systems.station import make_occlusion_cell

STARTS, ENDS = np.array([1.0, 3.0]), np.array([2.0, 4.0])
TO = [2.6, 0.2, 0, 0, 1.0, 0]


@pytest.mark.parametrize("rate, clock, ended", [
    (1.0, 6.0, [(0, 2.0), (1, 4.0)]),      # the plan as planned
    (0.5, 6.0, [(0, 3.0), (1, 5.0)]),      # twice as long, the second on time after the first
    (0.25, 3.25, [(0, 5.0)]),              # the second starts late, when the first ends
    (0.0, 1.0, [])])                       # a protective stop holds at the first start
def test_a_clock_stretches_motions_and_starts_late_ones_at_the_previous_end(rate, clock, ended):
    got, got_ended = advance_clock(0.0, 0.0, 6.0, rate, STARTS, ENDS)
    assert got == pytest.approx(clock)
    np.testing.assert_allclose(np.reshape(got_ended, (-1, 2)), np.reshape(ended, (-1, 2)))


def test_small_steps_reach_where_one_long_step_does():
    clock, ended = 0.0, []
    for k in range(600):
        clock, new = advance_clock(clock, 0.01 * k, 0.01, 0.3, STARTS, ENDS)
        ended += new
    assert clock == pytest.approx(advance_clock(0.0, 0.0, 6.0, 0.3, STARTS, ENDS)[0])
    # The first motion takes 1 / 0.3 s from 1 s; the second starts at its end.
    np.testing.assert_allclose(ended, [(0, 1 + 1 / 0.3)])


def test_an_idle_clock_follows_real_time_but_waits_at_the_next_start():
    # Ended early (at 2 s), idle at 2.5 s: the clock follows real time to 3 s, not past.
    assert advance_clock(2.0, 2.5, 0.2, 0.0, STARTS, ENDS)[0] == pytest.approx(2.7)
    assert advance_clock(2.0, 2.5, 1.0, 0.0, STARTS, ENDS)[0] == 3.0
    # Late (the first motion ended at real 3.5 s): no planned pause is waited out.
    assert advance_clock(2.0, 3.5, 0.5, 1.0, STARTS, ENDS)[0] == pytest.approx(3.5)


@pytest.fixture(scope="module")
def station(d435_defaults):
    """The one-arm cell with two back-to-back motions and a walker."""
    from drake_occl.assets.model_resolution import load_scenario
    from tests.cells import ONE_ARM_CELL

    cell = load_scenario(data="".join(f"{k}: {v}\n" for k, v in ONE_ARM_CELL.items()),
                         defaults=d435_defaults)
    plan = Plan(robots={"arm": RobotPlan(start="ready", motions=[
        Motion("turn", start=0.5, duration=1.0, to=TO),
        Motion("home", start=1.5, duration=2.0, to="ready")])},
        intruders=[Intruder("walker", waypoints=[Waypoint(1.0, [0.0, 0.0]),
                                                 Waypoint(2.0, [3.0, 4.0])])])
    return make_occlusion_cell(cell, Layout([CameraPose("c", [1.0, 1.0, 2.5], 0, 90)]),
                               depth_source="recorded", plan=plan)


def run(station, scale, until):
    source = ScaledPlanSource(station.trajectory(), station.scene_graph().model_inspector())
    simulator = Simulator(source)
    context = simulator.get_mutable_context()
    source.speed_scale_input_port().FixValue(context, [scale])
    simulator.AdvanceTo(until)
    return source, context


def test_the_robot_runs_its_path_at_half_speed_and_the_walker_in_real_time(station):
    source, context = run(station, 0.5, 3.3)
    trajectory, plant = station.trajectory(), station.plant()
    arm, walker = (plant.GetModelInstanceByName(n) for n in ("arm", "walker"))
    q = source.positions_output_port().Eval(context)
    # turn: 0.5 .. 2.5 s; home: 2.5 .. 6.5 s, 0.8 s in: planned 1.5 + 0.4 s.
    assert source.plan_clock_output_port().Eval(context) == pytest.approx([1.9])
    np.testing.assert_allclose(plant.GetPositionsFromArray(arm, q), plant.GetPositionsFromArray(
        arm, trajectory.positions(1.9)), atol=1e-12)
    np.testing.assert_array_equal(plant.GetPositionsFromArray(walker, q),
                                  plant.GetPositionsFromArray(walker, trajectory.positions(3.3)))
    [turn] = source.motion_runs_output_port().Eval(context)
    assert turn.motion == "turn"
    assert (turn.start, turn.end, turn.duration_s) == pytest.approx((0.5, 2.5, 2.0))


def test_the_nominal_speed_is_the_paths_and_the_runs_end_at_the_scaled_times(station):
    source, context = run(station, 0.8, 6.0)
    points = RobotPoints(station.plant(), station.scene_graph().model_inspector(), "arm")
    home = station.trajectory().motions[1]
    planned = points.path_speeds(station.trajectory().sample(home), home.end - home.start)
    runs = source.motion_runs_output_port().Eval(context)
    assert [r.motion for r in runs] == ["turn", "home"]
    assert [r.duration_s for r in runs] == pytest.approx([1.25, 2.5])
    assert runs[1].start == runs[0].end  # back to back: home starts when turn ends
    assert source.nominal_speed_output_port().Eval(context) == [0.0]  # after the last motion
    # Half way along home (planned 2.5 s) the path's speed there; waiting, turn's first.
    turn = station.trajectory().motions[0]
    first = points.path_speeds(station.trajectory().sample(turn), turn.end - turn.start)[0]
    middle = np.interp(0.5, np.linspace(0, 1, len(planned)), planned)
    for clock, speed in ((2.5, middle), (0.2, first)):
        context.SetDiscreteState(np.array([clock, 0.0, context.get_time()]))
        assert source.nominal_speed_output_port().Eval(context)[0] == pytest.approx(speed)
    assert planned.min() > 0.1 and first > 0.1


def test_the_three_outputs_compute_the_clocks_once_per_time(station):
    source, context = run(station, 0.5, 3.3)
    calls = []
    calc = source._calc_clocks
    source._calc_clocks = lambda context: calls.append(context.get_time()) or calc(context)
    context.SetTime(3.4)  # between two steps: the clocks advance with the held scale
    for port in (source.positions_output_port(), source.nominal_speed_output_port(),
                 source.plan_clock_output_port()):
        port.Eval(context)
    assert calls == [3.4]
    assert source.plan_clock_output_port().Eval(context) == pytest.approx([1.95])  # 1.9 + 0.1 / 2
