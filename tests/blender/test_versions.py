"""A .blend annotated and baked with Blender 4.2 LTS opens in the newest Blender with its steps
and settings intact, and bakes again."""

import json
import subprocess

import numpy as np
import pytest

from harness import ROOT, bpy

OLDEST = ROOT / ".venv" / "bpy-4.2.23" / "bin" / "python"

MAKE_OLD_FILE = """
import json, sys, importlib.util
sys.path.insert(0, "tools")
import blender_env
bpy = blender_env.import_bpy()
footfall = blender_env.enable_footfall()
spec = importlib.util.spec_from_file_location("walk_scene", "sample_scenes/walk_scene.py")
walk_scene = importlib.util.module_from_spec(spec)
spec.loader.exec_module(walk_scene)
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
scene = walk_scene.build_walk_scene("stairs", cycles=3)
obj = scene.armature
footfall.addon.step_storage.write_steps(obj.animation_data.action, footfall.addon.core.steps.from_pairs(scene.steps))
obj.footfall.terrain = scene.terrain
obj.footfall.tilt_limit = 0.4
obj.footfall.swing_clearance = 0.015
bpy.context.view_layer.objects.active = obj
assert bpy.ops.footfall.bake() == {'FINISHED'}
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
print("REPORT", obj.footfall.last_report)
blender_env.disable_footfall()
"""


@pytest.mark.skipif(bpy.app.version < (5, 0, 0), reason="run by the newest Blender's suite")
@pytest.mark.skipif(not OLDEST.exists(), reason="needs the bpy 4.2 environment (make test makes it)")
def test_file_from_blender_4_2_opens_and_rebakes(footfall, tmp_path):
    path = tmp_path / "from_4_2.blend"
    done = subprocess.run(
        [str(OLDEST), "-c", MAKE_OLD_FILE, str(path)], cwd=ROOT, capture_output=True, text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    old_report = json.loads(next(l for l in done.stdout.splitlines() if l.startswith("REPORT "))[7:])
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Walker"]
    baked = obj.animation_data.action
    assert baked.name == "Walk.footfall" and baked.footfall.baked
    assert baked.footfall.source.name == "Walk"
    stored = sorted((s.foot, s.plant, s.lift) for s in baked.footfall.source.footfall.steps)
    assert stored and {foot for foot, _, _ in stored} == {"foot.L", "foot.R"}
    assert obj.footfall.terrain.name == "Terrain"
    assert obj.footfall.tilt_limit == pytest.approx(0.4)
    assert obj.footfall.swing_clearance == pytest.approx(0.015)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    new_report = json.loads(obj.footfall.last_report)
    for foot, leg in new_report["legs"].items():
        assert leg["plant_error_mm"]["max"] < 5.0
        assert leg["planted_frames"] == old_report["legs"][foot]["planted_frames"]
        assert np.isclose(leg["swing_lift_mm_max"], old_report["legs"][foot]["swing_lift_mm_max"], atol=0.5)
