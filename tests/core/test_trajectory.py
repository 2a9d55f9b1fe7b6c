"""Swing planning: each swing raised where the terrain is in the way, smoothly, never on its
contact frames, and held back or let ahead in time where it must rise right after take-off or
come down right before landing, so the knee never turns faster than allowed."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from footfall.addon.core import pelvis, trajectory
from terrains import HeightField

THIGH, SHIN = 0.45, 0.43
UP = np.array([0.0, 0.0, 1.0])
FLAT = HeightField(lambda x, y: 0.0, lambda x, y: (0.0, 0.0), above=1.0)


def _swing(frames=16, contact=3, length=0.6, rise=0.0, height=0.05):
    """A heel, ball and toe moving along -Y from one step to the next ``rise`` higher, their
    first and last ``contact`` frames on the ground; the height eases from one step's to the
    next's (as the bake carries a swing), ``height`` above that in the middle of the swing.
    Returns the contact mask, the ankle (N, 3) and the sole (N, 3, 3)."""
    t = np.clip((np.arange(frames) - (contact - 1)) / (frames - 2 * contact + 1), 0.0, 1.0)
    lift = height * np.sin(np.pi * t)
    heel = np.column_stack([np.zeros(frames), -length * t, rise * t * t * (3 - 2 * t) + lift])
    sole = np.stack([heel, heel + [0.0, -0.1, 0.0], heel + [0.0, -0.2, 0.0]], axis=1)
    mask = np.zeros(frames, dtype=bool)
    mask[:contact] = mask[-contact:] = True
    return mask, heel + [0.0, 0.0, 0.08], sole


def _knee(ankle, rate_deg=8.0):
    """A hip 0.8 m above the ankle's path, a little ahead of it."""
    hip = ankle + [0.0, -0.1, 0.8]
    return trajectory.KneeModel(hip, THIGH, SHIN, 0.98 * (THIGH + SHIN), math.radians(rate_deg))


def _plan(mask, ankle, sole, terrain, substeps=4, radius=5.0, margin=0.0, rate_deg=8.0, speedup=2.0):
    margins = np.full(len(mask), margin)
    shapes = trajectory.swing_shapes(mask, sole, margins, terrain, substeps, radius)
    return shapes, trajectory.plan_swings(shapes, ankle, sole, margins, terrain, _knee(ankle, rate_deg), speedup)


def _placed(values, plan):
    return trajectory.resample(values, plan.progress) + plan.lift[:, None, None] * UP


def _riser(y, rise=0.16):
    """A riser at ``y``: ``rise`` higher past it (lower, for a negative rise)."""
    return HeightField(lambda x, yy: rise if yy < y else 0.0, lambda x, yy: (0.0, 0.0), above=1.0)


def test_a_free_swing_is_left_alone():
    mask, ankle, sole = _swing()
    shapes, plan = _plan(mask, ankle, sole, FLAT)
    assert not shapes.height.any()
    np.testing.assert_array_equal(plan.progress, np.arange(len(mask)))
    assert not plan.lift.any()


def test_a_step_edge_in_the_way_is_cleared_and_contact_frames_stay():
    mask, ankle, sole = _swing(rise=0.16)
    terrain = _riser(-0.35)  # midway: the straight line cuts through the riser's edge
    shapes, plan = _plan(mask, ankle, sole, terrain)
    assert shapes.height.max() > 0.05
    placed = _placed(sole, plan)
    again = trajectory.swing_shapes(mask, placed, np.zeros(len(mask)), terrain, 1, 5.0)
    assert again.height.max() < 1e-9  # nothing in the way on any frame any more
    assert np.all(plan.lift[mask] == 0) and np.all(plan.progress[mask] == np.flatnonzero(mask))


def test_edges_between_frames_are_caught_by_substeps():
    # A thin 5 cm wall the toe passes between two frames.
    wall = HeightField(lambda x, y: 0.05 if -0.33 < y < -0.31 else 0.0, lambda x, y: (0.0, 0.0), above=1.0)
    mask, _, sole = _swing(frames=9, contact=1, height=0.0)
    sole = sole[:, [0, 2]]  # heel and toe tip: both step over the wall between frames
    coarse = trajectory.swing_shapes(mask, sole, np.zeros(9), wall, 1, 3.0)
    fine = trajectory.swing_shapes(mask, sole, np.zeros(9), wall, 8, 3.0)
    assert coarse.height.max() == 0.0 and fine.height.max() > 0.04


def _knee_change(ankle, plan, rate_deg):
    knee = _knee(ankle, rate_deg)
    placed = trajectory.resample(ankle, plan.progress) + plan.lift[:, None] * UP
    # The hip as timed, not as warped: the body goes on while the foot is held back.
    bend = pelvis.bend_at_distance(np.linalg.norm(knee.hip - placed, axis=1), THIGH, SHIN)
    return np.degrees(np.abs(np.diff(bend)))


def test_take_off_at_a_riser_rises_first_with_the_foot_held_back():
    """The trailing toe meets the next riser on the first swing frame (the stairs walked a tread
    a step): the foot rises over a few frames with its forward progress held, then makes the
    time up; the landing frame and point are kept, and no frame is inside the riser."""
    mask, ankle, sole = _swing(frames=20, rise=0.16, height=0.02)
    terrain = _riser(-0.205)  # 5 mm ahead of the toe tip at take-off
    shapes, plan = _plan(mask, ankle, sole, terrain, rate_deg=10.0)
    take_off, landing = 2, len(mask) - 3
    held = np.flatnonzero(plan.progress[take_off + 1:landing] < take_off + 0.05) + take_off + 1
    assert held.size >= 2  # rising in place first
    assert np.all(np.diff(plan.lift[take_off:held[-1] + 1]) > 0)
    assert plan.progress[landing] == landing and plan.lift[landing] == 0.0
    assert np.all(np.diff(plan.progress) >= -1e-12)
    # Every frame clears the riser (the foot is held back where it would be inside).
    placed = _placed(sole, plan)
    ground = terrain.heights(placed.reshape(-1, 3), 1.0, 1.0).reshape(placed.shape[:2])
    assert (placed[..., 2] - ground).min() > -1e-9
    # Without holding back the raise would come in one frame; held, the knee keeps its pace.
    assert _knee_change(ankle, plan, 10.0).max() <= 10.0 * 1.05


def test_landing_next_to_a_riser_arrives_first_and_comes_down():
    """The heel passes over the riser edge just before landing on the upper tread: the foot gets
    there ahead of time and comes down, landing on its frame and spot."""
    mask, ankle, sole = _swing(frames=20, rise=-0.16, height=0.02)
    terrain = _riser(-0.595, rise=-0.16)  # a step down 5 mm behind the heel at landing
    shapes, plan = _plan(mask, ankle, sole, terrain, rate_deg=10.0)
    landing = len(mask) - 3
    ahead = np.flatnonzero(plan.progress[3:landing] > landing - 0.05) + 3
    assert ahead.size >= 2
    assert np.all(np.diff(plan.lift[ahead[0]:landing + 1]) < 0)
    placed = _placed(sole, plan)
    ground = terrain.heights(placed.reshape(-1, 3), 1.0, 1.0).reshape(placed.shape[:2])
    assert (placed[..., 2] - ground).min() > -1e-9
    assert _knee_change(ankle, plan, 10.0).max() <= 10.0 * 1.05


def test_a_swing_cut_by_the_clip_is_free_at_its_end():
    """A swing the clip ends in is raised over what it meets but not brought down to the
    ground on the last frame, and, having no landing to make on time, never hurries."""
    mask, ankle, sole = _swing(frames=16, rise=0.0, height=0.02)
    mask[-3:] = False
    terrain = _riser(-0.4, rise=0.1)
    shapes, plan = _plan(mask, ankle, sole, terrain)
    assert shapes.open_end[-1] and plan.lift[-1] > 0.09
    assert np.all(np.diff(plan.progress) <= 1.0 + 1e-9) and plan.progress[-1] <= len(mask) - 1


@settings(max_examples=120, derandomize=True, deadline=None)
@given(
    edge=st.floats(-0.58, -0.22),
    rise=st.floats(-0.25, 0.25),
    frames=st.integers(8, 40),
    radius=st.floats(1.0, 8.0),
    rate=st.floats(3.0, 15.0),
)
def test_a_planned_swing_is_in_order_on_time_and_never_inside(edge, rise, frames, radius, rate):
    """From a tread to the next one up or down, the riser anywhere between the two steps,
    however short the swing: frames in order, the contact frames as they were, and no swing
    frame inside the terrain."""
    mask, ankle, sole = _swing(frames=frames, rise=rise, height=0.03)
    terrain = _riser(edge, rise)
    shapes, plan = _plan(mask, ankle, sole, terrain, radius=radius, rate_deg=rate)
    assert np.all(np.diff(plan.progress) >= -1e-9)
    assert np.all(plan.progress[mask] == np.flatnonzero(mask)) and np.all(plan.lift[mask] == 0.0)
    assert np.all(plan.lift >= 0.0)
    swinging = ~mask
    placed = _placed(sole, plan)
    ground = terrain.heights(placed.reshape(-1, 3), 1.0, 1.0).reshape(placed.shape[:2])
    # The contact frames themselves may stand inside (the landing is the steps' business).
    assert (placed[swinging][..., 2] - ground[swinging]).min() > -1e-9


def test_speed_weight_blends_runs_towards_fk():
    fps = 24.0
    walk = np.column_stack([np.zeros(48), -1.2 / fps * np.arange(48), np.zeros(48)])
    run = np.column_stack([np.zeros(48), -5.0 / fps * np.arange(48), np.zeros(48)])
    assert np.allclose(trajectory.speed_weight(walk, fps, 2.0, 4.0, 0.5), 1.0)
    assert np.allclose(trajectory.speed_weight(run, fps, 2.0, 4.0, 0.5), 0.5)
    jog = walk * 2.5  # 3 m/s: in between
    assert np.all((trajectory.speed_weight(jog, fps, 2.0, 4.0, 0.5) > 0.5) & (trajectory.speed_weight(jog, fps, 2.0, 4.0, 0.5) < 1.0))


def test_a_swings_speedup_is_the_least_that_lands_it_on_time():
    # Against bisection on the time the pieces take: swings that keep their pace, swings sped
    # up between their pieces' own least times, swings no speed-up can land on time.
    rng = np.random.default_rng(4)
    pieces = rng.integers(1, 12, 300)
    owner = np.repeat(np.arange(len(pieces)), pieces)
    least = np.where(rng.random(len(owner)) < 0.6, 0.0, rng.uniform(0.0, 1.6, len(owner)))
    fixed = np.where(rng.random(len(pieces)) < 0.5, 0.0, rng.uniform(0.0, 3.0, len(pieces)))
    available = pieces.astype(float)
    most = np.where(rng.random(len(pieces)) < 0.2, 1.0, 2.5)

    def taken(speedup):
        times = np.maximum(1.0 / speedup[owner], least)
        return fixed + np.bincount(owner, weights=times, minlength=len(pieces))

    low, high = np.ones(len(pieces)), most.copy()
    for _ in range(60):
        middle = 0.5 * (low + high)
        late = taken(middle) > available
        low, high = np.where(late, middle, low), np.where(late, high, middle)
    shuffled = rng.permutation(len(owner))  # pieces come grouped by swing, in any order within it
    order = np.lexsort((shuffled, owner))
    found = trajectory._speedup(least[order], owner[order], fixed, available, most)
    np.testing.assert_allclose(found, high, rtol=0, atol=1e-9)
    sped, squeezed = (found > 1.0 + 1e-9) & (found < most - 1e-9), found >= most - 1e-9
    assert sped.sum() > 30 and (squeezed & (taken(most) > available + 1e-9)).sum() > 10
    assert np.all(taken(found)[~squeezed] <= available[~squeezed] + 1e-9)
