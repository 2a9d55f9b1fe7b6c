"""Steps as the animator marks them, before they are valid: each edit the annotation tools
make (mark a strike, plant, roll or lift at a frame, jump between events, repair what the
Problems panel lists), and every problem the panel lists, on plain data. The rules a valid
step keeps are :mod:`.steps`'s; where steps are stored is ``step_storage``'s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from . import steps as core_steps
from .errors import StepsError


@dataclass(frozen=True)
class StoredStep:
    """A step as stored, before validation: it may be open (marked plant, no lift yet: ``lift
    == plant``), out of order or overlapping. ``index`` is its position in
    ``action.footfall.steps`` (-1 for a step not stored yet); ``strike`` and ``roll`` are None
    where not marked."""

    foot: str
    plant: int
    lift: int
    suggested: bool = False
    index: int = -1
    strike: int | None = None
    roll: int | None = None

    @classmethod
    def of(cls, foot: str, step: core_steps.Step, suggested: bool = False) -> "StoredStep":
        return cls(foot, step.plant, step.lift, suggested, strike=step.strike, roll=step.roll)

    def as_step(self) -> core_steps.Step:
        return core_steps.Step(self.plant, self.lift, self.strike, self.roll)

    @property
    def is_open(self) -> bool:
        return self.lift == self.plant

    @property
    def contact(self) -> int:
        """First frame of contact: the strike, or the plant without one."""
        return self.plant if self.strike is None else self.strike

    def contains(self, frame: int) -> bool:
        return self.contact <= frame < self.lift

    def label(self) -> str:
        return f"{self.foot} {self.plant}-" + ("?" if self.is_open else str(self.lift))

    def key(self) -> tuple:
        """What identifies the step's annotation (not its place in the list)."""
        return self.foot, self.plant, self.lift, self.strike, self.roll


def _of_foot(steps: list[StoredStep], foot: str) -> list[StoredStep]:
    return sorted((s for s in steps if s.foot == foot), key=lambda s: (s.plant, s.lift))


def replaced(steps, old: StoredStep | None, new: StoredStep | None) -> list[StoredStep]:
    """``steps`` with ``old`` taken out (the very object) and ``new`` added, where given."""
    kept = [s for s in steps if s is not old]
    return kept + ([new] if new is not None else [])


def plan_plant(steps: list[StoredStep], foot: str, frame: int):
    """Mark Plant at ``frame``: ``(steps, active step, what was done)``.

    Inside a step, its plant moves to ``frame``; otherwise the foot's open step moves there,
    or a new open step starts there.
    """
    own = _of_foot(steps, foot)
    inside = next((s for s in own if s.plant < frame < s.lift), None)
    if inside is not None:
        new = _within(replace(inside, plant=frame, suggested=False), None)
        return replaced(steps, inside, new), new, f"Moved the plant of {foot} to frame {frame}"
    if any(s.plant == frame and not s.suggested for s in own):
        raise StepsError(f"{foot} already plants at frame {frame}")
    same = next((s for s in own if s.plant == frame), None)
    if same is not None:  # a suggestion planted here: marking it accepts it
        new = replace(same, suggested=False)
        return replaced(steps, same, new), new, f"Accepted the step of {foot} at frame {frame}"
    opened = next((s for s in reversed(own) if s.is_open), None)
    new = StoredStep(foot, frame, frame)
    if opened is not None:
        return replaced(steps, opened, new), new, f"Moved the open plant of {foot} to frame {frame}"
    return steps + [new], new, f"{foot} plants at frame {frame}: mark its lift next"


def plan_lift(steps: list[StoredStep], foot: str, frame: int):
    """Mark Lift at ``frame``: ``(steps, active step, what was done)``.

    The foot's last step planted before ``frame`` ends there: an open step is closed, a
    closed one gets its lift moved (earlier or later). No other plant lies between that
    step's plant and ``frame``, so steps never overlap.
    """
    before = [s for s in _of_foot(steps, foot) if s.plant < frame]
    if not before:
        raise StepsError(f"{foot} has no plant before frame {frame}: mark the plant first")
    step = before[-1]
    new = _within(replace(step, lift=frame, suggested=False), None)
    verb = "closed" if step.is_open else "moved the lift of"
    return replaced(steps, step, new), new, f"{foot}: {verb} the step {step.plant}-{frame}"


def plan_strike(steps: list[StoredStep], foot: str, frame: int):
    """Mark Strike at ``frame``: ``(steps, active step, what was done)``.

    The heel strike of the foot's next plant (at or after ``frame``) is set to ``frame``: the
    heel touches down there and the foot turns down onto the plant. It must come at or after
    the lift of the step before.
    """
    own = _of_foot(steps, foot)
    step = next((s for s in own if s.plant >= frame), None)
    if step is None:
        raise StepsError(f"{foot} has no plant at or after frame {frame}: mark the plant first")
    before = [s for s in own if s.plant < step.plant and not s.is_open]
    if before and frame < before[-1].lift:
        raise StepsError(
            f"{foot} is still on the ground at frame {frame} ({before[-1].label()}): a heel strike "
            "comes after the lift of the step before"
        )
    new = replace(step, strike=frame, suggested=False)
    return replaced(steps, step, new), new, f"{foot}: heel strike at frame {frame}, plant at {step.plant}"


def plan_roll(steps: list[StoredStep], foot: str, frame: int):
    """Mark Roll at ``frame``: ``(steps, active step, what was done)``.

    The heel-off of the step the foot stands on at ``frame`` (planted at or before it and
    lifting after it, or open) is set to ``frame``: the heel rises there and the foot turns
    about the ball until the lift.
    """
    step = next(
        (s for s in reversed(_of_foot(steps, foot)) if s.plant <= frame and (frame < s.lift or s.is_open)),
        None,
    )
    if step is None:
        raise StepsError(
            f"{foot} stands on no step at frame {frame}: a roll marks the heel-off of a step, "
            "between its plant and its lift"
        )
    new = replace(step, roll=frame, suggested=False)
    return replaced(steps, step, new), new, f"{foot}: heel-off (roll) at frame {frame} in {new.label()}"


def step_at(steps: list[StoredStep], foot: str | None, frame: int) -> StoredStep:
    """The step of ``foot`` (any foot when None, if only one) at ``frame``: planted there or
    open at that frame."""
    found = [
        s for s in steps
        if (foot is None or s.foot == foot) and (s.contains(frame) or s.plant == frame)
    ]
    if not found:
        where = foot or "any foot"
        raise StepsError(f"No step of {where} at frame {frame}")
    if len(found) > 1:
        feet = ", ".join(sorted({s.foot for s in found}))
        raise StepsError(f"Steps of {feet} are at frame {frame}: select the foot (or choose a side)")
    return found[0]


# The events of a step in time order, as ``jump_step``'s ``event`` names them.
EVENTS = ('STRIKE', 'PLANT', 'ROLL', 'LIFT')


def _event_frame(step: StoredStep, event: str) -> int | None:
    """The frame of one event of ``step``, None where it has none (an open step's lift)."""
    return {
        'STRIKE': step.strike, 'PLANT': step.plant, 'ROLL': step.roll,
        'LIFT': None if step.is_open else step.lift,
    }[event]


def jump_target(steps: list[StoredStep], frame: int, direction: str, event: str) -> int:
    """The next (or previous) frame after (before) ``frame`` of ``event`` ('STRIKE', 'PLANT',
    'ROLL', 'LIFT', or 'ANY' of them) of any of ``steps``."""
    events = EVENTS if event == 'ANY' else (event,)
    frames = {f for step in steps for e in events if (f := _event_frame(step, e)) is not None}
    candidates = sorted(f for f in frames if (f > frame if direction == 'NEXT' else f < frame))
    if not candidates:
        what = "strike, plant, roll or lift" if event == 'ANY' else event.lower()
        side = "after" if direction == 'NEXT' else "before"
        raise StepsError(f"No {what} {side} frame {frame}")
    return candidates[0] if direction == 'NEXT' else candidates[-1]


def _within(step: StoredStep, first: int | None) -> StoredStep:
    """``step`` with a strike after its plant or before ``first``, or a roll outside plant to
    lift, dropped: an edit of the plant or lift never leaves the events out of order."""
    if step.strike is not None and (step.strike > step.plant or first is not None and step.strike < first):
        step = replace(step, strike=None)
    if step.roll is not None and not step.plant <= step.roll <= step.lift:
        step = replace(step, roll=None)
    return step


def fixed(steps: list[StoredStep], index: int, fix: str, frame_range) -> list[StoredStep]:
    """``steps`` with the stored step ``index`` repaired by ``fix`` (see StepProblem.fixes)."""
    step = next((s for s in steps if s.index == index), None)
    if step is None:
        raise StepsError(f"There is no step number {index}")
    if fix == 'DELETE':
        return replaced(steps, step, None)
    if fix == 'ACCEPT':
        return replaced(steps, step, replace(step, suggested=False))
    if fix == 'SWAP':
        return replaced(steps, step, replace(step, plant=step.lift, lift=step.plant, strike=None, roll=None))
    if fix == 'CLEAR_STRIKE':
        return replaced(steps, step, replace(step, strike=None))
    if fix == 'CLEAR_ROLL':
        return replaced(steps, step, replace(step, roll=None))
    if fix == 'CLAMP':
        first, last = frame_range
        plant, lift = max(step.plant, first), min(step.lift, last + 1)
        new = _within(replace(step, plant=plant, lift=lift), first) if lift > plant else None
        return replaced(steps, step, new)
    if fix in {'TRIM', 'MERGE'}:
        own = _of_foot([s for s in steps if s.lift > s.plant], step.foot)
        later = [s for s in own if s is not step and step.plant <= s.contact < step.lift]
        if not later:
            raise StepsError(f"{step.label()} overlaps no other step")
        if fix == 'TRIM':
            lift = later[0].contact
            new = _within(replace(step, lift=lift), None) if lift > step.plant else None
            return replaced(steps, step, new)
        last_step = max(later + [step], key=lambda s: s.lift)
        merged = [s for s in steps if s is not step and s not in later]
        return merged + [replace(
            step, lift=last_step.lift, roll=last_step.roll, suggested=any(s.suggested for s in later + [step])
        )]
    raise StepsError(f"Unknown fix '{fix}'")


@dataclass(frozen=True)
class StepProblem:
    """One thing that keeps the bake from using the steps.

    kind : 'OPEN', 'REVERSED', 'STRIKE_ORDER', 'ROLL_ORDER', 'OVERLAP', 'OUTSIDE',
        'UNKNOWN_FOOT', 'SUGGESTED' or 'NO_STEPS'
    index : the stored step to fix (-1 for NO_STEPS)
    fixes : values of ``footfall.fix_step``'s ``fix`` that repair it
    """

    kind: str
    foot: str
    message: str
    index: int = -1
    fixes: tuple[str, ...] = ()


# The Problems panel's words for a step's order problem, and the fixes it offers.
_ORDER_LABELS = {
    "OPEN": ("{foot} {step.plant}: no lift marked", ("DELETE",)),
    core_steps.REVERSED: ("{foot} {step.plant}-{step.lift}: lift before plant", ("SWAP", "DELETE")),
    core_steps.STRIKE_ORDER: ("{label}: strike ({step.strike}) after the plant", ("CLEAR_STRIKE", "DELETE")),
    core_steps.ROLL_ORDER: ("{label}: roll ({step.roll}) outside plant to lift", ("CLEAR_ROLL", "DELETE")),
}


def step_problems(
    steps: list[StoredStep], feet: list[str], frame_range: tuple[int, int] | None
) -> list[StepProblem]:
    """Every problem of ``steps`` (not only the first, as :func:`core.steps.validate`).

    Parameters
    ----------
    feet : the armature's foot bones
    frame_range : (first, last) keyed frames of the action, inclusive
    """
    problems = []
    for foot in feet:
        if not any(step.foot == foot for step in steps):
            problems.append(StepProblem("NO_STEPS", foot, f"{foot} has no steps"))
    by_foot: dict[str, list[StoredStep]] = {}
    for step in steps:
        by_foot.setdefault(step.foot, []).append(step)
    for foot, foot_steps in by_foot.items():
        if foot not in feet:
            for step in foot_steps:
                problems.append(StepProblem(
                    "UNKNOWN_FOOT", foot, f"{step.label()}: '{foot}' is not a foot of the legs",
                    step.index, ("DELETE",),
                ))
            continue
        ordered = sorted(foot_steps, key=lambda s: (s.plant, s.lift))
        for step in ordered:
            problem = "OPEN" if step.is_open else core_steps.order_problem(step)
            if problem is not None:
                message, fixes = _ORDER_LABELS[problem]
                problems.append(StepProblem(
                    problem, foot, message.format(foot=foot, label=step.label(), step=step), step.index, fixes
                ))
            elif frame_range is not None and core_steps.outside(step, frame_range):
                problems.append(StepProblem(
                    "OUTSIDE", foot,
                    f"{step.label()}: outside the action (frames {frame_range[0]}-{frame_range[1]})",
                    step.index, ("CLAMP", "DELETE"),
                ))
            if step.suggested:
                problems.append(StepProblem(
                    "SUGGESTED", foot, f"{step.label()}: suggested, not accepted", step.index,
                    ("ACCEPT", "DELETE"),
                ))
        proper = [s for s in ordered if s.lift > s.plant]
        for before, after in zip(proper, proper[1:]):
            if core_steps.overlaps(before, after):
                problems.append(StepProblem(
                    "OVERLAP", foot, f"{before.label()} overlaps {after.plant}-{after.lift}",
                    before.index, ("TRIM", "MERGE"),
                ))
    return problems
