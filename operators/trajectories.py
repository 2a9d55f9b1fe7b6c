"""``footfall.add_trajectory_curves`` and ``footfall.remove_trajectory_curves``: the
trajectory overlay written as curve objects, and removed again, each one undo step."""

import bpy

from ..addon import trajectory_curves
from .polls import ArmatureOperator


class FOOTFALL_OT_add_trajectory_curves(ArmatureOperator, bpy.types.Operator):
    """Write each foot's FK path, baked path, plants and predicted landings as curve objects in a collection of their own (replacing those written before)"""

    bl_idname = "footfall.add_trajectory_curves"
    bl_label = "Add Trajectory Curves"
    bl_options = {'REGISTER', 'UNDO'}
    reads_pose = True

    def run(self, context, obj):
        collection = trajectory_curves.write_curves(context, obj)
        return f"Wrote {len(collection.objects)} trajectory curves into '{collection.name}'"


class FOOTFALL_OT_remove_trajectory_curves(ArmatureOperator, bpy.types.Operator):
    """Remove the trajectory curves written for the armature, and their collection"""

    bl_idname = "footfall.remove_trajectory_curves"
    bl_label = "Remove Trajectory Curves"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def refusal(cls, context, obj):
        if obj.footfall.trajectory_curves is None:
            return "No trajectory curves written for this armature"
        return None

    def run(self, context, obj):
        return f"Removed {trajectory_curves.remove_curves(obj)} trajectory curves"


classes = (FOOTFALL_OT_add_trajectory_curves, FOOTFALL_OT_remove_trajectory_curves)
