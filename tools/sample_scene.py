"""The sample alone, as *Add › Footfall Stairs Sample* builds it (``footfall.add_sample``: the
character walking over a terrain, its steps stored, its terrain set), saved to a file:

    python tools/sample_scene.py KIND OUT.blend    # the Python of a bpy environment

KIND is one of ``stairs``, ``stairs_updown``, ``slope``, ``rubble``, ``heightfield`` and
``flat``. Prints the frames and each foot's steps (strike, plant, roll and lift frames).
"""

from __future__ import annotations

import pathlib
import sys

import blender_env


def build(kind: str, path: pathlib.Path) -> None:
    """A new file holding the sample over ``kind``, ready to bake, saved as ``path``."""
    bpy = blender_env.import_bpy()
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.footfall.add_sample(terrain=kind.upper())
    path.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=False)


def main(argv: list[str]) -> int:
    footfall = blender_env.enable_footfall()
    try:
        kinds = [identifier.lower() for identifier, _name, _description in footfall.operators.sample.TERRAINS]
        if len(argv) != 2 or argv[0] not in kinds:
            print(f"usage: sample_scene.py [{'|'.join(kinds)}] OUT.blend", file=sys.stderr)
            return 2
        kind, path = argv[0], pathlib.Path(argv[1]).absolute()
        build(kind, path)
        bpy = blender_env.import_bpy()
        scene, obj = bpy.context.scene, bpy.context.active_object
        print(f"{kind}: frames {scene.frame_start}-{scene.frame_end} at {scene.render.fps} fps, saved {path}")
        for foot, steps in footfall.addon.step_storage.read_steps(obj.animation_data.action).items():
            print(f"  {foot}: " + ", ".join(f"{step.strike}/{step.plant}-{step.roll}/{step.lift}" for step in steps))
        return 0
    finally:
        blender_env.disable_footfall()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
