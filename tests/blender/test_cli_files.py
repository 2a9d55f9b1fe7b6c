"""Files a pipeline can keep: compressed output, nothing left in the temporary folder, and
what a killed bake leaves (a temporary named for its process) removed by the next one, while a
live bake's temporary is left alone."""

import json
import os
import pathlib
import subprocess
import sys
import time

import pytest

from harness import ROOT, bpy, not_footfalls, run_cli, save_walk

ZSTD_MAGIC, BLEND_HEADER = b"\x28\xb5\x2f\xfd", b"BLENDER"

# A process held inside its save: Blender has written the temporary output, and Footfall has
# not yet renamed it into place. An audit hook sees the rename coming (os.replace raises
# "os.rename") and waits there until told to go on, so a kill lands at that moment for certain.
# (Only where HELD is set: a batch's every process gets it, through sitecustomize.)
HOLD_IN_SAVE = """
import os, pathlib, sys, time
if "HELD" in os.environ:
    held, go = pathlib.Path(os.environ["HELD"]), pathlib.Path(os.environ["GO"])

    def hold_before_the_rename(event, args):
        if event == "os.rename" and ".footfall-" in os.fspath(args[0]) and os.fspath(args[0]).endswith(".blend"):
            held.write_text(os.fspath(args[0]))
            while not go.exists():
                time.sleep(0.05)

    sys.addaudithook(hold_before_the_rename)
"""
# The command line, held so.
HELD_IN_SAVE = HOLD_IN_SAVE + """
sys.path.insert(0, {tools!r})
import blender_env
sys.exit(blender_env.run_cli(sys.argv[1:]))
"""


# The command line held inside Blender's own write. Blender writes a .blend to "<name>@" and
# renames it when done: that name made a named pipe beforehand, which no one reads, opening it
# for writing blocks, so a kill lands while Blender writes, for certain.
HELD_IN_BLENDERS_WRITE = """
import os, pathlib, sys
sys.path.insert(0, {tools!r})
import blender_env
held = pathlib.Path(os.environ["HELD"])
os.environ.setdefault("BLENDER_USER_RESOURCES", str(blender_env.private_folder() / "user"))
os.environ["TMPDIR"] = str(blender_env.private_folder())
footfall = blender_env.enable_footfall()
temporaries = footfall.addon.temporaries
named = temporaries.temporary_file

def held_in_the_write(final, mark=None):
    temporary = named(final, mark)
    if temporary.suffix == ".blend":
        os.mkfifo(str(temporary) + "@")
        held.write_text(str(temporary) + "@")
    return temporary

temporaries.temporary_file = held_in_the_write
sys.exit(footfall.operators.cli.execute(sys.argv[1:]))
"""


@pytest.fixture(scope="module")
def shots(tmp_path_factory, footfall, walk_scene_module):
    folder = tmp_path_factory.mktemp("shots")
    save_walk(footfall, walk_scene_module, folder / "plain.blend")
    save_walk(footfall, walk_scene_module, folder / "packed.blend", compress=True)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return folder


def _starts(path):
    return path.read_bytes()[:7]


# --- Compression ------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "shot, option, compressed",
    [("plain", None, False), ("plain", "--compress", True), ("packed", None, True),
     ("packed", "--no-compress", False)],
    ids=["plain-stays-plain", "compress", "compressed-stays-compressed", "no-compress"],
)
def test_compression_is_the_inputs_unless_asked(footfall, shots, tmp_path, capsys, shot, option, compressed):
    assert _starts(shots / "packed.blend").startswith(ZSTD_MAGIC)
    out = tmp_path / "baked.blend"
    argv = ["bake", str(shots / f"{shot}.blend"), "--output", str(out)] + ([option] if option else [])
    assert footfall.operators.cli.execute(argv) == 0, capsys.readouterr().err
    assert _starts(out).startswith(ZSTD_MAGIC) == compressed
    assert _starts(out) == BLEND_HEADER or compressed
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    assert bpy.data.objects["Walker"].animation_data.action.name == "Walk.footfall"


def test_batch_passes_compress_on(footfall, shots, tmp_path, capsys):
    code = footfall.operators.cli.execute(
        ["batch", str(shots / "plain.blend"), "--output-dir", str(tmp_path), "--compress"]
    )
    assert code == 0, capsys.readouterr().err
    assert _starts(tmp_path / "plain.blend").startswith(ZSTD_MAGIC)


# --- The temporary folder ---------------------------------------------------------------------

def test_a_bake_and_a_batch_leave_the_temporary_folder_as_they_found_it(shots, tmp_path):
    temp = tmp_path / "temp"
    temp.mkdir()
    (temp / "someone_elses.txt").write_text("not Footfall's")
    env = dict(os.environ, TMPDIR=str(temp))
    env.pop("BLENDER_USER_RESOURCES", None)  # the command line makes its own, in the temp folder
    before = sorted(os.listdir(temp))
    done = run_cli("bake", shots / "plain.blend", "--output", tmp_path / "out" / "one.blend",
                   "--report", tmp_path / "one.json", env=env)
    assert done.returncode == 0, done.stderr
    assert sorted(os.listdir(temp)) == before
    done = run_cli("batch", shots, "--output-dir", tmp_path / "batch", "--jobs", "2", "--report",
                   tmp_path / "batch.json", env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "batch.json").read_text())["counts"]["ok"] == 2
    assert sorted(os.listdir(temp)) == before


# --- What a kill leaves -----------------------------------------------------------------------

def _held_bake(shot, output, tmp_path, env):
    """A bake held inside its save; returns the process and its temporary output."""
    held, go = tmp_path / "held", tmp_path / "go"
    script = HELD_IN_SAVE.format(tools=str(ROOT / "tools"))
    process = subprocess.Popen(
        [sys.executable, "-c", script, "bake", str(shot), "--output", str(output)],
        env=dict(env, HELD=str(held), GO=str(go)), stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    return process, _held_at(held, process), go


def _held_at(held, process, seconds=120):
    """Wait for ``process`` (or a child of it) to be held, and return the path it wrote to
    ``held``: where it is held."""
    deadline = time.monotonic() + seconds
    while not (held.exists() and held.read_text()):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the bake never reached its save"
        time.sleep(0.05)
    return pathlib.Path(held.read_text())


@pytest.fixture
def temp_env(tmp_path):
    """The processes' own temporary folder, so that only theirs are in it."""
    temp = tmp_path / "temp"
    temp.mkdir()
    env = dict(os.environ, TMPDIR=str(temp))
    env.pop("BLENDER_USER_RESOURCES", None)
    return temp, env


def _removals(stdout: str) -> list[str]:
    return [line for line in stdout.splitlines() if line.startswith("footfall: removed")]


def _removal(folder, *names) -> str:
    """The line a bake says for the abandoned temporaries ``names`` it removed in ``folder``."""
    return (f"footfall: removed {len(names)} temporary file(s) that Footfall processes no longer "
            f"running left in {folder}: {', '.join(names)}")


def test_a_bake_killed_in_its_save_leaves_a_temporary_that_the_next_bake_removes(
    shots, tmp_path, temp_env
):
    temp, env = temp_env
    out = tmp_path / "out"
    process, temporary, _ = _held_bake(shots / "plain.blend", out / "shot.blend", tmp_path, env)
    assert temporary.parent == out and temporary.is_file()
    assert temporary.name.startswith(".shot.footfall-") and f"-{process.pid}-" in temporary.name
    process.kill()
    process.communicate()
    assert process.returncode == -9
    assert sorted(out.iterdir()) == [temporary], "the final output must not appear"
    assert len(os.listdir(temp)) == 1, "the killed process's own temporary folder"
    left = temp / os.listdir(temp)[0]

    done = run_cli("bake", shots / "plain.blend", "--output", out / "next.blend", env=env)
    assert done.returncode == 0, done.stderr
    assert not not_footfalls(done.stdout) and done.stderr == ""
    assert _removals(done.stdout) == [_removal(out, temporary.name), _removal(temp, left.name)]
    assert sorted(p.name for p in out.iterdir()) == ["next.blend"]
    assert os.listdir(temp) == []


def test_a_bake_killed_inside_blenders_write_leaves_its_at_file_that_the_next_bake_removes(
    shots, tmp_path, temp_env
):
    temp, env = temp_env
    out, held = tmp_path / "out", tmp_path / "held"
    out.mkdir()
    process = subprocess.Popen(
        [sys.executable, "-c", HELD_IN_BLENDERS_WRITE.format(tools=str(ROOT / "tools")), "bake",
         str(shots / "plain.blend"), "--output", str(out / "shot.blend")],
        env=dict(env, HELD=str(held)), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )
    writing = _held_at(held, process)
    time.sleep(1.0)
    assert process.poll() is None, "the bake was to be held inside Blender's write"
    process.kill()
    process.communicate()
    assert process.returncode == -9
    # Blender's half-written file is all there is: no Footfall temporary, no final output.
    assert sorted(out.iterdir()) == [writing] and writing.name.endswith(".blend@")
    assert f"-{process.pid}-" in writing.name
    left, = os.listdir(temp)  # the killed process's own temporary folder

    done = run_cli("bake", shots / "plain.blend", "--output", out / "next.blend", env=env)
    assert done.returncode == 0, done.stderr
    assert _removals(done.stdout) == [_removal(out, writing.name), _removal(temp, left)]
    assert sorted(p.name for p in out.iterdir()) == ["next.blend"]
    assert os.listdir(temp) == []


def test_a_live_bakes_temporary_is_left_alone(shots, tmp_path, temp_env):
    temp, env = temp_env
    out = tmp_path / "out"
    process, temporary, go = _held_bake(shots / "plain.blend", out / "shot.blend", tmp_path, env)
    try:
        done = run_cli("bake", shots / "packed.blend", "--output", out / "other.blend", env=env)
        assert done.returncode == 0, done.stderr
        assert "footfall: removed" not in done.stdout
        assert temporary.is_file()
        batch = run_cli("batch", shots / "packed.blend", "--output-dir", out / "more", env=env)
        assert batch.returncode == 0, batch.stderr
        assert "footfall: removed" not in batch.stdout and temporary.is_file()
    finally:
        go.touch()
        stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["more", "other.blend", "shot.blend"]
    assert os.listdir(temp) == []


def test_only_abandoned_temporaries_are_removed(footfall, tmp_path):
    """Footfall's names, with the PID of a process that has finished, of one that runs, and of
    another host; and a user's file that looks a little like one."""
    temporaries = footfall.addon.temporaries
    finished = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True, check=True)
    gone = int(finished.stdout)
    living = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        host = temporaries.HOST
        abandoned = [
            f".shot.footfall-{host}-{gone}-0123abcd.blend",
            f".shot.footfall-{host}-{gone}-0123abcd.blend@",
            f".report.footfall-{host}-{gone}-4567cdef.json",
            f"..shot.footfall-{host}-{living.pid}-89abcdef.footfall-{host}-{gone}-76543210.blend@",
        ]
        kept = [
            f".shot.footfall-{host}-{living.pid}-0123abcd.blend",
            f".shot.footfall-{host}-{os.getpid()}-0123abcd.blend@",
            f".shot.footfall-elsewhere-{gone}-0123abcd.blend",
            f".shot.footfall-{host}-{gone}-notatoken.blend",
            "footfall-notes.blend",
            "shot.blend",
        ]
        for name in abandoned + kept:
            (tmp_path / name).write_text("x")
        (tmp_path / f"footfall-{host}-{gone}-fedcba98.batch").mkdir()
        (tmp_path / f"footfall-{host}-{gone}-fedcba98.batch" / "child-0").mkdir()
        (tmp_path / f"footfall-{host}-{gone}-fedcba98.batch" / f"writer-{gone}").touch()
        (tmp_path / f"footfall-{host}-{living.pid}-fedcba98.wheel").mkdir()
        # A finished batch's folder that a child still running writes into.
        child_writes = tmp_path / f"footfall-{host}-{gone}-aaaabbbb.batch"
        child_writes.mkdir()
        temporaries.add_writer(child_writes, living.pid)
        removed = temporaries.remove_abandoned(tmp_path)
        assert sorted(p.name for p in removed) == sorted(abandoned + [f"footfall-{host}-{gone}-fedcba98.batch"])
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            kept + [f"footfall-{host}-{living.pid}-fedcba98.wheel", child_writes.name]
        )
    finally:
        living.kill()
        living.wait()


def test_the_cli_entry_is_the_extensions_own(footfall):
    """Under the wheel, a batch's children run the wheel entry of the very package that runs."""
    cli = footfall.operators.cli
    command = cli._child_command()
    assert command[:2] == [sys.executable, "-P"]
    entry = pathlib.Path(command[2])
    assert entry.is_file() and entry.parent == pathlib.Path(cli.__file__).parent


def _running(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="adopts the orphaned child (prctl)")
def test_a_killed_batchs_child_keeps_its_files_until_it_ends(shots, tmp_path, temp_env):
    """SIGKILL a batch while its child is inside its save: the child bakes on, and a bake
    into the same folders meanwhile removes none of its files (the batch's working folder, the
    child's temporary); once the child is gone too, the next bake removes what is left, and
    the final output never appears."""
    import ctypes

    temp, env = temp_env
    out, hook = tmp_path / "out", tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(HOLD_IN_SAVE)
    held, go = tmp_path / "held", tmp_path / "go"
    batch_env = dict(env, PYTHONPATH=str(hook), HELD=str(held), GO=str(go))
    libc = ctypes.CDLL(None, use_errno=True)
    PR_SET_CHILD_SUBREAPER = 36
    # The killed batch's child becomes this process's, so that it can be waited for (where
    # nothing reaps orphans, an ended child would stay a zombie, which counts as running).
    assert libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    try:
        parent = subprocess.Popen(
            [sys.executable, str(ROOT / "tools" / "footfall_cli.py"), "batch", str(shots / "plain.blend"),
             "--output-dir", str(out)],
            env=batch_env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        child_temporary = _held_at(held, parent, seconds=180)
        parent.kill()
        parent.communicate()
        # The batch's working folder, and the tools' folder its child's Footfall is linked in.
        workdir, wheel = sorted((p for p in temp.iterdir() if f"-{parent.pid}-" in p.name), key=lambda p: p.suffix)
        assert workdir.suffix == ".batch" and wheel.suffix == ".wheel"
        child, = [int(p.name.split("-")[1]) for p in workdir.iterdir() if p.name.startswith("writer-")]
        assert _running(child) and child_temporary.is_file()

        done = run_cli("bake", shots / "packed.blend", "--output", out / "other.blend", env=env)
        assert done.returncode == 0, done.stderr
        assert "footfall: removed" not in done.stdout
        assert workdir.is_dir() and wheel.is_dir() and child_temporary.is_file()

        go.touch()
        os.waitpid(child, 0)
    finally:
        go.touch()
        libc.prctl(PR_SET_CHILD_SUBREAPER, 0, 0, 0, 0)
    # The child renamed its bake to the batch's partial name; no batch is left to finish it.
    partial, = [p for p in out.iterdir() if p.name.startswith(".plain.footfall-")]
    assert not (out / "plain.blend").exists()
    done = run_cli("bake", shots / "packed.blend", "--output", out / "last.blend", env=env)
    assert done.returncode == 0, done.stderr
    assert _removals(done.stdout) == [_removal(out, partial.name), _removal(temp, *sorted([workdir.name, wheel.name]))]
    assert sorted(p.name for p in out.iterdir()) == ["last.blend", "other.blend"]
    assert os.listdir(temp) == []
