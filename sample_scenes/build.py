"""Build a scene spec (``scenes.draw_scene``) in the open Blender file: the armature and its
walk keyed on every frame (quaternions), the character mesh (the extension's sample character,
or none), and the terrain in the collection "Terrain". Nothing here bakes or measures with
Footfall.

    from sample_scenes import build, scenes
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    built = build.build_scene(scenes.draw_scene(7))
    built.steps["foot.L"]   # [{"strike": .., "plant": .., "roll": .., "lift": ..}, ...]
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from footfall.sample import character
from footfall.sample.walk_scene import build_armature, evaluation_error, key_pose

from . import gait as gait_module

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


def _rotation_x(angles: np.ndarray) -> np.ndarray:
    c, s = np.cos(angles), np.sin(angles)
    out = np.zeros(angles.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2], out[..., 2, 1], out[..., 2, 2] = c, -s, s, c
    return out


def turned_matrices(obj: bpy.types.Object, heads: dict, turns: dict) -> dict:
    """Armature-space pose matrices {bone: (N, 4, 4)}: each bone of ``turns`` {bone: (N,)}
    turned about +X by that (radians) from its rest orientation, its head at ``heads``
    {bone: (N, 3)}."""
    out = {}
    for bone, turn in turns.items():
        rest = _matrix(obj.data.bones[bone].matrix_local)
        m = np.tile(np.eye(4), (len(turn), 1, 1))
        m[:, :3, :3] = _rotation_x(turn) @ rest[:3, :3]
        m[:, :3, 3] = heads[bone]
        out[bone] = m
    return out


def designed_heads(design: gait_module.WalkDesign, joints: dict) -> dict:
    """The leg bones' heads {bone: (N, 3)} on the designed joints (``design.joints``)."""
    heads = {}
    for side in gait_module.SIDES:
        for bone, joint in (("thigh", "hip"), ("shin", "knee"), ("foot", "ankle"), ("toe", "ball")):
            heads[f"{bone}.{side}"] = joints[side][joint]
    return heads


def designed_matrices(obj: bpy.types.Object, design: gait_module.WalkDesign, frames) -> dict:
    """The designed armature-space pose matrices {bone: (N, 4, 4)} on ``frames``: each bone
    turned about +X from its rest orientation, its head on the designed joint."""
    joints = design.joints(frames)
    heads = {"hips": joints["hips"], **designed_heads(design, joints)}
    rest = {bone: _matrix(obj.data.bones[bone].matrix_local) for bone in ("hips", "spine")}
    heads["spine"] = heads["hips"] + (rest["spine"][:3, 3] - rest["hips"][:3, 3])
    return turned_matrices(obj, heads, joints["turn"])


def action_fcurves(action):
    """The action's F-curves on every supported Blender (slotted from 4.4, legacy before)."""
    if hasattr(action, "layers") and action.layers:
        return [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags
                for fc in bag.fcurves]
    return list(action.fcurves)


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


def build_scene_and_terrain(spec) -> tuple[object, bpy.types.Collection, np.ndarray]:
    """The scene's frame range and fps for ``spec`` (a ``scenes.SceneSpec``), and its terrain:
    (the terrain's description, its collection, the clip's frames)."""
    design = spec.design
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = spec.gait.fps, 1.0
    scene.frame_start, scene.frame_end = design.frame_start, design.frame_end
    description = spec.terrain()
    return description, build_terrain(description), np.arange(design.frame_start, design.frame_end + 1)


def build_scene(spec, *, verify: bool = True) -> BuiltScene:
    """Build ``spec`` (a ``scenes.SceneSpec``) into the current (empty) file: the scene's
    frame range and fps, the armature "Walker" with its action "Walk", the character mesh
    when ``spec.skinned``, and the terrain. ``verify`` checks, frame by frame, that Blender
    evaluates the designed joints (``BuiltScene.error``)."""
    design = spec.design
    description, collection, frames = build_scene_and_terrain(spec)
    obj = build_armature(spec.proportions.rest())
    matrices = designed_matrices(obj, design, frames)
    key_pose(obj, frames, matrices)
    mesh = character.add_character(obj, spec.proportions.heel_back, spec.proportions.foot_width) if spec.skinned else None
    error = evaluation_error(obj, frames, matrices) if verify else 0.0
    return BuiltScene(obj, collection, mesh, design, description, design.steps(), error)
