"""Algorithm 1: classify voxels as covered, occluded or out of sight.

A voxel is ``OUT_OF_SIGHT`` when no camera's frustum holds its centre,
``COVERED`` when some camera holds it and it lies in front of the surface that
camera measured along its ray, and ``OCCLUDED`` otherwise (DESIGN section 4).
Two forms share the depth semantics of :func:`depth_thresholds`:

- :func:`classify_voxels` for cameras that move between calls (the optimizer):
  projection and comparison fused in one compiled pass, nothing stored;
- :class:`FixedCameraClassifier` for installed cameras: the projection of every
  voxel (pixel and optical depth) is computed once, each frame only compares.

Optical depths are compared in float32, the precision of Drake's depth images,
so that both forms give identical labels. The loops are compiled with numba and
run in parallel over voxel slices.
"""

import numba
import numpy as np

OUT_OF_SIGHT = np.uint8(0)
OCCLUDED = np.uint8(1)
COVERED = np.uint8(2)


def depth_thresholds(depth, model, tolerance) -> np.ndarray:
    """Per pixel, the optical depth up to which a voxel centre counts as covered.

    ``depth``: (height, width) float, the pooled depth matrix [m]. A finite
    measurement ``d`` in ``[z_near, z_far]`` gives ``d + tolerance``; ``+inf`` or a
    value beyond ``z_far`` (nothing seen up to the range) gives ``+inf``; ``0``,
    NaN or a value below ``z_near`` (no measurement) gives ``-inf``, so that
    nothing along that ray counts as covered. Returns (height * width,) float32.
    """
    d = np.asarray(depth, dtype=np.float32).reshape(-1)
    with np.errstate(invalid="ignore"):
        thresholds = np.where(d > model.z_far, np.inf, d + np.float32(tolerance))
        thresholds = np.where((d >= model.z_near) & ~np.isnan(d), thresholds, -np.inf)
    return thresholds.astype(np.float32)


def camera_arrays(X_WCs):
    """(M, 3, 3) R_CW and (M, 3) p_CW (world origin in C) of M camera poses X_WC."""
    R_CW = np.array([X.rotation().inverse().matrix() for X in X_WCs], dtype=np.float64)
    p_CW = np.array([X.inverse().translation() for X in X_WCs], dtype=np.float64)
    return R_CW.reshape(-1, 3, 3), p_CW.reshape(-1, 3)


def _intrinsics(model):
    return (model.fx, model.fy, model.cx, model.cy, model.width, model.height,
            model.z_near, model.z_far)


def classify_voxels(grid, model, X_WCs, depths, tolerance) -> np.ndarray:
    """Labels of every voxel seen by cameras at X_WCs with pooled ``depths``.

    ``depths``: M arrays (height, width) float32, one per camera. Returns
    (grid.count,) uint8 labels. Cost: O(voxels x cameras), no stored projection.
    """
    R_CW, p_CW = camera_arrays(X_WCs)
    thresholds = np.stack([depth_thresholds(d, model, tolerance) for d in depths])
    labels = np.empty(grid.count, dtype=np.uint8)
    _classify_fused(*grid.axes, R_CW, p_CW, *_intrinsics(model), thresholds, labels)
    return labels


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _classify_fused(xs, ys, zs, R_CW, p_CW, fx, fy, cx, cy, width, height, z_near, z_far,
                    thresholds, labels):
    nx, ny, nz, m = xs.size, ys.size, zs.size, R_CW.shape[0]
    for ix in numba.prange(nx):
        for iy in range(ny):
            base = (ix * ny + iy) * nz
            for iz in range(nz):
                label = OUT_OF_SIGHT
                for c in range(m):
                    R = R_CW[c]
                    z = R[2, 0] * xs[ix] + R[2, 1] * ys[iy] + R[2, 2] * zs[iz] + p_CW[c, 2]
                    if z < z_near or z > z_far:
                        continue
                    x = R[0, 0] * xs[ix] + R[0, 1] * ys[iy] + R[0, 2] * zs[iz] + p_CW[c, 0]
                    u = fx * x / z + cx
                    if u < 0.0 or u >= width:
                        continue
                    y = R[1, 0] * xs[ix] + R[1, 1] * ys[iy] + R[1, 2] * zs[iz] + p_CW[c, 1]
                    v = fy * y / z + cy
                    if v < 0.0 or v >= height:
                        continue
                    label = OCCLUDED
                    if np.float32(z) <= thresholds[c, int(v) * width + int(u)]:
                        label = COVERED
                        break
                labels[base + iz] = label


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _project(xs, ys, zs, R, p, fx, fy, cx, cy, width, height, z_near, z_far, pixels, depths):
    """One camera: pixel index (-1 outside the frustum) and optical depth per voxel."""
    nx, ny, nz = xs.size, ys.size, zs.size
    for ix in numba.prange(nx):
        for iy in range(ny):
            base = (ix * ny + iy) * nz
            for iz in range(nz):
                i = base + iz
                z = R[2, 0] * xs[ix] + R[2, 1] * ys[iy] + R[2, 2] * zs[iz] + p[2]
                depths[i] = z
                pixels[i] = -1
                if z < z_near or z > z_far:
                    continue
                x = R[0, 0] * xs[ix] + R[0, 1] * ys[iy] + R[0, 2] * zs[iz] + p[0]
                u = fx * x / z + cx
                if u < 0.0 or u >= width:
                    continue
                y = R[1, 0] * xs[ix] + R[1, 1] * ys[iy] + R[1, 2] * zs[iz] + p[1]
                v = fy * y / z + cy
                if v < 0.0 or v >= height:
                    continue
                pixels[i] = int(v) * width + int(u)


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _classify_projected(pixels, depths, thresholds, labels):
    m, n = pixels.shape
    for i in numba.prange(n):
        label = OUT_OF_SIGHT
        for c in range(m):
            p = pixels[c, i]
            if p < 0:
                continue
            label = OCCLUDED
            if depths[c, i] <= thresholds[c, p]:
                label = COVERED
                break
        labels[i] = label


class FixedCameraClassifier:
    """Algorithm 1 for cameras that stay put: project once, compare per frame.

    Holds, per camera, (count,) int32 pixel indices (-1: outside the frustum) and
    (count,) float32 optical depths, i.e. 8 bytes per voxel and camera.
    """

    def __init__(self, grid, model, X_WCs, tolerance):
        self.grid = grid
        self.model = model
        self.tolerance = float(tolerance)
        R_CW, p_CW = camera_arrays(X_WCs)
        m = len(R_CW)
        self.pixels = np.empty((m, grid.count), dtype=np.int32)
        self.depths = np.empty((m, grid.count), dtype=np.float32)
        for c in range(m):
            _project(*grid.axes, R_CW[c], p_CW[c], *_intrinsics(model),
                     self.pixels[c], self.depths[c])
        self.out_of_sight = ~np.any(self.pixels >= 0, axis=0)

    @property
    def num_cameras(self) -> int:
        return self.pixels.shape[0]

    def classify(self, depths) -> np.ndarray:
        """(count,) uint8 labels for M pooled depth matrices (height, width)."""
        if len(depths) != self.num_cameras:
            raise ValueError(f"expected {self.num_cameras} depth images, got {len(depths)}")
        thresholds = np.stack([depth_thresholds(d, self.model, self.tolerance) for d in depths])
        labels = np.empty(self.grid.count, dtype=np.uint8)
        _classify_projected(self.pixels, self.depths, thresholds, labels)
        return labels
