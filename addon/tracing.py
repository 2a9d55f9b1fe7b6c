"""Tracing the terrain (method part 1): vertical rays through the evaluated depsgraph.

All terrain meshes, with their modifiers applied, go into one BVH tree in world space, built
once per bake; only the collection the user chose is traced, never the character's meshes.
"""

from __future__ import annotations

import time

import bpy
import numpy as np
from mathutils.bvhtree import BVHTree

from .core.errors import TerrainError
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


class BVHTerrain:
    """The terrain of one bake, traced straight down (world -Z)."""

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
        self._tree = BVHTree.FromPolygons(
            np.concatenate(vertices).tolist(), np.concatenate(triangles).tolist()
        )

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        clock = time.perf_counter()
        count = len(points)
        hit = np.zeros(count, dtype=bool)
        location = np.zeros((count, 3))
        normal = np.tile([0.0, 0.0, 1.0], (count, 1))
        cast, down, distance = self._tree.ray_cast, (0.0, 0.0, -1.0), above + below
        # One call per ray is the BVH's only interface: keep the Python around it minimal.
        results = [cast((x, y, z + above), down, distance) for x, y, z in points.tolist()]
        found = [i for i, result in enumerate(results) if result[0] is not None]
        if found:
            hit[found] = True
            location[found] = [results[i][0] for i in found]
            faces = np.array([results[i][1] for i in found])
            # Faces wound either way: the ground's normal is the one facing the ray.
            normal[found] = faces * np.where(faces[:, 2:3] < 0, -1.0, 1.0)
        self.rays += count
        self.seconds += time.perf_counter() - clock
        return TraceHits(hit, location, normal)
