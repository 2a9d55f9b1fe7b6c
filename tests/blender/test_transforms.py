"""The same bake under a moved, turned, scaled or mirrored character and terrain gives the
same result in world space (the ozz-animation way)."""

import math

import numpy as np
import pytest
from mathutils import Matrix

from harness import bpy, sole_points_local, sole_world, world_matrices

BONES = ("thigh.L", "shin.L", "foot.L", "toe.L", "thigh.R", "shin.R", "foot.R", "toe.R", "hips")
TRANSFORMS = {
    "turned": Matrix.Translation((3.0, -1.0, 0.5)) @ Matrix.Rotation(math.radians(90), 4, "Z"),
    "scaled": Matrix.Scale(1.5, 4),
    "mirrored": Matrix.Diagonal((-1.0, 1.0, 1.0, 1.0)),
    "all": Matrix.Translation((-2.0, 4.0, -0.3)) @ Matrix.Rotation(math.radians(-35), 4, "Z")
    @ Matrix.Scale(0.8, 4) @ Matrix.Diagonal((-1.0, 1.0, 1.0, 1.0)),
}


def _bake(footfall, walk_scene_module, transform=None):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = walk_scene_module.build_walk_scene("stairs", cycles=4)
    obj = scene.armature
    footfall.addon.step_storage.write_steps(
        obj.animation_data.action, footfall.addon.core.steps.from_pairs(scene.steps)
    )
    obj.footfall.terrain = scene.terrain
    scale = 1.0
    if transform is not None:
        for moved in [obj, *scene.terrain.all_objects]:
            moved.matrix_world = transform @ moved.matrix_world
        scale = abs(transform.to_scale().x)
        # Lengths in the settings are world lengths: scale them with the world.
        obj.footfall.swing_clearance *= scale
        obj.footfall.trace_above *= scale
        obj.footfall.trace_below *= scale
        obj.footfall.tolerance *= scale
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    matrices = world_matrices(obj, BONES, frames)
    soles = [sole_world(matrices, sole_points_local(obj, f"foot.{s}", f"toe.{s}")) for s in "LR"]
    joints = np.stack([matrices[b][:, :3, 3] for b in BONES], axis=1)
    return np.concatenate([joints, *soles], axis=1)


@pytest.fixture(scope="module")
def baseline(footfall, walk_scene_module):
    return _bake(footfall, walk_scene_module)


@pytest.mark.parametrize("name", sorted(TRANSFORMS))
def test_world_result_follows_the_transform(footfall, walk_scene_module, baseline, name):
    transform = TRANSFORMS[name]
    points = _bake(footfall, walk_scene_module, transform)
    matrix = np.array(transform)
    expected = baseline @ matrix[:3, :3].T + matrix[:3, 3]
    scale = abs(np.linalg.det(matrix[:3, :3])) ** (1 / 3)
    assert np.abs(points - expected).max() <= 0.001 * scale, np.abs(points - expected).max()
