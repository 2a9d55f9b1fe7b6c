"""Where each foot must be: traces under planted feet and the per-frame foot targets.

Method parts 1 and 2. One anchor per step (Kovar et al.'s footskate cleanup): the foot is
traced once per step, placed flat so its footprint rests on the terrain, tilted to the surface
normal, and held there while it stands flat, which removes sliding. Through the rest of the
heel-toe cycle the foot turns as the animation turns it, but about the point that touches the
ground, held where the anchor puts it: the heel during the heel strike, the ball during the
roll, while the toes stay on the ground. Around each step the correction eases in and out, so
that the foot joins its own animated path without a jump.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import arrays, footprint, pose, rotations
from .steps import FLAT, ROLL, STRIKE, Step

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class TraceHits:
    """Results of vertical traces, one per query point.

    hit : array, shape (N,), bool
    location : array, shape (N, 3); undefined where not hit
    normal : array, shape (N, 3), unit, pointing up; undefined where not hit
    """

    hit: np.ndarray
    location: np.ndarray
    normal: np.ndarray


class Terrain(Protocol):
    """The level geometry, traced as ``trace(from, to, geometry)``: vertically, down onto it.

    ``above`` and ``below`` are its trace window (metres): how far above and below a point a
    trace looks where the method traces the ground under a foot. Calls that look elsewhere
    give their own window.
    """

    above: float
    below: float

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        """First hit going down from ``points + above * UP`` to ``points - below * UP``."""

    def heights(self, points: np.ndarray, above: float | np.ndarray, below: float | np.ndarray) -> np.ndarray:
        """The height of that first hit, shape (N,); ``-inf`` where nothing is hit. (The
        window, ``above`` and ``below``, may be each point's own, shape (N,).)"""


@dataclass(frozen=True)
class EdgePivot:
    """A heel (ball) that overhangs an edge: the foot turns about the point of its sole on the
    edge until the heel (ball) reaches the ground beyond it, then about the heel (ball) there;
    or, where another part of the foot would reach the ground first, no further than that.

    edge : (3,) the sole's point on the edge, from the anchor's ankle, world
    turn : the turn (radians, > 0) at which the heel (ball), or that other part, reaches the
        ground; pi / 2 where nothing can reach it
    onwards : whether the turn goes on past ``turn``, about the heel (ball) on the ground
    on_toes : a strike on the toe tip (only the toes stand on the ground): the foot keeps its
        flat pitch through the strike
    """

    edge: np.ndarray
    turn: float
    onwards: bool
    on_toes: bool = False


@dataclass(frozen=True)
class Anchor:
    """A plant placed on the terrain.

    ``rotation`` turns the foot (about its ankle) from its reference FK orientation to the
    anchor's; ``ankle`` is where the ankle stays for the whole plant; ``lift`` is the
    vertical offset from the FK ankle at the reference frame.
    """

    step: Step
    reference: int  # index into the clip's frames
    ankle: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3)
    lift: float
    # Where the heel (the ball) overhangs an edge, how the strike (the roll) turns over it;
    # None where the heel (ball) stands on the ground itself (:func:`edge_pivots`).
    strike_edge: EdgePivot | None = None
    roll_edge: EdgePivot | None = None


def smoothstep(x: np.ndarray) -> np.ndarray:
    """C1 ease from 0 to 1 on [0, 1], clamped outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def limited_tilt(normals: np.ndarray, tilt_limit: float) -> np.ndarray:
    """Rotations ``(K, 3, 3)`` taking UP towards each normal ``(K, 3)``, by at most
    ``tilt_limit`` radians."""
    axis = rotations.cross(UP, normals)
    angle = np.arctan2(rotations.length(axis), normals @ UP)
    return rotations.axis_angle_matrix(axis, np.minimum(angle, tilt_limit))


def place_plants(
    ankles: np.ndarray,
    soles: np.ndarray,
    terrain: Terrain,
    origin_lifts: np.ndarray,
    settings,
    window: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place plants on the terrain, all at once, tracing within the terrain's window (or
    ``window``: above, below).

    Parameters
    ----------
    ankles : array, shape (K, 3)
        FK ankle of each plant at its reference frame (world).
    soles : array, shape (K, P, 3)
        FK sole points (heel to toe tip) at the reference frames.
    origin_lifts : array, shape (K,)
        How far the terrain is already known to be above the animation's floor at each
        plant: its traces start the terrain's ``above`` over that, so a climbing character
        keeps finding the steps under it without tracing from the sky (and hitting overhangs).

    Returns
    -------
    placed : array, shape (K,), bool — False where nothing is under the foot
    lifts : array, shape (K,) — vertical offset of the anchor from the FK ankle
    tilts : array, shape (K, 3, 3) — rotation of the foot about its ankle, to the surface
    """
    shift = origin_lifts[:, None] * UP
    above, below = (terrain.above, terrain.below) if window is None else window
    centre = terrain.cast_down(soles.mean(axis=1) + shift, above, below)
    tilts = limited_tilt(centre.normal, settings.tilt_limit)
    tilted = ankles[:, None] + rotations.rotate_points(tilts, soles - ankles[:, None])
    count, points, _ = tilted.shape
    ground = terrain.heights((tilted + shift[:, None]).reshape(-1, 3), above, below)
    hit = np.isfinite(ground).reshape(count, points)
    # Lowest point touching, none inside: on a step edge the part over the lower tread hangs.
    rise = ground.reshape(count, points) - tilted[..., 2]
    placed = centre.hit & hit.any(axis=1)
    return placed, np.where(placed, rise.max(axis=1), 0.0), tilts


# Points along the sole's centre line from heel to ball that :func:`edge_pivots` traces; how
# near the ground a point of a placed foot counts as standing on it, and how far above it the
# heel or ball must hang to overhang an edge rather than a dip of uneven ground (metres).
_EDGE_SAMPLES = 32
_EDGE_HALVINGS = 8  # the edge to a 256th of the samples' spacing (under 0.1 mm)
_TOUCHING = 0.002
_OVERHANG = 0.02


def edge_pivots(
    ankles: np.ndarray, soles: np.ndarray, terrain: Terrain, origin_lifts: np.ndarray,
    lifts: np.ndarray, tilts: np.ndarray, toe_joints: np.ndarray | None = None,
) -> tuple[list, list]:
    """How each placed plant's heel strike and roll turn where its heel or ball overhangs an
    edge across the foot (down stairs the ball hangs over the tread's nosing, up them the heel;
    off a box): about the point where the ground ends behind the rearmost (ahead of the
    frontmost) point of the sole's centre line from heel to toe tip (heel to ball) that stands
    on the ground, until the heel (the toes) reach what lies beyond (:class:`EdgePivot`).
    A foot turning about its heel or ball in the air would lift off the edge.

    ``ankles``, ``origin_lifts``, ``lifts`` and ``tilts`` as for and from :func:`place_plants`;
    ``soles`` the nine-point footprints ``(K, 9, 3)``; ``toe_joints`` ``(K, 3)`` where the toes
    are a bone of their own that lies flat through the roll (None: the toes turn with the
    foot). Returns, per plant, the strike's and the
    roll's :class:`EdgePivot`, or None where a point of the heel (ball) row stands on the
    ground or hangs less than ``_OVERHANG`` above it, nothing between stands, the rolling
    foot's toes stand, or (for the roll) the heel row does not stand whole.
    """
    placed, lines = _placed_samples(ankles, soles, tilts)
    shift = origin_lifts[:, None] * UP
    ground = terrain.heights((placed + shift[:, None]).reshape(-1, 3), terrain.above, terrain.below)
    gap = placed[..., 2] + lifts[:, None] - ground.reshape(placed.shape[:2])  # inf: no ground
    line = placed[:, :lines]
    offsets = line - ankles[:, None]
    gap, dense_gap = gap[:, :lines], gap[:, lines:]
    standing = gap <= _TOUCHING
    ball_at = _EDGE_SAMPLES
    on_foot = standing[:, :ball_at + 1]  # heel to ball
    rearmost = np.argmax(standing, axis=1)  # heel to toe tip: the toes may stand alone
    frontmost = ball_at - np.argmax(on_foot[:, ::-1], axis=1)
    toes_down = (dense_gap[:, footprint.DENSE_ALONG == 2.0] <= _TOUCHING).any(axis=1)
    forward = rotations.normalize(offsets[:, ball_at] - offsets[:, 0])
    normal = tilts @ UP  # the sole's up
    flat_toes = None if toe_joints is None else np.einsum("kij,kj->ki", tilts, toe_joints - ankles)
    strike_edges = _edge_from(line, rearmost, -1, terrain, shift, lifts) - ankles
    roll_edges = _edge_from(line, frontmost, 1, terrain, shift, lifts) - ankles

    # An edge across the foot: the whole heel (ball) row over it; for the roll, the whole heel
    # row on the ground behind it. Where only a corner of the heel (ball) row stands, or only a
    # corner of the heel holds a rolling foot (an edge along the foot, a box's corner), that
    # corner holds the foot as it is. (A strike may land on the toe tip alone.)
    def row(along, test):
        return test(dense_gap[:, footprint.DENSE_ALONG == along]).all(axis=1)

    over, down = (lambda g: g > _OVERHANG), (lambda g: g <= _OVERHANG)
    strike_across = standing.any(axis=1) & row(0.0, over)
    roll_across = on_foot.any(axis=1) & row(1.0, over) & row(0.0, down) & ~toes_down
    strikes, rolls = [], []
    for k in range(len(ankles)):
        sole = offsets[k], dense_gap[k], forward[k], normal[k], None if flat_toes is None else flat_toes[k]
        strikes.append(_pivot(rearmost[k], strike_edges[k], -1, *sole) if strike_across[k] else None)
        rolls.append(_pivot(frontmost[k], roll_edges[k], 1, *sole) if roll_across[k] else None)
    return strikes, rolls


def _placed_samples(ankles: np.ndarray, soles: np.ndarray, tilts: np.ndarray) -> tuple[np.ndarray, int]:
    """The points :func:`edge_pivots` traces, world ``(K, L + D, 3)``, and ``L``: the sole's
    centre line, finely, then the densified footprint, each turned by its plant's tilt about
    its ankle."""
    # The centre line from heel (0) to ball (1) to toe tip (2), finely.
    along = np.concatenate([np.linspace(0.0, 1.0, _EDGE_SAMPLES + 1),
                            1.0 + np.linspace(0.0, 1.0, _EDGE_SAMPLES // 2 + 1)[1:]])
    heel, ball, tip = (soles[:, None, point] for point in (footprint.HEEL, footprint.BALL, footprint.TIP))
    at = along[None, :, None]
    line = np.where(at <= 1.0, heel + at * (ball - heel), ball + (at - 1.0) * (tip - ball))
    dense = footprint.densify(soles)  # (K, D, 3): what may reach the ground as the foot turns
    traced = np.concatenate([line, dense], axis=1)
    return ankles[:, None] + rotations.rotate_points(tilts, traced - ankles[:, None]), len(along)


def _edge_from(
    line: np.ndarray, index: np.ndarray, step: int, terrain: Terrain, shift: np.ndarray, lifts: np.ndarray,
) -> np.ndarray:
    """Where the ground ends between each placed centre line's (``line``, ``(K, L, 3)``)
    point ``index`` ``(K,)`` (standing) and the next one ``step`` along, world ``(K, 3)``,
    found by halving: the foot turns about the edge itself, not about a point up to a sample
    short of it, which would dip the sole past it into the step. ``shift`` ``(K, 3)``: the
    traces' lift (from ``origin_lifts``); ``lifts`` ``(K,)``: the plants' (:func:`place_plants`)."""
    plants = np.arange(len(line))
    standing_at = line[plants, index]
    beyond = line[plants, np.clip(index + step, 0, line.shape[1] - 1)]
    for _ in range(_EDGE_HALVINGS):
        middle = 0.5 * (standing_at + beyond)
        height = terrain.heights(middle + shift, terrain.above, terrain.below)
        stands = (middle[:, 2] + lifts - height <= _TOUCHING)[:, None]
        standing_at, beyond = np.where(stands, middle, standing_at), np.where(stands, beyond, middle)
    return standing_at


def _pivot(
    edge: int, at: np.ndarray, side: int, offsets: np.ndarray, dense_gap: np.ndarray,
    forward: np.ndarray, normal: np.ndarray, flat_toe: np.ndarray | None,
) -> EdgePivot:
    """One plant's turn about its centre line's point ``edge``, which lies at ``at`` ``(3,)``
    from the ankle; ``side`` +1: the roll, over the points ahead of it; -1: the strike, behind
    it. ``offsets`` ``(L, 3)``: the placed centre line from the ankle; ``dense_gap`` ``(D,)``:
    how far each densified footprint point hangs above the ground; ``forward`` and ``normal``
    ``(3,)``: the sole's heel-to-ball direction and its up; ``flat_toe`` ``(3,)``: the flat
    toes' joint from the ankle (None: the toes turn with the foot)."""
    ball_at = _EDGE_SAMPLES
    # The toes lie flat in the roll: they come down as far as the toe joint does.
    along_foot = np.minimum(footprint.DENSE_ALONG, 1.0) if side > 0 else footprint.DENSE_ALONG
    reference = np.where(
        along_foot[:, None] <= 1.0,
        offsets[0] + along_foot[:, None] * (offsets[ball_at] - offsets[0]),
        offsets[ball_at] + (along_foot[:, None] - 1.0) * (offsets[-1] - offsets[ball_at]),
    )
    lever = side * (reference - at) @ forward
    turning = lever > 1e-6
    reach = np.full(len(lever), np.inf)
    reach[turning] = np.arcsin(np.clip(dense_gap[turning] / lever[turning], 0.0, 1.0))
    if side > 0 and flat_toe is not None:
        # Flat toes go down as their joint does, which sits above the sole: a turn t about
        # the edge lowers a point ``along`` ahead of it and ``up`` above it by
        # along sin t + up (1 - cos t), more than the sole's own points at the edge's height.
        toes = turning & (footprint.DENSE_ALONG >= 1.0)
        joint = flat_toe - at  # (both from the ankle)
        along, up = joint @ forward, joint @ normal
        radius = np.hypot(along, up)
        reach[toes] = np.arctan2(up, along) + np.arcsin(np.clip((dense_gap[toes] - up) / radius, -1.0, 1.0))
    # Past that turn it goes on about the toe joint where the toes (flat, with the ball
    # row on them) reach the ground first, about the heel where the heel does; where some
    # point between reaches it first, no further.
    contact_row = footprint.DENSE_ALONG >= 1.0 if side > 0 else footprint.DENSE_ALONG == 0.0
    turn = float(min(reach.min(), np.pi / 2))
    onwards = bool(reach[contact_row].min() <= reach[~contact_row].min())
    # Struck about a point on the toes (only they stand), the toes turn with the foot.
    return EdgePivot(at, turn, onwards, on_toes=bool(edge > ball_at))


@dataclass(frozen=True)
class FootPath:
    """The FK foot over the clip, world space, all shape ``(N, ...)``.

    ankle : (N, 3) the foot bone's head
    foot : (N, 3, 3) the foot bone's world rotation (with the armature's scale)
    toe : (N, 3, 3) the toe bone's, or None for a leg without a toe
    toe_solved : whether the bake turns the toe (flat on the ground, and on it through the roll)
        or leaves it as animated (a rig whose foot controls carry the toe)
    """

    ankle: np.ndarray
    foot: np.ndarray
    toe: np.ndarray | None
    toe_solved: bool = True


@dataclass(frozen=True)
class FootTargets:
    """Per-frame targets of one foot, all shape ``(N, ...)``.

    correction : (N, 3) extra translation of the ankle (sliding removed, pivots held, eased)
    rotation : (N, 3, 3) world rotation applied to the FK foot about its ankle
    toe : (N, 3, 3) the toe's rotation relative to the foot bone (``U_foot^T U_toe`` of the
        bones' unit world rotations); None for a leg without a toe
    weight : (N,) IK weight; 0 where the foot has no terrain under it
    """

    correction: np.ndarray
    rotation: np.ndarray
    toe: np.ndarray | None
    weight: np.ndarray


def interpolate_across_swings(frames: np.ndarray, steps: list[Step], values) -> np.ndarray:
    """A per-step value held through each step's contact and eased (C1) across each swing,
    ``(N,)``.

    ``steps`` are in time order; before the first step and after the last the value is held.
    """
    if not steps:
        return np.zeros(frames.shape)
    values = np.asarray(values, dtype=float)
    contacts = np.array([s.contact for s in steps])
    last_contact = np.array([s.lift - 1 for s in steps])
    # The step at or before each frame (by its first frame), and the one after it.
    before = np.clip(np.searchsorted(contacts, frames, side="right") - 1, 0, len(steps) - 1)
    after = np.clip(before + 1, 0, len(steps) - 1)
    start, end = last_contact[before], contacts[after]
    swinging = (frames > start) & (frames < end) & (after > before)
    t = smoothstep((frames - start) / np.where(end > start, end - start, 1))
    curve = np.where(swinging, values[before] + t * (values[after] - values[before]), values[before])
    return np.where(frames < contacts[0], values[0], curve)


def _ease_around(frames: np.ndarray, first, last, blend_frames: float) -> np.ndarray:
    """1 on the frames ``first .. last - 1``, easing to 0 over ``blend_frames`` on either side
    (``first`` and ``last`` broadcast with ``frames``)."""
    distance = np.maximum(np.maximum(first - frames, frames - (last - 1)), 0)
    return smoothstep(1.0 - distance / (blend_frames + 1.0))


def _events(anchors: list[Anchor], name: str) -> np.ndarray:
    return np.array([getattr(a.step, name) for a in anchors])


def _unit(matrices: np.ndarray) -> np.ndarray:
    return pose.orthonormalize(matrices)


def foot_targets(
    frames: np.ndarray,
    fk: FootPath,
    geometry: footprint.FootGeometry,
    anchors: list[Anchor],
    unsupported: list[Step],
    blend_frames: float,
) -> FootTargets:
    """Targets of one foot over the clip from its anchors, through each step's heel-toe cycle,
    as changes to the FK foot carried by each anchor's lift (the carried height itself is
    :func:`interpolate_across_swings` of the lifts).

    While flat (``plant <= f < roll``) the foot is held at its anchor. In the heel strike
    (``strike <= f < plant``) and the roll (``roll <= f < lift``) it turns as the FK foot turns
    from its first (last) flat frame, in the anchor's tilted frame: about the anchored heel in
    the strike, about the anchored toe joint in the roll, while the toes lie flat where the
    anchor put them from the plant to the lift (so they neither sink nor creep).

    Parameters
    ----------
    frames : array, shape (N,)
    fk : the FK foot, world space (the rotations may include the armature's scale)
    geometry : where the sole points sit on the foot and toe
    anchors : placed steps, in time order
    unsupported : steps with no terrain under them: the foot keeps its FK pose there
    """
    count = len(frames)
    correction = np.zeros((count, 3))
    quaternion = np.tile([1.0, 0.0, 0.0, 0.0], (count, 1))
    # (The rotations without scale, taken once here: a long clip's stacks are not kept.)
    unit_foot = _unit(fk.foot)
    unit_toe = None if fk.toe is None else _unit(fk.toe)
    fk_toe = None if unit_toe is None else np.swapaxes(unit_foot, -1, -2) @ unit_toe
    toe = None if fk_toe is None else fk_toe.copy()
    if anchors:
        contact = _events(anchors, "contact")
        lift = _events(anchors, "lift")
        stance = _stance(frames, fk, unit_foot, unit_toe, geometry, anchors)
        reach = int(np.ceil(blend_frames)) + 1
        first = np.clip(contact - reach - frames[0], 0, count)
        stop = np.clip(lift + reach - frames[0], 0, count)
        owner, index = arrays.concatenated_ranges(first, np.maximum(stop - first, 0))
        span = frames[index]
        influence = _ease_around(span, contact[owner], lift[owner], blend_frames)
        # Outside the contact, the correction and turn of its nearest contact frame, eased.
        nearest = stance.row(owner, np.clip(span, contact[owner], lift[owner] - 1))
        shift = influence[:, None] * stance.correction[nearest]
        for axis in range(3):  # summed per frame (bincount: many times faster than np.add.at)
            correction[:, axis] = np.bincount(index, weights=shift[:, axis], minlength=count)
        eased = rotations.quat_slerp(
            np.array([1.0, 0.0, 0.0, 0.0]), rotations.quat_from_matrix(stance.relation[nearest]), influence
        )
        _compose_in_time_order(quaternion, eased, index)
        if toe is not None:
            _ease_toes(toe, stance, anchors, owner, index, span, blend_frames)
    weight = np.ones(count)
    for step in unsupported:
        weight = np.minimum(weight, 1.0 - _ease_around(frames, step.contact, step.lift, blend_frames))
    return FootTargets(correction, rotations.matrix_from_quat(quaternion), toe, weight)


def _compose_in_time_order(quaternion: np.ndarray, eased: np.ndarray, index: np.ndarray) -> None:
    """Turns the frames' ``quaternion`` ``(N, 4)``, in place, by the eased turns ``eased``
    ``(M, 4)`` of the steps reaching frames ``index`` ``(M,)``."""
    # Where the eases of neighbouring steps overlap, they compose in time order.
    by_frame = np.argsort(index, kind="stable")  # each frame's pairs stay in time order
    ordered = index[by_frame]
    rank = np.empty(len(index), dtype=np.int64)
    rank[by_frame] = np.arange(len(index)) - np.searchsorted(ordered, ordered, side="left")
    for level in range(int(rank.max(initial=-1)) + 1):
        at = rank == level
        quaternion[index[at]] = rotations.quat_multiply(eased[at], quaternion[index[at]])


def _ease_toes(
    toe: np.ndarray, stance: _Stance, anchors: list[Anchor], owner: np.ndarray, index: np.ndarray,
    span: np.ndarray, blend_frames: float,
) -> None:
    """Turns the FK toes ``toe`` ``(N, 3, 3)`` (relative to the foot), in place, to the
    ``stance``'s toes, eased, on the frames ``span`` (at ``index``, ``(M,)``) that the
    anchors ``owner`` reach."""
    # The toes come flat by the plant and leave the ground at the lift: the change from
    # the FK toe on the nearest frame from plant to lift, eased around them; where two
    # steps reach a frame, the nearer one.
    plant = _events(anchors, "plant")
    lift = _events(anchors, "lift")
    toe_weight = _ease_around(span, plant[owner], lift[owner], blend_frames)
    toe_nearest = stance.row(owner, np.clip(span, plant[owner], lift[owner] - 1))
    best = np.lexsort((-toe_weight, index))
    keep = best[np.concatenate([[True], index[best][1:] != index[best][:-1]])]
    change = rotations.quat_slerp(
        np.array([1.0, 0.0, 0.0, 0.0]), rotations.quat_from_matrix(stance.toe_change[toe_nearest[keep]]),
        toe_weight[keep],
    )
    toe[index[keep]] = rotations.matrix_from_quat(change) @ toe[index[keep]]


def _over_edges(anchors: list[Anchor], name: str, held_ankle: np.ndarray, pivot: np.ndarray):
    """Per anchor, its ``name`` edge (:class:`EdgePivot`) as arrays: the edge point ``(K, 3)``
    (``pivot``, the heel or the toe joint, where it has none), the turn at which the foot
    reaches the ground ``(K,)`` (infinite where there is no edge), and whether it turns on past
    it ``(K,)``, about ``pivot`` where that is then."""
    edges = [getattr(a, name) for a in anchors]
    point = np.array([pivot[k] if e is None else held_ankle[k] + e.edge for k, e in enumerate(edges)])
    turn = np.array([np.inf if e is None else e.turn for e in edges])
    onwards = np.array([True if e is None else e.onwards for e in edges])
    return point, turn, onwards


def _passing_frames(angle: np.ndarray, reach: np.ndarray, owner: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """The rows (bool ``(M,)``) on which a foot turning over an edge has turned exactly as far
    as the ``reach``, where its hold passes from the edge to the heel (ball) beyond, given each
    row's FK turn ``angle``, anchor ``owner`` and ``phase``.

    Between two frames, one short of the reach and one past it, the edge would hold for part
    of the frame and the heel (ball) for the rest: each moves. So the hold passes on a frame:
    the one of the two whose turn is nearer the reach turns just that far (the foot then
    pitches at most half a frame's turn off FK's, on that frame alone)."""
    at_reach = np.zeros(len(angle), dtype=bool)
    past = np.abs(angle) > reach
    rows = np.arange(len(angle))
    for turning, step in ((phase == ROLL, -1), (phase == STRIKE, 1)):
        # The roll's first row past the reach, the strike's last; and its neighbour on the
        # edge side (before it in the roll, after it in the strike), in the same turn.
        neighbour = np.clip(rows + step, 0, len(rows) - 1)
        on_edge = turning[neighbour] & (owner[neighbour] == owner) & (neighbour != rows)
        passing = np.flatnonzero(turning & past & ~(past[neighbour] & on_edge))
        beside = neighbour[passing]
        nearer = on_edge[passing] & (
            reach[beside] - np.abs(angle[beside]) < np.abs(angle[passing]) - reach[passing]
        )
        at_reach[passing[~nearer]] = True
        at_reach[beside[nearer]] = True
    return at_reach


@dataclass(frozen=True)
class _Stance:
    """The foot on every contact frame of its anchors, one row per (anchor, frame).

    correction : (M, 3) the ankle's target less the FK ankle carried by the anchor's lift
    relation : (M, 3, 3) world turn from the FK foot to the target foot
    toe_change : (M, 3, 3) the turn from the FK toe to the target toe, both relative to the
        foot (as ``FootTargets.toe``)
    starts : (K,) first row of each anchor; ``contact`` : (K,) its first contact frame
    """

    correction: np.ndarray
    relation: np.ndarray
    toe_change: np.ndarray
    starts: np.ndarray
    contact: np.ndarray

    def row(self, owner: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """The row of anchor ``owner`` at contact ``frame`` (broadcast)."""
        return self.starts[owner] + frame - self.contact[owner]


def _stance(frames, fk: FootPath, unit_foot, unit_toe, geometry, anchors: list[Anchor]) -> _Stance:
    """The heel-toe cycle of every anchor, frame by frame (see :func:`foot_targets`), given
    the FK foot's and toe's rotations without scale ``(N, 3, 3)`` (``unit_toe`` None without a
    toe)."""
    count, first_frame = len(frames), int(frames[0])
    contact = _events(anchors, "contact")
    lift = _events(anchors, "lift")
    counts = lift - contact
    owner, row_in = arrays.concatenated_ranges(np.zeros(len(anchors), dtype=np.int64), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    frame = contact[owner] + row_in
    at = np.clip(frame - first_frame, 0, count - 1)  # a step may reach past the clip's ends
    plant = _events(anchors, "plant")[owner]
    heel_off = _events(anchors, "heel_off")[owner]
    phase = np.where(frame < plant, STRIKE, np.where(frame < heel_off, FLAT, ROLL))

    tilt, held_ankle, held_foot, held_sole = _held_feet(fk, unit_foot, unit_toe, geometry, anchors)
    # The FK foot's turn since its first flat frame (strike) or its last (roll), in the
    # anchor's tilted frame: the foot pitches as animated, on the terrain's slope.
    since = np.where(phase == STRIKE, plant, np.where(phase == ROLL, heel_off - 1, frame))
    since = np.clip(since - first_frame, 0, count - 1)
    # Only the FK foot's pitch (how far its ankle-to-toe line has tipped since), about the
    # ground's axis across the held foot: a foot that also twists or rolls sideways as it
    # lands or pushes off would drag the heel's (the toes') sides along the ground.
    held_forward = geometry.toe_joint(held_ankle, held_foot) - held_ankle
    across = rotations.normalize(rotations.cross(tilt @ UP, held_forward))[owner]
    forward = geometry.toe_joint(fk.ankle, fk.foot) - fk.ankle
    elevation = np.arctan2(forward[:, 2], rotations.length(forward[:, :2]))
    heel, toe_joint = held_sole[:, footprint.HEEL], geometry.toe_joint(held_ankle, held_foot)
    strike_edge, strike_reach, strike_onwards = _over_edges(anchors, "strike_edge", held_ankle, heel)
    roll_edge, roll_reach, roll_onwards = _over_edges(anchors, "roll_edge", held_ankle, toe_joint)
    rolling = phase == ROLL
    edge = np.where(rolling[:, None], roll_edge[owner], strike_edge[owner])
    grounded = np.where(rolling[:, None], toe_joint[owner], heel[owner])
    reach = np.where(rolling, roll_reach[owner], strike_reach[owner])
    onwards = np.where(rolling, roll_onwards[owner], strike_onwards[owner])
    # About the edge as far as the heel (ball) turns before it reaches the ground beyond, then
    # about the heel (ball) there (or no further, where another part of the foot would reach
    # the ground first); standing on the ground itself, about it at once. (A turn about the
    # ground's up x forward, right-handed, tips the toe down.)
    angle = elevation[since] - elevation[at]
    # Struck on the toe tip alone (the heel and ball over an edge), the foot keeps its flat
    # pitch: FK's heel-first pitch about the toes would swing the heel down past the edge.
    tip_strike = np.array([a.strike_edge is not None and a.strike_edge.on_toes for a in anchors])[owner]
    angle = np.where(tip_strike & (phase == STRIKE), 0.0, angle)
    at_reach = onwards & _passing_frames(angle, reach, owner, phase)  # (where it turns on)
    over = np.where(at_reach, np.copysign(reach, angle), np.clip(angle, -reach, reach))
    first = rotations.axis_angle_matrix(across, over)
    second = rotations.axis_angle_matrix(across, np.where(onwards & ~at_reach, angle - over, 0.0))
    on_edge = edge + np.einsum("mij,mj->mi", first, held_ankle[owner] - edge)
    landed = edge + np.einsum("mij,mj->mi", first, grounded - edge)
    ankle = landed + np.einsum("mij,mj->mi", second, on_edge - landed)
    turn = second @ first
    foot = turn @ held_foot[owner]
    lifted = fk.ankle[at] + np.array([a.lift for a in anchors])[owner, None] * UP
    unit_target = _unit(foot)
    relation = unit_target @ np.swapaxes(unit_foot[at], -1, -2)
    toe_change = _toe_changes(fk, geometry, held_foot, unit_target, unit_foot, unit_toe, owner, at)
    return _Stance(ankle - lifted, relation, toe_change, starts, contact)


def _held_feet(fk: FootPath, unit_foot, unit_toe, geometry, anchors: list[Anchor]):
    """Each anchor's foot as it holds it: its tilt from the FK foot ``(K, 3, 3)``, ankle
    ``(K, 3)``, foot's rotation ``(K, 3, 3)`` (with scale) and footprint ``(K, P, 3)``."""
    tilt = np.array([a.rotation for a in anchors])
    reference = np.array([a.reference for a in anchors])
    held_ankle = np.array([a.ankle for a in anchors])
    held_foot = tilt @ fk.foot[reference]  # (K, 3, 3), the anchor's foot, with scale
    # The footprint as held: flat toes, or the animated toes where the bake leaves them.
    held_toe = None if fk.toe_solved or fk.toe is None else (
        held_foot @ np.swapaxes(unit_foot[reference], -1, -2) @ unit_toe[reference]
    )
    return tilt, held_ankle, held_foot, geometry.sole(held_ankle, held_foot, held_toe)


def _toe_changes(fk: FootPath, geometry, held_foot, unit_target, unit_foot, unit_toe, owner, at) -> np.ndarray:
    """The turn from the FK toe to the target toe on each stance row ``(M, 3, 3)``, both
    relative to the foot, given the held feet ``(K, 3, 3)``, the rows' target feet without
    scale ``(M, 3, 3)``, and their anchors ``owner`` and clip frames ``at`` ``(M,)``."""
    toe_change = np.broadcast_to(np.eye(3), (len(at), 3, 3)).copy()
    if geometry.has_toe and fk.toe_solved:
        # The toes lie flat where the anchor put them, from the plant to the lift: through the
        # roll the foot turns about them.
        flat_toe = _unit(held_foot @ geometry.toe_turn)[owner]
        toe = np.swapaxes(unit_target, -1, -2) @ flat_toe
        fk_toe = np.swapaxes(unit_foot[at], -1, -2) @ unit_toe[at]
        toe_change = toe @ np.swapaxes(fk_toe, -1, -2)
    return toe_change
