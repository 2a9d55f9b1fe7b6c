"""Footfall's command line without a Blender binary, from this checkout: the bpy wheel runs the
same commands as ``blender --background --command footfall``.

    python tools/footfall_cli.py bake shot.blend --output baked/shot.blend --report shot.json
    python tools/footfall_cli.py batch shots/ --output-dir baked --jobs 2 --report batch.json
    python tools/footfall_cli.py --help

Run it with the Python of a bpy environment (``.venv/bpy-<version>/bin/python``); another
Python gets one line that says so. It links this tree in as an extension (``blender_env``) and
runs the extension's own wheel entry (``operators/wheel_cli.py``), which ``batch`` starts its
children with too.
"""

from __future__ import annotations

import sys

import blender_env

if __name__ == "__main__":
    sys.exit(blender_env.run_cli(sys.argv[1:]))
