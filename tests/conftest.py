"""Make the repository importable as the package ``footfall`` (as Blender imports it).

The root ``__init__.py`` imports no bpy at module level, so the core under
``footfall.addon.core`` loads in plain Python as well as inside the bpy wheel.
"""

import importlib.util
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

if "footfall" not in sys.modules:
    _spec = importlib.util.spec_from_file_location(
        "footfall", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    _module = importlib.util.module_from_spec(_spec)
    sys.modules["footfall"] = _module
    _spec.loader.exec_module(_module)
