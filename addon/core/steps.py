"""Step annotations: when each foot plants and lifts.

A step of one foot is the interval ``plant <= f < lift``: ``plant`` is the first frame the foot
stands still on the ground, ``lift`` the first frame after it leaves it (method.md, "Words used
here"). This module parses and validates the ``footfall.steps`` JSON format and turns steps
into per-frame masks; it knows nothing about where the steps are stored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .errors import StepsError

FORMAT = "footfall.steps"
VERSION = 1
# A steps file larger than this is not an annotation file (one step is ~30 bytes).
MAX_FILE_BYTES = 8 * 1024 * 1024


@dataclass(frozen=True, order=True)
class Step:
    """One planted interval of one foot: frames ``plant <= f < lift``."""

    plant: int
    lift: int


StepsByFoot = dict[str, tuple[Step, ...]]


def validate(steps: StepsByFoot, frame_range: tuple[int, int] | None = None) -> None:
    """Raise :class:`StepsError` for reversed, empty or overlapping steps.

    Parameters
    ----------
    steps : dict of foot bone name -> sorted tuple of Step
    frame_range : (first, last) inclusive, optional
        Where given, every planted frame must lie inside it.
    """
    for foot, foot_steps in steps.items():
        previous = None
        for step in foot_steps:
            if step.lift <= step.plant:
                raise StepsError(
                    f"Step of '{foot}' at frame {step.plant}: lift ({step.lift}) must come after "
                    f"plant ({step.plant})"
                )
            if previous is not None and step.plant < previous.lift:
                raise StepsError(
                    f"Steps of '{foot}' overlap: {previous.plant}-{previous.lift} and "
                    f"{step.plant}-{step.lift}"
                )
            if frame_range is not None:
                first, last = frame_range
                if step.plant < first or step.lift - 1 > last:
                    raise StepsError(
                        f"Step of '{foot}' {step.plant}-{step.lift} lies outside the animation "
                        f"(frames {first}-{last})"
                    )
            previous = step


def from_pairs(pairs_by_foot: dict[str, list[tuple[int, int]]]) -> StepsByFoot:
    """Build sorted, validated steps from ``{foot: [(plant, lift), ...]}``."""
    steps = {
        foot: tuple(sorted(Step(int(plant), int(lift)) for plant, lift in pairs))
        for foot, pairs in pairs_by_foot.items()
    }
    validate(steps)
    return steps


def to_json_dict(steps: StepsByFoot) -> dict:
    """The ``footfall.steps`` document for ``steps``."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "feet": {
            foot: [{"plant": s.plant, "lift": s.lift} for s in foot_steps]
            for foot, foot_steps in steps.items()
        },
    }


def from_json_text(text: str, source: str = "steps JSON") -> StepsByFoot:
    """Parse and validate a ``footfall.steps`` document.

    Every problem raises :class:`StepsError` naming ``source`` and what is wrong, so that a
    user can fix the file.
    """
    if len(text) > MAX_FILE_BYTES:
        raise StepsError(f"{source} is {len(text)} bytes, larger than any steps file can be")
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise StepsError(f"{source} is not valid JSON: {error}") from None
    if not isinstance(document, dict):
        raise StepsError(f"{source} must be a JSON object with format '{FORMAT}'")
    if document.get("format") != FORMAT:
        raise StepsError(
            f"{source} has format {document.get('format')!r}, expected '{FORMAT}'"
        )
    if document.get("version") != VERSION:
        raise StepsError(
            f"{source} has version {document.get('version')!r}; this Footfall reads version "
            f"{VERSION}"
        )
    feet = document.get("feet")
    if not isinstance(feet, dict) or not feet:
        raise StepsError(f"{source} has no steps: 'feet' must map foot bone names to steps")
    pairs_by_foot = {}
    for foot, entries in feet.items():
        if not isinstance(entries, list):
            raise StepsError(f"{source}: steps of '{foot}' must be a list")
        pairs = []
        for index, entry in enumerate(entries):
            if not isinstance(entry, dict) or not all(
                isinstance(entry.get(key), int) and not isinstance(entry.get(key), bool)
                for key in ("plant", "lift")
            ):
                raise StepsError(
                    f"{source}: step {index} of '{foot}' must be "
                    '{"plant": <integer frame>, "lift": <integer frame>}'
                )
            pairs.append((entry["plant"], entry["lift"]))
        pairs_by_foot[foot] = pairs
    return from_pairs(pairs_by_foot)


def planted_mask(foot_steps: tuple[Step, ...], frames: np.ndarray) -> np.ndarray:
    """Boolean array, shape ``frames.shape``: True where the foot is planted."""
    if not foot_steps:
        return np.zeros(frames.shape, dtype=bool)
    plants = np.array([s.plant for s in foot_steps])
    lifts = np.array([s.lift for s in foot_steps])
    # Steps are sorted and do not overlap: the one that starts last at or before each frame.
    index = np.searchsorted(plants, frames, side="right") - 1
    return (index >= 0) & (frames < lifts[np.clip(index, 0, None)])
