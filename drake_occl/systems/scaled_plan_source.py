"""ScaledPlanSource: a plan whose robots run at the speed a separation monitor allows.

Each robot with motions has its own plan clock: the planned time [s] its positions
are read at from the plan's trajectory (plan_source.PlanTrajectory). During a
motion the clock advances at the robot's speed scale k in [0, 1] (input
``speed_scale``, 0 = protective stop), so the robot follows its planned path, only
slower; between motions it follows real time but never passes the next motion's
start, so a motion starts at max(planned start, actual end of the previous one)
and a late robot skips the rest of its planned pause (docs/design.md, section 7).
Intruders and the robots without motions follow real time.

The clocks are discrete state, updated every ``step`` seconds, where the scale is
read and then held; within a step the outputs advance the clocks with the held
scale (:func:`advance_clock`), so the positions are continuous in time and no
output feeds through from the input (the monitor reads the positions, this source
reads the monitor). A motion's end is found within its step, exactly for the held
scale. Output ``nominal_speed`` is each robot's planned speed at its current path
point (assets.robot_speed: its fastest point), at the next motion's first point
while it waits, 0 after its last motion: what the monitor divides the allowed
speed by.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from pydrake.common.value import AbstractValue, Value
from pydrake.geometry import SceneGraphInspector
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
    ValueProducer,
)

from drake_occl.assets.poses import position_indices
from drake_occl.assets.robot_speed import RobotPoints
from drake_occl.systems.plan_source import PlanTrajectory

# Between two reads of the speed scale [s]: a fifth of a 10 Hz camera frame.
DEFAULT_STEP = 0.02


@dataclasses.dataclass(frozen=True)
class MotionRun:
    """One motion as it ran: planned and measured [start, end] [s]."""

    robot: str
    motion: str
    planned_start: float
    planned_end: float
    start: float
    end: float

    @property
    def planned_s(self) -> float:
        return self.planned_end - self.planned_start

    @property
    def duration_s(self) -> float:
        """The measured duration [s]: from when the motion could start (its planned
        start, or the previous motion's end when that was later) to its end."""
        return self.end - self.start

    def as_dict(self) -> dict:
        """The motion's event line: ``event: motion``, the fields and both durations."""
        return {"event": "motion", **dataclasses.asdict(self), "planned_s": self.planned_s,
                "duration_s": self.duration_s}


def advance_clock(clock: float, now: float, dt: float, rate: float,
                  starts: NDArray[np.float64], ends: NDArray[np.float64],
                  ) -> tuple[float, list[tuple[int, float]]]:
    """A robot's plan clock ``dt`` [s] after real time ``now``, at ``rate`` in [0, 1]
    during motions; the robot's motions are [starts[j], ends[j]] ((J,) float64, in
    planned time, sorted, not overlapping). Returns the clock and (j, real time) of
    each motion that ended on the way. Idle, the clock is max(clock, min(time,
    next start)): it follows real time, never past the next start."""
    ended: list[tuple[int, float]] = []
    budget = dt
    while True:
        j = int(np.searchsorted(ends, clock, side="right"))  # the first not yet ended
        if j == len(ends):
            return max(clock, now + budget), ended
        if clock < starts[j]:  # waiting for motion j
            wait = max(0.0, starts[j] - now)
            if wait >= budget:
                return max(clock, min(now + budget, starts[j])), ended
            clock, now, budget = float(starts[j]), now + wait, budget - wait
        if rate <= 0.0:
            return clock, ended
        need = (ends[j] - clock) / rate
        if need > budget:
            return clock + rate * budget, ended
        clock, now, budget = float(ends[j]), now + need, budget - need
        ended.append((j, now))


class _RobotMotions:
    """One robot's motions: planned starts and ends, and the planned speed of its
    fastest point along each ((K,) at K points equally spaced along the path)."""

    def __init__(self, trajectory: PlanTrajectory, robot: str, points: RobotPoints) -> None:
        self.motions = [m for m in trajectory.motions if m.robot == robot]
        self.starts = np.array([m.start for m in self.motions])
        self.ends = np.array([m.end for m in self.motions])
        self.speeds = [points.path_speeds(trajectory.sample(m), m.end - m.start)
                       for m in self.motions]
        self.indices = position_indices(trajectory.plant,
                                        trajectory.plant.GetModelInstanceByName(robot))

    def nominal_speed(self, clock: float) -> float:
        """[m/s] at planned time ``clock``: along the current motion, at the next
        one's first point while waiting, 0 after the last."""
        j = int(np.searchsorted(self.ends, clock, side="right"))
        if j == len(self.motions):
            return 0.0
        s = max(0.0, (clock - self.starts[j]) / (self.ends[j] - self.starts[j]))
        speeds = self.speeds[j]
        return float(np.interp(s, np.linspace(0.0, 1.0, len(speeds)), speeds))


class ScaledPlanSource(LeafSystem):
    """A plan's positions with each robot's plan clock advancing at its speed scale.

    .. pydrake_system::

        name: ScaledPlanSource
        input_ports:
        - speed_scale
        output_ports:
        - positions
        - nominal_speed
        - plan_clock
        - motion_runs

    Input ``speed_scale``: (len(robots),) in [0, 1] (clipped), one per robot with
    motions (``robots``, in plant order). Output ``positions``: the plant's
    (num_positions,) positions, each of those robots at its plan clock, the rest
    at real time. Output ``nominal_speed``: (len(robots),) [m/s], as the module
    says. Output ``plan_clock``: (len(robots),) [s], the robots' plan clocks.
    Output ``motion_runs``: the tuple of MotionRuns of the motions ended so far,
    in the order they ended.
    """

    def __init__(self, trajectory: PlanTrajectory, inspector: SceneGraphInspector,
                 step: float = DEFAULT_STEP) -> None:
        """``trajectory``: the plan resolved against the cell's plant; ``inspector``:
        the cell's SceneGraphInspector (the robots' collision geometry gives their
        points); ``step`` [s]: between two reads of the speed scale."""
        super().__init__()
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"step must be a positive number of seconds, got {step}")
        self._trajectory = trajectory
        self._step = float(step)
        moving = {m.robot for m in trajectory.motions}
        self._robots = tuple(r for r in trajectory.robots if r in moving)
        self._points = {r: RobotPoints(trajectory.plant, inspector, r) for r in self._robots}
        self._motions = [_RobotMotions(trajectory, r, self._points[r]) for r in self._robots]
        n = len(self._robots)
        # [clocks (n), held scales (n), real time of the last read]
        self._state = self.DeclareDiscreteState(n + n + 1)
        self._runs = self.DeclareAbstractState(Value(()))
        self._scale_port = self.DeclareVectorInputPort("speed_scale", n)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._read_scale)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._step, self._step, self._advance)
        # The three outputs read the clocks: computed once per context time and state.
        self._clocks = self.DeclareCacheEntry(
            "plan clocks", ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(n)),
                calc=lambda context, value: value.set_value(self._calc_clocks(context))),
            {self.time_ticket(), self.discrete_state_ticket(self._state)})
        on_clocks = {self._clocks.ticket()}
        self._positions_port = self.DeclareVectorOutputPort(
            "positions", trajectory.plant.num_positions(), self._calc_positions,
            prerequisites_of_calc={self.time_ticket(), *on_clocks})
        self._speed_port = self.DeclareVectorOutputPort(
            "nominal_speed", n, self._calc_nominal_speed, prerequisites_of_calc=on_clocks)
        self._clock_port = self.DeclareVectorOutputPort(
            "plan_clock", n, lambda context, out: out.SetFromVector(self.clocks(context)),
            prerequisites_of_calc=on_clocks)
        self._runs_port = self.DeclareStateOutputPort("motion_runs", self._runs)

    @staticmethod
    def AddToBuilder(*, builder: DiagramBuilder, trajectory: PlanTrajectory,
                     inspector: SceneGraphInspector, step: float = DEFAULT_STEP,
                     name: str = "scaled_plan") -> ScaledPlanSource:
        """Adds a ScaledPlanSource of ``trajectory`` to ``builder``; returns it (its
        ``speed_scale`` input left for the caller to connect)."""
        return builder.AddNamedSystem(name, ScaledPlanSource(trajectory, inspector, step))

    @property
    def robots(self) -> tuple[str, ...]:
        """The robots with motions, in plant order: the order of the vector ports."""
        return self._robots

    @property
    def robot_points(self) -> dict[str, RobotPoints]:
        """Per robot of :attr:`robots`, the RobotPoints its nominal speed follows
        (a SeparationMonitor of the same plant can take them over)."""
        return self._points

    @property
    def step(self) -> float:
        return self._step

    @property
    def trajectory(self) -> PlanTrajectory:
        return self._trajectory

    def speed_scale_input_port(self) -> InputPort:
        return self._scale_port

    def positions_output_port(self) -> OutputPort:
        return self._positions_port

    def nominal_speed_output_port(self) -> OutputPort:
        return self._speed_port

    def plan_clock_output_port(self) -> OutputPort:
        return self._clock_port

    def motion_runs_output_port(self) -> OutputPort:
        return self._runs_port

    def clocks(self, context: Context) -> NDArray[np.float64]:
        """(len(robots),) float64: each robot's plan clock at the context's time [s]
        (cached)."""
        return self._clocks.Eval(context)

    def _calc_clocks(self, context: Context) -> NDArray[np.float64]:
        n, held = len(self._robots), context.get_discrete_state(self._state).value()
        dt = max(0.0, context.get_time() - held[-1])
        return np.array([advance_clock(held[i], held[-1], dt, held[n + i], m.starts, m.ends)[0]
                         for i, m in enumerate(self._motions)])

    def _read_scale(self, context, state):
        """At initialization: the clocks at the context's time, the scale read."""
        held = state.get_mutable_discrete_state(self._state)
        held.set_value(np.concatenate([np.full(len(self._robots), context.get_time()),
                                       self._scales(context), [context.get_time()]]))

    def _advance(self, context, state):
        """Every step: the clocks advanced over the step at the held scales (the
        motions that ended on the way recorded), then the scale read anew."""
        n, held = len(self._robots), context.get_discrete_state(self._state).value()
        now, dt = held[-1], context.get_time() - held[-1]
        runs = list(context.get_abstract_state(self._runs).get_value())
        clocks = np.empty(n)
        for i, (robot, motions) in enumerate(zip(self._robots, self._motions)):
            clocks[i], ended = advance_clock(held[i], now, dt, held[n + i], motions.starts,
                                             motions.ends)
            for j, end in ended:
                previous = [r.end for r in runs if r.robot == robot]
                motion = motions.motions[j]
                runs.append(MotionRun(robot, motion.name, motion.start, motion.end,
                                      max([motion.start, *previous]), end))
        state.get_mutable_discrete_state(self._state).set_value(
            np.concatenate([clocks, self._scales(context), [context.get_time()]]))
        state.get_mutable_abstract_state(self._runs).set_value(tuple(runs))

    def _scales(self, context) -> NDArray[np.float64]:
        return np.clip(self._scale_port.Eval(context), 0.0, 1.0)

    def _calc_positions(self, context, output: BasicVector):
        q = self._trajectory.positions(context.get_time())
        for clock, motions in zip(self.clocks(context), self._motions):
            q[motions.indices] = self._trajectory.positions(clock)[motions.indices]
        output.SetFromVector(q)

    def _calc_nominal_speed(self, context, output: BasicVector):
        output.SetFromVector([m.nominal_speed(c)
                              for c, m in zip(self.clocks(context), self._motions)])

