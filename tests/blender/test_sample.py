"""The sample in the extension (issue 17): *Add › Footfall Stairs Sample* builds the character
walking over a terrain, ready to bake, as one undo step, and refuses where it cannot."""

from types import SimpleNamespace

import numpy as np
import pytest

import panel_layout
from harness import bpy, file_state

TERRAINS = ("STAIRS", "STAIRS_UPDOWN", "SLOPE", "RUBBLE", "HEIGHTFIELD", "FLAT")


def _shoe_bottoms(character, frames):
    """The world positions of the shoes' bottom vertices (the sole's outline) on each frame,
    ``{foot: (N, 6, 3)}``, as Blender evaluates the skinned mesh."""
    groups = {g.index: g.name for g in character.vertex_groups}
    rest = character.data.vertices
    feet = {}
    for vertex in rest:
        bone = groups[vertex.groups[0].group]
        if bone.split(".")[0] in ("foot", "toe"):
            feet.setdefault("foot." + bone.split(".")[1], []).append(vertex.index)
    lowest = {foot: [i for i in indices if rest[i].co.z <= min(rest[j].co.z for j in indices) + 1e-6]
              for foot, indices in feet.items()}
    out = {foot: np.empty((len(frames), len(indices), 3)) for foot, indices in lowest.items()}
    for index, frame in enumerate(frames):
        bpy.context.scene.frame_set(int(frame))
        evaluated = character.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        world = np.array(character.matrix_world)
        for foot, indices in lowest.items():
            co = np.array([tuple(mesh.vertices[i].co) + (1.0,) for i in indices])
            out[foot][index] = (co @ world.T)[:, :3]
        evaluated.to_mesh_clear()
    return out


def test_the_add_menu_offers_the_stairs_sample(empty_file, footfall):
    layout = panel_layout.draw(SimpleNamespace(draw=footfall.addon.ui.add_sample_entry), bpy.context)
    [button] = layout.buttons
    assert (button.idname, button.text, button.properties) == (
        "footfall.add_sample", "Footfall Stairs Sample", {"terrain": 'STAIRS'})
    assert bpy.ops.footfall.add_sample.poll()


@pytest.mark.parametrize("terrain", TERRAINS)
def test_each_sample_is_ready_to_bake_and_bakes(empty_file, footfall, walk_scene_module, terrain):
    assert bpy.ops.footfall.add_sample(terrain=terrain) == {'FINISHED'}
    obj = bpy.context.active_object
    assert obj.name == "Walker" and obj.select_get()
    action = obj.animation_data.action
    steps = footfall.addon.step_storage.read_steps(action)
    expected = walk_scene_module.plan_walk()["steps"]
    assert {foot: [(s.plant, s.lift) for s in foot_steps] for foot, foot_steps in steps.items()} == expected
    markers = {m.name: m.frame for m in action.pose_markers}
    assert markers["foot.L plant 1"] == expected["foot.L"][0][0]
    assert obj.footfall.terrain is not None and len(obj.footfall.terrain.objects) >= 1
    assert [m.name for m in footfall.addon.rig.skinned_meshes(obj)] == ["Character"]
    scene = bpy.context.scene
    assert (scene.render.fps, scene.frame_start, scene.frame_end) == (24, 1, 145)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert obj.animation_data.action.name == "Walk.footfall"


def test_the_stairs_samples_shoes_stand_on_the_treads_once_baked(empty_file, footfall, walk_scene_module):
    """The bake takes the shoes' outline as the footprint: on every planted frame the lowest of
    each shoe's bottom vertices is on the tread (the stairs as designed), none below it."""
    bpy.ops.footfall.add_sample(terrain='STAIRS')
    obj = bpy.context.active_object
    frames = np.arange(1, 146)
    before = _shoe_bottoms(bpy.data.objects["Character"], frames)
    bpy.ops.footfall.bake()
    after = _shoe_bottoms(bpy.data.objects["Character"], frames)
    for foot, foot_steps in walk_scene_module.plan_walk()["steps"].items():
        planted = np.zeros(len(frames), bool)
        for plant, lift in foot_steps:
            planted |= (frames >= plant) & (frames < lift)
        for points, tolerance in ((after[foot], 1e-3), (before[foot], None)):
            ground = walk_scene_module.terrain_height("stairs", points[..., 0], points[..., 1])
            clearance = (points[..., 2] - ground)[planted]
            if tolerance is None:  # the walk as animated: sunk up to the landing's height
                assert clearance.min() < -1.0
            else:
                assert np.abs(clearance.min(axis=1)).max() <= tolerance, foot
                assert clearance.min() >= -tolerance, foot
    assert obj.animation_data.action.name == "Walk.footfall"


def test_a_second_walker_is_refused_and_nothing_changes(empty_file, footfall):
    bpy.ops.footfall.add_sample(terrain='FLAT')
    before = (file_state(), sorted(o.name for o in bpy.data.objects), len(bpy.data.meshes))
    with pytest.raises(RuntimeError, match="This file holds a 'Walker' already"):
        bpy.ops.footfall.add_sample(terrain='STAIRS')
    assert (file_state(), sorted(o.name for o in bpy.data.objects), len(bpy.data.meshes)) == before


def test_edit_mode_greys_it_out_and_says_why(empty_file, footfall):
    bpy.ops.mesh.primitive_plane_add()
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        assert not bpy.ops.footfall.add_sample.poll()
        with pytest.raises(RuntimeError, match="Switch to Object Mode first"):
            bpy.ops.footfall.add_sample()
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')


def test_a_build_that_fails_takes_back_everything(empty_file, footfall, monkeypatch):
    """A failure half way (here: the character mesh) leaves the file as it was: no object,
    mesh, armature, action, material or collection added, the scene's frames and rate kept."""
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end, scene.frame_current = 30, 10, 90, 42

    def broken(*args, **kwargs):
        raise ValueError("no character today")

    monkeypatch.setattr(footfall.sample.walk_scene.character_mesh, "add_character", broken)
    kinds = ("objects", "meshes", "armatures", "actions", "materials", "collections")
    before = {kind: sorted(i.name for i in getattr(bpy.data, kind)) for kind in kinds}
    with pytest.raises(RuntimeError, match="could not build the sample, nothing was added: ValueError"):
        bpy.ops.footfall.add_sample(terrain='STAIRS')
    assert {kind: sorted(i.name for i in getattr(bpy.data, kind)) for kind in kinds} == before
    assert (scene.render.fps, scene.frame_start, scene.frame_end, scene.frame_current) == (30, 10, 90, 42)
