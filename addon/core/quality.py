"""Measuring a bake the way the method's "done" list does, on the whole footprint: planted
error, sliding of the pinned contact, penetration, knees, pelvis. The same numbers go into the
bake report and into the tests' expectations."""

from __future__ import annotations

import numpy as np

from . import footprint
from .arrays import reduce_last_axis
from .ccd import signed_bend
from .placement import UP, Terrain
from .rotations import length
from .clip import ClipSolution, LegPaths, LegResult
from .steps import FLAT, ROLL, STRIKE

# Penetration shallower than this is numerical noise, not a foot in the ground; deeper counts.
PENETRATION_NOISE = 0.0005
# A knee counts as bent the other way from the FK only where both bend more than this
# (radians): nearly straight, the sign is noise.
KNEE_FLIP_MIN_BEND = 1e-3
# How far to each side a point inside the terrain looks for the surface it went in through
# (a toe 4 mm past a riser is 4 mm deep, not the riser's height): doubling distances.
_SIDE_PROBES = 0.001 * 2.0 ** np.arange(8)  # 1 mm .. 128 mm
_ABOVE_ALL = 1.0e3
_DIRECTIONS = np.array([[np.cos(a), np.sin(a), 0.0] for a in np.arange(8) * np.pi / 4])


def clearance(
    points: np.ndarray, terrain: Terrain, above: float, below: float, trace_from: np.ndarray | None = None,
    side_probes: bool = True,
) -> np.ndarray:
    """Height of each point above the terrain under it, shape ``points.shape[:-1]``.

    Inside the terrain it is minus the point's depth: the smaller of the vertical depth and
    the distance to the side surface it went in through (probed horizontally, to 128 mm).
    NaN where nothing is under the point. ``trace_from`` (same shape as ``points``) sets where
    the traces start (``above`` over it), when the points may be far from the ground (an FK
    foot on stairs). ``below`` may be each point's own (shape ``points.shape[:-1]``). Without
    ``side_probes``, inside is minus the vertical depth alone.
    """
    shape = points.shape[:-1]
    rows = points.reshape(-1 if shape else 1, int(np.prod(shape[1:], dtype=np.int64)), 3)
    starts = rows if trace_from is None else trace_from.reshape(rows.shape)
    below = np.broadcast_to(below, shape).reshape(rows.shape[:-1])
    height = np.empty(rows.shape[:-1])
    # A block of rows at a time: a long clip's every footprint point, with the traces' own
    # arrays beside it, would take hundreds of megabytes.
    step = max(1, _CLEARANCE_BLOCK // max(rows.shape[1], 1))
    for block in range(0, len(rows), step):
        part = slice(block, block + step)
        flat, origin = rows[part].reshape(-1, 3), starts[part].reshape(-1, 3)
        lifted = np.maximum(origin[:, 2] - flat[:, 2], 0.0)
        query = flat + lifted[:, None] * UP
        ground = terrain.heights(query, above, below[part].reshape(-1) + lifted)
        height[part] = (flat[:, 2] - ground).reshape(-1, rows.shape[1])
    height = height.reshape(-1)
    inside = np.flatnonzero(height < -PENETRATION_NOISE)
    if inside.size and side_probes:
        height[inside] = -_depth(points.reshape(-1, 3)[inside], -height[inside], terrain)
    height[~np.isfinite(height)] = np.nan
    return height.reshape(shape)


_CLEARANCE_BLOCK = 1 << 16  # points


def _depth(points: np.ndarray, vertical: np.ndarray, terrain: Terrain) -> np.ndarray:
    """Depth of points inside the terrain: the vertical depth, or the nearest horizontal
    distance at which the ground is below the point, whichever is smaller."""
    depth = vertical.copy()
    for distance in _SIDE_PROBES:
        probes = (points[:, None] + distance * _DIRECTIONS[None]).reshape(-1, 3)
        # Terrain over the point's height there (from just above it, so that the floor the
        # point stands on does not count): none in some direction, and the point is that far
        # from the air.
        ground = terrain.heights(probes + PENETRATION_NOISE * UP, _ABOVE_ALL, 0.0)
        outside = (~np.isfinite(ground)).reshape(len(points), -1).any(axis=1)
        depth = np.where(outside, np.minimum(depth, distance), depth)
    return depth


def lowest_clearance(sole: np.ndarray, terrain: Terrain, above: float, below: float,
                     trace_from: np.ndarray | None = None, side_probes: bool = True) -> np.ndarray:
    """The lowest point of each footprint relative to the terrain, shape (N,): how far the
    foot hovers (positive) or is sunk in (negative; see :func:`clearance`). NaN where nothing
    is under it."""
    dense = footprint.densify(sole)
    origin = None if trace_from is None else footprint.densify(trace_from)
    return _lowest(clearance(dense, terrain, above, below, origin, side_probes))


def _lowest(values: np.ndarray) -> np.ndarray:
    """The lowest of each row of clearances (N, K), NaN where the whole row is."""
    return np.where(np.isnan(values).all(axis=1), np.nan, np.nanmin(np.where(np.isnan(values), np.inf, values), axis=1))


def pinned_slide(sole: np.ndarray, phases: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """Horizontal motion per frame of the contact the bake pins, shape (N-1,): the whole
    footprint while flat, the heel in the strike, the ball in the roll (between two phases,
    the point both pin: the heel from strike to flat, the ball from flat to roll); 0 where
    the foot is not on the ground on both frames."""
    motion = length(np.diff(sole[:, :, :2], axis=0))  # (N-1, 9)
    both_flat = (phases[1:] == FLAT) & (phases[:-1] == FLAT)
    rolling = (phases[1:] == ROLL) | (phases[:-1] == ROLL)
    striking = (phases[1:] == STRIKE) | (phases[:-1] == STRIKE)
    pinned = np.where(
        both_flat, reduce_last_axis(np.maximum, motion),
        np.where(rolling, motion[:, footprint.BALL], np.where(striking, motion[:, footprint.HEEL], 0.0)),
    )
    return np.where(planted[1:] & planted[:-1], pinned, 0.0)


def _stats_mm(values: np.ndarray) -> dict:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"mean": None, "max": None}
    return {"mean": _mm(values.mean()), "max": _mm(values.max())}


def _mm(metres: float, digits: int = 3) -> float:
    return round(float(metres) * 1000, digits) + 0.0  # (+ 0.0: no -0.0)


# The numbers of a leg that only the solve knows: a saved file's report has them null.
SOLVE_NUMBERS = (
    "unsupported_steps", "unreachable_frames", "unreachable", "swing_lift_mm_max",
    "swing_delay_frames_max", "landing_error_mm_max",
)


def leg_report(leg: LegPaths, terrain: Terrain, frames: np.ndarray | None = None) -> dict:
    """One leg's numbers, as plain JSON-ready data, traced within the terrain's window. A :class:`.clip.LegResult` (the bake's)
    also gives what only the solve knows (unreachable frames, swing lift and delay, landing
    error, unsupported steps); the paths alone (a saved file's) leave those None."""
    planted, above, below = leg.planted, terrain.above, terrain.below
    # FK's feet stand whole treads deep in stairs: how far under the surface they are, not
    # how near a side, is what they are off by (and probing every side of every point deep in
    # the stairs would cost most of the bake).
    fk_clearance = lowest_clearance(leg.fk_sole[planted], terrain, above, below, trace_from=leg.sole[planted],
                                    side_probes=False)
    bend = signed_bend(leg.knee - leg.hip, leg.ankle - leg.knee, leg.hinge)
    fk_bend = signed_bend(leg.fk_knee - leg.fk_hip, leg.fk_ankle - leg.fk_knee, leg.fk_hinge)
    swinging = ~planted
    # One trace of the footprint (and the ankle) on every frame gives both the planted error
    # and the depths. Only points under the ground make a penetration, so a swinging foot's
    # traces need reach no deeper than the points themselves: the same depths, and the
    # terrain far under it is skipped.
    points = np.concatenate([footprint.densify(leg.sole), leg.ankle[:, None]], axis=1)
    heights = clearance(points, terrain, above, np.where(planted, below, 0.0)[:, None])
    planted_clearance = _lowest(heights[planted, :-1])
    depth = np.clip(-np.nan_to_num(heights, nan=0.0), 0.0, None).max(axis=1)
    swing_depth, contact_depth = depth[swinging], depth[planted]
    jump = length(np.diff(leg.ankle, axis=0))
    fk_jump = length(np.diff(leg.fk_ankle, axis=0))
    flips = np.flatnonzero(
        (np.sign(bend) * np.sign(fk_bend) < 0) & (np.abs(bend) > KNEE_FLIP_MIN_BEND)
        & (np.abs(fk_bend) > KNEE_FLIP_MIN_BEND)
    )
    solved = _solve_numbers(leg, frames) if isinstance(leg, LegResult) else dict.fromkeys(SOLVE_NUMBERS)
    return {
        "planted_frames": int(planted.sum()),
        "unsupported_steps": solved["unsupported_steps"],
        "plant_error_mm": _stats_mm(np.abs(planted_clearance)),
        "fk_plant_error_mm": _stats_mm(np.abs(fk_clearance)),
        "slide_mm_per_frame_max": _mm(pinned_slide(leg.sole, leg.phases, planted).max(initial=0.0)),
        "unreachable_frames": solved["unreachable_frames"],
        "unreachable": solved["unreachable"],
        "swing_penetration_frames": int(np.sum(swing_depth > PENETRATION_NOISE)),
        "swing_penetration_mm_max": _mm(swing_depth.max(initial=0.0) if (swing_depth > PENETRATION_NOISE).any() else 0.0),
        "contact_penetration_mm_max": _mm(contact_depth.max(initial=0.0) if (contact_depth > PENETRATION_NOISE).any() else 0.0),
        "swing_lift_mm_max": solved["swing_lift_mm_max"],
        "swing_delay_frames_max": solved["swing_delay_frames_max"],
        "landing_error_mm_max": solved["landing_error_mm_max"],
        "foot_motion_mm_per_frame_max": _mm(jump.max(initial=0.0), 2),
        "fk_foot_motion_mm_per_frame_max": _mm(fk_jump.max(initial=0.0), 2),
        "knee_bend_deg": {
            "min": round(float(np.degrees(bend.min())), 2),
            "max": round(float(np.degrees(bend.max())), 2),
        },
        "knee_change_deg_per_frame_max": round(float(np.degrees(np.abs(np.diff(bend)).max(initial=0))), 2),
        "fk_knee_change_deg_per_frame_max": round(
            float(np.degrees(np.abs(np.diff(fk_bend)).max(initial=0))), 2
        ),
        "knee_flip_frames": int(flips.size),
    }


def _solve_numbers(leg: LegResult, frames: np.ndarray | None) -> dict:
    """The leg's :data:`SOLVE_NUMBERS`."""
    missed = np.flatnonzero((leg.weight > 0) & ~leg.reached)
    miss = length(leg.ankle[missed] - leg.target[missed])
    labels = np.arange(len(leg.planted)) if frames is None else np.asarray(frames)
    landed = leg.ankle[leg.landing_frames, :2] - leg.landing_points[:, :2]
    return {
        "unsupported_steps": [[s.plant, s.lift] for s in leg.unsupported],
        "unreachable_frames": int(missed.size),
        "unreachable": [[int(labels[f]), _mm(m, 1)] for f, m in zip(missed, miss)],
        "swing_lift_mm_max": _mm(leg.swing_lift.max(initial=0.0)),
        "swing_delay_frames_max": round(float(np.abs(leg.swing_delay).max(initial=0.0)), 2),
        "landing_error_mm_max": _mm(length(landed).max(initial=0.0)),
    }


def pelvis_report(
    lift: np.ndarray,
    drop: np.ndarray | None = None,
    required: np.ndarray | None = None,
    body_offset: np.ndarray | None = None,
) -> dict:
    """The pelvis' numbers, metres, over the frames (arrays of shape (N,)).

    lift : how much higher than animated the pelvis is (the body's carry less the drop)
    drop : how far it was lowered below the carried body so that the legs reach
    required : the least drop each frame needed
    body_offset : the body's carry over the terrain
    Those not given (a saved file does not tell them apart) are None.
    """
    def metres(value):
        return None if value is None else round(float(value), 4) + 0.0  # (+ 0.0: no -0.0)

    known = drop is not None
    return {
        "drop_max_m": metres(drop.max() if known else None),
        "drop_mean_m": metres(drop.mean() if known else None),
        "drop_beyond_needed_max_m": metres(np.max(drop - required) if known else None),
        "body_offset_min_m": metres(body_offset.min() if known else None),
        "body_offset_max_m": metres(body_offset.max() if known else None),
        "lift_min_m": metres(lift.min()),
        "lift_max_m": metres(lift.max()),
        "lift_mean_m": metres(lift.mean()),
    }


def clip_report(solution: ClipSolution, terrain: Terrain) -> dict:
    """The measured quality of a solved clip, as plain JSON-ready data."""
    return {
        "frames": [int(solution.frames[0]), int(solution.frames[-1])],
        "legs": {
            foot: leg_report(leg, terrain, solution.frames)
            for foot, leg in solution.legs.items()
        },
        "pelvis": pelvis_report(
            solution.body_offset - solution.pelvis_drop, solution.pelvis_drop,
            solution.pelvis_required, solution.body_offset,
        ),
    }
