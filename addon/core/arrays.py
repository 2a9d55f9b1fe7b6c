"""Array helpers shared by the core modules."""

from __future__ import annotations

import numpy as np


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
    offset = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, np.asarray(starts, dtype=np.int64)[owner] + offset
