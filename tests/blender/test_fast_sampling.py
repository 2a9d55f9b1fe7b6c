"""The fast path (FK from the F-curves, in numpy) gives what the depsgraph gives."""

import json

import numpy as np
import pytest

from harness import bpy

BONES = ("hips", "thigh.L", "shin.L", "foot.L", "toe.L", "thigh.R", "shin.R", "foot.R", "toe.R")


def _sparse_keys(obj, rng):
    """Replace the walk with sparse keys of every kind the fast path reads: Bezier with auto
    and free handles, linear and constant segments, Euler and quaternion bones, extrapolation,
    and object-level animation."""
    obj.animation_data.action = None
    obj.pose.bones["thigh.R"].rotation_mode = 'ZXY'
    obj.pose.bones["shin.L"].rotation_mode = 'XYZ'
    for frame in (1, 6, 13, 21, 30):
        for name in BONES:
            pose_bone = obj.pose.bones[name]
            if pose_bone.rotation_mode == 'QUATERNION':
                q = rng.normal(size=4) * [0.3, 0.3, 0.3, 0.3] + [1, 0, 0, 0]
                pose_bone.rotation_quaternion = q / np.linalg.norm(q)
                pose_bone.keyframe_insert("rotation_quaternion", frame=frame)
            else:
                pose_bone.rotation_euler = rng.uniform(-0.6, 0.6, 3)
                pose_bone.keyframe_insert("rotation_euler", frame=frame)
        obj.pose.bones["hips"].location = rng.uniform(-0.3, 0.3, 3)
        obj.pose.bones["hips"].keyframe_insert("location", frame=frame)
        obj.pose.bones["toe.L"].scale = rng.uniform(0.8, 1.2, 3)
        obj.pose.bones["toe.L"].keyframe_insert("scale", frame=frame)
        obj.rotation_euler = (0.0, 0.0, rng.uniform(-1, 1))
        obj.keyframe_insert("rotation_euler", index=2, frame=frame)
        obj.location = rng.uniform(-1, 1, 3)
        obj.keyframe_insert("location", frame=frame)
    # Curves that end inside the sampled frames, so their extrapolation is evaluated too.
    for frame in (8, 14, 19):
        obj.pose.bones["thigh.L"].location = rng.uniform(-0.05, 0.05, 3)
        obj.pose.bones["thigh.L"].keyframe_insert("location", frame=frame)
    from bl_ext.footfall_dev.footfall.addon import compat

    action = obj.animation_data.action
    curves = list(compat.action_fcurves(action, compat.assigned_slot(obj)))
    for index, fcurve in enumerate(curves):
        points = fcurve.keyframe_points
        if index % 5 == 1:
            points[1].interpolation = 'LINEAR'
        if index % 5 == 2:
            points[2].interpolation = 'CONSTANT'
        if index % 5 == 3:
            points[2].handle_right_type = 'FREE'
            points[2].handle_right = (points[2].co[0] + 9.0, points[2].co[1] + 0.5)  # overlapping handle
        if index % 7 == 0:
            fcurve.extrapolation = 'LINEAR'
        if fcurve.data_path.endswith('"thigh.L"].location'):
            fcurve.extrapolation = 'LINEAR'
            # The end keys' own interpolation decides the extrapolation: try each kind.
            points[0].interpolation = ('BEZIER', 'LINEAR', 'CONSTANT')[fcurve.array_index]
            points[-1].interpolation = ('LINEAR', 'CONSTANT', 'BEZIER')[fcurve.array_index]
            points[0].handle_left_type = points[-1].handle_right_type = 'FREE'
            points[0].handle_left = (points[0].co[0] - 2, points[0].co[1] - 0.03)
            points[-1].handle_right = (points[-1].co[0] + 2, points[-1].co[1] + 0.05)
        fcurve.update()


@pytest.fixture
def sparse_walker(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=2)
    _sparse_keys(scene.armature, np.random.default_rng(5))
    return scene.armature


def test_fast_path_matches_the_depsgraph(footfall, sparse_walker):
    sampling = footfall.addon.sampling
    frames = np.arange(-3, 40)  # beyond the keys on both sides: extrapolation too
    assert sampling.fast_path_blockers(sparse_walker, list(BONES)) == []
    rotated = ["thigh.L", "shin.L", "foot.L", "thigh.R", "shin.R", "foot.R"]
    slow, slow_channels = sampling.sample_pose(bpy.context.scene, sparse_walker, list(BONES), rotated, ["hips"], frames)
    fast, fast_channels = sampling.sample_pose_from_curves(
        bpy.context.scene, sparse_walker, list(BONES), rotated, ["hips"], frames
    )
    np.testing.assert_allclose(fast.object_matrix, slow.object_matrix, atol=1e-5)
    for name in BONES:
        np.testing.assert_allclose(fast.pose[name], slow.pose[name], atol=1e-5, err_msg=name)
    for name in rotated:
        np.testing.assert_allclose(fast_channels.rotation[name], slow_channels.rotation[name], atol=1e-5)
        # The basis rotation, Euler and quaternion bones alike (q and -q are the same turn).
        same_turn = np.abs(np.sum(fast.basis_rotation[name] * slow.basis_rotation[name], axis=1))
        np.testing.assert_allclose(same_turn, 1.0, atol=1e-5, err_msg=name)
        for part in ("basis_location", "basis_scale"):
            fast_part, slow_part = getattr(fast, part)[name], getattr(slow, part)[name]
            np.testing.assert_allclose(fast_part, slow_part, atol=1e-5, err_msg=f"{part} {name}")
    # The full basis only of the bones below the turned ones: here the toes (toe.L scaled).
    assert set(fast.basis) == set(slow.basis) == {"toe.L", "toe.R"}
    for name in fast.basis:
        np.testing.assert_allclose(fast.basis[name], slow.basis[name], atol=1e-5, err_msg=name)
    np.testing.assert_allclose(fast_channels.location["hips"], slow_channels.location["hips"], atol=1e-5)
    # A quaternion keyed all zeros turns nothing, as Blender takes it.
    np.testing.assert_array_equal(sampling._basis_rotation(np.zeros((2, 4)), 'QUATERNION', None), [[1, 0, 0, 0]] * 2)


def test_constraints_drivers_and_modifiers_send_the_bake_to_the_depsgraph(footfall, sparse_walker):
    sampling = footfall.addon.sampling
    sparse_walker.pose.bones["shin.L"].constraints.new('COPY_ROTATION')
    from bl_ext.footfall_dev.footfall.addon import compat

    fcurve = next(iter(compat.action_fcurves(sparse_walker.animation_data.action, compat.assigned_slot(sparse_walker))))
    fcurve.modifiers.new('CYCLES')
    blockers = sampling.fast_path_blockers(sparse_walker, list(BONES))
    assert "constraints on 'shin.L'" in blockers
    assert any(b.startswith("F-curve modifiers") for b in blockers)


def test_easing_interpolation_sends_the_bake_to_the_depsgraph_only_where_a_frame_needs_it(footfall, sparse_walker):
    sampling = footfall.addon.sampling
    from bl_ext.footfall_dev.footfall.addon import compat

    fcurve = next(
        f for f in compat.action_fcurves(sparse_walker.animation_data.action, compat.assigned_slot(sparse_walker))
        if f.data_path == 'pose.bones["shin.R"].rotation_quaternion'
    )
    fcurve.keyframe_points[2].interpolation = 'SINE'  # frames 13-21 ease
    fcurve.update()
    on_keys = np.array([1, 6, 13, 21, 30])
    *_, path = sampling.sample_fk(bpy.context.scene, sparse_walker, list(BONES), [], [], on_keys)
    assert path == "f-curves"
    *_, path = sampling.sample_fk(bpy.context.scene, sparse_walker, list(BONES), [], [], np.arange(1, 31))
    assert path == 'depsgraph (easing interpolation on pose.bones["shin.R"].rotation_quaternion)'
    # A headless long bake takes the action off first: it plays again for the depsgraph.
    action, slot = sparse_walker.animation_data.action, compat.assigned_slot(sparse_walker)
    slow, _, path = sampling.sample_fk(
        bpy.context.scene, sparse_walker, list(BONES), [], [], np.arange(1, 31), release_evaluated=True
    )
    assert path.startswith("depsgraph (easing")
    assert sparse_walker.animation_data.action == action and compat.assigned_slot(sparse_walker) == slot
    fk, _ = sampling.sample_pose(bpy.context.scene, sparse_walker, list(BONES), [], [], np.arange(1, 31))
    np.testing.assert_array_equal(slow.pose["toe.R"], fk.pose["toe.R"])  # the animation, not the rest pose


def test_both_paths_bake_the_same_keys(empty_file, footfall, walk_scene_module, monkeypatch):
    from bl_ext.footfall_dev.footfall.addon import compat

    scene = walk_scene_module.build_walk_scene("stairs", cycles=3)
    obj = scene.armature
    footfall.addon.step_storage.write_steps(
        obj.animation_data.action, footfall.addon.core.steps.from_pairs(scene.steps)
    )
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj

    def baked_keys():
        action = obj.animation_data.action
        out = {}
        for fcurve in compat.action_fcurves(action, compat.assigned_slot(obj)):
            co = np.empty(len(fcurve.keyframe_points) * 2)
            fcurve.keyframe_points.foreach_get("co", co)
            out[(fcurve.data_path, fcurve.array_index)] = co
        return out, json.loads(obj.footfall.last_report)["fk_sampling"]

    assert bpy.ops.footfall.bake() == {'FINISHED'}
    fast, fast_path = baked_keys()
    monkeypatch.setattr(footfall.addon.sampling, "fast_path_blockers", lambda *a: ["forced for the test"])
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    slow, slow_path = baked_keys()
    assert fast_path == "f-curves" and slow_path == "depsgraph (forced for the test)"
    assert fast.keys() == slow.keys()
    for channel in fast:
        np.testing.assert_allclose(fast[channel], slow[channel], atol=1e-5, err_msg=str(channel))
