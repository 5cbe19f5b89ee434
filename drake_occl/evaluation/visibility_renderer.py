"""Computing CameraVisibility: each camera rendered on a run's poses, its sets packed.

:class:`VisibilityRenderer` holds one RgbdSensor per sensor model, moved per
camera. It renders cameras in chunks of neighbours (render_order, chunk_cameras),
window by window (the cameras that see the same robots) and pose by pose, without
the bodies none of a window's cameras can see (RenderCulling), takes over
an earlier pose's image where nothing in view moved (FrustumBodies), and packs
each camera's in-frustum and covered sets into bit sets with compiled loops
(_pack_in_frustum, _pack_covered). It is apart from the library that stores the
sets: a worker process (parallel/visibility_workers) builds a renderer only.
"""

from __future__ import annotations

import collections
import time
import typing
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.math import RigidTransform

from drake_occl.config.layout import camera_transform
from drake_occl.evaluation.frustum_bodies import FrustumBodies, same_view_groups
from drake_occl.evaluation.render_culling import RenderCulling, render_only
from drake_occl.evaluation.visibility_sets import CameraVisibility, DrawCost
from drake_occl.evaluation.voxel_bitsets import word_count
from drake_occl.perception.depth_camera import DepthCameraModel
from drake_occl.perception.occlusion_kernel import depth_thresholds, frustum_slab, project_voxels
from drake_occl.perception.scenario_sensors import scenario_sensor
from drake_occl.perception.voxel_grid import VoxelGrid
from drake_occl.systems.cell_diagram import CellDiagram, build_cell_diagram

if TYPE_CHECKING:
    from drake_occl.config.layout import CameraPose
    from drake_occl.config.scenario import Scenario

# Cameras rendered together, pose by pose (VisibilityRenderer.compute_many): their
# per-pose thresholds at detection resolution take 16 x poses x pixels x 4 bytes
# (13 MB for the default cell's 21 poses at 116 x 87).
RENDER_CHUNK = 16
# A chunk's sets are held, and sent back from a worker, together: at most this many
# bytes of them (one camera of the default cell takes 9 MB at 2 cm).
CHUNK_BYTES = 64 * 2**20
# A camera whose robots another window's hold is drawn with that window where the
# geometries this adds to the images, summed over the cameras, are at most this many:
# fewer posings and role changes against more geometry drawn. On the 6-cell line (8
# candidates a cell, CPU time, one run) 0 gave 13.9 ms an image, 60 12.2 (83 geometries),
# 120 12.2 (93 geometries).
MERGE_GEOMETRIES = 60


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
        render_only(self.cell, self.context)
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
            render_only(*self._cells[key])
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
        """The CameraVisibility of each camera, in order: window by window
        (:meth:`windows`, in pieces of at most :attr:`chunk_cameras`) and pose by
        pose with each pose's robots posed once per window, and without the bodies no
        camera of the window can see (RenderCulling). Posing the robots moves every
        geometry in the renderer, and VTK tests and draws each one in the view volume:
        in a line of cells that holds cells the camera cannot see. The bodies that
        stand still are drawn once per camera (:meth:`_still_images`). The images are
        the same as camera by camera with every body."""
        cameras = list(cameras)
        X_WCs = [camera_transform(camera) for camera in cameras]
        inside = [self.bodies(camera.sensor).inside(X_WC)
                  for camera, X_WC in zip(cameras, X_WCs)]
        out: list[CameraVisibility | None] = [None] * len(cameras)
        size = self.chunk_cameras
        for window in self.windows(cameras, inside):
            for piece in (window[k:k + size] for k in range(0, len(window), size)):
                thresholds, costs = self._render_window(
                    cameras[piece[0]].sensor, [X_WCs[i] for i in piece],
                    [inside[i] for i in piece])
                for i, images, cost in zip(piece, thresholds, costs):
                    out[i] = self._pack(cameras[i], X_WCs[i], images, cost)
        return typing.cast(list[CameraVisibility], out)

    def windows(self, cameras: Sequence[CameraPose],
                inside: Sequence[NDArray[np.bool_]] | None = None) -> list[list[int]]:
        """The cameras' indices in the windows they are drawn in, together: of one
        sensor, seeing the same robots (FrustumBodies.window), a camera whose robots
        another window's hold drawn with it where that pays (merge_windows). The
        windows follow each other along the axis the cameras spread most on
        (render_order), so neighbours share bodies and the roles change little
        between them. ``inside``: per camera, FrustumBodies.inside of its pose."""
        if inside is None:
            inside = [self.bodies(c.sensor).inside(camera_transform(c)) for c in cameras]
        rank = np.empty(len(cameras), dtype=np.float64)
        rank[render_order(cameras)] = np.arange(len(cameras))
        windows: list[list[int]] = []
        for sensor in dict.fromkeys(camera.sensor for camera in cameras):
            members = [i for i, camera in enumerate(cameras) if camera.sensor == sensor]
            bodies = self.bodies(sensor)
            windows += [[members[k] for k in window] for window in merge_windows(
                [bodies.window(inside[i]) for i in members],
                [inside[i].any(axis=0) & ~bodies.static for i in members],
                self.culling(sensor).sizes)]
        return sorted(windows, key=lambda window: float(rank[window].mean()))

    def window_order(self, cameras: Sequence[CameraPose]) -> list[int]:
        """The cameras' indices window after window (:meth:`windows`): chunks cut from
        this order (a library's batch) hold few windows."""
        return [i for window in self.windows(cameras) for i in window]

    def _render_window(self, sensor: str | None, X_WCs: list[RigidTransform],
                       inside: list[NDArray[np.bool_]]
                       ) -> tuple[list[list[Any]], list[DrawCost]]:
        """Per camera of one window (of ``sensor``, at X_WCs), per pose: the
        depth_thresholds of its pooled image, or the index of the earlier pose whose
        image it shares (FrustumBodies); and per camera what its images cost to draw
        (:meth:`_draw`). ``inside``: per camera, FrustumBodies.inside of its X_WC,
        (P, B) bool.

        The window is culled to what its cameras see, its roles change once and its
        robots are posed once per pose. Where the bodies in view both stand still and
        move, the still ones are drawn once per camera (:meth:`_still_images`) and
        each pose draws the moving ones; of the two passes, the one whose bodies the
        renderer shows more of already goes first (RenderCulling.changes): in turns,
        a window's second pass shows what the next window's first one needs, and a
        role changes once, not twice."""
        bodies = self.bodies(sensor)
        firsts = [same_view_groups(bodies.view_keys(X_WC, seen))
                  for X_WC, seen in zip(X_WCs, inside)]
        images: list[list[Any]] = [[None] * len(self.poses) for _ in X_WCs]
        costs = [DrawCost() for _ in X_WCs]
        cell, context = self._cell_of(sensor)
        model, culling = cell.camera_models[0], self.culling(sensor)
        seen = np.any([camera.any(axis=0) for camera in inside], axis=0)
        still = seen & bodies.static
        split = (self.draw_still_once and still.any()
                 and still.sum() < seen.sum())  # else one pass, as is
        stills = None
        if not split:
            culling.show(seen)
        else:
            if culling.changes(still) <= culling.changes(seen & ~still):
                stills = self._still_images(sensor, X_WCs, still, costs)
            culling.show(seen & ~still, min_hidden_share=0.0)
        held: list[tuple[int, int, NDArray[np.float32]]] = []  # until the stills come
        for p, q in enumerate(self.poses):
            if any(first[p] == p for first in firsts):
                cell.set_positions(context, q)
            for k, X_WC in enumerate(X_WCs):
                if firsts[k][p] < p:  # the same image as pose firsts[k][p]
                    images[k][p] = int(firsts[k][p])
                    continue
                pooled = self._draw(sensor, X_WC, costs[k])
                if split and stills is None:
                    held.append((k, p, pooled))
                    continue
                if stills is not None:
                    np.minimum(pooled, stills[k], out=pooled)
                images[k][p] = depth_thresholds(pooled, model, self.tolerance)
        if held:
            stills = self._still_images(sensor, X_WCs, still, costs)
            for k, p, pooled in held:
                np.minimum(pooled, stills[k], out=pooled)
                images[k][p] = depth_thresholds(pooled, model, self.tolerance)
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


def merge_windows(windows: Sequence[bytes], moving: Sequence[NDArray[np.bool_]],
                  sizes: NDArray[np.int64], limit: int = MERGE_GEOMETRIES) -> list[list[int]]:
    """The cameras' indices grouped in windows: those of one FrustumBodies.window
    (``windows``, per camera) together, and a window whose robots another's hold
    joined to it where the geometries that adds to the images, summed over the
    cameras of both, are at most ``limit``: fewer posings and role changes against
    more geometry drawn. ``moving``: per camera, (B,) bool, the moving bodies in its
    view in some pose; ``sizes``: (B,) int64, each body's perception geometries.
    Larger windows first, so each joins the window that adds the fewest."""
    groups: dict[bytes, list[int]] = collections.defaultdict(list)
    for i, window in enumerate(windows):
        groups[window].append(i)
    # Per window: its robots, its cameras, the moving bodies they see.
    found = [(frozenset(np.frombuffer(key, dtype=np.int64).tolist()), members,
              np.any([moving[i] for i in members], axis=0)) for key, members in groups.items()]
    found.sort(key=lambda w: (-len(w[0]), -int(sizes[w[2]].sum())))
    kept: list[tuple[frozenset[int], list[int], NDArray[np.bool_]]] = []
    for robots, members, shown in found:
        best, best_cost = None, limit + 1
        for k, (other, others, other_shown) in enumerate(kept):
            if robots <= other:
                both = int(sizes[shown | other_shown].sum())
                cost = (len(members) * (both - int(sizes[shown].sum()))
                        + len(others) * (both - int(sizes[other_shown].sum())))
                if cost < best_cost:
                    best, best_cost = k, cost
        if best is None:
            kept.append((robots, list(members), shown))
        else:
            other, others, other_shown = kept[best]
            kept[best] = (other, others + members, shown | other_shown)
    return [members for _, members, _ in kept]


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
