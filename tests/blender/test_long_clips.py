"""What a headless bake of a long clip does to hold less memory: the armature plays no action
while it bakes, so the depsgraph lets its evaluated copy of the action go; the keys are the
same, and a cancelled bake puts the source back.

The bench (``make bench``) measures the memory itself, on a 100,000-frame clip; here the
threshold is lowered so a short walk takes the same path.
"""

import numpy as np
import pytest

from harness import action_digest, bpy


def _annotated_stairs(footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs")
    action = scene.armature.animation_data.action
    footfall.addon.step_storage.write_steps(action, footfall.addon.core.steps.from_pairs(scene.steps))
    scene.armature.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = scene.armature
    return scene.armature, action


def _keys(footfall, action):
    compat = footfall.addon.compat
    keys = {}
    for fcurve in compat.action_fcurves(action, action.slots[0] if compat.SLOTTED_ACTIONS else None):
        co = np.empty(len(fcurve.keyframe_points) * 2)
        fcurve.keyframe_points.foreach_get("co", co)
        keys[fcurve.data_path, fcurve.array_index] = co
    return keys


def _playing(obj):
    """The action the armature plays, and the one its evaluated copy plays as last evaluated
    (the depsgraph as it is: not evaluated again here)."""
    evaluated = obj.evaluated_get(bpy.context.view_layer.depsgraph)
    return obj.animation_data.action, evaluated.animation_data.action


@pytest.fixture
def long_clip_threshold(footfall, monkeypatch):
    assert bpy.app.background  # the tests run headless, as batch bakes do
    monkeypatch.setattr(footfall.addon.memory, "LONG_CLIP_FRAMES", 1)


def test_a_long_headless_bake_plays_no_action_while_it_works_and_bakes_the_same_keys(
    empty_file, footfall, walk_scene_module, monkeypatch
):
    baking = footfall.addon.baking
    obj, source = _annotated_stairs(footfall, walk_scene_module)
    digest = action_digest(source)
    short = baking.bake(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())
    assert short.report["fk_sampling"] == "f-curves"
    expected = _keys(footfall, short.action)

    monkeypatch.setattr(footfall.addon.memory, "LONG_CLIP_FRAMES", 1)
    phases = baking.bake_steps(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())
    assert next(phases)[1] == "Sampling the animation"
    assert next(phases)[1] == "Tracing the terrain"
    assert _playing(obj) == (None, None)  # the evaluated copy of the action is gone
    with pytest.raises(StopIteration) as finished:
        while True:
            next(phases)
    output = finished.value.value.action
    assert obj.animation_data.action == output and output.name == "Walk.footfall"
    if footfall.addon.compat.SLOTTED_ACTIONS:
        assert obj.animation_data.action_slot == output.slots[0]
    bpy.context.evaluated_depsgraph_get()
    assert _playing(obj)[1].name == output.name  # evaluated again once the bake is done
    baked = _keys(footfall, output)
    assert baked.keys() == expected.keys()
    assert max(np.abs(baked[k] - expected[k]).max() for k in baked) == 0.0
    assert action_digest(source) == digest


def test_a_cancelled_long_headless_bake_puts_the_source_action_back(
    empty_file, footfall, walk_scene_module, long_clip_threshold
):
    baking = footfall.addon.baking
    obj, source = _annotated_stairs(footfall, walk_scene_module)
    slot = obj.animation_data.action_slot if footfall.addon.compat.SLOTTED_ACTIONS else None
    actions = set(bpy.data.actions)
    phases = baking.bake_steps(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())
    next(phases), next(phases), next(phases)  # sampled, traced, and now solving
    assert obj.animation_data.action is None
    phases.close()
    assert obj.animation_data.action == source
    if slot is not None:
        assert obj.animation_data.action_slot == slot
    assert set(bpy.data.actions) == actions
    bpy.context.evaluated_depsgraph_get()
    assert _playing(obj)[1].name == source.name


def test_a_rig_sampled_through_the_depsgraph_keeps_its_action(
    empty_file, footfall, walk_scene_module, long_clip_threshold
):
    """A constraint makes the bake step the depsgraph, which needs the action playing."""
    baking = footfall.addon.baking
    obj, source = _annotated_stairs(footfall, walk_scene_module)
    obj.pose.bones["hips"].constraints.new('LIMIT_ROTATION')  # limits nothing: same pose
    phases = baking.bake_steps(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())
    next(phases), next(phases)
    assert obj.animation_data.action == source
    with pytest.raises(StopIteration) as finished:
        while True:
            next(phases)
    assert finished.value.value.report["fk_sampling"].startswith("depsgraph")


def test_keys_refused_while_sampling_leave_the_armature_playing_its_action(
    empty_file, footfall, walk_scene_module
):
    compat = footfall.addon.compat
    obj, source = _annotated_stairs(footfall, walk_scene_module)
    slot = compat.assigned_slot(obj)
    fcurve = next(
        f for f in compat.action_fcurves(source, slot) if f.data_path == 'pose.bones["shin.L"].rotation_quaternion'
    )
    fcurve.keyframe_points[20].co[1] = float("nan")
    bones = ["hips", "thigh.L", "shin.L", "foot.L", "toe.L"]
    with pytest.raises(footfall.addon.core.errors.FootfallError, match="not a number"):
        footfall.addon.sampling.sample_fk(
            bpy.context.scene, obj, bones, bones[1:4], ["hips"], np.arange(1, 60), release_evaluated=True
        )
    assert obj.animation_data.action == source and compat.assigned_slot(obj) == slot
