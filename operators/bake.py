"""``bpy.ops.footfall.bake``: one click, one undo step.

In the UI the bake runs as a modal operator with progress in the status bar, and Esc cancels
it with the file left as it was. Headless (and from scripts calling ``execute``), the same
bake runs synchronously.
"""

import json
import traceback

import bpy
from bpy.props import FloatProperty, IntProperty, StringProperty

from ..addon import baking
from ..addon.core.errors import FootfallError
from ..addon.subject import BakeRequest, action_range, chosen_range, range_refusal, source_action
from .polls import ArmatureOperator, posing_mode


class FOOTFALL_OT_bake(bpy.types.Operator):
    """Bake the active armature's walk onto its terrain, into a new action"""

    bl_idname = "footfall.bake"
    bl_label = "Bake Footfall"
    bl_options = {'REGISTER', 'UNDO'}

    frame_start: IntProperty(
        name="Start", description="First frame (default: as the panel's Frames choose, the "
        "action's own range unless set otherwise)",
    )
    frame_end: IntProperty(
        name="End", description="Last frame (default: as the panel's Frames choose, the "
        "action's own range unless set otherwise)",
    )
    terrain: StringProperty(
        name="Terrain", description="Collection to trace instead of the armature's Terrain setting"
    )
    key_tolerance: FloatProperty(
        name="Key Tolerance",
        description="Key Tolerance instead of the armature's setting (0: a key on every frame)",
        min=0.0, soft_max=0.01, unit='LENGTH', precision=5,
    )

    @classmethod
    def poll(cls, context):
        # Only what the context decides: everything else the bake checks, and says, itself.
        return posing_mode(cls, context)

    def _request(self):
        return BakeRequest(
            frame_start=self.frame_start if self.properties.is_property_set("frame_start") else None,
            frame_end=self.frame_end if self.properties.is_property_set("frame_end") else None,
            terrain=self.terrain or None,
            key_tolerance=(
                self.key_tolerance if self.properties.is_property_set("key_tolerance") else None
            ),
        )

    def _finished(self, context, obj, outcome):
        obj.footfall.last_report = json.dumps(outcome.report)
        self.report({'INFO'}, outcome.summary())
        return {'FINISHED'}

    def _failed(self, error):
        if isinstance(error, FootfallError):
            self.report({'ERROR'}, str(error))
        else:  # a bug: say so, keep the traceback for the report
            traceback.print_exception(error)
            self.report({'ERROR'}, f"Footfall failed, nothing was changed: {error!r}")
        return {'CANCELLED'}

    def execute(self, context):
        obj = context.active_object
        try:
            outcome = baking.bake(context.scene, obj, self._request())
        except Exception as error:
            return self._failed(error)
        return self._finished(context, obj, outcome)

    def invoke(self, context, event):
        self._object = context.active_object
        self._steps = baking.bake_steps(context.scene, self._object, self._request())
        try:
            next(self._steps)  # validation: a refused bake says why at once
        except Exception as error:
            return self._failed(error)
        window_manager = context.window_manager
        self._timer = window_manager.event_timer_add(0.01, window=context.window)
        window_manager.progress_begin(0.0, 1.0)
        window_manager.modal_handler_add(self)
        context.workspace.status_text_set("Footfall: baking… (Esc to cancel)")
        return {'RUNNING_MODAL'}

    def _end(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == 'ESC':
            self._steps.close()  # undoes whatever the bake had changed
            self._end(context)
            self.report({'WARNING'}, "Footfall bake cancelled: nothing was changed")
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'RUNNING_MODAL'}
        try:
            fraction, phase = next(self._steps)
        except StopIteration as finished:
            self._end(context)
            return self._finished(context, self._object, finished.value)
        except Exception as error:
            self._end(context)
            return self._failed(error)
        context.window_manager.progress_update(fraction)
        context.workspace.status_text_set(f"Footfall: {phase}… (Esc to cancel)")
        return {'RUNNING_MODAL'}


def fitted_frames(chosen: tuple[int, int], action: tuple[int, int]):
    """What *Fit to Action* makes of the ``chosen`` frames (first, last) over an action's
    frames: ``('ACTION', None)`` where the part of them inside the action is all of it, or
    none; else ``('CUSTOM', (first, last))`` of that part."""
    start, end = max(chosen[0], action[0]), min(chosen[1], action[1])
    if start > end or (start, end) == tuple(action):
        return 'ACTION', None
    return 'CUSTOM', (start, end)


class FOOTFALL_OT_fit_frames(ArmatureOperator, bpy.types.Operator):
    """Bake the chosen frames that lie inside the action: all of the action's where that is all of them, or none"""

    bl_idname = "footfall.fit_frames"
    bl_label = "Fit to Action"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def refusal(cls, context, obj):
        try:
            action = source_action(obj)
        except FootfallError as error:
            return str(error)
        if range_refusal(context.scene, action) is None:
            return "The frames chosen lie inside the action"
        return None

    def run(self, context, obj):
        action = source_action(obj)
        settings = action.footfall
        choice, frames = fitted_frames(
            chosen_range(context.scene, action), action_range(action)
        )
        if frames is not None:
            first, last = frames
            # In the order that never puts Start after End (each pushes the other along).
            if first > settings.custom_end:
                settings.custom_end, settings.custom_start = last, first
            else:
                settings.custom_start, settings.custom_end = first, last
        settings.bake_frames = choice
        first, last = chosen_range(context.scene, action)
        return f"Frames {first} to {last} of '{action.name}'"


classes = (FOOTFALL_OT_bake, FOOTFALL_OT_fit_frames)
