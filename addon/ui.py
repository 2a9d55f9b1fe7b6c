"""Footfall's panels, in the 3D View sidebar and the Dope Sheet sidebar (tab "Footfall"):
terrain and Bake with its last report, legs, steps per foot with marking and suggestions,
the problems that keep a bake from running (each with its fix), the trajectory overlay and
the settings. Also the *Footfall Steps* menu in the Dope Sheet, Timeline, Graph Editor and
Pose menus, and *Footfall Stairs Sample* in the 3D View's Add menu.

The same panels are drawn in both editors: each panel's drawing is written once (``_Main``,
``_Legs``, ...) and registered per editor.
"""

from __future__ import annotations

import json

import bpy

from . import compat, markers, overlay, properties, rigify, step_storage
from .core import marking
from .core.errors import FootfallError
from .subject import Subject, action_range, chosen_range, range_refusal


def _armature(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == 'ARMATURE' else None


def _subject(context) -> Subject | None:
    """The active armature as a bake would take it (each part found as a panel asks for it),
    or None without one."""
    obj = _armature(context)
    return None if obj is None else Subject(context.scene, obj)


def _source(subject: Subject):
    try:
        return subject.source
    except FootfallError:
        return None


def _legs(subject: Subject):
    try:
        return subject.legs
    except FootfallError:
        return []


def _side_label(leg) -> str:
    return {"L": "Left", "R": "Right"}.get(leg.side, leg.foot)


class FOOTFALL_UL_steps(bpy.types.UIList):
    """The steps of one foot: the list's id is the foot bone's name. Each row: the step's
    icon (suggested or accepted), then its frames (strike, plant, roll and lift, where set),
    its length, and ✓ for a suggestion."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0):
        row = layout.row(align=True)
        if item.lift == item.plant:
            row.label(text="", icon='KEYFRAME')
        else:
            row.label(text="", icon='KEYTYPE_JITTER_VEC' if item.suggested else 'KEYTYPE_KEYFRAME_VEC')
        if item.has_strike:
            row.prop(item, "strike", text="")
        row.prop(item, "plant", text="")
        if item.has_roll:
            row.prop(item, "roll", text="")
        if item.lift == item.plant:
            row.label(text="lift?")
        else:
            row.prop(item, "lift", text="")
            row.label(text=f"{item.lift - item.plant} fr")
        if item.suggested:
            accept = row.operator("footfall.accept_steps", text="", icon='CHECKMARK')
            accept.index = index

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        flags = [self.bitflag_filter_item if item.foot == self.list_id else 0 for item in items]
        return flags, []


class _Panel:
    bl_region_type = 'UI'
    bl_category = "Footfall"

    @classmethod
    def poll(cls, context):
        return _armature(context) is not None


class _View3D(_Panel):
    bl_space_type = 'VIEW_3D'


class _DopeSheet(_Panel):
    bl_space_type = 'DOPESHEET_EDITOR'


def _ready(subject: Subject, action) -> bool:
    """Whether Problems has nothing to show: the steps and the frames can be baked."""
    return not _problems(subject, action) and range_refusal(subject.scene, action) is None


class _Main:
    bl_label = "Footfall"

    @classmethod
    def poll(cls, context):
        return True  # the tab shows before an armature is selected, to say what to do

    def draw(self, context):
        subject = _subject(context)
        layout = self.layout
        if subject is None:
            layout.label(text="Select the character's armature", icon='INFO')
            return
        settings = subject.obj.footfall
        layout.use_property_split = True
        layout.prop(settings, "terrain")
        action = _source(subject)
        if action is not None:
            _draw_frames(layout, context.scene, action)
        layout.operator("footfall.bake", icon='ANIM')
        if action is not None and not _ready(subject, action):
            layout.label(text="Fix what Problems lists first", icon='ERROR')
        if settings.last_report:
            _draw_report(layout.box(), json.loads(settings.last_report))


def _draw_frames(layout, scene, action) -> None:
    """The frames a bake covers: where they come from (Action, Scene or Custom) and which."""
    column = layout.column(align=True)
    column.row().prop(action.footfall, "bake_frames", expand=True)
    if action.footfall.bake_frames == 'CUSTOM':
        column.prop(action.footfall, "custom_start")
        column.prop(action.footfall, "custom_end")
    first, last = chosen_range(scene, action)
    column.label(text=f"Bakes frames {first}-{last} ({last - first + 1} frames)", icon='TIME')


def _mm(value) -> str:
    return "none" if value is None else f"{value:.2f} mm"


def _draw_report(box, report) -> None:
    """The last bake's report, each figure named with its unit."""
    first, last = report["frames"]
    box.label(text=f"Last bake: {report['action']}, frames {first}-{last}")
    for foot, leg in report["legs"].items():
        column = box.column(align=True)
        column.label(text=foot, icon='BONE_DATA')
        error = leg["plant_error_mm"]
        column.label(text=f"Planted sole to ground: max {_mm(error['max'])}, mean {_mm(error['mean'])}")
        column.label(text=f"Planted sliding: max {leg['slide_mm_per_frame_max']:.2f} mm a frame")
        column.label(text=f"Unreachable frames: {leg['unreachable_frames']} of {leg['planted_frames']} planted")
    box.label(text=f"Pelvis drop: max {report['pelvis']['drop_max_m'] * 100:.1f} cm")
    keys = report.get("keys")
    if keys and keys["after"] < keys["before"]:
        box.label(text=f"Keys: {keys['before']} > {keys['after']}, legs at most {keys['deviation_mm_max']:g} mm off")
    if report.get("rigify_controls_error_mm") is not None:  # null: not a generated Rigify rig
        box.label(text=f"Rigify controls to solved ankles: {report['rigify_controls_error_mm']:.3f} mm")


def _leg_label(leg) -> str:
    chain = [leg.thigh, leg.shin, leg.foot] + ([leg.toe] if leg.toe else [])
    return f"{_side_label(leg)}: {' > '.join(chain)}"


def _draw_controls(layout, obj, legs) -> None:
    """A generated Rigify rig's controls the bake keys, per leg, and the torso."""
    for leg in legs:
        try:
            controls = rigify.leg_controls(obj, leg)
        except FootfallError as error:
            layout.label(text=str(error), icon='ERROR')
            continue
        layout.label(
            text=f"{_side_label(leg)} keys: {controls.foot_ik} (IK foot), {controls.pole} "
            f"(knee pole), {controls.switches} (IK/FK switch)",
            icon='CON_KINEMATIC',
        )
    layout.label(text="Body keys: torso", icon='CON_KINEMATIC')


class _Legs:
    bl_label = "Legs"

    def draw(self, context):
        subject = _subject(context)
        obj = subject.obj
        layout = self.layout
        if subject.controlled:
            layout.label(text="Generated Rigify rig: baked onto its controls", icon='ARMATURE_DATA')
        try:
            legs = subject.legs  # as the bake finds them
        except FootfallError as error:
            layout.label(text=str(error), icon='ERROR')
            legs = []
        if obj.footfall.legs:
            for leg in obj.footfall.legs:
                box = layout.box()
                for role in ("thigh", "shin", "foot", "toe"):
                    box.prop_search(leg, role, obj.data, "bones")
        else:
            for leg in legs:
                layout.label(text=_leg_label(leg), icon='ERROR' if leg.guessed else 'BONE_DATA')
            if any(leg.guessed for leg in legs):
                layout.label(text="Sides read from the rest pose, not the names: "
                                  "check them, or Edit Legs")
        if subject.controlled and legs:
            _draw_controls(layout, obj, legs)
        if obj.footfall.legs:
            layout.operator("footfall.clear_legs", icon='FILE_REFRESH')
        else:
            layout.operator("footfall.store_legs", icon='GREASEPENCIL')


# The buttons that mark a foot's events at the current frame, beside its name, in time order
# (the menu lists them in the same order).
_MARK_BUTTONS = (
    ("footfall.mark_strike", 'TRIA_DOWN'), ("footfall.mark_plant", 'TRIA_DOWN_BAR'),
    ("footfall.mark_roll", 'TRIA_UP'), ("footfall.mark_lift", 'TRIA_UP_BAR'),
)


def _draw_foot_steps(layout, action, leg) -> None:
    """One foot's steps: its name and mark buttons, its list (with its own selection) and
    Delete Step for the step selected there."""
    column = layout.column(align=True)
    row = column.row(align=True)
    row.label(text=f"{_side_label(leg)} ({leg.foot})")
    for idname, icon in _MARK_BUTTONS:
        button = row.operator(idname, icon=icon)
        button.side, button.foot = 'AUTO', leg.foot
    holder = step_storage.selection_holder(action, leg.foot)
    if holder is None:
        column.label(text="No steps yet")
        return
    column.template_list("FOOTFALL_UL_steps", leg.foot, action.footfall, "steps", holder, "selected", rows=3)
    selected = step_storage.selected_step(action, leg.foot)
    if selected >= 0:
        column.operator("footfall.delete_step", icon='X').index = selected


class _Steps:
    bl_label = "Steps"

    def draw(self, context):
        subject = _subject(context)
        layout = self.layout
        action = _source(subject)
        if action is None:
            layout.label(text=f"'{subject.obj.name}' has no action: animate it first", icon='ERROR')
            return
        row = layout.row(align=True)
        row.operator("footfall.detect_steps", icon='VIEWZOOM')
        if step_storage.unaccepted_steps(action):
            row.operator("footfall.accept_steps", icon='CHECKMARK').index = -1
        layout.label(text=f"{action.name}, frame {context.scene.frame_current}", icon='ACTION')
        for leg in _legs(subject):
            _draw_foot_steps(layout, action, leg)
        row = layout.row(align=True)
        for direction, icon in (('PREVIOUS', 'PREV_KEYFRAME'), ('NEXT', 'NEXT_KEYFRAME')):
            row.operator("footfall.jump_step", text="", icon=icon).direction = direction
        row.operator("footfall.clear_steps", icon='TRASH')
        layout.operator("footfall.sync_markers", icon='MARKER_HLT')
        row = layout.row(align=True)
        row.operator("footfall.import_steps", icon='IMPORT')
        row.operator("footfall.export_steps", icon='EXPORT')


def _problems(subject: Subject, action) -> list[marking.StepProblem]:
    feet = [leg.foot for leg in _legs(subject)]
    return marking.step_problems(
        step_storage.stored_steps(action), feet, action_range(action)
    )


# Each fix button is named as its fix in ``footfall.fix_step`` (its tooltip says what it does).
_FIX_ICONS = {
    'DELETE': 'X', 'SWAP': 'ARROW_LEFTRIGHT', 'CLAMP': 'FULLSCREEN_EXIT', 'TRIM': 'TRIA_LEFT_BAR',
    'MERGE': 'AUTOMERGE_ON', 'ACCEPT': 'CHECKMARK', 'CLEAR_STRIKE': 'PANEL_CLOSE', 'CLEAR_ROLL': 'PANEL_CLOSE',
}


class _Problems:
    bl_label = "Problems"

    def draw(self, context):
        subject = _subject(context)
        layout = self.layout
        action = _source(subject)
        if action is None:
            layout.label(text="No action", icon='ERROR')
            return
        if not _legs(subject):
            layout.label(text="No legs found: set them under Legs", icon='ERROR')
            return
        scene = context.scene
        outside = range_refusal(scene, action) is not None
        problems = _problems(subject, action)
        if not outside and not problems:
            layout.label(text="Steps are ready to bake", icon='CHECKMARK')
            return
        if outside:
            first, last = chosen_range(scene, action)
            start, end = action_range(action)
            row = layout.row(align=True)
            row.label(text=f"Frames {first}-{last} are outside the action ({start}-{end})", icon='ERROR')
            row.operator("footfall.fit_frames", icon='FULLSCREEN_EXIT')
        for problem in problems:
            row = layout.row(align=True)
            row.label(text=problem.message, icon='ERROR')
            if problem.kind == 'NO_STEPS':
                row.operator("footfall.detect_steps", icon='VIEWZOOM')
                mark = row.operator("footfall.mark_plant", icon='TRIA_DOWN_BAR')
                mark.side, mark.foot = 'AUTO', problem.foot
                continue
            if problem.kind == 'OPEN':
                lift = row.operator("footfall.mark_lift", icon='TRIA_UP_BAR')
                lift.side, lift.foot = 'AUTO', problem.foot
            fixes = bpy.ops.footfall.fix_step.get_rna_type().properties["fix"].enum_items
            for fix in problem.fixes:
                button = row.operator("footfall.fix_step", text=fixes[fix].name, icon=_FIX_ICONS.get(fix, 'NONE'))
                button.index, button.fix = problem.index, fix


class _Trajectories:
    bl_label = "Trajectories"

    def draw(self, context):
        obj = _armature(context)
        layout = self.layout
        row = layout.row(align=True)
        row.prop(obj.footfall, "show_overlay", text="Show in 3D View")
        if obj.footfall.show_overlay:
            row.operator("footfall.update_overlay", text="", icon='FILE_REFRESH')
            state = overlay.status(obj)
            if state == "stale":
                layout.label(text="Out of date: update", icon='INFO')
            elif state not in ("current", "missing"):
                layout.label(text=state, icon='ERROR')
            layout.label(text="FK path (blue), baked path (orange)")
            layout.label(text="FK plants (blue), landings (yellow)")
        column = layout.column(align=True)
        column.operator("footfall.add_trajectory_curves", icon='CURVE_DATA')
        column.operator("footfall.remove_trajectory_curves", icon='X')


class _Settings:
    bl_label = "Settings"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        settings = _armature(context).footfall
        layout = self.layout
        layout.use_property_split = True
        for name in properties.SETTINGS:
            layout.prop(settings, name)


class FOOTFALL_PT_main(_Main, _View3D, bpy.types.Panel):
    pass


class FOOTFALL_PT_legs(_View3D, _Legs, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_main"


class FOOTFALL_PT_steps(_View3D, _Steps, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_main"


class FOOTFALL_PT_problems(_View3D, _Problems, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_main"


class FOOTFALL_PT_trajectories(_View3D, _Trajectories, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_main"


class FOOTFALL_PT_settings(_View3D, _Settings, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_main"


class FOOTFALL_PT_dopesheet(_Main, _DopeSheet, bpy.types.Panel):
    pass


class FOOTFALL_PT_dopesheet_legs(_DopeSheet, _Legs, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_dopesheet"


class FOOTFALL_PT_dopesheet_steps(_DopeSheet, _Steps, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_dopesheet"


class FOOTFALL_PT_dopesheet_problems(_DopeSheet, _Problems, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_dopesheet"


class FOOTFALL_PT_dopesheet_trajectories(_DopeSheet, _Trajectories, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_dopesheet"


class FOOTFALL_PT_dopesheet_settings(_DopeSheet, _Settings, bpy.types.Panel):
    bl_parent_id = "FOOTFALL_PT_dopesheet"


class FOOTFALL_MT_steps(bpy.types.Menu):
    """Marking steps at the current frame, in the editors' Marker and Pose menus"""

    bl_label = "Footfall Steps"

    def draw(self, context):
        layout = self.layout
        events = [idname.rsplit("_", 1)[1] for idname, _ in _MARK_BUTTONS]  # strike, plant, ...
        for side, name in (('L', "Left"), ('R', "Right"), ('AUTO', "Selected Foot")):
            for idname, event in zip((i for i, _ in _MARK_BUTTONS), events):
                layout.operator(idname, text=f"Mark {event.title()} ({name})").side = side
        layout.separator()
        layout.operator("footfall.delete_step").index = -1
        layout.operator("footfall.clear_steps")
        layout.separator()
        for event in events:
            for direction in ('NEXT', 'PREVIOUS'):
                jump = layout.operator("footfall.jump_step", text=f"Jump to {direction.title()} {event.title()}")
                jump.direction, jump.event = direction, event.upper()
        layout.separator()
        layout.operator("footfall.detect_steps")
        layout.operator("footfall.accept_steps", text="Accept All Suggestions").index = -1
        layout.operator("footfall.sync_markers")


def _menu_entry(self, context):
    self.layout.separator()
    self.layout.menu("FOOTFALL_MT_steps")


def add_sample_entry(self, context):
    """*Footfall Stairs Sample*, at the end of the 3D View's Add menu (the other terrains are in
    the operator's redo panel)."""
    self.layout.separator()
    self.layout.operator("footfall.add_sample", text="Footfall Stairs Sample",
                         icon='OUTLINER_OB_ARMATURE').terrain = 'STAIRS'


# Menus of the editors the animator marks steps in.
MENUS = compat.MARKER_MENUS + ("VIEW3D_MT_pose",)

classes = (
    FOOTFALL_UL_steps,
    FOOTFALL_PT_main,
    FOOTFALL_PT_legs,
    FOOTFALL_PT_steps,
    FOOTFALL_PT_problems,
    FOOTFALL_PT_trajectories,
    FOOTFALL_PT_settings,
    FOOTFALL_PT_dopesheet,
    FOOTFALL_PT_dopesheet_legs,
    FOOTFALL_PT_dopesheet_steps,
    FOOTFALL_PT_dopesheet_problems,
    FOOTFALL_PT_dopesheet_trajectories,
    FOOTFALL_PT_dopesheet_settings,
    FOOTFALL_MT_steps,
)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    for name in MENUS:
        getattr(bpy.types, name).append(_menu_entry)
    bpy.types.VIEW3D_MT_add.append(add_sample_entry)
    markers.register()
    overlay.register()


def unregister():
    overlay.unregister()
    markers.unregister()
    bpy.types.VIEW3D_MT_add.remove(add_sample_entry)
    for name in MENUS:
        getattr(bpy.types, name).remove(_menu_entry)
    _unregister_classes()
