"""OcclusionDetector: Algorithm 1 as a Drake system, for installed cameras.

The detector takes each camera's depth image, pools it to detection resolution
(min-pooling) and classifies the work space's voxels (docs/design.md, section 4).
The cameras do not move, so the voxel projection (and with it the out-of-sight
set) is computed once at construction and shared by every context. What a
stream of frames changes lives in the Context, as abstract state: the last
frame's depth thresholds, covered ray prefixes and cover counts, and the
labels. An unrestricted update event at the camera rate (at initialization,
then every frame period, and when forced) reads the depth inputs and updates
the state event-driven: only the voxels on the rays of pixels whose depth
changed since the last frame are revisited. Two contexts of one diagram never
see each other's labels.
"""

import threading
from collections.abc import Mapping, Sequence

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.math import RigidTransform
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.sensors import ImageDepth32F, RgbdSensor

from drake_occl.config.layout import Layout, camera_transform
from drake_occl.config.layout_fit import check_layout
from drake_occl.config.scenario import CriticalRegion, Scenario, check_scenario
from drake_occl.perception.coverage import CoverageCalculator
from drake_occl.perception.depth_camera import DepthCameraModel
from drake_occl.perception.fixed_camera_classifier import FixedCameraClassifier, FrameState
from drake_occl.perception.occlusion_kernel import OCCLUDED, OUT_OF_SIGHT, Models, per_camera
from drake_occl.perception.scenario_sensors import layout_sensors
from drake_occl.perception.voxel_grid import VoxelGrid


class DetectorState:
    """The detector's abstract state in one context.

    ``frame``: the classifier's FrameState of the stream this state stands in (shared
    with other copies of it, so it may have moved on: read the labels, not it), and
    ``frames_taken``: how many frames that stream had taken when this state was made;
    ``labels``: (grid.count,) uint8, the published labels, read-only, replaced (never
    written) when a frame changes them; ``frames_classified``: how many frames
    changed some depth threshold (the first included), which shows the event-driven
    updates at work.

    A copy shares the FrameState (tens of MB) instead of copying it, since Drake
    copies the whole state two or three times for each update event: the copy that
    takes the next frame advances the stream in place, and a copy left behind (its
    ``frames_taken`` no longer the stream's) starts a stream of its own, with a full
    classification, at its next frame (:meth:`stream`).
    """

    def __init__(self, labels: np.ndarray) -> None:
        self.frame = FrameState()
        self.frames_taken = 0
        self.labels = labels
        self.frames_classified = 0

    def __deepcopy__(self, memo):
        # The published labels are read-only and never written, and the stream
        # is advanced only by the copy that stands where it does: share both.
        other = DetectorState(self.labels)
        other.frame, other.frames_taken = self.frame, self.frames_taken
        other.frames_classified = self.frames_classified
        return other

    def stream(self) -> FrameState:
        """The FrameState this state's next frame advances: the shared one while it
        stands where this state does, else (a copy took a frame since, an update of it
        raised, or none was taken yet) a new one of this state's own."""
        if self.frame.empty or self.frame.frames != self.frames_taken:
            self.frame = FrameState()
        return self.frame


class OcclusionDetector(LeafSystem):
    """Classifies voxels as covered, occluded or out of sight from depth images.

    .. pydrake_system::

        name: OcclusionDetector
        input_ports:
        - <camera>.depth_image (one per camera)
        output_ports:
        - labels
        - coverage
        - statistics

    Input ``<camera>.depth_image``: ImageDepth32F, rendered size or detection size.
    Output ``labels``: (grid.count,) uint8 array (OUT_OF_SIGHT, OCCLUDED, COVERED);
    before the first frame every voxel in some frustum is OCCLUDED (nothing
    measured yet). Output ``coverage``: the labels' CoverageStats, by name (volumes
    by label, the uncovered percentage, each critical region's covered ratio).
    Output ``statistics``, the same as a vector: [covered, occluded, out_of_sight,
    uncovered] in m3, the uncovered percentage, then the covered ratio of each
    critical region over its whole volume (the detector does not know what fills
    it; ``detect`` counts the free space only).
    """

    def __init__(self, grid: VoxelGrid, camera_model: Models,
                 cameras: Sequence[tuple[str, RigidTransform]],
                 critical_regions: Sequence[CriticalRegion] = (), fps: float = 10.0,
                 tolerance: float | None = None) -> None:
        """``camera_model``: the cameras' sensor model, or one per camera;
        ``cameras``: (name, X_WC) pairs; ``critical_regions``: with name, min, max;
        ``fps``: frames per second the detector classifies; ``tolerance``: the
        covered test's depth slack [m], half a voxel by default."""
        super().__init__()
        self._grid = grid
        self._camera_models = tuple(per_camera(camera_model, len(cameras)))
        self._camera_names = tuple(name for name, _ in cameras)
        self._period = 1.0 / fps
        tolerance = 0.5 * grid.size if tolerance is None else tolerance
        self._classifier = FixedCameraClassifier(
            grid, self._camera_models, [X for _, X in cameras], tolerance)
        self._coverage = CoverageCalculator(grid, critical_regions)
        # One frame at a time, so that two contexts sharing a stream (DetectorState)
        # never both find it standing where they do.
        self._streams = threading.Lock()

        self._depth_ports = [
            self.DeclareAbstractInputPort(f"{name}.depth_image", Value(ImageDepth32F()))
            for name in self._camera_names]
        unmeasured = np.where(self.out_of_sight, OUT_OF_SIGHT, OCCLUDED).astype(np.uint8)
        unmeasured.flags.writeable = False
        self._state = self.DeclareAbstractState(AbstractValue.Make(DetectorState(unmeasured)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._on_frame)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, self._period, self._on_frame)
        self.DeclareForcedUnrestrictedUpdateEvent(self._on_frame)
        state_ticket = {self.abstract_state_ticket(self._state)}
        self._labels_port = self.DeclareAbstractOutputPort(
            "labels", lambda: AbstractValue.Make(np.zeros(0, np.uint8)), self._calc_labels,
            prerequisites_of_calc=state_ticket)
        self._coverage_port = self.DeclareAbstractOutputPort(
            "coverage", lambda: AbstractValue.Make(self._coverage.stats(unmeasured)),
            self._calc_coverage, prerequisites_of_calc=state_ticket)
        num_stats = 5 + len(self._coverage.region_names)
        self._statistics_port = self.DeclareVectorOutputPort(
            "statistics", BasicVector(num_stats), self._calc_statistics,
            prerequisites_of_calc=state_ticket)

    @staticmethod
    def AddToBuilder(*, builder: DiagramBuilder, scenario: Scenario, layout: Layout,
                     sensors: Mapping[str, RgbdSensor | OutputPort] | None = None,
                     name: str = "occlusion_detector") -> "OcclusionDetector":
        """Adds a detector for ``layout``'s cameras, each with its sensor's model
        (perception/scenario_sensors.py), with ``scenario``'s work space, critical regions and
        frame rate to ``builder``; returns it.

        ``sensors``: per camera name, the ``RgbdSensor`` (its ``depth_image_32f``
        output) or the depth image output port wired to ``<camera>.depth_image``;
        a camera left out keeps its input for the caller to connect or export
        (recorded images). The scenario and the layout are checked as their files
        were (check_scenario, check_layout).
        """
        where = "OcclusionDetector.AddToBuilder"
        check_layout(layout, check_scenario(scenario, where), where)
        detector = builder.AddNamedSystem(name, OcclusionDetector(
            VoxelGrid.from_workspace(scenario.workspace),
            [sensor.model for sensor in layout_sensors(scenario, layout)],
            [(c.name, camera_transform(c)) for c in layout.cameras],
            scenario.critical_regions, scenario.camera.fps))
        for camera, sensor in (sensors or {}).items():
            port = (sensor.depth_image_32F_output_port() if isinstance(sensor, RgbdSensor)
                    else sensor)
            builder.Connect(port, detector.GetInputPort(f"{camera}.depth_image"))
        return detector

    @property
    def grid(self) -> VoxelGrid:
        return self._grid

    @property
    def camera_models(self) -> tuple[DepthCameraModel, ...]:
        """Each camera's sensor model at detection resolution, in order."""
        return self._camera_models

    @property
    def camera_names(self) -> tuple[str, ...]:
        return self._camera_names

    @property
    def period(self) -> float:
        """Between two frames it classifies [s]."""
        return self._period

    @property
    def out_of_sight(self) -> np.ndarray:
        """(grid.count,) bool: the voxels no camera's frustum holds (fixed)."""
        return self._classifier.out_of_sight

    @property
    def region_names(self) -> list[str]:
        return self._coverage.region_names

    def depth_image_input_port(self, index: int) -> InputPort:
        return self._depth_ports[index]

    def labels_output_port(self) -> OutputPort:
        return self._labels_port

    def statistics_output_port(self) -> OutputPort:
        return self._statistics_port

    def coverage_output_port(self) -> OutputPort:
        return self._coverage_port

    def state(self, context: Context) -> DetectorState:
        """This context's DetectorState (read it, do not change it)."""
        return context.get_abstract_state(self._state).get_value()

    def _on_frame(self, context, state):
        detector = state.get_mutable_abstract_state(self._state).get_mutable_value()
        depths = [model.pool(port.Eval(context).data)
                  for model, port in zip(self._camera_models, self._depth_ports)]
        with self._streams:
            frame = detector.stream()
            labels = self._classifier.update(depths, frame)
            detector.frames_taken = frame.frames
        if frame.changed_pixels is None or frame.changed_pixels:
            detector.frames_classified += 1
            detector.labels = labels.copy()
            detector.labels.flags.writeable = False

    def _calc_labels(self, context, value):
        value.set_value(self.state(context).labels)

    def _calc_coverage(self, context, value):
        value.set_value(self._coverage.stats(self.state(context).labels))

    def _calc_statistics(self, context, output):
        output.SetFromVector(self._coverage.stats(self.state(context).labels).as_vector())
