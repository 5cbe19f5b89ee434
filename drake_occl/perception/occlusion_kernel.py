"""Algorithm 1: classify voxels as covered, occluded or out of sight.

A voxel is ``OUT_OF_SIGHT`` when no camera's frustum holds its centre,
``COVERED`` when some camera holds it and it lies in front of the surface that
camera measured along its ray, and ``OCCLUDED`` otherwise (docs/design.md, section 4).
Two forms share the depth semantics of :func:`depth_thresholds`:

- :func:`classify_voxels` for cameras that move between calls (the optimizer):
  projection and comparison fused in one compiled pass, nothing stored;
- :class:`FixedCameraClassifier` for installed cameras: the projection of every
  voxel (pixel and optical depth) is computed once, each frame only compares.

Each camera has its own sensor model (``models``: one DepthCameraModel for all, or
one per camera): its intrinsics, its depth range (a voxel nearer than ``z_near`` or
beyond ``z_far`` is outside its frustum) and its depth error's margin.

Optical depths are compared in float32, the precision of Drake's depth images,
rounded up (toward the far side), so that a voxel centre behind a threshold never
rounds onto it: a tie is resolved toward occluded, and comparing the rounded depth
equals comparing the exact one. :func:`classify_voxels_numpy` is the same
Algorithm 1 in plain numpy, with the same float64 operations in the same order
(no fused multiply-add, no fastmath): the compiled forms must equal it bit for
bit. The loops are compiled with numba and run in parallel over voxel slices.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray
from pydrake.math import RigidTransform

from drake_occl.perception.depth_camera import DepthCameraModel
from drake_occl.perception.voxel_grid import VoxelGrid

# M pooled depth matrices (height, width) float32 [m], one per camera.
Depths = Sequence[NDArray[np.float32]]
# The sensor model of every camera, or one per camera.
Models = DepthCameraModel | Sequence[DepthCameraModel]

OUT_OF_SIGHT = np.uint8(0)
OCCLUDED = np.uint8(1)
COVERED = np.uint8(2)


def depth_thresholds(depth: NDArray[np.float32], model: DepthCameraModel,
                     tolerance: float) -> NDArray[np.float32]:
    """Per pixel, the optical depth up to which a voxel centre counts as covered.

    ``depth``: (height, width) float, the pooled depth matrix [m]. A finite
    measurement ``d`` in ``[z_near, z_far]`` gives ``d + tolerance - margin(d)``
    (``model.margin``: the depth error's, 0 for a perfect sensor); ``+inf`` or a
    value beyond ``z_far`` (nothing seen up to the range) gives ``+inf``; ``0``,
    NaN or a value below ``z_near`` (no measurement) gives ``-inf``, so that
    nothing along that ray counts as covered. Returns (height * width,) float32.
    """
    d = np.asarray(depth, dtype=np.float32).reshape(-1)
    d64 = d.astype(np.float64)  # ranges compared in float64, as the compiled update does
    c0, c1, c2 = model.margin
    with np.errstate(invalid="ignore"):
        near = (d + np.float32(tolerance)).astype(np.float64) - (c0 + c1 * d64 + c2 * d64 * d64)
        thresholds = np.where(d64 > model.z_far, np.inf, near)
        thresholds = np.where((d64 >= model.z_near) & ~np.isnan(d), thresholds, -np.inf)
    return thresholds.astype(np.float32)


def camera_arrays(X_WCs: Sequence[RigidTransform],
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(M, 3, 3) R_CW and (M, 3) p_CW (world origin in C) of M camera poses X_WC."""
    R_CW = np.array([X.rotation().inverse().matrix() for X in X_WCs], dtype=np.float64)
    p_CW = np.array([X.inverse().translation() for X in X_WCs], dtype=np.float64)
    return R_CW.reshape(-1, 3, 3), p_CW.reshape(-1, 3)


def per_camera(models: Models, count: int) -> list[DepthCameraModel]:
    """The sensor model of each of ``count`` cameras (one model shared, or one each)."""
    if isinstance(models, DepthCameraModel):
        return [models] * count
    if len(models) != count:
        raise ValueError(f"expected {count} camera models, got {len(models)}")
    return list(models)


def _intrinsics(models):
    """(M, 6) float64 [fx, fy, cx, cy, z_near, z_far] and (M, 2) int64 [width, height]."""
    return (np.array([[m.fx, m.fy, m.cx, m.cy, m.z_near, m.z_far] for m in models],
                     dtype=np.float64).reshape(-1, 6),
            np.array([[m.width, m.height] for m in models], dtype=np.int64).reshape(-1, 2))


def _threshold_rows(depths, models, tolerance):
    """(M, max pixels) float32: each camera's depth_thresholds, padded with -inf."""
    rows = np.full((len(models), max((m.pixels for m in models), default=0)), -np.inf,
                   dtype=np.float32)
    for row, depth, model in zip(rows, depths, models, strict=True):
        row[:model.pixels] = depth_thresholds(depth, model, tolerance)
    return rows


def classify_voxels(grid: VoxelGrid, model: Models, X_WCs: Sequence[RigidTransform],
                    depths: Depths, tolerance: float) -> NDArray[np.uint8]:
    """Labels of every voxel seen by cameras at X_WCs with pooled ``depths``.

    ``model``: the cameras' sensor model, or one per camera; ``depths``: M arrays
    (height, width) float32, one per camera, each of its model's size. Returns
    (grid.count,) uint8 labels. Cost: O(voxels x cameras), no stored projection.
    """
    models = per_camera(model, len(X_WCs))
    R_CW, p_CW = camera_arrays(X_WCs)
    thresholds = _threshold_rows(depths, models, tolerance)
    labels = np.empty(grid.count, dtype=np.uint8)
    _classify_fused(*grid.axes, R_CW, p_CW, *_intrinsics(models), thresholds, labels)
    return labels


def rounded_up_depth(z: NDArray[np.float64]) -> NDArray[np.float32]:
    """Optical depths ``z`` (float64 array) as float32, rounded toward +inf.

    For a float32 threshold ``t``, ``rounded_up_depth(z) <= t`` exactly when
    ``z <= t``: rounding never moves a voxel in front of a surface it lies behind.
    """
    z32 = z.astype(np.float32)
    with np.errstate(invalid="ignore"):
        return np.where(z32 < z, np.nextafter(z32, np.float32(np.inf)), z32)


def classify_voxels_numpy(centres: NDArray[np.float64], model: Models,
                          X_WCs: Sequence[RigidTransform], depths: Depths,
                          tolerance: float) -> NDArray[np.uint8]:
    """Algorithm 1 in plain numpy, one camera at a time over all voxels: the
    reference :func:`classify_voxels` and :class:`FixedCameraClassifier` equal bit
    for bit (tests/perception/test_occlusion_kernel.py, tools/bench_detection.py).

    ``centres``: (N, 3) float64; ``model``: as classify_voxels'; ``depths``: M
    (height, width) pooled depth matrices. Returns (N,) uint8 labels. Each
    camera-frame coordinate is summed term by term in :func:`_project_point`'s
    order, not by a matrix product, whose BLAS kernel may fuse or reorder the
    operations.
    """
    R_CW, p_CW = camera_arrays(X_WCs)
    x, y, w = centres[:, 0], centres[:, 1], centres[:, 2]
    seen = np.zeros(len(centres), bool)
    covered = np.zeros(len(centres), bool)
    for R, p, depth, camera in zip(R_CW, p_CW, depths, per_camera(model, len(X_WCs))):
        z = R[2, 0] * x + R[2, 1] * y + R[2, 2] * w + p[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = camera.fx * (R[0, 0] * x + R[0, 1] * y + R[0, 2] * w + p[0]) / z + camera.cx
            v = camera.fy * (R[1, 0] * x + R[1, 1] * y + R[1, 2] * w + p[1]) / z + camera.cy
        inside = ((z >= camera.z_near) & (z <= camera.z_far) & (u >= 0.0) & (u < camera.width)
                  & (v >= 0.0) & (v < camera.height))
        pixel = np.where(inside, v.astype(np.int64) * camera.width + u.astype(np.int64), 0)
        thresholds = depth_thresholds(depth, camera, tolerance)
        seen |= inside
        covered |= inside & (rounded_up_depth(z) <= thresholds[pixel])
    return np.where(covered, COVERED, np.where(seen, OCCLUDED, OUT_OF_SIGHT)).astype(np.uint8)


def project_voxels(grid: VoxelGrid, model: Models, X_WCs: Sequence[RigidTransform],
                   pixels: NDArray[np.int32], depths: NDArray[np.float32],
                   slab: tuple[int, int] | None = None) -> None:
    """Projects every voxel centre into cameras at X_WCs, in place.

    ``model``: as classify_voxels'; ``pixels``: (grid.count, M) int32, the pixel
    index (-1 outside the frustum);
    ``depths``: (grid.count, M) float32, the optical depth [m], rounded up.
    ``slab`` [a, b): the voxels of x indices a to b - 1 only, whose indices run from
    a * ny * nz to b * ny * nz (x is the slowest axis): the first (b - a) * ny * nz
    rows of ``pixels`` and ``depths`` take theirs (:func:`frustum_slab`).
    """
    R_CW, p_CW = camera_arrays(X_WCs)
    xs, ys, zs = grid.axes
    if slab is not None:
        xs = xs[slab[0]:slab[1]]
    _project(xs, ys, zs, R_CW, p_CW, *_intrinsics(per_camera(model, len(X_WCs))), pixels,
             depths)


def frustum_slab(grid: VoxelGrid, model: DepthCameraModel, X_WC: RigidTransform
                 ) -> tuple[int, int]:
    """[a, b): the x indices of the voxels whose centres a camera at X_WC may see.

    The frustum (z_near to z_far over the image) lies in the pyramid of the pinhole
    and the image's corners at z_far; cut to the grid's heights, that pyramid's
    vertices are its own vertices at those heights and the points where its edges
    cross them, and its x extent theirs (widened by a voxel, for rounding). In a
    line of cells a camera's slab is a cell or two of the grid.
    """
    z = model.z_far
    corners = [[(u - model.cx) * z / model.fx, (v - model.cy) * z / model.fy, z]
               for u, v in ((0.0, 0.0), (model.width, 0.0), (model.width, model.height),
                            (0.0, model.height))]  # around the image
    vertices = np.array([[0.0, 0.0, 0.0], *corners]) @ X_WC.rotation().matrix().T \
        + X_WC.translation()
    edges = [(0, k) for k in range(1, 5)] + [(k, k % 4 + 1) for k in range(1, 5)]
    low, high = grid.min[2] - grid.size, grid.max[2] + grid.size
    heights = vertices[:, 2]
    kept = list(vertices[(heights >= low) & (heights <= high), 0])
    for i, j in edges:
        for plane in (low, high):
            if (heights[i] - plane) * (heights[j] - plane) < 0:  # the edge crosses it
                t = (plane - heights[i]) / (heights[j] - heights[i])
                kept.append(vertices[i, 0] + t * (vertices[j, 0] - vertices[i, 0]))
    if not kept:
        return 0, 0
    xs = grid.axes[0]
    return (int(np.searchsorted(xs, min(kept) - grid.size, side="left")),
            int(np.searchsorted(xs, max(kept) + grid.size, side="right")))


@numba.njit(cache=True, boundscheck=False, inline="always")
def _rounded_up(z):
    """rounded_up_depth of one float64."""
    z32 = np.float32(z)
    if z32 < z:
        return np.nextafter(z32, np.float32(np.inf))
    return z32


@numba.njit(cache=True, boundscheck=False, inline="always")
def _project_point(R, p, wx, wy, wz, fx, fy, cx, cy, width, height, z_near, z_far):
    """(pixel index, -1 outside the frustum; optical depth [m], float64) of a world
    point in the camera with rotation R = R_CW and translation p = p_CW. Compared
    with a float32 threshold in float64, the depth gives the same answer as its
    rounded_up_depth does (what the fixed cameras store)."""
    z = R[2, 0] * wx + R[2, 1] * wy + R[2, 2] * wz + p[2]
    if z < z_near or z > z_far:
        return -1, z
    u = fx * (R[0, 0] * wx + R[0, 1] * wy + R[0, 2] * wz + p[0]) / z + cx
    if u < 0.0 or u >= width:
        return -1, z
    v = fy * (R[1, 0] * wx + R[1, 1] * wy + R[1, 2] * wz + p[1]) / z + cy
    if v < 0.0 or v >= height:
        return -1, z
    return int(v) * width + int(u), z


@numba.njit(cache=True, boundscheck=False, inline="always")
def _project_into(R_CW, p_CW, K, sizes, c, wx, wy, wz):
    """_project_point into camera ``c`` of the (M, 6) intrinsics K and (M, 2) sizes."""
    return _project_point(R_CW[c], p_CW[c], wx, wy, wz, K[c, 0], K[c, 1], K[c, 2], K[c, 3],
                          sizes[c, 0], sizes[c, 1], K[c, 4], K[c, 5])


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _classify_fused(xs, ys, zs, R_CW, p_CW, K, sizes, thresholds, labels):
    nx, ny, nz, m = xs.size, ys.size, zs.size, R_CW.shape[0]
    for ix in numba.prange(nx):
        for iy in range(ny):
            base = (ix * ny + iy) * nz
            for iz in range(nz):
                label = OUT_OF_SIGHT
                for c in range(m):
                    pixel, z = _project_into(R_CW, p_CW, K, sizes, c, xs[ix], ys[iy], zs[iz])
                    if pixel < 0:
                        continue
                    label = OCCLUDED
                    if z <= np.float64(thresholds[c, pixel]):  # exact, as rounded up
                        label = COVERED
                        break
                labels[base + iz] = label


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _project(xs, ys, zs, R_CW, p_CW, K, sizes, pixels, depths):
    """Every camera: pixel index (-1 outside the frustum) and optical depth per voxel,
    into (count, M) arrays so that one voxel's cameras share a cache line."""
    nx, ny, nz, m = xs.size, ys.size, zs.size, R_CW.shape[0]
    for ix in numba.prange(nx):
        for iy in range(ny):
            base = (ix * ny + iy) * nz
            for iz in range(nz):
                for c in range(m):
                    pixel, z = _project_into(R_CW, p_CW, K, sizes, c, xs[ix], ys[iy], zs[iz])
                    pixels[base + iz, c], depths[base + iz, c] = pixel, _rounded_up(z)


@numba.njit(cache=True, boundscheck=False, inline="always")
def _voxel_label(pixels, depths, thresholds, i):
    label = OUT_OF_SIGHT
    for c in range(pixels.shape[1]):
        p = pixels[i, c]
        if p < 0:
            continue
        label = OCCLUDED
        if depths[i, c] <= thresholds[c, p]:
            return COVERED
    return label


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _classify_projected(pixels, depths, thresholds, labels):
    for i in numba.prange(pixels.shape[0]):
        labels[i] = _voxel_label(pixels, depths, thresholds, i)


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _prefix_lengths(offsets, ray_depths, thresholds, lengths):
    """Per camera and pixel, how many of the pixel's voxels (sorted by depth) are covered."""
    m, num_pixels = thresholds.shape
    for c in numba.prange(m):
        for p in range(num_pixels):
            start, end = offsets[c, p], offsets[c, p + 1]
            lengths[c, p] = np.searchsorted(ray_depths[start:end], thresholds[c, p], "right")


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _cover_counts(pixels, depths, thresholds, counts):
    """Per voxel, how many cameras cover it."""
    n, m = pixels.shape
    for i in numba.prange(n):
        k = 0
        for c in range(m):
            p = pixels[i, c]
            if p >= 0 and depths[i, c] <= thresholds[c, p]:
                k += 1
        counts[i] = k


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _new_thresholds(depths, K, sizes, margins, tolerance, thresholds, changed, counts):
    """depth_thresholds of a frame into ``thresholds`` (M, P), in place; per camera
    c, the first ``counts[c]`` entries of ``changed[c]`` are the pixels whose
    threshold changed. ``depths``: (M, max height, max width), camera c's image in
    its top-left sizes[c] = [width, height] corner; ``margins``: (M, 3)."""
    m = depths.shape[0]
    for c in numba.prange(m):
        count = 0
        w, h = sizes[c, 0], sizes[c, 1]
        z_near, z_far = K[c, 4], K[c, 5]
        c0, c1, c2 = margins[c, 0], margins[c, 1], margins[c, 2]
        for v in range(h):
            for u in range(w):
                d = depths[c, v, u]
                if d > z_far:
                    t = np.float32(np.inf)
                elif d >= z_near:  # false for NaN
                    t = np.float32(np.float64(d + tolerance) - (c0 + c1 * d + c2 * d * d))
                else:
                    t = np.float32(-np.inf)
                p = v * w + u
                if t != thresholds[c, p]:
                    thresholds[c, p] = t
                    changed[c, count] = p
                    count += 1
        counts[c] = count


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _update_changed(changed, changed_counts, offsets, ray_voxels, ray_depths, lengths,
                    thresholds, counts, labels, parts):
    """Moves each changed pixel's covered prefix to its new threshold.

    A voxel entering a prefix gains a covering camera, one leaving it loses one;
    labels follow the counts. Each of ``parts`` threads owns one range of voxel
    indices, so no two threads write the same voxel.
    """
    m = changed.shape[0]
    total = 0
    for c in range(m):
        total += changed_counts[c]
    old = np.empty(total, np.int64)
    new = np.empty(total, np.int64)
    first = np.zeros(m + 1, np.int64)
    for c in range(m):
        first[c + 1] = first[c] + changed_counts[c]
    for c in numba.prange(m):
        for i in range(changed_counts[c]):
            p = changed[c, i]
            start, end = offsets[c, p], offsets[c, p + 1]
            k = first[c] + i
            old[k] = start + lengths[c, p]
            found = np.searchsorted(ray_depths[start:end], thresholds[c, p], "right")
            new[k] = start + found
            lengths[c, p] = found
    n = counts.size
    for part in numba.prange(parts):
        lo, hi = part * n // parts, (part + 1) * n // parts
        for k in range(total):
            for j in range(old[k], new[k]):
                v = ray_voxels[j]
                if lo <= v < hi:
                    if counts[v] == 0:  # write a label only when it changes
                        labels[v] = COVERED
                    counts[v] += 1
            for j in range(new[k], old[k]):
                v = ray_voxels[j]
                if lo <= v < hi:
                    counts[v] -= 1
                    if counts[v] == 0:
                        labels[v] = OCCLUDED


class FrameState:
    """The event-driven state of one stream of frames through a FixedCameraClassifier.

    Per camera and pixel the depth threshold of the last frame (float32) and the
    length of its covered prefix (int32), per voxel how many cameras cover it
    (uint8) and the labels (uint8). Empty until the first frame. Each stream (a
    Drake Context, a benchmark) keeps its own; the classifier's projection is
    shared.
    """

    def __init__(self) -> None:
        # The arrays above, None until the first frame (empty).
        self.thresholds: Any = None
        self.lengths: Any = None
        self.counts: Any = None
        self.labels: Any = None
        # Of the last frame: how many (camera, pixel) thresholds changed; None
        # after a full classification (the first frame).
        self.changed_pixels: int | None = None

    @property
    def empty(self) -> bool:
        return self.labels is None


class FixedCameraClassifier:
    """Algorithm 1 for cameras that stay put: project once, compare per frame.

    Holds, per voxel and camera, the pixel index (int32, -1 outside the frustum)
    and the optical depth (float32): (count, M) arrays, and for event-driven
    updates, per camera and pixel, the voxels on that pixel's ray sorted by
    depth (the covered ones are a prefix). A :class:`FrameState` holds what one
    stream of frames changes, so that :meth:`update` revisits only the voxels
    between a changed pixel's old and new measured depth.
    """

    def __init__(self, grid: VoxelGrid, model: Models, X_WCs: Sequence[RigidTransform],
                 tolerance: float) -> None:
        """``model``: the cameras' sensor model, or one per camera."""
        self.grid = grid
        self.models = per_camera(model, len(X_WCs))
        self.tolerance = float(tolerance)
        if len(X_WCs) > 255:
            raise ValueError(f"at most 255 cameras (cover counts are uint8), got {len(X_WCs)}")
        self.pixels = np.empty((grid.count, len(X_WCs)), dtype=np.int32)
        self.depths = np.empty((grid.count, len(X_WCs)), dtype=np.float32)
        project_voxels(grid, self.models, X_WCs, self.pixels, self.depths)
        self._intrinsics = _intrinsics(self.models)
        self._margins = np.array([m.margin for m in self.models], np.float64).reshape(-1, 3)
        self.out_of_sight = ~np.any(self.pixels >= 0, axis=1)
        self._rays: Any = None  # made by the first update(): a function of the projection
        self.state = FrameState()  # the stream of update() calls without a state

    @property
    def num_cameras(self) -> int:
        return self.pixels.shape[1]

    @property
    def changed_pixels(self) -> int | None:
        """``changed_pixels`` of the classifier's own FrameState."""
        return self.state.changed_pixels

    def _thresholds_of(self, depths):
        if len(depths) != self.num_cameras:
            raise ValueError(f"expected {self.num_cameras} depth images, got {len(depths)}")
        return _threshold_rows(depths, self.models, self.tolerance)

    def classify(self, depths: Depths) -> NDArray[np.uint8]:
        """(count,) uint8 labels of M pooled depth matrices (height, width), from scratch."""
        labels = np.empty(self.grid.count, dtype=np.uint8)
        _classify_projected(self.pixels, self.depths, self._thresholds_of(depths), labels)
        return labels

    def update(self, depths: Depths, state: FrameState | None = None) -> NDArray[np.uint8]:
        """The labels of a new frame, revisiting only what its changed pixels affect.

        Identical to :meth:`classify`. ``state``: the FrameState of the stream this
        frame belongs to (the classifier's own by default); its first frame is
        classified in full. Returns the state's (count,) uint8 labels, read-only,
        valid until its next update.
        """
        state = self.state if state is None else state
        if state.empty:
            thresholds = self._thresholds_of(depths)
            if self._rays is None:
                self._rays = _pixel_rays(self.pixels, self.depths,
                                         max(m.pixels for m in self.models))
            state.labels = np.empty(self.grid.count, dtype=np.uint8)
            _classify_projected(self.pixels, self.depths, thresholds, state.labels)
            state.counts = np.empty(self.grid.count, dtype=np.uint8)
            _cover_counts(self.pixels, self.depths, thresholds, state.counts)
            state.lengths = np.empty(thresholds.shape, dtype=np.int32)
            _prefix_lengths(self._rays[0], self._rays[2], thresholds, state.lengths)
            state.thresholds = thresholds
            state.changed_pixels = None
        else:
            if len(depths) != self.num_cameras:
                raise ValueError(f"expected {self.num_cameras} depth images, got {len(depths)}")
            changed = np.empty(state.thresholds.shape, dtype=np.int32)
            changed_counts = np.empty(self.num_cameras, dtype=np.int64)
            _new_thresholds(_frame(depths, self.models), *self._intrinsics, self._margins,
                            np.float32(self.tolerance), state.thresholds, changed, changed_counts)
            state.labels.flags.writeable = True
            _update_changed(changed, changed_counts, *self._rays, state.lengths,
                            state.thresholds, state.counts, state.labels, numba.get_num_threads())
            state.changed_pixels = int(changed_counts.sum())
        state.labels.flags.writeable = False
        return state.labels


def _frame(depths, models):
    """(M, max height, max width) float32 of M depth matrices of their models' sizes
    (each in its top-left corner; one copy, as np.stack made)."""
    if all(m.width == models[0].width and m.height == models[0].height for m in models):
        return np.stack([np.asarray(d, dtype=np.float32) for d in depths])
    frame = np.zeros((len(models), max(m.height for m in models),
                      max(m.width for m in models)), dtype=np.float32)
    for image, depth, model in zip(frame, depths, models, strict=True):
        image[:model.height, :model.width] = depth
    return frame


def _pixel_rays(pixels, depths, num_pixels):
    """Per camera, the voxels of each pixel sorted by optical depth, as CSR arrays:
    offsets (M, num_pixels + 1) int64 into ray_voxels (int32) and ray_depths (float32)."""
    m = pixels.shape[1]
    offsets = np.zeros((m, num_pixels + 1), dtype=np.int64)
    voxels, ray_depths = [], []
    base = 0
    for c in range(m):
        seen = np.flatnonzero(pixels[:, c] >= 0)
        order = np.lexsort((depths[seen, c], pixels[seen, c]))
        seen = seen[order]
        counts = np.bincount(pixels[seen, c], minlength=num_pixels)
        offsets[c, 1:] = base + np.cumsum(counts)
        offsets[c, 0] = base
        base += seen.size
        voxels.append(seen.astype(np.int32))
        ray_depths.append(depths[seen, c])
    return offsets, np.concatenate(voxels), np.concatenate(ray_depths)
