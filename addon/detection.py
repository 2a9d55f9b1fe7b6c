"""Suggested steps, Blender side: sample where the FK feet go, find their heel-toe cycles
(strike, plant, roll, lift) in the core.

``suggest_steps`` is the one entry point: the ``footfall.detect_steps`` operator and the
command line's ``detect-steps`` both call it. The detection itself is bpy-free
(:mod:`.core.contacts`); this module only evaluates the animation.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from . import baking, compat, sampling
from . import rig as rig_module
from .core import contacts, footprint, pose
from .core.errors import FrameRangeError
from .core.solve import LegFK
from .core.steps import StepsByFoot


@dataclass(frozen=True)
class FootPaths:
    """Where each foot goes in world space, frame by frame.

    frames : array, shape (N,)
    legs : foot bone name -> the leg as animated (:class:`.core.solve.LegFK`: joints, foot
        and toe rotations, footprint)
    """

    frames: np.ndarray
    fps: float
    legs: dict[str, LegFK]

    @property
    def ankle(self) -> dict[str, np.ndarray]:
        """Foot bone name -> (N, 3), the foot bone's head."""
        return {foot: leg.ankle for foot, leg in self.legs.items()}

    @property
    def sole(self) -> dict[str, np.ndarray]:
        """Foot bone name -> (N, 9, 3), the footprint (see :func:`rig.rig_rest`)."""
        return {foot: leg.sole for foot, leg in self.legs.items()}


def sample_feet(
    scene: bpy.types.Scene,
    obj: bpy.types.Object,
    frames: np.ndarray,
    action: bpy.types.Action | None = None,
) -> FootPaths:
    """The feet of ``obj`` on ``frames``, evaluated with ``action`` playing (default: the one
    assigned). The assigned action and the current frame are restored afterwards."""
    rig = baking.describe_rig(obj)
    assigned, slot = obj.animation_data.action, compat.assigned_slot(obj)
    swap = action is not None and action != assigned
    if swap:
        compat.assign_action(obj, action, compat.matching_slot(action, slot))
    try:
        samples, _ = sampling.sample_pose(
            scene, obj, rig_module.bones_to_sample(rig), [], [], np.asarray(frames)
        )
    finally:
        if swap:
            compat.assign_action(obj, assigned, slot)
    world = {
        name: pose.to_world(samples.object_matrix, matrices)
        for name, matrices in samples.pose.items()
    }
    return FootPaths(samples.frames, samples.fps, {leg.foot: LegFK.of(world, rig, leg) for leg in rig.legs})


def suggest_steps(
    scene: bpy.types.Scene,
    obj: bpy.types.Object,
    frames=None,
    settings: contacts.ContactSettings = contacts.ContactSettings(),
) -> StepsByFoot:
    """Suggested steps of every foot of ``obj``, each with its heel strike, plant, roll and
    toe-off, from its FK animation (the source action, also when a Footfall bake is assigned).

    Parameters
    ----------
    frames : consecutive integer frames, optional
        Default: the frames a bake covers (:func:`.baking.frame_range`: the source action's
        own range unless its *Frames* setting chooses others). The scene's frame rate sets
        the time scale (a 120 fps capture must be played at 120 fps).

    Raises FootfallError (no action, no legs) and FrameRangeError.
    """
    source = baking.source_action(obj)
    if frames is None:
        frames = baking.frame_range(scene, source, baking.BakeRequest())
    frames = np.asarray(frames, dtype=int)
    if frames.size < 2 or np.any(np.diff(frames) != 1):
        raise FrameRangeError("Detect steps over at least two consecutive frames")
    paths = sample_feet(scene, obj, frames, action=source)
    # Heel, ball and toe tip along the foot's middle: how the foot moves, whatever its width.
    centre = [footprint.HEEL, footprint.BALL, footprint.TIP]
    soles = {foot: sole[:, centre] for foot, sole in paths.sole.items()}
    return contacts.detect_steps(soles, paths.frames, paths.fps, settings)
