"""The Footfall tab in the 3D View sidebar: terrain, legs, steps, settings, Bake."""

from __future__ import annotations

import json

import bpy

from . import baking, rig
from .core.errors import FootfallError


def _armature(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == 'ARMATURE' else None


class FOOTFALL_UL_steps(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0):
        row = layout.row(align=True)
        row.label(text=item.foot, icon='DECORATE_KEYFRAME')
        row.prop(item, "plant", text="")
        row.prop(item, "lift", text="")
        row.label(text=f"{item.lift - item.plant} fr")


class _Panel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Footfall"

    @classmethod
    def poll(cls, context):
        return _armature(context) is not None


class FOOTFALL_PT_main(_Panel, bpy.types.Panel):
    bl_label = "Footfall"

    def draw(self, context):
        obj = _armature(context)
        settings = obj.footfall
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "terrain")
        column = layout.column()
        column.operator("footfall.bake", icon='ANIM')
        if settings.last_report:
            report = json.loads(settings.last_report)
            box = layout.box()
            box.label(text=f"Last bake: {report['action']}, frames {report['frames'][0]}-{report['frames'][1]}")
            for foot, leg in report["legs"].items():
                box.label(
                    text=f"{foot}: error {leg['plant_error_mm']['max']} mm, "
                    f"{leg['unreachable_frames']} unreachable"
                )
            box.label(text=f"Pelvis drop max {report['pelvis']['drop_max_m'] * 100:.1f} cm")


class FOOTFALL_PT_legs(_Panel, bpy.types.Panel):
    bl_label = "Legs"
    bl_parent_id = "FOOTFALL_PT_main"

    def draw(self, context):
        obj = _armature(context)
        layout = self.layout
        if not obj.footfall.legs:
            try:
                found = rig.find_legs(obj.data)
                layout.label(text="Found: " + ", ".join(f"{l.thigh} > {l.foot}" for l in found))
            except FootfallError as error:
                layout.label(text=str(error), icon='ERROR')
            layout.operator("footfall.store_legs", text="Edit Legs")
            return
        for leg in obj.footfall.legs:
            box = layout.box()
            for role in ("thigh", "shin", "foot", "toe"):
                box.prop_search(leg, role, obj.data, "bones")
        layout.operator("footfall.store_legs", text="Detect Again")


class FOOTFALL_PT_steps(_Panel, bpy.types.Panel):
    bl_label = "Steps"
    bl_parent_id = "FOOTFALL_PT_main"

    def draw(self, context):
        obj = _armature(context)
        layout = self.layout
        try:
            action = baking.source_action(obj)
        except FootfallError as error:
            layout.label(text=str(error), icon='ERROR')
            return
        layout.template_list(
            "FOOTFALL_UL_steps", "", action.footfall, "steps", action.footfall, "active_step", rows=4
        )
        row = layout.row(align=True)
        try:
            feet = [leg.foot for leg in baking.leg_bones(obj)]
        except FootfallError:
            feet = []
        for foot in feet:
            row.operator("footfall.add_step", text=f"Plant {foot}", icon='ADD').foot = foot
        row.operator("footfall.remove_step", text="", icon='REMOVE')
        row = layout.row(align=True)
        row.operator("footfall.import_steps", icon='IMPORT')
        row.operator("footfall.export_steps", icon='EXPORT')


class FOOTFALL_PT_settings(_Panel, bpy.types.Panel):
    bl_label = "Settings"
    bl_parent_id = "FOOTFALL_PT_main"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        settings = _armature(context).footfall
        layout = self.layout
        layout.use_property_split = True
        for name in (
            "sole_height", "tilt_limit", "blend_time", "body_smoothing", "pelvis_smoothing",
            "max_extension", "swing_clearance", "walk_speed", "run_speed", "run_ik_weight",
            "hip_limit", "knee_limit", "trace_above", "trace_below", "tolerance", "max_iterations",
        ):
            layout.prop(settings, name)


classes = (
    FOOTFALL_UL_steps,
    FOOTFALL_PT_main,
    FOOTFALL_PT_legs,
    FOOTFALL_PT_steps,
    FOOTFALL_PT_settings,
)
register, unregister = bpy.utils.register_classes_factory(classes)
