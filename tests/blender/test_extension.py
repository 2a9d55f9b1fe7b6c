"""The extension as users get it: validated, built, installed from the zip, registered."""

import os
import pathlib
import subprocess
import sys

import numpy as np

from harness import ROOT

TOOLS = ROOT / "tools" / "extension.py"


def _extension_tool():
    import importlib.util

    spec = importlib.util.spec_from_file_location("footfall_extension_tool", TOOLS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _installing(user: pathlib.Path, archive: pathlib.Path) -> str:
    """The start of a child's script: a fresh Blender with its own user folder ``user``
    installs and enables ``archive`` as a user does; ``module`` names the package."""
    return f"""
import os, sys
os.environ["BLENDER_USER_RESOURCES"] = {str(user)!r}
import bpy, addon_utils
from bl_pkg import bl_extension_cli
code = bl_extension_cli.cli_extension_handler(
    ["install-file", "--repo", "user_default", "--enable", "--no-prefs", {str(archive)!r}])
assert code in (0, None), code
module = "bl_ext.user_default.footfall"
"""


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
    assert "sample/walk_scene.py" in names and "sample/character.py" in names  # Add › Footfall Stairs Sample
    leaked = [n for n in names if n.split("/")[0] in {"tests", "sample_scenes", ".ci", "tools", "docs", ".venv", ".git"}]
    assert not leaked, leaked


def test_zip_installs_enables_registers_and_unregisters_cleanly(tmp_path):
    """A fresh Blender (own user folder) installs the zip like a user, bakes nothing, exits."""
    archive = _extension_tool().build(tmp_path / "dist")
    script = _installing(tmp_path / "user", archive) + """
assert module in bpy.context.preferences.addons.keys(), list(bpy.context.preferences.addons.keys())
for op in ("bake", "import_steps", "export_steps", "add_step", "remove_step", "store_legs",
           "clear_legs", "mark_plant", "mark_lift", "delete_step", "clear_steps", "jump_step",
           "detect_steps", "accept_steps", "fix_step", "sync_markers", "update_overlay", "add_sample"):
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


def test_batch_runs_from_the_installed_extension_without_the_source_tree(
    tmp_path, footfall, walk_scene_module
):
    """The bpy wheel, a fresh user folder, the zip installed as a user installs it, no source
    tree on the path: a batch of two files with --jobs 2, its children running the installed
    Footfall, writes both files and its report."""
    import json

    from harness import bpy, not_footfalls, save_walk

    shots = tmp_path / "shots"
    shots.mkdir()
    for name in ("a", "b"):
        save_walk(footfall, walk_scene_module, shots / f"{name}.blend")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    archive = _extension_tool().build(tmp_path / "dist")
    user, out, report = tmp_path / "user", tmp_path / "out", tmp_path / "report.json"
    script = f"""
import os, pathlib, sys
os.environ["BLENDER_USER_RESOURCES"] = {str(user)!r}
import importlib.util
source = [pathlib.Path(p or ".").absolute() for p in sys.path]
assert not {{pathlib.Path({str(ROOT)!r}), pathlib.Path({str(ROOT / "tools")!r})}} & set(source), sys.path
assert importlib.util.find_spec("blender_env") is None and importlib.util.find_spec("operators") is None
import bpy, addon_utils
from bl_pkg import bl_extension_cli
code = bl_extension_cli.cli_extension_handler(
    ["install-file", "--repo", "user_default", "--enable", "--no-prefs", {str(archive)!r}])
assert code in (0, None), code
module = "bl_ext.user_default.footfall"
footfall = sys.modules[module]
installed = pathlib.Path(footfall.__file__).parent
assert installed.is_relative_to({str(user)!r}) and not (installed / "tools").exists(), installed
entry = pathlib.Path(footfall.operators.cli._child_command()[-1])
assert entry.is_relative_to(installed), entry
sys.stdout.flush()
code = footfall.operators.cli.execute(
    ["batch", {str(shots)!r}, "--output-dir", {str(out)!r}, "--jobs", "2", "--report", {str(report)!r}])
addon_utils.disable(module, default_set=True)
sys.exit(code)
"""
    done = subprocess.run(
        [sys.executable, "-I", "-c", script], capture_output=True, text=True, timeout=600, cwd=tmp_path
    )
    assert done.returncode == 0, done.stdout + done.stderr
    # What the batch printed (after the installer's line).
    lines = done.stdout.splitlines()
    first = lines.index(f"footfall: batch: 2 files, 2 at a time, into {out}")
    last = next(i for i, line in enumerate(lines) if line.startswith("footfall: batch: 2 baked, 0 failed"))
    assert not not_footfalls("\n".join(lines[first:last + 1])), done.stdout
    assert done.stderr == "", done.stderr
    data = json.loads(report.read_text())
    assert data["format"] == "footfall.batch" and data["status"] == "ok"
    assert [f["status"] for f in data["files"]] == ["ok", "ok"]
    for entry in data["files"]:
        assert entry["report"]["format"] == "footfall.report" and entry["report"]["measured"] == "bake"
        assert pathlib.Path(entry["output"]).is_file()
    assert sorted(p.name for p in out.iterdir()) == ["a.blend", "b.blend"]

    # The installed extension's own wheel entry, run from the shell.
    entry = user / "extensions" / "user_default" / "footfall" / "operators" / "wheel_cli.py"
    done = subprocess.run(
        [sys.executable, "-P", str(entry), "bake", str(shots / "a.blend"), "--output",
         str(tmp_path / "direct.blend")],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
        env=dict(os.environ, BLENDER_USER_RESOURCES=str(user)),
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert not not_footfalls(done.stdout) and done.stderr == "", done.stdout + done.stderr
    assert (tmp_path / "direct.blend").is_file()


_KEYS = """
def keys(action, slot):
    return {f"{fc.data_path}[{fc.array_index}]": [tuple(k.co) for k in fc.keyframe_points]
            for fc in compat.action_fcurves(action, slot)}
"""


def test_installed_zip_adds_the_sample_and_bakes_what_make_demo_bakes(tmp_path, footfall):
    """A fresh Blender (own user folder) installs the zip, and in its default file (the cube,
    the camera, the light) *Add › Footfall Stairs Sample* and *Bake Footfall* give what
    ``make demo`` bakes: the same report figures (planted error, unreachable frames, pelvis)
    and the same keys."""
    import json

    from harness import bpy, load_tool

    demo_input, demo_output, demo_report = (tmp_path / name for name in
                                            ("stairs_input.blend", "stairs_baked.blend", "stairs_report.json"))
    load_tool("sample_scene").build("stairs", demo_input)  # what make demo runs
    assert footfall.operators.cli.execute(
        ["bake", str(demo_input), "--output", str(demo_output), "--report", str(demo_report)]) == 0
    archive = _extension_tool().build(tmp_path / "dist")
    script = _installing(tmp_path / "user", archive) + f"""
import json
compat = sys.modules[module].addon.compat
{_KEYS}
bpy.ops.wm.read_homefile(use_factory_startup=True)
assert "Cube" in bpy.data.objects
assert bpy.ops.footfall.add_sample(terrain='STAIRS') == {{'FINISHED'}}
assert bpy.ops.footfall.bake() == {{'FINISHED'}}
obj = bpy.context.active_object
print("SAMPLE", json.dumps({{"report": json.loads(obj.footfall.last_report),
                            "keys": keys(obj.animation_data.action, compat.assigned_slot(obj))}}))
addon_utils.disable(module, default_set=True)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    installed = json.loads(next(line for line in done.stdout.splitlines() if line.startswith("SAMPLE "))[7:])

    demo = json.loads(demo_report.read_text())
    for report in (demo, installed["report"]):
        assert report["frames"] == [1, 145]
    for foot in ("foot.L", "foot.R"):
        for figure in ("plant_error_mm", "unreachable_frames", "planted_frames", "slide_mm_per_frame_max"):
            assert installed["report"]["legs"][foot][figure] == demo["legs"][foot][figure], (foot, figure)
    assert installed["report"]["pelvis"] == demo["pelvis"]
    bpy.ops.wm.open_mainfile(filepath=str(demo_output), load_ui=False)
    obj = bpy.data.objects["Walker"]
    namespace = {"compat": footfall.addon.compat}
    exec(_KEYS, namespace)
    baked = namespace["keys"](obj.animation_data.action, footfall.addon.compat.assigned_slot(obj))
    assert sorted(baked) == sorted(installed["keys"]) and len(baked) > 40
    difference = max(np.abs(np.array(baked[c]) - np.array(installed["keys"][c])).max() for c in baked)
    assert difference <= 1e-6, difference
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
