"""What a bake works on, and the rules that find it: the armature, its source action, the rig,
the frames, the terrain and the steps (:class:`Subject`). The bake (:mod:`.baking`), step
detection, ``footfall report`` (:mod:`.measure`), the overlay, the panels and the operators
all find them here, the same way.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import bpy
import numpy as np

from . import rig as rig_module, rigify, step_storage
from .bone_names import LegBones, side_of
from .core.clip import RigRest
from .core.errors import FootfallError, FrameRangeError, StepsError, TerrainError
from .core.steps import StepsByFoot, validate


@dataclass(frozen=True)
class BakeRequest:
    """What to bake; None means "as the file says": the frames the source action's *Frames*
    setting chooses (:func:`chosen_range`: the action's own range unless set otherwise), the
    armature's Terrain setting, the action's steps."""

    frame_start: int | None = None
    frame_end: int | None = None
    terrain: str | None = None
    steps: StepsByFoot | None = None
    key_tolerance: float | None = None  # world units (0: a key on every frame)


def source_action(obj: bpy.types.Object) -> bpy.types.Action:
    """The animator's action: the assigned one, or the one a Footfall output was baked from
    (re-baking a bake would compound its changes)."""
    action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        raise FootfallError(f"Armature '{obj.name}' has no action to bake: animate it first")
    if action.footfall.baked:
        if action.footfall.source is None:
            raise FootfallError(
                f"'{action.name}' is a Footfall bake whose source action is gone: assign the "
                "original action to bake again"
            )
        return action.footfall.source
    return action


def leg_bones(obj: bpy.types.Object) -> list[LegBones]:
    """The legs set in the armature's Footfall settings, or found from the bone names."""
    stored = obj.footfall.legs
    if not stored:
        return rig_module.find_legs(obj.data, obj)
    return [
        LegBones(
            side_of(leg.foot) or str(index), leg.thigh, leg.shin, leg.foot, leg.toe or None
        )
        for index, leg in enumerate(stored)
    ]


def action_range(action) -> tuple[int, int]:
    """The action's own frames, first and last as whole frames: its manual range where set
    (``Action.use_frame_range``, *Manual Frame Range* in the Action properties), else its
    first and last key. (Blender's ``Action.frame_range`` is exactly that.)"""
    first, last = action.frame_range
    return int(round(first)), int(round(last))


# The frames of each *Frames* choice (``Action.footfall.bake_frames``), as messages name them.
_FRAMES_CHOSEN = {'ACTION': "the action's range", 'SCENE': "the scene's range", 'CUSTOM': "a custom range"}


def chosen_range(scene, action) -> tuple[int, int]:
    """First and last frame that ``action``'s *Frames* setting chooses: its own range
    (:func:`action_range`, the default), the scene's, or its custom Start and End."""
    settings = action.footfall
    if settings.bake_frames == 'SCENE':
        return scene.frame_start, scene.frame_end
    if settings.bake_frames == 'CUSTOM':
        return settings.custom_start, settings.custom_end
    return action_range(action)


def requested_range(scene, request: BakeRequest, action=None) -> tuple[int, int]:
    """First and last frame asked for: the request's, else those ``action`` chooses
    (:func:`chosen_range`). Without an action to ask, the scene's."""
    if action is None:
        default = scene.frame_start, scene.frame_end
    else:
        default = chosen_range(scene, action)
    start = default[0] if request.frame_start is None else request.frame_start
    end = default[1] if request.frame_end is None else request.frame_end
    return start, end


def frame_range(scene, action, request: BakeRequest) -> np.ndarray:
    """The frames to bake, shape (N,): the request's, else those ``action``'s *Frames* setting
    chooses. The one rule for the bake, step detection, the trajectories and ``footfall
    report``. Raises FrameRangeError for a reversed range or one the action does not cover."""
    start, end = requested_range(scene, request, action)
    given = request.frame_start is not None or request.frame_end is not None
    origin = "" if given else f" ({_FRAMES_CHOSEN[action.footfall.bake_frames]})"
    if end < start:
        raise FrameRangeError(
            f"Frame range {start} to {end}{origin} is reversed: the end comes before the start"
        )
    first, last = action_range(action)
    if start < first or end > last:
        fix = "bake a range the action covers" if given else (
            "choose Action under Frames, or press Fit to Action in Problems"
        )
        raise FrameRangeError(
            f"Frames {start} to {end}{origin} are outside action '{action.name}' (frames "
            f"{first} to {last}): {fix}"
        )
    return np.arange(start, end + 1)


def range_refusal(scene, action) -> str | None:
    """Why the bake would refuse the frames ``action`` chooses (what the Problems panel
    shows), or None where they can be baked."""
    try:
        frame_range(scene, action, BakeRequest())
    except FrameRangeError as error:
        return str(error)
    return None


def terrain_collection(obj, request: BakeRequest) -> bpy.types.Collection:
    """The terrain collection: the request's, else the armature's Terrain setting."""
    if request.terrain is not None:
        collection = bpy.data.collections.get(request.terrain)
        if collection is None:
            raise TerrainError(f"No collection named '{request.terrain}' to use as terrain")
        return collection
    if obj.footfall.terrain is None:
        raise TerrainError(
            f"No terrain set for '{obj.name}': pick the collection of ground meshes in the "
            "Footfall panel"
        )
    return obj.footfall.terrain


def _checked_steps(action, request: BakeRequest, legs) -> StepsByFoot:
    """The steps to bake ``legs`` with (the request's, else ``action``'s confirmed ones),
    checked: some there, only these legs' feet, each step valid within the animation."""
    if request.steps is None:
        step_storage.require_confirmed(action)  # suggestions wait for the animator's word
    steps = request.steps if request.steps is not None else step_storage.read_steps(action)
    if not any(steps.values()):
        raise StepsError(
            f"Action '{action.name}' has no steps: mark when each foot plants and lifts, or "
            "import a steps JSON file"
        )
    feet = {leg.foot for leg in legs}
    unknown = sorted(set(steps) - feet)
    if unknown:
        raise StepsError(
            f"Steps name {', '.join(unknown)}, which are not feet of this armature's legs "
            f"({', '.join(sorted(feet))})"
        )
    # Steps may reach past the baked frames (a part of the clip), not past the animation.
    validate(steps, action_range(action))
    return steps


class Subject:
    """An armature and what a bake of it as ``request`` asks works on: each part found once,
    when first asked for, and raising the FootfallError that names what is wrong then (a
    panel asks only for what it shows; a bake checks everything first,
    :func:`.baking.resolve_subject`)."""

    def __init__(self, scene: bpy.types.Scene, obj: bpy.types.Object | None, request: BakeRequest = BakeRequest()):
        if obj is None:
            raise FootfallError("No active object: select the armature to bake")
        if obj.type != 'ARMATURE':
            raise FootfallError(
                f"'{obj.name}' is not an armature ({obj.type.lower()}): select the character's armature"
            )
        self.scene, self.obj, self.request = scene, obj, request

    def find(self, *parts: str) -> None:
        """Find these parts now, in this order: each raises what is wrong with it (a bake
        finds everything before it changes anything)."""
        for part in parts:
            getattr(self, part)

    @functools.cached_property
    def source(self) -> bpy.types.Action:
        """The animator's action (:func:`source_action`)."""
        return source_action(self.obj)

    @functools.cached_property
    def legs(self) -> list[LegBones]:
        """The legs' bones (:func:`leg_bones`)."""
        return leg_bones(self.obj)

    @functools.cached_property
    def controlled(self) -> bool:
        """Whether it is a generated Rigify rig, baked onto its controls."""
        return rigify.is_generated_rigify(self.obj)

    @functools.cached_property
    def rig(self) -> RigRest:
        """The core's description of the legs (a generated Rigify rig: its ORG chains, which its
        controls place through constraints)."""
        footfall = self.obj.footfall
        return rig_module.rig_rest(
            self.obj, self.legs, footfall.sole_height, allow_constraints=self.controlled,
            sole_width=footfall.sole_width, heel_length=footfall.heel_length,
        )

    @functools.cached_property
    def frames(self) -> np.ndarray:
        """The frames to bake, ``(N,)`` (:func:`frame_range`)."""
        return frame_range(self.scene, self.source, self.request)

    @functools.cached_property
    def terrain(self) -> bpy.types.Collection:
        """The terrain collection (:func:`terrain_collection`)."""
        return terrain_collection(self.obj, self.request)

    @functools.cached_property
    def steps(self) -> StepsByFoot:
        """The steps to bake with, checked against the legs and the animation."""
        return _checked_steps(self.source, self.request, self.rig.legs)
