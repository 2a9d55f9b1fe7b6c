"""The per-file report: one schema for what a bake measured of its own solve and for what
``footfall report`` measures of a saved file (``bake --report``, ``validate``, ``report``; a
``batch`` report lists one per file).

Both carry the same keys. What a saved file cannot tell (the solve's IK targets, how far it
raised a swing, where it predicted a landing, how the pelvis height splits into the body's
carry and the drop) is ``null`` there, and ``not_measured`` names those keys. Each count that a
threshold limits has the threshold beside it, under the count's name and what it counts.
Numbers are JSON-ready: no ``-0.0``, no NaN (``null``).
"""

from __future__ import annotations

import math

from .quality import KNEE_FLIP_MIN_BEND, PENETRATION_NOISE, SOLVE_NUMBERS

FORMAT = "footfall.report"
VERSION = 1

# Keys of each section that only the solve knows.
SOLVE_ONLY = {
    "legs": SOLVE_NUMBERS,
    "pelvis": (
        "drop_max_m", "drop_mean_m", "drop_beyond_needed_max_m", "body_offset_min_m",
        "body_offset_max_m",
    ),
    # The tolerance the bake was asked for, and how far its keys are from keys on every frame.
    "keys": ("tolerance_mm", "deviation_mm_max", "per_frame_because"),
}
# What a saved file of a generated Rigify rig cannot tell either: its controls' keys.
RIGIFY_KEYS = ("keys.before", "keys.after")
RIGIFY_ERROR = "rigify_controls_error_mm"


def _leg_thresholds(ik_tolerance: float) -> dict[str, tuple[str, float]]:
    """``{count key: (threshold key, threshold)}`` of a leg's counts, in the threshold's unit."""
    return {
        "unreachable_frames": ("unreachable_frames_farther_than_mm", ik_tolerance * 1000),
        "swing_penetration_frames": (
            "swing_penetration_frames_deeper_than_mm", PENETRATION_NOISE * 1000
        ),
        "knee_flip_frames": ("knee_flip_frames_bent_more_than_deg", math.degrees(KNEE_FLIP_MIN_BEND)),
    }


def _json_number(value):
    """A float as JSON has it: ``-0.0`` is 0.0, NaN and infinities are null."""
    if isinstance(value, float):
        return value + 0.0 if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _json_number(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_number(item) for item in value]
    return value


def _with_thresholds(leg: dict, thresholds: dict) -> dict:
    out = {}
    for key, value in leg.items():
        out[key] = value
        if key in thresholds:
            name, limit = thresholds[key]
            out[name] = round(limit, 6)
    return out


def file_report(numbers: dict, *, measured: str, ik_tolerance: float, rigify: bool) -> dict:
    """The report of one file.

    Parameters
    ----------
    numbers : the measured numbers: ``legs`` ({foot: {key: value}}), ``pelvis`` and the rest
        (armature, frames, timings, ...), in the order they are to appear
    measured : ``"bake"`` (the bake's own solve) or ``"file"`` (a saved file, as Blender plays
        it); on ``"file"`` the solve-only keys are null and listed in ``not_measured``
    ik_tolerance : the IK tolerance (metres) the bake used, which ``unreachable_frames``
        counts against
    rigify : the armature is a generated Rigify rig (only a bake of one measures how far its
        controls put the ankles)
    """
    if measured not in {"bake", "file"}:
        raise ValueError(f"measured must be 'bake' or 'file', not {measured!r}")
    unknown = set()
    if measured == "file":
        unknown = {f"{section}.{key}" for section, keys in SOLVE_ONLY.items() for key in keys}
        if rigify:
            unknown.add(RIGIFY_ERROR)
            unknown.update(RIGIFY_KEYS)
    thresholds = _leg_thresholds(ik_tolerance)
    report = {"format": FORMAT, "version": VERSION, "measured": measured}
    for key, value in numbers.items():
        if key == "legs":
            value = {
                foot: _with_thresholds(
                    {k: None if f"legs.{k}" in unknown else v for k, v in leg.items()}, thresholds
                )
                for foot, leg in value.items()
            }
        elif key in SOLVE_ONLY:  # the pelvis, the keys
            value = {k: None if f"{key}.{k}" in unknown else v for k, v in value.items()}
        report[key] = value
    report.setdefault(RIGIFY_ERROR, None)
    if RIGIFY_ERROR in unknown:
        report[RIGIFY_ERROR] = None
    report["not_measured"] = sorted(unknown)
    return _json_number(report)
