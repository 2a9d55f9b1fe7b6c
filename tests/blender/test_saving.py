"""The command line's save: the file as it is in memory, written without the depsgraph evaluating
the baked action (a copy of every key) only to exit."""

import numpy as np
import pytest

from harness import annotated_walk, bpy


@pytest.fixture
def baked_unevaluated(empty_file, footfall, walk_scene_module):
    """A baked walk as the command line leaves it before saving: the baked action assigned
    and never evaluated since (its evaluated copy let go)."""
    obj = annotated_walk(footfall, walk_scene_module, cycles=2)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    compat = footfall.addon.compat
    baked, slot = obj.animation_data.action, compat.assigned_slot(obj)
    compat.assign_action(obj, None, None)
    bpy.context.view_layer.update()
    compat.assign_action(obj, baked, slot)
    return obj, baked, slot


def _evaluated_actions(obj):
    """Each depsgraph update's evaluated action of ``obj`` (its name, or None), as they come."""
    seen = []

    def record(_scene, depsgraph):
        animation = obj.evaluated_get(depsgraph).animation_data
        seen.append(animation.action.name if animation and animation.action else None)

    return seen, record


def test_other_save_handlers_see_the_file_as_it_is_written(footfall, baked_unevaluated, tmp_path):
    obj, baked, _slot = baked_unevaluated
    seen = []

    def other_add_on(*_arguments):
        seen.append(obj.animation_data.action)

    bpy.app.handlers.save_pre.append(other_add_on)
    bpy.app.handlers.save_post.append(other_add_on)
    try:
        footfall.addon.saving.save_copy(str(tmp_path / "baked.blend"))
    finally:
        bpy.app.handlers.save_pre.remove(other_add_on)
        bpy.app.handlers.save_post.remove(other_add_on)
    assert seen == [baked, baked]


def _pose(obj, frames):
    scene = bpy.context.scene
    poses = []
    for frame in frames:
        scene.frame_set(frame)
        poses.append([np.array(bone.matrix) for bone in obj.pose.bones])
    return np.array(poses)


def test_the_save_evaluates_no_baked_action_and_writes_it_assigned(footfall, baked_unevaluated, tmp_path):
    obj, baked, slot = baked_unevaluated
    opened_as = bpy.data.filepath
    seen, record = _evaluated_actions(obj)
    bpy.app.handlers.depsgraph_update_post.append(record)
    try:
        footfall.addon.saving.save_copy(str(tmp_path / "baked.blend"))
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(record)
    # The operator did evaluate the view layer, and never with the baked action playing.
    assert seen and set(seen) == {None}, seen
    assert record not in bpy.app.handlers.save_pre and record not in bpy.app.handlers.save_post
    assert not [h for h in bpy.app.handlers.save_pre if h.__module__.endswith("saving")]
    # In memory, as it was: the baked action plays through its slot; the file is the one opened.
    compat = footfall.addon.compat
    assert obj.animation_data.action == baked and compat.assigned_slot(obj) == slot
    assert bpy.data.filepath == opened_as
    frames = [1, 17, 33]
    in_memory = _pose(obj, frames)
    name, slot_identifier = obj.name, slot.identifier if slot is not None else None

    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "baked.blend"))  # (frees obj, baked, slot)
    obj = bpy.data.objects[name]
    assert obj.animation_data.action.name == "Walk.footfall"
    assert obj.animation_data.action.footfall.baked
    if compat.SLOTTED_ACTIONS:
        assert compat.assigned_slot(obj).identifier == slot_identifier
    np.testing.assert_allclose(_pose(obj, frames), in_memory, atol=1e-6)


def test_a_save_that_fails_leaves_the_baked_action_playing(footfall, baked_unevaluated, tmp_path):
    obj, baked, slot = baked_unevaluated
    unwritable = tmp_path / "missing-folder" / "baked.blend"
    handlers = (len(bpy.app.handlers.save_pre), len(bpy.app.handlers.save_post))
    with pytest.raises(RuntimeError):
        footfall.addon.saving.save_copy(str(unwritable))
    assert not unwritable.exists()
    assert obj.animation_data.action == baked
    assert footfall.addon.compat.assigned_slot(obj) == slot
    assert (len(bpy.app.handlers.save_pre), len(bpy.app.handlers.save_post)) == handlers
