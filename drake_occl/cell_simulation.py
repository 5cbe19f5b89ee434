"""The simulated deployed cell: robots following a plan, live occlusion detection
and a guard before every motion, in one Drake Diagram run by a Simulator.

The cell is kinematic: a PlanPositions source gives the plant's positions over
time (robots interpolated in joint space, intruders walking their waypoints),
``MultibodyPositionToGeometryPose`` poses the geometry, the layout's RgbdSensors
render it, the OcclusionDetector classifies the voxels, a LabelRecorder reads the
labels at the camera rate (which is what makes the cameras render, as live
cameras would), and the PathGuard decides at each motion's start.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem

from drake_occl.cell_diagram import build_cell_diagram
from drake_occl.deployed_cell import add_occlusion_detector
from drake_occl.errors import InputError
from drake_occl.meshcat_view import add_visualizer
from drake_occl.path_guard import DEFAULT_MARGIN, PathGuard
from drake_occl.plan import PlanTrajectory, intruder_directives
from drake_occl.voxel_grid import VoxelGrid
from drake_occl.voxel_occupancy import VoxelOccupancy


class PlanPositions(LeafSystem):
    """The plant's positions at the current time, from a PlanTrajectory.

    .. pydrake_system::

        name: PlanPositions
        output_ports:
        - positions
    """

    def __init__(self, trajectory):
        super().__init__()
        self._trajectory = trajectory
        self._positions_port = self.DeclareVectorOutputPort(
            "positions", BasicVector(trajectory.plant.num_positions()), self._calc,
            prerequisites_of_calc={self.time_ticket()})

    def positions_output_port(self):
        return self._positions_port

    def _calc(self, context, output):
        output.SetFromVector(self._trajectory.positions(context.get_time()))


class LabelRecorder(LeafSystem):
    """Reads the detector's labels at the camera rate, as live cameras deliver frames.

    .. pydrake_system::

        name: LabelRecorder
        input_ports:
        - labels

    With ``keep`` it keeps every frame's (time, labels) in ``frames``, for
    animations.
    """

    def __init__(self, rate_hz, keep=False):
        super().__init__()
        self.keep = keep
        self.frames = []
        self._labels_port = self.DeclareAbstractInputPort(
            "labels", AbstractValue.Make(np.zeros(0, np.uint8)))
        self.DeclarePeriodicPublishEvent(1.0 / rate_hz, 0.0, self._read)

    def labels_input_port(self):
        return self._labels_port

    def _read(self, context):
        labels = self._labels_port.Eval(context)
        if self.keep and (not self.frames or self.frames[-1][1] is not labels):
            self.frames.append((context.get_time(), labels))


class CellSimulation:
    """A built simulation of a plan in a scenario's cell with a layout's cameras."""

    def __init__(self, scenario, layout, plan, plan_source, margin=DEFAULT_MARGIN,
                 threshold=0.0, meshcat=None, keep_frames=False):
        taken = {d.add_model.name for d in scenario.directives if d.add_model is not None}
        for i, intruder in enumerate(plan.intruders):
            if intruder.name in taken:
                raise InputError(plan_source, f"intruders[{i}].name",
                                 f"'{intruder.name}' is taken by a model of the cell or plan")
            taken.add(intruder.name)
        builder = DiagramBuilder()
        self.cell = build_cell_diagram(scenario, [c.name for c in layout.cameras], builder,
                                       extra_directives=intruder_directives(plan), kinematic=True)
        plant = self.cell.plant
        self.trajectory = PlanTrajectory(plan, plan_source, self.cell, scenario)
        self.grid = VoxelGrid.from_workspace(scenario.workspace)
        positions = builder.AddNamedSystem("plan", PlanPositions(self.trajectory))
        builder.Connect(positions.positions_output_port(), self.cell.positions_input)
        self.detector = add_occlusion_detector(builder, self.cell, layout)
        inspector = self.cell.scene_graph.model_inspector()
        robots = sorted({m.robot for m in self.trajectory.motions})
        self.guard = builder.AddNamedSystem("path_guard", PathGuard(
            self.grid, self.trajectory,
            {r: VoxelOccupancy(self.grid, plant, inspector, [r]) for r in robots},
            VoxelOccupancy(self.grid, plant, inspector),
            scenario.critical_regions, margin, threshold))
        builder.Connect(self.detector.labels_output_port(), self.guard.labels_input_port())
        builder.Connect(positions.positions_output_port(), self.guard.positions_input_port())
        self.recorder = builder.AddNamedSystem(
            "label_recorder", LabelRecorder(scenario.camera.fps, keep_frames))
        builder.Connect(self.detector.labels_output_port(), self.recorder.labels_input_port())
        self.visualizer = None
        if meshcat is not None:
            self.visualizer = add_visualizer(builder, self.cell.scene_graph, meshcat)
        self.cell.finish(builder.Build())
        self.simulator = Simulator(self.cell.diagram)

    def decisions(self):
        """The guard's decisions so far (GuardDecision tuple)."""
        context = self.guard.GetMyContextFromRoot(self.simulator.get_context())
        return self.guard.decisions_output_port().Eval(context)

    def run(self, on_decision=lambda decision: None):
        """Simulates the plan to its end; calls ``on_decision`` as each decision is made."""
        reported = 0

        def monitor(context):
            nonlocal reported
            decisions = self.decisions()
            for decision in decisions[reported:]:
                on_decision(decision)
            reported = len(decisions)
            return EventStatus.Succeeded()
        self.simulator.set_monitor(monitor)
        self.simulator.Initialize()
        self.simulator.AdvanceTo(self.trajectory.duration)
        monitor(self.simulator.get_context())
        return self.decisions()

