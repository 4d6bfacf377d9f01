"""The renderer's faster background gives the very pixels of the plain one: the column spread
by block copies against OpenCV's nearest-neighbour resize, and the centre column's rays made
once per camera against made every frame."""

from __future__ import annotations

import cv2
import numpy as np

from app.sim.render import _centre_rays, _spread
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
        assert _centre_rays(model).tobytes() == plain.tobytes()
        assert _centre_rays(model) is _centre_rays(model)
        other = CameraModel("c", 640, 480, k * np.array([[1.1], [1.1], [1.0]]), dist)
        assert _centre_rays(other).tobytes() != plain.tobytes()
