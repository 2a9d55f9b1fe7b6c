"""The footprint: the underside of the foot as an outline, not a line.

A leg's sole points (``LegRig.sole``) are nine, in three rows from the heel to the toe tip and
three columns across the foot, row by row::

    heel:  0 (one side)   1 (centre)   2 (other side)
    ball:  3              4            5
    tip:   6              7            8

The heel row is fixed to the foot bone; the ball row (under the toe joint) and the tip row to
the toe bone where the toe reaches past the ball, else to the foot. The foot pivots about the
heel row's middle in the heel strike and about the toe joint in the roll, where the toes, and
with them the ball and tip rows, stay put. Arrays of sole points have shape ``(..., 9, 3)`` in
this order.
"""

from __future__ import annotations

import numpy as np

ROWS, COLUMNS = 3, 3
POINTS = ROWS * COLUMNS
HEEL, BALL, TIP = 1, 4, 7  # the centre point of each row
HEEL_AND_BALL = slice(0, 6)  # the rows that stand flat when the foot does


# Rows of points between heel and ball, and between ball and toe tip, in a dense footprint:
# about 4 cm apart on an adult's foot, so that a stone under the arch, a box narrower than the
# foot or a step edge under the toes meets a point.
_BETWEEN = (3, 1)
_FRACTIONS = np.concatenate([
    np.arange(_BETWEEN[0] + 1) / (_BETWEEN[0] + 1),
    1.0 + np.arange(_BETWEEN[1] + 2) / (_BETWEEN[1] + 1),
])  # along the rows: 0 (heel) .. 1 (ball) .. 2 (toe tip)
DENSE_POINTS = len(_FRACTIONS) * COLUMNS
# Where each point of a dense footprint lies along the foot: 0 at the heel, 1 at the ball, 2 at
# the toe tip, shape (DENSE_POINTS,).
DENSE_ALONG = np.repeat(_FRACTIONS, COLUMNS)


def _row_weights() -> np.ndarray:
    """Each dense row as a blend of the outline's rows, shape (dense rows, ROWS)."""
    low = np.minimum(np.floor(_FRACTIONS).astype(int), ROWS - 2)
    weights = np.zeros((len(_FRACTIONS), ROWS))
    weights[np.arange(len(_FRACTIONS)), low] = 1.0 - (_FRACTIONS - low)
    weights[np.arange(len(_FRACTIONS)), low + 1] = _FRACTIONS - low
    return weights


_ROW_WEIGHTS = _row_weights()


def densify(sole: np.ndarray) -> np.ndarray:
    """The outline with rows of points between its rows: ``(..., 9, 3) -> (..., 21, 3)``."""
    # One product per footprint (rows by their columns' coordinates): no temporaries the size
    # of the result, which a long clip's footprints make hundreds of megabytes.
    grid = np.asarray(sole).reshape(sole.shape[:-2] + (ROWS, COLUMNS * 3))
    return (_ROW_WEIGHTS @ grid).reshape(sole.shape[:-2] + (DENSE_POINTS, 3))


def length(sole: np.ndarray) -> np.ndarray:
    """Heel to toe tip along the centre, shape ``sole.shape[:-2]``."""
    return np.linalg.norm(sole[..., TIP, :] - sole[..., HEEL, :], axis=-1)


class FootGeometry:
    """Where a leg's sole points sit on its foot and toe bones, for placing them from the
    bones' world poses without building (N, 4, 4) stacks.

    Parameters
    ----------
    local : array, shape (9, 3)
        Each sole point in its bone's frame (``Bone.matrix_local`` space, head at the origin).
    on_toe : array of bool, shape (9,)
        Which points are fixed to the toe bone (the others to the foot bone).
    toe_rest : array, shape (4, 4), or None
        The toe bone's rest transform in the foot bone's frame; None for a leg without a toe.
    """

    def __init__(self, local: np.ndarray, on_toe: np.ndarray, toe_rest: np.ndarray | None) -> None:
        self.local = np.asarray(local, dtype=float)
        self.on_toe = np.asarray(on_toe, dtype=bool) if toe_rest is not None else np.zeros(POINTS, dtype=bool)
        self.toe_offset = None if toe_rest is None else np.asarray(toe_rest)[:3, 3]
        self.toe_turn = None if toe_rest is None else np.asarray(toe_rest)[:3, :3]

    @property
    def has_toe(self) -> bool:
        return self.toe_offset is not None

    def toe_joint(self, ankle: np.ndarray, foot: np.ndarray) -> np.ndarray:
        """World toe joints ``(N, 3)`` from the ankles ``(N, 3)`` and the foot bones' world
        rotations ``(N, 3, 3)`` (with the armature's scale); a leg without a toe turns about
        its ball instead."""
        if self.toe_offset is None:
            return ankle + np.einsum("...ij,j->...i", foot, self.local[BALL])
        return ankle + foot @ self.toe_offset

    def flat_toe(self, foot: np.ndarray) -> np.ndarray:
        """The toe's world rotation ``(N, 3, 3)`` with the toe as at rest on its foot: flat,
        since the rest pose's sole points all lie in the floor."""
        return foot @ self.toe_turn

    def sole(self, ankle: np.ndarray, foot: np.ndarray, toe: np.ndarray | None = None) -> np.ndarray:
        """World sole points ``(N, 9, 3)`` from the ankles ``(N, 3)`` and the foot's and toe's
        world rotations ``(N, 3, 3)``; without ``toe`` the toe is flat on its foot."""
        points = np.empty(ankle.shape[:-1] + (POINTS, 3))
        on_foot = ~self.on_toe
        points[..., on_foot, :] = ankle[..., None, :] + np.einsum("...ij,pj->...pi", foot, self.local[on_foot])
        if self.on_toe.any():
            toe = self.flat_toe(foot) if toe is None else toe
            joint = self.toe_joint(ankle, foot)
            points[..., self.on_toe, :] = joint[..., None, :] + np.einsum(
                "...ij,pj->...pi", toe, self.local[self.on_toe]
            )
        return points
