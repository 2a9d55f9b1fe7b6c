"""Rotations as numpy arrays: quaternions, matrices, Euler angles and slerp.

The conventions are those of Blender's ``mathutils``, so that values move between the core and
Blender without conversion:

- quaternions are ``(w, x, y, z)``, arrays of shape ``(..., 4)``;
- matrices are ``(..., 3, 3)`` and act on column vectors, ``v' = M @ v``;
- Euler angles are the ``(x, y, z)`` angles in radians, ``(..., 3)``, read in a rotation mode
  (``'XYZ'``, ...) that lists the axes in the order they are applied: ``'XYZ'`` is
  ``Rz @ Ry @ Rx``.

Every function broadcasts over the leading axes, so a whole animation, ``(frames, ...)``, is one
call.
"""

import numpy as np

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

# Below this angle (radians, between unit quaternions) slerp's sin(a) in the denominator is
# close to cancelling; normalised lerp is then exact to rounding (its error is O(a**3)).
_SLERP_LERP_ANGLE = 1e-6

# When |a/|a| + b/|b|| is below this, a and b count as antiparallel. The general formula's
# error grows as 1e-16 / |a + b| and the fallback's as |a + b|: they meet at about 1e-8.
_ANTIPARALLEL = 1e-8


def dot(a, b):
    """Dot products along the last axis, shape ``(...)``.

    Written out component by component rather than ``np.sum(a * b, axis=-1)`` or ``einsum``:
    numpy reduces a 3- or 4-long last axis several times slower than it multiplies, and these
    run over every frame of a clip.
    """
    a = np.asarray(a)
    b = np.asarray(b)
    total = a[..., 0] * b[..., 0]
    for i in range(1, a.shape[-1]):
        total += a[..., i] * b[..., i]
    return total


def determinant(matrices: np.ndarray) -> np.ndarray:
    """Determinants of ``(..., 3, 3)`` matrices, the rows' triple product (no LAPACK call)."""
    return dot(matrices[..., 0, :], cross(matrices[..., 1, :], matrices[..., 2, :]))


def length(v):
    """Euclidean lengths along the last axis, shape ``(...)`` (see :func:`dot`)."""
    return np.sqrt(dot(v, v))


def rotate_points(rotations: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each frame's points turned by its matrix: ``(N, 3, 3)`` and ``(N, P, 3)`` give
    ``(N, P, 3)``. (A matrix product with the transpose: several times faster than the same
    ``einsum``.)"""
    return points @ np.swapaxes(rotations, -1, -2)


def cross(a, b):
    """Cross products of 3-vectors along the last axis, written out (``np.cross`` moves axes
    and checks shapes on every call)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def normalize(v):
    """Scale vectors to unit length; zero vectors stay zero (never NaN).

    Parameters
    ----------
    v : array-like, shape (..., k)
        Vectors along the last axis.

    Returns
    -------
    unit : array, shape (..., k)
    """
    v = np.asarray(v, dtype=float)
    size = length(v)
    # One division per vector, not per component.
    scale = np.divide(1.0, size, out=np.zeros_like(size), where=size > 0.0)
    return v * scale[..., None]


def orthogonal(v):
    """A unit vector perpendicular to each vector.

    Crosses ``v`` with the basis axis it is least aligned with, so the result is well
    conditioned for every non-zero ``v``.

    Parameters
    ----------
    v : array-like, shape (..., 3)

    Returns
    -------
    perpendicular : array, shape (..., 3)
        Unit vectors; zero where ``v`` is zero.
    """
    v = np.asarray(v, dtype=float)
    least_aligned = np.eye(3)[np.argmin(np.abs(v), axis=-1)]
    return normalize(cross(v, least_aligned))


def quat_multiply(a, b):
    """Hamilton product ``a * b``: the rotation ``b`` followed by ``a``.

    Parameters
    ----------
    a, b : array-like, shape (..., 4)
        Quaternions ``(w, x, y, z)``.

    Returns
    -------
    ab : array, shape (..., 4)
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q):
    """Conjugate ``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion.

    Parameters
    ----------
    q : array-like, shape (..., 4)

    Returns
    -------
    conjugate : array, shape (..., 4)
    """
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def matrix_from_quat(q):
    """Rotation matrix of a quaternion (normalised first).

    Parameters
    ----------
    q : array-like, shape (..., 4)
        Quaternions ``(w, x, y, z)``, of any non-zero length.

    Returns
    -------
    m : array, shape (..., 3, 3)
    """
    w, x, y, z = np.moveaxis(normalize(q), -1, 0)
    # Each product once: the nine entries share them.
    x2, y2, z2 = x + x, y + y, z + z
    xx, yy, zz = x * x2, y * y2, z * z2
    xy, xz, yz = x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    m = np.empty(w.shape + (3, 3))
    m[..., 0, 0] = 1.0 - (yy + zz)
    m[..., 0, 1] = xy - wz
    m[..., 0, 2] = xz + wy
    m[..., 1, 0] = xy + wz
    m[..., 1, 1] = 1.0 - (xx + zz)
    m[..., 1, 2] = yz - wx
    m[..., 2, 0] = xz - wy
    m[..., 2, 1] = yz + wx
    m[..., 2, 2] = 1.0 - (xx + yy)
    return m


def quat_from_matrix(m):
    """Unit quaternion of a rotation matrix, with ``w >= 0``.

    Shepperd's method: of the four ways to read the quaternion off the matrix, each frame uses
    the one that divides by its largest component (the largest of trace and diagonal), so no
    frame loses precision near 180 degree rotations.

    Parameters
    ----------
    m : array-like, shape (..., 3, 3)
        Orthonormal rotation matrices.

    Returns
    -------
    q : array, shape (..., 4)
        ``(w, x, y, z)``, unit length, ``w >= 0``.
    """
    m = np.asarray(m, dtype=float)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    q = np.empty(m.shape[:-2] + (4,))
    # Row c is 4 * q[c'] * q, where q[c'] is x, y, z or w for c = 0, 1, 2, 3; each frame
    # computes only its own row.
    rows = (
        lambda k: (m21[k] - m12[k], 1 + 2 * m00[k] - trace[k], m01[k] + m10[k], m02[k] + m20[k]),
        lambda k: (m02[k] - m20[k], m01[k] + m10[k], 1 + 2 * m11[k] - trace[k], m12[k] + m21[k]),
        lambda k: (m10[k] - m01[k], m02[k] + m20[k], m12[k] + m21[k], 1 + 2 * m22[k] - trace[k]),
        lambda k: (1 + trace[k], m21[k] - m12[k], m02[k] - m20[k], m10[k] - m01[k]),
    )
    if np.all((trace >= m00) & (trace >= m11) & (trace >= m22)):
        # Bones turn less than half a turn from rest almost always: the trace is the largest
        # on every frame, and no frame needs another row.
        for component, value in enumerate(rows[3](...)):
            q[..., component] = value
    else:
        choice = np.argmax(np.stack([m00, m11, m22, trace], -1), axis=-1)
        for index, row in enumerate(rows):
            chosen = choice == index
            if chosen.any():
                q[chosen] = np.stack(row(chosen), -1)
    q = normalize(q)
    # q and -q are the same rotation; a canonical sign makes the result reproducible.
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_make_continuous(q, axis=0):
    """Flip quaternion signs so consecutive ones along ``axis`` have a non-negative dot product.

    ``q`` and ``-q`` are the same rotation, but keyframing a sign change makes the
    interpolated curve turn the long way round.

    Parameters
    ----------
    q : array-like, shape (..., 4)
        Quaternions, with a sequence (frames) along ``axis``.
    axis : int
        The sequence axis; any axis but the last (the components).

    Returns
    -------
    continuous : array, same shape as ``q``
        The same rotations; the first element of the sequence is kept as is.
    """
    q = np.asarray(q, dtype=float)
    axis = axis % q.ndim
    if axis == q.ndim - 1:
        raise ValueError("quat_make_continuous: axis must be a sequence axis, not the components")
    seq = np.moveaxis(q, axis, 0)
    dots = dot(seq[1:], seq[:-1])[..., None]
    # Each sign change relative to the previous raw quaternion toggles all later signs.
    steps = np.concatenate([np.ones_like(dots[:1]), np.where(dots < 0.0, -1.0, 1.0)])
    return np.moveaxis(seq * np.cumprod(steps, axis=0), 0, axis)


def quat_slerp(q0, q1, weight):
    """Spherical linear interpolation on the shorter arc.

    ``slerp(q0, q1, w) = sin((1-w)a)/sin(a) q0 + sin(w a)/sin(a) q1``, with ``a`` the angle
    between the unit quaternions after ``q1`` is negated if that makes the arc shorter.

    Parameters
    ----------
    q0, q1 : array-like, shape (..., 4)
        Unit quaternions.
    weight : array-like, shape broadcastable to (...,)
        0 gives ``q0``, 1 gives ``q1`` (exactly, up to the sign of ``q1``, when the angle is
        above the lerp fallback; within rounding below it).

    Returns
    -------
    q : array, shape (..., 4)
        Unit quaternions.
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    w = np.asarray(weight, dtype=float)[..., None]
    q1 = np.where(dot(q0, q1)[..., None] < 0.0, -q1, q1)
    # The chord form of the angle stays accurate where arccos(dot) would lose it (near 0).
    a = 2.0 * np.arctan2(
        length(q0 - q1)[..., None],
        length(q0 + q1)[..., None],
    )
    tiny = a < _SLERP_LERP_ANGLE
    sin_a = np.where(tiny, 1.0, np.sin(a))
    c0 = np.where(tiny, 1.0 - w, np.sin((1.0 - w) * a) / sin_a)
    c1 = np.where(tiny, w, np.sin(w * a) / sin_a)
    q = c0 * q0 + c1 * q1
    return np.where(tiny, normalize(q), q)


def axis_angle_matrix(axis, angle):
    """Rotation matrix about an axis (Rodrigues' formula), right-hand rule.

    Parameters
    ----------
    axis : array-like, shape (..., 3)
        Rotation axes, of any length (normalised here); a zero axis gives the identity.
    angle : array-like, shape broadcastable to (...,)
        Angles in radians.

    Returns
    -------
    m : array, shape (..., 3, 3)
    """
    x, y, z = np.moveaxis(normalize(axis), -1, 0)
    angle = np.asarray(angle, dtype=float)
    sin, versine = np.sin(angle), 1.0 - np.cos(angle)
    # I + sin K + (1 - cos) K @ K, with K the axis's cross-product matrix written out
    # (K @ K = k k^T - |k|^2 I keeps a zero axis at the identity).
    x, y, z, sin, versine = np.broadcast_arrays(x, y, z, sin, versine)
    length2 = x * x + y * y + z * z
    m = np.empty(x.shape + (3, 3))
    m[..., 0, 0] = 1.0 + versine * (x * x - length2)
    m[..., 1, 1] = 1.0 + versine * (y * y - length2)
    m[..., 2, 2] = 1.0 + versine * (z * z - length2)
    m[..., 0, 1] = versine * x * y - sin * z
    m[..., 1, 0] = versine * x * y + sin * z
    m[..., 0, 2] = versine * x * z + sin * y
    m[..., 2, 0] = versine * x * z - sin * y
    m[..., 1, 2] = versine * y * z - sin * x
    m[..., 2, 1] = versine * y * z + sin * x
    return m


def _reflection(n):
    """Householder reflections ``I - 2 n n^T`` for unit ``n``, shape (..., 3, 3)."""
    return np.eye(3) - 2.0 * n[..., :, None] * n[..., None, :]


def rotation_between(a, b):
    """Minimal rotation taking the direction of ``a`` to the direction of ``b``.

    The rotation is built as two reflections: through the plane normal to ``a`` (``a -> -a``),
    then through the plane normal to ``a + b`` (``-a -> b``), for unit ``a`` and ``b``. Its
    axis is perpendicular to both, so it is the shortest arc, and it is a proper rotation
    by construction.

    Parameters
    ----------
    a, b : array-like, shape (..., 3)
        Directions, of any non-zero length.

    Returns
    -------
    m : array, shape (..., 3, 3)
        ``m @ a`` is parallel to ``b``. Antiparallel directions give a half turn about an axis
        perpendicular to ``a``; a zero ``a`` or ``b`` gives the identity.
    """
    a = normalize(a)
    b = normalize(b)
    halfway = a + b
    antiparallel = length(halfway) < _ANTIPARALLEL
    if antiparallel.any():
        halfway[antiparallel] = orthogonal(a[antiparallel])
    halfway = normalize(halfway)
    m = _reflection(halfway) @ _reflection(a)
    degenerate = (length(a) == 0.0) | (length(b) == 0.0)
    return np.where(degenerate[..., None, None], np.eye(3), m)


def _order_axes(order):
    """Axis indices (first applied, second, third) of a rotation mode such as ``'XYZ'``."""
    if order not in EULER_ORDERS:
        raise ValueError(f"unknown Euler rotation mode {order!r}; expected one of {EULER_ORDERS}")
    return tuple("XYZ".index(letter) for letter in order)


def euler_to_matrix(e, order="XYZ"):
    """Rotation matrix of Euler angles in a Blender rotation mode.

    Parameters
    ----------
    e : array-like, shape (..., 3)
        Angles about X, Y and Z in radians (always in that component order).
    order : str
        One of ``EULER_ORDERS``; the axes in the order they are applied, so ``'XYZ'`` gives
        ``Rz @ Ry @ Rx``.

    Returns
    -------
    m : array, shape (..., 3, 3)
    """
    first, second, third = _order_axes(order)
    e = np.asarray(e, dtype=float)
    basis = np.eye(3)
    return (
        axis_angle_matrix(basis[third], e[..., third])
        @ axis_angle_matrix(basis[second], e[..., second])
        @ axis_angle_matrix(basis[first], e[..., first])
    )


def matrix_to_euler(m, order="XYZ"):
    """Euler angles of a rotation matrix in a Blender rotation mode.

    For ``M = R_k(c) R_j(b) R_i(a)`` (``i`` applied first) the angle ``a`` is read from row
    ``k``, then ``c`` from the matrix with ``R_i(a)`` taken off, so ``a`` and ``c`` stay
    consistent in gimbal lock (``b = ±pi/2``, where only their sum or difference is defined).
    Odd axis orders are mapped onto the even ones by a permutation, which flips the angles'
    signs (``parity``).

    Parameters
    ----------
    m : array-like, shape (..., 3, 3)
        Orthonormal rotation matrices.
    order : str
        One of ``EULER_ORDERS``.

    Returns
    -------
    e : array, shape (..., 3)
        Angles about X, Y and Z: the first and last applied in ``(-pi, pi]``, the middle one in
        ``[-pi/2, pi/2]``. Use :func:`euler_make_compatible` for continuous curves.
    """
    i, j, k = _order_axes(order)
    m = np.asarray(m, dtype=float)
    parity = 1.0 if (j - i) % 3 == 1 else -1.0
    a = np.arctan2(m[..., k, j], m[..., k, k])
    b = np.arctan2(-m[..., k, i], np.hypot(m[..., k, j], m[..., k, k]))
    sin_a, cos_a = np.sin(a), np.cos(a)
    c = np.arctan2(
        m[..., i, k] * sin_a - m[..., i, j] * cos_a,
        m[..., j, j] * cos_a - m[..., j, k] * sin_a,
    )
    e = np.empty(m.shape[:-2] + (3,))
    e[..., i] = parity * a
    e[..., j] = parity * b
    e[..., k] = parity * c
    return e


def euler_make_compatible(e, reference, order="XYZ"):
    """The Euler angles for the same rotation as ``e`` that are nearest a reference.

    Every rotation has two Euler triples: the other one has the angle of the order's middle
    axis mirrored (``pi - b``) and the other two turned by ``pi``, each up to whole turns. Both are unwrapped towards the
    reference and the nearer is kept, as ``mathutils.Euler.make_compatible`` does, so an
    animated channel never flips between the two near a middle angle of +-90 degrees.

    Parameters
    ----------
    e : array-like, shape (..., 3)
        Euler angles in radians.
    reference : array-like, shape broadcastable to (..., 3)
        For an F-curve, the animator's angles on the same frames.
    order : str
        Blender rotation mode of the angles.

    Returns
    -------
    compatible : array, shape (..., 3)
    """
    e = np.asarray(e, dtype=float)
    reference = np.broadcast_to(np.asarray(reference, dtype=float), e.shape)
    middle = "XYZ".index(order[1])
    flipped = e + np.pi
    flipped[..., middle] = np.pi - e[..., middle]
    candidates = [
        c + 2.0 * np.pi * np.round((reference - c) / (2.0 * np.pi)) for c in (e, flipped)
    ]
    distance = [np.abs(c - reference).sum(axis=-1) for c in candidates]
    return np.where((distance[1] < distance[0])[..., None], candidates[1], candidates[0])


def channel_values(quaternion: np.ndarray, mode: str, reference: np.ndarray) -> np.ndarray:
    """A bone's rotation as its channel keys it in ``mode`` ('QUATERNION' or an Euler order),
    continuous with the ``reference`` channel on the same frames (the animator's, shape
    (N, 4) or (N, 3)): each unit quaternion ``(N, 4)`` with the sign nearer the reference's,
    or the Euler angles nearest the reference's (:func:`euler_make_compatible`)."""
    if mode == 'QUATERNION':
        flip = np.einsum("ij,ij->i", quaternion, reference) < 0
        return np.where(flip[:, None], -quaternion, quaternion)
    return euler_make_compatible(matrix_to_euler(matrix_from_quat(quaternion), mode), reference, mode)
