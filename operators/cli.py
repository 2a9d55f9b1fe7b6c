"""The command line: ``blender --background --command footfall COMMAND ...``.

``execute(argv)`` is the whole command line; Blender calls it for ``--command footfall``, and
the bpy wheel calls it directly (``tools/footfall_cli.py``, ``make demo``, the tests).

Commands (each has ``--help``):

- ``bake``: one file into a baked copy;
- ``batch``: many files, each baked by ``bake`` in a child process, a few at a time;
- ``validate``: would these files bake? (a bake that saves nothing);
- ``detect-steps``: suggested steps of a file, as a steps JSON file;
- ``report``: the quality numbers of a file that is already baked.

Exit codes: 0 success, 1 the work could not be done (for ``batch`` and ``validate``: a file
failed), 2 wrong arguments (an input that does not exist or is not a .blend file, an output
that would overwrite an input, ...), 130 interrupted. A failure prints one line, ``footfall:
error: ...``, on stderr. Standard output and error carry only Footfall's lines, ``footfall:
...``: Blender's own output is kept back (``console``) unless ``--verbose`` is given.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import gzip
import json
import math
import os
import pathlib
import re
import signal
import sys
import tempfile
import threading
import time
import traceback

import bpy

from . import console as console_module
from ..addon import baking, batch, saving, temporaries
from ..addon.core import steps as core_steps
from ..addon.core.errors import FootfallError
from ..addon.properties import FOOTFALL_PG_settings, SETTINGS
from ..addon.subject import BakeRequest, Subject, requested_range, source_action

# Under the bpy wheel there is no Blender binary: a batch's children run this script, from the
# same extension folder as this file (an installed extension, or a checkout linked in).
WHEEL_ENTRY = pathlib.Path(__file__).absolute().with_name("wheel_cli.py")
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
# Clips of this many frames or more print progress lines: one per bake phase and, while the FK
# is sampled through the depsgraph, one every PROGRESS_CHUNK frames.
PROGRESS_CHUNK, PROGRESS_MIN_FRAMES = 100, 300


class UsageError(FootfallError):
    """The command line is wrong: exit code 2. In ``batch`` and ``validate`` a file's own
    input fails that file alone, like any other FootfallError."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _prog() -> str:
    if bpy.app.binary_path:
        return "blender --background --command footfall"
    return "python tools/footfall_cli.py"


_NEGATIVE_RANGE = re.compile(r"-\d+:-?\d+")


def _negative_frames_joined(argv: list[str]) -> list[str]:
    """``--frames -10:50`` as ``--frames=-10:50``: argparse takes a value that starts with a
    minus and is not a plain number for an option of its own."""
    joined = []
    for item in argv:
        if joined and joined[-1] == "--frames" and _NEGATIVE_RANGE.fullmatch(item):
            joined[-1] = f"--frames={item}"
        else:
            joined.append(item)
    return joined


def _frame_range(text: str) -> tuple[int, int]:
    try:
        start, end = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not START:END, e.g. 1:120") from None
    return start, end


def _positive_jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError("must be 1 or more (0: one per CPU core)")
    return value or (os.cpu_count() or 1)


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not value > 0:
        raise argparse.ArgumentTypeError("must be more than 0 seconds")
    return value


# --- Bake settings: one option per setting of the panel ---------------------------------

_UNITS = {"ROTATION": "DEG", "LENGTH": "M", "TIME_ABSOLUTE": "S", "VELOCITY": "M/S"}
# Settings given in a unit of their own: a key tolerance is a fraction of a millimetre.
_OWN_UNITS = {"key_tolerance": ("MM", 1e-3)}


def _setting_properties():
    """The bake settings of ``Object.footfall``, the Settings panel's
    (:data:`.properties.SETTINGS`), as RNA properties."""
    return [FOOTFALL_PG_settings.bl_rna.properties[name] for name in SETTINGS]


def _is_angle(prop) -> bool:
    return prop.type == 'FLOAT' and prop.unit == 'ROTATION'


def _stored_per_user_unit(prop) -> float | None:
    """Angles are given in degrees, as the panel shows them, settings of :data:`_OWN_UNITS`
    in their unit; everything else as stored (None)."""
    if prop.identifier in _OWN_UNITS:
        return _OWN_UNITS[prop.identifier][1]
    return math.radians(1.0) if _is_angle(prop) else None


def _in_user_units(prop, value: float) -> float:
    scale = _stored_per_user_unit(prop)
    return value if scale is None else value / scale


def _stored(prop, value: float) -> float:
    scale = _stored_per_user_unit(prop)
    return value if scale is None else value * scale


def _setting_type(prop):
    """argparse type of one setting: a number in the panel's units, inside its limits."""
    def parse(text: str):
        try:
            value = int(text) if prop.type == 'INT' else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        stored = _stored(prop, value)
        # The limits are float32: 80 degrees is a little more than the stored maximum.
        low, high = prop.hard_min * (1 - 1e-6), prop.hard_max * (1 + 1e-6)
        if not math.isfinite(stored) or not low <= stored <= high:
            shown = [f"{_in_user_units(prop, limit):g}" for limit in (prop.hard_min, prop.hard_max)]
            limit = f"from {shown[0]}" + (f" to {shown[1]}" if prop.hard_max < 1e30 else "")
            raise argparse.ArgumentTypeError(f"{value:g} is outside the setting's range ({limit})")
        return value
    return parse


def _add_setting_options(parser) -> None:
    group = parser.add_argument_group(
        "bake settings", "the Footfall panel's settings (default: the armature's, in the file)"
    )
    for prop in _setting_properties():
        option = "--" + prop.identifier.replace("_", "-")
        dest = "setting_" + prop.identifier
        unit = _OWN_UNITS[prop.identifier][0] if prop.identifier in _OWN_UNITS else (
            _UNITS.get(prop.unit, "N" if prop.type == 'INT' else "X")
        )
        default = _in_user_units(prop, prop.default)
        group.add_argument(
            option, dest=dest, metavar=unit, type=_setting_type(prop), default=None,
            help=f"{prop.name}: {prop.description} (panel default {default:g})",
        )


def _settings(args) -> dict:
    """``{identifier: value in user units}`` of the settings given on the command line."""
    return {
        key.removeprefix("setting_"): value
        for key, value in vars(args).items()
        if key.startswith("setting_") and value is not None
    }


def _setting_argv(settings: dict) -> list[str]:
    """The options that give ``settings`` again (for a child process)."""
    return [f"--{name.replace('_', '-')}={value!r}" for name, value in settings.items()]


def _apply_settings(obj, settings: dict) -> None:
    """Set the given settings on the armature (in memory: the input file is never saved)."""
    props = {p.identifier: p for p in _setting_properties()}
    for name, value in settings.items():
        prop = props[name]
        setattr(obj.footfall, name, _stored(prop, value))


# --- The parser ---------------------------------------------------------------------------

def _add_scene_options(parser, terrain=True) -> None:
    parser.add_argument("--armature", metavar="NAME",
                        help="armature object (default: the active armature, or the only one)")
    if terrain:
        parser.add_argument("--terrain", metavar="COLLECTION",
                            help="collection of ground meshes (default: the armature's Terrain "
                            "setting)")
    parser.add_argument("--frames", metavar="START:END", type=_frame_range,
                        help="frame range, e.g. 1:120 or -10:50 (default: those the file's Frames "
                        "setting chooses, the action's own unless set otherwise)")
    _add_verbose_option(parser)


def _add_verbose_option(parser) -> None:
    parser.add_argument("--verbose", action="store_true",
                        help="let Blender's own output through (kept back otherwise, and shown "
                        "when it could not read a file)")


def _add_bake_options(parser, steps_help) -> None:
    _add_scene_options(parser)
    parser.add_argument("--steps", metavar="STEPS.json", help=steps_help)
    _add_setting_options(parser)


def _add_compress_option(parser) -> None:
    parser.add_argument("--compress", action=argparse.BooleanOptionalAction, default=None,
                        help="save the baked file compressed, or not (default: as the input "
                        "file is saved)")


def build_parser() -> argparse.ArgumentParser:
    prog = _prog()
    parser = _Parser(
        prog=prog,
        description="Footfall: bake walks onto terrain, headless.",
        epilog="Exit codes: 0 success, 1 failed (batch, validate: a file failed), 2 wrong "
        "arguments (among them an input that does not exist or is not a .blend file, an output "
        "that would overwrite an input), 130 interrupted.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    _add_bake_command(commands)
    _add_batch_command(commands)
    _add_validate_command(commands)
    _add_detect_steps_command(commands)
    _add_report_command(commands)
    return parser


def _add_bake_command(commands) -> None:
    bake = commands.add_parser(
        "bake", help="bake one .blend file",
        description="Bake the armature in INPUT onto its terrain and save the result as OUTPUT. "
        "The input is never changed.",
    )
    bake.add_argument("input", metavar="INPUT.blend", type=pathlib.Path)
    bake.add_argument("--output", required=True, metavar="OUT.blend", type=pathlib.Path,
                      help="where to save the baked file (never the input)")
    bake.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                      help="write the bake report (quality numbers, timings) as JSON")
    _add_compress_option(bake)
    _add_bake_options(bake, "footfall.steps JSON to use instead of the steps stored in the file")


def _add_batch_command(commands) -> None:
    run = commands.add_parser(
        "batch", help="bake many .blend files, in parallel processes",
        description="Bake each INPUT in its own process, JOBS at a time. A file that fails "
        "fails alone, with its reason in the report; the exit code is 0 only when every file "
        "baked. Outputs are complete or absent: each is written under a temporary name and "
        "renamed. Ctrl-C stops the children and removes their partial files.",
    )
    run.add_argument("inputs", nargs="+", metavar="INPUT",
                     help=".blend files, folders (their *.blend files) or quoted glob patterns "
                     "('shots/**/*.blend')")
    where = run.add_mutually_exclusive_group(required=True)
    where.add_argument("--output-dir", metavar="DIR", type=pathlib.Path,
                       help="save each baked file as DIR/<input name>")
    where.add_argument("--in-place", action="store_true",
                       help="replace each input with its baked file (only once it is complete)")
    run.add_argument("--jobs", "-j", metavar="N", type=_positive_jobs, default=1,
                     help="files baked at once, each in its own process (default 1; 0: one per "
                     "CPU core)")
    run.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                     help="write the batch report: each file's status, reason, timings and "
                     "quality numbers")
    run.add_argument("--timeout", metavar="S", type=_positive_seconds,
                     help="a file still baking after this many seconds fails")
    _add_compress_option(run)
    _add_bake_options(run, "steps JSON for every file; {stem} is replaced by the input's name "
                      "without .blend (steps/{stem}.json)")


def _add_validate_command(commands) -> None:
    validate = commands.add_parser(
        "validate", help="check that .blend files can be baked (saves nothing)",
        description="Check that each INPUT can be baked: armature, legs, steps, terrain, frame "
        "range. It runs the bake and saves nothing, so it says exactly what a bake would.",
    )
    validate.add_argument("inputs", nargs="+", metavar="INPUT.blend", type=pathlib.Path)
    validate.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                          help="write each file's status, reason and quality numbers as JSON")
    _add_bake_options(validate, "footfall.steps JSON to check instead of the steps in the file")


def _add_detect_steps_command(commands) -> None:
    detect = commands.add_parser(
        "detect-steps", help="suggest the steps of a .blend file, as steps JSON",
        description="Find when each foot plants and lifts in the armature's animation and write "
        "them as footfall.steps JSON, to review and pass to 'bake --steps'.",
    )
    detect.add_argument("input", metavar="INPUT.blend", type=pathlib.Path)
    detect.add_argument("--output", required=True, metavar="STEPS.json", type=pathlib.Path,
                        help="where to write the suggested steps")
    _add_scene_options(detect, terrain=False)


def _add_report_command(commands) -> None:
    report = commands.add_parser(
        "report", help="measure a baked .blend file",
        description="Measure the Footfall bake the armature in INPUT plays against its source "
        "action: the bake report's per-leg numbers, from the file as Blender plays it.",
    )
    report.add_argument("input", metavar="BAKED.blend", type=pathlib.Path)
    report.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                        help="write the numbers as JSON (a summary is printed either way)")
    _add_scene_options(report)


# --- Shared steps ---------------------------------------------------------------------------

def _find_armature(name: str | None) -> bpy.types.Object:
    if name is not None:
        obj = bpy.data.objects.get(name)
        if obj is None:
            raise FootfallError(f"No object named '{name}' in the file")
        if obj.type != 'ARMATURE':
            raise FootfallError(f"'{obj.name}' is not an armature: choose one with --armature")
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
    """Write through a temporary file beside ``path`` (named for this process, see
    ``addon.temporaries``), then rename: never half a file under the final name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporaries.temporary_file(path)
    try:
        write(str(temporary))
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _write(path: pathlib.Path, write) -> None:
    try:
        _write_atomically(path, write)
    except (OSError, RuntimeError) as error:
        raise FootfallError(f"Cannot write '{path}': {error}") from None


def _write_json(path: pathlib.Path, data: dict) -> None:
    text = json.dumps(data, indent=2) + "\n"
    _write(path, lambda temporary: pathlib.Path(temporary).write_text(text))


# How a .blend file begins: its header, or the magic number of its compression (zstd from
# Blender 3.0 on, gzip before).
_BLEND_HEADER, _ZSTD_MAGIC, _GZIP_MAGIC = b"BLENDER", b"\x28\xb5\x2f\xfd", b"\x1f\x8b"


def _check_blend(path: pathlib.Path) -> bool:
    """Refuse an input that does not exist or is not a .blend file, judged by its content;
    returns whether it is saved compressed."""
    if not path.exists():
        raise UsageError(f"Input file '{path}' does not exist")
    if path.is_dir():
        raise UsageError(f"Input '{path}' is a folder: give a .blend file")
    try:
        with path.open("rb") as file:
            start = file.read(len(_BLEND_HEADER))
        if start.startswith(_GZIP_MAGIC):
            with gzip.open(path) as file:
                start = file.read(len(_BLEND_HEADER))
            if start == _BLEND_HEADER:
                return True
        elif start.startswith(_ZSTD_MAGIC):
            return True
    except OSError as error:
        raise UsageError(f"Cannot read input file '{path}': {error}") from None
    if start != _BLEND_HEADER:
        raise UsageError(f"'{path}' is not a .blend file (judged by its content, not its name)")
    return False


def _check_written(inputs: list[pathlib.Path], written: dict) -> None:
    """Refuse written paths that are folders, inputs or each other, before any work."""
    resolved_inputs = {p.resolve() for p in inputs}
    seen = {}
    for option, path in written.items():
        if path is None:
            continue
        if path.is_dir():
            raise UsageError(f"{option} '{path}' is a folder: give a file name")
        if path.resolve() in resolved_inputs:
            raise UsageError(f"{option} must not be the input file: the input is never overwritten")
        if path.resolve() in seen:
            raise UsageError(f"{seen[path.resolve()]} and {option} must be different files")
        seen[path.resolve()] = option


def _remove_abandoned(folders, console) -> None:
    """Remove what killed Footfall processes left in the folders this run writes to (their
    temporaries, see ``addon.temporaries``), one line for each folder that had some."""
    for folder in dict.fromkeys(pathlib.Path(f).absolute() for f in folders):
        removed = temporaries.remove_abandoned(folder)
        if removed:
            names = ", ".join(p.name for p in removed[:3]) + (", ..." if len(removed) > 3 else "")
            console.say(f"footfall: removed {len(removed)} temporary file(s) that Footfall "
                        f"processes no longer running left in {folder}: {names}")


def _system_temp() -> pathlib.Path:
    """The system's temporary folder, where a batch keeps its working folder (and Blender its
    own)."""
    return pathlib.Path(tempfile.gettempdir())


def _open(path: pathlib.Path, console) -> None:
    """Open ``path``; where Blender cannot read it, what Blender said is shown too."""
    mark = console.mark()
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), load_ui=False)
    except RuntimeError as error:
        console.show_blender_output_since(mark)
        reason = str(error).strip().splitlines()[0].removeprefix("Error: ")
        raise UsageError(f"Cannot open '{path}' as a .blend file: {reason}") from None


def _read_steps(path: str | None) -> core_steps.StepsByFoot | None:
    if path is None:
        return None
    path = pathlib.Path(path)
    if not path.is_file():
        raise UsageError(f"Steps file '{path}' does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise FootfallError(f"Cannot read steps file '{path}': {error}") from None
    return core_steps.from_json_text(text, source=f"Steps file '{path}'")


def _request(args, steps=None) -> BakeRequest:
    start, end = args.frames if args.frames else (None, None)
    return BakeRequest(
        frame_start=start, frame_end=end, terrain=getattr(args, "terrain", None), steps=steps
    )


@contextlib.contextmanager
def _sampling_progress(total: int, progress):
    """A progress line every chunk of frames while the FK pose is sampled through the
    depsgraph (the slow path, for rigs with constraints or drivers): it steps one
    ``frame_set`` a frame, which a frame-change handler counts without the bake knowing."""
    seen = [0]

    def count(_scene, _depsgraph=None):
        seen[0] += 1
        if seen[0] < total and seen[0] % PROGRESS_CHUNK == 0:
            progress(f"sampled {seen[0]}/{total} frames")

    bpy.app.handlers.frame_change_post.append(count)
    try:
        yield
    finally:
        bpy.app.handlers.frame_change_post.remove(count)


def _bake_open_file(args, steps, console) -> baking.BakeOutcome:
    """Bake the armature of the open file as ``args`` say (settings set in memory only),
    with progress lines for long clips."""

    def progress(text):
        console.say(f"{batch.PROGRESS_PREFIX}{text}")

    obj = _find_armature(args.armature)
    _apply_settings(obj, _settings(args))
    request = _request(args, steps)
    scene = bpy.context.scene
    start, end = requested_range(scene, request, source_action(obj))
    frames = end - start + 1
    loud = frames >= PROGRESS_MIN_FRAMES  # short clips bake in a blink: no progress lines
    phases = baking.bake_steps(scene, obj, request)
    with _sampling_progress(frames, progress) if loud else contextlib.nullcontext():
        while True:
            try:
                fraction, doing = next(phases)
            except StopIteration as finished:
                return finished.value
            if loud:
                progress(f"{fraction:4.0%} {doing[0].lower()}{doing[1:]} ({frames} frames)")


# --- The commands ---------------------------------------------------------------------------

def _save_copy(path: str, compress: bool = False) -> None:
    """Save the open file to ``path`` as it is in memory, without evaluating the baked action
    only to exit (see :func:`saving.save_copy`)."""
    saving.save_copy(path, compress=compress)


def _bake(args, console) -> int:
    compressed = _check_blend(args.input)
    _check_written([args.input], {"--output": args.output, "--report": args.report})
    steps = _read_steps(args.steps)
    written = [args.output.parent] + ([args.report.parent] if args.report is not None else [])
    _remove_abandoned([*written, _system_temp()], console)
    _open(args.input, console)
    outcome = _bake_open_file(args, steps, console)
    report_text = json.dumps(outcome.report, indent=2) + "\n"
    compress = compressed if args.compress is None else args.compress
    _write(args.output, lambda path: _save_copy(path, compress))
    if args.report is not None:
        _write(args.report, lambda path: pathlib.Path(path).write_text(report_text))
    console.say(f"footfall: {outcome.summary()} -> {args.output}")
    return EXIT_OK


def _expand_inputs(items: list[str]) -> tuple[list[pathlib.Path], list[batch.FileResult]]:
    """Files named by paths, folders and glob patterns, each once, in order; and a failed
    result for each path, folder or pattern that names none."""
    found, empty, seen = [], [], set()
    for item in items:
        path = pathlib.Path(item)
        if glob.has_magic(item):
            matches = [pathlib.Path(p) for p in sorted(glob.glob(item, recursive=True))]
            matches = [p for p in matches if p.is_file()]
            reason = f"no .blend file matches '{item}'"
        elif path.is_dir():
            matches = sorted(p for p in path.glob("*.blend") if not p.name.startswith("."))
            reason = f"no .blend file in folder '{item}'"
        else:
            matches = [path] if path.exists() else []
            reason = f"Input file '{item}' does not exist"
        if not matches:
            empty.append(batch.FileResult(path, path, "failed", reason))
        for match in matches:
            if match.resolve() not in seen:
                seen.add(match.resolve())
                found.append(match)
    return found, empty


def _child_command() -> list[str]:
    """How a child process runs ``footfall``: the Blender binary with the same user
    configuration (where the extension is enabled), or, under the bpy wheel, this Python with
    the extension's own wheel entry, which enables this same Footfall from its folder."""
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "--background", "--command", "footfall"]
    # -P: the entry's folder (operators/) stays off the module path.
    return [sys.executable, "-P", str(WHEEL_ENTRY)]


def _child_env(private: pathlib.Path) -> dict:
    """Each child keeps its temporary files (Blender's among them) in its own folder inside the
    batch's, so they go with it. A wheel child also gets its own user folder: it enables
    Footfall from the extension's folder itself. A Blender child keeps the user's
    configuration, where Footfall is enabled."""
    env = dict(os.environ)
    env["TMPDIR"] = str(private)
    if not bpy.app.binary_path:
        env["BLENDER_USER_RESOURCES"] = str(private / "user")
    return env


def _batch_jobs(args, inputs: list[pathlib.Path]) -> list[batch.FileJob]:
    forwarded = []
    if args.armature is not None:
        forwarded += ["--armature", args.armature]
    if args.terrain is not None:
        forwarded += ["--terrain", args.terrain]
    if args.frames is not None:
        forwarded.append(f"--frames={args.frames[0]}:{args.frames[1]}")
    if args.compress is not None:
        forwarded.append("--compress" if args.compress else "--no-compress")
    if args.verbose:
        forwarded.append("--verbose")
    forwarded += _setting_argv(_settings(args))
    jobs, outputs = [], {}
    for path in inputs:
        output = path if args.in_place else args.output_dir / path.name
        if not args.in_place:
            if output.resolve() == path.resolve():
                raise UsageError(
                    f"--output-dir would overwrite the input '{path}': choose another folder, "
                    "or --in-place"
                )
            if output.resolve() in outputs:
                raise UsageError(
                    f"'{outputs[output.resolve()]}' and '{path}' would both be saved as "
                    f"'{output}': bake them into different folders"
                )
        outputs[output.resolve()] = path
        argv = ["bake", str(path), *forwarded]
        if args.steps is not None:
            argv += ["--steps", args.steps.replace("{stem}", path.stem)]
        jobs.append(batch.FileJob(path, output, tuple(argv)))
    if args.report is not None:
        resolved = args.report.resolve()
        if args.report.is_dir():
            raise UsageError(f"--report '{args.report}' is a folder: give a file name")
        if resolved in outputs or resolved in {p.resolve() for p in inputs}:
            raise UsageError("--report must not be one of the inputs or outputs")
    return jobs


def _batch(args, console) -> int:
    if args.output_dir is not None and args.output_dir.exists() and not args.output_dir.is_dir():
        raise UsageError(f"--output-dir '{args.output_dir}' is a file: give a folder")
    inputs, empty = _expand_inputs(args.inputs)
    if not inputs:
        raise UsageError("nothing to bake: " + "; ".join(r.reason for r in empty))
    jobs = _batch_jobs(args, inputs)
    command = _child_command()
    for result in empty:
        console.error(result.reason)
    folders = {job.output.parent for job in jobs}
    if args.report is not None:
        folders.add(args.report.parent)
    _remove_abandoned([*sorted(folders), _system_temp()], console)
    where = "in place" if args.in_place else f"into {args.output_dir}"
    console.say(f"footfall: batch: {len(jobs)} file{'s' if len(jobs) != 1 else ''}, {args.jobs} at a time, {where}")
    outcome = batch.run(jobs, command, args.jobs, args.timeout, _child_env, log=console.say,
                        verbose=args.verbose)
    results = outcome.results + empty
    counts = {status: sum(r.status == status for r in results)
              for status in ("ok", "failed", "interrupted", "not_run")}
    if outcome.interrupted:
        status = "interrupted"
    else:
        status = "ok" if counts["ok"] == len(results) else "failed"
    if args.report is not None:
        _write_json(args.report, {
            "format": "footfall.batch",
            "version": 1,
            "status": status,
            "jobs": args.jobs,
            "blender": bpy.app.version_string,
            "wall_s": round(outcome.wall_s, 3),
            "counts": counts,
            "files": [r.as_json() for r in results],
        })
    written = f"; report {args.report}" if args.report is not None else ""
    if outcome.interrupted:
        console.error(
            f"interrupted: {counts['ok']} baked, {counts['interrupted']} stopped, "
            f"{counts['not_run']} not started; no partial files left{written}"
        )
        return EXIT_INTERRUPTED
    failed = [r for r in results if r.status != "ok"]
    console.say(f"footfall: batch: {counts['ok']} baked, {len(failed)} failed in "
                f"{outcome.wall_s:.1f} s{written}")
    if failed:
        names = ", ".join(r.input.name for r in failed[:5]) + (", ..." if len(failed) > 5 else "")
        console.error(f"{len(failed)} of {len(results)} files failed: {names}")
        return EXIT_FAILED
    return EXIT_OK


def _validate(args, console) -> int:
    _check_written(list(args.inputs), {"--report": args.report})
    steps = _read_steps(args.steps)
    results = []
    for path in args.inputs:
        result = batch.FileResult(path, path)
        started = time.perf_counter()
        try:
            _check_blend(path)
            _open(path, console)
            outcome = _bake_open_file(args, steps, console)
        except Exception as error:  # one file fails alone, a bug included
            reason = str(error) if isinstance(error, FootfallError) else f"internal error {error!r}"
            result.status, result.reason = "failed", reason
            console.error(f"{path}: {reason}")
        else:
            report = outcome.report
            result.status, result.report = "ok", report
            legs = ", ".join(report["legs"])
            console.say(f"footfall: ok: {path}: armature '{report['armature']}', legs {legs}, "
                        f"terrain '{report['terrain']}' ({report['terrain_triangles']} "
                        f"triangles), frames {report['frames'][0]}-{report['frames'][1]}")
        result.wall_s = time.perf_counter() - started
        results.append(result)
    failed = sum(r.status != "ok" for r in results)
    if args.report is not None:
        _write_json(args.report, {
            "format": "footfall.validate",
            "version": 1,
            "status": "failed" if failed else "ok",
            "blender": bpy.app.version_string,
            "files": [dict(r.as_json(), output=None) for r in results],
        })
    return EXIT_FAILED if failed else EXIT_OK


def _detect_steps(args, console) -> int:
    from ..addon import detection

    _check_blend(args.input)
    _check_written([args.input], {"--output": args.output})
    _open(args.input, console)
    obj = _find_armature(args.armature)
    # The frames a bake would cover, unless --frames says otherwise.
    steps = detection.suggest_steps(Subject(bpy.context.scene, obj, _request(args)))
    if not any(steps.values()):
        raise FootfallError(f"No steps found in the animation of '{obj.name}'")
    _write_json(args.output, core_steps.to_json_dict(steps))
    counts = ", ".join(f"{len(s)} of {foot}" for foot, s in sorted(steps.items()))
    console.say(f"footfall: suggested steps for '{obj.name}' ({counts}) -> {args.output}")
    return EXIT_OK


def _report(args, console) -> int:
    from ..addon import measure

    _check_blend(args.input)
    _check_written([args.input], {"--report": args.report})
    _open(args.input, console)
    obj = _find_armature(args.armature)
    numbers = measure.measure(bpy.context.scene, obj, _request(args))
    if args.report is not None:
        _write_json(args.report, numbers)
    first, last = numbers["frames"]
    written = f" -> {args.report}" if args.report is not None else ""
    console.say(f"footfall: measured '{numbers['action']}' against '{numbers['source_action']}' "
                f"on '{numbers['terrain']}', frames {first}-{last}{written}")
    for foot, leg in numbers["legs"].items():
        bend = leg["knee_bend_deg"]
        console.say(
            f"footfall: {foot}: planted error max {leg['plant_error_mm']['max'] or 0:.1f} mm "
            f"(FK {leg['fk_plant_error_mm']['max'] or 0:.1f} mm), slide max "
            f"{leg['slide_mm_per_frame_max']:.1f} mm/frame, swing penetration "
            f"{leg['swing_penetration_frames']} frames deeper than "
            f"{leg['swing_penetration_frames_deeper_than_mm']:g} mm "
            f"(deepest {leg['swing_penetration_mm_max']:.1f} mm), knee {bend['min']:.0f} to "
            f"{bend['max']:.0f} deg"
        )
    return EXIT_OK


COMMANDS = {
    "bake": _bake,
    "batch": _batch,
    "validate": _validate,
    "detect-steps": _detect_steps,
    "report": _report,
}


@contextlib.contextmanager
def _interruptible():
    """Ctrl-C and SIGTERM (a farm cancelling a task) raise KeyboardInterrupt while a command
    runs, whatever the host installed, so that temporaries are removed on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum, frame):
        raise KeyboardInterrupt

    previous = {
        signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
        signal.SIGTERM: signal.signal(signal.SIGTERM, terminate),
    }
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler if handler is not None else signal.SIG_DFL)


def execute(argv: list[str]) -> int:
    """Run a Footfall command line; returns the exit code."""
    try:
        args = build_parser().parse_args(_negative_frames_joined(argv))
    except UsageError as error:
        print(f"{console_module.ERROR_PREFIX}{error}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    except SystemExit as done:  # --help
        return int(done.code or 0)
    with console_module.blender_output_kept_back(args.verbose) as console:
        try:
            with _interruptible():
                return COMMANDS[args.command](args, console)
        except UsageError as error:
            console.error(str(error))
            return EXIT_USAGE
        except FootfallError as error:
            console.error(str(error))
            return EXIT_FAILED
        except KeyboardInterrupt:
            console.error(f"interrupted; {args.command} stopped, no partial files left")
            return EXIT_INTERRUPTED
        except Exception as error:  # a bug: one line, the traceback on request
            if os.environ.get("FOOTFALL_DEBUG"):
                traceback.print_exc(file=console.err)
            console.error(f"internal error {error!r} (set FOOTFALL_DEBUG=1 for the traceback)")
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
