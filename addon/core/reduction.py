"""Key reduction: a bake's keys an animator can edit.

A bake solves every frame. Keyed on every frame, each of its channels (a bone's rotation, the
pelvis location) holds dozens of keys per second. Reduced, each channel keeps only the keys it
needs for the legs to stay within a tolerance of the bake keyed on every frame, measured where
it matters, in world space:

- every joint (hip, knee, ankle, ball) and footprint point of each leg, on every frame, within
  the tolerance of the per-frame bake;
- on frames the foot is on the ground, the foot (ankle, ball and footprint) within
  :data:`PLANTED_TOLERANCE`, so that what a contact is judged by (its height over the ground,
  its slide) does not change;
- a swinging foot no closer to the terrain than the per-frame bake's clearance lets it come:
  no penetration the per-frame bake did not have.

A channel's components share their keys, so that a key is a pose of the bone; a turned toe is
a channel of its own, which moves only the footprint points on the toe. Keys are
Blender's Bezier keys with aligned handles a third of the way to the neighbouring keys: between
two keys each curve is the cubic through both with their handles' slopes, a curve that reads as
what it is in the Graph Editor. Each key holds its frame's baked value; the slopes are fitted,
all at once, to the baked values on the frames between the keys (least squares), which misses
them by several times less than the values' own slope at each key would.

Keys are added where the legs are off, top down, over all channels and frames at once:
starting from a key every half second (a gait cycle, about a second, needs more than two keys
per channel anyway), every segment between two keys that holds a frame out of tolerance is
split by new keys, as many as its deviation says it needs (a cubic's error falls with the
fourth power of its keys' spacing), in the channels that put that frame out. A linear model
of the deviation (each rotation error turns the points below its joint) finds those frames
cheaply; the reduced legs are then evaluated exactly, with the bake's own composition
(:func:`.solve.evaluate_legs`) and the F-curve evaluator (:func:`.curves.evaluate`), and any
frame still out gets keys in all its leg's channels.

The channels are laid end to end on one timeline (channel ``c``'s frame ``f`` at ``c * N + f``),
so that each step evaluates, keys and splits every channel in the same few array operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import arrays, curves, footprint, pose, quality, rotations
from .placement import Terrain
from .clip import ClipSolution, LegRig, PoseSamples, RigRest
from .solve import evaluate_legs, sole_points

# On planted frames the foot stays this close to the per-frame bake (world units): the
# planted error then changes by at most this, the slide from one frame to the next by twice.
PLANTED_TOLERANCE = 5e-5
# A channel gets keys on a frame out of tolerance where its own share of the leg's deviation
# is at least this fraction of the largest share: the channels that put the leg out there.
_SHARE = 0.5
# How strongly a key's fitted slope is drawn towards the values' own slope there: a least
# squares weight, next to a segment's (from 0.06 for one frame between the keys, growing with
# the cube of the frames).
_SLOPE_PULL = 1e-3
# A fitted slope this close to the one before it (value units per frame) changes no curve.
_SLOPE_UNCHANGED = 1e-10
# Positions evaluated at once (see _Timeline.evaluate).
_CHUNK = 1 << 16
# A leg's points, in order: the heads of its bones (hip, knee, ankle, and the ball where the
# leg has a toe), then its footprint.
_FOOT_FROM = 2  # the ankle: the points from here on move with the foot


@dataclass(frozen=True)
class Channel:
    """What a bake keys of one bone on every frame: ``values``, shape (N, D), a rotation in
    ``rotation_mode`` ('QUATERNION' or an Euler order such as 'XYZ'), or a location (None)."""

    values: np.ndarray
    rotation_mode: str | None = None


@dataclass(frozen=True)
class ChannelKeys:
    """Bezier keys, with aligned handles, of a channel's D curves on shared frames.

    co, handle_left, handle_right : arrays, shape (K, 1 + D): the frame, then the D values;
        rounded to the single precision Blender keeps keys in, so that what is measured is
        what is written
    """

    co: np.ndarray
    handle_left: np.ndarray
    handle_right: np.ndarray

    def evaluate(self, frames: np.ndarray) -> np.ndarray:
        """The curves on ``frames`` (M,), as Blender evaluates them, shape (M, D)."""
        return curves.evaluate(_bezier_keys(self.co, self.handle_left, self.handle_right), frames)

    def curve(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Component ``index``'s F-curve: its keys, left and right handles, each (K, 2)."""
        columns = [0, 1 + index]
        return self.co[:, columns], self.handle_left[:, columns], self.handle_right[:, columns]

    @property
    def count(self) -> int:
        """Keys in the action: one per key and curve."""
        return self.co.shape[0] * (self.co.shape[1] - 1)


def _bezier_keys(co, left, right) -> curves.Keys:
    return curves.Keys(co, lambda: np.full(len(co), curves.BEZIER), lambda: (left, right))


def keys_through(frames: np.ndarray, values: np.ndarray, keyed: np.ndarray) -> ChannelKeys:
    """Keys on the ``keyed`` frames (bool, shape (N,)) of a channel's ``values`` (N, D) on
    consecutive ``frames`` (N,).

    Each key holds the value of its frame; its handles are aligned along the slope that fits
    the values between the keys best (see :meth:`_Timeline.fit_slopes`) and reach a third of
    the way to the neighbouring keys (at the ends, as far out as in).
    """
    timeline = _Timeline(
        np.asarray(values, dtype=float)[None], np.asarray(keyed, dtype=bool)[None].copy(), frames[0]
    )
    return timeline.channel_keys(0)


@dataclass(frozen=True)
class ReducedKeys:
    """A bake's channels as reduced keys, and where they put the legs.

    rotations : bone name -> the keys of its rotation channel
    pelvis_location : the keys of the pelvis bone's location
    keys_per_frame : how many keys the same channels hold keyed on every frame
    deviation : the largest distance (world units) of any leg point on any frame from the
        per-frame bake, as the reduced keys evaluate
    legs : foot -> ``hip``, ``knee``, ``ankle`` (N, 3), ``sole`` (N, P, 3) and ``hinge``
        (N, 3): the fields of the leg's :class:`.clip.LegResult` as the reduced keys put them
    """

    rotations: dict[str, ChannelKeys]
    pelvis_location: ChannelKeys
    keys_per_frame: int
    deviation: float
    legs: dict[str, dict[str, np.ndarray]]

    @property
    def count(self) -> int:
        """Keys the reduced channels hold."""
        return self.pelvis_location.count + sum(keys.count for keys in self.rotations.values())


def unit_quaternions(values: np.ndarray, rotation_mode: str) -> np.ndarray:
    """The rotation Blender gives a bone from its rotation channel's ``values`` (N, 4 or 3):
    unit quaternions (N, 4); a quaternion channel normalised (all zeros: no turn)."""
    if rotation_mode != 'QUATERNION':
        return rotations.quat_from_matrix(rotations.euler_to_matrix(values, rotation_mode))
    unit = rotations.normalize(values)
    unit[rotations.length(unit) == 0.0] = (1.0, 0.0, 0.0, 0.0)
    return unit


def _single(array: np.ndarray) -> np.ndarray:
    """``array`` rounded to single precision, as Blender stores keys."""
    return array.astype(np.float32).astype(float)


class _Timeline:
    """C channels of N frames laid end to end, channel ``c``'s frame ``f`` at ``c * N + f``,
    with their keys so far: one curve (of four values, padded) that evaluates, splits and
    keys them all at once. Every channel is keyed on its first and last frame, so no segment
    between keys holds frames of two channels.

    values : (C, N, 4), each channel's D values padded with zeros
    keyed : (C, N) bool
    first_frame : the frame of index 0
    """

    def __init__(self, values: np.ndarray, keyed: np.ndarray, first_frame: float, spacing: int = 0):
        channels, self.count, self.widths = values.shape
        self.first_frame = float(first_frame)
        self.values = values
        # Every position as a key would be written: its frame and values; and the slope its
        # values run through it, which a key's fitted slope is drawn towards. (Second-order
        # differences at the ends too: exact for a parabola, like the middle.)
        self._co = np.empty((channels * self.count, 1 + self.widths))
        self._co[:, 0] = self.first_frame + np.tile(np.arange(self.count), channels)
        self._co[:, 1:] = values.reshape(-1, self.widths)
        self._differences = (
            np.gradient(values, axis=1, edge_order=2 if self.count > 2 else 1)
            if self.count > 1 else np.zeros_like(values)
        ).reshape(-1, self.widths)
        self._slopes = self._differences.copy()  # on a key, the slope its handles lie along
        self.keyed = keyed
        self.keyed[:, [0, -1]] = True
        if spacing:
            self.keyed[:, ::spacing] = True
        self.fit_slopes()

    def keys(self, index: np.ndarray | None = None, on_timeline: bool = True, written: bool = True):
        """``co``, left and right handles, each (K, 1 + 4), of the keys at flat positions
        ``index`` (default: all keys), as written (the frames the clip's, in single precision
        like the values; or as computed, for the linear model), then placed on the timeline
        (or not)."""
        if index is None:
            index = np.flatnonzero(self.keyed)
        frame = index % self.count
        reach = np.empty((len(index), 1 + self.widths))
        # A third of the way to the neighbouring key: before it, then after it. A channel's
        # first key reaches out as far as in, and so does its last.
        gaps = np.diff(index).astype(float) / 3.0
        before, after = np.empty(len(index)), np.empty(len(index))
        before[1:], after[:-1] = gaps, gaps
        first, last = frame == 0, frame == self.count - 1
        before[first] = after[first] if self.count > 1 else 1.0 / 3.0
        after[last] = before[last] if self.count > 1 else 1.0 / 3.0
        co = self._co[index]
        slope = self._slopes[index]
        reach[:, 0], reach[:, 1:] = before, slope * before[:, None]
        left = co - reach
        reach[:, 0], reach[:, 1:] = after, slope * after[:, None]
        parts = [co, left, co + reach]
        if written:
            parts = [_single(part) for part in parts]
        if on_timeline:
            shift = (index - frame) - self.first_frame  # (exact: whole numbers)
            for part in parts:
                part[:, 0] += shift
        return parts

    def evaluate(self, index: np.ndarray, written: bool = True) -> np.ndarray:
        """The curves at flat positions ``index`` (M,), as Blender evaluates them (or as
        computed, ``written`` False), (M, 4)."""
        keys = _bezier_keys(*self.keys(written=written))
        out = np.empty((len(index), self.widths))
        # A chunk at a time: the evaluation's own arrays are a dozen times the positions'.
        for start in range(0, len(index), _CHUNK):
            chunk = slice(start, start + _CHUNK)
            out[chunk] = curves.evaluate(keys, index[chunk].astype(float))
        return out

    def channel_keys(self, channel: int, width: int | None = None) -> ChannelKeys:
        """Channel ``channel``'s keys as written, its first ``width`` values (default all)."""
        index = channel * self.count + np.flatnonzero(self.keyed[channel])
        columns = slice(0, 1 + (width or self.widths))
        co, left, right = self.keys(index, on_timeline=False)
        return ChannelKeys(co[:, columns], left[:, columns], right[:, columns])

    def add(self, new: np.ndarray) -> np.ndarray:
        """Key the flat positions ``new`` as well, and fit the slopes again; returns the flat
        positions (bool (C N,)) whose curve values that changes: those inside the segments the
        new keys split, and beside the keys whose slopes moved."""
        keyed = self.keyed.reshape(-1)
        new = np.unique(new[~keyed[new]])
        changed = np.zeros(keyed.shape, dtype=bool)
        if not new.size:
            return changed
        index = np.flatnonzero(keyed)
        segment = np.unique(np.searchsorted(index, new, side="right") - 1)
        start, end = index[segment], index[segment + 1]
        changed[arrays.concatenated_ranges(start + 1, end - start - 1)[1]] = True
        keyed[new] = True
        return changed | self.fit_slopes()

    def fit_slopes(self) -> np.ndarray:
        """Give every key the slope that, with its neighbours', puts the curves nearest the
        values between the keys (least squares, all keys at once: one tridiagonal system);
        returns the positions (bool (C N,)) whose curve values that changes.

        A cubic through two keys misses the frames between them by much less with fitted
        slopes than with the values' own slope at the keys: on a 24-frame sine keyed every
        fourth frame, ten times less. A slope the frames leave free (a key whose neighbours
        are both one frame away) stays the values' own, and every slope is drawn towards it
        a little (:data:`_SLOPE_PULL`), so that no slope runs off where the frames barely
        decide it."""
        keyed = self.keyed.reshape(-1)
        index = np.flatnonzero(keyed)
        between = np.flatnonzero(~keyed)
        segment = np.searchsorted(index, between) - 1
        start, width = index[segment], (index[segment + 1] - index[segment]).astype(float)
        t = (between - start) / width
        values = self._co[:, 1:]
        # The cubic Hermite basis: the frames between two keys are what the keys' values put
        # there plus what their slopes (times the segment's width) do.
        miss = values[between] - ((1 + 2 * t) * (1 - t) ** 2)[:, None] * values[start] - (
            t * t * (3 - 2 * t))[:, None] * values[start + width.astype(int)]
        from_start, from_end = width * t * (1 - t) ** 2, width * t * t * (t - 1)
        segments = len(index) - 1

        def per_segment(weights):
            return np.bincount(segment, weights, minlength=segments)

        coupling = per_segment(from_start * from_end)
        diagonal = np.full(len(index), _SLOPE_PULL)
        diagonal[:-1] += per_segment(from_start ** 2)
        diagonal[1:] += per_segment(from_end ** 2)
        rhs = _SLOPE_PULL * self._differences[index]
        for column in range(self.widths):
            rhs[:-1, column] += per_segment(from_start * miss[:, column])
            rhs[1:, column] += per_segment(from_end * miss[:, column])
        lower, upper = np.zeros(len(index)), np.zeros(len(index))
        lower[1:], upper[:-1] = coupling, coupling
        fitted = solve_tridiagonal(lower, diagonal, upper, rhs)
        moved = rotations.length(fitted - self._slopes[index]) > _SLOPE_UNCHANGED
        self._slopes[index] = fitted
        # The positions between a key whose slope moved and its neighbours.
        changed = np.zeros(keyed.shape, dtype=bool)
        touched = np.flatnonzero(moved[:-1] | moved[1:])
        changed[arrays.concatenated_ranges(index[touched] + 1, index[touched + 1] - index[touched] - 1)[1]] = True
        return changed


    def split(self, need: np.ndarray, share: np.ndarray) -> np.ndarray:
        """New keys in each segment between keys that holds a position with ``need`` (C N,)
        > 0, the deviation there over tolerance: as many as that says the segment needs (an
        error falling with the fourth power of the spacing), evenly spaced; one alone where
        the channel's own ``share`` (C N,) of the deviation is largest. Returns the positions
        whose values change (see :meth:`add`)."""
        keyed = self.keyed.reshape(-1)
        index = np.flatnonzero(keyed)
        segment_of = np.minimum(np.searchsorted(index, np.arange(len(keyed)), side="right") - 1, len(index) - 2)
        worst = np.zeros(len(index) - 1)
        flagged = need > 0
        np.maximum.at(worst, segment_of[flagged], need[flagged])
        split = np.flatnonzero(worst > 0)
        start, width = index[split], index[split + 1] - index[split]
        pieces = np.minimum(np.maximum(np.ceil(worst[split] ** 0.25), 2), width).astype(int)
        many = pieces > 2
        owner, step = arrays.concatenated_ranges(np.ones(many.sum(), dtype=int), pieces[many] - 1)
        evenly = start[many][owner] + np.round(step * width[many][owner] / pieces[many][owner]).astype(int)
        wanted = np.zeros(len(index) - 1, dtype=bool)
        wanted[split[pieces == 2]] = True
        available = np.where(keyed, -np.inf, share)
        largest = np.maximum.reduceat(available, index[:-1])
        candidate = np.flatnonzero(wanted[segment_of] & (available == largest[segment_of]) & ~keyed)
        _, first = np.unique(segment_of[candidate], return_index=True)
        return self.add(np.concatenate([evenly, candidate[first]]))


def solve_tridiagonal(lower: np.ndarray, diagonal: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The solution x (K, W) of the tridiagonal system ``lower[k] x[k-1] + diagonal[k] x[k] +
    upper[k] x[k+1] = rhs[k]`` (each (K,), ``rhs`` (K, W); ``lower[0]`` and ``upper[-1]`` are
    not used), by cyclic reduction: the odd unknowns are eliminated from the even equations,
    which form a tridiagonal system of half the size, and so on down (log2 K levels, each a few
    whole-array operations). Stable without pivoting for a symmetric positive definite system,
    such as least squares'."""
    count = len(diagonal)
    if count == 1:
        return rhs / diagonal[:, None]
    lower, upper = lower.copy(), upper.copy()
    lower[0], upper[-1] = 0.0, 0.0
    odd_lower, odd_diagonal, odd_upper, odd_rhs = lower[1::2], diagonal[1::2], upper[1::2], rhs[1::2]
    evens, odds = (count + 1) // 2, count // 2
    # Each even equation's multiples of the odd equations before and after it.
    before, after = np.zeros(evens), np.zeros(evens)
    before[1:] = lower[2::2] / odd_diagonal[: evens - 1]
    after[:odds] = upper[0::2][:odds] / odd_diagonal
    even_lower, even_upper = np.zeros(evens), np.zeros(evens)
    even_diagonal, even_rhs = diagonal[0::2].copy(), rhs[0::2].copy()
    even_diagonal[1:] -= before[1:] * odd_upper[: evens - 1]
    even_diagonal[:odds] -= after[:odds] * odd_lower
    even_lower[1:] = -before[1:] * odd_lower[: evens - 1]
    even_upper[:odds] = -after[:odds] * odd_upper
    even_rhs[1:] -= before[1:, None] * odd_rhs[: evens - 1]
    even_rhs[:odds] -= after[:odds, None] * odd_rhs
    even = solve_tridiagonal(even_lower, even_diagonal, even_upper, even_rhs)
    following = np.zeros((odds, rhs.shape[1]))
    following[: evens - 1] = even[1:]  # (the last odd unknown of an even count has none)
    out = np.empty_like(rhs)
    out[0::2] = even
    out[1::2] = (odd_rhs - odd_lower[:, None] * even[:odds] - odd_upper[:, None] * following) / odd_diagonal[:, None]
    return out


@dataclass
class _Leg:
    """One leg in the reduction: its points in the per-frame bake, their tolerances, and how
    far the reduced keys put them out, as the linear model of the channels' misses says."""

    rig: LegRig
    channels: tuple[int, ...]  # its turned bones' rotations, down the chain, then the pelvis
    points: np.ndarray  # (N, P, 3) hip, knee, ankle, [ball], footprint
    tolerance: np.ndarray  # (N, P)
    out: np.ndarray  # (N,) the largest deviation over tolerance of any point
    shares: np.ndarray  # (channels, N) each channel's own part of that, over tolerance

    def __post_init__(self):
        self.tightest = arrays.reduce_last_axis(np.minimum, self.tolerance)  # (N,)
        # Which points each turned bone moves: those below its head (joint ``k``, the head of
        # the chain's bone ``k``) on its bone or the bones under it. The sole points on the
        # foot are not below the toe.
        depth = [0, 1, 2, 3][: len(self.rig.bones)] + [
            len(self.channels) - 1 if point.bone == self.rig.toe else 3 for point in self.rig.sole
        ]
        self.below = [_as_slice(np.flatnonzero(np.array(depth) > joint)) for joint in range(len(self.channels) - 1)]
        # From each joint to the points it moves: a turn w there moves them by w x arm.
        self.arms = [self.points[:, below] - self.points[:, joint:joint + 1] for joint, below in enumerate(self.below)]

    def update(self, miss: np.ndarray, where: np.ndarray) -> None:
        """Measure the frames ``where`` (bool (N,)) again from the channels' ``miss`` (C, N, 3):
        a rotation's world turn, the pelvis location's world shift."""
        rows = np.flatnonzero(where)
        if not rows.size:
            return
        tolerance = self.tolerance[rows]
        shift = miss[self.channels[-1], rows]
        deviation = np.broadcast_to(shift[:, None], tolerance.shape + (3,)).copy()
        self.shares[-1, rows] = rotations.length(shift) / self.tightest[rows]
        for joint, (channel, below) in enumerate(zip(self.channels, self.below)):
            moved = rotations.cross(miss[channel, rows][:, None], self.arms[joint][rows])
            deviation[:, below] += moved
            self.shares[joint, rows] = arrays.reduce_last_axis(
                np.maximum, rotations.length(moved) / tolerance[:, below]
            )
        self.out[rows] = arrays.reduce_last_axis(np.maximum, rotations.length(deviation) / tolerance)


def _as_slice(index: np.ndarray):
    """``index`` as a slice where it is a run of consecutive indices (a view, not a copy, of
    the arrays it picks from), else as it is."""
    if index.size and index[-1] - index[0] + 1 == index.size:
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


def _leg_points(world: dict[str, np.ndarray], leg: LegRig) -> np.ndarray:
    """Hip, knee, ankle, the ball (a toe's head) and the sole points, world, (N, P, 3)."""
    joints = [world[name][:, :3, 3] for name in leg.bones]
    return np.concatenate([np.stack(joints, axis=1), sole_points(world, leg)], axis=1)


def _tolerances(points, leg: LegRig, planted, tolerance, terrain) -> np.ndarray:
    """Each point's tolerance on each frame (N, P): the tolerance; on planted frames the
    foot's :data:`PLANTED_TOLERANCE`; on swinging frames the footprint's and the ankle's
    clearance over the terrain, where that is less (so no swing goes into the ground the
    per-frame bake kept it out of)."""
    exact = min(tolerance, PLANTED_TOLERANCE)
    out = np.full(points.shape[:2], tolerance)
    out[planted, _FOOT_FROM:] = exact
    swinging = np.flatnonzero(~planted)
    sole = np.arange(points.shape[1] - len(leg.sole), points.shape[1])
    if swinging.size:
        # What the report measures a swing's penetration on: the footprint, with the points
        # between its rows, and the ankle.
        near = np.concatenate([footprint.densify(points[swinging][:, sole]), points[swinging, 2:3]], axis=1)
        clearance = quality.clearance(near, terrain, terrain.above, tolerance)
        lowest = np.fmin.reduce(np.where(np.isnan(clearance), np.inf, clearance), axis=1)
        limit = np.clip(lowest, exact, tolerance)[:, None]
        moved = np.concatenate([[_FOOT_FROM], sole])
        out[np.ix_(swinging, moved)] = np.minimum(out[np.ix_(swinging, moved)], limit)
    return out


_LOCATION = "LOCATION"  # the rotation mode of a location channel, among the channels' modes


class _Misses:
    """How the channels' curves miss the per-frame bake, in world space: on each channel's
    frame, a rotation's turn (axis times angle) or the location's shift, ``miss`` (C, N, 3).

    modes : (C,) each channel's rotation mode, or :data:`_LOCATION`
    to_world : (C, N, 3, 3) a rotation's world axes (its bone's, in the per-frame bake), the
        location's world frame
    references : (C, N, 4) a rotation's per-frame unit quaternions
    """

    def __init__(self, timeline: _Timeline, modes: list[str], to_world: np.ndarray, references: np.ndarray):
        self.timeline, self.to_world, self.references = timeline, to_world, references
        self.modes = sorted(set(modes))  # a location, quaternions, an Euler order or two
        self.mode_of = np.array([self.modes.index(mode) for mode in modes])
        self.miss = np.zeros(to_world.shape[:3])

    def update(self, changed: np.ndarray) -> None:
        """Evaluate the curves again where they ``changed`` (bool (C, N)). (On a key a curve
        holds the per-frame value: it misses by nothing.)"""
        self.miss[changed & self.timeline.keyed] = 0.0
        flat = np.flatnonzero(changed & ~self.timeline.keyed)
        if not flat.size:
            return
        curve = self.timeline.evaluate(flat, written=False)
        channel, frame = np.divmod(flat, self.timeline.count)
        local = np.empty((len(flat), 3))
        mode_of = self.mode_of[channel]
        for number, mode in enumerate(self.modes):
            rows = np.flatnonzero(mode_of == number)
            if not rows.size:
                continue
            at = channel[rows], frame[rows]
            if mode == _LOCATION:
                local[rows] = curve[rows, :3] - self.timeline.values[at][:, :3]
                continue
            turned = unit_quaternions(curve[rows, :4 if mode == 'QUATERNION' else 3], mode)
            # The turn from the per-frame rotation to the curve's, in the bone's frame: twice
            # the vector part of their quotient (exact to second order).
            quotient = rotations.quat_multiply(rotations.quat_conjugate(self.references[at]), turned)
            local[rows] = 2.0 * quotient[:, 1:] * np.where(quotient[:, :1] < 0.0, -1.0, 1.0)
        self.miss[channel, frame] = np.einsum("nij,nj->ni", self.to_world[channel, frame], local)


def _settle(timeline: _Timeline, misses: _Misses, legs: list[_Leg], changed: np.ndarray) -> None:
    """Add keys until the linear model finds no leg point out of tolerance; ``changed`` (C, N)
    are where the curves changed since the model last looked."""
    while True:
        misses.update(changed)
        need = np.zeros(changed.shape)
        shares = np.zeros(changed.shape)
        for leg in legs:
            channels = list(leg.channels)
            # (Where all its channels are keyed, a leg is where the per-frame bake has it.)
            keyed = timeline.keyed[channels].all(axis=0)
            leg.out[keyed] = 0.0
            leg.shares[:, keyed] = 0.0
            leg.update(misses.miss, changed[channels].any(axis=0) & ~keyed)
            out = leg.out > 1.0
            if not out.any():
                continue
            largest = np.maximum.reduce(leg.shares)
            for share, channel in zip(leg.shares, leg.channels):
                at_fault = out & (share >= _SHARE * largest)
                need[channel] = np.maximum(need[channel], np.where(at_fault, leg.out, 0.0))
                shares[channel] = np.maximum(shares[channel], share)
        if not need.any():
            return
        changed = timeline.split(need.reshape(-1), shares.reshape(-1)).reshape(changed.shape)


def _channels(names: list[str], bone_rotations: dict[str, Channel], pelvis_location: np.ndarray, count: int):
    """The channels of the bones ``names`` and then of the pelvis location, C of them: their
    ``values`` (C, N, 4) padded with zeros, their ``widths`` and ``modes`` (C,), and a
    rotation's per-frame unit quaternions ``references`` (C, N, 4)."""
    pelvis = len(names)  # the last channel
    # The channels as the per-frame bake writes them, in single precision: at a key the
    # reduced curve is exactly the per-frame one.
    values = np.zeros((pelvis + 1, count, 4))
    widths = [bone_rotations[name].values.shape[1] for name in names] + [3]
    for channel, name in enumerate(names):
        values[channel, :, :widths[channel]] = _single(bone_rotations[name].values)
    values[pelvis, :, :3] = _single(pelvis_location)
    modes = [bone_rotations[name].rotation_mode for name in names] + [_LOCATION]
    references = np.zeros((pelvis + 1, count, 4))
    for channel, name in enumerate(names):
        references[channel] = unit_quaternions(values[channel, :, :widths[channel]], modes[channel])
    return values, widths, modes, references


def _measure_curves(clip: _Clip, legs: list[_Leg], timeline: _Timeline, widths: list[int], modes: list[str]):
    """The exact measure of the timeline's curves (see :meth:`_Clip.measure`): the curves as
    written, the legs as the solve composes them."""
    pelvis = len(clip.names)
    curve = timeline.values.copy()  # on a key, its value
    between = np.flatnonzero(~timeline.keyed)
    curve.reshape(-1, 4)[between] = timeline.evaluate(between)
    rotations_now = {
        name: unit_quaternions(curve[channel, :, :widths[channel]], modes[channel])
        for channel, name in enumerate(clip.names)
    }
    return clip.measure(legs, rotations_now, curve[pelvis, :, :3] - timeline.values[pelvis, :, :3])


def reduce_keys(
    rig: RigRest,
    samples: PoseSamples,
    solution: ClipSolution,
    bone_rotations: dict[str, Channel],
    pelvis_location: np.ndarray,
    tolerance: float,
    terrain: Terrain,
) -> ReducedKeys:
    """Reduce the keys of a solved clip (see the module's description).

    Parameters
    ----------
    rig, samples, solution : the bake's rig, FK samples and solution
    bone_rotations : bone name -> its rotation channel as the bake keys it on every frame
        (the solution's rotations, in the bone's rotation mode), for the bones of every leg the
        bake turns: thigh, shin, foot, and the toe where it turns it
    pelvis_location : (N, 3) the pelvis bone's location channel as the bake keys it
    tolerance : how far (world units) a leg point may move from the per-frame bake
    terrain : the terrain (a sole's ground is looked for within its ``above``)
    """
    count = len(samples.frames)
    names = [name for leg in rig.legs for name in leg.bones if name in bone_rotations]
    pelvis = len(names)  # the last channel
    values, widths, modes, references = _channels(names, bone_rotations, pelvis_location, count)
    clip = _Clip(rig, samples, solution, names)
    legs, to_world = clip.legs(references, tolerance, terrain)

    timeline = _Timeline(
        values, np.zeros((pelvis + 1, count), dtype=bool), samples.frames[0],
        spacing=max(2, round(samples.fps / 2)),
    )
    misses = _Misses(timeline, modes, to_world, references)
    changed = np.ones((pelvis + 1, count), dtype=bool)
    while True:
        _settle(timeline, misses, legs, changed)
        paths, off = _measure_curves(clip, legs, timeline, widths, modes)
        missed = [
            channel * count + np.flatnonzero((leg_off > leg.tolerance).any(axis=1))
            for leg, leg_off in zip(legs, off) for channel in leg.channels
        ]
        changed = timeline.add(np.concatenate(missed)).reshape(pelvis + 1, count)
        if not changed.any():
            break
    return ReducedKeys(
        rotations={name: timeline.channel_keys(channel, widths[channel]) for channel, name in enumerate(names)},
        pelvis_location=timeline.channel_keys(pelvis, 3),
        keys_per_frame=count * sum(widths),
        deviation=max(float(leg_off.max()) for leg_off in off),
        legs=paths,
    )


class _Clip:
    """The legs of a solved clip, composed as the solve composes them (:func:`.solve.evaluate_legs`):
    the channels' world frames and each leg's points for the linear model, and the exact
    measure of reduced channels."""

    def __init__(self, rig: RigRest, samples: PoseSamples, solution: ClipSolution, names: list[str]):
        self.rig, self.samples, self.solution, self.names = rig, samples, solution, names
        self.lift = solution.armature_lift
        parent = rig.parent[rig.pelvis]
        # A change d of the pelvis location moves the legs by location_frame @ d (armature).
        self.location_frame = np.broadcast_to(pose.location_frame(
            samples.pose[parent][:, :3, :3] if parent else None,
            rig.rest[rig.pelvis],
            rig.rest[parent] if parent else None,
        ), (len(samples.frames), 3, 3))
        self.hinges = {}

    def legs(self, references, tolerance, terrain) -> tuple[list[_Leg], np.ndarray]:
        """The legs of the per-frame bake, for the linear model, and each channel's world
        frame (C, N, 3, 3): a bone's world axes, the pelvis location's world frame."""
        count, pelvis = len(self.samples.frames), len(self.names)
        per_frame = {name: references[channel] for channel, name in enumerate(self.names)}
        to_world = np.empty((pelvis + 1, count, 3, 3))
        to_world[pelvis] = self.samples.object_matrix[:, :3, :3] @ self.location_frame
        legs = []
        for leg in self.rig.legs:
            world = evaluate_legs(
                self.rig, self.samples, per_frame, self.lift, legs=(leg,), new_locations=self.solution.locations
            )
            points = _leg_points(world, leg)
            turned = [self.names.index(name) for name in leg.bones if name in self.names]
            for channel in turned:
                to_world[channel] = pose.orthonormalize(world[self.names[channel]][:, :3, :3])
            result = self.solution.legs[leg.foot]
            # The knee's hinge, fixed in the thigh (as the solve fixes it).
            self.hinges[leg.foot] = to_world[turned[0], 0].T @ result.hinge[0]
            legs.append(_Leg(
                leg, (*turned, pelvis), points,
                _tolerances(points, leg, result.planted, tolerance, terrain),
                np.zeros(count), np.zeros((len(turned) + 1, count)),
            ))
        return legs, to_world

    def measure(self, legs: list[_Leg], rotations_now: dict[str, np.ndarray], moved: np.ndarray):
        """The legs with bone rotations ``rotations_now`` (unit quaternions (N, 4)) and the
        pelvis location ``moved`` (N, 3) from the per-frame bake's: each leg's fields of its
        :class:`.clip.LegResult`, and how far (N, P) each point is from the per-frame bake."""
        lift = self.lift + np.einsum("nij,nj->ni", self.location_frame, moved)
        paths, off = {}, []
        for leg in legs:
            world = evaluate_legs(
                self.rig, self.samples, rotations_now, lift, legs=(leg.rig,), new_locations=self.solution.locations
            )
            points = _leg_points(world, leg.rig)
            off.append(rotations.length(points - leg.points))
            thigh = pose.orthonormalize(world[leg.rig.thigh][:, :3, :3])
            paths[leg.rig.foot] = {
                "hip": points[:, 0], "knee": points[:, 1], "ankle": points[:, 2],
                "sole": points[:, -len(leg.rig.sole):],
                "hinge": pose.times_constant(thigh, self.hinges[leg.rig.foot]),
            }
        return paths, off
