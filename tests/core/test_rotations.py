"""Rotation helpers: round trips, slerp against a matrix slerp, and the edge cases by name."""

import numpy as np
import pytest

from footfall.addon.core import rotations
from hypothesis import given, settings
from hypothesis import strategies as st

N = 2000


def random_quaternions(rng, n=N):
    return rotations.normalize(rng.normal(size=(n, 4)))


def random_matrices(rng, n=N):
    return rotations.matrix_from_quat(random_quaternions(rng, n))


def random_vectors(rng, n=N):
    """Directions of random lengths between 0.01 and 10, shape (n, 3)."""
    return rotations.normalize(rng.normal(size=(n, 3))) * rng.uniform(0.01, 10.0, (n, 1))


def rotation_angle(m):
    """Angle of rotation matrices, radians, via the trace (independent of the quaternions)."""
    return np.arccos(np.clip((np.trace(m, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0))


def assert_proper_rotations(m, atol=1e-12):
    np.testing.assert_allclose(
        m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape), atol=atol
    )
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=atol)


def same_rotation(q, p):
    """Whether quaternions are equal up to sign (both unit), shape (...,)."""
    return np.abs(np.sum(q * p, axis=-1))


# -- quaternions and matrices -------------------------------------------------------------------


def test_matrix_from_quat_gives_proper_rotations():
    rng = np.random.default_rng(1)
    # Unnormalised input is normalised first.
    q = rng.normal(size=(N, 4)) * rng.uniform(0.1, 10.0, (N, 1))
    assert_proper_rotations(rotations.matrix_from_quat(q))


def test_matrix_from_quat_follows_the_right_hand_rule():
    half = np.pi / 4.0
    about_z = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
    # A quarter turn about +Z takes +X to +Y.
    np.testing.assert_allclose(
        rotations.matrix_from_quat(about_z) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15
    )


def test_quat_matrix_round_trips():
    rng = np.random.default_rng(2)
    q = random_quaternions(rng)
    m = rotations.matrix_from_quat(q)
    back = rotations.quat_from_matrix(m)
    np.testing.assert_allclose(same_rotation(back, q), 1.0, atol=1e-14)
    np.testing.assert_allclose(rotations.matrix_from_quat(back), m, atol=1e-14)
    assert np.all(back[:, 0] >= 0.0)


def test_quat_from_matrix_near_half_turns_regression():
    # At 180 degrees the trace is -1 and w is 0: reading q off the trace would divide by zero.
    rng = np.random.default_rng(3)
    axis = rotations.normalize(rng.normal(size=(N, 3)))
    angle = np.pi - np.concatenate([np.zeros(N // 2), rng.uniform(0.0, 1e-6, N - N // 2)])
    m = rotations.axis_angle_matrix(axis, angle)
    q = rotations.quat_from_matrix(m)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(rotations.matrix_from_quat(q), m, atol=1e-13)


def test_quat_multiply_composes_like_matrices():
    rng = np.random.default_rng(4)
    a, b = random_quaternions(rng), random_quaternions(rng)
    np.testing.assert_allclose(
        rotations.matrix_from_quat(rotations.quat_multiply(a, b)),
        rotations.matrix_from_quat(a) @ rotations.matrix_from_quat(b),
        atol=1e-14,
    )


def test_quat_conjugate_inverts():
    rng = np.random.default_rng(5)
    q = random_quaternions(rng)
    product = rotations.quat_multiply(q, rotations.quat_conjugate(q))
    np.testing.assert_allclose(
        product, np.broadcast_to([1.0, 0.0, 0.0, 0.0], product.shape), atol=1e-15
    )


def test_quat_make_continuous_removes_sign_flips():
    rng = np.random.default_rng(6)
    # A slow random rotation sampled on 200 frames, in 3 independent tracks, with random signs.
    steps = rotations.normalize(
        np.concatenate([np.ones((200, 3, 1)), rng.normal(0, 0.05, (200, 3, 3))], -1)
    )
    smooth = np.empty_like(steps)
    smooth[0] = steps[0]
    for f in range(1, 200):
        smooth[f] = rotations.quat_multiply(steps[f], smooth[f - 1])
    flipped = smooth * rng.choice([-1.0, 1.0], size=(200, 3, 1))
    fixed = rotations.quat_make_continuous(flipped)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=-1) >= 0.0)
    np.testing.assert_array_equal(fixed[0], flipped[0])
    np.testing.assert_allclose(same_rotation(fixed, flipped), 1.0, atol=1e-12)
    # The sequence axis may be any leading axis.
    np.testing.assert_array_equal(
        rotations.quat_make_continuous(np.swapaxes(flipped, 0, 1), axis=1), np.swapaxes(fixed, 0, 1)
    )


def test_quat_make_continuous_rejects_the_component_axis():
    with pytest.raises(ValueError):
        rotations.quat_make_continuous(np.ones((5, 4)), axis=-1)


# -- slerp --------------------------------------------------------------------------------------


def matrix_log(m):
    """Rotation vectors (axis * angle) of rotation matrices below a half turn, shape (..., 3)."""
    angle = rotation_angle(m)
    skew = np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
    )
    scale = np.where(angle > 1e-12, angle / (2.0 * np.sin(np.maximum(angle, 1e-12))), 0.5)
    return skew * scale[..., None]


def matrix_exp(omega):
    """Rotation matrices of rotation vectors, by Rodrigues' formula written out here."""
    angle = np.linalg.norm(omega, axis=-1)[..., None, None]
    x, y, z = np.moveaxis(omega, -1, 0)
    zero = np.zeros_like(x)
    k = np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2
    )
    safe = np.where(angle > 0.0, angle, 1.0)
    return np.eye(3) + np.sin(angle) / safe * k + (1.0 - np.cos(angle)) / safe**2 * (k @ k)


def test_slerp_endpoints_are_exact():
    rng = np.random.default_rng(10)
    q0, q1 = random_quaternions(rng), random_quaternions(rng)
    sign = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0.0, -1.0, 1.0)
    np.testing.assert_array_equal(rotations.quat_slerp(q0, q1, 0.0), q0)
    np.testing.assert_array_equal(rotations.quat_slerp(q0, q1, 1.0), sign * q1)


def test_slerp_midpoint_halves_the_angle():
    rng = np.random.default_rng(11)
    q0, q1 = random_quaternions(rng), random_quaternions(rng)
    m0, m1 = rotations.matrix_from_quat(q0), rotations.matrix_from_quat(q1)
    mid = rotations.matrix_from_quat(rotations.quat_slerp(q0, q1, 0.5))
    whole = rotation_angle(np.swapaxes(m0, -1, -2) @ m1)
    np.testing.assert_allclose(
        rotation_angle(np.swapaxes(m0, -1, -2) @ mid), whole / 2.0, atol=1e-7
    )
    np.testing.assert_allclose(
        rotation_angle(np.swapaxes(mid, -1, -2) @ m1), whole / 2.0, atol=1e-7
    )


def test_slerp_small_weight_steps_give_small_quaternion_steps():
    rng = np.random.default_rng(12)
    q0, q1 = random_quaternions(rng, 50), random_quaternions(rng, 50)
    weights = np.linspace(0.0, 1.0, 1001)
    path = rotations.quat_slerp(q0[None], q1[None], weights[:, None])  # (1001, 50, 4)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=-1)
    # Constant angular speed: each chord is at most the arc, a / 1000 (a the quaternion angle).
    arc = np.arccos(np.clip(np.abs(np.sum(q0 * q1, axis=-1)), 0.0, 1.0)) / 1000.0
    assert np.all(steps <= arc + 1e-12)
    np.testing.assert_allclose(steps, np.broadcast_to(arc, steps.shape), rtol=1e-6, atol=1e-12)


def test_slerp_takes_the_shortest_path():
    rng = np.random.default_rng(13)
    q0, q1 = random_quaternions(rng), random_quaternions(rng)
    w = rng.uniform(0.0, 1.0, N)
    a = rotations.quat_slerp(q0, q1, w)
    np.testing.assert_allclose(same_rotation(a, rotations.quat_slerp(q0, -q1, w)), 1.0, atol=1e-12)
    # The rotation travelled at weight w is w times the (at most half-turn) rotation between.
    m0 = rotations.matrix_from_quat(q0)
    whole = rotation_angle(np.swapaxes(m0, -1, -2) @ rotations.matrix_from_quat(q1))
    part = rotation_angle(np.swapaxes(m0, -1, -2) @ rotations.matrix_from_quat(a))
    np.testing.assert_allclose(part, w * whole, atol=1e-7)


def test_slerp_matches_matrix_slerp():
    rng = np.random.default_rng(14)
    m0 = random_matrices(rng)
    # Relative rotations below a half turn, where the matrix log is unique and well conditioned.
    relative = matrix_exp(
        rotations.normalize(rng.normal(size=(N, 3))) * rng.uniform(0.0, np.pi - 0.1, (N, 1))
    )
    m1 = m0 @ relative
    w = rng.uniform(-0.5, 1.5, N)  # extrapolation follows the same great circle
    expected = m0 @ matrix_exp(w[:, None] * matrix_log(relative))
    q = rotations.quat_slerp(rotations.quat_from_matrix(m0), rotations.quat_from_matrix(m1), w)
    np.testing.assert_allclose(rotations.matrix_from_quat(q), expected, atol=1e-12)


def test_slerp_identical_quaternions_regression():
    rng = np.random.default_rng(15)
    q = random_quaternions(rng)
    out = rotations.quat_slerp(q, q, rng.uniform(0.0, 1.0, N))
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, q, atol=1e-15)


def test_slerp_tiny_angle_regression():
    # Below the lerp fallback's angle the result must still run smoothly from q0 to q1.
    rng = np.random.default_rng(16)
    q0 = random_quaternions(rng, 100)
    q1 = rotations.quat_multiply(
        q0,
        rotations.normalize(np.concatenate([np.ones((100, 1)), rng.normal(0, 1e-9, (100, 3))], -1)),
    )
    weights = np.linspace(0.0, 1.0, 11)
    path = rotations.quat_slerp(q0[None], q1[None], weights[:, None])
    assert np.all(np.isfinite(path))
    np.testing.assert_allclose(np.linalg.norm(path, axis=-1), 1.0, atol=1e-15)
    expected = q0[None] + weights[:, None, None] * (q1 - q0)[None]
    np.testing.assert_allclose(path, expected, atol=1e-15)


def test_slerp_broadcasts_weights_over_one_pair():
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = np.array([np.cos(0.5), np.sin(0.5), 0.0, 0.0])
    path = rotations.quat_slerp(q0, q1, np.linspace(0.0, 1.0, 5))
    assert path.shape == (5, 4)
    np.testing.assert_allclose(path[:, 0], np.cos(0.5 * np.linspace(0.0, 1.0, 5)), atol=1e-15)


# -- axis-angle and the rotation between two directions ----------------------------------------


def test_axis_angle_matrix_turns_about_the_axis():
    rng = np.random.default_rng(20)
    axis = random_vectors(rng)  # not unit: normalised inside
    angle = rng.uniform(-2 * np.pi, 2 * np.pi, N)
    m = rotations.axis_angle_matrix(axis, angle)
    assert_proper_rotations(m)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", m, axis), axis, atol=1e-12)
    unit = rotations.normalize(axis)
    p = rotations.orthogonal(unit)
    turned = np.einsum("nij,nj->ni", m, p)
    expected = np.cos(angle)[:, None] * p + np.sin(angle)[:, None] * np.cross(unit, p)
    np.testing.assert_allclose(turned, expected, atol=1e-14)


def test_axis_angle_matrix_zero_axis_regression():
    m = rotations.axis_angle_matrix(np.zeros((3, 3)), np.array([0.0, 1.0, -4.0]))
    np.testing.assert_array_equal(m, np.broadcast_to(np.eye(3), (3, 3, 3)))


def test_rotation_between_maps_a_onto_b():
    rng = np.random.default_rng(21)
    a, b = random_vectors(rng), random_vectors(rng)
    m = rotations.rotation_between(a, b)
    assert_proper_rotations(m)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", m, rotations.normalize(a)), rotations.normalize(b), atol=1e-12
    )
    # Minimal: it turns by exactly the angle between them, about their common normal.
    between = np.arccos(
        np.clip(np.sum(rotations.normalize(a) * rotations.normalize(b), -1), -1.0, 1.0)
    )
    np.testing.assert_allclose(rotation_angle(m), between, atol=1e-7)
    normal = rotations.normalize(np.cross(a, b))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", m, normal), normal, atol=1e-12)


def test_rotation_between_antiparallel_regression():
    rng = np.random.default_rng(22)
    a = random_vectors(rng)
    for b in (
        -2.5 * a,
        -a + 1e-12 * rng.normal(size=a.shape),
        -a + 1e-7 * rng.normal(size=a.shape),
    ):
        m = rotations.rotation_between(a, b)
        assert np.all(np.isfinite(m))
        assert_proper_rotations(m)
        np.testing.assert_allclose(
            np.einsum("nij,nj->ni", m, rotations.normalize(a)), rotations.normalize(b), atol=1e-7
        )


def test_rotation_between_parallel_regression():
    rng = np.random.default_rng(23)
    a = random_vectors(rng)
    np.testing.assert_allclose(
        rotations.rotation_between(a, 3.0 * a), np.broadcast_to(np.eye(3), (N, 3, 3)), atol=1e-15
    )


def test_rotation_between_zero_vectors_regression():
    a = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(
        rotations.rotation_between(a, b), np.broadcast_to(np.eye(3), (3, 3, 3))
    )


def test_orthogonal_and_normalize():
    rng = np.random.default_rng(24)
    v = np.concatenate([random_vectors(rng), np.eye(3), -np.eye(3)])
    p = rotations.orthogonal(v)
    np.testing.assert_allclose(np.linalg.norm(p, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(np.sum(p * rotations.normalize(v), -1), 0.0, atol=1e-15)
    np.testing.assert_array_equal(rotations.normalize(np.zeros((2, 3))), np.zeros((2, 3)))
    np.testing.assert_array_equal(rotations.orthogonal(np.zeros(3)), np.zeros(3))


# -- Euler angles -------------------------------------------------------------------------------


def random_euler(rng, order, n=N):
    """Angles in the principal range: first/last axis in (-pi, pi), middle in (-pi/2, pi/2)."""
    e = rng.uniform(-np.pi, np.pi, (n, 3))
    middle = "XYZ".index(order[1])
    e[:, middle] /= 2.0
    return e


@pytest.mark.parametrize("order", rotations.EULER_ORDERS)
def test_euler_round_trips(order):
    rng = np.random.default_rng(30)
    e = random_euler(rng, order)
    m = rotations.euler_to_matrix(e, order)
    assert_proper_rotations(m)
    np.testing.assert_allclose(rotations.matrix_to_euler(m, order), e, atol=1e-9)
    m = random_matrices(rng)
    np.testing.assert_allclose(
        rotations.euler_to_matrix(rotations.matrix_to_euler(m, order), order), m, atol=1e-13
    )


@pytest.mark.parametrize("order", rotations.EULER_ORDERS)
def test_euler_applies_the_first_axis_first(order):
    rng = np.random.default_rng(31)
    e = random_euler(rng, order)
    first, second, third = ("XYZ".index(letter) for letter in order)
    basis = np.eye(3)
    expected = (
        rotations.axis_angle_matrix(basis[third], e[:, third])
        @ rotations.axis_angle_matrix(basis[second], e[:, second])
        @ rotations.axis_angle_matrix(basis[first], e[:, first])
    )
    np.testing.assert_allclose(rotations.euler_to_matrix(e, order), expected, atol=1e-15)


@pytest.mark.parametrize("order", rotations.EULER_ORDERS)
def test_euler_gimbal_lock_regression(order):
    # With the middle angle at +-90 degrees only the sum or difference of the others is defined;
    # the angles read back must still rebuild the matrix.
    rng = np.random.default_rng(32)
    e = random_euler(rng, order)
    middle = "XYZ".index(order[1])
    e[:, middle] = rng.choice([-np.pi / 2, np.pi / 2], N) + rng.choice([0.0, 1e-9, -1e-12], N)
    m = rotations.euler_to_matrix(e, order)
    back = rotations.matrix_to_euler(m, order)
    assert np.all(np.isfinite(back))
    np.testing.assert_allclose(rotations.euler_to_matrix(back, order), m, atol=1e-13)


def test_euler_make_compatible_keeps_the_rotation_and_comes_nearest():
    rng = np.random.default_rng(33)
    reference = rng.uniform(-10.0, 10.0, (N, 3))
    near = reference + rng.uniform(-3.0, 3.0, (N, 3))
    wrapped = near + 2 * np.pi * rng.integers(-3, 4, (N, 3))
    for order in rotations.EULER_ORDERS:
        compatible = rotations.euler_make_compatible(wrapped, reference, order)
        np.testing.assert_allclose(
            rotations.euler_to_matrix(compatible, order), rotations.euler_to_matrix(near, order),
            atol=1e-9,
        )
    # Never further than plain whole-turn unwrapping.
    assert np.all(np.abs(compatible - reference).sum(axis=1) <= np.abs(near - reference).sum(axis=1) + 1e-9)


def test_euler_make_compatible_does_not_flip_near_a_middle_angle_of_90_degrees():
    # A channel passing Y = 90 degrees: the decomposition of each frame's matrix may return
    # the other triple; the compatible angles follow the animator's curve instead.
    angles = np.column_stack([np.full(21, 0.3), np.radians(np.linspace(80, 100, 21)), np.full(21, -0.2)])
    matrices = rotations.euler_to_matrix(angles, "XYZ")
    decomposed = rotations.matrix_to_euler(matrices, "XYZ")
    compatible = rotations.euler_make_compatible(decomposed, angles, "XYZ")
    np.testing.assert_allclose(compatible, angles, atol=1e-6)


def test_unknown_euler_order_raises():
    with pytest.raises(ValueError, match="rotation mode"):
        rotations.euler_to_matrix(np.zeros(3), "XXY")


_quaternions = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 1e-3
)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(q0=_quaternions, q1=_quaternions, weight=st.floats(0, 1))
def test_slerp_property_unit_endpoints_and_continuity(q0, q1, weight):
    q0 = np.array(q0) / np.linalg.norm(q0)
    q1 = np.array(q1) / np.linalg.norm(q1)
    out = rotations.quat_slerp(q0, q1, weight)
    assert np.isclose(np.linalg.norm(out), 1.0)
    # Same rotation as the endpoints at weights 0 and 1 (a quaternion and its negation agree).
    assert np.isclose(abs(np.dot(rotations.quat_slerp(q0, q1, 0.0), q0)), 1.0)
    assert np.isclose(abs(np.dot(rotations.quat_slerp(q0, q1, 1.0), q1)), 1.0)
    # Continuous: a small change of weight moves the result by at most the arc it spans.
    angle = np.arccos(np.clip(abs(np.dot(q0, q1)), -1, 1))
    nearby = rotations.quat_slerp(q0, q1, min(weight + 1e-3, 1.0))
    assert np.linalg.norm(nearby - out) <= angle * 1e-3 * 1.01 + 1e-9


@pytest.mark.parametrize("mode", ["QUATERNION", "XYZ", "ZXY"])
def test_channel_values_follow_the_animators_channel_and_are_the_same_rotation(mode):
    # A turn about Z past 180 degrees: the quaternion's sign and the Euler angles would jump
    # there, unless kept continuous with the channel the animator keyed.
    angles = np.linspace(0.0, 1.5 * np.pi, 40)
    quaternion = np.column_stack([np.cos(angles / 2), np.zeros(40), np.zeros(40), np.sin(angles / 2)])
    arbitrary = quaternion * np.where(np.arange(40) % 3 == 0, -1.0, 1.0)[:, None]  # signs mixed
    if mode == 'QUATERNION':
        reference = quaternion
    else:
        reference = rotations.euler_make_compatible(
            rotations.matrix_to_euler(rotations.matrix_from_quat(quaternion), mode), np.zeros(3), mode
        )
        reference = np.unwrap(reference, axis=0)
    values = rotations.channel_values(arbitrary, mode, reference)
    assert np.abs(np.diff(values, axis=0)).max() < 0.2  # no jump
    back = rotations.quat_from_matrix(
        rotations.matrix_from_quat(values) if mode == 'QUATERNION' else rotations.euler_to_matrix(values, mode)
    )
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", back, quaternion)), 1.0, atol=1e-9)
