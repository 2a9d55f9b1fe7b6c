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
    """The level geometry, traced as ``trace(from, to, geometry)``: vertically, down onto it."""

    def cast_down(self, points: np.ndarray, above: float, below: float) -> TraceHits:
        """First hit going down from ``points + above * UP`` to ``points - below * UP``."""

    def heights(self, points: np.ndarray, above: float, below: float) -> np.ndarray:
        """The height of that first hit, shape (N,); ``-inf`` where nothing is hit."""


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
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place plants on the terrain, all at once.

    Parameters
    ----------
    ankles : array, shape (K, 3)
        FK ankle of each plant at its reference frame (world).
    soles : array, shape (K, P, 3)
        FK sole points (heel to toe tip) at the reference frames.
    origin_lifts : array, shape (K,)
        How far the terrain is already known to be above the animation's floor at each
        plant: its traces start ``settings.trace_above`` above that, so a climbing character
        keeps finding the steps under it without tracing from the sky (and hitting overhangs).

    Returns
    -------
    placed : array, shape (K,), bool — False where nothing is under the foot
    lifts : array, shape (K,) — vertical offset of the anchor from the FK ankle
    tilts : array, shape (K, 3, 3) — rotation of the foot about its ankle, to the surface
    """
    shift = origin_lifts[:, None] * UP
    centre = terrain.cast_down(soles.mean(axis=1) + shift, settings.trace_above, settings.trace_below)
    tilts = limited_tilt(centre.normal, settings.tilt_limit)
    tilted = ankles[:, None] + rotations.rotate_points(tilts, soles - ankles[:, None])
    count, points, _ = tilted.shape
    ground = terrain.heights((tilted + shift[:, None]).reshape(-1, 3), settings.trace_above, settings.trace_below)
    hit = np.isfinite(ground).reshape(count, points)
    # Lowest point touching, none inside: on a step edge the part over the lower tread hangs.
    rise = ground.reshape(count, points) - tilted[..., 2]
    placed = centre.hit & hit.any(axis=1)
    return placed, np.where(placed, rise.max(axis=1), 0.0), tilts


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
    unit_foot = _unit(fk.foot)
    fk_toe = None if fk.toe is None else np.swapaxes(unit_foot, -1, -2) @ _unit(fk.toe)
    toe = None if fk_toe is None else fk_toe.copy()
    if anchors:
        contact = _events(anchors, "contact")
        lift = _events(anchors, "lift")
        stance = _stance(frames, fk, unit_foot, geometry, anchors)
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
        # Where the eases of neighbouring steps overlap, they compose in time order.
        by_frame = np.argsort(index, kind="stable")  # each frame's pairs stay in time order
        ordered = index[by_frame]
        rank = np.empty(len(index), dtype=np.int64)
        rank[by_frame] = np.arange(len(index)) - np.searchsorted(ordered, ordered, side="left")
        for level in range(int(rank.max(initial=-1)) + 1):
            at = rank == level
            quaternion[index[at]] = rotations.quat_multiply(eased[at], quaternion[index[at]])
        if toe is not None:
            # The toes come flat by the plant and leave the ground at the lift: the change from
            # the FK toe on the nearest frame from plant to lift, eased around them; where two
            # steps reach a frame, the nearer one.
            plant = _events(anchors, "plant")
            toe_weight = _ease_around(span, plant[owner], lift[owner], blend_frames)
            toe_nearest = stance.row(owner, np.clip(span, plant[owner], lift[owner] - 1))
            best = np.lexsort((-toe_weight, index))
            keep = best[np.concatenate([[True], index[best][1:] != index[best][:-1]])]
            change = rotations.quat_slerp(
                np.array([1.0, 0.0, 0.0, 0.0]), rotations.quat_from_matrix(stance.toe_change[toe_nearest[keep]]),
                toe_weight[keep],
            )
            toe[index[keep]] = rotations.matrix_from_quat(change) @ fk_toe[index[keep]]
    weight = np.ones(count)
    for step in unsupported:
        weight = np.minimum(weight, 1.0 - _ease_around(frames, step.contact, step.lift, blend_frames))
    return FootTargets(correction, rotations.matrix_from_quat(quaternion), toe, weight)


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


def _stance(frames, fk: FootPath, unit_foot, geometry, anchors: list[Anchor]) -> _Stance:
    """The heel-toe cycle of every anchor, frame by frame (see :func:`foot_targets`)."""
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

    tilt = np.array([a.rotation for a in anchors])
    reference = np.array([a.reference for a in anchors])
    held_ankle = np.array([a.ankle for a in anchors])
    held_foot = tilt @ fk.foot[reference]  # (K, 3, 3), the anchor's foot, with scale
    # The footprint as held: flat toes, or the animated toes where the bake leaves them.
    held_toe = None if fk.toe_solved or fk.toe is None else (
        held_foot @ np.swapaxes(unit_foot[reference], -1, -2) @ _unit(fk.toe[reference])
    )
    held_sole = geometry.sole(held_ankle, held_foot, held_toe)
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
    # (A turn about the ground's up x forward, right-handed, tips the toe down.)
    turn = rotations.axis_angle_matrix(across, elevation[since] - elevation[at])
    pivot = np.where(
        (phase == STRIKE)[:, None], held_sole[owner, footprint.HEEL],
        np.where((phase == ROLL)[:, None], geometry.toe_joint(held_ankle, held_foot)[owner], held_ankle[owner]),
    )
    ankle = pivot + np.einsum("mij,mj->mi", turn, held_ankle[owner] - pivot)
    foot = turn @ held_foot[owner]
    lifted = fk.ankle[at] + np.array([a.lift for a in anchors])[owner, None] * UP
    relation = _unit(foot) @ np.swapaxes(unit_foot[at], -1, -2)
    toe_change = np.broadcast_to(np.eye(3), (len(frame), 3, 3)).copy()
    if geometry.has_toe and fk.toe_solved:
        # The toes lie flat where the anchor put them, from the plant to the lift: through the
        # roll the foot turns about them.
        flat_toe = _unit(held_foot @ geometry.toe_turn)[owner]
        toe = np.swapaxes(_unit(foot), -1, -2) @ flat_toe
        fk_toe = np.swapaxes(unit_foot[at], -1, -2) @ _unit(fk.toe[at])
        toe_change = toe @ np.swapaxes(fk_toe, -1, -2)
    return _Stance(ankle - lifted, relation, toe_change, starts, contact)
