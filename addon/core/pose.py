"""Bone matrices over frames: world space, and back to the local channels Blender keys.

Blender composes a pose bone as
``pose = parent_pose @ (parent_rest^-1 @ rest) @ basis`` (armature space, ``rest`` being
``Bone.matrix_local``); the root of a chain has ``pose = rest @ basis``. Keys store ``basis``.
"""

from __future__ import annotations

import numpy as np

from . import arrays, rotations

# Columns further from orthogonal than this (|cos| between them) are a shear, not rounding.
_SHEARED = 1e-5


def invert(matrices: np.ndarray) -> np.ndarray:
    """Inverses of ``(..., 3, 3)`` matrices, or of affine ``(..., 4, 4)`` ones (last row
    ``0 0 0 1``), from the adjugate.

    ``np.linalg.inv`` calls LAPACK once per matrix; a clip is thousands of small matrices, for
    which a few array products over all of them at once are many times faster. Even one matrix
    (a rest pose) goes this way: a LAPACK call can cost milliseconds where its threads have to
    wake up first.
    """
    matrices = np.asarray(matrices, dtype=float)
    if matrices.ndim == 2:
        return invert(matrices[None])[0]
    if matrices.shape[-1] == 4:
        linear = invert(matrices[..., :3, :3])
        out = np.zeros(matrices.shape)
        out[..., :3, :3] = linear
        out[..., :3, 3] = -np.einsum("...ij,...j->...i", linear, matrices[..., :3, 3])
        out[..., 3, 3] = 1.0
        return out
    a, b, c = matrices[..., 0, :], matrices[..., 1, :], matrices[..., 2, :]
    # The cross products of the rows are the columns of the adjugate.
    adjugate = np.stack([rotations.cross(b, c), rotations.cross(c, a), rotations.cross(a, b)], axis=-1)
    determinant = rotations.dot(a, adjugate[..., :, 0])
    return adjugate / determinant[..., None, None]


def column_lengths(matrices: np.ndarray) -> np.ndarray:
    """The length of each column, shape ``(..., 1, 3)``: a bone basis's scale."""
    return np.sqrt(np.einsum("...ij,...ij->...j", matrices, matrices))[..., None, :]


def column_directions(matrices: np.ndarray) -> np.ndarray:
    """Each matrix with its columns scaled to unit length, shape ``(..., 3, 3)``: the rotation
    of a rotation-times-scale matrix (a bone's basis, ``R @ diag(scale)``)."""
    lengths = column_lengths(matrices)
    return matrices / np.where(lengths > 0, lengths, 1.0)


def orthonormalize(matrices: np.ndarray) -> np.ndarray:
    """The nearest rotation to each matrix (polar decomposition), shape ``(..., 3, 3)``.

    Pose matrices carry the armature's scale; rotations for keys and slerp must not.
    A mirrored basis (determinant < 0) keeps its mirror, as Blender's own decomposition does.
    """
    matrices = np.asarray(matrices, dtype=float)
    # Bone matrices are almost always a rotation times a scale along the bone's own axes: their
    # columns are orthogonal, and dividing by their lengths is the polar decomposition. Blender
    # stores them in single precision, so they are orthogonal to about 1e-7: one Newton step of
    # the polar iteration, X <- X (3 - X^T X) / 2, squares that error away. Only the others
    # (sheared by a parent's uneven scale) need the SVD.
    columns = column_directions(matrices)
    c0, c1, c2 = columns[..., :, 0], columns[..., :, 1], columns[..., :, 2]
    # X^T X is the identity plus the columns' dot products off the diagonal (unit columns), so
    # the Newton step is X - X (X^T X - I) / 2, written out column by column.
    d01, d02, d12 = rotations.dot(c0, c1), rotations.dot(c0, c2), rotations.dot(c1, c2)
    half01, half02, half12 = 0.5 * d01[..., None], 0.5 * d02[..., None], 0.5 * d12[..., None]
    out = np.empty_like(columns)
    out[..., :, 0] = c0 - (c1 * half01 + c2 * half02)
    out[..., :, 1] = c1 - (c0 * half01 + c2 * half12)
    out[..., :, 2] = c2 - (c0 * half02 + c1 * half12)
    sheared = np.maximum(np.maximum(np.abs(d01), np.abs(d02)), np.abs(d12)) > _SHEARED
    if sheared.any():
        u, _, vt = np.linalg.svd(matrices[sheared])
        out[sheared] = u @ vt
    return out


def times_constant(matrices: np.ndarray, constant: np.ndarray) -> np.ndarray:
    """``matrices @ constant`` for a stack ``(..., k, k)`` and one matrix ``(k, m)`` or vector
    ``(k,)``.

    numpy multiplies a stack one small matrix at a time; the stack's rows times the constant
    are one product, about five times faster (for a contiguous stack: a view would be copied).
    """
    if not matrices.flags.c_contiguous:
        return matrices @ constant
    rows = matrices.reshape(-1, matrices.shape[-1]) @ constant
    return rows.reshape(matrices.shape[:-1] + constant.shape[1:])


def compose_basis(rotation: np.ndarray, location: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``T @ R @ S`` as Blender composes a bone's (or object's) basis, ``(N, 4, 4)``, from
    rotation matrices ``(N, 3, 3)``, locations ``(N, 3)`` and scales ``(N, 1, 3)``, which may
    be one value broadcast over the frames."""
    out = np.zeros(rotation.shape[:-2] + (4, 4))
    # (Most bones are never scaled: no product for them.)
    unscaled = (arrays.first_if_repeated(scale) == 1.0).all()
    out[..., :3, :3] = rotation if unscaled else rotation * scale
    out[..., :3, 3] = location
    out[..., 3, 3] = 1.0
    return out


def at_origin(object_matrix: np.ndarray) -> bool:
    """True for an armature object at the world origin, unturned and unscaled on every frame:
    its world space is its armature space."""
    return bool((arrays.first_if_repeated(object_matrix) == np.eye(4)).all())


def to_world(object_matrix: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World matrices ``(N, 4, 4)`` from object matrices and armature-space pose matrices
    (``pose`` itself, not a copy, for an armature object :func:`at_origin`)."""
    if at_origin(object_matrix):
        return pose
    return object_matrix @ pose


def rest_relative(rest: np.ndarray, parent_rest: np.ndarray | None) -> np.ndarray:
    """``parent_rest^-1 @ rest``, the bone's rest transform in its parent's space, ``(4, 4)``."""
    if parent_rest is None:
        return rest
    return invert(parent_rest) @ rest


def local_rotation(
    pose_rotation: np.ndarray,
    parent_pose_rotation: np.ndarray | None,
    rest: np.ndarray,
    parent_rest: np.ndarray | None,
) -> np.ndarray:
    """Basis rotations ``(N, 3, 3)`` that give the armature-space rotations ``pose_rotation``.

    Parameters
    ----------
    pose_rotation : array, shape (N, 3, 3)
        Wanted armature-space orientation of the bone (may include scale).
    parent_pose_rotation : array, shape (N, 3, 3), or None for a root bone
    rest, parent_rest : array, shape (4, 4)
        ``Bone.matrix_local`` of the bone and of its parent.
    """
    # The frame the basis turns in is the one the location channels move in.
    return orthonormalize(invert(location_frame(parent_pose_rotation, rest, parent_rest)) @ pose_rotation)


def location_frame(
    parent_pose_rotation: np.ndarray | None, rest: np.ndarray, parent_rest: np.ndarray | None
) -> np.ndarray:
    """The armature-space axes of a bone's location channels, ``(N, 3, 3)`` (``(3, 3)`` for a
    root bone): a change ``d`` of the channels moves the bone's head by ``frame @ d``.

    Valid for bones with local location (Blender's default), where the location channels are
    expressed in the bone's rest frame.
    """
    relative = rest_relative(rest, parent_rest)[:3, :3]
    return relative if parent_pose_rotation is None else times_constant(parent_pose_rotation, relative)


def local_translation_delta(
    armature_delta: np.ndarray,
    parent_pose_rotation: np.ndarray | None,
    rest: np.ndarray,
    parent_rest: np.ndarray | None,
) -> np.ndarray:
    """Change of a bone's location channels ``(N, 3)`` that moves its head by ``armature_delta``
    (see :func:`location_frame`)."""
    frame = location_frame(parent_pose_rotation, rest, parent_rest)
    return (invert(frame) @ armature_delta[..., None])[..., 0]
