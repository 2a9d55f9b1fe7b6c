"""Steps JSON and validation: every malformed input is refused with a message that says why."""

import json

import numpy as np
import pytest

from footfall.addon.core import steps
from footfall.addon.core.errors import StepsError


def _document(feet, **extra):
    return json.dumps({"format": "footfall.steps", "version": 1, "feet": feet, **extra})


def test_round_trip_sorts_steps():
    parsed = steps.from_json_text(_document({"foot.L": [{"plant": 30, "lift": 40}, {"plant": 1, "lift": 12}]}))
    assert parsed["foot.L"] == (steps.Step(1, 12), steps.Step(30, 40))
    again = steps.from_json_text(json.dumps(steps.to_json_dict(parsed)))
    assert again == parsed


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "not valid JSON"),
        ('{"format": "footfall.steps", "version": 1, "feet": {"foot.L": [{"plant": 1', "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        (json.dumps({"format": "other", "version": 1, "feet": {}}), "format 'other'"),
        (json.dumps({"format": "footfall.steps", "version": 3, "feet": {"a": []}}), "version 3"),
        (_document({}), "has no steps"),
        (_document({"foot.L": {"plant": 1}}), "must be a list"),
        (_document({"foot.L": [{"plant": "1", "lift": 5}]}), "integer frame"),
        (_document({"foot.L": [{"plant": 1.5, "lift": 5}]}), "integer frame"),
        (_document({"foot.L": [{"plant": True, "lift": 5}]}), "integer frame"),
        (_document({"foot.L": [{"plant": 10, "lift": 5}]}), "must come after plant"),
        (_document({"foot.L": [{"plant": 10, "lift": 10}]}), "must come after plant"),
        (_document({"foot.L": [{"plant": 1, "lift": 10}, {"plant": 5, "lift": 20}]}), "overlap"),
    ],
    ids=["empty", "truncated", "not-object", "other-format", "other-version", "no-feet",
         "not-list", "string-frame", "float-frame", "bool-frame", "reversed", "zero-length", "overlap"],
)
def test_malformed_documents_are_refused_with_reason(text, message):
    with pytest.raises(StepsError, match=message):
        steps.from_json_text(text, source="test.json")


def test_huge_document_refused_before_parsing():
    with pytest.raises(StepsError, match="larger than"):
        steps.from_json_text(" " * (steps.MAX_FILE_BYTES + 1))


def test_steps_outside_frame_range_refused():
    parsed = steps.from_pairs({"foot.L": [(5, 20)]})
    steps.validate(parsed, (1, 19))
    with pytest.raises(StepsError, match="outside the animation"):
        steps.validate(parsed, (1, 18))
    with pytest.raises(StepsError, match="outside the animation"):
        steps.validate(parsed, (6, 40))


def test_planted_mask_is_half_open():
    mask = steps.planted_mask((steps.Step(3, 6), steps.Step(8, 9)), np.arange(1, 11))
    assert mask.tolist() == [False, False, True, True, True, False, False, True, False, False]


def _document_v2(feet):
    return json.dumps({"format": "footfall.steps", "version": 2, "feet": feet})


def test_heel_toe_cycle_round_trips_as_version_2():
    text = _document_v2({"foot.L": [{"strike": 10, "plant": 12, "roll": 26, "lift": 30},
                                    {"plant": 40, "lift": 52}]})
    parsed = steps.from_json_text(text)
    assert parsed["foot.L"] == (steps.Step(12, 30, strike=10, roll=26), steps.Step(40, 52))
    document = steps.to_json_dict(parsed)
    assert document["version"] == 2
    assert document["feet"]["foot.L"][0] == {"strike": 10, "plant": 12, "roll": 26, "lift": 30}
    assert document["feet"]["foot.L"][1] == {"plant": 40, "lift": 52}
    assert steps.from_json_text(json.dumps(document)) == parsed


def test_steps_without_the_cycle_are_written_as_version_1():
    """A Footfall that reads only version 1 keeps reading files that need nothing newer."""
    document = steps.to_json_dict(steps.from_pairs({"foot.L": [(1, 12)]}))
    assert document["version"] == 1 and document["feet"]["foot.L"] == [{"plant": 1, "lift": 12}]


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"strike": 13, "plant": 12, "lift": 30}, "'foot.L' at frame 12: strike \\(13\\) must not come after plant"),
        ({"plant": 12, "roll": 11, "lift": 30}, "'foot.L' at frame 12: roll \\(11\\) must lie between"),
        ({"plant": 12, "roll": 31, "lift": 30}, "roll \\(31\\) must lie between plant \\(12\\) and lift \\(30\\)"),
        ({"strike": "10", "plant": 12, "lift": 30}, "integer frame"),
        ({"strike": None, "plant": 12, "lift": 30}, "integer frame"),
        ({"plant": 12, "roll": 20.0, "lift": 30}, "integer frame"),
        ({"plant": 12, "lift": 30, "heel": 3}, "keys this version does not know: heel"),
    ],
    ids=["strike-after-plant", "roll-before-plant", "roll-after-lift", "string-strike", "null-strike",
         "float-roll", "unknown-key"],
)
def test_heel_toe_cycle_out_of_order_or_mistyped_is_refused(entry, message):
    with pytest.raises(StepsError, match=message):
        steps.from_json_text(_document_v2({"foot.L": [entry]}), source="test.json")


def test_version_1_refuses_the_cycle_keys():
    with pytest.raises(StepsError, match="strike.*need version 2"):
        steps.from_json_text(_document({"foot.L": [{"strike": 10, "plant": 12, "lift": 30}]}))


def test_strike_must_come_at_or_after_the_previous_lift():
    steps.from_steps({"foot.L": [steps.Step(1, 10), steps.Step(12, 20, strike=10)]})
    with pytest.raises(StepsError, match="overlap: 1-10 and 9-20"):
        steps.from_steps({"foot.L": [steps.Step(1, 10), steps.Step(12, 20, strike=9)]})


def test_contact_phases_follow_the_cycle():
    frames = np.arange(0, 14)
    foot = (steps.Step(3, 9, strike=1, roll=6), steps.Step(11, 13))
    phases = steps.contact_phases(foot, frames)
    S, T, F, R = steps.SWING, steps.STRIKE, steps.FLAT, steps.ROLL
    assert phases.tolist() == [S, T, T, F, F, F, R, R, R, S, S, F, F, S]
    assert steps.planted_mask(foot, frames).tolist() == [p in (F, R) for p in phases]
    assert steps.contact_mask(foot, frames).tolist() == [p != S for p in phases]


@pytest.mark.parametrize(("events", "problem"), [
    ({"plant": 12, "lift": 30}, None),
    ({"strike": 12, "plant": 12, "roll": 30, "lift": 30}, None),  # events may share a frame
    ({"plant": 12, "lift": 12}, steps.REVERSED),
    ({"plant": 12, "lift": 5}, steps.REVERSED),
    ({"strike": 13, "plant": 12, "lift": 30}, steps.STRIKE_ORDER),
    ({"plant": 12, "roll": 11, "lift": 30}, steps.ROLL_ORDER),
])
def test_a_step_out_of_order_breaks_one_rule(events, problem):
    # Any record with the four events: a Step, or a stored step before it is validated.
    record = type("Record", (), {"strike": None, "roll": None, **events})()
    assert steps.order_problem(record) == problem


def test_outside_and_overlapping_count_the_contact_from_the_strike():
    Step = steps.Step
    struck = Step(12, 30, strike=9)
    assert steps.outside(struck, (10, 100)) and not steps.outside(struck, (9, 100))
    assert steps.outside(Step(12, 30), (1, 28)) and not steps.outside(Step(12, 30), (1, 29))
    assert steps.overlaps(Step(1, 10), Step(12, 20, strike=9))
    assert not steps.overlaps(Step(1, 10), Step(12, 20, strike=10))
