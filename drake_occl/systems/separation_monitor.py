"""SeparationMonitor: how fast each robot may move next to the space the cameras miss.

Speed and separation monitoring (ISO/TS 15066, 5.5.4; docs/design.md, section 7)
on the live labels: every hidden voxel (occluded or out of sight) that no solid
geometry fills and that lies outside the robot's own shell (one voxel and the
sensors' covered margin at the robot's range about its geometry,
perception.separation_distance.shell_radius, as cycle-time has it) may hold a
person when its hidden region holds a body part (perception.separation_distance:
nearest_person searches only the regions nearest the robot). Solid are the fixtures (their
space computed once) and the robots; an intruder's body is not: a person is what
the monitor looks for, not a wall that keeps one out. The robot's distance d to the
nearest such voxel gives the fastest speed it may move at,
SeparationLimits.allowed_speed(d, Z_d), with Z_d the depth error of the layout's
sensors at that voxel's range; the speed scale is that over the robot's nominal
speed at its current path point (input ``nominal_speed``: a ScaledPlanSource's,
assets.robot_speed as cycle-time computes it), at most 1, and 0 where the allowed
speed is 0: a protective stop. The filled space and shells follow the positions,
the distances the labels and positions, the scale those and the nominal speed:
three cache entries, each with only those prerequisites. A new time invalidates
the positions though they may be the same (a robot at rest or stopped), so each
robot's voxels are also kept by the value of its own joints, and the distances by
the labels and voxels they came from: a step where only one robot moved poses that
one, and a step where nothing moved and no frame came costs nothing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from pydrake.common.value import AbstractValue
from pydrake.geometry import SceneGraphInspector
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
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
from drake_occl.config.layout import Layout, camera_transform
from drake_occl.config.separation import check_separation
from drake_occl.perception.occlusion_kernel import OCCLUDED, OUT_OF_SIGHT, camera_margins
from drake_occl.perception.scenario_sensors import layout_sensors
from drake_occl.perception.separation_distance import (
    SeparationLimits,
    depth_uncertainty,
    nearest_person,
    shell_radius,
    speed_scale,
)
from drake_occl.perception.voxel_grid import VoxelGrid
from drake_occl.perception.voxel_occupancy import VoxelOccupancy

if TYPE_CHECKING:  # the cell is a type here only
    from drake_occl.systems.cell_diagram import CellSystems


@dataclasses.dataclass(frozen=True)
class RobotSeparation:
    """One robot's separation now: distance ``d_m`` [m] to the nearest voxel that may
    hold a person (inf: none), that voxel's centre ``xyz`` ((3,) or None), the
    sensors' depth uncertainty ``z_d_m`` there and the ``allowed_mps`` speed [m/s]."""

    d_m: float
    xyz: NDArray[np.float64] | None
    z_d_m: float
    allowed_mps: float


class SeparationMonitor(LeafSystem):
    """The speed scale of each robot from the hidden space near it.

    .. pydrake_system::

        name: SeparationMonitor
        input_ports:
        - labels
        - positions
        - nominal_speed
        output_ports:
        - speed_scale
        - nearest_hidden

    Input ``labels``: (grid.count,) uint8 from an OcclusionDetector's ``labels``.
    Input ``positions``: the plant's positions. Input ``nominal_speed``:
    (len(robots),) [m/s], each robot's planned speed at its current path point (0:
    not moving). Output ``speed_scale``: (len(robots),) in [0, 1], 0 = protective
    stop. Output ``nearest_hidden``: (len(robots),) [m], each robot's distance d to
    the nearest voxel that may hold a person (inf: none).
    """

    def __init__(self, grid: VoxelGrid, plant: MultibodyPlant, robots: Sequence[str],
                 limits: Sequence[SeparationLimits], min_body_part_m: float,
                 solids: Mapping[str, VoxelOccupancy], fixed: NDArray[np.bool_],
                 camera_margins: NDArray[np.float64],
                 camera_positions: NDArray[np.float64], camera_z_far: NDArray[np.float64],
                 robot_points: Mapping[str, RobotPoints]) -> None:
        """``plant``: the cell's, whose positions are the ``positions`` input. Per
        monitored robot (``robots``' order) its ``limits``; ``solids``: per
        model that moves and is solid (every robot, the monitored ones included) a
        VoxelOccupancy of it alone on ``plant``; ``fixed``: (grid.count,) bool, the
        space the fixtures fill; ``camera_margins`` and ``camera_positions``: (M, 3)
        each, the layout's cameras' covered margin coefficients (c0, c1, c2) and
        positions [m] (Z_d), ``camera_z_far``: (M,) their far ranges [m];
        ``robot_points``: per monitored robot its RobotPoints on ``plant`` (the
        range its shell's margin is taken at)."""
        super().__init__()
        if (len(robots) != len(limits) or not set(robots) <= set(solids)
                or not set(robots) <= set(robot_points)):
            raise ValueError(f"one limit, one solid and robot points per robot: robots "
                             f"{list(robots)}, {len(limits)} limits, solids {sorted(solids)}, "
                             f"points {sorted(robot_points)}")
        self._grid = grid
        self._robots = tuple(robots)
        self._limits = tuple(limits)
        self._min_body_part_m = float(min_body_part_m)
        self._margins = np.asarray(camera_margins, dtype=np.float64).reshape(-1, 3)
        self._cameras = np.asarray(camera_positions, dtype=np.float64).reshape(-1, 3)
        self._solids = [_PosedVoxels(occupancy, name, 0.0) for name, occupancy in solids.items()]
        self._shells = [_PosedShell(solids[r], r, robot_points[r], self._margins,
                                    np.asarray(camera_z_far, dtype=np.float64), self._cameras)
                        for r in self._robots]
        self._fixed = np.asarray(fixed, dtype=bool)
        self._filled_memo: tuple = ((), self._fixed)
        self._separation_memo: tuple = ((), ())
        n = len(self._robots)

        self._labels_port = self.DeclareAbstractInputPort(
            "labels", AbstractValue.Make(np.zeros(0, np.uint8)))
        self._positions_port = self.DeclareVectorInputPort(
            "positions", plant.num_positions())
        self._speed_port = self.DeclareVectorInputPort("nominal_speed", n)
        self._filled = self._cache(
            "filled space and robot shells", self._calc_filled,
            {self.input_port_ticket(self._positions_port.get_index())})
        self._separation = self._cache(
            "separation per robot", self._calc_separation,
            {self.input_port_ticket(self._labels_port.get_index()),
             self._filled.ticket()})
        self._scale_port = self.DeclareVectorOutputPort(
            "speed_scale", n, self._calc_speed_scale,
            prerequisites_of_calc={self._separation.ticket(),
                                   self.input_port_ticket(self._speed_port.get_index())})
        self._distance_port = self.DeclareVectorOutputPort(
            "nearest_hidden", n, self._calc_nearest_hidden,
            prerequisites_of_calc={self._separation.ticket()})

    @staticmethod
    def AddToBuilder(*, builder: DiagramBuilder, cell: CellSystems, layout: Layout,
                     robots: Sequence[str], labels: OutputPort, positions: OutputPort | None,
                     nominal_speed: OutputPort | None,
                     robot_points: Mapping[str, RobotPoints] | None = None,
                     name: str = "separation_monitor") -> SeparationMonitor:
        """Adds a monitor of ``robots`` in ``cell`` (its plant, scene graph and
        scenario: work space, ``separation`` figures, camera rate) with ``layout``'s
        cameras to ``builder``, its ``labels`` input wired to ``labels`` and its
        ``positions`` and ``nominal_speed`` inputs to those ports (None: left for the
        caller); returns it. ``robot_points``: per robot its RobotPoints on the cell's
        plant where the caller has them (a ScaledPlanSource's), else built here. A
        ``separation.robots`` entry the cell has no robot of is an InputError naming
        the scenario file and that field."""
        scenario = cell.scenario
        grid, plant = VoxelGrid.from_workspace(scenario.workspace), cell.plant
        inspector = cell.scene_graph.model_inspector()
        separation = scenario.separation
        check_separation(separation, scenario.source, cell.robots)
        sensors = layout_sensors(scenario, layout)
        monitor = builder.AddNamedSystem(name, SeparationMonitor(
            grid, plant, robots,
            [SeparationLimits.of_robot(separation, r, scenario.camera.fps) for r in robots],
            separation.min_body_part_m,
            {r: VoxelOccupancy(grid, plant, inspector, [r]) for r in cell.robots},
            fixed_space(grid, plant, inspector),
            camera_margins([s.model for s in sensors]),
            np.array([camera_transform(c).translation() for c in layout.cameras]),
            np.array([s.model.z_far for s in sensors]),
            {r: RobotPoints(plant, inspector, r) if robot_points is None else robot_points[r]
             for r in robots}))
        builder.Connect(labels, monitor.labels_input_port())
        for port, into in ((positions, monitor.positions_input_port()),
                           (nominal_speed, monitor.nominal_speed_input_port())):
            if port is not None:
                builder.Connect(port, into)
        return monitor

    @property
    def robots(self) -> tuple[str, ...]:
        """The monitored robots: the order of the vector ports."""
        return self._robots

    @property
    def limits(self) -> tuple[SeparationLimits, ...]:
        return self._limits

    def labels_input_port(self) -> InputPort:
        return self._labels_port

    def positions_input_port(self) -> InputPort:
        return self._positions_port

    def nominal_speed_input_port(self) -> InputPort:
        return self._speed_port

    def speed_scale_output_port(self) -> OutputPort:
        return self._scale_port

    def nearest_hidden_output_port(self) -> OutputPort:
        return self._distance_port

    def separation(self, context: Context) -> tuple[RobotSeparation, ...]:
        """Each robot's RobotSeparation in ``context`` (cached)."""
        return self._separation.Eval(context)

    def _cache(self, description, calc, prerequisites):
        return self.DeclareCacheEntry(description, ValueProducer(
            allocate=lambda: AbstractValue.Make(()), calc=lambda context, value: value.set_value(
                calc(context))), prerequisites_of_calc=prerequisites)

    def _calc_filled(self, context):
        """((grid.count,) bool filled space, per robot its (shell, wide shell) of
        _PosedShell), each the one of the last call where its robots stand where they
        did."""
        q = self._positions_port.Eval(context)
        solids = tuple(solid.at(q) for solid in self._solids)
        if not _same(solids, self._filled_memo[0]):
            self._filled_memo = (solids, np.logical_or.reduce((self._fixed, *solids)))
        return self._filled_memo[1], tuple(shell.at(q) for shell in self._shells)

    def _calc_separation(self, context):
        labels = self._labels_port.Eval(context)
        filled, shells = self._filled.Eval(context)
        key = (labels, filled, *shells)
        if _same(key, self._separation_memo[0]):
            return self._separation_memo[1]
        hidden = ((labels == OCCLUDED) | (labels == OUT_OF_SIGHT)) & ~filled
        result = []
        for limits, (shell, wide) in zip(self._limits, shells):
            d, xyz = nearest_person(hidden & ~wide, shell, self._grid, self._min_body_part_m)
            z_d = depth_uncertainty(self._margins, self._cameras, xyz)
            result.append(RobotSeparation(d, xyz, z_d, float(limits.allowed_speed(d, z_d))))
        self._separation_memo = (key, tuple(result))
        return self._separation_memo[1]

    def _calc_speed_scale(self, context, output: BasicVector):
        nominal = self._speed_port.Eval(context)
        allowed = [s.allowed_mps for s in self.separation(context)]
        output.SetFromVector(np.atleast_1d(speed_scale(allowed, nominal)))

    def _calc_nearest_hidden(self, context, output: BasicVector):
        output.SetFromVector([s.d_m for s in self.separation(context)])


class _PosedVoxels:
    """One model's voxels within ``margin`` of its geometry, posed again only when
    its own joints change (by value: they depend on nothing else)."""

    def __init__(self, occupancy: VoxelOccupancy, model: str, margin: float) -> None:
        plant = occupancy.plant
        self._occupancy, self._margin = occupancy, margin
        self._indices = position_indices(plant, plant.GetModelInstanceByName(model))
        self._key: bytes | None = None
        self._value: object = None

    def at(self, q: NDArray[np.float64]):
        """What _pose gives at the plant's positions ``q`` (here (grid.count,) bool,
        read-only), the last one's while the model's joints are the same."""
        key = np.asarray(q)[self._indices].tobytes()
        if key != self._key:
            self._value, self._key = self._pose(q), key
        return self._value

    def _pose(self, q):
        voxels = self._occupancy.near(q, self._margin)
        voxels.flags.writeable = False
        return voxels


class _PosedShell(_PosedVoxels):
    """A monitored robot's (shell, wide shell), each (grid.count,) bool, read-only:
    the voxels within one voxel of its geometry (d is measured from them) and those
    within shell_radius of it (no person is counted there: the cameras' covered
    margin at the robot's range; the shell itself without a depth error)."""

    def __init__(self, occupancy: VoxelOccupancy, model: str, points: RobotPoints,
                 margins: NDArray[np.float64], z_far: NDArray[np.float64],
                 cameras: NDArray[np.float64]) -> None:
        super().__init__(occupancy, model, occupancy.grid.size)
        self._points, self._cameras = points, (margins, z_far, cameras)

    def _pose(self, q):
        size = self._margin
        margins, z_far, cameras = self._cameras
        radius = shell_radius(size, margins, z_far, cameras, self._points.in_world(q))
        at, distance = self._occupancy.distances(q, radius)
        shell = np.zeros(self._occupancy.grid.count, dtype=bool)
        shell[at[distance <= size]] = True
        wide = shell
        if radius > size:
            wide = np.zeros_like(shell)
            wide[at] = True
        shell.flags.writeable = wide.flags.writeable = False
        return shell, wide


def _same(arrays, others) -> bool:
    """Whether two tuples hold the very same arrays (not equal ones: the same)."""
    return len(arrays) == len(others) and all(a is b for a, b in zip(arrays, others))


def fixed_space(grid: VoxelGrid, plant: MultibodyPlant,
                inspector: SceneGraphInspector) -> NDArray[np.bool_]:
    """(grid.count,) bool: the voxels the fixtures fill (the models without positions:
    they never move, so this holds at every time)."""
    fixtures = [plant.GetModelInstanceName(ModelInstanceIndex(i))
                for i in range(plant.num_model_instances())
                if plant.num_positions(ModelInstanceIndex(i)) == 0]
    return VoxelOccupancy(grid, plant, inspector, fixtures).near(
        plant.GetPositions(plant.CreateDefaultContext()), 0.0)
