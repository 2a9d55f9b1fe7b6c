"""The trajectory overlay: the paper's Fig. 3 in the 3D View.

For each foot of an armature whose *Trajectories* toggle is on, it draws the FK path of the
ankle (the source action), the baked IK path (when a Footfall bake is assigned), the FK
ankle on each plant frame and the predicted landing point (the plant traced onto the
terrain, where the bake puts the foot). So the animator sees where each foot was moved and
why.

The geometry comes from :func:`trajectory_geometry`, which tests call; the draw callback
only draws what it computed (sampling a clip takes a depsgraph evaluation per frame, far too
slow for every redraw). In background mode no draw handler is added and nothing draws.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent

from . import detection, step_storage, tracing
from .core import solve
from .core.errors import FootfallError
from .subject import Subject, chosen_range, source_action

FK_COLOUR = (0.55, 0.75, 1.0, 0.9)
IK_COLOUR = (1.0, 0.55, 0.15, 1.0)
PLANT_COLOUR = (0.55, 0.75, 1.0, 1.0)
LANDING_COLOUR = (1.0, 0.9, 0.2, 1.0)


def baked_action(obj: bpy.types.Object) -> bpy.types.Action | None:
    """The assigned action when it is a Footfall bake, else None."""
    action = obj.animation_data.action if obj.animation_data else None
    if action is not None and action.footfall.baked and action.footfall.source is not None:
        return action
    return None


def _steps(action: bpy.types.Action, feet) -> dict:
    """The action's steps of ``feet``, or {} while they are not valid."""
    try:
        steps = step_storage.read_steps(action)
    except FootfallError:
        return {}
    return {foot: s for foot, s in steps.items() if foot in feet}


def trajectory_geometry(context, obj: bpy.types.Object) -> dict:
    """What the overlay draws for ``obj``, in world space.

    Returns
    -------
    dict with
        ``frames`` : (N,) the frames of the paths;
        ``source`` / ``baked`` : action names (``baked`` None without a bake);
        ``feet`` : foot bone name -> dict with
            ``fk`` (N, 3) the ankle with the source action;
            ``ik`` (N, 3) the ankle with the baked action, or None;
            ``fk_sole`` / ``ik_sole`` (N, P, 3) the sole's points (heel to toe tip, see
            :func:`.rig.rig_rest`) with each, ``ik_sole`` None without a bake;
            ``plant_frames`` (K,) the plant frame of each step within the frames;
            ``plants`` (K, 3) the FK ankle on those frames;
            ``landings`` (K, 3) the predicted landing ankle (the plant placed on the terrain,
            NaN where nothing is under it), or None without terrain.

    The frames are those a bake covers (:func:`.subject.frame_range`).

    Raises FootfallError when the armature has no action or no legs, or its frames are
    outside the action.
    """
    subject = Subject(context.scene, obj)
    source, frames = subject.source, subject.frames
    baked = baked_action(obj)
    fk = detection.sample_feet(subject, action=source)
    ik = detection.sample_feet(subject, action=baked) if baked is not None else None
    steps = _steps(baked if baked is not None else source, fk.ankle)
    landings = _landings(context, obj, fk, steps)
    feet = {}
    for foot, ankle in fk.ankle.items():
        plant_frames = np.array(
            [s.plant for s in steps.get(foot, ()) if frames[0] <= s.plant <= frames[-1]], dtype=int
        )
        feet[foot] = {
            "fk": ankle,
            "ik": ik.ankle[foot] if ik is not None else None,
            "fk_sole": fk.sole[foot],
            "ik_sole": ik.sole[foot] if ik is not None else None,
            "plant_frames": plant_frames,
            "plants": ankle[plant_frames - frames[0]].reshape(-1, 3),
            "landings": landings.get(foot) if landings is not None else None,
        }
    return {
        "frames": frames,
        "source": source.name,
        "baked": baked.name if baked is not None else None,
        "feet": feet,
    }


def _landings(context, obj, fk: detection.FootPaths, steps) -> dict | None:
    """Predicted landing ankles per foot, (K, 3), placed as the bake places plants."""
    collection = obj.footfall.terrain
    if collection is None or not steps:
        return None
    settings = obj.footfall.bake_settings()
    try:
        terrain = tracing.TerrainTracer(
            collection, obj, context.evaluated_depsgraph_get(), settings
        )
    except FootfallError:
        return None
    # The bake's own placement, so the overlay shows where the bake lands.
    anchors, _ = solve.place_all_plants(fk.frames, {foot: fk.legs[foot] for foot in steps}, steps, terrain, settings)
    first, last = int(fk.frames[0]), int(fk.frames[-1])
    out = {}
    for foot, foot_steps in steps.items():
        placed = {a.step: a.ankle for a in anchors[foot]}
        out[foot] = np.array(
            [placed.get(s, np.full(3, np.nan)) for s in foot_steps if first <= s.plant <= last]
        ).reshape(-1, 3)
    return out


# --- The cache and the draw handler --------------------------------------------------------

_cache: dict[str, dict] = {}
_errors: dict[str, str] = {}
_handle = None


def _key(obj: bpy.types.Object) -> tuple:
    action = obj.animation_data.action if obj.animation_data else None
    steps = tuple((s.foot, s.plant, s.lift) for s in action.footfall.steps) if action else ()
    try:
        frames = chosen_range(bpy.context.scene, source_action(obj))
    except FootfallError:
        frames = None
    return (action.name if action else None, steps, frames)


def refresh(context, obj: bpy.types.Object) -> None:
    """Compute and keep the overlay's geometry of ``obj`` (raises FootfallError)."""
    _errors.pop(obj.name, None)
    try:
        geometry = trajectory_geometry(context, obj)
    except FootfallError as error:
        _cache.pop(obj.name, None)
        _errors[obj.name] = str(error)
        raise
    geometry["key"] = _key(obj)
    _cache[obj.name] = geometry
    _tag_redraw(context)


def status(obj: bpy.types.Object) -> str:
    """'current', 'stale', 'missing' or the error that kept the geometry from being made."""
    if obj.name in _errors:
        return _errors[obj.name]
    cached = _cache.get(obj.name)
    if cached is None:
        return "missing"
    return "current" if cached["key"] == _key(obj) else "stale"


def toggled(obj: bpy.types.Object, context) -> None:
    """The *Trajectories* toggle changed: compute the geometry when it is switched on."""
    if obj.footfall.show_overlay:
        try:
            refresh(context, obj)
        except FootfallError:
            pass  # the panel shows the reason (status())
    else:
        _cache.pop(obj.name, None)
        _errors.pop(obj.name, None)
        _tag_redraw(context)


def _tag_redraw(context) -> None:
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type == 'VIEW_3D':
            area.tag_redraw()


def _draw():
    """POST_VIEW draw callback: lines for the paths, points for plants and landings."""
    import gpu
    from gpu_extras.batch import batch_for_shader

    region = bpy.context.region
    viewport = (region.width, region.height) if region is not None else (1, 1)
    line = gpu.shader.from_builtin('POLYLINE_UNIFORM_COLOR')
    # UNIFORM_COLOR draws square points on every version (POINT_UNIFORM_COLOR needs 4.5).
    point = gpu.shader.from_builtin('UNIFORM_COLOR')
    gpu.state.blend_set('ALPHA')
    gpu.state.depth_test_set('NONE')
    gpu.state.point_size_set(8.0)
    for name, geometry in list(_cache.items()):
        obj = bpy.data.objects.get(name)
        if obj is None or not obj.footfall.show_overlay or not obj.visible_get():
            continue
        for foot in geometry["feet"].values():
            for path, colour, width in ((foot["fk"], FK_COLOUR, 1.5), (foot["ik"], IK_COLOUR, 2.5)):
                if path is None or len(path) < 2:
                    continue
                line.uniform_float("viewportSize", viewport)
                line.uniform_float("lineWidth", width)
                line.uniform_float("color", colour)
                batch_for_shader(line, 'LINE_STRIP', {"pos": path.tolist()}).draw(line)
            for points, colour in ((foot["plants"], PLANT_COLOUR), (foot["landings"], LANDING_COLOUR)):
                if points is None or len(points) == 0:
                    continue
                finite = points[np.all(np.isfinite(points), axis=1)]
                point.uniform_float("color", colour)
                batch_for_shader(point, 'POINTS', {"pos": finite.tolist()}).draw(point)
    gpu.state.point_size_set(1.0)
    gpu.state.blend_set('NONE')


@persistent
def _forget(*_args):
    """A file was loaded: what is cached belongs to objects of the file before."""
    _cache.clear()
    _errors.clear()


def register():
    global _handle
    bpy.app.handlers.load_post.append(_forget)
    if bpy.app.background or _handle is not None:
        return  # nothing draws headless
    _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), 'WINDOW', 'POST_VIEW')


def unregister():
    global _handle
    if _forget in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_forget)
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
    _forget()
