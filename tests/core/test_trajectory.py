"""Swing reshaping: raised only where the terrain is in the way, smoothly, never on plants."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from footfall.addon.core import trajectory
from terrains import HeightField, stairs


def _swing(frames=13, start_y=0.0, end_y=-0.6, start_z=0.0, end_z=0.32):
    """A toe and heel moving in a straight line, as a (N, 2, 3) sole, first and last planted."""
    t = np.linspace(0, 1, frames)
    heel = np.column_stack([np.zeros(frames), start_y + t * (end_y - start_y), start_z + t * (end_z - start_z)])
    toe = heel + [0.0, -0.2, 0.0]
    planted = np.zeros(frames, dtype=bool)
    planted[[0, -1]] = True
    return np.stack([heel, toe], axis=1), planted


def _lift(sole, planted, terrain, margin=0.0, substeps=4, radius=5.0, spacing=0.02):
    distance = trajectory.frames_to_plant(planted)
    needed = trajectory.required_raise(
        sole, ~planted, np.full(len(sole), margin), terrain, 1.0, 1.0, substeps, spacing
    )
    return needed, trajectory.swing_lift(needed, distance, radius)


def test_step_edge_in_the_way_raises_the_swing_and_clears_it():
    sole, planted = _swing()
    terrain = stairs(start=-0.25)  # both plants stand fully on a tread
    needed, lift = _lift(sole, planted, terrain)
    assert needed.max() > 0.05  # the straight line cuts through the first riser's edge
    raised = sole + lift[:, None, None] * np.array([0, 0, 1.0])
    again, _ = _lift(trajectory.densify_sole(raised), planted, terrain)
    assert again.max() < 1e-9
    assert lift[0] == 0 and lift[-1] == 0
    assert np.all(lift >= needed - 1e-12)


def test_edges_between_frames_are_caught_by_substeps():
    # A thin 5 cm wall the toe passes between two frames.
    wall = HeightField(lambda x, y: 0.05 if -0.33 < y < -0.31 else 0.0, lambda x, y: (0.0, 0.0))
    sole, planted = _swing(frames=7, end_z=0.0)
    coarse, _ = _lift(sole, planted, wall, substeps=1)
    fine, _ = _lift(sole, planted, wall, substeps=8)
    assert coarse.max() == 0.0 and fine.max() > 0.04


def test_free_swing_is_left_alone():
    sole, planted = _swing(end_z=0.0)
    sole[1:-1, :, 2] += 0.05
    flat = HeightField(lambda x, y: 0.0, lambda x, y: (0.0, 0.0))
    needed, lift = _lift(sole, planted, flat)
    assert not needed.any() and not lift.any()


@settings(max_examples=150, derandomize=True, deadline=None)
@given(
    needs=st.lists(st.floats(0.0, 0.3), min_size=3, max_size=40),
    radius=st.floats(1.0, 8.0),
    plants=st.lists(st.integers(0, 39), max_size=6),
)
def test_lift_covers_every_need_is_never_negative_and_zero_on_plants(needs, radius, plants):
    needed = np.array(needs)
    planted = np.zeros(len(needed), dtype=bool)
    planted[[p for p in plants if p < len(needed)]] = True
    needed[planted] = 0.0
    lift = trajectory.swing_lift(needed, trajectory.frames_to_plant(planted), radius)
    assert np.all(lift >= -1e-15)
    assert np.all(lift[planted] == 0.0)
    assert np.all(lift >= needed - 1e-12)


def test_speed_weight_blends_runs_towards_fk():
    fps = 24.0
    walk = np.column_stack([np.zeros(48), -1.2 / fps * np.arange(48), np.zeros(48)])
    run = np.column_stack([np.zeros(48), -5.0 / fps * np.arange(48), np.zeros(48)])
    assert np.allclose(trajectory.speed_weight(walk, fps, 2.0, 4.0, 0.5), 1.0)
    assert np.allclose(trajectory.speed_weight(run, fps, 2.0, 4.0, 0.5), 0.5)
    jog = walk * 2.5  # 3 m/s: in between
    assert np.all((trajectory.speed_weight(jog, fps, 2.0, 4.0, 0.5) > 0.5) & (trajectory.speed_weight(jog, fps, 2.0, 4.0, 0.5) < 1.0))


def test_pitch_follows_the_raised_path_and_is_level_where_not_raised():
    frames = 11
    ankle = np.column_stack([np.zeros(frames), -0.05 * np.arange(frames), np.full(frames, 0.1)])
    lift = np.concatenate([np.zeros(3), np.linspace(0.0, 0.1, 5)[1:], np.zeros(4)])
    pitch = trajectory.path_pitch(ankle, lift, np.radians(30))
    toe = np.array([0.0, -0.2, 0.0])  # ahead of the ankle, towards -Y
    tipped = pitch @ toe
    assert np.allclose(pitch[lift == 0], np.eye(3))
    rising = np.flatnonzero(lift > 0)[:3]
    assert np.all(tipped[rising, 2] > 0.0)  # toe comes up while the path climbs
    slope = np.degrees(np.arctan2(tipped[rising[1], 2], -tipped[rising[1], 1]))
    assert np.isclose(slope, np.degrees(np.arctan(0.025 / 0.05)), atol=0.5)
