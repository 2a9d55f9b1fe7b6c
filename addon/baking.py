"""The bake, Blender side: validate, sample, trace, solve (in the core), write, report.

Nothing in the file changes until everything is computed (but for a long headless bake's
armature, which plays no action while it bakes, and plays it again if the bake fails); the
keys go into a new action ``<source>.footfall`` (replacing an earlier bake), the source action
is kept untouched.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import time
from dataclasses import dataclass

import bpy
import numpy as np

from . import compat, keys, markers, memory, rig as rig_module, rigify, sampling, step_storage, tracing
from .subject import BakeRequest, Subject
from .core import quality, reduction, report as report_schema, rotations
from .core.errors import FootfallError, RigError
from .core.clip import BakeSettings, ClipSolution
from .core.solve import solve_clip

OUTPUT_SUFFIX = ".footfall"
SUPPORTED_ROTATION_MODES = {'QUATERNION', *rotations.EULER_ORDERS}


@dataclass(frozen=True)
class BakeOutcome:
    action: bpy.types.Action
    report: dict

    def summary(self) -> str:
        legs = self.report["legs"]
        first, last = self.report["frames"]
        worst = max((leg["plant_error_mm"]["max"] or 0.0) for leg in legs.values())
        unreachable = sum(leg["unreachable_frames"] for leg in legs.values())
        keys = self.report["keys"]
        reduced = (
            f", keys {keys['before']} -> {keys['after']} (at most {keys['deviation_mm_max']:g} mm off)"
            if keys["after"] < keys["before"] else ""
        )
        return (
            f"Baked '{self.action.name}': frames {first}-{last}, {len(legs)} legs, "
            f"planted error max {worst:.1f} mm, {unreachable} unreachable frames, "
            f"pelvis drop max {self.report['pelvis']['drop_max_m'] * 100:.1f} cm{reduced}"
        )


def _check_rotation_modes(obj, names) -> None:
    for name in names:
        mode = obj.pose.bones[name].rotation_mode
        if mode not in SUPPORTED_ROTATION_MODES:
            raise RigError(
                f"Bone '{name}' uses rotation mode {mode}: set it to Quaternion or an Euler order"
            )


def _check_unmirrored(obj, action, slot, names) -> None:
    """Refuse a bone the bake turns that is scaled below zero, set or keyed: a mirror. Blender
    applies the signed scale after the rotation, so no rotation keys could give the solved
    turn."""
    scale_paths = {f'pose.bones["{name}"].scale': name for name in names}
    for name in names:
        if min(obj.pose.bones[name].scale) < 0.0:
            raise RigError(_MIRRORED.format(name=name))
    for fcurve in compat.action_fcurves(action, slot):
        name = scale_paths.get(fcurve.data_path)
        if name is not None and len(fcurve.keyframe_points):
            co = np.empty(len(fcurve.keyframe_points) * 2, dtype=np.float32)
            fcurve.keyframe_points.foreach_get("co", co)
            if co[1::2].min() < 0.0:
                raise RigError(_MIRRORED.format(name=name))


_MIRRORED = (
    "Bone '{name}' has a negative scale (a mirror), which Footfall cannot turn: give the "
    "thighs, shins and feet positive scale"
)


def _check_editable(obj, source) -> None:
    """Refuse what a bake cannot change, or would bake wrongly."""
    if obj.library is not None or obj.override_library is not None and obj.override_library.is_system_override:
        raise FootfallError(
            f"Armature '{obj.name}' is linked from '{obj.library.filepath if obj.library else 'a library'}': "
            "make it a library override first (Object > Library Override)"
        )
    if obj.data.pose_position == 'REST':
        raise FootfallError(
            f"Armature '{obj.name}' shows its Rest Position: switch it to Pose Position to bake"
        )
    animation = obj.animation_data
    if animation.action_blend_type != 'REPLACE' or animation.action_influence < 1.0:
        raise FootfallError(
            f"The action of '{obj.name}' is blended ({animation.action_blend_type.title()}, "
            f"influence {animation.action_influence:g}) over its NLA tracks: set it to Replace "
            "at full influence, or bake the NLA into one action first"
        )
    if not any(len(f.keyframe_points) for f in compat.action_fcurves(source, compat.matching_slot(source, compat.assigned_slot(obj)))):
        raise FootfallError(f"Action '{source.name}' has no keys to bake")


def _channels_to_key(solution: ClipSolution, channels, obj, rig) -> dict[str, tuple[str, reduction.Channel]]:
    """``data path -> (group, channel on every frame)`` of what the bake keys: each solved
    bone's rotation, continuous with the animator's channel, and the pelvis location."""
    out = {}
    for name, quaternion in solution.rotations.items():
        mode = obj.pose.bones[name].rotation_mode
        values = rotations.channel_values(quaternion, mode, channels.rotation[name])
        out[f'pose.bones["{name}"].{sampling.rotation_path(mode)}'] = (name, reduction.Channel(values, mode))
    location = channels.location[rig.pelvis] + solution.pelvis_location_delta
    out[f'pose.bones["{rig.pelvis}"].location'] = (rig.pelvis, reduction.Channel(location))
    # Feet that are IK targets, moved to where the solved shins end (keyed on every frame).
    for name, location in solution.locations.items():
        out[f'pose.bones["{name}"].location'] = (name, reduction.Channel(location))
    return out


def _reduce(solution, samples, rig, baked, tolerance, terrain, settings) -> reduction.ReducedKeys:
    rotations_to_key = {group: channel for group, channel in baked.values() if channel.rotation_mode}
    (location,) = [channel.values for group, channel in baked.values() if group == rig.pelvis]
    return reduction.reduce_keys(
        rig, samples, solution, rotations_to_key, location, tolerance, terrain
    )


def turned_bones(rig, controlled: bool) -> list[str]:
    """The bones whose rotations a bake keys: each leg's, the toes too (solved on the
    ground); not a generated Rigify rig's toes, whose foot controls carry them."""
    return [name for leg in rig.legs for name in (leg.bones if not controlled else leg.bones[:3])]


def keyed_paths(obj, rig) -> set[str]:
    """The data paths a bake (not a generated Rigify rig's) keys on ``obj``: each turned
    bone's rotation channel, the pelvis location and the location of each foot that is an IK
    target."""
    paths = {f'pose.bones["{name}"].{sampling.rotation_path(obj.pose.bones[name].rotation_mode)}'
             for name in turned_bones(rig, False)}
    paths.add(f'pose.bones["{rig.pelvis}"].location')
    paths.update(f'pose.bones["{leg.foot}"].location' for leg in rig.legs if rig.foot_is_target(leg))
    return paths


def _keys_report(tolerance, written, curves, frames, reduced, controlled) -> dict:
    """The report's ``keys``: how many keys the baked channels (``curves`` F-curves) hold
    keyed on every frame (``before``) and as written (``after``), and how far the written
    keys put a leg point from the per-frame bake."""
    return {
        "tolerance_mm": round(tolerance * 1000, 4),
        "before": curves * len(frames),
        "after": written,
        "deviation_mm_max": round(reduced.deviation * 1000, 4) if reduced else 0.0,
        "per_frame_because": (
            "a generated Rigify rig's legs follow its own IK, which only Blender evaluates: its "
            "controls are keyed on every frame"
        ) if controlled and tolerance > 0 else None,
    }


def _write_output(obj, source, slot, solution, baked, rig, new_steps, reduced):
    """Copy the source into the output action and key the solved channels into it; returns
    the action, the keys written and the F-curves they are in.

    ``baked``: what :func:`_channels_to_key` gives (None for a generated Rigify rig, keyed
    through its controls); ``reduced``: its reduced keys, or None to key every frame.
    ``new_steps``: steps given for this bake (None: the source's, which the copy carries with
    its step markers)."""
    output = source.copy()
    try:
        output.use_fake_user = False
        output.footfall.baked = True
        output.footfall.source = source
        if new_steps is not None:
            step_storage.write_steps(output, new_steps)
            # Its markers as the timeline shows these steps, in the file however it is saved
            # (the command line's save runs no depsgraph update, whose handler would sync them).
            markers.mark_steps(output)
        output_slot = compat.matching_slot(output, slot)
        frames = solution.frames
        written, curves = 0, 0
        if baked is None:  # a generated Rigify rig: the controls an animator edits, not the ORG chain
            for path, index, group, values in rigify.control_channels(obj, solution, rig):
                keys.write_channel(output, output_slot, path, index, group, frames, values)
                written, curves = written + len(frames), curves + 1
            return output, written, curves
        for path, (group, channel) in baked.items():
            curve = None  # (keyed on every frame)
            if reduced is not None:
                curve = reduced.rotations[group] if channel.rotation_mode else (
                    reduced.pelvis_location if group == rig.pelvis else None
                )
            for index in range(channel.values.shape[1]):
                if curve is None:
                    keys.write_channel(output, output_slot, path, index, group, frames, channel.values[:, index])
                    written += len(frames)
                else:
                    co, left, right = curve.curve(index)
                    keys.write_channel(output, output_slot, path, index, group, co[:, 0], co[:, 1], (left, right))
                    written += len(co)
                curves += 1
    except Exception:
        bpy.data.actions.remove(output)
        raise
    return output, written, curves


class BakeSubject(Subject):
    """A :class:`.subject.Subject` as a bake takes it, with what only a bake needs: the action
    the armature plays (``assigned`` through ``slot``) and the source's matching slot
    (``source_slot``), the settings, the key tolerance and the bones whose rotations the bake
    keys (``rotated``)."""

    @functools.cached_property
    def assigned(self) -> bpy.types.Action:
        return self.obj.animation_data.action

    @functools.cached_property
    def slot(self):
        return compat.assigned_slot(self.obj)

    @functools.cached_property
    def source_slot(self):
        return compat.matching_slot(self.source, self.slot)

    @functools.cached_property
    def settings(self) -> BakeSettings:
        return self.obj.footfall.bake_settings()

    @functools.cached_property
    def tolerance(self) -> float:
        """The key tolerance (world units): the request's, else the armature's setting."""
        request = self.request.key_tolerance
        return self.obj.footfall.key_tolerance if request is None else request

    @functools.cached_property
    def rotated(self) -> list[str]:
        return turned_bones(self.rig, self.controlled)

    @property
    def long_clip(self) -> bool:
        """Whether the clip is long enough to bake in a memory-frugal way (:mod:`.memory`)."""
        return len(self.frames) >= memory.LONG_CLIP_FRAMES


def resolve_subject(scene: bpy.types.Scene, obj: bpy.types.Object | None, request: BakeRequest) -> BakeSubject:
    """The :class:`BakeSubject` of baking ``obj`` as ``request`` asks, every part found and
    checked in the order an animator would put them right; raises FootfallError, naming what
    is wrong, before anything changes."""
    subject = BakeSubject(scene, obj, request)
    subject.find("source", "rig")
    _check_editable(obj, subject.source)
    # (Everything found now: the bake takes the action off a long clip's armature, and puts
    # back the one found here.)
    subject.find("frames", "terrain", "steps", "settings", "tolerance", "rotated")
    _check_rotation_modes(obj, subject.rotated)
    subject.find("assigned", "slot")
    if compat.SLOTTED_ACTIONS and subject.slot is None:
        raise FootfallError(
            f"Action '{subject.assigned.name}' is assigned to '{obj.name}' without a slot: pick its slot "
            "in the Action editor"
        )
    _check_unmirrored(obj, subject.source, subject.source_slot, subject.rotated)
    return subject


def bake_steps(scene: bpy.types.Scene, obj: bpy.types.Object | None, request: BakeRequest):
    """The bake as a generator: yields ``(fraction done, what it is doing)`` between phases
    and returns the :class:`BakeOutcome`.

    Closing it early (a cancelled modal bake) or an error on the way leaves the file as it
    was: nothing is kept until the last step, and every change on the way is undone.
    Validation runs (and raises FootfallError) before anything changes.
    """
    subject = resolve_subject(scene, obj, request)
    timings = {}
    output, done = None, False
    compat.assign_action(obj, subject.source, subject.source_slot)
    try:
        solution, baked, reduced, numbers, terrain, fps, fk_sampling = yield from _solve(scene, subject, timings)
        yield 0.8, "Writing keys"
        with _phase(timings, "write_keys"):
            output, written, curves = _write_output(
                obj, subject.source, subject.source_slot, solution, baked, subject.rig, request.steps, reduced
            )
            numbers["keys"] = _keys_report(
                subject.tolerance, written, curves, subject.frames, reduced, subject.controlled
            )
            baked = reduced = None
        if subject.long_clip:
            memory.release_freed_memory()

        # (Assigning tags the armature: the next depsgraph update shows the baked pose, as
        # after any change made from Python. Stepping the frame here would evaluate it twice.)
        compat.assign_action(obj, output, compat.matching_slot(output, subject.source_slot))
        if subject.controlled:
            numbers["rigify_controls_error_mm"] = _controls_error_mm(obj, solution, subject.frames, scene)
        _replace_earlier_bake(subject.source, output)
        done = True
    finally:
        if not done:
            if output is not None:
                bpy.data.actions.remove(output)
            compat.assign_action(obj, subject.assigned, subject.slot)
    report = file_report("bake", subject, output, terrain, fps, numbers, fk_sampling, timings)
    return BakeOutcome(output, report)


@contextlib.contextmanager
def _phase(timings: dict, name: str):
    """Time the block as the bake's phase ``name`` (seconds, into ``timings``)."""
    clock = time.perf_counter()
    yield
    timings[name] = time.perf_counter() - clock


def _solve(scene, subject: BakeSubject, timings: dict):
    """Sample, trace, solve, reduce the keys and measure, as a part of :func:`bake_steps`'
    generator (it yields its progress). Returns the solution, the channels to key and their
    reduced keys (None for a generated Rigify rig), the report's measures, the terrain, the
    fps and how FK was sampled.

    The memory a long clip needs is let go as soon as it can be: each thing lives only in
    here until it is not needed.
    """
    obj, rig, settings, controlled = subject.obj, subject.rig, subject.settings, subject.controlled
    yield 0.0, "Sampling the animation"
    with _phase(timings, "sample_fk"):
        # (Rigify's controls are found by stepping the rig as the source action plays it.)
        if subject.long_clip and bpy.app.background:
            memory.map_large_arrays()
        samples, channels, fk_sampling = sampling.sample_fk(
            scene, obj, rig_module.bones_to_sample(rig), subject.rotated, [rig.pelvis], subject.frames,
            release_evaluated=subject.long_clip and bpy.app.background and not controlled,
        )
    yield 0.3, "Tracing the terrain"
    with _phase(timings, "build_terrain"):  # (How it works: 2)
        terrain = tracing.TerrainTracer(subject.terrain, obj, bpy.context.evaluated_depsgraph_get(), settings)
    yield 0.4, "Solving the legs"
    clock, fps = time.perf_counter(), samples.fps
    solution = solve_clip(samples, rig, subject.steps, terrain, settings, keep_poses=controlled)  # (3 to 9)
    baked = None if controlled else _channels_to_key(solution, channels, obj, rig)
    reduced = None
    if subject.tolerance > 0 and not controlled:
        yield 0.6, "Reducing the keys"  # (10)
        started, traced = time.perf_counter(), terrain.seconds
        reduced = _reduce(solution, samples, rig, baked, subject.tolerance, terrain, settings)
        timings["reduce_keys"] = time.perf_counter() - started - (terrain.seconds - traced)
        # The report measures the legs as the written keys put them.
        solution = dataclasses.replace(solution, legs={
            foot: dataclasses.replace(leg, **reduced.legs[foot]) for foot, leg in solution.legs.items()
        })
    # Nothing needs the FK pose again (a Rigify rig's controls are placed from the solved
    # poses): a long clip's samples (hundreds of megabytes; the FK joint paths the legs'
    # results hold stay) go before the report measures the legs.
    samples = None
    numbers = quality.clip_report(solution, terrain)
    timings["trace"] = terrain.seconds
    timings["solve_blend_measure"] = time.perf_counter() - clock - terrain.seconds - timings.get("reduce_keys", 0.0)
    if not controlled:
        # ... and the legs' measured paths before Blender copies the action.
        solution = dataclasses.replace(solution, legs={})
    if subject.long_clip:
        memory.release_freed_memory()
    return solution, baked, reduced, numbers, terrain, fps, fk_sampling


def _controls_error_mm(obj, solution: ClipSolution, frames, scene) -> float:
    """How far (mm) a generated Rigify rig's keyed controls put its ankles from the solved
    legs, as Blender evaluates the rig; raises RigError over 1 mm."""
    miss = rigify.verify(obj, solution, frames, scene)
    if miss > 1e-3:
        raise RigError(
            f"The Rigify controls put the ankles {miss * 1000:.1f} mm from the solved "
            "legs (over 1 mm): the rig's IK cannot reproduce this bake"
        )
    return round(miss * 1000, 3)


def _replace_earlier_bake(source: bpy.types.Action, output: bpy.types.Action) -> None:
    """Name ``output`` as ``source``'s bake, in place of an earlier bake of it (whose users it
    takes over), and keep ``source`` with a fake user: only once the new bake is in place."""
    name = source.name + OUTPUT_SUFFIX
    previous = bpy.data.actions.get(name)
    if previous is not None:
        previous.user_remap(output)
        bpy.data.actions.remove(previous)
    output.name = name
    if source.library is None:  # a linked action is kept by its library
        source.use_fake_user = True


def file_report(measured, subject: Subject, action, terrain, fps, numbers, fk_sampling, timings) -> dict:
    """The per-file report (``core.report``) of ``action``, a bake of the subject's armature, on
    ``terrain`` (the ``tracing.TerrainTracer`` of its terrain collection): ``numbers`` are the
    measures (``core.quality``: frames, legs, pelvis), ``measured`` is "bake" or "file"."""
    obj = subject.obj
    return report_schema.file_report(
        dict(
            armature=obj.name,
            source_action=action.footfall.source.name,
            action=action.name,
            terrain=subject.terrain.name,
            terrain_triangles=terrain.triangle_count,
            fps=fps,
            pelvis_bone=subject.rig.pelvis,
            **numbers,
            fk_sampling=fk_sampling,
            rays=terrain.rays,
            timings_s={k: round(v, 4) for k, v in timings.items()},
            blender=bpy.app.version_string,
        ),
        measured=measured, ik_tolerance=obj.footfall.tolerance, rigify=subject.controlled,
    )


def bake(scene: bpy.types.Scene, obj: bpy.types.Object | None, request: BakeRequest) -> BakeOutcome:
    """Bake ``obj`` onto its terrain in one go. Raises FootfallError, with the file unchanged."""
    steps = bake_steps(scene, obj, request)
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            return finished.value
