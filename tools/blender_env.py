"""Footfall inside the bpy wheel, enabled the way Blender enables an extension.

The source tree is linked into an extension repository folder of this process's own, so
``bl_ext`` imports it exactly as it would a user's install; the extension's own wheel entry
(``operators/wheel_cli.py``) enables it from there. Used by the tests, the demo, the benchmark
and ``tools/footfall_cli.py``.

Everything this process writes for that (the link, Blender's user folder unless one is set)
is in one temporary folder named for the process (``addon/temporaries.py``), removed at exit;
after a kill, the next ``bake`` or ``batch`` removes it.
"""

from __future__ import annotations

import atexit
import importlib.util
import os
import pathlib
import shutil
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
REPOSITORY = "footfall_dev"
MODULE = f"bl_ext.{REPOSITORY}.footfall"

_private = None


def _load(name: str, path: pathlib.Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def private_folder() -> pathlib.Path:
    """This process's own temporary folder, in the system's, removed at exit."""
    global _private
    if _private is None:
        temporaries = _load("footfall_temporaries", ROOT / "addon" / "temporaries.py")
        _private = temporaries.temporary_folder(pathlib.Path(tempfile.gettempdir()), "wheel")
        atexit.register(shutil.rmtree, _private, ignore_errors=True)  # the link, not the tree
        (_private / "repository").mkdir()
        (_private / "repository" / "footfall").symlink_to(ROOT, target_is_directory=True)
    return _private


def _repository() -> pathlib.Path:
    """The extension repository folder this tree is linked into, as ``footfall``."""
    return private_folder() / "repository"


def import_bpy():
    """Import bpy with a private user folder, so nothing is written to ~/.config/blender."""
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(private_folder() / "user"))
    import bpy

    return bpy


def _wheel_entry():
    """The extension's wheel entry, from the linked folder (it finds its repository there)."""
    return _load("footfall_wheel_cli", _repository() / "footfall" / "operators" / "wheel_cli.py")


def enable_footfall():
    """Enable Footfall from this source tree; returns its package."""
    import_bpy()
    return _wheel_entry().enable(_repository(), REPOSITORY)


def disable_footfall():
    """Unregister everything before the interpreter exits (bpy 4.2 crashes otherwise)."""
    _wheel_entry().disable(sys.modules[MODULE])


def run_cli(argv: list[str]) -> int:
    """The command line on this tree, as the extension's wheel entry runs it; Blender's own
    temporary files go inside this process's folder too. Returns the exit code."""
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(private_folder() / "user"))
    # Python's tempfile has read the system's temporary folder already (private_folder), and
    # keeps it: only Blender, imported after this, takes this process's folder for its own.
    os.environ["TMPDIR"] = str(private_folder())
    return _wheel_entry().main(argv)


def source_package():
    """This tree as the package ``footfall``, the name Blender gives the extension's folder, but
    neither enabled nor registered: its bpy-free core for plain Python, and its sample for the
    development scenes. Returns the package."""
    if "footfall" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "footfall", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
        )
        package = importlib.util.module_from_spec(spec)
        sys.modules["footfall"] = package
        spec.loader.exec_module(package)
    return sys.modules["footfall"]


def load_sample_scenes():
    """The sample scenes package (``sample_scenes/``, not part of the extension), loaded from
    its folder as ``sample_scenes``; it dresses its scenes with the extension's sample
    character (:func:`source_package`)."""
    if "sample_scenes" in sys.modules:
        return sys.modules["sample_scenes"]
    source_package()
    spec = importlib.util.spec_from_file_location(
        "sample_scenes", ROOT / "sample_scenes" / "__init__.py",
        submodule_search_locations=[str(ROOT / "sample_scenes")],
    )
    package = importlib.util.module_from_spec(spec)
    sys.modules["sample_scenes"] = package
    spec.loader.exec_module(package)
    return package
