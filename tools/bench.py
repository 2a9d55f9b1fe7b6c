"""``make bench``: Footfall's bake against Blender's own constraint bake, same scene, same run.

The constraint workflow is what an animator does without Footfall: an empty per foot copies
the FK foot and is shrink-wrapped down onto the terrain, an IK constraint (chain 2) on each
shin reaches for it, and Bake Action (visual keying) keys every bone on every frame.

    python tools/bench.py [--repeat 3] [--quick] [--key-tolerance MM]

Prints per-frame times (medians of the repetitions), the ratio (the median of the repetitions'
pairs, with the lowest and highest), Footfall's phases and peak memory, with the bpy version,
the machine and how loaded it was. Each repetition also bakes the scene with its keys reduced
(a Key Tolerance of 0.5 mm by default), between Footfall keyed on every frame and the
constraint bake, and prints that bake's ratio, the reduction's time and the keys it kept; at
the memory clip's length too. For the 2400-frame clips it also measures both results with
Footfall's own yardstick (``footfall report``: planted error, sliding, swing penetration, knee
bend) as Blender plays them. The constraint workflow keeps the animated body height, as it is
described, so on the stairs its legs cannot reach the upper treads.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import os
import pathlib
import platform
import shutil
import statistics
import subprocess
import sys
import time

import blender_env

ROOT = blender_env.ROOT


def _walk_scene():
    """The sample walk's builder, the extension's own (``sample/walk_scene.py``)."""
    return importlib.import_module(blender_env.MODULE + ".sample.walk_scene")


def _annotated_walk(footfall, frames: int, terrain: str = "stairs"):
    bpy = blender_env.import_bpy()
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = _walk_scene().build_walk_scene(terrain, cycles=max(1, frames // 24), verify=False)
    obj = scene.armature
    action = obj.animation_data.action
    footfall.addon.step_storage.write_steps(action, scene.heel_toe_steps())
    # As annotating leaves an action: its step markers in step with its steps. (Headless, no
    # depsgraph update has run the sync yet, and the first one after the bake would.)
    footfall.addon.markers.sync(action)
    obj.footfall.terrain = scene.terrain
    bpy.context.view_layer.objects.active = obj
    return obj, scene.terrain


def _dense_terrain(collection, triangles: int, cycles: int):
    """Replace the terrain by one grid mesh of about ``triangles`` triangles over the stairs."""
    import numpy as np

    bpy = blender_env.import_bpy()
    walk_scene = _walk_scene()
    for obj in list(collection.objects):
        bpy.data.objects.remove(obj)
    y0, y1 = 4.0, -(cycles * 1.2 + 6.0)
    columns = 24
    rows = max(2, triangles // (2 * columns))
    xs, ys = np.linspace(-1.0, 1.0, columns + 1), np.linspace(y0, y1, rows + 1)
    gx, gy = np.meshgrid(xs, ys)
    gz = walk_scene.terrain_height("stairs", gx, gy, cycles=cycles)
    gz = np.nan_to_num(gz, nan=0.0)
    vertices = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    index = np.arange((rows + 1) * (columns + 1)).reshape(rows + 1, columns + 1)
    quads = np.stack([index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]], axis=-1).reshape(-1, 4)
    mesh = bpy.data.meshes.new("DenseStairs")
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", vertices.ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", quads.ravel())
    mesh.polygons.add(len(quads))
    mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4))
    mesh.polygons.foreach_set("loop_total", np.full(len(quads), 4))
    mesh.update()
    collection.objects.link(bpy.data.objects.new("DenseStairs", mesh))
    return 2 * len(quads)


def _metarig_walk(footfall, frames: int):
    """The Rigify human metarig (159 bones) walking over the stairs: its legs and hips keyed
    from the sample walker's world poses (the rest of the rig keyed at rest, as Bake Action
    will key it anyway)."""
    import addon_utils
    import numpy as np

    bpy = blender_env.import_bpy()
    walker, terrain = _annotated_walk(footfall, frames)
    steps = footfall.addon.step_storage.read_steps(walker.animation_data.action)
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.mode_set(mode='OBJECT')
    bpy.ops.object.armature_human_metarig_add()
    metarig = bpy.context.active_object
    frame_range = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    names = {"hips": "spine"}
    for side in "LR":
        for part in ("thigh", "shin", "foot", "toe"):
            names[f"{part}.{side}"] = f"{part}.{side}"
    walk = footfall.addon.sampling.sample_pose_from_curves(
        bpy.context.scene, walker, list(names), [], [], frame_range
    )[0]
    rest_walker = {n: np.array(walker.data.bones[n].matrix_local) for n in names}
    bones = metarig.data.bones
    pose = {}
    for source, target in names.items():
        # The metarig bone turns, from its rest, as the walker's bone turns from its rest.
        delta = walk.pose[source][:, :3, :3] @ np.linalg.inv(rest_walker[source][:3, :3])
        rest = np.array(bones[target].matrix_local)
        pose[target] = np.tile(rest, (len(frame_range), 1, 1))
        pose[target][:, :3, :3] = delta @ rest[:3, :3]
    pose["spine"][:, :3, 3] = walk.pose["hips"][:, :3, 3] + (
        np.array(bones["spine"].head_local) - rest_walker["hips"][:3, 3]
    )
    metarig.animation_data_create()
    action = bpy.data.actions.new("MetarigWalk")
    metarig.animation_data.action = action
    pb = metarig.pose.bones
    for name in pose:
        pb[name].keyframe_insert("rotation_quaternion", frame=int(frame_range[0]), group=name)
    pb["spine"].keyframe_insert("location", frame=int(frame_range[0]), group="spine")
    compat, keys, pose_math, rotations = (
        footfall.addon.compat, footfall.addon.keys, footfall.addon.core.pose, footfall.addon.core.rotations
    )
    slot = compat.assigned_slot(metarig)
    for name in pose:
        parent = bones[name].parent
        local = pose_math.local_rotation(
            pose[name][:, :3, :3],
            pose[parent.name][:, :3, :3] if parent is not None and parent.name in pose else (
                np.tile(np.array(parent.matrix_local)[:3, :3], (len(frame_range), 1, 1)) if parent else None
            ),
            np.array(bones[name].matrix_local),
            np.array(parent.matrix_local) if parent else None,
        )
        quats = rotations.quat_from_matrix(local)
        for index in range(4):
            keys.write_channel(action, slot, f'pose.bones["{name}"].rotation_quaternion', index, name,
                               frame_range, quats[:, index])
    location = np.linalg.solve(np.array(bones["spine"].matrix_local)[:3, :3],
                               (pose["spine"][:, :3, 3] - np.array(bones["spine"].head_local)).T).T
    for index in range(3):
        keys.write_channel(action, slot, 'pose.bones["spine"].location', index, "spine", frame_range,
                           location[:, index])
    footfall.addon.step_storage.write_steps(action, steps)
    metarig.footfall.terrain = terrain
    bpy.data.objects.remove(walker)
    bpy.context.view_layer.objects.active = metarig
    return metarig, terrain


def _footfall_bake(obj, key_tolerance=0.0):
    bpy = blender_env.import_bpy()
    bpy.context.view_layer.objects.active = obj
    bpy.context.view_layer.update()  # the scene just built is evaluated before the clock starts
    start = time.perf_counter()
    assert bpy.ops.footfall.bake(key_tolerance=key_tolerance) == {'FINISHED'}
    elapsed = time.perf_counter() - start
    return elapsed, json.loads(obj.footfall.last_report)


def _constraint_bake(obj, terrain, source) -> float:
    """Blender today: shrink-wrapped IK targets and Bake Action, from the animator's ``source``
    action. Returns the bake's seconds; the baked action is left assigned."""
    bpy = blender_env.import_bpy()
    compat = footfall_module().addon.compat
    compat.assign_action(obj, source, compat.matching_slot(source, compat.assigned_slot(obj)))
    scene = bpy.context.scene
    fk = obj.copy()  # plays the FK walk for the targets to follow
    scene.collection.objects.link(fk)
    ground = _joined_ground(terrain, obj)
    legs = footfall_module().addon.rig.find_legs(obj.data)
    bones = obj.data.bones
    for leg in legs:
        target = bpy.data.objects.new(f"IK {leg.foot}", None)
        scene.collection.objects.link(target)
        follow = target.constraints.new('COPY_TRANSFORMS')
        follow.target, follow.subtarget = fk, leg.foot
        wrap = target.constraints.new('SHRINKWRAP')
        wrap.target, wrap.shrinkwrap_type = ground, 'PROJECT'
        wrap.project_axis, wrap.use_project_opposite = 'NEG_Z', True
        # The ankle stays its own height above the ground: its height over the toe tip at rest.
        tip = bones[leg.toe].tail_local if leg.toe else bones[leg.foot].tail_local
        wrap.distance = (bones[leg.foot].head_local.z - tip.z) * obj.matrix_world.to_scale().z
        ik = obj.pose.bones[leg.shin].constraints.new('IK')
        ik.target, ik.chain_count = target, 2
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode='POSE')
    bpy.ops.pose.select_all(action='SELECT')
    bpy.context.view_layer.update()  # the new constraints are evaluated before the clock starts
    start = time.perf_counter()
    bpy.ops.nla.bake(
        frame_start=scene.frame_start, frame_end=scene.frame_end, only_selected=False,
        visual_keying=True, clear_constraints=True, use_current_action=False, bake_types={'POSE'},
    )
    elapsed = time.perf_counter() - start
    bpy.ops.object.mode_set(mode='OBJECT')
    return elapsed


def _joined_ground(terrain, armature):
    """All of the terrain as one mesh object, in world space, as Footfall traces it: Shrinkwrap
    projects onto a single object, and an animator would join the ground for it."""
    bpy = blender_env.import_bpy()
    vertices, triangles = footfall_module().addon.tracing.world_triangles(
        terrain, armature, bpy.context.evaluated_depsgraph_get()
    )
    mesh = bpy.data.meshes.new("ConstraintGround")
    mesh.from_pydata(vertices.tolist(), [], triangles.tolist())
    ground = bpy.data.objects.new("ConstraintGround", mesh)
    bpy.context.scene.collection.objects.link(ground)  # not in the terrain collection
    return ground


def footfall_module():
    return sys.modules[blender_env.MODULE]


def _quality(obj, action, source) -> dict:
    """Footfall's own measure of ``action`` as Blender plays it (``footfall report``), the worst
    leg's numbers: the same yardstick for both workflows' results."""
    bpy = blender_env.import_bpy()
    footfall = footfall_module()
    measure = importlib.import_module(f"{blender_env.MODULE}.addon.measure")
    if not action.footfall.baked:  # the constraint bake's action: tell the measure its source
        action.footfall.baked, action.footfall.source = True, source
        footfall.addon.step_storage.write_steps(action, footfall.addon.step_storage.read_steps(source))
    compat = footfall.addon.compat
    compat.assign_action(obj, action, compat.matching_slot(action, compat.assigned_slot(obj)))
    legs = measure.measure(bpy.context.scene, obj, footfall.addon.subject.BakeRequest())["legs"].values()
    return {
        "planted_error_mm": max(leg["plant_error_mm"]["max"] or 0.0 for leg in legs),
        "slide_mm_per_frame": max(leg["slide_mm_per_frame_max"] for leg in legs),
        "swing_penetration_mm": max(leg["swing_penetration_mm_max"] for leg in legs),
        "swing_penetration_frames": sum(leg["swing_penetration_frames"] for leg in legs),
        "knee_bend_min_deg": min(leg["knee_bend_deg"]["min"] for leg in legs),
    }


def _pair_ratios(theirs, ours) -> dict:
    """The median of the repetitions' ratios, and the lowest and highest. Each repetition bakes
    the same scene both ways, one after the other: the ratio of a pair is free of the load the
    machine had then, which drifts between repetitions."""
    pairs = sorted(constraint / footfall for constraint, footfall in zip(theirs, ours))
    return {"ratio": statistics.median(pairs), "ratio_spread": [pairs[0], pairs[-1]]}


def _run(case: str, frames: int, repeat: int, key_tolerance: float, measure_quality: bool = False) -> dict:
    """Medians of ``repeat`` Footfall and constraint bakes of one scene, rebuilt each time:
    Footfall keyed on every frame, Footfall with its keys reduced to ``key_tolerance``
    (metres), then the constraint bake."""
    footfall = footfall_module()
    ours, reduced, theirs, reports, reduced_reports, quality = [], [], [], [], [], {}
    for attempt in range(repeat):
        obj, terrain = (_metarig_walk if case.startswith("metarig") else _annotated_walk)(footfall, frames)
        triangles = None
        if case.endswith("1M"):
            triangles = _dense_terrain(terrain, 1_000_000, max(1, frames // 24))
        source = obj.animation_data.action
        elapsed, report = _footfall_bake(obj)
        ours.append(elapsed)
        reports.append(report)
        if case.endswith("1M"):
            continue
        if attempt == repeat - 1 and measure_quality:  # (before the reduced bake replaces it)
            quality["footfall"] = _quality(obj, obj.animation_data.action, source)
        elapsed, report = _footfall_bake(obj, key_tolerance)
        reduced.append(elapsed)
        reduced_reports.append(report)
        theirs.append(_constraint_bake(obj, terrain, source))
        if attempt == repeat - 1 and measure_quality:
            quality["constraint"] = _quality(obj, obj.animation_data.action, source)
    report = reports[len(reports) // 2]
    baked = report["frames"][1] - report["frames"][0] + 1
    result = {
        "case": case, "frames": baked, "bones": len(obj.data.bones),
        "triangles": triangles or report["terrain_triangles"],
        "footfall_ms_per_frame": statistics.median(ours) / baked * 1000,
        # Each repetition less its own terrain build (the one-off cost the 1M case isolates).
        "footfall_ms_per_frame_without_build": statistics.median(
            t - r["timings_s"].get("build_terrain", 0.0) for t, r in zip(ours, reports)
        ) / baked * 1000,
        "phases_ms": {k: round(v * 1000, 1) for k, v in report["timings_s"].items()},
        "fk_sampling": report["fk_sampling"],
    }
    if theirs:
        result["constraint_ms_per_frame"] = statistics.median(theirs) / baked * 1000
        result.update(_pair_ratios(theirs, ours))
        result["reduced"] = {
            "footfall_ms_per_frame": statistics.median(reduced) / baked * 1000,
            **_pair_ratios(theirs, reduced),
            "reduce_keys_ms": statistics.median(
                r["timings_s"].get("reduce_keys", 0.0) * 1000 for r in reduced_reports
            ),
            "keys": reduced_reports[len(reduced_reports) // 2]["keys"],
        }
    if quality:
        result["quality"] = quality
    return result


def peak_resident_mb() -> int:
    """This process's peak resident memory so far, MB (Linux's VmHWM; ru_maxrss elsewhere)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return round(int(line.split()[1]) / 1024)
    except OSError:
        pass
    import resource

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def _peak_memory(frames: int, key_tolerance_mm: float) -> dict:
    """Peak resident memory of a ``frames``-long bake as a pipeline runs it.

    One process saves the annotated clip (building it is a bench artefact, not counted); a
    fresh one only opens it (what Blender holds for the file: the action, and the depsgraph's
    evaluated copy of it); another bakes it with the command line's ``bake``, from the start,
    as a batch would.
    """
    import tempfile

    folder = pathlib.Path(tempfile.mkdtemp(prefix="footfall-bench-memory-"))
    clip, baked, report_path = folder / "long.blend", folder / "long_baked.blend", folder / "report.json"
    prologue = "import sys, json, time, tracemalloc; sys.path.insert(0, 'tools'); import bench;"
    build = (
        prologue + "bench.blender_env.enable_footfall();"
        f"bench._annotated_walk(bench.footfall_module(), {frames});"
        f"bench.blender_env.import_bpy().ops.wm.save_as_mainfile(filepath={str(clip)!r});"
        "bench.blender_env.disable_footfall()"
    )
    open_only = (
        prologue + "bench.blender_env.enable_footfall(); before = bench.peak_resident_mb();"
        f"bench.blender_env.import_bpy().ops.wm.open_mainfile(filepath={str(clip)!r});"
        "print('RESULT', json.dumps({'peak_mb': bench.peak_resident_mb(), 'before_open_mb': before}));"
        "bench.blender_env.disable_footfall()"
    )
    # The high-water mark of the process's resident memory, the whole process, as a pipeline
    # runs it; then, in another process, tracemalloc sees the bake's own arrays (numpy reports
    # to it; its own records cost memory too, so it stays out of the first run). (Not
    # ru_maxrss: on Linux a child started from this big process inherits this process's peak.)
    def bake(traced, tolerance_mm=0.0):
        return (
            prologue + "footfall = bench.blender_env.enable_footfall();"
            + ("tracemalloc.start();" if traced else "") + "start = time.perf_counter();"
            f"code = footfall.operators.cli.execute(['bake', {str(clip)!r}, '--output', {str(baked)!r}, "
            f"'--report', {str(report_path)!r}, '--key-tolerance', {str(tolerance_mm)!r}]);"
            "seconds = time.perf_counter() - start; arrays = tracemalloc.get_traced_memory()[1];"
            "assert code == 0, code;"
            f"report = json.load(open({str(report_path)!r}));"
            "print('RESULT', json.dumps({'exit': code, 'seconds': round(seconds, 2), 'peak_mb': bench.peak_resident_mb(),"
            " 'bake_arrays_peak_mb': round(arrays / 2**20), 'phases_s': report.get('timings_s'),"
            " 'keys': report.get('keys')}));"
            "bench.blender_env.disable_footfall()"
        )
    # Fresh preferences too: not the add-ons (Rigify) this process has enabled.
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}

    def run(code):
        done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
        line = next((l for l in done.stdout.splitlines() if l.startswith("RESULT ")), None)
        if done.returncode != 0 or (line is None and code is not build):
            raise RuntimeError((done.stderr or done.stdout).strip().splitlines()[-1:])
        return json.loads(line[len("RESULT "):]) if line else {}

    try:
        run(build)
        opened = run(open_only)
        result = run(bake(traced=False))
        result["bake_arrays_peak_mb"] = run(bake(traced=True))["bake_arrays_peak_mb"]
        result["peak_with_file_open_mb"] = opened["peak_mb"]
        result["blender_alone_mb"] = opened["before_open_mb"]
        reduced = run(bake(traced=False, tolerance_mm=key_tolerance_mm))
        result["reduced"] = {key: reduced[key] for key in ("seconds", "peak_mb", "keys")}
        result["reduced"]["reduce_keys_s"] = reduced["phases_s"].get("reduce_keys", 0.0)
        return result
    except RuntimeError as error:
        return {"error": error.args[0]}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _batch_timing(files: int = 6, repeat: int = 2) -> dict:
    """``batch --jobs 1`` against ``--jobs 2`` on the same folder of stairs shots."""
    import tempfile

    bpy = blender_env.import_bpy()
    footfall = footfall_module()
    folder = pathlib.Path(tempfile.mkdtemp(prefix="footfall-bench-batch-"))
    for index in range(files):
        _annotated_walk(footfall, 240)
        bpy.ops.wm.save_as_mainfile(filepath=str(folder / f"shot{index}.blend"))
    shots = sorted(str(p) for p in folder.glob("shot*.blend"))
    seconds = {}
    for jobs in (1, 2):
        runs = []
        for attempt in range(repeat):
            out = folder / f"out-{jobs}-{attempt}"
            start = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):  # its per-file progress lines
                code = footfall.operators.cli.execute(["batch", *shots, "--output-dir", str(out), "--jobs", str(jobs)])
            runs.append(time.perf_counter() - start)
            assert code == 0, code
        seconds[jobs] = statistics.median(runs)
    shutil.rmtree(folder, ignore_errors=True)
    return {"files": files, "frames_each": 241, "jobs_1_s": round(seconds[1], 2),
            "jobs_2_s": round(seconds[2], 2), "speedup": round(seconds[1] / seconds[2], 2)}


def _load() -> str:
    """The machine's load averages: other work running beside the bench slows both bakes."""
    try:
        return ", ".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:  # not on this system
        return "unknown"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="240 and 2400 frames only, 1 repeat")
    parser.add_argument("--memory-frames", type=int, default=100_000)
    parser.add_argument("--key-tolerance", type=float, default=0.5, metavar="MM",
                        help="the Key Tolerance of the reduced bakes, in millimetres (default 0.5)")
    args = parser.parse_args(argv)
    tolerance = args.key_tolerance / 1000
    bpy = blender_env.import_bpy()
    blender_env.enable_footfall()
    repeat = 1 if args.quick else args.repeat
    print(f"Footfall bench: bpy {bpy.app.version_string}, Python {platform.python_version()}, "
          f"{platform.machine()} {os.cpu_count()} cores, {platform.processor() or platform.platform()}")
    print(f"load average at the start (1, 5, 15 min): {_load()}")
    print(f"{'case':<16}{'frames':>7}{'bones':>7}{'tris':>9}{'footfall ms/f':>15}"
          f"{'constraint ms/f':>17}{'ratio (spread)':>22}  phases (ms) / fk sampling")
    results = []
    try:
        cases = [("stairs", 240), ("stairs", 2400), ("stairs-1M", 2400), ("metarig", 240), ("metarig", 2400)]
        for case, frames in cases:
            result = _run(case, frames, repeat, tolerance, measure_quality=frames >= 2400)
            result["requested"] = frames
            results.append(result)
            constraint = f"{result['constraint_ms_per_frame']:.3f}" if "ratio" in result else "-"
            ratio = (f"{result['ratio']:.1f}x ({result['ratio_spread'][0]:.1f}-{result['ratio_spread'][1]:.1f})"
                     if "ratio" in result else "-")
            print(f"{case:<16}{result['frames']:>7}{result['bones']:>7}{result['triangles']:>9}"
                  f"{result['footfall_ms_per_frame']:>15.3f}{constraint:>17}{ratio:>22}  "
                  f"{result['phases_ms']} / {result['fk_sampling']}", flush=True)
            if "reduced" in result:
                reduced, keys = result["reduced"], result["reduced"]["keys"]
                low, high = reduced["ratio_spread"]
                print(f"  keys reduced at {args.key_tolerance:g} mm: {reduced['footfall_ms_per_frame']:.3f} ms/f, "
                      f"ratio {reduced['ratio']:.1f}x ({low:.1f}-{high:.1f}), reduction "
                      f"{reduced['reduce_keys_ms']:.0f} ms, keys {keys['before']} -> {keys['after']} "
                      f"({keys['before'] / keys['after']:.2f}x fewer), at most {keys['deviation_mm_max']} mm off",
                      flush=True)
            for workflow, numbers in result.get("quality", {}).items():
                print(f"  quality, {workflow + ' bake:':<18} planted error {numbers['planted_error_mm']:.1f} mm, "
                      f"slide {numbers['slide_mm_per_frame']:.1f} mm/frame, swing penetration "
                      f"{numbers['swing_penetration_mm']:.1f} mm on {numbers['swing_penetration_frames']} "
                      f"frames, knee bend down to {numbers['knee_bend_min_deg']:.1f} deg", flush=True)
        by_case = {(r["case"], r["requested"]): r for r in results}
        linear = by_case[("stairs", 2400)]["footfall_ms_per_frame"] / by_case[("stairs", 240)]["footfall_ms_per_frame"]
        dense = by_case[("stairs-1M", 2400)]
        flat = by_case[("stairs", 2400)]
        build = dense["phases_ms"].get("build_terrain", 0.0)
        dense_ratio = dense["footfall_ms_per_frame_without_build"] / flat["footfall_ms_per_frame_without_build"]
        print(f"scaling: 2400 vs 240 frames per-frame time x{linear:.2f}; 1M-triangle terrain "
              f"x{dense_ratio:.2f} per frame without its terrain grid build (about {build:.0f} ms, once per bake)")
        batch = _batch_timing()
        print(f"batch: {json.dumps(batch)}", flush=True)
    finally:
        blender_env.disable_footfall()
    memory = _peak_memory(args.memory_frames, args.key_tolerance)
    print(f"memory: {args.memory_frames} frames: {json.dumps(memory)}")
    if "reduced" in memory:
        reduced = memory["reduced"]
        print(f"keys: {args.memory_frames} frames at {args.key_tolerance:g} mm: the reduction took "
              f"{reduced['reduce_keys_s']:.2f} s of a {reduced['seconds']:.2f} s command-line bake "
              f"(keyed every frame: {memory['seconds']:.2f} s), keys {reduced['keys']['before']} -> "
              f"{reduced['keys']['after']}, process peak {reduced['peak_mb']} MB")
    if "peak_mb" in memory:
        opened, alone = memory["peak_with_file_open_mb"], memory["blender_alone_mb"]
        print(f"memory: Blender alone takes {alone} MB; opening the clip takes the process to {opened} MB "
              "(its action, and the depsgraph's evaluated copy of it, which a headless bake lets go)")
        print(f"memory: the bake's process peaked at {memory['peak_mb']} MB: Blender, the action, the "
              f"output action (one more copy of its keys) and the bake's own arrays, which peaked at "
              f"{memory['bake_arrays_peak_mb']} MB")
    # The issue's targets, from this run's numbers.
    stairs, metarig = by_case[("stairs", 2400)], by_case[("metarig", 2400)]
    reduced_at = f" with keys reduced at {args.key_tolerance:g} mm"
    checks = [  # (what, this run's value, met)
        ("10-bone rig, 2400 frames: at least 12x faster than the constraint bake",
         stairs["ratio"], stairs["ratio"] >= 12.0),
        ("Rigify metarig, 2400 frames: at least 100x faster than the constraint bake",
         metarig["ratio"], metarig["ratio"] >= 100.0),
        ("10-bone rig, 2400 frames" + reduced_at + ": at least 12x faster than the constraint bake",
         stairs["reduced"]["ratio"], stairs["reduced"]["ratio"] >= 12.0),
        ("Rigify metarig, 2400 frames" + reduced_at + ": at least 100x faster than the constraint bake",
         metarig["reduced"]["ratio"], metarig["reduced"]["ratio"] >= 100.0),
        # Fixed costs make short clips dearer per frame; what must not happen is the reverse.
        ("2400 frames cost at most 1.5x per frame what 240 do", linear, linear <= 1.5),
        ("1M triangles cost under 2x per frame what the stairs do", dense_ratio, dense_ratio < 2.0),
    ]
    if "peak_mb" in memory:
        checks.append((f"{args.memory_frames} frames bake with the process's peak under 1 GB (MB)",
                       memory["peak_mb"], memory["peak_mb"] < 1024))
        checks.append((f"{args.memory_frames} frames bake with the bake's own arrays under 1 GB (MB)",
                       memory["bake_arrays_peak_mb"], memory["bake_arrays_peak_mb"] < 1024))
    for text, value, met in checks:
        shown = f"{value:.0f}" if "(MB)" in text else f"x{value:.2f}"
        print(f"target: {text}: {shown}, {'met' if met else 'NOT MET'}")
    print(f"load average at the end (1, 5, 15 min): {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
