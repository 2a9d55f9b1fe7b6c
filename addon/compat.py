"""Differences between the supported Blender versions (4.2 LTS to 5.0), in one place.

4.2 has only ``Action.fcurves``. From 4.4 actions are slotted: F-curves live in a channelbag
per slot, and 5.0 removed ``Action.fcurves`` altogether.
"""

from __future__ import annotations

import bpy

SLOTTED_ACTIONS = bpy.app.version >= (4, 4, 0)


def assigned_slot(obj: bpy.types.Object):
    """The action slot ``obj`` animates through, or None (4.2 has no slots)."""
    if not SLOTTED_ACTIONS or obj.animation_data is None:
        return None
    return obj.animation_data.action_slot


def matching_slot(action: bpy.types.Action, slot):
    """The slot of ``action`` with the same identifier as ``slot`` (of another action)."""
    if slot is None:
        return None
    return action.slots.get(slot.identifier)


def action_fcurves(action: bpy.types.Action, slot):
    """The F-curves that animate ``slot`` of ``action`` (all F-curves on 4.2)."""
    if not SLOTTED_ACTIONS:
        return action.fcurves
    from bpy_extras import anim_utils

    channelbag = anim_utils.action_get_channelbag_for_slot(action, slot)
    return channelbag.fcurves if channelbag is not None else ()


def _ensure_channelbag(action: bpy.types.Action, slot):
    from bpy_extras import anim_utils

    if hasattr(anim_utils, "action_ensure_channelbag_for_slot"):  # 5.0
        return anim_utils.action_ensure_channelbag_for_slot(action, slot)
    layer = action.layers[0] if action.layers else action.layers.new("Layer")
    strip = layer.strips[0] if layer.strips else layer.strips.new(type='KEYFRAME')
    return strip.channelbag(slot, ensure=True)


def ensure_fcurve(action: bpy.types.Action, slot, data_path: str, index: int, group_name: str):
    """The F-curve for ``data_path[index]`` in ``action``, created in ``group_name`` if missing."""
    if not SLOTTED_ACTIONS:
        fcurve = action.fcurves.find(data_path, index=index)
        if fcurve is None:
            fcurve = action.fcurves.new(data_path, index=index, action_group=group_name)
        return fcurve
    channelbag = _ensure_channelbag(action, slot)
    fcurve = channelbag.fcurves.find(data_path, index=index)
    if fcurve is None:
        fcurve = channelbag.fcurves.new(data_path, index=index)
        group = channelbag.groups.get(group_name) or channelbag.groups.new(group_name)
        fcurve.group = group
    return fcurve


def assign_action(obj: bpy.types.Object, action: bpy.types.Action, slot) -> None:
    """Make ``obj`` play ``action`` through ``slot`` (ignored before slotted actions)."""
    animation = obj.animation_data
    # Assigning tags the depsgraph's relations for a rebuild: not for what is already there.
    if animation.action != action:
        animation.action = action
    if SLOTTED_ACTIONS and slot is not None and animation.action_slot != slot:
        animation.action_slot = slot
