"""The armature's legs: found by name and hierarchy, checked, and described for the core."""

from __future__ import annotations

import re
from dataclasses import dataclass

import bpy
import numpy as np

from .core.errors import RigError
from .core.solve import LegRig, RigRest, SolePoint

_SIDE_PATTERNS = {
    "L": (r"(^|[^a-z])left", r"[._\-\s]l$", r"^l[._\-\s]", r"[._\-\s]l[._\-\s]"),
    "R": (r"(^|[^a-z])right", r"[._\-\s]r$", r"^r[._\-\s]", r"[._\-\s]r[._\-\s]"),
}
# Names of each part of a leg in common rigs, matched as whole words after the side is removed.
_ROLE_WORDS = {
    "thigh": ("thigh", "upleg", "upperleg", "hip"),
    "shin": ("shin", "calf", "leg", "knee", "lowerleg", "shank"),
    "foot": ("foot", "ankle"),
    "toe": ("toe", "toes", "ball", "toebase"),
}
# Bones a rig adds around its deform chain; never a leg's own bone.
_HELPER_WORDS = ("ik", "fk", "ctrl", "control", "mch", "pole", "target", "twist", "roll", "heel")


def side_of(name: str) -> str | None:
    """'L', 'R' or None from a bone name (``thigh.L``, ``LeftUpLeg``, ``calf_r``, ...)."""
    lowered = name.lower().split(":")[-1]
    for side, patterns in _SIDE_PATTERNS.items():
        if any(re.search(pattern, lowered) for pattern in patterns):
            return side
    return None


def _words(name: str) -> list[str]:
    bare = name.split(":")[-1]
    bare = re.sub(r"(?i)left|right", " ", bare)
    bare = re.sub(r"([a-z])([A-Z])", r"\1 \2", bare)
    return [w for w in re.split(r"[^a-zA-Z]+", bare.lower()) if w not in ("", "l", "r")]


def role_of(name: str) -> str | None:
    """'thigh', 'shin', 'foot', 'toe' or None from a bone name."""
    words = _words(name)
    if any(w in _HELPER_WORDS for w in words):
        return None
    joined = "".join(words)
    for role in ("toe", "foot", "thigh", "shin"):
        if any(w in _ROLE_WORDS[role] for w in words) or joined in _ROLE_WORDS[role]:
            return role
    return None


@dataclass(frozen=True)
class LegBones:
    """Bone names of one leg."""

    side: str
    thigh: str
    shin: str
    foot: str
    toe: str | None


def find_legs(armature: bpy.types.Armature) -> list[LegBones]:
    """Legs found by name and hierarchy: a bone named as a foot, with the shin its parent and
    the thigh the shin's parent (their own names are not required to match).

    Raises RigError when a side has no leg or more than one candidate, naming them.
    """
    legs = []
    for side in ("L", "R"):
        candidates = []
        for bone in armature.bones:
            if side_of(bone.name) != side or role_of(bone.name) != "foot":
                continue
            shin = bone.parent
            thigh = shin.parent if shin else None
            if shin is None or thigh is None:
                continue
            toes = [c for c in bone.children if role_of(c.name) == "toe"] or list(bone.children)
            candidates.append(
                LegBones(side, thigh.name, shin.name, bone.name, toes[0].name if toes else None)
            )
        # Rigs that keep control and mechanism copies of a leg deform only with the real one.
        deform = [c for c in candidates if armature.bones[c.foot].use_deform]
        if deform:
            candidates = deform
        if len(candidates) > 1:
            names = ", ".join(c.foot for c in candidates)
            raise RigError(
                f"Several {('left', 'right')[side == 'R']} feet could be the leg's: {names}. "
                "Set the leg bones by hand in the Footfall panel"
            )
        legs.extend(candidates)
    if not legs:
        raise RigError(
            f"No legs found in armature '{armature.name}': name the bones like thigh.L/shin.L/"
            "foot.L or LeftUpLeg/LeftLeg/LeftFoot, or set them in the Footfall panel"
        )
    return legs


def check_leg(armature: bpy.types.Armature, leg: LegBones) -> None:
    """Raise RigError unless the leg's bones exist, are parented in order and have length."""
    for role in ("thigh", "shin", "foot", "toe"):
        name = getattr(leg, role)
        if name is None and role == "toe":
            continue
        if not name or name not in armature.bones:
            raise RigError(f"Leg bone '{name}' ({role}) is not in armature '{armature.name}'")
        if armature.bones[name].length < 1e-5:
            raise RigError(f"Bone '{name}' has zero length: the leg chain cannot be solved")
    chain = [leg.thigh, leg.shin, leg.foot] + ([leg.toe] if leg.toe else [])
    for parent, child in zip(chain, chain[1:]):
        actual = armature.bones[child].parent
        if actual is None or actual.name != parent:
            raise RigError(
                f"Bone '{child}' must be a child of '{parent}' for the leg chain "
                f"{' > '.join(chain)}"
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


def _sole(armature: bpy.types.Armature, leg: LegBones, sole_height: float) -> tuple[SolePoint, ...]:
    """Heel, ball and toe tip in their bones' rest frames.

    The sole lies in the rest pose's horizontal plane through the lowest of the foot's
    joints (the toe tip on most rigs), or ``sole_height`` below the ankle where set.
    """
    foot = armature.bones[leg.foot]
    toe = armature.bones[leg.toe] if leg.toe else None
    ankle = np.array(foot.head_local)
    ball = np.array(foot.tail_local)
    tip = np.array(toe.tail_local) if toe else ball
    floor = ankle[2] - sole_height if sole_height > 0 else min(ball[2], tip[2])

    def on_floor(point, bone):
        local = np.linalg.inv(np.array(bone.matrix_local)) @ np.append(point[:2], [floor, 1.0])
        return SolePoint(bone.name, local)

    return (on_floor(ankle, foot), on_floor(ball, foot), on_floor(tip, toe or foot))


def rig_rest(obj: bpy.types.Object, legs: list[LegBones], sole_height: float) -> RigRest:
    """The core's description of ``obj``'s armature for a bake of ``legs``."""
    armature = obj.data
    for leg in legs:
        check_leg(armature, leg)
    pelvis = pelvis_of(armature, legs)
    # Uniform scale (the core refuses any other): the sole height is given in world units.
    scale = float(np.linalg.norm(np.array(obj.matrix_world)[:3, 0])) or 1.0
    leg_rigs = tuple(
        LegRig(leg.thigh, leg.shin, leg.foot, leg.toe, _sole(armature, leg, sole_height / scale))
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
