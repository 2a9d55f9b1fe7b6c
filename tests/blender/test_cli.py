"""``blender --background --command footfall``: the same execute(argv) the demo calls."""

import hashlib
import importlib.util
import json
import math
import re

import pytest

from harness import bpy


@pytest.fixture
def input_blend(tmp_path, empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs", cycles=3)
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(scene.armature.animation_data.action, steps)
    scene.armature.footfall.terrain = scene.terrain
    path = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_bake_writes_the_baked_file_and_report(footfall, input_blend, tmp_path, capsys):
    before = _digest(input_blend)
    out, report = tmp_path / "baked" / "shot.blend", tmp_path / "report.json"
    code = footfall.operators.cli.execute(
        ["bake", str(input_blend), "--output", str(out), "--report", str(report)]
    )
    assert code == 0, capsys.readouterr().err
    assert _digest(input_blend) == before
    data = json.loads(report.read_text())
    assert data["action"] == "Walk.footfall" and data["source_action"] == "Walk"
    assert set(data["legs"]) == {"foot.L", "foot.R"}
    assert all(leg["plant_error_mm"]["max"] < 5 for leg in data["legs"].values())
    assert not list(out.parent.glob(".*")), "temporary files left behind"
    bpy.ops.wm.open_mainfile(filepath=str(out))
    walker = bpy.data.objects["Walker"]
    assert walker.animation_data.action.name == "Walk.footfall"
    assert bpy.data.actions["Walk"].use_fake_user


def test_steps_json_and_frames_override_the_file(footfall, input_blend, tmp_path, capsys):
    steps = tmp_path / "steps.json"
    bpy.ops.wm.open_mainfile(filepath=str(input_blend))
    bpy.context.view_layer.objects.active = bpy.data.objects["Walker"]
    assert bpy.ops.footfall.export_steps(filepath=str(steps)) == {'FINISHED'}
    document = json.loads(steps.read_text())
    assert document["format"] == "footfall.steps" and document["version"] == 1
    # Keep only the first step of each foot: the override must be what is baked.
    for foot in document["feet"]:
        document["feet"][foot] = document["feet"][foot][:1]
    steps.write_text(json.dumps(document))
    report = tmp_path / "report.json"
    code = footfall.operators.cli.execute([
        "bake", str(input_blend), "--output", str(tmp_path / "out.blend"), "--steps", str(steps),
        "--frames", "2:30", "--report", str(report),
    ])
    assert code == 0, capsys.readouterr().err
    data = json.loads(report.read_text())
    assert data["frames"] == [2, 30]
    first = {foot: steps_[0] for foot, steps_ in document["feet"].items()}
    for foot, leg in data["legs"].items():
        step = first[foot]
        assert leg["planted_frames"] == min(step["lift"], 31) - max(step["plant"], 2)
    # The saved output's step markers are its steps' (linked, so no load handler syncs them).
    with bpy.data.libraries.load(str(tmp_path / "out.blend"), link=True) as (_, linked):
        linked.actions = ["Walk.footfall"]
    baked = linked.actions[0]
    wanted = footfall.addon.markers.expected_markers(footfall.addon.step_storage.stored_steps(baked))
    assert len(baked.footfall.steps) == 2
    assert sorted((m.name, m.frame) for m in baked.pose_markers) == sorted(wanted)


def test_help_exits_zero(footfall, capsys):
    assert footfall.operators.cli.execute(["bake", "--help"]) == 0
    assert "--output" in capsys.readouterr().out


# --- The other commands and the bake settings ---------------------------------------------

@pytest.mark.parametrize("command", ["bake", "batch", "validate", "detect-steps", "report"])
def test_every_command_has_help(footfall, capsys, command):
    assert footfall.operators.cli.execute([command, "--help"]) == 0
    assert "usage:" in capsys.readouterr().out


def test_bake_settings_are_options_set_on_the_output_only(footfall, input_blend, tmp_path, capsys):
    before = _digest(input_blend)
    out = tmp_path / "out.blend"
    code = footfall.operators.cli.execute([
        "bake", str(input_blend), "--output", str(out),
        "--tilt-limit", "12.5", "--max-iterations", "5", "--swing-clearance", "0.02",
    ])
    assert code == 0, capsys.readouterr().err
    assert _digest(input_blend) == before
    bpy.ops.wm.open_mainfile(filepath=str(out))
    settings = bpy.data.objects["Walker"].footfall
    assert settings.tilt_limit == pytest.approx(math.radians(12.5))
    assert settings.max_iterations == 5 and settings.swing_clearance == pytest.approx(0.02)
    assert settings.blend_time == pytest.approx(0.12), "a setting not given keeps its value"


@pytest.mark.parametrize("command", ["bake", "batch", "validate"])
def test_every_panel_setting_is_an_option(footfall, capsys, command):
    """The options follow the settings: one added to the panel is an option too."""
    assert footfall.operators.cli.execute([command, "--help"]) == 0
    shown = capsys.readouterr().out
    settings = footfall.addon.properties.FOOTFALL_PG_settings.bl_rna.properties
    names = {p.identifier for p in settings if p.type in {'FLOAT', 'INT'}}
    assert len(names) >= 16 and all(f"--{n.replace('_', '-')} " in shown for n in names), shown
    assert "--show-overlay" not in shown and "--last-report" not in shown


def test_validate_says_which_files_would_bake_and_saves_nothing(
    footfall, input_blend, tmp_path, capsys
):
    bpy.ops.wm.open_mainfile(filepath=str(input_blend))
    bpy.data.objects["Walker"].footfall.terrain = None
    no_terrain = tmp_path / "no_terrain.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(no_terrain))
    before = {p: _digest(p) for p in (input_blend, no_terrain)}
    report = tmp_path / "validate.json"
    code = footfall.operators.cli.execute(
        ["validate", str(input_blend), str(no_terrain), "--report", str(report)]
    )
    out, err = capsys.readouterr()
    assert code == 1
    assert f"footfall: ok: {input_blend}: armature 'Walker', legs foot.L, foot.R, terrain 'Terrain'" in out
    assert err.splitlines() == [f"footfall: error: {no_terrain}: No terrain set for 'Walker': pick "
                                "the collection of ground meshes in the Footfall panel"]
    files = json.loads(report.read_text())["files"]
    assert [f["status"] for f in files] == ["ok", "failed"] and files[0]["report"]["legs"]
    assert {p: _digest(p) for p in before} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["no_terrain.blend", "shot.blend", "validate.json"]


def test_report_measures_a_baked_file_as_the_bake_did(footfall, input_blend, tmp_path, capsys):
    """One schema: the same keys in both reports, what the file cannot tell null and named."""
    baked, bake_report, measured = tmp_path / "baked.blend", tmp_path / "bake.json", tmp_path / "m.json"
    assert footfall.operators.cli.execute(
        ["bake", str(input_blend), "--output", str(baked), "--report", str(bake_report)]
    ) == 0
    before = _digest(baked)
    code = footfall.operators.cli.execute(["report", str(baked), "--report", str(measured)])
    assert code == 0, capsys.readouterr().err
    assert _digest(baked) == before
    expected, data = json.loads(bake_report.read_text()), json.loads(measured.read_text())
    assert (data["format"], data["version"], data["measured"]) == ("footfall.report", 1, "file")
    assert (expected["format"], expected["version"], expected["measured"]) == ("footfall.report", 1, "bake")
    assert list(data) == list(expected), "the same keys, in the same order"
    assert expected["not_measured"] == []
    assert data["action"] == "Walk.footfall" and data["source_action"] == "Walk"
    assert data["frames"] == expected["frames"] and set(data["legs"]) == set(expected["legs"])
    unknown = set(data["not_measured"])
    assert {"legs.unreachable_frames", "pelvis.drop_max_m", "pelvis.drop_beyond_needed_max_m"} <= unknown
    for foot, leg in data["legs"].items():
        assert list(leg) == list(expected["legs"][foot]), foot
        for key, value in leg.items():
            if f"legs.{key}" in unknown:
                assert value is None, (foot, key)
            else:
                assert value == pytest.approx(expected["legs"][foot][key], abs=0.02), (foot, key)
    for key, value in data["pelvis"].items():
        if f"pelvis.{key}" in unknown:
            assert value is None, key
        else:
            assert value == pytest.approx(expected["pelvis"][key], abs=0.002), key
    # The pelvis' height change is the body's carry less the drop (which is never negative).
    pelvis = expected["pelvis"]
    assert pelvis["lift_max_m"] <= pelvis["body_offset_max_m"] + 1e-4
    assert pelvis["lift_min_m"] >= pelvis["body_offset_min_m"] - pelvis["drop_max_m"] - 1e-4


def test_report_states_each_threshold_beside_its_count(footfall, input_blend, tmp_path, capsys):
    report = tmp_path / "bake.json"
    assert footfall.operators.cli.execute([
        "bake", str(input_blend), "--output", str(tmp_path / "out.blend"), "--report", str(report),
        "--tolerance", "0.0002",
    ]) == 0, capsys.readouterr().err
    text = report.read_text()
    assert not re.search(r"-0(?:\.0+)?(?![.0-9])", text), "a negative zero"
    for leg in json.loads(text)["legs"].values():
        keys = list(leg)
        for count, threshold, value in [
            ("unreachable_frames", "unreachable_frames_farther_than_mm", 0.2),
            ("swing_penetration_frames", "swing_penetration_frames_deeper_than_mm", 0.5),
            ("knee_flip_frames", "knee_flip_frames_bent_more_than_deg", 0.057296),
        ]:
            assert keys[keys.index(count) + 1] == threshold
            assert leg[threshold] == pytest.approx(value)
        deepest_counts = leg["swing_penetration_mm_max"] > leg["swing_penetration_frames_deeper_than_mm"]
        assert deepest_counts == (leg["swing_penetration_frames"] > 0)


def test_report_of_a_file_that_is_not_baked_says_so(footfall, input_blend, capsys):
    assert footfall.operators.cli.execute(["report", str(input_blend)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == ["footfall: error: Action 'Walk' of 'Walker' is not a Footfall bake: bake it "
                   "first, or assign its '.footfall' action"]


def test_detect_steps_writes_steps_that_bake(footfall, input_blend, tmp_path, capsys):
    if importlib.util.find_spec(footfall.__name__ + ".addon.detection") is None:
        pytest.skip("addon/detection.py (suggest_steps) is not in this tree yet")
    steps = tmp_path / "steps.json"
    code = footfall.operators.cli.execute(["detect-steps", str(input_blend), "--output", str(steps)])
    assert code == 0, capsys.readouterr().err
    suggested = footfall.addon.core.steps.from_json_text(steps.read_text())
    assert set(suggested) == {"foot.L", "foot.R"} and all(suggested.values())
    code = footfall.operators.cli.execute(
        ["bake", str(input_blend), "--output", str(tmp_path / "out.blend"), "--steps", str(steps)]
    )
    assert code == 0, capsys.readouterr().err
