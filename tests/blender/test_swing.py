"""The dynamic case, measured on five terrains: swings clear the ground and land where
predicted, plants stay put, and nothing jumps."""

import numpy as np
import pytest

from harness import bpy, ground_height, knee_bends, sole_points_local, sole_world, world_matrices

LEGS = (("thigh.L", "shin.L", "foot.L", "toe.L"), ("thigh.R", "shin.R", "foot.R", "toe.R"))
TERRAINS = {  # kind: build options
    "stairs": {},
    "stairs_updown": {},
    "slope": {},
    "rubble": {},
    "heightfield": {},
}


def _dense(sole):
    """Sole points plus the midpoints between them: heel to toe tip every few centimetres."""
    middle = 0.5 * (sole[:, 1:] + sole[:, :-1])
    return np.concatenate([sole, middle], axis=1)


def _closest(heights):
    lowest = np.min(np.where(np.isnan(heights), np.inf, heights), axis=1)
    return np.where(np.isfinite(lowest), lowest, np.nan)


def _measure(scene, frames):
    obj = scene.armature
    bones = [b for leg in LEGS for b in leg] + ["hips"]
    matrices = world_matrices(obj, bones, frames)
    terrain = set(scene.terrain.all_objects)
    out = {"hips": matrices["hips"][:, :3, 3], "legs": {}}
    for _, _, foot, toe in LEGS:
        sole = _dense(sole_world(matrices, sole_points_local(obj, foot, toe)))
        ground = ground_height(sole, terrain)
        out["legs"][foot] = {
            "sole": sole,
            # Closest point to the ground; NaN where no point has terrain under it.
            "clearance": _closest(sole[..., 2] - ground),
            "ankle": matrices[foot][:, :3, 3],
            "matrices": matrices,
        }
    return out


@pytest.fixture(scope="module", params=sorted(TERRAINS))
def swing_bake(request, footfall, walk_scene_module):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = walk_scene_module.build_walk_scene(request.param, **TERRAINS[request.param])
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(scene.armature.animation_data.action, steps)
    scene.armature.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = scene.armature
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    before = _measure(scene, frames)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    after = _measure(scene, frames)
    import json

    report = json.loads(scene.armature.footfall.last_report)
    planted = {
        foot: np.any([(frames >= s.plant) & (frames < s.lift) for s in foot_steps], axis=0)
        for foot, foot_steps in steps.items()
    }
    return request.param, frames, steps, planted, before, after, report


def test_swinging_feet_never_inside_the_terrain(swing_bake):
    kind, frames, _, planted, _, after, report = swing_bake
    for foot, leg in after["legs"].items():
        swing = ~planted[foot]
        depth = -np.nanmin(leg["clearance"][swing])
        assert depth <= 0.005, f"{kind} {foot}: sole {depth * 1000:.1f} mm inside at frame {frames[swing][np.nanargmin(leg['clearance'][swing])]}"
        assert report["legs"][foot]["swing_penetration_mm_max"] <= 5.0


def test_feet_land_on_the_predicted_spot(swing_bake):
    kind, frames, steps, _, before, after, report = swing_bake
    for foot, foot_steps in steps.items():
        plants = [s.plant - frames[0] for s in foot_steps if frames[0] <= s.plant <= frames[-1]]
        predicted = before["legs"][foot]["ankle"][plants, :2]
        landed = after["legs"][foot]["ankle"][plants, :2]
        error = np.linalg.norm(landed - predicted, axis=1).max()
        assert error <= 0.01, (kind, foot, error)
        assert report["legs"][foot]["landing_error_mm_max"] <= 10.0


def test_planted_feet_on_the_terrain_and_still(swing_bake):
    kind, _, _, planted, _, after, _ = swing_bake
    for foot, leg in after["legs"].items():
        mask = planted[foot]
        assert np.abs(leg["clearance"][mask]).max() <= 0.005, (kind, foot, np.abs(leg["clearance"][mask]).max())
        both = mask[1:] & mask[:-1]
        slide = np.linalg.norm(np.diff(leg["sole"][:, :, :2], axis=0), axis=2).max(axis=1)[both]
        assert slide.max() < 0.001, (kind, foot, slide.max())


def test_no_jumps_in_feet_knees_or_pelvis(swing_bake):
    kind, _, _, _, before, after, _ = swing_bake
    for thigh, shin, foot, _ in LEGS:
        fk_motion = np.linalg.norm(np.diff(before["legs"][foot]["ankle"], axis=0), axis=1).max()
        motion = np.linalg.norm(np.diff(after["legs"][foot]["ankle"], axis=0), axis=1).max()
        assert motion <= 2 * fk_motion, (kind, foot, motion, fk_motion)
        fk_matrices, matrices = before["legs"][foot]["matrices"], after["legs"][foot]["matrices"]
        hip, knee, ankle = (fk_matrices[b][:, :3, 3] for b in (thigh, shin, foot))
        normal = np.cross(knee - hip, ankle - knee)
        best = np.argmax(np.linalg.norm(normal, axis=1))
        local = np.linalg.solve(fk_matrices[thigh][best, :3, :3], normal[best])
        hinge = fk_matrices[thigh][:, :3, :3] @ local
        hinge /= np.linalg.norm(hinge, axis=1, keepdims=True)
        fk_bend = knee_bends(fk_matrices, thigh, shin, foot, hinge)
        bend = knee_bends(matrices, thigh, shin, foot, hinge)
        assert bend.min() >= -1e-6, (kind, foot, "knee bends backwards")
        assert np.abs(np.diff(bend)).max() <= 2 * np.abs(np.diff(fk_bend)).max(), (kind, foot)
    fk_acceleration = np.abs(np.diff(before["hips"][:, 2], 2)).max()
    acceleration = np.abs(np.diff(after["hips"][:, 2], 2)).max()
    assert acceleration <= 2 * fk_acceleration, (kind, acceleration, fk_acceleration)


def test_turn_mid_swing_changes_the_landing_smoothly(footfall, walk_scene_module):
    """The character turns while a foot is in the air: it lands where the turned FK foot
    plants (the offline bake knows the landing exactly), with no jump on the way."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = walk_scene_module.build_walk_scene("stairs")
    obj = scene.armature
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(obj.animation_data.action, steps)
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    # foot.L swings from frame 32 to 43: turn the whole character 8 degrees during frames 34-40.
    obj.rotation_mode = 'XYZ'
    for frame, angle in ((34, 0.0), (40, np.radians(8.0))):
        obj.rotation_euler = (0.0, 0.0, angle)
        obj.keyframe_insert("rotation_euler", index=2, frame=frame)
    # The turn is an object animation: it stays on the object, the bake keys the bones.
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    before = _measure(scene, frames)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    after = _measure(scene, frames)
    ankle_fk, ankle = before["legs"]["foot.L"]["ankle"], after["legs"]["foot.L"]["ankle"]
    plant = 43 - frames[0]
    assert np.linalg.norm(ankle[plant, :2] - ankle_fk[plant, :2]) <= 0.01
    turned = np.linalg.norm(ankle_fk[plant, :2] - ankle_fk[plant - 12, :2] - [0, -1.2])
    assert turned > 0.05  # the turn really moved the landing
    fk_motion = np.linalg.norm(np.diff(ankle_fk, axis=0), axis=1).max()
    assert np.linalg.norm(np.diff(ankle, axis=0), axis=1).max() <= 2 * fk_motion
    swing = slice(32 - frames[0], 44 - frames[0])
    assert np.nanmin(after["legs"]["foot.L"]["clearance"][swing]) >= -0.005
