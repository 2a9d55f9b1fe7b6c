"""Handing the memory a long bake has freed back to the system."""

from __future__ import annotations

import ctypes
import functools
import sys


# Only a long clip's arrays and evaluated action are worth handing back: at 2,400 frames they
# are a few megabytes, and handing them back cost more time (5 ms) than the bake's write.
LONG_CLIP_FRAMES = 20_000


@functools.cache
def _glibc(name: str):
    """glibc's function ``name``, in the process already; None elsewhere (another system, or
    another C library: musl has no malloc_trim)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return getattr(ctypes.CDLL(None), name)
    except (OSError, AttributeError):
        return None


# glibc's M_MMAP_THRESHOLD (mallopt's parameter -3), and the size from which an allocation
# gets pages of its own.
_MMAP_THRESHOLD, _OWN_PAGES_FROM = -3, 1 << 20


def map_large_arrays() -> None:
    """From now on, every allocation of a megabyte or more gets pages of its own, handed back
    to the system when it is freed (glibc's ``mallopt(M_MMAP_THRESHOLD)``); for the rest of
    the process: for a headless process baking a long clip.

    By default glibc raises that threshold to the size of each large block freed, up to
    32 MB, and serves later blocks from its heap, where they stay resident once freed: a
    100,000-frame bake's temporaries (1 to 50 MB each) then keep 100 MB more resident than
    its arrays ever hold at once. Elsewhere than glibc this does nothing.
    """
    mallopt = _glibc("mallopt")
    if mallopt is not None:
        mallopt(_MMAP_THRESHOLD, _OWN_PAGES_FROM)


def release_freed_memory() -> None:
    """Give the C heap's free pages back to the system (glibc's ``malloc_trim``).

    numpy frees a long clip's arrays into the heap, and there they stay resident: after a
    100,000-frame bake 316 MB of them were still held while Blender copied the action
    beside them. Elsewhere than glibc this does nothing.
    """
    trim = _glibc("malloc_trim")
    if trim is not None:
        trim(0)
