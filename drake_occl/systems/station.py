"""The deployed cell as one Diagram with named ports: the occlusion station.

In the manner of a hardware station, :func:`make_occlusion_cell` hides the
plant, the scene graph, the cameras, the OcclusionDetector and the PathGuard
behind exported ports, so that simulated and recorded cameras meet the same
boundary (docs/design.md, section 2.2):

- input ``positions``: the plant's positions (a kinematic cell: robots and
  intruders are posed, not simulated);
- ``<camera>.depth_image`` per layout camera: an output of the rendered image
  with ``depth_source="render"``, an input for recorded images with
  ``"recorded"``;
- outputs ``labels``, ``coverage`` (CoverageStats, by name) and ``statistics``
  (the same as a vector) of the detector, ``query_object`` of the scene graph
  and, with a plan, ``guard_decisions`` and ``plan_positions`` (where the plan
  puts the plant now: connect it to ``positions`` to run the plan);
- with a plan and ``separation``, the robots run at the speed the hidden space
  near them allows (docs/design.md, section 7): ``plan_positions`` comes from a
  ScaledPlanSource whose speed scale a SeparationMonitor gives from the labels and
  ``positions``, and the outputs ``speed_scale``, ``nearest_hidden`` (per robot
  with motions), ``plan_clock`` and ``motion_runs`` (each motion's measured times);
  the PathGuard decides each motion when its robot's plan clock reaches its start.

Subsystems keep stable names for callers that need them: ``scene_graph``,
``occlusion_detector``, ``path_guard``, ``plan`` (a ``TrajectorySource`` of the
plan's positions; with ``separation`` ``scaled_plan`` and ``separation_monitor``
instead), ``meshcat_visualizer`` and one ``RgbdSensor`` per rendered
camera, named ``rgbd_sensor_<name>`` (cell_diagram.sensor_name, as
``ApplyCameraConfig`` names it). The plant of a kinematic cell is not a system
of the diagram (it has no dynamics to integrate): :meth:`OcclusionCell.plant`
gives it, with its posed geometry read from ``query_object``.
"""

from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_occl.common.errors import InputError
from drake_occl.config.layout import Layout, camera_transform
from drake_occl.config.layout_fit import check_layout
from drake_occl.config.plan import Plan, intruder_directives
from drake_occl.config.scenario import Scenario, check_scenario
from drake_occl.perception.scenario_sensors import layout_sensors
from drake_occl.systems.cell_diagram import add_cell
from drake_occl.systems.occlusion_detector import OcclusionDetector
from drake_occl.systems.path_guard import DEFAULT_MARGIN, PathGuard
from drake_occl.systems.plan_source import PlanTrajectory, add_plan_source
from drake_occl.systems.scaled_plan_source import ScaledPlanSource
from drake_occl.systems.separation_monitor import SeparationMonitor

DEPTH_SOURCES = ("render", "recorded")
# Meshcat's scene-tree folder of the cell's illustration geometry.
MESHCAT_PREFIX = "cell"


class OcclusionCell(Diagram):
    """The station: a Diagram (ports in the module's docstring) that also gives
    its parts, as Drake's ``RobotDiagram`` gives its plant and scene graph.

    .. pydrake_system::

        name: occlusion_cell
        input_ports:
        - positions
        - <camera>.depth_image (recorded images only)
        output_ports:
        - <camera>.depth_image (rendered images only)
        - labels
        - coverage
        - statistics
        - query_object
        - guard_decisions (with a plan)
        - plan_positions (with a plan)
        - speed_scale (with a plan and separation)
        - nearest_hidden (with a plan and separation)
        - plan_clock (with a plan and separation)
        - motion_runs (with a plan and separation)
    """

    def __init__(self, scenario: Scenario, layout: Layout, *, depth_source: str = "render",
                 meshcat: Meshcat | None = None, plan: Plan | None = None,
                 plan_source: object = "<plan>", margin: float = DEFAULT_MARGIN,
                 threshold: float = 0.0, separation: bool = False) -> None:
        """As :func:`make_occlusion_cell`."""
        super().__init__()
        check_layout(layout, check_scenario(scenario, "make_occlusion_cell"),
                     "make_occlusion_cell")
        if depth_source not in DEPTH_SOURCES:
            raise ValueError(f"depth_source must be one of {DEPTH_SOURCES}, got '{depth_source}'")
        rendered = depth_source == "render"
        if plan is not None:
            _check_intruder_names(scenario, plan, plan_source)
        builder = DiagramBuilder()
        names = [c.name for c in layout.cameras]
        cell = add_cell(builder, scenario, names if rendered else [], kinematic=True,
                        extra_directives=intruder_directives(plan) if plan is not None else (),
                        sensors=layout_sensors(scenario, layout) if rendered else None)
        if rendered:
            cell.set_default_camera_poses([camera_transform(c) for c in layout.cameras])
        sensors = dict(zip(names, cell.sensors)) if rendered else {}
        self._detector = OcclusionDetector.AddToBuilder(
            builder=builder, scenario=scenario, layout=layout, sensors=sensors)
        builder.ExportInput(cell.positions_input, "positions")
        for name in names:
            if rendered:
                builder.ExportOutput(sensors[name].depth_image_32F_output_port(),
                                     f"{name}.depth_image")
            else:
                builder.ExportInput(self._detector.GetInputPort(f"{name}.depth_image"),
                                    f"{name}.depth_image")
        builder.ExportOutput(self._detector.labels_output_port(), "labels")
        builder.ExportOutput(self._detector.coverage_output_port(), "coverage")
        builder.ExportOutput(self._detector.statistics_output_port(), "statistics")
        builder.ExportOutput(cell.scene_graph.get_query_output_port(), "query_object")
        self._guard = self._trajectory = None
        if plan is not None:
            self._trajectory = PlanTrajectory(plan, plan_source, cell.plant, scenario)
            scaled = (_add_separation(builder, cell, layout, self._trajectory,
                                      self._detector.labels_output_port()) if separation
                      else None)
            self._guard = PathGuard.AddToBuilder(
                builder=builder, cell=cell, labels=self._detector.labels_output_port(),
                positions=None, motions=self._trajectory.guarded_motions(), margin=margin,
                threshold=threshold, plan_clock=scaled.plan_clock_output_port() if scaled else None,
                clock_robots=scaled.robots if scaled else ())
            builder.ConnectInput("positions", self._guard.positions_input_port())
            builder.ExportOutput(self._guard.decisions_output_port(), "guard_decisions")
            builder.ExportOutput(scaled.positions_output_port() if scaled else
                                 add_plan_source(builder, self._trajectory).get_output_port(),
                                 "plan_positions")
        if meshcat is not None:
            MeshcatVisualizer.AddToBuilder(builder, cell.scene_graph, meshcat,
                                           MeshcatVisualizerParams(prefix=MESHCAT_PREFIX),
                                           ).set_name("meshcat_visualizer")
        self._plant, self._scene_graph = cell.plant, cell.scene_graph
        builder.BuildInto(self)
        self.set_name("occlusion_cell")

    def plant(self) -> MultibodyPlant:
        """The cell's finalized plant (kinematic: not a subsystem; its positions are
        the ``positions`` input)."""
        return self._plant

    def scene_graph(self) -> SceneGraph:
        return self._scene_graph

    def detector(self) -> OcclusionDetector:
        return self._detector

    def guard(self) -> PathGuard | None:
        """The PathGuard of the plan's motions (None without a plan)."""
        return self._guard

    def trajectory(self) -> PlanTrajectory | None:
        """The plan resolved against the plant (None without a plan)."""
        return self._trajectory


def make_occlusion_cell(scenario: Scenario, layout: Layout, *, depth_source: str = "render",
                        meshcat: Meshcat | None = None, plan: Plan | None = None,
                        plan_source: object = "<plan>", margin: float = DEFAULT_MARGIN,
                        threshold: float = 0.0, separation: bool = False) -> OcclusionCell:
    """The Diagram ``occlusion_cell`` of a scenario's cell with a layout's cameras.

    ``depth_source``: ``"render"`` (RgbdSensors render the posed geometry) or
    ``"recorded"`` (the depth images are inputs). ``meshcat``: a Meshcat to show
    the cell in (a MeshcatVisualizer under ``/cell``). ``plan``: a Plan whose
    intruders join the cell, whose motions the PathGuard checks (``margin``
    [m], ``threshold`` [m3]) and whose positions over time the station gives
    out as ``plan_positions``; ``plan_source`` names it in errors. The scenario
    and the layout are checked as their files were (check_scenario, check_layout).

    ``separation``: with a plan, its robots run at the speed the hidden space near
    them allows (the module's docstring).
    """
    return OcclusionCell(scenario, layout, depth_source=depth_source, meshcat=meshcat,
                         plan=plan, plan_source=plan_source, margin=margin,
                         threshold=threshold, separation=separation)


def _add_separation(builder, cell, layout, trajectory, labels):
    """A ScaledPlanSource of ``trajectory`` and a SeparationMonitor of its robots in a
    loop (the monitor reads ``labels`` and the station's ``positions``); exports
    their outputs and returns the source."""
    source = ScaledPlanSource.AddToBuilder(builder=builder, trajectory=trajectory,
                                           inspector=cell.scene_graph.model_inspector())
    monitor = SeparationMonitor.AddToBuilder(
        builder=builder, cell=cell, layout=layout, robots=source.robots, labels=labels,
        positions=None, nominal_speed=source.nominal_speed_output_port(),
        robot_points=source.robot_points)
    builder.ConnectInput("positions", monitor.positions_input_port())
    builder.Connect(monitor.speed_scale_output_port(), source.speed_scale_input_port())
    for port in (monitor.speed_scale_output_port(), monitor.nearest_hidden_output_port(),
                 source.plan_clock_output_port(), source.motion_runs_output_port()):
        builder.ExportOutput(port, port.get_name())
    return source


def _check_intruder_names(scenario, plan, plan_source):
    taken = {d.add_model.name for d in scenario.directives if d.add_model is not None}
    for i, intruder in enumerate(plan.intruders):
        if intruder.name in taken:
            raise InputError(plan_source, f"intruders[{i}].name",
                             f"'{intruder.name}' is taken by a model of the cell or plan")
        taken.add(intruder.name)
