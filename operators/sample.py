"""``footfall.add_sample`` (*Add › Footfall Stairs Sample* in the 3D View): the sample character
walking over a terrain, built in the open file ready to bake, as one undo step.

Ready to bake means as an animator leaves a walk after marking it: the steps stored on the
action (and shown as its markers), the terrain set, the armature selected and active. The
scene gets the walk's frame rate (24 fps) and frames (1 to 145).
"""

import bpy
from bpy.props import EnumProperty

from ..addon import markers, step_storage
from ..sample import walk_scene

# The armature's name, which the sample keeps (a second one would be "Walker.001").
WALKER = "Walker"
TERRAINS = (
    ('STAIRS', "Stairs", "Eight steps up, 16 cm each, a tread a step"),
    ('STAIRS_UPDOWN', "Stairs Up and Down", "Four steps up, a landing, four steps down"),
    ('SLOPE', "Slope", "A 12° slope up"),
    ('RUBBLE', "Rubble", "Boxes 5 to 12 cm high on a floor, under the plants and the swings"),
    ('HEIGHTFIELD', "Heightfield", "Smooth waves, up to 10 cm high and low"),
    ('FLAT', "Flat", "Flat ground"),
)
# The scene settings the sample sets, put back if it fails.
_SCENE_SETTINGS = ("frame_start", "frame_end", "frame_current")
_RENDER_SETTINGS = ("fps", "fps_base")


class FOOTFALL_OT_add_sample(bpy.types.Operator):
    """Add the sample character walking over a terrain, its steps marked and the terrain set, ready to bake (sets the scene to 24 fps, frames 1-145)"""

    bl_idname = "footfall.add_sample"
    bl_label = "Add Footfall Sample"
    bl_options = {'REGISTER', 'UNDO'}

    terrain: EnumProperty(name="Terrain", description="The ground the sample walks over",
                          items=TERRAINS, default='STAIRS')

    @classmethod
    def poll(cls, context):
        if context.mode != 'OBJECT':
            cls.poll_message_set("Switch to Object Mode first: the sample is added in Object Mode")
            return False
        return True

    def execute(self, context):
        if WALKER in bpy.data.objects:
            self.report({'ERROR'}, f"This file holds a '{WALKER}' already: add the sample to a new "
                        f"file, or rename or delete that '{WALKER}' first")
            return {'CANCELLED'}
        scene = context.scene
        before = _snapshot(scene)
        try:
            built = walk_scene.build_walk_scene(self.terrain.lower(), character=True)
            action = built.armature.animation_data.action
            step_storage.write_steps(action, built.heel_toe_steps())
            markers.sync(action)
            built.armature.footfall.terrain = built.terrain
        except Exception as error:  # a bug: take back whatever was built, say so
            _restore(scene, before)
            self.report({'ERROR'}, f"Footfall could not build the sample, nothing was added: {error!r}")
            return {'CANCELLED'}
        self.report({'INFO'}, f"Added '{built.armature.name}' walking over '{built.terrain.name}', "
                    "ready to bake: Bake Footfall in the sidebar's Footfall tab")
        return {'FINISHED'}


def _snapshot(scene):
    """What :func:`_restore` needs: every data-block there is, and the scene's settings."""
    return (
        {id_data.as_pointer() for id_data in _data_blocks()},
        {name: getattr(scene, name) for name in _SCENE_SETTINGS},
        {name: getattr(scene.render, name) for name in _RENDER_SETTINGS},
    )


def _data_blocks():
    kinds = ("objects", "meshes", "armatures", "actions", "materials", "collections")
    return [id_data for kind in kinds for id_data in getattr(bpy.data, kind)]


def _restore(scene, snapshot):
    """Remove the data-blocks made since ``snapshot`` and put the scene's settings back."""
    existing, settings, render = snapshot
    bpy.data.batch_remove([id_data for id_data in _data_blocks() if id_data.as_pointer() not in existing])
    for name, value in settings.items():
        setattr(scene, name, value)
    for name, value in render.items():
        setattr(scene.render, name, value)


classes = (FOOTFALL_OT_add_sample,)
