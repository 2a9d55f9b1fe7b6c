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

from . import compat, sampling
from . import rig as rig_module
from .core import contacts, footprint, pose
from .core.errors import FrameRangeError
from .core.solve import LegFK
from .core.steps import StepsByFoot
from .subject import Subject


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


def sample_feet(subject: Subject, action: bpy.types.Action | None = None) -> FootPaths:
    """The feet of the subject's armature on its frames, evaluated with ``action`` playing
    (default: the one assigned). The assigned action and the current frame are restored
    afterwards."""
    obj, rig = subject.obj, subject.rig
    assigned, slot = obj.animation_data.action, compat.assigned_slot(obj)
    swap = action is not None and action != assigned
    if swap:
        compat.assign_action(obj, action, compat.matching_slot(action, slot))
    try:
        samples, _ = sampling.sample_pose(
            subject.scene, obj, rig_module.bones_to_sample(rig), [], [], np.asarray(subject.frames)
        )
    finally:
        if swap:
            compat.assign_action(obj, assigned, slot)
    world = {
        name: pose.to_world(samples.object_matrix, matrices)
        for name, matrices in samples.pose.items()
    }
    return FootPaths(samples.frames, samples.fps, {leg.foot: LegFK.of(world, rig, leg) for leg in rig.legs})


def suggest_steps(subject: Subject, settings: contacts.ContactSettings = contacts.ContactSettings()) -> StepsByFoot:
    """Suggested steps of every foot of the subject, each with its heel strike, plant, roll and
    toe-off, from its FK animation (the source action, also when a Footfall bake is assigned),
    over the frames a bake of it covers (:attr:`.subject.Subject.frames`: the source action's own
    range unless its *Frames* setting, or the subject's request, chooses others). The scene's
    frame rate sets the time scale (a 120 fps capture must be played at 120 fps).

    Raises FootfallError (no action, no legs) and FrameRangeError.
    """
    frames = np.asarray(subject.frames, dtype=int)
    if frames.size < 2:
        raise FrameRangeError("Detect steps over at least two consecutive frames")
    paths = sample_feet(subject, action=subject.source)
    # Heel, ball and toe tip along the foot's middle: how the foot moves, whatever its width.
    centre = [footprint.HEEL, footprint.BALL, footprint.TIP]
    soles = {foot: sole[:, centre] for foot, sole in paths.sole.items()}
    return contacts.detect_steps(soles, paths.frames, paths.fps, settings)
