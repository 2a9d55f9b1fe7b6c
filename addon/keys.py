"""Writing baked channels as keyframes, fast (``keyframe_points.add`` + ``foreach_set``)."""

from __future__ import annotations

import bpy
import numpy as np

from . import compat

# Every per-key property, so that the keys a bake keeps (outside its frames) keep everything.
_KEY_PROPERTIES = (
    ("co", 2, np.float64),
    ("handle_left", 2, np.float64),
    ("handle_right", 2, np.float64),
    ("interpolation", 1, np.int32),
    ("handle_left_type", 1, np.int32),
    ("handle_right_type", 1, np.int32),
    ("easing", 1, np.int32),
    ("type", 1, np.int32),
    ("back", 1, np.float64),
    ("amplitude", 1, np.float64),
    ("period", 1, np.float64),
)


def _enum_value(prop: str, item: str) -> int:
    return bpy.types.Keyframe.bl_rna.properties[prop].enum_items[item].value


def _new_keys(frames: np.ndarray, values: np.ndarray) -> dict[str, np.ndarray]:
    """Baked keys: Bezier with auto-clamped handles (recomputed by ``FCurve.update``)."""
    count = len(frames)
    co = np.column_stack([frames, values]).astype(np.float64)
    return {
        "co": co,
        "handle_left": co.copy(),
        "handle_right": co.copy(),
        "interpolation": np.full(count, _enum_value("interpolation", "BEZIER"), np.int32),
        "handle_left_type": np.full(count, _enum_value("handle_left_type", "AUTO_CLAMPED"), np.int32),
        "handle_right_type": np.full(count, _enum_value("handle_right_type", "AUTO_CLAMPED"), np.int32),
        "easing": np.full(count, _enum_value("easing", "AUTO"), np.int32),
        "type": np.full(count, _enum_value("type", "KEYFRAME"), np.int32),
        "back": np.full(count, 1.70158),
        "amplitude": np.zeros(count),
        "period": np.zeros(count),
    }


def write_channel(
    action: bpy.types.Action,
    slot,
    data_path: str,
    index: int,
    group: str,
    frames: np.ndarray,
    values: np.ndarray,
) -> None:
    """Key ``values`` on ``frames`` for one channel, replacing its keys in that range.

    Keys outside the frames are kept as they were, so a bake of part of a clip leaves the
    rest alone.
    """
    fcurve = compat.ensure_fcurve(action, slot, data_path, index, group)
    points = fcurve.keyframe_points
    count = len(points)
    co = np.empty(count * 2)
    points.foreach_get("co", co)
    frame = co[0::2]
    kept = (frame < frames[0] - 1e-3) | (frame > frames[-1] + 1e-3)
    new = _new_keys(frames, values)
    if kept.any():
        existing = {}
        for name, width, dtype in _KEY_PROPERTIES:
            data = np.empty(count * width, dtype=dtype)
            points.foreach_get(name, data)
            existing[name] = data.reshape(count, width) if width > 1 else data
        merged = {name: np.concatenate([existing[name][kept], new[name]]) for name in new}
    else:  # the bake covers every key: nothing to keep
        merged = new
    order = np.argsort(merged["co"][:, 0], kind="stable")
    points.clear()
    points.add(len(order))
    for name, _, _ in _KEY_PROPERTIES:
        points.foreach_set(name, merged[name][order].ravel())
    # Recomputes the new keys' auto-clamped handles.
    fcurve.update()
