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
from sample_scenes import bakes  # noqa: E402

# The limits: planted within 5 mm, sliding at most 1 mm/frame, nothing more than 5 mm
# inside, knee changes at most 2x the clip's own (3x for the level stride), no flips.
PLANTED, SLIDING, INSIDE = 0.005, 0.001, 0.005
KNEE = {"stairs_stride": 3.0}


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
    assert numbers["planted_error_m"] <= PLANTED
    assert numbers["sliding_m"] <= SLIDING
    assert numbers["swing_penetration_m"] <= INSIDE and numbers["contact_penetration_m"] <= INSIDE
    assert numbers["knee_ratio"] <= KNEE.get(spec.kind, 2.0), numbers["knee_ratio"]
    assert numbers["flips"] == 0
