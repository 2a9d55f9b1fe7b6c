"""Reading the FK animation: the evaluated pose of the bones the bake needs, every frame."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import bpy
import numpy as np

from . import compat
from .core import arrays, curves, pose as pose_math, rotations
from .core.errors import FootfallError
from .core.clip import PoseSamples


@dataclass(frozen=True)
class ChannelSamples:
    """The animated channel values of bones the bake keys, per frame.

    Written keys stay continuous with these: the same quaternion sign, eulers unwrapped
    towards them.
    """

    rotation: dict[str, np.ndarray]  # (N, 4) quaternion or (N, 3) euler, by rotation mode
    location: dict[str, np.ndarray]  # (N, 3); read-only, like PoseSamples' arrays


def read_frames(scene: bpy.types.Scene, frames: np.ndarray, reads) -> None:
    """Step ``scene`` through ``frames``, evaluating everything on each (constraints and
    drivers included), and read each of ``reads``, ``(out, owner, attribute)``: ``out[i]``
    becomes ``owner.attribute`` on ``frames[i]``. The scene's current frame is restored."""
    current = scene.frame_current, scene.frame_subframe
    try:
        for index, frame in enumerate(frames):
            scene.frame_set(int(frame))
            for out, owner, attribute in reads:
                out[index] = getattr(owner, attribute)
    finally:
        scene.frame_set(current[0], subframe=current[1])


def sample_pose(
    scene: bpy.types.Scene,
    obj: bpy.types.Object,
    bones: list[str],
    rotated: list[str],
    moved: list[str],
    frames: np.ndarray,
) -> tuple[PoseSamples, ChannelSamples]:
    """Evaluate ``obj`` at each frame (constraints and drivers included) and read its pose
    (of ``bones``), the rotation channels of ``rotated`` and the location channels of
    ``moved``. The scene's current frame is restored."""
    count = len(frames)
    object_matrix = np.empty((count, 4, 4))
    pose = {name: np.empty((count, 4, 4)) for name in bones}
    # The bake reads the basis only of the bones it turns and of those below them.
    basis = {
        name: np.empty((count, 4, 4)) for name in bones if name in rotated or _below(obj, name, rotated)
    }
    rotation = {
        name: np.empty((count, 4 if obj.pose.bones[name].rotation_mode == 'QUATERNION' else 3))
        for name in rotated
    }
    location = {name: np.empty((count, 3)) for name in moved}
    channels = [
        (out, obj.pose.bones[name], "rotation_quaternion" if out.shape[1] == 4 else "rotation_euler")
        for name, out in rotation.items()
    ] + [(out, obj.pose.bones[name], "location") for name, out in location.items()]
    channels += [(out, obj.pose.bones[name], "matrix") for name, out in pose.items()]
    channels += [(out, obj.pose.bones[name], "matrix_basis") for name, out in basis.items()]
    read_frames(scene, frames, [(object_matrix, obj, "matrix_world"), *channels])
    for name, matrices in basis.items():
        if obj.data.bones[name].use_connect:
            matrices[:, :3, 3] = 0.0  # Blender ignores a connected bone's location
    turned = {name: basis.pop(name) for name in rotated}
    fps = scene.render.fps / scene.render.fps_base
    return (
        PoseSamples(
            np.asarray(frames), fps, object_matrix, pose, basis,
            {name: _rotation_of(matrices) for name, matrices in turned.items()},
            {name: matrices[:, :3, 3].copy() for name, matrices in turned.items()},
            {name: pose_math.column_lengths(matrices[:, :3, :3]) for name, matrices in turned.items()},
            frozenset(
                name for name in bones
                if any(not c.mute and c.influence > 0.0 for c in obj.pose.bones[name].constraints)
            ),
        ),
        ChannelSamples(rotation, location),
    )


# --- The fast path: FK from the F-curves, without stepping the depsgraph -------------------

_OBJECT_CHANNELS = {"location", "rotation_euler", "rotation_quaternion", "scale"}


def _relevant_curves(action, slot, bones):
    """``{data_path: {index: fcurve}}`` of ``action`` (through ``slot``) for the object and
    ``bones``."""
    wanted = {f'pose.bones["{name}"]' for name in bones}
    curves = {}
    for fcurve in compat.action_fcurves(action, slot):
        path = fcurve.data_path
        owner, _, channel = path.rpartition(".")
        if (owner in wanted or not owner) and fcurve.array_index >= 0:
            curves.setdefault(path, {})[fcurve.array_index] = fcurve
    return curves


def fast_path_blockers(obj: bpy.types.Object, bones: list[str]) -> list[str]:
    """Why the FK of ``bones`` cannot be computed from the F-curves alone (empty: it can,
    unless a frame falls inside an easing segment, which :func:`sample_fk` finds on reading)."""
    reasons = []
    animation = obj.animation_data
    if any(not track.mute for track in animation.nla_tracks):
        reasons.append("NLA tracks")
    if getattr(animation, "action_influence", 1.0) < 1.0 or animation.action_blend_type != 'REPLACE':
        reasons.append("action blending")
    if len(animation.drivers):
        reasons.append("drivers")
    if obj.parent is not None or len(obj.constraints):
        reasons.append("object parent or constraints")
    if obj.rotation_mode == 'AXIS_ANGLE':
        reasons.append("axis-angle object rotation")
    if (
        any(obj.delta_location) or any(obj.delta_rotation_euler)
        or tuple(obj.delta_rotation_quaternion) != (1, 0, 0, 0) or tuple(obj.delta_scale) != (1, 1, 1)
    ):
        reasons.append("object delta transforms")
    for name in bones:
        pose_bone, bone = obj.pose.bones[name], obj.data.bones[name]
        if len(pose_bone.constraints):
            reasons.append(f"constraints on '{name}'")
        if pose_bone.rotation_mode == 'AXIS_ANGLE':
            reasons.append(f"axis-angle rotation on '{name}'")
        if not bone.use_inherit_rotation or bone.inherit_scale != 'FULL' or not bone.use_local_location:
            reasons.append(f"inheritance options of '{name}'")
    for path, by_index in _relevant_curves(animation.action, compat.assigned_slot(obj), bones).items():
        owner, _, channel = path.rpartition(".")
        if not owner and channel not in _OBJECT_CHANNELS:
            reasons.append(f"object animation of '{channel}'")
        for fcurve in by_index.values():
            if len(fcurve.modifiers):
                reasons.append(f"F-curve modifiers on {path}")
            if fcurve.mute:
                reasons.append(f"muted F-curve {path}")
    # (Easing interpolations are found while the curves are read, where a frame needs them.)
    return sorted(set(reasons))


class _NeedsDepsgraph(Exception):
    """Raised by the F-curve path where it meets what only the depsgraph evaluates."""


def _interpolations(fcurve) -> np.ndarray:
    values = np.empty(len(fcurve.keyframe_points), dtype=np.int32)
    fcurve.keyframe_points.foreach_get("interpolation", values)
    return values


def _curve_keys(fcurve) -> curves.Keys:
    """The keys of ``fcurve``; their interpolation and handles are read only if the
    evaluation needs them.

    Buffers in the keys' own single precision let ``foreach_get`` copy them in bulk.
    """
    points = fcurve.keyframe_points
    count = len(points)

    def read(name):
        data = np.empty(count * 2, dtype=np.float32)
        points.foreach_get(name, data)
        return data.reshape(count, 2).astype(float)

    co = read("co")
    # Blender keeps keys in order (FCurve.update sorts them); a script may not have.
    order = slice(None) if np.all(co[1:, 0] >= co[:-1, 0]) else np.argsort(co[:, 0], kind="stable")
    return curves.Keys(
        co[order],
        functools.cache(lambda: _interpolations(fcurve)[order]),
        functools.cache(lambda: (read("handle_left")[order], read("handle_right")[order])),
        fcurve.extrapolation == 'LINEAR',
    )


def _channel(curves_by_path, path, static, frames) -> np.ndarray:
    """One vector channel over the frames: its F-curves where animated, else its value (a
    read-only view of it, which takes no memory per frame)."""
    static = np.array(static, dtype=float)
    animated = curves_by_path.get(path, {})
    if not any(index < len(static) and len(f.keyframe_points) for index, f in animated.items()):
        return np.broadcast_to(static, (len(frames), len(static)))
    out = np.tile(static, (len(frames), 1))
    for index, fcurve in animated.items():
        if index < len(static) and len(fcurve.keyframe_points):
            try:
                out[:, index] = curves.evaluate(_curve_keys(fcurve), frames)
            except curves.UnsupportedInterpolation as error:
                raise _NeedsDepsgraph(f"{error} on {path}") from None
    return out


def _require_finite(samples: PoseSamples) -> None:
    """NaN or infinite keys make every later number meaningless, and numpy carries them on
    silently: name the first bone (from the root down, so the one whose keys they are) and
    its first such frame."""
    if np.isfinite(samples.object_matrix).all() and all(np.isfinite(m).all() for m in samples.pose.values()):
        return
    for name, matrices in samples.pose.items():
        bad = ~np.isfinite(matrices).all(axis=(1, 2))
        if bad.any():
            frame = int(samples.frames[np.argmax(bad)])
            raise FootfallError(
                f"Bone '{name}' is not a number (NaN or infinite keys) on frame {frame}: fix its keys"
            )
    bad = ~np.isfinite(samples.object_matrix).all(axis=(1, 2))
    raise FootfallError(
        f"The armature object's transform is not a number on frame {int(samples.frames[np.argmax(bad)])}"
    )


def _transform(location, rotation, mode, scale) -> np.ndarray:
    """``T @ R @ S`` matrices ``(N, 4, 4)`` from channel values, as Blender composes them."""
    count = len(location)
    if count > 1 and all((channel == channel[0]).all() for channel in (rotation, location, scale)):
        # Channels that never change (most often the armature object's): one matrix, repeated
        # as a read-only view that takes no memory per frame.
        return np.broadcast_to(_transform(location[:1], rotation[:1], mode, scale[:1]), (count, 4, 4))
    if mode == 'QUATERNION':
        matrix3 = rotations.matrix_from_quat(rotation)
    else:
        matrix3 = rotations.euler_to_matrix(rotation, mode)
    return pose_math.compose_basis(matrix3, location, scale[:, None, :])


def _below(obj, name: str, rotated: list[str]) -> bool:
    """Whether bone ``name`` hangs below one of the ``rotated`` bones."""
    return any(parent.name in rotated for parent in obj.data.bones[name].parent_recursive)


def _column_lengths(scale: np.ndarray) -> np.ndarray:
    """The column lengths ``(N, 1, 3)`` of the basis that scale channel values ``(N, 3)`` give
    (still a broadcast view where the channel is one)."""
    return np.broadcast_to(np.abs(arrays.first_if_repeated(scale))[:, None, :], (len(scale), 1, 3))


def _rotation_of(basis: np.ndarray) -> np.ndarray:
    """Unit quaternions of the rotation of bone basis matrices ``(N, 4, 4)`` (their scale
    taken out)."""
    return rotations.quat_from_matrix(pose_math.column_directions(basis[:, :3, :3]))


def _basis_rotation(rotation, mode, basis) -> np.ndarray:
    """Unit quaternions of a bone's basis rotation, as Blender turns the bone: a quaternion
    channel normalised (all zeros is no turn); otherwise read off the composed ``basis``."""
    if mode != 'QUATERNION':
        return _rotation_of(basis)
    unit = rotations.normalize(rotation)
    unit[rotations.length(unit) == 0.0] = (1.0, 0.0, 0.0, 0.0)
    return unit


def rotation_path(mode: str) -> str:
    """The rotation channel a bone in rotation ``mode`` plays."""
    return "rotation_quaternion" if mode == 'QUATERNION' else "rotation_euler"


def sample_pose_from_curves(
    scene: bpy.types.Scene,
    obj: bpy.types.Object,
    bones: list[str],
    rotated: list[str],
    moved: list[str],
    frames: np.ndarray,
    action: bpy.types.Action | None = None,
    slot=None,
) -> tuple[PoseSamples, ChannelSamples]:
    """The same as :func:`sample_pose`, computed from the F-curves with numpy forward
    kinematics, of ``action`` through ``slot`` (by default the ones ``obj`` plays). Only
    valid where :func:`fast_path_blockers` finds nothing; raises ``_NeedsDepsgraph`` where a
    frame falls inside an easing segment."""
    frames = np.asarray(frames)
    if action is None:
        action, slot = obj.animation_data.action, compat.assigned_slot(obj)
    by_path = _relevant_curves(action, slot, bones)
    pose, basis, basis_rotation, basis_location, basis_scale = {}, {}, {}, {}, {}
    rotation_channels, location_channels = {}, {}
    order = sorted(bones, key=lambda name: len(obj.data.bones[name].parent_recursive))
    for name in order:
        pose_bone, bone = obj.pose.bones[name], obj.data.bones[name]
        prefix = f'pose.bones["{name}"].'
        mode = pose_bone.rotation_mode
        turned = rotation_path(mode)
        location = _channel(by_path, prefix + "location", pose_bone.location, frames)
        rotation = _channel(by_path, prefix + turned, getattr(pose_bone, turned), frames)
        scale = _channel(by_path, prefix + "scale", pose_bone.scale, frames)
        if name in moved:
            location_channels[name] = location
        if bone.use_connect:  # Blender ignores a connected bone's location
            location = np.broadcast_to(np.zeros(3), location.shape)
        composed = _transform(location, rotation, mode, scale)
        if name in rotated:
            rotation_channels[name] = rotation
            basis_rotation[name] = _basis_rotation(rotation, mode, composed)
            basis_location[name] = location
            basis_scale[name] = _column_lengths(scale)
        elif _below(obj, name, rotated):
            basis[name] = composed
        rest = np.array(bone.matrix_local)
        if bone.parent is None:
            pose[name] = rest @ composed
        else:
            relative = pose_math.rest_relative(rest, np.array(bone.parent.matrix_local))
            pose[name] = pose_math.times_constant(pose[bone.parent.name], relative) @ composed
    mode = obj.rotation_mode
    object_matrix = _transform(
        _channel(by_path, "location", obj.location, frames),
        _channel(by_path, rotation_path(mode), getattr(obj, rotation_path(mode)), frames),
        mode,
        _channel(by_path, "scale", obj.scale, frames),
    )
    fps = scene.render.fps / scene.render.fps_base
    return (
        PoseSamples(frames, fps, object_matrix, pose, basis, basis_rotation, basis_location, basis_scale),
        ChannelSamples(rotation_channels, location_channels),
    )


def sample_fk(
    scene: bpy.types.Scene,
    obj: bpy.types.Object,
    bones: list[str],
    rotated: list[str],
    moved: list[str],
    frames: np.ndarray,
    release_evaluated: bool = False,
) -> tuple[PoseSamples, ChannelSamples, str]:
    """The FK pose the bake starts from, by the fastest path that is exact for this rig:
    the F-curves where :func:`fast_path_blockers` finds nothing and every frame falls in a
    segment they evaluate, else the depsgraph. The third value says which path ran and why.

    With ``release_evaluated`` (for a headless bake, where nothing draws the armature), the
    F-curve path first takes the action off the armature and lets the depsgraph drop its
    evaluated copy of it (unless something else plays it), as large as the action itself
    (300 MB for a 100,000-frame clip), before the samples take their own memory. Once
    sampled, the armature plays no action until the caller gives it one; on any error it
    plays its action again. NaN or infinite keys raise FootfallError, naming the bone and
    the frame.
    """
    blockers = fast_path_blockers(obj, bones)
    if not blockers:
        action, slot = obj.animation_data.action, compat.assigned_slot(obj)
        sampled = None
        try:
            if release_evaluated:
                compat.assign_action(obj, None, None)
                bpy.context.evaluated_depsgraph_get()  # evaluates the armature without it
            from_curves = sample_pose_from_curves(scene, obj, bones, rotated, moved, frames, action, slot)
            _require_finite(from_curves[0])
            sampled = from_curves
        except _NeedsDepsgraph as reason:
            blockers = [str(reason)]
        finally:
            if sampled is None:  # the depsgraph samples it next, or an error: it plays again
                compat.assign_action(obj, action, slot)
        if sampled is not None:
            return (*sampled, "f-curves")
    evaluated = sample_pose(scene, obj, bones, rotated, moved, frames)
    _require_finite(evaluated[0])
    return (*evaluated, "depsgraph (" + "; ".join(blockers) + ")")
