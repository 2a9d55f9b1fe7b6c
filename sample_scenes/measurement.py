"""Measuring a bake against the terrain's own description, on what Blender evaluates, with no
Footfall code (so it can catch Footfall): used by the tests and by ``make quality``.

``sample`` plays the frames (``frame_set``) and reads the bones and, for a skinned character,
the evaluated deformed mesh; ``measure`` turns an FK sample and a baked one into the numbers
of the "Words used here" (README, "Quality"):

- footprint: the shoe's bottom outline vertices as deformed, or, without a mesh, heel, ball
  and toe tip each at both sides (``footprint_from_bones``);
- planted error: the lowest footprint point's clearance on planted frames
  (``plant <= f < roll``, or ``< lift`` without a roll);
- pivot error: in the heel strike the heel's, in the roll the ball's (or, where the toes
  stand on the ground, the toe tip's) distance from the ground;
- sliding: horizontal motion per frame of the pinned contact: the whole footprint while flat,
  the heel from the strike on, the ball until the lift;
- penetration: a footprint point or foot joint (ankle, ball) below the surface, swing and
  contact (strike to lift) frames apart;
- knee: the largest change per frame against FK's, and flips (bent the other way from FK's
  on the same frame);
- pelvis: the largest vertical acceleration, and FK's;
- roll pitch: the foot's pitch during the roll since its last flat frame (relative to the ground
  it stood on), against FK's.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

# A knee within this of straight bends neither way: no flip.
FLIP_NOISE = np.radians(0.5)
# Issue 14's measures: planted within 5 mm, sliding at most 1 mm/frame, nothing more than 5 mm
# inside, knee changes per frame at most 2x the clip's own (3x for the level stride over
# stairs), no flips.
LIMITS = {"planted_error_m": 0.005, "sliding_m": 0.001, "swing_penetration_m": 0.005,
          "contact_penetration_m": 0.005, "knee_ratio": 2.0, "flips": 0}
KNEE_RATIO = {"stairs_stride": 3.0}
# Stairs walked a tread a step: the heel and ball on the ground, or on the edge they turn about,
# through the strike and the roll (the pivot; metres).
PIVOT = {"stairs": 0.005, "stairs_updown": 0.005}
# Motion capture ("mocap" scenes): a capture skeleton's sole is known to about a centimetre.
# The ball within 15 mm through the roll (the pivot) and the foot's pitch within 10 degrees
# of FK's. A clip faster than Run Speed is blended towards FK by design: held to the swing,
# knee and flip limits alone.
CAPTURE_LIMITS = {"planted_error_m": 0.015, "pivot_error_m": 0.015, "sliding_m": 0.002,
                  "swing_penetration_m": 0.010, "contact_penetration_m": 0.010,
                  "roll_pitch_error_deg": 10.0, "knee_ratio": 2.0, "flips": 0}
PLANTED_MEASURES = ("planted_error_m", "pivot_error_m", "sliding_m", "contact_penetration_m",
                    "roll_pitch_error_deg")


@dataclass(frozen=True)
class Leg:
    thigh: str
    shin: str
    foot: str
    toe: str | None


SAMPLE_LEGS = tuple(Leg(f"thigh.{s}", f"shin.{s}", f"foot.{s}", f"toe.{s}") for s in "LR")


@dataclass(frozen=True)
class Footprint:
    """Per foot bone, where its footprint points come from: ``vertices`` (indices into
    ``mesh``'s evaluated vertices) or ``points`` [(bone, (4,) point in the bone's rest
    frame)]."""

    mesh: bpy.types.Object | None
    vertices: dict
    points: dict


def footprint_from_mesh(mesh: bpy.types.Object, legs) -> Footprint:
    """The bottom outline of each shoe: the vertices the foot or toe bone moves most of (weight
    at least 0.5) that lie within 1 mm of the lowest of them, at rest."""
    co = np.array([v.co for v in mesh.data.vertices]) @ np.array(mesh.matrix_world)[:3, :3].T
    vertices = {}
    for leg in legs:
        groups = {g.index for g in mesh.vertex_groups if g.name in (leg.foot, leg.toe)}
        mine = np.array([v.index for v in mesh.data.vertices
                         if any(g.group in groups and g.weight >= 0.5 for g in v.groups)])
        bottom = co[mine, 2] <= co[mine, 2].min() + 1e-3
        vertices[leg.foot] = mine[bottom]
    return Footprint(mesh, vertices, {})


def footprint_from_bones(obj: bpy.types.Object, legs, heel_back: float = 0.0, width: float | None = None,
                         floor: float | None = None) -> Footprint:
    """Heel, ball and toe tip at both sides, on the rest floor (world-horizontal at height
    ``floor``, by default through the lowest of ankle, toe joint and toe tail): the heel
    ``heel_back`` behind the ankle, on the foot; the ball under the toe joint and the tip under
    the toe's tail, on the toe (which stays still while the foot turns about it). ``width``
    defaults to 38% of heel to tip."""
    world = np.array(obj.matrix_world)
    bones = obj.data.bones
    points = {}
    for leg in legs:
        rest = {b: world @ np.array(bones[b].matrix_local) for b in (leg.foot, leg.toe)}
        ankle, ball = rest[leg.foot][:3, 3], rest[leg.toe][:3, 3]
        tip = (world @ np.append(np.array(bones[leg.toe].tail_local), 1.0))[:3]
        height = min(ankle[2], ball[2], tip[2]) if floor is None else floor
        forward = tip[:2] - ankle[:2]
        forward /= np.linalg.norm(forward)
        across = np.array([-forward[1], forward[0]])
        heel = ankle[:2] - heel_back * forward
        half = 0.5 * (width if width is not None else 0.38 * (np.dot(tip[:2] - heel, forward)))
        points[leg.foot] = [
            (bone, np.linalg.inv(rest[bone]) @ np.array([*(at + side * half * across), height, 1.0]))
            for bone, at in ((leg.foot, heel), (leg.toe, ball[:2]), (leg.toe, tip[:2]))
            for side in (-1.0, 1.0)  # -X first, as the design's and the mesh's outlines
        ]
    return Footprint(None, {}, points)


@dataclass
class Sample:
    """What Blender evaluates on ``frames``, world space: per foot bone ``footprint`` (N, P, 3),
    ``ankle``, ``ball``, ``hip``, ``knee`` (N, 3), ``thigh`` and ``foot`` (N, 4, 4); ``pelvis``
    (N, 3)."""

    frames: np.ndarray
    legs: dict
    pelvis: np.ndarray


def sample(obj: bpy.types.Object, legs, footprint: Footprint, frames, pelvis: str) -> Sample:
    scene = bpy.context.scene
    frames = np.asarray(frames)
    n = len(frames)
    out = {leg.foot: {k: np.empty((n, 3)) for k in ("ankle", "ball", "hip", "knee")} for leg in legs}
    for leg in legs:
        count = len(footprint.vertices.get(leg.foot, ())) or len(footprint.points.get(leg.foot, ()))
        out[leg.foot]["footprint"] = np.empty((n, count, 3))
        out[leg.foot]["thigh"] = np.empty((n, 4, 4))
        out[leg.foot]["foot"] = np.empty((n, 4, 4))
    pelvis_at = np.empty((n, 3))
    pose = obj.pose.bones
    for i, frame in enumerate(frames):
        scene.frame_set(int(frame))
        world = np.array(obj.matrix_world)
        pelvis_at[i] = (world @ np.array(pose[pelvis].matrix))[:3, 3]
        if footprint.mesh is not None:
            evaluated = footprint.mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
            co = np.empty(len(evaluated.data.vertices) * 3)
            evaluated.data.vertices.foreach_get("co", co)
            mesh_world = np.array(evaluated.matrix_world)
            co = co.reshape(-1, 3) @ mesh_world[:3, :3].T + mesh_world[:3, 3]
        for leg in legs:
            matrices = {b: world @ np.array(pose[b].matrix) for b in (leg.thigh, leg.shin, leg.foot, leg.toe) if b}
            now = out[leg.foot]
            now["hip"][i], now["knee"][i] = matrices[leg.thigh][:3, 3], matrices[leg.shin][:3, 3]
            now["ankle"][i] = matrices[leg.foot][:3, 3]
            # (A foot without a toe bone: its own tail is the toe joint.)
            now["ball"][i] = matrices[leg.toe][:3, 3] if leg.toe else (world @ np.append(pose[leg.foot].tail, 1.0))[:3]
            now["thigh"][i], now["foot"][i] = matrices[leg.thigh], matrices[leg.foot]
            if footprint.mesh is not None:
                now["footprint"][i] = co[footprint.vertices[leg.foot]]
            else:
                now["footprint"][i] = [(matrices[b] @ p)[:3] for b, p in footprint.points[leg.foot]]
    return Sample(frames, out, pelvis_at)


# --- the numbers ------------------------------------------------------------------------------

def _phase_masks(frames, steps):
    """Per frame: striking (strike <= f < plant), flat (plant <= f < roll, or lift), rolling
    (roll <= f < lift), in contact (strike or plant <= f < lift)."""
    masks = {name: np.zeros(len(frames), bool) for name in ("strike", "flat", "roll", "contact")}
    for step in steps:
        plant, lift = step["plant"], step["lift"]
        roll = step.get("roll", lift)
        strike = step.get("strike", plant)
        masks["strike"] |= (frames >= strike) & (frames < plant)
        masks["flat"] |= (frames >= plant) & (frames < roll)
        masks["roll"] |= (frames >= roll) & (frames < lift)
        masks["contact"] |= (frames >= strike) & (frames < lift)
    return masks


def _pinned(frames, steps, first, last):
    """Pairs of consecutive frames (mask over the first) both in some step's ``first <= f <
    last`` (events named; ``strike`` and ``roll`` fall back to ``plant`` and ``lift``)."""
    fallback = {"strike": "plant", "roll": "lift"}
    mask = np.zeros(len(frames) - 1, bool)
    for step in steps:
        a = step.get(first, step.get(fallback.get(first), None))
        b = step.get(last, step.get(fallback.get(last), None))
        inside = (frames >= a) & (frames < b)
        mask |= inside[1:] & inside[:-1]
    return mask


def _hinge_bend(leg_sample, local_hinge):
    """Signed knee bend (radians) about a hinge fixed in the thigh."""
    upper = leg_sample["knee"] - leg_sample["hip"]
    lower = leg_sample["ankle"] - leg_sample["knee"]
    hinge = np.einsum("nij,j->ni", leg_sample["thigh"][:, :3, :3], local_hinge)
    hinge /= np.linalg.norm(hinge, axis=1, keepdims=True)  # (a scaled armature scales it)
    return np.arctan2(np.einsum("ni,ni->n", np.cross(upper, lower), hinge), np.einsum("ni,ni->n", upper, lower))


def _fk_hinge(leg_sample):
    """The FK knee's hinge in the thigh's frame, from its most bent frame."""
    upper = leg_sample["knee"] - leg_sample["hip"]
    lower = leg_sample["ankle"] - leg_sample["knee"]
    normal = np.cross(upper, lower)
    best = int(np.argmax(np.linalg.norm(normal, axis=1)))
    local = np.linalg.solve(leg_sample["thigh"][best, :3, :3], normal[best])
    return local / np.linalg.norm(local)


def _pitch(leg_sample):
    direction = leg_sample["ball"] - leg_sample["ankle"]
    return np.arctan2(direction[:, 2], np.linalg.norm(direction[:, :2], axis=1))


def _with_inside(footprint: np.ndarray) -> np.ndarray:
    """The outline ``(N, P, 3)`` and points across its inside, a quarter, half and three
    quarters of the way between every two outline points: a box narrower than the foot under
    its arch meets the sole there, whether the foot stands on it or sinks into it."""
    first, second = np.triu_indices(footprint.shape[1], 1)
    t = np.array([0.25, 0.5, 0.75])[:, None, None]
    between = footprint[:, None, first] * (1 - t) + footprint[:, None, second] * t  # (N, 3, pairs, 3)
    return np.concatenate([footprint, between.reshape(len(footprint), -1, 3)], axis=1)


# Points along the footprint's centre line from heel to ball that :func:`_pinned_contact`
# looks for the ground at, how near it a point stands on it, and how far above it a heel or
# ball overhangs an edge (metres).
_LINE_POINTS = 33
_STANDING, _OVERHANG = 0.002, 0.02


def _on_foot(leg_sample, terrain, line, frame: int, index: int, step: int) -> np.ndarray:
    """Where the ground ends between ``line``'s point ``index`` (standing) and the next one
    ``step`` along on ``frame`` (halved down to a hundredth of a millimetre), fixed on the foot
    over all frames ``(N, 1, 3)``."""
    standing, beyond = line[frame, index], line[frame, min(max(index + step, 0), line.shape[1] - 1)]
    while np.linalg.norm(beyond - standing) > 1e-5:
        middle = 0.5 * (standing + beyond)
        if np.nan_to_num(terrain.clearance(middle[None]), nan=np.inf)[0] <= _STANDING:
            standing = middle
        else:
            beyond = middle
    local = np.linalg.solve(leg_sample["foot"][frame], np.append(standing, 1.0))
    return (leg_sample["foot"] @ local)[:, None, :3]


def _pinned_contact(leg_sample, terrain, frames, step, rows, pinned: str):
    """What the ground holds on to in ``step``'s strike (``pinned`` "heel") or roll ("ball"):
    the heel's (ball's) footprint points; where they overhang an edge on the first flat (last
    flat) frame (a ball over the nosing, down stairs), the point of the centre line from heel
    to ball on the edge (for the strike, from heel to toe tip: the toes may stand alone on
    the next tread), until the heel (the toes) reach the ground beyond it; toes standing on
    the ground hold the roll. Returns the pinned points' horizontal motion to the next frame
    ``(N-1,)`` and their distance from the ground ``(N,)``; None where the step has no flat
    frame in the clip (no ground known to turn on). ``rows``: the footprint's heel, ball and
    toe tip points (indices or slices)."""
    footprint = leg_sample["footprint"]
    heel, ball, tip_points = rows
    tip = footprint[:, tip_points]
    own = footprint[:, heel if pinned == "heel" else ball]
    flat = step["plant"] if pinned == "heel" else step.get("roll", step["lift"]) - 1
    at = np.flatnonzero(frames == flat)
    if not at.size:
        return None
    choices = [own]
    # The centre line from heel to ball, and on to the toe tip.
    corners = [footprint[:, heel].mean(axis=1), footprint[:, ball].mean(axis=1), tip.mean(axis=1)]
    along = np.linspace(0.0, 1.0, _LINE_POINTS)[None, :, None]
    line = np.concatenate([a[:, None] + along * (b - a)[:, None] for a, b in zip(corners, corners[1:])], axis=1)
    ball_end = _LINE_POINTS - 1
    clearance = np.nan_to_num(terrain.clearance(line[at]), nan=np.inf)[0]
    standing = clearance <= _STANDING
    toes_down = np.nanmin(np.abs(terrain.clearance(tip[at]))) <= _STANDING
    # An edge across the foot: all of the heel's (ball's) points over it, and for the roll all
    # of the heel's on the ground; where only a corner stands, it holds the foot.
    def row_clearance(points):
        return np.nan_to_num(terrain.clearance(points[at]), nan=np.inf)[0]

    end = clearance[0] if pinned == "heel" else clearance[ball_end]  # the row's middle
    over = min(row_clearance(own).min(), end) > _OVERHANG and (
        pinned == "heel" or np.abs(row_clearance(footprint[:, heel])).max() <= _OVERHANG)
    if pinned == "ball" and toes_down:
        choices = [tip]  # toes on the ground hold the roll
    elif pinned == "heel" and over and standing.any():
        choices = [_on_foot(leg_sample, terrain, line, at[0], np.flatnonzero(standing)[0], -1), own]
    elif pinned == "ball" and over and standing[:ball_end + 1].any():
        # Turned down about the edge, the foot comes onto its toes and rolls on about them.
        choices = [_on_foot(leg_sample, terrain, line, at[0], np.flatnonzero(standing[:ball_end + 1])[-1], 1), tip]
    gaps = [np.nanmin(np.abs(terrain.clearance(points)), axis=1) for points in choices]
    motions = [np.linalg.norm(np.diff(points[:, :, :2], axis=0), axis=2).max(1) for points in choices]
    if len(choices) == 1:
        return motions[0], gaps[0]
    # The sole on the edge: its point on the edge touches it, or, where that point measures the
    # lower ground's height a hair past the nosing, a point of the line does. (The line's points
    # alone, 5 mm apart, would put a foot pitched 60 degrees about the edge 4-15 mm off it.)
    gaps[0] = np.fmin(gaps[0], np.nanmin(np.abs(terrain.clearance(line)), axis=1))
    # On the edge while the heel (toes) are off the ground, on the heel (toes) once they are on
    # it (or in it).
    grounded = np.nanmin(np.nan_to_num(terrain.clearance(choices[1]), nan=np.inf), axis=1) <= _STANDING
    # (Between a frame on the edge and one on the heel or ball, the hold passes from one to the
    # other: whichever of the two stays.)
    motion = np.where(grounded[:-1], motions[1], motions[0])
    passing = grounded[:-1] != grounded[1:]
    motion[passing] = np.minimum(motions[0], motions[1])[passing]
    return motion, np.where(grounded, gaps[1], gaps[0])


def _roll_pitch(pitch, frames, steps):
    """Each rolling frame's pitch since the step's last flat frame (radians), NaN elsewhere:
    the foot's pitch relative to the ground it stood flat on, whatever that ground's slope (and
    however near an edge its toes are)."""
    relative = np.full(len(frames), np.nan)
    for step in steps:
        roll = step.get("roll")
        if roll is None:
            continue
        rolling = np.flatnonzero((frames >= roll) & (frames < step["lift"]))
        flat = np.flatnonzero(frames == roll - 1)
        if rolling.size and flat.size:
            relative[rolling] = pitch[rolling] - pitch[flat[0]]
    return relative


def _largest(values, frames):
    """(largest value, its frame), (0, None) for none."""
    if values.size == 0 or not np.isfinite(values).any():
        return 0.0, None
    index = int(np.nanargmax(values))
    return float(values[index]), int(frames[index])


def frame_measures(fk_leg: dict, leg: dict, terrain) -> dict:
    """One foot's numbers on every frame, (N,) each, from its FK and baked samples
    (``Sample.legs[foot]``): ``lowest``, the footprint's lowest clearance (metres; points across
    its inside too); ``deepest``, how far its deepest point or foot joint (ankle, ball) is
    inside, 0 where none is; ``bend`` and ``fk_bend``, the knee's signed bend about FK's hinge
    (radians, fixed in the thigh); ``pitch`` and ``fk_pitch``, the foot's ankle-to-ball line
    against the horizontal (radians, toe up positive)."""
    clearance = terrain.clearance(_with_inside(leg["footprint"]))  # (N, P')
    joints = terrain.clearance(np.stack([leg["ankle"], leg["ball"]], 1))
    hinge = _fk_hinge(fk_leg)
    return {
        "lowest": np.nanmin(clearance, axis=1),
        "deepest": np.maximum(-np.nanmin(np.concatenate([clearance, joints], 1), axis=1), 0.0),
        "bend": _hinge_bend(leg, hinge), "fk_bend": _hinge_bend(fk_leg, hinge),
        "pitch": _pitch(leg), "fk_pitch": _pitch(fk_leg),
    }


def measure(fk: Sample, baked: Sample, terrain, steps: dict, fps: float) -> dict:
    """The numbers of a bake (metres, degrees, m/s^2), per foot and over both; each worst case
    with its frame. ``steps``: foot bone -> [{"plant", "lift", "strike"?, "roll"?}]. FK walks
    on flat ground: its foot pitch is against the horizontal."""
    frames = baked.frames
    out = {"feet": {}}
    for foot, leg in baked.legs.items():
        fk_leg = fk.legs[foot]
        masks = _phase_masks(frames, steps.get(foot, []))
        per_frame = frame_measures(fk_leg, leg, terrain)
        lowest, deepest = per_frame["lowest"], per_frame["deepest"]
        planted, planted_frame = _largest(np.where(masks["flat"], np.abs(lowest), np.nan), frames)
        swing, swing_frame = _largest(np.where(~masks["contact"], deepest, np.nan), frames)
        contact, contact_frame = _largest(np.where(masks["contact"], deepest, np.nan), frames)
        motion = np.linalg.norm(np.diff(leg["footprint"][:, :, :2], axis=0), axis=2)  # (N-1, P)
        count = motion.shape[1]
        heel, ball, tip = slice(0, count // 3), slice(count // 3, 2 * count // 3), slice(2 * count // 3, count)
        if count != 6:  # a mesh's outline: the rear third, the middle third, the front third
            order = np.argsort(-np.einsum("pi,i->p", leg["footprint"][0] - leg["ankle"][0],
                                          leg["ball"][0] - leg["ankle"][0]))
            third = max(1, count // 3)
            heel, ball, tip = order[-third:], order[third: 2 * third], order[:third]
        slide = np.zeros(len(frames) - 1)
        slide = np.maximum(slide, np.where(_pinned(frames, steps.get(foot, []), "plant", "roll"), motion.max(1), 0))
        pivot_gap = np.full(len(frames), np.nan)
        for step in steps.get(foot, []):
            step_masks = _phase_masks(frames, [step])
            for pinned, first, last, turning in (("heel", "strike", "roll", "strike"), ("ball", "plant", "lift", "roll")):
                pinned_contact = _pinned_contact(leg, terrain, frames, step, (heel, ball, tip), pinned)
                if pinned_contact is None:
                    path = motion[:, heel if pinned == "heel" else ball].max(1)
                else:
                    path, gap = pinned_contact
                    pivot_gap[step_masks[turning]] = gap[step_masks[turning]]
                slide = np.maximum(slide, np.where(_pinned(frames, [step], first, last), path, 0))
        sliding, sliding_frame = _largest(slide, frames[:-1])
        pivot, pivot_frame = _largest(pivot_gap, frames)
        fk_bend, bend = per_frame["fk_bend"], per_frame["bend"]
        change, change_frame = _largest(np.abs(np.diff(bend)), frames[1:])
        fk_change = float(np.abs(np.diff(fk_bend)).max())
        flips = (bend * fk_bend < 0) & (np.abs(bend) > FLIP_NOISE) & (np.abs(fk_bend) > FLIP_NOISE)
        rolling = masks["roll"]
        pitch_error = 0.0
        if rolling.any():
            foot_steps = steps.get(foot, [])
            relative = (_roll_pitch(per_frame["pitch"], frames, foot_steps)
                        - _roll_pitch(per_frame["fk_pitch"], frames, foot_steps))
            if np.isfinite(relative).any():
                pitch_error = float(np.degrees(np.nanmax(np.abs(relative))))
        out["feet"][foot] = {
            "planted_error_m": planted, "planted_frame": planted_frame,
            "pivot_error_m": pivot, "pivot_frame": pivot_frame,
            "swing_penetration_m": swing, "swing_frame": swing_frame,
            "contact_penetration_m": contact, "contact_frame": contact_frame,
            "sliding_m": sliding, "sliding_frame": sliding_frame,
            "knee_change_deg": float(np.degrees(change)), "knee_change_frame": change_frame,
            "fk_knee_change_deg": float(np.degrees(fk_change)),
            "flips": int(flips.sum()), "roll_pitch_error_deg": pitch_error,
            "fk_deviation_m": float(max(np.abs(leg[k] - fk_leg[k]).max() for k in ("ankle", "ball", "knee", "hip"))),
        }
    feet = out["feet"].values()
    acceleration = np.abs(np.diff(baked.pelvis[:, 2], 2)) * fps**2
    fk_acceleration = np.abs(np.diff(fk.pelvis[:, 2], 2)) * fps**2
    out.update({
        "planted_error_m": max(f["planted_error_m"] for f in feet),
        "pivot_error_m": max(f["pivot_error_m"] for f in feet),
        "swing_penetration_m": max(f["swing_penetration_m"] for f in feet),
        "contact_penetration_m": max(f["contact_penetration_m"] for f in feet),
        "sliding_m": max(f["sliding_m"] for f in feet),
        "knee_change_deg": max(f["knee_change_deg"] for f in feet),
        "fk_knee_change_deg": max(f["fk_knee_change_deg"] for f in feet),
        "flips": sum(f["flips"] for f in feet),
        "roll_pitch_error_deg": max(f["roll_pitch_error_deg"] for f in feet),
        "fk_deviation_m": max(f["fk_deviation_m"] for f in feet),
        "pelvis_acceleration": float(acceleration.max()),
        "fk_pelvis_acceleration": float(fk_acceleration.max()),
    })
    out["knee_ratio"] = out["knee_change_deg"] / max(out["fk_knee_change_deg"], 1e-9)
    return out


def limits(kind: str, running: bool = False) -> dict:
    """The limits a scene of terrain ``kind`` ("mocap": a capture clip; ``running``: faster
    than Run Speed) is held to (keys of :func:`measure`'s numbers)."""
    if kind == "mocap":
        return {key: limit for key, limit in CAPTURE_LIMITS.items()
                if not (running and key in PLANTED_MEASURES)}
    pivot = {"pivot_error_m": PIVOT[kind]} if kind in PIVOT else {}
    return {**LIMITS, "knee_ratio": KNEE_RATIO.get(kind, LIMITS["knee_ratio"]), **pivot}


def over_limits(numbers: dict, kind: str, running: bool = False) -> list[str]:
    """The keys of the measures in ``numbers`` (from :func:`measure`) outside their limits for
    a scene of ``kind`` (see :func:`limits`); empty when within all."""
    return [key for key, limit in limits(kind, running).items() if numbers[key] > limit]
