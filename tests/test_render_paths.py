"""The renderer's faster paths give the very pixels of the plain ones: the column spread by
block copies against OpenCV's nearest-neighbour resize, the centre column's rays made once per
camera (``CameraModel.centre_column_rays``) against made every frame, and the drawing helpers
(scaled colours cached) against their first versions."""

from __future__ import annotations

import cv2
import numpy as np

from app.sim.render import _SHIFT, _ellipse, _pt, _rect, _scaled, _spread
from perception.camera_model import CameraModel


def test_spread_column_equals_nearest_neighbour_resize() -> None:
    rng = np.random.default_rng(4)
    for h, w in ((1, 1), (3, 2), (582, 765), (480, 640), (17, 1000)):
        column = rng.integers(0, 256, (h, 3), dtype=np.uint8)
        plain = cv2.resize(column[:, None, :], (w, h), interpolation=cv2.INTER_NEAREST)
        if w == 1:
            plain = plain.reshape(h, 1, 3)
        spread = _spread(column, w)
        assert spread.shape == (h, w, 3) and spread.dtype == np.uint8
        assert np.array_equal(spread, np.repeat(column[:, None, :], w, axis=1))
        assert spread.tobytes() == plain.tobytes()


def test_centre_rays_are_those_of_the_camera_model() -> None:
    k = np.array([[500.0, 0.0, 319.5], [0.0, 505.0, 239.5], [0.0, 0.0, 1.0]])
    for dist in (np.zeros(0), np.array([-0.2, 0.05, 0.001, -0.002, 0.0])):
        model = CameraModel("c", 640, 480, k, dist)
        plain = model.pixel_to_ray(np.full(480, k[0, 2]), np.arange(480, dtype=float))
        assert model.centre_column_rays.tobytes() == plain.tobytes()
        assert model.centre_column_rays is model.centre_column_rays
        other = CameraModel("c", 640, 480, k * np.array([[1.1], [1.1], [1.0]]), dist)
        assert other.centre_column_rays.tobytes() != plain.tobytes()


def _plain_pt(u: float, v: float) -> tuple[int, int]:
    lim = 1 << 20
    return (int(round(max(-lim, min(lim, u)) * 16)), int(round(max(-lim, min(lim, v)) * 16)))


def _plain_ax(a: float, b: float) -> tuple[int, int]:
    lim = 1 << 20
    return (int(round(min(lim, max(a, 0.5)) * 16)), int(round(min(lim, max(b, 0.5)) * 16)))


def test_drawing_helpers_draw_as_first_written() -> None:
    rng = np.random.default_rng(6)
    assert _SHIFT == 4
    for _ in range(200):
        u, v, u1, v1 = rng.uniform(-300.0, 1000.0, 4)
        a, b = rng.uniform(0.0, 80.0, 2)
        angle = float(rng.uniform(-10.0, 10.0))
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        fast, plain = np.zeros((120, 160, 3), np.uint8), np.zeros((120, 160, 3), np.uint8)
        _ellipse(fast, float(u), float(v) / 5, float(a), float(b), colour, angle)
        cv2.ellipse(plain, _plain_pt(u, v / 5), _plain_ax(a, b), angle, 0, 360, colour, -1,
                    cv2.LINE_AA, 4)
        _rect(fast, float(u) / 5, float(v) / 5, float(u1) / 5, float(v1) / 5, colour)
        pts = np.array([_plain_pt(u / 5, v / 5), _plain_pt(u1 / 5, v / 5),
                        _plain_pt(u1 / 5, v1 / 5), _plain_pt(u / 5, v1 / 5)], dtype=np.int32)
        cv2.fillConvexPoly(plain, pts, colour, cv2.LINE_AA, 4)
        assert fast.tobytes() == plain.tobytes()
    for u, v in ((5e7, -5e7), (-0.03, 0.03), (12.34375, -7.96875)):  # clamped, rounded
        assert _pt(u, v) == _plain_pt(u, v)
    for colour in ((140, 170, 215), (30, 40, 60), (250, 10, 0)):
        for f in (0.7, 0.78, 0.85, 0.9, 1.3):
            plain_c = tuple(int(max(0, min(255, c * f))) for c in colour)
            assert _scaled(colour, f) == plain_c
            assert _scaled(colour, f) == plain_c  # and from the cache
