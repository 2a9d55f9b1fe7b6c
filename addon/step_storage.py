"""Step annotations stored on the Action (``Action.footfall.steps``)."""

from __future__ import annotations

import bpy

from .core import steps as core_steps


def read_steps(action: bpy.types.Action) -> core_steps.StepsByFoot:
    """The action's steps, sorted and validated (raises StepsError)."""
    pairs = {}
    for item in action.footfall.steps:
        pairs.setdefault(item.foot, []).append((item.plant, item.lift))
    return core_steps.from_pairs(pairs)


def write_steps(action: bpy.types.Action, steps: core_steps.StepsByFoot) -> None:
    """Replace the action's steps."""
    stored = action.footfall.steps
    stored.clear()
    for foot, foot_steps in sorted(steps.items()):
        for step in foot_steps:
            item = stored.add()
            item.foot, item.plant, item.lift = foot, step.plant, step.lift
