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
        (json.dumps({"format": "footfall.steps", "version": 2, "feet": {"a": []}}), "version 2"),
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
