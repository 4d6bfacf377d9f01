"""Tracking by detection (perception.region_detection) and the detector pool running it."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from config import load_config
from perception.detector_pool import DetectorPool, single_threaded_opencv
from perception.faces import Detection, FaceDetector
from perception.region_detection import RegionDetector, face_region, merged_regions


class BlobDetector(FaceDetector):
    """Bright squares as faces (their bounding boxes), and which image sizes it was given."""

    name = "blobs"

    def __init__(self) -> None:
        self.sizes: list[tuple[int, int]] = []

    def detect(self, image: np.ndarray) -> list[Detection]:
        self.sizes.append(image.shape[:2])
        gray = image[:, :, 0] if image.ndim == 3 else image
        n, _, stats, _ = cv2.connectedComponentsWithStats((gray > 128).astype(np.uint8))
        return [Detection(float(x), float(y), float(w), float(h), 0.9)
                for x, y, w, h, _ in stats[1:n]]


def frame(squares: list[tuple[int, int, int]], size: tuple[int, int] = (480, 640)
          ) -> np.ndarray:
    """A dark image with white squares (x, y, side)."""
    img = np.zeros((*size, 3), np.uint8)
    for x, y, s in squares:
        img[y:y + s, x:x + s] = 255
    return img


def test_regions_follow_a_moving_face_and_find_what_the_whole_frame_finds() -> None:
    whole, tracked = BlobDetector(), RegionDetector(BlobDetector(), full_every=4)
    for k in range(12):
        img = frame([(100 + 6 * k, 200, 30), (500 - 5 * k, 50 + 3 * k, 40)])
        assert sorted(tracked.detect(img), key=lambda d: d.x_px) == \
            sorted(whole.detect(img), key=lambda d: d.x_px)
    assert tracked.full_frames == 3 and tracked.regions == 2 * 9
    small = [s for s in tracked.detector.sizes if s != (480, 640)]
    assert len(small) == 18 and all(h * w < 0.1 * 480 * 640 for h, w in small)


def test_a_face_coming_into_view_is_found_at_the_next_whole_frame() -> None:
    tracked = RegionDetector(BlobDetector(), full_every=3)
    found = [len(tracked.detect(frame([(300, 300, 30)] if k >= 1 else []))) for k in range(7)]
    assert found == [0, 0, 0, 1, 1, 1, 1]  # frames 1 and 2 had nothing to follow


def test_a_face_expected_somewhere_is_found_there_before_the_next_whole_frame() -> None:
    tracked = RegionDetector(BlobDetector(), full_every=3)
    hints = [(250, 250, 360, 360), (-40, -40, 20, 20), (700, 10, 800, 60)]  # off-image: none
    found = [len(tracked.detect(frame([(300, 300, 30)] if k >= 1 else []), hints))
             for k in range(4)]
    assert found == [0, 1, 1, 1] and tracked.regions == 2 + 2 + 0  # the clipped corner too


def test_every_frame_whole_is_the_detector_itself() -> None:
    tracked = RegionDetector(BlobDetector(), full_every=1)
    for k in range(5):
        tracked.detect(frame([(50 * k, 10, 30)]))
    assert tracked.full_frames == 5 and tracked.regions == 0


def test_regions_that_cover_much_of_the_image_give_way_to_the_whole_image() -> None:
    tracked = RegionDetector(BlobDetector(), full_every=5)
    img = frame([(200, 100, 160)])  # a near face: three widths cover over 40 % of the image
    tracked.detect(img)
    assert len(tracked.detect(img)) == 1 and tracked.full_frames == 2 and tracked.regions == 0


def test_overlapping_regions_merge_and_stay_in_the_image() -> None:
    a = face_region(Detection(0.0, 0.0, 30.0, 30.0, 0.9), 640, 480)
    assert a[:2] == (0, 0) and a[2] <= 640 and a[3] <= 480
    assert merged_regions([(0, 0, 10, 10), (20, 20, 30, 30), (5, 5, 25, 25)]) == [(0, 0, 30, 30)]
    assert merged_regions([(0, 0, 10, 10), (10, 0, 20, 10)]) == [(0, 0, 10, 10), (10, 0, 20, 10)]


def test_the_pool_tracks_each_camera_in_order_with_any_number_of_workers() -> None:
    cfg = load_config()
    cfg = replace(cfg, faces=replace(cfg.faces, detector="haar"))
    rng = np.random.default_rng(3)
    images = [rng.integers(0, 255, (582, 765, 3), np.uint8) for _ in range(6)]
    results = []
    with single_threaded_opencv():
        for workers in (1, 2):
            with DetectorPool(cfg, workers, full_frame_every=3) as pool:
                futs = [pool.submit(c.name, im) for im in images for c in cfg.cameras]
                results.append([f.result()[1] for f in futs])
                trackers = [pool._detector(c.name) for c in cfg.cameras]
                assert all(isinstance(t, RegionDetector) and t.full_frames >= 2
                           for t in trackers)
    assert results[0] == results[1]
