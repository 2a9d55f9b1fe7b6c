"""Shared set-up for the Blender tests: the bpy wheel with its own user folder, paths, and
the sample scene builder."""

import hashlib
import importlib.util
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


# tests/conftest.py has loaded it (for the package ``footfall``): one instance, one private folder.
blender_env = sys.modules.get("footfall_blender_env") or _load("footfall_blender_env", ROOT / "tools" / "blender_env.py")
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="footfall-tests-"))
bpy = pytest.importorskip("bpy")
from mathutils import Vector  # noqa: E402  (importable only once bpy is)


CLI = ROOT / "tools" / "footfall_cli.py"


def run_cli(*argv, env=None, timeout=300, python=(sys.executable,)):
    """``tools/footfall_cli.py ARGV`` in its own process, as a user runs it."""
    return subprocess.run(
        [*python, str(CLI), *map(str, argv)], capture_output=True, text=True, timeout=timeout,
        env=env, stdin=subprocess.DEVNULL,
    )


def not_footfalls(text: str) -> list[str]:
    """The lines of ``text`` that are not Footfall's own (``footfall: ...``)."""
    return [line for line in text.splitlines() if not line.startswith("footfall: ")]


def load_tool(name):
    """``tools/<name>.py`` as the tools import each other, with this process's ``blender_env``."""
    sys.modules.setdefault("blender_env", blender_env)
    return sys.modules.get(name) or _load(name, ROOT / "tools" / f"{name}.py")


def load_walk_scene():
    """The sample walk's builder (the extension's ``sample/walk_scene.py``), from this tree."""
    blender_env.source_package()
    return importlib.import_module("footfall.sample.walk_scene")


def save_walk(footfall, module, path, terrain="stairs", cycles=2, shift=0, compress=False):
    """A new file holding the sample walk (``module``: the scene builder) with its steps stored
    on the action and its terrain set, saved as ``path``; with ``shift``, its keys and steps
    that many frames earlier. Returns the built scene."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = module.build_walk_scene(terrain, cycles=cycles)
    action = scene.armature.animation_data.action
    if shift:
        compat = footfall.addon.compat
        for fcurve in compat.action_fcurves(action, compat.assigned_slot(scene.armature)):
            for key in fcurve.keyframe_points:
                for point in (key.co, key.handle_left, key.handle_right):
                    point.x -= shift
    pairs = {foot: [(plant - shift, lift - shift) for plant, lift in steps]
             for foot, steps in scene.steps.items()}
    footfall.addon.step_storage.write_steps(action, footfall.addon.core.steps.from_pairs(pairs))
    scene.armature.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = scene.armature
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=compress)
    pathlib.Path(f"{path}1").unlink(missing_ok=True)  # Blender's backup of a second save
    return scene


def annotated_walk(footfall, walk_scene_module, terrain="stairs", cycles=3):
    """The sample walk over ``terrain`` as an animator leaves it ready to bake: its steps stored
    on its action, its terrain set, the armature active. Returns the armature."""
    scene = walk_scene_module.build_walk_scene(terrain, cycles=cycles)
    obj = scene.armature
    footfall.addon.step_storage.write_steps(
        obj.animation_data.action, footfall.addon.core.steps.from_pairs(scene.steps)
    )
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    return obj


# --- Measuring baked animation, independently of Footfall's own code ----------------------

def world_matrices(obj, bones, frames):
    """World matrices ``{bone: (N, 4, 4)}`` as Blender evaluates them on each frame."""
    scene = bpy.context.scene
    out = {name: np.empty((len(frames), 4, 4)) for name in bones}
    for index, frame in enumerate(frames):
        scene.frame_set(int(frame))
        world = np.array(obj.matrix_world)
        for name in bones:
            out[name][index] = world @ np.array(obj.pose.bones[name].matrix)
    return out


def sole_points_local(obj, foot, toe):
    """Heel, ball and toe tip in their bones' rest frames (the rest pose's floor plane)."""
    bones = obj.data.bones
    foot_bone, toe_bone = bones[foot], bones[toe]
    ankle, ball, tip = (np.array(v) for v in (foot_bone.head_local, foot_bone.tail_local, toe_bone.tail_local))
    floor = min(ball[2], tip[2])

    def local(point, bone):
        return np.linalg.inv(np.array(bone.matrix_local)) @ np.array([point[0], point[1], floor, 1.0])

    return [(foot, local(ankle, foot_bone)), (foot, local(ball, foot_bone)), (toe, local(tip, toe_bone))]


def sole_world(matrices, sole):
    """World sole points ``(N, P, 3)``."""
    return np.stack([(matrices[bone] @ point)[:, :3] for bone, point in sole], axis=1)


def ground_height(points, terrain_objects):
    """Terrain height under each point (scene ray cast from high above), NaN where none."""
    scene = bpy.context.scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    flat = points.reshape(-1, 3)
    heights = np.full(len(flat), np.nan)
    for index, (x, y, _) in enumerate(flat):
        origin = Vector((x, y, 50.0))
        while True:
            hit, location, _, _, obj, _ = scene.ray_cast(depsgraph, origin, Vector((0, 0, -1)), distance=200)
            if not hit:
                break
            if obj in terrain_objects:
                heights[index] = location.z
                break
            origin = location - Vector((0, 0, 1e-4))
    return heights.reshape(points.shape[:-1])


def knee_bends(matrices, thigh, shin, foot, hinge):
    """Signed knee bend (radians) about ``hinge`` (N,3), from joint positions."""
    hip, knee, ankle = (matrices[b][:, :3, 3] for b in (thigh, shin, foot))
    upper, lower = knee - hip, ankle - knee
    return np.arctan2(np.einsum("ij,ij->i", np.cross(upper, lower), hinge), np.einsum("ij,ij->i", upper, lower))


def action_digest(action):
    """A digest of an action's keys (every slot) and stored steps."""
    from bl_ext.footfall_dev.footfall.addon import compat

    digest = hashlib.sha256(action.name.encode())
    slots = list(action.slots) if compat.SLOTTED_ACTIONS else [None]
    for slot in slots:
        for fcurve in compat.action_fcurves(action, slot):
            co = np.empty(len(fcurve.keyframe_points) * 2)
            fcurve.keyframe_points.foreach_get("co", co)
            digest.update(f"{fcurve.data_path}[{fcurve.array_index}]".encode())
            digest.update(co.tobytes())
    for step in action.footfall.steps:
        digest.update(f"{step.foot}:{step.plant}-{step.lift}".encode())
    return digest.hexdigest()


def file_state():
    """A digest of every action's keys and every object's assigned action and settings: what a
    failed bake must leave exactly as it was."""
    from bl_ext.footfall_dev.footfall.addon import compat

    digest = hashlib.sha256()
    for action in sorted(bpy.data.actions, key=lambda a: a.name):
        digest.update(action_digest(action).encode())
    for obj in sorted(bpy.data.objects, key=lambda o: o.name):
        data = obj.animation_data
        assigned = data.action.name if data and data.action else None
        slot = compat.assigned_slot(obj)
        digest.update(f"{obj.name}:{assigned}:{slot.identifier if slot else None}".encode())
        if obj.type == 'ARMATURE':
            digest.update(obj.footfall.last_report.encode())
    scene = bpy.context.scene
    digest.update(f"frame {scene.frame_current}".encode())
    digest.update(" ".join(f"{a.name}:{a.use_fake_user}" for a in bpy.data.actions).encode())
    digest.update(f"{len(bpy.data.objects)} {len(bpy.data.collections)}".encode())
    return digest.hexdigest()
