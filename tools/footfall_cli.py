"""Footfall's command line without a Blender binary: the bpy wheel runs the same commands as
``blender --background --command footfall``.

    python tools/footfall_cli.py bake shot.blend --output baked/shot.blend --report shot.json
    python tools/footfall_cli.py batch shots/ --output-dir baked --jobs 2 --report batch.json
    python tools/footfall_cli.py --help

Run it with the Python of a bpy environment (``.venv/bpy-<version>/bin/python``). It enables
Footfall from this source tree (``blender_env``), runs ``operators.cli.execute`` and exits
with its code. ``batch`` under the wheel starts its children through this file too.
"""

from __future__ import annotations

import sys

import blender_env


def main(argv: list[str]) -> int:
    try:
        footfall = blender_env.enable_footfall()
        try:
            return footfall.operators.cli.execute(argv)
        finally:
            blender_env.disable_footfall()  # unregister before exit (bpy 4.2 crashes otherwise)
    except KeyboardInterrupt:  # before or after the command, which handles its own
        print("footfall: error: interrupted", file=sys.stderr, flush=True)
        return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
