"""The trajectory overlay written as curve objects (issue 17): they follow the feet as Blender
evaluates them, render, and go again in one step."""

import numpy as np

from harness import bpy, world_matrices
from test_annotation import baked_stairs  # noqa: F401  (the fixture: the stairs walk, baked)

FRAMES = np.arange(1, 146)
TOLERANCE = 1e-4  # m: 0.1 mm


def _spline_points(curve_object) -> list[np.ndarray]:
    return [np.array([point.co[:3] for point in spline.points]) for spline in curve_object.data.splines]


def _evaluated(footfall, obj, action, bones):
    """World matrices ``{bone: (N, 4, 4)}`` of ``obj`` playing ``action``, frame by frame."""
    compat = footfall.addon.compat
    assigned, slot = obj.animation_data.action, compat.assigned_slot(obj)
    compat.assign_action(obj, action, compat.matching_slot(action, slot))
    try:
        return world_matrices(obj, bones, FRAMES)
    finally:
        compat.assign_action(obj, assigned, slot)


def test_curves_follow_the_evaluated_ankles_and_soles(baked_stairs, footfall):
    scene, source, baked = baked_stairs
    obj = scene.armature
    assert bpy.ops.footfall.add_trajectory_curves() == {'FINISHED'}
    collection = obj.footfall.trajectory_curves
    assert collection.name == "Walker Trajectories" and collection.name in bpy.context.scene.collection.children
    rest = footfall.addon.subject.Subject(bpy.context.scene, obj).rig
    bones = sorted({point.bone for leg in rest.legs for point in leg.sole} | {leg.foot for leg in rest.legs})
    played = {"FK path": _evaluated(footfall, obj, source, bones),
              "baked path": _evaluated(footfall, obj, baked, bones)}
    for leg in rest.legs:
        for name, matrices in played.items():
            curve = collection.objects[f"Walker {leg.foot} {name}"]
            assert np.allclose(np.array(curve.matrix_world), np.eye(4))  # points in world space
            ankle, *sole = _spline_points(curve)
            assert np.abs(ankle - matrices[leg.foot][:, :3, 3]).max() < TOLERANCE, (leg.foot, name)
            assert len(sole) == len(leg.sole)
            for points, point in zip(sole, leg.sole):
                expected = np.einsum("nij,j->ni", matrices[point.bone], point.local)[:, :3]
                assert np.abs(points - expected).max() < TOLERANCE, (leg.foot, name, point.bone)
            assert curve.data.bevel_depth > 0 and curve.data.materials  # it renders
        # Plants: a pin standing on the FK ankle of each plant frame; landings: on the baked
        # ankle there, where the bake placed the plant (as the overlay's test measures them).
        plant_frames = np.array([plant for plant, _ in scene.steps[leg.foot]])
        for name, matrices, tolerance in (("plants", played["FK path"], TOLERANCE),
                                          ("landings", played["baked path"], 0.002)):
            pins = _spline_points(collection.objects[f"Walker {leg.foot} {name}"])
            feet = np.array([pin[0] for pin in pins])
            assert all(len(pin) == 2 and pin[1][2] > pin[0][2] for pin in pins)
            assert np.abs(feet - matrices[leg.foot][plant_frames - 1, :3, 3]).max() < tolerance, name
    assert obj.animation_data.action == baked  # the armature plays what it played


def _datablocks():
    return {kind: sorted(item.name for item in getattr(bpy.data, kind))
            for kind in ("objects", "curves", "materials", "collections")}


def test_curves_are_replaced_and_removed_in_one_step(baked_stairs, footfall):
    scene, _, _ = baked_stairs
    obj = scene.armature
    mine = bpy.data.materials.new("Footfall FK Path")  # the animator's own, of the same name
    before = _datablocks()
    assert not bpy.ops.footfall.remove_trajectory_curves.poll()
    assert bpy.ops.footfall.add_trajectory_curves() == {'FINISHED'}
    first = sorted(o.name for o in obj.footfall.trajectory_curves.objects)
    assert len(first) == 8  # per foot: FK path, baked path, plants, landings
    assert bpy.ops.footfall.add_trajectory_curves() == {'FINISHED'}  # again: replaces
    assert sorted(o.name for o in obj.footfall.trajectory_curves.objects) == first
    assert len([c for c in bpy.data.collections if c.name.startswith("Walker Trajectories")]) == 1
    assert mine.users == 0 and mine.name == "Footfall FK Path"

    assert bpy.ops.footfall.remove_trajectory_curves() == {'FINISHED'}
    assert obj.footfall.trajectory_curves is None
    assert _datablocks() == before


def test_adding_and_removing_are_one_undo_step_each(baked_stairs, footfall):
    before = _datablocks()
    bpy.ops.ed.undo_push(message="start")
    assert bpy.ops.footfall.add_trajectory_curves('EXEC_DEFAULT', True) == {'FINISHED'}
    written = _datablocks()
    assert bpy.ops.footfall.remove_trajectory_curves('EXEC_DEFAULT', True) == {'FINISHED'}
    assert _datablocks() == before
    bpy.ops.ed.undo()
    assert _datablocks() == written
    assert bpy.data.objects["Walker"].footfall.trajectory_curves.name == "Walker Trajectories"
    bpy.ops.ed.undo()
    assert _datablocks() == before
