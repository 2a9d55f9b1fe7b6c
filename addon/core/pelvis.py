"""The body over the terrain and the pelvis lowered where a leg cannot reach, over the whole
clip at once.

An offline bake sees the future: smoothing is symmetric in time, so the body starts to rise
before a step up and to lower before a step down, where a runtime spring would lag behind.
"""

from __future__ import annotations

import numpy as np

from .arrays import reduce_last_axis


def _window(radius: int) -> np.ndarray:
    """A smooth, normalised kernel of ``2 * radius + 1`` taps (a Hann window)."""
    taps = np.hanning(2 * radius + 3)[1:-1]
    return taps / taps.sum()


def _filter(values: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Convolve along frames with the clip's ends held (no pull towards zero at the ends)."""
    radius = len(kernel) // 2
    padded = np.pad(values, radius, mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def smooth(values: np.ndarray, radius_frames: float) -> np.ndarray:
    """Smooth a per-frame curve, shape ``(N,)``, over ``radius_frames`` either side."""
    radius = int(round(radius_frames))
    if radius < 1 or len(values) < 2:
        return values.copy()
    return _filter(values, _window(radius))


def required_drop(hip: np.ndarray, target: np.ndarray, reach) -> tuple[np.ndarray, np.ndarray]:
    """How far the hip must move down for the leg to reach its target.

    Parameters
    ----------
    hip, target : array, shape (N, 3)
    reach : float or array, shape (N,)
        Longest allowed hip-to-ankle distance.

    Returns
    -------
    drop : array, shape (N,)
        Non-negative vertical drop; where no drop can help (the target is further away
        horizontally than the reach) the drop that brings the hip level with it.
    reachable : array, shape (N,), bool
    """
    offset = hip - target
    horizontal_sq = offset[:, 0] ** 2 + offset[:, 1] ** 2
    reachable = horizontal_sq <= reach * reach
    vertical_room = np.sqrt(np.clip(reach * reach - horizontal_sq, 0.0, None))
    drop = np.where(reachable, offset[:, 2] - vertical_room, offset[:, 2])
    return np.clip(drop, 0.0, None), reachable


def drop_envelope(required: np.ndarray, radius_frames: float) -> np.ndarray:
    """A smooth curve that is never below ``required`` and close above it.

    A running maximum over ``radius`` frames either side, then a kernel of the same radius:
    every sample the kernel averages is at least ``required`` at the centre frame, so the
    result is too — the pelvis goes exactly as low as needed and no lower than the running
    maximum, and it starts to go down ahead of the frame that needs it.
    """
    radius = int(round(radius_frames))
    if radius < 1 or len(required) < 2:
        return required.copy()
    padded = np.pad(required, radius, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * radius + 1)
    return _filter(reduce_last_axis(np.maximum, windows), _window(radius))


def bend_at_distance(distance: np.ndarray, thigh: float, shin: float) -> np.ndarray:
    """The knee bend (radians, 0 straight) of a thigh and shin whose hip-to-ankle distance is
    ``distance``, shape ``distance.shape``; distances out of reach give the nearest bend."""
    cosine = (thigh**2 + shin**2 - distance**2) / (2.0 * thigh * shin)
    return np.pi - np.arccos(np.clip(cosine, -1.0, 1.0))


def distance_at_bend(bend: np.ndarray, thigh: float, shin: float) -> np.ndarray:
    """The hip-to-ankle distance of a knee bent by ``bend`` (radians, 0 straight)."""
    return np.sqrt(thigh**2 + shin**2 + 2.0 * thigh * shin * np.cos(bend))


def rate_limited_above(values: np.ndarray, rate: float) -> np.ndarray:
    """The smallest curve that is never below ``values`` ``(N,)`` and changes by at most
    ``rate`` per frame: ``max_j values[j] - rate |f - j|``.

    A knee that would straighten in one frame much faster than the clip's own knee ever does
    (a leg near full reach, its hip carried up a step) gets this curve's bend instead, which
    the pelvis then gives it by coming down a little.
    """
    index = np.arange(len(values)) * rate
    ahead = np.maximum.accumulate(values + index) - index
    behind = (np.maximum.accumulate((values - index)[::-1]) + index[::-1])[::-1]
    return np.maximum(ahead, behind)


# Rounds of smoothing the pelvis inside its band (see :func:`drop_between`).
_BAND_ROUNDS = 24


def drop_between(required: np.ndarray, allowed: np.ndarray, radius_frames: float) -> np.ndarray:
    """A smooth pelvis drop never below ``required`` and, where it can be, never above
    ``allowed`` (both ``(N,)``): :func:`drop_envelope`, then, where that goes lower than a leg
    can bend for, smoothed within the band between the two. Where the band is empty (one leg
    too far, the other too close), any drop between the two misses as much, and the smooth
    one is taken.
    """
    drop = drop_envelope(required, radius_frames)
    if not np.any(drop > allowed + 1e-9):
        return drop
    low, high = np.minimum(required, allowed), np.maximum(required, allowed)
    for _ in range(_BAND_ROUNDS):
        drop = np.clip(smooth(drop, radius_frames), low, high)
    # Smooth at the end too: a bound that jumps for a frame must not jerk the pelvis.
    return smooth(drop, radius_frames)


def allowed_drop(hip: np.ndarray, target: np.ndarray, closest: float) -> np.ndarray:
    """How far the hip may move down before the leg's target comes closer to it than
    ``closest`` (its knee bent as far as it goes), shape (N,); inf where it never does."""
    offset = hip - target
    horizontal_sq = offset[:, 0] ** 2 + offset[:, 1] ** 2
    room = np.sqrt(np.clip(closest * closest - horizontal_sq, 0.0, None))
    return np.where(horizontal_sq < closest * closest, offset[:, 2] - room, np.inf)
