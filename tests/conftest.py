"""Make the repository importable as the package ``footfall`` (as Blender imports it), and keep
everything the tests write to a temporary folder out of the system's.

The root ``__init__.py`` imports no bpy at module level, so the core under
``footfall.addon.core`` loads in plain Python as well as inside the bpy wheel.
"""

import importlib.util
import os
import pathlib
import shutil
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent

_spec = importlib.util.spec_from_file_location("footfall_blender_env", ROOT / "tools" / "blender_env.py")
blender_env = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = blender_env
_spec.loader.exec_module(blender_env)
blender_env.source_package()

from footfall.addon import temporaries  # noqa: E402  (bpy-free)

# pytest's tmp_path, Blender's user and temporary folders, batches' working folders and the
# child processes' temporary files all go into one folder of this session's, removed when the
# session ends. Named for this process, so that after a killed run the next bake or batch
# removes it.
SYSTEM_TEMP = pathlib.Path(tempfile.gettempdir())
SESSION_TEMP = temporaries.temporary_folder(SYSTEM_TEMP, "tests")
tempfile.tempdir = os.environ["TMPDIR"] = str(SESSION_TEMP)


def pytest_unconfigure(config):
    shutil.rmtree(SESSION_TEMP, ignore_errors=True)
