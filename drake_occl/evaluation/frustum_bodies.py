"""Which bodies a camera can see, and which poses look alike to it.

A depth image shows only geometry inside the camera's frustum: the four planes
through its pinhole and the pixel grid's edges, up to the depth range's far end
(geometry farther along the optical axis reads "too far" wherever it is). So two
poses whose bodies inside the frustum are at the same poses, exactly, give the
same depth image, and :class:`FrustumBodies` names each pose by what the camera
can see of it (:meth:`FrustumBodies.view_keys`): poses with equal keys render
alike, and the renderer renders the first only.

"Inside" is decided conservatively, per geometry: a sphere around the geometry's
bounding box (Drake's ``CalcObb``, meshes included) against the frustum's planes,
each widened by a pixel margin. A geometry without a bounding box (a half space)
or whose box cannot be computed makes its body count as inside in every pose.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Role
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex, RigidBody
from pydrake.systems.sensors import CameraConfig

from drake_occl.perception.geometry_bounds import bounding_sphere
from drake_occl.systems.cell_diagram import CellDiagram

# The frustum's side planes are widened by this many pixels: rounding in the
# renderer's projection never puts a fragment of an "outside" geometry on the image.
PIXEL_MARGIN = 2.0


class FrustumBodies:
    """The bodies with perception geometry of a cell, their bounding spheres, and
    their poses in a fixed list of plant positions.

    ``positions``: (P, num_positions) float64. Attributes: ``body_poses`` (P, B, 3,
    4) float64, X_WB of each body with geometry in each pose; ``centers`` (G, 3)
    float64 and ``radii`` (G,) float64, each geometry's bounding sphere in its
    body's frame; ``owner`` (G,) int64, its body's index among the B;
    ``always_inside`` (B,) bool, the bodies without a bounding sphere;
    ``body_indices`` (B,) int64, their BodyIndex in the plant (the same in every
    diagram built from the scenario); ``instances`` (B,) int64, their model
    instance (a robot, a fixture); ``static`` (B,) bool, the bodies at the same
    pose, exactly, in every one of the positions (welded fixtures, robot bases).
    """

    def __init__(self, cell: CellDiagram, camera: CameraConfig,
                 positions: NDArray[np.float64]) -> None:
        plant, inspector = cell.plant, cell.scene_graph.model_inspector()
        bodies: list[RigidBody] = []
        centers, radii, owner, always_inside = [], [], [], []
        for index in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(index))
            frame = plant.GetBodyFrameIdIfExists(body.index())
            geometries = ([] if frame is None
                          else inspector.GetGeometries(frame, Role.kPerception))
            if not geometries:
                continue
            unbounded = False
            for geometry in geometries:
                sphere = bounding_sphere(inspector, geometry)
                if sphere is None:
                    unbounded = True
                    continue
                centers.append(sphere[0])
                radii.append(sphere[1])
                owner.append(len(bodies))
            always_inside.append(unbounded)
            bodies.append(body)
        self.centers = np.array(centers, dtype=np.float64).reshape(-1, 3)
        self.radii = np.array(radii, dtype=np.float64)
        self.owner = np.array(owner, dtype=np.int64)
        self.always_inside = np.array(always_inside, dtype=bool)
        self.body_indices = np.array([int(body.index()) for body in bodies], dtype=np.int64)
        self.instances = np.array([int(body.model_instance()) for body in bodies],
                                  dtype=np.int64)
        context = plant.CreateDefaultContext()
        self.body_poses = np.empty((len(positions), len(bodies), 3, 4))
        for p, q in enumerate(positions):
            plant.SetPositions(context, q)
            for b, body in enumerate(bodies):
                self.body_poses[p, b] = plant.EvalBodyPoseInWorld(context, body).GetAsMatrix34()
        self.static = np.all(self.body_poses == self.body_poses[:1], axis=(0, 2, 3))
        # What every camera tests: each geometry's sphere centre in the world per pose
        # (P, G, 3), and which body owns it (G, B).
        X_WG = self.body_poses[:, self.owner]
        self._centers_W = np.einsum("pgij,gj->pgi", X_WG[..., :3], self.centers) + X_WG[..., 3]
        self._owns = self.owner[:, None] == np.arange(len(bodies))[None]
        self._planes, self._far = _frustum_planes(camera)

    @property
    def num_bodies(self) -> int:
        return len(self.always_inside)

    def inside(self, X_WC: RigidTransform) -> NDArray[np.bool_]:
        """(P, B) bool: per pose, the bodies some of whose geometry may lie inside the
        frustum of a camera at X_WC (never false where a geometry is inside)."""
        X_CW = X_WC.inverse()
        centers_C = self._centers_W @ X_CW.rotation().matrix().T + X_CW.translation()
        # Signed distances to the side planes (inward normals, through the pinhole)
        # and to the far plane; a sphere farther out than its radius from one is out.
        side = centers_C @ self._planes.T  # (P, G, 4)
        far = self._far - centers_C[..., 2]
        radii = self.radii * (1 + 1e-9) + 1e-9
        geometry_in = (side >= -radii[None, :, None]).all(axis=2) & (far >= -radii[None])
        # A body is inside where one of its geometries is: (P, G) @ (G, B) counts them.
        return (geometry_in.astype(np.int64) @ self._owns > 0) | self.always_inside

    def window(self, inside: NDArray[np.bool_]) -> bytes:
        """The window of a camera whose frustum holds the bodies ``inside`` (P, B) bool
        (:meth:`inside`) in some pose: the model instances of the moving bodies among
        them, as bytes. Cameras of one window are drawn together (VisibilityRenderer):
        in a line of cells, those that see the same robots."""
        moving = inside.any(axis=0) & ~self.static
        return np.unique(self.instances[moving]).tobytes()

    def view_keys(self, X_WC: RigidTransform, inside: NDArray[np.bool_] | None = None
                  ) -> list[bytes]:
        """Per pose, what a camera at X_WC can see of it: which bodies are inside its
        frustum and their poses X_WB, as bytes. Poses with equal keys give the same
        depth image. ``inside``: :meth:`inside` of X_WC, when already computed."""
        inside = self.inside(X_WC) if inside is None else inside
        return [row.tobytes() + self.body_poses[p, row].tobytes()
                for p, row in enumerate(inside)]


def _frustum_planes(camera: CameraConfig) -> tuple[np.ndarray, float]:
    """(4, 3) float64 unit inward normals of the frustum's side planes in the camera
    frame (x right, y down, z along the optical axis), and its far end [m]: the
    depth range's (farther geometry reads "too far" wherever it is)."""
    _, depth_camera = camera.MakeCameras()
    k = depth_camera.core().intrinsics()
    fx, fy, cx, cy = k.focal_x(), k.focal_y(), k.center_x(), k.center_y()
    # Pixel u = fx x / z + cx lies in [-margin, width + margin], v likewise.
    left, right = cx + PIXEL_MARGIN, k.width() - cx + PIXEL_MARGIN
    top, bottom = cy + PIXEL_MARGIN, k.height() - cy + PIXEL_MARGIN
    planes = np.array([[fx, 0, left], [-fx, 0, right], [0, fy, top], [0, -fy, bottom]],
                      dtype=np.float64)
    planes /= np.linalg.norm(planes, axis=1, keepdims=True)
    return planes, float(depth_camera.depth_range().max_depth())


def same_view_groups(keys: Sequence[bytes]) -> NDArray[np.int64]:
    """(P,) int64: per pose, the first pose with its key (itself when new)."""
    first: dict[bytes, int] = {}
    return np.array([first.setdefault(key, p) for p, key in enumerate(keys)], dtype=np.int64)
