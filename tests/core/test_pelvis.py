"""Pelvis drop and body smoothing: never less than needed, smooth, no lag."""

import numpy as np

from footfall.addon.core import pelvis


def test_required_drop_is_exactly_what_reach_needs():
    hip = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    target = np.array([[0.0, 0.0, 0.5], [0.3, 0.4, 0.0], [2.0, 0.0, 0.0]])
    drop, reachable = pelvis.required_drop(hip, target, reach=0.9)
    assert drop[0] == 0.0 and reachable[0]
    # 0.5 m horizontal: the hip must come down to sqrt(0.81 - 0.25) above the target.
    assert np.isclose(drop[1], 1.0 - np.sqrt(0.81 - 0.25)) and reachable[1]
    assert not reachable[2]
    lowered = hip[1] - drop[1] * np.array([0, 0, 1])
    assert np.isclose(np.linalg.norm(lowered - target[1]), 0.9)


def test_envelope_never_below_required_and_smooth():
    rng = np.random.default_rng(7)
    required = np.clip(rng.normal(0.0, 0.05, 400), 0, None)
    required[100:130] += 0.2  # a step down that needs a big drop
    envelope = pelvis.drop_envelope(required, radius_frames=6)
    assert np.all(envelope >= required - 1e-12)
    # Smooth: second differences far below the raw signal's.
    assert np.abs(np.diff(envelope, 2)).max() < 0.25 * np.abs(np.diff(required, 2)).max()
    # Look-ahead: the pelvis is already lowering before the frame that needs it.
    assert envelope[97] > required[97] + 0.01


def test_envelope_of_constant_is_constant():
    assert np.allclose(pelvis.drop_envelope(np.full(50, 0.1), 5), 0.1)


def test_smoothing_keeps_ends_and_constant_curves():
    curve = np.concatenate([np.zeros(30), np.full(30, 0.32)])
    smoothed = pelvis.smooth(curve, 6)
    assert np.isclose(smoothed[0], 0.0) and np.isclose(smoothed[-1], 0.32)
    # Symmetric kernel: the rise starts before the step in the data (look-ahead, no lag).
    assert smoothed[27] > 0.0 and np.isclose(smoothed[29] + smoothed[30], 0.32)
