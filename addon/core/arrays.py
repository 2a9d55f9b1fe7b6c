"""Array helpers shared by the core modules."""

from __future__ import annotations

import numpy as np


def reduce_last_axis(function: np.ufunc, values: np.ndarray) -> np.ndarray:
    """``function.reduce(values, axis=-1)``, one column at a time: for a short last axis.

    numpy reduces a last axis of a few elements (a sole's points, a window of frames) five to
    fifteen times slower than it combines whole columns, and a clip is thousands of frames by
    a few points.
    """
    values = np.asarray(values)
    out = values[..., 0].copy()
    for column in range(1, values.shape[-1]):
        function(out, values[..., column], out=out)
    return out


def first_if_repeated(values: np.ndarray) -> np.ndarray:
    """``values[:1]`` where ``values`` is one row repeated as a broadcast view (stride 0 along
    its first axis: a channel that never changes), else ``values``: what a check of every
    frame need only look at once."""
    return values[:1] if values.ndim and values.strides[0] == 0 else values


def concatenated_ranges(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``arange(start, start + count)`` for every pair, joined, and which pair each value is
    from: the loop-free form of ``for i: for v in range(starts[i], starts[i] + counts[i])``.

    Returns
    -------
    owner : array of int, shape (sum(counts),) — the index ``i`` of each value
    values : array of int, shape (sum(counts),)
    """
    counts = np.asarray(counts, dtype=np.int64)
    owner = np.repeat(np.arange(len(counts)), counts)
    # Value k of the joined list, in pair i's range: k - (where range i begins) + start i.
    shift = np.asarray(starts, dtype=np.int64) - (np.cumsum(counts) - counts)
    return owner, np.arange(int(counts.sum())) + shift[owner]
