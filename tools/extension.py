"""Validate and build the extension with Blender's own tool (bl_pkg's blender_ext.py).

    python tools/extension.py validate
    python tools/extension.py build --output-dir dist

Run with the Python of a bpy environment: the tool is found inside the installed bpy wheel.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _scripts_dir() -> pathlib.Path:
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("extension.py: run it with the Python of a bpy environment (make build)")
    package = pathlib.Path(next(iter(spec.submodule_search_locations)))
    return next(package.glob("*/scripts"))


def _run(*args: str) -> subprocess.CompletedProcess:
    tool = _scripts_dir() / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    return subprocess.run([sys.executable, str(tool), *args], capture_output=True, text=True)


def validate(source: pathlib.Path = ROOT) -> subprocess.CompletedProcess:
    """Blender's manifest validator, with the tag check on."""
    tags = _scripts_dir() / "modules" / "_bpy_internal" / "extensions" / "tags.py"
    return _run("validate", str(source), f"--valid-tags={tags}")


def build(output_dir: pathlib.Path, source: pathlib.Path = ROOT) -> pathlib.Path:
    """Build the zip users install; returns its path."""
    output_dir.mkdir(parents=True, exist_ok=True)
    done = _run("build", "--source-dir", str(source), "--output-dir", str(output_dir))
    if done.returncode != 0:
        raise RuntimeError(f"extension build failed:\n{done.stdout}{done.stderr}")
    version = next(
        line.split("=", 1)[1].strip().strip('"')
        for line in (source / "blender_manifest.toml").read_text().splitlines()
        if line.startswith("version")
    )
    return output_dir / f"footfall-{version}.zip"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("validate", "build"))
    parser.add_argument("--output-dir", type=pathlib.Path, default=ROOT / "dist")
    args = parser.parse_args(argv)
    done = validate()
    sys.stdout.write(done.stdout + done.stderr)
    if done.returncode != 0:
        return done.returncode
    if args.command == "build":
        print(f"built {build(args.output_dir)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
