"""Leg discovery for common naming conventions, from names and hierarchy alone, and the sole
from the rest pose and the skinned mesh."""

import numpy as np
import pytest
from mathutils import Matrix

from harness import bpy

CONVENTIONS = {
    "blender": ("thigh.{s}", "shin.{s}", "foot.{s}", "toe.{s}", {"L": "L", "R": "R"}),
    "cmu-bvh": ("{s}UpLeg", "{s}Leg", "{s}Foot", "{s}ToeBase", {"L": "Left", "R": "Right"}),
    "unreal": ("thigh_{s}", "calf_{s}", "foot_{s}", "ball_{s}", {"L": "l", "R": "r"}),
    "left-right": ("{s}Thigh", "{s}Shin", "{s}Foot", "{s}Toe", {"L": "Left", "R": "Right"}),
    "mixamo": ("mixamorig:{s}UpLeg", "mixamorig:{s}Leg", "mixamorig:{s}Foot",
               "mixamorig:{s}ToeBase", {"L": "Left", "R": "Right"}),
}


def _legged_armature(names, facing=-1.0, suffix=None):
    """Hips and two legs, the first at +x; the feet point along ``facing`` * Y. ``suffix``
    is appended to each side's bone names."""
    thigh, shin, foot, toe, sides = names
    suffix = suffix or {"L": "", "R": ""}
    data = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    hips = data.edit_bones.new("Hips")
    hips.head, hips.tail = (0, 0, 1), (0, 0, 1.1)
    for side, x in (("L", 0.1), ("R", -0.1)):
        parent = hips
        f = -facing
        for pattern, head, tail in (
            (thigh, (x, 0, 1), (x, -0.01 * f, 0.55)),
            (shin, (x, -0.01 * f, 0.55), (x, 0, 0.1)),
            (foot, (x, 0, 0.1), (x, -0.12 * f, 0.02)),
            (toe, (x, -0.12 * f, 0.02), (x, -0.18 * f, 0.0)),
        ):
            bone = data.edit_bones.new(pattern.format(s=sides[side]) + suffix[side])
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


MORE_CONVENTIONS = {
    "3dsmax-bvh": ("{s}Hip", "{s}Knee", "{s}Ankle", "{s}Toe", {"L": "Left", "R": "Right"}),
    "unity": ("{s}UpperLeg", "{s}LowerLeg", "{s}Foot", "{s}Toes", {"L": "Left", "R": "Right"}),
    "daz": ("{s}Thigh", "{s}Shin", "{s}Foot", "{s}Toe", {"L": "l", "R": "r"}),
    "biped": ("Bip01 {s} Thigh", "Bip01 {s} Calf", "Bip01 {s} Foot", "Bip01 {s} Toe0",
              {"L": "L", "R": "R"}),
    "gltf-numbered": ("leg_joint_{s}_1", "leg_joint_{s}_2", "leg_joint_{s}_3", "leg_joint_{s}_5",
                      {"L": "L", "R": "R"}),
    "mixamo-fbx": ("mixamorig_{s}UpLeg", "mixamorig_{s}Leg", "mixamorig_{s}Foot",
                   "mixamorig_{s}ToeBase", {"L": "Left", "R": "Right"}),
}


@pytest.mark.parametrize("convention", sorted(MORE_CONVENTIONS))
def test_more_conventions_found(empty_file, footfall, convention):
    names = MORE_CONVENTIONS[convention]
    obj = _legged_armature(names)
    legs = footfall.addon.rig.find_legs(obj.data)
    thigh, shin, foot, toe, sides = names
    assert [(l.side, l.thigh, l.shin, l.foot, l.toe, l.guessed) for l in legs] == [
        (side, thigh.format(s=sides[side]), shin.format(s=sides[side]),
         foot.format(s=sides[side]), toe.format(s=sides[side]), False)
        for side in ("L", "R")
    ]


@pytest.mark.parametrize("facing", [-1.0, 1.0])
def test_side_from_the_rest_pose_when_the_names_do_not_say(empty_file, footfall, facing):
    """Two legs named alike (a duplicated leg: foot, foot.001): the side comes from the rest
    pose, left = up x forward whichever way the character faces, and is marked as guessed."""
    obj = _legged_armature(("thigh", "shin", "foot", "toe", {"L": "", "R": ""}), facing=facing,
                           suffix={"L": "", "R": ".001"})
    legs = footfall.addon.rig.find_legs(obj.data)
    # The first leg is built at +x: the character's left when it faces -Y.
    first_side = "L" if facing < 0 else "R"
    other_side = "R" if first_side == "L" else "L"
    assert [(l.side, l.foot, l.guessed) for l in legs] == sorted(
        [(first_side, "foot", True), (other_side, "foot.001", True)]
    )


def test_several_feet_on_one_side_are_named_in_the_error(empty_file, footfall):
    obj = _legged_armature(CONVENTIONS["blender"])
    data = obj.data
    bpy.ops.object.mode_set(mode='EDIT')
    parent = data.edit_bones["Hips"]
    for name, head, tail in (("LeftUpLeg", (0.2, 0, 1), (0.2, 0, 0.55)),
                             ("LeftLeg", (0.2, 0, 0.55), (0.2, 0, 0.1)),
                             ("LeftFoot", (0.2, 0, 0.1), (0.2, -0.12, 0.02))):
        bone = data.edit_bones.new(name)
        bone.head, bone.tail, bone.parent = head, tail, parent
        parent = bone
    bpy.ops.object.mode_set(mode='OBJECT')
    error = footfall.addon.core.errors.RigError
    with pytest.raises(error, match="foot.L, LeftFoot|LeftFoot, foot.L"):
        footfall.addon.rig.find_legs(data)


def test_constrained_leg_is_refused_unless_muted(empty_file, footfall):
    obj = _legged_armature(CONVENTIONS["blender"])
    rig = footfall.addon.rig
    legs = rig.find_legs(obj.data)
    constraint = obj.pose.bones["shin.L"].constraints.new('IK')
    with pytest.raises(footfall.addon.core.errors.RigError, match="'shin.L'.*constraint 'IK'"):
        rig.rig_rest(obj, legs, 0.0)
    constraint.mute = True
    rig.rig_rest(obj, legs, 0.0)


def _footprint_world(footfall, obj, sole_height=0.0, sole_width=0.0):
    """Rest footprint of the left leg in world space, (3, 3, 3): heel, ball and toe tip rows,
    each at one side, the middle and the other side."""
    rig = footfall.addon.rig
    rest = rig.rig_rest(obj, rig.find_legs(obj.data), sole_height, sole_width=sole_width)
    world = np.array(obj.matrix_world)
    leg = rest.legs[0]
    rest_matrix = {b.name: world @ np.array(b.matrix_local) for b in obj.data.bones}
    return np.array([(rest_matrix[p.bone] @ p.local)[:3] for p in leg.sole]).reshape(3, 3, 3)


def _sole_world(footfall, obj, sole_height=0.0):
    """Rest sole points of the left leg's middle in world space, (3, 3): heel, ball, toe tip."""
    return _footprint_world(footfall, obj, sole_height)[:, 1]


def test_sole_of_a_bare_skeleton(empty_file, footfall):
    """No mesh: the floor is the lowest joint (the toe tip at z = 0), the heel is the ankle
    above it, the tip the toe's tail; Sole Height puts the floor that far below the ankle."""
    obj = _legged_armature(CONVENTIONS["blender"])
    expected = [[0.1, 0, 0], [0.1, -0.12, 0], [0.1, -0.18, 0]]
    np.testing.assert_allclose(_sole_world(footfall, obj), expected, atol=1e-6)
    np.testing.assert_allclose(_sole_world(footfall, obj, 0.12)[:, 2], -0.02, atol=1e-6)
    # Each row as wide as a little over a third of the foot's length, on the floor.
    footprint = _footprint_world(footfall, obj)
    np.testing.assert_allclose(footprint[:, :, 0], [[0.1 - 0.0324, 0.1, 0.1 + 0.0324]] * 3, atol=1e-6)
    np.testing.assert_allclose(footprint[..., 2], 0.0, atol=1e-6)
    np.testing.assert_allclose(footprint[..., 1], [[0.0] * 3, [-0.12] * 3, [-0.18] * 3], atol=1e-6)
    # Sole Width gives every row that width.
    np.testing.assert_allclose(
        _footprint_world(footfall, obj, sole_width=0.1)[:, :, 0], [[0.05, 0.1, 0.15]] * 3, atol=1e-6
    )


def test_sole_with_a_heel_bone_and_a_sideways_toe(empty_file, footfall):
    """A heel bone under the foot (Rigify's heel.02) sets the floor and the heel; a toe bone
    whose tail does not point ahead (glTF joints) gives no toe tip: the sole ends at the ball."""
    obj = _legged_armature(CONVENTIONS["blender"])
    data = obj.data
    bpy.ops.object.mode_set(mode='EDIT')
    for side, x in (("L", 0.1), ("R", -0.1)):
        heel = data.edit_bones.new(f"heel.02.{side}")
        heel.head, heel.tail = (x - 0.04, 0.05, -0.01), (x + 0.04, 0.05, -0.01)
        heel.parent = data.edit_bones[f"foot.{side}"]
        data.edit_bones[f"toe.{side}"].tail = (x + 0.08, -0.12, 0.02)
    bpy.ops.object.mode_set(mode='OBJECT')
    legs = footfall.addon.rig.find_legs(data)
    assert [l.toe for l in legs] == ["toe.L", "toe.R"]
    expected = [[0.1, 0.05, -0.01], [0.1, -0.12, -0.01], [0.1, -0.12, -0.01]]
    np.testing.assert_allclose(_sole_world(footfall, obj), expected, atol=1e-6)
    # The heel bone lies across the heel: it gives the footprint its width.
    np.testing.assert_allclose(_footprint_world(footfall, obj)[:, :, 0], [[0.06, 0.1, 0.14]] * 3, atol=1e-6)


def test_sole_from_the_skinned_mesh_in_world_space(empty_file, footfall):
    """With a mesh the armature deforms, the sole is the plane through the lowest vertex the
    foot and toe move, from their rearmost to their frontmost vertex, horizontal in world
    space even where the armature object is turned (a Y-up rig stood upright)."""
    obj = _legged_armature(CONVENTIONS["blender"])
    # A foot-shaped box around each foot: heel 5 cm behind the ankle, toes 4 cm past the
    # toe bone's tail, 1 cm under the joints; its back half weighted to the foot, its front
    # to the toe, and a shin-weighted slab lower still, which is not the foot's.
    vertices, groups = [], []
    for x in (0.1, -0.1):
        for y, z, bone in ((0.05, -0.01, "foot"), (-0.05, -0.01, "foot"), (-0.22, -0.01, "toe"),
                           (0.05, 0.09, "foot"), (-0.22, 0.04, "toe"), (0.0, -0.05, "shin")):
            vertices.append((x + 0.03, y, z))
            vertices.append((x - 0.03, y, z))
            groups += [(bone, x)] * 2
    mesh = bpy.data.meshes.new("Body")
    mesh.from_pydata(vertices, [], [])
    body = bpy.data.objects.new("Body", mesh)
    bpy.context.scene.collection.objects.link(body)
    body.modifiers.new("Armature", 'ARMATURE').object = obj
    for index, (bone, x) in enumerate(groups):
        name = f"{bone}.{'L' if x > 0 else 'R'}"
        group = body.vertex_groups.get(name) or body.vertex_groups.new(name=name)
        group.add([index], 1.0, 'REPLACE')
    expected = [[0.1, 0.05, -0.01], [0.1, -0.12, -0.01], [0.1, -0.22, -0.01]]
    np.testing.assert_allclose(_sole_world(footfall, obj), expected, atol=1e-6)
    # The outline is the mesh's: 3 cm to either side of each row.
    np.testing.assert_allclose(_footprint_world(footfall, obj)[:, :, 0], [[0.07, 0.1, 0.13]] * 3, atol=1e-6)
    # Sole Height keeps the mesh's heel and toe tip and moves the floor.
    np.testing.assert_allclose(_sole_world(footfall, obj, 0.1)[:, 2], 0.0, atol=1e-6)
    # The same character, its armature laid out Y-up inside an object turned upright.
    turn = Matrix.Rotation(np.radians(90.0), 4, "X")
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    placed = {b.name: (turn.inverted() @ b.matrix, b.length) for b in obj.data.edit_bones}
    for bone in obj.data.edit_bones:
        bone.matrix, bone.length = placed[bone.name]
    bpy.ops.object.mode_set(mode='OBJECT')
    obj.matrix_world = turn
    body.matrix_world = Matrix()  # the mesh stays where it was in the world
    np.testing.assert_allclose(_sole_world(footfall, obj), expected, atol=1e-6)
    np.testing.assert_allclose(_footprint_world(footfall, obj)[:, :, 0], [[0.07, 0.1, 0.13]] * 3, atol=1e-6)
