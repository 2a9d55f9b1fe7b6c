"""Step annotations: when each foot strikes, plants, rolls and lifts.

A step of one foot runs through the heel-toe cycle, each event a frame,
``strike <= plant <= roll <= lift``:

- ``strike`` (optional): the heel touches down; until ``plant`` the foot turns down about the
  heel, whose contact point stays put;
- ``plant``: the first frame the foot stands flat and still (or the ball, on a toe-first
  landing);
- ``roll`` (optional): the first frame the heel rises; until ``lift`` the foot turns about the
  ball, whose contact point stays put;
- ``lift``: the first frame the toes are off the ground (toe-off).

Without ``strike`` the heel strike belongs to the swing; without ``roll`` the foot is flat
until ``lift``. This module parses and validates the ``footfall.steps`` JSON format and turns
steps into per-frame masks and phases; it knows nothing about where the steps are stored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .errors import StepsError

FORMAT = "footfall.steps"
# Version 1 has plant and lift only; version 2 adds the optional strike and roll. A document
# is written as version 1 when no step uses them, so older Footfalls keep reading it, and as
# version 2 otherwise, so that they refuse it instead of baking its rolls flat.
VERSION = 2
READABLE_VERSIONS = (1, 2)
# A steps file larger than this is not an annotation file (one step is ~30 bytes).
MAX_FILE_BYTES = 8 * 1024 * 1024

# Per-frame contact phases (:func:`contact_phases`).
SWING, STRIKE, FLAT, ROLL = 0, 1, 2, 3


@dataclass(frozen=True)
class Step:
    """One contact of one foot: frames ``strike <= f < lift``, flat on ``plant <= f < roll``.

    ``strike`` and ``roll`` are None where the step does not mark them: the foot is then in
    the swing until ``plant``, and flat until ``lift``.
    """

    plant: int
    lift: int
    strike: int | None = None
    roll: int | None = None

    @property
    def contact(self) -> int:
        """The first frame the foot touches the ground: ``strike``, or ``plant`` without one."""
        return self.plant if self.strike is None else self.strike

    @property
    def heel_off(self) -> int:
        """The first frame after the foot stands flat: ``roll``, or ``lift`` without one."""
        return self.lift if self.roll is None else self.roll

    def in_clip(self, first: int, last: int) -> bool:
        """Whether the foot is on the ground on some frame of ``first..last`` (inclusive)."""
        return self.lift > first and self.contact <= last

    def _order(self) -> tuple[int, int, int, int]:
        return self.plant, self.lift, self.contact, self.heel_off

    def __lt__(self, other: "Step") -> bool:
        return self._order() < other._order()

    def as_json(self) -> dict:
        entry = {} if self.strike is None else {"strike": self.strike}
        entry.update(plant=self.plant)
        if self.roll is not None:
            entry["roll"] = self.roll
        entry["lift"] = self.lift
        return entry


StepsByFoot = dict[str, tuple[Step, ...]]


# The rules a foot's steps must keep, which the bake enforces (:func:`validate`) and the
# Problems panel lists, each with its own words and fixes (:func:`.marking.step_problems`).
REVERSED, STRIKE_ORDER, ROLL_ORDER = "REVERSED", "STRIKE_ORDER", "ROLL_ORDER"
_ORDER_MESSAGES = {
    REVERSED: "lift ({lift}) must come after plant ({plant})",
    STRIKE_ORDER: "strike ({strike}) must not come after plant ({plant})",
    ROLL_ORDER: "roll ({roll}) must lie between plant ({plant}) and lift ({lift})",
}


def order_problem(step) -> str | None:
    """The rule ``step``'s events break, or None: ``strike <= plant < lift`` and ``plant <=
    roll <= lift`` (``strike``, ``roll``: None where not marked). :data:`REVERSED`: the lift not
    after the plant; :data:`STRIKE_ORDER`: the strike after it; :data:`ROLL_ORDER`: the roll
    outside plant to lift. ``step``: a :class:`Step`, or anything with its four events."""
    if step.lift <= step.plant:
        return REVERSED
    if step.strike is not None and step.strike > step.plant:
        return STRIKE_ORDER
    if step.roll is not None and not step.plant <= step.roll <= step.lift:
        return ROLL_ORDER
    return None


def outside(step, frame_range: tuple[int, int]) -> bool:
    """Whether a contact frame of ``step`` lies outside ``frame_range`` (first, last,
    inclusive)."""
    first, last = frame_range
    return step.contact < first or step.lift - 1 > last


def overlaps(before, after) -> bool:
    """Whether ``after``, the foot's next step, makes contact before ``before`` lifts."""
    return after.contact < before.lift


def validate(steps: StepsByFoot, frame_range: tuple[int, int] | None = None) -> None:
    """Raise :class:`StepsError` for steps out of order, empty or overlapping.

    Parameters
    ----------
    steps : dict of foot bone name -> sorted tuple of Step
    frame_range : (first, last) inclusive, optional
        Where given, every contact frame must lie inside it.
    """
    for foot, foot_steps in steps.items():
        previous = None
        for step in foot_steps:
            problem = order_problem(step)
            if problem:
                message = _ORDER_MESSAGES[problem].format(
                    strike=step.strike, plant=step.plant, roll=step.roll, lift=step.lift
                )
                raise StepsError(f"Step of '{foot}' at frame {step.plant}: {message}")
            if previous is not None and overlaps(previous, step):
                raise StepsError(
                    f"Steps of '{foot}' overlap: {_span(previous)} and {_span(step)}"
                    + (" (a step's strike comes at or after the previous lift)" if step.strike is not None else "")
                )
            if frame_range is not None and outside(step, frame_range):
                raise StepsError(
                    f"Step of '{foot}' {_span(step)} lies outside the animation "
                    f"(frames {frame_range[0]}-{frame_range[1]})"
                )
            previous = step


def _span(step: Step) -> str:
    return f"{step.contact}-{step.lift}"


def from_steps(steps_by_foot) -> StepsByFoot:
    """Sorted, validated steps from ``{foot: iterable of Step}``."""
    steps = {foot: tuple(sorted(foot_steps)) for foot, foot_steps in steps_by_foot.items()}
    validate(steps)
    return steps


def from_pairs(pairs_by_foot: dict[str, list[tuple[int, int]]]) -> StepsByFoot:
    """Build sorted, validated steps from ``{foot: [(plant, lift), ...]}``."""
    return from_steps(
        {foot: [Step(int(plant), int(lift)) for plant, lift in pairs] for foot, pairs in pairs_by_foot.items()}
    )


def to_json_dict(steps: StepsByFoot) -> dict:
    """The ``footfall.steps`` document for ``steps``: version 1 unless a step marks a strike
    or a roll."""
    cycle = any(s.strike is not None or s.roll is not None for foot in steps.values() for s in foot)
    return {
        "format": FORMAT,
        "version": 2 if cycle else 1,
        "feet": {foot: [s.as_json() for s in foot_steps] for foot, foot_steps in steps.items()},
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
    version = document.get("version")
    if version not in READABLE_VERSIONS:
        raise StepsError(
            f"{source} has version {version!r}; this Footfall reads versions "
            f"{', '.join(map(str, READABLE_VERSIONS))}"
        )
    feet = document.get("feet")
    if not isinstance(feet, dict) or not feet:
        raise StepsError(f"{source} has no steps: 'feet' must map foot bone names to steps")
    keys = ("strike", "plant", "roll", "lift") if version >= 2 else ("plant", "lift")
    steps_by_foot = {}
    for foot, entries in feet.items():
        if not isinstance(entries, list):
            raise StepsError(f"{source}: steps of '{foot}' must be a list")
        foot_steps = []
        for index, entry in enumerate(entries):
            shape = (
                '{"strike": <integer frame, optional>, "plant": <integer frame>, '
                '"roll": <integer frame, optional>, "lift": <integer frame>}'
                if version >= 2 else '{"plant": <integer frame>, "lift": <integer frame>}'
            )
            if not isinstance(entry, dict) or not all(
                _is_frame(entry.get(key)) or (key in ("strike", "roll") and key not in entry)
                for key in keys
            ):
                raise StepsError(f"{source}: step {index} of '{foot}' must be {shape}")
            unknown = sorted(set(entry) - set(keys))
            if unknown:
                needs = " (they need version 2)" if set(unknown) <= {"strike", "roll"} else ""
                raise StepsError(
                    f"{source}: step {index} of '{foot}' has keys this version does not know: "
                    f"{', '.join(unknown)}{needs}"
                )
            foot_steps.append(Step(entry["plant"], entry["lift"], entry.get("strike"), entry.get("roll")))
        steps_by_foot[foot] = foot_steps
    return from_steps(steps_by_foot)


def _is_frame(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _step_at(foot_steps: tuple[Step, ...], frames: np.ndarray) -> np.ndarray:
    """Index of the step whose contact starts last at or before each frame (-1: none),
    shape ``frames.shape``. Steps are sorted and do not overlap."""
    contacts = np.array([s.contact for s in foot_steps])
    return np.searchsorted(contacts, frames, side="right") - 1


def _event(foot_steps, name: str) -> np.ndarray:
    return np.array([getattr(s, name) for s in foot_steps])


def planted_mask(foot_steps: tuple[Step, ...], frames: np.ndarray) -> np.ndarray:
    """Boolean array, shape ``frames.shape``: True where the foot stands on the ground, flat or
    rolling (``plant <= f < lift``)."""
    phases = contact_phases(foot_steps, frames)
    return (phases == FLAT) | (phases == ROLL)


def contact_mask(foot_steps: tuple[Step, ...], frames: np.ndarray) -> np.ndarray:
    """Boolean array, shape ``frames.shape``: True where the foot touches the ground at all
    (``strike <= f < lift``)."""
    return contact_phases(foot_steps, frames) != SWING


def contact_phases(foot_steps: tuple[Step, ...], frames: np.ndarray) -> np.ndarray:
    """The phase of each frame, shape ``frames.shape``: :data:`SWING`, :data:`STRIKE`
    (``strike <= f < plant``), :data:`FLAT` (``plant <= f < roll``) or :data:`ROLL`
    (``roll <= f < lift``)."""
    frames = np.asarray(frames)
    phases = np.full(frames.shape, SWING, dtype=np.int8)
    if not foot_steps:
        return phases
    index = _step_at(foot_steps, frames)
    owner = np.clip(index, 0, None)
    inside = (index >= 0) & (frames < _event(foot_steps, "lift")[owner])
    phases[inside] = ROLL
    phases[inside & (frames < _event(foot_steps, "heel_off")[owner])] = FLAT
    phases[inside & (frames < _event(foot_steps, "plant")[owner])] = STRIKE
    return phases
