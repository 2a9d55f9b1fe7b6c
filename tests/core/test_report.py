"""The per-file report's schema: the same keys for a bake and for a saved file, thresholds
beside their counts, JSON-ready numbers."""

import json
import math

import numpy as np
import pytest

from footfall.addon.core import quality, report


def _numbers(**pelvis):
    leg = {
        "planted_frames": 12,
        "unsupported_steps": [],
        "unreachable_frames": 3,
        "unreachable": [[7, 1.5], [8, 2.0], [9, 0.4]],
        "swing_penetration_frames": 0,
        "swing_penetration_mm_max": 0.0,
        "swing_lift_mm_max": 4.0,
        "landing_error_mm_max": 1.5,
        "knee_flip_frames": 0,
    }
    return {
        "armature": "Walker",
        "frames": [1, 49],
        "legs": {"foot.L": dict(leg), "foot.R": dict(leg)},
        "pelvis": {"drop_max_m": 0.0, "body_offset_min_m": -0.0, "lift_min_m": -0.0, **pelvis},
        "timings_s": {"sample_fk": 0.01},
    }


def test_bake_and_file_reports_have_the_same_keys_in_the_same_order():
    bake = report.file_report(_numbers(), measured="bake", ik_tolerance=1e-4, rigify=False)
    saved = report.file_report(_numbers(), measured="file", ik_tolerance=1e-4, rigify=False)
    assert list(bake)[:3] == ["format", "version", "measured"]
    assert (bake["format"], bake["version"]) == (report.FORMAT, report.VERSION) == ("footfall.report", 1)
    assert list(bake) == list(saved)
    assert [list(leg) for leg in bake["legs"].values()] == [list(leg) for leg in saved["legs"].values()]
    assert bake["not_measured"] == [] and bake["legs"]["foot.L"]["unreachable_frames"] == 3
    assert bake["rigify_controls_error_mm"] is None


def test_a_saved_file_has_null_for_what_only_the_solve_knows():
    saved = report.file_report(_numbers(), measured="file", ik_tolerance=1e-4, rigify=True)
    for section, keys in report.SOLVE_ONLY.items():
        for key in keys:
            assert f"{section}.{key}" in saved["not_measured"]
    leg = saved["legs"]["foot.R"]
    assert leg["unreachable_frames"] is None and leg["landing_error_mm_max"] is None
    assert leg["planted_frames"] == 12 and leg["swing_penetration_frames"] == 0
    assert saved["pelvis"]["drop_max_m"] is None and saved["pelvis"]["lift_min_m"] == 0.0
    assert "rigify_controls_error_mm" in saved["not_measured"]


def test_each_count_has_its_threshold_right_after_it():
    leg = report.file_report(_numbers(), measured="bake", ik_tolerance=2e-4, rigify=False)["legs"]["foot.L"]
    keys = list(leg)
    assert keys[keys.index("unreachable_frames") + 1] == "unreachable_frames_farther_than_mm"
    assert leg["unreachable_frames_farther_than_mm"] == pytest.approx(0.2)
    assert keys[keys.index("swing_penetration_frames") + 1] == "swing_penetration_frames_deeper_than_mm"
    assert leg["swing_penetration_frames_deeper_than_mm"] == pytest.approx(
        quality.PENETRATION_NOISE * 1000
    )
    assert keys[keys.index("knee_flip_frames") + 1] == "knee_flip_frames_bent_more_than_deg"
    assert leg["knee_flip_frames_bent_more_than_deg"] == pytest.approx(
        math.degrees(quality.KNEE_FLIP_MIN_BEND), abs=1e-6
    )


def test_no_negative_zero_and_no_nan():
    done = report.file_report(
        _numbers(lift_mean_m=math.nan, lift_max_m=-0.0), measured="bake", ik_tolerance=1e-4, rigify=False
    )
    pelvis = done["pelvis"]
    assert all(math.copysign(1.0, pelvis[key]) > 0 for key in ("body_offset_min_m", "lift_min_m", "lift_max_m"))
    assert pelvis["lift_mean_m"] is None
    text = json.dumps(done)
    assert "-0.0" not in text and "NaN" not in text


def test_measured_must_say_what_was_measured():
    with pytest.raises(ValueError, match="measured"):
        report.file_report(_numbers(), measured="guess", ik_tolerance=1e-4, rigify=False)


def test_depth_inside_is_to_the_nearest_air_with_side_probes_and_under_the_surface_without():
    from terrains import stairs

    terrain = stairs(rise=0.16, run=0.30, start=-0.5)
    # 4 mm behind the first riser (y = -0.5), 0.1 m under the first tread's top.
    point = np.array([[[0.0, -0.504, 0.06]]])
    near_side = quality.clearance(point, terrain, 1.0, 1.0)
    under_top = quality.clearance(point, terrain, 1.0, 1.0, side_probes=False)
    assert -0.008 <= near_side[0, 0] <= -0.004  # the probe that finds air: 4 to 8 mm away
    assert under_top[0, 0] == pytest.approx(-0.10)
