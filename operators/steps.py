"""Step annotation operators: import/export the steps JSON, add and remove steps."""

import json
import pathlib

import bpy
from bpy.props import IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..addon import markers, step_storage
from ..addon.core import steps as core_steps
from ..addon.core.marking import StoredStep
from ..addon.core.errors import FootfallError
from ..addon.subject import leg_bones, source_action
from .polls import ArmaturePoll


def _active_action(context):
    obj = context.active_object
    if obj is None or obj.type != 'ARMATURE':
        raise FootfallError("Select an armature first")
    return source_action(obj)


class FOOTFALL_OT_import_steps(ArmaturePoll, bpy.types.Operator, ImportHelper):
    """Replace the active armature's step annotations with those of a footfall.steps JSON file"""

    bl_idname = "footfall.import_steps"
    bl_label = "Import Steps"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})

    def execute(self, context):
        try:
            action = _active_action(context)
            path = pathlib.Path(bpy.path.abspath(self.filepath))
            try:
                text = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as error:
                raise FootfallError(f"Cannot read steps file '{path}': {error}") from None
            steps = core_steps.from_json_text(text, source=f"Steps file '{path.name}'")
            unknown = sorted(set(steps) - set(context.active_object.data.bones.keys()))
            if unknown:
                raise FootfallError(
                    f"Steps file '{path.name}' names {', '.join(unknown)}, not bones of "
                    f"'{context.active_object.name}'"
                )
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        step_storage.write_steps(action, steps)
        markers.sync(action)
        count = sum(len(s) for s in steps.values())
        self.report({'INFO'}, f"Imported {count} steps of {len(steps)} feet into '{action.name}'")
        return {'FINISHED'}


class FOOTFALL_OT_export_steps(ArmaturePoll, bpy.types.Operator, ExportHelper):
    """Write the active armature's step annotations to a footfall.steps JSON file"""

    bl_idname = "footfall.export_steps"
    bl_label = "Export Steps"

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})

    def execute(self, context):
        try:
            action = _active_action(context)
            steps = step_storage.read_steps(action)
            if not steps:
                raise FootfallError(f"Action '{action.name}' has no steps to export")
            path = pathlib.Path(bpy.path.abspath(self.filepath))
            try:
                path.write_text(json.dumps(core_steps.to_json_dict(steps), indent=2) + "\n")
            except OSError as error:
                raise FootfallError(f"Cannot write steps file '{path}': {error}") from None
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        self.report({'INFO'}, f"Exported steps of '{action.name}' to {path}")
        return {'FINISHED'}


class FOOTFALL_OT_add_step(ArmaturePoll, bpy.types.Operator):
    """Add a step for a foot, planted from the current frame"""

    bl_idname = "footfall.add_step"
    bl_label = "Add Step"
    bl_options = {'REGISTER', 'UNDO'}

    foot: StringProperty(name="Foot", description="Foot bone of the step")
    length: IntProperty(name="Length", description="Planted frames", default=12, min=1)

    def execute(self, context):
        try:
            action = _active_action(context)
            feet = [leg.foot for leg in leg_bones(context.active_object)]
            if self.foot not in feet:
                raise FootfallError(
                    f"'{self.foot}' is not a foot of this armature's legs ({', '.join(feet)})"
                )
            steps = step_storage.stored_steps(action)
            plant = context.scene.frame_current
            new = StoredStep(self.foot, plant, plant + self.length)
            for other in (s for s in steps if s.foot == self.foot):
                if new.plant < max(other.lift, other.plant + 1) and other.plant < new.lift:
                    raise FootfallError(
                        f"Steps of '{self.foot}' overlap: {other.plant}-{other.lift} and "
                        f"{new.plant}-{new.lift}"
                    )
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        step_storage.write_stored(action, steps + [new], new)
        markers.sync(action)
        return {'FINISHED'}


class FOOTFALL_OT_remove_step(ArmaturePoll, bpy.types.Operator):
    """Remove the step selected in the foot's list"""

    bl_idname = "footfall.remove_step"
    bl_label = "Remove Step"
    bl_options = {'REGISTER', 'UNDO'}

    foot: StringProperty(name="Foot", description="Foot bone whose selected step to remove")

    def execute(self, context):
        try:
            action = _active_action(context)
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        index = step_storage.selected_step(action, self.foot)
        if index < 0:
            self.report({'ERROR'}, f"No step of '{self.foot}' selected")
            return {'CANCELLED'}
        steps = step_storage.stored_steps(action)
        step_storage.write_stored(action, [s for s in steps if s.index != index])
        markers.sync(action)
        return {'FINISHED'}


classes = (
    FOOTFALL_OT_import_steps,
    FOOTFALL_OT_export_steps,
    FOOTFALL_OT_add_step,
    FOOTFALL_OT_remove_step,
)
