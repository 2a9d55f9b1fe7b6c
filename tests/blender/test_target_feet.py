"""A game rig whose feet are IK targets, built like Quaternius' RobotExpressive
(``sample_scenes/robot.py``: feet parented to the root bone, not the shins; rigid foot meshes
parented to the foot bones; the armature object scaled 100 under a turned parent), found,
baked over stairs and measured on what Blender evaluates, within the skinned-rig limits."""

import importlib
import json

import numpy as np
import pytest

from harness import blender_env, bpy, file_state

blender_env.load_sample_scenes()
from sample_scenes import bakes, build, robot, scenes  # noqa: E402

# Skinned-rig limits: planted and inside within 5 mm, sliding at most 1 mm/frame; the knee at
# most 2x FK's own change per frame, never bent the other way.
PLANTED, SLIDING, INSIDE, KNEE = 0.005, 0.001, 0.005, 2.0
STAIRS_UP, STAIRS_UP_AND_DOWN = 3, 8  # seeds of make quality's scenes


@pytest.fixture
def robot_scene(empty_file):
    built = robot.build_robot(robot.rigid_feet(scenes.draw_scene(STAIRS_UP)))
    bpy.context.view_layer.objects.active = built.armature
    return built


def test_its_legs_are_found_through_the_shins_that_end_at_the_feet(footfall, robot_scene):
    obj = robot_scene.armature
    legs = footfall.addon.rig.find_legs(obj.data, obj)
    assert [(leg.side, leg.thigh, leg.shin, leg.foot, leg.toe, leg.guessed) for leg in legs] == [
        ("L", "UpperLegL", "LowerLegL", "FootL", None, False),
        ("R", "UpperLegR", "LowerLegR", "FootR", None, False),
    ]
    assert footfall.addon.rig.pelvis_of(obj.data, legs) == "Body"


@pytest.mark.parametrize("seed", [STAIRS_UP, STAIRS_UP_AND_DOWN], ids=["stairs up", "stairs up and down"])
def test_it_bakes_over_stairs_within_the_skinned_limits(footfall, seed):
    measured = bakes.bake_robot(footfall, seed)
    numbers = measured.numbers
    print(measured.spec.label(), {k: v for k, v in numbers.items() if k != "feet"})
    assert numbers["planted_error_m"] <= PLANTED
    assert numbers["sliding_m"] <= SLIDING
    assert numbers["swing_penetration_m"] <= INSIDE and numbers["contact_penetration_m"] <= INSIDE
    assert numbers["knee_ratio"] <= KNEE and numbers["flips"] == 0
    obj = bpy.data.objects[robot.ARMATURE]
    baked = obj.animation_data.action
    assert baked.name == "Walk.footfall"
    frames = range(measured.spec.frame_start, measured.spec.frame_end + 1)

    def locations(action, foot):
        curves = sorted((fc for fc in build.action_fcurves(action) if fc.data_path == f'pose.bones["{foot}"].location'),
                        key=lambda fc: fc.array_index)
        return np.array([[fc.evaluate(frame) for fc in curves] for frame in frames])

    for foot in ("FootL", "FootR"):
        # The bake moved the feet onto the stairs (keys in armature units, a hundredth of a
        # metre), and the source action still walks on the flat.
        moved = np.linalg.norm(locations(baked, foot) - locations(baked.footfall.source, foot), axis=1)
        assert moved.max() * robot.SCALE > 0.1, foot
    # The saved file counts the keys the bake wrote, the feet's location keys among them.
    bake_keys = json.loads(obj.footfall.last_report)["keys"]
    measure = importlib.import_module(footfall.addon.__name__ + ".measure")  # as `footfall report` does
    file_keys = measure.measure(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())["keys"]
    assert (file_keys["before"], file_keys["after"]) == (bake_keys["before"], bake_keys["after"])


def test_a_foot_that_does_not_start_where_a_shin_ends_is_named_with_the_reason(footfall, robot_scene):
    obj = robot_scene.armature
    bpy.ops.object.mode_set(mode='EDIT')
    foot = obj.data.edit_bones["FootL"]
    shift = np.array([0.0, 0.0, 0.1 / robot.SCALE])  # 10 cm ahead of the shin's end
    foot.head, foot.tail = tuple(np.array(foot.head) + shift), tuple(np.array(foot.tail) + shift)
    bpy.ops.object.mode_set(mode='OBJECT')
    before = file_state()
    # Found by name, the left leg is missing: the message names the object, not its data.
    with pytest.raises(RuntimeError, match="RobotArmature"):
        bpy.ops.footfall.bake()
    assert file_state() == before
    legs = obj.footfall.legs
    legs.clear()
    for side in "LR":
        item = legs.add()
        item.thigh, item.shin, item.foot = f"UpperLeg{side}", f"LowerLeg{side}", f"Foot{side}"
    before = file_state()
    with pytest.raises(RuntimeError, match=(
        r"Bone 'FootL' is not a child of 'LowerLegL' \(its parent is 'Bone'\) and its head lies "
        r"1\d% of the leg's length from the shin's end")):
        bpy.ops.footfall.bake()
    assert file_state() == before
