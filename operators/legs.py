"""``footfall.store_legs`` (*Edit Legs*): write the legs found into the settings, where each
bone can be picked by hand; ``footfall.clear_legs`` (*Find Legs Automatically*): forget them,
so the legs are found from the bone names again.

The legs found are those the bake finds (:func:`.subject.leg_bones`): on a generated Rigify
rig, its ORG chains, which the bake keys through the rig's controls.
"""

import bpy

from ..addon import rig
from .polls import ArmatureOperator


class FOOTFALL_OT_store_legs(ArmatureOperator, bpy.types.Operator):
    """Store the legs found from the bone names in the settings, to pick each bone by hand"""

    bl_idname = "footfall.store_legs"
    bl_label = "Edit Legs"
    bl_options = {'REGISTER', 'UNDO'}
    reads_pose = True  # the bones: Edit Mode has them as they were before it

    def run(self, context, obj):
        found = rig.find_legs(obj.data, obj)
        obj.footfall.legs.clear()
        for leg in found:
            item = obj.footfall.legs.add()
            item.thigh, item.shin, item.foot, item.toe = leg.thigh, leg.shin, leg.foot, leg.toe or ""
        return f"Found {len(found)} legs: " + ", ".join(leg.foot for leg in found)


class FOOTFALL_OT_clear_legs(ArmatureOperator, bpy.types.Operator):
    """Forget the legs set by hand: the legs are found from the bone names again"""

    bl_idname = "footfall.clear_legs"
    bl_label = "Find Legs Automatically"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def refusal(cls, context, obj):
        return None if obj.footfall.legs else "The legs are already found from the bone names"

    def run(self, context, obj):
        obj.footfall.legs.clear()


classes = (FOOTFALL_OT_store_legs, FOOTFALL_OT_clear_legs)
