"""A generated scene baked by Footfall and measured (by :mod:`.measurement`, no Footfall code):
what ``make quality`` runs for each seed, each fixed scene and each motion capture clip, and
the tests keep a handful of."""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass

import bpy
import numpy as np

from . import build, measurement, metarig, robot, scenes


@dataclass(frozen=True)
class MeasuredBake:
    spec: scenes.SceneSpec
    fk: measurement.Sample
    baked: measurement.Sample
    numbers: dict


def bake_steps(footfall, obj: bpy.types.Object, steps: dict, terrain: bpy.types.Collection, frames) -> None:
    """Store ``steps`` ({foot: [{"strike"?, "plant", "roll"?, "lift"}]}, the whole heel-toe
    cycle) on ``obj``'s action and bake ``frames`` onto ``terrain`` with ``bpy.ops.footfall.bake``."""
    core_steps = footfall.addon.core.steps
    stored = {foot: [core_steps.Step(**step) for step in foot_steps] for foot, foot_steps in steps.items()}
    footfall.addon.step_storage.write_steps(obj.animation_data.action, core_steps.from_steps(stored))
    obj.footfall.terrain = terrain
    bpy.context.view_layer.objects.active = obj
    result = bpy.ops.footfall.bake(frame_start=int(frames[0]), frame_end=int(frames[-1]))
    if result != {'FINISHED'}:
        raise RuntimeError(f"bake returned {result}")


def bake_spec(footfall, spec: scenes.SceneSpec) -> MeasuredBake:
    """Build, bake and measure ``spec`` on the sample rig (skinned or bones only) in a new file."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    built = build.build_scene(spec, verify=False)
    legs = measurement.SAMPLE_LEGS
    if built.mesh is not None:
        footprint = measurement.footprint_from_mesh(built.mesh, legs)
    else:
        footprint = measurement.footprint_from_bones(
            built.armature, legs, spec.proportions.heel_back, spec.proportions.foot_width)
        # Bones alone do not say how long and wide the foot is: its settings do, as for any
        # character without a mesh.
        built.armature.footfall.heel_length = spec.proportions.heel_back
        built.armature.footfall.sole_width = spec.proportions.foot_width
    return _bake_built(footfall, spec, built, legs, footprint, "hips", built.steps)


def bake_scene(footfall, seed: int) -> MeasuredBake:
    """Draw, build, bake and measure the scene of ``seed`` in a new file."""
    return bake_spec(footfall, scenes.draw_scene(seed))


def bake_robot(footfall, seed: int) -> MeasuredBake:
    """The scene of ``seed`` walked by the IK-target-feet robot (:mod:`.robot`, flat feet to
    the lift), baked and measured, in a new file."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    spec = robot.rigid_feet(scenes.draw_scene(seed))
    built = robot.build_robot(spec)
    steps = {leg.foot: built.steps[f"foot.{leg.foot[-1]}"] for leg in robot.LEGS}
    return _bake_built(footfall, spec, built, robot.LEGS, robot.footprint(built.armature), "Body", steps)


def bake_metarig(footfall, name: str, rig_file: pathlib.Path) -> MeasuredBake:
    """The scene of ``scenes.ISSUE_TABLE[name]`` walked by the metarig of ``rig_file``
    (:func:`metarig.write_rigs`), built, baked and measured in a new file. Its footprint is
    what its bones give Footfall (heel at ``heel.02``, as wide as it, on the floor z = 0)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    obj = metarig.append_rig(rig_file)
    spec = scenes.table_scene(name, metarig.proportions(obj))
    built = metarig.build_scene(spec, obj, verify=False)
    p, legs = spec.proportions, measurement.SAMPLE_LEGS
    footprint = measurement.footprint_from_bones(built.armature, legs, p.heel_back, p.foot_width, floor=0.0)
    return _bake_built(footfall, spec, built, legs, footprint, metarig.PELVIS, built.steps)


def bake_table_row(footfall, name: str, rig_file: pathlib.Path | None = None) -> MeasuredBake:
    """The scene of ``scenes.ISSUE_TABLE[name]`` built, baked and measured in a new file;
    ``rig_file`` holds the metarig for its metarig row."""
    if scenes.ISSUE_TABLE[name].rig == "metarig":
        return bake_metarig(footfall, name, rig_file)
    return bake_spec(footfall, scenes.table_scene(name))


def _bake_built(footfall, spec, built, legs, footprint, pelvis: str, steps: dict) -> MeasuredBake:
    """Sample the built scene's FK, bake it with ``steps`` and measure both; ``pelvis``: the
    bone whose acceleration is measured."""
    frames = np.arange(spec.frame_start, spec.frame_end + 1)
    fk = measurement.sample(built.armature, legs, footprint, frames, pelvis)
    bake_steps(footfall, built.armature, steps, built.terrain, frames)
    baked = measurement.sample(built.armature, legs, footprint, frames, pelvis)
    return MeasuredBake(spec, fk, baked, measurement.measure(fk, baked, built.description, steps, spec.gait.fps))


# Motion capture: CMU BVH clips (tests/data/mocap), their steps read by hand in steps/.
BVH_SCALE = 0.056444  # one BVH unit (1/0.45 inch) in metres
CMU_LEGS = (("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"),
            ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"))
MOCAP_RISE = 0.15


def _clip_steps(path: pathlib.Path):
    """The clip's steps: {foot: [{"plant", "lift", "strike"?, "roll"?}]}, from its steps JSON
    (checked by hand: tests/blender/test_detection.py), or None."""
    annotated = path.parent / "steps" / f"{path.stem}.json"
    if annotated.exists():
        document = json.loads(annotated.read_text())
        return {foot: [dict(step) for step in steps] for foot, steps in document["feet"].items()}
    return None


def bake_capture(footfall, path: pathlib.Path) -> dict | None:
    """A BVH clip baked over stairs laid under its path (:func:`_bake_over_stairs`). Returns
    {"label", "numbers" (:func:`measurement.measure`), "running" (faster than Run Speed)};
    None for a clip without steps."""
    steps = _clip_steps(path)
    if steps is None:
        return None
    _enable("io_anim_bvh")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=BVH_SCALE, update_scene_fps=True)
    obj = bpy.context.active_object
    legs = tuple(measurement.Leg(*names) for names in CMU_LEGS)
    first = min(s.get("strike", s["plant"]) for foot in steps.values() for s in foot)
    last = max(s["lift"] for foot in steps.values() for s in foot)
    action_first, action_last = (int(round(f)) for f in obj.animation_data.action.frame_range)
    frames = np.arange(max(action_first + 1, first - 20), min(action_last, last + 20) + 1)
    return _bake_over_stairs(footfall, obj, legs, measurement.footprint_from_bones(obj, legs), steps, frames,
                             "Hips", path.name)


# CesiumMan (glTF, Khronos sample, CC-BY 4.0): a skinned character walking in place. Its
# 48-frame cycle is played twice and the object moved forward (-Y) at its stance foot's speed,
# so that the feet plant; its steps read off its own foot heights and speeds (checked by hand
# against its mesh: tests/blender/test_real_characters.py).
CESIUM_SPEED = 0.03  # m per frame at 24 fps: 0.72 m/s
CESIUM_STEPS = {"leg_joint_L_3": [(22, 29), (70, 77)], "leg_joint_R_3": [(47, 52)]}
CESIUM_FRAMES = (12, 84)
CESIUM_PERIOD = 48
_KEY_PROPERTIES = (("co", 2), ("handle_left", 2), ("handle_right", 2), ("interpolation", 1))


def import_cesium_man(path: pathlib.Path) -> bpy.types.Object:
    """CesiumMan as its file has it, imported into a new file; returns its armature."""
    _enable("io_scene_gltf2")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.import_scene.gltf(filepath=str(path))
    return bpy.data.objects["Armature"]


def cesium_man(footfall, path: pathlib.Path) -> bpy.types.Object:
    """CesiumMan imported into a new file, walking forward; returns its armature."""
    obj = import_cesium_man(path)
    _play_twice(footfall, obj, CESIUM_PERIOD)
    _walk_forward(footfall, obj, CESIUM_SPEED, 1, 2 * CESIUM_PERIOD)
    return obj


def bake_cesium(footfall, path: pathlib.Path) -> dict:
    """CesiumMan (:func:`cesium_man`) baked over stairs laid under its path, measured on its
    shoes' mesh; as :func:`bake_capture`."""
    obj = cesium_man(footfall, path)
    found = footfall.addon.rig.find_legs(obj.data)
    legs = tuple(measurement.Leg(leg.thigh, leg.shin, leg.foot, leg.toe) for leg in found)
    steps = {foot: [{"plant": plant, "lift": lift} for plant, lift in pairs] for foot, pairs in CESIUM_STEPS.items()}
    footprint = measurement.footprint_from_mesh(bpy.data.objects["Cesium_Man"], legs)
    pelvis = footfall.addon.rig.pelvis_of(obj.data, found)
    return _bake_over_stairs(footfall, obj, legs, footprint, steps, np.arange(CESIUM_FRAMES[0], CESIUM_FRAMES[1] + 1),
                             pelvis, path.name)


def _enable(importer: str) -> None:
    import addon_utils

    if not addon_utils.check(importer)[1]:
        addon_utils.enable(importer, default_set=True)


def _play_twice(footfall, obj, period: int) -> None:
    """Append a second copy of the clip's keys, ``period`` frames later."""
    compat = footfall.addon.compat
    action = obj.animation_data.action
    for fcurve in compat.action_fcurves(action, compat.assigned_slot(obj)):
        points = fcurve.keyframe_points
        count = len(points)
        keys = {}
        for name, width in _KEY_PROPERTIES:
            values = np.empty(count * width, dtype=np.int32 if width == 1 else np.float64)
            points.foreach_get(name, values)
            keys[name] = values.reshape(count, width) if width > 1 else values
        later = {name: values.copy() for name, values in keys.items()}
        for name in ("co", "handle_left", "handle_right"):
            later[name][:, 0] += period
        new = later["co"][:, 0] > keys["co"][:, 0].max() + 1e-3
        points.add(int(new.sum()))
        for name, _ in _KEY_PROPERTIES:
            points.foreach_set(name, np.concatenate([keys[name], later[name][new]]).ravel())
        fcurve.update()


def _walk_forward(footfall, obj, speed: float, first: int, last: int) -> None:
    """Key the object (not its bones) moving towards -Y at ``speed`` per frame, linearly."""
    from mathutils import Matrix

    compat = footfall.addon.compat
    start = obj.matrix_world.copy()
    for frame in (first, last):
        obj.matrix_world = Matrix.Translation((0.0, -speed * (frame - first), 0.0)) @ start
        obj.keyframe_insert("location", frame=frame)
    for fcurve in compat.action_fcurves(obj.animation_data.action, compat.assigned_slot(obj)):
        if fcurve.data_path == "location":
            for point in fcurve.keyframe_points:
                point.interpolation = 'LINEAR'
    # The object where its keys put it again (it was left at the last key's place): its mesh,
    # a sibling, is measured against it in the rest pose.
    bpy.context.scene.frame_set(bpy.context.scene.frame_current)


def _bake_over_stairs(footfall, obj, legs, footprint, steps: dict, frames, pelvis: str, name: str) -> dict:
    """Bake ``obj``'s clip over stairs laid under its path, a riser midway between each plant's
    toe tip and the next plant's heel (walking towards -Y), 0.15 m each, and measure it."""
    scene = bpy.context.scene
    fk = measurement.sample(obj, legs, footprint, frames, pelvis)
    plants = []  # (s of heel, s of toe tip) per plant, FK, at its plant frame
    for foot, foot_steps in steps.items():
        for step in foot_steps:
            index = int(np.clip(step["plant"] - frames[0], 0, len(frames) - 1))
            along = -fk.legs[foot]["footprint"][index, :, 1]
            plants.append((along.min(), along.max()))
    plants.sort()
    edges = [(0.5 * (a[1] + b[0]), MOCAP_RISE * (k + 1)) for k, (a, b) in enumerate(zip(plants, plants[1:]))]
    x = float(np.mean([leg["ankle"][:, 0].mean() for leg in fk.legs.values()]))
    description = scenes.stairs_profile(edges, plants[0][0] - 2.0, plants[-1][1] + 2.0, "mocap", 0.7, x)
    terrain = build.build_terrain(description)
    bake_steps(footfall, obj, steps, terrain, frames)
    baked = measurement.sample(obj, legs, footprint, frames, pelvis)
    fps = scene.render.fps / scene.render.fps_base
    numbers = measurement.measure(fk, baked, description, steps, fps)
    speed = np.linalg.norm(np.diff(fk.pelvis[:, :2], axis=0), axis=1).mean() * fps
    # The bake blends clips faster than Run Speed towards FK by design (measurement.limits).
    running = bool(speed > obj.footfall.run_speed)
    label = f"{name} ({speed:.2f} m/s{', faster than Run Speed' if running else ''})"
    return {"label": label, "numbers": numbers, "running": running}
