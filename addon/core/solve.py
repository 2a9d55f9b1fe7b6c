"""The bake, as the method reads (steps 3 to 9 of the README's "How it works"): place the
feet, carry the body, plan the swings with the pelvis, solve the legs, blend IK with FK — over
all frames at once, on plain arrays.

The Blender side samples the FK pose into :class:`~.clip.PoseSamples`, describes the rig
with :class:`~.clip.RigRest`, passes a :class:`~.placement.Terrain` and gets back a
:class:`~.clip.ClipSolution`: the local channels to key and what they do.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import arrays, ccd, footprint, pelvis, placement, pose, rotations, trajectory
from .errors import RigError, StepsError
from .placement import UP
from .clip import BakeSettings, ClipSolution, LegResult, LegRig, PoseSamples, RigRest, SolePoint
from .steps import Step, StepsByFoot, contact_mask, contact_phases


@dataclass(frozen=True)
class _Spans:
    """The settings' times (given in seconds) as frames of the clip, converted once; and the
    clip's ``fps``, for the method's own times."""

    blend: float
    body_smoothing: float
    pelvis_smoothing: float
    swing_smoothing: float
    fps: float

    @classmethod
    def of(cls, settings: BakeSettings, fps: float) -> "_Spans":
        return cls(settings.blend_time * fps, settings.body_smoothing * fps, settings.pelvis_smoothing * fps,
                   settings.swing_smoothing * fps, fps)


def _translation(matrices: np.ndarray) -> np.ndarray:
    return matrices[:, :3, 3]


def sole_points(world: dict[str, np.ndarray], leg: LegRig) -> np.ndarray:
    """World footprint, shape (N, 9, 3), from the world matrices of the leg's bones."""
    return np.stack([_sole_point(world[p.bone], p) for p in leg.sole], axis=1)


def _sole_point(bone_world: np.ndarray, point: SolePoint) -> np.ndarray:
    """Where ``point`` is, shape (N, 3), on its bone posed at ``bone_world`` (N, 4, 4)."""
    return pose.times_constant(bone_world, point.local)[:, :3]


def foot_geometry(rig: RigRest, leg: LegRig) -> footprint.FootGeometry:
    """Where ``leg``'s sole points sit on its foot and toe."""
    toe_rest = pose.rest_relative(rig.rest[leg.toe], rig.rest[leg.foot]) if leg.toe else None
    return footprint.FootGeometry(
        np.array([p.local[:3] for p in leg.sole]), np.array([p.bone == leg.toe for p in leg.sole]), toe_rest
    )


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
    axis = pose.invert(thigh_rotation[best]) @ bend_axis[best]  # in the thigh's frame
    return axis / np.linalg.norm(axis)


@dataclass(frozen=True)
class LegFK:
    """One leg as animated, world space, shape (N, ...).

    hip, knee, ankle : (N, 3) joints
    foot : the foot as :class:`placement.FootPath` (ankle, foot and toe rotations)
    sole : (N, 9, 3) the footprint as animated
    geometry : where the sole points sit on the foot and toe
    """

    hip: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    foot: placement.FootPath
    sole: np.ndarray
    geometry: footprint.FootGeometry

    @classmethod
    def of(cls, world: dict[str, np.ndarray], rig: RigRest, leg: LegRig, toe_solved: bool = True) -> "LegFK":
        """The leg ``leg`` in the world matrices ``world``; ``toe_solved``: whether the bake
        turns its toe (a rig whose controls carry the toe keeps the animated one)."""
        # The joints copied out of their (N, 4, 4) stacks: the bake's results keep them, and
        # views would keep the stacks, a long clip's largest arrays, after the solve.
        ankle = _translation(world[leg.foot]).copy()
        path = placement.FootPath(
            ankle, world[leg.foot][:, :3, :3], world[leg.toe][:, :3, :3] if leg.toe else None,
            toe_solved=toe_solved and leg.toe is not None,
        )
        return cls(
            _translation(world[leg.thigh]).copy(), _translation(world[leg.shin]).copy(), ankle, path,
            sole_points(world, leg), foot_geometry(rig, leg),
        )

    def flat_sole(self, rows: np.ndarray) -> np.ndarray:
        """The footprint on frames ``rows`` as it stands: with the toes flat on the foot where
        the bake turns them, as animated otherwise, ``(K, 9, 3)``."""
        toe = None if self.foot.toe_solved or self.foot.toe is None else self.foot.toe[rows]
        return self.geometry.sole(self.ankle[rows], self.foot.foot[rows], toe)


def flattest_frames(fk: LegFK, frames: np.ndarray, steps: list[Step]) -> np.ndarray:
    """Per step, the index (into ``frames``) of the frame it stands flattest on, among its flat
    frames inside the clip (``plant <= f < roll``): its heel and ball most level.
    The anchor is taken from there, not from a first planted frame whose foot is still
    settling."""
    first, last = int(frames[0]), int(frames[-1])
    low = np.array([min(max(s.plant, first), last) for s in steps]) - first
    high = np.array([min(max(s.heel_off - 1, s.plant, first), last) for s in steps]) - first
    owner, index = arrays.concatenated_ranges(low, high - low + 1)
    heights = fk.sole[index, footprint.HEEL_AND_BALL, 2]
    spread = arrays.reduce_last_axis(np.maximum, heights) - arrays.reduce_last_axis(np.minimum, heights)
    best = np.lexsort((spread, owner))
    return index[best[np.concatenate([[True], owner[best][1:] != owner[best][:-1]])]]


def place_all_plants(frames, legs_fk: dict[str, LegFK], steps: StepsByFoot, terrain, settings):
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
        if step.in_clip(first, last)
    )
    anchors = {foot: [] for foot in steps}
    unsupported = {foot: [] for foot in steps}
    if not plants:
        return anchors, unsupported
    references, ankles, outlines, toe_joints = _plant_poses(plants, legs_fk, frames)
    # The whole footprint flat, with the points between its rows: a stone under the arch is
    # found too.
    soles = footprint.densify(outlines)
    # A first guess from the topmost surface under each plant; the rounds then settle on what
    # plant-by-plant tracing finds (its rule has one solution: the first plant starts from
    # the floor, each next one from where its predecessor was found).
    sky = (1e4, 1e4)
    origins = _origins_after(*placement.place_plants(ankles, soles, terrain, np.zeros(len(plants)), settings, sky)[:2])
    for _ in range(len(plants) + 1):
        placed, lifts, tilts = placement.place_plants(ankles, soles, terrain, origins, settings)
        following = _origins_after(placed, lifts)
        if np.array_equal(following, origins):
            break
        origins = following
    strike_edges, roll_edges = placement.edge_pivots(
        ankles, outlines, terrain, origins, lifts, tilts, toe_joints
    )
    for (_, foot, step), reference, ankle, ok, lift, tilt, strike_edge, roll_edge in zip(
        plants, references, ankles, placed, lifts, tilts, strike_edges, roll_edges
    ):
        if ok:
            anchors[foot].append(placement.Anchor(
                step, int(reference), ankle + lift * UP, tilt, float(lift), strike_edge, roll_edge))
        else:
            unsupported[foot].append(step)
    return anchors, unsupported


def _plant_poses(plants, legs_fk: dict[str, LegFK], frames):
    """Per plant ``(plant, foot, step)``, in order: the frame its anchor is taken from
    (:func:`flattest_frames`) ``(K,)``, and there the FK ankle ``(K, 3)``, the footprint with
    the toes flat ``(K, 9, 3)`` and the point the toes turn about over an edge ``(K, 3)``."""
    references = np.empty(len(plants), dtype=np.int64)
    ankles = np.empty((len(plants), 3))
    outlines = np.empty((len(plants), footprint.POINTS, 3))
    # Toes that lie flat through the roll go down over an edge as their joint does (see
    # placement.edge_pivots); toes as animated, as the ball's sole point does.
    toe_joints = np.empty((len(plants), 3))
    for foot in {foot for _, foot, _ in plants}:
        mine = [i for i, (_, f, _) in enumerate(plants) if f == foot]
        references[mine] = flattest_frames(legs_fk[foot], frames, [plants[i][2] for i in mine])
        ankles[mine] = legs_fk[foot].ankle[references[mine]]
        outlines[mine] = legs_fk[foot].flat_sole(references[mine])
        toe_joints[mine] = (
            legs_fk[foot].geometry.toe_joint(ankles[mine], legs_fk[foot].foot.foot[references[mine]])
            if legs_fk[foot].foot.toe_solved else outlines[mine][:, footprint.BALL]
        )
    return references, ankles, outlines, toe_joints


def _origins_after(placed: np.ndarray, lifts: np.ndarray) -> np.ndarray:
    """Where each plant's trace starts, ``(K,)``: from the last placed plant before it (the
    floor before any), given which plants were placed and at what lift."""
    latest = np.maximum.accumulate(np.where(placed, np.arange(len(placed)), -1))
    before = np.concatenate([[-1], latest[:-1]])
    return np.where(before >= 0, lifts[np.maximum(before, 0)], 0.0)


# Rounds of swing timing and pelvis: the second times the swings on the pelvis the first gave.
# (More rounds do not settle: a pelvis lowered for a slower swing lets the next timing speed it
# up again.)
_SWING_TIMING_ROUNDS = 2


def solve_clip(
    samples: PoseSamples,
    rig: RigRest,
    steps: StepsByFoot,
    terrain: placement.Terrain,
    settings: BakeSettings = BakeSettings(),
    keep_poses: bool = False,
) -> ClipSolution:
    """Adapt the sampled FK animation to the terrain. With ``keep_poses`` the solution also
    holds every leg bone's solved pose (:attr:`~.clip.ClipSolution.poses`, for a Rigify rig's
    controls).

    Raises
    ------
    StepsError
        If a leg has no step inside the frames.
    """
    frames, fps = samples.frames, samples.fps
    _check_uniform_scale(samples.object_matrix)
    world = {name: pose.to_world(samples.object_matrix, matrices) for name, matrices in samples.pose.items()}
    legs_fk = {
        leg.foot: LegFK.of(world, rig, leg, toe_solved=leg.toe in samples.basis_rotation) for leg in rig.legs
    }
    _require_steps(rig, steps, frames)

    # 3. One anchor per step on the terrain (the feet's targets on every frame of its cycle come
    # with the swings).
    anchors, unsupported = place_all_plants(frames, legs_fk, steps, terrain, settings)
    offsets = {
        leg.foot: _carried_height(frames, legs_fk[leg.foot], anchors[leg.foot], terrain, settings)
        for leg in rig.legs
    }

    # 4. The body follows the ground its feet stand on, smoothed with look-ahead.
    spans = _Spans.of(settings, fps)
    body_offset = pelvis.smooth(np.mean(list(offsets.values()), axis=0), spans.body_smoothing)

    # 5-7. Each swing planned whole over what is in its way, with the pelvis; IK weighted by speed.
    speed_weight = trajectory.speed_weight(
        _translation(world[rig.pelvis]), fps, settings.walk_speed, settings.run_speed, settings.run_ik_weight
    )
    ik, plans, pelvis_drop, pelvis_required = _timed_swings(
        frames, rig, legs_fk, anchors, unsupported, offsets, body_offset, speed_weight, terrain, spans, settings
    )

    # 8-9. CCD per leg from the FK pose carried with the pelvis, then slerp to FK.
    composed, solved = _solve_legs(rig, samples, world, legs_fk, ik, (body_offset - pelvis_drop)[:, None] * UP,
                                   settings)
    poses = {} if keep_poses else None
    results = {
        leg.foot: _leg_result(
            leg, rig, samples, legs_fk[leg.foot], anchors[leg.foot], unsupported[leg.foot], ik[leg.foot],
            plans[leg.foot], solved[leg.foot], composed, poses,
        )
        for leg in rig.legs
    }
    return ClipSolution(
        frames, composed.rotations, _pelvis_delta(rig, samples, composed.armature_lift), body_offset, pelvis_drop,
        pelvis_required, results, composed.armature_lift, composed.locations, poses or {},
    )


def _solve_legs(rig, samples, world, legs_fk, ik, lift, settings):
    """Every leg solved (:func:`_solve_leg`) with the pelvis carried by ``lift`` ``(N, 3)``
    (world): the new channels as :class:`_Composed`, and per foot what the solve found
    (reach, hinge and FK hinge). An IK-target foot is moved onto its solved shin's end."""
    to_armature = world_to_armature(samples.object_matrix)
    armature_lift = to_armature_space(lift, to_armature)
    new_rotations, solved = {}, {}
    for leg in rig.legs:
        leg_rotations, solved[leg.foot] = _solve_leg(
            leg, rig, samples, world, to_armature, legs_fk[leg.foot], ik[leg.foot], lift, settings,
        )
        new_rotations.update(leg_rotations)
    new_locations = {
        leg.foot: _target_foot_location(rig, samples, new_rotations, armature_lift, leg)
        for leg in rig.legs if rig.foot_is_target(leg)
    }
    return _Composed(new_rotations, new_locations, armature_lift), solved


def _require_steps(rig: RigRest, steps: StepsByFoot, frames: np.ndarray) -> None:
    """Raise :class:`StepsError` for a leg with no step inside the frames."""
    for leg in rig.legs:
        if not any(s.in_clip(frames[0], frames[-1]) for s in steps.get(leg.foot, ())):
            raise StepsError(
                f"Foot '{leg.foot}' has no step in frames {frames[0]}-{frames[-1]}: mark when "
                "it plants and lifts"
            )


@dataclass(frozen=True)
class _Composed:
    """The new channels of the legs, as :func:`_posed_bones` composes them: rotations and
    locations by bone, and the armature-space lift ``(N, 3)`` the pelvis carries."""

    rotations: dict[str, np.ndarray]
    locations: dict[str, np.ndarray]
    armature_lift: np.ndarray


def _leg_result(leg, rig, samples, fk: LegFK, anchors, unsupported, ik: "_FootIK", plan, solved, composed: _Composed,
                poses: dict | None) -> LegResult:
    """One leg's :class:`LegResult`: its baked paths and what the solve did to it (``solved``:
    :func:`_solve_leg`'s reach, hinge and FK hinge). ``poses``, where given, takes its bones'
    solved poses."""
    frames = samples.frames
    reached, hinge_local, fk_hinge = solved
    supported = tuple(a.step for a in anchors)
    return LegResult(
        planted=contact_mask(supported, frames),
        phases=contact_phases(supported, frames),
        unsupported=tuple(unsupported),
        target=ik.ankle,
        **_solved_paths(rig, samples, composed, leg, hinge_local, poses),
        fk_knee=fk.knee,
        fk_hip=fk.hip,
        fk_ankle=fk.ankle,
        fk_sole=fk.sole,
        fk_hinge=fk_hinge,
        weight=ik.weight,
        reached=reached,
        swing_lift=plan.lift,
        swing_delay=np.arange(len(frames)) - plan.progress,
        landing_frames=np.array([a.reference for a in anchors], dtype=int),
        landing_points=np.array([a.ankle for a in anchors]).reshape(-1, 3),
    )


def _pelvis_delta(rig: RigRest, samples: PoseSamples, armature_lift: np.ndarray) -> np.ndarray:
    """The change of the pelvis bone's location channels that carries it by ``armature_lift``."""
    pelvis_parent = rig.parent[rig.pelvis]
    return pose.local_translation_delta(
        armature_lift,
        samples.pose[pelvis_parent][:, :3, :3] if pelvis_parent else None,
        rig.rest[rig.pelvis],
        rig.rest[pelvis_parent] if pelvis_parent else None,
    )


def _timed_swings(frames, rig, legs_fk, anchors, unsupported, offsets, body_offset, speed_weight, terrain, spans,
                  settings):
    """The feet's targets through each step's cycle (:func:`placement.foot_targets`) with
    their swings raised and timed, weighted by their steps (0 where the foot has no ground to
    stand on) and the speed (:func:`_blend_within_hidden_error`); each swing's plan; and the
    pelvis drop (with the least drop each frame needs) that goes with them.

    (The targets and the carried paths, a long clip's largest arrays, live only in here.)
    """
    targets = {
        leg.foot: placement.foot_targets(
            frames, legs_fk[leg.foot].foot, legs_fk[leg.foot].geometry, anchors[leg.foot],
            unsupported[leg.foot], spans.blend,
        )
        for leg in rig.legs
    }
    carried = {
        leg.foot: _carried_foot(frames, legs_fk[leg.foot], targets[leg.foot], offsets[leg.foot],
                                anchors[leg.foot], terrain, spans, settings)
        for leg in rig.legs
    }
    weights = {leg.foot: targets[leg.foot].weight * speed_weight for leg in rig.legs}
    # The pelvis as the raised swings want it with their animated timing: the knees of the
    # swings' timing are judged with it.
    raised = {foot: path.raised_ik(weights[foot]) for foot, path in carried.items()}
    pelvis_drop, _ = _pelvis_drop(rig, legs_fk, raised, body_offset, settings, spans, knee_rounds=0)
    # The swings timed for that pelvis, the pelvis lowered for them; then the swings timed again
    # for the pelvis they got, which a climb lowers far more than the first guess (the knee is
    # judged by how bent it really is), and the pelvis once more for those.
    for _ in range(_SWING_TIMING_ROUNDS):
        ik, plans = {}, {}
        for leg in rig.legs:
            ik[leg.foot], plans[leg.foot] = carried[leg.foot].timed(
                legs_fk[leg.foot], (body_offset - pelvis_drop)[:, None] * UP, weights[leg.foot], settings
            )
        pelvis_drop, pelvis_required = _pelvis_drop(rig, legs_fk, ik, body_offset, settings, spans)
    lift = (body_offset - pelvis_drop)[:, None] * UP
    for leg in rig.legs:
        ik[leg.foot] = _blend_within_hidden_error(
            ik[leg.foot], legs_fk[leg.foot].ankle + lift, targets[leg.foot].weight, speed_weight, spans.fps
        )
    return ik, plans, pelvis_drop, pelvis_required


def _solved_paths(rig, samples, composed: _Composed, leg, hinge_local, poses: dict | None) -> dict:
    """The joints, sole and knee hinge of one leg as baked, for its :class:`LegResult`.

    One leg at a time, and only these paths kept (unless ``poses`` takes the bones'
    armature-space poses): for a long clip the (N, 4, 4) stacks of every leg bone would be the
    largest thing the solve holds.
    """
    sole = np.full((len(samples.frames), len(leg.sole), 3), np.nan)
    paths = {"sole": sole}
    # Bone by bone, each bone's stack let go once the next is posed: what the paths need is
    # taken from each as it comes. (Copies: views would keep the stacks.)
    joints = {leg.thigh: "hip", leg.shin: "knee", leg.foot: "ankle"}
    for name, posed in _posed_bones(rig, samples, composed.rotations, composed.locations, composed.armature_lift, leg):
        if poses is not None:
            poses[name] = posed
        world = pose.to_world(samples.object_matrix, posed)
        if name in joints:
            paths[joints[name]] = _translation(world).copy()
        if name == leg.thigh:
            paths["hinge"] = pose.times_constant(pose.orthonormalize(world[:, :3, :3]), hinge_local)
        for index, point in enumerate(leg.sole):
            if point.bone == name:
                sole[:, index] = _sole_point(world, point)
    return paths


def _carried_height(frames, fk: LegFK, anchors, terrain, settings) -> np.ndarray:
    """How far the foot's path is carried up over the terrain, ``(N,)``: each step's lift,
    held through its contact and eased across the swings.

    A swing the clip cuts after its last step is eased towards the step the walk would take
    next, predicted from the foot's last stride (as long, as far, the same way) and traced
    there, as a swing eases to its landing, rather than holding the last step's height while
    the ground goes on rising or falling; the same before the first step. With a single step
    there is no stride: the terrain under the FK footprint on the clip's end frame is traced.
    """
    if not anchors:
        return np.zeros(len(frames))
    steps = [a.step for a in anchors]
    values = [a.lift for a in anchors]
    if steps[0].contact > frames[0]:
        step, sole = _predicted_step(fk, frames, anchors[:2][::-1], ahead=False)
        lift = _traced_lift(fk, sole, anchors[0], terrain, settings)
        if lift is not None:
            steps, values = [step] + steps, [lift] + values
    if steps[-1].lift - 1 < frames[-1]:
        step, sole = _predicted_step(fk, frames, anchors[-2:], ahead=True)
        lift = _traced_lift(fk, sole, anchors[-1], terrain, settings)
        if lift is not None:
            steps, values = steps + [step], values + [lift]
    return placement.interpolate_across_swings(frames, steps, values)


def _predicted_step(fk: LegFK, frames, pair, ahead: bool) -> tuple[Step, np.ndarray]:
    """The step beyond the clip's end (``ahead``) or before its start, one stride on from the
    boundary step ``pair[-1]`` as ``pair[0]`` (its neighbour) was one stride before it, and the
    FK footprint moved to where it would stand, ``(9, 3)``. With no neighbour: a step on the
    clip's end frame, where the FK footprint is then."""
    nearest = pair[-1]
    if len(pair) < 2:
        edge = int(frames[-1] if ahead else frames[0])
        step = Step(edge, edge + 1) if ahead else Step(edge - 1, edge)
        return step, fk.sole[-1 if ahead else 0]
    other = pair[0]
    moved = fk.ankle[nearest.reference] - fk.ankle[other.reference]
    moved[2] = 0.0
    plant = 2 * nearest.step.plant - other.step.plant
    return Step(plant, plant + 1), fk.flat_sole(np.array([nearest.reference]))[0] + moved


def _traced_lift(fk: LegFK, sole: np.ndarray, nearest, terrain, settings) -> float | None:
    """The lift a step standing on ``sole`` (9, 3; FK, on the animation's floor) would get:
    the highest terrain under it, traced from the height of the step ``nearest`` it follows,
    less that floor; None where nothing is under it."""
    floor = fk.sole[nearest.reference, :, 2].min()
    ground = terrain.heights(footprint.densify(sole[None] + nearest.lift * UP)[0], terrain.above, terrain.below)
    return float(np.max(ground[np.isfinite(ground)]) - floor) if np.isfinite(ground).any() else None


# How far from its target a fast leg's blend towards FK may leave the ankle (metres): a contact
# error its speed hides, not a foot standing in a tread. (The blend is in the joints' rotations,
# so the foot ends a little farther off: the CMU run over 0.15 m stairs, 7 mm.)
_HIDDEN_CONTACT_ERROR = 0.005


def _blend_within_hidden_error(ik: "_FootIK", fk_ankle, support, speed_weight, fps) -> "_FootIK":
    """``ik`` weighted ``support * speed_weight`` (all ``(N,)``), but on no frame lower than
    keeps the blended ankle within ``_HIDDEN_CONTACT_ERROR`` of its target: blended by ``w``, an
    FK ankle ``fk_ankle`` ``(N, 3)`` off by ``d`` is about ``(1 - w) d`` off, so ``w`` is at least
    ``1 - e / d``, through a smooth envelope a quarter of a second wide. On the ground the clip
    was animated on, FK's feet are where IK's are and a run keeps its blend."""
    off = rotations.length(ik.ankle - fk_ankle)
    needed = np.clip(1.0 - _HIDDEN_CONTACT_ERROR / np.maximum(off, _HIDDEN_CONTACT_ERROR), 0.0, 1.0)
    # (The pelvis's envelope: never below what each frame needs, smooth, starting early.)
    floor = np.minimum(pelvis.drop_envelope(needed, 0.25 * fps), 1.0)
    return dataclasses.replace(ik, weight=support * np.maximum(speed_weight, floor))


@dataclass(frozen=True)
class _FootIK:
    """What one leg's IK aims for, per frame: the ankle, the foot's world turn from FK, the
    toe relative to the foot (None without a toe), and the IK weight."""

    ankle: np.ndarray
    turn: np.ndarray
    toe: np.ndarray | None
    weight: np.ndarray


@dataclass(frozen=True)
class _CarriedFoot:
    """One foot's path carried over the terrain, with its swings' raises planned but not yet
    timed (that needs the pelvis, which needs the raises)."""

    ankle: np.ndarray  # (N, 3)
    foot: np.ndarray  # (N, 3, 3) world, with scale
    target: placement.FootTargets
    sole: np.ndarray  # (N, 21, 3) the footprint on the carried path, with rows between its rows
    margin: np.ndarray  # (N,) clearance wanted over the terrain
    terrain: placement.Terrain
    shapes: trajectory.SwingShapes

    def raised_ik(self, weight) -> _FootIK:
        """The targets with the raises on the animated timing."""
        ankle = self.ankle + self.shapes.raised()[:, None] * UP
        return _FootIK(ankle, self.target.rotation, self.target.toe, weight)

    def timed(self, fk: "LegFK", pelvis_lift: np.ndarray, weight, settings) -> tuple[_FootIK, trajectory.SwingPlan]:
        """The targets with each swing timed for a pelvis carried by ``pelvis_lift`` (N, 3)."""
        thigh, shin = _leg_lengths(fk)
        knee = trajectory.KneeModel(
            fk.hip + pelvis_lift, thigh, shin, _reach(fk, settings),
            _fk_knee_rate(fk, thigh, shin) * settings.swing_knee_speed,
        )
        plan = trajectory.plan_swings(
            self.shapes, self.ankle, self.sole, self.margin, self.terrain, knee, settings.swing_speedup,
        )
        ankle = self.ankle + plan.lift[:, None] * UP
        turn = self.target.rotation.copy()
        toe = None if self.target.toe is None else self.target.toe.copy()
        moved = np.flatnonzero(plan.progress != np.arange(len(ankle)))
        if moved.size:
            at = plan.progress[moved]
            ankle[moved] = trajectory.resample(self.ankle, at) + plan.lift[moved, None] * UP
            foot = trajectory.resample_rotations(pose.orthonormalize(self.foot), at)
            turn[moved] = foot @ np.swapaxes(pose.orthonormalize(fk.foot.foot[moved]), -1, -2)
            if toe is not None:
                toe[moved] = trajectory.resample_rotations(self.target.toe, at)
        return _FootIK(ankle, turn, toe, weight), plan


def _carried_foot(frames, fk: LegFK, target, offset, anchors, terrain, spans: _Spans, settings) -> _CarriedFoot:
    """The foot's path carried over the terrain, and how far each swing must rise on
    it."""
    contact = contact_mask(tuple(a.step for a in anchors), frames)
    ankle = fk.ankle + offset[:, None] * UP + target.correction
    foot = target.rotation @ fk.foot.foot
    toe = None if target.toe is None else foot @ target.toe
    sole = fk.geometry.sole(ankle, foot, toe)
    # The clearance the animation itself had over its own floor (the FK footprint's height on
    # its steps), up to the margin: where the terrain is the floor it was animated on, the
    # swing stays exactly as animated. (Never below it: where the animation's own toes dip
    # into its floor, the swing is raised out of the ground.)
    fk_floor = placement.interpolate_across_swings(
        frames, [a.step for a in anchors], [fk.sole[a.reference, :, 2].min() for a in anchors]
    )
    own_clearance = np.clip(arrays.reduce_last_axis(np.minimum, fk.sole[..., 2]) - fk_floor, 0.0, None)
    margin = np.minimum(
        own_clearance,
        trajectory.clearance_margin(
            trajectory.frames_to_contact(contact), settings.swing_clearance, spans.blend
        ),
    )
    dense = footprint.densify(sole)
    shapes = trajectory.swing_shapes(
        contact, dense, margin, terrain,
        settings.swing_substeps, spans.swing_smoothing,
    )
    return _CarriedFoot(ankle, foot, target, dense, margin, terrain, shapes)


def _pelvis_drop(rig, legs_fk, ik, body_offset, settings, spans: _Spans, knee_rounds=None):
    """The pelvis drop, smooth, and the least drop each frame needs: every leg within
    its reach, no leg closer than its knee can bend for (as far as both can be had), and no
    knee straightening faster than the clip's own fastest knee allows (``knee_rounds`` rounds
    of lowering for that; each next round catches what the previous one's smoothing moved)."""
    radius = spans.pelvis_smoothing
    required = _required_pelvis_drop(rig, legs_fk, ik, body_offset, settings)
    allowed = _allowed_pelvis_drop(rig, legs_fk, ik, body_offset, settings)
    drop = pelvis.drop_between(required, allowed, radius)
    for _ in range(_KNEE_ROUNDS if knee_rounds is None else knee_rounds):
        knee_required = _knee_rate_drop(rig, legs_fk, ik, body_offset, drop, settings)
        if not np.any(knee_required > drop + 1e-6):
            break
        required = np.maximum(required, knee_required)
        drop = pelvis.drop_between(required, allowed, radius)
    return drop, required


def _allowed_pelvis_drop(rig, legs_fk, ik, body_offset, settings):
    """How far the carried pelvis may come down, each frame, before a leg's target comes
    closer to its hip than its knee can bend for (a little short of the knee limit)."""
    allowed = np.full(len(body_offset), np.inf)
    for leg in rig.legs:
        fk = legs_fk[leg.foot]
        thigh, shin = _leg_lengths(fk)
        closest = pelvis.distance_at_bend(settings.ccd.limits.knee_max_bend - _KNEE_ROOM, thigh, shin)
        room = pelvis.allowed_drop(fk.hip + body_offset[:, None] * UP, ik[leg.foot].ankle, closest)
        allowed = np.minimum(allowed, np.where(ik[leg.foot].weight > 0, room, np.inf))
    return allowed


# The knee keeps this much of its range in hand when the pelvis comes down.
_KNEE_ROOM = np.radians(5.0)


def _required_pelvis_drop(rig, legs_fk, ik, body_offset, settings):
    """How far the carried pelvis must come down, each frame, for every leg to reach.

    The reach is never less than the clip's own longest leg, so a leg the animation
    stretches is not pulled shorter, and never more than ``max_extension`` of the leg
    otherwise, so the knee keeps a little bend and does not pop straight.
    """
    required = np.zeros(len(body_offset))
    for leg in rig.legs:
        fk = legs_fk[leg.foot]
        carried_hip = fk.hip + body_offset[:, None] * UP
        drop, _ = pelvis.required_drop(carried_hip, ik[leg.foot].ankle, _reach(fk, settings))
        required = np.maximum(required, np.where(ik[leg.foot].weight > 0, drop, 0.0))
    return required


def _reach(fk: LegFK, settings) -> float:
    """The longest hip-to-ankle distance the bake gives a leg: never less than the clip's own
    longest, and never more than ``max_extension`` of the leg otherwise."""
    length = float(np.median(rotations.length(fk.knee - fk.hip) + rotations.length(fk.ankle - fk.knee)))
    return max(settings.max_extension * length, float(np.max(rotations.length(fk.ankle - fk.hip))))


def _leg_lengths(fk: LegFK) -> tuple[float, float]:
    return float(np.median(rotations.length(fk.knee - fk.hip))), float(np.median(rotations.length(fk.ankle - fk.knee)))


def _fk_knee_rate(fk: LegFK, thigh: float, shin: float) -> float:
    """The largest knee turn per frame of the animation, radians."""
    bend = pelvis.bend_at_distance(rotations.length(fk.ankle - fk.hip), thigh, shin)
    return float(np.abs(np.diff(bend)).max(initial=0.0))


# Rounds of lowering the pelvis for the knees: the second catches what the first's smoothing
# moved.
_KNEE_ROUNDS = 2


def _knee_rate_drop(rig, legs_fk, ik, body_offset, drop, settings):
    """The pelvis drop each frame needs so that no knee straightens faster than
    ``swing_knee_speed`` times the clip's own fastest knee, given the pelvis at ``drop``."""
    required = np.zeros(len(body_offset))
    for leg in rig.legs:
        fk, target = legs_fk[leg.foot], ik[leg.foot]
        thigh, shin = _leg_lengths(fk)
        carried_hip = fk.hip + body_offset[:, None] * UP
        bend = pelvis.bend_at_distance(rotations.length(carried_hip - drop[:, None] * UP - target.ankle), thigh, shin)
        wanted = pelvis.rate_limited_above(bend, _fk_knee_rate(fk, thigh, shin) * settings.swing_knee_speed)
        needed, _ = pelvis.required_drop(carried_hip, target.ankle, pelvis.distance_at_bend(wanted, thigh, shin))
        required = np.maximum(required, np.where(target.weight > 0, needed, 0.0))
    return required


def _relative(rig: RigRest, name: str) -> np.ndarray:
    parent = rig.parent[name]
    return pose.rest_relative(rig.rest[name], rig.rest[parent] if parent else None)


def _solve_leg(leg, rig, samples, world, to_armature, fk: LegFK, ik: _FootIK, lift, settings):
    """CCD for one leg, blended with FK: the new local rotations of thigh, shin, foot and toe."""
    thigh_rotation = world[leg.thigh][:, :3, :3]
    thigh_frame = pose.orthonormalize(thigh_rotation)
    hinge_local = hinge_axis_local(thigh_frame, fk.knee - fk.hip, fk.ankle - fk.knee)
    hinge = pose.times_constant(thigh_frame, hinge_local)
    solution = ccd.solve_leg(fk.hip + lift, fk.knee + lift, fk.ankle + lift, ik.ankle, hinge, settings.ccd)
    parent = rig.parent[leg.thigh]
    parent_ik = samples.pose[parent][:, :3, :3] if parent else None  # the pelvis only moves
    changed = np.zeros(len(samples.frames), dtype=bool)
    new_rotations = {}
    for name, turn in ((leg.thigh, solution.thigh_rotation), (leg.shin, solution.shin_rotation),
                       (leg.foot, ik.turn)):
        # World-space turns of the bone: it keeps its FK rotation on every frame where neither
        # it nor a bone above it turned (most frames of the thigh and shin on a carried walk),
        # unless its channels are not what poses it.
        changed |= arrays.reduce_last_axis(np.logical_or, (turn != np.eye(3)).reshape(-1, 9))
        if name == leg.foot and rig.foot_is_target(leg):
            # An IK-target foot hangs from its own parent: only its own turn changes its
            # rotation (the bake moves it onto the shin, :func:`_target_foot_location`).
            changed = arrays.reduce_last_axis(np.logical_or, (turn != np.eye(3)).reshape(-1, 9))
            foot_parent = rig.parent[name]
            parent_ik = samples.pose[foot_parent][:, :3, :3] if foot_parent else None
        changed |= name in samples.constrained
        rows = np.flatnonzero(changed)
        parent_rest = rig.rest[rig.parent[name]] if rig.parent[name] else None
        ik_rotation = turn[rows] @ world[name][rows, :3, :3]
        if to_armature is not None:
            ik_rotation = to_armature[rows] @ ik_rotation
        ik_local = pose.local_rotation(
            ik_rotation, None if parent_ik is None else parent_ik[rows], rig.rest[name], parent_rest
        )
        fk_quaternion = samples.basis_rotation[name]
        # Slerp per joint from FK to IK by the leg's weight.
        new_rotations[name] = fk_quaternion.copy()
        new_rotations[name][rows] = rotations.quat_slerp(
            fk_quaternion[rows], rotations.quat_from_matrix(ik_local), ik.weight[rows]
        )
        # The next bone's parent as solved: this bone's FK pose where it did not turn.
        parent_ik = samples.pose[name][:, :3, :3].copy()
        parent_ik[rows] = ik_rotation
    if ik.toe is not None and leg.toe in samples.basis_rotation:
        # The toe's basis is its turn on the foot less its rest turn there, whatever the foot.
        rest_turn = pose.orthonormalize(fk.geometry.toe_turn[None])[0]
        ik_local = rest_turn.T @ ik.toe
        fk_quaternion = samples.basis_rotation[leg.toe]
        new_rotations[leg.toe] = rotations.quat_slerp(
            fk_quaternion, rotations.quat_from_matrix(ik_local), ik.weight
        )
    return new_rotations, (solution.reached, hinge_local, hinge)


def _target_foot_location(rig, samples, new_rotations, armature_lift, leg) -> np.ndarray:
    """The location channels, ``(N, 3)``, that put an IK-target foot where its solved shin
    ends: its head keeps the place on the shin it has in the FK pose on each frame (the point
    the leg's solve carried), so the foot stays on the leg wherever the IK weight blends."""
    shin = _posed_leg(rig, samples, new_rotations, {}, armature_lift, leg)[leg.shin]
    fk_head = samples.pose[leg.foot][:, :, 3]
    head = np.einsum("nij,nj->ni", shin @ pose.invert(samples.pose[leg.shin]), fk_head)
    carrier = _parent_pose(rig, samples, leg.foot, armature_lift)
    return np.einsum("nij,nj->ni", pose.invert(pose.times_constant(carrier, _relative(rig, leg.foot))), head)[:, :3]


def _parent_pose(rig, samples, name, armature_lift) -> np.ndarray:
    """The armature-space pose ``(N, 4, 4)`` of ``name``'s parent as the bake leaves it: as
    sampled, carried by the lift where it hangs below the pelvis."""
    parent = rig.parent[name]
    if parent is None:
        return np.tile(np.eye(4), (len(samples.frames), 1, 1))
    parent_pose = np.array(samples.pose[parent], copy=True)
    if _is_descendant(rig, parent, rig.pelvis):
        parent_pose[:, :3, 3] += armature_lift
    return parent_pose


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


def evaluate_legs(rig, samples, new_rotations, armature_lift, legs=None, new_locations=None):
    """World matrices of every bone of ``legs`` (by default all the rig's) as Blender will
    evaluate the keys: the same composition, ``parent_pose @ rest_relative @ basis``, with
    the new rotations (and the new locations of the bones the bake moves), the pelvis carried
    by ``armature_lift`` ``(N, 3)`` (:attr:`~.clip.ClipSolution.armature_lift`)."""
    solved_world = {}
    for leg in rig.legs if legs is None else legs:
        for name, posed in _posed_leg(rig, samples, new_rotations, new_locations or {}, armature_lift, leg).items():
            solved_world[name] = pose.to_world(samples.object_matrix, posed)
    return solved_world


def _posed_leg(rig, samples, new_rotations, new_locations, armature_lift, leg) -> dict:
    """Armature-space pose matrices ``(N, 4, 4)`` of ``leg``'s bones with the new channels."""
    return dict(_posed_bones(rig, samples, new_rotations, new_locations, armature_lift, leg))


def _posed_bones(rig, samples, new_rotations, new_locations, armature_lift, leg):
    """``(name, pose)`` of each of ``leg``'s bones, top down: as :func:`_posed_leg`, one at a
    time."""
    parent_pose = _parent_pose(rig, samples, leg.thigh, armature_lift)
    for name in leg.bones:
        if name == leg.foot and rig.foot_is_target(leg):
            parent_pose = _parent_pose(rig, samples, name, armature_lift)
        if name not in samples.basis_rotation:
            basis = samples.basis[name]
        else:
            basis = pose.compose_basis(
                rotations.matrix_from_quat(new_rotations.get(name, samples.basis_rotation[name])),
                new_locations.get(name, samples.basis_location[name]),
                samples.basis_scale[name],
            )
        parent_pose = pose.times_constant(parent_pose, _relative(rig, name)) @ basis
        yield name, parent_pose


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
