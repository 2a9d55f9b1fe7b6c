"""Suggested steps on real motion capture and on the stairs sample, against heel-toe cycles
read by hand.

**How the reference cycles were read.** Each clip was imported as below (frame 1 is the
T-pose). For each foot, a table of its heel, ball and toe-tip heights (mm) and speeds (m/s,
central difference over one frame either side) was printed frame by frame from the FK. These
are the sole points Footfall uses for a BVH skeleton: under the ankle and under the ball
joint on the plane of the rest pose's toe end, and the toe's end site. Heights are compared
within one step only, so the capture floor (a few cm off, tilted) does not matter. Each event
is the first frame that satisfies its rule:

- **plant**: from this frame the ball comes down less than 5 mm over the next 10 frames, and
  heel and ball are slower than 0.3 m/s;
- **strike**: the first frame of the run before the plant on which the heel is at most 3 mm
  above its height at the plant (its median over the plant's first 5 frames), while the ball
  is still more than 10 mm above its height on the plant frame. Where the ball is down by
  then (a flat or toe-first landing), the step has no strike;
- **roll**: from this frame to the lift, the heel stays 10 mm above its height at the plant;
- **lift**: the toe tip is 10 mm above its lowest of the 15 frames before, and stays so for
  the 10 frames after.

Only steps whose whole cycle lies in the clip are listed: contact after the T-pose, and 10
frames after the lift. The others are ``PARTIAL``: a suggestion there is not required and not
counted as made up. One reading skips a capture glitch: in 03_01 the left toe end drops 25 mm
for frames 233-236 and comes back (235: 25.5 mm below 232) while heel and ball stay; the lift
is the toe-off after it.

``NOTES`` gives, per step, the numbers each event was read from, at the frame and at the
frame before (in brackets): strike: heel above its height at the plant (mm), ball above its
height on the plant frame; plant: how far the ball still comes down over the next 10 frames
(mm) at heel/ball speed (m/s); roll: heel above its height at the plant; lift: toe tip above
its lowest of the 15 frames before. The frames themselves are the steps files that other
tools read, ``tests/data/mocap/steps/<clip>.json``; the first test checks the two agree.

What detection must do (issue 15): against these, ``plant``, ``roll`` and ``lift`` within 10
frames at 120 fps, and ``strike`` where the reference has one; every step suggested once, and
no step suggested where the foot is in the air. The runs are held to the same. On the
procedural walk (24 fps) every event is exact.
"""

import json

import addon_utils
import numpy as np
import pytest

from harness import ROOT, bpy

MOCAP = ROOT / "tests" / "data" / "mocap"
BVH_SCALE = 0.056444  # one BVH unit in metres (1/0.45 inch)
TOLERANCE = 10  # frames at 120 fps (2 at 24 fps)
WALKS = {"cmu_mb_02_01_walk.bvh", "cmu_mb_02_02_walk.bvh", "cmu_mb_08_01_walk.bvh",
         "cmu_mb_08_04_slow_walk.bvh", "cmu_mb_03_01_walk_uneven_terrain.bvh"}

# (foot, (strike, plant, roll, lift), strike, plant, roll and lift as read).
NOTES = {
    "cmu_mb_02_01_walk.bvh": [
        ("LeftFoot", (8, 16, 60, 93),
         "heel +0.2 (7: +3.3), ball +23",
         "ball +4.5 at 0.14/0.20 (15: +5.6 at 0.13/0.19)",
         "heel +10.2 (59: +9.7)", "toe +13.2 (92: +6.4)"),
        ("LeftFoot", (141, 150, 192, 226),
         "heel +1.0 (140: +4.1), ball +34",
         "ball +1.6 at 0.06/0.15 (149: +3.6 at 0.20/0.31)",
         "heel +10.3 (191: +9.4)", "toe +12.2 (225: +4.9)"),
        ("RightFoot", (76, 82, 131, 158),
         "heel +1.6 (75: +3.7), ball +21",
         "ball +3.0 at 0.07/0.20 (81: +5.6 at 0.15/0.29)",
         "heel +11.4 (130: +9.9)", "toe +12.4 (157: +7.5)"),
        ("RightFoot", (208, 219, 264, 291),
         "heel +0.9 (207: +3.6), ball +32",
         "ball +4.2 at 0.12/0.21 (218: +5.4 at 0.07/0.22)",
         "heel +10.7 (263: +9.2)", "toe +11.9 (290: +7.4)"),
    ],
    "cmu_mb_02_02_walk.bvh": [
        ("LeftFoot", (15, 22, 59, 89),
         "heel +1.7 (14: +3.8), ball +29",
         "ball +1.6 at 0.07/0.15 (21: +3.3 at 0.20/0.34)",
         "heel +10.9 (58: +9.99)", "toe +14.5 (88: +6.0)"),
        ("LeftFoot", (134, 141, 165, 204),
         "heel +0.8 (133: +3.8), ball +41",
         "ball +1.6 at 0.20/0.25 (140: +2.7 at 0.30/0.36)",
         "heel +10.2 (164: +9.3)", "toe +10.8 (203: +5.6)"),
        ("RightFoot", (75, 87, 114, 146),
         "heel +2.1 (74: +5.7), ball +42",
         "ball +5.0 at 0.06/0.10 (86: +5.7 at 0.02/0.11)",
         "heel +10.03 (113: +9.4)", "toe +13.4 (145: +6.4)"),
        ("RightFoot", (193, 203, 224, 261),
         "heel +2.2 (192: +6.1), ball +43",
         "ball +2.2 at 0.17/0.29 (202: +5.2 at 0.18/0.36)",
         "heel +10.2 (223: +8.3)", "toe +11.7 (260: +5.0)"),
    ],
    "cmu_mb_08_01_walk.bvh": [
        ("LeftFoot", (84, 93, 121, 154),
         "heel +1.9 (83: +6.1), ball +52",
         "ball +5.0 at 0.25/0.27 (92: +6.3 at 0.29/0.46)",
         "heel +10.02 (120: +8.8)", "toe +12.4 (153: +5.9)"),
        ("RightFoot", (25, 35, 56, 86),
         "heel -1.8 (24: +3.2), ball +38",
         "ball +0.2 at 0.20/0.21 (34: +2.0 at 0.18/0.33)",
         "heel +10.6 (55: +9.1)", "toe +11.9 (85: +8.4)"),
        ("RightFoot", (144, 153, 181, 214),
         "heel +1.8 (143: +6.8), ball +46",
         "ball +1.3 at 0.16/0.25 (152: +3.4 at 0.14/0.35)",
         "heel +11.0 (180: +9.7)", "toe +13.7 (213: +8.9)"),
    ],
    "cmu_mb_08_04_slow_walk.bvh": [
        ("LeftFoot", (42, 58, 110, 140),
         "heel +1.0 (41: +3.6), ball +47",
         "ball +4.2 at 0.13/0.22 (57: +5.9 at 0.11/0.20)",
         "heel +10.5 (109: +9.6)", "toe +10.5 (139: +8.0)"),
        ("LeftFoot", (200, 214, 262, 299),
         "heel +2.2 (199: +4.5), ball +45",
         "ball +4.3 at 0.09/0.19 (213: +6.1 at 0.16/0.31)",
         "heel +10.1 (261: +9.2)", "toe +13.6 (298: +6.9)"),
        ("LeftFoot", (357, 372, 420, 456),
         "heel +0.9 (356: +3.4), ball +46",
         "ball +3.5 at 0.06/0.17 (371: +5.3 at 0.09/0.28)",
         "heel +10.5 (419: +8.7)", "toe +12.6 (455: +9.3)"),
        ("RightFoot", (124, 132, 167, 208),
         "heel +2.4 (123: +3.1), ball +22",
         "ball +4.0 at 0.10/0.23 (131: +5.9 at 0.17/0.29)",
         "heel +10.2 (166: +9.3)", "toe +13.5 (207: +7.9)"),
        ("RightFoot", (281, 291, 342, 369),
         "heel +1.4 (280: +4.2), ball +27",
         "ball +4.8 at 0.05/0.18 (290: +6.6 at 0.10/0.20)",
         "heel +11.4 (341: +9.8)", "toe +11.4 (368: +8.2)"),
    ],
    "cmu_mb_03_01_walk_uneven_terrain.bvh": [
        ("LeftFoot", (None, 173, 221, 281),
         "none: heel down on 173, ball +0.0",
         "ball +0.2 at 0.17/0.09 (172: +0.2 at 0.83/0.63)",
         "heel +11.4 (220: +9.1)", "toe +10.02 (280: +9.0)"),
        ("RightFoot", (None, 89, 120, 195),
         "none: heel down on 88, ball +2.0",
         "ball +1.5 at 0.16/0.18 (88: +3.8 at 0.31/0.32)",
         "heel +10.8 (119: +9.8)", "toe +12.8 (194: +8.1)"),
        ("RightFoot", (248, 259, 320, 370),
         "heel +2.4 (247: +5.2), ball +12",
         "ball +4.8 at 0.16/0.17 (258: +5.2 at 0.12/0.09)",
         "heel +10.4 (319: +9.8)", "toe +10.7 (369: +7.2)"),
    ],
    "cmu_mb_02_03_run_jog.bvh": [
        ("LeftFoot", (57, 63, 73, 76),
         "heel +2.99 (56: +7.2), ball +25",
         "ball +1.4 at 0.18/0.22 (62: +3.7 at 0.28/0.36)",
         "heel +12.8 (72: +8.8)", "toe +12.5 (75: +7.3)"),
        ("RightFoot", (12, 19, 29, 42),
         "heel +1.7 (11: +5.4), ball +14",
         "ball +4.8 at 0.03/0.16 (18: +6.1 at 0.05/0.09)",
         "heel +10.2 (28: +7.0)", "toe +11.1 (41: +7.7)"),
        ("RightFoot", (104, 109, 120, 133),
         "heel -1.3 (103: +6.0), ball +25",
         "ball +3.7 at 0.19/0.21 (108: +7.4 at 0.07/0.41)",
         "heel +13.0 (119: +9.0)", "toe +15.6 (132: +9.2)"),
    ],
    "cmu_mb_09_01_run.bvh": [
        ("LeftFoot", (None, 91, 99, 114),
         "none: heel down on 87, ball +6.5",
         "ball -4.5 at 0.23/0.16 (90: -1.6 at 0.41/0.29)",
         "heel +13.7 (98: +8.7)", "toe +11.4 (113: +3.9)"),
        ("RightFoot", (None, 48, 56, 69),
         "none: heel down on 44, ball +9.3",
         "ball -6.2 at 0.25/0.25 (47: -1.8 at 0.48/0.42)",
         "heel +14.7 (55: +9.2)", "toe +10.5 (68: +7.7)"),
    ],
}

# Contact not wholly in the clip (first, last frame): the foot on the ground at the clip's
# start, or not yet off it at the end (or too near the end to tell).
PARTIAL = {
    "cmu_mb_02_01_walk.bvh": {"LeftFoot": [(265, 344)], "RightFoot": [(2, 30), (330, 344)]},
    "cmu_mb_02_02_walk.bvh": {"LeftFoot": [(245, 299)], "RightFoot": [(2, 31)]},
    "cmu_mb_08_01_walk.bvh": {"LeftFoot": [(2, 36), (200, 278)], "RightFoot": [(260, 278)]},
    "cmu_mb_08_04_slow_walk.bvh": {"LeftFoot": [], "RightFoot": [(2, 59), (430, 485)]},
    "cmu_mb_03_01_walk_uneven_terrain.bvh": {"LeftFoot": [(2, 93), (340, 433)],
                                             "RightFoot": [(2, 22)]},
    "cmu_mb_02_03_run_jog.bvh": {"LeftFoot": [(145, 174)], "RightFoot": []},
    "cmu_mb_09_01_run.bvh": {"LeftFoot": [(2, 28)], "RightFoot": [(125, 149)]},
}
EVENTS = ("strike", "plant", "roll", "lift")


def _reference(name):
    """The hand-read steps of a clip, from its steps file: ``{foot: [(strike, plant, roll,
    lift), ...]}``."""
    document = json.loads((MOCAP / "steps" / name.replace(".bvh", ".json")).read_text())
    return {
        foot: [tuple(step.get(event) for event in EVENTS) for step in steps]
        for foot, steps in document["feet"].items()
    }


def _import_bvh(name):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon_utils.enable("io_anim_bvh", default_set=False)
    bpy.ops.import_anim.bvh(
        filepath=str(MOCAP / name), global_scale=BVH_SCALE,
        update_scene_fps=True, update_scene_duration=True,
    )
    obj = bpy.context.active_object
    assert obj is not None and obj.type == 'ARMATURE'
    return obj


def _suggested(action):
    steps = {}
    for item in action.footfall.steps:
        assert item.suggested, (item.foot, item.plant, item.lift)
        steps.setdefault(item.foot, []).append((
            item.strike if item.has_strike else None, item.plant,
            item.roll if item.has_roll else None, item.lift,
        ))
    return {foot: sorted(cycles, key=lambda c: c[1]) for foot, cycles in steps.items()}


def _contact(cycle):
    """First and last frame on the ground, inclusive."""
    strike, plant, _, lift = cycle
    return (plant if strike is None else strike), lift - 1


def _overlaps(a, b):
    return a[0] <= b[1] and b[0] <= a[1]


def _score(found, reference, partial):
    """Per event, the signed errors of the suggestions that match a reference step; the
    reference steps missed (none or several suggestions on them); the suggestions on no step
    (made up)."""
    errors = {event: [] for event in EVENTS}
    strikes = []  # (reference strike, suggested strike, suggested plant)
    missed, made_up = [], []
    for cycle in reference:
        hits = [f for f in found if _overlaps(_contact(f), _contact(cycle))]
        if len(hits) != 1:
            missed.append((cycle, hits))
            continue
        for event, want, got in zip(EVENTS, cycle, hits[0]):
            if want is not None and got is not None:
                errors[event].append(got - want)
        strikes.append((cycle[0], hits[0][0], hits[0][1]))
    for suggestion in found:
        spans = [_contact(c) for c in reference] + partial
        if not any(_overlaps(_contact(suggestion), span) for span in spans):
            made_up.append(suggestion)
    return errors, strikes, missed, made_up


@pytest.fixture(scope="module")
def detected(footfall):
    """Import each capture once and detect its steps through the operator."""
    out = {}
    for name in NOTES:
        obj = _import_bvh(name)
        fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
        assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
        out[name] = (fps, _suggested(obj.animation_data.action))
    return out


def test_steps_files_are_the_hand_read_cycles(footfall):
    core_steps = footfall.addon.core.steps
    assert sorted(p.name for p in (MOCAP / "steps").iterdir()) == sorted(
        n.replace(".bvh", ".json") for n in NOTES
    )
    for name, notes in NOTES.items():
        text = (MOCAP / "steps" / name.replace(".bvh", ".json")).read_text()
        assert json.loads(text)["version"] == 2
        parsed = core_steps.from_json_text(text, source=name)  # sorted, in order, no overlaps
        noted = {}
        for foot, cycle, *_ in notes:
            noted.setdefault(foot, []).append(cycle)
        assert _reference(name) == noted, name
        assert set(parsed) == {"LeftFoot", "RightFoot"}
        last = int(next(line for line in (MOCAP / name).read_text().splitlines()
                        if line.startswith("Frames:")).split()[1])
        for foot, cycles in noted.items():
            for cycle in cycles:
                first, _ = _contact(cycle)
                assert first >= 2 and cycle[3] + 10 <= last, (name, foot, cycle)  # after the T-pose


@pytest.mark.parametrize("name", list(NOTES))
def test_every_step_of_a_capture_is_suggested_with_its_cycle(detected, name):
    fps, found = detected[name]
    assert fps == pytest.approx(120.0, abs=0.01)
    lines = []
    for foot, reference in _reference(name).items():
        errors, strikes, missed, made_up = _score(found.get(foot, []), reference, PARTIAL[name][foot])
        assert not missed, (foot, missed, found.get(foot))
        assert not made_up, (foot, made_up)
        for event, values in errors.items():
            if values:
                lines.append(f"{foot} {event}: largest {max(map(abs, values))}, "
                             f"mean {np.mean(np.abs(values)):.1f} frames ({len(values)} steps)")
            assert all(abs(v) <= TOLERANCE for v in values), (foot, event, values)
        for want, got, plant in strikes:
            # A reference heel strike is suggested; a suggested one the reference lacks is
            # at most a few frames of a nearly flat landing.
            assert got is not None if want is not None else got is None or plant - got <= 0.05 * fps, (
                foot, want, got, plant
            )
        lines.append(f"{foot} strikes: {sum(w is not None for w, _, _ in strikes)} read, "
                     f"{sum(g is not None for _, g, _ in strikes)} suggested")
    print(f"\n{name} ({'walk' if name in WALKS else 'run'}):\n  " + "\n  ".join(lines))


def test_t_pose_frame_is_never_part_of_a_step(detected):
    for name, (_, found) in detected.items():
        for foot, cycles in found.items():
            assert all(_contact(c)[0] >= 2 for c in cycles), (name, foot, cycles)


def _sample_cycles(scene, last):
    """The procedural walk's cycles (walk_scene's docstring): the heel strikes 2 frames before
    the plant, the foot is flat 13 frames, rolls 3 and is off the ground on plant + 16. The
    clip cuts through one step of the left foot at each end: frame 1 is its mid-stance (its
    plant at -5), and its plant at 139 is not off the ground by the last frame."""
    cycles = {
        foot: [(plant - 2, plant, lift, plant + 16) for plant, lift in steps]
        for foot, steps in scene.steps.items()
    }
    cycles["foot.L"] = [(None, 1, 8, 11)] + cycles["foot.L"] + [(137, 139, None, last + 1)]
    return cycles


@pytest.mark.parametrize("terrain", ["stairs", "flat"])
def test_sample_walk_cycles_are_found_exactly(empty_file, footfall, walk_scene_module, terrain):
    scene = walk_scene_module.build_walk_scene(terrain)
    bpy.context.view_layer.objects.active = scene.armature
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    found = _suggested(scene.armature.animation_data.action)
    assert found == _sample_cycles(scene, bpy.context.scene.frame_end)


def test_suggestions_are_marked_until_accepted(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("flat", cycles=2)
    obj = scene.armature
    bpy.context.view_layer.objects.active = obj
    action = obj.animation_data.action
    bpy.context.scene.frame_set(19)
    assert bpy.ops.footfall.mark_plant(side='L') == {'FINISHED'}
    bpy.context.scene.frame_set(32)
    assert bpy.ops.footfall.mark_lift(side='L') == {'FINISHED'}
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    stored = sorted((s.foot, s.plant, s.lift, s.suggested) for s in action.footfall.steps)
    # The animator's own step is kept; the suggestion on it is left out; the rest suggested.
    assert ("foot.L", 19, 32, False) in stored
    assert all(suggested for foot, plant, lift, suggested in stored if (plant, lift) != (19, 32))
    names = {m.name for m in action.pose_markers}
    assert {"foot.L plant 2", "foot.R strike 1?", "foot.R plant 1?", "foot.R roll 1?"} <= names
    with pytest.raises(footfall.addon.core.errors.StepsError, match="not accepted"):
        footfall.addon.step_storage.require_confirmed(action)
    assert bpy.ops.footfall.accept_steps() == {'FINISHED'}
    assert not any(s.suggested for s in action.footfall.steps)
    assert not any(m.name.endswith("?") for m in action.pose_markers)
    footfall.addon.step_storage.require_confirmed(action)


def test_detection_reads_the_source_action_when_a_bake_is_assigned(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs", cycles=2)
    obj = scene.armature
    bpy.context.view_layer.objects.active = obj
    obj.footfall.terrain = scene.terrain
    source = obj.animation_data.action
    footfall.addon.step_storage.write_steps(source, footfall.addon.core.steps.from_pairs(scene.steps))
    assert bpy.ops.footfall.bake() == {'FINISHED'}
    assert obj.animation_data.action.footfall.baked
    subject = footfall.addon.subject.Subject(bpy.context.scene, obj, footfall.addon.subject.BakeRequest(1, 49))
    steps = footfall.addon.detection.suggest_steps(subject)
    assert obj.animation_data.action.footfall.baked  # the bake is assigned again
    Step = footfall.addon.core.steps.Step
    for foot, pairs in scene.steps.items():
        assert all(Step(p, p + 16, p - 2, lift) in steps[foot] for p, lift in pairs)


def test_bake_refuses_suggested_steps(empty_file, footfall, walk_scene_module):
    scene = walk_scene_module.build_walk_scene("stairs", cycles=2)
    bpy.context.view_layer.objects.active = scene.armature
    scene.armature.footfall.terrain = scene.terrain
    assert bpy.ops.footfall.detect_steps() == {'FINISHED'}
    with pytest.raises(RuntimeError, match="not accepted"):
        bpy.ops.footfall.bake()
    assert bpy.ops.footfall.accept_steps() == {'FINISHED'}
    assert bpy.ops.footfall.bake() == {'FINISHED'}
