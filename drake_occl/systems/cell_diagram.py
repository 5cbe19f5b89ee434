"""The work cell in a Drake Diagram: plant, scene graph and depth cameras.

:func:`add_cell` adds a scenario's cell to a ``DiagramBuilder``: its directives
in a ``MultibodyPlant``, one ``RgbdSensor`` per camera (added by Drake's
``ApplyCameraConfig`` from its sensor's ``CameraConfig``, the scenario's camera or a
catalog sensor (perception/scenario_sensors.py), rendered by ``RenderEngineVtk``) and a
collision-only floor slab for pose checks. :func:`build_cell_diagram` builds
the evaluator's renderer on it: one diagram per process, cameras moved with
``RgbdSensor.SetX_PB`` and robots posed through the plant's positions, both in
a context (:class:`CellDiagram`). The deployed cell (``station``) adds a
detector to a kinematic cell (docs/design.md, section 2).
"""

import copy
import dataclasses
from collections.abc import Sequence

import numpy as np
from pydrake.common.schema import Transform
from pydrake.geometry import RenderEngineVtkParams, SceneGraph
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import (
    ModelDirective,
    ModelDirectives,
    Parser,
    ProcessModelDirectives,
)
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    MultibodyPlant,
)
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, InputPort
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.systems.sensors import ApplyCameraConfig, CameraConfig, RgbdSensor

from drake_occl.assets.mesh_conversion import check_visible_geometry
from drake_occl.assets.model_packages import add_model_packages
from drake_occl.assets.poses import robot_names
from drake_occl.assets.self_collision import add_floor
from drake_occl.common import parser_warnings
from drake_occl.common.errors import InputError
from drake_occl.common.yaml_files import first_line
from drake_occl.config.scenario import Scenario
from drake_occl.perception.depth_camera import DepthCameraModel
from drake_occl.perception.scenario_sensors import Sensor, scenario_sensor

# The LCM that publishes nothing: the cameras' images stay in the diagram.
_NO_LCM = "memq://null"
# A sensor's far clipping plane lies this factor past its depth range (Drake's
# CameraConfig default lies at 500 m): geometry beyond the range reads "too far"
# whatever it is, and VTK then does not rasterize it.
FAR_CLIPPING = 1.01


@dataclasses.dataclass
class CellSystems:
    """What :func:`add_cell` put into a builder.

    Attributes:
        scenario: the Scenario it was made from.
        plant, scene_graph: the Drake systems (named ``plant``, ``scene_graph``; a
            kinematic cell's plant is not in the diagram).
        sensors: the ``RgbdSensor`` of each camera, in order, named
            ``sensor_name(camera)``.
        camera_names: their names.
        camera_model: the scenario camera's DepthCameraModel at detection resolution.
        camera_models: each camera's (its sensor's), in order.
        robots: names of the model instances that are robots: positions, all within
            finite joint limits (a free-floating intruder is not one).
        positions_input: in a kinematic cell, the input port of the plant's
            positions that pose the geometry (None otherwise).
        X_BD: the pose of each sensor's depth frame D in its body frame B.
    """

    scenario: Scenario
    plant: MultibodyPlant
    scene_graph: SceneGraph
    sensors: list[RgbdSensor]
    camera_names: list[str]
    camera_model: DepthCameraModel
    camera_models: list[DepthCameraModel]
    robots: list[str]
    positions_input: InputPort | None
    X_BD: RigidTransform

    def set_default_camera_poses(self, X_WDs: Sequence[RigidTransform]) -> None:
        """Mounts the cameras for good: each new context starts with these poses."""
        for sensor, X_WD in zip(self.sensors, X_WDs, strict=True):
            sensor.set_default_X_PB(X_WD @ self.X_BD.inverse())


def sensor_name(camera_name: str) -> str:
    """The builder's name for a camera's RgbdSensor, as ``ApplyCameraConfig`` names it:
    prefixed, so that no camera name ("occlusion_detector", "plant") takes the name
    of another system of the diagram."""
    return f"rgbd_sensor_{camera_name}"


@parser_warnings.summarized()
def add_cell(builder: DiagramBuilder, scenario: Scenario, camera_names: Sequence[str], *,
             extra_directives: Sequence[ModelDirective] = (), kinematic: bool = False,
             sensors: Sequence[Sensor] | None = None) -> CellSystems:
    """Adds a scenario's cell with one depth camera per name to ``builder``.

    ``sensors``: the Sensor of each camera (None: every one the scenario's camera).
    ``extra_directives`` add models beyond the scenario's (intruders). A
    ``kinematic`` cell has no dynamics: the plant's positions come in through
    ``positions_input`` (``MultibodyPositionToGeometryPose``) instead of the
    plant's context.
    """
    if kinematic:
        # The plant stays out of the diagram: it has no dynamics to integrate here,
        # only the geometry that to_pose poses from the positions.
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant = MultibodyPlant(0.0)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    parser = Parser(plant)
    add_model_packages(parser.package_map(), scenario.package_xmls, scenario.package_paths)
    try:
        ProcessModelDirectives(
            ModelDirectives(directives=[*scenario.directives, *extra_directives]), plant, parser)
    except Exception as error:
        raise InputError(scenario.source, "directives", first_line(error)) from None
    add_floor(plant)
    plant.Finalize()
    check_visible_geometry(plant, scene_graph.model_inspector(), scenario.source)
    check_robots_welded(plant, scenario.directives, scenario.source)
    positions_input = None
    if kinematic:
        to_pose = builder.AddNamedSystem("to_pose", MultibodyPositionToGeometryPose(plant))
        builder.Connect(to_pose.get_output_port(),
                        scene_graph.get_source_pose_port(plant.get_source_id()))
        positions_input = to_pose.get_input_port()

    if camera_names:
        _check_renderer(scenario)
    own = scenario_sensor(scenario)
    sensors = [own] * len(camera_names) if sensors is None else list(sensors)
    if len(sensors) != len(camera_names):
        raise ValueError(f"expected {len(camera_names)} sensors, got {len(sensors)}")
    rgbd = [add_sensor(builder, sensor.camera, name, plant, scene_graph)
            for name, sensor in zip(camera_names, sensors)]
    return CellSystems(
        scenario=scenario, plant=plant, scene_graph=scene_graph, sensors=rgbd,
        camera_names=list(camera_names), camera_model=own.model,
        camera_models=[sensor.model for sensor in sensors],
        robots=robot_names(plant), positions_input=positions_input,
        X_BD=scenario.camera.X_BD.GetDeterministicValue())


class CellDiagram:
    """A built cell diagram and the systems in it (the attributes of CellSystems).

    Attributes:
        diagram: the built Diagram.
        plant, scene_graph, sensors, camera_names, camera_model, camera_models, robots,
        scenario:
            as in CellSystems.
    """

    def __init__(self, cell: CellSystems, diagram: Diagram) -> None:
        """``cell``: the CellSystems that ``diagram`` was built with."""
        self.cell = cell
        self.diagram = diagram
        self.scenario = cell.scenario
        self.plant = cell.plant
        self.scene_graph = cell.scene_graph
        self.sensors = cell.sensors
        self.camera_names = cell.camera_names
        self.camera_model = cell.camera_model
        self.camera_models = cell.camera_models
        self.robots = cell.robots

    def create_context(self) -> Context:
        """A new root context of the diagram, robots at their default positions."""
        return self.diagram.CreateDefaultContext()

    def plant_context(self, context: Context) -> Context:
        """The plant's (mutable) context in the diagram's ``context``."""
        return self.plant.GetMyMutableContextFromRoot(context)

    def set_camera_poses(self, context: Context, X_WDs: Sequence[RigidTransform]) -> None:
        """Moves each camera's depth frame D to X_WD (one pose per sensor)."""
        if len(X_WDs) != len(self.sensors):
            raise ValueError(f"expected {len(self.sensors)} camera poses, got {len(X_WDs)}")
        for sensor, X_WD in zip(self.sensors, X_WDs):
            sensor.SetX_PB(sensor.GetMyMutableContextFromRoot(context),
                           X_WD @ self.cell.X_BD.inverse())

    def set_positions(self, context: Context, q: np.ndarray) -> None:
        """Poses every robot: ``q`` is the plant's full position vector."""
        self.plant.SetPositions(self.plant_context(context), q)

    def render_depth(self, context: Context, index: int) -> np.ndarray:
        """(rendered_height, rendered_width) float32 depth image of camera ``index`` [m]."""
        sensor = self.sensors[index]
        image = sensor.depth_image_32F_output_port().Eval(sensor.GetMyContextFromRoot(context))
        return image.data[:, :, 0]

    def pooled_depths(self, context: Context) -> list[np.ndarray]:
        """Every camera's depth matrix at detection resolution: (height, width) float32."""
        return [model.pool(self.render_depth(context, i))
                for i, model in enumerate(self.camera_models)]


def build_cell_diagram(scenario: Scenario, camera_names: Sequence[str],
                       sensors: Sequence[Sensor] | None = None) -> CellDiagram:
    """The built Diagram of a scenario's cell with one depth camera per name (of
    ``sensors``, as in :func:`add_cell`), whose robots are posed in the plant's
    context (the evaluator's renderer)."""
    builder = DiagramBuilder()
    cell = add_cell(builder, scenario, camera_names, sensors=sensors)
    return CellDiagram(cell, builder.Build())


def check_robots_welded(plant: MultibodyPlant, directives: Sequence[ModelDirective],
                        source: object) -> None:
    """Raises InputError for a model of the scenario with joints whose base floats
    free (no ``add_weld``): its joints would move a free body, and a URDF's
    ``world`` link, which would have welded it, is dropped (urdf_normalization)."""
    floating = {plant.get_body(b).model_instance(): plant.get_body(b)
                for b in plant.GetFloatingBaseBodies()}
    for i, directive in enumerate(directives):
        if directive.add_model is None:
            continue
        name = directive.add_model.name
        instance = plant.GetModelInstanceByName(name)
        base = floating.get(instance)
        if base is not None and plant.num_positions(instance) > 7:
            raise InputError(source, f"directives[{i}].add_model", f"model '{name}' has joints "
                             f"but its base '{base.name()}' is welded to nothing: add "
                             f"`- add_weld: {{parent: world, child: {name}::{base.name()}}}`")


def add_sensor(builder: DiagramBuilder, camera: CameraConfig, camera_name: str,
               plant: MultibodyPlant, scene_graph: SceneGraph,
               X_WB: RigidTransform | None = None) -> RgbdSensor:
    """Adds one camera's ``RgbdSensor`` (named ``sensor_name(camera_name)``) by Drake's
    ``ApplyCameraConfig`` from a sensor's ``camera`` config, its body frame
    B at ``X_WB`` in the world (the identity by default: poses are set later), no
    LCM publishing; returns it. The first camera adds the renderer to ``scene_graph``.
    The far clipping plane is put at FAR_CLIPPING times the depth range where it lies
    farther (the color image, if any, ends there too): on a 3-cell line that took 15 %
    off a culled depth image (25 % with every body shown), 8-12 % in the default cell,
    and a surface's depth moves by at most a float32 ulp."""
    config = copy.copy(camera)
    config.clipping_far = min(config.clipping_far, FAR_CLIPPING * config.z_far)
    config.name = camera_name
    config.depth = True
    config.output_delay = 0.0  # a plain RgbdSensor: the detector samples at its own rate
    config.X_PB = Transform(X_WB if X_WB is not None else RigidTransform())
    ApplyCameraConfig(config=config, builder=builder, plant=plant, scene_graph=scene_graph,
                      lcm=DrakeLcm(_NO_LCM))
    return builder.GetSubsystemByName(sensor_name(camera_name))


def _check_renderer(scenario):
    """Refuses a renderer other than VTK (the only one the geometry tests cover)."""
    params = scenario.camera.renderer_class
    if isinstance(params, str):
        if params not in ("", "RenderEngineVtk"):
            raise InputError(scenario.source, "camera.renderer_class",
                             f"only RenderEngineVtk is supported, got '{params}'")
    elif not isinstance(params, RenderEngineVtkParams):
        raise InputError(scenario.source, "camera.renderer_class",
                         f"only RenderEngineVtk is supported, got {type(params).__name__}")
