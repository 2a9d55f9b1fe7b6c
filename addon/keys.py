"""Writing baked channels as keyframes, fast (``keyframe_points.add`` + ``foreach_set``)."""

from __future__ import annotations

import bpy
import numpy as np

from . import compat


def _interpolation(name: str) -> int:
    return bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items[name].value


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

    Keys outside the frames are kept, so a bake of part of a clip leaves the rest alone.
    """
    fcurve = compat.ensure_fcurve(action, slot, data_path, index, group)
    points = fcurve.keyframe_points
    first, last = float(frames[0]), float(frames[-1])
    for point in reversed(list(points)):
        if first - 1e-3 <= point.co[0] <= last + 1e-3:
            points.remove(point, fast=True)
    start = len(points)
    points.add(len(frames))
    co = np.empty(len(points) * 2)
    points.foreach_get("co", co)
    co = co.reshape(-1, 2)
    co[start:, 0] = frames
    co[start:, 1] = values
    points.foreach_set("co", co.ravel())
    interpolation = np.empty(len(points), dtype=np.int32)
    points.foreach_get("interpolation", interpolation)
    interpolation[start:] = _interpolation("BEZIER")
    points.foreach_set("interpolation", interpolation)
    # Sorts the new keys among the kept ones and recomputes their (auto-clamped) handles.
    fcurve.update()
