"""Reading the FK animation: the evaluated pose of the bones the bake needs, every frame."""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from .core.solve import PoseSamples


@dataclass(frozen=True)
class ChannelSamples:
    """The animated channel values of bones the bake keys, per frame.

    Written keys stay continuous with these: the same quaternion sign, eulers unwrapped
    towards them.
    """

    rotation: dict[str, np.ndarray]  # (N, 4) quaternion or (N, 3) euler, by rotation mode
    location: dict[str, np.ndarray]  # (N, 3)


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
    rotation = {
        name: np.empty((count, 4 if obj.pose.bones[name].rotation_mode == 'QUATERNION' else 3))
        for name in rotated
    }
    location = {name: np.empty((count, 3)) for name in moved}
    channels = [
        (out, obj.pose.bones[name], "rotation_quaternion" if out.shape[1] == 4 else "rotation_euler")
        for name, out in rotation.items()
    ] + [(out, obj.pose.bones[name], "location") for name, out in location.items()]
    matrices = [(pose[name], obj.pose.bones[name]) for name in bones]
    current = scene.frame_current, scene.frame_subframe
    try:
        for index, frame in enumerate(frames):
            scene.frame_set(int(frame))
            object_matrix[index] = obj.matrix_world
            for out, pose_bone in matrices:
                out[index] = pose_bone.matrix
            for out, pose_bone, attribute in channels:
                out[index] = getattr(pose_bone, attribute)
    finally:
        scene.frame_set(current[0], subframe=current[1])
    fps = scene.render.fps / scene.render.fps_base
    return (
        PoseSamples(np.asarray(frames), fps, object_matrix, pose),
        ChannelSamples(rotation, location),
    )
