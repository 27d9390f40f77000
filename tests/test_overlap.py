import numpy as np
import pytest

from cagetrack.score.overlap import overlap_error, overlap_overlay, wireframe_overlay

OBSERVED = np.array([[1, 1, 0],
                     [1, 1, 0],
                     [0, 0, 0]], bool)
RENDERED = np.array([[1, 0, 0],
                     [1, 0, 1],
                     [0, 0, 0]], bool)


def test_overlap_error_by_hand():
    # disagreement: (0,1), (1,1) missing, (1,2) extra -> 3 pixels over 4 observed
    assert overlap_error(OBSERVED, RENDERED) == 0.75
    assert overlap_error(OBSERVED, OBSERVED) == 0.0
    assert overlap_error(OBSERVED, np.zeros((3, 3), bool)) == 1.0
    assert overlap_error(OBSERVED, np.ones((3, 3), bool)) == 5 / 4


def test_overlap_error_rejects_empty_and_mismatched():
    with pytest.raises(ValueError, match="observed silhouette is empty"):
        overlap_error(np.zeros((3, 3), bool), RENDERED)
    with pytest.raises(ValueError, match=r"got \(3, 3\) and \(3, 4\)"):
        overlap_error(OBSERVED, np.zeros((3, 4), bool))


def test_overlay_colours():
    out = overlap_overlay(OBSERVED, RENDERED)
    assert out.shape == (3, 3, 3) and out.dtype == np.uint8
    both, missing, extra, neither = out[0, 0], out[0, 1], out[1, 2], out[2, 2]
    assert both[1] == 255 and both.min() >= 150                     # white-ish green
    assert missing[0] == 255 and missing[1:].max() < 100            # red
    assert extra[2] == 255 and extra[:2].max() < 100                # blue
    assert neither.max() < 60                                       # dark
    np.testing.assert_array_equal(out[1, 0], both)


def test_overlay_dims_a_background_image():
    image = np.full((3, 3, 3), 0.5)
    out = overlap_overlay(OBSERVED, RENDERED, image=image)
    np.testing.assert_array_equal(out[2, 2], [51, 51, 51])  # 128 * 0.4
    grey8 = np.full((3, 3), 200, np.uint8)
    np.testing.assert_array_equal(overlap_overlay(OBSERVED, RENDERED, image=grey8)[2, 0], 80)
    with pytest.raises(ValueError, match=r"got \(2, 3\)"):
        overlap_overlay(OBSERVED, RENDERED, image=np.zeros((2, 3)))


def test_wireframe_draws_each_edge_once():
    image = np.zeros((40, 50, 3), np.uint8)
    uv = np.array([[5.0, 5.0], [40.0, 5.0], [40.0, 30.0], [5.0, 30.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    out = wireframe_overlay(image, uv, faces)
    assert not image.any()                                    # input untouched
    assert out[5, 20, 1] > 200 and out[30, 20, 1] > 200       # top and bottom edges
    assert not out[:, :, [0, 2]].any()                        # drawn in green only
    assert out[17, 21:23, 1].max() > 100                      # diagonal: x = 21.8 at y = 17
    assert not out[15:20, 8:12].any()                         # inside a face, off the edges
    # Anti-aliased lines drawn twice blend twice; duplicates (both windings) must not be.
    doubled = np.vstack([faces, faces[:, ::-1], faces[:, [1, 2, 0]]])
    np.testing.assert_array_equal(wireframe_overlay(image, uv, doubled), out)


def test_wireframe_on_float_image_skips_unprojectable_edges():
    image = np.full((20, 20), 0.5, np.float32)
    uv = np.array([[2.0, 2.0], [15.0, 3.0], [np.nan, 5.0], [1e9, 1.0]])
    out = wireframe_overlay(image, uv, np.array([[0, 1, 2], [0, 1, 3]]), color=(255, 0, 0))
    assert out.shape == (20, 20, 3)
    assert (out[10:, :] == 128).all()                         # only edge 0-1 drawn
    assert out[2, 8, 0] > 200 and out[2, 8, 1] < 100
    with pytest.raises(ValueError, match="outside 0..3"):
        wireframe_overlay(image, uv, np.array([[0, 1, 4]]))
