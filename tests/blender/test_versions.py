"""A .blend annotated and baked with Blender 4.2 LTS opens in each newer Blender with its steps,
legs and settings intact, and bakes again to the same result.

The file is made by the 4.2 environment's own interpreter (``make test`` makes every line's
environment side by side before it runs any suite). Where that environment is missing, a user's
run skips this test and says so; under CI (``CI=true``) it fails: every line is tested there.
"""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from harness import ROOT, bpy

OLDEST_LINE = (4, 2)

MAKE_OLD_FILE = """
import json, sys
sys.path.insert(0, "tools")
import blender_env
bpy = blender_env.import_bpy()
footfall = blender_env.enable_footfall()
walk_scene = footfall.sample.walk_scene
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
scene = walk_scene.build_walk_scene("stairs", cycles=3)
obj = scene.armature
footfall.addon.step_storage.write_steps(obj.animation_data.action, footfall.addon.core.steps.from_pairs(scene.steps))
obj.footfall.terrain = scene.terrain
obj.footfall.tilt_limit = 0.4
obj.footfall.swing_clearance = 0.015
obj.footfall.max_iterations = 17
for side in "LR":  # legs picked by hand, as Edit Legs stores them
    leg = obj.footfall.legs.add()
    leg.thigh, leg.shin, leg.foot, leg.toe = (f"{part}.{side}" for part in ("thigh", "shin", "foot", "toe"))
bpy.context.view_layer.objects.active = obj
assert bpy.ops.footfall.bake() == {'FINISHED'}
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
settings = {p.identifier: getattr(obj.footfall, p.identifier)
            for p in obj.footfall.bl_rna.properties if p.type in {'FLOAT', 'INT'}}
steps = sorted((s.foot, s.plant, s.lift) for s in obj.animation_data.action.footfall.source.footfall.steps)
print("OLD", json.dumps({"blender": bpy.app.version_string, "report": json.loads(obj.footfall.last_report),
                         "settings": settings, "steps": steps}))
blender_env.disable_footfall()
"""


def _version(folder: pathlib.Path) -> tuple[int, ...]:
    return tuple(int(part) for part in folder.name.removeprefix("bpy-").split("."))


def oldest_blender_python() -> pathlib.Path | None:
    """The interpreter of the newest 4.2 environment beside this one (``.venv/bpy-4.2.*``)."""
    folders = {pathlib.Path(sys.prefix).parent, ROOT / ".venv"}
    found = [
        env for folder in folders for env in folder.glob("bpy-*.*.*")
        if _version(env)[:2] == OLDEST_LINE and (env / "bin" / "python").exists()
    ]
    return max(found, key=_version) / "bin" / "python" if found else None


@pytest.fixture(scope="module")
def file_from_4_2(tmp_path_factory):
    python = oldest_blender_python()
    if python is None:
        message = "needs the Blender 4.2 environment beside this one (make test makes it)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{message}: CI tests every line")
        pytest.skip(message)
    path = tmp_path_factory.mktemp("from_4_2") / "from_4_2.blend"
    done = subprocess.run(
        [str(python), "-c", MAKE_OLD_FILE, str(path)], cwd=ROOT, capture_output=True, text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    old = json.loads(next(line for line in done.stdout.splitlines() if line.startswith("OLD "))[4:])
    assert old["blender"].startswith("4.2.")
    return path, old


@pytest.mark.skipif(bpy.app.version[:2] <= OLDEST_LINE, reason="a newer Blender opens the 4.2 file")
def test_file_from_blender_4_2_keeps_its_steps_legs_and_settings_and_rebakes(footfall, file_from_4_2):
    path, old = file_from_4_2
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Walker"]
    baked = obj.animation_data.action
    assert baked.name == "Walk.footfall" and baked.footfall.baked
    assert baked.footfall.source.name == "Walk"
    stored = sorted((s.foot, s.plant, s.lift) for s in baked.footfall.source.footfall.steps)
    assert stored == [tuple(step) for step in old["steps"]] and stored
    assert obj.footfall.terrain.name == "Terrain"
    assert [(l.thigh, l.shin, l.foot, l.toe) for l in obj.footfall.legs] == [
        (f"thigh.{s}", f"shin.{s}", f"foot.{s}", f"toe.{s}") for s in "LR"
    ]
    for identifier, value in old["settings"].items():
        assert getattr(obj.footfall, identifier) == pytest.approx(value), identifier
    assert old["settings"]["max_iterations"] == 17 and old["settings"]["tilt_limit"] == pytest.approx(0.4)

    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    new_report = json.loads(obj.footfall.last_report)
    assert new_report["blender"] == bpy.app.version_string
    assert new_report["action"] == "Walk.footfall" and new_report["source_action"] == "Walk"
    for foot, leg in new_report["legs"].items():
        before = old["report"]["legs"][foot]
        assert leg["plant_error_mm"]["max"] < 5.0
        assert leg["planted_frames"] == before["planted_frames"]
        assert np.isclose(leg["swing_lift_mm_max"], before["swing_lift_mm_max"], atol=0.5)
        assert np.isclose(leg["plant_error_mm"]["max"], before["plant_error_mm"]["max"], atol=0.5)
