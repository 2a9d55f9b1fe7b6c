"""Array helpers: the short-axis reduction, joined ranges, and broadcast rows seen once."""

import numpy as np

from footfall.addon.core import arrays, pose


def test_reduce_last_axis_is_numpys_reduction():
    values = np.random.default_rng(3).normal(size=(500, 4))
    assert np.array_equal(arrays.reduce_last_axis(np.minimum, values), values.min(axis=-1))
    assert np.array_equal(arrays.reduce_last_axis(np.logical_or, values > 1), (values > 1).any(axis=-1))


def test_concatenated_ranges_are_the_ranges_joined():
    starts, counts = np.array([5, 0, 9, 2]), np.array([3, 0, 1, 2])
    owner, values = arrays.concatenated_ranges(starts, counts)
    assert owner.tolist() == [0, 0, 0, 2, 3, 3]
    assert values.tolist() == [5, 6, 7, 9, 2, 3]


def test_a_row_broadcast_over_the_frames_is_looked_at_once():
    matrix = np.eye(4)
    repeated = np.broadcast_to(matrix, (1000, 4, 4))
    assert arrays.first_if_repeated(repeated).shape == (1, 4, 4)
    stored = np.tile(matrix, (1000, 1, 1))
    assert arrays.first_if_repeated(stored) is stored  # rows that may differ: all of them
    moved = stored.copy()
    moved[999, 0, 3] = 1.0
    assert pose.at_origin(repeated) and pose.at_origin(stored) and not pose.at_origin(moved)
