"""Writing baked channels as keyframes, fast (``keyframe_points.add`` + ``foreach_set``).

A channel keyed on every frame gets Blender's own auto-clamped handles; reduced keys
(:mod:`.core.reduction`) come with their handles, written as aligned handles, which Blender
keeps as they are.

Buffers use each property's own type (single-precision floats, enum ints), so that
``foreach_set`` and ``foreach_get`` copy them in bulk instead of converting key by key.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import compat

# Every per-key property, so that the keys a bake keeps (outside its frames) keep everything.
_KEY_PROPERTIES = (
    ("co", 2, np.float32),
    ("handle_left", 2, np.float32),
    ("handle_right", 2, np.float32),
    ("interpolation", 1, np.int32),
    ("handle_left_type", 1, np.int32),
    ("handle_right_type", 1, np.int32),
    ("easing", 1, np.int32),
    ("type", 1, np.int32),
    ("back", 1, np.float32),
    ("amplitude", 1, np.float32),
    ("period", 1, np.float32),
)
# What ``keyframe_insert`` gives a key and ``keyframe_points.add`` does not: the easing
# shapes' defaults. (``add`` already makes Bezier keys with auto-clamped handles.)
_EASING_DEFAULTS = {"back": 1.70158, "amplitude": 0.8, "period": 4.1}


def _enum_value(prop: str, item: str) -> int:
    return bpy.types.Keyframe.bl_rna.properties[prop].enum_items[item].value


def _new_keys(frames: np.ndarray, values: np.ndarray, handles=None) -> dict[str, np.ndarray]:
    """Every property of baked keys: Bezier with auto-clamped handles (placed by
    ``FCurve.update``), as ``keyframe_insert`` makes them; or with ``handles`` (left and
    right, each (K, 2)), aligned."""
    count = len(frames)
    co = np.column_stack([frames, values]).astype(np.float32)
    handle_type = "AUTO_CLAMPED" if handles is None else "ALIGNED"
    left, right = (co, co) if handles is None else handles
    keys = {
        "co": co,
        "handle_left": np.asarray(left, dtype=np.float32).copy(),
        "handle_right": np.asarray(right, dtype=np.float32).copy(),
        "interpolation": np.full(count, _enum_value("interpolation", "BEZIER"), np.int32),
        "handle_left_type": np.full(count, _enum_value("handle_left_type", handle_type), np.int32),
        "handle_right_type": np.full(count, _enum_value("handle_right_type", handle_type), np.int32),
        "easing": np.full(count, _enum_value("easing", "AUTO"), np.int32),
        "type": np.full(count, _enum_value("type", "KEYFRAME"), np.int32),
    }
    keys.update({name: np.full(count, value, np.float32) for name, value in _EASING_DEFAULTS.items()})
    return keys


def write_channel(
    action: bpy.types.Action,
    slot,
    data_path: str,
    index: int,
    group: str,
    frames: np.ndarray,
    values: np.ndarray,
    handles: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    """Key ``values`` on ``frames`` for one channel, replacing its keys in that range; with
    ``handles`` (left and right, each (K, 2): frame, value), with those aligned handles.

    Keys outside the frames are kept as they were, so a bake of part of a clip leaves the
    rest alone.
    """
    fcurve = compat.ensure_fcurve(action, slot, data_path, index, group)
    points = fcurve.keyframe_points
    count = len(points)
    first, last = fcurve.range() if count else (frames[0], frames[-1])
    if first >= frames[0] - 1e-3 and last <= frames[-1] + 1e-3:
        # The common case, a bake of the whole clip: no key to keep, only what add() leaves out.
        points.clear()
        points.add(len(frames))
        points.foreach_set("co", np.column_stack([frames, values]).astype(np.float32).ravel())
        for name, value in _EASING_DEFAULTS.items():
            points.foreach_set(name, np.full(len(frames), value, np.float32))
        if handles is not None:
            aligned = np.full(len(frames), _enum_value("handle_left_type", "ALIGNED"), np.int32)
            for side, handle in zip(("left", "right"), handles):
                points.foreach_set(f"handle_{side}", np.asarray(handle, dtype=np.float32).ravel())
                points.foreach_set(f"handle_{side}_type", aligned)
    else:
        co = np.empty(count * 2, dtype=np.float32)
        points.foreach_get("co", co)
        kept = (co[0::2] < frames[0] - 1e-3) | (co[0::2] > frames[-1] + 1e-3)
        existing = {}
        for name, width, dtype in _KEY_PROPERTIES:
            data = np.empty(count * width, dtype=dtype)
            points.foreach_get(name, data)
            existing[name] = data.reshape(count, width) if width > 1 else data
        new = _new_keys(frames, values, handles)
        merged = {name: np.concatenate([existing[name][kept], new[name]]) for name in new}
        order = np.argsort(merged["co"][:, 0], kind="stable")
        points.clear()
        points.add(len(order))
        for name, _, _ in _KEY_PROPERTIES:
            points.foreach_set(name, merged[name][order].ravel())
    # Sorts the keys and places the new keys' auto-clamped handles (aligned ones stay).
    fcurve.update()
