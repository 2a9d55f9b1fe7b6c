"""What the operators ask of the context before they can run (their ``poll``), each refusal
with the reason a greyed-out button shows (``poll_message_set``)."""

from ..addon.core.errors import FootfallError

# Modes in which the pose and the depsgraph show the animation as it plays.
POSING_MODES = {'OBJECT', 'POSE'}


def posing_mode(cls, context) -> bool:
    """True in Object or Pose Mode (in Edit Mode the bones being edited are not yet the
    armature's, and the pose does not play)."""
    if context.mode not in POSING_MODES:
        cls.poll_message_set("Leave Edit Mode first: Footfall works in Object or Pose Mode")
        return False
    return True


def active_armature(cls, context, *, posing: bool = False) -> bool:
    """True when the active object is an armature and, with ``posing``, in Object or Pose
    Mode."""
    obj = context.active_object
    if obj is None or obj.type != 'ARMATURE':
        cls.poll_message_set("Select the character's armature")
        return False
    return posing_mode(cls, context) if posing else True


class ArmaturePoll:
    """``poll`` of an operator on the active armature, saying why it cannot run."""

    # True for operators that read the pose or the bones, which Edit Mode keeps from being current.
    reads_pose = False

    @classmethod
    def poll(cls, context):
        if not active_armature(cls, context, posing=cls.reads_pose):
            return False
        reason = cls.refusal(context, context.active_object)
        if reason is not None:
            cls.poll_message_set(reason)
            return False
        return True

    @classmethod
    def refusal(cls, context, obj) -> str | None:
        """Why the operator cannot run on the armature ``obj`` now, or None where it can."""
        return None


class ArmatureOperator(ArmaturePoll):
    """An operator on the active armature whose ``execute`` turns a FootfallError from
    ``run(context, obj)`` into its error report, and a returned message into its info report."""

    def execute(self, context):
        try:
            message = self.run(context, context.active_object)
        except FootfallError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        if message:
            self.report({'INFO'}, message)
        return {'FINISHED'}
