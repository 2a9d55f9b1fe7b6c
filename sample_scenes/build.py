"""Build a scene spec (``scenes.draw_scene``) in the open Blender file: the armature and its
walk keyed on every frame (quaternions), the character mesh (or none), and the terrain in the
collection "Terrain". Nothing here uses Footfall.

    from sample_scenes import build, scenes
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    built = build.build_scene(scenes.draw_scene(7))
    built.steps["foot.L"]   # [{"strike": .., "plant": .., "roll": .., "lift": ..}, ...]
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Matrix

from . import character, gait as gait_module

TERRAIN_COLLECTION = "Terrain"


@dataclass(frozen=True)
class BuiltScene:
    armature: bpy.types.Object  # "Walker", its action "Walk"
    terrain: bpy.types.Collection  # "Terrain"
    mesh: bpy.types.Object | None  # the skinned character, or None
    design: gait_module.WalkDesign
    description: object  # the terrain's numpy description (``terrain.Profile``, ...)
    steps: dict  # foot bone -> [{"strike", "plant", "roll", "lift"}] (strike, roll optional)
    error: float  # largest distance (m) between Blender's joints and the design (0: not checked)


def _matrix(m) -> np.ndarray:
    return np.array([list(row) for row in m], dtype=float)


def build_armature(rest: dict, name: str = "Walker") -> bpy.types.Object:
    """An armature with the sample's bones, from ``rest`` {bone: (head, tail)} (armature space,
    roll 0: every bone in a plane x = const, so it turns about +X)."""
    scene = bpy.context.scene
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    view_layer = bpy.context.view_layer
    for other in view_layer.objects:
        other.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit = {}
        for bone in gait_module.BONE_ORDER:
            head, tail = rest[bone]
            edit[bone] = data.edit_bones.new(bone)
            edit[bone].head, edit[bone].tail, edit[bone].roll = tuple(head), tuple(tail), 0.0
        for bone, parent in gait_module.PARENTS.items():
            if parent:
                edit[bone].parent = edit[parent]
                edit[bone].use_connect = bone in gait_module.CONNECTED
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"
    return obj


def _rotation_x(angles: np.ndarray) -> np.ndarray:
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros(angles.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2], out[..., 2, 1], out[..., 2, 2] = c, -s, s, c
    return out


def designed_matrices(obj: bpy.types.Object, design: gait_module.WalkDesign, frames) -> dict:
    """The designed armature-space pose matrices {bone: (N, 4, 4)} on ``frames``: each bone
    turned about +X from its rest orientation, its head on the designed joint."""
    joints = design.joints(frames)
    heads = {"hips": joints["hips"]}
    for side in gait_module.SIDES:
        for bone, joint in (("thigh", "hip"), ("shin", "knee"), ("foot", "ankle"), ("toe", "ball")):
            heads[f"{bone}.{side}"] = joints[side][joint]
    rest = {bone: _matrix(obj.data.bones[bone].matrix_local) for bone in gait_module.BONE_ORDER}
    heads["spine"] = heads["hips"] + (rest["spine"][:3, 3] - rest["hips"][:3, 3])
    out = {}
    for bone in gait_module.BONE_ORDER:
        m = np.tile(np.eye(4), (len(frames), 1, 1))
        m[:, :3, :3] = _rotation_x(joints["turn"][bone]) @ rest[bone][:3, :3]
        m[:, :3, 3] = heads[bone]
        out[bone] = m
    return out


def action_fcurves(action):
    """The action's F-curves on every supported Blender (slotted from 4.4, legacy before)."""
    if hasattr(action, "layers") and action.layers:
        return [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags
                for fc in bag.fcurves]
    return list(action.fcurves)


def key_pose(obj: bpy.types.Object, frames: np.ndarray, matrices: dict, action_name: str = "Walk",
             located: frozenset = frozenset()) -> None:
    """Key every bone's quaternion (and the location of the root bones and of ``located``)
    on every frame so that Blender evaluates ``matrices`` {bone: (N, 4, 4) armature space;
    a bone's parent has them too}. The first frame goes in with ``keyframe_insert`` (which
    makes the F-curves the same way on every Blender), the rest in bulk with ``foreach_set``."""
    bones = obj.data.bones
    values = {}
    pose_bones = obj.pose.bones
    for bone, world in matrices.items():
        parent = bones[bone].parent
        rest = _matrix(bones[bone].matrix_local)
        if parent is None:
            basis = np.linalg.inv(rest) @ world
        else:
            relative = np.linalg.inv(_matrix(parent.matrix_local)) @ rest
            basis = np.linalg.inv(relative) @ np.linalg.inv(matrices[parent.name]) @ world
        quats = np.array([Matrix(b[:3, :3].tolist()).to_quaternion() for b in basis])
        flips = np.einsum("ij,ij->i", quats[1:], quats[:-1]) < 0  # one hemisphere: no spins
        quats[1:] *= np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)[:, None]
        values[(f'pose.bones["{bone}"].rotation_quaternion', bone)] = quats
        pose_bones[bone].rotation_quaternion = quats[0]
        pose_bones[bone].keyframe_insert("rotation_quaternion", frame=int(frames[0]), group=bone)
        if parent is None or bone in located:
            values[(f'pose.bones["{bone}"].location', bone)] = basis[:, :3, 3]
            pose_bones[bone].location = basis[0, :3, 3]
            pose_bones[bone].keyframe_insert("location", frame=int(frames[0]), group=bone)
    obj.animation_data.action.name = action_name
    curves = {(fc.data_path, fc.array_index): fc for fc in action_fcurves(obj.animation_data.action)}
    frames = np.asarray(frames, dtype=float)
    for (path, _bone), channel in values.items():
        for index in range(channel.shape[1]):
            points = curves[(path, index)].keyframe_points
            points.add(len(frames) - len(points))
            points.foreach_set("co", np.column_stack([frames, channel[:, index]]).ravel())
            curves[(path, index)].update()


def evaluation_error(obj: bpy.types.Object, frames, matrices: dict) -> float:
    """Largest distance (m) between the joints Blender evaluates and ``matrices``, with the
    bones' axes compared as well (a unit vector off by e counts e)."""
    scene = bpy.context.scene
    error = 0.0
    for index, frame in enumerate(frames):
        scene.frame_set(int(frame))
        for bone, world in matrices.items():
            error = max(error, float(np.abs(_matrix(obj.pose.bones[bone].matrix) - world[index]).max()))
    scene.frame_set(int(frames[0]))
    return error


def build_terrain(description, name: str = TERRAIN_COLLECTION) -> bpy.types.Collection:
    """The description's meshes in a new collection linked to the scene."""
    collection = bpy.data.collections.new(name)
    bpy.context.scene.collection.children.link(collection)
    material = bpy.data.materials.new("Ground")
    material.diffuse_color = (0.6, 0.57, 0.5, 1.0)
    for part in description.meshes():
        mesh = bpy.data.meshes.new(part.name)
        mesh.from_pydata([tuple(map(float, v)) for v in part.vertices], [],
                         [tuple(int(i) for i in face) for face in part.faces])
        mesh.validate()
        mesh.update()
        mesh.materials.append(material)
        collection.objects.link(bpy.data.objects.new(part.name, mesh))
    return collection


def build_scene(spec, *, verify: bool = True) -> BuiltScene:
    """Build ``spec`` (a ``scenes.SceneSpec``) into the current (empty) file: the scene's
    frame range and fps, the armature "Walker" with its action "Walk", the character mesh
    when ``spec.skinned``, and the terrain. ``verify`` checks, frame by frame, that Blender
    evaluates the designed joints (``BuiltScene.error``)."""
    design = spec.design
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = spec.gait.fps, 1.0
    scene.frame_start, scene.frame_end = design.frame_start, design.frame_end
    description = spec.terrain()
    collection = build_terrain(description)
    obj = build_armature(spec.proportions.rest())
    frames = np.arange(design.frame_start, design.frame_end + 1)
    matrices = designed_matrices(obj, design, frames)
    key_pose(obj, frames, matrices)
    mesh = character.add_character(obj, spec.proportions.heel_back, spec.proportions.foot_width) if spec.skinned else None
    error = evaluation_error(obj, frames, matrices) if verify else 0.0
    return BuiltScene(obj, collection, mesh, design, description, design.steps(), error)
