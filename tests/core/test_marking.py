"""Marking steps on plain data: each annotation edit, and the problems the panel lists."""

import pytest

from footfall.addon.core import marking
from footfall.addon.core.errors import StepsError

StoredStep = marking.StoredStep


def _spans(steps):
    return sorted((s.foot, s.plant, s.lift, s.strike, s.roll) for s in steps)


def test_marking_a_plant_then_a_lift_makes_a_step():
    steps, active, _ = marking.plan_plant([], "foot.L", 10)
    assert active.is_open and _spans(steps) == [("foot.L", 10, 10, None, None)]
    steps, active, message = marking.plan_lift(steps, "foot.L", 24)
    assert _spans(steps) == [("foot.L", 10, 24, None, None)] and "closed" in message
    # A plant inside the step moves it; a lift after it moves the lift.
    steps, _, _ = marking.plan_plant(steps, "foot.L", 12)
    steps, _, message = marking.plan_lift(steps, "foot.L", 26)
    assert _spans(steps) == [("foot.L", 12, 26, None, None)] and "moved" in message
    with pytest.raises(StepsError, match="already plants at frame 12"):
        marking.plan_plant(steps, "foot.L", 12)
    with pytest.raises(StepsError, match="no plant before frame 5"):
        marking.plan_lift(steps, "foot.R", 5)


def test_a_strike_and_a_roll_go_to_the_step_they_belong_to():
    steps = [StoredStep("foot.L", 10, 24), StoredStep("foot.L", 34, 48)]
    steps, _, _ = marking.plan_strike(steps, "foot.L", 31)  # the next plant's heel strike
    steps, _, _ = marking.plan_roll(steps, "foot.L", 20)  # the heel-off of the step stood on
    assert _spans(steps) == [("foot.L", 10, 24, None, 20), ("foot.L", 34, 48, 31, None)]
    with pytest.raises(StepsError, match="still on the ground at frame 22"):
        marking.plan_strike(steps, "foot.L", 22)  # before the previous step's lift
    with pytest.raises(StepsError, match="stands on no step at frame 28"):
        marking.plan_roll(steps, "foot.L", 28)


def test_moving_a_plant_past_its_events_drops_them():
    steps = [StoredStep("foot.L", 10, 24, strike=8, roll=20)]
    steps, active, _ = marking.plan_plant(steps, "foot.L", 21)  # past the roll
    assert (active.strike, active.roll) == (8, None)


def test_steps_and_events_are_found_by_frame():
    steps = [StoredStep("foot.L", 10, 24, strike=8), StoredStep("foot.R", 22, 36, roll=30)]
    assert marking.step_at(steps, "foot.L", 9).plant == 10  # from the strike on
    with pytest.raises(StepsError, match="select the foot"):
        marking.step_at(steps, None, 23)
    assert marking.jump_target(steps, 10, 'NEXT', 'ANY') == 22
    assert marking.jump_target(steps, 36, 'PREVIOUS', 'ROLL') == 30
    with pytest.raises(StepsError, match="No strike after frame 10"):
        marking.jump_target(steps, 10, 'NEXT', 'STRIKE')


def test_each_problem_has_a_fix_that_repairs_it():
    steps = [
        StoredStep("foot.L", 5, 15, index=0),
        StoredStep("foot.L", 12, 20, index=1),  # overlaps the one before
        StoredStep("foot.L", 30, 25, index=2),  # lift before plant
        StoredStep("foot.L", 45, 60, index=3),  # past the last frame (49)
        StoredStep("foot.L", 40, 40, index=4),  # open
        StoredStep("foot.R", 10, 20, index=5, strike=12),  # strike after the plant
    ]
    problems = marking.step_problems(steps, ["foot.L", "foot.R"], (1, 49))
    assert sorted((p.kind, p.index) for p in problems) == [
        ("OPEN", 4), ("OUTSIDE", 3), ("OVERLAP", 0), ("REVERSED", 2), ("STRIKE_ORDER", 5),
    ]
    for kind, fix in (("OVERLAP", 'TRIM'), ("REVERSED", 'SWAP'), ("OUTSIDE", 'CLAMP'), ("OPEN", 'DELETE'),
                      ("STRIKE_ORDER", 'CLEAR_STRIKE')):
        problem = next(p for p in problems if p.kind == kind)
        assert fix in problem.fixes
        steps = marking.fixed(steps, problem.index, fix, (1, 49))
    assert _spans(steps) == [
        ("foot.L", 5, 12, None, None), ("foot.L", 12, 20, None, None), ("foot.L", 25, 30, None, None),
        ("foot.L", 45, 50, None, None), ("foot.R", 10, 20, None, None),
    ]
    assert marking.step_problems(steps, ["foot.L", "foot.R"], (1, 49)) == []


def test_merging_overlapping_steps_keeps_one_from_the_first_plant_to_the_last_lift():
    steps = [StoredStep("foot.L", 5, 15, index=0), StoredStep("foot.L", 12, 20, index=1, roll=18)]
    assert _spans(marking.fixed(steps, 0, 'MERGE', (1, 49))) == [("foot.L", 5, 20, None, 18)]
