"""Visual speech activity: how much the mouth of each detected face moves, frame to frame.

Sound direction alone does not tell which visible face talks in a reverberant room; the
mouth's motion is independent evidence. Each face is aligned by YuNet's five landmarks (a
similarity transform fitted to a fixed template, so the robot's own eye motion, which moves
and scales the face in the image, cancels), and two small grayscale patches are cut: the
mouth and a still region (nose and cheeks between the eyes and the mouth). Each patch is
normalised to zero mean and by their common contrast. A face's change from the previous frame
of the same face is the mean absolute difference of its normalised patches (at the best shift
by a patch pixel, which absorbs landmark jitter); the still region's
change measures what noise, resampling and landmark jitter alone give. Over a short window
(by the frames' stamps) the score is ``M / (M + gain * S)`` of the mean mouth change M and the
mean still change S: near 0 for a still mouth, near 1 for one that moves much more than the
rest of the face. A face seen for the first time, or without landmarks, has no score (None).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import cv2
import numpy as np

from perception.faces import Detection, Point

# The five landmarks (right eye, left eye, nose tip, right and left mouth corner) of a
# frontal face in a 112 x 112 template (the common ArcFace alignment template).
TEMPLATE = np.array([[38.29, 51.70], [73.53, 51.50], [56.03, 71.74], [41.55, 92.37],
                     [70.73, 92.20]])
# Template regions (x0, y0, x1, y1): the mouth with room for the jaw to drop, and a still
# region from below the eyes to above the upper lip (nose and cheeks; no eyes, which blink).
MOUTH_BOX = (30.0, 80.0, 82.0, 108.0)
STILL_BOX = (32.0, 58.0, 80.0, 80.0)
PATCH_SCALE = 0.5  # patch pixels per template unit: the mouth patch is 26 x 14 px
EPS = 1e-6


@dataclass(frozen=True)
class MouthSettings:
    """Tracker settings: ``window_s`` of smoothing; a face pairs with the previous frame's
    nearest one whose centre moved less than ``match_widths`` box widths and whose width
    changed less than ``match_scale``-fold; a track unseen for ``max_gap_s`` is dropped;
    ``gain`` weighs the still region's change (a still mouth scores about 1 / (1 + gain))."""

    window_s: float = 0.3
    match_widths: float = 0.6
    match_scale: float = 1.5
    max_gap_s: float = 0.2
    gain: float = 2.0


def template_transform(landmarks_px: tuple[Point, ...] | np.ndarray) -> np.ndarray:
    """The 2x3 similarity (rotation, uniform scale, shift) that maps image pixels to template
    units, fitted in least squares to the five landmarks (Umeyama's closed form)."""
    src = np.asarray(landmarks_px, dtype=np.float64).reshape(5, 2)
    ms, mt = src.mean(axis=0), TEMPLATE.mean(axis=0)
    a, b = src - ms, TEMPLATE - mt
    # complex form: b = z * a with z = s * exp(i theta) minimising |b - z a|^2
    ac = a[:, 0] + 1j * a[:, 1]
    bc = b[:, 0] + 1j * b[:, 1]
    z = complex(np.vdot(ac, bc) / max(float(np.vdot(ac, ac).real), EPS))
    rot = np.array([[z.real, -z.imag], [z.imag, z.real]])
    return np.hstack([rot, (mt - rot @ ms)[:, None]])


def _region(image: np.ndarray, to_template: np.ndarray, box: tuple[float, float, float, float]
            ) -> np.ndarray:
    """The template region ``box`` of ``image`` as a float grayscale patch at PATCH_SCALE,
    zero mean."""
    x0, y0, x1, y1 = box
    out = np.diag([PATCH_SCALE, PATCH_SCALE]) @ to_template
    out[:, 2] -= (x0 * PATCH_SCALE, y0 * PATCH_SCALE)
    size = (round((x1 - x0) * PATCH_SCALE), round((y1 - y0) * PATCH_SCALE))
    patch = cv2.warpAffine(image, out, size, flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)
    if patch.ndim == 3:
        patch = cv2.cvtColor(patch, cv2.COLOR_BGR2GRAY)
    p = patch.astype(np.float32)
    return p - p.mean()


def mouth_patches(image: np.ndarray, landmarks_px: tuple[Point, ...]
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """The mouth and still patches of the face with ``landmarks_px`` in ``image`` (BGR or
    gray), zero mean and normalised by their common contrast, or None without landmarks. A
    face larger than the patches is first shrunk by area averaging so that its fine texture
    does not alias."""
    if len(landmarks_px) != 5:
        return None
    pts = np.asarray(landmarks_px, dtype=np.float64)
    to_template = template_transform(pts)
    scale = math.hypot(to_template[0, 0], to_template[1, 0]) * PATCH_SCALE  # patch px / px
    if scale < 0.5:  # shrink the face's neighbourhood first (INTER_AREA), then warp
        lo = np.floor(pts.min(axis=0) - 0.6 * np.ptp(pts, axis=0).max()).astype(int)
        hi = np.ceil(pts.max(axis=0) + 0.6 * np.ptp(pts, axis=0).max()).astype(int)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, (image.shape[1], image.shape[0]))
        if np.any(hi - lo < 2):
            return None
        crop = image[lo[1]:hi[1], lo[0]:hi[0]]
        f = min(1.0, 2.0 * scale)
        small = cv2.resize(crop, (max(1, round(crop.shape[1] * f)),
                                  max(1, round(crop.shape[0] * f))), interpolation=cv2.INTER_AREA)
        fx, fy = small.shape[1] / crop.shape[1], small.shape[0] / crop.shape[0]
        to_template = to_template @ np.array([[1.0 / fx, 0.0, lo[0]], [0.0, 1.0 / fy, lo[1]],
                                              [0.0, 0.0, 1.0]])
        image = small
    mouth = _region(image, to_template, MOUTH_BOX)
    still = _region(image, to_template, STILL_BOX)
    # one contrast for both, so the still region's change is noise against the face's
    # contrast, not noise amplified by its own low contrast
    contrast = max(math.sqrt((float(np.mean(mouth**2)) * mouth.size
                              + float(np.mean(still**2)) * still.size)
                             / (mouth.size + still.size)), 1.0)
    return mouth / contrast, still / contrast


def patch_change(a: np.ndarray, b: np.ndarray, reach_px: int = 1) -> float:
    """Mean absolute difference of two normalised patches of the same region, at the best of
    the shifts by up to ``reach_px`` patch pixels: what landmark jitter moves is not change."""
    h, w = a.shape
    r = reach_px
    core = b[r:h - r, r:w - r]
    return min(float(np.mean(np.abs(a[r + dy:h - r + dy, r + dx:w - r + dx] - core)))
               for dy in range(-r, r + 1) for dx in range(-r, r + 1))


def activity_score(mouth_changes: list[float], still_changes: list[float],
                   gain: float) -> float | None:
    """``M / (M + gain * S)`` of the mean changes over a window; None if the window is
    empty."""
    if not mouth_changes:
        return None
    m = float(np.mean(mouth_changes))
    s = float(np.mean(still_changes))
    return m / (m + gain * s + EPS)


@dataclass
class _Track:
    """One face followed across frames: its last box, patches and recent changes."""

    box: tuple[float, float, float, float]
    stamp_s: float
    patches: tuple[np.ndarray, np.ndarray] | None
    changes: deque[tuple[float, float, float]] = field(default_factory=deque)  # t, mouth, still


def _centre_w(box: tuple[float, float, float, float]) -> tuple[float, float, float]:
    x, y, w, h = box
    return x + w / 2.0, y + h / 2.0, w


def pair_faces(previous: list[tuple[float, float, float, float]],
               current: list[tuple[float, float, float, float]], match_widths: float,
               match_scale: float) -> dict[int, int]:
    """Greedy nearest pairing of ``current`` boxes (x, y, w, h) to ``previous`` ones: index
    in current -> index in previous, for pairs whose centres are within ``match_widths``
    widths of each other and whose widths differ less than ``match_scale``-fold."""
    costs = []
    for i, c in enumerate(current):
        cu, cv, cw = _centre_w(c)
        for j, p in enumerate(previous):
            pu, pv, pw = _centre_w(p)
            ratio = max(cw, pw) / max(min(cw, pw), EPS)
            d = math.hypot(cu - pu, cv - pv) / max(cw, pw, EPS)
            if d < match_widths and ratio < match_scale:
                costs.append((d, i, j))
    costs.sort()
    out: dict[int, int] = {}
    used: set[int] = set()
    for _, i, j in costs:
        if i not in out and j not in used:
            out[i] = j
            used.add(j)
    return out


class MouthTracker:
    """Visual speech activity of the faces of one camera, frame after frame."""

    def __init__(self, settings: MouthSettings | None = None) -> None:
        self.settings = settings or MouthSettings()
        self._tracks: list[_Track] = []

    def update(self, stamp_s: float, image: np.ndarray, dets: list[Detection]
               ) -> list[float | None]:
        """The score in [0, 1] of each of ``dets`` found in ``image`` at ``stamp_s`` (None for
        a face new to the tracker or without landmarks)."""
        st = self.settings
        live = [t for t in self._tracks if stamp_s - t.stamp_s <= st.max_gap_s]
        boxes = [(d.x_px, d.y_px, d.w_px, d.h_px) for d in dets]
        pairs = pair_faces([t.box for t in live], boxes, st.match_widths, st.match_scale)
        tracks: list[_Track] = []
        scores: list[float | None] = []
        for i, (det, box) in enumerate(zip(dets, boxes)):
            patches = mouth_patches(image, det.landmarks_px)
            old = live[pairs[i]] if i in pairs else None
            track = _Track(box, stamp_s, patches)
            if old is not None and patches is not None and old.patches is not None:
                track.changes = old.changes
                track.changes.append((stamp_s, patch_change(patches[0], old.patches[0]),
                                      patch_change(patches[1], old.patches[1])))
            while track.changes and track.changes[0][0] <= stamp_s - st.window_s:
                track.changes.popleft()
            tracks.append(track)
            scores.append(activity_score([c[1] for c in track.changes],
                                         [c[2] for c in track.changes], st.gain)
                          if patches is not None else None)
        paired = set(pairs.values())  # a face missed this frame may be found again in the next
        self._tracks = tracks + [t for j, t in enumerate(live) if j not in paired]
        return scores
