"""Algorithm 1 for installed cameras: project once, compare per frame.

:class:`FixedCameraClassifier` computes every voxel's projection once and keeps, per
voxel, a row of the cameras whose frustum holds it, nearest first: (pixel, optical
depth) pairs whose pixel index is global (camera c's pixel p is ``c * P + p``, P the
most pixels of any camera), so that a frame's depth thresholds are one vector and a
row names its cameras without a camera column. A full frame tries each voxel's nearest
camera first, the one with the fewest things in between: in a deployed cell it covers
nine voxels in ten, and most rows stop at their first pair. Each frame then updates
event by event: it revisits only the voxels on the rays of the pixels whose measured
depth changed, from the state one stream of frames keeps (:class:`FrameState`).
The depth semantics, the float32 rounding and the numpy reference it equals bit for bit
are :mod:`drake_occl.perception.occlusion_kernel`'s (a stored depth is rounded up, so
``depth <= threshold`` in float32 is the exact test); the OcclusionDetector uses it.

The loops are compiled with numba. Their indices are unsigned: numba then emits no
negative-index wraparound, which cost a fifth of a frame. A full frame runs in parallel;
an event-driven update runs on the calling thread: its few hundred thousand voxel
updates take less than waking a second thread on a shared machine, where a thread
another process holds stalls the whole parallel loop. Its time is the cache misses on
the rays, which lie far apart in arrays of tens of MB: it runs each step over all
changed pixels before the next, so that their misses overlap (:func:`_update_changed`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray
from pydrake.math import RigidTransform

from drake_occl.perception.occlusion_kernel import (
    COVERED,
    OCCLUDED,
    OUT_OF_SIGHT,
    Depths,
    Models,
    camera_intrinsics,
    camera_margins,
    per_camera,
    project_voxels,
    threshold_rows,
)
from drake_occl.perception.voxel_grid import VoxelGrid

_ONE = np.uint64(1)
SAMPLE = 16  # ray depths per search sample: a cache line's worth of float32
AHEAD = 16  # changed pixels between a range's loads and its walk


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _nearest_first(pixels, depths, num_pixels, none, rows):
    """Each voxel's row, in place: ``depths`` (count, M) float32 sorted nearest first,
    the cameras whose frustum holds the voxel before the others (given +inf), stably;
    ``rows`` (count, M): the global pixel of each (``none`` outside the frustum).
    ``pixels``: (count, M) int32 of project_voxels, -1 outside."""
    n, m = pixels.shape
    for i in numba.prange(n):
        for c in range(m):
            p = pixels[i, c]
            if p < 0:
                rows[i, c], depths[i, c] = none, np.inf
            else:
                rows[i, c] = c * num_pixels + p
        for c in range(1, m):  # insertion sort: at most M entries
            d, g = depths[i, c], rows[i, c]
            k = c
            while k > 0 and depths[i, k - 1] > d:
                depths[i, k], rows[i, k] = depths[i, k - 1], rows[i, k - 1]
                k -= 1
            depths[i, k], rows[i, k] = d, g


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _classify_rows(rows, depths, none, thresholds, labels):
    """Labels of every voxel: covered when some pair's depth is at most its pixel's
    threshold (``thresholds[none]`` is -inf), the nearest camera tried first."""
    n, m = rows.shape
    for i in numba.prange(n):
        u = np.uint64(i)
        g = rows[u, 0]
        if depths[u, 0] <= thresholds[g]:
            labels[u] = COVERED
            continue
        label = OUT_OF_SIGHT if g == none else OCCLUDED
        for c in range(1, m):
            k = np.uint64(c)
            if depths[u, k] <= thresholds[rows[u, k]]:
                label = COVERED
                break
        labels[u] = label


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _cover_counts(rows, depths, thresholds, counts):
    """Per voxel, how many cameras cover it."""
    n, m = rows.shape
    for i in numba.prange(n):
        u = np.uint64(i)
        k = 0
        for c in range(m):
            j = np.uint64(c)
            k += depths[u, j] <= thresholds[rows[u, j]]
        counts[u] = k


@numba.njit(cache=True, boundscheck=False, inline="always")
def _sample_range(start, end):
    """[k0, k1): the samples inside the ray ray_depths[start:end]."""
    return ((start + np.uint64(SAMPLE - 1)) // np.uint64(SAMPLE),
            (end + np.uint64(SAMPLE - 1)) // np.uint64(SAMPLE))


@numba.njit(cache=True, boundscheck=False, inline="always")
def _first_sample_past(samples, k0, k1, t):
    """The first index in [k0, k1) whose sample exceeds ``t`` (``k1`` if none)."""
    lo, hi = k0, k1
    while lo < hi:
        mid = (lo + hi) >> _ONE
        if samples[mid] <= t:
            lo = mid + _ONE
        else:
            hi = mid
    return lo


@numba.njit(cache=True, boundscheck=False, inline="always")
def _line_range(start, end, k0, k1, lo):
    """[a, b): the SAMPLE entries of ray_depths[start:end] that hold the prefix end
    (one or two cache lines: numpy starts an array 16 bytes into one), given ``lo`` =
    _first_sample_past: from the last sample at most t (or the start)
    to the first past it (or the end)."""
    return (start if lo == k0 else (lo - _ONE) * np.uint64(SAMPLE),
            end if lo == k1 else lo * np.uint64(SAMPLE))


@numba.njit(cache=True, boundscheck=False, inline="always")
def _line_scan(ray_depths, a, b, t):
    """The first index of ray_depths[a:b] whose depth exceeds ``t`` (``b`` if none)."""
    while a < b and ray_depths[a] <= t:
        a += _ONE
    return a


@numba.njit(cache=True, boundscheck=False, inline="always")
def _prefix_end(ray_depths, samples, start, end, t):
    """The first index of ray_depths[start:end] (sorted) whose depth exceeds ``t``
    (``end`` if none): numpy's searchsorted "right". ``samples``: every SAMPLE-th entry
    of ray_depths; the search runs on them (small enough to stay cached), then on the
    SAMPLE entries of ray_depths that hold the answer, so a pixel costs one or two
    misses."""
    k0, k1 = _sample_range(start, end)
    a, b = _line_range(start, end, k0, k1, _first_sample_past(samples, k0, k1, t))
    return _line_scan(ray_depths, a, b, t)


@numba.njit(parallel=True, cache=True, boundscheck=False)
def _prefix_lengths(offsets, ray_depths, samples, thresholds, lengths):
    """Per global pixel, how many of its voxels (sorted by depth) are covered."""
    for g in numba.prange(lengths.size):
        start = np.uint64(offsets[g])
        end = np.uint64(offsets[g + 1])
        lengths[g] = _prefix_end(ray_depths, samples, start, end, thresholds[g]) - start


@numba.njit(cache=True, boundscheck=False)
def _new_thresholds(depths, K, sizes, margins, tolerance, num_pixels, thresholds, changed):
    """depth_thresholds of a frame into ``thresholds`` (global pixels), in place;
    returns how many changed, their global pixels the first entries of ``changed``.
    ``depths``: (M, max height, max width), camera c's image in its top-left
    sizes[c] = [width, height] corner; ``margins``: (M, 3). Each image row's thresholds
    are computed first without a branch (a loop the compiler vectorizes), then compared
    with the stored ones without one either: every pixel is written to ``changed`` at
    the next free entry, which only a changed one takes."""
    count = 0
    row = np.empty(depths.shape[2], np.float32)
    for c in range(depths.shape[0]):
        w, h = sizes[c, 0], sizes[c, 1]
        z_near, z_far = K[c, 4], K[c, 5]
        c0, c1, c2 = margins[c, 0], margins[c, 1], margins[c, 2]
        for v in range(h):
            for u in range(w):
                d = depths[c, v, u]
                t = np.float32(np.float64(d + tolerance) - (c0 + c1 * d + c2 * d * d))
                t = t if d >= z_near else np.float32(-np.inf)  # false for NaN
                row[u] = np.float32(np.inf) if d > z_far else t
            base = np.uint64(c * num_pixels + v * w)
            for u in range(w):  # without a branch: a random few in a row change
                g = base + np.uint64(u)
                changed[np.uint64(count)] = g
                count += row[u] != thresholds[g]
                thresholds[g] = row[u]
    return count


@numba.njit(cache=True, boundscheck=False, inline="always")
def _touch(ray_voxels, a, b):
    """Loads every SAMPLE-th entry of ray_voxels[a:b] (numba has no prefetch): one in
    each cache line the range crosses, but maybe the last (an array starts 16 bytes into
    a line); returns their sum so that the loads are not left out. Loading the last
    entry too, or aligning the arrays, gained nothing measurable."""
    warm = 0
    while a < b:
        warm += ray_voxels[a]
        a += np.uint64(SAMPLE)  # SAMPLE int32 fill a cache line too
    return warm


@numba.njit(cache=True, boundscheck=False, inline="always")
def _move_prefix(ray_voxels, old, new, counts, labels):
    """A ray's covered prefix moves from ``old`` to ``new``: each voxel entering it
    gains a covering camera, each leaving it loses one; a label is written only where
    its count crosses 0."""
    j = old
    while j < new:
        v = np.uint64(ray_voxels[j])
        if counts[v] == 0:
            labels[v] = COVERED
        counts[v] += 1
        j += _ONE
    j = new
    while j < old:
        v = np.uint64(ray_voxels[j])
        counts[v] -= 1
        if counts[v] == 0:
            labels[v] = OCCLUDED
        j += _ONE


@numba.njit(cache=True, boundscheck=False)
def _update_changed(changed, count, offsets, ray_voxels, ray_depths, samples, lengths,
                    thresholds, counts, labels):
    """Moves each changed pixel's covered prefix to its new threshold.

    The rays lie far apart in arrays too large for any cache, and a search or a walk
    that waits for one miss at a time costs a miss per step. So each step runs over
    all changed pixels before the next one starts: the rays' samples are loaded, then
    each searched and its SAMPLE ray depths loaded, then each prefix end found. The
    walk loads the lines of the range AHEAD pixels on before it moves a prefix. The
    misses of a step then overlap. Returns the sum of those loads, so that they are not
    left out.
    """
    ranges = np.empty(2 * count, np.uint64)  # per changed pixel, two bounds
    warm = 0.0
    for i in range(count):  # the samples of the ray: [k0, k1)
        g = np.uint64(changed[np.uint64(i)])
        k0, k1 = _sample_range(np.uint64(offsets[g]), np.uint64(offsets[g + _ONE]))
        ranges[np.uint64(2 * i)], ranges[np.uint64(2 * i + 1)] = k0, k1
        if k0 < k1:
            warm += samples[k0]
    for i in range(count):  # the line that holds the prefix end: [a, b)
        g = np.uint64(changed[np.uint64(i)])
        k0, k1 = ranges[np.uint64(2 * i)], ranges[np.uint64(2 * i + 1)]
        a, b = _line_range(np.uint64(offsets[g]), np.uint64(offsets[g + _ONE]), k0, k1,
                           _first_sample_past(samples, k0, k1, thresholds[g]))
        ranges[np.uint64(2 * i)], ranges[np.uint64(2 * i + 1)] = a, b
        if a < b:
            warm += ray_depths[a]
    for i in range(count):  # the old and the new prefix end
        g = np.uint64(changed[np.uint64(i)])
        new = _line_scan(ray_depths, ranges[np.uint64(2 * i)], ranges[np.uint64(2 * i + 1)],
                         thresholds[g])
        start = np.uint64(offsets[g])
        ranges[np.uint64(2 * i)] = start + np.uint64(lengths[g])
        ranges[np.uint64(2 * i + 1)] = new
        lengths[g] = new - start
    for i in range(count):
        k = np.uint64(2 * (i + AHEAD))
        if i + AHEAD < count:
            warm += _touch(ray_voxels, min(ranges[k], ranges[k + _ONE]),
                           max(ranges[k], ranges[k + _ONE]))
        _move_prefix(ray_voxels, ranges[np.uint64(2 * i)], ranges[np.uint64(2 * i + 1)],
                     counts, labels)
    return warm


class FrameState:
    """The event-driven state of one stream of frames through a FixedCameraClassifier.

    Per global pixel the depth threshold of the last frame (float32, one more entry:
    the -inf of "no camera") and the length of its covered prefix (int32), per voxel
    how many cameras cover it (uint8) and the labels (uint8); and two buffers each frame
    refills: its depth images (M, max height, max width) float32 and its changed global
    pixels (M * P,) uint32. Empty until the first frame. Each stream (a benchmark, a
    Drake Context and the copies of its state that stand where it does) keeps its own;
    the classifier's projection is shared. ``frames`` counts
    the frames the stream has taken (-1 while one is being taken: a stream whose
    update raised starts again with a full classification).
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
        self.frames = 0
        # Reused by every frame after the first, so that a frame allocates nothing.
        self.frame: Any = None
        self.changed: Any = None

    @property
    def empty(self) -> bool:
        return self.labels is None


class FixedCameraClassifier:
    """Algorithm 1 for cameras that stay put: project once, compare per frame.

    Holds, per voxel, its row of (global pixel, optical depth) pairs, nearest camera
    first ((count, M) uint16, or uint32 where M * P exceeds 65,535, and float32; the
    pairs of the cameras whose frustum misses the voxel last, with the pixel ``none`` =
    M * P), and for event-driven updates, per global pixel, the voxels on that pixel's ray
    sorted by depth (the covered ones are a prefix). A :class:`FrameState` holds what
    one stream of frames changes, so that :meth:`update` revisits only the voxels
    between a changed pixel's old and new measured depth.
    """

    def __init__(self, grid: VoxelGrid, model: Models, X_WCs: Sequence[RigidTransform],
                 tolerance: float) -> None:
        """``model``: the cameras' sensor model, or one per camera."""
        self.grid = grid
        self.models = per_camera(model, len(X_WCs))
        self.tolerance = float(tolerance)
        if not 1 <= len(X_WCs) <= 255:
            raise ValueError(f"X_WCs: 1 to 255 cameras (cover counts are uint8), got {len(X_WCs)}")
        self.num_pixels = max((m.pixels for m in self.models), default=0)
        self.none = len(X_WCs) * self.num_pixels
        pixels = np.empty((grid.count, len(X_WCs)), dtype=np.int32)
        self.depths = np.empty((grid.count, len(X_WCs)), dtype=np.float32)
        project_voxels(grid, self.models, X_WCs, pixels, self.depths)
        self.rows = np.empty(pixels.shape,
                             np.uint16 if self.none <= np.iinfo(np.uint16).max else np.uint32)
        _nearest_first(pixels, self.depths, self.num_pixels, self.none, self.rows)
        del pixels
        self._intrinsics = camera_intrinsics(self.models)
        self._margins = camera_margins(self.models)
        self.out_of_sight = self.rows[:, 0] == self.none
        self._rays: Any = None  # made by the first update(): a function of the rows
        self.state = FrameState()  # the stream of update() calls without a state

    @property
    def num_cameras(self) -> int:
        return self.rows.shape[1]

    @property
    def changed_pixels(self) -> int | None:
        """``changed_pixels`` of the classifier's own FrameState."""
        return self.state.changed_pixels

    def _check(self, depths: Depths) -> None:
        """ValueError unless ``depths`` holds one image of its model's size per camera."""
        if len(depths) != self.num_cameras:
            raise ValueError(f"expected {self.num_cameras} depth images, got {len(depths)}")
        for c, (depth, model) in enumerate(zip(depths, self.models)):
            if np.shape(depth) != (model.height, model.width):
                raise ValueError(f"depths[{c}]: expected shape ({model.height}, "
                                 f"{model.width}), got {np.shape(depth)}")

    def _thresholds_of(self, depths: Depths) -> NDArray[np.float32]:
        """(none + 1,) float32: each camera's depth_thresholds at its global pixels,
        -inf at the padding and at ``none``."""
        self._check(depths)
        rows = threshold_rows(depths, self.models, self.tolerance)
        return np.append(rows.reshape(-1), np.float32(-np.inf))

    def classify(self, depths: Depths) -> NDArray[np.uint8]:
        """(count,) uint8 labels of M pooled depth matrices (height, width), from scratch."""
        labels = np.empty(self.grid.count, dtype=np.uint8)
        _classify_rows(self.rows, self.depths, self.none, self._thresholds_of(depths), labels)
        return labels

    def update(self, depths: Depths, state: FrameState | None = None) -> NDArray[np.uint8]:
        """The labels of a new frame, revisiting only what its changed pixels affect.

        Identical to :meth:`classify`. ``state``: the FrameState of the stream this
        frame belongs to (the classifier's own by default); its first frame, and the
        frame after one whose update raised, are classified in full. Returns the
        state's (count,) uint8 labels, read-only, valid until its next update.
        """
        state = self.state if state is None else state
        self._check(depths)
        taken, state.frames = state.frames, -1
        if state.empty or taken < 0:
            thresholds = self._thresholds_of(depths)
            if self._rays is None:
                self._rays = _pixel_rays(self.rows, self.depths, self.num_pixels, self.none)
            state.labels = np.empty(self.grid.count, dtype=np.uint8)
            _classify_rows(self.rows, self.depths, self.none, thresholds, state.labels)
            state.counts = np.empty(self.grid.count, dtype=np.uint8)
            _cover_counts(self.rows, self.depths, thresholds, state.counts)
            state.lengths = np.empty(self.none, dtype=np.int32)
            _prefix_lengths(self._rays[0], *self._rays[2:], thresholds, state.lengths)
            state.thresholds = thresholds
            state.frame = np.zeros((len(self.models), max(m.height for m in self.models),
                                    max(m.width for m in self.models)), dtype=np.float32)
            state.changed = np.empty(self.none, dtype=np.uint32)
            state.changed_pixels = None
            state.labels.flags.writeable = False
        else:
            _frame(depths, self.models, state.frame)
            count = _new_thresholds(state.frame, *self._intrinsics, self._margins,
                                    np.float32(self.tolerance), self.num_pixels,
                                    state.thresholds, state.changed)
            state.labels.flags.writeable = True
            try:
                _update_changed(state.changed, count, *self._rays, state.lengths,
                                state.thresholds, state.counts, state.labels)
            finally:  # the labels given out stay read-only, even half moved
                state.labels.flags.writeable = False
            state.changed_pixels = count
        state.frames = max(taken, 0) + 1
        return state.labels


def _frame(depths, models, frame):
    """M depth matrices of their models' sizes into ``frame`` (M, max height, max width)
    float32, each in its top-left corner (the rest is never read)."""
    for image, depth, model in zip(frame, depths, models, strict=True):
        image[:model.height, :model.width] = depth


def _pixel_rays(rows, depths, num_pixels, none):
    """Per global pixel, the voxels on its ray sorted by optical depth, as CSR arrays:
    offsets (none + 1,) int64 into ray_voxels (int32) and ray_depths (float32), and
    every SAMPLE-th ray depth (float32) for _prefix_end. Made camera by camera, so that
    the sort's temporaries are one camera's."""
    m = rows.shape[1]
    flat_rows, flat_depths = rows.reshape(-1), depths.reshape(-1)
    voxels, ray_depths, counts = [], [], []
    for c in range(m):
        pairs = np.flatnonzero((flat_rows >= c * num_pixels) & (flat_rows < (c + 1) * num_pixels))
        pairs = pairs[np.lexsort((flat_depths[pairs], flat_rows[pairs]))]
        voxels.append((pairs // m).astype(np.int32))
        ray_depths.append(flat_depths[pairs])
        counts.append(np.bincount(flat_rows[pairs] - c * num_pixels, minlength=num_pixels))
    offsets = np.zeros(none + 1, dtype=np.int64)
    offsets[1:] = np.cumsum(np.concatenate(counts))
    ray_depths = np.concatenate(ray_depths)
    return offsets, np.concatenate(voxels), ray_depths, ray_depths[::SAMPLE].copy()
