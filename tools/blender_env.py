"""Footfall inside the bpy wheel, enabled the way Blender enables an extension.

The source tree is linked into a development extension repository, so ``bl_ext`` imports it
exactly as it would a user's install. Used by the tests, the demo and the benchmark.
"""

from __future__ import annotations

import atexit
import os
import pathlib
import shutil
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
REPOSITORY = "footfall_dev"
MODULE = f"bl_ext.{REPOSITORY}.footfall"


def import_bpy():
    """Import bpy with a private user folder, so nothing is written to ~/.config/blender."""
    if "BLENDER_USER_RESOURCES" not in os.environ:
        folder = tempfile.mkdtemp(prefix="footfall-user-")
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        os.environ["BLENDER_USER_RESOURCES"] = folder
    import bpy

    return bpy


def enable_footfall():
    """Enable Footfall from this source tree; returns its package."""
    bpy = import_bpy()
    import addon_utils

    if MODULE in sys.modules and MODULE in bpy.context.preferences.addons:
        return sys.modules[MODULE]
    folder = pathlib.Path(tempfile.mkdtemp(prefix="footfall-repo-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)  # the link, not the tree
    (folder / "footfall").symlink_to(ROOT, target_is_directory=True)
    bpy.context.preferences.extensions.repos.new(
        name=REPOSITORY, module=REPOSITORY, custom_directory=str(folder), source='USER'
    )

    def fail(error):
        raise error

    addon_utils.enable(MODULE, default_set=True, handle_error=fail)
    return sys.modules[MODULE]


def disable_footfall():
    """Unregister everything before the interpreter exits (bpy 4.2 crashes otherwise)."""
    import addon_utils

    addon_utils.disable(MODULE, default_set=True)


def load_sample_scenes():
    """The sample scenes package (``sample_scenes/``, not part of the extension), loaded from
    its folder as ``sample_scenes``."""
    import importlib.util

    if "sample_scenes" in sys.modules:
        return sys.modules["sample_scenes"]
    spec = importlib.util.spec_from_file_location(
        "sample_scenes", ROOT / "sample_scenes" / "__init__.py",
        submodule_search_locations=[str(ROOT / "sample_scenes")],
    )
    package = importlib.util.module_from_spec(spec)
    sys.modules["sample_scenes"] = package
    spec.loader.exec_module(package)
    return package
