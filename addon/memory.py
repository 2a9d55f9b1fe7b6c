"""Handing the memory a long bake has freed back to the system."""

from __future__ import annotations

import ctypes
import functools
import sys


# Only a long clip's arrays and evaluated action are worth handing back: at 2,400 frames they
# are a few megabytes, and handing them back cost more time (5 ms) than the bake's write.
LONG_CLIP_FRAMES = 20_000


@functools.cache
def _malloc_trim():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None).malloc_trim  # glibc's, in the process already
    except (OSError, AttributeError):  # another C library (musl has no malloc_trim)
        return None


def release_freed_memory() -> None:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim``).

    numpy frees a long clip's arrays into the heap, and there they stay resident: after a
    100,000-frame bake 316 MB of them were still held while Blender copied the action
    beside them. Elsewhere than glibc this does nothing.
    """
    trim = _malloc_trim()
    if trim is not None:
        trim(0)
