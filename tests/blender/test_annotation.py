"""The animator's workflow, driven through bpy.ops: marking strikes, plants, rolls and lifts,
deleting, clearing, jumping, the pose markers both ways, problems and their fixes, save and
reload, the keymap and menus, and the trajectory overlay's geometry against the baked
animation.

Undo: every editing operator is registered with UNDO, so in the UI each edit is one undo
step. The bpy wheel has no undo stack (``bpy.ops.ed.undo.poll()`` is False headless), so the
undo itself cannot run here; the tests check the flags and that the stack is absent.
"""

import numpy as np
import pytest

import panel_layout
from harness import bpy, world_matrices

EDITING = (
    "mark_strike", "mark_plant", "mark_roll", "mark_lift", "delete_step", "clear_steps",
    "detect_steps", "accept_steps", "fix_step", "sync_markers", "add_step", "remove_step",
    "import_steps", "clear_legs",
)


@pytest.fixture
def walker(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=2)  # frames 1-49
    bpy.context.view_layer.objects.active = scene.armature
    return scene


def _steps(obj):
    return sorted((s.foot, s.plant, s.lift) for s in obj.animation_data.action.footfall.steps)


def _markers(obj):
    return sorted((m.name, m.frame) for m in obj.animation_data.action.pose_markers)


def _cycles(obj):
    """(foot, strike, plant, roll, lift) of every stored step."""
    return sorted(
        ((s.foot, s.strike if s.has_strike else None, s.plant, s.roll if s.has_roll else None, s.lift)
         for s in obj.animation_data.action.footfall.steps),
        key=lambda cycle: (cycle[0], cycle[2]),
    )


def _at(frame):
    bpy.context.scene.frame_set(frame)


def test_two_keys_mark_a_clip_for_each_foot(walker):
    obj = walker.armature
    _at(19)
    assert bpy.ops.footfall.mark_plant(side='L') == {'FINISHED'}
    assert _steps(obj) == [("foot.L", 19, 19)]  # open: planted, no lift yet
    assert _markers(obj) == [("foot.L plant 1", 19)]
    _at(32)
    assert bpy.ops.footfall.mark_lift(side='L') == {'FINISHED'}
    assert _steps(obj) == [("foot.L", 19, 32)]
    assert _markers(obj) == [("foot.L lift 1", 32), ("foot.L plant 1", 19)]
    # The right foot through its selected bone.
    obj.data.bones.active = obj.data.bones["toe.R"]
    for frame, operator in ((7, bpy.ops.footfall.mark_plant), (20, bpy.ops.footfall.mark_lift),
                            (31, bpy.ops.footfall.mark_plant), (44, bpy.ops.footfall.mark_lift)):
        _at(frame)
        assert operator() == {'FINISHED'}
    assert _steps(obj) == [("foot.L", 19, 32), ("foot.R", 7, 20), ("foot.R", 31, 44)]
    assert ("foot.R plant 2", 31) in _markers(obj) and ("foot.R lift 1", 20) in _markers(obj)
    # The steps are what a bake reads.
    from bl_ext.footfall_dev.footfall.addon import step_storage

    assert step_storage.read_steps(obj.animation_data.action)["foot.R"][1].lift == 44


def test_marking_again_moves_plants_and_lifts(walker):
    obj = walker.armature
    for frame, operator in ((19, "mark_plant"), (32, "mark_lift")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(side='L')
    _at(21)
    bpy.ops.footfall.mark_plant(side='L')  # inside the step: the plant moves later
    assert _steps(obj) == [("foot.L", 21, 32)]
    _at(34)
    bpy.ops.footfall.mark_lift(side='L')  # after it: its lift moves later
    assert _steps(obj) == [("foot.L", 21, 34)]
    _at(40)
    bpy.ops.footfall.mark_plant(side='L')
    _at(45)
    bpy.ops.footfall.mark_plant(side='L')  # the open plant moves
    assert _steps(obj) == [("foot.L", 21, 34), ("foot.L", 45, 45)]


def test_mark_lift_ends_the_last_step_before_the_frame(walker):
    obj = walker.armature
    _at(5)
    with pytest.raises(RuntimeError, match="no plant before frame 5"):
        bpy.ops.footfall.mark_lift(side='L')
    for frame, operator in ((19, "mark_plant"), (32, "mark_lift"), (40, "mark_plant")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(side='L')
    _at(36)
    bpy.ops.footfall.mark_lift(side='L')  # the open step at 40 is later: 19-32 ends at 36
    assert _steps(obj) == [("foot.L", 19, 36), ("foot.L", 40, 40)]
    _at(41)
    bpy.ops.footfall.mark_lift(side='L')  # closes the open step
    _at(25)
    bpy.ops.footfall.mark_lift(side='L')  # inside 19-36: its lift comes earlier
    assert _steps(obj) == [("foot.L", 19, 25), ("foot.L", 40, 41)]
    _at(19)
    with pytest.raises(RuntimeError, match="already plants at frame 19"):
        bpy.ops.footfall.mark_plant(side='L')


def test_which_foot_without_a_selection_is_asked(walker):
    obj = walker.armature
    obj.data.bones.active = obj.data.bones["spine"]
    _at(10)
    with pytest.raises(RuntimeError, match="Select a bone of one leg"):
        bpy.ops.footfall.mark_plant()
    assert bpy.ops.footfall.mark_plant(foot="foot.R") == {'FINISHED'}
    assert _steps(obj) == [("foot.R", 10, 10)]


def test_strike_and_roll_mark_the_heel_toe_cycle(walker, footfall):
    obj = walker.armature
    for frame, operator in ((19, "mark_plant"), (35, "mark_lift"), (43, "mark_plant")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(side='L')
    _at(17)
    assert bpy.ops.footfall.mark_strike(side='L') == {'FINISHED'}  # the next plant's heel strike
    _at(32)
    assert bpy.ops.footfall.mark_roll(side='L') == {'FINISHED'}  # the heel-off of the step at 32
    _at(41)
    assert bpy.ops.footfall.mark_strike(side='L') == {'FINISHED'}  # onto the open step at 43
    assert _cycles(obj) == [("foot.L", 17, 19, 32, 35), ("foot.L", 41, 43, None, 43)]
    assert {("foot.L strike 1", 17), ("foot.L roll 1", 32), ("foot.L strike 2", 41)} <= set(_markers(obj))
    # Marking again moves the event; the right foot through its selected bone.
    _at(18)
    bpy.ops.footfall.mark_strike(side='L')
    _at(30)
    bpy.ops.footfall.mark_roll(side='L')
    obj.data.bones.active = obj.data.bones["shin.R"]
    for frame, operator in ((7, "mark_plant"), (20, "mark_roll"), (23, "mark_lift"), (5, "mark_strike")):
        _at(frame)
        assert getattr(bpy.ops.footfall, operator)() == {'FINISHED'}
    assert _cycles(obj) == [("foot.L", 18, 19, 30, 35), ("foot.L", 41, 43, None, 43),
                            ("foot.R", 5, 7, 20, 23)]
    Step = footfall.addon.core.steps.Step
    obj.animation_data.action.footfall.steps.remove(1)  # the open step
    assert footfall.addon.step_storage.read_steps(obj.animation_data.action) == {
        "foot.L": (Step(19, 35, 18, 30),), "foot.R": (Step(7, 23, 5, 20),)
    }


def test_strike_and_roll_where_no_step_fits_are_refused(walker, footfall):
    obj = walker.armature
    for frame, operator in ((19, "mark_plant"), (35, "mark_lift"), (43, "mark_plant"), (56, "mark_lift")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(side='L')
    before = (_cycles(obj), _markers(obj))
    for frame, operator, message in (
        (57, "mark_strike", "no plant at or after frame 57: mark the plant first"),
        (33, "mark_strike", r"still on the ground at frame 33 \(foot.L 19-35\)"),
        (38, "mark_roll", "stands on no step at frame 38"),
        (56, "mark_roll", "stands on no step at frame 56"),  # the lift frame: the toes are off
        (10, "mark_roll", "stands on no step at frame 10"),
    ):
        _at(frame)
        with pytest.raises(RuntimeError, match=message):
            getattr(bpy.ops.footfall, operator)(side='L')
    assert (_cycles(obj), _markers(obj)) == before  # nothing changed
    _at(35)  # at the lift of the step before: allowed (a strike at or after the lift)
    assert bpy.ops.footfall.mark_strike(side='L') == {'FINISHED'}
    assert _cycles(obj)[1] == ("foot.L", 35, 43, None, 56)


def test_marking_a_suggestions_event_accepts_it(walker):
    obj = walker.armature
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    _at(30)
    bpy.ops.footfall.mark_roll(side='L')
    step = next(s for s in obj.animation_data.action.footfall.steps if s.foot == "foot.L" and s.plant == 19)
    assert (step.roll, step.suggested) == (30, False)


def test_delete_step_at_the_frame_or_by_index(walker):
    obj = walker.armature
    for foot, (plant, lift) in (("foot.L", (19, 32)), ("foot.R", (7, 20)), ("foot.R", (31, 44))):
        _at(plant)
        bpy.ops.footfall.mark_plant(foot=foot)
        _at(lift)
        bpy.ops.footfall.mark_lift(foot=foot)
    obj.data.bones.active = obj.data.bones["spine"]
    _at(25)  # only foot.L stands here
    assert bpy.ops.footfall.delete_step() == {'FINISHED'}
    assert _steps(obj) == [("foot.R", 7, 20), ("foot.R", 31, 44)]
    _at(12)
    assert bpy.ops.footfall.delete_step(side='R') == {'FINISHED'}
    assert _steps(obj) == [("foot.R", 31, 44)]
    assert bpy.ops.footfall.delete_step(index=0) == {'FINISHED'}
    assert _steps(obj) == [] and _markers(obj) == []
    with pytest.raises(RuntimeError, match="No step"):
        bpy.ops.footfall.delete_step(side='L')


def test_clear_steps_of_one_foot_all_feet_or_suggestions(walker):
    obj = walker.armature
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    suggested = _steps(obj)
    assert {foot for foot, *_ in suggested} == {"foot.L", "foot.R"}
    bpy.ops.footfall.clear_steps(side='R')
    assert {foot for foot, *_ in _steps(obj)} == {"foot.L"}
    _at(19)
    bpy.ops.footfall.accept_steps(index=1)  # the second stored step: foot.L 17-19-32-35
    bpy.ops.footfall.clear_steps(suggested_only=True)
    assert _steps(obj) == [("foot.L", 19, 35)]
    bpy.ops.footfall.clear_steps()
    assert _steps(obj) == [] and _markers(obj) == []


def test_jump_to_next_and_previous_plant_or_lift(walker):
    obj = walker.armature
    for foot, plant, lift in (("foot.L", 19, 32), ("foot.R", 7, 20), ("foot.R", 31, 44)):
        _at(plant)
        bpy.ops.footfall.mark_plant(foot=foot)
        _at(lift)
        bpy.ops.footfall.mark_lift(foot=foot)
    scene = bpy.context.scene
    scene.frame_current = 1
    visited = []
    for _ in range(6):
        bpy.ops.footfall.jump_step(direction='NEXT')
        visited.append(scene.frame_current)
    assert visited == [7, 19, 20, 31, 32, 44]
    with pytest.raises(RuntimeError, match="No strike, plant, roll or lift after frame 44"):
        bpy.ops.footfall.jump_step(direction='NEXT')
    bpy.ops.footfall.jump_step(direction='PREVIOUS', event='PLANT')
    assert scene.frame_current == 31
    bpy.ops.footfall.jump_step(direction='NEXT', event='LIFT', side='L')
    assert scene.frame_current == 32
    assert obj.animation_data.action.footfall.steps  # jumping edits nothing
    _at(17)
    bpy.ops.footfall.mark_strike(side='L')
    _at(29)
    bpy.ops.footfall.mark_roll(side='L')
    scene.frame_current = 1
    visited = []
    for _ in range(4):
        bpy.ops.footfall.jump_step(direction='NEXT', side='L')
        visited.append(scene.frame_current)
    assert visited == [17, 19, 29, 32]
    bpy.ops.footfall.jump_step(direction='PREVIOUS', event='STRIKE')
    assert scene.frame_current == 17
    bpy.ops.footfall.jump_step(direction='NEXT', event='ROLL')
    assert scene.frame_current == 29
    with pytest.raises(RuntimeError, match="No roll after frame 29"):
        bpy.ops.footfall.jump_step(direction='NEXT', event='ROLL')


def test_moving_a_marker_moves_its_step(walker, footfall):
    obj = walker.armature
    action = obj.animation_data.action
    for frame, operator in ((19, "mark_plant"), (32, "mark_lift")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(side='L')
    action.pose_markers["foot.L lift 1"].frame = 30
    # Explicitly...
    assert bpy.ops.footfall.sync_markers() == {'FINISHED'}
    assert _steps(obj) == [("foot.L", 19, 30)]
    # ...and by the depsgraph handler: moving a marker updates its action.
    action.pose_markers["foot.L plant 1"].frame = 17
    bpy.context.view_layer.update()
    assert _steps(obj) == [("foot.L", 17, 30)]
    # Dragging a plant past its lift is flagged (reversed), not lost.
    action.pose_markers["foot.L plant 1"].frame = 35
    bpy.context.view_layer.update()
    assert _steps(obj) == [("foot.L", 35, 30)]
    problems = footfall.addon.core.marking.step_problems(
        footfall.addon.step_storage.stored_steps(action), ["foot.L"], (1, 49)
    )
    assert [p.kind for p in problems] == ["REVERSED"]
    # Deleting the plant marker deletes the step; the animator's own markers stay.
    action.pose_markers.new("contact?").frame = 3
    action.pose_markers.remove(action.pose_markers["foot.L plant 1"])
    bpy.context.view_layer.update()
    assert _steps(obj) == []
    assert _markers(obj) == [("contact?", 3)]


def test_editing_the_list_rewrites_the_markers(walker, footfall):
    obj = walker.armature
    action = obj.animation_data.action
    for frame, operator in ((19, "mark_plant"), (32, "mark_lift")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(side='L')
    action.footfall.steps[0].lift = 33  # as the panel's list does: no depsgraph update
    footfall.addon.markers.sync_all()  # what the UI's half-second poll runs
    assert ("foot.L lift 1", 33) in _markers(obj)


def test_steps_markers_and_suggestions_survive_save_and_reload(walker, tmp_path):
    obj = walker.armature
    bpy.ops.footfall.detect_steps()
    bpy.ops.footfall.accept_steps(index=0)
    steps = sorted((s.foot, s.plant, s.lift, s.suggested) for s in obj.animation_data.action.footfall.steps)
    markers = _markers(obj)
    assert any(s[3] for s in steps) and not all(s[3] for s in steps)
    path = tmp_path / "annotated.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.data.objects["Walker"]
    action = obj.animation_data.action
    assert sorted((s.foot, s.plant, s.lift, s.suggested) for s in action.footfall.steps) == steps
    assert _markers(obj) == markers
    bpy.context.view_layer.objects.active = obj
    action.pose_markers[markers[0][0]].frame += 1  # still in sync after loading
    assert bpy.ops.footfall.sync_markers() == {'FINISHED'}
    assert _markers(obj) != markers


def test_problems_each_have_a_fix(walker, footfall):
    obj = walker.armature
    storage, marking = footfall.addon.step_storage, footfall.addon.core.marking
    action = obj.animation_data.action
    storage.write_stored(action, [
        marking.StoredStep("foot.L", 5, 15),
        marking.StoredStep("foot.L", 12, 20),  # overlaps the one before
        marking.StoredStep("foot.L", 30, 25),  # lift before plant
        marking.StoredStep("foot.L", 45, 60),  # past the last frame (49)
        marking.StoredStep("foot.L", 40, 40),  # open
    ])
    kinds = lambda: sorted(p.kind for p in marking.step_problems(
        storage.stored_steps(action), ["foot.L", "foot.R"], (1, 49)))
    assert kinds() == ["NO_STEPS", "OPEN", "OUTSIDE", "OVERLAP", "REVERSED"]
    with pytest.raises(RuntimeError):
        bpy.ops.footfall.bake()  # refused with a message, nothing baked
    for kind, fix in (("OVERLAP", 'TRIM'), ("REVERSED", 'SWAP'), ("OUTSIDE", 'CLAMP'), ("OPEN", 'DELETE')):
        problem = next(p for p in marking.step_problems(
            storage.stored_steps(action), ["foot.L", "foot.R"], (1, 49)) if p.kind == kind)
        assert fix in problem.fixes
        assert bpy.ops.footfall.fix_step(index=problem.index, fix=fix) == {'FINISHED'}
    assert kinds() == ["NO_STEPS"]
    assert _steps(obj) == [("foot.L", 5, 12), ("foot.L", 12, 20), ("foot.L", 25, 30), ("foot.L", 45, 50)]
    _at(7)
    bpy.ops.footfall.mark_plant(side='R')
    _at(20)
    bpy.ops.footfall.mark_lift(side='R')
    assert kinds() == []


def test_strike_and_roll_out_of_order_show_in_problems_with_their_fixes(walker, footfall):
    from types import SimpleNamespace

    obj = walker.armature
    action = obj.animation_data.action
    storage, marking = footfall.addon.step_storage, footfall.addon.core.marking
    for foot, frame, operator in (("foot.L", 19, "mark_plant"), ("foot.L", 35, "mark_lift"),
                                  ("foot.L", 17, "mark_strike"), ("foot.R", 7, "mark_plant"),
                                  ("foot.R", 23, "mark_lift"), ("foot.R", 20, "mark_roll")):
        _at(frame)
        getattr(bpy.ops.footfall, operator)(foot=foot)
    # Markers dragged past their plant or lift in the Action Editor.
    action.pose_markers["foot.L strike 1"].frame = 22
    action.pose_markers["foot.R roll 1"].frame = 26
    bpy.context.view_layer.update()
    problems = marking.step_problems(storage.stored_steps(action), ["foot.L", "foot.R"], (1, 49))
    assert [(p.kind, p.fixes) for p in problems] == [
        ("STRIKE_ORDER", ("CLEAR_STRIKE", "DELETE")), ("ROLL_ORDER", ("CLEAR_ROLL", "DELETE")),
    ]
    context = SimpleNamespace(active_object=obj, scene=bpy.context.scene)
    drawn = panel_layout.draw(footfall.addon.ui.FOOTFALL_PT_problems, context)
    assert ("label", "foot.L 19-35: strike (22) after the plant") in drawn.calls
    assert {"Clear Strike", "Clear Roll"} <= {button.text for button in drawn.buttons}
    obj.footfall.terrain = walker.terrain
    with pytest.raises(RuntimeError, match=r"strike \(22\) must not come after plant \(19\)"):
        bpy.ops.footfall.bake()
    for problem in problems:
        assert bpy.ops.footfall.fix_step(index=problem.index, fix=problem.fixes[0]) == {'FINISHED'}
    assert _cycles(obj) == [("foot.L", None, 19, None, 35), ("foot.R", None, 7, None, 23)]
    assert marking.step_problems(storage.stored_steps(action), ["foot.L", "foot.R"], (1, 49)) == []


def test_editing_operators_are_undoable(footfall):
    for name in EDITING:
        cls = getattr(bpy.types, f"FOOTFALL_OT_{name}")
        assert 'UNDO' in cls.bl_options, name


def test_marking_is_undone_one_edit_at_a_time(walker):
    """Undo works headless once the stack has a step; ``bpy.ops`` pushes one per call when
    asked, as the UI does for every operator with UNDO."""
    walker.armature.animation_data.action.footfall.steps.clear()
    bpy.ops.ed.undo_push(message="start")
    _at(7)
    assert bpy.ops.footfall.mark_plant('EXEC_DEFAULT', True, side='L') == {'FINISHED'}
    _at(20)
    assert bpy.ops.footfall.mark_lift('EXEC_DEFAULT', True, side='L') == {'FINISHED'}
    obj = bpy.data.objects["Walker"]
    assert _steps(obj) == [("foot.L", 7, 20)]
    bpy.ops.ed.undo()
    obj = bpy.data.objects["Walker"]  # undo reloads the data: fetch it again
    assert [(s.foot, s.plant) for s in obj.animation_data.action.footfall.steps] == [("foot.L", 7)]
    bpy.ops.ed.undo()
    assert _steps(bpy.data.objects["Walker"]) == []


# Keymaps Blender runs in the editors steps are marked in: Dope Sheet and Timeline, Graph
# Editor, and the 3D View in Object and Pose mode (with its tools'), beside the global ones.
EDITOR_KEYMAPS = {
    "Window", "Screen", "Screen Editing", "Frames", "Markers", "Animation", "Animation Channels",
    "Time Scrub", "View2D", "View2D Buttons List", "User Interface", "Dopesheet",
    "Dopesheet Generic", "Graph Editor", "Graph Editor Generic", "3D View", "3D View Generic",
    "Object Mode", "Object Non-modal", "Pose",
}


def _default_keymap():
    """Blender's default keymap as data: ``[(name, space, {"items": [(idname, event,
    properties), ...]}), ...]``, from the keyconfig preset that ships with it."""
    import importlib.util
    import pathlib

    path = next(
        pathlib.Path(folder) / "keymap_data" / "blender_default.py"
        for folder in bpy.utils.preset_paths("keyconfig")
        if (pathlib.Path(folder) / "keymap_data" / "blender_default.py").exists()
    )
    spec = importlib.util.spec_from_file_location("footfall_test_blender_default", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_keymaps(module.Params())


def test_strike_and_roll_keys_are_free_in_blenders_default_keymap(footfall):
    keymap = _default_keymap()
    names = {name for name, _, _ in keymap}
    assert EDITOR_KEYMAPS <= names
    taken = {}
    for name, _, content in keymap:
        if name in EDITOR_KEYMAPS or name.startswith("3D View Tool:"):
            for _, event, _ in content.get("items", []):
                if event.get("alt") and event.get("shift") and not (event.get("ctrl") or event.get("oskey")):
                    taken.setdefault(event["type"], []).append(name)
    ours = [key for idname, key, properties in footfall.operators.annotate.KEYMAP_ITEMS
            if idname in ("footfall.mark_strike", "footfall.mark_roll")]
    assert sorted(ours) == ["A", "M", "N", "S", "U", "Y"]
    assert {key: taken[key] for key in ours if key in taken} == {}
    assert "W" in taken and "O" in taken  # the check sees bindings: these two are taken


def test_keymap_menus_and_panels_come_and_go_with_the_extension(footfall):
    def ours():
        keyconfig = bpy.context.window_manager.keyconfigs.addon
        return [
            item.idname for keymap in keyconfig.keymaps for item in keymap.keymap_items
            if item.idname.startswith("footfall.")
        ]

    assert sorted(set(ours())) == [
        "footfall.delete_step", "footfall.jump_step", "footfall.mark_lift", "footfall.mark_plant",
        "footfall.mark_roll", "footfall.mark_strike",
    ]
    assert len(ours()) == len(footfall.operators.annotate.KEYMAP_ITEMS)
    for name in ("FOOTFALL_PT_main", "FOOTFALL_PT_dopesheet", "FOOTFALL_PT_dopesheet_steps",
                 "FOOTFALL_PT_problems", "FOOTFALL_MT_steps", "FOOTFALL_UL_steps"):
        assert hasattr(bpy.types, name), name
    handlers = bpy.app.handlers.depsgraph_update_post
    assert footfall.addon.markers._on_depsgraph_update in handlers
    assert footfall.addon.overlay._handle is None  # background: no draw handler
    footfall.unregister()
    try:
        assert ours() == []
        assert not hasattr(bpy.types, "FOOTFALL_PT_dopesheet")
        assert footfall.addon.markers._on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post
        assert footfall.addon.markers._on_load not in bpy.app.handlers.load_post
    finally:
        footfall.register()
    assert len(ours()) == len(footfall.operators.annotate.KEYMAP_ITEMS)


# --- The trajectory overlay ----------------------------------------------------------------


@pytest.fixture
def baked_stairs(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs")
    obj = scene.armature
    bpy.context.view_layer.objects.active = obj
    obj.footfall.terrain = scene.terrain
    source = obj.animation_data.action
    footfall.addon.step_storage.write_steps(source, footfall.addon.core.steps.from_pairs(scene.steps))
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    return scene, source, obj.animation_data.action


def _ankles(obj, action, frames):
    from bl_ext.footfall_dev.footfall.addon import compat

    assigned, slot = obj.animation_data.action, compat.assigned_slot(obj)
    compat.assign_action(obj, action, compat.matching_slot(action, slot))
    try:
        matrices = world_matrices(obj, ["foot.L", "foot.R"], frames)
    finally:
        compat.assign_action(obj, assigned, slot)
    return {foot: m[:, :3, 3] for foot, m in matrices.items()}


def test_overlay_paths_are_the_fk_and_the_baked_animation(baked_stairs, footfall):
    scene, source, baked = baked_stairs
    obj = scene.armature
    geometry = footfall.addon.overlay.trajectory_geometry(bpy.context, obj)
    frames = geometry["frames"]
    assert geometry["source"] == source.name and geometry["baked"] == baked.name
    assert frames[0] == 1 and frames[-1] == bpy.context.scene.frame_end
    fk, ik = _ankles(obj, source, frames), _ankles(obj, baked, frames)
    for foot, drawn in geometry["feet"].items():
        assert np.abs(drawn["fk"] - fk[foot]).max() < 1e-5
        assert np.abs(drawn["ik"] - ik[foot]).max() < 1e-5
        plants = [p for p, _ in scene.steps[foot]]
        assert drawn["plant_frames"].tolist() == plants
        assert np.abs(drawn["plants"] - fk[foot][np.array(plants) - 1]).max() < 1e-5
        # The predicted landing is where the baked foot stands on the plant frame.
        assert np.abs(drawn["landings"] - ik[foot][np.array(plants) - 1]).max() < 0.002
        # On the stairs the bake lifts the feet: landings above the FK plants.
        assert (drawn["landings"][:, 2] - drawn["plants"][:, 2]).max() > 0.3
    assert obj.animation_data.action == baked  # nothing left changed


def test_overlay_without_a_bake_has_only_fk_and_toggles_headless(walker, footfall):
    obj = walker.armature
    overlay = footfall.addon.overlay
    geometry = overlay.trajectory_geometry(bpy.context, obj)
    assert all(foot["ik"] is None and foot["landings"] is None for foot in geometry["feet"].values())
    assert overlay.status(obj) == "missing"
    obj.footfall.show_overlay = True  # computes the geometry; nothing draws headless
    assert overlay.status(obj) == "current"
    _at(19)
    bpy.ops.footfall.mark_plant(side='L')
    assert overlay.status(obj) == "stale"
    assert bpy.ops.footfall.update_overlay() == {'FINISHED'}
    assert overlay.status(obj) == "current"
    obj.footfall.show_overlay = False
    assert overlay.status(obj) == "missing"


# --- The panels and menus, drawn into a layout that checks what they ask for ---------------


def _draw(panel, context):
    return panel_layout.draw(panel, context).calls


def test_every_panel_and_menu_draws(walker, footfall):
    from types import SimpleNamespace

    ui = footfall.addon.ui
    obj = walker.armature
    context = SimpleNamespace(active_object=obj, scene=bpy.context.scene)
    for state in ("empty", "steps", "baked", "problems", "overlay", "edited legs"):
        if state == "steps":
            bpy.ops.footfall.detect_steps()
        elif state == "baked":
            obj.footfall.terrain = walker.terrain
            bpy.ops.footfall.accept_steps()
            assert bpy.ops.footfall.bake() == {'FINISHED'}
            assert ("label", "Steps are ready to bake") in _draw(ui.FOOTFALL_PT_problems, context)
            bpy.ops.footfall.detect_steps(replace_all=True)  # suggestions again, on the source
        elif state == "problems":
            _at(40)
            bpy.ops.footfall.mark_plant(side='L')
        elif state == "overlay":
            obj.footfall.show_overlay = True
        elif state == "edited legs":
            bpy.ops.footfall.store_legs()
        for panel in ui.classes:
            if issubclass(panel, bpy.types.Panel):
                assert panel.poll(context)
                _draw(panel, context)
    assert any(text.startswith("Last bake") for kind, text in _draw(ui.FOOTFALL_PT_main, context)
               if kind == "label")
    steps = _draw(ui.FOOTFALL_PT_steps, context)
    assert ("list", "foot.L") in steps and ("operator", "footfall.accept_steps") in steps
    marks = [call for call in steps if call[0] == "operator" and call[1].startswith("footfall.mark_")]
    events = ("strike", "plant", "roll", "lift")
    assert marks == [("operator", f"footfall.mark_{event}") for event in events] * 2  # per foot
    problems = _draw(ui.FOOTFALL_PT_problems, context)
    assert ("operator", "footfall.fix_step") in problems
    menu = panel_layout.draw(ui.FOOTFALL_MT_steps, context)
    texts = [button.text for button in menu.buttons]
    for event in events:
        assert ("operator", f"footfall.mark_{event}") in menu.calls
        assert f"Mark {event.title()} (Left)" in texts and f"Jump to Next {event.title()}" in texts
    action = obj.animation_data.action
    for index, item in enumerate(action.footfall.steps):
        row = panel_layout.RecordingLayout()
        ui.FOOTFALL_UL_steps.draw_item(
            None, context, row, action.footfall, item, 0, item, "selected", index,
        )
        shown = [name for kind, name in row.calls if kind == "prop"]
        expected = (["strike"] * item.has_strike + ["plant"] + ["roll"] * item.has_roll
                    + ["lift"] * (item.lift != item.plant))
        assert shown == expected, (item.foot, item.plant)
    assert any(item.has_strike for item in action.footfall.steps)  # detected: shown in the list
    assert any(item.has_roll for item in action.footfall.steps)
    assert len(obj.footfall.legs) == 2
    assert bpy.ops.footfall.clear_legs() == {'FINISHED'}  # back to finding them by name
    assert len(obj.footfall.legs) == 0


def test_the_animators_own_markers_are_never_touched(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=2)
    action = scene.armature.animation_data.action
    for name, frame in (("Box lift 1", 5), ("contact plant 2", 9), ("heel plant 1", 12)):
        action.pose_markers.new(name).frame = frame
    footfall.addon.step_storage.write_steps(action, footfall.addon.core.steps.from_pairs(scene.steps))
    footfall.addon.markers.sync(action)
    names = {m.name for m in action.pose_markers}
    assert {"Box lift 1", "contact plant 2", "heel plant 1"} <= names
    assert "foot.L plant 1" in names
    assert {s.foot for s in action.footfall.steps} == {"foot.L", "foot.R"}
