"""Step annotations stored on the Action (``Action.footfall.steps``)."""

from __future__ import annotations

import bpy

from .core import steps as core_steps
from .core.errors import StepsError
from .core.marking import StoredStep


def read_steps(action: bpy.types.Action) -> core_steps.StepsByFoot:
    """The action's steps, sorted and validated (raises StepsError)."""
    by_foot = {}
    for step in stored_steps(action):
        by_foot.setdefault(step.foot, []).append(step.as_step())
    return core_steps.from_steps(by_foot)


def write_steps(action: bpy.types.Action, steps: core_steps.StepsByFoot) -> None:
    """Replace the action's steps."""
    write_stored(action, [StoredStep.of(foot, step) for foot, foot_steps in steps.items() for step in foot_steps])


# --- Steps as the animator edits them: unvalidated, open, suggested ----------------------


def stored_steps(action: bpy.types.Action) -> list[StoredStep]:
    """Every stored step of ``action``, as stored (nothing validated)."""
    return [
        StoredStep(
            item.foot, item.plant, item.lift, item.suggested, index,
            item.strike if item.has_strike else None, item.roll if item.has_roll else None,
        )
        for index, item in enumerate(action.footfall.steps)
    ]


def selection_holder(action: bpy.types.Action, foot: str):
    """The stored step that holds ``foot``'s list selection (its first), or None when the
    foot has no steps."""
    return next((item for item in action.footfall.steps if item.foot == foot), None)


def selected_step(action: bpy.types.Action, foot: str) -> int:
    """Index in ``action.footfall.steps`` of the step selected in ``foot``'s list, -1 for none."""
    holder = selection_holder(action, foot)
    stored = action.footfall.steps
    if holder is None or not 0 <= holder.selected < len(stored) or stored[holder.selected].foot != foot:
        return -1
    return holder.selected


def write_stored(
    action: bpy.types.Action, steps, active: StoredStep | None = None
) -> None:
    """Replace the action's steps with ``steps`` (StoredStep), sorted by foot and plant.

    Each foot's list keeps its selection: the step selected before (matched by its
    annotation), else the one now at its place in the foot's order. ``active`` (matched by
    its annotation) becomes the selection of its foot's list.
    """
    def order(step):
        return step.foot, step.plant, step.lift

    before = stored_steps(action)
    chosen = {}  # foot -> (its selected step's annotation, its place among the foot's steps)
    for foot in {step.foot for step in before}:
        index = selected_step(action, foot)
        if index >= 0:
            own = sorted((s for s in before if s.foot == foot), key=order)
            chosen[foot] = (before[index].key(), own.index(before[index]))
    if active is not None:
        chosen[active.foot] = (active.key(), 0)

    ordered = sorted(steps, key=order)
    stored = action.footfall.steps
    stored.clear()
    indices: dict[str, list[int]] = {}
    for index, step in enumerate(ordered):
        item = stored.add()
        item.foot, item.plant, item.lift, item.suggested = (
            step.foot, int(step.plant), int(step.lift), bool(step.suggested)
        )
        item.has_strike, item.strike = step.strike is not None, int(step.strike or 0)
        item.has_roll, item.roll = step.roll is not None, int(step.roll or 0)
        indices.setdefault(step.foot, []).append(index)
    for foot, own in indices.items():
        wanted, place = chosen.get(foot, (None, 0))
        found = [i for i in own if ordered[i].key() == wanted]
        stored[own[0]].selected = found[0] if found else own[min(place, len(own) - 1)]


def unaccepted_steps(action: bpy.types.Action) -> list[StoredStep]:
    """Suggested steps the animator has not accepted yet."""
    return [step for step in stored_steps(action) if step.suggested]


def require_confirmed(action: bpy.types.Action) -> None:
    """Raise StepsError while ``action`` has suggested steps not yet accepted, or open steps:
    the bake must never use a suggestion silently."""
    stored = stored_steps(action)  # read once: a long clip has hundreds
    pending = [step for step in stored if step.suggested]
    if pending:
        listed = ", ".join(step.label() for step in pending[:4]) + (", ..." if len(pending) > 4 else "")
        raise StepsError(
            f"Action '{action.name}' has {len(pending)} suggested step"
            f"{'s' if len(pending) > 1 else ''} not accepted yet ({listed}): check them and "
            "press Accept in the Footfall panel, or delete them"
        )
    unfinished = [step for step in stored if step.is_open]
    if unfinished:
        step = unfinished[0]
        raise StepsError(
            f"'{step.foot}' has a step planted at frame {step.plant} with no lift: mark its lift "
            "(Mark Lift) or delete it"
        )


def add_suggestions(action: bpy.types.Action, steps: core_steps.StepsByFoot) -> list[StoredStep]:
    """Store ``steps`` as suggestions: earlier suggestions are replaced, the animator's own
    (accepted) steps kept, and a suggestion overlapping one of them is left out. Returns the
    suggestions stored."""
    kept = [step for step in stored_steps(action) if not step.suggested]
    added = []
    for foot, foot_steps in steps.items():
        for step in foot_steps:
            overlaps = any(
                other.foot == foot and step.contact < max(other.lift, other.plant + 1)
                and other.contact < step.lift
                for other in kept
            )
            if not overlaps:
                added.append(StoredStep.of(foot, step, suggested=True))
    write_stored(action, kept + added)
    return added


# --- Problems the panel shows, each with its fix ------------------------------------------
