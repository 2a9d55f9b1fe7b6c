"""Vertical traces in batches: every trace Footfall makes goes straight down.

A BVH answers one ray per Python call; a bake asks tens of thousands. For vertical rays a
2D grid over the triangles' footprints is enough: each cell lists the triangles whose
footprint reaches it, and a whole batch of points is answered with array operations — the
highest triangle point under each query point inside its trace window is its hit.
"""

from __future__ import annotations

import numpy as np

from .placement import TraceHits

# Grid cells hold a few triangles each; a grid that would list more pairs than this is
# coarsened (a few huge triangles among many small ones).
_MAX_PAIRS = 20_000_000
# Barycentric slack, so a point on a shared edge hits one side or the other, never neither.
_EDGE = 1e-9


def _cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


class VerticalCaster:
    """Downward traces against triangles given in world space.

    Parameters
    ----------
    vertices : array, shape (V, 3)
    triangles : array of int, shape (T, 3)
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray) -> None:
        corners = np.asarray(vertices, dtype=float)[np.asarray(triangles)]
        twice_area = _cross2(corners[:, 1, :2] - corners[:, 0, :2], corners[:, 2, :2] - corners[:, 0, :2])
        # Faces seen edge-on from above (risers, walls) have no footprint: a vertical ray meets
        # the treads beside them instead.
        keep = np.abs(twice_area) > 1e-14
        self._corners = corners[keep]
        self._twice_area = twice_area[keep]
        normals = np.cross(self._corners[:, 1] - self._corners[:, 0], self._corners[:, 2] - self._corners[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self._normals = normals * np.where(normals[:, 2:3] < 0, -1.0, 1.0)
        if len(self._corners) == 0:
            self._origin, self._cell, self._shape = np.zeros(2), 1.0, (1, 1)
            self._start, self._members = np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64)
            return
        low = self._corners[:, :, :2].min(axis=1)
        high = self._corners[:, :, :2].max(axis=1)
        self._origin = low.min(axis=0)
        # About one triangle's footprint per cell (the geometric mean of its sides): long thin
        # triangles then fill a few cells each instead of crowding one.
        extent = np.maximum(high - low, 1e-9)
        cell = max(float(np.median(np.sqrt(extent[:, 0] * extent[:, 1]))), 1e-6)
        while True:
            first = np.floor((low - self._origin) / cell).astype(np.int64)
            last = np.floor((high - self._origin) / cell).astype(np.int64)
            span = last - first + 1
            if int((span[:, 0] * span[:, 1]).sum()) <= _MAX_PAIRS:
                break
            cell *= 2.0
        self._cell = cell
        self._shape = (int(last[:, 0].max()) + 1, int(last[:, 1].max()) + 1)
        # Every (triangle, cell) pair of each triangle's footprint rectangle, sorted by cell.
        counts = span[:, 0] * span[:, 1]
        triangle = np.repeat(np.arange(len(counts)), counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        width = span[triangle, 0]
        x = first[triangle, 0] + local % width
        y = first[triangle, 1] + local // width
        cells = x * self._shape[1] + y
        order = np.argsort(cells, kind="stable")
        self._members = triangle[order]
        self._start = np.searchsorted(cells[order], np.arange(self._shape[0] * self._shape[1] + 1))

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        """First hit going down from ``points + above`` to ``points - below``, per point."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        count = len(points)
        hit = np.zeros(count, dtype=bool)
        location = points.copy()
        normal = np.tile([0.0, 0.0, 1.0], (count, 1))
        if count == 0 or len(self._members) == 0:
            return TraceHits(hit, location, normal)
        index = np.floor((points[:, :2] - self._origin) / self._cell).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.array(self._shape)), axis=1)
        cell = np.where(inside, index[:, 0] * self._shape[1] + index[:, 1], 0)
        start = np.where(inside, self._start[cell], 0)
        counts = np.where(inside, self._start[cell + 1] - start, 0)
        query = np.repeat(np.arange(count), counts)
        offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        triangle = self._members[np.repeat(start, counts) + offset]
        a, b, c = (self._corners[triangle, k] for k in range(3))
        p = points[query, :2]
        area = self._twice_area[triangle]
        w_a = _cross2(b[:, :2] - p, c[:, :2] - p) / area
        w_b = _cross2(c[:, :2] - p, a[:, :2] - p) / area
        w_c = 1.0 - w_a - w_b
        z = w_a * a[:, 2] + w_b * b[:, 2] + w_c * c[:, 2]
        top, bottom = points[query, 2] + above, points[query, 2] - below
        valid = (w_a >= -_EDGE) & (w_b >= -_EDGE) & (w_c >= -_EDGE) & (z <= top) & (z >= bottom)
        if not valid.any():
            return TraceHits(hit, location, normal)
        query, triangle, z = query[valid], triangle[valid], z[valid]
        # The highest valid point per query: sort by (query, z) and take each query's last.
        order = np.lexsort((z, query))
        last = np.flatnonzero(np.append(query[order][1:] != query[order][:-1], True))
        chosen = order[last]
        hit[query[chosen]] = True
        location[query[chosen], 2] = z[chosen]
        normal[query[chosen]] = self._normals[triangle[chosen]]
        return TraceHits(hit, location, normal)
