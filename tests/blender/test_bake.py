"""The static-case bake end to end: a flat-ground walk baked over stairs and a 12° slope,
measured on what Blender evaluates from the written keys."""

import json

import numpy as np
import pytest

from harness import action_digest, bpy, ground_height, knee_bends, sole_points_local, sole_world, world_matrices

LEGS = (("thigh.L", "shin.L", "foot.L", "toe.L"), ("thigh.R", "shin.R", "foot.R", "toe.R"))


def _annotate(footfall, scene):
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(scene.armature.animation_data.action, steps)
    scene.armature.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = scene.armature
    return steps


def _measure(scene, steps):
    """Per leg: planted mask, sole clearance, sole points, knee bends over the clip."""
    obj = scene.armature
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    bones = [b for leg in LEGS for b in leg]
    matrices = world_matrices(obj, bones, frames)
    terrain_objects = set(scene.terrain.all_objects)
    out = {}
    for thigh, shin, foot, toe in LEGS:
        sole = sole_world(matrices, sole_points_local(obj, foot, toe))
        ground = ground_height(sole, terrain_objects)
        planted = np.zeros(len(frames), dtype=bool)
        for step in steps[foot]:
            planted |= (frames >= step.plant) & (frames < step.lift)
        out[foot] = {
            "frames": frames,
            "planted": planted,
            "sole": sole,
            "clearance": np.nanmin(sole[..., 2] - ground, axis=1),
            "matrices": {b: matrices[b] for b in (thigh, shin, foot)},
        }
    return out


def _hinge(measured, thigh, shin, foot):
    """The FK's own knee hinge: the bend-plane normal where the FK knee bends most."""
    m = measured["matrices"]
    hip, knee, ankle = (m[b][:, :3, 3] for b in (thigh, shin, foot))
    normal = np.cross(knee - hip, ankle - knee)
    best = np.argmax(np.linalg.norm(normal, axis=1))
    local = np.linalg.solve(m[thigh][best, :3, :3], normal[best])
    world = m[thigh][:, :3, :3] @ local
    return world / np.linalg.norm(world, axis=1, keepdims=True)


@pytest.fixture(params=["stairs", "slope"])
def baked(request, empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene(request.param)
    steps = _annotate(footfall, scene)
    source = scene.armature.animation_data.action
    before = _measure(scene, steps)
    source_state = action_digest(source)
    result = bpy.ops.footfall.bake()
    after = _measure(scene, steps)
    return request.param, scene, steps, source, before, after, result, source_state


def test_planted_soles_meet_the_terrain(baked):
    kind, scene, steps, source, before, after, result, _ = baked
    assert result == {'FINISHED'}
    for foot, fk in before.items():
        planted = fk["planted"]
        # The FK walk is far off the ground over this terrain (which is why we bake)...
        assert np.nanmax(np.abs(fk["clearance"][planted])) > (0.5 if kind == "stairs" else 0.2)
        # ...and the baked feet stand on it within 5 mm, every planted frame.
        clearance = after[foot]["clearance"][planted]
        assert np.all(np.isfinite(clearance)), foot
        assert np.abs(clearance).max() < 0.005, (foot, np.abs(clearance).max())


def test_no_sliding_while_planted(baked):
    after = baked[5]
    for foot, leg in after.items():
        planted = leg["planted"]
        both = planted[1:] & planted[:-1]
        motion = np.linalg.norm(np.diff(leg["sole"][:, :, :2], axis=0), axis=2).max(axis=1)
        assert motion[both].max() < 0.001, (foot, motion[both].max())


def test_knees_bend_forward_and_do_not_pop(baked):
    _, _, _, _, before, after, _, _ = baked
    for thigh, shin, foot, _ in LEGS:
        hinge = _hinge(before[foot], thigh, shin, foot)
        fk = knee_bends(before[foot]["matrices"], thigh, shin, foot, hinge)
        ik = knee_bends(after[foot]["matrices"], thigh, shin, foot, hinge)
        assert ik.min() >= -1e-6, f"{foot} knee bends backwards by {np.degrees(-ik.min()):.2f}°"
        fk_change, ik_change = np.abs(np.diff(fk)).max(), np.abs(np.diff(ik)).max()
        assert ik_change <= 2 * fk_change, (foot, np.degrees(ik_change), np.degrees(fk_change))


def test_slope_plants_follow_the_surface_normal(baked):
    kind, scene, _, _, _, after, _, _ = baked
    if kind != "slope":
        pytest.skip("stairs treads are flat")
    terrain_objects = set(scene.terrain.all_objects)
    on_slope = 0
    for leg in after.values():
        sole = leg["sole"][leg["planted"]]
        heel_to_tip = sole[:, 2] - sole[:, 0]
        run = np.linalg.norm(heel_to_tip[:, :2], axis=1)
        pitch = np.degrees(np.arctan2(heel_to_tip[:, 2], run))
        # The slope starts after a flat run-up: planted feet there stand flat.
        ground = ground_height(sole[:, [0, 2]], terrain_objects)
        surface = np.degrees(np.arctan2(ground[:, 1] - ground[:, 0], run))
        whole_foot_on_one_plane = np.isclose(surface, 0, atol=0.05) | np.isclose(surface, 12, atol=0.05)
        assert np.allclose(pitch[whole_foot_on_one_plane], surface[whole_foot_on_one_plane], atol=0.25)
        on_slope += np.isclose(surface, 12, atol=0.05).sum()
    assert on_slope > 40


def test_result_is_a_new_action_and_the_source_is_kept(baked):
    _, scene, _, source, _, _, _, source_state = baked
    obj = scene.armature
    output = obj.animation_data.action
    assert output.name == f"{source.name}.footfall"
    assert output.footfall.source == source
    assert source.use_fake_user
    # The source action's keys and steps are byte for byte what they were.
    assert action_digest(source) == source_state
    assert [a.name for a in bpy.data.actions].count(output.name) == 1


def test_part_of_the_clip_bakes_and_keeps_the_keys_outside_it(empty_file, footfall, walk_scene_module):
    from bl_ext.footfall_dev.footfall.addon import compat

    scene = walk_scene_module.build_walk_scene("stairs")
    _annotate(footfall, scene)
    obj = scene.armature
    source = obj.animation_data.action
    slot = compat.assigned_slot(obj)

    def keys(action, path):
        curves = {(c.data_path, c.array_index): c for c in compat.action_fcurves(action, compat.matching_slot(action, slot))}
        points = curves[path].keyframe_points
        data = np.empty(len(points) * 6)
        for offset, name in ((0, "co"), (2, "handle_left"), (4, "handle_right")):
            values = np.empty(len(points) * 2)
            points.foreach_get(name, values)
            data[offset::6], data[offset + 1::6] = values[0::2], values[1::2]
        return data.reshape(-1, 6)

    path = ('pose.bones["shin.L"].rotation_quaternion', 1)
    before = keys(source, path)
    assert bpy.ops.footfall.bake(frame_start=50, frame_end=90) == {'FINISHED'}
    after = keys(obj.animation_data.action, path)
    outside = (before[:, 0] < 50) | (before[:, 0] > 90)
    kept = after[(after[:, 0] < 50) | (after[:, 0] > 90)]
    assert np.array_equal(kept[:, :2], before[outside, :2])
    # Auto handles next to the baked range follow their new neighbours; the rest are as they were.
    away = (kept[:, 0] < 49) | (kept[:, 0] > 91)
    assert np.array_equal(kept[away], before[outside][away])
    inside = after[(after[:, 0] >= 50) & (after[:, 0] <= 90)]
    assert inside[:, 0].tolist() == list(range(50, 91))
    assert not np.allclose(inside[:, 1], before[(before[:, 0] >= 50) & (before[:, 0] <= 90), 1])


def test_nla_walk_under_an_action_bakes_what_the_animator_sees(empty_file, footfall, walk_scene_module):
    """The walk in an NLA strip, a small layer on top as the active action: the bake samples
    both through the depsgraph and the baked action replaces the stack on the legs."""
    scene = walk_scene_module.build_walk_scene("stairs", cycles=3)
    obj = scene.armature
    walk = obj.animation_data.action
    track = obj.animation_data.nla_tracks.new()
    strip = track.strips.new("Walk", int(walk.frame_range[0]), walk)
    strip.name = "Walk"
    obj.animation_data.action = None
    obj.pose.bones["spine"].rotation_quaternion = (0.99, 0.1, 0.0, 0.0)
    for frame in (bpy.context.scene.frame_start, bpy.context.scene.frame_end):
        obj.pose.bones["spine"].keyframe_insert("rotation_quaternion", frame=frame)
    layer = obj.animation_data.action
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(layer, steps)
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    report = json.loads(obj.footfall.last_report)
    assert report["fk_sampling"].startswith("depsgraph (NLA tracks")
    after = _measure(scene, steps)
    for foot, leg in after.items():
        assert np.abs(leg["clearance"][leg["planted"]]).max() < 0.005, foot
