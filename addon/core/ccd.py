"""Cyclic Coordinate Descent for a hip-knee-ankle leg, with joint limits.

Each sweep turns the joints from the one nearest the effector to the root:

1. **Knee.** Plain CCD would turn the knee towards the target, which converges badly (tens of
   sweeps, and straight legs stall at the limit). Instead the knee takes the bend that makes
   the hip-to-ankle distance equal to the hip-to-target distance (law of cosines), clamped to
   its limits. The bend is set, not stepped, so a straight leg bends again from its limit.
2. **Hip.** The whole leg turns about the hip by the minimal rotation taking the hip-to-ankle
   direction onto the hip-to-target direction, clamped to a cone about the FK thigh.

For a reachable target within the limits the first sweep lands on it exactly: the knee fixes
the distance, the hip the direction. Where the hip's cone stops the swing, later sweeps slide
the leg round the cone towards the target; a frame stops when it is reached or a sweep no
longer brings it closer.

The knee is a hinge about an axis the caller takes from the FK pose; the axis turns with the
thigh, so the leg bends in the plane the animation bent it in and never flips.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from . import rotations


@dataclass(frozen=True)
class JointLimits:
    """Anatomical range of the leg's joints, in radians.

    Attributes
    ----------
    knee_min_bend, knee_max_bend : float
        Range of the signed knee bend about the hinge axis; 0 is a straight leg, positive the
        way the FK pose bends. ``knee_min_bend = 0`` means the knee never bends backwards.
    hip_max_deviation : float
        Largest angle between the solved and the FK thigh directions.
    """

    knee_min_bend: float = 0.0
    knee_max_bend: float = math.radians(150.0)
    hip_max_deviation: float = math.radians(90.0)

    def __post_init__(self):
        if not -math.pi <= self.knee_min_bend <= self.knee_max_bend <= math.pi:
            raise ValueError(
                "knee limits must satisfy -pi <= knee_min_bend <= knee_max_bend <= pi, got "
                f"{self.knee_min_bend} and {self.knee_max_bend}"
            )
        if not 0.0 <= self.hip_max_deviation <= math.pi:
            raise ValueError(
                f"hip_max_deviation must be within [0, pi], got {self.hip_max_deviation}"
            )


@dataclass(frozen=True)
class CCDSettings:
    """How hard the solver tries.

    Attributes
    ----------
    tolerance : float
        Ankle-to-target distance (scene units, metres) that counts as reached.
    max_iterations : int
        Most sweeps, for targets the limits or the leg's length keep out of reach.
    limits : JointLimits
    """

    tolerance: float = 1e-4
    max_iterations: int = 12
    limits: JointLimits = field(default_factory=JointLimits)

    def __post_init__(self):
        if not self.tolerance >= 0.0:
            raise ValueError(f"tolerance must be >= 0, got {self.tolerance}")
        # One sweep is needed for the knee limit to hold on every frame the solver touches.
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")


@dataclass(frozen=True)
class LegSolution:
    """What :func:`solve_leg` found, per frame.

    Attributes
    ----------
    thigh_rotation : ndarray, shape (N, 3, 3)
        World-space delta about the hip: solved thigh orientation = ``thigh_rotation @`` FK
        thigh orientation.
    shin_rotation : ndarray, shape (N, 3, 3)
        World-space delta of the shin, the thigh's included: solved shin orientation =
        ``shin_rotation @`` FK shin orientation.
    knee, ankle : ndarray, shape (N, 3)
        Solved joint positions.
    error : ndarray, shape (N,)
        Distance from the solved ankle to the target.
    reached : ndarray of bool, shape (N,)
        ``error <= tolerance``.
    knee_bend : ndarray, shape (N,)
        Solved signed bend about the solved hinge axis, radians.
    iterations : int
        Sweeps run (the most any frame needed).
    """

    thigh_rotation: np.ndarray
    shin_rotation: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    error: np.ndarray
    reached: np.ndarray
    knee_bend: np.ndarray
    iterations: int


def _apply(m, v):
    """Each frame's matrix times its vector: (N, 3, 3) @ (N, 3) -> (N, 3)."""
    return np.einsum("nij,nj->ni", m, v)


def _across_hinge(bone, hinge):
    """The part of a bone vector perpendicular to the unit hinge axis, and the part along it."""
    along = rotations.dot(bone, hinge)
    return bone - along[:, None] * hinge, along


def signed_bend(thigh, shin, hinge):
    """Angle from the thigh to the shin about the hinge (right-hand rule), shape (N,).

    Measured between the bones' projections on the plane normal to the hinge, so it is the
    angle the hinge turns through even where the bones are not quite perpendicular to it.
    """
    thigh_across, _ = _across_hinge(thigh, hinge)
    shin_across, _ = _across_hinge(shin, hinge)
    return np.arctan2(
        rotations.dot(rotations.cross(thigh_across, shin_across), hinge),
        rotations.dot(thigh_across, shin_across),
    )


def _knee_step(thigh, shin, hinge, reach, side, limits):
    """Change of knee bend that makes the hip-to-ankle distance ``reach``, within the limits.

    With ``u = u_a + u_h`` and ``v = v_a + v_h`` split across and along the hinge,
    ``|u + v|^2 = |u|^2 + |v|^2 + 2 (u_h v_h + |u_a| |v_a| cos(bend))``: the law of cosines in
    the bend plane, exact also for a hinge not quite perpendicular to the bones. A distance out
    of reach gives the nearest reachable one (cosine clipped to [-1, 1]).

    Parameters
    ----------
    thigh, shin : ndarray, shape (N, 3)
        Current bone vectors, knee minus hip and ankle minus knee.
    hinge : ndarray, shape (N, 3)
        Current unit hinge axes.
    reach : ndarray, shape (N,)
        Wanted hip-to-ankle distance.
    side : ndarray, shape (N,)
        +1 or -1: the FK bend's sign, preferred where both signs of the bend are allowed.
    limits : JointLimits

    Returns
    -------
    step : ndarray, shape (N,)
        Angle to turn the shin about the hinge, radians.
    """
    thigh_across, thigh_along = _across_hinge(thigh, hinge)
    shin_across, shin_along = _across_hinge(shin, hinge)
    span = 2.0 * rotations.length(thigh_across) * rotations.length(shin_across)
    fixed = rotations.dot(thigh, thigh) + rotations.dot(shin, shin) + 2.0 * thigh_along * shin_along
    cos_bend = np.divide(reach**2 - fixed, span, out=np.ones_like(span), where=span > 0.0)
    wanted = np.arccos(np.clip(cos_bend, -1.0, 1.0))
    # +bend and -bend give the same distance: take the one the limits let through more of,
    # and the FK's side when both pass whole.
    preferred = np.clip(side * wanted, limits.knee_min_bend, limits.knee_max_bend)
    other = np.clip(-side * wanted, limits.knee_min_bend, limits.knee_max_bend)
    better = np.abs(np.abs(other) - wanted) < np.abs(np.abs(preferred) - wanted)
    bend = np.where(better, other, preferred)
    # Where a bone lies along the hinge (span 0) the bend moves nothing: leave the knee be.
    return np.where(span > 0.0, bend - signed_bend(thigh, shin, hinge), 0.0)


def _clamp_hip(swing, thigh, thigh_dir_fk, max_deviation):
    """Turn a hip swing back so the thigh stays within a cone about its FK direction.

    Parameters
    ----------
    swing : ndarray, shape (N, 3, 3)
        Proposed world-space rotation of the leg about the hip.
    thigh : ndarray, shape (N, 3)
        Current thigh vector (before ``swing``).
    thigh_dir_fk : ndarray, shape (N, 3)
        Unit FK thigh directions (the cone's axes).
    max_deviation : float
        The cone's half angle, radians.

    Returns
    -------
    clamped : ndarray, shape (N, 3, 3)
        ``swing``, followed where needed by the turn back onto the cone about
        ``thigh_dir_fk x new thigh``.
    """
    new_dir = rotations.normalize(_apply(swing, thigh))
    away = rotations.cross(thigh_dir_fk, new_dir)
    deviation = np.arctan2(rotations.length(away), rotations.dot(thigh_dir_fk, new_dir))
    outside = deviation > max_deviation  # most frames stay inside the cone: left as they are
    if not outside.any():
        return swing
    axis = away[outside]
    # A thigh turned right round has no defined plane to turn back in; any will do.
    unturned = rotations.length(axis) <= 1e-9
    if unturned.any():
        axis[unturned] = rotations.orthogonal(thigh_dir_fk[outside][unturned])
    clamped = swing.copy()
    clamped[outside] = rotations.axis_angle_matrix(axis, max_deviation - deviation[outside]) @ swing[outside]
    return clamped


def solve_leg(hip, knee, ankle, target, hinge_axis, settings=CCDSettings()):
    """Solve a leg for an ankle target on every frame at once.

    Parameters
    ----------
    hip, knee, ankle : array-like, shape (N, 3)
        FK joint positions, world space, with the hip already where the solved leg starts
        (pelvis offset applied by the caller).
    target : array-like, shape (N, 3)
        Where the ankle should be.
    hinge_axis : array-like, shape (N, 3)
        Knee hinge axis of the FK pose, world space, oriented so that the FK knee's normal
        bend is positive about it; any length.
    settings : CCDSettings

    Returns
    -------
    LegSolution
        A target out of reach leaves the leg as straight as its limits allow, pointing at it
        (as near as the hip's cone allows), with ``reached`` False. Frames whose FK pose
        already reaches its target within the limits are returned untouched (identity
        rotations).

    Raises
    ------
    ValueError
        If the inputs are not all of shape (N, 3).
    """
    hip, knee, ankle, target, hinge_axis = _leg_arrays(hip, knee, ankle, target, hinge_axis)
    limits = settings.limits
    thigh_fk = knee - hip
    shin_fk = ankle - knee
    hinge_fk = rotations.normalize(hinge_axis)
    to_target = target - hip

    bend_fk = signed_bend(thigh_fk, shin_fk, hinge_fk)
    error = rotations.length(thigh_fk + shin_fk - to_target)
    # An FK pose outside the knee limits is solved even where it reaches its target.
    active = (
        (error > settings.tolerance)
        | (bend_fk < limits.knee_min_bend)
        | (bend_fk > limits.knee_max_bend)
    )
    if active.any() and not active.all():
        # Frames are independent: solve only those that need it (on a walk carried over the
        # terrain, most already reach their targets) and keep the others as they are.
        inputs = (hip, knee, ankle, target, hinge_axis)
        return _solve_frames(np.flatnonzero(active), inputs, thigh_fk, shin_fk, error, bend_fk, settings)
    side = np.where(bend_fk < 0.0, -1.0, 1.0)
    return _sweep(hip, thigh_fk, shin_fk, hinge_fk, to_target, side, error, active, settings)


def _leg_arrays(hip, knee, ankle, target, hinge_axis):
    """:func:`solve_leg`'s inputs as float arrays, checked to be all of shape (N, 3)."""
    arrays = [np.asarray(a, dtype=float) for a in (hip, knee, ankle, target, hinge_axis)]
    shape = arrays[0].shape
    if len(shape) != 2 or shape[1] != 3 or any(a.shape != shape for a in arrays):
        raise ValueError(
            "solve_leg needs hip, knee, ankle, target and hinge_axis all of shape (N, 3), got "
            + ", ".join(str(a.shape) for a in arrays)
        )
    return arrays


def _unturned(frames):
    """Identity rotations, shape (N, 3, 3), to accumulate turns in."""
    return np.broadcast_to(np.eye(3), (frames, 3, 3)).copy()


def _solve_frames(moving, inputs, thigh_fk, shin_fk, error, bend_fk, settings):
    """The leg solved on the frames ``moving`` (M,) alone, left in its FK pose on the others.

    ``inputs`` holds :func:`solve_leg`'s hip, knee, ankle, target and hinge axis, each (N, 3);
    ``thigh_fk``, ``shin_fk`` (N, 3) are the FK bones, ``error`` (N,) the FK ankle's distance
    to the target and ``bend_fk`` (N,) the FK knee's signed bend.
    """
    hip = inputs[0]
    part = solve_leg(*(a[moving] for a in inputs), settings)
    thigh_rotation, shin_rotation = _unturned(len(hip)), _unturned(len(hip))
    thigh_rotation[moving], shin_rotation[moving] = part.thigh_rotation, part.shin_rotation
    solved_knee, solved_ankle = hip + thigh_fk, hip + thigh_fk + shin_fk
    solved_knee[moving], solved_ankle[moving] = part.knee, part.ankle
    error, knee_bend = error.copy(), bend_fk.copy()
    error[moving], knee_bend[moving] = part.error, part.knee_bend
    return LegSolution(
        thigh_rotation=thigh_rotation,
        shin_rotation=shin_rotation,
        knee=solved_knee,
        ankle=solved_ankle,
        error=error,
        reached=error <= settings.tolerance,
        knee_bend=knee_bend,
        iterations=part.iterations,
    )


def _turned(thigh_rotation, shin_rotation, thigh_fk, shin_fk, hinge_fk):
    """The thigh, shin and hinge, each (N, 3), the accumulated rotations (N, 3, 3) turn the
    FK ones to."""
    return _apply(thigh_rotation, thigh_fk), _apply(shin_rotation, shin_fk), _apply(thigh_rotation, hinge_fk)


def _sweep(hip, thigh_fk, shin_fk, hinge_fk, to_target, side, error, active, settings):
    """Sweep the ``active`` frames (bool (N,)) until each is reached or stops closing in.

    ``thigh_fk``, ``shin_fk`` (N, 3) are the FK bones from ``hip`` (N, 3), ``hinge_fk`` (N, 3)
    the unit FK hinge axes, ``to_target`` (N, 3) the target from the hip, ``side`` (N,) the
    FK bend's sign and ``error`` (N,) the FK ankle's distance to the target.
    """
    limits = settings.limits
    thigh_dir_fk = rotations.normalize(thigh_fk)
    reach = rotations.length(to_target)
    thigh_rotation, shin_rotation = _unturned(len(hip)), _unturned(len(hip))
    thigh, shin, hinge = thigh_fk, shin_fk, hinge_fk
    sweeps = 0
    while sweeps < settings.max_iterations and active.any():
        sweeps += 1
        kept_thigh, kept_shin = thigh_rotation, shin_rotation
        step = np.where(active, _knee_step(thigh, shin, hinge, reach, side, limits), 0.0)
        shin_rotation = rotations.axis_angle_matrix(hinge, step) @ shin_rotation
        shin = _apply(shin_rotation, shin_fk)

        swing = rotations.rotation_between(thigh + shin, to_target)
        swing = _clamp_hip(swing, thigh, thigh_dir_fk, limits.hip_max_deviation)
        swing = np.where(active[:, None, None], swing, np.eye(3))
        thigh_rotation = swing @ thigh_rotation
        shin_rotation = swing @ shin_rotation
        # Bones are always the accumulated rotations applied to the FK bones, so the returned
        # rotations and positions agree exactly.
        thigh, shin, hinge = _turned(thigh_rotation, shin_rotation, thigh_fk, shin_fk, hinge_fk)

        previous, error = error, rotations.length(thigh + shin - to_target)
        # A sweep that took a frame further away (a limit pushing back) is undone there; not
        # the first, which may be bringing an FK pose back inside the limits.
        worse = (error > previous) & (sweeps > 1)
        if worse.any():
            thigh_rotation = np.where(worse[:, None, None], kept_thigh, thigh_rotation)
            shin_rotation = np.where(worse[:, None, None], kept_shin, shin_rotation)
            thigh, shin, hinge = _turned(thigh_rotation, shin_rotation, thigh_fk, shin_fk, hinge_fk)
            error = np.where(worse, previous, error)
        # A frame stops when it is reached or a sweep no longer brings it closer: the limits
        # or the leg's length hold it where it is.
        active = active & (error > settings.tolerance) & (error < previous - 0.01 * settings.tolerance)

    return LegSolution(
        thigh_rotation=thigh_rotation,
        shin_rotation=shin_rotation,
        knee=hip + thigh,
        ankle=hip + thigh + shin,
        error=error,
        reached=error <= settings.tolerance,
        knee_bend=signed_bend(thigh, shin, hinge),
        iterations=sweeps,
    )
