"""Bad input: a clear message naming what to fix, and the file exactly as it was."""

import json

import numpy as np
import pytest

from harness import bpy, file_state


@pytest.fixture
def walk(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs", cycles=3)
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(scene.armature.animation_data.action, steps)
    scene.armature.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = scene.armature
    return scene


def _refused(message, **bake_options):
    """Bake, expect the operator's error report, and the file untouched."""
    before = file_state()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.footfall.bake(**bake_options)
    assert file_state() == before


def _armature_with_bones(chain, name="Rig"):
    """An animated armature with a chain of bones given as (name, head, tail, parent)."""
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    for bone_name, head, tail, parent in chain:
        bone = data.edit_bones.new(bone_name)
        bone.head, bone.tail = head, tail
        if parent:
            bone.parent = data.edit_bones[parent]
    bpy.ops.object.mode_set(mode='OBJECT')
    for frame in (bpy.context.scene.frame_start, bpy.context.scene.frame_end):
        obj.pose.bones[chain[0][0]].location = (0, -0.01 * frame, 0)
        obj.pose.bones[chain[0][0]].keyframe_insert("location", frame=frame)
    return obj


def test_no_active_object(walk):
    bpy.context.view_layer.objects.active = None
    _refused("No active object: select the armature")


def test_active_object_is_not_an_armature(walk):
    bpy.context.view_layer.objects.active = walk.terrain.all_objects[0]
    _refused(r"is not an armature \(mesh\)")


def test_legs_not_found(walk):
    _armature_with_bones([("a", (0, 0, 1), (0, 0, 0.5), None), ("b", (0, 0, 0.5), (0, 0, 0.1), "a")])
    _refused("No legs found in armature 'Rig'")


def test_zero_length_bone_in_a_leg(walk):
    # Blender 4.x deletes bones of exactly zero length on leaving edit mode; 2 µm survives.
    _armature_with_bones([
        ("hips", (0, 0, 1), (0, 0, 1.1), None),
        ("thigh.L", (0.1, 0, 1), (0.1, 0, 0.5), "hips"),
        ("shin.L", (0.1, 0, 0.5), (0.1, 0, 0.5 - 2e-6), "thigh.L"),
        ("foot.L", (0.1, 0, 0.5 - 2e-6), (0.1, -0.1, 0.45), "shin.L"),
    ])
    _refused("Bone 'shin.L' has zero length")


def test_no_terrain(walk):
    walk.armature.footfall.terrain = None
    _refused("No terrain set for 'Walker'")


def test_terrain_collection_without_faces(walk):
    walk.armature.footfall.terrain = bpy.data.collections.new("Nothing")
    _refused("Terrain collection 'Nothing' has no faces")


def test_unknown_terrain_collection_override(walk):
    _refused("No collection named 'Moon'", terrain="Moon")


def test_no_steps(walk):
    walk.armature.animation_data.action.footfall.steps.clear()
    _refused("Action 'Walk' has no steps")


def test_frame_range_outside_the_action(walk):
    _refused(r"Frames -50 to 20 are outside action 'Walk' \(frames 1 to 73\)", frame_start=-50, frame_end=20)


def test_frame_range_reversed(walk):
    _refused("Frame range 30 to 10 is reversed", frame_start=30, frame_end=10)


def test_steps_for_a_bone_that_is_not_a_foot(walk):
    item = walk.armature.animation_data.action.footfall.steps.add()
    item.foot, item.plant, item.lift = "hand.L", 2, 5
    _refused("hand.L, which are not feet")


def test_overlapping_steps(walk):
    item = walk.armature.animation_data.action.footfall.steps.add()
    first = walk.armature.animation_data.action.footfall.steps[0]
    item.foot, item.plant, item.lift = first.foot, first.plant + 1, first.lift + 1
    _refused("overlap")


@pytest.mark.parametrize(
    "content, message",
    [
        ("", "not valid JSON"),
        ('{"format": "footfall.steps", "version": 1, "feet": {"foot.L": [{"plant"', "not valid JSON"),
        (json.dumps({"format": "footfall.steps", "version": 1, "feet": {}}), "has no steps"),
        (json.dumps({"format": "other", "version": 1}), "format 'other'"),
        (json.dumps({"format": "footfall.steps", "version": 1, "feet": {"paw.L": [{"plant": 1, "lift": 9}]}}),
         "names paw.L, not bones of 'Walker'"),
        (json.dumps({"format": "footfall.steps", "version": 7, "feet": {"foot.L": []}}), "version 7"),
        (json.dumps({"format": "footfall.steps", "version": 1, "feet": {"foot.L": [{"plant": "x", "lift": 9}]}}),
         "integer frame"),
        (" " * (9 * 1024 * 1024), "larger than any steps file"),
    ],
    ids=["empty", "truncated", "no-feet", "other-format", "unknown-bone", "other-version",
         "wrong-type", "huge"],
)
def test_malformed_steps_json_is_refused_and_steps_kept(walk, tmp_path, content, message):
    path = tmp_path / "steps.json"
    path.write_text(content)
    before = file_state()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.footfall.import_steps(filepath=str(path))
    assert file_state() == before


def test_failure_while_writing_keys_leaves_the_file_as_it_was(walk, footfall, monkeypatch):
    calls = []
    real = footfall.addon.keys.write_channel

    def fail_on_the_fifth_channel(*args):
        calls.append(args[2])
        if len(calls) == 5:
            raise OSError("disk full")
        real(*args)

    monkeypatch.setattr(footfall.addon.keys, "write_channel", fail_on_the_fifth_channel)
    bpy.context.scene.frame_set(17)
    _refused("Footfall failed, nothing was changed: OSError")
    assert len(calls) == 5
    assert "Walk.footfall" not in bpy.data.actions


def test_rebake_after_a_failure_still_works(walk, footfall, monkeypatch):
    monkeypatch.setattr(footfall.addon.keys, "write_channel", lambda *a: (_ for _ in ()).throw(OSError("x")))
    with pytest.raises(RuntimeError):
        bpy.ops.footfall.bake()
    monkeypatch.undo()
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert walk.armature.animation_data.action.name == "Walk.footfall"


def test_stretched_armature_is_refused(walk):
    walk.armature.scale = (1.0, 1.0, 1.3)
    _refused("scaled unevenly")


def test_rebaking_a_bake_whose_source_is_gone_is_refused(walk):
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    walk.armature.animation_data.action.footfall.source = None  # as after deleting it
    _refused("'Walk.footfall' is a Footfall bake whose source action is gone")


@pytest.mark.parametrize("phase", [1, 2, 3, 4])
def test_cancelling_at_any_phase_leaves_the_file_as_it_was(walk, footfall, phase):
    """What Esc does to the modal bake: close its steps part-way."""
    bpy.context.scene.frame_set(11)
    before = file_state()
    steps = footfall.addon.baking.bake_steps(bpy.context.scene, walk.armature, footfall.addon.subject.BakeRequest())
    for _ in range(phase):
        next(steps)
    steps.close()
    assert file_state() == before
    assert "Walk.footfall" not in bpy.data.actions


def test_a_bake_is_one_undo_step_that_restores_everything(walk):
    """Undo works headless once the stack has a step: push one, bake with its undo push (what
    the UI does), undo once, and the file is as before; redo brings the bake back."""
    bpy.ops.ed.undo_push(message="annotated")
    before = file_state()
    assert bpy.ops.footfall.bake('EXEC_DEFAULT', True) == {'FINISHED'}
    baked = file_state()
    assert baked != before
    bpy.ops.ed.undo()
    assert file_state() == before
    assert bpy.data.objects["Walker"].animation_data.action.name == "Walk"
    bpy.ops.ed.redo()
    assert file_state() == baked


def test_undoing_a_rebake_brings_back_the_earlier_bake(walk):
    bpy.ops.ed.undo_push(message="annotated")
    assert bpy.ops.footfall.bake('EXEC_DEFAULT', True) == {'FINISHED'}
    first = file_state()
    bpy.data.objects["Walker"].footfall.tilt_limit = 0.2
    bpy.ops.ed.undo_push(message="setting")
    assert bpy.ops.footfall.bake('EXEC_DEFAULT', True) == {'FINISHED'}
    bpy.ops.ed.undo()
    bpy.ops.ed.undo()
    assert file_state() == first


def test_a_mirrored_leg_bone_is_refused(walk):
    shin = walk.armature.pose.bones["shin.L"]
    shin.scale = (-1.0, 1.0, 1.0)
    shin.keyframe_insert("scale", frame=20)
    shin.scale = (1.0, 1.0, 1.0)  # the keys mirror it, whatever the current value
    _refused(r"Bone 'shin\.L' has a negative scale \(a mirror\)")
    shin.keyframe_insert("scale", frame=20)  # keyed back to positive
    walk.armature.pose.bones["foot.R"].scale = (1.0, -1.0, 1.0)  # set, not keyed
    with pytest.raises(RuntimeError, match=r"Bone 'foot\.R' has a negative scale"):
        bpy.ops.footfall.bake()


def test_nan_keys_are_refused_with_bone_and_frame(walk):
    from bl_ext.footfall_dev.footfall.addon import compat

    action = walk.armature.animation_data.action
    fcurve = next(
        f for f in compat.action_fcurves(action, compat.assigned_slot(walk.armature))
        if f.data_path == 'pose.bones["shin.L"].rotation_quaternion' and f.array_index == 1
    )
    fcurve.keyframe_points[20].co[1] = float("nan")
    _refused(r"Bone '(shin|foot|toe)\.L' is not a number \(NaN or infinite keys\) on frame 21")


def test_action_blended_over_nla_is_refused(walk):
    walk.armature.animation_data.action_blend_type = 'ADD'
    _refused("is blended \\(Add, influence 1\\) over its NLA tracks")


def test_action_without_keys_is_refused(walk):
    from bl_ext.footfall_dev.footfall.addon import compat

    action = walk.armature.animation_data.action
    for fcurve in compat.action_fcurves(action, compat.assigned_slot(walk.armature)):
        fcurve.keyframe_points.clear()
    _refused("has no keys to bake")


def test_baking_twice_or_from_the_bake_gives_the_same_keys(walk):
    from bl_ext.footfall_dev.footfall.addon import compat

    def keys():
        action = walk.armature.animation_data.action
        out = {}
        for fcurve in compat.action_fcurves(action, compat.assigned_slot(walk.armature)):
            co = np.empty(len(fcurve.keyframe_points) * 2)
            fcurve.keyframe_points.foreach_get("co", co)
            out[(fcurve.data_path, fcurve.array_index)] = co
        return out

    assert bpy.ops.footfall.bake() == {'FINISHED'}
    first = keys()
    assert walk.armature.animation_data.action.name == "Walk.footfall"
    assert bpy.ops.footfall.bake() == {'FINISHED'}  # from the assigned bake: uses its source
    second = keys()
    assert first.keys() == second.keys()
    assert all(np.array_equal(first[k], second[k]) for k in first)
    assert [a.name for a in bpy.data.actions].count("Walk.footfall") == 1


def test_hole_under_a_plant_keeps_fk_there_and_the_report_says_so(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=3)
    obj = scene.armature
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(obj.animation_data.action, steps)
    hole = steps["foot.L"][1]
    # Replace the ground by two slabs, 10 cm up, with a gap under that plant of the left foot.
    bpy.context.scene.frame_set(hole.plant)
    ankle_y = (obj.matrix_world @ obj.pose.bones["foot.L"].head).y
    for ground in list(scene.terrain.objects):
        bpy.data.objects.remove(ground)
    for name, (y0, y1) in {"Before": (5.0, ankle_y + 0.15), "After": (ankle_y - 0.35, -20.0)}.items():
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([(-1.0, y0, 0.1), (1.0, y0, 0.1), (1.0, y1, 0.1), (-1.0, y1, 0.1)], [], [(0, 1, 2, 3)])
        scene.terrain.objects.link(bpy.data.objects.new(name, mesh))
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    frames = range(hole.plant, hole.lift)

    def foot_from_hips():
        # Over the hole the leg keeps its FK pose, carried with the body.
        bones = obj.pose.bones
        return [np.array(bones["foot.L"].head - bones["hips"].head)
                for f in frames if bpy.context.scene.frame_set(f) is None]

    fk = foot_from_hips()
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    report = json.loads(obj.footfall.last_report)
    assert report["legs"]["foot.L"]["unsupported_steps"] == [[hole.plant, hole.lift]]
    assert report["legs"]["foot.R"]["unsupported_steps"] == []
    assert np.abs(np.array(foot_from_hips()) - np.array(fk)).max() < 1e-4
    # Elsewhere the feet stand on the slabs, 10 cm up.
    bpy.context.scene.frame_set(steps["foot.R"][1].plant)
    assert abs((obj.matrix_world @ obj.pose.bones["foot.R"].head).z - 0.18) < 0.005


def test_armature_without_an_action_is_refused(walk):
    walk.armature.animation_data.action = None
    _refused("Armature 'Walker' has no action to bake: animate it first")


def test_linked_armature_is_refused(walk, tmp_path):
    library = tmp_path / "character.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(library))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    with bpy.data.libraries.load(str(library), link=True) as (source, target):
        target.objects = ["Walker"]
    linked = target.objects[0]
    bpy.context.scene.collection.objects.link(linked)
    bpy.context.view_layer.objects.active = linked
    _refused("Armature 'Walker' is linked from .*character.blend.*: make it a library override first")


def test_armature_in_rest_position_is_refused(walk):
    walk.armature.data.pose_position = 'REST'
    _refused("shows its Rest Position: switch it to Pose Position")


def _set_legs(obj, *legs):
    obj.footfall.legs.clear()
    for thigh, shin, foot, toe in legs:
        item = obj.footfall.legs.add()
        item.thigh, item.shin, item.foot, item.toe = thigh, shin, foot, toe


def test_leg_chain_not_parented_in_order_is_refused(walk):
    _set_legs(walk.armature, ("shin.L", "thigh.L", "foot.L", "toe.L"), ("thigh.R", "shin.R", "foot.R", "toe.R"))
    _refused("Bone 'thigh.L' must be a child of 'shin.L'")


def test_the_same_bone_twice_in_a_leg_is_refused(walk):
    _set_legs(walk.armature, ("thigh.L", "thigh.L", "foot.L", "toe.L"), ("thigh.R", "shin.R", "foot.R", "toe.R"))
    _refused("Bone 'thigh.L' must be a child of 'thigh.L'")


def test_ambiguous_legs_are_refused_naming_the_candidates(walk):
    obj = walk.armature
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    bones = obj.data.edit_bones
    extra = bones.new("Foot_L")
    extra.head, extra.tail, extra.parent = bones["foot.L"].head, bones["foot.L"].tail, bones["shin.L"]
    bpy.ops.object.mode_set(mode='OBJECT')
    _refused("Several left feet could be the leg's: .*foot.L.*Foot_L|Several left feet could be the leg's: .*Foot_L.*foot.L")


def test_constraints_on_the_legs_are_refused(walk):
    walk.armature.pose.bones["shin.L"].constraints.new('COPY_ROTATION')
    _refused("Bone 'shin.L' is placed by its constraint 'Copy Rotation'")


def test_reversed_and_outside_stored_steps_are_refused(walk):
    steps = walk.armature.animation_data.action.footfall.steps
    steps[0].plant, steps[0].lift = steps[0].lift, steps[0].plant
    _refused("must come after plant")


def test_stored_steps_outside_the_action_are_refused(walk):
    item = walk.armature.animation_data.action.footfall.steps.add()
    item.foot, item.plant, item.lift = "foot.L", 500, 510
    _refused("lies outside the animation")
