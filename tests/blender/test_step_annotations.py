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
    action.footfall.steps[0].selected = 0  # foot.L's first step holds that list's selection
    assert bpy.ops.footfall.remove_step(foot="foot.L") == {'FINISHED'}
    assert _stored(action) == [("foot.L", 20, 25)]


def test_legs_are_found_and_stored_for_editing(walker):
    assert bpy.ops.footfall.store_legs() == {'FINISHED'}
    legs = [(l.thigh, l.shin, l.foot, l.toe) for l in walker.armature.footfall.legs]
    assert legs == [("thigh.L", "shin.L", "foot.L", "toe.L"), ("thigh.R", "shin.R", "foot.R", "toe.R")]


CYCLE_DOCUMENT = {"format": "footfall.steps", "version": 2,
                  "feet": {"foot.L": [{"strike": 10, "plant": 12, "roll": 26, "lift": 30},
                                      {"plant": 40, "lift": 45}],
                           "foot.R": [{"plant": 18, "roll": 24, "lift": 28}]}}


def _cycle(action):
    return sorted(
        ((s.foot, s.strike if s.has_strike else None, s.plant, s.roll if s.has_roll else None, s.lift)
         for s in action.footfall.steps),
        key=lambda step: (step[0], step[2]),
    )


CYCLE_STORED = [("foot.L", 10, 12, 26, 30), ("foot.L", None, 40, None, 45), ("foot.R", None, 18, 24, 28)]


def _markers(action):
    return sorted((m.name, m.frame) for m in action.pose_markers)


def test_heel_toe_cycle_imports_shows_as_markers_and_exports_as_version_2(walker, tmp_path):
    action = walker.armature.animation_data.action
    source = tmp_path / "cycle.json"
    source.write_text(json.dumps(CYCLE_DOCUMENT))
    assert bpy.ops.footfall.import_steps(filepath=str(source)) == {'FINISHED'}
    assert _cycle(action) == CYCLE_STORED
    assert _markers(action) == sorted([
        ("foot.L strike 1", 10), ("foot.L plant 1", 12), ("foot.L roll 1", 26), ("foot.L lift 1", 30),
        ("foot.L plant 2", 40), ("foot.L lift 2", 45),
        ("foot.R plant 1", 18), ("foot.R roll 1", 24), ("foot.R lift 1", 28),
    ])
    target = tmp_path / "out.json"
    assert bpy.ops.footfall.export_steps(filepath=str(target)) == {'FINISHED'}
    assert json.loads(target.read_text()) == CYCLE_DOCUMENT


def test_heel_toe_cycle_follows_its_markers(walker, tmp_path, footfall):
    action = walker.armature.animation_data.action
    source = tmp_path / "cycle.json"
    source.write_text(json.dumps(CYCLE_DOCUMENT))
    bpy.ops.footfall.import_steps(filepath=str(source))
    action.pose_markers["foot.L roll 1"].frame = 27  # dragged in the Action Editor
    action.pose_markers.remove(action.pose_markers["foot.R roll 1"])
    footfall.addon.markers.sync(action)
    assert _cycle(action) == [("foot.L", 10, 12, 27, 30), ("foot.L", None, 40, None, 45),
                              ("foot.R", None, 18, None, 28)]


def test_heel_toe_cycle_survives_save_reload_and_undo(walker, tmp_path):
    source = tmp_path / "cycle.json"
    source.write_text(json.dumps(CYCLE_DOCUMENT))
    bpy.ops.footfall.import_steps(filepath=str(source))
    path = tmp_path / "cycle.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    action = bpy.data.objects["Walker"].animation_data.action
    assert _cycle(action) == CYCLE_STORED
    assert action.pose_markers["foot.L roll 1"].frame == 26
    bpy.context.view_layer.objects.active = bpy.data.objects["Walker"]
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.footfall.fix_step('EXEC_DEFAULT', True, index=0, fix='CLEAR_STRIKE') == {'FINISHED'}
    assert _cycle(bpy.data.objects["Walker"].animation_data.action)[0] == ("foot.L", None, 12, 26, 30)
    bpy.ops.ed.undo()
    assert _cycle(bpy.data.objects["Walker"].animation_data.action) == CYCLE_STORED
