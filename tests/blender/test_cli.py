"""``blender --background --command footfall``: the same execute(argv) the demo calls."""

import hashlib
import json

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


@pytest.mark.parametrize(
    "argv, code, message",
    [
        ([], 2, "required: COMMAND"),
        (["frobnicate"], 2, "invalid choice: 'frobnicate'"),
        (["bake"], 2, "required: INPUT.blend, --output"),
        (["bake", "{input}"], 2, "required: --output"),
        (["bake", "{input}", "--output", "{out}", "--frames", "1-20"], 2, "is not START:END"),
        (["bake", "{missing}", "--output", "{out}"], 1, "does not exist"),
        (["bake", "{input}", "--output", "{input}"], 1, "must not be the input"),
        (["bake", "{input}", "--output", "{out}", "--armature", "Nobody"], 1, "No object named 'Nobody'"),
        (["bake", "{input}", "--output", "{out}", "--terrain", "Moon"], 1, "No collection named 'Moon'"),
        (["bake", "{input}", "--output", "{out}", "--steps", "{bad_steps}"], 1, "not valid JSON"),
        (["bake", "{input}", "--output", "{out}", "--frames", "1:9999"], 1, "outside action 'Walk'"),
    ],
    ids=["nothing", "unknown-command", "bake-alone", "no-output", "bad-frames", "missing-input",
         "output-is-input", "unknown-armature", "unknown-terrain", "malformed-steps", "frames-outside"],
)
def test_wrong_arguments_fail_with_one_line_and_write_nothing(
    footfall, input_blend, tmp_path, capsys, argv, code, message
):
    bad_steps = tmp_path / "bad.json"
    bad_steps.write_text('{"format": "footfall.steps", "version": 1, "feet": {')
    names = {"input": input_blend, "out": tmp_path / "out.blend", "missing": tmp_path / "nope.blend",
             "bad_steps": bad_steps}
    before = _digest(input_blend)
    assert footfall.operators.cli.execute([a.format(**names) for a in argv]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("footfall: error: ") and message in err[0], err
    assert not (tmp_path / "out.blend").exists()
    assert _digest(input_blend) == before


def test_help_exits_zero(footfall, capsys):
    assert footfall.operators.cli.execute(["bake", "--help"]) == 0
    assert "--output" in capsys.readouterr().out
