// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type "footfall-bake": one Footfall bake per task, one task per .blend file.
// Each task runs, on a worker:
//
//   {blender} {blenderArgs} --command footfall bake INPUT --output OUTPUT_DIR/NAME.blend
//       --report OUTPUT_DIR/NAME.report.json [options]
//
// Install: copy this file into the `scripts` folder next to the flamenco-manager executable
// and restart the Manager. The workers' Blender needs Footfall installed and enabled (see
// README.md here). A file that cannot be baked fails its own task; the other tasks go on.

const JOB_TYPE = {
    label: "Footfall Bake",
    description: "Bake walks onto terrain with Footfall, one task per .blend file",
    settings: [
        {
            key: "input_dir", type: "string", subtype: "dir_path", visible: "submission",
            description: "Folder of .blend files; its link button fills Input Files",
        },
        {
            key: "input_files", type: "string", required: true,
            eval: "';'.join(sorted(str(p) for p in Path(abspath(settings.input_dir)).glob('*.blend'))) if settings.input_dir else ''",
            evalInfo: { showLinkButton: true, description: "The .blend files in Input Dir" },
            description: "The .blend files to bake, separated by ';' or new lines",
        },
        {
            key: "output_dir", type: "string", subtype: "dir_path", required: true,
            description: "Folder for the baked files (same names as the inputs) and their reports",
        },
        {
            key: "armature", type: "string",
            description: "Armature object to bake (empty: the file's active or only armature)",
        },
        {
            key: "terrain", type: "string",
            description: "Collection of ground meshes (empty: the armature's Terrain setting)",
        },
        {
            key: "frames", type: "string",
            description: "Frame range START:END, e.g. 1:240 (empty: the scene's)",
        },
        {
            key: "steps", type: "string",
            description: "Steps JSON for each file; {stem} is the input's name without .blend, e.g. /shots/steps/{stem}.json (empty: the steps stored in the file)",
        },
        {
            key: "extra_args", type: "string",
            description: "More 'footfall bake' options, separated by spaces, e.g. --tilt-limit 25 --swing-clearance 0.02",
        },
    ],
};

function compileJob(job) {
    const settings = job.settings;
    const inputs = inputFiles(settings.input_files);
    if (inputs.length == 0) {
        throw "Footfall Bake: no input files; fill Input Files, or pick an Input Dir and press its link button";
    }
    if (!settings.output_dir) {
        throw "Footfall Bake: no Output Dir";
    }
    const options = bakeOptions(settings);
    const names = {};
    for (const input of inputs) {
        const name = path.basename(input);
        if (names[name]) {
            throw `Footfall Bake: '${names[name]}' and '${input}' would both be baked into ${name}`;
        }
        names[name] = input;
        job.addTask(bakeTask(input, settings, options));
    }
}

// The input paths: split on ';' and new lines, blanks dropped, each once.
function inputFiles(text) {
    const seen = {};
    const files = [];
    for (const part of String(text || "").split(/[;\n]/)) {
        const file = part.trim();
        if (file && !seen[file]) {
            seen[file] = true;
            files.push(file);
        }
    }
    return files;
}

// The options every task passes to 'footfall bake', except the per-file steps.
function bakeOptions(settings) {
    let options = [];
    if (settings.armature) options = options.concat(["--armature", settings.armature]);
    if (settings.terrain) options = options.concat(["--terrain", settings.terrain]);
    if (settings.frames) options.push("--frames=" + settings.frames);
    const extra = String(settings.extra_args || "").trim();
    if (extra) options = options.concat(extra.split(/\s+/));
    return options;
}

function bakeTask(input, settings, options) {
    const stem = path.stem(input);
    const outputDir = settings.output_dir;
    let args = [
        "--command", "footfall", "bake", input,
        "--output", path.join(outputDir, path.basename(input)),
        "--report", path.join(outputDir, stem + ".report.json"),
    ];
    args = args.concat(options);
    if (settings.steps) {
        args = args.concat(["--steps", settings.steps.split("{stem}").join(stem)]);
    }
    const task = author.Task(`footfall-${stem}`, "blender");
    task.addCommand(author.Command("blender-render", {
        exe: "{blender}",
        exeArgs: "{blenderArgs}",
        argsBefore: [],
        blendfile: "",  // empty: not opened by Blender first; the bake opens INPUT itself
        args: args,
    }));
    return task;
}
