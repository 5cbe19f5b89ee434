"""Geometry the tests predict labels from, independently of the code under test."""

import numpy as np


def camera_frame_coordinates(X_WC, points):
    """(N, 3) world points in the camera frame C of X_WC."""
    return (points - X_WC.translation()) @ X_WC.rotation().matrix()


def ray_hits_box(origin, targets, lo, hi):
    """Slab test for rays origin + t (target - origin): (t_enter, t_exit) per target."""
    direction = targets - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - origin) / direction
        t2 = (hi - origin) / direction
    t_enter = np.nanmax(np.minimum(t1, t2), axis=1)
    t_exit = np.nanmin(np.maximum(t1, t2), axis=1)
    return t_enter, t_exit


def shadow_bounds(grid, X_WC, lo, hi, spread):
    """(exact, may, must): (grid.count,) bool predictions of one camera's shadow of
    the box [lo, hi] (the box included).

    exact: the segment from the camera to the voxel centre meets the box.
    ``spread``: how far in image coordinates (x / z, y / z) from a voxel's ray the
    rays that decide its depth can be (pooling blocks, rasterization), i.e. within
    e = z_max * spread in space at the box. Hence may (superset): the voxel's ray
    meets the box grown by e, beyond its nearest depth; must (subset): the ray meets
    the box shrunk by e, beyond its farthest depth plus the covered test's tolerance
    (half a voxel).
    """
    centres = grid.centres()
    o = X_WC.translation()
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    box_z = camera_frame_coordinates(X_WC, corners)[:, 2]
    e = box_z.max() * spread
    z_voxel = camera_frame_coordinates(X_WC, centres)[:, 2]
    t_in, t_out = ray_hits_box(o, centres, lo, hi)
    exact = (t_in <= t_out) & (t_out > 0) & (t_in <= 1)
    t_in, t_out = ray_hits_box(o, centres, lo - e, hi + e)
    may = (t_in <= t_out) & (t_out > 0) & (z_voxel > box_z.min())
    t_in, t_out = ray_hits_box(o, centres, lo + e, hi - e)
    must = (t_in <= t_out) & (t_out > 0) & (z_voxel > box_z.max() + grid.size / 2)
    return exact, may, must
