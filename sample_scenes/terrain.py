"""Terrains described in numpy (no Blender): the surface's height, a point's clearance, and the
mesh that Blender gets, from the same numbers.

Three shapes cover every kind:

- :class:`Profile`: a polyline in (y, z) swept along X (stairs with vertical risers, slopes,
  flat ground);
- :class:`Boxes`: axis-aligned boxes standing on a flat floor (rubble);
- :class:`Grid`: heights on a regular grid, each cell two triangles split the same way
  (heightfields, a cross slope), so the description is exactly the mesh.

The **clearance** of a point is its height above the surface under it; inside the terrain it
is minus its depth, the distance to the nearest point of air (the smaller of the vertical depth
and the distance to the nearest surface other than the floor it stands on: a toe 4 mm past a
riser is 4 mm deep, not the riser's height). NaN where no terrain is under the point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MeshPart:
    """One Blender mesh object: vertices (V, 3) and faces (a list of index tuples)."""

    name: str
    vertices: np.ndarray
    faces: list


def _segment_distance(py, pz, a, b):
    """Distance from points (py, pz) to the segment a-b in the (y, z) plane."""
    d = b - a
    length2 = float(d @ d)
    u = np.clip(((py - a[0]) * d[0] + (pz - a[1]) * d[1]) / length2, 0.0, 1.0)
    return np.hypot(py - (a[0] + u * d[0]), pz - (a[1] + u * d[1]))


@dataclass(frozen=True)
class Profile:
    """Ground whose height depends on y only: ``points`` (P, 2) of (y, z) in order along the
    walk (y decreasing), two points at the same y make a vertical face (a riser); swept over
    ``|x - centre_x| <= half_width``."""

    kind: str
    points: np.ndarray
    half_width: float = 1.0
    centre_x: float = 0.0

    def height(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        z = np.full(x.shape, -np.inf)
        for a, b in zip(self.points[:-1], self.points[1:]):
            if a[0] == b[0]:
                continue
            low, high = min(a[0], b[0]), max(a[0], b[0])
            on = (y >= low - 1e-9) & (y <= high + 1e-9)
            u = (y - a[0]) / (b[0] - a[0])
            z = np.where(on, np.maximum(z, a[1] + u * (b[1] - a[1])), z)  # on a riser: the top
        inside = np.isfinite(z) & (np.abs(x - self.centre_x) <= self.half_width + 1e-9)
        return np.where(inside, z, np.nan)

    def clearance(self, points):
        points = np.asarray(points, dtype=float)
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        above = z - self.height(x, y)
        depth = self.half_width - np.abs(x - self.centre_x)  # out through the side
        for a, b in zip(self.points[:-1], self.points[1:]):
            depth = np.minimum(depth, _segment_distance(y, z, a, b))
        return np.where(above >= 0, above, -np.minimum(depth, -above))

    def meshes(self) -> list[MeshPart]:
        half = self.half_width
        vertices = np.array([(self.centre_x + sx, y, z) for y, z in self.points for sx in (-half, half)])
        faces = [(2 * i, 2 * i + 1, 2 * i + 3, 2 * i + 2) for i in range(len(self.points) - 1)]
        return [MeshPart(self.kind.title().replace("_", ""), vertices, faces)]


@dataclass(frozen=True)
class Boxes:
    """Boxes (N, 6) of ``x0, x1, y0, y1, z0 = 0, z1`` on a floor z = 0 spanning ``floor``
    (x0, x1, y0, y1); boxes neither overlap nor touch."""

    kind: str
    boxes: np.ndarray
    floor: tuple

    def _inside_floor(self, x, y):
        x0, x1, y0, y1 = self.floor
        return (x >= x0 - 1e-9) & (x <= x1 + 1e-9) & (y >= y0 - 1e-9) & (y <= y1 + 1e-9)

    def height(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        z = np.zeros(x.shape)
        for x0, x1, y0, y1, _z0, z1 in self.boxes:
            on = (x >= x0 - 1e-9) & (x <= x1 + 1e-9) & (y >= y0 - 1e-9) & (y <= y1 + 1e-9)
            z = np.where(on, np.maximum(z, z1), z)
        return np.where(self._inside_floor(x, y), z, np.nan)

    def clearance(self, points):
        points = np.asarray(points, dtype=float)
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        above = z - self.height(x, y)
        # The nearest air: above some box's top or above the floor, reached across the
        # ground's plan (boxes do not touch, so leaving a box's plan reaches the floor).
        depth = np.full(x.shape, np.inf)
        to_floor = np.zeros(x.shape)
        for x0, x1, y0, y1, _z0, z1 in self.boxes:
            dx = np.maximum(np.maximum(x0 - x, x - x1), 0.0)
            dy = np.maximum(np.maximum(y0 - y, y - y1), 0.0)
            depth = np.minimum(depth, np.hypot(np.hypot(dx, dy), np.maximum(z1 - z, 0.0)))
            inside = (dx == 0) & (dy == 0)
            to_floor = np.where(inside, np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y]), to_floor)
        depth = np.minimum(depth, np.hypot(to_floor, np.maximum(-z, 0.0)))
        return np.where(above >= 0, above, -np.minimum(depth, -above))

    def meshes(self) -> list[MeshPart]:
        x0, x1, y0, y1 = self.floor
        floor = MeshPart("Floor", np.array([(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)], float),
                         [(0, 1, 2, 3)])
        vertices, faces = [], []
        for bx0, bx1, by0, by1, bz0, bz1 in self.boxes:
            b = len(vertices)
            vertices += [(x, y, z) for z in (bz0, bz1) for y in (by0, by1) for x in (bx0, bx1)]
            faces += [(b + 0, b + 2, b + 3, b + 1), (b + 4, b + 5, b + 7, b + 6),
                      (b + 0, b + 1, b + 5, b + 4), (b + 2, b + 6, b + 7, b + 3),
                      (b + 0, b + 4, b + 6, b + 2), (b + 1, b + 3, b + 7, b + 5)]
        parts = [floor]
        if vertices:
            parts.append(MeshPart("Rubble", np.array(vertices, float), faces))
        return parts


@dataclass(frozen=True)
class Grid:
    """Heights ``z`` (NY + 1, NX + 1) at x = x0 + i dx, y = y0 + j dy; each cell is split
    along its diagonal from (i, j) to (i + 1, j + 1)."""

    kind: str
    x0: float
    y0: float
    dx: float
    dy: float
    z: np.ndarray

    def _cell(self, x, y):
        ny, nx = self.z.shape[0] - 1, self.z.shape[1] - 1
        fx, fy = (x - self.x0) / self.dx, (y - self.y0) / self.dy
        inside = (fx >= -1e-9) & (fx <= nx + 1e-9) & (fy >= -1e-9) & (fy <= ny + 1e-9)
        i = np.clip(np.floor(fx), 0, nx - 1).astype(int)
        j = np.clip(np.floor(fy), 0, ny - 1).astype(int)
        u, v = np.clip(fx - i, 0.0, 1.0), np.clip(fy - j, 0.0, 1.0)
        z00, z10 = self.z[j, i], self.z[j, i + 1]
        z01, z11 = self.z[j + 1, i], self.z[j + 1, i + 1]
        lower = u >= v  # the triangle (i, j), (i + 1, j), (i + 1, j + 1)
        height = np.where(lower, z00 + u * (z10 - z00) + v * (z11 - z10), z00 + v * (z01 - z00) + u * (z11 - z01))
        slope_x = np.where(lower, z10 - z00, z11 - z01) / self.dx
        slope_y = np.where(lower, z11 - z10, z01 - z00) / self.dy
        return inside, height, slope_x, slope_y

    def height(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        inside, height, _, _ = self._cell(x, y)
        return np.where(inside, height, np.nan)

    def clearance(self, points):
        points = np.asarray(points, dtype=float)
        inside, height, slope_x, slope_y = self._cell(points[..., 0], points[..., 1])
        above = points[..., 2] - height
        # Inside: the distance to the triangle's plane (the surface bends over metres, the
        # depths measured are millimetres).
        tilt = np.sqrt(1.0 + slope_x**2 + slope_y**2)
        return np.where(inside, np.where(above >= 0, above, above / tilt), np.nan)

    def meshes(self) -> list[MeshPart]:
        ny, nx = self.z.shape[0] - 1, self.z.shape[1] - 1
        gx, gy = np.meshgrid(self.x0 + self.dx * np.arange(nx + 1), self.y0 + self.dy * np.arange(ny + 1))
        vertices = np.stack([gx, gy, self.z], -1).reshape(-1, 3)
        index = np.arange(vertices.shape[0]).reshape(ny + 1, nx + 1)
        a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
        c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
        faces = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)])
        return [MeshPart(self.kind.title().replace("_", ""), vertices, faces)]
