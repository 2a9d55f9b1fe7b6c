"""Where each foot must be: traces under planted feet and the per-frame foot targets.

Method parts 1 and 2. One anchor per plant (Kovar et al.'s footskate cleanup): the foot is
traced once per step, placed so its sole meets the terrain and tilted to the surface normal,
and held there for every planted frame, which removes sliding. Around each plant the
correction eases in and out, so that the foot joins its own animated path without a jump.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import arrays, pose, rotations
from .steps import Step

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
    """The level geometry, as method part 1's ``trace(from, to, geometry)``."""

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
class FootTargets:
    """Per-frame targets of one foot, all shape ``(N, ...)``.

    offset : vertical offset of the foot's path from its FK path (the terrain under it)
    correction : (N, 3) extra translation of the ankle (sliding removed, eased)
    rotation : (N, 3, 3) world rotation applied to the FK foot about its ankle
    weight : (N,) IK weight; 0 where the foot has no terrain under it
    """

    offset: np.ndarray
    correction: np.ndarray
    rotation: np.ndarray
    weight: np.ndarray


def interpolate_across_swings(frames: np.ndarray, steps: list[Step], values) -> np.ndarray:
    """A per-plant value held through each plant and eased (C1) across each swing, (N,).

    ``steps`` are in time order; before the first plant and after the last the value is held.
    """
    if not steps:
        return np.zeros(frames.shape)
    values = np.asarray(values, dtype=float)
    plants = np.array([s.plant for s in steps])
    last_planted = np.array([s.lift - 1 for s in steps])
    # The plant at or before each frame (by its first frame), and the one after it.
    before = np.clip(np.searchsorted(plants, frames, side="right") - 1, 0, len(steps) - 1)
    after = np.clip(before + 1, 0, len(steps) - 1)
    start, end = last_planted[before], plants[after]
    swinging = (frames > start) & (frames < end) & (after > before)
    t = smoothstep((frames - start) / np.where(end > start, end - start, 1))
    curve = np.where(swinging, values[before] + t * (values[after] - values[before]), values[before])
    return np.where(frames < plants[0], values[0], curve)


def _ease_around(frames: np.ndarray, plant, lift, blend_frames: float) -> np.ndarray:
    """1 on the planted frames ``plant .. lift - 1``, easing to 0 over ``blend_frames`` on
    either side (``plant`` and ``lift`` broadcast with ``frames``)."""
    distance = np.maximum(np.maximum(plant - frames, frames - (lift - 1)), 0)
    return smoothstep(1.0 - distance / (blend_frames + 1.0))


def foot_targets(
    frames: np.ndarray,
    fk_ankle: np.ndarray,
    fk_foot_rotation: np.ndarray,
    anchors: list[Anchor],
    unsupported: list[Step],
    blend_frames: float,
) -> FootTargets:
    """Targets of one foot over the clip from its anchors.

    Parameters
    ----------
    frames : array, shape (N,)
    fk_ankle : array, shape (N, 3)
    fk_foot_rotation : array, shape (N, 3, 3)
        World orientation of the FK foot bone (may include the armature's scale).
    anchors : placed plants, in time order
    unsupported : plants with no terrain under them: the foot keeps its FK pose there
    """
    count = len(frames)
    offset = interpolate_across_swings(frames, [a.step for a in anchors], [a.lift for a in anchors])
    correction = np.zeros((count, 3))
    quaternion = np.tile([1.0, 0.0, 0.0, 0.0], (count, 1))
    if anchors:
        # Every (anchor, frame) pair the anchors reach: each plant and its ease on either side.
        plant = np.array([a.step.plant for a in anchors])
        lift = np.array([a.step.lift for a in anchors])
        reach = int(np.ceil(blend_frames)) + 1
        first = np.clip(plant - reach - frames[0], 0, count)
        stop = np.clip(lift + reach - frames[0], 0, count)
        owner, index = arrays.concatenated_ranges(first, np.maximum(stop - first, 0))
        span = frames[index]
        influence = _ease_around(span, plant[owner], lift[owner], blend_frames)
        # The anchor's pose relative to the FK foot on each planted frame; outside the plant,
        # the relation at the nearest planted frame, scaled down by the ease.
        nearest = np.clip(np.clip(span, plant[owner], lift[owner] - 1) - frames[0], 0, count - 1)
        references = np.array([a.reference for a in anchors])
        anchor_rotation = np.array([a.rotation for a in anchors]) @ fk_foot_rotation[references]
        relative = anchor_rotation[owner] @ pose.invert(fk_foot_rotation)[nearest]
        anchor_ankle = np.array([a.ankle for a in anchors]) - np.array([a.lift for a in anchors])[:, None] * UP
        shift = influence[:, None] * (anchor_ankle[owner] - fk_ankle[nearest])
        for axis in range(3):  # summed per frame (bincount: many times faster than np.add.at)
            correction[:, axis] = np.bincount(index, weights=shift[:, axis], minlength=count)
        eased = rotations.quat_slerp(
            np.array([1.0, 0.0, 0.0, 0.0]), rotations.quat_from_matrix(relative), influence
        )
        # Where the eases of neighbouring plants overlap, they compose in time order.
        by_frame = np.argsort(index, kind="stable")  # each frame's pairs stay in time order
        ordered = index[by_frame]
        rank = np.empty(len(index), dtype=np.int64)
        rank[by_frame] = np.arange(len(index)) - np.searchsorted(ordered, ordered, side="left")
        for level in range(int(rank.max(initial=-1)) + 1):
            at = rank == level
            quaternion[index[at]] = rotations.quat_multiply(eased[at], quaternion[index[at]])
    weight = np.ones(count)
    for step in unsupported:
        weight = np.minimum(weight, 1.0 - _ease_around(frames, step.plant, step.lift, blend_frames))
    return FootTargets(offset, correction, rotations.matrix_from_quat(quaternion), weight)
