"""Steps in time: each step shown as pose markers on its action, kept in step both ways.

Pose markers belong to the action, so they travel with it (into other files, onto other
armatures, into the baked copy) and show in the Dope Sheet's Action Editor. Each step gets a
plant and a lift marker, and a strike and a roll marker where it marks them, named after its
foot and its number among that foot's steps::

    foot.L strike 1   foot.L plant 1    foot.L roll 1    foot.L lift 1    foot.R plant 1 ...
    foot.L plant 3?                      (a suggestion, not accepted yet)

An open step (plant marked, no lift yet) has only its plant marker. Markers with other names
are the animator's own and are never touched.

Moving a marker moves the step; deleting a step's plant marker deletes the step, deleting
its lift marker opens it again, deleting its strike or roll marker removes that event. Which of the two sides changed is told by the signature of
both as last synced (``Action.footfall.synced``): markers changed since then win, otherwise
changed steps rewrite the markers. :func:`sync` runs after every Footfall edit, from a
depsgraph handler when an action is updated (a marker moved), after loading a file, and in
the UI from a half-second poll (list edits send no update), so a marker dragged in the Action
Editor updates its step without any button; the *Sync from Markers* operator runs it by hand.
"""

from __future__ import annotations

import functools
import json
import re

import bpy
from bpy.app.handlers import persistent

from . import step_storage
from .core.marking import StoredStep

_NAME = re.compile(r"^(?P<foot>.+) (?P<kind>strike|plant|roll|lift) (?P<number>\d+)(?P<suggested>\?)?$")


def marker_name(foot: str, kind: str, number: int, suggested: bool) -> str:
    """The name of a step's marker: ``'foot.L plant 2'``, ``'foot.R lift 1?'``."""
    return f"{foot} {kind} {number}" + ("?" if suggested else "")


@functools.lru_cache(maxsize=4096)  # the same names come back on every check
def parse_marker_name(name: str):
    """``(foot, kind, number, suggested)`` of a step marker's name, or None for other names."""
    match = _NAME.match(name)
    if match is None:
        return None
    return match["foot"], match["kind"], int(match["number"]), bool(match["suggested"])


def expected_markers(steps: list[StoredStep]) -> list[tuple[str, int]]:
    """``[(name, frame), ...]`` of the markers that show ``steps``."""
    markers = []
    by_foot: dict[str, list[StoredStep]] = {}
    for step in steps:
        by_foot.setdefault(step.foot, []).append(step)
    for foot, foot_steps in sorted(by_foot.items()):
        for number, step in enumerate(sorted(foot_steps, key=lambda s: (s.plant, s.lift)), 1):
            if step.strike is not None:
                markers.append((marker_name(foot, "strike", number, step.suggested), step.strike))
            markers.append((marker_name(foot, "plant", number, step.suggested), step.plant))
            if step.roll is not None:
                markers.append((marker_name(foot, "roll", number, step.suggested), step.roll))
            if not step.is_open:
                markers.append((marker_name(foot, "lift", number, step.suggested), step.lift))
    return markers


def steps_from_markers(markers: list[tuple[str, int]]) -> list[StoredStep]:
    """The steps that ``markers`` (name, frame) show; other markers are ignored.

    A plant marker without its lift is an open step; a lift marker without its plant is
    dropped (its step was deleted by deleting the plant marker).
    """
    found: dict[tuple[str, int], dict] = {}
    for name, frame in markers:
        parsed = parse_marker_name(name)
        if parsed is None:
            continue
        foot, kind, number, suggested = parsed
        entry = found.setdefault((foot, number), {"suggested": suggested})
        entry[kind] = int(frame)
        entry["suggested"] = entry["suggested"] and suggested
    steps = []
    for (foot, _), entry in sorted(found.items()):
        if "plant" not in entry:
            continue
        lift = entry.get("lift", entry["plant"])
        steps.append(StoredStep(
            foot, entry["plant"], lift, entry["suggested"], strike=entry.get("strike"), roll=entry.get("roll")
        ))
    return steps


@functools.lru_cache(maxsize=64)
def _parse_synced(text: str):
    """The last sync's signature (``Action.footfall.synced``), parsed; None if unreadable.
    Cached by its text: the depsgraph handler reads it on every update of the action.
    (Callers only read it.)"""
    try:
        return json.loads(text) if text else None
    except ValueError:
        return None


def _known_feet(action: bpy.types.Action) -> set[str]:
    """Feet this action has steps for, now or at the last sync: only their markers are step
    markers, so the animator's own markers ("Box lift 1") are never touched."""
    feet = {step.foot for step in action.footfall.steps}
    last = _parse_synced(action.footfall.synced)
    if last is not None:
        feet.update(entry[0] for entry in last["steps"])
    return feet


def _step_markers(action: bpy.types.Action) -> list[tuple[str, int]]:
    feet = _known_feet(action)
    return sorted(
        (m.name, int(m.frame))
        for m in action.pose_markers
        if (parsed := parse_marker_name(m.name)) is not None and parsed[0] in feet
    )


def _steps_signature(steps: list[StoredStep]) -> list:
    return sorted([s.foot, s.plant, s.lift, s.suggested, s.strike, s.roll] for s in steps)


def _write_markers(action: bpy.types.Action, wanted: list[tuple[str, int]]) -> None:
    markers = action.pose_markers
    if _step_markers(action) == sorted(wanted):
        return
    ours = {name for name, _ in _step_markers(action)}
    for marker in [m for m in markers if m.name in ours]:
        markers.remove(marker)
    for name, frame in wanted:
        markers.new(name).frame = frame


def sync(action: bpy.types.Action) -> str | None:
    """Bring ``action``'s steps and step markers into agreement.

    Returns 'steps' when the markers had changed and the steps were updated from them,
    'markers' when the markers were rewritten from the steps, None when both agreed.
    """
    steps = step_storage.stored_steps(action)
    markers = _step_markers(action)
    last = _parse_synced(action.footfall.synced)
    changed = None
    if last is not None and markers != [tuple(m) for m in last["markers"]]:
        # The animator moved, renamed or deleted markers: the steps follow them.
        steps = steps_from_markers(markers)
        step_storage.write_stored(action, steps)
        changed = "steps"
    wanted = expected_markers(steps)
    if sorted(wanted) != markers:
        _write_markers(action, wanted)
        changed = changed or "markers"
    _record_synced(action, steps, wanted)
    return changed


def mark_steps(action: bpy.types.Action) -> None:
    """Write ``action``'s step markers from its steps, whatever its markers say (a baked
    action: its steps are what was baked)."""
    steps = step_storage.stored_steps(action)
    wanted = expected_markers(steps)
    _write_markers(action, wanted)
    _record_synced(action, steps, wanted)


def _record_synced(action, steps, wanted) -> None:
    synced = json.dumps({"steps": _steps_signature(steps), "markers": sorted(wanted)})
    if action.footfall.synced != synced:
        action.footfall.synced = synced


def _needs_sync(action: bpy.types.Action) -> bool:
    if not action.footfall.steps and not action.footfall.synced:
        return False
    last = _parse_synced(action.footfall.synced)
    if last is None:  # never synced, or a signature that cannot be read
        return True
    steps = _steps_signature(step_storage.stored_steps(action))
    return steps != last["steps"] or _step_markers(action) != [tuple(m) for m in last["markers"]]


_syncing = False


def sync_all() -> None:
    """Sync every action whose steps or step markers changed since they were last synced."""
    global _syncing
    if _syncing:
        return
    _syncing = True
    try:
        for action in bpy.data.actions:
            if action.library is None and _needs_sync(action):
                sync(action)
    finally:
        _syncing = False


@persistent
def _on_depsgraph_update(_scene, depsgraph=None):
    # Moving, renaming or deleting a pose marker tags its action: sync just that one. (Edits
    # of the step list in the panel tag nothing; the poll below catches those.)
    if _syncing or depsgraph is None:
        return
    for update in depsgraph.updates:
        if isinstance(update.id, bpy.types.Action):
            action = update.id.original
            if action.library is None and _needs_sync(action):
                sync(action)


@persistent
def _on_load(*_args):
    sync_all()


_HANDLERS = (("depsgraph_update_post", _on_depsgraph_update), ("load_post", _on_load))
_TIMER_SECONDS = 0.5


def _timer():
    # A cheap poll (tens of microseconds) for what sends no depsgraph update: edits in the
    # step list, marker drags on some versions. Only in the UI: background runs no timers.
    sync_all()
    return _TIMER_SECONDS


def register():
    for name, handler in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if handler not in handlers:
            handlers.append(handler)
    if not bpy.app.background and not bpy.app.timers.is_registered(_timer):
        bpy.app.timers.register(_timer, first_interval=_TIMER_SECONDS, persistent=True)


def unregister():
    if bpy.app.timers.is_registered(_timer):
        bpy.app.timers.unregister(_timer)
    for name, handler in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while handler in handlers:
            handlers.remove(handler)
