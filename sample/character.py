"""A character mesh for the sample's armatures (the sample walk's, and the development scenes'
of ``sample_scenes/``, which share its bones): shoes whose bottoms are the sole, and a simple
body (boxes for the legs, the pelvis, the torso and the head), each part weighted to its bone.

The shoe runs from the heel (``heel_back`` behind the ankle) past the toe joint to the toe
bone's tail, ``width`` wide, its bottom on the rest sole (the lowest of the foot's joints and
the toe's tail). Its vertices below the ankle are weighted to ``foot.*``; the front part, from
the toe joint's line on, to ``toe.*``, so it bends with the toe. The bottom's outline is six
vertices: heel, ball and toe tip, each at both sides.
"""

from __future__ import annotations

import bpy
import numpy as np

MESH_NAME = "Character"
# Its materials, by slot: the body's, and the shoes' (every face whose vertices the foot and toe
# bones move), with their viewport colours.
MATERIALS = (("Character Body", (0.62, 0.50, 0.40, 1.0)), ("Character Shoes", (0.16, 0.13, 0.12, 1.0)))
# Box half-thickness of each body part, as a fraction of the leg's length (thigh + shin).
_THICKNESS = {"thigh": 0.07, "shin": 0.05, "hips": 0.12, "spine": 0.11}


def _box(head, tail, half_x, half_z, bone):
    """A box from ``head`` to ``tail``, ``2 half_x`` wide along X and ``2 half_z`` across in
    the bone's plane: (vertices (8, 3), quads, bone)."""
    axis = (tail - head) / np.linalg.norm(tail - head)
    across = np.cross([1.0, 0.0, 0.0], axis)
    across /= np.linalg.norm(across)
    vertices = [end + sx * half_x * np.array([1.0, 0, 0]) + sz * half_z * across
                for end in (head, tail) for sx in (-1, 1) for sz in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array(vertices), quads, bone


def _shoe(rest, side, heel_back, width):
    """The shoe of one side: a rear part (weighted to the foot) and a front part (to the toe)
    sharing the toe joint's line, the bottom on the sole."""
    ankle, ball = rest[f"foot.{side}"]
    tip = rest[f"toe.{side}"][1]
    sole = min(ankle[2], ball[2], tip[2])
    forward = np.array([0.0, -1.0, 0.0])
    half = np.array([width / 2, 0.0, 0.0])
    heel = ankle - heel_back * forward
    lines = [(heel, 0.9 * (ankle[2] - sole)), (ball, 1.3 * (ball[2] - sole) + 0.01),
             (tip, 0.7 * (ball[2] - sole))]
    vertices = []
    for point, top in lines:
        base = np.array([point[0], point[1], sole])
        for up in (0.0, top):
            vertices += [base - half + [0, 0, up], base + half + [0, 0, up]]
    # per line: bottom (-x, +x), top (-x, +x) -> index 4 line + 2 top + side
    def v(line, top, plus):
        return 4 * line + 2 * top + plus

    quads = []
    for a, b in ((0, 1), (1, 2)):
        quads += [(v(a, 0, 0), v(a, 0, 1), v(b, 0, 1), v(b, 0, 0)),  # bottom
                  (v(a, 1, 0), v(b, 1, 0), v(b, 1, 1), v(a, 1, 1)),  # top
                  (v(a, 0, 0), v(b, 0, 0), v(b, 1, 0), v(a, 1, 0)),  # sides
                  (v(a, 0, 1), v(a, 1, 1), v(b, 1, 1), v(b, 0, 1))]
    quads += [(v(0, 0, 0), v(0, 1, 0), v(0, 1, 1), v(0, 0, 1)), (v(2, 0, 0), v(2, 0, 1), v(2, 1, 1), v(2, 1, 0))]
    bones = [f"foot.{side}"] * 4 + [f"toe.{side}"] * 8
    return np.array(vertices), quads, bones


def character_geometry(rest: dict, heel_back: float, width: float):
    """Vertices (V, 3), faces (quads) and each vertex's bone, armature space, for the rest
    layout ``rest`` {bone: (head, tail)} of the sample's bones."""
    leg = np.linalg.norm(rest["thigh.L"][1] - rest["thigh.L"][0]) + np.linalg.norm(rest["shin.L"][1] - rest["shin.L"][0])
    thick = {part: fraction * leg for part, fraction in _THICKNESS.items()}
    parts = []
    for side in sorted(name.split(".")[1] for name in rest if name.startswith("foot.")):
        parts.append(_shoe(rest, side, heel_back, width))
        hip, knee = rest[f"thigh.{side}"]
        ankle = rest[f"shin.{side}"][1]
        parts.append(_box(hip, knee, thick["thigh"], thick["thigh"], f"thigh.{side}"))
        # the shin's box stops above the ankle: the shoe is the foot's
        parts.append(_box(knee, ankle + (knee - ankle) * 0.15, thick["shin"], thick["shin"], f"shin.{side}"))
    hips_head, hips_tail = rest["hips"]
    spine_head, spine_tail = rest["spine"]
    parts.append(_box(hips_head - [0, 0, 0.05 * leg], hips_tail, thick["hips"] * 1.2, thick["hips"] * 0.8, "hips"))
    parts.append(_box(spine_head, spine_tail, thick["spine"] * 1.4, thick["spine"] * 0.8, "spine"))
    neck = spine_tail + [0, 0, 0.03 * leg]
    parts.append(_box(neck, neck + [0, 0, 0.25 * leg], 0.1 * leg, 0.11 * leg, "spine"))
    vertices, faces, bones = [], [], []
    for part_vertices, part_faces, part_bones in parts:
        base = len(vertices)
        vertices += list(part_vertices)
        faces += [tuple(base + i for i in face) for face in part_faces]
        bones += part_bones if isinstance(part_bones, list) else [part_bones] * len(part_vertices)
    return np.array(vertices), faces, bones


def add_character(obj: bpy.types.Object, heel_back: float, width: float) -> bpy.types.Object:
    """The character mesh "Character" for armature ``obj`` (the sample's bones), skinned to it
    (an Armature modifier, one vertex group per bone, weights 1), with the body's and the shoes'
    materials (``MATERIALS``); returns the mesh object."""
    rest = {b.name: (np.array(b.head_local), np.array(b.tail_local)) for b in obj.data.bones}
    vertices, faces, bones = character_geometry(rest, heel_back, width)
    world = np.array(obj.matrix_world)
    vertices = vertices @ world[:3, :3].T + world[:3, 3]
    mesh = bpy.data.meshes.new(MESH_NAME)
    mesh.from_pydata([tuple(map(float, v)) for v in vertices], [], faces)
    mesh.validate()
    mesh.update()
    for name, colour in MATERIALS:
        material = bpy.data.materials.new(name)
        material.diffuse_color = colour
        mesh.materials.append(material)
    shoe = [bones[face[0]].split(".")[0] in ("foot", "toe") for face in faces]
    mesh.polygons.foreach_set("material_index", np.array(shoe, dtype=np.int32))
    mesh.update()
    mesh_obj = bpy.data.objects.new(MESH_NAME, mesh)
    bpy.context.scene.collection.objects.link(mesh_obj)
    for bone in sorted(set(bones)):
        group = mesh_obj.vertex_groups.new(name=bone)
        group.add([i for i, b in enumerate(bones) if b == bone], 1.0, "REPLACE")
    modifier = mesh_obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = obj
    return mesh_obj
