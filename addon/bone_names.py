"""Bone names: which side and which part of a leg a bone is, by its name alone, and the
names of one leg's bones. No Blender data here: the rules are plain text, shared by the rig's
discovery (:mod:`.rig`) and a generated Rigify rig's (:mod:`.rigify`)."""

from __future__ import annotations

import re
from dataclasses import dataclass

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
# A namespace some exporters put before every bone name (Mixamo's "mixamorig:", or
# "mixamorig_" where the colon did not survive an FBX round trip).
_PREFIX = re.compile(r"^(.*:|mixamorig\d*_)")


def _bare(name: str) -> str:
    return _PREFIX.sub("", name)


def side_of(name: str) -> str | None:
    """'L', 'R' or None from a bone name (``thigh.L``, ``LeftUpLeg``, ``calf_r``, ``lShin``)."""
    bare = _bare(name)
    lowered = bare.lower()
    for side, patterns in _SIDE_PATTERNS.items():
        if any(re.search(pattern, lowered) for pattern in patterns):
            return side
    # A lower-case side letter glued to a capitalised word: lThigh, rFoot (Daz style); or a
    # capital one ending a word: FootL, UpperLegR (Quaternius style).
    glued = re.match(r"^([lr])[A-Z]", bare) or re.search(r"[a-z]([LR])$", bare)
    return glued.group(1).upper() if glued else None


def name_words(name: str) -> list[str]:
    """A bone name's words, lower case, without its namespace and side (``LeftUpLeg``: up,
    leg)."""
    bare = re.sub(r"(?i)left|right", " ", _bare(name))
    bare = re.sub(r"^[lr](?=[A-Z])", " ", bare)
    bare = re.sub(r"([a-z])([A-Z])", r"\1 \2", bare)
    return [w for w in re.split(r"[^a-zA-Z]+", bare.lower()) if w not in ("", "l", "r")]


def is_helper(name: str) -> bool:
    """Whether a bone's name marks it as one a rig adds around its deform chain (an IK or FK
    copy, a control, a pole, a twist bone...): never a leg's own bone."""
    return any(word in _HELPER_WORDS for word in name_words(name))


def role_of(name: str) -> str | None:
    """'thigh', 'shin', 'foot', 'toe' or None from a bone name."""
    if is_helper(name):
        return None
    words = name_words(name)
    joined = "".join(words)
    for role in ("toe", "foot", "thigh", "shin"):
        if any(w in _ROLE_WORDS[role] for w in words) or joined in _ROLE_WORDS[role]:
            return role
    return None


@dataclass(frozen=True)
class LegBones:
    """Bone names of one leg.

    ``guessed`` is True where the names do not say which side the leg is on and the side was
    read from the rest pose instead: show it, so that the user checks it.
    """

    side: str
    thigh: str
    shin: str
    foot: str
    toe: str | None
    guessed: bool = False
