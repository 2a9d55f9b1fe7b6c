"""The core's rotation conventions are Blender's: cross-checks against ``mathutils``.

Runs where the bpy wheel is installed and skips elsewhere. ``mathutils`` computes in single
precision, hence the tolerances.
"""

import os
import tempfile

# bpy writes user resources on import; keep them out of the developer's Blender profile.
os.environ.setdefault(
    "BLENDER_USER_RESOURCES", os.path.join(tempfile.gettempdir(), "footfall-blender-user")
)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("bpy")
import mathutils  # noqa: E402  (importable once bpy is)

from footfall.addon.core import rotations  # noqa: E402

N = 200
ATOL = 1e-5


def random_quaternions(rng, n=N):
    return rotations.normalize(rng.normal(size=(n, 4)))


@pytest.mark.parametrize("order", rotations.EULER_ORDERS)
def test_euler_to_matrix_matches_mathutils(order):
    rng = np.random.default_rng(1)
    for e in rng.uniform(-np.pi, np.pi, (N, 3)):
        expected = np.array(mathutils.Euler(e, order).to_matrix())
        np.testing.assert_allclose(rotations.euler_to_matrix(e, order), expected, atol=ATOL)


@pytest.mark.parametrize("order", rotations.EULER_ORDERS)
def test_matrix_to_euler_reads_back_in_mathutils(order):
    # Several angle triples give one matrix, so compare what the angles mean, not the angles.
    rng = np.random.default_rng(2)
    for m in rotations.matrix_from_quat(random_quaternions(rng)):
        ours = rotations.matrix_to_euler(m, order)
        np.testing.assert_allclose(np.array(mathutils.Euler(ours, order).to_matrix()), m, atol=ATOL)
        theirs = mathutils.Matrix(m.tolist()).to_euler(order)
        np.testing.assert_allclose(rotations.euler_to_matrix(np.array(theirs), order), m, atol=ATOL)


def test_quaternion_matrices_match_mathutils():
    rng = np.random.default_rng(3)
    for q in random_quaternions(rng):
        m = np.array(mathutils.Quaternion(q).to_matrix())
        np.testing.assert_allclose(rotations.matrix_from_quat(q), m, atol=ATOL)
        theirs = np.array(mathutils.Matrix(m.tolist()).to_quaternion())
        ours = rotations.quat_from_matrix(m)
        np.testing.assert_allclose(abs(np.dot(ours, theirs)), 1.0, atol=ATOL)


def test_quat_multiply_matches_mathutils():
    rng = np.random.default_rng(4)
    for a, b in zip(random_quaternions(rng), random_quaternions(rng), strict=True):
        expected = np.array(mathutils.Quaternion(a) @ mathutils.Quaternion(b))
        np.testing.assert_allclose(rotations.quat_multiply(a, b), expected, atol=ATOL)


def test_slerp_matches_mathutils():
    rng = np.random.default_rng(5)
    for a, b, w in zip(
        random_quaternions(rng), random_quaternions(rng), rng.uniform(0, 1, N), strict=True
    ):
        theirs = np.array(mathutils.Quaternion(a).slerp(mathutils.Quaternion(b), w))
        ours = rotations.quat_slerp(a, b, w)
        np.testing.assert_allclose(abs(np.dot(ours, theirs)), 1.0, atol=ATOL)


def test_axis_angle_and_rotation_between_match_mathutils():
    rng = np.random.default_rng(6)
    for axis, angle, b in zip(
        rng.normal(size=(N, 3)), rng.uniform(-4, 4, N), rng.normal(size=(N, 3)), strict=True
    ):
        expected = np.array(mathutils.Matrix.Rotation(angle, 3, mathutils.Vector(axis)))
        np.testing.assert_allclose(rotations.axis_angle_matrix(axis, angle), expected, atol=ATOL)
        difference = mathutils.Vector(axis).rotation_difference(mathutils.Vector(b))
        np.testing.assert_allclose(
            rotations.rotation_between(axis, b), np.array(difference.to_matrix()), atol=ATOL
        )
