"""The trajectories as objects: what the overlay draws (:func:`.overlay.trajectory_geometry`)
written as curve objects in a collection of their own, so they can be rendered, inspected in
the Outliner and measured by tests, and removed again in one step.

Per foot, in world space at the time they are written (they do not follow later edits):

- ``<armature> <foot> FK path`` and ``... baked path`` (with a bake): one poly spline through the
  ankle, frame by frame, then one per sole point (heel to toe tip), frame by frame;
- ``... plants`` (the FK ankle on each plant frame) and ``... landings`` (the predicted
  landing ankle, where the bake places each plant): one pin per point, a spline from the point
  straight up, since a curve of single points renders nothing. A landing with no terrain
  under it has no pin.

Paths and pins have a round bevel, and a material in the overlay's colour, so they render.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import overlay

PATH_RADIUS = 0.002  # m, the bevel of the FK and baked paths
PIN_RADIUS = 0.004  # m, the bevel of plant and landing pins
PIN_HEIGHT = 0.03  # m, how far a pin stands up from its point
# Custom property on the objects and materials Footfall writes: removing them touches no other.
TAG = "footfall_trajectory"
_KINDS = {  # kind -> (object name suffix, material name, colour)
    "fk": ("FK path", "Footfall FK Path", overlay.FK_COLOUR),
    "ik": ("baked path", "Footfall Baked Path", overlay.IK_COLOUR),
    "plants": ("plants", "Footfall Plants", overlay.PLANT_COLOUR),
    "landings": ("landings", "Footfall Landings", overlay.LANDING_COLOUR),
}


def _material(kind: str) -> bpy.types.Material:
    _, name, colour = _KINDS[kind]
    material = bpy.data.materials.get(name)
    if material is None or material.library is not None or TAG not in material:
        material = bpy.data.materials.new(name)
        material[TAG] = kind
        material.diffuse_color = colour
    return material


def _curve_object(collection, name: str, kind: str, splines, radius: float) -> bpy.types.Object:
    """A curve object of poly splines, each ``(M, 3)`` world points."""
    data = bpy.data.curves.new(name, 'CURVE')
    data.dimensions = '3D'
    data.bevel_depth = radius
    data.bevel_resolution = 2
    for points in splines:
        spline = data.splines.new('POLY')
        spline.points.add(len(points) - 1)
        homogeneous = np.hstack([points, np.ones((len(points), 1))])
        spline.points.foreach_set("co", homogeneous.ravel())
    data.materials.append(_material(kind))
    obj = bpy.data.objects.new(name, data)
    obj[TAG] = kind
    collection.objects.link(obj)
    return obj


def write_curves(context, obj: bpy.types.Object) -> bpy.types.Collection:
    """Write ``obj``'s trajectories as curve objects into a new collection ``<armature>
    Trajectories`` in the scene, replacing those written before. Raises FootfallError (as
    :func:`.overlay.trajectory_geometry`) with nothing changed."""
    geometry = overlay.trajectory_geometry(context, obj)
    remove_curves(obj)
    collection = bpy.data.collections.new(f"{obj.name} Trajectories")
    context.scene.collection.children.link(collection)
    up = np.array([0.0, 0.0, PIN_HEIGHT])
    for foot, paths in geometry["feet"].items():
        for kind, sole in (("fk", "fk_sole"), ("ik", "ik_sole")):
            if paths[kind] is not None:
                splines = [paths[kind]] + [paths[sole][:, p] for p in range(paths[sole].shape[1])]
                _curve_object(collection, f"{obj.name} {foot} {_KINDS[kind][0]}", kind, splines, PATH_RADIUS)
        for kind in ("plants", "landings"):
            points = paths[kind]
            if points is None:
                continue
            points = points[np.all(np.isfinite(points), axis=1)]
            if len(points):
                pins = [np.stack([point, point + up]) for point in points]
                _curve_object(collection, f"{obj.name} {foot} {_KINDS[kind][0]}", kind, pins, PIN_RADIUS)
    obj.footfall.trajectory_curves = collection
    return collection


def remove_curves(obj: bpy.types.Object) -> int:
    """Remove the trajectory curves written for ``obj``, their curve data and materials no
    longer used, and their collection once nothing else is in it. Returns how many objects
    went."""
    collection = obj.footfall.trajectory_curves
    if collection is None:
        return 0
    ours = [o for o in collection.objects if TAG in o]
    materials = {m for o in ours for m in o.data.materials if m is not None}
    for curve_object in ours:
        data = curve_object.data
        bpy.data.objects.remove(curve_object)
        if data.users == 0:
            bpy.data.curves.remove(data)
    for material in materials:
        if material.users == 0:
            bpy.data.materials.remove(material)
    if not collection.objects and not collection.children:
        bpy.data.collections.remove(collection)
    return len(ours)
