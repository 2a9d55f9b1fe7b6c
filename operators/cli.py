"""The command line: ``blender --background --command footfall bake IN.blend --output OUT.blend``.

``execute(argv)`` is the whole command; Blender calls it for ``--command footfall`` and the
bpy wheel (``make demo``, the tests) calls it directly. It returns the exit code: 0 on
success, 1 when the bake cannot be done, 2 for wrong arguments, always with a one-line
reason on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import traceback

import bpy

from ..addon import baking
from ..addon.core import steps as core_steps
from ..addon.core.errors import FootfallError

PROG = "blender --background --command footfall"
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """The command line itself is wrong."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _frame_range(text: str) -> tuple[int, int]:
    try:
        start, end = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not START:END, e.g. 1:120") from None
    return start, end


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Footfall: bake walks onto terrain, headless.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    bake = commands.add_parser(
        "bake",
        help="bake one .blend file",
        description="Bake the armature in INPUT onto its terrain and save the result as OUTPUT.",
    )
    bake.add_argument("input", metavar="INPUT.blend", type=pathlib.Path)
    bake.add_argument("--output", required=True, metavar="OUT.blend", type=pathlib.Path,
                      help="where to save the baked file (never the input)")
    bake.add_argument("--armature", metavar="NAME",
                      help="armature object to bake (default: the only or the active armature)")
    bake.add_argument("--terrain", metavar="COLLECTION",
                      help="collection of ground meshes (default: the armature's Terrain setting)")
    bake.add_argument("--frames", metavar="START:END", type=_frame_range,
                      help="frame range (default: the scene's); write --frames=-10:50 for a "
                      "negative start")
    bake.add_argument("--steps", metavar="STEPS.json", type=pathlib.Path,
                      help="footfall.steps JSON to use instead of the steps stored in the file")
    bake.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                      help="write the bake report (quality numbers, timings) as JSON")
    return parser


def _find_armature(name: str | None) -> bpy.types.Object:
    if name is not None:
        obj = bpy.data.objects.get(name)
        if obj is None:
            raise FootfallError(f"No object named '{name}' in the file")
        return obj
    armatures = [o for o in bpy.context.scene.objects if o.type == 'ARMATURE']
    active = bpy.context.view_layer.objects.active
    if active is not None and active.type == 'ARMATURE':
        return active
    if len(armatures) == 1:
        return armatures[0]
    if not armatures:
        raise FootfallError("The file has no armature to bake")
    names = ", ".join(o.name for o in armatures)
    raise FootfallError(f"The file has several armatures ({names}): choose one with --armature")


def _write_atomically(path: pathlib.Path, write) -> None:
    """Write through a temporary file in the same folder, then rename: never half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(handle)
    # Blender keeps a .blend1 backup of a file it overwrites: let it write a new one.
    os.remove(temporary)
    try:
        write(temporary)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def _check_paths(args) -> None:
    """Refuse paths that would overwrite the input or each other, before any work."""
    if not args.input.is_file():
        raise FootfallError(f"Input file '{args.input}' does not exist")
    written = {"--output": args.output, "--report": args.report}
    for option, path in written.items():
        if path is None:
            continue
        if path.is_dir():
            raise FootfallError(f"{option} '{path}' is a folder: give a file name")
        if path.resolve() == args.input.resolve():
            raise FootfallError(f"{option} must not be the input file: the input is never overwritten")
    if args.report is not None and args.report.resolve() == args.output.resolve():
        raise FootfallError("--report and --output must be different files")


def _open(path: pathlib.Path) -> None:
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), load_ui=False)
    except RuntimeError as error:
        reason = str(error).strip().splitlines()[0].removeprefix("Error: ")
        raise FootfallError(f"Cannot open '{path}' as a .blend file: {reason}") from None


def _write(path: pathlib.Path, write) -> None:
    try:
        _write_atomically(path, write)
    except (OSError, RuntimeError) as error:
        raise FootfallError(f"Cannot write '{path}': {error}") from None


def _bake(args) -> int:
    _check_paths(args)
    steps = None
    if args.steps is not None:
        try:
            text = args.steps.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise FootfallError(f"Cannot read steps file '{args.steps}': {error}") from None
        steps = core_steps.from_json_text(text, source=f"Steps file '{args.steps}'")
    _open(args.input)
    obj = _find_armature(args.armature)
    if obj.type != 'ARMATURE':
        raise FootfallError(f"'{obj.name}' is not an armature: choose one with --armature")
    start, end = args.frames if args.frames else (None, None)
    request = baking.BakeRequest(frame_start=start, frame_end=end, terrain=args.terrain, steps=steps)
    outcome = baking.bake(bpy.context.scene, obj, request)
    report_text = json.dumps(outcome.report, indent=2) + "\n"
    _write(
        args.output,
        lambda path: bpy.ops.wm.save_as_mainfile(filepath=path, copy=True, compress=False),
    )
    if args.report is not None:
        _write(args.report, lambda path: pathlib.Path(path).write_text(report_text))
    print(f"footfall: {outcome.summary()} -> {args.output}")
    return EXIT_OK


def execute(argv: list[str]) -> int:
    """Run a Footfall command line; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
    except UsageError as error:
        print(f"footfall: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as done:  # --help
        return int(done.code or 0)
    try:
        return _bake(args)
    except FootfallError as error:
        print(f"footfall: error: {error}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as error:  # a bug: one line, the traceback on request
        if os.environ.get("FOOTFALL_DEBUG"):
            traceback.print_exc()
        print(
            f"footfall: error: internal error {error!r} (set FOOTFALL_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return EXIT_FAILED


_handle = None


def register():
    global _handle
    _handle = bpy.utils.register_cli_command("footfall", execute)


def unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
