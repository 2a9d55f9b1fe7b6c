"""F-curve evaluation in numpy: values, and handles read only when a frame needs them."""

import numpy as np
import pytest

from footfall.addon.core import curves


def _keys(co, interpolation, left=None, right=None, extrapolate_linear=False):
    co = np.asarray(co, dtype=float)
    calls = []

    def handles():
        calls.append(1)
        return np.asarray(left, dtype=float), np.asarray(right, dtype=float)

    return curves.Keys(co, lambda: np.asarray(interpolation), handles, extrapolate_linear), calls


def test_bezier_handles_on_the_chord_give_a_straight_line():
    # Handles a third of the way along the chord make the cubic the straight line itself.
    co = [(0.0, 0.0), (3.0, 6.0)]
    keys, calls = _keys(co, [curves.BEZIER] * 2, left=[(-1, -2), (2, 4)], right=[(1, 2), (4, 8)])
    frames = np.linspace(0.0, 3.0, 31)
    np.testing.assert_allclose(curves.evaluate(keys, frames), 2.0 * frames, atol=1e-12)
    assert calls  # frames between keys needed the handles


def test_frames_on_keys_never_read_the_handles():
    co = [(f, np.sin(f)) for f in range(10)]
    keys, calls = _keys(co, [curves.BEZIER] * 10)
    np.testing.assert_array_equal(curves.evaluate(keys, np.arange(10.0)), np.sin(np.arange(10.0)))
    assert not calls


@pytest.mark.parametrize(
    "kind, expected", [(curves.CONSTANT, [1.0, 1.0, 1.0, 3.0]), (curves.LINEAR, [1.0, 1.5, 2.0, 3.0])]
)
def test_constant_and_linear_segments(kind, expected):
    keys, calls = _keys([(0, 1), (4, 3)], [kind, kind])
    np.testing.assert_allclose(curves.evaluate(keys, np.array([0.0, 1.0, 2.0, 4.0])), expected)
    assert not calls


def test_extrapolation_holds_or_follows_the_end_handle():
    left, right = [(-1, -1), (3, 2)], [(1, 1), (5, 2)]
    held, _ = _keys([(0, 0), (4, 2)], [curves.BEZIER] * 2, left, right)
    linear, calls = _keys([(0, 0), (4, 2)], [curves.BEZIER] * 2, left, right, extrapolate_linear=True)
    frames = np.array([-2.0, 6.0])
    np.testing.assert_allclose(curves.evaluate(held, frames), [0.0, 2.0])
    # Along the outer handles: slope 1 before the first key, 0 after the last.
    np.testing.assert_allclose(curves.evaluate(linear, frames), [-2.0, 2.0])
    assert calls


def test_easing_interpolation_is_refused_only_where_a_frame_needs_it():
    sine = 3  # Blender's 'SINE'
    keys, _ = _keys([(0, 0), (4, 2), (8, 0)], [curves.LINEAR, sine, curves.LINEAR])
    np.testing.assert_allclose(curves.evaluate(keys, np.array([0.0, 2.0, 4.0, 8.0])), [0.0, 1.0, 2.0, 0.0])
    with pytest.raises(curves.UnsupportedInterpolation):
        curves.evaluate(keys, np.array([5.0]))
