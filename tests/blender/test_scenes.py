"""Scenes that generalise (sample_scenes/): the generator builds what it designs, its knees
move like a real walk's, its steps' events agree with the motion, the terrains' descriptions
agree with ray casts, and the measurement reads known cases right."""

import dataclasses

import numpy as np
import pytest

from harness import blender_env, bpy

sample_scenes = blender_env.load_sample_scenes()
from sample_scenes import build, gait, measurement, scenes, terrain  # noqa: E402

# A handful of make quality's seeds: each fps, skinned and bones only, several terrains.
SEEDS = (0, 3, 4, 18, 40)


def _new_file():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)


@pytest.fixture(scope="module", params=SEEDS)
def built(request):
    _new_file()
    spec = scenes.draw_scene(request.param)
    return spec, build.build_scene(spec)


def _footprint(spec, built_scene):
    legs = measurement.SAMPLE_LEGS
    if built_scene.mesh is not None:
        return measurement.footprint_from_mesh(built_scene.mesh, legs)
    return measurement.footprint_from_bones(built_scene.armature, legs, spec.proportions.heel_back,
                                            spec.proportions.foot_width)


def test_draw_scene_is_deterministic_and_covers_every_kind():
    assert scenes.draw_scene(7) == scenes.draw_scene(7)
    counts = {kind: sum(scenes.kind_of(seed) == kind for seed in range(60)) for kind in scenes.KINDS}
    assert min(counts.values()) >= 4, counts
    drawn = [scenes.draw_scene(seed) for seed in SEEDS]
    assert {spec.gait.fps for spec in drawn} == {24, 30, 60}
    assert {spec.skinned for spec in drawn} == {True, False}


def test_blender_evaluates_the_designed_walk(built):
    spec, built_scene = built
    assert built_scene.error <= 1e-4, spec.label()
    # The footprint Blender deforms (the shoe's outline, or the bones' points) is the design's.
    frames = np.arange(spec.frame_start, spec.frame_end + 1)
    sampled = measurement.sample(built_scene.armature, measurement.SAMPLE_LEGS,
                                 _footprint(spec, built_scene), frames, "hips")
    joints = spec.design.joints(frames)
    for side in gait.SIDES:
        designed = gait.footprint_world(spec.design, joints, side)
        got = sampled.legs[f"foot.{side}"]["footprint"]
        assert got.shape == designed.shape
        assert np.abs(got - designed).max() <= 1e-4, spec.label()


def test_fk_knees_move_like_a_real_walk(built):
    """Largest knee change per frame 7-12 degrees at 24 fps (scaled by fps / 24), swing knee
    flexion 55-65 degrees, the stance knee slightly bent: measured on Blender's joints."""
    spec, built_scene = built
    frames = np.arange(spec.frame_start, spec.frame_end + 1)
    sampled = measurement.sample(built_scene.armature, measurement.SAMPLE_LEGS,
                                 _footprint(spec, built_scene), frames, "hips")
    for foot, leg in sampled.legs.items():
        upper, lower = leg["knee"] - leg["hip"], leg["ankle"] - leg["knee"]
        flexion = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", upper, lower)
                                               / np.linalg.norm(upper, axis=1) / np.linalg.norm(lower, axis=1), -1, 1)))
        speed = np.abs(np.diff(flexion)).max() * spec.gait.fps / 24
        assert 7.0 <= speed <= 12.0, (spec.label(), foot, speed)
        # The design's peak is 55-65; whole frames may miss it by a little.
        assert 53.0 <= flexion.max() <= 65.0, (spec.label(), foot, flexion.max())
        flat = measurement._phase_masks(frames, built_scene.steps[foot])["flat"]
        assert 3.0 <= flexion[flat].min() and flexion[flat].max() <= gait.STANCE_KNEE_MAX, (spec.label(), foot)


def test_events_agree_with_the_motion_on_flat_ground():
    """On flat ground the heel stays put from the strike, the whole foot from the plant, the
    ball from the roll to the lift; the foot is not flat before its plant, the heel is up
    after the roll, the toes leave the ground at the lift."""
    for seed in (4, 18):  # 24 and 60 fps, skinned and bones only
        _new_file()
        spec = dataclasses.replace(scenes.draw_scene(seed), kind="flat", terrain_options={})
        built_scene = build.build_scene(spec, verify=False)
        frames = np.arange(spec.frame_start, spec.frame_end + 1)
        sampled = measurement.sample(built_scene.armature, measurement.SAMPLE_LEGS,
                                     _footprint(spec, built_scene), frames, "hips")
        numbers = measurement.measure(sampled, sampled, built_scene.description, built_scene.steps, spec.gait.fps)
        assert numbers["sliding_m"] <= 1e-5 and numbers["planted_error_m"] <= 1e-5, spec.label()
        assert numbers["swing_penetration_m"] <= 1e-5 and numbers["contact_penetration_m"] <= 1e-5
        for foot, steps in built_scene.steps.items():
            points = sampled.legs[foot]["footprint"]
            for step in steps:
                if "strike" in step and step["strike"] < step["plant"]:
                    before = points[step["plant"] - 1 - frames[0]]
                    assert before[4:, 2].min() > 1e-5, "toes down before the plant"
                if "roll" in step and step["lift"] - 1 <= frames[-1] and step["roll"] < step["lift"] - 1:
                    assert points[step["roll"] + 1 - frames[0], :2, 2].min() > 1e-4, "heel not up in the roll"
                if step["lift"] <= frames[-1]:
                    assert points[step["lift"] - frames[0], :, 2].min() > 1e-5, "toes still down at the lift"


def _ray_heights(xy):
    scene, depsgraph = bpy.context.scene, bpy.context.evaluated_depsgraph_get()
    out = []
    for x, y in xy:
        hit, location, *_ = scene.ray_cast(depsgraph, (float(x), float(y), 10.0), (0.0, 0.0, -1.0), distance=40.0)
        out.append(location.z if hit else np.nan)
    return np.array(out)


@pytest.mark.parametrize("kind", scenes.KINDS)
def test_terrain_description_agrees_with_ray_casts(kind):
    seed = next(s for s in range(60) if scenes.kind_of(s) == kind)
    spec = scenes.draw_scene(seed)
    description = spec.terrain()
    _new_file()
    build.build_terrain(description)
    rng = np.random.default_rng(seed)
    s_back, s_end = scenes._span(spec)
    xy = np.column_stack([rng.uniform(-0.5, 0.5, 400), -rng.uniform(s_back + 0.1, s_end - 0.1, 400)])
    if kind in ("stairs", "stairs_updown", "stairs_stride"):  # and right beside each riser
        edges = np.array([s for s, _ in scenes.stair_edges(spec)])
        xy = np.concatenate([xy, np.column_stack([np.full(2 * len(edges), 0.1),
                                                  -np.concatenate([edges - 0.002, edges + 0.002])])])
    expected, cast = description.height(xy[:, 0], xy[:, 1]), _ray_heights(xy)
    assert np.isfinite(expected).all()
    assert np.abs(expected - cast).max() <= 1e-4, (kind, np.abs(expected - cast).max())


def test_clearance_past_a_riser_is_the_distance_through_it():
    """A toe 4 mm past a riser, halfway up it, is 4 mm deep (not the riser's height)."""
    stairs = scenes.stairs_profile([(1.0, 0.16), (1.3, 0.32)], -1.0, 3.0, "stairs")
    assert stairs.clearance(np.array([0.0, -1.004, 0.08])) == pytest.approx(-0.004)
    assert stairs.clearance(np.array([0.0, -1.10, 0.155])) == pytest.approx(-0.005)  # under the tread
    assert stairs.clearance(np.array([0.0, -1.10, 0.20])) == pytest.approx(0.04)
    assert stairs.clearance(np.array([0.0, -0.9, 0.02])) == pytest.approx(0.02)  # before the riser
    slope = terrain.Profile("slope", np.array([(1.0, 0.0), (-1.0, 0.0), (-3.0, 2.0)]))
    assert slope.clearance(np.array([0.0, -2.0, 0.99])) == pytest.approx(-0.01 / np.sqrt(2))


def _sample_with(footprint, knee_bend_deg, frames):
    """A Sample whose left foot has ``footprint`` (N, P, 3) and whose knee bends by the
    given angles in the leg's plane (a thigh straight down, a hinge along +X)."""
    n = len(frames)
    bend = np.radians(knee_bend_deg)
    hip = np.tile([0.1, 0.0, 0.9], (n, 1))
    knee = hip - [0.0, 0.0, 0.45]
    ankle = knee + 0.43 * np.column_stack([np.zeros(n), np.sin(bend), -np.cos(bend)])
    thigh = np.tile(np.eye(4), (n, 1, 1))
    leg = {"hip": hip, "knee": knee, "ankle": ankle, "ball": ankle + [0.0, -0.15, 0.0],
           "thigh": thigh, "footprint": footprint}
    return measurement.Sample(np.asarray(frames), {"foot.L": leg}, hip + [0.0, 0.0, 0.04])


def test_measurement_catches_a_footprint_corner_inside_a_box_side():
    boxes = terrain.Boxes("rubble", np.array([[0.12, 0.40, -0.60, -0.30, 0.0, 0.08]]), (-1.0, 1.0, -2.0, 1.0))
    frames = np.arange(1, 6)
    # Planted on the floor beside the box, the outer heel corner 6 mm inside its side.
    footprint = np.array([[0.126, -0.35, 0.0], [0.05, -0.35, 0.0], [0.126, -0.50, 0.0], [0.05, -0.50, 0.0],
                          [0.126, -0.60 + 0.001, 0.0], [0.05, -0.599, 0.0]])
    footprint = np.repeat(footprint[None], len(frames), axis=0)
    still = _sample_with(footprint, np.full(len(frames), 10.0), frames)
    steps = {"foot.L": [{"plant": 1, "lift": 6}]}
    numbers = measurement.measure(still, still, boxes, steps, 24.0)
    assert numbers["contact_penetration_m"] == pytest.approx(0.006)
    assert numbers["planted_error_m"] == pytest.approx(0.006)
    assert numbers["sliding_m"] == 0.0


def test_measurement_calls_a_one_frame_knee_jump_a_pop_and_a_reversed_knee_a_flip():
    frames = np.arange(1, 11)
    flat = terrain.Profile("flat", np.array([(1.0, 0.0), (-3.0, 0.0)]))
    footprint = np.repeat(np.array([[0.1, 0.3, 0.05]] * 6)[None], len(frames), axis=0)
    fk_bend = 10.0 + 2.0 * np.arange(len(frames))  # 2 deg a frame
    jump = fk_bend.copy()
    jump[5:] += 20.0
    fk, popped = _sample_with(footprint, fk_bend, frames), _sample_with(footprint, jump, frames)
    numbers = measurement.measure(fk, popped, flat, {"foot.L": []}, 24.0)
    assert numbers["knee_change_deg"] == pytest.approx(22.0)
    assert numbers["knee_ratio"] == pytest.approx(11.0)
    assert numbers["feet"]["foot.L"]["knee_change_frame"] == 6
    reversed_knee = _sample_with(footprint, -fk_bend, frames)
    assert measurement.measure(fk, reversed_knee, flat, {"foot.L": []}, 24.0)["flips"] == len(frames)


def test_classic_walk_dressed_as_a_character(walk_scene_module):
    """The classic sample rig with the character mesh: its shoes' bottoms are the sole, on the
    floor while planted; the default build stays mesh-less."""
    _new_file()
    plain = walk_scene_module.build_walk_scene("flat", cycles=1)
    assert not [o for o in bpy.data.objects if o.type == "MESH" and o.name not in plain.terrain.all_objects]
    _new_file()
    dressed = walk_scene_module.build_walk_scene("flat", cycles=2, character=True)
    mesh = bpy.data.objects[walk_scene_module.character_mesh.MESH_NAME]
    footprint = measurement.footprint_from_mesh(mesh, measurement.SAMPLE_LEGS)
    assert all(len(v) == 6 for v in footprint.vertices.values())
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    sampled = measurement.sample(dressed.armature, measurement.SAMPLE_LEGS, footprint, frames, "hips")
    for foot, steps in dressed.steps.items():
        planted = np.zeros(len(frames), bool)
        for plant, lift in steps:
            planted |= (frames >= plant) & (frames < lift)
        sole = sampled.legs[foot]["footprint"][planted]
        assert np.abs(sole[..., 2]).max() <= 1e-4, foot
