"""Swing trajectories: each swing planned whole, so the foot clears the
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

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import arrays, rotations
from .pelvis import bend_at_distance, smooth
from .placement import Terrain, smoothstep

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


def clearance_deficit(points: np.ndarray, wanted: np.ndarray, terrain: Terrain) -> np.ndarray:
    """How far each footprint ``points`` ``(M, P, 3)`` must go up to keep the clearance
    ``wanted`` ``(M,)`` over the terrain (traced within its window), the worst of its points,
    shape (M,); 0 where it does."""
    # Only ground above a point's margin below it can ask for a raise, so each trace need reach
    # no deeper than its margin, and most of the terrain far under a swinging foot is skipped
    # without looking at its triangles.
    depth = np.repeat(np.minimum(terrain.below, wanted), points.shape[1])
    ground = terrain.heights(points.reshape(-1, 3), terrain.above, depth).reshape(points.shape[:-1])
    return np.clip(arrays.reduce_last_axis(np.maximum, ground + wanted[:, None] - points[..., 2]), 0.0, None)


def speed_weight(
    pelvis: np.ndarray, fps: float, walk_speed: float, run_speed: float, run_weight: float
) -> np.ndarray:
    """IK weight from the character's speed, shape (N,).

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
    mirror[:, 0] = np.sign(rotations.determinant(matrices[low]))
    first = rotations.quat_from_matrix(matrices[low] * mirror[:, None, :])
    second = rotations.quat_from_matrix(matrices[high] * mirror[:, None, :])
    turned = rotations.matrix_from_quat(rotations.quat_slerp(first, second, progress - low))
    return turned * mirror[:, None, :]


@dataclass(frozen=True)
class KneeModel:
    """How fast the knee may turn while a swing is reshaped.

    hip : (N, 3) the hip joint on each frame as carried over the terrain (world)
    thigh, shin : the bones' lengths
    reach : the longest hip-to-ankle distance the bake gives the leg (the pelvis comes down
        for more)
    rate : the largest knee turn per frame the plan allows (radians), from the clip's own
    """

    hip: np.ndarray
    thigh: float
    shin: float
    reach: float
    rate: float

    def bend(self, hip: np.ndarray, ankle: np.ndarray) -> np.ndarray:
        """The knee bend (radians, 0 straight) that puts ``ankle`` at its distance from
        ``hip`` (both ``(M, 3)``); a distance past the reach gives the bend at the reach, where
        the pelvis will have come down."""
        distance = np.minimum(rotations.length(ankle - hip), self.reach)
        return bend_at_distance(distance, self.thigh, self.shin)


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
    ``frame``, ``owner``, ``offset`` (the node's place in its swing), ``need`` (the raise the
    terrain asks for between the node and its neighbours) and ``height`` (the smooth raise over
    the needs, bumps ``radius`` nodes wide) per node.
    """

    count: int
    first: np.ndarray
    last: np.ndarray
    open_start: np.ndarray
    open_end: np.ndarray
    frame: np.ndarray
    owner: np.ndarray
    offset: np.ndarray
    need: np.ndarray
    radius: float
    height: np.ndarray

    def needing(self, progress: np.ndarray, frames: np.ndarray, height: np.ndarray) -> "SwingShapes":
        """These shapes with the raise ``height`` ``(M,)`` asked for at fractional frames
        ``progress`` ``(M,)`` of the swings that ``frames`` ``(M,)`` are in (a timing that
        moved a frame between the places the terrain was traced at)."""
        swing = np.searchsorted(self.first, frames, side="right") - 1
        start = np.concatenate([[0], np.cumsum(self.last - self.first + 1)[:-1]])
        need = self.need.copy()
        for node in (np.floor(progress), np.ceil(progress)):
            rows = start[swing] + np.clip(node.astype(np.int64) - self.first[swing], 0, (self.last - self.first)[swing])
            np.maximum.at(need, rows, height)
        envelope = _envelope(need, self.owner, self.offset, self.last - self.first, self.radius)
        return dataclasses.replace(self, need=need, height=envelope)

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
    need = _interval_need(frame[interval_rows], sole, margin, terrain, substeps)
    node_need = np.zeros(len(frame))
    np.maximum.at(node_need, interval_rows, need)
    np.maximum.at(node_need, interval_rows + 1, need)
    height = _envelope(node_need, owner, offset, intervals, radius)
    return SwingShapes(count, first, last, open_start, open_end, frame, owner, offset, node_need, radius, height)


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
    # The knee's bend at a point of the path depends on where the hip is when the foot gets
    # there: at the animated time, and at the time that timing gives; each piece takes the
    # longer of the two.
    bends = []
    for when in (shapes.frame.astype(float), None):
        if when is None:
            when = _Clock.of(shapes, bends, knee.rate, max_speedup).node_frames
        hip = resample(knee.hip, when)
        bends.append((knee.bend(hip, raised_ankle), knee.bend(hip, ankle[shapes.frame])))
    # Then, frame by frame with the hip where it is on each frame: a piece of the path the knee
    # would pass faster than its rate takes longer, and the swing is timed again.
    # A swing that cannot slow down any more (it already needs all its time, and more) is
    # left as it is: slowing one piece would only hurry the rest.
    least = None
    clock = _Clock.of(shapes, bends, knee.rate, max_speedup)
    for _ in range(_KNEE_ROUNDS):
        rates = _frame_knee_rates(clock, shapes, ankle, knee)
        fast = (rates > _KNEE_SLACK) & ~clock.squeezed[shapes.owner]
        if not fast.any():
            break
        slower = clock.slowed(fast, rates, least)
        tried = _Clock.of(shapes, bends, knee.rate, max_speedup, slower)
        # (Where the slowing made a swing need more time than it has, it keeps its timing.)
        keep = tried.squeezed & ~clock.squeezed
        if keep.all():
            break
        vertex_swing = np.searchsorted(clock.start, np.arange(len(clock.time)), side="right") - 1
        least = np.where(keep[vertex_swing], 0.0 if least is None else least, slower)
        clock = _Clock.of(shapes, bends, knee.rate, max_speedup, least)
    inner = _inner(shapes.offset, shapes.owner, shapes.last - shapes.first, shapes.open_start, shapes.open_end)
    frames = shapes.frame[inner]
    progress[frames], lift[frames] = clock.place(frames, shapes.owner[inner])
    return SwingPlan(progress, lift)


# Rounds of timing a swing again where its knee, frame by frame, would go faster than its rate
# (more than this part faster).
_KNEE_ROUNDS = 4
_KNEE_SLACK = 1.02


def _frame_knee_rates(clock, shapes: SwingShapes, ankle: np.ndarray, knee: KneeModel) -> np.ndarray:
    """How many times its rate the knee turns from each node's frame to the next, with the
    hip on each frame and the foot where the clock puts it, shape (nodes,); 0 for each swing's
    first node."""
    progress, height = clock.place(shapes.frame, shapes.owner)
    bend = knee.bend(knee.hip[shapes.frame], resample(ankle, progress) + height[:, None] * np.array([0.0, 0.0, 1.0]))
    rates = np.zeros(len(bend))
    later = shapes.offset > 0
    rates[later] = np.abs(np.diff(bend))[later[1:]] / max(knee.rate, 1e-6)
    return rates


# Rounds of timing again where a timed frame, falling between the places the terrain was
# traced at, still meets it.
_CLEARING_ROUNDS = 3


def plan_swings(shapes: SwingShapes, ankle: np.ndarray, sole: np.ndarray, margin: np.ndarray,
                terrain: Terrain, knee: KneeModel,
                max_speedup: float) -> SwingPlan:
    """Time the swings (:func:`time_swings`) and make sure every frame clears the terrain.

    A frame the timing moved may fall between the places the swing was traced at; where it
    would still meet the terrain, that is asked of the shape there and the swing timed again,
    so the raise comes smoothly; what is left after a few rounds is raised on the frame.

    Parameters
    ----------
    ankle, sole, margin : the carried ankle (N, 3) and footprint (N, P, 3), and the clearance
        (N,), as given to :func:`swing_shapes`
    """
    frames = np.arange(shapes.count)
    plan = time_swings(shapes, ankle, knee, max_speedup)
    for round in range(_CLEARING_ROUNDS + 1):
        moved = np.flatnonzero(plan.progress != frames)
        if moved.size == 0:
            return plan
        points = resample(sole, plan.progress[moved]) + plan.lift[moved, None, None] * np.array([0.0, 0.0, 1.0])
        deficit = clearance_deficit(points, resample(margin, plan.progress[moved]), terrain)
        short = deficit > 1e-4  # worth timing again for; less is raised on the frame
        if round == _CLEARING_ROUNDS or not short.any():
            lift = plan.lift.copy()
            lift[moved] += deficit
            return SwingPlan(plan.progress, lift)
        shapes = shapes.needing(plan.progress[moved[short]], moved[short], plan.lift[moved[short]] + deficit[short])
        plan = time_swings(shapes, ankle, knee, max_speedup)
    return plan


@dataclass(frozen=True)
class _Clock:
    """Each swing's path in (progress, height) as vertices, and the frame at which the foot
    passes each: vertices of one swing are consecutive; ``time`` increases over all swings
    (swing ``k``'s frames are offset by ``k * (count + 1)``)."""

    u: np.ndarray
    z: np.ndarray
    time: np.ndarray
    dt: np.ndarray  # how long each vertex's piece (from the vertex before it) takes
    squeezed: np.ndarray  # per swing: it needs more time than it has, and goes faster alike
    start: np.ndarray  # first vertex of each swing
    stop: np.ndarray
    node_vertex: np.ndarray  # the vertex of each of the shapes' nodes
    node_frames: np.ndarray  # the frame at which each of the shapes' nodes is passed
    stride: float

    @classmethod
    def of(cls, shapes: SwingShapes, bends: list, rate, max_speedup, least=None) -> "_Clock":
        """Time each path: a piece takes the longer of its animated time (sped up alike along
        the swing, to land on time) and the time the knee needs for it at ``rate``; the rise at
        take-off and the descent at landing take the knee's time. ``bends``: pairs of the
        knee's bends ``(raised, grounded)`` at the nodes, each with the hip somewhere: the
        knee's time is the longest they give. ``least``: per vertex, the least time its piece
        takes (from :meth:`slowed`)."""
        height, first, last = shapes.height, shapes.first, shapes.last
        owner, offset = shapes.owner, shapes.offset
        intervals = last - first
        node_start = np.concatenate([[0], np.cumsum(intervals + 1)[:-1]]).astype(np.int64)
        end_rows = node_start + intervals
        interval_rows = np.flatnonzero(offset < intervals[owner])
        rate = max(rate, 1e-6)
        up = ~shapes.open_start & (height[node_start] > 0)
        down = ~shapes.open_end & (height[end_rows] > 0)
        # Vertices: the take-off on the ground, the nodes, the landing on the ground (a swing
        # cut by the clip starts or ends at its height there instead).
        order, vertex_owner, start, stop = _vertex_order(owner, offset, intervals)
        node_vertex = start[owner] + 1 + offset
        least = np.zeros(len(vertex_owner)) if least is None else least

        def longest(change):
            return np.maximum.reduce([np.abs(change(raised, grounded)) for raised, grounded in bends]) / rate

        up_time = np.where(up, longest(lambda b, g: b[node_start] - g[node_start]), 0.0)
        up_time = np.maximum(up_time, least[node_vertex[node_start]])
        down_time = np.where(down, longest(lambda b, g: b[end_rows] - g[end_rows]), 0.0)
        down_time = np.maximum(down_time, least[stop - 1])
        knee_time = longest(lambda b, g: b[interval_rows + 1] - b[interval_rows])
        knee_time = np.maximum(knee_time, least[node_vertex[interval_rows + 1]])
        interval_owner = owner[interval_rows]

        # A swing the clip ends in has no landing to make on time: it keeps its pace.
        most = np.where(shapes.open_end, 1.0, max(max_speedup, 1.0))
        high = _speedup(knee_time, interval_owner, up_time + down_time, intervals, most)
        times = np.maximum(1.0 / high[interval_owner], knee_time)
        total = up_time + down_time + np.bincount(interval_owner, weights=times, minlength=len(first))
        # Past the largest speed-up, everything goes faster alike to land on time.
        squeeze = np.where(shapes.open_end, 1.0, np.minimum(1.0, intervals / np.maximum(total, 1e-12)))
        node_dt = np.zeros(len(height))
        node_dt[interval_rows + 1] = np.maximum(1.0 / high[interval_owner], knee_time) * squeeze[interval_owner]
        node_dt[node_start] = up_time * squeeze

        u = np.concatenate([first, shapes.frame, last]).astype(float)[order]
        z = np.concatenate([
            np.where(shapes.open_start, height[node_start], 0.0), height,
            np.where(shapes.open_end, height[end_rows], 0.0),
        ])[order]
        dt = np.concatenate([np.zeros(len(first)), node_dt, down_time * squeeze])[order]
        elapsed = np.cumsum(dt)
        elapsed -= np.repeat(elapsed[start] - dt[start], stop - start)
        stride = shapes.count + 1.0
        time = first[vertex_owner] + elapsed + vertex_owner * stride
        node_frames = time[node_vertex] - owner * stride
        return cls(u, z, time, dt, squeeze < 1.0 - 1e-9, start, stop, node_vertex, node_frames, stride)

    def slowed(self, fast: np.ndarray, rates: np.ndarray, least=None) -> np.ndarray:
        """The least time of each vertex's piece for a timing in which the pieces the foot
        passes between the frames of the nodes ``fast`` and the frames before them take
        ``rates`` times as long (a knee too fast there by that much)."""
        least = np.zeros(len(self.time)) if least is None else least.copy()
        nodes = np.flatnonzero(fast)
        # The pieces passed from the frame before to the node's frame: from the one after the
        # vertex the earlier frame lies on, to the one the later frame lies on, and the next.
        at = self.time[self.node_vertex[nodes]]
        owner_start = np.searchsorted(self.start, self.node_vertex[nodes], side="right") - 1
        earlier = np.clip(np.searchsorted(self.time, at - 1.0, side="right"), self.start[owner_start], None)
        later = np.minimum(np.searchsorted(self.time, at, side="right"), self.stop[owner_start] - 1)
        which, vertex = arrays.concatenated_ranges(earlier, np.maximum(later - earlier + 1, 0))
        np.maximum.at(least, vertex, self.dt[vertex] * rates[nodes][which])
        return least

    def place(self, frames: np.ndarray, owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Progress and height of swing ``owner``'s foot on ``frames``."""
        at = frames + owner * self.stride
        segment = np.clip(np.searchsorted(self.time, at, side="right") - 1, self.start[owner], self.stop[owner] - 2)
        span = self.time[segment + 1] - self.time[segment]
        t = np.clip(np.divide(at - self.time[segment], span, out=np.ones_like(span), where=span > 1e-12), 0.0, 1.0)
        return (self.u[segment] * (1 - t) + self.u[segment + 1] * t,
                self.z[segment] * (1 - t) + self.z[segment + 1] * t)


def _vertex_order(owner, offset, intervals):
    """Every swing's vertices in order. Laid out as the take-offs (S,), the nodes (M,), each of
    swing ``owner`` at ``offset`` in it, and the landings (S,) of swings ``intervals`` (S,)
    nodes long past the first: the ``order`` (S + M + S,) that sorts them, each sorted
    vertex's swing, and each swing's first vertex and the one after its last (S,)."""
    swings = np.arange(len(intervals))
    vertex_owner = np.concatenate([swings, owner, swings])
    order = np.lexsort((np.concatenate([np.zeros(len(intervals)), 1.0 + offset, intervals + 2.0]), vertex_owner))
    vertex_owner = vertex_owner[order]
    start = np.searchsorted(vertex_owner, swings)
    stop = np.append(start[1:], len(vertex_owner))
    return order, vertex_owner, start, stop


def _speedup(piece_least, owner, fixed, available, most) -> np.ndarray:
    """Per swing, the least speed-up ``s`` in ``1 .. most`` with which its pieces, each taking
    the longer of ``1 / s`` frames and its least time ``piece_least`` (pieces of swing
    ``owner``, grouped by swing), and ``fixed`` frames more take at most ``available``;
    ``most`` where none does.

    The time taken, as a function of ``t = 1 / s``, is ``fixed`` plus ``t`` for each piece
    shorter than ``t`` plus the longer pieces' own: piecewise linear and rising. Between two
    of a swing's least times in order it is a line, solved for ``available`` exactly.
    """
    swings = len(fixed)
    order = np.lexsort((piece_least, owner))
    least, swing = piece_least[order], owner[order]
    first = np.searchsorted(swing, np.arange(swings))
    rank = np.arange(1, len(least) + 1) - first[swing]  # pieces no longer than this one
    running = np.cumsum(least)
    before = np.concatenate([[0.0], running])[first]
    longer = np.bincount(swing, weights=least, minlength=swings)[swing] - (running - before[swing])
    # At each least time t_j the pieces take j t_j and the longer ones theirs: those within the
    # time available come first in each swing, and the last of them starts the line it is on.
    fits = fixed[swing] + rank * least + longer <= available[swing]
    count = np.bincount(swing, weights=fits, minlength=swings).astype(np.int64)
    last = first + np.maximum(count, 1) - 1
    pace = np.divide(available - fixed - longer[last], count, out=np.full(swings, -np.inf), where=count > 0)
    return np.clip(np.divide(1.0, pace, out=np.full(swings, np.inf), where=pace > 0), 1.0, most)


def _interval_need(starts, sole, margin, terrain, substeps) -> np.ndarray:
    """How far the footprint must go up, anywhere between frames ``starts`` and ``starts +
    1``, to keep its margin over the terrain, shape ``starts.shape``."""
    weights = np.linspace(0.0, 1.0, max(int(substeps), 1) + 1)
    need = np.empty(len(starts))
    # A block of intervals at a time: a long clip's samples of every footprint point would
    # take hundreds of megabytes.
    for block in range(0, len(starts), _NEED_BLOCK):
        part = slice(block, block + _NEED_BLOCK)
        at = (starts[part, None] + weights[None, :]).ravel()
        deficit = clearance_deficit(resample(sole, at), resample(margin, at), terrain)
        need[part] = deficit.reshape(-1, len(weights)).max(axis=1)
    return need


_NEED_BLOCK = 2048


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
