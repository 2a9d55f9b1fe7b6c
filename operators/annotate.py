"""Annotating steps where the animator works: mark the events of each step's heel-toe cycle
(strike, plant, roll, lift) at the current frame, delete, clear, jump between them, detect
suggestions and accept them, fix what the panel flags, keep the pose markers in step,
refresh the trajectory overlay.

Going through a clip takes two keys a step: on the frame a foot stands still press *Mark
Plant*, on the frame its toes leave the ground press *Mark Lift*. *Mark Plant* starts an open
step (or, inside a step, moves its plant there); *Mark Lift* ends the foot's last step
planted before the current frame there (closing it, or moving its lift). Two more mark how
the foot rolls: *Mark Strike* on the frame the heel touches down before a plant, *Mark Roll*
on the frame the heel rises in a step. Every edit is one undo step.
"""

from __future__ import annotations

from dataclasses import replace

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from ..addon import detection, markers, overlay, step_storage
from ..addon.core.errors import FootfallError, StepsError
from ..addon.core.marking import (
    fixed, jump_target, plan_lift, plan_plant, plan_roll, plan_strike, replaced, step_at,
)
from ..addon.subject import Subject, action_range, leg_bones, source_action
from .polls import ArmatureOperator

SIDES = (
    ('AUTO', "Selected Foot", "The foot of the selected leg bone (or the only leg)"),
    ('L', "Left", "The left foot"),
    ('R', "Right", "The right foot"),
)


# --- Blender side --------------------------------------------------------------------------


def resolve_foot(context, obj: bpy.types.Object, side: str, foot: str = "") -> str:
    """The foot bone an edit applies to: ``foot`` if given, the leg of ``side``, or (AUTO)
    the leg of the armature's active bone, or the only leg."""
    legs = leg_bones(obj)
    feet = [leg.foot for leg in legs]
    if foot:
        if foot not in feet:
            raise FootfallError(f"'{foot}' is not a foot of this armature's legs ({', '.join(feet)})")
        return foot
    if side in {'L', 'R'}:
        for leg in legs:
            if leg.side == side:
                return leg.foot
        raise FootfallError(f"This armature has no {('left', 'right')[side == 'R']} leg")
    active = obj.data.bones.active
    if active is not None:
        for leg in legs:
            if active.name in (leg.thigh, leg.shin, leg.foot, leg.toe):
                return leg.foot
    if len(legs) == 1:
        return legs[0].foot
    raise FootfallError(
        f"Select a bone of one leg ({', '.join(feet)}), or choose the side, to say which foot"
    )


def _commit(action: bpy.types.Action, steps, active=None) -> None:
    step_storage.write_stored(action, steps, active)
    markers.sync(action)


class _FootChoice:
    side: EnumProperty(name="Side", items=SIDES, default='AUTO')
    foot: StringProperty(name="Foot", description="Foot bone (instead of Side)")


class _Mark(_FootChoice, ArmatureOperator):
    """Marks one event of the chosen foot at the current frame, as its ``plan`` says."""

    plan = None  # plan_plant, plan_lift, ...: (steps, foot, frame) -> (steps, active, message)

    def run(self, context, obj):
        action = source_action(obj)
        foot = resolve_foot(context, obj, self.side, self.foot)
        steps, active, message = type(self).plan(
            step_storage.stored_steps(action), foot, context.scene.frame_current
        )
        _commit(action, steps, active)
        return message


class FOOTFALL_OT_mark_strike(_Mark, bpy.types.Operator):
    """Mark the current frame as the heel strike of the foot's next plant: the heel touches down here, and the foot turns down onto the plant"""

    bl_idname = "footfall.mark_strike"
    bl_label = "Mark Strike"
    bl_options = {'REGISTER', 'UNDO'}
    plan = staticmethod(plan_strike)


class FOOTFALL_OT_mark_plant(_Mark, bpy.types.Operator):
    """Mark the current frame as a plant of the foot: starts a step (or moves the plant of the step the frame is in)"""

    bl_idname = "footfall.mark_plant"
    bl_label = "Mark Plant"
    bl_options = {'REGISTER', 'UNDO'}
    plan = staticmethod(plan_plant)


class FOOTFALL_OT_mark_roll(_Mark, bpy.types.Operator):
    """Mark the current frame as the heel-off of the step the foot stands on: the heel rises here, and the foot turns about the ball until the lift"""

    bl_idname = "footfall.mark_roll"
    bl_label = "Mark Roll"
    bl_options = {'REGISTER', 'UNDO'}
    plan = staticmethod(plan_roll)


class FOOTFALL_OT_mark_lift(_Mark, bpy.types.Operator):
    """Mark the current frame as the lift (toe-off) of the foot: ends its last step planted before this frame here"""

    bl_idname = "footfall.mark_lift"
    bl_label = "Mark Lift"
    bl_options = {'REGISTER', 'UNDO'}
    plan = staticmethod(plan_lift)


class FOOTFALL_OT_delete_step(_FootChoice, ArmatureOperator, bpy.types.Operator):
    """Delete the step at the current frame (of the selected foot, or the only one there), or the step given by index"""

    bl_idname = "footfall.delete_step"
    bl_label = "Delete Step"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Index", description="Stored step to delete (-1: at the current frame)", default=-1)

    def run(self, context, obj):
        action = source_action(obj)
        steps = step_storage.stored_steps(action)
        if self.index >= 0:
            step = next((s for s in steps if s.index == self.index), None)
            if step is None:
                raise StepsError(f"There is no step number {self.index}")
        else:
            try:
                foot = resolve_foot(context, obj, self.side, self.foot)
            except FootfallError:
                if self.side != 'AUTO' or self.foot:
                    raise
                foot = None  # no foot selected: the only step at this frame
            step = step_at(steps, foot, context.scene.frame_current)
        _commit(action, replaced(steps, step, None))
        return f"Deleted the step {step.label()}"


class FOOTFALL_OT_clear_steps(ArmatureOperator, bpy.types.Operator):
    """Delete the steps of one foot or of all feet"""

    bl_idname = "footfall.clear_steps"
    bl_label = "Clear Steps"
    bl_options = {'REGISTER', 'UNDO'}

    side: EnumProperty(
        name="Feet",
        items=(('ALL', "All Feet", "Every foot"),) + SIDES,
        default='ALL',
    )
    foot: StringProperty(name="Foot", description="Foot bone (instead of Feet)")
    suggested_only: BoolProperty(name="Suggestions Only", description="Keep the accepted steps")

    def run(self, context, obj):
        action = source_action(obj)
        foot = None if self.side == 'ALL' and not self.foot else resolve_foot(context, obj, self.side, self.foot)
        steps = step_storage.stored_steps(action)
        kept = [
            s for s in steps
            if not ((foot is None or s.foot == foot) and (s.suggested or not self.suggested_only))
        ]
        _commit(action, kept)
        what = "suggestions" if self.suggested_only else "steps"
        return f"Cleared {len(steps) - len(kept)} {what} of {foot or 'all feet'}"


class FOOTFALL_OT_jump_step(ArmatureOperator, bpy.types.Operator):
    """Jump to the next or previous strike, plant, roll or lift"""

    bl_idname = "footfall.jump_step"
    bl_label = "Jump to Step"
    bl_options = {'REGISTER'}

    direction: EnumProperty(
        name="Direction",
        items=(('NEXT', "Next", "The next one after the current frame"),
               ('PREVIOUS', "Previous", "The last one before the current frame")),
        default='NEXT',
    )
    event: EnumProperty(
        name="To",
        items=(('ANY', "Any Event", "Strike, plant, roll or lift"), ('STRIKE', "Strike", ""),
               ('PLANT', "Plant", ""), ('ROLL', "Roll", ""), ('LIFT', "Lift", "")),
        default='ANY',
    )
    side: EnumProperty(name="Feet", items=(('ALL', "All Feet", "Every foot"),) + SIDES, default='ALL')

    def run(self, context, obj):
        steps = step_storage.stored_steps(source_action(obj))
        if self.side != 'ALL':
            foot = resolve_foot(context, obj, self.side)
            steps = [s for s in steps if s.foot == foot]
        context.scene.frame_current = jump_target(
            steps, context.scene.frame_current, self.direction, self.event
        )


class FOOTFALL_OT_detect_steps(ArmatureOperator, bpy.types.Operator):
    """Suggest each foot's steps from the FK motion: heel strike, plant (foot flat and still), roll (heel-off) and lift (toe-off). Suggestions are marked as such until you accept them; the bake refuses them before"""

    bl_idname = "footfall.detect_steps"
    bl_label = "Detect Steps"
    bl_options = {'REGISTER', 'UNDO'}
    reads_pose = True

    replace_all: BoolProperty(
        name="Replace All",
        description="Also delete your own (accepted) steps; otherwise they are kept and "
        "suggestions overlapping them are left out",
    )

    def run(self, context, obj):
        action = source_action(obj)
        suggested = detection.suggest_steps(Subject(context.scene, obj))
        if self.replace_all:
            step_storage.write_stored(action, [])
        added = step_storage.add_suggestions(action, suggested)
        markers.sync(action)
        feet = ", ".join(f"{foot} {sum(s.foot == foot for s in added)}" for foot in suggested)
        return (
            f"Suggested {len(added)} steps ({feet}) in '{action.name}': check them and press "
            "Accept"
        )


class FOOTFALL_OT_accept_steps(ArmatureOperator, bpy.types.Operator):
    """Accept suggested steps: the bake uses them from now on"""

    bl_idname = "footfall.accept_steps"
    bl_label = "Accept Suggestions"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Index", description="Stored step to accept (-1: every suggestion)", default=-1)

    def run(self, context, obj):
        action = source_action(obj)
        steps = step_storage.stored_steps(action)
        chosen = [s for s in steps if s.suggested and (self.index < 0 or s.index == self.index)]
        if not chosen:
            raise StepsError("No suggested step to accept")
        accepted = [
            replace(s, suggested=False) if s in chosen else s for s in steps
        ]
        _commit(action, accepted)
        return f"Accepted {len(chosen)} step{'s' if len(chosen) > 1 else ''}"


class FOOTFALL_OT_fix_step(ArmatureOperator, bpy.types.Operator):
    """Repair a step the Footfall panel flags"""

    bl_idname = "footfall.fix_step"
    bl_label = "Fix Step"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Index", default=-1)
    fix: EnumProperty(
        name="Fix",
        items=(
            ('DELETE', "Delete", "Delete the step"),
            ('SWAP', "Swap", "Swap plant and lift"),
            ('CLEAR_STRIKE', "Clear Strike", "Remove the step's strike: the heel strike belongs to the swing"),
            ('CLEAR_ROLL', "Clear Roll", "Remove the step's roll: the foot is flat until the lift"),
            ('CLAMP', "Clamp", "Cut the step to the action's frames"),
            ('TRIM', "Trim", "End the step where the next one plants"),
            ('MERGE', "Merge", "Join the overlapping steps into one"),
            ('ACCEPT', "Accept", "Accept the suggestion"),
        ),
    )

    @classmethod
    def description(cls, context, properties):
        # Each fix's own button says what it does (the button shows the fix's name).
        return cls.bl_rna.properties["fix"].enum_items[properties.fix].description

    def run(self, context, obj):
        action = source_action(obj)
        _commit(
            action,
            fixed(step_storage.stored_steps(action), self.index, self.fix, action_range(action)),
        )


class FOOTFALL_OT_sync_markers(ArmatureOperator, bpy.types.Operator):
    """Update the steps from their pose markers (after moving markers), or the markers from the steps"""

    bl_idname = "footfall.sync_markers"
    bl_label = "Sync from Markers"
    bl_options = {'REGISTER', 'UNDO'}

    def run(self, context, obj):
        action = source_action(obj)
        changed = markers.sync(action)
        return {
            "steps": f"Steps of '{action.name}' updated from its markers",
            "markers": f"Markers of '{action.name}' updated from its steps",
        }.get(changed, f"Steps and markers of '{action.name}' agree")


class FOOTFALL_OT_update_overlay(ArmatureOperator, bpy.types.Operator):
    """Recompute the trajectories the overlay draws (after editing the animation or baking)"""

    bl_idname = "footfall.update_overlay"
    bl_label = "Update Trajectories"
    bl_options = {'REGISTER'}
    reads_pose = True

    def run(self, context, obj):
        overlay.refresh(context, obj)


classes = (
    FOOTFALL_OT_mark_strike,
    FOOTFALL_OT_mark_plant,
    FOOTFALL_OT_mark_roll,
    FOOTFALL_OT_mark_lift,
    FOOTFALL_OT_delete_step,
    FOOTFALL_OT_clear_steps,
    FOOTFALL_OT_jump_step,
    FOOTFALL_OT_detect_steps,
    FOOTFALL_OT_accept_steps,
    FOOTFALL_OT_fix_step,
    FOOTFALL_OT_sync_markers,
    FOOTFALL_OT_update_overlay,
)


# --- Keymap: in "Frames", so it works in the Dope Sheet, Timeline, Graph Editor and 3D View ---

KEYMAP = "Frames"
# (operator, key, properties); every entry is Alt+Shift+key. Left hand for the left foot,
# right hand for the right foot; K/L for the foot of the selected bone. Strike and roll sit
# beside each foot's plant and lift: A/S under Q/W, Y/U beside O/P, N/M on the row under K/L.
# Blender's default keymap binds none of those six with Alt+Shift in the Dope Sheet, Timeline, Graph
# Editor or the 3D View's Object and Pose modes (tests/blender/test_annotation.py checks).
KEYMAP_ITEMS = (
    ("footfall.mark_plant", 'Q', {"side": 'L'}),
    ("footfall.mark_lift", 'W', {"side": 'L'}),
    ("footfall.mark_strike", 'A', {"side": 'L'}),
    ("footfall.mark_roll", 'S', {"side": 'L'}),
    ("footfall.mark_plant", 'O', {"side": 'R'}),
    ("footfall.mark_lift", 'P', {"side": 'R'}),
    ("footfall.mark_strike", 'Y', {"side": 'R'}),
    ("footfall.mark_roll", 'U', {"side": 'R'}),
    ("footfall.mark_plant", 'K', {"side": 'AUTO'}),
    ("footfall.mark_lift", 'L', {"side": 'AUTO'}),
    ("footfall.mark_strike", 'N', {"side": 'AUTO'}),
    ("footfall.mark_roll", 'M', {"side": 'AUTO'}),
    ("footfall.delete_step", 'X', {"side": 'AUTO'}),
    ("footfall.jump_step", 'RIGHT_ARROW', {"direction": 'NEXT'}),
    ("footfall.jump_step", 'LEFT_ARROW', {"direction": 'PREVIOUS'}),
)
_keymap_items = []


def register_keymap():
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is None:  # no window manager keymaps (some headless set-ups)
        return
    keymap = keyconfig.keymaps.new(name=KEYMAP, space_type='EMPTY')
    for idname, key, properties in KEYMAP_ITEMS:
        item = keymap.keymap_items.new(idname, key, 'PRESS', shift=True, alt=True)
        for name, value in properties.items():
            setattr(item.properties, name, value)
        _keymap_items.append((keymap, item))


def unregister_keymap():
    for keymap, item in _keymap_items:
        try:
            keymap.keymap_items.remove(item)
        except (ReferenceError, RuntimeError):
            pass  # the keyconfig went away first (Blender exiting)
    _keymap_items.clear()


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    register_keymap()


def unregister():
    unregister_keymap()
    _unregister_classes()
