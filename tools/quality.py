"""``make quality``: Footfall's bake measured on scenes that generalise (a measurement, like
``make bench``, not a test).

    python tools/quality.py [--seeds 60] [--first 0] [--no-mocap] [--json out/quality.json]
    python tools/quality.py --table

Bakes seeded random scenes (``sample_scenes/scenes.py``: rigs, gaits and terrains drawn from
each seed, skinned or bones only; the stairs a tread a step walked again by a game rig whose
feet are IK targets, ``sample_scenes/robot.py``) and the motion capture in
``tests/data/mocap/`` (the CMU clips, and the skinned glTF CesiumMan measured on its shoes'
mesh) over stairs laid under each clip's path (risers between its own plants), each with
``bpy.ops.footfall.bake``, and measures them with ``sample_scenes/measurement.py`` (no
Footfall code) on what Blender evaluates. Prints a table per terrain kind, the seeds of the
worst cases, and the fixed scenes of the README's Quality section (``scenes.ISSUE_TABLE``),
FK's knee change against ours; ``--table`` prints only those.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import platform
import sys
import time

import blender_env

ROOT = blender_env.ROOT
MOCAP = ROOT / "tests" / "data" / "mocap"
FRAME_KEYS = {"planted_error_m": "planted_frame", "pivot_error_m": "pivot_frame",
              "swing_penetration_m": "swing_frame",
              "contact_penetration_m": "contact_frame", "sliding_m": "sliding_frame",
              "knee_change_deg": "knee_change_frame", "knee_ratio": "knee_change_frame"}
COLUMNS = (
    # key, heading, scale, format
    ("planted_error_m", "planted mm", 1000, "{:.1f}"),
    ("pivot_error_m", "pivot mm", 1000, "{:.1f}"),
    ("swing_penetration_m", "swing in mm", 1000, "{:.1f}"),
    ("contact_penetration_m", "contact in mm", 1000, "{:.1f}"),
    ("sliding_m", "slide mm/f", 1000, "{:.2f}"),
    ("knee_ratio", "knee x FK", 1, "{:.1f}"),
    ("knee_change_deg", "knee deg/f", 1, "{:.1f}"),
    ("fk_knee_change_deg", "FK deg/f", 1, "{:.1f}"),
    ("flips", "flips", 1, "{:.0f}"),
    ("pelvis_acceleration", "pelvis m/s2", 1, "{:.1f}"),
    ("fk_pelvis_acceleration", "FK m/s2", 1, "{:.1f}"),
    ("roll_pitch_error_deg", "roll pitch deg", 1, "{:.1f}"),
)


def generated_scene(footfall, sample_scenes, seed: int) -> dict:
    """Draw, build, bake and measure the scene of ``seed``."""
    from sample_scenes import bakes

    measured = bakes.bake_scene(footfall, seed)
    return {"name": f"seed {seed}", "kind": measured.spec.kind, "label": measured.spec.label(),
            "numbers": measured.numbers}


# The stairs a tread a step are walked by the IK-target-feet robot too (sample_scenes/robot.py).
ROBOT_KINDS = ("stairs", "stairs_updown")


def robot_scene(footfall, sample_scenes, seed: int) -> dict:
    """The scene of ``seed`` walked by the robot whose feet are IK targets."""
    from sample_scenes import bakes

    measured = bakes.bake_robot(footfall, seed)
    return {"name": f"seed {seed}", "kind": f"{measured.spec.kind}, IK-target feet",
            "label": measured.spec.label(), "numbers": measured.numbers}


def mocap_clip(footfall, sample_scenes, path: pathlib.Path) -> dict:
    """A capture clip (BVH, or the glTF CesiumMan) baked over stairs laid under its path
    (``bakes.bake_capture``, ``bakes.bake_cesium``)."""
    from sample_scenes import bakes

    row = {"name": path.stem, "kind": "mocap", "label": path.name}
    measured = bakes.bake_cesium(footfall, path) if path.suffix == ".glb" else bakes.bake_capture(footfall, path)
    if measured is None:
        return {**row, "skipped": "no annotations yet"}
    return {**row, **measured}


def table_scenes(footfall) -> list[dict]:
    """The fixed scenes of the README's Quality section, baked and measured (the metarig's
    written by Rigify in a Blender of its own, into this process's temporary folder)."""
    from sample_scenes import bakes, metarig, scenes

    rig_file = blender_env.private_folder() / "rigs" / "rigs.blend"
    rig_file.parent.mkdir(exist_ok=True)
    metarig.write_rigs(rig_file)
    rows = []
    for name, row in scenes.ISSUE_TABLE.items():
        measured = bakes.bake_table_row(footfall, name, rig_file)
        rows.append({"name": name, "kind": measured.spec.kind, "label": measured.spec.label(), "title": row.title,
                     "numbers": measured.numbers})
        _progress(rows[-1])
    return rows


# The issue table's columns, as the issue's: FK's knee change, ours, then the other measures.
TABLE_COLUMNS = tuple(next(c for c in COLUMNS if c[0] == key) for key in (
    "fk_knee_change_deg", "knee_change_deg", "knee_ratio", "planted_error_m", "pivot_error_m",
    "sliding_m", "swing_penetration_m", "contact_penetration_m", "flips"))


def _print_markdown(headings, lines) -> None:
    widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(headings)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(headings, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for line in lines:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(line, widths)) + " |")


def print_issue_table(rows: list[dict]) -> None:
    """Issue 14's scenes, one row each, with the measures each exceeds (``measurement.LIMITS``)."""
    from sample_scenes import measurement

    headings = {key: heading for key, heading, _, _ in TABLE_COLUMNS}
    lines = []
    for r in rows:
        over = [headings.get(key, key) for key in measurement.over_limits(r["numbers"], r["kind"])]
        lines.append([r["title"]] + [_cell(r["numbers"][key], scale, form) for key, _, scale, form in TABLE_COLUMNS]
                     + [("over: " + ", ".join(over)) if over else "within"])
    _print_markdown(["scene"] + [c[1] for c in TABLE_COLUMNS] + ["limits"], lines)
    for r in rows:
        feet = r["numbers"]["feet"].items()
        print(f"{r['label']}; worst frames (planted, slide, knee): "
              + ", ".join(f"{foot} {f['planted_frame']}, {f['sliding_frame']}, {f['knee_change_frame']}" for foot, f in feet))


def _cell(value, scale, form):
    return form.format(value * scale) if value is not None and math.isfinite(value) else "-"


def print_table(rows: list[dict]) -> None:
    measured = [r for r in rows if "numbers" in r]
    kinds = sorted({r["kind"] for r in measured} - {"mocap"})
    from sample_scenes import measurement

    headings = ["kind", "scenes"] + [c[1] for c in COLUMNS] + ["over limits"]
    lines = []
    for kind in kinds:
        group = [r for r in measured if r["kind"] == kind]
        over = [r["name"] for r in group if measurement.over_limits(r["numbers"], kind)]
        lines.append([kind, str(len(group))] + [_cell(max(r["numbers"][key] for r in group), scale, form)
                                                for key, _, scale, form in COLUMNS]
                     + [", ".join(over) or "none"])
    names = {key: heading for key, heading, _, _ in COLUMNS}
    for r in measured:
        if r["kind"] == "mocap":
            name = r["name"] + (" (run)" if r.get("running") else "")
            over = [names.get(key, key) for key in measurement.over_limits(r["numbers"], "mocap", r.get("running"))]
            lines.append([name, "1"] + [_cell(r["numbers"][key], scale, form) for key, _, scale, form in COLUMNS]
                         + [", ".join(over) or "none"])
    _print_markdown(headings, lines)
    print("(worst over the scenes of each kind; \"over limits\": the scenes outside measurement.LIMITS; "
          "mocap clips one row each, after the kinds, held to measurement.CAPTURE_LIMITS; "
          "\"(run)\": faster than Run Speed, blended towards FK by design, held to the swing, knee "
          "and flip limits alone)")
    for r in rows:
        if "skipped" in r:
            print(f"{r['label']}: {r['skipped']}")
    print("\nWorst cases:")
    for key, heading, scale, form in COLUMNS:
        if key.startswith("fk_"):
            continue
        frame_key = FRAME_KEYS.get(key)
        described = []
        for r in sorted((r for r in measured if not r.get("running")), key=lambda r: -r["numbers"][key])[:3]:
            feet = r["numbers"]["feet"].values()
            frame = max(feet, key=lambda f: f.get(key, f["knee_change_deg"]))[frame_key] if frame_key else None
            described.append(f"{r['name']} ({r['kind']}) {_cell(r['numbers'][key], scale, form)}"
                             + (f" at frame {frame}" if frame is not None else ""))
        print(f"  {heading}: " + "; ".join(described))


def _progress(row: dict) -> None:
    """One line per scene as it is measured, so that a long run shows its numbers as it goes."""
    if "numbers" in row:
        n = row["numbers"]
        summary = (f"planted {n['planted_error_m'] * 1000:.1f} mm, in {n['swing_penetration_m'] * 1000:.1f}/"
                   f"{n['contact_penetration_m'] * 1000:.1f} mm, slide {n['sliding_m'] * 1000:.1f} mm/f, "
                   f"knee {n['knee_ratio']:.1f}x FK ({n['knee_change_deg']:.1f} deg/f), flips {n['flips']}")
    else:
        summary = row["skipped"]
    print(f"quality: {row['label']}: {summary}", file=sys.stderr, flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=60, help="random scenes (default 60)")
    parser.add_argument("--first", type=int, default=0, help="the first seed (default 0)")
    parser.add_argument("--no-mocap", action="store_true", help="leave out the motion capture")
    parser.add_argument("--json", type=pathlib.Path, help="also write every scene's numbers here")
    parser.add_argument("--table", action="store_true", help="only the fixed scenes (scenes.ISSUE_TABLE)")
    args = parser.parse_args(argv)
    bpy = blender_env.import_bpy()
    footfall = blender_env.enable_footfall()
    sample_scenes = blender_env.load_sample_scenes()
    started = time.perf_counter()
    rows = []
    try:
        if not args.table:
            for seed in range(args.first, args.first + args.seeds):
                rows.append(generated_scene(footfall, sample_scenes, seed))
                _progress(rows[-1])
                if rows[-1]["kind"] in ROBOT_KINDS:
                    rows.append(robot_scene(footfall, sample_scenes, seed))
                    _progress(rows[-1])
            if not args.no_mocap:
                for path in [*sorted(MOCAP.glob("*.bvh")), MOCAP / "CesiumMan.glb"]:
                    rows.append(mocap_clip(footfall, sample_scenes, path))
                    _progress(rows[-1])
        fixed = table_scenes(footfall)
    finally:
        blender_env.disable_footfall()
    what = "the fixed scenes" if args.table else (
        f"{args.seeds} scenes (seeds {args.first}-{args.first + args.seeds - 1}) and the fixed scenes")
    print(f"Footfall quality on bpy {bpy.app.version_string}, Python {platform.python_version()}, "
          f"{platform.machine()}: {what}, {time.perf_counter() - started:.0f} s\n")
    print("The fixed scenes (scenes.ISSUE_TABLE; 24 fps, the character's skinned shoes unless said):\n")
    print_issue_table(fixed)
    if rows:  # last, so that the run ends with its worst cases
        print()
        print_table(rows)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows + fixed, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
