"""Bakes of scenes the engine was not built for (sample_scenes: realistic gaits, rig
proportions, skinned shoes or bones alone, many terrains), measured by the scenes' own
measurement (no Footfall code) on what Blender evaluates, against issue 14's and 15's limits.

A handful of ``make quality``'s seeds, one per mechanism: flat ground left as animated; stairs
walked a tread a step (the trailing toe meets the next riser at take-off); stairs up and down;
the level stride over stairs (extreme: 3x the knee's own pace); rubble narrower than the foot
(a box under the arch, a shoe edge over a box); a slope whose clip ends mid-swing."""

import numpy as np
import pytest

from harness import blender_env

blender_env.load_sample_scenes()
from sample_scenes import bakes, measurement  # noqa: E402


def _bake(footfall, seed):
    measured = bakes.bake_scene(footfall, seed)
    numbers = measured.numbers
    print(f"{measured.spec.label()}: planted {numbers['planted_error_m'] * 1000:.1f} mm, inside "
          f"{numbers['swing_penetration_m'] * 1000:.1f}/{numbers['contact_penetration_m'] * 1000:.1f} mm, "
          f"slide {numbers['sliding_m'] * 1000:.2f} mm/f, knee {numbers['knee_ratio']:.2f}x FK")
    return measured.spec, measured.fk, measured.baked, numbers


@pytest.mark.parametrize("seed", [10, 41], ids=["bones-24fps", "skinned-60fps"])
def test_flat_ground_at_the_animations_own_floor_is_left_as_animated(footfall, seed):
    spec, fk, baked, numbers = _bake(footfall, seed)
    assert spec.kind == "flat"
    for foot, leg in baked.legs.items():
        for key in ("footprint", "ankle", "ball", "knee", "hip"):
            assert np.abs(leg[key] - fk.legs[foot][key]).max() < 1e-4, (foot, key)


# seed: the mechanism it exercises
MECHANISMS = {
    2: "stairs up and down, a tread a step",
    34: "stairs a tread a step, skinned shoes: the trailing toe meets the next riser at take-off",
    14: "rubble narrower than the foot: boxes under the arch and under a shoe's edge",
    45: "a 20-degree slope, the clip ending in a swing",
    48: "the level stride over stairs, 2.5 treads a step",
}


@pytest.mark.parametrize("seed", sorted(MECHANISMS), ids=[MECHANISMS[s] for s in sorted(MECHANISMS)])
def test_scene_bakes_within_the_limits(footfall, seed):
    spec, _, _, numbers = _bake(footfall, seed)
    # Issue 14's limits (measurement.LIMITS), each on its own line.
    limits = measurement.limits(spec.kind)
    assert numbers["planted_error_m"] <= limits["planted_error_m"]
    assert numbers["sliding_m"] <= limits["sliding_m"]
    assert numbers["swing_penetration_m"] <= limits["swing_penetration_m"]
    assert numbers["contact_penetration_m"] <= limits["contact_penetration_m"]
    assert numbers["knee_ratio"] <= limits["knee_ratio"], numbers["knee_ratio"]
    assert numbers["flips"] == limits["flips"]
    if "pivot_error_m" in limits:
        assert numbers["pivot_error_m"] <= limits["pivot_error_m"]
