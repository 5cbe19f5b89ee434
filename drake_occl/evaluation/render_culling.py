"""Renders without the bodies no camera of a batch can see.

Posing the robots moves every geometry the renderer holds, and VTK tests and draws
each one against the camera's view volume, which ends at the far clipping plane (just
past the depth range: cell_diagram.FAR_CLIPPING); in a line of cells a camera's view
holds the geometry of cells it cannot see at all (with every body shown, a 3-cell
line's image took 1.13 times as long as culled, 12 cameras on 7 poses). A body that
FrustumBodies finds outside the frustum (up to the depth range) in every pose can add
nothing to the depth image: it is in front of no geometry that is in range. So
:class:`RenderCulling` takes the perception role of those bodies' geometries away in
the rendering context while a batch of cameras renders, and gives it back afterwards;
the depth images are the same, bit for bit (tests/evaluation/test_render_culling.py).
A body given its role back is drawn after the others: where two geometries' visible
faces lie in one plane over the same pixels (z-fighting), the order could pick the
other face's depth in the last bits; the cells here have no such faces, and the tests
compare renders after a cull with those before any.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import Role
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context

from drake_occl.systems.cell_diagram import CellDiagram

# Culling starts when it would hide at least this share of the perception
# geometries: a role taken and given back costs about as much as a fraction of a
# millisecond of rendering per geometry.
MIN_HIDDEN_SHARE = 0.25


class RenderCulling:
    """The bodies shown in one rendering context of ``cell``.

    ``body_indices``: (B,) int64 BodyIndex of the bodies with perception geometry,
    in FrustumBodies' order; :meth:`show` takes a (B,) bool mask over them.
    """

    def __init__(self, cell: CellDiagram, context: Context,
                 body_indices: NDArray[np.int64]) -> None:
        scene_graph, plant = cell.scene_graph, cell.plant
        inspector = scene_graph.model_inspector()
        self._geometries = [
            inspector.GetGeometries(plant.GetBodyFrameIdIfExists(BodyIndex(int(b))),
                                    Role.kPerception) for b in body_indices]
        self._properties = {g: inspector.GetPerceptionProperties(g)
                            for geometries in self._geometries for g in geometries}
        self.sizes = np.array([len(g) for g in self._geometries], dtype=np.int64)
        """(B,) int64: each body's perception geometries."""
        self._scene_graph, self._source = scene_graph, plant.get_source_id()
        self._context = scene_graph.GetMyMutableContextFromRoot(context)
        self.shown = np.ones(len(body_indices), dtype=bool)
        """(B,) bool: the bodies whose geometry the renderer draws now."""

    @property
    def shown_geometries(self) -> int:
        """The perception geometries the renderer draws now."""
        return int(self.sizes[self.shown].sum())

    def changes(self, wanted: NDArray[np.bool_]) -> int:
        """The geometries whose role :meth:`show` of exactly ``wanted`` (B,) bool
        would take or give back."""
        return int(self.sizes[self.shown != wanted].sum())

    def show(self, wanted: NDArray[np.bool_] | None = None,
             min_hidden_share: float = MIN_HIDDEN_SHARE) -> None:
        """Draws the bodies ``wanted`` (None: all) and hides the others, when that
        hides at least ``min_hidden_share`` of the geometries (else shows them all;
        0: exactly ``wanted``, as a render of a part of the scene needs)."""
        if wanted is None or self.sizes[~wanted].sum() < min_hidden_share * self.sizes.sum():
            wanted = np.ones_like(self.shown)
        for b in np.flatnonzero(self.shown & ~wanted):
            for geometry in self._geometries[b]:
                self._scene_graph.RemoveRole(self._context, self._source, geometry,
                                             Role.kPerception)
        for b in np.flatnonzero(~self.shown & wanted):
            for geometry in self._geometries[b]:
                self._scene_graph.AssignRole(self._context, self._source, geometry,
                                             self._properties[geometry])
        self.shown = np.array(wanted, dtype=bool)


def render_only(cell: CellDiagram, context: Context) -> None:
    """Removes from ``context``, which only renders, the plant's geometries without a
    perception role (its collision geometries). No depth image shows them, but
    posing the robots moves each of them, in the proximity engine too: on the 6-cell
    line that was most of what a posing costs. The context's other queries lose
    them; the diagram keeps them for its other contexts."""
    scene_graph, source = cell.scene_graph, cell.plant.get_source_id()
    inspector = scene_graph.model_inspector()
    perception = set(inspector.GetAllGeometryIds(Role.kPerception))
    mutable = scene_graph.GetMyMutableContextFromRoot(context)
    for geometry in inspector.GetAllGeometryIds():
        if geometry not in perception and inspector.BelongsToSource(geometry, source):
            scene_graph.RemoveGeometry(mutable, source, geometry)
