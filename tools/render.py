"""The demo's picture of the character: a side view of the baked stairs sample, rendered
headless by the bpy wheel with Workbench, in seconds on the CPU.

At each of ``FRAMES`` the character stands twice: solid as baked, and faint as animated (its
source action, FK). The poses are snapshots of the skinned character (its evaluated mesh on
that frame, as a static mesh), so that one render shows them all. The camera looks along +X,
a little down, so the walk goes left to right; its near clipping plane cuts the terrain
``CUT`` in front of the character, so the treads lie behind the feet and show as bands: baked
soles stand on them, FK feet sink through them.

    render.render(footfall, "out/stairs_baked.blend", "out/stairs_render.png")

Run with Footfall enabled (``footfall``: its package), as ``tools/demo.py`` does. The file
opened stays open, with the snapshots, the camera and the title in it (not saved).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

import blender_env

bpy = blender_env.import_bpy()  # with this process's own user folder
from mathutils import Matrix  # noqa: E402  (importable only once bpy is)

# Poses 18 frames apart stand 0.9 m apart on the sample walk (1.2 m a 24-frame cycle), from
# the last steps on the floor to the landing.
FRAMES = (37, 55, 73, 91, 109, 127)
RESOLUTION = (1280, 720)
TILT = math.radians(6.0)  # how far the camera looks down
CUT = 0.35  # m: the near clipping plane, in front of the character's middle plane (x = 0)
CAMERA_DISTANCE = 10.0  # m from the character's middle plane
MARGIN = 0.04  # m, and this fraction of the picture, around the poses
FLOOR_ROOM = 0.2  # m below the lowest foot: the floor's band shows whole
# The snapshots' (body, shoes) colours, by the character's material slots: solid as baked,
# faint as animated.
BAKED_COLOURS = ((0.85, 0.45, 0.15, 1.0), (0.50, 0.03, 0.03, 1.0))
FK_COLOURS = ((0.35, 0.55, 0.90, 0.35), (0.20, 0.30, 0.65, 0.35))
FK_BEHIND = 0.05  # m: the FK poses this much further from the camera, so the baked are in front
INK = (0.08, 0.08, 0.08, 1.0)
TITLE = "Footfall's stairs sample. Solid: baked. Faint: as animated (FK). Frames {}"
TITLE_SIZE = 0.018  # of the picture's width


def _materials(kind: str, colours) -> list:
    materials = []
    for part, colour in zip(("body", "shoes"), colours):
        material = bpy.data.materials.new(f"Footfall picture {kind} {part}")
        material.diffuse_color = colour
        materials.append(material)
    return materials


def _snapshot(compat, obj, character, action, frame: int, materials, offset) -> bpy.types.Object:
    """A static copy of ``character`` as ``obj`` plays ``action`` on ``frame``, with
    ``materials`` in its slots, moved by ``offset`` (world, metres)."""
    compat.assign_action(obj, action, compat.matching_slot(action, compat.assigned_slot(obj)))
    bpy.context.scene.frame_set(frame)
    evaluated = character.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = bpy.data.meshes.new_from_object(evaluated)
    for slot, material in enumerate(materials):
        mesh.materials[slot] = material
    snapshot = bpy.data.objects.new(f"{character.name} {action.name} {frame}", mesh)
    snapshot.matrix_world = Matrix.Translation(offset) @ character.matrix_world
    bpy.context.scene.collection.objects.link(snapshot)
    return snapshot


def _world_vertices(obj: bpy.types.Object) -> np.ndarray:
    """The mesh's vertices in world space, shape (V, 3)."""
    co = np.empty(3 * len(obj.data.vertices))
    obj.data.vertices.foreach_get("co", co)
    matrix = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]


def _camera(scene, points: np.ndarray, aspect: float, headroom: float):
    """An orthographic camera looking along +X, ``TILT`` down, framing ``points`` (N, 3, world)
    with ``headroom`` (m) above them and ``FLOOR_ROOM`` below; returns it and the picture's
    height (m)."""
    data = bpy.data.cameras.new("Footfall picture camera")
    data.type = 'ORTHO'
    camera = bpy.data.objects.new(data.name, data)
    scene.collection.objects.link(camera)
    camera.rotation_euler = (math.pi / 2 - TILT, 0.0, -math.pi / 2)
    right, up, backwards = np.array(camera.rotation_euler.to_matrix()).T
    view = -backwards
    across, upwards = points @ right, points @ up
    top, bottom = upwards.max() + headroom, upwards.min() - FLOOR_ROOM
    width = max(np.ptp(across), (top - bottom) * aspect) * (1 + 2 * MARGIN) + 2 * MARGIN
    middle = right * (across.max() + across.min()) / 2 + up * (top + bottom) / 2
    middle -= view * middle[0] / view[0]  # the same spot in the picture, on the plane x = 0
    camera.location = middle - view * CAMERA_DISTANCE
    data.ortho_scale = width
    data.clip_start = CAMERA_DISTANCE - CUT
    data.clip_end = CAMERA_DISTANCE + 20.0
    scene.camera = camera
    return camera, width / aspect


def _title(scene, camera, text: str, width: float, height: float):
    """``text`` in the picture's top left corner, facing the camera."""
    right, up, backwards = np.array(camera.rotation_euler.to_matrix()).T
    size = TITLE_SIZE * width
    centre = np.array(camera.location) - backwards * CAMERA_DISTANCE  # of the picture, at x = 0
    data = bpy.data.curves.new("Footfall picture title", 'FONT')
    data.body, data.size = text, size
    material = bpy.data.materials.new("Footfall picture ink")
    material.diffuse_color = INK
    data.materials.append(material)
    title = bpy.data.objects.new(data.name, data)
    title.rotation_euler = camera.rotation_euler
    title.location = centre + right * (MARGIN - 0.5) * width + up * (0.5 * height - MARGIN * height - size)
    scene.collection.objects.link(title)
    return title


def render(footfall, baked, path, resolution=RESOLUTION, frames=FRAMES) -> dict:
    """Open the baked sample ``baked`` and render its character at ``frames`` (as baked, and as
    animated) to the PNG ``path``, ``resolution`` (width, height) pixels. Returns the snapshots:
    ``{"baked": {frame: object}, "fk": {frame: object}}``."""
    compat = footfall.addon.compat
    bpy.ops.wm.open_mainfile(filepath=str(baked), load_ui=False)
    scene = bpy.context.scene
    obj = next(o for o in scene.objects if o.type == 'ARMATURE' and o.footfall.terrain is not None)
    [character] = footfall.addon.rig.skinned_meshes(obj)
    output = obj.animation_data.action
    source = output.footfall.source
    baked_materials, fk_materials = _materials("baked", BAKED_COLOURS), _materials("FK", FK_COLOURS)
    snapshots = {"baked": {}, "fk": {}}
    for frame in frames:
        snapshots["fk"][frame] = _snapshot(compat, obj, character, source, frame, fk_materials, (FK_BEHIND, 0, 0))
        snapshots["baked"][frame] = _snapshot(compat, obj, character, output, frame, baked_materials, (0, 0, 0))
    compat.assign_action(obj, output, compat.matching_slot(output, compat.assigned_slot(obj)))
    character.hide_render = True

    width_px, height_px = resolution
    points = np.concatenate([_world_vertices(o) for kind in snapshots.values() for o in kind.values()])
    # Room for the title: its height and its margin, each a fraction of the picture's width,
    # which is a little more than the poses' (1.3: to spare).
    across = np.ptp(points[:, 1])
    camera, height = _camera(scene, points, width_px / height_px, headroom=(TITLE_SIZE + MARGIN) * 1.3 * across)
    _title(scene, camera, TITLE.format(", ".join(map(str, frames))), camera.data.ortho_scale, height)

    if scene.world is None:
        scene.world = bpy.data.worlds.new("Footfall picture background")
    scene.world.color = (1.0, 1.0, 1.0)
    render_settings = scene.render
    render_settings.engine = 'BLENDER_WORKBENCH'
    render_settings.resolution_x, render_settings.resolution_y = width_px, height_px
    render_settings.resolution_percentage = 100
    render_settings.film_transparent = False
    render_settings.image_settings.file_format = 'PNG'
    render_settings.image_settings.color_mode = 'RGB'
    render_settings.image_settings.compression = 100
    render_settings.filepath = str(path)
    shading = scene.display.shading
    shading.light, shading.color_type = 'STUDIO', 'MATERIAL'
    shading.show_object_outline, shading.show_cavity, shading.show_shadows = True, False, False
    scene.view_settings.view_transform = 'Standard'
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.render.render(write_still=True)
    return snapshots


def main(argv: list[str]) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Render a baked stairs sample's character (the demo's picture).")
    parser.add_argument("baked", type=pathlib.Path, help="the baked .blend (make demo: out/stairs_baked.blend)")
    parser.add_argument("output", type=pathlib.Path, help="the PNG to write")
    parser.add_argument("--size", default=f"{RESOLUTION[0]}x{RESOLUTION[1]}", help="WIDTHxHEIGHT in pixels")
    args = parser.parse_args(argv)
    footfall = blender_env.enable_footfall()
    try:
        render(footfall, args.baked.absolute(), args.output.absolute(),
               resolution=tuple(int(n) for n in args.size.split("x")))
    finally:
        blender_env.disable_footfall()
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main(sys.argv[1:]))
