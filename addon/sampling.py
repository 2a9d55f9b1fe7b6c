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
    keyed: list[str],
    frames: np.ndarray,
) -> tuple[PoseSamples, ChannelSamples]:
    """Evaluate ``obj`` at each frame (constraints and drivers included) and read its pose
    (of ``bones``) and channels (of ``keyed``). The scene's current frame is restored."""
    count = len(frames)
    object_matrix = np.empty((count, 4, 4))
    pose = {name: np.empty((count, 4, 4)) for name in bones}
    rotation = {
        name: np.empty((count, 4 if obj.pose.bones[name].rotation_mode == 'QUATERNION' else 3))
        for name in keyed
    }
    location = {name: np.empty((count, 3)) for name in keyed}
    matrices = [(pose[name], obj.pose.bones[name]) for name in bones]
    channels = [
        (rotation[name], location[name], obj.pose.bones[name],
         "rotation_quaternion" if rotation[name].shape[1] == 4 else "rotation_euler")
        for name in keyed
    ]
    current = scene.frame_current, scene.frame_subframe
    try:
        for index, frame in enumerate(frames):
            scene.frame_set(int(frame))
            object_matrix[index] = obj.matrix_world
            for out, pose_bone in matrices:
                out[index] = pose_bone.matrix
            for rotation_out, location_out, pose_bone, attribute in channels:
                rotation_out[index] = getattr(pose_bone, attribute)
                location_out[index] = pose_bone.location
    finally:
        scene.frame_set(current[0], subframe=current[1])
    fps = scene.render.fps / scene.render.fps_base
    return (
        PoseSamples(np.asarray(frames), fps, object_matrix, pose),
        ChannelSamples(rotation, location),
    )
