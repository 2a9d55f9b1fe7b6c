"""The Flamenco job type (tools/flamenco/footfall_bake.js): valid JavaScript in Flamenco's
job-type form, and tasks whose command lines Footfall's own command line bakes."""

import json
import shutil
import subprocess

import pytest

from harness import ROOT, bpy

JOB_TYPE_FILE = ROOT / "tools" / "flamenco" / "footfall_bake.js"
# Flamenco runs job types in goja with these globals; here they are stand-ins (node's path).
HOST = r"""
const fs = require("fs"), vm = require("vm"), nodePath = require("path").posix;
const [file, settingsJson] = process.argv.slice(1);  // node -e: no script path
const tasks = [];
const context = vm.createContext({
    print: () => {},
    path: {
        join: nodePath.join, basename: nodePath.basename, dirname: nodePath.dirname,
        stem: (p) => nodePath.basename(p).replace(/\.[^.]*$/, ""),
    },
    author: {
        Task: (name, type) => ({
            name, type, commands: [], dependencies: [],
            addCommand(command) { this.commands.push(command); },
            addDependency(task) { this.dependencies.push(task.name); },
        }),
        Command: (name, parameters) => ({ name, parameters }),
    },
});
vm.runInContext(fs.readFileSync(file, "utf8"), context, { filename: file });
const jobType = vm.runInContext("JOB_TYPE", context);
const compileJob = vm.runInContext("compileJob", context);
if (typeof compileJob !== "function") throw "compileJob is not a function";
let error = null;
try {
    compileJob({ settings: JSON.parse(settingsJson), created: new Date(), addTask: (t) => tasks.push(t) });
} catch (e) {
    error = String(e);
}
console.log(JSON.stringify({ jobType, tasks, error }));
"""


def _compile(settings):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    done = subprocess.run(
        [node, "-e", HOST, str(JOB_TYPE_FILE), json.dumps(settings)],
        capture_output=True, text=True, timeout=30,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_job_type_declares_its_settings():
    job_type = _compile({"input_files": "", "output_dir": "/out"})["jobType"]
    assert job_type["label"] == "Footfall Bake"
    keys = [s["key"] for s in job_type["settings"]]
    assert keys[:3] == ["input_dir", "input_files", "output_dir"]
    assert all(s["type"] in {"string", "int32", "float", "bool"} for s in job_type["settings"])
    assert all(s.get("description") for s in job_type["settings"])
    required = {s["key"] for s in job_type["settings"] if s.get("required")}
    assert required == {"input_files", "output_dir"}


def test_no_input_files_is_refused():
    compiled = _compile({"input_files": " ; ", "output_dir": "/out"})
    assert compiled["tasks"] == [] and "no input files" in compiled["error"]


def test_same_names_in_two_folders_are_refused():
    compiled = _compile({"input_files": "/a/shot.blend;/b/shot.blend", "output_dir": "/out"})
    assert "would both be baked into shot.blend" in compiled["error"]


def test_one_task_per_file_runs_a_footfall_bake(footfall, empty_file, walk_scene_module, tmp_path, capsys):
    scene = walk_scene_module.build_walk_scene("stairs", cycles=2)
    steps = footfall.addon.core.steps.from_pairs(scene.steps)
    footfall.addon.step_storage.write_steps(scene.armature.animation_data.action, steps)
    scene.armature.footfall.terrain = scene.terrain
    inputs = [tmp_path / "in" / "shot_a.blend", tmp_path / "in" / "shot_b.blend"]
    inputs[0].parent.mkdir()
    for path in inputs:
        bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    out = tmp_path / "out"
    compiled = _compile({
        "input_files": f"{inputs[0]};\n{inputs[1]};{inputs[0]}", "output_dir": str(out),
        "terrain": "Terrain", "frames": "2:40", "extra_args": " --tilt-limit 20  --max-iterations 8 ",
    })
    assert compiled["error"] is None
    tasks = compiled["tasks"]
    assert [t["name"] for t in tasks] == ["footfall-shot_a", "footfall-shot_b"]
    for task, path in zip(tasks, inputs):
        assert task["type"] == "blender" and len(task["commands"]) == 1
        command = task["commands"][0]
        assert command["name"] == "blender-render"
        parameters = command["parameters"]
        assert parameters["exe"] == "{blender}" and parameters["exeArgs"] == "{blenderArgs}"
        assert parameters["blendfile"] == "" and parameters["argsBefore"] == []
        args = parameters["args"]
        assert args[:2] == ["--command", "footfall"]
        # What a worker's Blender passes to 'footfall' after --command: bake it here.
        assert footfall.operators.cli.execute(args[2:]) == 0, capsys.readouterr().err
        report = json.loads((out / f"{path.stem}.report.json").read_text())
        assert report["frames"] == [2, 40] and (out / path.name).is_file()
