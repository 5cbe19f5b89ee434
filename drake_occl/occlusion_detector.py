"""OcclusionDetector: Algorithm 1 as a Drake system, for installed cameras.

The detector takes each camera's depth image, pools it to detection resolution
(min-pooling) and classifies the work space's voxels. The cameras do not move,
so the voxel projection (and with it the out-of-sight set) is computed once at
construction. The labels are a cache entry that depends on the depth inputs
only; Drake refreshes it whenever the scene may have changed (a new time, new
positions), and the detector then updates event-driven: only the voxels on the
rays of pixels whose depth changed since the last frame are revisited, and a
frame with no changed pixel costs no classification at all.
"""

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageDepth32F

from drake_occl.coverage import CoverageCalculator
from drake_occl.occlusion_kernel import FixedCameraClassifier


class OcclusionDetector(LeafSystem):
    """Classifies voxels as covered, occluded or out of sight from depth images.

    .. pydrake_system::

        name: OcclusionDetector
        input_ports:
        - depth_image_<camera name> (one per camera)
        output_ports:
        - labels
        - statistics

    Input ``depth_image_<name>``: ImageDepth32F, rendered size or detection size.
    Output ``labels``: (grid.count,) uint8 array (OUT_OF_SIGHT, OCCLUDED, COVERED).
    Output ``statistics``: [covered, occluded, out_of_sight, uncovered] in m3, the
    uncovered percentage, then the covered ratio of each critical region over its
    whole volume (the detector does not know what fills it; ``detect`` counts the
    free space only).

    ``classify_count`` counts the frames that changed some label input (the first
    frame included), which shows the caching at work.
    """

    def __init__(self, grid, camera_model, cameras, critical_regions=(), tolerance=None):
        """``cameras``: (name, X_WC) pairs; ``critical_regions``: with name, min, max;
        ``tolerance``: the covered test's depth slack [m], half a voxel by default."""
        super().__init__()
        self.grid = grid
        self.camera_model = camera_model
        self.camera_names = [name for name, _ in cameras]
        tolerance = 0.5 * grid.size if tolerance is None else tolerance
        self._classifier = FixedCameraClassifier(
            grid, camera_model, [X for _, X in cameras], tolerance)
        self._coverage = CoverageCalculator(grid, critical_regions)

        self._depth_ports = [
            self.DeclareAbstractInputPort(f"depth_image_{name}", Value(ImageDepth32F()))
            for name in self.camera_names]
        self._labels_cache = self.DeclareCacheEntry(
            "voxel labels",
            ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(0, np.uint8)),
                          calc=self._calc_labels),
            prerequisites_of_calc={port.ticket() for port in self._depth_ports})
        self._labels_port = self.DeclareAbstractOutputPort(
            "labels", lambda: AbstractValue.Make(np.zeros(0, np.uint8)), self._calc_labels_output,
            prerequisites_of_calc={self._labels_cache.ticket()})
        num_stats = 5 + len(self._coverage.region_names)
        self._statistics_port = self.DeclareVectorOutputPort(
            "statistics", BasicVector(num_stats), self._calc_statistics,
            prerequisites_of_calc={self._labels_cache.ticket()})
        self.classify_count = 0
        # The labels of the last frame the classifier saw. The classifier's state
        # follows the frames it is given in order, whichever context they come from.
        self._last_labels = None

    @property
    def out_of_sight(self) -> np.ndarray:
        """(grid.count,) bool: the voxels no camera's frustum holds (fixed)."""
        return self._classifier.out_of_sight

    @property
    def region_names(self) -> list[str]:
        return self._coverage.region_names

    def depth_image_input_port(self, index):
        return self._depth_ports[index]

    def labels_output_port(self):
        return self._labels_port

    def statistics_output_port(self):
        return self._statistics_port

    def _calc_labels(self, context, value):
        depths = [self.camera_model.pool(port.Eval(context).data) for port in self._depth_ports]
        labels = self._classifier.update(depths)
        if self._last_labels is None or self._classifier.changed_pixels:
            self.classify_count += 1
            self._last_labels = labels.copy()
        value.set_value(self._last_labels)

    def _labels(self, context):
        return self._labels_cache.Eval(context)

    def _calc_labels_output(self, context, value):
        value.set_value(self._labels(context))

    def _calc_statistics(self, context, output):
        output.SetFromVector(self._coverage.stats(self._labels(context)).as_vector())
