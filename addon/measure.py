"""Measuring a file that is already baked: the baked action against its source, as Blender
plays them, with the numbers of the bake report (``core.quality``).

The bake measures its own solution; this measures what is in the file, so it also checks a
bake made by another version, edited by hand afterwards, or baked on another machine.
Numbers that only the solve knows (its IK targets, how far it raised a swing, where it
predicted a landing, how the pelvis height splits into the body's carry and the drop) are null
in this report, which has the bake report's schema (``core.report``); ``not_measured`` names
them.
"""

from __future__ import annotations

import time

import bpy
import numpy as np

from . import baking, compat, rig as rig_module, sampling, step_storage, tracing
from .core import pose, quality
from .core.errors import FootfallError
from .core.clip import LegPaths, LegRig
from .core.solve import hinge_axis_local, sole_points
from .core.steps import contact_mask, contact_phases
from .subject import BakeRequest, Subject

def baked_action(obj: bpy.types.Object) -> bpy.types.Action:
    """The Footfall output ``obj`` plays; raises FootfallError if it plays none."""
    if obj.type != 'ARMATURE':
        raise FootfallError(f"'{obj.name}' is not an armature ({obj.type.lower()})")
    action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        raise FootfallError(f"Armature '{obj.name}' has no action: nothing to measure")
    if not action.footfall.baked:
        raise FootfallError(
            f"Action '{action.name}' of '{obj.name}' is not a Footfall bake: bake it first, or "
            "assign its '.footfall' action"
        )
    if action.footfall.source is None:
        raise FootfallError(
            f"'{action.name}' is a Footfall bake whose source action is gone: there is nothing "
            "to compare it with"
        )
    return action


def _sample_world(scene, obj, action, slot, bones, frames) -> tuple[dict, float]:
    """World matrices ``{bone: (N, 4, 4)}`` of ``obj`` playing ``action``, and the fps."""
    compat.assign_action(obj, action, compat.matching_slot(action, slot))
    samples, _ = sampling.sample_pose(scene, obj, bones, [], [], frames)
    world = {name: pose.to_world(samples.object_matrix, m) for name, m in samples.pose.items()}
    return world, samples.fps


def _leg_paths(leg: LegRig, fk: dict, baked: dict, steps, frames: np.ndarray) -> LegPaths:
    """One leg's paths, as the file shows them."""
    hip, knee, ankle = (baked[b][:, :3, 3] for b in (leg.thigh, leg.shin, leg.foot))
    fk_hip, fk_knee, fk_ankle = (fk[b][:, :3, 3] for b in (leg.thigh, leg.shin, leg.foot))
    # The knee's hinge, fixed in the thigh, found from the FK pose as the bake finds it.
    hinge_local = hinge_axis_local(pose.orthonormalize(fk[leg.thigh][:, :3, :3]), fk_knee - fk_hip,
                                   fk_ankle - fk_knee)
    return LegPaths(
        planted=contact_mask(steps, frames),
        phases=contact_phases(steps, frames),
        hip=hip,
        knee=knee,
        ankle=ankle,
        sole=sole_points(baked, leg),
        fk_knee=fk_knee,
        fk_hip=fk_hip,
        fk_ankle=fk_ankle,
        fk_sole=sole_points(fk, leg),
        fk_hinge=pose.times_constant(pose.orthonormalize(fk[leg.thigh][:, :3, :3]), hinge_local),
        hinge=pose.times_constant(pose.orthonormalize(baked[leg.thigh][:, :3, :3]), hinge_local),
    )


def _keys(subject: Subject, action, slot) -> dict:
    """The report's ``keys`` as the file shows them: the keys the baked channels hold on the
    frames (``after``), and as many as keyed on every frame (``before``). What the bake was
    asked for and how far its keys are from keys on every frame only the bake knows; and a
    generated Rigify rig's keys are on its controls (None: the report says not measured)."""
    keys = dict.fromkeys(("tolerance_mm", "before", "after", "deviation_mm_max", "per_frame_because"))
    if subject.controlled:
        return keys
    frames = subject.frames
    paths = baking.keyed_paths(subject.obj, subject.rig)
    before = after = 0
    for fcurve in compat.action_fcurves(action, compat.matching_slot(action, slot)):
        if fcurve.data_path in paths:
            co = np.empty(2 * len(fcurve.keyframe_points), dtype=np.float32)
            fcurve.keyframe_points.foreach_get("co", co)
            before += len(frames)
            after += int(np.count_nonzero((co[0::2] >= frames[0] - 1e-3) & (co[0::2] <= frames[-1] + 1e-3)))
    keys.update(before=before, after=after)
    return keys


def measure(scene: bpy.types.Scene, obj: bpy.types.Object, request: BakeRequest) -> dict:
    """The quality numbers of the bake ``obj`` plays, over the request's frames (default: those
    a bake covers, :func:`.subject.frame_range`) on the request's terrain (default: the
    armature's). The file is left as it was."""
    action = baked_action(obj)
    subject = Subject(scene, obj, request)
    source, rig, frames, collection = subject.source, subject.rig, subject.frames, subject.terrain
    steps = step_storage.read_steps(action)
    bones = rig_module.bones_to_sample(rig)
    slot = compat.assigned_slot(obj)
    timings = {}
    clock = time.perf_counter()
    try:
        fk, fps = _sample_world(scene, obj, source, slot, bones, frames)
        baked, _ = _sample_world(scene, obj, action, slot, bones, frames)
    finally:
        compat.assign_action(obj, action, slot)
        scene.frame_set(scene.frame_current)
    timings["sample_fk"] = time.perf_counter() - clock
    clock = time.perf_counter()
    terrain = tracing.TerrainTracer(collection, obj, bpy.context.evaluated_depsgraph_get(), obj.footfall)
    timings["build_terrain"] = time.perf_counter() - clock
    clock = time.perf_counter()
    legs_report = {}
    for leg in rig.legs:
        paths = _leg_paths(leg, fk, baked, steps.get(leg.foot, ()), frames)
        legs_report[leg.foot] = quality.leg_report(paths, terrain, frames)
    timings["trace"] = terrain.seconds
    timings["measure"] = time.perf_counter() - clock - terrain.seconds
    numbers = dict(
        frames=[int(frames[0]), int(frames[-1])],
        legs=legs_report,
        pelvis=quality.pelvis_report(baked[rig.pelvis][:, 2, 3] - fk[rig.pelvis][:, 2, 3]),
        keys=_keys(subject, action, slot),
    )
    return baking.file_report(
        "file", subject, action, terrain, fps, numbers, "depsgraph (the saved file as Blender plays it)", timings,
    )
