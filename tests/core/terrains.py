"""Analytic terrains for core tests: exact traces, no Blender."""

import numpy as np

from footfall.addon.core import placement


class HeightField:
    """A terrain given by a height function, traced exactly (for core tests), with its trace
    window (``above``, ``below``: the bake's default settings unless given)."""

    def __init__(self, height, gradient, defined=lambda x, y: True, above=0.6, below=1.0):
        self.height, self.gradient, self.defined = height, gradient, defined
        self.above, self.below = above, below

    def cast_down(self, points, above, below):
        z = np.array([self.height(x, y) for x, y, _ in points])
        hit = np.array([self.defined(x, y) for x, y, _ in points]) & (z <= points[:, 2] + above) & (
            z >= points[:, 2] - below
        )
        gradient = np.array([self.gradient(x, y) for x, y, _ in points])
        normal = np.column_stack([-gradient[:, 0], -gradient[:, 1], np.ones(len(points))])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        return placement.TraceHits(hit, np.column_stack([points[:, :2], z]), normal)

    def heights(self, points, above, below):
        hits = self.cast_down(points, above, below)
        return np.where(hits.hit, hits.location[:, 2], -np.inf)


def stairs(rise=0.16, run=0.30, start=-0.5):
    """Steps up towards -Y from ``y = start``, every ``run`` metres."""

    def height(x, y):
        return rise * max(0, np.floor((start - y) / run) + 1)

    return HeightField(height, lambda x, y: (0.0, 0.0))
