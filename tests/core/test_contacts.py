"""Contact detection on synthetic feet whose plants are known exactly: clean, noisy, at 24 and
120 fps, on floors that are off, tilted or stepped, after a T-pose, with a foot paused in
the air. The real clips are in tests/blender/test_detection.py."""

import numpy as np
import pytest

from footfall.addon.core import contacts
from footfall.addon.core.steps import Step

CYCLE = 1.0  # s per gait cycle
STANCE = 0.55  # s flat on the ground: plant at 0, lift at STANCE
HEEL_OFF = 0.10  # s rolling about the ball (heel up to 40 degrees)
HEEL_STRIKE = 0.08  # s rolling about the heel (toe down from 25 degrees)
STRIDE = 1.2  # m per cycle
BALL, TIP = 0.14, 0.20  # m ahead of the heel


def _pose(phase, level_before, level_after, pause):
    """Heel (s forward, z) and pitch (toe up positive) ``phase`` seconds after a plant."""
    swing_start, swing_end = STANCE + HEEL_OFF, CYCLE - HEEL_STRIKE
    if phase < STANCE:
        return 0.0, level_before, 0.0
    if phase < swing_start:
        pitch = -np.radians(40.0) * (phase - STANCE) / HEEL_OFF
        return BALL - BALL * np.cos(pitch), level_before - BALL * np.sin(pitch), pitch
    if phase < swing_end + pause:
        u = (phase - swing_start) / (swing_end - swing_start)
        if pause:  # held still at the top of the swing for ``pause`` seconds
            u = min(u, 0.5) if phase < swing_start + 0.5 * (swing_end - swing_start) + pause else (
                (phase - pause - swing_start) / (swing_end - swing_start)
            )
        start_pitch, end_pitch = -np.radians(40.0), np.radians(25.0)
        start = np.array([BALL - BALL * np.cos(start_pitch), level_before - BALL * np.sin(start_pitch)])
        end = np.array([STRIDE, level_after])
        s, z = start + u * (end - start)
        return s, z + 0.12 * np.sin(np.pi * u), start_pitch + u * (end_pitch - start_pitch)
    pitch = np.radians(25.0) * (1.0 - (phase - swing_end - pause) / HEEL_STRIKE)
    return STRIDE, level_after, pitch


def walk(fps=24.0, cycles=4, levels=None, pause=0.0, floor=lambda y: 0.0):
    """One foot walking towards -Y: sole (N, 3, 3) heel/ball/tip, frames, true steps.

    The foot plants at t = 0.2 s + k cycles (k = 0 .. cycles; the clip ends 0.3 s into the
    last plant); ``levels`` gives each plant's ground height.
    """
    levels = levels or [0.0] * (cycles + 1)
    period = CYCLE + pause
    first_plant = 0.2
    times = np.arange(0.0, first_plant + cycles * period + 0.3, 1.0 / fps)
    sole = np.empty((len(times), 3, 3))
    for index, t in enumerate(times):
        k = int(np.floor((t - first_plant) / period))
        if k < 0:  # before the first plant: the end of the swing onto it
            s, z, pitch = _pose(t - first_plant + period, levels[0], levels[0], pause)
            s -= STRIDE
        else:
            after = levels[min(k + 1, cycles)]  # the last plant runs to the end of the clip
            s, z, pitch = _pose(t - first_plant - k * period, levels[k], after, pause)
            s += k * STRIDE
        for point, ahead in enumerate((0.0, BALL, TIP)):
            y = -(s + ahead * np.cos(pitch))
            sole[index, point] = (0.1, y, z + ahead * np.sin(pitch) + floor(y))
    frames = np.arange(1, len(times) + 1)
    # The truth: the frames whose phase is in the stance (flat and still on the ground).
    phase = (times - first_plant) % period
    flat = (times >= first_plant) & (phase < STANCE - 1e-9)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flat.astype(int), [0]])))
    steps = [Step(int(frames[a]), int(frames[b - 1]) + 1) for a, b in zip(edges[0::2], edges[1::2])]
    return sole, frames, fps, tuple(steps)


def _assert_found(found, truth, tolerance):
    assert len(found) == len(truth), (found, truth)
    for got, want in zip(found, truth):
        assert abs(got.plant - want.plant) <= tolerance, (got, want)
        assert abs(got.lift - want.lift) <= tolerance, (got, want)


@pytest.mark.parametrize("fps, tolerance", [(24.0, 1), (30.0, 1), (60.0, 2), (120.0, 3)])
def test_every_plant_found_at_any_frame_rate(fps, tolerance):
    sole, frames, fps, truth = walk(fps)
    _assert_found(contacts.detect_plants(sole, frames, fps), truth, tolerance)


def test_floor_off_and_tilted_finds_the_same_plants():
    sole, frames, fps, truth = walk(120.0)
    # 5 cm up and tilted by 1.7 degrees along the walk (the floor rises 12 cm over 4 m).
    tilted, *_ = walk(120.0, floor=lambda y: 0.05 - 0.03 * y)
    found = contacts.detect_plants(tilted, frames, fps)
    _assert_found(found, contacts.detect_plants(sole, frames, fps), 1)
    _assert_found(found, truth, 3)


def test_plants_on_steps_up_and_down():
    levels = [0.0, 0.2, 0.4, 0.2, 0.0]
    sole, frames, fps, truth = walk(120.0, levels=levels)
    _assert_found(contacts.detect_plants(sole, frames, fps), truth, 3)


def test_t_pose_on_the_first_frame_is_not_motion():
    sole, _, fps, truth = walk(120.0)
    t_pose = sole[:1] + np.array([0.3, 0.5, -0.05])  # somewhere else, below the floor
    with_t_pose = np.concatenate([t_pose, sole])
    found = contacts.detect_plants(with_t_pose, np.arange(1, len(with_t_pose) + 1), fps)
    _assert_found(found, tuple(Step(s.plant + 1, s.lift + 1) for s in truth), 3)
    assert found[0].plant > 1


def test_capture_noise_neither_splits_nor_adds_plants():
    rng = np.random.default_rng(7)
    sole, frames, fps, truth = walk(120.0, cycles=6)
    for _ in range(5):
        noisy = sole + rng.normal(0.0, 0.0015, sole.shape)  # 1.5 mm jitter on every point
        _assert_found(contacts.detect_plants(noisy, frames, fps), truth, 5)


def test_foot_held_still_in_the_air_is_not_planted():
    sole, frames, fps, truth = walk(120.0, pause=0.2)
    found = contacts.detect_plants(sole, frames, fps)
    _assert_found(found, truth, 3)
    lowest = sole[..., 2].min(axis=1)
    for step in found:
        assert lowest[step.plant - 1:step.lift - 1].max() < 0.02, step


def test_short_touch_is_dropped_and_min_plant_scales_with_time():
    sole, frames, fps, _ = walk(120.0)
    long_plants = contacts.detect_plants(sole, frames, fps)
    strict = contacts.ContactSettings(min_plant=STANCE + 0.05)  # longer than any plant
    assert long_plants and contacts.detect_plants(sole, frames, fps, strict) == ()


def test_detect_steps_returns_validated_steps_per_foot():
    sole, frames, fps, truth = walk(24.0)
    other = sole + np.array([-0.2, 0.6, 0.0])  # the other foot, half a stride behind
    steps = contacts.detect_steps({"foot.L": sole, "foot.R": other}, frames, fps)
    assert set(steps) == {"foot.L", "foot.R"}
    assert steps["foot.L"] == steps["foot.R"]
    _assert_found(steps["foot.L"], truth, 1)


def test_local_floor_keeps_a_plants_own_level_on_a_step():
    # A foot on a high plant (frames 0-4), stepping down to a low one (frames 8-12).
    height = np.array([0.4] * 5 + [0.5, 0.3, 0.2] + [0.1] * 5)
    floor = contacts.local_floor(height, radius=6)
    assert np.allclose(floor[:5], 0.4) and np.allclose(floor[8:], 0.1)
    # A pause in the air between two low plants stands above its floor.
    paused = np.array([0.0] * 4 + [0.1] * 3 + [0.0] * 4)
    assert np.all(paused[4:7] - contacts.local_floor(paused, radius=4)[4:7] > 0.05)


def test_speed_is_exact_at_plant_boundaries():
    still, moving = np.zeros((5, 1, 3)), np.zeros((5, 1, 3))
    moving[:, 0, 1] = -np.arange(1, 6) * 0.05
    sole = np.concatenate([moving[::-1] * -1 - 0.3, still, moving])  # arrive, stand, leave
    speed = contacts.sole_speed(sole, 24.0, lag=1)
    assert np.all(speed[5:10] == 0.0)
    assert speed[4] > 1.0 and speed[10] > 1.0


def test_segments_split_at_pose_jumps():
    sole = np.zeros((6, 2, 3))
    sole[3:] += 1.0  # a 1.7 m jump between frames 2 and 3
    assert contacts.continuous_segments(sole, 120.0, 15.0) == [slice(0, 3), slice(3, 6)]
