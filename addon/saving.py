"""Saving a baked file from a headless run without evaluating what the bake wrote."""

from __future__ import annotations

import bpy

from . import compat


def save_copy(path: str, compress: bool = False) -> None:
    """Save the open file to ``path`` as a copy, as it is in memory (``bpy.data.filepath``
    stays the file that was opened).

    ``bpy.ops`` evaluates the view layer before and after every operator, and here that
    would evaluate each baked action an object has been given since the last evaluation,
    and the source action it points to: a copy of each, 300 MB apiece for a 100,000-frame
    clip, only to save and exit (the process peaked at 1,536 MB instead of 974). So the
    objects that play a baked action let go of it while the operator evaluates, and play it
    again for the write itself (``save_pre`` to ``save_post``): the file holds them as they
    are in memory, and so does memory once the save returns. Nothing the write needs is
    evaluated: opening the file evaluates it.

    Raises RuntimeError where Blender cannot write ``path``.
    """
    playing = [
        (obj, obj.animation_data.action, compat.assigned_slot(obj))
        for obj in bpy.data.objects
        if obj.animation_data is not None
        and obj.animation_data.action is not None
        and obj.animation_data.action.footfall.baked
    ]

    def play(*_handler_arguments):
        for obj, action, slot in playing:
            compat.assign_action(obj, action, slot)

    def let_go(*_handler_arguments):
        for obj, _action, _slot in playing:
            compat.assign_action(obj, None, None)

    let_go()
    # First of the save handlers and last of the post-save ones: any other handler sees the
    # file as it is written.
    bpy.app.handlers.save_pre.insert(0, play)
    bpy.app.handlers.save_post.append(let_go)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=path, copy=True, compress=compress)
    finally:
        bpy.app.handlers.save_pre.remove(play)
        bpy.app.handlers.save_post.remove(let_go)
        play()
