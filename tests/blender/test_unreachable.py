"""A foot the leg cannot reach: the bake says so, per frame and by how much, rather than
bending the knee past its limit or hiding the miss."""

import bmesh

from harness import annotated_walk, bpy


def _pillar(collection, centre, size, height):
    """A box ``size`` (x, y) wide standing on the floor up to ``height``, in ``collection``."""
    mesh = bpy.data.meshes.new("Pillar")
    box = bmesh.new()
    bmesh.ops.create_cube(box, size=1.0)
    bmesh.ops.scale(box, vec=(size[0], size[1], height), verts=box.verts)
    bmesh.ops.translate(box, vec=(centre[0], centre[1], height / 2), verts=box.verts)
    box.to_mesh(mesh)
    box.free()
    pillar = bpy.data.objects.new("Pillar", mesh)
    collection.objects.link(pillar)
    return pillar


def test_a_plant_out_of_reach_is_reported_per_frame_with_its_miss(empty_file, footfall, walk_scene_module):
    obj = annotated_walk(footfall, walk_scene_module, terrain="flat", cycles=3)
    step = footfall.addon.step_storage.read_steps(obj.animation_data.action)["foot.L"][1]
    bpy.context.scene.frame_set(step.plant)
    ankle = obj.matrix_world @ obj.pose.bones["foot.L"].head
    # 0.62 m high under a hip about 0.9 m up (and within the trace window, 0.6 m over the
    # ankle): the knee would have to bend past its limit to stand on it.
    _pillar(obj.footfall.terrain, (ankle.x, ankle.y - 0.08), (0.3, 0.4), 0.62)
    outcome = footfall.addon.baking.bake(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())
    legs = outcome.report["legs"]
    left = legs["foot.L"]
    assert left["unreachable_frames"] == len(left["unreachable"]) > 0
    frames = [frame for frame, _ in left["unreachable"]]
    assert frames == sorted(set(frames))
    # The swing up onto it: the leg at its knee limit short of the target (the body, carried
    # over the mean of the feet's ground, rises for the plant itself).
    assert set(range(step.contact - 6, step.contact)) & set(frames)
    assert min(miss for _, miss in left["unreachable"]) > left["unreachable_frames_farther_than_mm"]
    assert max(miss for _, miss in left["unreachable"]) > 50.0  # the pillar is well out of reach
    assert legs["foot.R"]["unreachable_frames"] == 0
    assert f"{left['unreachable_frames']} unreachable frames" in outcome.summary()
    assert left["knee_bend_deg"]["max"] == 150.0  # the knee's limit, not past it
