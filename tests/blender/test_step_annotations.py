"""Step annotations live on the action: edited, imported, exported, saved and reloaded."""

import json

import pytest

from harness import bpy


@pytest.fixture
def walker(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=2)
    bpy.context.view_layer.objects.active = scene.armature
    return scene


def _stored(action):
    return sorted((s.foot, s.plant, s.lift) for s in action.footfall.steps)


def test_import_export_round_trip(walker, tmp_path):
    action = walker.armature.animation_data.action
    document = {"format": "footfall.steps", "version": 1,
                "feet": {"foot.L": [{"plant": 12, "lift": 30}, {"plant": 1, "lift": 5}],
                         "foot.R": [{"plant": 18, "lift": 40}]}}
    source = tmp_path / "in.json"
    source.write_text(json.dumps(document))
    assert bpy.ops.footfall.import_steps(filepath=str(source)) == {'FINISHED'}
    assert _stored(action) == [("foot.L", 1, 5), ("foot.L", 12, 30), ("foot.R", 18, 40)]
    target = tmp_path / "out.json"
    assert bpy.ops.footfall.export_steps(filepath=str(target)) == {'FINISHED'}
    exported = json.loads(target.read_text())
    assert exported["format"] == "footfall.steps" and exported["version"] == 1
    assert exported["feet"]["foot.L"] == [{"plant": 1, "lift": 5}, {"plant": 12, "lift": 30}]
    assert exported["feet"]["foot.R"] == [{"plant": 18, "lift": 40}]


def test_steps_survive_save_and_reload(walker, tmp_path):
    bpy.context.scene.frame_set(7)
    assert bpy.ops.footfall.add_step(foot="foot.L", length=9) == {'FINISHED'}
    walker.armature.footfall.terrain = walker.terrain
    walker.armature.footfall.tilt_limit = 0.25
    path = tmp_path / "annotated.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    assert "Walker" not in bpy.data.objects
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Walker"]
    assert _stored(obj.animation_data.action) == [("foot.L", 7, 16)]
    assert obj.footfall.terrain is not None and obj.footfall.terrain.name == "Terrain"
    assert obj.footfall.tilt_limit == pytest.approx(0.25)


def test_add_step_refuses_an_overlap_and_keeps_steps(walker):
    bpy.context.scene.frame_set(10)
    assert bpy.ops.footfall.add_step(foot="foot.R", length=10) == {'FINISHED'}
    bpy.context.scene.frame_set(15)
    with pytest.raises(RuntimeError, match="overlap"):
        bpy.ops.footfall.add_step(foot="foot.R", length=10)
    assert _stored(walker.armature.animation_data.action) == [("foot.R", 10, 20)]


def test_remove_selected_step(walker):
    action = walker.armature.animation_data.action
    for frame in (1, 20):
        bpy.context.scene.frame_set(frame)
        bpy.ops.footfall.add_step(foot="foot.L", length=5)
    action.footfall.active_step = 0
    assert bpy.ops.footfall.remove_step() == {'FINISHED'}
    assert _stored(action) == [("foot.L", 20, 25)]


def test_legs_are_found_and_stored_for_editing(walker):
    assert bpy.ops.footfall.store_legs() == {'FINISHED'}
    legs = [(l.thigh, l.shin, l.foot, l.toe) for l in walker.armature.footfall.legs]
    assert legs == [("thigh.L", "shin.L", "foot.L", "toe.L"), ("thigh.R", "shin.R", "foot.R", "toe.R")]
