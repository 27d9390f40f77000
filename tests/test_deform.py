import numpy as np
import pytest

from cagetrack.coords.deform import deform, frame_blocks, frames_product


def test_deform_one_and_many_frames():
    rng = np.random.default_rng(0)
    h = rng.random((50, 7))
    cages = rng.normal(size=(4, 7, 3))
    expected = np.stack([h @ c for c in cages])
    np.testing.assert_allclose(deform(h, cages), expected, rtol=1e-13)
    np.testing.assert_allclose(deform(h, cages[2]), expected[2], rtol=1e-13)
    single = deform(h.astype(np.float32), cages)
    assert single.dtype == np.float32
    np.testing.assert_allclose(single, expected, atol=1e-6 * np.abs(expected).max())


def test_frames_product_equals_matmul():
    rng = np.random.default_rng(1)
    a, x = rng.normal(size=(6, 5)), rng.normal(size=(3, 5, 2))
    np.testing.assert_allclose(frames_product(a, x), np.matmul(a, x), rtol=1e-13)
    with pytest.raises(ValueError, match=r"matrix must be \(r, 5\)"):
        frames_product(a.T, x)


def test_bad_shapes_and_dtypes():
    h = np.ones((5, 4))
    with pytest.raises(ValueError, match=r"got \(3, 3\)"):
        deform(h, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="float32 or float64"):
        deform(h.astype(np.int64), np.zeros((4, 3)))


def test_frame_blocks_are_multiples_of_8_frames_and_deform_the_same_as_all_at_once():
    # 3 x 25 = 75 columns leave OpenBLAS a remainder the whole product has elsewhere:
    # blocks of 25 frames would differ from it in the last bits.
    rng = np.random.default_rng(2)
    h = rng.random((300, 20))
    h /= h.sum(axis=1, keepdims=True)
    cages = rng.normal(size=(101, 20, 3))
    blocks = frame_blocks(101, 300, budget=25 * 24 * 300)
    assert [b.stop - b.start for b in blocks] == [24, 24, 24, 24, 5]
    assert frame_blocks(101, 300, budget=1) == frame_blocks(101, 300, budget=8 * 24 * 300)
    assert frame_blocks(0, 300) == []
    whole = deform(h, cages)
    np.testing.assert_array_equal(np.concatenate([deform(h, cages[b]) for b in blocks]),
                                  whole)
