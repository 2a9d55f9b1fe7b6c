"""Key reduction (issue 20): with a Key Tolerance, each baked channel keeps only the keys it
needs; the legs stay within the tolerance of the bake keyed on every frame.

Each case bakes the same scene twice, keyed on every frame and reduced, and compares them
as Blender evaluates them (``frame_set``, the pose bones' matrices): every leg joint and sole
point on every frame, and ``footfall report``'s planted, sliding and penetration figures on
the saved files.
"""

import json

import numpy as np
import pytest

from harness import action_digest, bpy, world_matrices
from test_real_characters import (  # noqa: F401  (importers: the fixture)
    BVH_CLIPS, _import_bvh, _stairs, importers,
)
from test_rigify_bake import FRAMES as RIGIFY_FRAMES, walking_rig

TOLERANCE = 5e-4  # 0.5 mm, the issue's
# Blender evaluates keys in single precision: a few micrometres at a few metres from the origin.
SINGLE = 2e-6
# The report's figures of the reduced file against the per-frame file.
REPORT_AGREEMENT_MM = 0.1


def _leg_points(footfall, obj, frames):
    """Per foot, world (N, P, 3): the heads of the leg's bones (hip, knee, ankle, ball), then
    its footprint (the sole points Footfall stands it on), as Blender evaluates the assigned
    action."""
    rest = footfall.addon.subject.Subject(bpy.context.scene, obj).rig
    bones = sorted({name for leg in rest.legs for name in leg.bones})
    matrices = world_matrices(obj, bones, frames)
    out = {}
    for leg in rest.legs:
        joints = np.stack([matrices[name][:, :3, 3] for name in leg.bones], axis=1)
        sole = np.stack([(matrices[p.bone] @ p.local)[:, :3] for p in leg.sole], axis=1)
        out[leg.foot] = np.concatenate([joints, sole], axis=1)
    return out, {leg.foot: len(leg.bones) for leg in rest.legs}


def _stairs_walk(footfall, walk_scene_module, cycles):
    """The sample walk over the stairs, annotated, its armature active."""
    scene = walk_scene_module.build_walk_scene("stairs", cycles=cycles)
    obj = scene.armature
    footfall.addon.step_storage.write_steps(
        obj.animation_data.action, footfall.addon.core.steps.from_pairs(scene.steps)
    )
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    return scene, obj


def _planted(steps, foot, frames):
    return np.any([(frames >= plant) & (frames < lift) for plant, lift in steps[foot]], axis=0)


def _baked_fcurves(footfall, obj):
    """The F-curves a bake keys: the rotations of each leg's thigh, shin, foot and toe, and
    the pelvis location."""
    rig = footfall.addon.rig
    legs = rig.find_legs(obj.data, obj)
    turned = {
        f'pose.bones["{name}"]' for leg in legs for name in (leg.thigh, leg.shin, leg.foot, leg.toe) if name
    }
    moved = f'pose.bones["{rig.pelvis_of(obj.data, legs)}"].location'
    compat = footfall.addon.compat
    return [
        f for f in compat.action_fcurves(obj.animation_data.action, compat.assigned_slot(obj))
        if f.data_path == moved or f.data_path.rpartition(".")[0] in turned
        and f.data_path.endswith(("rotation_quaternion", "rotation_euler"))
    ]


def _keys_of(fcurves):
    """Every key of ``fcurves`` as plain data: (frame, handles and interpolation)."""
    return [
        [(tuple(p.co), tuple(p.handle_left), tuple(p.handle_right), p.handle_left_type,
          p.handle_right_type, p.interpolation) for p in fcurve.keyframe_points]
        for fcurve in fcurves
    ]


def _report(footfall, path, frames, tmp_path, capsys):
    """``footfall report`` of the saved file, over the baked frames."""
    out = tmp_path / (path.stem + "_report.json")
    code = footfall.operators.cli.execute(
        ["report", str(path), "--report", str(out), f"--frames={frames[0]}:{frames[-1]}"]
    )
    assert code == 0, capsys.readouterr().err
    return json.loads(out.read_text())


def _bake_twice(footfall, obj, steps, frames, tmp_path, capsys, tolerance=TOLERANCE):
    """Bake ``obj`` keyed on every frame and reduced; save both; return the reports, the leg
    points of each as Blender evaluates them, and the reduced bake's own report."""
    start, end = int(frames[0]), int(frames[-1])
    bpy.context.view_layer.objects.active = obj
    source = obj.animation_data.action
    untouched = action_digest(source)
    assert bpy.ops.footfall.bake(frame_start=start, frame_end=end) == {'FINISHED'}
    per_frame, joints = _leg_points(footfall, obj, frames)
    files = {"per_frame": tmp_path / "per_frame.blend", "reduced": tmp_path / "reduced.blend"}
    bpy.ops.wm.save_as_mainfile(filepath=str(files["per_frame"]), copy=True)
    assert bpy.ops.footfall.bake(frame_start=start, frame_end=end, key_tolerance=tolerance) == {'FINISHED'}
    bake_report = json.loads(obj.footfall.last_report)
    assert action_digest(source) == untouched  # the animator's action, as it was
    reduced, _ = _leg_points(footfall, obj, frames)
    fcurves = _keys_of(_baked_fcurves(footfall, obj))
    bpy.ops.wm.save_as_mainfile(filepath=str(files["reduced"]), copy=True)
    reports = {name: _report(footfall, path, frames, tmp_path, capsys) for name, path in files.items()}
    return per_frame, reduced, joints, bake_report, reports, fcurves


def _check(name, per_frame, reduced, joints, steps, frames, bake_report, reports, tolerance=TOLERANCE):
    keys = bake_report["keys"]
    worst = 0.0
    for foot in per_frame:
        off = np.linalg.norm(reduced[foot] - per_frame[foot], axis=-1)
        worst = max(worst, float(off.max()))
        planted = _planted(steps, foot, frames)
        foot_points = slice(joints[foot] - 2, None)  # the ankle, the ball and the sole
        print(f"{name} {foot}: largest deviation {off.max() * 1000:.3f} mm, planted foot "
              f"{off[planted][:, foot_points].max() * 1000:.4f} mm")
        assert off.max() <= tolerance + SINGLE, (name, foot)
        assert off[planted][:, foot_points].max() <= 5e-5 + SINGLE, (name, foot)
    print(f"{name}: keys {keys['before']} -> {keys['after']} ({keys['before'] / keys['after']:.2f}x), "
          f"bake report deviation {keys['deviation_mm_max']} mm")
    assert keys["tolerance_mm"] == pytest.approx(tolerance * 1000)
    assert keys["after"] < keys["before"]
    assert keys["deviation_mm_max"] == pytest.approx(worst * 1000, abs=0.01)
    # The saved files' own count of their keys: the bake's.
    assert reports["reduced"]["keys"]["before"] == reports["per_frame"]["keys"]["before"] == keys["before"]
    assert reports["reduced"]["keys"]["after"] == keys["after"]
    assert reports["per_frame"]["keys"]["after"] == keys["before"]
    assert {"keys.tolerance_mm", "keys.deviation_mm_max"} <= set(reports["reduced"]["not_measured"])
    for foot, leg in reports["per_frame"]["legs"].items():
        other = reports["reduced"]["legs"][foot]
        pairs = {
            "planted error max": (leg["plant_error_mm"]["max"], other["plant_error_mm"]["max"]),
            "planted error mean": (leg["plant_error_mm"]["mean"], other["plant_error_mm"]["mean"]),
            "slide": (leg["slide_mm_per_frame_max"], other["slide_mm_per_frame_max"]),
            "penetration": (leg["swing_penetration_mm_max"], other["swing_penetration_mm_max"]),
        }
        print(f"{name} {foot} report, per-frame / reduced: {pairs}")
        for what, (a, b) in pairs.items():
            assert abs(a - b) <= REPORT_AGREEMENT_MM, (name, foot, what)
        assert leg["swing_penetration_frames"] == other["swing_penetration_frames"], (name, foot)


def _check_keys_are_blenders_own(fcurves, frames):
    """The keys on the baked ``frames``: Bezier keys with aligned handles, which Blender kept
    as written: on one line through the key, a third of the way to each neighbour."""
    for points in fcurves:
        points = [point for point in points if frames[0] <= point[0][0] <= frames[-1]]
        frames_keyed = [co[0] for co, *_ in points]
        for index, (co, left, right, left_type, right_type, interpolation) in enumerate(points):
            assert interpolation == 'BEZIER' and left_type == right_type == 'ALIGNED'
            into, out = np.subtract(co, left), np.subtract(right, co)
            slope_in, slope_out = into[1] / into[0], out[1] / out[0]
            assert abs(slope_in - slope_out) <= 1e-4 * max(1.0, abs(slope_out))
            if 0 < index < len(points) - 1:
                assert into[0] == pytest.approx((co[0] - frames_keyed[index - 1]) / 3, abs=1e-4)
                assert out[0] == pytest.approx((frames_keyed[index + 1] - co[0]) / 3, abs=1e-4)


def test_stairs_walk_reduced_at_half_a_millimetre(footfall, empty_file, walk_scene_module, tmp_path, capsys):
    scene, obj = _stairs_walk(footfall, walk_scene_module, 4)
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    results = _bake_twice(footfall, obj, scene.steps, frames, tmp_path, capsys)
    _check("stairs", *results[:3], scene.steps, frames, *results[3:5])
    _check_keys_are_blenders_own(results[5], frames)


@pytest.mark.parametrize("name", ["walk", "run"])
def test_motion_capture_reduced_at_half_a_millimetre(footfall, name, tmp_path, capsys):
    clip = BVH_CLIPS[name]
    obj = _import_bvh(clip.file)
    if clip.walk_speed is not None:
        obj.footfall.walk_speed = clip.walk_speed
        obj.footfall.run_speed = clip.walk_speed + 2.0
    obj.footfall.terrain = _stairs(clip.path_x, clip.risers)
    footfall.addon.step_storage.write_steps(
        obj.animation_data.action, footfall.addon.core.steps.from_pairs(clip.steps)
    )
    frames = np.arange(clip.frames[0], clip.frames[1] + 1)
    results = _bake_twice(footfall, obj, clip.steps, frames, tmp_path, capsys)
    _check(name, *results[:3], clip.steps, frames, *results[3:5])
    _check_keys_are_blenders_own(results[5], frames)


def test_no_tolerance_keys_every_frame_as_blender_places_them(footfall, empty_file, walk_scene_module):
    scene, obj = _stairs_walk(footfall, walk_scene_module, 2)
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    assert obj.footfall.key_tolerance == 0.0
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    keys = json.loads(obj.footfall.last_report)["keys"]
    fcurves = _baked_fcurves(footfall, obj)
    assert keys == {
        "tolerance_mm": 0.0, "before": len(fcurves) * len(frames), "after": len(fcurves) * len(frames),
        "deviation_mm_max": 0.0, "per_frame_because": None,
    }
    for fcurve in fcurves:
        co = np.empty(2 * len(fcurve.keyframe_points))
        fcurve.keyframe_points.foreach_get("co", co)
        np.testing.assert_array_equal(co[0::2], frames)
        assert {p.handle_left_type for p in fcurve.keyframe_points} == {'AUTO_CLAMPED'}


def test_the_armature_setting_and_the_operator_option(footfall, empty_file, walk_scene_module):
    scene, obj = _stairs_walk(footfall, walk_scene_module, 2)
    obj.footfall.key_tolerance = 0.002
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    report = json.loads(obj.footfall.last_report)["keys"]
    assert report["tolerance_mm"] == pytest.approx(2.0) and report["after"] < report["before"]
    # The operator's option, where given, instead of the setting: 0 keys every frame.
    assert bpy.ops.footfall.bake(key_tolerance=0.0) == {'FINISHED'}
    report = json.loads(obj.footfall.last_report)["keys"]
    assert report["tolerance_mm"] == 0.0 and report["after"] == report["before"]
    assert obj.footfall.key_tolerance == pytest.approx(0.002)


def test_part_of_a_clip_reduced_keeps_the_keys_outside(footfall, empty_file, walk_scene_module):
    scene, obj = _stairs_walk(footfall, walk_scene_module, 3)
    first, last = 20, 50
    assert bpy.ops.footfall.bake(frame_start=first, frame_end=last) == {'FINISHED'}
    inside = np.arange(first, last + 1)
    per_frame, _ = _leg_points(footfall, obj, np.arange(1, 74))
    assert bpy.ops.footfall.bake(frame_start=first, frame_end=last, key_tolerance=TOLERANCE) == {'FINISHED'}
    reduced, _ = _leg_points(footfall, obj, np.arange(1, 74))
    for foot in per_frame:
        off = np.linalg.norm(reduced[foot] - per_frame[foot], axis=-1)
        assert off[inside - 1].max() <= TOLERANCE + SINGLE
        # Outside the baked frames, the source's own keys, untouched.
        assert off[: first - 2].max() <= SINGLE and off[last + 1:].max() <= SINGLE
    for fcurve in _baked_fcurves(footfall, obj):
        co = np.empty(2 * len(fcurve.keyframe_points))
        fcurve.keyframe_points.foreach_get("co", co)
        keyed = co[0::2]
        assert set(range(1, first)) <= set(keyed) and set(range(last + 1, 74)) <= set(keyed)


def test_command_line_takes_the_tolerance_in_millimetres(footfall, empty_file, walk_scene_module, tmp_path, capsys):
    _stairs_walk(footfall, walk_scene_module, 2)
    shot = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(shot))
    cli = footfall.operators.cli
    assert cli.execute(["bake", "--help"]) == 0
    assert "--key-tolerance MM" in capsys.readouterr().out
    assert cli.execute(["bake", str(shot), "--output", str(tmp_path / "x.blend"), "--key-tolerance", "-1"]) == 2
    assert "outside the setting's range" in capsys.readouterr().err
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    assert cli.execute(["bake", str(shot), "--output", str(out), "--report", str(report),
                        "--key-tolerance", "0.5"]) == 0
    keys = json.loads(report.read_text())["keys"]
    assert keys["tolerance_mm"] == pytest.approx(0.5) and keys["after"] < keys["before"]
    assert "keys" in capsys.readouterr().out  # the summary line says how many
    bpy.ops.wm.open_mainfile(filepath=str(out))
    assert bpy.data.objects["Walker"].footfall.key_tolerance == pytest.approx(0.0005)


def test_a_generated_rigify_rig_is_keyed_on_every_frame_and_says_why(footfall, rigify_file):
    walking_rig(footfall, rigify_file)
    assert bpy.ops.footfall.bake(
        frame_start=int(RIGIFY_FRAMES[0]), frame_end=int(RIGIFY_FRAMES[-1]), key_tolerance=TOLERANCE
    ) == {'FINISHED'}
    keys = json.loads(bpy.context.active_object.footfall.last_report)["keys"]
    assert keys["after"] == keys["before"] and keys["deviation_mm_max"] == 0.0
    assert "Rigify" in keys["per_frame_because"]
