"""The animator's panels tell the truth (issue 17): the frames a bake covers, seen and chosen;
names and places an animator reads without the manual; every greyed-out button says why.

Headless there is no UI layout: the panels' draw code runs into a stand-in that records what
it asks for (``panel_layout``), and each button it names is checked against its operator's
``poll`` through ``bpy.ops`` in the same context.
"""

import json

import numpy as np
import pytest

import panel_layout
from harness import bpy

ACTION_FRAMES = (1, 145)  # the sample walk (6 gait cycles)


@pytest.fixture
def stairs(empty_file, footfall, walk_scene_module):
    """The stairs sample with its steps, in a scene whose range (1-250, Blender's default)
    runs far past its 145-frame action."""
    scene = walk_scene_module.build_walk_scene("stairs")
    obj = scene.armature
    action = obj.animation_data.action
    footfall.addon.step_storage.write_steps(action, footfall.addon.core.steps.from_pairs(scene.steps))
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 250
    assert tuple(action.frame_range) == ACTION_FRAMES
    return scene


def _labels(layout):
    return [text for kind, text in layout.calls if kind == "label"]


def _key_frames(action, data_path):
    """The frames keyed on each channel of ``data_path`` in ``action`` (they must agree)."""
    from bl_ext.footfall_dev.footfall.addon import compat

    frames = set()
    for slot in list(action.slots) if compat.SLOTTED_ACTIONS else [None]:
        for fcurve in compat.action_fcurves(action, slot):
            if fcurve.data_path == data_path:
                co = np.empty(2 * len(fcurve.keyframe_points), dtype=np.float32)
                fcurve.keyframe_points.foreach_get("co", co)
                frames.add(tuple(co[0::2].astype(int)))
    assert len(frames) == 1, frames
    return np.array(frames.pop())


# --- The frames a bake covers ----------------------------------------------------------------


def test_bake_without_arguments_covers_the_actions_frames(stairs, footfall):
    ui = footfall.addon.ui
    obj = stairs.armature
    main = panel_layout.draw(ui.FOOTFALL_PT_main, bpy.context)
    assert ("prop", "bake_frames") in main.calls
    assert "Bakes frames 1-145 (145 frames)" in _labels(main)
    assert "Steps are ready to bake" in _labels(panel_layout.draw(ui.FOOTFALL_PT_problems, bpy.context))

    assert bpy.ops.footfall.bake() == {'FINISHED'}
    report = json.loads(obj.footfall.last_report)
    assert report["frames"] == list(ACTION_FRAMES)
    baked = obj.animation_data.action
    # Every channel the bake solved is keyed on exactly the action's frames, none beyond.
    for path in ('pose.bones["thigh.L"].rotation_quaternion', 'pose.bones["shin.R"].rotation_quaternion',
                 'pose.bones["hips"].location'):
        np.testing.assert_array_equal(_key_frames(baked, path), np.arange(1, 146))


def test_a_scene_range_outside_the_action_is_flagged_and_fit_makes_it_bake(stairs, footfall):
    ui = footfall.addon.ui
    obj = stairs.armature
    source = obj.animation_data.action
    source.footfall.bake_frames = 'SCENE'
    problems = panel_layout.draw(ui.FOOTFALL_PT_problems, bpy.context)
    assert "Frames 1-250 are outside the action (1-145)" in _labels(problems)
    assert "Steps are ready to bake" not in _labels(problems)
    assert [b.idname for b in problems.buttons] == ["footfall.fit_frames"]
    assert "Fix what Problems lists first" in _labels(panel_layout.draw(ui.FOOTFALL_PT_main, bpy.context))
    with pytest.raises(RuntimeError, match=r"Frames 1 to 250 \(the scene's range\) are outside action "
                                           r"'Walk' \(frames 1 to 145\): choose Action under Frames"):
        bpy.ops.footfall.bake()
    assert obj.animation_data.action == source

    assert bpy.ops.footfall.fit_frames() == {'FINISHED'}
    assert source.footfall.bake_frames == 'ACTION'  # all of the action lies in the scene's
    assert "Steps are ready to bake" in _labels(panel_layout.draw(ui.FOOTFALL_PT_problems, bpy.context))
    assert not bpy.ops.footfall.fit_frames.poll()
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert json.loads(obj.footfall.last_report)["frames"] == list(ACTION_FRAMES)


def test_fit_keeps_the_part_of_a_range_inside_the_action(stairs, footfall):
    source = stairs.armature.animation_data.action
    bpy.context.scene.frame_start = 50
    source.footfall.bake_frames = 'SCENE'
    assert bpy.ops.footfall.fit_frames() == {'FINISHED'}
    settings = source.footfall
    assert (settings.bake_frames, settings.custom_start, settings.custom_end) == ('CUSTOM', 50, 145)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    baked = stairs.armature.animation_data.action
    assert json.loads(stairs.armature.footfall.last_report)["frames"] == [50, 145]
    keyed = _key_frames(baked, 'pose.bones["shin.L"].rotation_quaternion')
    # The source's keys before frame 50 kept, the baked ones from 50 on.
    assert keyed[0] == 1 and keyed[-1] == 145

    settings.custom_start, settings.custom_end = 200, 300  # all outside
    assert bpy.ops.footfall.fit_frames() == {'FINISHED'}
    assert settings.bake_frames == 'ACTION'


def test_fit_is_one_undo_step(stairs):
    stairs.armature.animation_data.action.footfall.bake_frames = 'SCENE'
    bpy.ops.ed.undo_push(message="start")
    assert bpy.ops.footfall.fit_frames('EXEC_DEFAULT', True) == {'FINISHED'}
    assert bpy.data.actions["Walk"].footfall.bake_frames == 'ACTION'
    bpy.ops.ed.undo()
    assert bpy.data.actions["Walk"].footfall.bake_frames == 'SCENE'  # undo reloads the data


def test_custom_frames_start_from_the_actions_and_stay_in_order(stairs):
    settings = stairs.armature.animation_data.action.footfall
    settings.bake_frames = 'CUSTOM'
    assert (settings.custom_start, settings.custom_end) == ACTION_FRAMES
    settings.custom_start = 160
    assert (settings.custom_start, settings.custom_end) == (160, 160)
    settings.custom_end = 20
    assert (settings.custom_start, settings.custom_end) == (20, 20)


def test_the_actions_manual_range_is_its_range(stairs, footfall):
    source = stairs.armature.animation_data.action
    source.use_frame_range = True
    source.frame_start, source.frame_end = 5, 142  # around every step
    assert footfall.addon.subject.action_range(source) == (5, 142)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert json.loads(stairs.armature.footfall.last_report)["frames"] == [5, 142]


def test_detection_report_and_trajectories_follow_the_same_frames(stairs, footfall):
    import importlib

    addon = footfall.addon
    measure = importlib.import_module(addon.__name__ + ".measure")  # imported by `footfall report`
    obj = stairs.armature
    source = obj.animation_data.action
    scene = bpy.context.scene
    source.footfall.bake_frames = 'CUSTOM'
    source.footfall.custom_start, source.footfall.custom_end = 20, 110
    suggested = addon.detection.suggest_steps(addon.subject.Subject(scene, obj))
    assert all(20 <= s.plant and s.lift <= 111 for steps in suggested.values() for s in steps)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert measure.measure(scene, obj, addon.subject.BakeRequest())["frames"] == [20, 110]
    frames = addon.overlay.trajectory_geometry(bpy.context, obj)["frames"]
    assert (frames[0], frames[-1]) == (20, 110)

    source.footfall.bake_frames = 'SCENE'  # 1-250: refused alike, with the bake's words
    for call in (lambda: addon.detection.suggest_steps(addon.subject.Subject(scene, obj)),
                 lambda: measure.measure(scene, obj, addon.subject.BakeRequest()),
                 lambda: addon.overlay.trajectory_geometry(bpy.context, obj)):
        with pytest.raises(addon.core.errors.FrameRangeError, match=r"\(the scene's range\) are outside"):
            call()


def test_the_command_line_without_frames_bakes_the_actions_frames(stairs, footfall, tmp_path):
    source, output, report = tmp_path / "in.blend", tmp_path / "out.blend", tmp_path / "report.json"
    bpy.ops.wm.save_as_mainfile(filepath=str(source))
    code = footfall.operators.cli.execute(
        ["bake", str(source), "--output", str(output), "--report", str(report)]
    )
    assert code == 0
    assert json.loads(report.read_text())["frames"] == list(ACTION_FRAMES)


# --- Names and places ------------------------------------------------------------------------


def test_buttons_are_named_as_their_operators(stairs, footfall):
    """A button either shows its operator's name or is an icon (whose tooltip names it), but
    for the fixes of Problems, each named after its fix."""
    ui = footfall.addon.ui
    bpy.ops.footfall.detect_steps(replace_all=True)
    bpy.ops.footfall.store_legs()
    step = stairs.armature.animation_data.action.footfall.steps[0]
    step.has_strike, step.strike = True, step.plant + 2  # a strike after the plant: Clear Strike
    shown = set()
    for panel in (ui.FOOTFALL_PT_main, ui.FOOTFALL_PT_legs, ui.FOOTFALL_PT_steps,
                  ui.FOOTFALL_PT_problems, ui.FOOTFALL_PT_trajectories):
        for button in panel_layout.draw(panel, bpy.context).buttons:
            if button.idname == "footfall.fix_step":
                fixes = bpy.ops.footfall.fix_step.get_rna_type().properties["fix"].enum_items
                assert button.text == fixes[button.properties["fix"]].name
                shown.add(button.text)
            else:
                assert button.text in (None, ""), (panel.__name__, button)
    assert {"Accept", "Clear Strike", "Delete"} <= shown
    assert bpy.ops.footfall.store_legs.get_rna_type().name == "Edit Legs"
    assert bpy.ops.footfall.clear_legs.get_rna_type().name == "Find Legs Automatically"


def test_detect_steps_comes_first_in_steps(stairs, footfall):
    steps = panel_layout.draw(footfall.addon.ui.FOOTFALL_PT_steps, bpy.context)
    assert steps.buttons[0].idname == "footfall.detect_steps"


def test_each_foots_list_keeps_its_own_selection(stairs, footfall):
    ui, step_storage = footfall.addon.ui, footfall.addon.step_storage
    action = stairs.armature.animation_data.action
    stored = action.footfall.steps
    index = {(s.foot, s.plant): i for i, s in enumerate(stored)}
    # Select the second step of each foot, in its own list.
    step_storage.selection_holder(action, "foot.L").selected = index[("foot.L", 43)]
    step_storage.selection_holder(action, "foot.R").selected = index[("foot.R", 31)]
    deletes = [b for b in panel_layout.draw(ui.FOOTFALL_PT_steps, bpy.context).buttons
               if b.idname == "footfall.delete_step"]
    assert [b.properties["index"] for b in deletes] == [index[("foot.L", 43)], index[("foot.R", 31)]]
    assert bpy.ops.footfall.delete_step(index=deletes[1].properties["index"]) == {'FINISHED'}
    remaining = [(s.foot, s.plant) for s in stored]
    assert ("foot.R", 31) not in remaining and ("foot.L", 43) in remaining
    # foot.L keeps its selection; foot.R's moves to the step now in that place (its next).
    selected = {foot: stored[step_storage.selected_step(action, foot)] for foot in ("foot.L", "foot.R")}
    assert (selected["foot.L"].foot, selected["foot.L"].plant) == ("foot.L", 43)
    assert (selected["foot.R"].foot, selected["foot.R"].plant) == ("foot.R", 55)


def test_the_report_box_names_each_figure_and_its_unit(stairs, footfall):
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    labels = _labels(panel_layout.draw(footfall.addon.ui.FOOTFALL_PT_main, bpy.context))
    report = json.loads(stairs.armature.footfall.last_report)
    error = report["legs"]["foot.L"]["plant_error_mm"]
    assert f"Planted sole to ground: max {error['max']:.2f} mm, mean {error['mean']:.2f} mm" in labels
    assert any(text.startswith("Planted sliding: max ") and text.endswith(" mm a frame") for text in labels)
    assert any(text.startswith("Unreachable frames: 0 of ") for text in labels)
    assert f"Pelvis drop: max {report['pelvis']['drop_max_m'] * 100:.1f} cm" in labels


# --- Every panel, in every mode: greyed out only by poll, which says why ---------------------


def _poll_message(idname) -> str:
    """What ``bpy.ops`` says when the operator's poll refuses the context."""
    module, name = idname.split(".")
    with pytest.raises(RuntimeError) as refused:
        getattr(getattr(bpy.ops, module), name)()
    return str(refused.value)


def _check_panels(footfall, expect_armature):
    ui = footfall.addon.ui
    drawn = []
    for panel in ui.classes:
        if not issubclass(panel, (bpy.types.Panel, bpy.types.Menu)):
            continue
        if issubclass(panel, bpy.types.Panel) and not panel.poll(bpy.context):
            assert not expect_armature, panel.__name__  # with one, every panel shows
            continue
        layout = panel_layout.draw(panel, bpy.context)
        drawn.append(panel)
        for button in layout.buttons:
            assert button.enabled, (panel.__name__, button)  # greyed out by poll alone
            module, name = button.idname.split(".")
            if not getattr(getattr(bpy.ops, module), name).poll():
                message = _poll_message(button.idname)
                assert "context is incorrect" not in message, (panel.__name__, button, message)
    return drawn


@pytest.mark.parametrize("mode", ["OBJECT", "POSE", "EDIT"])
def test_every_panel_draws_with_an_armature_in_each_mode(stairs, footfall, mode):
    bpy.ops.footfall.detect_steps(replace_all=True)  # suggestions: Accept, ✓ and fixes drawn
    obj = stairs.armature
    obj.select_set(True)
    bpy.ops.object.mode_set(mode=mode)
    try:
        drawn = _check_panels(footfall, expect_armature=True)
        assert len(drawn) == len([c for c in footfall.addon.ui.classes
                                  if issubclass(c, (bpy.types.Panel, bpy.types.Menu))])
        polls = {name: getattr(bpy.ops.footfall, name).poll()
                 for name in ("bake", "detect_steps", "store_legs", "add_trajectory_curves", "mark_plant")}
        reads_pose = mode != "EDIT"
        assert polls == {"bake": reads_pose, "detect_steps": reads_pose, "store_legs": reads_pose,
                         "add_trajectory_curves": reads_pose, "mark_plant": True}
        if mode == "EDIT":
            assert "Leave Edit Mode first" in _poll_message("footfall.bake")
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')


@pytest.mark.parametrize("mode", ["OBJECT", "EDIT", None])
def test_the_tab_says_what_to_do_without_an_armature(empty_file, footfall, mode):
    bpy.ops.mesh.primitive_plane_add()
    if mode is None:
        bpy.context.view_layer.objects.active = None
    else:
        bpy.ops.object.mode_set(mode=mode)
    try:
        drawn = _check_panels(footfall, expect_armature=False)
        ui = footfall.addon.ui
        assert set(drawn) == {ui.FOOTFALL_PT_main, ui.FOOTFALL_PT_dopesheet, ui.FOOTFALL_MT_steps}
        assert "Select the character's armature" in _labels(panel_layout.draw(ui.FOOTFALL_PT_main, bpy.context))
    finally:
        if mode == "EDIT":
            bpy.ops.object.mode_set(mode='OBJECT')


def test_every_setting_is_on_the_settings_panel_and_reaches_the_bake(stairs, footfall):
    """Each setting is declared once, as a property: the Settings panel shows each, and the
    bake's settings take each that the core has a field for."""
    import dataclasses

    properties = footfall.addon.properties
    settings = stairs.armature.footfall
    core = footfall.addon.core.clip.BakeSettings
    shared = {f.name for f in dataclasses.fields(core)} & set(properties.SETTINGS)
    assert shared >= {"tilt_limit", "blend_time", "trace_above", "trace_below", "walk_speed", "run_ik_weight"}
    for name in shared:  # a value of its own for each, inside its range
        prop = settings.bl_rna.properties[name]
        setattr(settings, name, min(getattr(core, name) * 0.9 + 0.001, prop.hard_max))
    baked = settings.bake_settings()
    for name in shared - {"run_speed"}:  # (the run speed is never below the walk speed)
        assert getattr(baked, name) == pytest.approx(getattr(settings, name)), name
    assert baked.run_speed == max(settings.run_speed, settings.walk_speed)
    assert baked.ccd.tolerance == pytest.approx(settings.tolerance)
    drawn = []
    layout = type("Layout", (), {"prop": lambda self, data, name: drawn.append(name), "use_property_split": False})()
    panel = type("Panel", (), {"layout": layout})()
    bpy.context.view_layer.objects.active = stairs.armature
    footfall.addon.ui._Settings.draw(panel, bpy.context)
    assert tuple(drawn) == properties.SETTINGS
    declared = [name for name in settings.bl_rna.properties.keys() if name not in ("rna_type", "name")]
    assert set(properties.SETTINGS) == set(declared) - {"terrain", "legs", "last_report", "trajectory_curves", "show_overlay"}
