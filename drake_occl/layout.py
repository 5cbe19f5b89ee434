"""Camera layouts: where each camera is mounted and where it looks.

A layout file (docs/design.md, section 5) lists cameras by position and by yaw, pitch and
roll in degrees. :func:`camera_pose_in_world` is the one place that turns those
angles into Drake's camera frame (+z forward, +x right, +y down).
"""

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed
from pydrake.math import RigidTransform, RotationMatrix

from drake_occl.atomic_files import write_atomic
from drake_occl.errors import InputError
from drake_occl.yaml_files import load_typed


@dataclasses.dataclass
class CameraPose:
    """One camera: ``yaw_deg`` about world +z (0 looks along +x, counter-clockwise
    positive), ``pitch_deg`` below the horizon (90 looks straight down),
    ``roll_deg`` about the optical axis."""

    name: str = ""
    position: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0


@dataclasses.dataclass
class Layout:
    """The cameras of a cell."""

    cameras: list[CameraPose] = dataclasses.field(default_factory=list)


def camera_pose_in_world(position, yaw, pitch, roll=0.0) -> RigidTransform:
    """X_WC of a camera at ``position`` looking along (yaw, pitch), angles in radians.

    C is Drake's camera frame: +z along the optical axis, +x to the image's right,
    +y down the image. Roll turns C about its own +z.
    """
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    forward = np.array([cp * cy, cp * sy, -sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(forward, right)
    R_WC0 = RotationMatrix(np.column_stack([right, down, forward]))
    return RigidTransform(R_WC0 @ RotationMatrix.MakeZRotation(roll), np.asarray(position, float))


def camera_transform(camera: CameraPose) -> RigidTransform:
    """X_WC of a layout entry."""
    return camera_pose_in_world(
        camera.position, np.radians(camera.yaw_deg), np.radians(camera.pitch_deg),
        np.radians(camera.roll_deg))


def load_layout(path) -> Layout:
    """Loads and checks a layout file; raises InputError naming the file and field."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, None, "no such layout file")
    layout = load_typed(path, Layout)
    if not layout.cameras:
        raise InputError(path, "cameras", "a layout needs at least one camera")
    names = set()
    for i, camera in enumerate(layout.cameras):
        if len(camera.position) != 3:
            raise InputError(path, f"cameras[{i}].position",
                             f"expected [x, y, z], got {camera.position}")
        if not camera.name:
            camera.name = f"cam{i}"
        if camera.name in names:
            raise InputError(path, f"cameras[{i}].name", f"duplicate camera name '{camera.name}'")
        names.add(camera.name)
    return layout


def layout_to_yaml(layout: Layout) -> str:
    """The text of a layout file."""
    return yaml_dump_typed(layout)


def save_layout(path, layout: Layout):
    """Writes a layout file atomically."""
    write_atomic(path, layout_to_yaml(layout))
