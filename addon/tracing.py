"""Tracing the terrain: vertical rays through the evaluated depsgraph.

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


def world_triangles(collection: bpy.types.Collection, armature, depsgraph) -> tuple[np.ndarray, np.ndarray]:
    """The ground of ``collection`` as Blender evaluates it (modifiers applied), in world
    space: vertices ``(V, 3)`` and triangles ``(T, 3)`` of vertex indices."""
    vertices, triangles = [], []
    offset = 0
    for obj in terrain_objects(collection, armature):
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            mesh.calc_loop_triangles()
            co = np.empty(len(mesh.vertices) * 3)
            mesh.vertices.foreach_get("co", co)
            matrix = np.array(evaluated.matrix_world)
            vertices.append(co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3])
            tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
            mesh.loop_triangles.foreach_get("vertices", tris)
            triangles.append(tris.reshape(-1, 3) + offset)
            offset += len(mesh.vertices)
        finally:
            evaluated.to_mesh_clear()
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(vertices), np.concatenate(triangles)


class TerrainTracer:
    """The terrain of one bake, traced straight down (world -Z), in batches, with the bake's
    trace window: ``above`` and ``below`` are the ``settings``' Trace Above and Trace Below (a
    :class:`.core.clip.BakeSettings`, or the armature's settings group)."""

    def __init__(self, collection: bpy.types.Collection, armature, depsgraph, settings) -> None:
        vertices, triangles = world_triangles(collection, armature, depsgraph)
        if len(triangles) == 0:
            raise TerrainError(
                f"Terrain collection '{collection.name}' has no faces to stand on: add the "
                "ground meshes to it"
            )
        self.triangle_count = len(triangles)
        self.above, self.below = settings.trace_above, settings.trace_below
        self.rays = 0  # traced so far, and the time they took: for the report's phases
        self.seconds = 0.0
        self._caster = VerticalCaster(vertices, triangles)

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        return self._timed(self._caster.cast_down, points, above, below)

    def heights(self, points: np.ndarray, above, below) -> np.ndarray:
        return self._timed(self._caster.heights, points, above, below)

    def _timed(self, trace, points, above, below):
        clock = time.perf_counter()
        result = trace(points, above, below)
        self.rays += len(points)
        self.seconds += time.perf_counter() - clock
        return result
