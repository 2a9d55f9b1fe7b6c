"""F-curve evaluation over many frames at once (constant, linear and Bezier keys).

Blender evaluates one channel at one frame per call. A bake reads every frame of a clip, so
this module evaluates whole curves with numpy, exactly as Blender does for these
interpolations: a Bezier handle that reaches past the segment's other key is first shortened
to it (``BKE_fcurve_correct_bezpart``), then the segment's cubic is solved for the frame.

The curves of a vector channel that share their keys' frames and their handles' frames (the
components of a rotation as a reduced bake keys them) evaluate together: the frame's cubic
is solved once for all of them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# Blender's Keyframe.interpolation enum values.
CONSTANT, LINEAR, BEZIER = 0, 1, 2


class UnsupportedInterpolation(ValueError):
    """A frame falls inside a segment whose interpolation (an easing such as Sine or Bounce)
    this module does not evaluate."""


@dataclass(frozen=True)
class Keys:
    """One F-curve's keys, sorted by frame; or the keys of D curves keyed on the same frames,
    with their handles on the same frames too.

    co : array, shape (K, 2): each key, (frame, value); or (K, 1 + D): (frame, D values)
    interpolation : returns an int array, shape (K,): how the segment *after* each key goes
        (Blender's enum values)
    handles : returns the keys' left and right handles, arrays shaped as ``co``
    extrapolate_linear : bool

    Interpolation and handles are read only when a frame needs them: a clip keyed on every
    frame and read on its keys needs neither.
    """

    co: np.ndarray
    interpolation: Callable[[], np.ndarray]
    handles: Callable[[], tuple[np.ndarray, np.ndarray]]
    extrapolate_linear: bool = False


def _bezier(p0, p1, p2, p3, t):
    s = 1.0 - t
    return s * s * s * p0 + 3 * s * s * t * p1 + 3 * s * t * t * p2 + t * t * t * p3


def _solve_t(x0, x1, x2, x3, x, guess):
    """The parameter t in [0, 1] where the monotonic cubic x(t) equals x, vectorised:
    Newton from ``guess``, with bisection for the few frames where Newton does not settle."""
    t = guess.copy()
    for _ in range(8):
        s = 1.0 - t
        derivative = 3 * (s * s * (x1 - x0) + 2 * s * t * (x2 - x1) + t * t * (x3 - x2))
        step = np.where(np.abs(derivative) > 1e-12, (_bezier(x0, x1, x2, x3, t) - x) / derivative, 0.0)
        t = np.clip(t - step, 0.0, 1.0)
        if not (np.abs(step) > 1e-12).any():
            break  # (handles a third of the way along, as a reduced bake writes them: at once)
    unsettled = np.abs(_bezier(x0, x1, x2, x3, t) - x) > 1e-9
    if unsettled.any():
        lo, hi = np.zeros(unsettled.sum()), np.ones(unsettled.sum())
        a, b, c, d, target = x0[unsettled], x1[unsettled], x2[unsettled], x3[unsettled], x[unsettled]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            below = _bezier(a, b, c, d, mid) < target
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        t[unsettled] = 0.5 * (lo + hi)
    return t


def evaluate(keys: Keys, frames: np.ndarray) -> np.ndarray:
    """The curve's value on each of ``frames`` (N,), shape (N,); for D curves, (N, D)."""
    values = _evaluate(keys, np.asarray(frames, dtype=float))
    return values[:, 0] if keys.co.shape[1] == 2 else values


def _evaluate(keys: Keys, frames: np.ndarray) -> np.ndarray:
    """:func:`evaluate`, always (N, D)."""
    co = keys.co
    if co.shape[0] == frames.shape[0] and np.array_equal(co[:, 0], frames):
        return co[:, 1:].copy()  # a key on every frame (mocap, an earlier bake): its values
    if len(co) == 1:
        slope = _end_slope(keys, first=True) if keys.extrapolate_linear else 0.0
        return co[0, 1:] + (frames - co[0, 0])[:, None] * slope
    segment = np.clip(np.searchsorted(co[:, 0], frames, side="right") - 1, 0, len(co) - 2)
    start, end = co[segment], co[segment + 1]
    kind = keys.interpolation()[segment]
    between = (frames > start[:, 0]) & (frames < end[:, 0])
    # On a key, its own value (Blender does not evaluate the segment there); in a constant
    # segment, its first key's.
    value = start[:, 1:].copy()
    linear = between & (kind == LINEAR)
    bezier = between & (kind == BEZIER)
    if np.any(between & ~linear & ~bezier & (kind != CONSTANT)):
        raise UnsupportedInterpolation("easing interpolation")
    if linear.any() or bezier.any():
        width = end[:, 0] - start[:, 0]
        t_linear = (frames - start[:, 0]) / np.where(width > 0, width, 1.0)
    if linear.any():
        value[linear] += t_linear[linear, None] * (end[linear, 1:] - start[linear, 1:])
    if bezier.any():
        left, right = keys.handles()
        s = segment[bezier]
        p0, p3 = start[bezier], end[bezier]
        h1 = right[s] - p0
        h2 = left[s + 1] - p3
        # A handle reaching (in time) past the other key is shortened to it, as Blender does.
        span = (p3[:, 0] - p0[:, 0])[:, None]
        p1 = p0 + h1 * np.minimum(1.0, span / np.maximum(np.abs(h1[:, :1]), 1e-12))
        p2 = p3 + h2 * np.minimum(1.0, span / np.maximum(np.abs(h2[:, :1]), 1e-12))
        t = _solve_t(p0[:, 0], p1[:, 0], p2[:, 0], p3[:, 0], frames[bezier], t_linear[bezier])
        value[bezier] = _bezier(p0[:, 1:], p1[:, 1:], p2[:, 1:], p3[:, 1:], t[:, None])
    on_end = frames == end[:, 0]
    if on_end.any():
        value[on_end] = end[on_end, 1:]
    # Outside the keys: held, or continued along the end keys' slope.
    before, after = frames < co[0, 0], frames > co[-1, 0]
    if before.any():
        slope = _end_slope(keys, first=True) if keys.extrapolate_linear else 0.0
        value[before] = co[0, 1:] + (frames[before] - co[0, 0])[:, None] * slope
    if after.any():
        slope = _end_slope(keys, first=False) if keys.extrapolate_linear else 0.0
        value[after] = co[-1, 1:] + (frames[after] - co[-1, 0])[:, None] * slope
    return value


def _end_slope(keys: Keys, first: bool) -> np.ndarray:
    """Blender's linear extrapolation (``fcurve_eval_keyframes_extrapolate``), decided by the
    end key's own interpolation: a constant end key holds, a linear one continues towards its
    neighbour, a Bezier one along its outer handle. Shape (D,)."""
    index = 0 if first else -1
    key = keys.co[index]
    kind = keys.interpolation()[index]
    flat = np.zeros(key.shape[0] - 1)
    if kind == CONSTANT:
        return flat
    if kind == LINEAR:
        if len(keys.co) == 1:
            return flat
        other = keys.co[1 if first else -2]
        dx = other[0] - key[0]
        return (other[1:] - key[1:]) / dx if dx != 0 else flat
    left, right = keys.handles()
    handle = left[index] if first else right[index]
    dx = key[0] - handle[0]
    return (key[1:] - handle[1:]) / dx if dx != 0 else flat
