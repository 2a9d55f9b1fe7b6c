"""Placing a plant on analytic terrains: sole on the surface, tilted within the limit."""

import numpy as np
import pytest

from footfall.addon.core import placement
from footfall.addon.core.solve import BakeSettings
from footfall.addon.core.steps import Step
from terrains import HeightField


ANKLE = np.array([0.1, 0.0, 0.08])
# Heel under the ankle, ball 14 cm and toe tip 20 cm ahead (towards -Y), on the floor z=0.
SOLE = np.array([[0.1, 0.0, 0.0], [0.1, -0.14, 0.0], [0.1, -0.20, 0.0]])
SETTINGS = BakeSettings()


def _place(terrain, origin_lift=0.0):
    """One plant through the batched placement: the anchor, or None where nothing is under it."""
    placed, lifts, tilts = placement.place_plants(
        ANKLE[None], SOLE[None], terrain, np.array([origin_lift]), SETTINGS
    )
    if not placed[0]:
        return None
    return placement.Anchor(Step(1, 10), 0, ANKLE + lifts[0] * placement.UP, tilts[0], float(lifts[0]))


def _placed_sole(anchor):
    return anchor.ankle + (SOLE - ANKLE) @ anchor.rotation.T


def test_slope_sole_lies_on_the_plane_tilted_to_its_normal():
    slope = np.tan(np.radians(12))
    terrain = HeightField(lambda x, y: 0.3 - slope * y, lambda x, y: (0.0, -slope))
    anchor = _place(terrain)
    sole = _placed_sole(anchor)
    heights = sole[:, 2] - (0.3 - slope * sole[:, 1])
    assert np.abs(heights).max() < 1e-9  # every sole point on the plane
    assert heights.min() > -1e-9
    pitch = np.degrees(np.arctan2(sole[2, 2] - sole[0, 2], -(sole[2, 1] - sole[0, 1])))
    assert pitch == pytest.approx(12.0, abs=0.01)


def test_tilt_is_limited():
    slope = np.tan(np.radians(50))
    terrain = HeightField(lambda x, y: -slope * y, lambda x, y: (0.0, -slope))
    anchor = _place(terrain)
    angle = np.degrees(np.arccos(np.clip(anchor.rotation[2, 2], -1, 1)))
    assert angle == pytest.approx(np.degrees(SETTINGS.tilt_limit), abs=1e-6)
    assert (_placed_sole(anchor)[:, 2] - (-slope * _placed_sole(anchor)[:, 1])).min() > -1e-9


def test_step_edge_lifts_foot_onto_the_higher_tread_without_penetration():
    # The toe reaches over a 16 cm riser at y = -0.17: the toe tip stands on the upper tread.
    terrain = HeightField(lambda x, y: 0.16 if y < -0.17 else 0.0, lambda x, y: (0.0, 0.0))
    anchor = _place(terrain)
    assert anchor.lift == pytest.approx(0.16)
    assert np.allclose(anchor.rotation, np.eye(3))


def test_foot_over_a_hole_is_not_placed():
    terrain = HeightField(lambda x, y: 0.0, lambda x, y: (0.0, 0.0), defined=lambda x, y: False)
    assert _place(terrain) is None


def test_ground_above_the_trace_window_is_found_from_the_last_known_height():
    terrain = HeightField(lambda x, y: 1.28, lambda x, y: (0.0, 0.0))
    assert _place(terrain) is None
    anchor = _place(terrain, 0.96)
    assert anchor.lift == pytest.approx(1.28)


def test_targets_ease_in_and_out_and_hold_still_while_planted():
    frames = np.arange(1, 41)
    # An FK foot sliding 2 mm a frame along X while planted on frames 10-19.
    ankle = np.column_stack([0.002 * frames, np.zeros(40), np.full(40, 0.08)])
    rotation = np.tile(np.eye(3), (40, 1, 1))
    anchor = placement.Anchor(Step(10, 20), 14, ankle[14] + [0, 0, 0.16], np.eye(3), 0.16)
    targets = placement.foot_targets(frames, ankle, rotation, [anchor], [], blend_frames=3)
    target = ankle + targets.offset[:, None] * placement.UP + targets.correction
    planted = (frames >= 10) & (frames < 20)
    assert np.allclose(target[planted], anchor.ankle)
    assert np.allclose(targets.rotation[planted], np.eye(3))
    # Far from the plant the foot is back on its own (carried) path.
    assert np.allclose(targets.correction[:5], 0.0) and np.allclose(targets.correction[-10:], 0.0)
    # No jumps: the 10 mm slide correction at each end of the plant is spread over the blend
    # frames, at most smoothstep's steepest slope (1.5 / (blend + 1)) of it per frame.
    slide = 0.010
    assert np.abs(np.diff(target[:, 0])).max() <= 0.002 + slide * 1.5 / 4 + 1e-12


def test_batched_plants_climb_like_plant_by_plant_tracing():
    """Plants traced all at once, round by round, find what tracing them one by one finds:
    each starts from the height its predecessor stands at, so a 1.6 m climb in 0.3 m steps
    is followed although each trace looks only 0.6 m up."""
    from footfall.addon.core import solve

    rise, run = 0.3, 0.6
    terrain = HeightField(lambda x, y: rise * max(0, np.floor(-y / run) + 1), lambda x, y: (0.0, 0.0))
    frames = np.arange(1, 200)
    plants = [(12 * k + 1, 12 * k + 8) for k in range(10)]
    # FK foot on the flat floor, planted at y = -(k + 0.5) * run (mid-tread).
    ankle = np.zeros((len(frames), 3))
    ankle[:, 2] = 0.08
    for k, (plant, lift) in enumerate(plants):
        ankle[plant - 1:, 1] = -(k + 0.25) * run
    sole = np.stack([ankle - [0, 0, 0.08], ankle + [0, -0.14, -0.08], ankle + [0, -0.2, -0.08]], axis=1)
    legs_fk = {"foot.L": {"ankle": ankle, "sole": sole}}
    steps = {"foot.L": tuple(Step(p, l) for p, l in plants)}
    anchors, unsupported = solve.place_all_plants(frames, legs_fk, steps, terrain, SETTINGS)
    assert not unsupported["foot.L"]
    expected = [rise * (k + 1) for k in range(len(plants))]
    assert np.allclose([a.lift for a in anchors["foot.L"]], expected)
