"""The CMU capture clips, each with the whole heel-toe cycle read by hand (steps/), baked over
stairs laid under its path (a 0.15 m riser between each plant and the next) and measured by
the scenes' own measurement (no Footfall code), against the capture limits
(``measurement.CAPTURE_LIMITS``): the sole within 15 mm flat and the ball within 15 mm
through the roll, sliding at most 2 mm a frame, the pitch in the roll within 10 degrees of
FK's, nothing more than 10 mm inside, no pops, no flips. The run, faster than Run Speed, is
blended towards FK by design and held to the swing, knee and flip limits alone."""

import pytest

from harness import blender_env

blender_env.load_sample_scenes()
from sample_scenes import bakes, measurement  # noqa: E402

MOCAP = blender_env.ROOT / "tests" / "data" / "mocap"
CLIPS = sorted(path.name for path in MOCAP.glob("*.bvh"))


@pytest.mark.parametrize("name", CLIPS)
def test_capture_clip_over_stairs_is_within_the_capture_limits(footfall, name):
    measured = bakes.bake_capture(footfall, MOCAP / name)
    assert measured is not None, f"{name} has no steps in {MOCAP / 'steps'}"
    numbers = measured["numbers"]
    summary = ", ".join(f"{key} {numbers[key]:.4g}" for key in measurement.CAPTURE_LIMITS)
    print(f"{measured['label']}: {summary}")
    assert measurement.over_limits(numbers, "mocap", measured["running"]) == [], summary
