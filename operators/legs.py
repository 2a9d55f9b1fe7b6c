"""``footfall.store_legs``: write the detected leg bones into the settings, to edit them;
``footfall.clear_legs``: forget them, so the legs are found from the bone names again."""

import bpy

from ..addon import rig
from ..addon.core.errors import FootfallError


class FOOTFALL_OT_store_legs(bpy.types.Operator):
    """Find the legs from the bone names and store them in the settings, where they can be edited"""

    bl_idname = "footfall.store_legs"
    bl_label = "Detect Legs"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            self.report({'ERROR'}, "Select an armature first")
            return {'CANCELLED'}
        try:
            found = rig.find_legs(obj.data)
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        obj.footfall.legs.clear()
        for leg in found:
            item = obj.footfall.legs.add()
            item.thigh, item.shin, item.foot, item.toe = leg.thigh, leg.shin, leg.foot, leg.toe or ""
        self.report({'INFO'}, f"Found {len(found)} legs: " + ", ".join(l.foot for l in found))
        return {'FINISHED'}


class FOOTFALL_OT_clear_legs(bpy.types.Operator):
    """Forget the edited leg bones: the legs are found from the bone names again"""

    bl_idname = "footfall.clear_legs"
    bl_label = "Find Legs Automatically"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            self.report({'ERROR'}, "Select an armature first")
            return {'CANCELLED'}
        obj.footfall.legs.clear()
        return {'FINISHED'}


classes = (FOOTFALL_OT_store_legs, FOOTFALL_OT_clear_legs)
