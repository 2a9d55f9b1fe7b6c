"""The armature's legs: found by name and hierarchy, checked, and described for the core.

Everything here works in armature space (``Bone.matrix_local``); the one world-space fact it
needs is which way is up, which comes from the armature object's rotation (a glTF character
stands on the armature's -Y axis, under an object turned 90 degrees about X).
"""

from __future__ import annotations

import re

import bpy
import numpy as np

from . import rigify
from .bone_names import LegBones, is_helper, name_words, role_of, side_of
from .core import pose, rotations
from .core.errors import RigError
from .core.clip import LegRig, RigRest, SolePoint

# Constraints that set a bone's rotation or location themselves: keys on the bone would not
# show, so a bake of such a leg would do nothing.
_OVERRIDING_CONSTRAINTS = {
    'IK', 'SPLINE_IK', 'COPY_TRANSFORMS', 'COPY_ROTATION', 'COPY_LOCATION', 'CHILD_OF',
    'ARMATURE', 'DAMPED_TRACK', 'TRACK_TO', 'LOCKED_TRACK', 'STRETCH_TO', 'TRANSFORM', 'ACTION',
}
# A vertex counts as the foot's where the foot (or toe) bone moves at least this much of it.
_SOLE_WEIGHT = 0.5


def _refuse_control_rig(armature: bpy.types.Armature) -> None:
    if rigify.is_generated_rigify(armature):
        raise RigError(
            f"'{armature.name}' is a generated Rigify control rig: its legs are the ORG chains "
            "its controls move, which only its object shows (find_legs(armature, obj))"
        )


def _toe_of(foot: bpy.types.Bone) -> bpy.types.Bone | None:
    """The toe: a child named as one, else the foot's only child that is no helper bone."""
    named = [c for c in foot.children if role_of(c.name) == "toe"]
    if named:
        return named[0]
    plain = [c for c in foot.children if not is_helper(c.name)]
    return plain[0] if len(plain) == 1 else None


# A foot that is not its shin's child (an IK-target foot) starts where its shin ends: within
# this fraction of the leg's length (thigh and shin).
_TARGET_FOOT_GAP = 0.05


def _gap(shin: bpy.types.Bone, foot: bpy.types.Bone) -> float:
    """How far ``foot``'s head lies from ``shin``'s end, as a fraction of the leg's length."""
    leg = shin.length + (shin.parent.length if shin.parent else 0.0)
    apart = np.linalg.norm(np.array(shin.tail_local) - np.array(foot.head_local))
    return float(apart / leg) if leg > 0 else np.inf


def _shin_of(armature: bpy.types.Armature, foot: bpy.types.Bone) -> bpy.types.Bone | None:
    """The shin of ``foot``: its parent, unless that is no leg bone and ends elsewhere (the
    foot is an IK target, keyed on its own, as in many game rigs); then the bone, child of a
    thigh, whose end lies nearest the foot's head, within ``_TARGET_FOOT_GAP``."""
    parent = foot.parent
    carried = parent is not None and parent.parent is not None
    if carried and (foot.use_connect or role_of(parent.name) == "shin" or _gap(parent, foot) <= _TARGET_FOOT_GAP):
        return parent
    around = {foot.name, *(b.name for b in foot.parent_recursive), *(b.name for b in foot.children_recursive)}
    ends = [
        bone for bone in armature.bones
        if bone.parent is not None and bone.name not in around
        and role_of(bone.name) not in ("foot", "toe") and not is_helper(bone.name)
        and _gap(bone, foot) <= _TARGET_FOOT_GAP
    ]
    if ends:
        return min(ends, key=lambda bone: _gap(bone, foot))
    return parent if carried else None


def _named_feet(armature: bpy.types.Armature) -> list[tuple[str | None, tuple]]:
    """Legs ending in a bone named as a foot: the shin is its parent (or, for an IK-target
    foot, the bone that ends at its head), the thigh the shin's parent (their own names are
    not required to match)."""
    found = []
    for bone in armature.bones:
        if role_of(bone.name) != "foot":
            continue
        shin = _shin_of(armature, bone)
        if shin is None:
            continue
        toe = _toe_of(bone)
        chain = (shin.parent.name, shin.name, bone.name, toe.name if toe else None)
        found.append((side_of(bone.name), chain))
    return found


_NUMBERED = re.compile(r"^(?P<stem>.*?)[._\-\s]*(?P<index>\d+)$")


def _numbered_chains(armature: bpy.types.Armature) -> list[tuple[str | None, tuple]]:
    """Legs named only as numbered leg joints, in hierarchy order (glTF exports such as
    ``leg_joint_L_1`` > ``_2`` > ``_3`` > ``_5``): thigh, shin, foot and toe are the first
    four bones of the chain."""
    groups: dict[str, list[bpy.types.Bone]] = {}
    for bone in armature.bones:
        match = _NUMBERED.match(bone.name)
        if match and "leg" in name_words(match["stem"]) and role_of(match["stem"]) == "shin":
            groups.setdefault(match["stem"], []).append(bone)
    found = []
    for stem, bones in groups.items():
        bones.sort(key=lambda b: int(_NUMBERED.match(b.name)["index"]))
        if len(bones) < 3 or any(b.parent != a for a, b in zip(bones, bones[1:])):
            continue
        toe = bones[3].name if len(bones) > 3 else None
        found.append((side_of(stem), (bones[0].name, bones[1].name, bones[2].name, toe)))
    return found


def _sides_from_rest(armature: bpy.types.Armature, chains: list[tuple]) -> list[str]:
    """'L' or 'R' for each leg chain from the rest pose: the character's left is up x forward,
    with up from the feet to the hips and forward the way the feet point."""
    bones = armature.bones
    hips = np.mean([bones[c[0]].head_local for c in chains], axis=0)
    ankles = np.array([bones[c[2]].head_local for c in chains])
    # The middle of the body: the pelvis the thighs hang from (the feet's mean for a rig
    # without one).
    pelvis = [bones[c[0]].parent.head_local for c in chains if bones[c[0]].parent]
    centre = np.mean(pelvis, axis=0) if len(pelvis) == len(chains) else ankles.mean(axis=0)
    up = hips - ankles.mean(axis=0)
    up /= np.linalg.norm(up) or 1.0
    ahead = np.array([
        (np.array(bones[c[3]].head_local) if c[3] else np.array(bones[c[2]].tail_local)) - ankle
        for c, ankle in zip(chains, ankles)
    ]).sum(axis=0)
    forward = ahead - np.dot(ahead, up) * up
    left = np.cross(up, forward)
    return ["L" if np.dot(ankle - centre, left) > 0 else "R" for ankle in ankles]


def find_legs(armature: bpy.types.Armature, obj: bpy.types.Object | None = None) -> list[LegBones]:
    """Legs found by name and hierarchy, left first.

    A leg ends in a bone named as a foot (``foot.L``, ``LeftFoot``, ``LeftAnkle``, ``foot_l``,
    ``mixamorig:LeftFoot``), its parent is the shin and the shin's parent the thigh (a foot
    keyed on its own, an IK target that is no child of the shin, belongs to the shin that ends
    at its head); or it is a chain of numbered leg joints (``leg_joint_L_1...``). The side comes from the names, or,
    where they do not say, from the rest pose (the leg is then marked ``guessed``).

    Raises RigError when a side has no leg or more than one candidate (naming them), and for
    a generated Rigify control rig unless its object ``obj`` is given: its legs are then the
    ORG chains (:func:`.rigify.control_legs`), which the bake keys through the rig's controls.
    """
    if rigify.is_generated_rigify(armature) and obj is not None:
        return rigify.control_legs(obj)
    _refuse_control_rig(armature)
    candidates = _named_feet(armature)
    feet = {chain[2] for _, chain in candidates}
    candidates += [c for c in _numbered_chains(armature) if c[1][2] not in feet]
    # Rigs that keep control and mechanism copies of a leg deform only with the real one.
    deform = [c for c in candidates if armature.bones[c[1][2]].use_deform]
    if deform:
        candidates = deform
    unsided = [chain for side, chain in candidates if side is None]
    guessed = dict(zip(unsided, _sides_from_rest(armature, unsided))) if unsided else {}
    legs = []
    for side in ("L", "R"):
        chains = [chain for s, chain in candidates if s == side]
        chains += [chain for chain, s in guessed.items() if s == side]
        if len(chains) > 1:
            names = ", ".join(chain[2] for chain in chains)
            how = " (sides read from the rest pose)" if any(c in guessed for c in chains) else ""
            raise RigError(
                f"Several {('left', 'right')[side == 'R']} feet could be the leg's{how}: {names}. "
                "Set the leg bones by hand in the Footfall panel"
            )
        legs.extend(LegBones(side, *chain, guessed=chain in guessed) for chain in chains)
    if not legs:
        raise RigError(
            f"No legs found in armature '{obj.name if obj else armature.name}': name the bones like thigh.L/shin.L/"
            "foot.L or LeftUpLeg/LeftLeg/LeftFoot, or set them in the Footfall panel"
        )
    return legs


def check_leg(obj: bpy.types.Object, leg: LegBones) -> None:
    """Raise RigError unless the leg's bones exist in ``obj``'s armature, are parented in
    order and have length."""
    armature = obj.data
    for role in ("thigh", "shin", "foot", "toe"):
        name = getattr(leg, role)
        if name is None and role == "toe":
            continue
        if not name or name not in armature.bones:
            raise RigError(f"Leg bone '{name}' ({role}) is not in armature '{obj.name}'")
        if armature.bones[name].length < 1e-5:
            raise RigError(f"Bone '{name}' has zero length: the leg chain cannot be solved")
    chain = [leg.thigh, leg.shin, leg.foot] + ([leg.toe] if leg.toe else [])
    shin, foot = armature.bones[leg.shin], armature.bones[leg.foot]
    # An IK-target foot hangs from another bone than the shin (and not below it): keyed on
    # its own, the bake moves it to where the shin ends.
    target_foot = foot.parent not in (shin, *shin.children_recursive)
    for parent, child in zip(chain, chain[1:]):
        actual = armature.bones[child].parent
        if child == leg.foot and target_foot:
            continue
        if actual is None or actual.name != parent:
            raise RigError(
                f"Bone '{child}' must be a child of '{parent}' for the leg chain "
                f"{' > '.join(chain)}"
            )
    if target_foot and _gap(shin, foot) > _TARGET_FOOT_GAP:
        raise RigError(
            f"Bone '{leg.foot}' is not a child of '{leg.shin}' (its parent is "
            f"'{foot.parent.name if foot.parent else 'none'}') and its head lies "
            f"{_gap(shin, foot):.0%} of the leg's length from the shin's end: a foot keyed on "
            f"its own must start where its shin ends (within {_TARGET_FOOT_GAP:.0%})"
        )


def _check_not_constrained(obj: bpy.types.Object, names) -> None:
    """Raise RigError where a constraint, not the keys, places a bone the bake keys."""
    for name in names:
        for constraint in obj.pose.bones[name].constraints:
            if (
                constraint.type in _OVERRIDING_CONSTRAINTS
                and not constraint.mute
                and constraint.influence > 0.0
            ):
                raise RigError(
                    f"Bone '{name}' is placed by its constraint '{constraint.name}' "
                    f"({constraint.type.replace('_', ' ').title()}): keys the bake writes would "
                    "not show. Mute the constraint, or bake a rig whose legs are animated by keys"
                )


def pelvis_of(armature: bpy.types.Armature, legs: list[LegBones]) -> str:
    """The nearest common ancestor of the thighs that can move: it carries the body."""
    def ancestors(name):
        chain = []
        bone = armature.bones[name].parent
        while bone is not None:
            chain.append(bone.name)
            bone = bone.parent
        return chain

    common = [b for b in ancestors(legs[0].thigh) if all(b in ancestors(l.thigh) for l in legs)]
    for name in common:
        if not armature.bones[name].use_connect:
            if not armature.bones[name].use_local_location:
                raise RigError(
                    f"Bone '{name}' carries the legs but has 'Local Location' off; turn it on"
                )
            return name
    raise RigError(
        "The legs have no common parent bone (hips/pelvis) to carry the body: parent the thighs "
        "to the hips"
    )


def skinned_meshes(obj: bpy.types.Object) -> list[bpy.types.Object]:
    """Mesh objects the armature deforms (through an Armature modifier)."""
    return [
        o for o in bpy.data.objects
        if o.type == 'MESH'
        and any(m.type == 'ARMATURE' and m.object == obj for m in o.modifiers)
    ]


def _weighted_vertices(obj: bpy.types.Object, meshes, bones: set[str]) -> dict[str, np.ndarray]:
    """Rest positions (armature space) of the vertices each of ``bones`` moves most of
    (weight >= 0.5) in ``meshes``: bone name -> array, shape (V, 3); one pass per mesh."""
    to_armature = pose.invert(np.array(obj.matrix_world))
    found: dict[str, list[np.ndarray]] = {}
    for mesh_obj in meshes:
        wanted = {g.index: g.name for g in mesh_obj.vertex_groups if g.name in bones}
        if not wanted:
            continue
        mesh = mesh_obj.data
        chosen: dict[str, list[int]] = {}
        for vertex in mesh.vertices:
            for group in vertex.groups:
                if group.group in wanted and group.weight >= _SOLE_WEIGHT:
                    chosen.setdefault(wanted[group.group], []).append(vertex.index)
        if not chosen:
            continue
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        matrix = to_armature @ np.array(mesh_obj.matrix_world)
        rest = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
        for name, indices in chosen.items():
            found.setdefault(name, []).append(rest[indices])
    return {name: np.concatenate(parts) for name, parts in found.items()}


def _parented_vertices(obj: bpy.types.Object, bones: set[str]) -> dict[str, np.ndarray]:
    """Rest positions (armature space) of the vertices of meshes parented to ``bones`` (the
    rigid parts of a game character's feet, directly or through other objects): bone name ->
    array, shape (V, 3)."""
    to_armature = pose.invert(np.array(obj.matrix_world))
    found: dict[str, list[np.ndarray]] = {}
    for mesh_obj in bpy.data.objects:
        if mesh_obj.type != 'MESH' or not len(mesh_obj.data.vertices):
            continue
        holder = mesh_obj
        while holder.parent is not None and holder.parent != obj:
            holder = holder.parent
        if holder.parent != obj or holder.parent_type != 'BONE' or holder.parent_bone not in bones:
            continue
        # The part follows its bone's pose: taken back to the bone's rest, it is where it rests.
        bone = holder.parent_bone
        back_to_rest = np.array(obj.data.bones[bone].matrix_local) @ pose.invert(np.array(obj.pose.bones[bone].matrix))
        co = np.empty(len(mesh_obj.data.vertices) * 3)
        mesh_obj.data.vertices.foreach_get("co", co)
        matrix = back_to_rest @ to_armature @ np.array(mesh_obj.matrix_world)
        found.setdefault(bone, []).append(co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3])
    return {name: np.concatenate(parts) for name, parts in found.items()}


def _up_in_armature(obj: bpy.types.Object) -> np.ndarray:
    """World up (+Z) as a unit direction in the armature's space, with the object as it is
    now (the bake reads the rig before it samples the clip)."""
    rotation = np.array(obj.matrix_world)[:3, :3]
    if abs(rotations.determinant(rotation)) < 1e-12:
        raise RigError(f"Armature object '{obj.name}' is scaled to zero: give it a scale")
    up = pose.invert(rotation) @ [0.0, 0.0, 1.0]
    return up / np.linalg.norm(up)


# Without a mesh or a heel bone, the footprint is this fraction of the foot's length wide.
_WIDTH_OF_LENGTH = 0.36
# Bands (fractions of the foot's length) of the mesh's vertices that give each row its width.
_HEEL_BAND, _BALL_BAND, _TIP_BAND = 0.25, 0.12, 0.15


def _sole(
    obj: bpy.types.Object, leg: LegBones, sole_height: float, sole_width: float,
    heel_length: float, skin: dict[str, np.ndarray],
) -> tuple[SolePoint, ...]:
    """The footprint (:mod:`.core.footprint`): heel, ball and toe tip, each at both sides of
    the foot and in its middle, in their bones' rest frames.

    The sole lies in the rest pose's floor: the plane, horizontal in world space, through the
    lowest vertex the foot and toe bones move in the character's mesh (skinned to them, or
    rigid parts parented to them), or without a mesh
    through the lowest of the foot's joints and heel bones (a BVH skeleton's toe end, the
    Rigify metarig's ``heel.02``); or ``sole_height`` (armature units) below the ankle where
    set. With a mesh the outline is the mesh's: the heel and toe tip rows at the rearmost and
    frontmost points of the foot's vertices below the ankle, each row as wide as those vertices
    near it; without one the heel is a heel bone's back (or, without one, a little over a
    quarter of the ankle's distance to the toe tip behind the ankle) and the toe tip the toe
    bone's tail, and the width a heel bone's (the metarig's ``heel.02`` lies across the heel)
    or a fraction of the foot's length. ``sole_width`` (armature units), where set,
    gives every row that width. The ball row lies under the toe joint; it and the tip row
    are fixed to the toe bone (where the toe reaches past the ball), the heel row to the foot.
    """
    bones = obj.data.bones
    foot = bones[leg.foot]
    toe = bones[leg.toe] if leg.toe else None
    up, ankle, ball, forward, across = _foot_frame(obj, foot, toe)
    ball_ahead = float(np.dot(ball - ankle, forward))
    outline, floor = _bone_outline(foot, toe, up, ankle, ball, forward, across)

    parts = [skin[name] for name in (leg.foot, leg.toe) if name in skin]
    vertices = np.concatenate(parts) if parts else np.empty((0, 3))
    if len(vertices):
        floor = float(np.min(vertices @ up))
        below_ankle = vertices[vertices @ up < np.dot(ankle, up)]
        if len(below_ankle):
            outline = _mesh_outline((below_ankle - ankle) @ forward, (below_ankle - ankle) @ across, ball_ahead)
    if heel_length > 0:
        outline[0] = [(-heel_length, side) for _, side in outline[0]]
    if sole_width > 0:
        outline = [[(row[1][0], row[1][1] + side * 0.5 * sole_width) for side in (-1, 0, 1)]
                   for row in outline]
    if sole_height > 0:
        floor = np.dot(ankle, up) - sole_height
    # The ball and tip rows ride on the toe: in the roll the foot turns about the toe joint
    # while the toes, and the ground under the joint, stay put.
    front_bone = toe if toe is not None and outline[2][1][0] > ball_ahead else foot
    return tuple(
        _on_floor(ankle + along * forward + side * across, up, floor, foot if row == 0 else front_bone)
        for row, points in enumerate(outline)
        for along, side in points
    )


def _level(vector: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``vector`` ``(3,)`` less its part along the unit ``up``."""
    return vector - np.dot(vector, up) * up


def _foot_frame(obj: bpy.types.Object, foot: bpy.types.Bone, toe: bpy.types.Bone | None):
    """The foot's rest in armature space, each ``(3,)``: world up, the ankle, the ball (the
    toe joint), and the level unit directions forward (ankle to ball) and across
    (``up x forward``)."""
    up = _up_in_armature(obj)
    ankle = np.array(foot.head_local)
    # The toe's head, not the foot's tail: imported bones (glTF) often point anywhere.
    ball = np.array(toe.head_local) if toe else np.array(foot.tail_local)
    forward = _level(ball - ankle, up)
    if np.linalg.norm(forward) < 1e-6 * max(foot.length, 1e-6):
        forward = _level(np.array(foot.tail_local) - ankle, up)
    forward /= np.linalg.norm(forward) or 1.0
    return up, ankle, ball, forward, np.cross(up, forward)


def _bone_outline(
    foot: bpy.types.Bone, toe: bpy.types.Bone | None, up: np.ndarray, ankle: np.ndarray,
    ball: np.ndarray, forward: np.ndarray, across: np.ndarray,
) -> tuple[list, float]:
    """The footprint from the bones alone (see :func:`_sole`): rows of ``(along, side)``
    points as :func:`_mesh_outline`'s, and the floor's height along ``up``, armature units."""
    joints = [ankle, ball]
    tip = ball
    if toe is not None:
        toe_tail = np.array(toe.tail_local)
        toe_direction = _level(toe_tail - ball, up)
        # A toe bone that does not point ahead (a glTF toe joint's made-up tail) says nothing
        # about where the toes end.
        if np.dot(toe_direction, forward) > 0.5 * np.linalg.norm(toe_direction):
            tip = toe_tail
            joints.append(toe_tail)
    heel_markers = [
        np.array(p)
        for child in foot.children
        if "heel" in name_words(child.name)
        for p in (child.head_local, child.tail_local)
    ]
    ball_ahead = float(np.dot(ball - ankle, forward))
    tip_ahead = float(np.dot(tip - ankle, forward))
    heel_back = min([0.0] + [np.dot(p - ankle, forward) for p in heel_markers])
    floor = min(np.dot(p, up) for p in joints + heel_markers)
    length = max(tip_ahead - heel_back, 1e-6)
    if heel_markers:  # a heel bone lies across the heel
        half = 0.5 * (max(np.dot(p - ankle, across) for p in heel_markers)
                      - min(np.dot(p - ankle, across) for p in heel_markers))
    else:
        half = 0.0
    half = half if half > 0.05 * length else 0.5 * _WIDTH_OF_LENGTH * length
    centre = float(np.mean([np.dot(p - ankle, across) for p in heel_markers])) if heel_markers else 0.0
    ball_side, tip_side = float(np.dot(ball - ankle, across)), float(np.dot(tip - ankle, across))
    outline = [
        [(heel_back, centre + side * half) for side in (-1, 0, 1)],
        [(ball_ahead, ball_side + side * half) for side in (-1, 0, 1)],
        [(tip_ahead, tip_side + side * half) for side in (-1, 0, 1)],
    ]
    return outline, floor


def _on_floor(point: np.ndarray, up: np.ndarray, floor: float, bone: bpy.types.Bone) -> SolePoint:
    """``point`` ``(3,)``, armature space, taken along ``up`` onto the floor (its height along
    ``up``), in ``bone``'s rest frame."""
    point = point - (np.dot(point, up) - floor) * up
    local = pose.invert(np.array(bone.matrix_local)) @ np.append(point, 1.0)
    return SolePoint(bone.name, local)


def _mesh_outline(along: np.ndarray, side: np.ndarray, ball_ahead: float) -> list:
    """Rows of ``(along, side)`` points (heel, ball, tip; one side, centre, other side) of the
    outline of a foot's vertices below the ankle, given as distances along the foot and
    across it from the ankle."""
    back, front = float(along.min()), float(along.max())
    length = max(front - back, 1e-6)

    def row(at, band):
        near = np.abs(along - at) <= band * length
        if not near.any():
            near = np.ones(len(along), dtype=bool)
        low, high = int(np.argmin(np.where(near, side, np.inf))), int(np.argmax(np.where(near, side, -np.inf)))
        middle = 0.5 * (side[low] + side[high])
        return [(float(along[low]), float(side[low])), (at, float(middle)), (float(along[high]), float(side[high]))]

    heel = row(back + _HEEL_BAND * length, _HEEL_BAND)
    tip = row(front - _TIP_BAND * length, _TIP_BAND)
    # The centre points at the very back and front: where the heel and the toes end.
    heel[1], tip[1] = (back, heel[1][1]), (front, tip[1][1])
    return [heel, row(min(max(ball_ahead, back), front), _BALL_BAND), tip]


def rig_rest(
    obj: bpy.types.Object, legs: list[LegBones], sole_height: float,
    allow_constraints: bool = False, sole_width: float = 0.0, heel_length: float = 0.0,
) -> RigRest:
    """The core's description of ``obj``'s armature for a bake of ``legs``.

    Raises RigError for a generated Rigify control rig, broken leg chains, and legs or a
    pelvis that constraints place (the keys would not show). With ``allow_constraints`` (a
    generated Rigify rig baked onto its controls, :mod:`.rigify`) constrained legs are
    accepted: the bake samples them as they evaluate and keys the controls instead.
    """
    armature = obj.data
    if not allow_constraints:
        _refuse_control_rig(armature)
    for leg in legs:
        check_leg(obj, leg)
    pelvis = pelvis_of(armature, legs)
    if not allow_constraints:
        _check_not_constrained(obj, [pelvis] + [n for l in legs for n in (l.thigh, l.shin, l.foot)])
    # Uniform scale (the core refuses any other): the sole height is given in world units.
    scale = float(np.linalg.norm(np.array(obj.matrix_world)[:3, 0])) or 1.0
    feet = {name for leg in legs for name in (leg.foot, leg.toe) if name}
    skin = _weighted_vertices(obj, skinned_meshes(obj), feet)
    for name, vertices in _parented_vertices(obj, feet).items():
        skin[name] = np.concatenate([skin[name], vertices]) if name in skin else vertices
    leg_rigs = tuple(
        LegRig(leg.thigh, leg.shin, leg.foot, leg.toe,
               _sole(obj, leg, sole_height / scale, sole_width / scale, heel_length / scale, skin))
        for leg in legs
    )
    return RigRest(
        pelvis=pelvis,
        legs=leg_rigs,
        rest={b.name: np.array(b.matrix_local) for b in armature.bones},
        parent={b.name: (b.parent.name if b.parent else None) for b in armature.bones},
    )


def bones_to_sample(rig: RigRest) -> list[str]:
    """Every bone whose pose the core reads: the legs and their ancestors up to the root."""
    names = []
    for leg in rig.legs:
        for name in leg.bones:
            bone = name
            while bone is not None and bone not in names:
                names.append(bone)
                bone = rig.parent[bone]
    # The pelvis is an ancestor of every thigh: it and its parents are in already.
    return names
