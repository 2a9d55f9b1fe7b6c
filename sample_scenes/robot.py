"""A game character built the way Quaternius' RobotExpressive (glTF, CC0) is: feet that are IK
targets, rigid foot parts, a turned and scaled armature object. Nothing here uses Footfall.

- The root bone ``Bone`` has the children ``Body``, ``FootL``, ``FootR``, ``PoleTargetL`` and
  ``PoleTargetR``; ``Body`` has ``Hips`` and the legs ``UpperLegL`` > ``LowerLegL`` (and R).
  The feet are no children of the shins: the clip keys their location and rotation.
- Each foot is two rigid mesh objects parented to its bone (``FootL_1``, the shoe, and
  ``FootL_end``, a toe cap on top of it), not skinned; they have no toe bone.
- The armature object ``RobotArmature`` (its data "Armature") has scale 100 under an empty
  turned 90 degrees about X (a Y-up file): its bones are about a hundredth of their size in
  armature units.

The walk is a :class:`~.scenes.SceneSpec`'s design (:mod:`.gait`) with flat feet until the
lift (a rigid foot does not roll over its ball), carried onto these bones.
"""

from __future__ import annotations

import dataclasses
import math

import bpy
import numpy as np

from . import build, measurement

ARMATURE = "RobotArmature"
SCALE = 100.0
# The robot's bones and the sample rig's (``gait``) whose motion each one has.
_SAMPLE_BONE = {"Body": "hips", "Hips": "spine"}
for _side in "LR":
    _SAMPLE_BONE.update({f"UpperLeg{_side}": f"thigh.{_side}", f"LowerLeg{_side}": f"shin.{_side}",
                         f"Foot{_side}": f"foot.{_side}"})
LEGS = tuple(measurement.Leg(f"UpperLeg{s}", f"LowerLeg{s}", f"Foot{s}", None) for s in "LR")


def rigid_feet(spec):
    """``spec`` with feet that stay flat from the plant to the lift, which comes where the
    heel would have risen: no roll, and no stance knee pushed straight by a heel held down."""
    gait = dataclasses.replace(spec.gait, strike_to_lift=spec.gait.strike_to_roll)
    return dataclasses.replace(spec, gait=gait)


def _world_matrix() -> np.ndarray:
    turn = np.eye(4)
    turn[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # 90 degrees about X: the file's +Y is up
    return turn @ np.diag([SCALE, SCALE, SCALE, 1.0])


def _add_bones(obj, heads_tails: dict, parents: dict) -> None:
    view_layer = bpy.context.view_layer
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit = {}
        for name, (head, tail) in heads_tails.items():
            edit[name] = obj.data.edit_bones.new(name)
            edit[name].head, edit[name].tail, edit[name].roll = tuple(head), tuple(tail), 0.0
        for name, parent in parents.items():
            edit[name].parent = edit[parent]
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"


def _box(name, low, high):
    """A mesh object, an axis-aligned box from ``low`` to ``high`` (world)."""
    corners = [(x, y, z) for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, c)) for c in corners], [], faces)
    mesh.validate()
    part = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(part)
    return part


def _parent_to_bone(part, obj, bone) -> None:
    """Parent ``part`` to ``bone`` keeping where it is (the armature at rest)."""
    world = part.matrix_world.copy()
    part.parent, part.parent_type, part.parent_bone = obj, "BONE", bone
    bpy.context.view_layer.update()
    part.matrix_world = world


def build_robot(spec) -> build.BuiltScene:
    """Build ``spec``'s terrain and its walk on the robot (use :func:`rigid_feet` for a walk
    that suits rigid feet) in the current (empty) file. ``BuiltScene.mesh`` is None: the feet
    are the parts ``Foot{L,R}_1`` and ``Foot{L,R}_end``."""
    design = spec.design
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = spec.gait.fps, 1.0
    scene.frame_start, scene.frame_end = design.frame_start, design.frame_end
    description = spec.terrain()
    collection = build.build_terrain(description)
    frames = np.arange(design.frame_start, design.frame_end + 1)

    # The sample rig's motion, world space (its armature sits at the origin, unturned).
    sample = build.build_armature(spec.proportions.rest(), name="SampleRig")
    motion = build.designed_matrices(sample, design, frames)
    sample_rest = {b.name: np.array(b.matrix_local) for b in sample.data.bones}
    sample_layout = {b.name: (np.array(b.head_local), np.array(b.tail_local)) for b in sample.data.bones}
    sample_data = sample.data
    bpy.data.objects.remove(sample)
    bpy.data.armatures.remove(sample_data)

    holder = bpy.data.objects.new("RobotExpressive", None)
    scene.collection.objects.link(holder)
    holder.rotation_euler = (math.pi / 2, 0.0, 0.0)
    obj = bpy.data.objects.new(ARMATURE, bpy.data.armatures.new("Armature"))
    scene.collection.objects.link(obj)
    obj.parent = holder
    obj.scale = (SCALE,) * 3
    bpy.context.view_layer.update()
    to_armature = np.linalg.inv(_world_matrix())

    def armature_point(world_point):
        return (to_armature @ np.append(world_point, 1.0))[:3]

    layout = {name: tuple(armature_point(p) for p in sample_layout[sample_name])
              for name, sample_name in _SAMPLE_BONE.items()}
    small = 0.002  # armature units: 0.2 m in the world
    layout["Bone"] = (np.zeros(3), np.array([0.0, small, 0.0]))
    parents = {"Body": "Bone", "Hips": "Body"}
    for side in "LR":
        knee = layout[f"LowerLeg{side}"][0]
        layout[f"PoleTarget{side}"] = (knee + [0.0, 0.0, 0.005], knee + [0.0, 0.0, 0.005 + small])
        parents.update({f"UpperLeg{side}": "Body", f"LowerLeg{side}": f"UpperLeg{side}",
                        f"Foot{side}": "Bone", f"PoleTarget{side}": "Bone"})
    _add_bones(obj, layout, parents)

    # Each bone turns in the world as its sample bone does from rest, its head on its joint.
    world = _world_matrix()
    matrices = {}
    for name in layout:
        rest_world = world @ np.array(obj.data.bones[name].matrix_local)
        if name in _SAMPLE_BONE:
            sample_name = _SAMPLE_BONE[name]
            moved = motion[sample_name] @ np.linalg.inv(sample_rest[sample_name]) @ rest_world
        else:
            moved = np.broadcast_to(rest_world, (len(frames), 4, 4))
        matrices[name] = to_armature @ moved
    key_located = frozenset({"Body", "FootL", "FootR"})

    p = spec.proportions
    for side, sign in (("L", 1.0), ("R", -1.0)):
        x = sign * p.hip_half_width
        half = p.foot_width / 2
        heel, tip = p.heel_back, p.tip_ahead  # behind and ahead of the ankle (the walk faces -Y)
        shoe = _box(f"Foot{side}_1", (x - half, -tip, 0.0), (x + half, heel, 0.8 * p.ankle_height))
        cap = _box(f"Foot{side}_end", (x - 0.8 * half, -tip, 0.8 * p.ankle_height),
                   (x + 0.8 * half, -p.ball_ahead, 0.9 * p.ankle_height))
        for part in (shoe, cap):
            _parent_to_bone(part, obj, f"Foot{side}")
    build.key_pose(obj, frames, matrices, located=key_located)
    return build.BuiltScene(obj, collection, None, design, description, design.steps(), 0.0)


def footprint(obj: bpy.types.Object) -> measurement.Footprint:
    """The bottom corners of each shoe part (``Foot{L,R}_1``), fixed in its foot bone's rest
    frame, for :func:`measurement.sample`."""
    world = np.array(obj.matrix_world)
    points = {}
    for leg in LEGS:
        shoe = bpy.data.objects[f"{leg.foot}_1"]
        co = np.array([shoe.matrix_world @ v.co for v in shoe.data.vertices])
        bottom = co[co[:, 2] <= co[:, 2].min() + 1e-6]
        pose = world @ np.array(obj.pose.bones[leg.foot].matrix)
        # (Read with the clip's pose on: the part is where the bone's pose has it.)
        local = np.linalg.inv(pose) @ np.column_stack([bottom, np.ones(len(bottom))]).T
        points[leg.foot] = [(leg.foot, column) for column in local.T]
    return measurement.Footprint(None, {}, points)
