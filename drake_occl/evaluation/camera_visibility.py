"""Per-camera visibility: Algorithm 1 for one camera at a time, bit-packed and reused.

Algorithm 1 is an OR over cameras (docs/design.md, section 4): a voxel is covered
when some camera covers it and in sight when some camera's frustum holds it. So
the labels of a layout in a pose follow exactly from each camera's own two sets in
that pose, and a camera (pose and sensor) rendered once on a run's poses serves
every layout that contains it. :class:`CameraVisibility` holds those sets for one
camera, :class:`VisibilityRenderer` computes them (one RgbdSensor per sensor model,
moved per camera),
:class:`VisibilityLibrary` keeps them under a memory limit, and
:func:`layout_volumes` / :func:`layout_labels` turn a layout's cameras back into
volumes and labels with a few word-wide ORs, and :func:`coverage_depth` counts how
many of them see each voxel (redundancy: the volume seen by at least k cameras).

Bit sets are (words,) uint64 arrays over voxel indices: voxel ``i`` is bit
``i % 64`` of word ``i // 64``; the bits past the last voxel are 0. A camera
stores its sets over the range of words its frustum reaches only (the rest are
0): memory follows what a camera sees, and a union or a count reads only the
words its cameras reach, with the same figures as over the whole grid.
"""

from __future__ import annotations

import collections
import dataclasses
import time
import typing
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.math import RigidTransform

from drake_occl.config.layout import camera_transform
from drake_occl.config.optimizer_config import DEFAULT_LIBRARY_MB
from drake_occl.config.sensors import scenario_sensor
from drake_occl.evaluation.frustum_bodies import FrustumBodies, same_view_groups
from drake_occl.evaluation.render_culling import RenderCulling
from drake_occl.perception.depth_camera import DepthCameraModel
from drake_occl.perception.occlusion_kernel import (
    COVERED,
    OCCLUDED,
    OUT_OF_SIGHT,
    depth_thresholds,
    frustum_slab,
    project_voxels,
)
from drake_occl.perception.voxel_grid import VoxelGrid
from drake_occl.systems.cell_diagram import CellDiagram, build_cell_diagram

if TYPE_CHECKING:
    from drake_occl.config.layout import CameraPose
    from drake_occl.config.scenario import Scenario

# Computes the CameraVisibility of cameras, in order (in this process or in workers):
# an iterable, so that the library stores each one as it comes.
ComputeMany = Callable[[list["CameraPose"]], Iterable["CameraVisibility"]]
# (K,) indices of the poses to count.
PoseIndices = Sequence[int] | NDArray[np.int64]

# Cameras rendered together, pose by pose (VisibilityRenderer.compute_many): their
# per-pose thresholds at detection resolution take 16 x poses x pixels x 4 bytes
# (13 MB for the default cell's 21 poses at 116 x 87).
RENDER_CHUNK = 16
# A chunk's sets are held, and sent back from a worker, together: at most this many
# bytes of them (one camera of the default cell takes 9 MB at 2 cm).
CHUNK_BYTES = 64 * 2**20
# The library's default memory limit [bytes] (OptimizerConfig.library_mb's default).
DEFAULT_LIBRARY_BYTES = int(DEFAULT_LIBRARY_MB * 2**20)


def word_count(num_voxels: int) -> int:
    """Words of a bit set over ``num_voxels`` voxels."""
    return (num_voxels + 63) // 64


# A camera's identity in the library: its pose's numbers, then its sensor's name.
CameraKey = tuple[float | str, ...]


def camera_key(camera: CameraPose) -> CameraKey:
    """What makes two layout cameras the same camera: their pose, exactly, and their
    sensor ("" for the scenario's camera). The mount is not part of it: the same
    point on two structures sees the same."""
    # A loaded camera: position, yaw_deg and pitch_deg given.
    return (*map(float, camera.position), float(camera.yaw_deg),  # type: ignore[arg-type]
            float(camera.pitch_deg), float(camera.roll_deg),  # type: ignore[arg-type]
            camera.sensor or "")


@dataclasses.dataclass
class DrawCost:
    """What one camera's depth images cost to draw: ``seconds`` drawing and pooling
    them, ``geometries`` the perception geometries the renderer held for them (not
    culled: RenderCulling), summed over them."""

    seconds: float = 0.0
    geometries: int = 0


@dataclasses.dataclass(frozen=True)
class CameraVisibility:
    """One camera's Algorithm 1 sets on a run's P poses, over the words its frustum
    reaches.

    Both sets lie inside the frustum, so they are stored over one range of words,
    ``[first, first + n)`` of the grid's ``words``-word bit sets (the words before
    and after it are 0): a camera that sees one cell of a line costs that cell's
    words, not the line's.

    Attributes:
        words: the word count of the grid's whole bit sets.
        first: the range's first word.
        in_frustum: (n,) uint64, the voxels whose centre its frustum holds (the
            same in every pose: the frustum is the camera's alone).
        covered: (P, n) uint64, per pose the voxels it covers.
        renders_reused: how many of the P depth images were an earlier pose's (the
            bodies it can see where they were there), not rendered.
        render_s: the seconds its depth images took to draw and pool (the
            robots' posing included where its render came first after it).
        geometries_drawn: the perception geometries the renderer held for those
            renders, summed (what the camera sees costs: VTK draws each one in view).
    """

    words: int
    first: int
    in_frustum: np.ndarray
    covered: np.ndarray
    renders_reused: int = 0
    render_s: float = 0.0
    geometries_drawn: int = 0

    @classmethod
    def from_dense(cls, in_frustum: NDArray[np.uint64], covered: NDArray[np.uint64],
                   renders_reused: int = 0, cost: DrawCost | None = None) -> CameraVisibility:
        """The sets of whole bit sets ``in_frustum`` (words,) and ``covered`` (P,
        words) uint64, cut to the range of words where either has a bit; their
        images drawn at ``cost``."""
        cost = cost or DrawCost()
        touched = np.flatnonzero(in_frustum | np.bitwise_or.reduce(covered, axis=0))
        first, last = (int(touched[0]), int(touched[-1]) + 1) if len(touched) else (0, 0)
        return cls(in_frustum.size, first, in_frustum[first:last].copy(),
                   np.ascontiguousarray(covered[:, first:last]), renders_reused,
                   cost.seconds, cost.geometries)

    @property
    def nbytes(self) -> int:
        return self.in_frustum.nbytes + self.covered.nbytes

    @property
    def dense_nbytes(self) -> int:
        """What the whole bit sets would take [bytes]."""
        return 8 * self.words * (1 + self.covered.shape[0])


class VisibilityRenderer:
    """Computes CameraVisibility on fixed poses, with one RgbdSensor per sensor model
    (the scenario's camera's in ``cell``, a catalog sensor's built when first asked
    for), moved per camera.

    ``poses``: (P, num_positions) float64 plant positions (settable until the first
    camera is computed). A camera is rendered only in the poses where something it
    can see has moved (FrustumBodies): a pose whose bodies inside its frustum are
    where they are in a pose rendered before takes that pose's image, exactly.
    ``renders`` and ``renders_reused`` count the depth images rendered and taken
    over (each CameraVisibility has what its images cost to draw, DrawCost). One
    renderer per process; worker processes build their own from the same scenario
    and positions.
    """

    def __init__(self, scenario: Scenario, poses: ArrayLike) -> None:
        self.scenario = scenario
        self.cell = build_cell_diagram(scenario, ["camera"])
        self.context = self.cell.create_context()
        # sensor name ("" for the scenario's camera) -> (its diagram, its context)
        self._cells: dict[str, tuple[CellDiagram, Any]] = {"": (self.cell, self.context)}
        self.grid = VoxelGrid.from_workspace(scenario.workspace)
        self.tolerance = 0.5 * self.grid.size
        self.poses = np.asarray(poses, dtype=np.float64)
        self.words = word_count(self.grid.count)
        self._pixels = np.empty((self.grid.count, 1), dtype=np.int32)
        self._depths = np.empty((self.grid.count, 1), dtype=np.float32)
        self._slab_voxels = len(self.grid.axes[1]) * len(self.grid.axes[2])  # per x index
        self._bodies: dict[str, FrustumBodies] = {}
        self._culling: dict[str, RenderCulling] = {}  # sensor name -> its context's
        self.renders = self.renders_reused = 0
        self.draw_still_once = True
        """False: every pose draws the still bodies in view too (the reference that
        tools/bench_optimize.py times drawing them once against)."""

    def bodies(self, sensor: str | None = None) -> FrustumBodies:
        """The bodies and their poses in ``poses`` (fixed from the first use on), against
        the frustum of ``sensor`` (None: the scenario's camera)."""
        key = sensor or ""
        if key not in self._bodies:
            self._bodies[key] = FrustumBodies(
                self.cell, scenario_sensor(self.scenario, sensor).camera, self.poses)
        return self._bodies[key]

    def _cell_of(self, sensor: str | None) -> tuple[CellDiagram, Any]:
        """The diagram and context rendering sensor ``sensor`` (None: the scenario's)."""
        key = sensor or ""
        if key not in self._cells:
            cell = build_cell_diagram(self.scenario, ["camera"],
                                      [scenario_sensor(self.scenario, sensor)])
            self._cells[key] = (cell, cell.create_context())
        return self._cells[key]

    def depth(self, X_WC: RigidTransform, q: NDArray[np.float64], pooled: bool = True,
              sensor: str | None = None) -> NDArray[np.float32]:
        """(height, width) float32 pooled depth [m] of a camera of ``sensor`` (None:
        the scenario's camera) at X_WC, robots at ``q``; the rendered
        (rendered_height, rendered_width) image when not ``pooled``."""
        cell, context = self._cell_of(sensor)
        if (sensor or "") in self._culling:  # every body again; poses stay settable
            self._culling[sensor or ""].show()
        cell.set_camera_poses(context, [X_WC])
        cell.set_positions(context, q)
        depth = cell.render_depth(context, 0)
        return cell.camera_models[0].pool(depth) if pooled else depth.copy()

    def culling(self, sensor: str | None = None) -> RenderCulling:
        """The RenderCulling of the context rendering ``sensor`` (None: the
        scenario's camera)."""
        key = sensor or ""
        if key not in self._culling:
            self._culling[key] = RenderCulling(*self._cell_of(sensor),
                                               self.bodies(sensor).body_indices)
        return self._culling[key]

    def model(self, sensor: str | None = None) -> DepthCameraModel:
        """The DepthCameraModel of ``sensor`` (None: the scenario's camera)."""
        return self._cell_of(sensor)[0].camera_models[0]

    @property
    def chunk_cameras(self) -> int:
        """Cameras rendered together (chunk_cameras of the grid and the poses)."""
        return chunk_cameras(self.words, len(self.poses))

    def compute(self, camera: CameraPose) -> CameraVisibility:
        """Renders a layout camera on every pose and packs its sets."""
        return self.compute_many([camera])[0]

    def compute_many(self, cameras: Sequence[CameraPose]) -> list[CameraVisibility]:
        """The CameraVisibility of each camera, in order: in chunks of up to
        :attr:`chunk_cameras` neighbouring cameras (render_order), rendered pose by pose with
        each pose's robots posed once per chunk, and without the bodies no camera of
        the chunk can see (RenderCulling). Posing the robots moves every geometry in
        the renderer, and VTK draws geometry far beyond the depth range: in a line of
        cells both cost more than the render itself. The bodies that stand still are
        drawn once per camera (:meth:`_still_images`). The images are the same as
        camera by camera with every body."""
        cameras = list(cameras)
        X_WCs = [camera_transform(camera) for camera in cameras]
        inside = [self.bodies(camera.sensor).inside(X_WC)
                  for camera, X_WC in zip(cameras, X_WCs)]
        out: list[CameraVisibility | None] = [None] * len(cameras)
        order, size = render_order(cameras), self.chunk_cameras
        for chunk in (order[k:k + size] for k in range(0, len(order), size)):
            thresholds, costs = self._render_thresholds([cameras[i] for i in chunk],
                                                        [X_WCs[i] for i in chunk],
                                                        [inside[i] for i in chunk])
            for i, images, cost in zip(chunk, thresholds, costs):
                out[i] = self._pack(cameras[i], X_WCs[i], images, cost)
        return typing.cast(list[CameraVisibility], out)

    def _render_thresholds(self, cameras: list[CameraPose], X_WCs: list[RigidTransform],
                           inside: list[NDArray[np.bool_]]
                           ) -> tuple[list[list[Any]], list[DrawCost]]:
        """Per camera, per pose: the depth_thresholds of its pooled image, or the
        index of the earlier pose whose image it shares (FrustumBodies); and per
        camera what its images cost to draw (:meth:`_draw`).
        ``inside``: per camera, FrustumBodies.inside of its X_WC, (P, B) bool.

        Where the bodies in view both stand still and move, the still ones are drawn
        once per camera (:meth:`_still_images`) and each pose draws the moving ones;
        of the two passes, the one whose bodies the renderer shows more of already
        goes first (RenderCulling.changes): in turns, a chunk's second pass shows
        what the next chunk's first one needs, and a role changes once, not twice."""
        firsts = [same_view_groups(self.bodies(camera.sensor).view_keys(X_WC, seen))
                  for camera, X_WC, seen in zip(cameras, X_WCs, inside)]
        images: list[list[Any]] = [[None] * len(self.poses) for _ in cameras]
        costs = [DrawCost() for _ in cameras]
        by_sensor: dict[str | None, list[int]] = collections.defaultdict(list)
        for i, camera in enumerate(cameras):
            by_sensor[camera.sensor].append(i)
        for sensor, members in by_sensor.items():
            cell, context = self._cell_of(sensor)
            model, culling = cell.camera_models[0], self.culling(sensor)
            member_X_WCs = [X_WCs[i] for i in members]
            seen = np.any([inside[i].any(axis=0) for i in members], axis=0)
            still = seen & self.bodies(sensor).static
            split = (self.draw_still_once and still.any()
                     and still.sum() < seen.sum())  # else one pass, as is
            stills = None
            if not split:
                culling.show(seen)
            else:
                if culling.changes(still) <= culling.changes(seen & ~still):
                    stills = self._still_images(sensor, member_X_WCs, still,
                                                [costs[i] for i in members])
                culling.show(seen & ~still, min_hidden_share=0.0)
            held: list[tuple[int, int, NDArray[np.float32]]] = []  # until the stills come
            for p, q in enumerate(self.poses):
                if any(firsts[i][p] == p for i in members):
                    cell.set_positions(context, q)
                for k, i in enumerate(members):
                    if firsts[i][p] < p:  # the same image as pose firsts[i][p]
                        images[i][p] = int(firsts[i][p])
                        continue
                    pooled = self._draw(sensor, X_WCs[i], costs[i])
                    if split and stills is None:
                        held.append((k, p, pooled))
                        continue
                    if stills is not None:
                        np.minimum(pooled, stills[k], out=pooled)
                    images[i][p] = depth_thresholds(pooled, model, self.tolerance)
            if held:
                stills = self._still_images(sensor, member_X_WCs, still,
                                            [costs[i] for i in members])
                for k, p, pooled in held:
                    np.minimum(pooled, stills[k], out=pooled)
                    images[members[k]][p] = depth_thresholds(pooled, model, self.tolerance)
        return images, costs

    def _draw(self, sensor: str | None, X_WC: RigidTransform, cost: DrawCost
              ) -> NDArray[np.float32]:
        """The pooled depth image of the camera of ``sensor`` at X_WC, as posed and
        culled now; adds to ``cost`` the seconds it took (the robots' posing
        included, where this render is the first after it) and the geometries held."""
        cell, context = self._cell_of(sensor)
        started = time.perf_counter()
        cell.set_camera_poses(context, [X_WC])
        pooled = cell.camera_models[0].pool(cell.render_depth(context, 0))
        cost.seconds += time.perf_counter() - started
        cost.geometries += self.culling(sensor).shown_geometries
        return pooled

    def _still_images(self, sensor: str | None, X_WCs: list[RigidTransform],
                      still: NDArray[np.bool_], costs: list[DrawCost]
                      ) -> list[NDArray[np.float32]]:
        """The pooled depth images of the bodies ``still`` (B,) bool, which stand still
        in every pose, one per camera at X_WCs, rendered once (each one's added to
        its ``costs``, as :meth:`_draw`); each pose's image of
        the moving bodies composes with these by a pixel-wise minimum. A depth image
        is the nearest surface per pixel, and min-pooling commutes with the minimum:
        the composed images equal those of all the bodies, bit for bit (but where a
        still and a moving face meet at equal depth, which either image measures
        alike). The renderer shows exactly ``still`` afterwards."""
        cell, context = self._cell_of(sensor)
        self.culling(sensor).show(still, min_hidden_share=0.0)
        cell.set_positions(context, self.poses[0])  # "still" is so in the poses only
        return [self._draw(sensor, X_WC, cost) for X_WC, cost in zip(X_WCs, costs)]

    def _pack(self, camera: CameraPose, X_WC: RigidTransform, thresholds: list[Any],
              cost: DrawCost) -> CameraVisibility:
        """Packs the sets of one camera at X_WC from its per-pose thresholds
        (_render_thresholds), its images drawn at ``cost``."""
        model = self.model(camera.sensor)
        # Only the voxels of the frustum's x slab are projected (x is the slowest axis:
        # they run from index ``start``); in a line, a fifth of the grid.
        a, b = frustum_slab(self.grid, model, X_WC)
        start, size = a * self._slab_voxels, (b - a) * self._slab_voxels
        project_voxels(self.grid, model, [X_WC], self._pixels[:size], self._depths[:size],
                       slab=(a, b))
        pixels, depths = self._pixels[:size, 0], self._depths[:size, 0]
        in_frustum = np.zeros(self.words, dtype=np.uint64)
        _pack_in_frustum(pixels, start, in_frustum)
        # Each pose tests the voxels in the frustum only.
        visible = np.flatnonzero(pixels >= 0)
        pixels, depths, visible = pixels[visible], depths[visible], visible + start
        covered = np.zeros((len(self.poses), self.words), dtype=np.uint64)
        reused = 0
        for p, image in enumerate(thresholds):
            if isinstance(image, int):  # the same image as pose ``image``: the same sets
                covered[p] = covered[image]
                reused += 1
            else:
                _pack_covered(visible, pixels, depths, image, covered[p])
        self.renders += len(self.poses) - reused
        self.renders_reused += reused
        return CameraVisibility.from_dense(in_frustum, covered, reused, cost)


def chunk_cameras(words: int, poses: int) -> int:
    """Cameras per render chunk: RENDER_CHUNK, fewer where their sets over the whole
    grid (``words`` words, ``poses`` poses) would pass CHUNK_BYTES."""
    return max(1, min(RENDER_CHUNK, CHUNK_BYTES // (8 * max(1, words) * (1 + poses))))


def render_order(cameras: Sequence[CameraPose]) -> list[int]:
    """The cameras' indices sorted along the axis their positions spread most on: a
    chunk of neighbours sees fewer bodies together (RenderCulling)."""
    if not cameras:
        return []
    positions = np.array([camera.position for camera in cameras], dtype=np.float64)
    axis = int(np.argmax(np.ptp(positions, axis=0)))
    return [int(i) for i in np.argsort(positions[:, axis], kind="stable")]


@numba.njit(cache=True, boundscheck=False)
def _pack_in_frustum(pixels, start, words):
    """Sets bit start + i of ``words`` where voxel start + i projects into the image
    (pixels[i] >= 0). One thread: workers already use every core."""
    words[:] = 0
    for k in range(pixels.size):
        if pixels[k] >= 0:
            i = start + k
            words[i >> 6] |= np.uint64(1) << np.uint64(i & 63)


@numba.njit(cache=True, boundscheck=False)
def _pack_covered(voxels, pixels, depths, thresholds, words):
    """Sets bit voxels[k] of ``words`` where that voxel (at image pixel pixels[k] and
    depth depths[k]) lies in front of the measured surface."""
    words[:] = 0
    for k in range(voxels.size):
        if depths[k] <= thresholds[pixels[k]]:
            i = voxels[k]
            words[i >> 6] |= np.uint64(1) << np.uint64(i & 63)


class VisibilityLibrary:
    """CameraVisibility of every camera asked for, in one arena, while memory allows.

    ``compute_many(cameras)`` computes what is missing (in this process or in
    workers), in batches that fit the limit, as an iterable of CameraVisibility in
    order: each is stored as it comes. A camera's sets live in one block of the
    preallocated uint64 ``arena``, from word ``offset[slot]``, over the grid's words
    ``[first[slot], first[slot] + length[slot])`` (n words): a layout is a (M,)
    array of slots.

    A block keeps the covered sets as their differences from a base row (per word,
    the value most poses share), word by word: where the robots move, only some
    of a camera's words change (a fifth to a quarter of them, measured on the
    default cell and a line), so a block takes less than half the memory of every
    row; :func:`block_words` gives its layout. Row 0 is the
    in-frustum set, row 1 + p the covered set in pose p (:meth:`row`, and
    ``_decode`` / ``_decode_span`` in compiled code).

    The arena holds ``max_bytes`` (and always at least ``min_capacity`` cameras);
    past it the least recently used cameras give up their blocks (the others are
    moved together), and are computed again when asked for again: the limit costs
    time, never correctness.
    """

    def __init__(self, compute_many: ComputeMany, max_bytes: int = DEFAULT_LIBRARY_BYTES,
                 min_capacity: int = 64) -> None:
        self.compute_many = compute_many
        self.max_bytes = int(max_bytes)
        self.min_capacity = int(min_capacity)
        self.words = self.poses = 0  # of the grid's bit sets and the run, from the first camera
        self.arena = np.empty(0, dtype=np.uint64)  # allocated with the first camera
        self.offset = np.zeros(0, dtype=np.int64)  # per slot
        self.first = np.zeros(0, dtype=np.int64)
        self.length = np.zeros(0, dtype=np.int64)
        self.size = np.zeros(0, dtype=np.int64)  # per slot, its block's words
        # camera key -> slot, least recent first
        self._slots: collections.OrderedDict[CameraKey, int] = collections.OrderedDict()
        self._free: list[int] = []
        self._end = 0  # arena words in use, stored cameras' and given up ones'
        self._live = 0  # arena words of the stored cameras
        self._largest = 0  # the most arena words a camera took so far
        self.misses = self.evictions = 0  # cameras computed, blocks given up

    def __len__(self):
        return len(self._slots)

    def __contains__(self, camera):
        return camera_key(camera) in self._slots

    @property
    def camera_bytes(self) -> float:
        """Mean memory of a stored camera's sets [bytes] (0 before the first camera)."""
        return 8 * self._live / len(self._slots) if self._slots else 0.0

    @property
    def dense_camera_bytes(self) -> int:
        """Memory of one camera's sets over the whole grid [bytes]: what a camera
        took before its sets followed its frustum."""
        return 8 * self.words * (1 + self.poses)

    @property
    def nbytes(self) -> int:
        """Memory the stored cameras take [bytes]."""
        return 8 * self._live

    @property
    def index(self) -> NDArray[np.unsignedinteger]:
        """The arena's words as the blocks' word indices are kept: uint16 where the
        grid has at most 2^16 words (every block's range then fits), else uint32."""
        return self.arena.view(index_dtype(self.words))

    def blocks(self, slots: NDArray[np.int64]
               ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """(offset, first, length) of the slots' blocks, each (M,) int64."""
        return self.offset[slots], self.first[slots], self.length[slots]

    def row(self, slot: int, row: int) -> NDArray[np.uint64]:
        """(words,) uint64 whole bit set of one camera's row (0: in frustum; 1 + p:
        covered in pose p)."""
        out = np.zeros(self.words, dtype=np.uint64)
        first, n = int(self.first[slot]), int(self.length[slot])
        _decode(self.arena, self.index, int(self.offset[slot]), n, self.poses, row,
                out[first:first + n])
        return out

    def frusta_meet(self, slot: int, slots: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(L,) bool: whether the frustum of the camera in ``slot`` holds a voxel that
        the frustum of each camera in ``slots`` (L,) int64 holds too. Where it does
        not, no voxel counts both cameras: a move of one leaves what the other adds
        as it was."""
        offset, first = int(self.offset[slot]), int(self.first[slot])
        return self.frusta_meet_words(first, self.arena[offset:offset + int(self.length[slot])],
                                      slots)

    def frusta_meet_words(self, first: int, words: NDArray[np.uint64],
                          slots: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(L,) bool: whether the frustum of each camera in ``slots`` (L,) int64 (-1: no
        camera, never) holds a voxel of the set ``words`` (n,) uint64 over the grid's
        words [first, first + n)."""
        slots = np.asarray(slots, dtype=np.int64)
        out, real = np.zeros(len(slots), dtype=bool), slots >= 0
        meet = np.empty(int(real.sum()), dtype=bool)
        _frusta_meet(self.arena, first, words, *self.blocks(slots[real]), meet)
        out[real] = meet
        return out

    def _new_slot(self) -> int:
        if not self._free:
            grown = max(64, 2 * self.offset.size)
            self._free = list(range(grown - 1, self.offset.size - 1, -1))
            for name in ("offset", "first", "length", "size"):
                array = np.zeros(grown, dtype=np.int64)
                array[:getattr(self, name).size] = getattr(self, name)
                setattr(self, name, array)
        return self._free.pop()

    def _make_room(self, size: int, keep: set) -> None:
        """Gives up least recently used blocks not in ``keep`` until ``size`` words
        fit, and an eighth of the arena with them where that holds four such
        blocks or more (moving the blocks costs a pass over the arena: the headroom
        spreads it over the next cameras), then moves the stored blocks together at
        the arena's start."""
        headroom = self.arena.size // 8
        room = size + (headroom if headroom >= 4 * size else 0)
        for old in list(self._slots):  # least recently used first
            if self._live + room <= self.arena.size:
                break
            if old not in keep:
                slot = self._slots.pop(old)
                self._live -= int(self.size[slot])
                self._free.append(slot)
                self.evictions += 1
        arena = self.arena
        if self._live + size > arena.size:
            if len(self._slots) >= self.min_capacity:
                raise MemoryError("the visibility library cannot hold one layout's cameras")
            arena = np.empty(max(2 * arena.size, self._live + size), dtype=np.uint64)
        end = 0
        for slot in sorted(self._slots.values(), key=lambda s: self.offset[s]):
            block = int(self.size[slot])
            start = int(self.offset[slot])
            arena[end:end + block] = self.arena[start:start + block]  # overlaps move down
            self.offset[slot] = end
            end += block
        self.arena, self._end = arena, end

    def _store(self, key, visibility: CameraVisibility, keep: set) -> None:
        if not self.words:
            self.words, self.poses = visibility.words, visibility.covered.shape[0]
            self.arena = np.empty(self.max_bytes // 8, dtype=np.uint64)
        n, covered = visibility.in_frustum.size, visibility.covered
        base = np.empty(n, dtype=np.uint64)
        _majority_row(covered, base)
        # Pose by pose, the words that differ from the base row (in pose order, then
        # word order), and where each pose's start.
        changed = covered != base
        poses_of, words_of = np.nonzero(changed)
        starts = np.zeros(self.poses + 1, dtype=np.uint64)
        starts[1:] = np.cumsum(np.bincount(poses_of, minlength=self.poses))
        index_bytes = np.dtype(index_dtype(self.words)).itemsize
        size = block_words(n, self.poses, len(words_of), index_bytes)
        if self._end + size > self.arena.size:
            self._make_room(size, keep)
        slot = self._new_slot()
        start = self._end
        self.offset[slot], self.first[slot], self.length[slot] = start, visibility.first, n
        self.size[slot] = size
        table, values = start + 2 * n, start + 2 * n + self.poses + 1
        self.arena[start:start + n] = visibility.in_frustum
        self.arena[start + n:table] = base
        self.arena[table:values] = starts
        self.arena[values:values + len(words_of)] = covered[changed]
        at = 8 // index_bytes * (values + len(words_of))
        self.index[at:at + len(words_of)] = words_of
        self._end += size
        self._live += size
        self._largest = max(self._largest, size)
        self._slots[key] = slot

    @property
    def batch_cameras(self) -> int:
        """Cameras computed per batch: what a quarter of the limit holds at the
        largest camera so far (a few before the first camera)."""
        if not self._largest:
            return 4
        return max(1, self.max_bytes // (4 * 8 * self._largest))

    def ensure(self, cameras: Iterable[CameraPose], keep_all: bool = False) -> None:
        """Computes the cameras not stored yet, in batches that fit the limit.

        With ``keep_all`` (a layout's cameras) every one of ``cameras`` stays stored,
        or MemoryError; else, when they are more than the limit holds, the first
        computed give up their blocks to the later ones (they are computed again
        when a layout needs them).
        """
        missing: dict[CameraKey, CameraPose] = {}
        wanted = set()
        for camera in cameras:
            key = camera_key(camera)
            wanted.add(key)
            if key not in self._slots and key not in missing:
                missing[key] = camera
        self.misses += len(missing)
        todo = list(missing.items())
        while todo:
            size = self.batch_cameras
            batch, todo = todo[:size], todo[size:]
            # In render order: the batch's chunks are neighbours, and each is stored
            # as soon as it is done, not the whole batch held at once.
            batch = [batch[i] for i in render_order([camera for _, camera in batch])]
            for (key, _), visibility in zip(batch, self.compute_many([c for _, c in batch])):
                self._store(key, visibility, wanted if keep_all else {key})

    def slots(self, cameras: Sequence[CameraPose]) -> NDArray[np.int64]:
        """(M,) int64 slots of a layout's cameras, computing the missing ones."""
        keys = [camera_key(c) for c in cameras]
        self.ensure(cameras, keep_all=True)
        for key in keys:
            self._slots.move_to_end(key)
        return np.array([self._slots[key] for key in keys], dtype=np.int64)

    def statistics(self) -> dict:
        """Counts and memory, for progress lines and result files."""
        return {"cameras": len(self), "bytes": self.nbytes, "max_bytes": self.max_bytes,
                "camera_bytes": round(self.camera_bytes),
                "dense_camera_bytes": self.dense_camera_bytes, "misses": self.misses,
                "evictions": self.evictions}


class VoxelWeights:
    """Voxel volumes laid out for word-wide sums over bit sets.

    A set's volume is ``full`` times its bit count, corrected by ``delta`` for the
    few voxels at the grid's far faces that stick out of the work space: per word
    ``w``, entries ``offsets[w]:offsets[w + 1]`` of ``bits`` (int64, bit positions)
    and ``delta`` (float64, volume minus ``full`` [m3]).
    """

    def __init__(self, grid: VoxelGrid) -> None:
        volumes = grid.volumes()
        self.full = float(grid.size ** 3)
        delta = volumes - self.full
        partial = np.flatnonzero(np.abs(delta) > 1e-9 * self.full)
        words = word_count(grid.count)
        self.offsets = np.searchsorted(partial // 64, np.arange(words + 1)).astype(np.int64)
        self.bits = (partial % 64).astype(np.int64)
        self.delta = delta[partial]
        self.partial_words = np.flatnonzero(np.diff(self.offsets)).astype(np.int64)
        """(J,) int64: the words that hold partial voxels, ascending."""


def block_words(length: int, poses: int, changes: int, index_bytes: int = 4) -> int:
    """The arena words of one camera's block, over ``length`` words on ``poses``
    poses with ``changes`` covered words that differ from the base row's. In
    order: the in-frustum set (length), the base row (length: per word, the value
    most poses share), poses + 1 starts (where each pose's changes begin among
    them, as uint64), the changed words' values (changes) and their indices in the
    range (changes of ``index_bytes`` each, index_dtype's, packed into words)."""
    return 2 * length + poses + 1 + changes + -(-changes * index_bytes // 8)


def index_dtype(words: int) -> type[np.unsignedinteger]:
    """The dtype of the blocks' word indices in a library over ``words``-word sets."""
    return np.uint16 if words <= 2**16 else np.uint32


@numba.njit(cache=True, boundscheck=False)
def _frusta_meet(arena, first, words, offsets, firsts, lengths, out):
    """out[c]: whether block c's in-frustum words (the first of its block) share a bit
    with ``words``, the grid's words [first, first + words.size), where both cover."""
    for c in range(offsets.size):
        lo, hi = max(first, firsts[c]), min(first + words.size, firsts[c] + lengths[c])
        b = offsets[c] - firsts[c]
        meet = False
        for w in range(lo, hi):
            if words[w - first] & arena[b + w]:
                meet = True
                break
        out[c] = meet


@numba.njit(cache=True, boundscheck=False)
def _majority_row(covered, out):
    """out[j]: the value more than half of the rows of ``covered`` (P, n) hold in
    word j where one does (Boyer-Moore vote), else one of their values: a base
    row that most poses change least. One pass over the rows."""
    for j in range(covered.shape[1]):
        candidate, votes = covered[0, j], 0
        for p in range(covered.shape[0]):
            if votes == 0:
                candidate, votes = covered[p, j], 1
            elif covered[p, j] == candidate:
                votes += 1
            else:
                votes -= 1
        out[j] = candidate


@numba.njit(cache=True, inline="always")
def _changes(arena, index, offset, length, poses, row):
    """Where row ``row`` >= 1 of the block at ``offset`` keeps its changes from the
    base row: (start, end) among the block's changes, and the arena word of their
    values and the ``index`` element of their indices (block_words' layout)."""
    table = offset + 2 * length
    values = table + poses + 1
    return (np.int64(arena[table + row - 1]), np.int64(arena[table + row]), values,
            8 // index.itemsize * (values + np.int64(arena[table + poses])))


@numba.njit(cache=True, inline="always")
def _first_change(index, at, start, end, j):
    """The first of changes [start, end) at word j of the range or past it
    (bisection: their indices ascend)."""
    while start < end:
        mid = (start + end) >> 1
        if np.int64(index[at + mid]) < j:
            start = mid + 1
        else:
            end = mid
    return start


@numba.njit(cache=True, inline="always")
def _decode_span(arena, index, offset, first, length, poses, row, lo, hi, out):
    """Writes the grid's words [lo, hi) of row ``row`` (0: in frustum; 1 + p:
    covered in pose p) of the block at ``offset`` (over words [first, first +
    length) on ``poses`` poses) into ``out`` (hi - lo,): 0 outside the block."""
    out[:] = 0
    a, b = max(lo, first), min(hi, first + length)
    if a >= b:  # no block (an empty camera, slot -1 of a trial), or none of it
        return
    source = offset + (length if row else 0) - first
    out[a - lo:b - lo] = arena[source + a:source + b]
    if row == 0:
        return
    start, end, values, at = _changes(arena, index, offset, length, poses, row)
    for j in range(_first_change(index, at, start, end, a - first), end):
        w = first + np.int64(index[at + j])
        if w >= b:
            break
        out[w - lo] = arena[values + j]


@numba.njit(cache=True, inline="always")
def _decode(arena, index, offset, length, poses, row, out):
    """Writes row ``row`` of the block at ``offset`` (``length`` words) into ``out``
    (length,): _decode_span over the whole block."""
    _decode_span(arena, index, offset, 0, length, poses, row, 0, length, out)


def layout_volumes(library: VisibilityLibrary, slots: NDArray[np.int64], weights: VoxelWeights,
                   pose_indices: PoseIndices) -> tuple[NDArray[np.float64], float]:
    """Covered and in-sight volume of a layout, per pose.

    ``slots``: (M,) int64, the layout's cameras in ``library`` (M may be 0: nothing
    seen); ``pose_indices``: (K,) int64 poses to count. Returns (covered (K,)
    float64 [m3], in_sight float64 [m3]); the occluded volume is ``in_sight -
    covered`` and the volume out of sight ``workspace - in_sight`` (in-sight sets
    do not change with the pose).
    """
    out = np.zeros(len(pose_indices))
    in_sight = np.zeros(1)
    if len(slots):
        blocks = library.blocks(slots)
        for rows, into in ((_rows(pose_indices), out), (np.zeros(1, np.int64), in_sight)):
            _union_volumes(library.arena, library.index, *blocks, library.poses, rows,
                           library.words, weights.full, weights.offsets, weights.bits,
                           weights.delta, into)
    return out, float(in_sight[0])


def _rows(pose_indices: PoseIndices) -> NDArray[np.int64]:
    """(K,) int64 rows of a library block holding the poses' covered sets."""
    return 1 + np.asarray(pose_indices, dtype=np.int64)


def coverage_depth(library: VisibilityLibrary, slots: NDArray[np.int64], weights: VoxelWeights,
                   pose_indices: PoseIndices) -> NDArray[np.float64]:
    """(K, M) float64 [m3]: per pose, the volume covered by at least k = 1..M of the
    layout's M cameras (``slots``, (M,) int64; column k - 1 for k). Column 0 is the
    covered volume of :func:`layout_volumes`; the columns never increase."""
    out = np.zeros((len(pose_indices), len(slots)))
    if len(slots):
        _depth_volumes(library.arena, library.index, *library.blocks(slots), library.poses,
                       _rows(pose_indices), library.words, weights.full, weights.offsets,
                       weights.bits, weights.delta, out)
    return out


def region_ratios(library: VisibilityLibrary, slots: NDArray[np.int64], region_indices: ArrayLike,
                  region_weights: NDArray[np.float64], pose_indices: PoseIndices,
                  min_cameras: int = 1) -> NDArray[np.float64]:
    """Share of a region's free volume covered by at least ``min_cameras`` cameras,
    in each pose.

    ``region_indices``: (R,) int64 voxel indices of the region; ``region_weights``:
    (K, R) float64, per counted pose the overlap volume of each voxel with the region,
    0 where solid geometry fills the voxel. Returns (K,) float64 ratios, 1 where the
    region has no free volume.
    """
    out = np.empty(len(pose_indices))
    _region_ratios(library.arena, library.index, *library.blocks(slots), library.poses,
                   _rows(pose_indices),
                   np.asarray(region_indices, dtype=np.int64), region_weights,
                   int(min_cameras), out)
    return out


def region_bits(region_indices: ArrayLike) -> tuple[int, NDArray[np.uint64]]:
    """(first, bits): a region's voxels (R,) int64 indices as a bit set (n,) uint64 over
    the grid's words [first, first + n), the words they lie in (n 0 when none)."""
    indices = np.asarray(region_indices, dtype=np.int64)
    lo, hi = _region_span(indices)
    bits = np.zeros(hi - lo, dtype=np.uint64)
    np.bitwise_or.at(bits, (indices >> 6) - lo, np.uint64(1) << (indices & 63).astype(np.uint64))
    return int(lo), bits


def layout_labels(library: VisibilityLibrary, slots: NDArray[np.int64], pose: int,
                  num_voxels: int) -> NDArray[np.uint8]:
    """(num_voxels,) uint8 Algorithm 1 labels of a layout in pose index ``pose``."""
    in_sight = np.zeros(library.words, dtype=np.uint64)
    covered = np.zeros(library.words, dtype=np.uint64)
    for slot in slots:
        in_sight |= library.row(slot, 0)
        covered |= library.row(slot, 1 + pose)
    labels = np.full(num_voxels, OUT_OF_SIGHT, dtype=np.uint8)
    labels[unpack(in_sight, num_voxels)] = OCCLUDED
    labels[unpack(covered, num_voxels)] = COVERED
    return labels


def camera_counts(library: VisibilityLibrary, slots: NDArray[np.int64], pose: int,
                  num_voxels: int) -> NDArray[np.uint8]:
    """(num_voxels,) uint8: how many of a layout's cameras cover each voxel in pose
    index ``pose`` (what :func:`coverage_depth` counts, voxel by voxel)."""
    counts = np.zeros(num_voxels, dtype=np.uint8)
    for slot in slots:
        counts += unpack(library.row(slot, 1 + pose), num_voxels)
    return counts


def unpack(words: NDArray[np.uint64], num_voxels: int) -> NDArray[np.bool_]:
    """(num_voxels,) bool of a (words,) uint64 bit set."""
    return np.unpackbits(words.view(np.uint8), bitorder="little")[:num_voxels].astype(bool)


@numba.njit(cache=True, inline="always")
def popcount(x: np.uint64) -> np.uint64:
    """The number of bits set in a uint64 word (compiled code only)."""
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@numba.njit(cache=True, inline="always")
def _set_volume(words, lo, hi, full, offsets, bits, delta):
    """The volume of a bit set whose words outside [lo, hi) are 0 (VoxelWeights'
    layout of the voxel volumes)."""
    count = 0
    correction = 0.0
    for w in range(lo, hi):
        word = words[w]
        if word == 0:
            continue
        count += np.int64(popcount(word))
        for j in range(offsets[w], offsets[w + 1]):
            if (word >> np.uint64(bits[j])) & np.uint64(1):
                correction += delta[j]
    return count * full + correction


@numba.njit(cache=True, inline="always")
def _span(firsts, lengths, words):
    """[lo, hi): the words the blocks reach (lo >= hi when none)."""
    lo, hi = words, 0
    for c in range(firsts.size):
        if lengths[c]:
            lo = min(lo, firsts[c])
            hi = max(hi, firsts[c] + lengths[c])
    return lo, hi


@numba.njit(cache=True, boundscheck=False)
def _union_volumes(arena, index, offsets, firsts, lengths, poses, rows, words, full, woffsets,
                   bits, delta, out):
    """Per k, the volume of the union over the blocks (offsets, firsts, lengths) of
    their row rows[k]."""
    lo, hi = _span(firsts, lengths, words)
    union = np.zeros(words, dtype=np.uint64)
    scratch = np.empty(max(1, hi - lo), dtype=np.uint64)
    for k in range(rows.size):
        union[lo:hi] = 0
        for c in range(offsets.size):
            n, f = lengths[c], firsts[c]
            row, into = scratch[:n], union[f:f + n]  # views: a vectorized loop
            _decode(arena, index, offsets[c], n, poses, rows[k], row)
            for j in range(n):
                into[j] |= row[j]
        out[k] = _set_volume(union, lo, hi, full, woffsets, bits, delta)


@numba.njit(cache=True, boundscheck=False)
def _depth_volumes(arena, index, offsets, firsts, lengths, poses, rows, words, full, woffsets,
                   bits, delta, out):
    """out[k, j]: the volume of the voxels in at least j + 1 of the blocks' row
    rows[k]. Bit-sliced: ``at_least[j]`` is the set of voxels in at least j + 1 of
    the cameras taken so far; camera c's row adds itself to each level j where the
    voxel was in j cameras before (levels updated top down)."""
    m = offsets.size
    lo, hi = _span(firsts, lengths, words)
    at_least = np.zeros((m, words), dtype=np.uint64)
    scratch = np.empty(max(1, hi - lo), dtype=np.uint64)
    for k in range(rows.size):
        at_least[:, lo:hi] = 0
        for c in range(m):
            n, f = lengths[c], firsts[c]
            row = scratch[:n]
            _decode(arena, index, offsets[c], n, poses, rows[k], row)
            for j in range(c, 0, -1):
                into, below = at_least[j, f:f + n], at_least[j - 1, f:f + n]
                for w in range(n):
                    into[w] |= below[w] & row[w]
            into = at_least[0, f:f + n]
            for w in range(n):
                into[w] |= row[w]
        for j in range(m):
            out[k, j] = _set_volume(at_least[j], lo, hi, full, woffsets, bits, delta)


@numba.njit(cache=True, boundscheck=False)
def _region_ratios(arena, index, offsets, firsts, lengths, poses, rows, indices, weights,
                   min_cameras, out):
    """out[k]: the share of the region's weight (``weights[k]``, per voxel of
    ``indices``) in at least ``min_cameras`` of the blocks' row rows[k]."""
    m = offsets.size
    lo, hi = _region_span(indices)
    seen_words = np.empty((m, hi - lo), dtype=np.uint64)
    for k in range(rows.size):
        for c in range(m):  # the region's words of each camera's row, decoded once
            _decode_span(arena, index, offsets[c], firsts[c], lengths[c], poses, rows[k], lo,
                         hi, seen_words[c])
        seen = 0.0
        total = 0.0
        for r in range(indices.size):
            weight = weights[k, r]
            if weight == 0.0:
                continue
            total += weight
            i = indices[r]
            w, b = (i >> 6) - lo, np.uint64(i & 63)
            cameras = 0
            for c in range(m):
                if (seen_words[c, w] >> b) & np.uint64(1):
                    cameras += 1
                    if cameras >= min_cameras:
                        seen += weight
                        break
        out[k] = seen / total if total > 0.0 else 1.0


@numba.njit(cache=True)
def _region_span(indices):
    """[lo, hi): the words a region's voxel indices lie in (lo = hi when none)."""
    if indices.size == 0:
        return 0, 0
    return indices.min() >> 6, (indices.max() >> 6) + 1
