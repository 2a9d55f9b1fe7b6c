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
failed), 2 wrong arguments, 130 interrupted. A failure prints one line, ``footfall: error:
...``, on stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import json
import math
import os
import pathlib
import signal
import sys
import tempfile
import threading
import time
import traceback

import bpy

from ..addon import baking, batch, saving
from ..addon.core import steps as core_steps
from ..addon.core.errors import FootfallError
from ..addon.properties import FOOTFALL_PG_settings

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Under the bpy wheel there is no Blender binary: the same commands run from this script.
WHEEL_ENTRY = ROOT / "tools" / "footfall_cli.py"
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
# Clips of this many frames or more print progress lines: one per bake phase and, while the FK
# is sampled through the depsgraph, one every PROGRESS_CHUNK frames.
PROGRESS_CHUNK, PROGRESS_MIN_FRAMES = 100, 300


class UsageError(Exception):
    """The command line itself is wrong."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _prog() -> str:
    if bpy.app.binary_path:
        return "blender --background --command footfall"
    return "python tools/footfall_cli.py"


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


def _setting_properties():
    """The bake settings of ``Object.footfall`` (FOOTFALL_PG_settings), as RNA properties:
    its numbers. (The rest is the terrain and legs, which have options of their own, the
    last report and display toggles such as the overlay.)"""
    return [p for p in FOOTFALL_PG_settings.bl_rna.properties if p.type in {'FLOAT', 'INT'}]


def _is_angle(prop) -> bool:
    return prop.type == 'FLOAT' and prop.unit == 'ROTATION'


def _in_user_units(prop, value: float) -> float:
    """Angles are given in degrees, as the panel shows them; everything else as stored."""
    return math.degrees(value) if _is_angle(prop) else value


def _setting_type(prop):
    """argparse type of one setting: a number in the panel's units, inside its limits."""
    def parse(text: str):
        try:
            value = int(text) if prop.type == 'INT' else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        stored = math.radians(value) if _is_angle(prop) else value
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
        unit = _UNITS.get(prop.unit, "N" if prop.type == 'INT' else "X")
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
        setattr(obj.footfall, name, math.radians(value) if _is_angle(prop) else value)


# --- The parser ---------------------------------------------------------------------------

def _add_scene_options(parser, terrain=True) -> None:
    parser.add_argument("--armature", metavar="NAME",
                        help="armature object (default: the active armature, or the only one)")
    if terrain:
        parser.add_argument("--terrain", metavar="COLLECTION",
                            help="collection of ground meshes (default: the armature's Terrain "
                            "setting)")
    parser.add_argument("--frames", metavar="START:END", type=_frame_range,
                        help="frame range (default: the scene's; detect-steps: the whole "
                        "animation); write --frames=-10:50 for a negative start")


def _add_bake_options(parser, steps_help) -> None:
    _add_scene_options(parser)
    parser.add_argument("--steps", metavar="STEPS.json", help=steps_help)
    _add_setting_options(parser)


def build_parser() -> argparse.ArgumentParser:
    prog = _prog()
    parser = _Parser(
        prog=prog,
        description="Footfall: bake walks onto terrain, headless.",
        epilog="Exit codes: 0 success, 1 failed (batch, validate: a file failed), 2 wrong "
        "arguments, 130 interrupted.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True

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
    _add_bake_options(bake, "footfall.steps JSON to use instead of the steps stored in the file")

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
    _add_bake_options(run, "steps JSON for every file; {stem} is replaced by the input's name "
                      "without .blend (steps/{stem}.json)")

    validate = commands.add_parser(
        "validate", help="check that .blend files can be baked (saves nothing)",
        description="Check that each INPUT can be baked: armature, legs, steps, terrain, frame "
        "range. It runs the bake and saves nothing, so it says exactly what a bake would.",
    )
    validate.add_argument("inputs", nargs="+", metavar="INPUT.blend", type=pathlib.Path)
    validate.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                          help="write each file's status, reason and quality numbers as JSON")
    _add_bake_options(validate, "footfall.steps JSON to check instead of the steps in the file")

    detect = commands.add_parser(
        "detect-steps", help="suggest the steps of a .blend file, as steps JSON",
        description="Find when each foot plants and lifts in the armature's animation and write "
        "them as footfall.steps JSON, to review and pass to 'bake --steps'.",
    )
    detect.add_argument("input", metavar="INPUT.blend", type=pathlib.Path)
    detect.add_argument("--output", required=True, metavar="STEPS.json", type=pathlib.Path,
                        help="where to write the suggested steps")
    _add_scene_options(detect, terrain=False)

    report = commands.add_parser(
        "report", help="measure a baked .blend file",
        description="Measure the Footfall bake the armature in INPUT plays against its source "
        "action: the bake report's per-leg numbers, from the file as Blender plays it.",
    )
    report.add_argument("input", metavar="BAKED.blend", type=pathlib.Path)
    report.add_argument("--report", metavar="REPORT.json", type=pathlib.Path,
                        help="write the numbers as JSON (a summary is printed either way)")
    _add_scene_options(report)
    return parser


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


def _write(path: pathlib.Path, write) -> None:
    try:
        _write_atomically(path, write)
    except (OSError, RuntimeError) as error:
        raise FootfallError(f"Cannot write '{path}': {error}") from None


def _write_json(path: pathlib.Path, data: dict) -> None:
    text = json.dumps(data, indent=2) + "\n"
    _write(path, lambda temporary: pathlib.Path(temporary).write_text(text))


def _check_input(path: pathlib.Path) -> None:
    if not path.is_file():
        raise FootfallError(f"Input file '{path}' does not exist")


def _check_written(inputs: list[pathlib.Path], written: dict) -> None:
    """Refuse written paths that are folders, inputs or each other, before any work."""
    resolved_inputs = {p.resolve() for p in inputs}
    seen = {}
    for option, path in written.items():
        if path is None:
            continue
        if path.is_dir():
            raise FootfallError(f"{option} '{path}' is a folder: give a file name")
        if path.resolve() in resolved_inputs:
            raise FootfallError(f"{option} must not be the input file: the input is never overwritten")
        if path.resolve() in seen:
            raise FootfallError(f"{seen[path.resolve()]} and {option} must be different files")
        seen[path.resolve()] = option


def _open(path: pathlib.Path) -> None:
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), load_ui=False)
    except RuntimeError as error:
        reason = str(error).strip().splitlines()[0].removeprefix("Error: ")
        raise FootfallError(f"Cannot open '{path}' as a .blend file: {reason}") from None


def _read_steps(path: str | None) -> core_steps.StepsByFoot | None:
    if path is None:
        return None
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise FootfallError(f"Cannot read steps file '{path}': {error}") from None
    return core_steps.from_json_text(text, source=f"Steps file '{path}'")


def _request(args, steps=None) -> baking.BakeRequest:
    start, end = args.frames if args.frames else (None, None)
    return baking.BakeRequest(
        frame_start=start, frame_end=end, terrain=getattr(args, "terrain", None), steps=steps
    )


def _progress(text: str) -> None:
    print(f"{batch.PROGRESS_PREFIX}{text}", flush=True)


@contextlib.contextmanager
def _sampling_progress(total: int):
    """A progress line every chunk of frames while the FK pose is sampled through the
    depsgraph (the slow path, for rigs with constraints or drivers): it steps one
    ``frame_set`` a frame, which a frame-change handler counts without the bake knowing."""
    seen = [0]

    def count(_scene, _depsgraph=None):
        seen[0] += 1
        if seen[0] < total and seen[0] % PROGRESS_CHUNK == 0:
            _progress(f"sampled {seen[0]}/{total} frames")

    bpy.app.handlers.frame_change_post.append(count)
    try:
        yield
    finally:
        bpy.app.handlers.frame_change_post.remove(count)


def _bake_open_file(args, steps) -> baking.BakeOutcome:
    """Bake the armature of the open file as ``args`` say (settings set in memory only),
    with progress lines for long clips."""
    obj = _find_armature(args.armature)
    _apply_settings(obj, _settings(args))
    request = _request(args, steps)
    scene = bpy.context.scene
    start, end = baking.requested_range(scene, request)
    frames = end - start + 1
    loud = frames >= PROGRESS_MIN_FRAMES  # short clips bake in a blink: no progress lines
    phases = baking.bake_steps(scene, obj, request)
    with _sampling_progress(frames) if loud else contextlib.nullcontext():
        while True:
            try:
                fraction, doing = next(phases)
            except StopIteration as finished:
                return finished.value
            if loud:
                _progress(f"{fraction:4.0%} {doing[0].lower()}{doing[1:]} ({frames} frames)")


# --- The commands ---------------------------------------------------------------------------

def _save_copy(path: str, compress: bool = False) -> None:
    """Save the open file to ``path`` as it is in memory, without evaluating the baked action
    only to exit (see :func:`saving.save_copy`)."""
    saving.save_copy(path, compress=compress)


def _bake(args) -> int:
    _check_input(args.input)
    _check_written([args.input], {"--output": args.output, "--report": args.report})
    steps = _read_steps(args.steps)
    _open(args.input)
    outcome = _bake_open_file(args, steps)
    report_text = json.dumps(outcome.report, indent=2) + "\n"
    _write(args.output, _save_copy)
    if args.report is not None:
        _write(args.report, lambda path: pathlib.Path(path).write_text(report_text))
    print(f"footfall: {outcome.summary()} -> {args.output}", flush=True)
    return EXIT_OK


def _expand_inputs(items: list[str]) -> tuple[list[pathlib.Path], list[batch.FileResult]]:
    """Files named by paths, folders and glob patterns, each once, in order; and a failed
    result for each folder or pattern that names none."""
    found, empty, seen = [], [], set()
    for item in items:
        path = pathlib.Path(item)
        if glob.has_magic(item):
            matches = [pathlib.Path(p) for p in sorted(glob.glob(item, recursive=True))]
            matches = [p for p in matches if p.is_file()]
        elif path.is_dir():
            matches = sorted(p for p in path.glob("*.blend") if not p.name.startswith("."))
        else:
            matches = [path]
        if not matches:
            empty.append(batch.FileResult(path, path, "failed", f"no .blend file matches '{item}'"))
        for match in matches:
            if match.resolve() not in seen:
                seen.add(match.resolve())
                found.append(match)
    return found, empty


def _child_command() -> list[str]:
    """How a child process runs ``footfall``: the Blender binary with the same user
    configuration (where the extension is enabled), or, under the bpy wheel, this Python
    with ``tools/footfall_cli.py``."""
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "--background", "--command", "footfall"]
    if not WHEEL_ENTRY.is_file():
        raise FootfallError(
            f"batch under the bpy wheel needs {WHEEL_ENTRY} (the source tree's tools/): run it "
            "from a Footfall checkout, or from Blender"
        )
    return [sys.executable, str(WHEEL_ENTRY)]


def _child_env(private: pathlib.Path) -> dict | None:
    """A wheel child gets its own user and temporary folders (removed after the batch); a
    Blender child keeps the user's configuration, where Footfall is enabled."""
    if bpy.app.binary_path:
        return None
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(private / "user")
    env["TMPDIR"] = str(private)
    return env


def _batch_jobs(args, inputs: list[pathlib.Path]) -> list[batch.FileJob]:
    forwarded = []
    if args.armature is not None:
        forwarded += ["--armature", args.armature]
    if args.terrain is not None:
        forwarded += ["--terrain", args.terrain]
    if args.frames is not None:
        forwarded.append(f"--frames={args.frames[0]}:{args.frames[1]}")
    forwarded += _setting_argv(_settings(args))
    jobs, outputs = [], {}
    for path in inputs:
        output = path if args.in_place else args.output_dir / path.name
        if not args.in_place:
            if output.resolve() == path.resolve():
                raise FootfallError(
                    f"--output-dir would overwrite the input '{path}': choose another folder, "
                    "or --in-place"
                )
            if output.resolve() in outputs:
                raise FootfallError(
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
            raise FootfallError(f"--report '{args.report}' is a folder: give a file name")
        if resolved in outputs or resolved in {p.resolve() for p in inputs}:
            raise FootfallError("--report must not be one of the inputs or outputs")
    return jobs


def _batch(args) -> int:
    if args.output_dir is not None and args.output_dir.exists() and not args.output_dir.is_dir():
        raise FootfallError(f"--output-dir '{args.output_dir}' is a file: give a folder")
    inputs, empty = _expand_inputs(args.inputs)
    jobs = _batch_jobs(args, [p for p in inputs if p.is_file()])
    command = _child_command()
    where = "in place" if args.in_place else f"into {args.output_dir}"
    print(f"footfall: batch: {len(jobs)} files, {args.jobs} at a time, {where}", flush=True)
    outcome = batch.run(jobs, command, args.jobs, args.timeout, _child_env)
    baked = {r.input: r for r in outcome.results}
    results = [
        baked.get(p) or batch.FileResult(p, p, "failed", f"Input file '{p}' does not exist")
        for p in inputs
    ] + empty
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
        print(
            f"footfall: error: interrupted: {counts['ok']} baked, {counts['interrupted']} "
            f"stopped, {counts['not_run']} not started; no partial files left{written}",
            file=sys.stderr, flush=True,
        )
        return EXIT_INTERRUPTED
    failed = [r for r in results if r.status != "ok"]
    print(f"footfall: batch: {counts['ok']} baked, {len(failed)} failed in "
          f"{outcome.wall_s:.1f} s{written}", flush=True)
    if failed:
        names = ", ".join(r.input.name for r in failed[:5]) + (", ..." if len(failed) > 5 else "")
        print(f"footfall: error: {len(failed)} of {len(results)} files failed: {names}",
              file=sys.stderr, flush=True)
        return EXIT_FAILED
    return EXIT_OK


def _validate(args) -> int:
    _check_written(list(args.inputs), {"--report": args.report})
    steps = _read_steps(args.steps)
    results = []
    for path in args.inputs:
        result = batch.FileResult(path, path)
        started = time.perf_counter()
        try:
            _check_input(path)
            _open(path)
            outcome = _bake_open_file(args, steps)
        except Exception as error:  # one file fails alone, a bug included
            reason = str(error) if isinstance(error, FootfallError) else f"internal error {error!r}"
            result.status, result.reason = "failed", reason
            print(f"footfall: error: {path}: {reason}", file=sys.stderr, flush=True)
        else:
            report = outcome.report
            result.status, result.report = "ok", report
            legs = ", ".join(report["legs"])
            print(f"footfall: ok: {path}: armature '{report['armature']}', legs {legs}, "
                  f"terrain '{report['terrain']}' ({report['terrain_triangles']} triangles), "
                  f"frames {report['frames'][0]}-{report['frames'][1]}", flush=True)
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


def _detect_steps(args) -> int:
    from ..addon import detection

    _check_input(args.input)
    _check_written([args.input], {"--output": args.output})
    _open(args.input)
    obj = _find_armature(args.armature)
    scene = bpy.context.scene
    # Default: the detector's own, every keyed frame of the animation.
    frames = None
    if args.frames is not None:
        frames = baking.frame_range(scene, baking.source_action(obj), _request(args))
    steps = detection.suggest_steps(scene, obj, frames)
    if not any(steps.values()):
        raise FootfallError(f"No steps found in the animation of '{obj.name}'")
    _write_json(args.output, core_steps.to_json_dict(steps))
    counts = ", ".join(f"{len(s)} of {foot}" for foot, s in sorted(steps.items()))
    print(f"footfall: suggested steps for '{obj.name}' ({counts}) -> {args.output}", flush=True)
    return EXIT_OK


def _report(args) -> int:
    from ..addon import measure

    _check_input(args.input)
    _check_written([args.input], {"--report": args.report})
    _open(args.input)
    obj = _find_armature(args.armature)
    numbers = measure.measure(bpy.context.scene, obj, _request(args))
    if args.report is not None:
        _write_json(args.report, numbers)
    first, last = numbers["frames"]
    written = f" -> {args.report}" if args.report is not None else ""
    print(f"footfall: measured '{numbers['action']}' against '{numbers['source_action']}' on "
          f"'{numbers['terrain']}', frames {first}-{last}{written}", flush=True)
    for foot, leg in numbers["legs"].items():
        bend = leg["knee_bend_deg"]
        print(f"footfall: {foot}: planted error max {leg['plant_error_mm']['max'] or 0:.1f} mm "
              f"(FK {leg['fk_plant_error_mm']['max'] or 0:.1f} mm), slide max "
              f"{leg['slide_mm_per_frame_max']:.1f} mm/frame, swing penetration "
              f"{leg['swing_penetration_frames']} frames, knee {bend['min']:.0f} to "
              f"{bend['max']:.0f} deg", flush=True)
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
        args = build_parser().parse_args(argv)
    except UsageError as error:
        print(f"footfall: error: {error}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    except SystemExit as done:  # --help
        return int(done.code or 0)
    try:
        with _interruptible():
            return COMMANDS[args.command](args)
    except FootfallError as error:
        print(f"footfall: error: {error}", file=sys.stderr, flush=True)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"footfall: error: interrupted; {args.command} stopped, no partial files left",
              file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except Exception as error:  # a bug: one line, the traceback on request
        if os.environ.get("FOOTFALL_DEBUG"):
            traceback.print_exc()
        print(
            f"footfall: error: internal error {error!r} (set FOOTFALL_DEBUG=1 for the traceback)",
            file=sys.stderr, flush=True,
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
