"""Contact detection on synthetic feet whose heel-toe cycles are known exactly: clean, noisy,
at 24 to 120 fps, on floors that are off, tilted or stepped, after a T-pose, with a foot
paused in the air, landing flat, lifting flat, standing on its toes, and with a toe end that
jumps for a frame. The real clips are in tests/blender/test_detection.py."""

import numpy as np
import pytest

from footfall.addon.core import contacts
from footfall.addon.core.steps import Step

CYCLE = 1.0  # s per gait cycle
STANCE = 0.55  # s flat on the ground: plant at 0, heel-off (roll) at STANCE
HEEL_OFF = 0.10  # s rolling about the ball (heel up to 40 degrees, the toes bent flat)
HEEL_STRIKE = 0.08  # s turning down about the heel (toe down from 25 degrees)
STRIDE = 1.2  # m per cycle
BALL, TIP = 0.14, 0.20  # m ahead of the heel


def _pose(phase, level_before, level_after, gait):
    """Heel (s forward, z), foot pitch and toe pitch (toe up positive) ``phase`` seconds
    after a plant."""
    heel_off, strike = np.radians(gait["heel_off_deg"]), np.radians(gait["strike_deg"])
    swing_start, swing_end = STANCE + HEEL_OFF, CYCLE - HEEL_STRIKE
    hold = gait["tiptoe"]  # s standing still on the toes, heel up, before the toe-off
    if phase < STANCE:
        return 0.0, level_before, 0.0, 0.0
    if phase < swing_start + hold:  # about the ball, whose contact stays put; the toes flat
        pitch = -heel_off * min(1.0, (phase - STANCE) / HEEL_OFF)
        return BALL - BALL * np.cos(pitch), level_before - BALL * np.sin(pitch), pitch, 0.0
    swing_end += hold
    if phase < swing_end + gait["pause"]:
        u = (phase - swing_start - hold) / (swing_end - swing_start - hold)
        if gait["pause"]:  # held still at the top of the swing for ``pause`` seconds
            middle = swing_start + hold + 0.5 * (swing_end - swing_start - hold)
            u = min(u, 0.5) if phase < middle + gait["pause"] else (
                (phase - gait["pause"] - swing_start - hold) / (swing_end - swing_start - hold)
            )
        start = np.array([BALL - BALL * np.cos(-heel_off), level_before + BALL * np.sin(heel_off)])
        end = np.array([STRIDE, level_after])
        s, z = start + u * (end - start)
        pitch = -heel_off + u * (strike + heel_off)
        return s, z + 0.12 * np.sin(np.pi * u), pitch, pitch * u
    pitch = strike * (1.0 - (phase - swing_end - gait["pause"]) / HEEL_STRIKE)
    return STRIDE, level_after, pitch, pitch


def walk(fps=24.0, cycles=4, levels=None, pause=0.0, floor=lambda y: 0.0, heel_off_deg=40.0,
         strike_deg=25.0, tiptoe=0.0):
    """One foot walking towards -Y: sole (N, 3, 3) heel/ball/toe tip, frames, true steps.

    The foot plants at t = 0.2 s + k cycles (k = 0 .. cycles; the clip ends 0.3 s into the
    last plant, which is left out of the truth); ``levels`` gives each plant's ground
    height. ``heel_off_deg`` 0 lifts the foot flat (no roll), ``strike_deg`` 0 lands it flat
    (no heel strike); ``tiptoe`` holds it still on its toes, heel up, before each toe-off.
    """
    gait = {"pause": pause, "heel_off_deg": heel_off_deg, "strike_deg": strike_deg, "tiptoe": tiptoe}
    levels = levels or [0.0] * (cycles + 1)
    period = CYCLE + pause + tiptoe
    first_plant = 0.2
    times = np.arange(0.0, first_plant + cycles * period + 0.3, 1.0 / fps)
    sole = np.empty((len(times), 3, 3))
    for index, t in enumerate(times):
        k = int(np.floor((t - first_plant) / period))
        if k < 0:  # before the first plant: the end of the swing onto it
            s, z, pitch, toe = _pose(t - first_plant + period, levels[0], levels[0], gait)
            s -= STRIDE
        else:
            after = levels[min(k + 1, cycles)]  # the last plant runs to the end of the clip
            s, z, pitch, toe = _pose(t - first_plant - k * period, levels[k], after, gait)
            s += k * STRIDE
        ball = np.array([s + BALL * np.cos(pitch), z + BALL * np.sin(pitch)])
        tip = ball + (TIP - BALL) * np.array([np.cos(toe), np.sin(toe)])
        for point, (ahead, height) in enumerate(((s, z), ball, tip)):
            sole[index, point] = (0.1, -ahead, height + floor(-ahead))
    frames = np.arange(1, len(times) + 1)
    # The truth: the first frame of each phase, counted from each plant.
    steps = []
    for k in range(cycles):
        plant_time = first_plant + k * period
        events = {
            "strike": plant_time - HEEL_STRIKE if strike_deg else None,
            "plant": plant_time if strike_deg else plant_time - HEEL_STRIKE,  # flat from landing
            "roll": plant_time + STANCE if heel_off_deg else None,
            "lift": plant_time + STANCE + HEEL_OFF + tiptoe,
        }
        first = {
            name: None if at is None else int(frames[np.searchsorted(times, at - 1e-9)])
            for name, at in events.items()
        }
        if k == 0 and strike_deg and events["strike"] < 0:
            first["strike"] = None
        steps.append(Step(first["plant"], first["lift"], first["strike"], first["roll"]))
    return sole, frames, fps, tuple(steps)


def _assert_found(found, truth, tolerance, events=("strike", "plant", "roll", "lift")):
    """Every true step found once, each event within ``tolerance`` frames; the suggestions
    after the last true step (the plant the clip ends in) are not compared."""
    assert len(found) >= len(truth) and len(found) <= len(truth) + 1, (found, truth)
    for got, want in zip(found, truth):
        for event in events:
            a, b = getattr(got, event), getattr(want, event)
            assert (a is None) == (b is None), (event, got, want)
            assert a is None or abs(a - b) <= tolerance, (event, got, want)


@pytest.mark.parametrize("fps, tolerance", [(24.0, 1), (30.0, 1), (60.0, 2), (120.0, 3)])
def test_every_event_found_at_any_frame_rate(fps, tolerance):
    sole, frames, fps, truth = walk(fps)
    _assert_found(contacts.detect_foot_steps(sole, frames, fps), truth, tolerance)


def test_floor_off_and_tilted_finds_the_same_steps():
    sole, frames, fps, truth = walk(120.0)
    # 5 cm up and tilted by 1.7 degrees along the walk (the floor rises 12 cm over 4 m).
    tilted, *_ = walk(120.0, floor=lambda y: 0.05 - 0.03 * y)
    found = contacts.detect_foot_steps(tilted, frames, fps)
    _assert_found(found, contacts.detect_foot_steps(sole, frames, fps), 1)
    _assert_found(found, truth, 3)


def test_steps_up_and_down():
    levels = [0.0, 0.2, 0.4, 0.2, 0.0]
    sole, frames, fps, truth = walk(120.0, levels=levels)
    _assert_found(contacts.detect_foot_steps(sole, frames, fps), truth, 3)


def test_t_pose_on_the_first_frame_is_not_motion():
    sole, _, fps, truth = walk(120.0)
    t_pose = sole[:1] + np.array([0.3, 0.5, -0.05])  # somewhere else, below the floor
    with_t_pose = np.concatenate([t_pose, sole])
    found = contacts.detect_foot_steps(with_t_pose, np.arange(1, len(with_t_pose) + 1), fps)
    shifted = tuple(
        Step(s.plant + 1, s.lift + 1, s.strike and s.strike + 1, s.roll and s.roll + 1) for s in truth
    )
    _assert_found(found, shifted, 3)
    assert found[0].contact > 1


def test_capture_noise_neither_splits_nor_adds_steps():
    rng = np.random.default_rng(7)
    sole, frames, fps, truth = walk(120.0, cycles=6)
    for _ in range(5):
        noisy = sole + rng.normal(0.0, 0.0015, sole.shape)  # 1.5 mm jitter on every point
        _assert_found(contacts.detect_foot_steps(noisy, frames, fps), truth, 5)


def test_foot_held_still_in_the_air_is_not_planted():
    sole, frames, fps, truth = walk(120.0, pause=0.2)
    found = contacts.detect_foot_steps(sole, frames, fps)
    _assert_found(found, truth, 3)
    lowest = sole[..., 2].min(axis=1)
    for step in found:
        assert lowest[step.plant - 1:step.lift - 1].max() < 0.02, step


def test_flat_landing_has_no_strike_and_flat_lift_no_roll():
    sole, frames, fps, truth = walk(120.0, strike_deg=0.0, heel_off_deg=0.0)
    found = contacts.detect_foot_steps(sole, frames, fps)
    assert all(s.strike is None and s.roll is None for s in truth)
    _assert_found(found, truth, 3)


def test_standing_on_the_toes_is_the_roll_not_a_plant():
    # After the heel-off the foot stands still on its toes, heel 9 cm up, for 0.2 s (a
    # trailing foot on a block while the body steps down): one step, rolling to its toe-off.
    sole, frames, fps, truth = walk(120.0, tiptoe=0.2)
    _assert_found(contacts.detect_foot_steps(sole, frames, fps), truth, 3)


def test_a_toe_end_that_drops_for_six_frames_does_not_lift():
    sole, frames, fps, truth = walk(120.0)
    glitched = sole.copy()
    for step in truth:  # on the flat foot, the toe end drops 3 cm for six frames and comes back
        at = step.plant + 20
        glitched[at:at + 6, 2, 2] -= 0.03
    _assert_found(contacts.detect_foot_steps(glitched, frames, fps), truth, 3)


def test_short_touch_is_dropped_and_min_plant_scales_with_time():
    sole, frames, fps, _ = walk(120.0)
    long_plants = contacts.detect_foot_steps(sole, frames, fps)
    strict = contacts.ContactSettings(min_plant=STANCE + 0.05)  # longer than any plant
    assert long_plants and contacts.detect_foot_steps(sole, frames, fps, strict) == ()


def test_detect_steps_returns_validated_steps_per_foot():
    sole, frames, fps, truth = walk(24.0)
    other = sole + np.array([-0.2, 0.6, 0.0])  # the other foot, half a stride behind
    steps = contacts.detect_steps({"foot.L": sole, "foot.R": other}, frames, fps)
    assert set(steps) == {"foot.L", "foot.R"}
    assert steps["foot.L"] == steps["foot.R"]
    _assert_found(steps["foot.L"], truth, 1)
    for foot_steps in steps.values():
        for before, after in zip(foot_steps, foot_steps[1:]):
            assert before.lift <= after.contact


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


def test_toe_lifted_needs_the_rise_to_last_and_move():
    fps, settings = 120.0, contacts.ContactSettings()
    tip = np.zeros(60)
    tip[20:] = 0.006 * np.arange(1, 41)  # leaves on frame 20, 6 mm a frame (0.72 m/s)
    speed = np.where(np.arange(60) >= 20, 0.72, 0.0)
    assert np.flatnonzero(contacts.toe_lifted(tip, speed, fps, settings))[0] == 21  # 12 mm up
    assert not contacts.toe_lifted(tip, np.zeros(60), fps, settings).any()  # risen, not moving
    bump = np.zeros(60)
    bump[30:33] = 0.02  # up 2 cm for three frames, and back
    assert not contacts.toe_lifted(bump, np.full(60, 1.0), fps, settings).any()


def test_segments_split_at_pose_jumps():
    sole = np.zeros((6, 2, 3))
    sole[3:] += 1.0  # a 1.7 m jump between frames 2 and 3
    assert contacts.continuous_segments(sole, 120.0, 15.0) == [slice(0, 3), slice(3, 6)]
