"""Suggested steps: each foot's heel-toe cycle (strike, plant, roll, lift), found from its FK
motion.

The paper's animators annotate plants by hand because automatic annotation was unreliable
so these are suggestions an animator confirms, never silent truth.
Per foot, over the whole clip at once:

1. **Slow, low and flat, with hysteresis.** A foot may plant when every sole point (heel,
   ball, toe tip) is slower than ``enter_speed``, its lowest point is within
   ``height_tolerance`` of the local floor and its heel within ``height_tolerance`` of its
   ball's height (a foot standing on its toes is rolling, not planting); it stays planted
   until it is faster than ``exit_speed`` or leaves the floor. Speed noise between the two
   thresholds never breaks a plant. The floor is local (:func:`local_floor`), never one
   global height, so a capture floor a few centimetres off or tilted, or a walk over blocks,
   is fine.
2. **Joined across noise.** Two plants of one spot with a gap of at most ``max_gap``
   between them are one plant.
3. **Trimmed to the flat spot.** A plant keeps the frames around its flattest frame on
   which every sole point stays within ``unplant_radius`` (vertically) of its height there.
   Its first frame is the step's ``plant``: the foot has come down and stands still.
4. **Long enough.** Plants shorter than ``min_plant`` are dropped.
5. **The rest of the cycle, from the plant's own heights** (:func:`cycle_of_plant`), so a
   floor that is off or tilted changes nothing:

   - ``lift`` (toe-off): the first frame after the plant on which the toe tip is
     ``toe_rise`` above its lowest of the ``toe_window`` before, stays so for
     ``toe_window``, and moves faster than ``exit_speed`` within it (a capture's toe end
     that drops for a few frames and comes back does not move on);
   - ``roll`` (heel-off): the first frame from which the heel stays ``heel_rise`` above its
     height at the plant until the lift;
   - ``strike`` (heel strike): the first frame of the run before the plant on which the
     heel is already down (at most ``strike_height`` above its height at the plant) while
     the ball is still more than ``strike_ball`` above its own. A foot that lands flat or on its
     ball has none.

A pose that jumps (the T-pose on frame 1 of many mocap files: a foot faster than
``max_speed``) splits the clip; each side is measured on its own and a lone pose is never a
plant. A contact still on at the end of a segment lifts on the segment's last frame + 1.

Times are in seconds and speeds in m/s, so the same settings work at 24 and at 120 fps.
Checked against the hand-read cycles of the seven CMU captures (walks, runs, a walk over
uneven terrain, 120 fps) and against the procedural walk (24 fps), which is found exactly:
see ``tests/blender/test_detection.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .steps import Step, StepsByFoot, validate


# The sole points :func:`detect_steps` reads, in this order along axis 1 of each sole.
HEEL, BALL, TIP = 0, 1, 2
# s: a plant's heel and ball heights are their median over its first frames this long, so
# one noisy frame is not taken for the ground.
PLANT_SETTLE = 0.04


@dataclass(frozen=True)
class ContactSettings:
    """How steps are recognised. Lengths in metres, speeds in m/s, times in seconds.

    Attributes
    ----------
    enter_speed, exit_speed : a foot slower than ``enter_speed`` may plant; a planted foot
        lifts when faster than ``exit_speed``
    unplant_radius : how far (vertically) a sole point may drift from its height on the
        plant's flattest frame before the foot counts as rolling off its spot
    height_tolerance : how far above the local floor a foot still counts as on the ground
    floor_window : how far back and ahead the local floor is looked for (about a swing)
    min_plant : shortest plant kept
    max_gap : longest break (noise) inside one plant
    smoothing : half width of the moving average over the sole positions
    speed_lag : the interval speed is measured over
    max_speed : faster than this is a jump between poses (a T-pose), not motion
    heel_rise : the heel this far above its height at the plant has left the ground (roll)
    toe_rise, toe_window : the toe tip this far above its lowest of the ``toe_window``
        before, and staying so as long, has left the ground (lift)
    strike_height, strike_ball : the heel within ``strike_height`` of its height at the
        plant is down; with the ball still more than ``strike_ball`` above its own, the
        foot is in its heel strike
    """

    enter_speed: float = 0.3
    exit_speed: float = 0.6
    unplant_radius: float = 0.0125
    height_tolerance: float = 0.04
    floor_window: float = 0.4
    min_plant: float = 0.04
    max_gap: float = 0.05
    smoothing: float = 0.02
    speed_lag: float = 0.025
    max_speed: float = 15.0
    heel_rise: float = 0.01
    toe_rise: float = 0.01
    toe_window: float = 0.125
    strike_height: float = 0.005
    strike_ball: float = 0.01


def continuous_segments(sole: np.ndarray, fps: float, max_speed: float) -> list[slice]:
    """Runs of frames with no jump between consecutive poses, as slices.

    Parameters
    ----------
    sole : array, shape (N, P, 3)
        World positions of the foot's sole points on every frame.
    """
    if len(sole) == 0:
        return []
    step = np.linalg.norm(np.diff(sole, axis=0), axis=2).max(axis=1)
    breaks = np.flatnonzero(step > max_speed / fps) + 1
    edges = np.concatenate([[0], breaks, [len(sole)]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _moving_average(values: np.ndarray, radius: int) -> np.ndarray:
    """Mean over ``2 * radius + 1`` frames along axis 0, the window shrunk at the ends."""
    if radius < 1 or len(values) < 2:
        return values.copy()
    cumulative = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
    index = np.arange(len(values))
    low = np.clip(index - radius, 0, len(values))
    high = np.clip(index + radius + 1, 0, len(values))
    shape = (-1,) + (1,) * (values.ndim - 1)
    return (cumulative[high] - cumulative[low]) / (high - low).reshape(shape)


def sole_speed(sole: np.ndarray, fps: float, lag: int) -> np.ndarray:
    """How fast the foot moves on each frame, shape (N,): the fastest sole point, measured
    over ``lag`` frames on the quieter side of the frame (before or after).

    Taking the quieter side makes a plant's first and last frames still (the motion is all on
    one side of them) and the frames just outside it moving, so plant and lift are exact on
    clean animation.
    """
    count = len(sole)
    if count < 2:
        return np.full(count, np.inf)
    lag = int(np.clip(lag, 1, count - 1))
    moved = np.linalg.norm(sole[lag:] - sole[:-lag], axis=2).max(axis=1) * fps / lag
    before = np.full(count, np.inf)
    after = np.full(count, np.inf)
    before[lag:] = moved
    after[:-lag] = moved
    return np.minimum(before, after)


def local_floor(height: np.ndarray, radius: int) -> np.ndarray:
    """The local floor under the foot on each frame, shape (N,): the higher of the lowest
    ``height`` in the ``radius`` frames before it and the lowest in the ``radius`` frames after
    it (each including the frame itself).

    A plant lies at the bottom of the foot's path on at least one side: on the side of the
    plant itself. So a plant on a step up or down keeps its own level as its floor, while a
    foot paused in the air, with lower plants on both sides, stands above it.
    """
    count = len(height)
    radius = int(np.clip(radius, 0, max(count - 1, 0)))
    padded = np.pad(height, radius, mode="constant", constant_values=np.inf)
    windows = np.lib.stride_tricks.sliding_window_view(padded, radius + 1)
    before = windows[:count].min(axis=1)
    after = windows[radius:].min(axis=1)
    return np.maximum(before, after)


def _measure(sole: np.ndarray, fps: float, settings: ContactSettings):
    """Smoothed sole (N, P, 3), speed (N,) and height above the local floor (N,) of one
    continuous segment."""
    smoothed = _moving_average(sole, int(round(settings.smoothing * fps)))
    speed = sole_speed(smoothed, fps, max(1, int(round(settings.speed_lag * fps))))
    height = smoothed[..., 2].min(axis=1)
    above_floor = height - local_floor(height, int(round(settings.floor_window * fps)))
    return smoothed, speed, above_floor


def candidates(smoothed: np.ndarray, speed: np.ndarray, above_floor: np.ndarray,
               settings: ContactSettings) -> np.ndarray:
    """Frames where the foot is slow and low, with hysteresis, shape (N,) bool.

    A foot plants when it is slower than ``enter_speed``, within ``height_tolerance`` of the
    local floor and flat (heel and ball within ``height_tolerance`` of each other's height:
    not standing on its toes), and stays planted until it is faster than ``exit_speed`` or
    leaves the floor: speed noise between the two thresholds never breaks a plant.

    Parameters
    ----------
    smoothed : array, shape (N, 3, 3)
        Heel, ball and toe tip, smoothed.
    """
    flat = np.abs(smoothed[:, HEEL, 2] - smoothed[:, BALL, 2]) <= settings.height_tolerance
    slow = (speed < settings.enter_speed) & flat
    moving = (speed > settings.exit_speed) | (above_floor > settings.height_tolerance)
    candidate = np.zeros(len(speed), dtype=bool)
    planted = False
    for frame in range(len(speed)):
        planted = not moving[frame] if planted else slow[frame] and not moving[frame]
        candidate[frame] = planted
    return candidate


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` index ranges where ``mask`` is True."""
    padded = np.concatenate([[False], mask, [False]])
    changes = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(changes[0::2].tolist(), changes[1::2].tolist()))


def _join(runs, sole: np.ndarray, max_gap: float, radius: float) -> list[tuple[int, int]]:
    """Join consecutive runs with a gap of at most ``max_gap`` frames where the foot is back
    on the same spot (within ``radius``): capture noise, not a step."""
    joined: list[tuple[int, int]] = []
    for start, stop in runs:
        if joined:
            previous_start, previous_stop = joined[-1]
            moved = np.linalg.norm(sole[start] - sole[previous_stop - 1], axis=1).max()
            if start - previous_stop <= max_gap and moved <= radius:
                joined[-1] = (previous_start, stop)
                continue
        joined.append((start, stop))
    return joined


def trim_to_spot(sole: np.ndarray, start: int, stop: int, radius: float) -> tuple[int, int]:
    """The frames of ``start:stop`` around the plant's spot, ``(start, stop)``.

    The spot is the foot's pose on its flattest, lowest frame (the lowest highest sole
    point): the foot flat on the ground, after the heel strike and before the heel rises.
    From there the plant reaches as far either way as every sole point stays within
    ``radius`` of where it is on the spot, so toes still coming down belong to the heel
    strike and a heel slowly rolling up to the roll, not to the flat foot.
    """
    piece = sole[start:stop]
    flattest = int(np.argmin(piece[..., 2].max(axis=1)))
    near = np.abs(piece[..., 2] - piece[flattest, :, 2]).max(axis=1) <= radius
    first = flattest
    while first > 0 and near[first - 1]:
        first -= 1
    last = flattest
    while last + 1 < len(piece) and near[last + 1]:
        last += 1
    return start + first, start + last + 1


def plant_ranges(smoothed: np.ndarray, speed: np.ndarray, above_floor: np.ndarray, fps: float,
                 settings: ContactSettings) -> list[tuple[int, int]]:
    """Index ranges ``[(start, stop), ...]`` of the flat plants of one continuous segment,
    from its :func:`_measure` (smoothed sole (N, P, 3), speed (N,), height above the local
    floor (N,)): ``start`` is the step's plant, ``stop`` the end of its flat spot."""
    runs = _runs(candidates(smoothed, speed, above_floor, settings))
    runs = _join(runs, smoothed, settings.max_gap * fps, settings.unplant_radius)
    plants = []
    for start, stop in runs:
        start, stop = trim_to_spot(smoothed, start, stop, settings.unplant_radius)
        if stop - start >= settings.min_plant * fps:
            plants.append((start, stop))
    return plants


def toe_lifted(tip: np.ndarray, tip_speed: np.ndarray, fps: float, settings: ContactSettings) -> np.ndarray:
    """Frames from which the toe tip is off the ground, shape (N,) bool: ``toe_rise`` above its
    lowest of the ``toe_window`` before, on this frame and on each of the ``toe_window`` after
    (those the clip has), and faster than ``exit_speed`` on one of them.

    Parameters
    ----------
    tip : array, shape (N,)
        Height of the toe tip (smoothed), metres.
    tip_speed : array, shape (N,)
        Its speed, m/s.
    """
    count = len(tip)
    window = max(1, int(round(settings.toe_window * fps)))
    padded = np.concatenate([np.full(window, np.inf), tip])
    lowest_before = np.lib.stride_tricks.sliding_window_view(padded, window)[:count].min(axis=1)
    risen = np.concatenate([tip - lowest_before >= settings.toe_rise, np.ones(window, dtype=bool)])
    moving = np.concatenate([tip_speed > settings.exit_speed, np.zeros(window, dtype=bool)])
    ahead = np.lib.stride_tricks.sliding_window_view(np.stack([risen, moving]), window + 1, axis=1)
    return ahead[0].all(axis=1) & ahead[1].any(axis=1)


def cycle_of_plant(
    heights: np.ndarray, lifted: np.ndarray, plant: int, bounds: tuple[int, int],
    fps: float, settings: ContactSettings,
) -> tuple[int | None, int, int | None, int]:
    """``(strike, plant, roll, lift)`` indices of the step planted at index ``plant``.

    Parameters
    ----------
    heights : array, shape (N, 3)
        Smoothed heights of heel, ball and toe tip over the segment, metres.
    lifted : array, shape (N,) bool
        :func:`toe_lifted` of the segment.
    bounds : (first, end)
        The step lies in ``first <= i < end``: after the previous step's lift, before the next
        plant (``end`` is the segment's end for its last plant).
    """
    first, end = bounds
    settle = max(1, int(round(PLANT_SETTLE * fps)))
    heel_at_plant, ball_at_plant = np.median(heights[plant:plant + settle, :2], axis=0)
    after = np.flatnonzero(lifted[plant + 1:end])
    lift = plant + 1 + int(after[0]) if after.size else end
    heel = heights[plant:lift, HEEL] - heel_at_plant
    stays_up = np.logical_and.accumulate((heel >= settings.heel_rise)[::-1])[::-1]
    roll = plant + int(np.argmax(stays_up)) if stays_up.any() else None
    before = heights[first:plant]
    down = (before[:, HEEL] - heel_at_plant <= settings.strike_height)[::-1]
    run = int(np.argmin(down)) if not down.all() else len(down)  # frames down just before plant
    pitched = np.flatnonzero(before[len(before) - run:, BALL] - ball_at_plant > settings.strike_ball)
    strike = plant - run + int(pitched[0]) if pitched.size else None
    return strike, plant, roll, lift


def foot_cycles(sole: np.ndarray, fps: float, settings: ContactSettings = ContactSettings()):
    """Index tuples ``[(strike, plant, roll, lift), ...]`` of the steps of one foot (strike
    and roll None where the foot has none).

    Parameters
    ----------
    sole : array, shape (N, 3, 3)
        World positions of the foot's heel, ball and toe tip on each frame.
    """
    steps = []
    for segment in continuous_segments(sole, fps, settings.max_speed):
        if segment.stop - segment.start < 2:
            continue  # a lone pose between jumps: a T-pose, not motion
        smoothed, speed, above_floor = _measure(sole[segment], fps, settings)
        plants = plant_ranges(smoothed, speed, above_floor, fps, settings)
        lag = max(1, int(round(settings.speed_lag * fps)))
        tip_speed = sole_speed(smoothed[:, TIP:TIP + 1], fps, lag)
        lifted = toe_lifted(smoothed[:, TIP, 2], tip_speed, fps, settings)
        first = 0
        for index, (start, _) in enumerate(plants):
            end = plants[index + 1][0] if index + 1 < len(plants) else len(smoothed)
            cycle = cycle_of_plant(smoothed[..., 2], lifted, start, (first, end), fps, settings)
            steps.append(tuple(None if i is None else segment.start + i for i in cycle))
            first = cycle[-1]
    return steps


def detect_foot_steps(
    sole: np.ndarray,
    frames: np.ndarray,
    fps: float,
    settings: ContactSettings = ContactSettings(),
) -> tuple[Step, ...]:
    """The steps of one foot, in the clip's frame numbers.

    Parameters
    ----------
    sole : array, shape (N, 3, 3)
        World positions of the foot's heel, ball and toe tip on each frame.
    frames : array, shape (N,)
        The consecutive integer frames ``sole`` was sampled on.
    fps : float
    """
    frames = np.asarray(frames)

    def frame(index):
        return None if index is None else int(frames[0]) + index

    return tuple(
        Step(frame(plant), frame(lift), frame(strike), frame(roll))
        for strike, plant, roll, lift in foot_cycles(sole, fps, settings)
    )


def detect_steps(
    soles: dict[str, np.ndarray],
    frames: np.ndarray,
    fps: float,
    settings: ContactSettings = ContactSettings(),
) -> StepsByFoot:
    """Suggested steps of every foot: ``{foot: sole (N, 3, 3) heel, ball, toe tip}`` ->
    validated steps."""
    steps = {foot: detect_foot_steps(sole, frames, fps, settings) for foot, sole in soles.items()}
    validate(steps, (int(frames[0]), int(frames[-1])))
    return steps
