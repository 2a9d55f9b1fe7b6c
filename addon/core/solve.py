"""The bake, as the method reads: carry the body, place the feet, lower the pelvis, solve the
legs, blend IK with FK — over all frames at once, on plain arrays.

The Blender side samples the FK pose into :class:`PoseSamples`, describes the rig with
:class:`RigRest`, passes a :class:`~.placement.Terrain` and gets back a
:class:`ClipSolution`: the local channels to key and what they do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from . import arrays, ccd, pelvis, placement, pose, rotations, trajectory
from .errors import RigError, StepsError
from .placement import UP
from .steps import Step, StepsByFoot, planted_mask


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
    walk_speed: float = 2.0
    run_speed: float = 4.0
    run_ik_weight: float = 0.5
    ccd: ccd.CCDSettings = field(default_factory=ccd.CCDSettings)


@dataclass(frozen=True)
class SolePoint:
    """A point of the sole, fixed in a bone's rest frame (homogeneous ``local``, shape (4,))."""

    bone: str
    local: np.ndarray


@dataclass(frozen=True)
class LegRig:
    """One leg: the bone chain and its sole. ``foot`` names the leg in step annotations."""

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


@dataclass(frozen=True)
class LegResult:
    """What the bake did to one leg; positions in world space, shape (N, ...)."""

    planted: np.ndarray  # (N,) planted on terrain (annotated and traced)
    unsupported: tuple[Step, ...]  # plants with nothing under the foot: kept FK
    target: np.ndarray  # (N, 3) IK ankle target
    hip: np.ndarray  # (N, 3) final hip joint
    knee: np.ndarray  # (N, 3)
    ankle: np.ndarray  # (N, 3)
    sole: np.ndarray  # (N, P, 3) final sole points
    fk_knee: np.ndarray  # (N, 3) FK joint positions, for comparisons
    fk_hip: np.ndarray
    fk_ankle: np.ndarray
    fk_sole: np.ndarray  # (N, P, 3)
    fk_hinge: np.ndarray  # (N, 3) knee hinge axis (world) of the FK pose
    hinge: np.ndarray  # (N, 3) knee hinge axis (world) of the baked pose
    weight: np.ndarray  # (N,) IK weight
    reached: np.ndarray  # (N,) IK target reached (only meaningful where weight > 0)
    swing_lift: np.ndarray  # (N,) how far the swing path was raised to clear the terrain
    landing_frames: np.ndarray  # (K,) frame index of each supported plant
    landing_points: np.ndarray  # (K, 3) predicted landing ankle: the FK ankle traced there


@dataclass(frozen=True)
class ClipSolution:
    """Local channels to key, and what they do.

    rotations : bone name -> basis quaternions, shape (N, 4), (w, x, y, z)
    pelvis_location_delta : (N, 3) change of the pelvis bone's location channels
    body_offset : (N,) world-vertical carry of the body over the terrain
    pelvis_drop : (N,) how far the pelvis was lowered below the carried body for reach
    pelvis_required : (N,) the least drop each frame needed (``pelvis_drop`` is a smooth
        curve never below it)
    """

    frames: np.ndarray
    rotations: dict[str, np.ndarray]
    pelvis_location_delta: np.ndarray
    body_offset: np.ndarray
    pelvis_drop: np.ndarray
    pelvis_required: np.ndarray
    legs: dict[str, LegResult]


def _translation(matrices: np.ndarray) -> np.ndarray:
    return matrices[:, :3, 3]


def sole_points(world: dict[str, np.ndarray], leg: LegRig) -> np.ndarray:
    """World sole points, shape (N, P, 3), from the world matrices of the leg's bones."""
    return np.stack([pose.times_constant(world[p.bone], p.local)[:, :3] for p in leg.sole], axis=1)


def hinge_axis_local(thigh_rotation: np.ndarray, thigh_dir: np.ndarray, shin_dir: np.ndarray) -> np.ndarray:
    """The knee hinge axis in the thigh's frame, from the FK pose (where it bends most).

    Fixed in the thigh, the axis keeps the animation's bend plane: the knee cannot flip.
    """
    bend_axis = rotations.cross(thigh_dir, shin_dir)
    strength = rotations.length(bend_axis)
    best = int(np.argmax(strength))
    if strength[best] < 1e-6:
        # A leg that never bends in the clip: Blender's convention, knees bend about bone X.
        return np.array([1.0, 0.0, 0.0])
    axis = np.linalg.solve(thigh_rotation[best], bend_axis[best])  # in the thigh's frame
    return axis / np.linalg.norm(axis)


def place_all_plants(frames, legs_fk, steps: StepsByFoot, terrain, settings):
    """Anchors per foot.

    The terrain found under one plant tells where to start tracing the next, in time order
    (see :func:`placement.place_plants`). Rather than one trace per plant, every plant is
    traced at once, each from the height its predecessor was found at in the previous round,
    until no plant changes: the same anchors as plant-by-plant tracing, in a few batches.
    """
    first, last = int(frames[0]), int(frames[-1])
    plants = sorted(
        (step.plant, foot, step)
        for foot, foot_steps in steps.items()
        for step in foot_steps
        if step.lift > first and step.plant <= last
    )
    anchors = {foot: [] for foot in steps}
    unsupported = {foot: [] for foot in steps}
    if not plants:
        return anchors, unsupported
    # Where the FK foot lands is where it plants: the landing the swing is aimed at.
    references = np.array([min(max(step.plant, first), last) - first for _, _, step in plants])
    ankles = np.array([legs_fk[foot]["ankle"][r] for (_, foot, _), r in zip(plants, references)])
    # Heel, ball, toe tip and the points between: a stone under the arch is found too.
    soles = trajectory.densify_sole(
        np.array([legs_fk[foot]["sole"][r] for (_, foot, _), r in zip(plants, references)])
    )
    def origins_after(placed, lifts):
        # Each plant starts from the last placed plant before it (the floor before any).
        latest = np.maximum.accumulate(np.where(placed, np.arange(len(plants)), -1))
        before = np.concatenate([[-1], latest[:-1]])
        return np.where(before >= 0, lifts[np.maximum(before, 0)], 0.0)

    # A first guess from the topmost surface under each plant; the rounds then settle on what
    # plant-by-plant tracing finds (its rule has one solution: the first plant starts from
    # the floor, each next one from where its predecessor was found).
    sky = dataclasses.replace(settings, trace_above=1e4, trace_below=1e4)
    origins = origins_after(*placement.place_plants(ankles, soles, terrain, np.zeros(len(plants)), sky)[:2])
    for _ in range(len(plants) + 1):
        placed, lifts, tilts = placement.place_plants(ankles, soles, terrain, origins, settings)
        following = origins_after(placed, lifts)
        if np.array_equal(following, origins):
            break
        origins = following
    for (_, foot, step), reference, ankle, ok, lift, tilt in zip(
        plants, references, ankles, placed, lifts, tilts
    ):
        if ok:
            anchors[foot].append(placement.Anchor(step, int(reference), ankle + lift * UP, tilt, float(lift)))
        else:
            unsupported[foot].append(step)
    return anchors, unsupported


def _leg_fk(world, leg: LegRig):
    thigh, shin, foot = world[leg.thigh], world[leg.shin], world[leg.foot]
    return {
        "hip": _translation(thigh),
        "knee": _translation(shin),
        "ankle": _translation(foot),
        "foot_rotation": foot[:, :3, :3],
        "sole": sole_points(world, leg),
    }


def solve_clip(
    samples: PoseSamples,
    rig: RigRest,
    steps: StepsByFoot,
    terrain: placement.Terrain,
    settings: BakeSettings = BakeSettings(),
) -> ClipSolution:
    """Adapt the sampled FK animation to the terrain.

    Raises
    ------
    StepsError
        If a leg has no step inside the frames.
    """
    frames = samples.frames
    _check_uniform_scale(samples.object_matrix)
    world = {
        name: pose.to_world(samples.object_matrix, matrices)
        for name, matrices in samples.pose.items()
    }
    legs_fk = {leg.foot: _leg_fk(world, leg) for leg in rig.legs}
    for leg in rig.legs:
        foot_steps = steps.get(leg.foot, ())
        if not any(s.lift > frames[0] and s.plant <= frames[-1] for s in foot_steps):
            raise StepsError(
                f"Foot '{leg.foot}' has no step in frames {frames[0]}-{frames[-1]}: mark when "
                "it plants and lifts"
            )

    # Part 2: one anchor per plant on the terrain; targets for every frame.
    anchors, unsupported = place_all_plants(frames, legs_fk, steps, terrain, settings)
    blend_frames = settings.blend_time * samples.fps
    targets = {
        leg.foot: placement.foot_targets(
            frames,
            legs_fk[leg.foot]["ankle"],
            legs_fk[leg.foot]["foot_rotation"],
            anchors[leg.foot],
            unsupported[leg.foot],
            blend_frames,
        )
        for leg in rig.legs
    }

    # Part 0: the body follows the ground its feet stand on, smoothed with look-ahead.
    mean_offset = np.mean([targets[leg.foot].offset for leg in rig.legs], axis=0)
    body_offset = pelvis.smooth(mean_offset, settings.body_smoothing * samples.fps)

    # Part 3: each swing raised over what is in its way; part 6: IK weight by speed.
    pelvis_path = _translation(world[rig.pelvis])
    speed_weight = trajectory.speed_weight(
        pelvis_path, samples.fps, settings.walk_speed, settings.run_speed, settings.run_ik_weight
    )
    ik_target, swing_lift = {}, {}
    for leg in rig.legs:
        fk, target = legs_fk[leg.foot], targets[leg.foot]
        carried = fk["ankle"] + target.offset[:, None] * UP + target.correction
        planted = planted_mask(tuple(a.step for a in anchors[leg.foot]), frames)
        swing_lift[leg.foot], pitch = _swing_lift(
            frames, fk, target, carried, anchors[leg.foot], planted, terrain, samples.fps, settings
        )
        ik_target[leg.foot] = carried + swing_lift[leg.foot][:, None] * UP
        targets[leg.foot] = dataclasses.replace(
            target, rotation=pitch @ target.rotation, weight=target.weight * speed_weight
        )
    pelvis_required = _required_pelvis_drop(rig, legs_fk, targets, ik_target, body_offset, settings)
    pelvis_drop = pelvis.drop_envelope(pelvis_required, settings.pelvis_smoothing * samples.fps)
    lift = (body_offset - pelvis_drop)[:, None] * UP
    to_armature = world_to_armature(samples.object_matrix)
    armature_lift = to_armature_space(lift, to_armature)

    # Parts 4 and 5: CCD per leg from the FK pose carried with the pelvis, then slerp to FK.
    new_rotations, solved = {}, {}
    for leg in rig.legs:
        leg_rotations, solved[leg.foot] = _solve_leg(
            leg, rig, samples, world, to_armature, legs_fk[leg.foot], targets[leg.foot],
            ik_target[leg.foot], lift, settings,
        )
        new_rotations.update(leg_rotations)

    results = {}
    for leg in rig.legs:
        fk = legs_fk[leg.foot]
        reached, hinge_local, fk_hinge = solved[leg.foot]
        foot_steps = tuple(s for s in steps[leg.foot] if s not in unsupported[leg.foot])
        results[leg.foot] = LegResult(
            planted=planted_mask(foot_steps, frames),
            unsupported=tuple(unsupported[leg.foot]),
            target=ik_target[leg.foot],
            **_solved_paths(rig, samples, new_rotations, armature_lift, leg, hinge_local),
            fk_knee=fk["knee"],
            fk_hip=fk["hip"],
            fk_ankle=fk["ankle"],
            fk_sole=fk["sole"],
            fk_hinge=fk_hinge,
            weight=targets[leg.foot].weight,
            reached=reached,
            swing_lift=swing_lift[leg.foot],
            landing_frames=np.array([a.reference for a in anchors[leg.foot]], dtype=int),
            landing_points=np.array([a.ankle for a in anchors[leg.foot]]).reshape(-1, 3),
        )

    pelvis_parent = rig.parent[rig.pelvis]
    pelvis_delta = pose.local_translation_delta(
        armature_lift,
        samples.pose[pelvis_parent][:, :3, :3] if pelvis_parent else None,
        rig.rest[rig.pelvis],
        rig.rest[pelvis_parent] if pelvis_parent else None,
    )
    return ClipSolution(
        frames, new_rotations, pelvis_delta, body_offset, pelvis_drop, pelvis_required, results
    )


def _solved_paths(rig, samples, new_rotations, armature_lift, leg, hinge_local) -> dict:
    """The joints, sole and knee hinge of one leg as baked, for its :class:`LegResult`.

    One leg at a time, and only these paths kept: for a long clip the (N, 4, 4) stacks of
    every leg bone would be the largest thing the solve holds.
    """
    world = evaluate_legs(rig, samples, new_rotations, armature_lift, legs=(leg,))
    return {  # (copies: views would keep the stacks)
        "hip": _translation(world[leg.thigh]).copy(),
        "knee": _translation(world[leg.shin]).copy(),
        "ankle": _translation(world[leg.foot]).copy(),
        "sole": sole_points(world, leg),
        "hinge": pose.times_constant(pose.orthonormalize(world[leg.thigh][:, :3, :3]), hinge_local),
    }


def _swing_lift(frames, fk, target, ankle, anchors, planted, terrain, fps, settings):
    """Part 3: the vertical lift of one foot's swing path that clears the terrain, and the
    pitch that turns the foot with the raised path."""
    relative = fk["sole"] - fk["ankle"][:, None]
    # The clearance the animation itself had over its own floor (the FK sole's height on the
    # plants), up to the margin: where the terrain is the floor it was animated on, the
    # swing stays exactly as animated.
    fk_floor = placement.interpolate_across_swings(
        frames, [a.step for a in anchors], [fk["sole"][a.reference, :, 2].min() for a in anchors]
    )
    own_clearance = np.clip(arrays.reduce_last_axis(np.minimum, fk["sole"][..., 2]) - fk_floor, 0.0, None)
    distance = trajectory.frames_to_plant(planted)
    margin = np.minimum(
        own_clearance,
        trajectory.clearance_margin(distance, settings.swing_clearance, settings.blend_time * fps),
    )

    # Sub-steps every tenth of a foot along the path: the same sampling at any scale.
    foot_length = rotations.length(fk["sole"][:, -1] - fk["sole"][:, 0]).max()
    spacing = max(foot_length, 1e-6) / 10

    def lift_clearing(rotation, base_lift, frames_to_check):
        # The planned sole: the FK sole carried with the ankle and turned with the foot.
        sole = (ankle + base_lift[:, None] * UP)[:, None] + rotations.rotate_points(rotation, relative)
        needed = trajectory.required_raise(
            trajectory.densify_sole(sole), frames_to_check, margin, terrain, settings.trace_above,
            settings.trace_below, settings.swing_substeps, spacing,
        )
        return trajectory.swing_lift(needed, distance, settings.swing_smoothing * fps)

    lift = lift_clearing(target.rotation, np.zeros(len(frames)), ~planted)
    pitch = trajectory.path_pitch(ankle, lift, settings.tilt_limit)
    # Pitching the foot moves its toe or heel: clear the terrain again where that moves a sole
    # point by more than a thousandth of the foot (most raised frames barely pitch). A turn
    # R moves a point at r by at most |R - I| |r|, and |R - I|^2 = 2 (3 - trace R).
    trace = pitch[:, 0, 0] + pitch[:, 1, 1] + pitch[:, 2, 2]
    turn = np.sqrt(np.clip(2.0 * (3.0 - trace), 0.0, None))
    reach = rotations.length(relative).max()
    pitched = turn * reach > 1e-3 * foot_length
    pitched[1:] |= pitched[:-1]
    pitched[:-1] |= pitched[1:]
    lift = lift + lift_clearing(pitch @ target.rotation, lift, pitched & ~planted)
    return lift, pitch


def _required_pelvis_drop(rig, legs_fk, targets, ik_target, body_offset, settings):
    """Part 2: how far the carried pelvis must come down, each frame, for every leg to reach.

    The reach is never less than the clip's own longest leg, so a leg the animation
    stretches is not pulled shorter, and never more than ``max_extension`` of the leg
    otherwise, so the knee keeps a little bend and does not pop straight.
    """
    required = np.zeros(len(body_offset))
    for leg in rig.legs:
        fk, target = legs_fk[leg.foot], targets[leg.foot]
        length = np.median(
            rotations.length(fk["knee"] - fk["hip"]) + rotations.length(fk["ankle"] - fk["knee"])
        )
        reach = max(
            settings.max_extension * length,
            float(np.max(rotations.length(fk["ankle"] - fk["hip"]))),
        )
        carried_hip = fk["hip"] + body_offset[:, None] * UP
        drop, _ = pelvis.required_drop(carried_hip, ik_target[leg.foot], reach)
        required = np.maximum(required, np.where(target.weight > 0, drop, 0.0))
    return required


def _relative(rig: RigRest, name: str) -> np.ndarray:
    parent = rig.parent[name]
    return pose.rest_relative(rig.rest[name], rig.rest[parent] if parent else None)


def _solve_leg(leg, rig, samples, world, to_armature, fk, target, ik_target, lift, settings):
    """CCD for one leg, blended with FK: the new local rotations of thigh, shin and foot."""
    thigh_rotation = world[leg.thigh][:, :3, :3]
    thigh_frame = pose.orthonormalize(thigh_rotation)
    hinge_local = hinge_axis_local(thigh_frame, fk["knee"] - fk["hip"], fk["ankle"] - fk["knee"])
    hinge = pose.times_constant(thigh_frame, hinge_local)
    solution = ccd.solve_leg(
        fk["hip"] + lift, fk["knee"] + lift, fk["ankle"] + lift, ik_target, hinge, settings.ccd
    )
    parent = rig.parent[leg.thigh]
    parent_ik = samples.pose[parent][:, :3, :3] if parent else None  # the pelvis only moves
    changed = np.zeros(len(samples.frames), dtype=bool)
    new_rotations = {}
    for name, turn in ((leg.thigh, solution.thigh_rotation), (leg.shin, solution.shin_rotation),
                       (leg.foot, target.rotation)):
        # World-space turns of the bone: it keeps its FK rotation on every frame where neither
        # it nor a bone above it turned (most frames of the thigh and shin on a carried walk).
        changed |= arrays.reduce_last_axis(np.logical_or, (turn != np.eye(3)).reshape(-1, 9))
        rows = np.flatnonzero(changed)
        parent_rest = rig.rest[rig.parent[name]] if rig.parent[name] else None
        ik_rotation = turn[rows] @ world[name][rows, :3, :3]
        if to_armature is not None:
            ik_rotation = to_armature[rows] @ ik_rotation
        ik_local = pose.local_rotation(
            ik_rotation, None if parent_ik is None else parent_ik[rows], rig.rest[name], parent_rest
        )
        fk_quaternion = samples.basis_rotation[name]
        # Part 5: slerp per joint from FK to IK by the leg's weight.
        new_rotations[name] = fk_quaternion.copy()
        new_rotations[name][rows] = rotations.quat_slerp(
            fk_quaternion[rows], rotations.quat_from_matrix(ik_local), target.weight[rows]
        )
        # The next bone's parent as solved: this bone's FK pose where it did not turn.
        parent_ik = samples.pose[name][:, :3, :3].copy()
        parent_ik[rows] = ik_rotation
    return new_rotations, (solution.reached, hinge_local, hinge)


def world_to_armature(object_matrix: np.ndarray) -> np.ndarray | None:
    """The turn from world into armature space on each frame, ``(N, 3, 3)``; None for an
    armature object at the origin, whose armature space is world space."""
    return None if pose.at_origin(object_matrix) else pose.invert(object_matrix[:, :3, :3])


def to_armature_space(world_offset: np.ndarray, to_armature: np.ndarray | None) -> np.ndarray:
    """World offsets ``(N, 3)`` as armature-space offsets, frame by frame
    (``to_armature`` from :func:`world_to_armature`)."""
    if to_armature is None:
        return world_offset
    return (to_armature @ world_offset[..., None])[..., 0]


def evaluate_legs(rig, samples, new_rotations, armature_lift, legs=None):
    """World matrices of every bone of ``legs`` (by default all the rig's) as Blender will
    evaluate the keys: the same composition, ``parent_pose @ rest_relative @ basis``, with
    the new rotations."""
    count = len(samples.frames)
    solved_world = {}
    for leg in rig.legs if legs is None else legs:
        parent = rig.parent[leg.thigh]
        if parent is None:
            parent_pose = np.tile(np.eye(4), (count, 1, 1))
        else:
            parent_pose = samples.pose[parent].copy()
            if _is_descendant(rig, parent, rig.pelvis):
                parent_pose[:, :3, 3] += armature_lift
        for name in leg.bones:
            if name not in samples.basis_rotation:
                basis = samples.basis[name]
            else:
                basis = pose.compose_basis(
                    rotations.matrix_from_quat(new_rotations.get(name, samples.basis_rotation[name])),
                    samples.basis_location[name],
                    samples.basis_scale[name],
                )
            parent_pose = pose.times_constant(parent_pose, _relative(rig, name)) @ basis
            solved_world[name] = pose.to_world(samples.object_matrix, parent_pose)
    return solved_world


def _check_uniform_scale(object_matrix: np.ndarray) -> None:
    """Refuse a stretched armature object: its bones' angles are not what they look like, and
    the leg solve in world space would not map back onto rotations."""
    # Uniform scale s: M^T M is s^2 times the identity (its eigenvalues are the squared scales).
    object_matrix = arrays.first_if_repeated(object_matrix)
    if (object_matrix == object_matrix[0]).all():  # an armature object that does not move
        object_matrix = object_matrix[:1]
    linear = object_matrix[:, :3, :3]
    gram = np.swapaxes(linear, -1, -2) @ linear
    squared = np.trace(gram, axis1=-2, axis2=-1) / 3.0
    deviation = np.abs(gram - squared[:, None, None] * np.eye(3)).reshape(-1, 9)
    if np.any(arrays.reduce_last_axis(np.maximum, deviation) > 2e-4 * squared):
        raise RigError(
            "The armature object is scaled unevenly: apply the scale (Ctrl A) or make it uniform"
        )


def _is_descendant(rig: RigRest, bone: str, ancestor: str) -> bool:
    while bone is not None:
        if bone == ancestor:
            return True
        bone = rig.parent.get(bone)
    return False
