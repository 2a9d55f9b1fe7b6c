"""Tracing the terrain (method part 1): vertical rays through the evaluated depsgraph.

All terrain meshes, with their modifiers applied, go into one acceleration structure in world
space, built once per bake; only the collection the user chose is traced, never the
character's meshes. Every trace goes straight down, so a grid of the triangles' footprints
(core/heightgrid.py) answers whole batches at once, where a BVH would take one Python call a
ray.
"""

from __future__ import annotations

import time

import bpy
import numpy as np

from .core.errors import TerrainError
from .core.heightgrid import VerticalCaster
from .core.placement import TraceHits


def _is_part_of(obj: bpy.types.Object, armature: bpy.types.Object) -> bool:
    """True for meshes the armature deforms or carries: the character, not the ground."""
    parent = obj
    while parent is not None:
        if parent == armature:
            return True
        parent = parent.parent
    return any(
        m.type == 'ARMATURE' and m.object == armature for m in getattr(obj, "modifiers", ())
    )


def terrain_objects(collection: bpy.types.Collection, armature: bpy.types.Object) -> list:
    """Objects of ``collection`` (and its children) that can be ground."""
    return [
        o
        for o in collection.all_objects
        if o.type in {'MESH', 'CURVE', 'SURFACE', 'META', 'FONT'} and not _is_part_of(o, armature)
    ]


class TerrainTracer:
    """The terrain of one bake, traced straight down (world -Z), in batches."""

    def __init__(self, collection: bpy.types.Collection, armature, depsgraph) -> None:
        vertices, triangles = [], []
        for obj in terrain_objects(collection, armature):
            evaluated = obj.evaluated_get(depsgraph)
            mesh = evaluated.to_mesh()
            try:
                mesh.calc_loop_triangles()
                count = len(mesh.vertices)
                co = np.empty(count * 3)
                mesh.vertices.foreach_get("co", co)
                matrix = np.array(evaluated.matrix_world)
                world = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
                tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
                mesh.loop_triangles.foreach_get("vertices", tris)
                offset = sum(len(v) for v in vertices)
                vertices.append(world)
                triangles.append(tris.reshape(-1, 3) + offset)
            finally:
                evaluated.to_mesh_clear()
        if not triangles or sum(len(t) for t in triangles) == 0:
            raise TerrainError(
                f"Terrain collection '{collection.name}' has no faces to stand on: add the "
                "ground meshes to it"
            )
        self.triangle_count = int(sum(len(t) for t in triangles))
        self.rays = 0  # traced so far, and the time they took: for the report's phases
        self.seconds = 0.0
        self._caster = VerticalCaster(np.concatenate(vertices), np.concatenate(triangles))

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        clock = time.perf_counter()
        hits = self._caster.cast_down(points, above, below)
        self.rays += len(points)
        self.seconds += time.perf_counter() - clock
        return hits
