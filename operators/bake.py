"""``bpy.ops.footfall.bake``: one click, one undo step."""

import json
import traceback

import bpy
from bpy.props import IntProperty, StringProperty

from ..addon import baking
from ..addon.core.errors import FootfallError


class FOOTFALL_OT_bake(bpy.types.Operator):
    """Bake the active armature's walk onto its terrain, into a new action"""

    bl_idname = "footfall.bake"
    bl_label = "Bake Footfall"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(name="Start", description="First frame (default: the scene's)")
    frame_end: IntProperty(name="End", description="Last frame (default: the scene's)")
    terrain: StringProperty(
        name="Terrain", description="Collection to trace instead of the armature's Terrain setting"
    )

    @classmethod
    def poll(cls, context):
        return context.mode in {'OBJECT', 'POSE'}

    def execute(self, context):
        request = baking.BakeRequest(
            frame_start=self.frame_start if self.properties.is_property_set("frame_start") else None,
            frame_end=self.frame_end if self.properties.is_property_set("frame_end") else None,
            terrain=self.terrain or None,
        )
        obj = context.active_object
        try:
            outcome = baking.bake(context.scene, obj, request)
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        except Exception as error:  # a bug: say so, keep the traceback for the report
            traceback.print_exc()
            self.report({'ERROR'}, f"Footfall failed, nothing was changed: {error!r}")
            return {'CANCELLED'}
        obj.footfall.last_report = json.dumps(outcome.report)
        self.report({'INFO'}, outcome.summary())
        return {'FINISHED'}


classes = (FOOTFALL_OT_bake,)
