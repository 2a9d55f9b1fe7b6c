"""The batched vertical caster against a brute-force reference on random meshes."""

import numpy as np

from footfall.addon.core.heightgrid import VerticalCaster


def _brute_force(vertices, triangles, points, above, below):
    best = np.full(len(points), -np.inf)
    for tri in vertices[triangles]:
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = tri
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-14:
            continue
        px, py = points[:, 0], points[:, 1]
        wa = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / area
        wb = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / area
        wc = 1 - wa - wb
        z = wa * az + wb * bz + wc * cz
        ok = (wa >= 0) & (wb >= 0) & (wc >= 0) & (z <= points[:, 2] + above) & (z >= points[:, 2] - below)
        best = np.where(ok & (z > best), z, best)
    return best


def _stairs_mesh(steps=8, rise=0.16, run=0.3):
    """Treads and risers of a staircase going up towards -Y, as triangles."""
    vertices, triangles = [], []
    for k in range(steps):
        y0, y1, z = -k * run, -(k + 1) * run, k * rise
        base = len(vertices)
        vertices += [(-1, y0, z), (1, y0, z), (1, y1, z), (-1, y1, z)]  # tread
        triangles += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
        base = len(vertices)
        vertices += [(-1, y1, z), (1, y1, z), (1, y1, z + rise), (-1, y1, z + rise)]  # riser
        triangles += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(vertices, dtype=float), np.array(triangles)


def _boxes_on_a_floor(rng, count=12):
    """A floor under boxes with tops and bottoms (a tread over its box's bottom and the floor:
    cells one triangle covers above the rest, and windows that end under it)."""
    vertices = [(-1.5, -3.0, 0.0), (1.5, -3.0, 0.0), (1.5, 1.0, 0.0), (-1.5, 1.0, 0.0)]
    triangles = [(0, 1, 2), (0, 2, 3)]
    for _ in range(count):
        x0, y0 = rng.uniform(-1.2, 0.8), rng.uniform(-2.6, 0.2)
        x1, y1, top = x0 + rng.uniform(0.1, 0.4), y0 + rng.uniform(0.1, 0.4), rng.uniform(0.05, 0.4)
        for z in (top, 0.02):
            base = len(vertices)
            vertices += [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]
            triangles += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(vertices, dtype=float), np.array(triangles)


def test_matches_brute_force_on_stairs_and_a_random_heightfield():
    rng = np.random.default_rng(11)
    stairs = _stairs_mesh()
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 30), np.linspace(-3, 0.5, 60)), axis=-1).reshape(-1, 2)
    heights = 0.1 * np.sin(3 * grid[:, 0]) * np.cos(2 * grid[:, 1]) + rng.normal(0, 0.01, len(grid))
    field_vertices = np.column_stack([grid, heights])
    index = np.arange(60 * 30).reshape(60, 30)
    quads = np.stack([index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]], axis=-1).reshape(-1, 4)
    field_triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    for (vertices, triangles), (above, below) in zip(
        (stairs, (field_vertices, field_triangles), _boxes_on_a_floor(rng), _boxes_on_a_floor(rng)),
        ((0.6, 1.0), (0.6, 1.0), (0.6, 1.0), (0.05, 0.3)),
    ):
        points = np.column_stack([rng.uniform(-1.2, 1.2, 3000), rng.uniform(-2.6, 0.6, 3000), rng.uniform(-0.3, 1.5, 3000)])
        caster = VerticalCaster(vertices, triangles)
        hits = caster.cast_down(points, above, below)
        expected = _brute_force(vertices, triangles, points, above, below)
        found = np.isfinite(expected)
        # Points within a hair of an edge may land on either side: compare away from edges.
        assert (hits.hit == found).mean() > 0.999
        both = hits.hit & found
        assert np.abs(hits.location[both, 2] - expected[both]).max() < 1e-9
        assert np.all(hits.normal[hits.hit, 2] > 0)


def test_no_terrain_no_hit_and_window_respected():
    vertices, triangles = _stairs_mesh(steps=1)
    caster = VerticalCaster(vertices, triangles)
    hits = caster.cast_down(np.array([[0.0, -0.1, 1.0], [5.0, 0.0, 0.0], [0.0, -0.1, 0.0]]), 0.5, 0.5)
    assert hits.hit.tolist() == [False, False, True]  # 1 m above is beyond the 0.5 m below


def test_long_batches_are_traced_in_parts_with_the_same_hits(monkeypatch):
    from footfall.addon.core import heightgrid

    vertices, triangles = _stairs_mesh()
    rng = np.random.default_rng(5)
    points = np.column_stack([rng.uniform(-1.2, 1.2, 5000), rng.uniform(-2.6, 0.6, 5000), rng.uniform(-0.3, 1.5, 5000)])
    caster = VerticalCaster(vertices, triangles)
    whole = caster.cast_down(points, 0.6, 1.0)
    monkeypatch.setattr(heightgrid, "_BATCH", 777)
    parts = caster.cast_down(points, 0.6, 1.0)
    for field in ("hit", "location", "normal"):
        np.testing.assert_array_equal(getattr(parts, field), getattr(whole, field))
    np.testing.assert_array_equal(caster.heights(points, 0.6, 1.0), np.where(whole.hit, whole.location[:, 2], -np.inf))
    assert whole.hit.sum() > 2000  # most of the batch hits something: the comparison means something


def test_narrow_windows_skip_cells_but_find_the_same_hits():
    # Cells whose heights miss a trace's window are skipped; the hits must not change.
    rng = np.random.default_rng(3)
    vertices, triangles = _stairs_mesh()
    points = np.column_stack([rng.uniform(-1.2, 1.2, 4000), rng.uniform(-2.6, 0.6, 4000), rng.uniform(-0.2, 1.4, 4000)])
    caster = VerticalCaster(vertices, triangles)
    for above, below in ((0.6, 0.0), (0.6, 0.01), (0.05, 0.05), (0.0, 1.0)):
        hits = caster.cast_down(points, above, below)
        expected = _brute_force(vertices, triangles, points, above, below)
        found = np.isfinite(expected)
        assert (hits.hit == found).mean() > 0.999
        both = hits.hit & found
        assert both.sum() > 100
        assert np.abs(hits.location[both, 2] - expected[both]).max() < 1e-9
        # The heights alone: the same hits, -inf where there is none.
        np.testing.assert_array_equal(caster.heights(points, above, below), np.where(hits.hit, hits.location[:, 2], -np.inf))


def test_cells_list_only_the_triangles_that_reach_them_and_lose_no_hit():
    # Large triangles of both windings over each other: cells far finer than the triangles,
    # each listing only the triangles whose footprint reaches it, not their whole rectangles.
    rng = np.random.default_rng(8)
    corners = rng.uniform(-3.0, 3.0, (40, 3, 3))
    corners[:, :, 2] = rng.uniform(0.0, 0.5, (40, 1)) + 0.05 * corners[:, :, 0]
    vertices, triangles = corners.reshape(-1, 3), np.arange(120).reshape(-1, 3)
    caster = VerticalCaster(vertices, triangles)
    cell_of = lambda xy: np.floor((xy - caster._origin) / caster._cell)
    rectangle_pairs = np.prod(cell_of(corners[:, :, :2].max(axis=1)) - cell_of(corners[:, :, :2].min(axis=1)) + 1, axis=1).sum()
    assert len(caster._members) < 0.7 * rectangle_pairs
    points = np.column_stack([rng.uniform(-3.2, 3.2, 20000), rng.uniform(-3.2, 3.2, 20000), rng.uniform(-0.2, 1.0, 20000)])
    # Each point its own window, as the report traces a foot far under the stairs.
    below = rng.uniform(0.0, 1.0, len(points))
    expected = _brute_force(vertices, triangles, points, 0.3, below)
    found = np.isfinite(expected)
    heights = caster.heights(points, 0.3, below)
    assert found.sum() > 5000
    assert (np.isfinite(heights) == found).mean() > 0.999
    both = np.isfinite(heights) & found
    assert np.abs(heights[both] - expected[both]).max() < 1e-9


def test_points_on_shared_edges_and_cell_borders_hit():
    # A square in two triangles: points exactly on the diagonal and on the grid's cell borders
    # find ground, never neither side.
    vertices = np.array([[0.0, 0.0, 0.2], [2.0, 0.0, 0.2], [2.0, 2.0, 0.2], [0.0, 2.0, 0.2]])
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    caster = VerticalCaster(vertices, triangles)
    along = np.linspace(0.0, 2.0, 401)
    borders = np.arange(0.0, 2.0, caster._cell)
    points = np.concatenate([
        np.column_stack([along, along, np.ones_like(along)]),
        np.column_stack([np.repeat(borders, 7), np.tile(np.linspace(0, 2, 7), len(borders)), np.ones(7 * len(borders))]),
    ])
    np.testing.assert_allclose(caster.heights(points, 0.5, 1.0), 0.2)


def test_far_apart_ground_keeps_the_grid_small():
    from footfall.addon.core import heightgrid

    # Two small tiles a kilometre apart: the cells coarsen rather than fill the gap with
    # millions of empty ones.
    tile = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    vertices = np.concatenate([tile, tile + [1000.0, 1000.0, 0.0]])
    caster = VerticalCaster(vertices, np.array([[0, 1, 2], [3, 4, 5]]))
    assert caster._shape[0] * caster._shape[1] <= heightgrid._MAX_CELLS
    np.testing.assert_allclose(caster.heights(np.array([[0.02, 0.02, 0.1], [1000.02, 1000.02, 0.1]]), 0.5, 0.5), 0.0)

