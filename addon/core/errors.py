"""Errors a user can act on. Operators and the command line turn them into reports."""


class FootfallError(Exception):
    """A bake cannot go ahead; the message says what to change."""


class StepsError(FootfallError):
    """Step annotations are missing, malformed or inconsistent."""


class RigError(FootfallError):
    """The armature's legs cannot be found or are not a usable chain."""


class TerrainError(FootfallError):
    """There is no terrain to trace, or it has no faces."""


class FrameRangeError(FootfallError):
    """The requested frame range is empty, reversed or outside the animation."""
