"""Leg discovery for common naming conventions, from names and hierarchy alone."""

import pytest

from harness import bpy

CONVENTIONS = {
    "blender": ("thigh.{s}", "shin.{s}", "foot.{s}", "toe.{s}", {"L": "L", "R": "R"}),
    "cmu-bvh": ("{s}UpLeg", "{s}Leg", "{s}Foot", "{s}ToeBase", {"L": "Left", "R": "Right"}),
    "unreal": ("thigh_{s}", "calf_{s}", "foot_{s}", "ball_{s}", {"L": "l", "R": "r"}),
    "left-right": ("{s}Thigh", "{s}Shin", "{s}Foot", "{s}Toe", {"L": "Left", "R": "Right"}),
    "mixamo": ("mixamorig:{s}UpLeg", "mixamorig:{s}Leg", "mixamorig:{s}Foot",
               "mixamorig:{s}ToeBase", {"L": "Left", "R": "Right"}),
}


def _legged_armature(names):
    thigh, shin, foot, toe, sides = names
    data = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    hips = data.edit_bones.new("Hips")
    hips.head, hips.tail = (0, 0, 1), (0, 0, 1.1)
    for side, x in (("L", 0.1), ("R", -0.1)):
        parent = hips
        for pattern, head, tail in (
            (thigh, (x, 0, 1), (x, -0.01, 0.55)),
            (shin, (x, -0.01, 0.55), (x, 0, 0.1)),
            (foot, (x, 0, 0.1), (x, -0.12, 0.02)),
            (toe, (x, -0.12, 0.02), (x, -0.18, 0.0)),
        ):
            bone = data.edit_bones.new(pattern.format(s=sides[side]))
            bone.head, bone.tail, bone.parent = head, tail, parent
            bone.use_connect = parent is not hips
            parent = bone
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_legs_found_without_manual_mapping(empty_file, footfall, convention):
    names = CONVENTIONS[convention]
    obj = _legged_armature(names)
    legs = footfall.addon.rig.find_legs(obj.data)
    thigh, shin, foot, toe, sides = names
    expected = [
        (side, thigh.format(s=sides[side]), shin.format(s=sides[side]), foot.format(s=sides[side]),
         toe.format(s=sides[side]))
        for side in ("L", "R")
    ]
    assert [(l.side, l.thigh, l.shin, l.foot, l.toe) for l in legs] == expected
    assert footfall.addon.rig.pelvis_of(obj.data, legs) == "Hips"
