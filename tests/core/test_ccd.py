"""The CCD leg solver against a closed-form two-bone solution, and its limits by edge case."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from footfall.addon.core import ccd, rotations

THIGH = 0.45  # metres, an adult's femur
SHIN = 0.43
SPREAD = math.radians(15.0)  # how far off the FK leg line realistic targets lie


def units(rng, n):
    return rotations.normalize(rng.normal(size=(n, 3)))


def make_legs(rng, n, bend=(0.0, math.pi / 2), hinge_tilt=0.0):
    """Random FK legs: hip, knee, ankle and the knee's hinge axis, each shape (n, 3).

    The knee bends by ``bend`` (radians, a range) about a hinge perpendicular to the thigh;
    ``hinge_tilt`` then tilts the hinge given to the solver by that angle, as a rig whose
    knee also twists a little would.
    """
    hip = rng.uniform(-1.0, 1.0, (n, 3))
    thigh = THIGH * rng.uniform(0.9, 1.1, n)
    shin = SHIN * rng.uniform(0.9, 1.1, n)
    u = units(rng, n)
    hinge = rotations.normalize(np.cross(u, rng.normal(size=(n, 3))))
    angle = rng.uniform(*bend, n)
    v = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * np.cross(hinge, u)
    knee = hip + thigh[:, None] * u
    ankle = knee + shin[:, None] * v
    tilt = rotations.axis_angle_matrix(rotations.orthogonal(hinge), np.full(n, hinge_tilt))
    return hip, knee, ankle, np.einsum("nij,nj->ni", tilt, hinge)


def near_targets(rng, ankle, radius):
    """Targets uniformly distributed in a ball of ``radius`` about each ankle."""
    n = len(ankle)
    return ankle + units(rng, n) * radius * rng.uniform(0.0, 1.0, (n, 1)) ** (1 / 3)


def along_leg(rng, hip, ankle, distance, spread=SPREAD):
    """Targets at ``distance`` from the hip, up to ``spread`` off the FK hip-to-ankle line.

    Where a walk's feet go: near the FK leg, well inside the hip's range.
    """
    n = len(hip)
    line = rotations.normalize(ankle - hip)
    off = np.cross(line, rng.normal(size=(n, 3)))
    turn = rotations.axis_angle_matrix(off, rng.uniform(0.0, spread, n))
    return hip + np.einsum("nij,nj->ni", turn, line) * np.reshape(distance, (-1, 1))


def two_bone_reference(hip, knee, ankle, target, hinge):
    """Closed-form two-bone IK: the knee position, shape (N, 3).

    In the FK bend plane (thigh direction ``e1``, bend direction ``e2 = hinge x e1``) the law of
    cosines gives the angle at the hip between thigh and hip-to-target line; the leg is then
    swung onto the target by the shortest-arc quaternion. This is the solution CCD reaches from
    the FK pose: the knee keeps the FK bend plane and the leg turns no more than it must.
    """
    l1 = np.linalg.norm(knee - hip, axis=-1)
    l2 = np.linalg.norm(ankle - knee, axis=-1)
    to_target = target - hip
    d = np.linalg.norm(to_target, axis=-1)
    e1 = (knee - hip) / l1[:, None]
    e2 = np.cross(hinge / np.linalg.norm(hinge, axis=-1, keepdims=True), e1)
    at_hip = np.arccos(np.clip((l1**2 + d**2 - l2**2) / (2 * l1 * d), -1.0, 1.0))
    reaching = np.cos(at_hip)[:, None] * e1 + np.sin(at_hip)[:, None] * e2
    goal = to_target / d[:, None]
    # Shortest arc from `reaching` to `goal`: q = (1 + a.b, a x b), normalised.
    w = 1.0 + np.sum(reaching * goal, axis=-1)
    r = np.cross(reaching, goal)
    norm = np.sqrt(w**2 + np.sum(r**2, axis=-1))
    w, r = w / norm, r / norm[:, None]
    thigh = l1[:, None] * e1
    turned = thigh + 2 * w[:, None] * np.cross(r, thigh) + 2 * np.cross(r, np.cross(r, thigh))
    return hip + turned


def thigh_deviation(solution, hip, knee):
    """Angle between solved and FK thigh directions, shape (N,)."""
    fk = rotations.normalize(knee - hip)
    solved = rotations.normalize(solution.knee - hip)
    return np.arctan2(np.linalg.norm(np.cross(fk, solved), axis=-1), np.sum(fk * solved, -1))


def assert_consistent(solution, hip, knee, ankle, atol=1e-9):
    """Proper rotations, and the rotations applied to the FK bones give the solved joints."""
    for m in (solution.thigh_rotation, solution.shin_rotation):
        np.testing.assert_allclose(
            m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=atol
        )
        np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=atol)
    thigh = np.einsum("nij,nj->ni", solution.thigh_rotation, knee - hip)
    shin = np.einsum("nij,nj->ni", solution.shin_rotation, ankle - knee)
    np.testing.assert_allclose(hip + thigh, solution.knee, atol=atol)
    np.testing.assert_allclose(hip + thigh + shin, solution.ankle, atol=atol)


@pytest.fixture(scope="module")
def walk_frames():
    """20,000 reachable leg-frames: FK knees bent 0..90 degrees, targets within 20 cm."""
    rng = np.random.default_rng(2017)
    hip, knee, ankle, hinge = make_legs(rng, 30_000)
    target = near_targets(rng, ankle, 0.20)
    full = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    keep = np.flatnonzero(np.linalg.norm(target - hip, axis=-1) < full)[:20_000]
    assert len(keep) == 20_000
    legs = tuple(a[keep] for a in (hip, knee, ankle, target, hinge))
    return legs, ccd.solve_leg(*legs)


def test_agrees_with_closed_form_two_bone_ik(walk_frames):
    (hip, knee, ankle, target, hinge), solution = walk_frames
    knee_error = np.linalg.norm(
        solution.knee - two_bone_reference(hip, knee, ankle, target, hinge), axis=-1
    )
    within = np.mean(knee_error <= 1e-4)
    assert within >= 0.999, f"{within:.2%} of knees within 0.1 mm, max {knee_error.max():.3g} m"
    assert np.mean(solution.reached) >= 0.999
    assert solution.error.max() <= 1e-4, f"max ankle error {solution.error.max():.3g} m"
    assert_consistent(solution, hip, knee, ankle)


def test_converges_in_one_sweep(walk_frames):
    # Plain CCD would need tens of sweeps: the knee's bend is set by the law of cosines.
    _, solution = walk_frames
    assert solution.iterations == 1


def test_fk_pose_on_its_target_is_left_untouched():
    rng = np.random.default_rng(1)
    hip, knee, ankle, hinge = make_legs(rng, 100)
    solution = ccd.solve_leg(hip, knee, ankle, ankle.copy(), hinge)
    assert solution.iterations == 0
    np.testing.assert_array_equal(solution.thigh_rotation, np.broadcast_to(np.eye(3), (100, 3, 3)))
    np.testing.assert_array_equal(solution.ankle, ankle)
    assert solution.reached.all()


def test_frames_on_their_targets_leave_the_others_solved_as_alone():
    # The solver skips frames already on target; the rest must come out exactly as if they
    # were solved on their own, and the skipped ones untouched.
    rng = np.random.default_rng(2)
    hip, knee, ankle, hinge = make_legs(rng, 400)
    target = near_targets(rng, ankle, 0.3)
    on_target = rng.random(400) < 0.7
    target[on_target] = ankle[on_target]
    mixed = ccd.solve_leg(hip, knee, ankle, target, hinge)
    moving = ~on_target
    alone = ccd.solve_leg(hip[moving], knee[moving], ankle[moving], target[moving], hinge[moving])
    for field in ("thigh_rotation", "shin_rotation", "knee", "ankle", "error", "reached", "knee_bend"):
        np.testing.assert_array_equal(getattr(mixed, field)[moving], getattr(alone, field))
    assert mixed.iterations == alone.iterations >= 1
    np.testing.assert_array_equal(mixed.thigh_rotation[on_target], np.broadcast_to(np.eye(3), (on_target.sum(), 3, 3)))
    np.testing.assert_allclose(mixed.ankle[on_target], ankle[on_target], atol=1e-12)
    assert mixed.reached[on_target].all()


def test_straight_fk_leg_bends_to_reach_a_nearer_target_regression():
    # A straight knee sits on its limit: a stepped knee would stall there.
    rng = np.random.default_rng(2)
    hip, knee, ankle, hinge = make_legs(rng, 2000, bend=(0.0, 0.0))
    # Up to 20 cm nearer than the straight leg: the bend needed reaches 80 degrees.
    full = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    target = along_leg(rng, hip, ankle, full - rng.uniform(0.01, 0.20, 2000))
    solution = ccd.solve_leg(hip, knee, ankle, target, hinge)
    assert solution.reached.all(), f"max error {solution.error.max():.3g} m"
    assert np.all(solution.knee_bend > 0.0)
    np.testing.assert_allclose(
        solution.knee, two_bone_reference(hip, knee, ankle, target, hinge), atol=1e-4
    )


def test_tilted_hinge_still_reaches():
    # A hinge 10 degrees off the bend plane's normal: the knee bends about it, not in the plane.
    rng = np.random.default_rng(3)
    hip, knee, ankle, hinge = make_legs(rng, 5000, hinge_tilt=math.radians(10.0))
    target = near_targets(rng, ankle, 0.20)
    full = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    # Leave a margin: about a tilted hinge the leg cannot quite straighten.
    ok = np.linalg.norm(target - hip, axis=-1) < 0.97 * full
    solution = ccd.solve_leg(hip[ok], knee[ok], ankle[ok], target[ok], hinge[ok])
    assert solution.reached.all(), f"max error {solution.error.max():.3g} m"
    assert_consistent(solution, hip[ok], knee[ok], ankle[ok])


def test_unreachable_target_leaves_leg_straight_pointing_at_it():
    rng = np.random.default_rng(4)
    hip, knee, ankle, hinge = make_legs(rng, 2000)
    full = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    beyond = rng.uniform(1e-3, 1.0, 2000)
    target = along_leg(rng, hip, ankle, full + beyond)
    solution = ccd.solve_leg(hip, knee, ankle, target, hinge)
    assert not solution.reached.any()
    np.testing.assert_allclose(solution.knee_bend, 0.0, atol=1e-7)
    np.testing.assert_allclose(solution.error, beyond, atol=1e-9)
    pointing = np.sum(
        rotations.normalize(solution.ankle - hip) * rotations.normalize(target - hip), -1
    )
    np.testing.assert_allclose(pointing, 1.0, atol=1e-12)
    # The sweep after the one that straightened the leg finds no progress, and stops.
    assert solution.iterations == 2


def test_target_at_full_extension_is_stable_regression():
    # |T - H| = l1 + l2: the law of cosines sits on cos = 1, where rounding can push past it.
    rng = np.random.default_rng(5)
    for bend in ((0.0, 0.0), (0.0, math.pi / 2)):
        hip, knee, ankle, hinge = make_legs(rng, 2000, bend=bend)
        full = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
        target = along_leg(rng, hip, ankle, full)
        solution = ccd.solve_leg(hip, knee, ankle, target, hinge)
        for value in (solution.knee, solution.ankle, solution.knee_bend, solution.error):
            assert np.all(np.isfinite(value))
        assert solution.reached.all()
        np.testing.assert_allclose(solution.knee_bend, 0.0, atol=1e-6)


def test_no_pop_through_full_extension():
    # A target moving out through full extension in 0.05 mm steps. Any exact two-bone solution's
    # knee speeds up there (its offset from the hip-target line goes as sqrt(l1+l2-d)); the
    # solver must follow that and add no jump of its own, then stay straight.
    rng = np.random.default_rng(6)
    hip, knee, ankle, hinge = make_legs(rng, 1, bend=(0.6, 0.6))
    l1, l2 = np.linalg.norm(knee - hip), np.linalg.norm(ankle - knee)
    step = 5e-5
    reach = l1 + l2 + step * np.arange(-1000, 1001)
    legs = [np.repeat(a, len(reach), axis=0) for a in (hip, knee, ankle)]
    target = hip + reach[:, None] * rotations.normalize(ankle - hip)
    hinges = np.repeat(hinge, len(reach), axis=0)
    # A tolerance below the steps, so the FK pose is not kept where it is within 0.1 mm.
    solution = ccd.solve_leg(*legs, target, hinges, ccd.CCDSettings(tolerance=1e-9))
    inside = reach <= l1 + l2
    np.testing.assert_allclose(
        solution.knee[inside],
        two_bone_reference(*(a[inside] for a in legs), target[inside], hinges[inside]),
        atol=1e-6,
    )
    assert solution.reached[inside].all()
    assert not solution.reached[~inside].any()
    np.testing.assert_allclose(solution.knee_bend[~inside], 0.0, atol=1e-7)
    knee_steps = np.linalg.norm(np.diff(solution.knee, axis=0), axis=-1)
    exact_speed = math.sqrt(2.0 * step * l1 * l2 / (l1 + l2))
    assert knee_steps.max() <= 1.01 * exact_speed, f"knee jumped {knee_steps.max():.3g} m"


def test_target_at_the_hip_regression():
    rng = np.random.default_rng(7)
    hip, knee, ankle, hinge = make_legs(rng, 100)
    solution = ccd.solve_leg(hip, knee, ankle, hip.copy(), hinge)
    for value in (solution.knee, solution.ankle, solution.knee_bend, solution.thigh_rotation):
        assert np.all(np.isfinite(value))
    # As close as the knee allows: folded to its limit.
    np.testing.assert_allclose(solution.knee_bend, ccd.JointLimits().knee_max_bend, atol=1e-12)
    assert not solution.reached.any()


@pytest.mark.parametrize(
    "limits",
    [
        ccd.JointLimits(),
        ccd.JointLimits(knee_min_bend=math.radians(5.0), knee_max_bend=math.radians(120.0)),
        ccd.JointLimits(knee_min_bend=math.radians(-10.0), knee_max_bend=math.radians(90.0)),
    ],
)
def test_knee_stays_within_its_limits(limits):
    # FK knees from hyperextended to folded, and targets anywhere about the hip: behind the
    # knee, in front of it, at the hip, out of reach. Turning the shin towards many of these
    # would bend the knee backwards.
    rng = np.random.default_rng(8)
    n = 10_000
    hip, knee, ankle, hinge = make_legs(rng, n, bend=(math.radians(-30.0), math.radians(170.0)))
    target = hip + units(rng, n) * rng.uniform(0.0, 1.2 * (THIGH + SHIN), (n, 1))
    solution = ccd.solve_leg(hip, knee, ankle, target, hinge, ccd.CCDSettings(limits=limits))
    assert solution.knee_bend.min() >= limits.knee_min_bend - 1e-9
    assert solution.knee_bend.max() <= limits.knee_max_bend + 1e-9
    assert_consistent(solution, hip, knee, ankle)


def test_hyperextended_fk_knee_on_its_target_is_brought_within_limits_regression():
    # The FK ankle is on the target, but the knee bends backwards: solve it anyway, on the
    # forward side, which reaches the same distance.
    rng = np.random.default_rng(9)
    hip, knee, ankle, hinge = make_legs(rng, 500, bend=(math.radians(-20.0), math.radians(-1.0)))
    solution = ccd.solve_leg(hip, knee, ankle, ankle.copy(), hinge)
    assert solution.knee_bend.min() >= 0.0
    assert solution.reached.all()


@pytest.mark.parametrize("max_deviation", [0.0, math.radians(30.0), math.radians(60.0)])
def test_hip_deviation_limit_is_never_exceeded(max_deviation):
    rng = np.random.default_rng(10)
    n = 10_000
    hip, knee, ankle, hinge = make_legs(rng, n)
    target = hip + units(rng, n) * rng.uniform(0.0, 1.2 * (THIGH + SHIN), (n, 1))
    limits = ccd.JointLimits(hip_max_deviation=max_deviation)
    solution = ccd.solve_leg(hip, knee, ankle, target, hinge, ccd.CCDSettings(limits=limits))
    assert thigh_deviation(solution, hip, knee).max() <= max_deviation + 1e-9
    assert_consistent(solution, hip, knee, ankle)


def test_solution_follows_a_rigid_motion_of_the_input():
    # As ozz-animation reruns its IK under moved parents: rotate and translate the whole leg.
    rng = np.random.default_rng(11)
    hip, knee, ankle, hinge = make_legs(rng, 1000)
    target = near_targets(rng, ankle, 0.3)
    turn = rotations.matrix_from_quat(rng.normal(size=4))
    shift = rng.uniform(-5.0, 5.0, 3)

    def move(points):
        return points @ turn.T + shift

    base = ccd.solve_leg(hip, knee, ankle, target, hinge)
    moved = ccd.solve_leg(move(hip), move(knee), move(ankle), move(target), hinge @ turn.T)
    np.testing.assert_allclose(moved.knee, move(base.knee), atol=1e-9)
    np.testing.assert_allclose(moved.ankle, move(base.ankle), atol=1e-9)
    np.testing.assert_allclose(moved.thigh_rotation, turn @ base.thigh_rotation @ turn.T, atol=1e-9)
    np.testing.assert_allclose(moved.knee_bend, base.knee_bend, atol=1e-9)
    np.testing.assert_array_equal(moved.reached, base.reached)


def test_invalid_input_raises():
    legs = [np.zeros((4, 3))] * 4
    with pytest.raises(ValueError, match="shape"):
        ccd.solve_leg(*legs, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="knee limits"):
        ccd.JointLimits(knee_min_bend=1.0, knee_max_bend=0.5)
    with pytest.raises(ValueError, match="hip_max_deviation"):
        ccd.JointLimits(hip_max_deviation=-0.1)
    with pytest.raises(ValueError, match="max_iterations"):
        ccd.CCDSettings(max_iterations=0)


@settings(max_examples=150, derandomize=True, database=None, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    knee_min=st.floats(-1.0, 1.0),
    knee_range=st.floats(0.0, 2.5),
    hip_max=st.floats(0.0, math.pi),
    tolerance=st.floats(0.0, 1e-2),
    skew_hinge=st.booleans(),
)
def test_random_chains_never_give_nan_nor_break_a_limit(
    seed, knee_min, knee_range, hip_max, tolerance, skew_hinge
):
    rng = np.random.default_rng(seed)
    n = 32
    hip = rng.uniform(-2.0, 2.0, (n, 3))
    u = units(rng, n) * rng.uniform(0.01, 1.0, (n, 1))
    v = units(rng, n) * rng.uniform(0.01, 1.0, (n, 1))
    # A hinge from the bend plane (a straight leg's is arbitrary) or any axis at all.
    hinge = units(rng, n) if skew_hinge else rotations.normalize(np.cross(u, v))
    knee = hip + u
    ankle = knee + v
    full = np.linalg.norm(u, axis=-1) + np.linalg.norm(v, axis=-1)
    target = hip + units(rng, n) * rng.uniform(0.0, 2.5, (n, 1)) * full[:, None]
    target[0] = hip[0]
    target[1] = hip[1] + full[1] * rotations.normalize(target[1] - hip[1])
    target[2] = ankle[2]
    limits = ccd.JointLimits(knee_min, min(knee_min + knee_range, 3.0), hip_max)
    solution = ccd.solve_leg(
        hip, knee, ankle, target, hinge, ccd.CCDSettings(tolerance=tolerance, limits=limits)
    )
    for value in (
        solution.thigh_rotation,
        solution.shin_rotation,
        solution.knee,
        solution.ankle,
        solution.error,
        solution.knee_bend,
    ):
        assert np.all(np.isfinite(value))
    assert solution.knee_bend.min() >= limits.knee_min_bend - 1e-9
    assert solution.knee_bend.max() <= limits.knee_max_bend + 1e-9
    assert thigh_deviation(solution, hip, knee).max() <= hip_max + 1e-9
    np.testing.assert_array_equal(solution.reached, solution.error <= tolerance)
    assert_consistent(solution, hip, knee, ankle)
