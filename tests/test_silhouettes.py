import cv2
import numpy as np
import pytest

from cagetrack.capture.silhouettes import extract_silhouette

H, W = 120, 160


def textured_background(rng):
    """Smooth colour texture in [0.1, 0.6] (dark, so a light subject stands out)."""
    coarse = rng.random((12, 16, 3)).astype(np.float32)
    return 0.1 + 0.5 * cv2.resize(coarse, (W, H), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def figure_mask():
    """A body-like shape: head, torso and two arms, one arm leaving a gap to the torso."""
    mask = np.zeros((H, W), np.uint8)
    cv2.circle(mask, (80, 25), 12, 1, -1)
    cv2.rectangle(mask, (65, 38), (95, 100), 1, -1)
    cv2.rectangle(mask, (40, 40), (64, 48), 1, -1)
    cv2.rectangle(mask, (96, 40), (135, 47), 1, -1)
    return mask.astype(bool)


def capture(rng, mask, noise=0.02):
    background = textured_background(rng)
    shading = np.linspace(0.85, 1.0, W, dtype=np.float32)[None, :, None]
    subject = np.array([0.95, 0.8, 0.7], np.float32) * shading
    image = np.where(mask[:, :, None], subject, background)
    image = image + rng.normal(0, noise, image.shape).astype(np.float32)
    plate = background + rng.normal(0, noise, image.shape).astype(np.float32)
    return image.clip(0, 1), plate.clip(0, 1)


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_extracts_known_shape_from_noisy_textured_capture():
    rng = np.random.default_rng(0)
    mask = figure_mask()
    image, plate = capture(rng, mask)
    raw = np.linalg.norm(image - plate, axis=2) > 0.1
    assert (raw & ~mask).sum() > 20  # the noise alone produces false positives
    got = extract_silhouette(image, plate)
    assert got.dtype == bool and got.shape == (H, W)
    assert iou(got, mask) > 0.97


def test_speck_and_smaller_blob_away_from_subject_are_removed():
    rng = np.random.default_rng(0)
    mask = figure_mask()
    image, plate = capture(rng, mask)
    clean = extract_silhouette(image, plate)
    image[105:108, 10:13] = 1.0    # 3x3 speck
    image[5:20, 130:150] = 1.0     # 15x20 blob, too big for the opening
    np.testing.assert_array_equal(extract_silhouette(image, plate), clean)


def test_interior_holes_are_filled():
    rng = np.random.default_rng(0)
    mask = figure_mask()
    image, plate = capture(rng, mask)
    clean = extract_silhouette(image, plate)
    image[60:80, 72:88] = plate[60:80, 72:88]  # a patch of the subject matching the plate
    np.testing.assert_array_equal(extract_silhouette(image, plate), clean)
    assert clean[60:80, 72:88].all()


def test_grey_images_and_no_subject():
    rng = np.random.default_rng(0)
    plate = textured_background(rng)[:, :, 0]
    assert not extract_silhouette(plate, plate).any()
    image = plate.copy()
    image[30:60, 40:90] = 0.95
    expected = np.zeros((H, W), bool)
    expected[30:60, 40:90] = True
    got = extract_silhouette(image, plate, open_px=0, close_px=0)
    np.testing.assert_array_equal(got, expected)
    # the default opening only rounds the rectangle's corners
    assert (extract_silhouette(image, plate) ^ expected).sum() <= 4 * 3


def test_shape_mismatch_is_rejected():
    with pytest.raises(ValueError, match=r"got \(4, 5, 3\) and \(4, 5\)"):
        extract_silhouette(np.zeros((4, 5, 3)), np.zeros((4, 5)))
