"""Key reduction: the fewest keys that keep the legs, in world space, within a tolerance of the
bake keyed on every frame.

A synthetic walker (hips, two legs of thigh, shin, foot and toe) walks with smooth FK; the
reduced keys are evaluated (F-curves in numpy, as Blender evaluates them) and the legs
composed frame by frame here, independently of the solve's array code, and measured against
the per-frame walk.
"""

import dataclasses

import numpy as np
import pytest

from footfall.addon.core import clip, reduction, rotations, solve
from terrains import HeightField

FPS = 60
CYCLE = 72  # frames per gait cycle
TOLERANCE = 5e-4
# Planted frames: each foot half of the cycle, the two feet half a cycle apart.
PHASE = {"L": 0.0, "R": np.pi}


def _rest(head, rotation):
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = head
    return matrix


def _rx(angle):
    return rotations.axis_angle_matrix([1.0, 0.0, 0.0], angle)


def _rz(angle):
    return rotations.axis_angle_matrix([0.0, 0.0, 1.0], angle)


DOWN, AHEAD = _rx(-np.pi / 2), _rz(np.pi)  # a bone's Y axis pointing down, or ahead (-Y)


def _rig():
    rest = {"hips": _rest((0, 0, 1.0), np.eye(3))}
    parent = {"hips": None}
    legs = []
    for side, x in (("L", 0.1), ("R", -0.1)):
        names = [f"{part}.{side}" for part in ("thigh", "shin", "foot", "toe")]
        heads = [(x, 0, 0.95), (x, 0, 0.5), (x, 0, 0.08), (x, -0.12, 0.08)]
        for name, head, turn, up in zip(names, heads, (DOWN, DOWN, AHEAD, AHEAD), ["hips", *names]):
            rest[name], parent[name] = _rest(head, turn), up
        # The footprint: heel, ball and toe tip rows, three points across each (footprint.py).
        sole = tuple(
            clip.SolePoint(bone, np.linalg.inv(rest[bone]) @ np.array([x + across, y, 0.0, 1.0]))
            for bone, y in ((names[2], 0.03), (names[2], -0.12), (names[3], -0.2))
            for across in (-0.04, 0.0, 0.04)
        )
        legs.append(clip.LegRig(*names, sole))
    return clip.RigRest("hips", tuple(legs), rest, parent)


def _turn_about_x(angle):
    """Unit quaternions (N, 4) turning about the bone's own X axis."""
    return np.column_stack([np.cos(angle / 2), np.sin(angle / 2), np.zeros((len(angle), 2))])


def _walk(count=3 * CYCLE, pop_at=None, object_matrix=None, toes=False):
    """The per-frame walk: samples, the rotation channels, the hips location, planted masks;
    with ``toes``, the toes turned by the bake too (flexing through each step)."""
    frames = np.arange(1, count + 1)
    t = 2 * np.pi * np.arange(count) / CYCLE
    location = np.column_stack([np.zeros(count), -0.02 * np.arange(count), 0.02 * np.sin(2 * t)])
    hips = np.tile(np.eye(4), (count, 1, 1))
    hips[:, :3, 3] = (0, 0, 1.0) + location
    quaternions, planted = {}, {}
    for side, phase in PHASE.items():
        swing = np.sin(t + phase)
        angles = {"thigh": 0.4 * swing, "shin": -0.3 * (1 + np.cos(t + phase)), "foot": 0.2 * swing}
        if toes:
            angles["toe"] = 0.3 * np.clip(np.sin(2 * (t + phase)), 0.0, None) ** 2
        if pop_at is not None:
            angles["shin"][pop_at:] += 0.05  # a knee that pops 3 degrees in one frame
        for part, angle in angles.items():
            quaternions[f"{part}.{side}"] = _turn_about_x(angle)
        planted[f"foot.{side}"] = swing < 0
    unit = np.tile(np.eye(4), (count, 1, 1))
    samples = clip.PoseSamples(
        frames, FPS, np.tile(np.eye(4), (count, 1, 1)) if object_matrix is None else object_matrix,
        {"hips": hips}, {} if toes else {"toe.L": unit, "toe.R": unit},
        quaternions, {name: np.zeros((count, 3)) for name in quaternions},
        {name: np.ones((count, 1, 3)) for name in quaternions},
    )
    return samples, quaternions, location, planted


def _leg_result(planted, hinge):
    fields = {f.name: None for f in dataclasses.fields(clip.LegResult)}
    return clip.LegResult(**dict(fields, planted=planted, hinge=hinge))


def _solution(samples, rig, planted):
    count = len(samples.frames)
    world = solve.evaluate_legs(rig, samples, samples.basis_rotation, np.zeros((count, 3)))
    legs = {
        leg.foot: _leg_result(planted[leg.foot], world[leg.thigh][:, :3, :3] @ np.array([1.0, 0.0, 0.0]))
        for leg in rig.legs
    }
    zeros = np.zeros(count)
    return clip.ClipSolution(samples.frames, samples.basis_rotation, np.zeros((count, 3)), zeros, zeros, zeros, legs,
                             np.zeros((count, 3)))


class _Sky:
    """No terrain anywhere."""

    above, below = 0.6, 1.0

    def heights(self, points, above, below):
        return np.full(len(points), -np.inf)


def _world_points(rig, samples, rotations_of, location):
    """Each leg's hip, knee, ankle, ball and footprint (N, 13, 3), frame by frame: the
    bones composed as Blender composes them, ``parent @ parent_rest^-1 @ rest @ basis``."""
    out = {}
    for leg in rig.legs:
        points = []
        for frame in range(len(samples.frames)):
            hips = np.eye(4)
            hips[:3, 3] = rig.rest["hips"][:3, 3] + location[frame]
            world, parent, matrices = samples.object_matrix[frame] @ hips, "hips", {}
            for name in leg.bones:
                basis = np.eye(4)
                if name in rotations_of:
                    basis[:3, :3] = rotations.matrix_from_quat(rotations.normalize(rotations_of[name][frame]))
                world = world @ np.linalg.inv(rig.rest[parent]) @ rig.rest[name] @ basis
                matrices[name], parent = world, name
            joints = [matrices[name][:3, 3] for name in leg.bones]
            sole = [(matrices[p.bone] @ p.local)[:3] for p in leg.sole]
            points.append(joints + sole)
        out[leg.foot] = np.array(points)
    return out


def _reduce(samples, quaternions, location, planted, terrain=None, tolerance=TOLERANCE, mode='QUATERNION'):
    rig = _rig()
    channels = {}
    for name, quaternion in quaternions.items():
        values = quaternion if mode == 'QUATERNION' else rotations.matrix_to_euler(
            rotations.matrix_from_quat(quaternion), mode
        )
        channels[name] = reduction.Channel(values, mode)
    reduced = reduction.reduce_keys(
        rig, samples, _solution(samples, rig, planted), channels, location, tolerance,
        terrain or _Sky(),
    )
    frames = samples.frames.astype(float)
    curves = {}
    for name, keys in reduced.rotations.items():
        values = keys.evaluate(frames)
        curves[name] = values if mode == 'QUATERNION' else rotations.quat_from_matrix(
            rotations.euler_to_matrix(values, mode)
        )
    return rig, reduced, curves, reduced.pelvis_location.evaluate(frames)


def _deviations(samples, quaternions, location, rig, curves, reduced_location):
    before = _world_points(rig, samples, quaternions, location)
    after = _world_points(rig, samples, curves, reduced_location)
    return {foot: np.linalg.norm(after[foot] - before[foot], axis=-1) for foot in before}, after


def test_a_curve_through_keys_of_a_parabola_is_the_parabola():
    # The cubic through two keys with the parabola's slopes is the parabola itself: no slope
    # fits the frames between better.
    frames = np.arange(10, 50)
    values = np.column_stack([0.01 * (frames - 23.0) ** 2, 3.0 - 0.5 * frames])
    keyed = np.zeros(len(frames), dtype=bool)
    keyed[[0, 7, 8, 20, 39]] = True
    keys = reduction.keys_through(frames, values, keyed)
    np.testing.assert_array_equal(keys.co[:, 0], frames[keyed])
    np.testing.assert_allclose(keys.evaluate(frames.astype(float)), values, rtol=1e-6, atol=1e-6)


def test_handles_are_aligned_and_a_third_of_the_way_to_the_neighbours():
    frames = np.arange(30)
    values = np.sin(frames / 4.0)[:, None]
    keyed = np.zeros(30, dtype=bool)
    keyed[[0, 4, 13, 29]] = True
    co, left, right = reduction.keys_through(frames, values, keyed).curve(0)
    gaps = np.diff(co[:, 0])
    single = 1e-5  # keys are kept in single precision (frames up to 34 here)
    np.testing.assert_allclose(co[1:, 0] - left[1:, 0], gaps / 3, atol=single)
    np.testing.assert_allclose(right[:-1, 0] - co[:-1, 0], gaps / 3, atol=single)
    # The end keys reach out as far as in.
    assert co[0, 0] - left[0, 0] == pytest.approx(gaps[0] / 3, abs=single)
    assert right[-1, 0] - co[-1, 0] == pytest.approx(gaps[-1] / 3, abs=single)
    # Aligned: both handles on one line through the key.
    slope_in = (co[:, 1] - left[:, 1]) / (co[:, 0] - left[:, 0])
    slope_out = (right[:, 1] - co[:, 1]) / (right[:, 0] - co[:, 0])
    np.testing.assert_allclose(slope_in, slope_out, atol=10 * single)


def _squared_miss(co, slopes, frames, values):
    """How far the curve through keys ``co`` (K, 2) with aligned handles along ``slopes`` (K,),
    a third of the way to the neighbours, misses ``values`` on ``frames``: the sum of squares."""
    reach = np.diff(co[:, 0]) / 3.0
    before, after = np.r_[reach[:1], reach], np.r_[reach, reach[-1:]]
    left = np.column_stack([co[:, 0] - before, co[:, 1] - slopes * before])
    right = np.column_stack([co[:, 0] + after, co[:, 1] + slopes * after])
    curve = reduction.ChannelKeys(co, left, right).evaluate(frames.astype(float))
    return float(np.sum((curve - values) ** 2))


def test_the_slopes_are_those_that_fit_the_frames_between_the_keys_best():
    # Least squares: turning any key's handles either way misses the frames between by more.
    frames = np.arange(60)
    values = np.sin(frames / 5.0) + 0.2 * np.sin(frames / 1.7)
    keyed = np.zeros(60, dtype=bool)
    keyed[[0, 4, 5, 13, 20, 27, 40, 59]] = True
    co, left, _ = reduction.keys_through(frames, values[:, None], keyed).curve(0)
    slopes = (co[:, 1] - left[:, 1]) / (co[:, 0] - left[:, 0])
    best = _squared_miss(co, slopes, frames, values)
    for key in range(len(co)):
        for nudge in (-0.01, 0.01):
            turned = slopes.copy()
            turned[key] += nudge
            assert _squared_miss(co, turned, frames, values) > best, (key, nudge)
    # Nearer than keys along the values' own slope (central differences).
    own = np.gradient(values, edge_order=2)[keyed]
    assert best * 2 < _squared_miss(co, own, frames, values)


def test_a_slope_the_frames_leave_free_is_the_values_own():
    # A key whose neighbours are both one frame away has no frame between it and them.
    frames = np.arange(12)
    values = (0.3 * frames ** 3 - frames ** 2)[:, None] / 100.0
    keyed = np.zeros(12, dtype=bool)
    keyed[[0, 5, 6, 7, 11]] = True
    co, left, _ = reduction.keys_through(frames, values, keyed).curve(0)
    slope = (co[2, 1] - left[2, 1]) / (co[2, 0] - left[2, 0])
    assert slope == pytest.approx(np.gradient(values[:, 0])[6], abs=1e-5)


@pytest.mark.parametrize("count", [1, 2, 3, 4, 5, 8, 31, 64, 257])
def test_cyclic_reduction_solves_tridiagonal_systems(count):
    rng = np.random.default_rng(count)
    coupling = rng.uniform(-1.0, 1.0, count - 1)
    diagonal = 2.0 + rng.uniform(0.0, 1.0, count)
    matrix = np.diag(diagonal) + np.diag(coupling, 1) + np.diag(coupling, -1)
    rhs = rng.normal(size=(count, 3))
    solution = reduction.solve_tridiagonal(np.r_[0.0, coupling], diagonal, np.r_[coupling, 0.0], rhs)
    np.testing.assert_allclose(matrix @ solution, rhs, atol=1e-12)


@pytest.mark.parametrize("mode", ["QUATERNION", "XYZ", "ZXY"])
def test_a_smooth_walk_keeps_every_leg_point_within_the_tolerance_with_few_keys(mode):
    samples, quaternions, location, planted = _walk()
    rig, reduced, curves, reduced_location = _reduce(samples, quaternions, location, planted, mode=mode)
    deviations, after = _deviations(samples, quaternions, location, rig, curves, reduced_location)
    for foot, deviation in deviations.items():
        assert deviation.max() <= TOLERANCE, foot
        # The foot (ankle, ball, sole) on planted frames: within the planted tolerance.
        assert deviation[planted[foot], 2:].max() <= reduction.PLANTED_TOLERANCE, foot
        # The legs as the reduction says the keys put them (to the single precision of the
        # hips' location, metres from the origin here).
        for field, columns in (("hip", 0), ("knee", 1), ("ankle", 2), ("sole", slice(4, 13))):
            np.testing.assert_allclose(reduced.legs[foot][field], after[foot][:, columns], atol=1e-6)
    assert reduced.deviation == pytest.approx(max(d.max() for d in deviations.values()), abs=1e-6)
    assert reduced.keys_per_frame == len(samples.frames) * (6 * (4 if mode == 'QUATERNION' else 3) + 3)
    # A smooth walk needs few keys.
    assert reduced.count * 4 <= reduced.keys_per_frame, (reduced.count, reduced.keys_per_frame)


def test_turned_toes_are_channels_of_their_own_and_move_only_the_toes():
    samples, quaternions, location, planted = _walk(toes=True)
    rig, reduced, curves, reduced_location = _reduce(samples, quaternions, location, planted)
    assert {"toe.L", "toe.R"} <= set(reduced.rotations)
    deviations, _ = _deviations(samples, quaternions, location, rig, curves, reduced_location)
    for foot, deviation in deviations.items():
        assert deviation.max() <= TOLERANCE, foot
        assert deviation[planted[foot], 2:].max() <= reduction.PLANTED_TOLERANCE, foot
    assert reduced.keys_per_frame == len(samples.frames) * (8 * 4 + 3)


def test_a_larger_tolerance_keeps_fewer_keys_and_still_holds():
    # No foot planted: on planted frames the planted tolerance, not this one, sets the keys.
    samples, quaternions, location, planted = _walk()
    swinging = {foot: np.zeros_like(frames) for foot, frames in planted.items()}
    counts = []
    for tolerance in (2e-4, 5e-4, 2e-3):
        rig, reduced, curves, reduced_location = _reduce(
            samples, quaternions, location, swinging, tolerance=tolerance
        )
        deviations, _ = _deviations(samples, quaternions, location, rig, curves, reduced_location)
        assert max(d.max() for d in deviations.values()) <= tolerance
        counts.append(reduced.count)
    assert counts[0] > counts[1] > counts[2]


def test_a_pop_is_kept_on_its_frame():
    pop = 100
    samples, quaternions, location, planted = _walk(pop_at=pop)
    rig, reduced, curves, reduced_location = _reduce(samples, quaternions, location, planted)
    deviations, _ = _deviations(samples, quaternions, location, rig, curves, reduced_location)
    assert max(d.max() for d in deviations.values()) <= TOLERANCE
    for side in "LR":
        keyed = reduced.rotations[f"shin.{side}"].co[:, 0]
        assert {samples.frames[pop - 1], samples.frames[pop]} <= set(keyed)


def test_a_turned_scaled_armature_object_is_measured_in_world_space():
    count = 3 * CYCLE
    turn = np.eye(4)
    turn[:3, :3] = 2.0 * _rz(0.7) @ _rx(0.3)  # twice the size: deviations count twice as much
    turn[:3, 3] = (1.0, 2.0, 3.0)
    samples, quaternions, location, planted = _walk(object_matrix=np.tile(turn, (count, 1, 1)))
    rig, reduced, curves, reduced_location = _reduce(samples, quaternions, location, planted)
    deviations, _ = _deviations(samples, quaternions, location, rig, curves, reduced_location)
    worst = max(d.max() for d in deviations.values())
    assert worst <= TOLERANCE
    # Twice the size, twice the motion: a tolerance in world units needs more keys.
    plain = _reduce(*_walk())[1]
    assert reduced.count > plain.count


def test_a_swing_close_to_the_ground_does_not_go_into_it():
    # The floor 0.2 mm under the lowest swinging sole point: half the tolerance would put it in.
    samples, quaternions, location, planted = _walk()
    rig = _rig()
    before = _world_points(rig, samples, quaternions, location)
    lowest = {foot: points[~planted[foot], 4:, 2].min() for foot, points in before.items()}
    floor = min(lowest.values()) - 2e-4
    ground = HeightField(lambda x, y: floor, lambda x, y: (0.0, 0.0))
    _, reduced, curves, reduced_location = _reduce(samples, quaternions, location, planted, terrain=ground)
    after = _world_points(rig, samples, curves, reduced_location)
    for foot, points in after.items():
        clearance = points[~planted[foot], 4:, 2] - floor
        per_frame = before[foot][~planted[foot], 4:, 2] - floor
        # Never lower than the per-frame clearance allows (down to the planted tolerance).
        assert (clearance >= np.minimum(per_frame, 0.0) - reduction.PLANTED_TOLERANCE).all(), foot
        assert clearance.min() >= 0.0, foot
