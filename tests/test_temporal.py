import numpy as np
import pytest

from cagetrack.fit.temporal import halo, smooth_in_time, window


def test_halo_is_the_first_length_below_tolerance():
    assert halo(weight=0.0) == 0
    for weight in (0.1, 1.0, 10.0):
        r = (1 + 2 * weight - np.sqrt(1 + 4 * weight)) / (2 * weight)
        h = halo(weight=weight, tolerance=1e-6)
        assert r ** h <= 1e-6 < r ** (h - 1)
    with pytest.raises(ValueError):
        halo(weight=-1.0)


def test_two_frames_by_hand():
    # (I + w T) x = c with T = [[1, -1], [-1, 1]]: x0 = ((1 + w) a + w b) / (1 + 2 w).
    a, b, w = np.zeros((1, 3)), np.ones((1, 3)), 0.5
    got = smooth_in_time(np.stack([a, b]), np.array([0, 1]), weight=w)
    np.testing.assert_allclose(got[0], (w * b) / (1 + 2 * w))
    np.testing.assert_allclose(got[1], ((1 + w) * b) / (1 + 2 * w))


def test_constants_are_kept_and_gaps_separate_runs():
    rng = np.random.default_rng(0)
    still = np.broadcast_to(rng.normal(size=(1, 5, 3)), (6, 5, 3))
    np.testing.assert_allclose(smooth_in_time(still, np.arange(6), weight=3.0), still)
    c = rng.normal(size=(5, 4, 3))
    pos = np.array([0, 1, 2, 7, 8])
    got = smooth_in_time(c, pos, weight=1.0)
    np.testing.assert_allclose(got[:3], smooth_in_time(c[:3], pos[:3], weight=1.0))
    np.testing.assert_allclose(got[3:], smooth_in_time(c[3:], pos[3:], weight=1.0))
    np.testing.assert_array_equal(smooth_in_time(c, pos, weight=0.0), c)
    lone = smooth_in_time(c[:1], pos[:1], weight=1.0)
    np.testing.assert_allclose(lone, c[:1])


def test_window_adds_the_halo_within_the_sequence():
    h = halo(weight=1.0)
    np.testing.assert_array_equal(window(np.array([2]), 100, weight=1.0), np.arange(0, 3 + h))
    np.testing.assert_array_equal(window(np.array([50, 52]), 100, weight=1.0),
                                  np.arange(50 - h, 53 + h))
    with pytest.raises(ValueError, match="positions must be"):
        window(np.array([100]), 100, weight=1.0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="increasing"):
        smooth_in_time(np.zeros((2, 3, 3)), np.array([1, 0]), weight=1.0)
    with pytest.raises(ValueError, match=r"cages must be \(F, n, 3\)"):
        smooth_in_time(np.zeros((2, 3)), np.array([0, 1]), weight=1.0)
