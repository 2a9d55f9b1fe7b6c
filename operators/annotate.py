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

from ..addon import baking, detection, markers, overlay, step_storage
from ..addon.core.errors import FootfallError, StepsError
from ..addon.step_storage import StoredStep
from .polls import ArmatureOperator

SIDES = (
    ('AUTO', "Selected Foot", "The foot of the selected leg bone (or the only leg)"),
    ('L', "Left", "The left foot"),
    ('R', "Right", "The right foot"),
)


# --- What each edit does, on plain data ----------------------------------------------------


def _of_foot(steps: list[StoredStep], foot: str) -> list[StoredStep]:
    return sorted((s for s in steps if s.foot == foot), key=lambda s: (s.plant, s.lift))


def _replace(steps, old: StoredStep | None, new: StoredStep | None) -> list[StoredStep]:
    kept = [s for s in steps if s is not old]
    return kept + ([new] if new is not None else [])


def plan_plant(steps: list[StoredStep], foot: str, frame: int):
    """Mark Plant at ``frame``: ``(steps, active step, what was done)``.

    Inside a step, its plant moves to ``frame``; otherwise the foot's open step moves there,
    or a new open step starts there.
    """
    own = _of_foot(steps, foot)
    inside = next((s for s in own if s.plant < frame < s.lift), None)
    if inside is not None:
        new = _within(replace(inside, plant=frame, suggested=False), None)
        return _replace(steps, inside, new), new, f"Moved the plant of {foot} to frame {frame}"
    if any(s.plant == frame and not s.suggested for s in own):
        raise StepsError(f"{foot} already plants at frame {frame}")
    same = next((s for s in own if s.plant == frame), None)
    if same is not None:  # a suggestion planted here: marking it accepts it
        new = replace(same, suggested=False)
        return _replace(steps, same, new), new, f"Accepted the step of {foot} at frame {frame}"
    opened = next((s for s in reversed(own) if s.is_open), None)
    new = StoredStep(foot, frame, frame)
    if opened is not None:
        return _replace(steps, opened, new), new, f"Moved the open plant of {foot} to frame {frame}"
    return steps + [new], new, f"{foot} plants at frame {frame}: mark its lift next"


def plan_lift(steps: list[StoredStep], foot: str, frame: int):
    """Mark Lift at ``frame``: ``(steps, active step, what was done)``.

    The foot's last step planted before ``frame`` ends there: an open step is closed, a
    closed one gets its lift moved (earlier or later). No other plant lies between that
    step's plant and ``frame``, so steps never overlap.
    """
    before = [s for s in _of_foot(steps, foot) if s.plant < frame]
    if not before:
        raise StepsError(f"{foot} has no plant before frame {frame}: mark the plant first")
    step = before[-1]
    new = _within(replace(step, lift=frame, suggested=False), None)
    verb = "closed" if step.is_open else "moved the lift of"
    return _replace(steps, step, new), new, f"{foot}: {verb} the step {step.plant}-{frame}"


def plan_strike(steps: list[StoredStep], foot: str, frame: int):
    """Mark Strike at ``frame``: ``(steps, active step, what was done)``.

    The heel strike of the foot's next plant (at or after ``frame``) is set to ``frame``: the
    heel touches down there and the foot turns down onto the plant. It must come at or after
    the lift of the step before.
    """
    own = _of_foot(steps, foot)
    step = next((s for s in own if s.plant >= frame), None)
    if step is None:
        raise StepsError(f"{foot} has no plant at or after frame {frame}: mark the plant first")
    before = [s for s in own if s.plant < step.plant and not s.is_open]
    if before and frame < before[-1].lift:
        raise StepsError(
            f"{foot} is still on the ground at frame {frame} ({before[-1].label()}): a heel strike "
            "comes after the lift of the step before"
        )
    new = replace(step, strike=frame, suggested=False)
    return _replace(steps, step, new), new, f"{foot}: heel strike at frame {frame}, plant at {step.plant}"


def plan_roll(steps: list[StoredStep], foot: str, frame: int):
    """Mark Roll at ``frame``: ``(steps, active step, what was done)``.

    The heel-off of the step the foot stands on at ``frame`` (planted at or before it and
    lifting after it, or open) is set to ``frame``: the heel rises there and the foot turns
    about the ball until the lift.
    """
    step = next(
        (s for s in reversed(_of_foot(steps, foot)) if s.plant <= frame and (frame < s.lift or s.is_open)),
        None,
    )
    if step is None:
        raise StepsError(
            f"{foot} stands on no step at frame {frame}: a roll marks the heel-off of a step, "
            "between its plant and its lift"
        )
    new = replace(step, roll=frame, suggested=False)
    return _replace(steps, step, new), new, f"{foot}: heel-off (roll) at frame {frame} in {new.label()}"


def step_at(steps: list[StoredStep], foot: str | None, frame: int) -> StoredStep:
    """The step of ``foot`` (any foot when None, if only one) at ``frame``: planted there or
    open at that frame."""
    found = [
        s for s in steps
        if (foot is None or s.foot == foot) and (s.contains(frame) or s.plant == frame)
    ]
    if not found:
        where = foot or "any foot"
        raise StepsError(f"No step of {where} at frame {frame}")
    if len(found) > 1:
        feet = ", ".join(sorted({s.foot for s in found}))
        raise StepsError(f"Steps of {feet} are at frame {frame}: select the foot (or choose a side)")
    return found[0]


# The events of a step in time order, as ``jump_step``'s ``event`` names them.
EVENTS = ('STRIKE', 'PLANT', 'ROLL', 'LIFT')


def _event_frame(step: StoredStep, event: str) -> int | None:
    """The frame of one event of ``step``, None where it has none (an open step's lift)."""
    return {
        'STRIKE': step.strike, 'PLANT': step.plant, 'ROLL': step.roll,
        'LIFT': None if step.is_open else step.lift,
    }[event]


def jump_target(steps: list[StoredStep], frame: int, direction: str, event: str) -> int:
    """The next (or previous) frame after (before) ``frame`` of ``event`` ('STRIKE', 'PLANT',
    'ROLL', 'LIFT', or 'ANY' of them) of any of ``steps``."""
    events = EVENTS if event == 'ANY' else (event,)
    frames = {f for step in steps for e in events if (f := _event_frame(step, e)) is not None}
    candidates = sorted(f for f in frames if (f > frame if direction == 'NEXT' else f < frame))
    if not candidates:
        what = "strike, plant, roll or lift" if event == 'ANY' else event.lower()
        side = "after" if direction == 'NEXT' else "before"
        raise StepsError(f"No {what} {side} frame {frame}")
    return candidates[0] if direction == 'NEXT' else candidates[-1]


def _within(step: StoredStep, first: int | None) -> StoredStep:
    """``step`` with a strike after its plant or before ``first``, or a roll outside plant to
    lift, dropped: an edit of the plant or lift never leaves the events out of order."""
    if step.strike is not None and (step.strike > step.plant or first is not None and step.strike < first):
        step = replace(step, strike=None)
    if step.roll is not None and not step.plant <= step.roll <= step.lift:
        step = replace(step, roll=None)
    return step


def fixed(steps: list[StoredStep], index: int, fix: str, frame_range) -> list[StoredStep]:
    """``steps`` with the stored step ``index`` repaired by ``fix`` (see StepProblem.fixes)."""
    step = next((s for s in steps if s.index == index), None)
    if step is None:
        raise StepsError(f"There is no step number {index}")
    if fix == 'DELETE':
        return _replace(steps, step, None)
    if fix == 'ACCEPT':
        return _replace(steps, step, replace(step, suggested=False))
    if fix == 'SWAP':
        return _replace(steps, step, replace(step, plant=step.lift, lift=step.plant, strike=None, roll=None))
    if fix == 'CLEAR_STRIKE':
        return _replace(steps, step, replace(step, strike=None))
    if fix == 'CLEAR_ROLL':
        return _replace(steps, step, replace(step, roll=None))
    if fix == 'CLAMP':
        first, last = frame_range
        plant, lift = max(step.plant, first), min(step.lift, last + 1)
        new = _within(replace(step, plant=plant, lift=lift), first) if lift > plant else None
        return _replace(steps, step, new)
    if fix in {'TRIM', 'MERGE'}:
        own = _of_foot([s for s in steps if s.lift > s.plant], step.foot)
        later = [s for s in own if s is not step and step.plant <= s.contact < step.lift]
        if not later:
            raise StepsError(f"{step.label()} overlaps no other step")
        if fix == 'TRIM':
            lift = later[0].contact
            new = _within(replace(step, lift=lift), None) if lift > step.plant else None
            return _replace(steps, step, new)
        last_step = max(later + [step], key=lambda s: s.lift)
        merged = [s for s in steps if s is not step and s not in later]
        return merged + [replace(
            step, lift=last_step.lift, roll=last_step.roll, suggested=any(s.suggested for s in later + [step])
        )]
    raise StepsError(f"Unknown fix '{fix}'")


# --- Blender side --------------------------------------------------------------------------


def resolve_foot(context, obj: bpy.types.Object, side: str, foot: str = "") -> str:
    """The foot bone an edit applies to: ``foot`` if given, the leg of ``side``, or (AUTO)
    the leg of the armature's active bone, or the only leg."""
    legs = baking.leg_bones(obj)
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
        action = baking.source_action(obj)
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
        action = baking.source_action(obj)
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
        _commit(action, _replace(steps, step, None))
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
        action = baking.source_action(obj)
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
        steps = step_storage.stored_steps(baking.source_action(obj))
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
        action = baking.source_action(obj)
        suggested = detection.suggest_steps(context.scene, obj)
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
        action = baking.source_action(obj)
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
        action = baking.source_action(obj)
        _commit(
            action,
            fixed(step_storage.stored_steps(action), self.index, self.fix, baking.action_range(action)),
        )


class FOOTFALL_OT_sync_markers(ArmatureOperator, bpy.types.Operator):
    """Update the steps from their pose markers (after moving markers), or the markers from the steps"""

    bl_idname = "footfall.sync_markers"
    bl_label = "Sync from Markers"
    bl_options = {'REGISTER', 'UNDO'}

    def run(self, context, obj):
        action = baking.source_action(obj)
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
