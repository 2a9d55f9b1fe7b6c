"""Measuring a bake the way the method's "done" list does: planted error, sliding, knees,
pelvis. The same numbers go into the bake report and into the tests' expectations."""

from __future__ import annotations

import numpy as np

from .arrays import reduce_last_axis
from .ccd import signed_bend
from .placement import Terrain
from .rotations import length
from .solve import ClipSolution, LegResult
from .trajectory import densify_sole

# Swing penetration shallower than this is numerical noise, not a foot in the ground.
PENETRATION_NOISE = 0.0005


def sole_clearance(
    sole: np.ndarray, terrain: Terrain, above: float, below: float, trace_from: np.ndarray | None = None
) -> np.ndarray:
    """Height of each sole's closest point above the terrain under it, shape (N,).

    Negative: sunk in. NaN where nothing is under any sole point. ``trace_from`` (N, P, 3)
    sets where the traces start (``above`` over it), when the sole itself may be far from the
    ground (the FK sole on stairs).
    """
    count, points, _ = sole.shape
    origin = (sole if trace_from is None else trace_from).reshape(-1, 3)
    lifted = np.maximum(origin[:, 2] - sole.reshape(-1, 3)[:, 2], 0.0)
    query = sole.reshape(-1, 3) + lifted[:, None] * np.array([0.0, 0.0, 1.0])
    height = sole.reshape(-1, 3)[:, 2] - terrain.heights(query, above, below + lifted.max(initial=0.0))
    clearance = reduce_last_axis(np.minimum, height.reshape(count, points))
    return np.where(np.isfinite(clearance), clearance, np.nan)


def planted_slide(sole: np.ndarray, planted: np.ndarray) -> np.ndarray:
    """Horizontal motion of the sole between consecutive planted frames, shape (N-1,)."""
    motion = reduce_last_axis(np.maximum, length(np.diff(sole[:, :, :2], axis=0)))
    return np.where(planted[1:] & planted[:-1], motion, 0.0)


def _stats_mm(values: np.ndarray) -> dict:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"mean": None, "max": None}
    return {"mean": round(float(values.mean()) * 1000, 3), "max": round(float(values.max()) * 1000, 3)}


def leg_report(leg: LegResult, terrain: Terrain, above: float, below: float) -> dict:
    planted = leg.planted
    fk_clearance = sole_clearance(
        leg.fk_sole[planted], terrain, above, below, trace_from=leg.sole[planted]
    )
    clearance = sole_clearance(leg.sole[planted], terrain, above, below)
    bend = signed_bend(leg.knee - leg.hip, leg.ankle - leg.knee, leg.hinge)
    fk_bend = signed_bend(leg.fk_knee - leg.fk_hip, leg.fk_ankle - leg.fk_knee, leg.fk_hinge)
    active = leg.weight > 0
    swinging = ~planted
    # Only points under the ground make a penetration, so the traces need reach no deeper than
    # the sole itself: the same depths, and the terrain far under a swinging foot is skipped.
    swing_clearance = sole_clearance(densify_sole(leg.sole[swinging]), terrain, above, 0.0)
    depth = np.clip(-np.nan_to_num(swing_clearance, nan=0.0), 0.0, None)
    landed = leg.ankle[leg.landing_frames, :2] - leg.landing_points[:, :2]
    landing_error = length(landed)
    jump = length(np.diff(leg.ankle, axis=0))
    fk_jump = length(np.diff(leg.fk_ankle, axis=0))
    return {
        "planted_frames": int(planted.sum()),
        "unsupported_steps": [[s.plant, s.lift] for s in leg.unsupported],
        "plant_error_mm": _stats_mm(np.abs(clearance)),
        "fk_plant_error_mm": _stats_mm(np.abs(fk_clearance)),
        "slide_mm_per_frame_max": _stats_mm(planted_slide(leg.sole, planted))["max"] or 0.0,
        "unreachable_frames": int(np.sum(active & ~leg.reached)),
        "swing_penetration_frames": int(np.sum(depth > PENETRATION_NOISE)),
        "swing_penetration_mm_max": round(float(depth.max(initial=0.0)) * 1000, 3),
        "swing_lift_mm_max": round(float(leg.swing_lift.max(initial=0.0)) * 1000, 3),
        "landing_error_mm_max": round(float(landing_error.max(initial=0.0)) * 1000, 3),
        "foot_motion_mm_per_frame_max": round(float(jump.max(initial=0.0)) * 1000, 2),
        "fk_foot_motion_mm_per_frame_max": round(float(fk_jump.max(initial=0.0)) * 1000, 2),
        "knee_bend_deg": {
            "min": round(float(np.degrees(bend.min())), 2),
            "max": round(float(np.degrees(bend.max())), 2),
        },
        "knee_change_deg_per_frame_max": round(float(np.degrees(np.abs(np.diff(bend)).max(initial=0))), 2),
        "fk_knee_change_deg_per_frame_max": round(
            float(np.degrees(np.abs(np.diff(fk_bend)).max(initial=0))), 2
        ),
    }


def clip_report(solution: ClipSolution, terrain: Terrain, above: float, below: float) -> dict:
    """The measured quality of a solved clip, as plain JSON-ready data."""
    return {
        "frames": [int(solution.frames[0]), int(solution.frames[-1])],
        "legs": {
            foot: leg_report(leg, terrain, above, below) for foot, leg in solution.legs.items()
        },
        "pelvis": {
            "drop_max_m": round(float(solution.pelvis_drop.max()), 4),
            "drop_mean_m": round(float(solution.pelvis_drop.mean()), 4),
            "drop_beyond_needed_max_m": round(
                float(np.max(solution.pelvis_drop - solution.pelvis_required)), 4
            ),
            "body_offset_min_m": round(float(solution.body_offset.min()), 4),
            "body_offset_max_m": round(float(solution.body_offset.max()), 4),
        },
    }
