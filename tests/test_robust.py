import numpy as np
import pytest

from cagetrack.fit.robust import huber_weights, residual_scale


def test_huber_weights_by_hand():
    # Median 1, so the scale is 1 / 1.5382 and threshold 2 * 1.5382 puts k at 2.
    lengths = np.array([[1.0, 1.0, 1.0, 10.0, 4.0]])
    np.testing.assert_allclose(residual_scale(lengths), [[1.0 / 1.5381722]])
    np.testing.assert_allclose(huber_weights(lengths, threshold=2 * 1.5381722),
                               [[1.0, 1.0, 1.0, 0.2, 0.5]])


def test_scale_is_per_frame_and_zero_residuals_keep_weight_one():
    lengths = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 100.0]])
    w = huber_weights(lengths, threshold=1.0)
    np.testing.assert_array_equal(w[0], 1.0)
    assert w[1, 2] < 0.02 and w[1, 0] == 1.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="threshold must be > 0"):
        huber_weights(np.ones((1, 3)), threshold=0.0)
    with pytest.raises(ValueError, match=r"got \(3,\)"):
        residual_scale(np.ones(3))
