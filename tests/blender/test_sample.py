"""The sample in the extension (issue 17): *Add › Footfall Stairs Sample* builds the character
walking over a terrain, ready to bake, as one undo step, and refuses where it cannot; and the
demo's picture of it, rendered headless, shows the character where the baked feet are."""

from types import SimpleNamespace

import numpy as np
import pytest

import panel_layout
from harness import bpy, file_state, load_tool

TERRAINS = ("STAIRS", "STAIRS_UPDOWN", "SLOPE", "RUBBLE", "HEIGHTFIELD", "FLAT")


def _shoe_bottoms(character, frames):
    """The world positions of the shoes' bottom vertices (the sole's outline) on each frame,
    ``{foot: (N, 6, 3)}``, as Blender evaluates the skinned mesh."""
    groups = {g.index: g.name for g in character.vertex_groups}
    rest = character.data.vertices
    feet = {}
    for vertex in rest:
        bone = groups[vertex.groups[0].group]
        if bone.split(".")[0] in ("foot", "toe"):
            feet.setdefault("foot." + bone.split(".")[1], []).append(vertex.index)
    lowest = {foot: [i for i in indices if rest[i].co.z <= min(rest[j].co.z for j in indices) + 1e-6]
              for foot, indices in feet.items()}
    out = {foot: np.empty((len(frames), len(indices), 3)) for foot, indices in lowest.items()}
    for index, frame in enumerate(frames):
        bpy.context.scene.frame_set(int(frame))
        evaluated = character.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        world = np.array(character.matrix_world)
        for foot, indices in lowest.items():
            co = np.array([tuple(mesh.vertices[i].co) + (1.0,) for i in indices])
            out[foot][index] = (co @ world.T)[:, :3]
        evaluated.to_mesh_clear()
    return out


def test_the_add_menu_offers_the_stairs_sample(empty_file, footfall):
    layout = panel_layout.draw(SimpleNamespace(draw=footfall.addon.ui.add_sample_entry), bpy.context)
    [button] = layout.buttons
    assert (button.idname, button.text, button.properties) == (
        "footfall.add_sample", "Footfall Stairs Sample", {"terrain": 'STAIRS'})
    assert bpy.ops.footfall.add_sample.poll()


@pytest.mark.parametrize("terrain", TERRAINS)
def test_each_sample_is_ready_to_bake_and_bakes(empty_file, footfall, walk_scene_module, terrain):
    assert bpy.ops.footfall.add_sample(terrain=terrain) == {'FINISHED'}
    obj = bpy.context.active_object
    assert obj.name == "Walker" and obj.select_get()
    action = obj.animation_data.action
    steps = footfall.addon.step_storage.read_steps(action)
    expected = walk_scene_module.plan_walk()["steps"]
    # The whole heel-toe cycle, as the walk does it: the heel strikes 2 frames before the
    # plant, rises after the flat frames, and the toe leaves 3 frames later.
    assert {foot: [(s.strike, s.plant, s.roll, s.lift) for s in foot_steps] for foot, foot_steps in steps.items()} == {
        foot: [(plant - 2, plant, heel_off, heel_off + 3) for plant, heel_off in pairs] for foot, pairs in expected.items()
    }
    markers = {m.name: m.frame for m in action.pose_markers}
    assert markers["foot.L plant 1"] == expected["foot.L"][0][0]
    assert obj.footfall.terrain is not None and len(obj.footfall.terrain.objects) >= 1
    assert [m.name for m in footfall.addon.rig.skinned_meshes(obj)] == ["Character"]
    scene = bpy.context.scene
    assert (scene.render.fps, scene.frame_start, scene.frame_end) == (24, 1, 145)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert obj.animation_data.action.name == "Walk.footfall"


def test_the_stairs_samples_shoes_stand_on_the_treads_once_baked(empty_file, footfall, walk_scene_module):
    """The bake takes the shoes' outline as the footprint: on every planted frame the lowest of
    each shoe's bottom vertices is on the tread (the stairs as designed), none below it."""
    bpy.ops.footfall.add_sample(terrain='STAIRS')
    obj = bpy.context.active_object
    frames = np.arange(1, 146)
    before = _shoe_bottoms(bpy.data.objects["Character"], frames)
    bpy.ops.footfall.bake()
    after = _shoe_bottoms(bpy.data.objects["Character"], frames)
    for foot, foot_steps in walk_scene_module.plan_walk()["steps"].items():
        planted = np.zeros(len(frames), bool)
        for plant, lift in foot_steps:
            planted |= (frames >= plant) & (frames < lift)
        for points, tolerance in ((after[foot], 1e-3), (before[foot], None)):
            ground = walk_scene_module.terrain_height("stairs", points[..., 0], points[..., 1])
            clearance = (points[..., 2] - ground)[planted]
            if tolerance is None:  # the walk as animated: sunk up to the landing's height
                assert clearance.min() < -1.0
            else:
                assert np.abs(clearance.min(axis=1)).max() <= tolerance, foot
                assert clearance.min() >= -tolerance, foot
    assert obj.animation_data.action.name == "Walk.footfall"


def test_a_second_walker_is_refused_and_nothing_changes(empty_file, footfall):
    bpy.ops.footfall.add_sample(terrain='FLAT')
    before = (file_state(), sorted(o.name for o in bpy.data.objects), len(bpy.data.meshes))
    with pytest.raises(RuntimeError, match="This file holds a 'Walker' already"):
        bpy.ops.footfall.add_sample(terrain='STAIRS')
    assert (file_state(), sorted(o.name for o in bpy.data.objects), len(bpy.data.meshes)) == before


def test_edit_mode_greys_it_out_and_says_why(empty_file, footfall):
    bpy.ops.mesh.primitive_plane_add()
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        assert not bpy.ops.footfall.add_sample.poll()
        with pytest.raises(RuntimeError, match="Switch to Object Mode first"):
            bpy.ops.footfall.add_sample()
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')


def test_a_build_that_fails_takes_back_everything(empty_file, footfall, monkeypatch):
    """A failure half way (here: the character mesh) leaves the file as it was: no object,
    mesh, armature, action, material or collection added, the scene's frames and rate kept."""
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end, scene.frame_current = 30, 10, 90, 42

    def broken(*args, **kwargs):
        raise ValueError("no character today")

    monkeypatch.setattr(footfall.sample.walk_scene.character_mesh, "add_character", broken)
    kinds = ("objects", "meshes", "armatures", "actions", "materials", "collections")
    before = {kind: sorted(i.name for i in getattr(bpy.data, kind)) for kind in kinds}
    with pytest.raises(RuntimeError, match="could not build the sample, nothing was added: ValueError"):
        bpy.ops.footfall.add_sample(terrain='STAIRS')
    assert {kind: sorted(i.name for i in getattr(bpy.data, kind)) for kind in kinds} == before
    assert (scene.render.fps, scene.frame_start, scene.frame_end, scene.frame_current) == (30, 10, 90, 42)


# --- The demo's picture ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def baked_sample(tmp_path_factory, footfall):
    """The stairs sample as make demo builds and bakes it, saved."""
    path = tmp_path_factory.mktemp("sample") / "stairs_baked.blend"
    load_tool("sample_scene").build("stairs", path)
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def _pixels(path):
    """The PNG's pixels, ``(height, width, 4)`` floats, the top row first."""
    image = bpy.data.images.load(str(path))
    try:
        width, height = image.size
        pixels = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(height, width, 4)[::-1]


def test_the_picture_is_large_and_shows_something(baked_sample, footfall, tmp_path):
    render = load_tool("render")
    path = tmp_path / "stairs_render.png"
    render.render(footfall, baked_sample, path)
    pixels = _pixels(path)[..., :3]
    height, width, _ = pixels.shape
    assert width >= 960 and height >= 540
    background = pixels[0, -1]  # the top right corner: nothing but the world's colour
    assert np.allclose(background, 1.0, atol=0.02)
    drawn = np.abs(pixels - background).max(axis=-1) > 0.1
    assert 0.15 < drawn.mean() < 0.85  # neither blank nor all terrain
    assert len(np.unique((pixels * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 500


def _srgb(linear):
    """Linear colour values as sRGB stores them (the picture's view transform is Standard)."""
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def _hue(rgb):
    """A colour's chromaticity: its share of red, green and blue, whatever its brightness."""
    return rgb / rgb.sum()


def _shoe_middles(obj, frames):
    """Each baked foot's shoe middle on each frame, world: halfway from the heel to the ball,
    2.5 cm above the sole (inside the shoe, whose top is 3.6 cm up at the ball), from the
    armature's evaluated foot bones."""
    middles = []
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        for side in "LR":
            bone = obj.data.bones[f"foot.{side}"]
            rest = (np.array(bone.head_local) + np.array(bone.tail_local)) / 2
            rest[2] = 0.025
            local = np.linalg.inv(np.array(bone.matrix_local)) @ np.append(rest, 1.0)
            world = np.array(obj.matrix_world) @ np.array(obj.pose.bones[bone.name].matrix) @ local
            middles.append((frame, side, world[:3]))
    return middles


def test_a_small_render_shows_the_baked_character_at_its_feet(baked_sample, footfall, tmp_path):
    """At the pixels where the baked feet project (``world_to_camera_view``), the picture shows
    the baked character's shoes: their colour is nearer theirs than the background's, the
    terrain's, the body's or the FK poses'; with the baked poses hidden, the same pixels show
    something else."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    render = load_tool("render")
    path = tmp_path / "small.png"
    snapshots = render.render(footfall, baked_sample, path, resolution=(480, 270))
    scene = bpy.context.scene
    obj = bpy.data.objects["Walker"]
    assert obj.animation_data.action.name == "Walk.footfall"
    pixels = _pixels(path)[..., :3]
    height, width, _ = pixels.shape
    # What else a pixel could show: the background, the terrain, the baked body, the FK poses.
    others = [(1.0, 1.0, 1.0), render.BAKED_COLOURS[0], *render.FK_COLOURS]
    others += [slot.material.diffuse_color for o in obj.footfall.terrain.all_objects for slot in o.material_slots]
    others = np.array([_hue(_srgb(np.array(c[:3]))) for c in others])
    shoes = _hue(_srgb(np.array(render.BAKED_COLOURS[1][:3])))
    spots = []
    for frame, side, point in _shoe_middles(obj, render.FRAMES):
        u, v, depth = world_to_camera_view(scene, scene.camera, Vector(point))
        assert 0 < u < 1 and 0 < v < 1 and depth > 0, (frame, side)
        spots.append((frame, side, int(v * height), int(u * width)))
    for frame, side, row, column in spots:
        colour = pixels[height - 1 - row, column]
        hue = _hue(colour)
        assert np.abs(hue - shoes).sum() < np.abs(hue - others).sum(axis=1).min(), (frame, side, colour)
    for snapshot in snapshots["baked"].values():
        snapshot.hide_render = True
    hidden = tmp_path / "hidden.png"
    scene.render.filepath = str(hidden)
    bpy.ops.render.render(write_still=True)
    without = _pixels(hidden)[..., :3]
    for frame, side, row, column in spots:
        assert np.abs(without[height - 1 - row, column] - pixels[height - 1 - row, column]).max() > 0.1, (frame, side)
