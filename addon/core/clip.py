"""What the core takes and gives, as plain data: the settings, the rig at rest, the sampled
FK animation, and the solve's results (:func:`.solve.solve_clip`).

The Blender side fills :class:`RigRest` and :class:`PoseSamples`; the solve returns a
:class:`ClipSolution`, which the key writer, the key reduction, a Rigify rig's controls and
the report (:mod:`.quality`, through :class:`LegPaths`) read without solving anything again.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import ccd
from .steps import Step


@dataclass(frozen=True)
class BakeSettings:
    """How the bake adapts the animation. Times in seconds, lengths in metres, angles in
    radians."""

    tilt_limit: float = np.radians(30.0)
    blend_time: float = 0.12
    body_smoothing: float = 0.25
    pelvis_smoothing: float = 0.25
    max_extension: float = 0.98
    trace_above: float = 0.6
    trace_below: float = 1.0
    swing_clearance: float = 0.01
    swing_substeps: int = 4
    swing_smoothing: float = 0.2
    # How a swing is reshaped in time where it must rise or come down in place: its knee may
    # turn this much faster than the clip's own fastest knee, and its forward progress may go
    # this much faster to make the held-back time good again.
    swing_knee_speed: float = 1.25
    swing_speedup: float = 2.0
    walk_speed: float = 2.8
    run_speed: float = 3.5
    run_ik_weight: float = 0.5
    ccd: ccd.CCDSettings = field(default_factory=ccd.CCDSettings)


@dataclass(frozen=True)
class SolePoint:
    """A point of the sole, fixed in a bone's rest frame (homogeneous ``local``, shape (4,))."""

    bone: str
    local: np.ndarray


@dataclass(frozen=True)
class LegRig:
    """One leg: the bone chain and its footprint (nine sole points, :mod:`.footprint`).
    ``foot`` names the leg in step annotations."""

    thigh: str
    shin: str
    foot: str
    toe: str | None
    sole: tuple[SolePoint, ...]

    @property
    def bones(self) -> tuple[str, ...]:
        return tuple(b for b in (self.thigh, self.shin, self.foot, self.toe) if b)


@dataclass(frozen=True)
class RigRest:
    """What the bake needs of the armature at rest.

    rest : bone name -> ``Bone.matrix_local``, shape (4, 4), for the pelvis, its parent and
        every leg bone
    parent : bone name -> parent bone name or None
    pelvis : the bone whose location carries the body (an ancestor of every thigh)
    """

    pelvis: str
    legs: tuple[LegRig, ...]
    rest: dict[str, np.ndarray]
    parent: dict[str, str | None]

    def foot_is_target(self, leg: LegRig) -> bool:
        """Whether ``leg``'s foot hangs from another bone than its shin (an IK-target foot,
        as many game rigs key it): the bake moves it to the solved shin's end."""
        return self.parent[leg.foot] != leg.shin


@dataclass(frozen=True)
class PoseSamples:
    """The FK animation, sampled.

    frames : array, shape (N,), consecutive integer frames
    object_matrix : array, shape (N, 4, 4), the armature object's world matrix
    pose : bone name -> armature-space pose matrices, shape (N, 4, 4)
    basis : bone name -> the local transform its channels give, as Blender applies it
        (``PoseBone.matrix_basis``; no location for a connected bone), shape (N, 4, 4), for
        the bones below those the bake turns (a toe: the bake moves it, not its channels)
    basis_rotation, basis_location, basis_scale : bone name -> that transform of a bone the
        bake turns, in parts (a long clip's (N, 4, 4) stacks are large): its rotation as unit
        quaternions (w, x, y, z), shape (N, 4); its translation, (N, 3); the length of each
        of its columns, (N, 1, 3)

    constrained : bones whose constraints place them, so that their channels do not give their
        pose (a generated Rigify rig's ORG chain): the bake turns them on every frame

    Read only: a value that never changes may be one row broadcast over the frames.
    """

    frames: np.ndarray
    fps: float
    object_matrix: np.ndarray
    pose: dict[str, np.ndarray]
    basis: dict[str, np.ndarray]
    basis_rotation: dict[str, np.ndarray]
    basis_location: dict[str, np.ndarray]
    basis_scale: dict[str, np.ndarray]
    constrained: frozenset[str] = frozenset()


@dataclass(frozen=True)
class LegPaths:
    """One leg over the clip as its poses show it, baked and FK: what a bake and a saved file
    (``footfall report``) both tell, and what :func:`.quality.leg_report` measures. Positions
    in world space, shape (N, ...)."""

    planted: np.ndarray  # (N,) on the ground (strike to lift, annotated and traced)
    phases: np.ndarray  # (N,) the contact phase of each frame (steps.SWING, STRIKE, FLAT, ROLL)
    hip: np.ndarray  # (N, 3) final hip joint
    knee: np.ndarray  # (N, 3)
    ankle: np.ndarray  # (N, 3)
    sole: np.ndarray  # (N, 9, 3) final footprint
    fk_knee: np.ndarray  # (N, 3) FK joint positions, for comparisons
    fk_hip: np.ndarray
    fk_ankle: np.ndarray
    fk_sole: np.ndarray  # (N, 9, 3)
    fk_hinge: np.ndarray  # (N, 3) knee hinge axis (world) of the FK pose
    hinge: np.ndarray  # (N, 3) knee hinge axis (world) of the baked pose


@dataclass(frozen=True)
class LegResult(LegPaths):
    """What the bake did to one leg: its paths, and what only the solve knows."""

    unsupported: tuple[Step, ...]  # plants with nothing under the foot: kept FK
    target: np.ndarray  # (N, 3) IK ankle target
    weight: np.ndarray  # (N,) IK weight
    reached: np.ndarray  # (N,) IK target reached (only meaningful where weight > 0)
    swing_lift: np.ndarray  # (N,) how far the swing path was raised to clear the terrain
    swing_delay: np.ndarray  # (N,) frames the swing's progress was held back (negative: ahead)
    landing_frames: np.ndarray  # (K,) frame index of each supported plant
    landing_points: np.ndarray  # (K, 3) predicted landing ankle: the FK ankle traced there


@dataclass(frozen=True)
class ClipSolution:
    """Local channels to key, and what they do.

    rotations : bone name -> basis quaternions, shape (N, 4), (w, x, y, z)
    locations : bone name -> location channels, shape (N, 3), of the bones the bake moves
        (IK-target feet, :meth:`RigRest.foot_is_target`)
    pelvis_location_delta : (N, 3) change of the pelvis bone's location channels
    body_offset : (N,) world-vertical carry of the body over the terrain
    pelvis_drop : (N,) how far the pelvis was lowered below the carried body for reach
    pelvis_required : (N,) the least drop each frame needed (``pelvis_drop`` is a smooth
        curve never below it)
    armature_lift : (N, 3) the body's carry less the pelvis drop, in the armature's space:
        how far the pelvis moves
    poses : bone name -> armature-space pose matrices (N, 4, 4) of every leg bone as solved,
        where the solve was asked to keep them (a Rigify rig's controls are placed from them);
        empty otherwise
    """

    frames: np.ndarray
    rotations: dict[str, np.ndarray]
    pelvis_location_delta: np.ndarray
    body_offset: np.ndarray
    pelvis_drop: np.ndarray
    pelvis_required: np.ndarray
    legs: dict[str, LegResult]
    armature_lift: np.ndarray
    locations: dict[str, np.ndarray] = field(default_factory=dict)
    poses: dict[str, np.ndarray] = field(default_factory=dict)
