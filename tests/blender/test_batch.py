"""``footfall batch``: a folder of shots, good and bad, baked in child processes."""

import hashlib
import json
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from harness import ROOT, action_digest, bpy, save_walk

GOOD = {"stairs_a": ("stairs", 2), "slope_b": ("slope", 2), "long_c": ("stairs", 13)}
# long_c samples its FK through the depsgraph (a constraint that does nothing blocks the fast
# F-curve path), where progress lines come once a chunk of frames.
BAD = {
    "no_armature": "The file has no armature to bake",
    "bad_steps": "lift (20) must come after plant (30)",
    "no_terrain": "No terrain set for 'Walker'",
}


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _save(path):
    bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=False)
    pathlib.Path(f"{path}1").unlink(missing_ok=True)  # Blender's backup of a second save


@pytest.fixture(scope="module")
def shots(tmp_path_factory, footfall, walk_scene_module):
    """A folder of shots: three that bake (one long enough for progress lines) and three that
    cannot, each for its own reason."""
    folder = tmp_path_factory.mktemp("shots")
    for name, (terrain, cycles) in GOOD.items():
        scene = save_walk(footfall, walk_scene_module, folder / f"{name}.blend", terrain, cycles)
    constraint = scene.armature.pose.bones["hips"].constraints.new('COPY_LOCATION')
    constraint.influence = 0.0
    _save(folder / "long_c.blend")

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.mesh.primitive_plane_add()
    _save(folder / "no_armature.blend")

    scene = save_walk(footfall, walk_scene_module, folder / "bad_steps.blend")
    step = scene.armature.animation_data.action.footfall.steps.add()
    step.foot, step.plant, step.lift = "foot.L", 30, 20
    _save(folder / "bad_steps.blend")

    scene = save_walk(footfall, walk_scene_module, folder / "no_terrain.blend")
    scene.armature.footfall.terrain = None
    _save(folder / "no_terrain.blend")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return folder


def _leftovers(*folders):
    return [p.name for folder in folders for p in folder.iterdir() if p.name.startswith(".")]


def _keys(path):
    """Digest of the baked action's keys (and steps) in a saved file."""
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return action_digest(bpy.data.objects["Walker"].animation_data.action)


@pytest.fixture(scope="module")
def two_jobs(shots, tmp_path_factory, footfall):
    """The whole folder baked with --jobs 2, and what it printed."""
    out = tmp_path_factory.mktemp("out2")
    report = out / "report.json"
    before = {p.name: _digest(p) for p in shots.iterdir()}
    code = footfall.operators.cli.execute(
        ["batch", str(shots), "--output-dir", str(out), "--jobs", "2", "--report", str(report)]
    )
    return code, out, json.loads(report.read_text()), before


def test_good_files_bake_and_bad_ones_fail_alone_with_their_reason(
    shots, two_jobs, capsys
):
    code, out, report, before = two_jobs
    assert code == 1
    assert report["format"] == "footfall.batch" and report["status"] == "failed"
    assert report["counts"] == {"ok": 3, "failed": 3, "interrupted": 0, "not_run": 0}
    files = {pathlib.Path(f["input"]).stem: f for f in report["files"]}
    assert set(files) == set(GOOD) | set(BAD)
    for name in GOOD:
        entry = files[name]
        assert entry["status"] == "ok" and entry["reason"] is None and entry["exit_code"] == 0
        assert entry["output"] == str(out / f"{name}.blend") and (out / f"{name}.blend").is_file()
        assert entry["wall_s"] > 0 and set(entry["report"]["timings_s"]) >= {"sample_fk", "write_keys"}
        assert all(leg["plant_error_mm"]["max"] < 5 for leg in entry["report"]["legs"].values())
    for name, reason in BAD.items():
        entry = files[name]
        assert entry["status"] == "failed" and reason in entry["reason"], entry
        assert entry["output"] is None and entry["report"] is None and entry["exit_code"] == 1
        assert not (out / f"{name}.blend").exists()
    assert {p.name: _digest(p) for p in shots.iterdir()} == before, "an input changed"
    assert not _leftovers(shots, out), "partial or temporary files left"


def test_progress_is_one_prefixed_line_per_event(shots, footfall, tmp_path, capsys):
    code = footfall.operators.cli.execute(
        ["batch", str(shots / "long_c.blend"), str(shots / "no_armature.blend"),
         "--output-dir", str(tmp_path)]
    )
    out, err = capsys.readouterr()
    assert code == 1
    lines = out.splitlines()
    assert lines[0] == f"footfall: batch: 2 files, 1 at a time, into {tmp_path}"
    assert lines[1] == f"footfall: [1/2] start {shots / 'long_c.blend'}"
    assert "footfall: [1/2] long_c.blend: sampled 100/313 frames" in lines
    assert "footfall: [1/2] long_c.blend:  40% solving the legs (313 frames)" in lines
    assert any(line.startswith(f"footfall: [1/2] ok {shots / 'long_c.blend'} in ") and
               line.endswith(f"-> {tmp_path / 'long_c.blend'}") for line in lines), lines
    assert any(line.startswith("footfall: [2/2] FAILED") and BAD["no_armature"] in line
               for line in lines), lines
    assert lines[-1].startswith("footfall: batch: 1 baked, 1 failed in ")
    assert err.splitlines() == ["footfall: error: 1 of 2 files failed: no_armature.blend"]


def test_two_jobs_bake_the_same_keys_as_one(shots, two_jobs, footfall, tmp_path):
    _, out2, _, _ = two_jobs
    good = [str(shots / f"{name}.blend") for name in GOOD]
    code = footfall.operators.cli.execute(["batch", *good, "--output-dir", str(tmp_path), "--jobs", "1"])
    assert code == 0
    for name in GOOD:
        assert _keys(tmp_path / f"{name}.blend") == _keys(out2 / f"{name}.blend"), name


def test_in_place_replaces_only_inputs_that_baked(shots, footfall, tmp_path):
    for name in ("stairs_a", "no_terrain"):
        (tmp_path / f"{name}.blend").write_bytes((shots / f"{name}.blend").read_bytes())
    bad_before = _digest(tmp_path / "no_terrain.blend")
    code = footfall.operators.cli.execute(["batch", str(tmp_path / "*.blend"), "--in-place"])
    assert code == 1
    assert _digest(tmp_path / "no_terrain.blend") == bad_before
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "stairs_a.blend"), load_ui=False)
    assert bpy.data.objects["Walker"].animation_data.action.name == "Walk.footfall"
    assert not _leftovers(tmp_path)


def test_settings_and_steps_pattern_reach_every_file(shots, footfall, tmp_path):
    steps = tmp_path / "steps"
    steps.mkdir()
    (steps / "stairs_a.json").write_text('{"format": "footfall.steps", "version": 1, "feet": {')
    code = footfall.operators.cli.execute([
        "batch", str(shots / "stairs_a.blend"), "--output-dir", str(tmp_path / "out"),
        "--steps", str(steps / "{stem}.json"), "--report", str(tmp_path / "r.json"),
    ])
    entry = json.loads((tmp_path / "r.json").read_text())["files"][0]
    assert code == 1 and "not valid JSON" in entry["reason"] and "stairs_a.json" in entry["reason"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["batch", "{shots}"], "one of the arguments --output-dir --in-place is required"),
        (["batch", "{shots}", "--output-dir", "{shots}"], "would overwrite the input"),
        (["batch", "{shots}", "--in-place", "--output-dir", "{tmp}"], "not allowed with"),
        (["batch", "{shots}", "--output-dir", "{tmp}", "--jobs", "-1"], "must be 1 or more"),
        (["batch", "{shots}", "--output-dir", "{tmp}", "--max-extension", "2"], "outside the setting's range (from 0.5 to 1)"),
        (["batch", "{shots}", "--output-dir", "{tmp}", "--report", "{shots}/stairs_a.blend"], "must not be one of the inputs"),
    ],
    ids=["no-output", "output-is-input-folder", "in-place-and-output", "negative-jobs",
         "setting-out-of-range", "report-is-input"],
)
def test_wrong_batch_arguments_fail_before_any_work(footfall, shots, tmp_path, capsys, argv, message):
    before = {p.name: _digest(p) for p in shots.iterdir()}
    code = footfall.operators.cli.execute([a.format(shots=shots, tmp=tmp_path) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2
    assert len(err.splitlines()) == 1 and message in err, err
    assert "start" not in out and not list(tmp_path.iterdir())
    assert {p.name: _digest(p) for p in shots.iterdir()} == before


def test_missing_inputs_and_empty_patterns_fail_alone_or_refuse_the_batch(footfall, shots, tmp_path, capsys):
    report = tmp_path / "r.json"
    missing, empty = tmp_path / "nope.blend", tmp_path / "none*.blend"
    code = footfall.operators.cli.execute([
        "batch", str(missing), str(empty), "--output-dir", str(tmp_path / "out"), "--report", str(report),
    ])
    assert code == 2, "nothing matched at all: the arguments are wrong"
    assert capsys.readouterr().err.splitlines() == [
        f"footfall: error: nothing to bake: Input file '{missing}' does not exist; no .blend file "
        f"matches '{empty}'"
    ]
    assert not report.exists() and not (tmp_path / "out").exists()
    code = footfall.operators.cli.execute([
        "batch", str(shots / "stairs_a.blend"), str(missing), str(empty),
        "--output-dir", str(tmp_path / "out"), "--report", str(report),
    ])
    assert code == 1
    err = capsys.readouterr().err.splitlines()
    assert err[:2] == [f"footfall: error: Input file '{missing}' does not exist",
                       f"footfall: error: no .blend file matches '{empty}'"]
    files = json.loads(report.read_text())["files"]
    assert [f["status"] for f in files] == ["ok", "failed", "failed"]
    assert "does not exist" in files[1]["reason"] and "no .blend file matches" in files[2]["reason"]


# --- The runner itself, with stand-in children (no Blender: fast) -------------------------

FAKE_CHILD = textwrap.dedent("""
    import os, pathlib, signal, sys, time
    args = sys.argv[1:]
    name = pathlib.Path(args[1]).stem
    output = pathlib.Path(args[args.index("--output") + 1])
    report = pathlib.Path(args[args.index("--report") + 1])
    partial = output.with_name("." + output.name + "-tmp")  # like the bake's own temporary
    partial.write_text("half a file")
    if name == "crash":
        os.kill(os.getpid(), signal.SIGSEGV)
    if name == "slow":
        time.sleep(30)
    partial.rename(output)
    report.write_text('{"legs": {}}')
    print("footfall: Baked it -> " + str(output), flush=True)
""")


def test_runner_survives_crashes_and_timeouts(footfall, tmp_path):
    batch = footfall.addon.batch
    child = tmp_path / "child.py"
    child.write_text(FAKE_CHILD)
    out = tmp_path / "out"
    jobs = [
        batch.FileJob(pathlib.Path(f"{name}.blend"), out / f"{name}.blend", ("bake", f"{name}.blend"))
        for name in ("good", "crash", "slow")
    ]
    lines = []
    outcome = batch.run(jobs, [sys.executable, str(child)], parallel=3, timeout_s=1.5, log=lines.append)
    good, crash, slow = outcome.results
    assert not outcome.interrupted
    assert good.status == "ok" and good.report == {"legs": {}} and (out / "good.blend").read_text() == "half a file"
    assert good.summary == f"Baked it -> {out / 'good.blend'}"
    assert crash.status == "failed" and "signal SIGSEGV" in crash.reason and crash.exit_code < 0
    assert slow.status == "failed" and slow.reason == "timed out after 1.5 s"
    assert sorted(p.name for p in out.iterdir()) == ["good.blend"], "partial files left"
    assert len(lines) == 6 and all(line.startswith("footfall: [") for line in lines)


def test_ctrl_c_stops_children_and_leaves_no_partial_file(shots, tmp_path):
    """A real interrupt: SIGINT to a batch running under the wheel entry, mid-bake."""
    inputs = tmp_path / "in"
    inputs.mkdir()
    for index in range(4):
        (inputs / f"shot{index}.blend").write_bytes((shots / "long_c.blend").read_bytes())
    out = tmp_path / "out"
    out.mkdir()
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "tools" / "footfall_cli.py"), "batch", str(inputs),
         "--output-dir", str(out), "--jobs", "2", "--report", str(tmp_path / "r.json")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    for line in process.stdout:
        if "start" in line:
            break
    time.sleep(0.5)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, stderr
    error = [line for line in stderr.splitlines() if line.startswith("footfall:")]
    assert len(error) == 1 and error[0].startswith("footfall: error: interrupted: "), stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "interrupted"
    assert report["counts"]["interrupted"] + report["counts"]["not_run"] >= 2
    time.sleep(0.5)  # a child left running would write its file now
    assert not _leftovers(out), "partial files left"
    baked = [pathlib.Path(f["input"]).name for f in report["files"] if f["status"] == "ok"]
    assert sorted(p.name for p in out.iterdir()) == sorted(baked)
