"""Placing a plant on analytic terrains: sole on the surface, tilted within the limit."""

import numpy as np
import pytest

from footfall.addon.core import footprint, placement, rotations, solve
from footfall.addon.core.clip import BakeSettings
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


# A foot whose bone frames are the world's at rest (head at the origin): heel 5 cm behind the
# ankle, toe joint 14 cm ahead and 2.5 cm up, toe tip 20 cm ahead, 9 cm wide, ankle 8 cm up;
# the ball and tip rows on the toe.
HALF = 0.045
HEEL_LOCAL = [(x, 0.05, -0.08) for x in (-HALF, 0.0, HALF)]
TOE_REST = np.eye(4)
TOE_REST[:3, 3] = (0.0, -0.14, -0.055)
TOE_LOCAL = [(x, y, -0.025) for y in (0.0, -0.06) for x in (-HALF, 0.0, HALF)]
GEOMETRY = footprint.FootGeometry(
    np.array(HEEL_LOCAL + TOE_LOCAL), np.array([False] * 3 + [True] * 6), TOE_REST
)


def _pitch(angle):
    """Rotations about +X: positive lifts the toe (the foot faces -Y)."""
    return rotations.axis_angle_matrix(np.array([1.0, 0.0, 0.0]), -np.asarray(angle, dtype=float))


def _cycle_fk(frames, strike, plant, roll, lift, heel_x=0.0, slide=0.0):
    """An FK foot through one heel-toe cycle on the floor z = 0: turned down about the heel
    from 20 deg toe-up (strike to plant), flat, turned about the toe joint up to 40 deg heel-up
    with the toes flat on the floor (roll to lift), then swinging up and ahead (back, before
    the strike). ``slide`` moves it along X by that much a frame (a sliding foot)."""
    count = len(frames)
    ankle = np.zeros((count, 3))
    foot = np.tile(np.eye(3), (count, 1, 1))
    toe = np.tile(np.eye(3), (count, 1, 1))
    rest_ankle = np.array([heel_x, 0.05, 0.08])
    for index, frame in enumerate(frames):
        # In the swing, the pose of the contact's first (last) frame moved back (ahead) and up.
        away = strike - frame if frame < strike else max(frame - lift + 1, 0)
        frame = min(max(frame, strike), lift - 1)
        if frame < plant:
            angle = np.radians(20.0) * (plant - frame) / (plant - strike)
            turn, pivot = _pitch(angle), rest_ankle + HEEL_LOCAL[1]
        elif frame < roll:
            turn, pivot = np.eye(3), rest_ankle
        else:
            angle = -np.radians(40.0) * (frame - roll + 1) / (lift - roll)
            turn, pivot = _pitch(angle), rest_ankle + TOE_REST[:3, 3]
        ankle[index] = pivot + turn @ (rest_ankle - pivot) + away * np.array([0.0, 0.02 if frame == strike else -0.02, 0.01])
        foot[index] = turn
        toe[index] = turn if frame < roll else np.eye(3)
    ankle[:, 0] += slide * np.arange(count)
    path = placement.FootPath(ankle, foot, toe)
    return path


def _targets(path, frames, anchors, blend=3.0):
    return placement.foot_targets(frames, path, GEOMETRY, anchors, [], blend_frames=blend)


def _placed(path, targets):
    """The targets as a footprint (N, 9, 3): the ankle carried by the correction, the foot and
    toe turned."""
    ankle = path.ankle + targets.correction
    foot = targets.rotation @ path.foot
    return GEOMETRY.sole(ankle, foot, foot @ targets.toe), ankle


CYCLE = Step(10, 30, strike=7, roll=22)


def _flat_anchor(path, frames, step=CYCLE, tilt=np.eye(3), lift=0.0):
    reference = step.plant + 2 - int(frames[0])
    return placement.Anchor(step, reference, path.ankle[reference] + lift * placement.UP, tilt, lift)


def test_the_cycle_on_flat_ground_is_the_animation():
    """A foot that strikes, stands and rolls as a foot does, on its own floor, is left as
    animated: heel, sole and ball are already where the anchor holds them."""
    frames = np.arange(1, 41)
    path = _cycle_fk(frames, CYCLE.strike, CYCLE.plant, CYCLE.roll, CYCLE.lift)
    targets = _targets(path, frames, [_flat_anchor(path, frames)])
    placed, ankle = _placed(path, targets)
    animated = GEOMETRY.sole(path.ankle, path.foot, path.toe)
    np.testing.assert_allclose(ankle, path.ankle, atol=1e-9)
    np.testing.assert_allclose(placed, animated, atol=1e-9)


def test_sliding_capture_is_pinned_at_the_heel_the_sole_and_the_ball():
    """Capture that slides 2 mm a frame: the heel stays put from strike to plant, the whole
    footprint from plant to roll, the toes (ball and tip rows) from roll to lift, on the floor;
    outside the contact the correction eases back out without a jump."""
    frames = np.arange(1, 41)
    path = _cycle_fk(frames, CYCLE.strike, CYCLE.plant, CYCLE.roll, CYCLE.lift, slide=0.002)
    targets = _targets(path, frames, [_flat_anchor(path, frames)])
    placed, ankle = _placed(path, targets)
    at = {frame: index for index, frame in enumerate(frames)}
    strike = [at[f] for f in range(CYCLE.strike, CYCLE.plant + 1)]
    flat = [at[f] for f in range(CYCLE.plant, CYCLE.roll)]
    roll = [at[f] for f in range(CYCLE.roll - 1, CYCLE.lift)]
    assert np.ptp(placed[strike, footprint.HEEL], axis=0).max() < 1e-9
    assert np.ptp(placed[flat], axis=0).max() < 1e-9
    assert np.ptp(placed[roll, 3:], axis=0).max() < 1e-9  # the toes neither sink nor creep
    np.testing.assert_allclose(placed[roll][:, 3:, 2], 0.0, atol=1e-9)
    # The foot turns as animated: its pitch in the roll is the FK foot's.
    np.testing.assert_allclose(
        (targets.rotation @ path.foot)[roll], path.foot[roll], atol=1e-9
    )
    # Far from the step the foot is back on its own path; the eases have no jump.
    assert np.allclose(targets.correction[:2], 0.0) and np.allclose(targets.correction[-5:], 0.0)
    assert np.abs(np.diff(ankle, axis=0)).max() < 0.05


def test_the_cycle_on_a_slope_turns_in_the_slope_and_keeps_its_pivots():
    """On a 12 deg slope the anchor tilts the foot: it still turns by the animation's pitch,
    now relative to the slope, about the heel and the toe joint of the tilted footprint, and
    the toes rest on the slope while rolling."""
    slope = np.radians(12.0)
    tilt = rotations.axis_angle_matrix(np.array([1.0, 0.0, 0.0]), -slope)  # uphill towards -Y
    frames = np.arange(1, 41)
    path = _cycle_fk(frames, CYCLE.strike, CYCLE.plant, CYCLE.roll, CYCLE.lift)
    anchor = _flat_anchor(path, frames, tilt=tilt, lift=0.1)
    placed, ankle = _placed(path, _targets(path, frames, [anchor]))
    at = {frame: index for index, frame in enumerate(frames)}
    held = placed[at[CYCLE.plant]]
    normal = tilt @ placement.UP
    heights = (placed - held[footprint.HEEL]) @ normal  # over the tilted plane of the flat foot
    flat = [at[f] for f in range(CYCLE.plant, CYCLE.roll)]
    roll = [at[f] for f in range(CYCLE.roll, CYCLE.lift)]
    strike = [at[f] for f in range(CYCLE.strike, CYCLE.plant)]
    np.testing.assert_allclose(heights[flat], 0.0, atol=1e-9)
    np.testing.assert_allclose(heights[roll][:, 3:], 0.0, atol=1e-9)  # toes on the slope
    assert np.ptp(placed[roll, 3:], axis=0).max() < 1e-9
    assert np.ptp(placed[strike, footprint.HEEL], axis=0).max() < 1e-9
    # Rolling, the heel rises off the slope as far as the animation's heel rises off its floor.
    animated = GEOMETRY.sole(path.ankle, path.foot, path.toe)
    np.testing.assert_allclose(heights[roll][:, footprint.HEEL], animated[roll][:, footprint.HEEL, 2], atol=1e-9)
    assert np.all(heights[roll][:, footprint.HEEL] > 0) and np.all(heights[strike][:, footprint.TIP] > 0)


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
    foot = np.tile(np.eye(3), (len(frames), 1, 1))
    path = placement.FootPath(ankle, foot, foot)
    legs_fk = {"foot.L": solve.LegFK(ankle, ankle, ankle, path, GEOMETRY.sole(ankle, foot, foot), GEOMETRY)}
    steps = {"foot.L": tuple(Step(p, l) for p, l in plants)}
    anchors, unsupported = solve.place_all_plants(frames, legs_fk, steps, terrain, SETTINGS)
    assert not unsupported["foot.L"]
    expected = [rise * (k + 1) for k in range(len(plants))]
    assert np.allclose([a.lift for a in anchors["foot.L"]], expected)


def test_a_fast_leg_keeps_fk_only_where_that_leaves_the_ankle_within_the_hidden_error():
    frames = 96
    target = np.zeros((frames, 3))
    fk_ankle = np.zeros((frames, 3))
    fk_ankle[40:50, 2] = -0.15  # FK's foot a tread deep for ten frames, on the animated floor elsewhere
    ik = solve._FootIK(target, np.broadcast_to(np.eye(3), (frames, 3, 3)), None, np.full(frames, 0.5))
    support, speed = np.ones(frames), np.full(frames, 0.5)
    blended = solve._blend_within_hidden_error(ik, fk_ankle, support, speed, fps=24).weight
    off_by = (1.0 - blended) * np.abs(fk_ankle[:, 2])
    assert off_by.max() <= solve._HIDDEN_CONTACT_ERROR + 1e-12
    assert np.all(blended[:30] == 0.5) and np.all(blended[60:] == 0.5)  # the run's own blend
    assert np.abs(np.diff(blended)).max() < 0.25  # eased in and out, not switched
    no_terrain = solve._blend_within_hidden_error(ik, fk_ankle, np.zeros(frames), speed, fps=24).weight
    assert np.all(no_terrain == 0.0)


def _over_a_nosing(edge_y, ahead_lower, drop=0.17):
    """The cycle over a nosing at ``y = edge_y`` (the foot faces -Y), the tread beyond it
    ``drop`` lower ahead (``ahead_lower``: going down) or behind (going up): the edges
    ``edge_pivots`` finds, and the foot placed with them, ``(placed (N, 9, 3), the sole's point
    on the edge on the plant's flat frames carried with the foot bone (N, 3), frame indices,
    terrain)``."""
    lower = (lambda y: y < edge_y) if ahead_lower else (lambda y: y > edge_y)
    terrain = HeightField(lambda x, y: -drop if lower(y) else 0.0, lambda x, y: (0.0, 0.0))
    frames = np.arange(1, 41)
    path = _cycle_fk(frames, CYCLE.strike, CYCLE.plant, CYCLE.roll, CYCLE.lift)
    anchor = _flat_anchor(path, frames)
    foot = path.foot[anchor.reference][None]
    sole = GEOMETRY.sole(anchor.ankle[None], foot, path.toe[anchor.reference][None])
    strikes, rolls = placement.edge_pivots(
        anchor.ankle[None], sole, terrain, np.zeros(1), np.zeros(1), np.eye(3)[None],
        GEOMETRY.toe_joint(anchor.ankle[None], foot),
    )
    anchor = placement.Anchor(anchor.step, anchor.reference, anchor.ankle, anchor.rotation, anchor.lift,
                              strike_edge=strikes[0], roll_edge=rolls[0])
    targets = _targets(path, frames, [anchor])
    placed, ankle = _placed(path, targets)
    foot = targets.rotation @ path.foot
    flat = anchor.reference
    heel, ball = placed[flat, footprint.HEEL], placed[flat, footprint.BALL]
    point = heel + (heel[1] - edge_y) / (heel[1] - ball[1]) * (ball - heel)
    local = foot[flat].T @ (point - ankle[flat])
    on_edge = ankle + np.einsum("nij,j->ni", foot, local)
    at = {frame: index for index, frame in enumerate(frames)}
    return anchor, placed, on_edge, at, terrain


def _inside(placed, terrain):
    """The deepest point of the dense footprints ``placed`` below ``terrain`` (metres, > 0)."""
    dense = footprint.densify(placed)
    ground = np.array([[terrain.height(x, y) for x, y, _ in frame] for frame in dense])
    return -(dense[..., 2] - ground).min()


def test_a_ball_over_a_nosing_turns_about_the_edge_and_the_sole_stays_on_it():
    """Going down stairs the ball hangs over the nosing: through the roll the foot turns about
    the sole's point on the edge, which stays put, rather than about its ball in the air, and
    nothing goes into the step."""
    edge_y = -0.04  # the toe joint 5 cm past the nosing, the heel 14 cm behind it
    anchor, placed, on_edge, at, terrain = _over_a_nosing(edge_y, ahead_lower=True)
    assert anchor.strike_edge is None and anchor.roll_edge is not None  # the heel stands
    roll = [at[f] for f in range(CYCLE.roll - 1, CYCLE.lift)]
    assert np.ptp(on_edge[roll], axis=0).max() < 1e-5  # (the edge is found to 0.02 mm)
    np.testing.assert_allclose(on_edge[roll][:, 1:], [[edge_y, 0.0]] * len(roll), atol=1e-5)
    assert placed[roll[-1], footprint.HEEL, 2] > 0.05  # the heel rises: the foot tips over the edge
    assert _inside(placed, terrain) < 1e-9


def test_a_ball_over_a_low_edge_rolls_onto_its_toes_beyond_it_and_none_goes_in():
    """Off a box 3 cm high the roll brings the toes down to the floor beyond: the foot turns
    about the edge until the toes touch (their joint sits above the sole, so they go down
    further than the sole's own point under it would), and about the toes from then on. The
    hold passes on a frame: the edge holds up to it, the toes from it on."""
    edge_y = -0.04
    anchor, placed, on_edge, at, terrain = _over_a_nosing(edge_y, ahead_lower=True, drop=0.03)
    assert anchor.roll_edge is not None and anchor.roll_edge.onwards
    assert _inside(placed, terrain) < 1e-9
    roll = np.array([at[f] for f in range(CYCLE.roll - 1, CYCLE.lift)])
    toes = placed[roll][:, footprint.BALL:]  # the ball and tip rows, on the toe bone
    landed = np.flatnonzero(np.abs(toes[:, :, 2] + 0.03).max(axis=1) < 1e-9)
    assert 1 < landed[0] < len(roll) - 2, landed  # the toes land within the roll
    assert np.array_equal(landed, np.arange(landed[0], len(roll)))  # and stay down
    # The edge holds until the toes are down, the toes from then on.
    before, after = roll[: landed[0] + 1], roll[landed[0]:]
    assert np.ptp(on_edge[before], axis=0).max() < 1e-5
    assert np.ptp(placed[after][:, footprint.BALL:], axis=0).max() < 1e-9


def test_a_heel_over_a_nosing_strikes_about_the_edge_and_the_sole_stays_on_it():
    """Going up stairs the heel hangs back over the nosing: through the strike the foot turns
    down about the sole's point on the edge, which stays put, and nothing goes into the step."""
    edge_y = 0.05  # the heel 5 cm behind the nosing, the rest of the foot on the tread
    anchor, placed, on_edge, at, terrain = _over_a_nosing(edge_y, ahead_lower=False)
    assert anchor.strike_edge is not None and anchor.roll_edge is None
    strike = [at[f] for f in range(CYCLE.strike, CYCLE.plant + 1)]
    assert np.ptp(on_edge[strike], axis=0).max() < 1e-5
    np.testing.assert_allclose(on_edge[strike][:, 1:], [[edge_y, 0.0]] * len(strike), atol=1e-5)
    assert placed[strike[0], footprint.BALL, 2] > 0.02  # the toe comes down onto the tread
    assert _inside(placed, terrain) < 1e-9


def test_a_strike_on_the_toe_tip_alone_keeps_the_foot_flat_on_it():
    """A long stride up lands with only the toe tip on the next tread, heel and ball over the
    nosing: the foot keeps its flat pitch through the strike (turned heel-first about the toes,
    the heel would swing down past the edge) and stands still on its tip."""
    anchor, placed, _, at, terrain = _over_a_nosing(-0.12, ahead_lower=False)  # the tip 3 cm on
    assert anchor.strike_edge is not None and anchor.strike_edge.on_toes
    strike = [at[f] for f in range(CYCLE.strike, CYCLE.plant + 1)]
    assert np.ptp(placed[strike], axis=0).max() < 1e-9
    assert _inside(placed, terrain) < 1e-9
