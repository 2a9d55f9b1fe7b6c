"""Differences between the supported Blender versions (4.2 LTS to 5.3), in one place.

4.2 has only ``Action.fcurves``. From 4.4 actions are slotted: F-curves live in a channelbag
per slot, and 5.0 removed ``Action.fcurves`` altogether.

5.1, 5.2 and 5.3 need nothing here. Checked against their Python API change logs, and against
the bpy wheels themselves (5.0.1, 5.1.2, 5.2.4 and 5.3.1: their RNA types, properties, enum
items and function parameters, ``bpy.app.handlers``, ``bpy.utils``, ``bpy_extras.anim_utils``,
``gpu`` and the parameters of the operators Footfall and its tests call, listed and compared),
for what Footfall touches:

- Actions, slots and channelbags (``Action``, ``ActionSlot``, layers, keyframe strips,
  ``ActionChannelbag`` and its F-curves and groups; ``anim_utils.action_get_channelbag_for_slot``
  and ``action_ensure_channelbag_for_slot``): unchanged. (``anim_utils`` drops its type
  annotations in 5.2, with the same parameters; 5.3 adds ``ID.deep_hash``.)
- F-curves and keyframes (``FCurve``, ``keyframe_points.add``/``foreach_set``, ``Keyframe``'s
  interpolation, easing and handle types): unchanged. 5.1 adds a Smooth F-curve modifier, which
  sends sampling to the depsgraph as any modifier does.
- Pose markers (``ActionPoseMarkers``, ``TimelineMarker``) and ``AnimData`` (action, slot,
  blend type, NLA tracks and strips): unchanged.
- Property groups: 5.3 makes ``PropertyGroup.name`` read-only; Footfall never sets it.
- Handlers: ``load_post``, ``save_pre``, ``save_post``, ``depsgraph_update_post`` and
  ``frame_change_post`` unchanged (5.1 adds ``exit_pre``); ``bpy.app.timers`` unchanged.
- Operators: from 5.1 ``bpy.ops`` is C code, and the private ``_bpy.ops.call`` (with ``poll`` and
  ``as_string``) is gone: Footfall uses only ``bpy.ops`` (``saving.save_copy`` saves through it
  without the extra evaluation the private call avoided). ``wm.save_as_mainfile`` gains
  ``show_save_modified_images_dialog`` (5.2); ``open_mainfile``, ``read_homefile`` and
  ``nla.bake`` are unchanged.
- Extensions: the manifest schema, ``preferences.extensions.repos.new`` and bl_pkg's command
  line (``install-file``, ``validate``, ``build``) unchanged; 5.3 adds two repository options.
- Command-line registration: ``bpy.utils.register_cli_command`` and
  ``unregister_cli_command`` unchanged.
- ``gpu``: ``shader.from_builtin`` with ``UNIFORM_COLOR`` and ``POLYLINE_UNIFORM_COLOR``,
  ``state.blend_set``, ``depth_test_set``, ``point_size_set`` and
  ``gpu_extras.batch.batch_for_shader`` unchanged (5.1 to 5.3 add types only).
- UI: ``UILayout.prop`` gains ``text_align`` (5.2), ``popover`` a direction (5.1); ``textbox``
  reorders its parameters (5.3) and ``template_palette`` loses one (5.2), neither of which
  Footfall calls. Panels, lists, menus and keymaps: additions only.
"""

from __future__ import annotations

import bpy

SLOTTED_ACTIONS = bpy.app.version >= (4, 4, 0)

# The editors' marker menus: the Timeline had its own up to 4.5 (5.0 made it a Dope Sheet mode).
MARKER_MENUS = ("DOPESHEET_MT_marker", "GRAPH_MT_marker") + (
    ("TIME_MT_marker",) if bpy.app.version < (5, 0, 0) else ()
)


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
