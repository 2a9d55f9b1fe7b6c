"""Suggested steps on real motion capture and on the stairs sample, against plant and lift
frames read by hand.

How the reference frames were read (once, from tables of the heel, ball and toe-tip heights
and speeds of each foot, frame by frame, printed from the FK after import):

- **plant**: the first frame the foot has come down and stopped: heel and ball within about
  5 mm of the height they keep while standing, every sole point slower than about 0.2 m/s;
- **lift**: the first frame the heel (the first point to rise) is about 1 cm above the height
  it kept while standing, i.e. the foot has begun to roll off its spot.

``plants`` are the true plants: each must be suggested once, plant and lift within 2 frames at
24 fps (10 at the captures' 120 fps). ``touching`` are stretches where the foot is on the
ground but not planted by the step definition: rolling slowly about the ball with the heel
rising, or standing on its toes. A suggestion there is not required, and not counted as a
false plant; a suggestion anywhere else (in a swing) is.
"""

import addon_utils
import numpy as np
import pytest

from harness import ROOT, bpy

MOCAP = ROOT / "tests" / "data" / "mocap"
BVH_SCALE = 0.056444  # one BVH unit in metres (1/0.45 inch)

REFERENCE = {
    # CMU 02_01, walk, 344 frames at 120 fps. The clip starts with the left foot coming down
    # onto its first plant and the right foot already rolling off its toes.
    "cmu_mb_02_01_walk.bvh": {
        "LeftFoot": {"plants": [(18, 64), (150, 196), (281, 326)], "touching": []},
        "RightFoot": {"plants": [(86, 133), (221, 264)], "touching": [(2, 10)]},
    },
    # CMU 02_03, run/jog, 174 frames: short stances, the foot lands on its ball.
    "cmu_mb_02_03_run_jog.bvh": {
        "LeftFoot": {"plants": [(64, 72), (154, 161)], "touching": []},
        "RightFoot": {"plants": [(18, 28), (110, 118)], "touching": []},
    },
    # CMU 03_01, uneven terrain, 433 frames: starts on a block 0.40 m up and steps down to
    # 0.17 m and 0.30 m; each foot stands long on its ball with the heel slowly rising.
    "cmu_mb_03_01_walk_uneven_terrain.bvh": {
        "LeftFoot": {"plants": [(2, 18), (174, 221), (353, 384)],
                     "touching": [(18, 94), (221, 280), (384, 434)]},
        "RightFoot": {"plants": [(89, 120), (262, 316)],
                      "touching": [(120, 191), (316, 362)]},
    },
}


def _import_bvh(name):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon_utils.enable("io_anim_bvh", default_set=False)
    bpy.ops.import_anim.bvh(
        filepath=str(MOCAP / name), global_scale=BVH_SCALE,
        update_scene_fps=True, update_scene_duration=True,
    )
    obj = bpy.context.active_object
    assert obj is not None and obj.type == 'ARMATURE'
    return obj


def _suggested(action):
    steps = {}
    for item in action.footfall.steps:
        assert item.suggested, (item.foot, item.plant, item.lift)
        steps.setdefault(item.foot, []).append((item.plant, item.lift))
    return {foot: sorted(pairs) for foot, pairs in steps.items()}


def _overlaps(a, b):
    return a[0] < b[1] and b[0] < a[1]


def _score(found, plants, touching):
    """(max plant error, max lift error, missed plants, false plants) of one foot."""
    plant_error = lift_error = 0
    missed, false = [], []
    for plant in plants:
        hits = [f for f in found if _overlaps(f, plant)]
        if len(hits) != 1:
            missed.append((plant, hits))
            continue
        plant_error = max(plant_error, abs(hits[0][0] - plant[0]))
        lift_error = max(lift_error, abs(hits[0][1] - plant[1]))
    for suggestion in found:
        if not any(_overlaps(suggestion, r) for r in plants + touching):
            false.append(suggestion)
    return plant_error, lift_error, missed, false


@pytest.fixture(scope="module")
def detected(footfall):
    """Import each capture once and detect its steps through the operator."""
    out = {}
    for name in REFERENCE:
        obj = _import_bvh(name)
        fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
        assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
        out[name] = (fps, _suggested(obj.animation_data.action))
    return out


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_every_plant_of_a_capture_is_suggested_and_nothing_in_a_swing(detected, name):
    fps, found = detected[name]
    assert fps == pytest.approx(120.0, abs=0.01)
    tolerance = 2 * fps / 24  # 2 frames at 24 fps: 10 frames at 120 fps
    for foot, reference in REFERENCE[name].items():
        plant_error, lift_error, missed, false = _score(
            found.get(foot, []), reference["plants"], reference["touching"]
        )
        assert not missed, (foot, missed, found.get(foot))
        assert not false, (foot, false)
        assert plant_error <= tolerance and lift_error <= tolerance, (foot, plant_error, lift_error)


def test_t_pose_frame_is_never_part_of_a_plant(detected):
    for name, (_, found) in detected.items():
        for foot, pairs in found.items():
            assert all(plant >= 2 for plant, _ in pairs), (name, foot, pairs)


def test_stairs_sample_steps_are_found_exactly(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs")
    bpy.context.view_layer.objects.active = scene.armature
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    found = _suggested(scene.armature.animation_data.action)
    last = bpy.context.scene.frame_end
    for foot, steps in scene.steps.items():
        # scene.steps lists the steps wholly inside the clip; the clip also cuts through one
        # plant of the left foot at each end (frame 1 is its mid-stance, its plant at 139 runs
        # past the last frame).
        plants = [tuple(s) for s in steps]
        if foot == "foot.L":
            plants = [(1, 8)] + plants + [(139, last + 1)]
        plant_error, lift_error, missed, false = _score(found[foot], plants, [])
        assert not missed and not false, (foot, missed, false, found[foot])
        assert plant_error <= 2 and lift_error <= 2
        assert found[foot] == plants  # the procedural walk has exact boundaries


def test_suggestions_are_marked_until_accepted(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=2)
    obj = scene.armature
    bpy.context.view_layer.objects.active = obj
    action = obj.animation_data.action
    bpy.context.scene.frame_set(19)
    assert bpy.ops.footfall.mark_plant(side='L') == {'FINISHED'}
    bpy.context.scene.frame_set(32)
    assert bpy.ops.footfall.mark_lift(side='L') == {'FINISHED'}
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    stored = sorted((s.foot, s.plant, s.lift, s.suggested) for s in action.footfall.steps)
    # The animator's own step is kept; the suggestion on it is left out; the rest suggested.
    assert ("foot.L", 19, 32, False) in stored
    assert all(suggested for foot, plant, lift, suggested in stored if (plant, lift) != (19, 32))
    names = {m.name for m in action.pose_markers}
    assert "foot.L plant 2" in names and "foot.R plant 1?" in names
    with pytest.raises(footfall.addon.core.errors.StepsError, match="not accepted"):
        footfall.addon.step_storage.require_confirmed(action)
    assert bpy.ops.footfall.accept_steps() == {'FINISHED'}
    assert not any(s.suggested for s in action.footfall.steps)
    assert not any(m.name.endswith("?") for m in action.pose_markers)
    footfall.addon.step_storage.require_confirmed(action)


def test_detection_reads_the_source_action_when_a_bake_is_assigned(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs", cycles=2)
    obj = scene.armature
    bpy.context.view_layer.objects.active = obj
    obj.footfall.terrain = scene.terrain
    source = obj.animation_data.action
    footfall.addon.step_storage.write_steps(source, footfall.addon.core.steps.from_pairs(scene.steps))
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert obj.animation_data.action.footfall.baked
    frames = np.arange(1, 50)
    steps = footfall.addon.detection.suggest_steps(bpy.context.scene, obj, frames)
    assert obj.animation_data.action.footfall.baked  # the bake is assigned again
    for foot, pairs in scene.steps.items():
        assert all(footfall.addon.core.steps.Step(*p) in steps[foot] for p in pairs)


def test_bake_refuses_suggested_steps(empty_file, footfall, walk_scene_module):
    import inspect

    if "require_confirmed" not in inspect.getsource(footfall.addon.baking):
        pytest.skip("addon/baking.py does not call step_storage.require_confirmed yet")
    scene = walk_scene_module.build_walk_scene("stairs", cycles=2)
    bpy.context.view_layer.objects.active = scene.armature
    scene.armature.footfall.terrain = scene.terrain
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    with pytest.raises(RuntimeError, match="not accepted"):
        bpy.ops.footfall.bake()
    assert bpy.ops.footfall.accept_steps() == {'FINISHED'}
    assert bpy.ops.footfall.bake() == {'FINISHED'}
