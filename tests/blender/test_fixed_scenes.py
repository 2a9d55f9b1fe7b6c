"""Issue 14 on fixed scenes: every scene of its table (``scenes.ISSUE_TABLE``) within its
measures, and one scene for each mechanism it traced: a take-off at full reach with the toe at
the next riser, a landing just past a riser, a clip that ends while a foot swings up the
stairs, and a shoe whose outer edge lies over a box's side.

Each scene is built by ``sample_scenes`` (a designed walk, the character's skinned shoes or the
bones alone, the terrain from the same numbers), baked with ``bpy.ops.footfall.bake`` and
measured on what Blender evaluates with ``sample_scenes/measurement.py`` (no Footfall code).
Each mechanism test first checks that its scene really has the case it is about."""

import dataclasses

import numpy as np
import pytest

from harness import blender_env, bpy

blender_env.load_sample_scenes()
from sample_scenes import bakes, measurement, metarig, scenes, terrain  # noqa: E402

INSIDE = measurement.LIMITS["swing_penetration_m"]  # nothing more than 5 mm inside
PLANTED = measurement.LIMITS["planted_error_m"]
KNEE = measurement.LIMITS["knee_ratio"]  # times the clip's own fastest knee
LANDING = 0.01  # the ankle on its plant frame where FK plants it (m, horizontally; as test_swing)


def _row_summary(measured):
    n = measured.numbers
    return (f"{measured.spec.label()}: planted {n['planted_error_m'] * 1000:.1f} mm, inside swing "
            f"{n['swing_penetration_m'] * 1000:.1f} / contact {n['contact_penetration_m'] * 1000:.1f} mm, "
            f"sliding {n['sliding_m'] * 1000:.2f} mm/frame, knee {n['knee_change_deg']:.1f} deg/frame "
            f"against FK's {n['fk_knee_change_deg']:.1f} ({n['knee_ratio']:.2f}x), flips {n['flips']}; worst "
            "frames " + ", ".join(f"{foot} {f['planted_frame']}/{f['sliding_frame']}/{f['knee_change_frame']}"
                                  for foot, f in n["feet"].items()) + " (planted/sliding/knee)")


@pytest.mark.parametrize("name", list(scenes.ISSUE_TABLE))
def test_issue_table_scene_is_within_the_measures(footfall, request, name):
    row = scenes.ISSUE_TABLE[name]
    rig_file = request.getfixturevalue("rigify_file") if row.rig == "metarig" else None
    measured = bakes.bake_table_row(footfall, name, rig_file)
    numbers, summary = measured.numbers, _row_summary(measured)
    print(summary)
    limits = measurement.limits(measured.spec.kind)
    # The terrain was the bake's to fit: FK stands up to the whole stairs' height off it.
    assert numbers["fk_deviation_m"] > 0.05, summary
    assert numbers["planted_error_m"] <= limits["planted_error_m"], summary
    assert numbers["sliding_m"] <= limits["sliding_m"], summary
    assert numbers["swing_penetration_m"] <= limits["swing_penetration_m"], summary
    assert numbers["contact_penetration_m"] <= limits["contact_penetration_m"], summary
    assert numbers["knee_ratio"] <= limits["knee_ratio"], summary
    assert numbers["flips"] == limits["flips"], summary
    if "pivot_error_m" in limits:
        assert numbers["pivot_error_m"] <= limits["pivot_error_m"], summary


def test_the_metarig_walks_the_designed_gait_on_its_own_floor(footfall, rigify_file):
    """The metarig row's walk is the design, as Blender evaluates its keys, and a clean one:
    its planted soles flat on the floor z = 0 and still, its swings above it."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    obj = metarig.append_rig(rigify_file)
    proportions = metarig.proportions(obj)
    spec = scenes.table_scene("metarig_stairs", proportions)
    built = metarig.build_scene(spec, obj)
    assert built.error <= 1e-4
    footprint = measurement.footprint_from_bones(obj, measurement.SAMPLE_LEGS, proportions.heel_back,
                                                 proportions.foot_width, floor=0.0)
    fk = measurement.sample(obj, measurement.SAMPLE_LEGS, footprint, np.arange(spec.frame_start, spec.frame_end + 1),
                            metarig.PELVIS)
    floor = terrain.Profile("flat", np.array([(10.0, 0.0), (-20.0, 0.0)]))
    numbers = measurement.measure(fk, fk, floor, built.steps, spec.gait.fps)
    assert numbers["planted_error_m"] <= 1e-4 and numbers["sliding_m"] <= 1e-4, numbers
    assert numbers["swing_penetration_m"] <= 1e-4 and numbers["contact_penetration_m"] <= 1e-4, numbers


# --- the mechanisms ------------------------------------------------------------------------------

def _per_frame(measured, foot):
    return measurement.frame_measures(measured.fk.legs[foot], measured.baked.legs[foot], measured.spec.terrain())


def _index(measured, frame):
    return int(frame - measured.baked.frames[0])


def _designed_steps(spec, foot):
    """The design's steps of ``foot`` (``foot.L``) that strike and lift inside the clip, with
    the heel's landing place (``_Step.heel``, s = -y of the sole's rear edge)."""
    return [step for step in spec.design.steps_all[foot.split(".")[1]]
            if spec.frame_start <= step.strike and step.lift <= spec.frame_end]


def _swing_after(spec, foot, step):
    """(lift, next strike) of the swing after ``step``, or None past the clip."""
    later = [s for s in spec.design.steps_all[foot.split(".")[1]] if s.strike > step.lift]
    return (step.lift, later[0].strike) if later and later[0].strike <= spec.frame_end else None


def _distance_to_polyline(point, polyline):
    """Distance from ``point`` (2,) to the polyline through ``polyline`` (K, 2)."""
    a, b = polyline[:-1], polyline[1:]
    along = np.einsum("ij,ij->i", point - a, b - a) / np.maximum(np.einsum("ij,ij->i", b - a, b - a), 1e-18)
    nearest = a + np.clip(along, 0.0, 1.0)[:, None] * (b - a)
    return float(np.linalg.norm(point - nearest, axis=1).min())


def _largest_change(values):
    return float(np.abs(np.diff(values)).max())


def test_take_off_at_full_reach_with_the_toe_at_the_next_riser_neither_pops_nor_scrapes(footfall):
    """The table's stairs (rise 0.17, run 0.27) walked a tread a step, slowly (0.5 m/s): each
    trailing leg leaves its tread nearly straight, at 99% or more of its length, with its toes
    5 mm short of the next riser, so the foot must rise a whole riser before it can move on."""
    spec = scenes.fixed_scene("take-off at full reach", "stairs", rise=0.17, run=0.27, speed=0.5)
    measured = bakes.bake_spec(footfall, spec)
    risers = np.array([s for s, _ in scenes.stair_edges(spec)])
    legs_length = spec.proportions.leg
    fk_knee = np.radians(measured.numbers["fk_knee_change_deg"])
    take_offs = 0
    for foot in ("foot.L", "foot.R"):
        leg, per_frame = measured.baked.legs[foot], _per_frame(measured, foot)
        for step in _designed_steps(spec, foot):
            swing = _swing_after(spec, foot, step)
            last = _index(measured, step.lift - 1)  # the last frame on the tread
            reach = np.linalg.norm(leg["ankle"][last] - leg["hip"][last]) / legs_length
            toe = float((-leg["footprint"][last, :, 1]).max())
            ahead = risers[risers > toe - 1e-6]
            if swing is None or not ahead.size or reach < 0.99 or ahead[0] - toe > 0.01:
                continue
            take_offs += 1
            rows = slice(last, _index(measured, swing[1]) + 1)
            context = (f"{foot} take-off on frame {step.lift} (reach {reach:.3f} of the leg, toes "
                       f"{(ahead[0] - toe) * 1000:.1f} mm from the riser)")
            knee = _largest_change(per_frame["bend"][rows])
            print(f"{context}: knee {np.degrees(knee):.1f} deg/frame (FK's fastest {np.degrees(fk_knee):.1f}), "
                  f"deepest {per_frame['deepest'][rows].max() * 1000:.1f} mm")
            assert knee <= KNEE * fk_knee, f"{context}: knee {np.degrees(knee):.1f} deg/frame"
            swing_rows = slice(_index(measured, swing[0]), _index(measured, swing[1]))
            assert per_frame["deepest"][swing_rows].max() <= INSIDE, (
                f"{context}: {per_frame['deepest'][swing_rows].max() * 1000:.1f} mm inside")
    assert take_offs >= 6, take_offs  # every step up the stairs, both feet


def test_landing_just_past_a_riser_keeps_its_frame_and_place_without_a_snap(footfall):
    """Stairs up and down whose every plant puts the heel 1 cm past a riser: going up the heel
    passes over the riser's top edge just before it lands, going down it comes down past the
    edge it has just left."""
    spec = scenes.fixed_scene("landing near a riser", "stairs_updown", rise=0.17, run=0.35, speed=0.7,
                              offset=0.01 / 0.35, count_up=5, landing=1, count_down=5)
    measured = bakes.bake_spec(footfall, spec)
    risers = np.array([s for s, _ in scenes.stair_edges(spec)])
    landings = 0
    for foot in ("foot.L", "foot.R"):
        leg, fk = measured.baked.legs[foot], measured.fk.legs[foot]
        per_frame = _per_frame(measured, foot)
        fk_rise = _largest_change(fk["ankle"][:, 2])  # FK's fastest vertical ankle motion
        fk_pitch = _largest_change(per_frame["fk_pitch"])
        fk_knee = _largest_change(per_frame["fk_bend"])
        for step in _designed_steps(spec, foot):
            past = step.heel - risers
            if not np.any((past > 0) & (past < 0.02)):
                continue
            landings += 1
            plant = _index(measured, step.plant)
            near = slice(_index(measured, step.strike) - 4, plant + 1)
            context = f"{foot} landing on frame {step.plant} ({past[past > 0].min() * 1000:.0f} mm past a riser)"
            landed = np.linalg.norm(leg["ankle"][plant, :2] - fk["ankle"][plant, :2])
            drop = _largest_change(leg["ankle"][near, 2])
            turn = _largest_change(per_frame["pitch"][near])
            knee = _largest_change(per_frame["bend"][near])
            print(f"{context}: landed {landed * 1000:.1f} mm from FK's, sole {per_frame['lowest'][plant] * 1000:.1f} mm "
                  f"up; ankle {drop * 1000:.0f} mm/frame (FK's fastest {fk_rise * 1000:.0f}), pitch "
                  f"{np.degrees(turn):.1f} deg/frame (FK's {np.degrees(fk_pitch):.1f}), knee "
                  f"{np.degrees(knee):.1f} (FK's {np.degrees(fk_knee):.1f})")
            assert landed <= LANDING, context
            assert abs(per_frame["lowest"][plant]) <= PLANTED, context
            assert per_frame["deepest"][near].max() <= INSIDE, context
            assert drop <= 2 * fk_rise, f"{context}: the ankle moves {drop * 1000:.0f} mm in a frame"
            assert turn <= 2 * fk_pitch, f"{context}: the foot turns {np.degrees(turn):.1f} deg in a frame"
            assert knee <= KNEE * fk_knee, f"{context}: knee {np.degrees(knee):.1f} deg/frame"
    assert landings >= 8, landings  # every plant on the stairs, up and down


def test_a_clip_ending_in_a_swing_up_the_stairs_swings_as_if_it_went_on(footfall):
    """The clip ends while a foot swings onto the next tread up, a frame before it would land:
    the swing is planned towards the step the walk would take next, traced ahead on the stairs,
    so the foot takes the path it takes where the clip goes on (held at the last step's height
    instead, it ends 58 mm off that path, hovering 0.2 m over the tread), with no jump on the
    last frames."""
    going_on = scenes.fixed_scene("the stairs going on", "stairs", rise=0.17, run=0.35, speed=0.7, count_up=15)
    risers = np.array([s for s, _ in scenes.stair_edges(going_on)])
    step = [step for step in going_on.design.steps_all["L"] if step.heel > risers[3]][0]
    lift, strike = _swing_after(going_on, "foot.L", step)
    end = strike - 1
    cut = dataclasses.replace(going_on, frame_end=end, name="the clip ending in a swing up the stairs")
    long, short = bakes.bake_spec(footfall, going_on), bakes.bake_spec(footfall, cut)
    swing = slice(_index(short, lift), _index(short, end) + 1)
    ankle, per_frame = short.baked.legs["foot.L"]["ankle"], _per_frame(short, "foot.L")
    # The path in space: how far each frame's ankle is from the ankle's path where the clip
    # goes on (the polyline through its frames, in the leg's vertical plane).
    path = long.baked.legs["foot.L"]["ankle"][_index(long, lift):_index(long, strike) + 1, 1:]
    off_path = max(_distance_to_polyline(point, path) for point in ankle[swing, 1:])
    fk_rise = _largest_change(short.fk.legs["foot.L"]["ankle"][:, 2])
    rise = _largest_change(ankle[swing, 2])
    knee, fk_knee = _largest_change(per_frame["bend"][swing]), _largest_change(per_frame["fk_bend"])
    print(f"clip ending on frame {end}, foot.L swinging {lift}-{strike}: {off_path * 1000:.1f} mm off the path "
          f"where the clip goes on; ankle {rise * 1000:.0f} mm/frame (FK's fastest {fk_rise * 1000:.0f}), knee "
          f"{np.degrees(knee):.1f} deg/frame (FK's {np.degrees(fk_knee):.1f}), deepest "
          f"{per_frame['deepest'][swing].max() * 1000:.1f} mm")
    assert off_path <= 0.01, off_path
    assert rise <= 2 * fk_rise, rise
    assert knee <= KNEE * fk_knee, np.degrees(knee)
    assert per_frame["deepest"][swing].max() <= INSIDE


@pytest.mark.parametrize("skinned", [True, False], ids=["skinned shoes", "bones and Sole Width"])
def test_a_shoe_edge_over_a_box_stands_on_it_with_no_corner_inside(footfall, skinned):
    """A walk over flat ground with one box, 8 cm high, under the outer 3 cm of one plant's
    shoe: the foot stands on the box top (or tilts, within the tilt limit) with no point of its
    outline inside the box, and its swings to and from there pass over the box's side."""
    base = scenes.fixed_scene("a shoe edge over a box", "rubble", step_length=0.6, speed=1.0, boxes=(),
                              skinned=skinned)
    p = base.proportions
    plant = [step for step in _designed_steps(base, "foot.L") if step.strike > 40][0]
    outer = p.hip_half_width + p.foot_width / 2
    box = (outer - 0.03, outer + 0.25, -(plant.heel + p.foot_length + 0.1), -(plant.heel - 0.1), 0.0, 0.08)
    spec = scenes.fixed_scene("a shoe edge over a box", "rubble", step_length=0.6, speed=1.0, boxes=[box],
                              skinned=skinned)
    measured = bakes.bake_spec(footfall, spec)
    terrain = spec.terrain()
    flat = slice(_index(measured, plant.plant), _index(measured, plant.roll))
    fk_print = measured.fk.legs["foot.L"]["footprint"][flat.start]
    over = terrain.height(fk_print[:, 0], fk_print[:, 1])
    assert over.max() == pytest.approx(0.08) and over.min() == 0.0  # the shoe straddles the box's side
    per_frame = _per_frame(measured, "foot.L")
    footprint = measured.baked.legs["foot.L"]["footprint"][flat]
    # The sole's plane: its tilt from the horizontal, on every flat frame.
    centred = footprint - footprint.mean(axis=1, keepdims=True)
    normals = np.linalg.svd(centred)[2][:, -1]
    tilt = np.degrees(np.arccos(np.abs(normals[:, 2]))).max()
    print(f"{spec.label()}: on the box {np.abs(per_frame['lowest'][flat]).max() * 1000:.1f} mm from the "
          f"terrain, {per_frame['deepest'][flat].max() * 1000:.1f} mm inside, tilted {tilt:.1f} deg; swings "
          f"{measured.numbers['feet']['foot.L']['swing_penetration_m'] * 1000:.1f} mm inside")
    assert np.abs(per_frame["lowest"][flat]).max() <= PLANTED
    assert per_frame["deepest"][flat].max() <= INSIDE
    assert tilt <= 30.0 + 0.5  # the Tilt Limit
    assert measured.numbers["feet"]["foot.L"]["swing_penetration_m"] <= INSIDE
    over = measurement.over_limits(measured.numbers, spec.kind)
    assert not over, (over, measured.numbers)
