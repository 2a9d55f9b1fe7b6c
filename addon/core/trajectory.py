"""Swing trajectories (method part 3): the swinging foot clears the terrain on its way.

The foot's path between take-off and landing is the FK path carried from one plant's height
to the next (:mod:`placement`). Here the whole sole — heel to toe tip, with points in between
— is traced along that path at sub-frame steps, once per swing; wherever the terrain plus a
clearance margin is above the sole, the path is raised there, vertically only so that the
stride keeps its character, by smooth bumps that are zero on the planted frames. The foot
pitches with the slope the raise adds to its path.
"""

from __future__ import annotations

import numpy as np

from . import arrays, rotations
from .pelvis import smooth
from .placement import Terrain, smoothstep


def densify_sole(sole: np.ndarray) -> np.ndarray:
    """Add the midpoints between consecutive sole points: ``(N, P, 3) -> (N, 2P-1, 3)``."""
    middle = 0.5 * (sole[:, 1:] + sole[:, :-1])
    dense = np.empty((sole.shape[0], 2 * sole.shape[1] - 1, 3))
    dense[:, 0::2] = sole
    dense[:, 1::2] = middle
    return dense


def _bump(x: np.ndarray) -> np.ndarray:
    """A C1 bump: 1 at 0, easing to 0 (with zero slope) at |x| = 1."""
    return np.where(np.abs(x) < 1.0, np.cos(0.5 * np.pi * np.clip(x, -1, 1)) ** 2, 0.0)


def frames_to_plant(planted: np.ndarray) -> np.ndarray:
    """For each frame, the distance in frames to the nearest planted frame (inf if none)."""
    count = len(planted)
    index = np.arange(count)
    planted_index = np.flatnonzero(planted)
    if planted_index.size == 0:
        return np.full(count, np.inf)
    position = np.searchsorted(planted_index, index)
    before = planted_index[np.clip(position - 1, 0, None)]
    after = planted_index[np.clip(position, None, planted_index.size - 1)]
    return np.minimum(np.abs(index - before), np.abs(after - index)).astype(float)


def required_raise(
    sole: np.ndarray,
    swinging: np.ndarray,
    margin: np.ndarray,
    terrain: Terrain,
    above: float,
    below: float,
    substeps: int,
    spacing: float,
) -> np.ndarray:
    """How far each swing frame's sole must go up to clear the terrain, shape (N,).

    Parameters
    ----------
    sole : array, shape (N, P, 3)
        The planned sole points (world) on every frame.
    swinging : array, shape (N,), bool
        Frames whose path may be raised.
    margin : array, shape (N,)
        Clearance wanted above the terrain on each frame.
    substeps : int
        Most samples per frame interval: the straight line between two frames' soles is
        traced too, so a thin step edge between two frames is not missed. What a sub-step
        needs is asked of both frames around it.
    spacing : float
        Distance between samples along the sole's path: where the sole barely moves between
        two frames, the frames alone are traced.
    """
    count = len(sole)
    needed = np.zeros(count)
    moving = np.flatnonzero(swinging)
    if moving.size == 0:
        return needed
    # Intervals [f, f+1] with at least one swinging end, and the frames at their ends.
    starts = np.unique(np.clip(np.concatenate([moving - 1, moving]), 0, count - 2))
    ends = np.unique(np.concatenate([starts, starts + 1]))

    def deficit(points, wanted):
        # Only ground above a point's own margin below it can ask for a raise, so the traces
        # need reach no deeper than the largest margin: the same need, and most cells of the
        # terrain far under a swinging foot are skipped without looking at their triangles.
        depth = min(below, float(np.max(wanted, initial=0.0)))
        ground = terrain.heights(points.reshape(-1, 3), above, depth).reshape(points.shape[:-1])
        return ground + wanted[..., None] - points[..., 2]

    frame_need = np.zeros(count)
    frame_need[ends] = np.clip(arrays.reduce_last_axis(np.maximum, deficit(sole[ends], margin[ends])), 0.0, None)
    interval_need = np.maximum(frame_need[starts], frame_need[starts + 1])

    motion = arrays.reduce_last_axis(np.maximum, rotations.length(sole[starts + 1, :, :2] - sole[starts, :, :2]))
    pieces = np.clip(np.ceil(motion / spacing), 1, max(substeps, 1)).astype(int)
    inner = np.flatnonzero(pieces > 1)
    if inner.size:
        # Up to substeps - 1 points inside each interval; unused ones repeat the start.
        k = np.arange(1, max(substeps, 1))
        weights = np.where(k[None, :] < pieces[inner, None], k[None, :] / pieces[inner, None], 0.0)
        first, second = sole[starts[inner]], sole[starts[inner] + 1]
        samples = first[:, None] * (1 - weights)[..., None, None] + second[:, None] * weights[..., None, None]
        wanted = margin[starts[inner], None] * (1 - weights) + margin[starts[inner] + 1, None] * weights
        used = weights > 0
        inner_deficit = arrays.reduce_last_axis(np.maximum, deficit(samples[used], wanted[used]))
        per_interval = np.full(used.shape, -np.inf)
        per_interval[used] = inner_deficit
        interval_need[inner] = np.maximum(interval_need[inner], arrays.reduce_last_axis(np.maximum, per_interval))
    interval_need = np.clip(interval_need, 0.0, None)
    np.maximum.at(needed, starts, interval_need)
    np.maximum.at(needed, starts + 1, interval_need)
    return np.where(swinging, needed, 0.0)


def swing_lift(needed: np.ndarray, distance_to_plant: np.ndarray, radius: float) -> np.ndarray:
    """A smooth lift curve that covers ``needed`` on every frame and is 0 on planted frames.

    Each frame that needs lifting contributes a bump of its height, as wide as ``radius``
    frames but never reaching a planted frame; the lift is their upper envelope. So the path
    rises early and smoothly before an obstacle, comes down after it, and stays on the
    plants.
    """
    lift = np.zeros(len(needed))
    frames = np.flatnonzero(needed > 0)
    width = np.minimum(radius, distance_to_plant[frames])
    frames, width = frames[width > 0], width[width > 0]
    if frames.size == 0:
        return lift
    # Only the frames each bump reaches: the cost stays linear in the clip's length.
    first = np.maximum(0, (frames - width).astype(int))
    last = np.minimum(len(needed) - 1, (frames + width).astype(int))
    bump, near = arrays.concatenated_ranges(first, last - first + 1)
    np.maximum.at(lift, near, needed[frames[bump]] * _bump((near - frames[bump]) / width[bump]))
    return lift


def clearance_margin(distance_to_plant: np.ndarray, clearance: float, ramp: float) -> np.ndarray:
    """The wanted clearance: ``clearance`` in the swing, easing to 0 at take-off and landing,
    where the sole is meant to touch."""
    return clearance * smoothstep(distance_to_plant / max(ramp, 1e-9))


def speed_weight(
    pelvis: np.ndarray, fps: float, walk_speed: float, run_speed: float, run_weight: float
) -> np.ndarray:
    """IK weight from the character's speed (method part 6), shape (N,).

    1 up to ``walk_speed`` (m/s), easing to ``run_weight`` at ``run_speed`` and above: fast
    legs hide small contact errors, and repeated plan changes look sharper than a hover.
    """
    if len(pelvis) < 2:
        return np.ones(len(pelvis))
    step = rotations.length(np.diff(pelvis[:, :2], axis=0)) * fps
    speed = smooth(np.concatenate([step[:1], step]), fps * 0.25)
    return 1.0 - (1.0 - run_weight) * smoothstep(
        (speed - walk_speed) / max(run_speed - walk_speed, 1e-9)
    )


def path_pitch(ankle: np.ndarray, lift: np.ndarray, limit: float) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` that pitch the foot with the slope the lift adds to its path.

    Where the raised path climbs, the toe comes up; where it comes down, the toe leads. The
    axis is horizontal, across the direction of travel; the angle ``atan(d lift / d travel)``
    is at most ``limit`` radians, and 0 where the foot does not move horizontally or is not
    lifted (so never on a planted frame).
    """
    travel = np.gradient(ankle[:, :2], axis=0) if len(ankle) > 1 else np.zeros((len(ankle), 2))
    run = rotations.length(travel)
    rise = np.gradient(lift) if len(lift) > 1 else np.zeros(len(lift))
    angle = np.where((run > 1e-6) & (lift > 0), np.arctan2(rise, np.maximum(run, 1e-6)), 0.0)
    direction = np.column_stack([travel, np.zeros(len(travel))])
    axis = rotations.cross(direction, [0.0, 0.0, 1.0])
    return rotations.axis_angle_matrix(axis, np.clip(angle, -limit, limit))
