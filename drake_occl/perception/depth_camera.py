"""The depth sensor model at detection resolution, its depth error, and pooling images.

Detection works on a low-resolution depth matrix (116x87 for a 640x480 D435 in
the paper). Each low-resolution pixel holds the minimum of the rendered pixels it
spans (min-pooling keeps the nearest surface: the conservative choice for a
safety system). Pixel blocks are fixed by the image sizes: low-resolution column
``j`` spans the rendered columns ``floor(j W / w)`` to ``ceil((j + 1) W / w) - 1``,
so a ray that falls in low-resolution pixel ``j`` always falls in one of them.

A sensor's depth error (:class:`DepthError`) narrows what counts as covered: a
voxel must lie in front of the measured surface by the error's margin
(docs/design.md, section 4).
"""

import dataclasses
from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import NDArray
from pydrake.systems.sensors import CameraConfig, ImageDepth32F

from drake_occl.config.sensor_catalog import STEREO, SensorSpec

# How many standard deviations of the depth error a voxel must lie in front of the
# measured surface to count as covered (docs/design.md, section 4): at 2, a surface
# measured with a Gaussian error hides a voxel counted covered in about 2 % of frames.
NOISE_SIGMAS = 2.0


@dataclasses.dataclass(frozen=True)
class DepthError:
    """A sensor's depth error at measured depth ``d`` [m]: a random part of standard
    deviation ``sigma_m + sigma_per_m2 d^2`` (time of flight: constant; stereo: the
    square of the distance) and a systematic part of at most ``bias_m + bias_fraction d``.

    All zero (the default): a perfect sensor, today's covered test exactly.
    """

    sigma_m: float = 0.0
    sigma_per_m2: float = 0.0
    bias_m: float = 0.0
    bias_fraction: float = 0.0

    @classmethod
    def of_sensor(cls, spec: SensorSpec) -> "DepthError":
        """A catalog entry's error figures as a DepthError: stereo sigma = k z^2 with
        k = rms_pct / 100 / at_m; time of flight sigma = sigma_mm, bias as stated."""
        e = spec.depth_error
        if e is None:
            raise ValueError(f"{spec.model}: no published depth error")
        if spec.technology in STEREO:
            return cls(sigma_per_m2=e.rms_pct / 100 / e.at_m)  # type: ignore[operator]
        return cls(sigma_m=e.sigma_mm / 1000,  # type: ignore[operator]
                   bias_m=(e.bias_mm or 0.0) / 1000,
                   bias_fraction=(e.bias_pct or 0.0) / 100)

    def margin_coefficients(self, n_sigma: float = NOISE_SIGMAS) -> tuple[float, float, float]:
        """(c0 [m], c1, c2 [1/m]) of the covered margin ``c0 + c1 d + c2 d^2`` [m]:
        ``n_sigma`` standard deviations plus the systematic bound."""
        return (n_sigma * self.sigma_m + self.bias_m, self.bias_fraction,
                n_sigma * self.sigma_per_m2)


@dataclasses.dataclass(frozen=True)
class DepthCameraModel:
    """A pinhole depth camera at detection resolution.

    A point at (x, y, z) in the camera frame (z along the optical axis) falls in
    pixel ``(floor(fx x / z + cx), floor(fy y / z + cy))`` when that lies inside
    ``width`` x ``height``; it is in the frustum when also ``z_near <= z <= z_far``.
    ``cx, cy`` are in pixel-edge coordinates (0 is the image's left edge).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    z_near: float
    z_far: float
    rendered_width: int
    rendered_height: int
    # (c0 [m], c1, c2 [1/m]): a voxel counts as covered only when it lies at least
    # c0 + c1 d + c2 d^2 in front of the measured depth d (DepthError; 0: none).
    margin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_camera_config(cls, config: CameraConfig, downsample: Sequence[int],
                           error: DepthError | None = None) -> "DepthCameraModel":
        """The model of a Drake ``CameraConfig`` pooled to ``downsample`` = [w, h];
        ``error``: the sensor's depth error (None: a perfect sensor), whose margin
        takes NOISE_SIGMAS standard deviations."""
        _, depth_camera = config.MakeCameras()
        intrinsics = depth_camera.core().intrinsics()
        depth_range = depth_camera.depth_range()
        W, H = intrinsics.width(), intrinsics.height()
        w, h = int(downsample[0]), int(downsample[1])
        sx, sy = w / W, h / H
        # Drake's principal point is in pixel-centre coordinates: shift by half a pixel.
        return cls(
            width=w, height=h,
            fx=intrinsics.focal_x() * sx, fy=intrinsics.focal_y() * sy,
            cx=(intrinsics.center_x() + 0.5) * sx, cy=(intrinsics.center_y() + 0.5) * sy,
            z_near=depth_range.min_depth(), z_far=depth_range.max_depth(),
            rendered_width=W, rendered_height=H,
            margin=(error or DepthError()).margin_coefficients())

    @property
    def pixels(self) -> int:
        """Pixels at detection resolution."""
        return self.width * self.height

    def pool(self, depth: np.ndarray) -> np.ndarray:
        """Min-pools a rendered depth image to (height, width) float32.

        ``depth``: (rendered_height, rendered_width) or (.., .., 1) float, metres
        along the optical axis. NaN (no measurement) becomes 0 first, so that
        a block with any missing pixel reports no measurement.
        """
        depth = np.asarray(depth, dtype=np.float32)
        if depth.ndim == 3:
            depth = depth[:, :, 0]
        if depth.shape == (self.height, self.width):
            return np.where(np.isnan(depth), np.float32(0.0), depth)
        if depth.shape != (self.rendered_height, self.rendered_width):
            raise ValueError(
                f"depth image is {depth.shape[1]}x{depth.shape[0]}, expected "
                f"{self.rendered_width}x{self.rendered_height} or {self.width}x{self.height}")
        pooled = np.empty((self.height, self.width), dtype=np.float32)
        _min_pool(depth, pooled)
        return pooled


def depth_image(depth: NDArray[np.float32]) -> ImageDepth32F:
    """A Drake depth image holding ``depth`` (height, width) [m], for a depth image
    input port (recorded or made-up frames)."""
    image = ImageDepth32F(depth.shape[1], depth.shape[0])
    image.mutable_data[:, :, 0] = depth
    return image


@numba.njit(cache=True, boundscheck=False)
def _min_pool(depth, pooled):
    """Min over each low-resolution pixel's block of rendered pixels (blocks may
    share an edge pixel), NaN counted as 0: per row of blocks, the min of its rendered
    rows first (a loop along contiguous memory), then of each block's columns. One
    thread: callers render in parallel processes already."""
    H, W = depth.shape
    h, w = pooled.shape
    rows = np.empty(W, np.float32)
    for v in range(h):
        rows[:] = np.inf
        for r in range((v * H) // h, -((-(v + 1) * H) // h)):
            for c in range(W):
                d = depth[r, c]
                d = np.float32(0.0) if d != d else d  # NaN: no measurement
                rows[c] = min(rows[c], d)
        for u in range(w):
            least = np.float32(np.inf)
            for c in range((u * W) // w, -((-(u + 1) * W) // w)):
                least = min(least, rows[c])
            pooled[v, u] = least
