"""The demo: build the stairs sample (as *Add › Footfall Stairs Sample* does), bake it headless
through Footfall's command line, and picture the character and its feet before and after.

    python tools/demo.py --output-dir out        (what `make demo` runs)

Writes OUT/stairs_input.blend (the sample, annotated), OUT/stairs_baked.blend,
OUT/stairs_report.json, OUT/stairs_render.png (the character, rendered: ``render.py``) and
OUT/stairs_feet.png (a plot of the soles).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import blender_env
import render
import sample_scene

ROOT = blender_env.ROOT


def _soles(obj, action, frames):
    """World sole points of each leg ``{foot: (N, 3, 3)}`` playing ``action``."""
    import numpy as np

    bpy = blender_env.import_bpy()
    footfall = sys.modules[blender_env.MODULE]
    legs = footfall.addon.subject.leg_bones(obj)
    rig = footfall.addon.rig.rig_rest(obj, legs, obj.footfall.sole_height)
    compat = footfall.addon.compat
    compat.assign_action(obj, action, compat.matching_slot(action, compat.assigned_slot(obj)))
    out = {leg.foot: np.empty((len(frames), len(leg.sole), 3)) for leg in rig.legs}
    for index, frame in enumerate(frames):
        bpy.context.scene.frame_set(int(frame))
        world = np.array(obj.matrix_world)
        for leg in rig.legs:
            for point_index, point in enumerate(leg.sole):
                matrix = world @ np.array(obj.pose.bones[point.bone].matrix)
                out[leg.foot][index, point_index] = (matrix @ point.local)[:3]
    return out


def picture(baked: pathlib.Path, report: dict, path: pathlib.Path) -> None:
    """Side view of the soles over the stairs, FK against baked, and their height error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    bpy = blender_env.import_bpy()
    footfall = sys.modules[blender_env.MODULE]
    bpy.ops.wm.open_mainfile(filepath=str(baked), load_ui=False)
    obj = bpy.data.objects[report["armature"]]
    output = bpy.data.actions[report["action"]]
    frames = np.arange(report["frames"][0], report["frames"][1] + 1)
    fk = _soles(obj, output.footfall.source, frames)
    ik = _soles(obj, output, frames)
    terrain = footfall.addon.tracing.TerrainTracer(
        obj.footfall.terrain, obj, bpy.context.evaluated_depsgraph_get(), obj.footfall
    )
    steps = footfall.addon.step_storage.read_steps(output)

    everything = np.concatenate([v.reshape(-1, 3) for v in ik.values()])
    along = np.linspace(everything[:, 1].min() - 0.3, everything[:, 1].max() + 0.3, 800)
    probe = np.column_stack([np.full_like(along, everything[:, 0].mean()), along, np.full_like(along, 5.0)])
    ground = terrain.cast_down(probe, 1.0, 20.0)
    height = np.where(ground.hit, ground.location[:, 2], np.nan)

    figure, (side, error) = plt.subplots(2, 1, figsize=(11, 7.5), height_ratios=(3, 2))
    side.fill_between(-along, height, -0.1, color="#bbbbbb", label="terrain (stairs)")
    colours = {foot: colour for foot, colour in zip(sorted(ik), ("#1f77b4", "#d62728"))}
    for foot in sorted(ik):
        lowest_fk = fk[foot][:, :, 2].argmin(axis=1)
        lowest_ik = ik[foot][:, :, 2].argmin(axis=1)
        pick = np.arange(len(frames))
        fk_point = fk[foot][pick, lowest_fk]
        ik_point = ik[foot][pick, lowest_ik]
        side.plot(-fk_point[:, 1], fk_point[:, 2], "--", color=colours[foot], alpha=0.5, lw=1,
                  label=f"{foot} FK (flat-ground walk)")
        side.plot(-ik_point[:, 1], ik_point[:, 2], "-", color=colours[foot], lw=1.6,
                  label=f"{foot} baked")
        planted = footfall.addon.core.steps.planted_mask(steps[foot], frames)
        side.plot(-ik_point[planted, 1], ik_point[planted, 2], "o", ms=3, color=colours[foot])
        clearance = footfall.addon.core.quality.lowest_clearance
        fk_error = clearance(fk[foot], terrain, terrain.above, terrain.below, trace_from=ik[foot])
        ik_error = clearance(ik[foot], terrain, terrain.above, terrain.below)
        error.plot(frames, fk_error * 100, "--", color=colours[foot], alpha=0.5, lw=1)
        error.plot(frames, ik_error * 100, "-", color=colours[foot], lw=1.6, label=f"{foot} baked")
        error.fill_between(frames, -2, 2, where=planted, color=colours[foot], alpha=0.12, step="mid")
    side.set_title("Footfall: stairs sample, lowest sole point per frame (dots: planted frames)")
    side.set_xlabel("distance walked (m)")
    side.set_ylabel("height (m)")
    side.set_aspect("equal")
    side.legend(loc="upper left", fontsize=8)
    legs = report["legs"]
    worst = max(leg["plant_error_mm"]["max"] or 0.0 for leg in legs.values())
    fk_worst = max(leg["fk_plant_error_mm"]["max"] or 0.0 for leg in legs.values())
    error.set_title(
        f"sole height above the terrain under it (dashed: FK, max {fk_worst / 10:.0f} cm while "
        f"planted; solid: baked, max {worst:.2f} mm while planted; shaded: planted)"
    , fontsize=9)
    error.set_xlabel("frame")
    error.set_ylabel("clearance (cm)")
    error.set_ylim(-30, 40)
    error.axhline(0, color="k", lw=0.6)
    error.legend(loc="upper right", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=pathlib.Path, default=ROOT / "out")
    args = parser.parse_args(argv)
    out = args.output_dir.resolve()
    footfall = blender_env.enable_footfall()
    try:
        source = out / "stairs_input.blend"
        sample_scene.build("stairs", source)
        code = footfall.operators.cli.execute([
            "bake", str(source),
            "--output", str(out / "stairs_baked.blend"),
            "--report", str(out / "stairs_report.json"),
        ])
        if code != 0:
            return code
        report = json.loads((out / "stairs_report.json").read_text())
        render.render(footfall, out / "stairs_baked.blend", out / "stairs_render.png")
        picture(out / "stairs_baked.blend", report, out / "stairs_feet.png")
        print(f"demo: wrote {source.name}, stairs_baked.blend, stairs_report.json, stairs_render.png, "
              f"stairs_feet.png in {out}")
        return 0
    finally:
        blender_env.disable_footfall()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
