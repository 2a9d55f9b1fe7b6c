"""The extension as users get it: validated, built, installed from the zip, registered."""

import subprocess
import sys

from harness import ROOT

TOOLS = ROOT / "tools" / "extension.py"


def _extension_tool():
    import importlib.util

    spec = importlib.util.spec_from_file_location("footfall_extension_tool", TOOLS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_manifest_passes_blenders_validator_with_tag_check():
    done = _extension_tool().validate()
    assert done.returncode == 0, done.stdout + done.stderr


def test_built_zip_holds_the_extension_and_nothing_for_developers(tmp_path):
    import zipfile

    archive = _extension_tool().build(tmp_path)
    assert archive.name.startswith("footfall-") and archive.is_file()
    names = zipfile.ZipFile(archive).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "addon/core/ccd.py" in names and "operators/cli.py" in names
    leaked = [n for n in names if n.split("/")[0] in {"tests", "sample_scenes", ".ci", "tools", ".venv"}]
    assert not leaked, leaked


def test_zip_installs_enables_registers_and_unregisters_cleanly(tmp_path):
    """A fresh Blender (own user folder) installs the zip like a user, bakes nothing, exits."""
    archive = _extension_tool().build(tmp_path / "dist")
    script = f"""
import os, sys
os.environ["BLENDER_USER_RESOURCES"] = {str(tmp_path / "user")!r}
import bpy, addon_utils
from bl_pkg import bl_extension_cli
code = bl_extension_cli.cli_extension_handler(
    ["install-file", "--repo", "user_default", "--enable", "--no-prefs", {str(archive)!r}])
assert code in (0, None), code
module = "bl_ext.user_default.footfall"
assert module in bpy.context.preferences.addons.keys(), list(bpy.context.preferences.addons.keys())
for op in ("bake", "import_steps", "export_steps", "add_step", "remove_step", "store_legs",
           "clear_legs", "mark_plant", "mark_lift", "delete_step", "clear_steps", "jump_step",
           "detect_steps", "accept_steps", "fix_step", "sync_markers", "update_overlay"):
    assert hasattr(bpy.ops.footfall, op), op
    getattr(bpy.ops.footfall, op).get_rna_type()
for name in ("FOOTFALL_PT_main", "FOOTFALL_OT_bake"):
    assert hasattr(bpy.types, name), name
assert hasattr(bpy.types.Object, "footfall") and hasattr(bpy.types.Action, "footfall")
addon_utils.disable(module, default_set=True)
for name in ("FOOTFALL_PT_main", "FOOTFALL_OT_bake"):
    assert not hasattr(bpy.types, name), name
assert not hasattr(bpy.types.Object, "footfall")
print("INSTALL-OK")
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "INSTALL-OK" in done.stdout, done.stdout + done.stderr
