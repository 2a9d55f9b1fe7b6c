"""Swing trajectories (method part 3): each swing planned whole, so the foot clears the
terrain on its way with no sudden jump.

The foot's path between take-off and landing is the FK path carried from one step's height to
the next (:mod:`placement`). Here the footprint is traced along that path at sub-frame steps,
once per swing, and the swing is reshaped in two ways the method's vertical-only raise cannot:

- **Raised smoothly.** Wherever the terrain plus a clearance margin is above the footprint, the
  path is raised by smooth bumps around the obstacle, vertically, so the stride keeps its
  character; planted frames never rise.
- **Held back or let ahead in time.** Where the raise is needed right after take-off (a
  trailing toe meeting the next riser) or right before landing (a heel passing over an edge),
  no bump can rise in time from the plant. The foot then rises (or comes down) first, with
  its forward progress held back a few frames, and makes the time up on the rest of the swing:
  a warp of the swing's time, from the same take-off and to the same landing frame and point.
  The time the foot takes for a piece of its path is the larger of the animation's own time
  for it and the time the knee needs to follow it at the clip's own knee speed, so the knee
  never turns much faster than it does in the animation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import arrays, rotations
from .pelvis import bend_at_distance, smooth
from .placement import Terrain, smoothstep

# Bisection steps for a swing's catch-up factor: 2^-40 of its range.
_BISECTION_STEPS = 40


def frames_to_contact(contact: np.ndarray) -> np.ndarray:
    """For each frame, the distance in frames to the nearest contact frame (inf if none)."""
    count = len(contact)
    index = np.arange(count)
    contact_index = np.flatnonzero(contact)
    if contact_index.size == 0:
        return np.full(count, np.inf)
    position = np.searchsorted(contact_index, index)
    before = contact_index[np.clip(position - 1, 0, None)]
    after = contact_index[np.clip(position, None, contact_index.size - 1)]
    return np.minimum(np.abs(index - before), np.abs(after - index)).astype(float)


def clearance_margin(distance_to_contact: np.ndarray, clearance: float, ramp: float) -> np.ndarray:
    """The wanted clearance: ``clearance`` in the swing, easing to 0 at take-off and landing,
    where the sole is meant to touch."""
    return clearance * smoothstep(distance_to_contact / max(ramp, 1e-9))


def clearance_deficit(points: np.ndarray, wanted: np.ndarray, terrain: Terrain, above: float, below: float) -> np.ndarray:
    """How far each footprint ``points`` ``(M, P, 3)`` must go up to keep the clearance
    ``wanted`` ``(M,)`` over the terrain, the worst of its points, shape (M,); 0 where it does."""
    # Only ground above a point's margin below it can ask for a raise, so the traces need reach
    # no deeper than the largest margin, and most of the terrain far under a swinging foot is
    # skipped without looking at its triangles.
    depth = min(below, float(np.max(wanted, initial=0.0)))
    ground = terrain.heights(points.reshape(-1, 3), above, depth).reshape(points.shape[:-1])
    return np.clip(arrays.reduce_last_axis(np.maximum, ground + wanted[:, None] - points[..., 2]), 0.0, None)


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


def resample(values: np.ndarray, progress: np.ndarray) -> np.ndarray:
    """Per-frame ``values`` ``(N, ...)`` at fractional frame indices ``progress`` ``(M,)``,
    linearly between frames."""
    low = np.clip(np.floor(progress).astype(np.int64), 0, len(values) - 1)
    high = np.minimum(low + 1, len(values) - 1)
    t = (progress - low).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[low] * (1.0 - t) + values[high] * t


def resample_rotations(matrices: np.ndarray, progress: np.ndarray) -> np.ndarray:
    """Per-frame orthonormal matrices ``(N, 3, 3)`` at fractional frame indices ``progress``
    ``(M,)``, slerped between frames. A mirrored matrix (a mirrored armature's bones) is
    slerped as its rotation and mirrored again."""
    low = np.clip(np.floor(progress).astype(np.int64), 0, len(matrices) - 1)
    high = np.minimum(low + 1, len(matrices) - 1)
    mirror = np.ones((len(low), 3))
    mirror[:, 0] = np.sign(np.linalg.det(matrices[low]))
    first = rotations.quat_from_matrix(matrices[low] * mirror[:, None, :])
    second = rotations.quat_from_matrix(matrices[high] * mirror[:, None, :])
    turned = rotations.matrix_from_quat(rotations.quat_slerp(first, second, progress - low))
    return turned * mirror[:, None, :]


@dataclass(frozen=True)
class KneeModel:
    """How fast the knee may turn while a swing is reshaped.

    hip : (N, 3) the hip joint on each frame as carried over the terrain (world)
    thigh, shin : the bones' lengths
    rate : the largest knee turn per frame the plan allows (radians), from the clip's own
    """

    hip: np.ndarray
    thigh: float
    shin: float
    rate: float

    def bend(self, hip: np.ndarray, ankle: np.ndarray) -> np.ndarray:
        """The knee bend (radians, 0 straight) that puts ``ankle`` at its distance from
        ``hip`` (both ``(M, 3)``); distances out of reach give the nearest bend."""
        return bend_at_distance(rotations.length(ankle - hip), self.thigh, self.shin)


@dataclass(frozen=True)
class SwingPlan:
    """Each frame's place on its swing.

    progress : (N,) the fractional frame of the carried path the foot is at (the frame itself
        on contact frames and wherever the swing is not reshaped in time)
    lift : (N,) how far the foot is raised above that path, 0 on contact frames
    """

    progress: np.ndarray
    lift: np.ndarray


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and stops (exclusive) of the runs where ``mask`` is True."""
    padded = np.concatenate([[False], mask, [False]])
    changes = np.flatnonzero(padded[1:] != padded[:-1])
    return changes[0::2], changes[1::2]


def _bump(x: np.ndarray) -> np.ndarray:
    """A C1 bump: 1 at 0, easing to 0 (with zero slope) at |x| = 1."""
    return np.where(np.abs(x) < 1.0, np.cos(0.5 * np.pi * np.clip(x, -1, 1)) ** 2, 0.0)


@dataclass(frozen=True)
class SwingShapes:
    """How high each swing of one foot must go, before it is timed.

    Nodes are the frames of each swing from the contact frame before it to the one after it
    (from the clip's first frame, or to its last, for a swing the clip cuts), all swings one
    after another. ``first``, ``last`` and ``open_start``, ``open_end`` are per swing;
    ``frame``, ``owner``, ``offset`` (the node's place in its swing) and ``height`` (the raise
    the terrain asks for there, smooth) per node.
    """

    count: int
    first: np.ndarray
    last: np.ndarray
    open_start: np.ndarray
    open_end: np.ndarray
    frame: np.ndarray
    owner: np.ndarray
    offset: np.ndarray
    height: np.ndarray

    def raised(self) -> np.ndarray:
        """The raise of every frame with the swings' timing left as animated, ``(N,)``."""
        lift = np.zeros(self.count)
        inner = _inner(self.offset, self.owner, self.last - self.first, self.open_start, self.open_end)
        lift[self.frame[inner]] = self.height[inner]
        return lift


def swing_shapes(
    contact: np.ndarray,
    sole: np.ndarray,
    margin: np.ndarray,
    terrain: Terrain,
    above: float,
    below: float,
    substeps: int,
    radius: float,
) -> SwingShapes:
    """Trace every swing of one foot once and raise it over what is in its way.

    Parameters
    ----------
    contact : array of bool, shape (N,)
        Frames the foot touches the ground: never raised or moved in time.
    sole : array, shape (N, P, 3)
        The footprint on the foot's carried path, every frame (world).
    margin : array, shape (N,)
        Clearance wanted over the terrain.
    substeps : int
        Samples per frame interval where the terrain is traced, so a thin edge between two
        frames is not missed.
    radius : float
        Half width, in frames, of the bump that raises the path around what is in its way.
    """
    count = len(contact)
    starts, stops = _runs(~contact)
    # Each swing runs from the contact frame before it to the one after it; a swing cut by the
    # clip's start or end runs from (to) the clip's first (last) frame, and is free there.
    open_start, open_end = starts == 0, stops == count
    first = np.where(open_start, 0, starts - 1)
    last = np.where(open_end, count - 1, stops)
    keep = last > first
    first, last, open_start, open_end = first[keep], last[keep], open_start[keep], open_end[keep]
    intervals = last - first
    owner, offset = arrays.concatenated_ranges(np.zeros(len(first), dtype=np.int64), intervals + 1)
    frame = first[owner] + offset
    interval_rows = np.flatnonzero(offset < intervals[owner])  # nodes that start an interval
    need = _interval_need(frame[interval_rows], sole, margin, terrain, above, below, substeps)
    node_need = np.zeros(len(frame))
    np.maximum.at(node_need, interval_rows, need)
    np.maximum.at(node_need, interval_rows + 1, need)
    height = _envelope(node_need, owner, offset, intervals, radius)
    return SwingShapes(count, first, last, open_start, open_end, frame, owner, offset, height)


def _inner(offset, owner, intervals, open_start, open_end) -> np.ndarray:
    """Nodes that are swing frames: all but a closed swing's contact frames at its ends."""
    return ~(((offset == 0) & ~open_start[owner]) | ((offset == intervals[owner]) & ~open_end[owner]))


def time_swings(shapes: SwingShapes, ankle: np.ndarray, knee: KneeModel, max_speedup: float) -> SwingPlan:
    """Each frame's place on its swing, with the raise :func:`swing_shapes` asks for.

    Where the raise must be climbed at take-off or come down at landing (a bump that reaches a
    contact frame), the foot rises or comes down first with its forward progress held, as long
    as its knee needs at ``knee.rate``, and the forward progress elsewhere is sped up (at most
    ``max_speedup``, never making the knee faster than ``knee.rate``) to land on time; a swing
    with no such need keeps its animated timing exactly.

    Parameters
    ----------
    ankle : array, shape (N, 3)
        The ankle's carried path (world): with ``knee.hip``, it sets the knee's bends.
    """
    progress = np.arange(shapes.count, dtype=float)
    lift = shapes.raised()
    if not shapes.height.any():
        return SwingPlan(progress, lift)
    raised_ankle = ankle[shapes.frame] + shapes.height[:, None] * np.array([0.0, 0.0, 1.0])
    clock = None
    # The knee's bend at a point of the path depends on where the hip is when the foot gets
    # there: first the animated time, then the time the first round gave.
    for _ in range(2):
        when = shapes.frame.astype(float) if clock is None else clock.node_frames
        hip = resample(knee.hip, when)
        clock = _Clock.of(shapes, knee.bend(hip, raised_ankle), knee.bend(hip, ankle[shapes.frame]), knee.rate, max_speedup)
    inner = _inner(shapes.offset, shapes.owner, shapes.last - shapes.first, shapes.open_start, shapes.open_end)
    frames = shapes.frame[inner]
    progress[frames], lift[frames] = clock.place(frames, shapes.owner[inner])
    return SwingPlan(progress, lift)


def clear_frames(plan: SwingPlan, sole: np.ndarray, margin: np.ndarray, terrain: Terrain,
                 above: float, below: float) -> SwingPlan:
    """``plan`` with each frame the timing moved off its own frame raised, where needed, to
    clear the terrain by the margin there: the raise was traced at sub-steps of the animated
    path, and a frame may now fall between them.

    Parameters
    ----------
    sole : array, shape (N, P, 3)
        The footprint on the foot's carried path, every frame (world).
    """
    moved = np.flatnonzero(plan.progress != np.arange(len(plan.progress)))
    if moved.size == 0:
        return plan
    points = resample(sole, plan.progress[moved]) + plan.lift[moved, None, None] * np.array([0.0, 0.0, 1.0])
    lift = plan.lift.copy()
    lift[moved] += clearance_deficit(points, resample(margin, plan.progress[moved]), terrain, above, below)
    return SwingPlan(plan.progress, lift)


@dataclass(frozen=True)
class _Clock:
    """Each swing's path in (progress, height) as vertices, and the frame at which the foot
    passes each: vertices of one swing are consecutive; ``time`` increases over all swings
    (swing ``k``'s frames are offset by ``k * (count + 1)``)."""

    u: np.ndarray
    z: np.ndarray
    time: np.ndarray
    start: np.ndarray  # first vertex of each swing
    stop: np.ndarray
    node_frames: np.ndarray  # the frame at which each of the shapes' nodes is passed
    stride: float

    @classmethod
    def of(cls, shapes: SwingShapes, bends, grounded, rate, max_speedup) -> "_Clock":
        """Time each path: a piece takes the longer of its animated time (sped up alike along
        the swing, to land on time) and the time the knee needs for it at ``rate``; the rise at
        take-off and the descent at landing take the knee's time."""
        height, first, last = shapes.height, shapes.first, shapes.last
        owner, offset = shapes.owner, shapes.offset
        intervals = last - first
        swings = np.arange(len(first))
        node_start = np.concatenate([[0], np.cumsum(intervals + 1)[:-1]]).astype(np.int64)
        end_rows = node_start + intervals
        interval_rows = np.flatnonzero(offset < intervals[owner])
        rate = max(rate, 1e-6)
        up = ~shapes.open_start & (height[node_start] > 0)
        down = ~shapes.open_end & (height[end_rows] > 0)
        up_time = np.where(up, np.abs(bends[node_start] - grounded[node_start]) / rate, 0.0)
        down_time = np.where(down, np.abs(bends[end_rows] - grounded[end_rows]) / rate, 0.0)
        knee_time = np.abs(bends[interval_rows + 1] - bends[interval_rows]) / rate
        interval_owner = owner[interval_rows]

        def total(speedup):
            times = np.maximum(1.0 / speedup[interval_owner], knee_time)
            return up_time + down_time + np.bincount(interval_owner, weights=times, minlength=len(first))

        low, high = np.ones(len(first)), np.full(len(first), max(max_speedup, 1.0))
        for _ in range(_BISECTION_STEPS):
            middle = 0.5 * (low + high)
            late = total(middle) > intervals
            low, high = np.where(late, middle, low), np.where(late, high, middle)
        # Past the largest speed-up, everything goes faster alike to land on time.
        squeeze = np.minimum(1.0, intervals / np.maximum(total(high), 1e-12))
        node_dt = np.zeros(len(height))
        node_dt[interval_rows + 1] = np.maximum(1.0 / high[interval_owner], knee_time) * squeeze[interval_owner]
        node_dt[node_start] = up_time * squeeze

        # Vertices: the take-off on the ground, the nodes, the landing on the ground (a swing
        # cut by the clip starts or ends at its height there instead).
        vertex_owner = np.concatenate([swings, owner, swings])
        order = np.lexsort((np.concatenate([np.zeros(len(first)), 1.0 + offset, intervals + 2.0]), vertex_owner))
        u = np.concatenate([first, shapes.frame, last]).astype(float)[order]
        z = np.concatenate([
            np.where(shapes.open_start, height[node_start], 0.0), height,
            np.where(shapes.open_end, height[end_rows], 0.0),
        ])[order]
        dt = np.concatenate([np.zeros(len(first)), node_dt, down_time * squeeze])[order]
        vertex_owner = vertex_owner[order]
        start = np.searchsorted(vertex_owner, swings)
        stop = np.append(start[1:], len(vertex_owner))
        elapsed = np.cumsum(dt)
        elapsed -= np.repeat(elapsed[start] - dt[start], stop - start)
        stride = shapes.count + 1.0
        time = first[vertex_owner] + elapsed + vertex_owner * stride
        # Node j of a swing is vertex j + 1 of it.
        node_frames = time[start[owner] + 1 + offset] - owner * stride
        return cls(u, z, time, start, stop, node_frames, stride)

    def place(self, frames: np.ndarray, owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Progress and height of swing ``owner``'s foot on ``frames``."""
        at = frames + owner * self.stride
        segment = np.clip(np.searchsorted(self.time, at, side="right") - 1, self.start[owner], self.stop[owner] - 2)
        span = self.time[segment + 1] - self.time[segment]
        t = np.clip(np.divide(at - self.time[segment], span, out=np.ones_like(span), where=span > 1e-12), 0.0, 1.0)
        return (self.u[segment] * (1 - t) + self.u[segment + 1] * t,
                self.z[segment] * (1 - t) + self.z[segment + 1] * t)


def _interval_need(starts, sole, margin, terrain, above, below, substeps) -> np.ndarray:
    """How far the footprint must go up, anywhere between frames ``starts`` and ``starts +
    1``, to keep its margin over the terrain, shape ``starts.shape``."""
    weights = np.linspace(0.0, 1.0, max(int(substeps), 1) + 1)
    at = (starts[:, None] + weights[None, :]).ravel()
    samples = resample(sole, at)
    return clearance_deficit(samples, resample(margin, at), terrain, above, below).reshape(len(starts), -1).max(axis=1)


def _envelope(need, owner, offset, intervals, radius) -> np.ndarray:
    """The upper envelope of a C1 bump of each node's need, ``radius`` nodes either side,
    within each swing (nodes ``0 .. intervals`` of swing ``owner``)."""
    height = np.zeros(len(need))
    rows = np.flatnonzero(need > 0)
    if rows.size == 0:
        return height
    width = max(float(radius), 1.0)
    reach = int(np.ceil(width))
    low = np.maximum(offset[rows] - reach, 0)
    high = np.minimum(offset[rows] + reach, intervals[owner[rows]])
    bump, near = arrays.concatenated_ranges(low, high - low + 1)
    target = rows[bump] - offset[rows[bump]] + near
    np.maximum.at(height, target, need[rows[bump]] * _bump((near - offset[rows[bump]]) / width))
    return height
