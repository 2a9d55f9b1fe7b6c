"""Rigify's human metarig walking a designed gait (:mod:`.gait`) over a scene's terrain.

Rigify runs in a Blender of its own (:func:`write_rigs`): once it has been enabled, the 4.2
bpy wheel crashes as the interpreter exits, even with Rigify disabled again. That Blender
writes the rigs into a file, and leaves without its exit handlers; the walk is keyed on the
metarig appended from there (:func:`append_rig`).

The metarig's legs lie in the planes x = +-0.098 m, as the design's do, and its sole is the
rest floor z = 0 (``heel.02`` lies on it; its toe bone is level, 1.7 cm above it). The walk
is designed for the metarig's own proportions (:func:`proportions`) and keyed as turns about
+X from its rest pose, with ``spine`` (the metarig's pelvis bone) carried on the designed hip
path.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import bpy
import numpy as np
from footfall.sample.walk_scene import evaluation_error, key_pose

from . import build, gait as gait_module

METARIG = "HumanMetarig"
GENERATED = "GeneratedRig"  # generated from the basic human metarig (the same legs)
PELVIS = "spine"

_RIGS_SCRIPT = f"""
import os, sys
import bpy
import addon_utils
addon_utils.enable("rigify", default_set=True)
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
bpy.ops.object.armature_human_metarig_add()
bpy.context.active_object.name = "{METARIG}"
bpy.ops.object.armature_basic_human_metarig_add()
bpy.ops.pose.rigify_generate()
bpy.context.active_object.name = "{GENERATED}"
for text in list(bpy.data.texts):  # the generated rig's UI script: nothing to run here
    bpy.data.texts.remove(text)
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
sys.stdout.flush()
os._exit(0)
"""


def write_rigs(path: pathlib.Path, timeout: float = 300) -> None:
    """Write a .blend at ``path`` with the human metarig (``METARIG``) and a rig generated from
    the basic human metarig (``GENERATED``; generated in 0.1 s, not 5 s), in a Python of this
    Blender's own, with its user folder beside ``path``."""
    script = path.with_name("make_rigs.py")
    script.write_text(_RIGS_SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(path.parent / "user"))
    done = subprocess.run([sys.executable, str(script), str(path)], env=env, capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0 or not path.exists():
        raise RuntimeError(f"Rigify could not write its rigs: {done.stdout}{done.stderr}")


def append_rig(path: pathlib.Path, name: str = METARIG) -> bpy.types.Object:
    """Object ``name`` appended from ``path`` into the open file, active; returns it."""
    with bpy.data.libraries.load(str(path), link=False) as (_, target):
        target.objects = [name]
    obj = target.objects[0]
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    return obj


def _rest(obj):
    return {bone.name: (np.array(bone.head_local), np.array(bone.tail_local)) for bone in obj.data.bones}


def proportions(obj: bpy.types.Object) -> gait_module.Proportions:
    """The metarig's legs as :class:`gait.Proportions` (its left side; the sole at z = 0, the
    heel at ``heel.02``, the foot as wide as ``heel.02`` is long)."""
    rest = _rest(obj)
    hip, knee = rest["thigh.L"]
    ankle, ball = rest["foot.L"]
    tip = rest["toe.L"][1]
    heel = rest["heel.02.L"]
    heel_back = heel[0][1] - ankle[1]  # -Y is forward
    return gait_module.Proportions(
        thigh=float(np.linalg.norm(knee - hip)), shin=float(np.linalg.norm(ankle - knee)),
        hip_half_width=float(hip[0]), ankle_height=float(ankle[2]), ball_height=float(ball[2]),
        heel_back=float(heel_back), ball_ahead=float(ankle[1] - ball[1]),
        foot_length=float(heel_back + ankle[1] - tip[1]),
        foot_width=float(np.linalg.norm(heel[1] - heel[0])),
        pelvis_up=float(rest[PELVIS][0][2] - hip[2]), torso=float(rest["spine.003"][1][2] - rest[PELVIS][0][2]),
    )


def _angle_yz(vector):
    """The angle of (N, 3) vectors about +X, in the Y-Z plane."""
    return np.arctan2(vector[..., 2], vector[..., 1])


def key_walk(obj: bpy.types.Object, design: gait_module.WalkDesign, frames: np.ndarray) -> dict:
    """Key the designed walk on the metarig's legs and ``spine`` on ``frames`` (quaternions, and
    the spine's location); returns the keyed armature-space matrices {bone: (N, 4, 4)}.

    Thigh, shin and foot aim from the designed joint to the next; the toe turns from its rest
    as the design's toe does from the design's rest (both level on the ground at rest).
    """
    rest = _rest(obj)
    joints = design.joints(frames)
    heads = build.designed_heads(design, joints)
    hip_rest = rest["thigh.L"][0]
    heads[PELVIS] = joints["L"]["hip"] + (rest[PELVIS][0] - hip_rest)
    turns = {PELVIS: np.zeros(len(frames))}
    for side in gait_module.SIDES:
        ends = {"thigh": ("hip", "knee"), "shin": ("knee", "ankle"), "foot": ("ankle", "ball")}
        for bone, (head, tail) in ends.items():
            name = f"{bone}.{side}"
            now = _angle_yz(joints[side][tail] - joints[side][head])
            turns[name] = now - _angle_yz(rest[name][1] - rest[name][0])
        turns[f"toe.{side}"] = joints["turn"][f"toe.{side}"]
    for name in turns:
        obj.pose.bones[name].rotation_mode = "QUATERNION"
    matrices = build.turned_matrices(obj, heads, turns)
    key_pose(obj, frames, matrices)
    return matrices


def build_scene(spec, obj: bpy.types.Object, *, verify: bool = True) -> build.BuiltScene:
    """Build ``spec`` (a ``scenes.SceneSpec`` designed for the :func:`proportions` of ``obj``,
    the metarig in the open file) there: the scene's frame range and fps, the walk keyed as
    ``obj``'s action "Walk", and the terrain. ``verify`` checks, frame by frame, that Blender
    evaluates the keyed joints (``BuiltScene.error``)."""
    description, collection, frames = build.build_scene_and_terrain(spec)
    matrices = key_walk(obj, spec.design, frames)
    error = evaluation_error(obj, frames, matrices) if verify else 0.0
    return build.BuiltScene(obj, collection, None, spec.design, description, spec.design.steps(), error)
