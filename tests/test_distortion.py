"""A camera with lens distortion in the tracker: the observed contours are taken out of
the distorted image onto the pinhole image, points and normals."""

import cv2
import numpy as np

from cagetrack.capture.cameras import Camera
from cagetrack.track.contours import outline

K = np.array([[400.0, 0.0, 320.0], [0.0, 400.0, 240.0], [0.0, 0.0, 1.0]])
# Strong barrel distortion: near the corner below, 4 degrees on the contour's normals.
DIST = [-0.4, 0.15, 0.0, 0.0]
# An ellipse on the pinhole image, towards a corner where the distortion is strongest.
CENTRE, AXES = np.array([500.0, 130.0]), np.array([90.0, 60.0])


def camera(dist):
    return Camera(name="c", K=K, R=np.eye(3), t=[0.0, 0.0, 5.0], dist=dist, width=640,
                  height=480)


def ellipse_mask(dist):
    """The ellipse as the camera records it: each pixel whose undistorted centre is in it."""
    v, u = np.mgrid[0:480, 0:640]
    pixels = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)
    if dist:
        pixels = cv2.undistortPoints(pixels[:, None, :], K, np.array(dist), P=K)[:, 0, :]
    return ((((pixels - CENTRE) / AXES) ** 2).sum(axis=1) < 1.0).reshape(480, 640)


def normal_errors(points, normals):
    """Degrees between each normal and the ellipse's at the point; the point's radius."""
    want = (points - CENTRE) / AXES ** 2
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    cos = np.clip(np.einsum("cd,cd->c", want, normals), -1.0, 1.0)
    return np.degrees(np.arccos(cos)), np.sqrt((((points - CENTRE) / AXES) ** 2).sum(axis=1))


def test_undistorted_contours_match_the_pinhole_silhouettes():
    pinhole, _ = normal_errors(*outline(ellipse_mask(None), camera([]), spacing=6.0))
    points, normals = outline(ellipse_mask(DIST), camera(DIST), spacing=6.0)
    angle, radius = normal_errors(points, normals)
    assert len(points) > 40
    # On the ellipse: its edge within a pixel and a half (half-pixel steps, stretched by
    # the undistortion).
    assert np.abs(radius - 1.0).max() < 1.5 / AXES.min()
    # The normals as good as the pinhole silhouette's (pixel steps: 1.5 degrees mean,
    # 4.3 at most); the distorted image's normals were 4.4 degrees off on average, 11.7
    # at most.
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    assert angle.mean() < 2.0 and angle.max() < 6.0, (angle.mean(), angle.max())
    assert angle.mean() < 1.3 * pinhole.mean()
