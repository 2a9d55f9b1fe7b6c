"""The command line as a user runs it, each case in its own process: the exit code of the
README's table, the one ``footfall: error:`` line on stderr, and nothing on stdout or stderr that
is not Footfall's (Blender's own output is printed from C: only a separate process shows it)."""

import hashlib
import json
import sys

import pytest

from harness import bpy, not_footfalls, run_cli, save_walk

SHIFT = 20  # frames the "shifted" file's action starts before frame 1


@pytest.fixture(scope="module")
def files(tmp_path_factory, footfall, walk_scene_module):
    """A good input, one keyed from frame -19, and inputs that are not .blend files."""
    folder = tmp_path_factory.mktemp("inputs")
    save_walk(footfall, walk_scene_module, folder / "shot.blend")
    save_walk(footfall, walk_scene_module, folder / "shifted.blend", shift=SHIFT)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    (folder / "text.blend").write_text("a text file, renamed\n")
    (folder / "truncated.blend").write_bytes((folder / "shot.blend").read_bytes()[:4000])
    (folder / "folder.blend").mkdir()
    (folder / "bad.json").write_text('{"format": "footfall.steps", "version": 1, "feet": {')
    (folder / "again").mkdir()
    (folder / "again" / "shot.blend").write_bytes((folder / "shot.blend").read_bytes())
    return folder


def _digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir() if p.is_file()}


def _check(done, code, message):
    """The exit code, one error line that says ``message``, and only Footfall's lines."""
    errors = [line for line in done.stderr.splitlines() if line.startswith("footfall: error: ")]
    assert done.returncode == code, done.stdout + done.stderr
    assert len(errors) == 1 and message in errors[0], done.stderr
    assert not not_footfalls(done.stdout) and not not_footfalls(done.stderr), done.stdout + done.stderr


CASES = {
    # id: (argv, exit code, message)
    "no-command": ([], 2, "required: COMMAND"),
    "unknown-command": (["frobnicate"], 2, "invalid choice: 'frobnicate'"),
    "bake-alone": (["bake"], 2, "required: INPUT.blend, --output"),
    "no-output": (["bake", "{in}/shot.blend"], 2, "required: --output"),
    "bad-frames": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--frames", "1-20"], 2,
                   "is not START:END"),
    "setting-out-of-range": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend",
                              "--max-extension", "2"], 2, "outside the setting's range (from 0.5 to 1)"),
    "missing-input": (["bake", "{in}/nope.blend", "--output", "{out}/o.blend"], 2, "does not exist"),
    "text-named-blend": (["bake", "{in}/text.blend", "--output", "{out}/o.blend"], 2,
                         "is not a .blend file (judged by its content"),
    "input-is-folder": (["bake", "{in}/folder.blend", "--output", "{out}/o.blend"], 2, "is a folder"),
    "output-is-input": (["bake", "{in}/shot.blend", "--output", "{in}/shot.blend"], 2,
                        "--output must not be the input file"),
    "report-is-output": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--report",
                          "{out}/o.blend"], 2, "--output and --report must be different files"),
    "output-is-folder": (["bake", "{in}/shot.blend", "--output", "{in}"], 2, "is a folder: give a file name"),
    "missing-steps": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--steps",
                       "{in}/nope.json"], 2, "Steps file"),
    "unknown-armature": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--armature",
                          "Nobody"], 1, "No object named 'Nobody'"),
    "unknown-terrain": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--terrain", "Moon"],
                        1, "No collection named 'Moon'"),
    "malformed-steps": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--steps",
                         "{in}/bad.json"], 1, "not valid JSON"),
    "output-cannot-be-written": (["bake", "{in}/shot.blend", "--output", "{in}/bad.json/o.blend"], 1,
                                 "Cannot write"),
    "frames-outside": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--frames", "1:9999"],
                       1, "outside action 'Walk'"),
    "negative-frames-outside": (["bake", "{in}/shot.blend", "--output", "{out}/o.blend", "--frames",
                                 "-10:50"], 1, "Frames -10 to 50 are outside action 'Walk'"),
    "detect-missing-input": (["detect-steps", "{in}/nope.blend", "--output", "{out}/s.json"], 2,
                             "does not exist"),
    "detect-text-named-blend": (["detect-steps", "{in}/text.blend", "--output", "{out}/s.json"], 2,
                                "is not a .blend file"),
    "detect-output-is-input": (["detect-steps", "{in}/shot.blend", "--output", "{in}/shot.blend"], 2,
                               "must not be the input file"),
    "report-missing-input": (["report", "{in}/nope.blend"], 2, "does not exist"),
    "report-text-named-blend": (["report", "{in}/text.blend"], 2, "is not a .blend file"),
    "report-overwrites-input": (["report", "{in}/shot.blend", "--report", "{in}/shot.blend"], 2,
                                "must not be the input file"),
    "report-not-baked": (["report", "{in}/shot.blend"], 1, "is not a Footfall bake"),
    "validate-missing-input": (["validate", "{in}/shot.blend", "{in}/nope.blend"], 1, "does not exist"),
    "batch-nothing-matches": (["batch", "{in}/none*.blend", "--output-dir", "{out}/baked"], 2,
                              "nothing to bake: no .blend file matches"),
    "batch-missing-input": (["batch", "{in}/nope.blend", "--output-dir", "{out}/baked"], 2,
                            "nothing to bake: Input file"),
    "batch-output-dir-is-file": (["batch", "{in}/shot.blend", "--output-dir", "{in}/bad.json"], 2,
                                 "is a file: give a folder"),
    "batch-output-dir-is-input-folder": (["batch", "{in}/shot.blend", "--output-dir", "{in}"], 2,
                                         "would overwrite the input"),
    "batch-same-names": (["batch", "{in}/shot.blend", "{in}/again/shot.blend", "--output-dir",
                          "{out}/baked"], 2, "would both be saved as"),
    "batch-no-output": (["batch", "{in}/shot.blend"], 2, "one of the arguments --output-dir --in-place"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_each_case_exits_with_its_code_and_one_line(files, tmp_path, case):
    argv, code, message = CASES[case]
    before = _digests(files)
    done = run_cli(*(a.format(**{"in": files, "out": tmp_path}) for a in argv))
    _check(done, code, message)
    assert not list(tmp_path.iterdir()), "a failed command wrote something"
    assert _digests(files) == before, "an input changed"


def test_negative_frames_bake(files, tmp_path):
    report = tmp_path / "r.json"
    done = run_cli("bake", files / "shifted.blend", "--output", tmp_path / "o.blend",
                   "--frames", "-10:20", "--report", report)
    assert done.returncode == 0, done.stderr
    assert json.loads(report.read_text())["frames"] == [-10, 20]
    assert done.stderr == "" and not not_footfalls(done.stdout)


def test_a_bake_prints_only_its_own_lines_unless_verbose(files, tmp_path):
    done = run_cli("bake", files / "shot.blend", "--output", tmp_path / "o.blend")
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert done.stdout.splitlines() == [line for line in done.stdout.splitlines()
                                        if line.startswith("footfall: Baked 'Walk.footfall'")]
    loud = run_cli("bake", files / "shot.blend", "--output", tmp_path / "o2.blend", "--verbose")
    assert loud.returncode == 0, loud.stderr
    assert "Read blend" in loud.stdout + loud.stderr, "--verbose lets Blender's own lines through"


def test_a_file_blender_cannot_read_shows_what_blender_said(files, tmp_path):
    done = run_cli("bake", files / "truncated.blend", "--output", tmp_path / "o.blend")
    _check(done, 2, f"Cannot open '{files / 'truncated.blend'}' as a .blend file")
    said = [line for line in done.stderr.splitlines() if line.startswith("footfall: blender: ")]
    assert any("truncated.blend" in line for line in said), done.stderr
    assert done.stderr.splitlines()[-1].startswith("footfall: error: ")
    assert not list(tmp_path.iterdir())


def test_a_batch_glob_that_matches_nothing_says_so_on_stderr(files, tmp_path):
    report = tmp_path / "r.json"
    done = run_cli("batch", files / "shot.blend", files / "none*.blend", "--output-dir",
                   tmp_path / "baked", "--report", report)
    assert done.returncode == 1, done.stderr
    assert done.stderr.splitlines() == [
        f"footfall: error: no .blend file matches '{files / 'none*.blend'}'",
        "footfall: error: 1 of 2 files failed: none*.blend",
    ]
    assert not not_footfalls(done.stdout)
    entries = json.loads(report.read_text())["files"]
    assert [e["status"] for e in entries] == ["ok", "failed"]
    assert entries[0]["report"]["format"] == "footfall.report" and (tmp_path / "baked" / "shot.blend").is_file()


def test_help_prints_usage_and_exits_zero(files):
    done = run_cli("bake", "--help")
    assert done.returncode == 0 and done.stdout.startswith("usage: ") and done.stderr == ""


def test_python_without_bpy_gets_one_line(files):
    """``python3 tools/footfall_cli.py --help`` where python3 has no bpy (3.12, say): one line
    that says what to run instead, no traceback. (-S: this Python without its site-packages.)"""
    done = run_cli("--help", python=(sys.executable, "-S"))
    assert done.returncode == 1
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("footfall: error: this Python ("), done.stderr
    assert "cannot import bpy" in lines[0] and "3.11" in lines[0] and "3.13" in lines[0]
    assert "blender --background --command footfall" in lines[0]
