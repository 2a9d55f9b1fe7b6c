"""Vertical traces in batches: every trace Footfall makes goes straight down.

A BVH answers one ray per Python call; a bake asks tens of thousands. For vertical rays a
2D grid over the triangles' footprints is enough: each cell lists the triangles whose
footprint reaches it, and a whole batch of points is answered with array operations — the
highest triangle point under each query point inside its trace window is its hit. Each cell
also knows its height range, so a trace whose window misses it (a foot high over a step)
costs one comparison, not one per triangle; and where one triangle covers the whole cell above
all the others (a tread over the box's bottom and the floor, a heightfield's cell inside one of
its triangles), a trace that reaches it meets only that one.
"""

from __future__ import annotations

import numpy as np

from . import arrays
from .placement import TraceHits

# Cells start as wide as a typical triangle's narrow side. A grid that would list more
# (triangle, cell) pairs than this is coarsened (a few huge triangles among many small ones)...
_MAX_PAIRS = 20_000_000
_CELLS_PER_TRIANGLE = 12
_MIN_PAIRS = 250_000  # below this a grid builds in milliseconds: no reason to coarsen it
# ... and one of few pairs refined, up to this many pairs (built in a millisecond or two): a
# cell far smaller than its triangles lies inside one of them, so a trace there meets that one
# alone (see VerticalCaster._covering_triangles) where a triangle-wide cell, straddling their
# edges, holds four (two per rectangle face). (Finer still builds longer, 10 ms at 100,000
# pairs, and traces no faster.)
_REFINED_PAIRS = 40_000
_REFINEMENTS = 3
# No more cells than this in all, however the triangles lie (the empty ones cost memory too).
_MAX_CELLS = 4_000_000
# Points traced at once: enough to amortise numpy's per-call cost, few enough that the
# per-candidate arrays (a few per point) stay in the processor's cache; eight times as many
# take two and a half times as long a point.
_BATCH = 1 << 13
# Pairs a grid's build checks at once (see _reaches), for the same reason.
_BUILD_BATCH = 1 << 16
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
        self._planes = _planes(self._corners, self._twice_area)
        normals = np.cross(self._corners[:, 1] - self._corners[:, 0], self._corners[:, 2] - self._corners[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self._normals = normals * np.where(normals[:, 2:3] < 0, -1.0, 1.0)
        if len(self._corners) == 0:
            self._origin, self._cell, self._shape = np.zeros(2), 1.0, (1, 1)
            self._start, self._members = np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64)
            self._cell_low, self._cell_high = np.full(1, np.inf), np.full(1, -np.inf)
            self._cover = np.full(1, -1, dtype=np.int64)
            return
        low = self._corners[:, :, :2].min(axis=1)
        high = self._corners[:, :, :2].max(axis=1)
        self._origin = low.min(axis=0)
        self._cell = _cell_size(low, high, self._origin)
        first = np.floor((low - self._origin) / self._cell).astype(np.int64)
        last = np.floor((high - self._origin) / self._cell).astype(np.int64)
        span = last - first + 1
        self._shape = (int(last[:, 0].max()) + 1, int(last[:, 1].max()) + 1)
        # Every (triangle, cell) pair of each triangle's footprint rectangle, then only the
        # cells the triangle itself reaches (half its rectangle, for a typical triangle), sorted
        # by cell.
        triangle, local = arrays.concatenated_ranges(np.zeros(len(span), dtype=np.int64), span[:, 0] * span[:, 1])
        width = span[triangle, 0]
        x = first[triangle, 0] + local % width
        y = first[triangle, 1] + local // width
        reached, covered = self._reaches(triangle, x, y)
        triangle, cells, covered = triangle[reached], (x * self._shape[1] + y)[reached], covered[reached]
        order = np.argsort(cells, kind="stable")
        self._members, cells, covered = triangle[order], cells[order], covered[order]
        per_cell = np.bincount(cells, minlength=self._shape[0] * self._shape[1])
        self._start = np.concatenate([[0], np.cumsum(per_cell)])
        # Each cell's height range: a trace whose window misses it meets none of its triangles.
        occupied = np.flatnonzero(np.diff(self._start) > 0)
        heights = self._corners[:, :, 2]
        self._cell_low = np.full(self._shape[0] * self._shape[1], np.inf)
        self._cell_high = np.full(self._shape[0] * self._shape[1], -np.inf)
        self._cell_low[occupied] = np.minimum.reduceat(heights.min(axis=1)[self._members], self._start[occupied])
        self._cell_high[occupied] = np.maximum.reduceat(heights.max(axis=1)[self._members], self._start[occupied])
        self._cover = self._covering_triangles(cells, covered, heights.max(axis=1), occupied)

    def _covering_triangles(self, cells, covered, top, occupied) -> np.ndarray:
        """Per cell, the triangle that covers the whole cell higher than every other triangle
        of the cell reaches anywhere (-1 where there is none): the first hit of any trace in the
        cell that reaches it. ``cells`` and ``covered`` (whether the triangle covers its cell)
        per pair, sorted by cell; ``top``: each triangle's highest corner."""
        cover = np.full(self._shape[0] * self._shape[1], -1, dtype=np.int64)
        pairs = np.flatnonzero(covered)
        if pairs.size == 0:
            return cover
        # A plane's lowest point over the square is its centre's height less half the cell
        # times its slopes' sizes.
        a_x, a_y, a_z, z_x, z_y = self._planes[[0, 1, 6, 7, 8]][:, self._members[pairs]]
        column, row = np.divmod(cells[pairs], self._shape[1])
        centre_x = self._origin[0] + (column + 0.5) * self._cell
        centre_y = self._origin[1] + (row + 0.5) * self._cell
        lowest = np.full(len(cells), -np.inf)
        lowest[pairs] = (a_z + z_x * (centre_x - a_x) + z_y * (centre_y - a_y)
                         - 0.5 * self._cell * (np.abs(z_x) + np.abs(z_y)))
        starts = self._start[occupied]
        best = np.repeat(np.maximum.reduceat(lowest, starts), np.diff(self._start)[occupied])
        candidate = np.flatnonzero((lowest == best) & covered)
        candidate = candidate[np.concatenate([[True], cells[candidate[1:]] != cells[candidate[:-1]]])]
        others = top[self._members]
        others[candidate] = -np.inf
        highest_other = np.maximum.reduceat(others, starts)
        above_others = lowest[candidate] > highest_other[np.searchsorted(occupied, cells[candidate])]
        cover[cells[candidate[above_others]]] = self._members[candidate[above_others]]
        return cover

    def _reaches(self, triangle: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whether each triangle's footprint reaches cell ``(x, y)`` (the closed square), with
        the traces' own edge slack: no edge of the triangle has the whole square outside it;
        and whether it covers the cell: every edge has the whole square inside it."""
        reached = np.ones(len(triangle), dtype=bool)
        covered = np.ones(len(triangle), dtype=bool)
        half = self._cell / 2.0
        winding = np.sign(self._twice_area)
        slack = _EDGE * np.abs(self._twice_area)
        for start, end in ((0, 1), (1, 2), (2, 0)):
            origin = self._corners[:, start, :2]
            edge = self._corners[:, end, :2] - origin
            # How far the square's centre is on the triangle's side of the edge, plus how far
            # its farthest corner reaches past the centre: below zero, all of it is outside.
            offset_x = (self._origin[0] + 0.5 * self._cell - origin[:, 0]) * winding
            offset_y = (self._origin[1] + 0.5 * self._cell - origin[:, 1]) * winding
            reach = half * (np.abs(edge[:, 0]) + np.abs(edge[:, 1])) + slack
            # side = winding * cross(edge, centre - origin), linear in the cell's (x, y).
            base = edge[:, 0] * offset_y - edge[:, 1] * offset_x + reach
            per_x, per_y = -edge[:, 1] * winding * self._cell, edge[:, 0] * winding * self._cell
            for block in range(0, len(triangle), _BUILD_BATCH):
                part = slice(block, block + _BUILD_BATCH)
                t = triangle[part]
                inside = base[t] + per_x[t] * x[part] + per_y[t] * y[part]
                reached[part] &= inside >= 0.0
                covered[part] &= inside >= 2.0 * reach[t]
        return reached, covered

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        """First hit going down from ``points + above`` to ``points - below``, per point
        (``above`` and ``below``: one for all, or one per point)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        hit = np.zeros(len(points), dtype=bool)
        location = points.copy()
        normal = np.zeros((len(points), 3))
        normal[:, 2] = 1.0
        for offset, query, triangle, z in self._best_hits(points, above, below):
            hit[offset + query] = True
            location[offset + query, 2] = z
            normal[offset + query] = self._normals[triangle]
        return TraceHits(hit, location, normal)

    def heights(self, points: np.ndarray, above: float, below: float) -> np.ndarray:
        """The height of the first hit going down from each point, as :meth:`cast_down`
        finds it, shape (N,); ``-inf`` where there is no ground in the window. (Only the
        height: most traces need nothing else.)"""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        ground = np.full(len(points), -np.inf)
        for offset, query, _, z in self._best_hits(points, above, below):
            ground[offset + query] = z
        return ground

    def _best_hits(self, points: np.ndarray, above: float, below: float):
        """``(offset, query, triangle, z)`` per batch of points: the points of the batch
        (from ``offset``) that hit, the triangle each hits first and the hit's height.

        A long clip's traces go in batches: the (point, triangle) candidates of all of them at
        once would take gigabytes.
        """
        if len(self._members) == 0:
            return
        for offset in range(0, len(points), _BATCH):
            batch = slice(offset, offset + _BATCH)
            found = self._batch_hits(points[batch], _part(above, batch), _part(below, batch))
            if found is not None:
                yield (offset, *found)

    def _batch_hits(self, points: np.ndarray, above: float, below: float):
        # Column by column: numpy reduces a 2-long axis far slower than it compares.
        x, y, height = points[:, 0], points[:, 1], points[:, 2]
        column = np.floor((x - self._origin[0]) / self._cell).astype(np.int64)
        row = np.floor((y - self._origin[1]) / self._cell).astype(np.int64)
        inside = (column >= 0) & (column < self._shape[0]) & (row >= 0) & (row < self._shape[1])
        cell = np.where(inside, column * self._shape[1] + row, 0)
        start = self._start[cell]
        inside &= (self._cell_high[cell] >= height - below) & (self._cell_low[cell] <= height + above)
        covered = self._covered_hits(x, y, height, above, below, inside, cell)
        counts = np.where(inside, self._start[cell + 1] - start, 0)
        query, member = arrays.concatenated_ranges(start, counts)
        triangle = self._members[member]
        # Barycentric weights of a and b and the plane's height, each linear in (x, y) - a,
        # gathered row by row from the (9, T) table (one gather per row is the fastest).
        a_x, a_y, wa_x, wa_y, wb_x, wb_y, a_z, z_x, z_y = (row_values[triangle] for row_values in self._planes)
        dx = x[query] - a_x
        dy = y[query] - a_y
        w_a = 1.0 + wa_x * dx + wa_y * dy
        w_b = wb_x * dx + wb_y * dy
        z = a_z + z_x * dx + z_y * dy
        query_height = height[query]
        valid = (
            (w_a >= -_EDGE) & (w_b >= -_EDGE) & (w_a + w_b <= 1.0 + _EDGE)
            & (z <= query_height + _part(above, query)) & (z >= query_height - _part(below, query))
        )
        if not valid.any():
            return covered
        query, triangle, z = query[valid], triangle[valid], z[valid]
        # The highest valid point per query. The pairs are grouped by query: each group's
        # maximum, then the first pair that reaches it.
        first_of_group = np.flatnonzero(np.concatenate([[True], query[1:] != query[:-1]]))
        group_size = np.diff(np.append(first_of_group, len(query)))
        top = np.repeat(np.maximum.reduceat(z, first_of_group), group_size)
        best = np.flatnonzero(z == top)
        best = best[np.concatenate([[True], query[best[1:]] != query[best[:-1]]])]
        found = query[best], triangle[best], z[best]
        return found if covered is None else tuple(np.concatenate(pair) for pair in zip(covered, found))

    def _covered_hits(self, x, y, height, above, below, inside, cell):
        """The hits of the points in covered cells (see :meth:`_covering_triangles`) whose
        window reaches the covering triangle, as ``(query, triangle, z)`` (None if none);
        those points are taken out of ``inside``. A window that ends below the covering
        triangle may still meet the ones under it: those points stay."""
        query = np.flatnonzero(inside & (self._cover[cell] >= 0))
        if query.size == 0:
            return None
        triangle = self._cover[cell[query]]
        a_x, a_y, a_z, z_x, z_y = (self._planes[row][triangle] for row in (0, 1, 6, 7, 8))
        z = a_z + z_x * (x[query] - a_x) + z_y * (y[query] - a_y)
        reached = z <= height[query] + _part(above, query)
        inside[query[reached]] = False
        hit = reached & (z >= height[query] - _part(below, query))
        return query[hit], triangle[hit], z[hit]


def _part(window, index):
    """A trace window's value for the points ``index``: one for all, or each point's own."""
    return window if np.ndim(window) == 0 else np.asarray(window)[index]


def _cell_size(low: np.ndarray, high: np.ndarray, origin: np.ndarray) -> float:
    """The grid's cell width for triangles whose footprints span ``low``..``high`` (T, 2)."""
    extent = np.maximum(high - low, 1e-9)

    def pairs_and_cells(cell):
        span = np.floor((high - origin) / cell) - np.floor((low - origin) / cell) + 1
        size = np.floor((high.max(axis=0) - origin) / cell) + 1
        return float((span[:, 0] * span[:, 1]).sum()), float(size[0] * size[1])

    cell = max(float(np.median(extent.min(axis=1))), 1e-6)
    while True:
        pairs, cells = pairs_and_cells(cell)
        if cells <= _MAX_CELLS and pairs <= min(_MAX_PAIRS, max(_MIN_PAIRS, _CELLS_PER_TRIANGLE * len(low))):
            break
        cell *= 2.0
    for _ in range(_REFINEMENTS):
        pairs, cells = pairs_and_cells(cell / 2.0)
        if pairs > _REFINED_PAIRS or cells > _MAX_CELLS:
            break
        cell /= 2.0
    return cell


def _planes(corners: np.ndarray, twice_area: np.ndarray) -> np.ndarray:
    """Per triangle, its first corner's (x, y) and the gradients that make a vertical ray's
    barycentric weights and hit height linear in the offset from that corner, shape (9, T):
    ``a_x, a_y, d w_a/dx, d w_a/dy, d w_b/dx, d w_b/dy, a_z, dz/dx, dz/dy``.

    Offsets from a corner keep the numbers triangle-sized far from the origin.
    """
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = np.moveaxis(corners, 0, -1)
    planes = np.empty((9, len(corners)))
    planes[0], planes[1], planes[6] = ax, ay, az
    planes[2], planes[3] = (by - cy) / twice_area, (cx - bx) / twice_area  # w_a
    planes[4], planes[5] = (cy - ay) / twice_area, (ax - cx) / twice_area  # w_b
    # z = c_z + w_a (a_z - c_z) + w_b (b_z - c_z), since w_c = 1 - w_a - w_b.
    planes[7] = planes[2] * (az - cz) + planes[4] * (bz - cz)
    planes[8] = planes[3] * (az - cz) + planes[5] * (bz - cz)
    return planes
