"""Tracking by detection for one camera: the whole frame every ``full_every``-th frame, and
in the frames between only the regions around the faces found in the frame before.

A face moves a small part of its own width between two frames at 25 fps, so a square of
``REGION_FACES`` face widths around each last box holds it in the next frame; YuNet on such a
crop costs a tenth of the whole wide image. A face that comes into view between two
full-frame detections is found at the next one, at most ``full_every - 1`` frames late
(docs/perception.md gives the recall measured against full-frame detection on every frame).
The result depends only on the camera's frames in their order, so it is the same on any
number of threads as long as each camera's frames are detected in order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from perception.faces import Detection, FaceDetector

REGION_FACES = 3.0  # a region's side in widths of the face it follows
MIN_REGION_PX = 64  # ... and at least this, so that a small face keeps some context
WHOLE_FRACTION = 0.4  # regions covering this much of the image: the whole image is as cheap

Region = tuple[int, int, int, int]  # x0, y0, x1, y1 in image pixels, end exclusive


def face_region(det: Detection, width_px: int, height_px: int) -> Region:
    """The square around ``det`` in which to look for its face in the next frame, clipped
    to the image."""
    cx, cy = det.centre_px
    half = max(REGION_FACES * max(det.w_px, det.h_px), MIN_REGION_PX) / 2.0
    return (max(0, int(cx - half)), max(0, int(cy - half)),
            min(width_px, int(cx + half) + 1), min(height_px, int(cy + half) + 1))


def merged_regions(regions: list[Region]) -> list[Region]:
    """``regions`` with every overlapping pair replaced by its bounding box, until none
    overlap (so no face is detected twice), in a fixed order."""
    out = sorted(regions)
    merged = True
    while merged:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    out[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]),
                              max(a[3], b[3]))
                    del out[j]
                    merged = True
                    break
            if merged:
                break
        out.sort()
    return out


def shifted(det: Detection, dx_px: float, dy_px: float) -> Detection:
    """``det`` found in a crop, in the pixels of the whole image (the crop at dx, dy)."""
    return Detection(det.x_px + dx_px, det.y_px + dy_px, det.w_px, det.h_px, det.score,
                     tuple((x + dx_px, y + dy_px) for x, y in det.landmarks_px))


class RegionDetector(FaceDetector):
    """A camera's detector that looks at the whole frame every ``full_every``-th frame and
    around the last frame's faces in between (``full_every`` 1: every frame whole). Not
    thread-safe: one camera's frames go through it one at a time, in order."""

    def __init__(self, detector: FaceDetector, full_every: int) -> None:
        if full_every < 1:
            raise ValueError("full_every must be >= 1")
        self.detector = detector
        self.name = detector.name
        self.full_every = full_every
        self._index = 0
        self._last: list[Detection] = []
        self.full_frames = 0  # frames detected whole, and regions detected, so far
        self.regions = 0

    def detect(self, image: np.ndarray, hints: Sequence[Region] = ()) -> list[Detection]:
        """The faces in ``image``; between whole frames, around the last frame's faces and in
        the ``hints`` (regions where faces are expected, e.g. the belief's people)."""
        full = self._index % self.full_every == 0
        self._index += 1
        if full:
            self.full_frames += 1
            dets = self.detector.detect(image)
        else:
            dets = self.around(image, self._last, hints)
        self._last = dets
        return dets

    def around(self, image: np.ndarray, last: list[Detection],
               hints: Sequence[Region] = ()) -> list[Detection]:
        """The faces in the regions around ``last`` and in ``hints`` (none: nothing to look
        at)."""
        h, w = image.shape[:2]
        clipped = [(max(0, x0), max(0, y0), min(w, x1), min(h, y1)) for x0, y0, x1, y1 in hints]
        regions = merged_regions([face_region(d, w, h) for d in last]
                                 + [r for r in clipped if r[2] > r[0] and r[3] > r[1]])
        if sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in regions) >= WHOLE_FRACTION * w * h:
            self.full_frames += 1
            return self.detector.detect(image)
        out: list[Detection] = []
        for x0, y0, x1, y1 in regions:
            self.regions += 1
            out.extend(shifted(d, x0, y0) for d in self.detector.detect(image[y0:y1, x0:x1]))
        return out
