"""Visual speech activity: how much the mouth of each detected face moves, frame to frame.

Sound direction alone does not tell which visible face talks in a reverberant room; the
mouth's motion is independent evidence. Each face is aligned by YuNet's five landmarks (a
similarity transform fitted to a fixed template, so the robot's own eye motion, which moves
and scales the face in the image, cancels), and three small grayscale patches are cut: the
upper face (brows to nose), the mouth, and a still region (nose and cheeks). Between two
frames of the same face the landmarks jitter by about a pixel, as much as a mouth moves, so
the alignment's rotation and scale are steadied over frames and the shift is refined by phase
correlation of the upper face against the previous frame's. The change of a region is the
mean absolute difference of its patches, zero mean and normalised by the face's contrast (at
the best shift by a patch pixel); the still region's change measures what noise, resampling
and misalignment alone give. Over a short window (by the frames' stamps) the score is
``M / (M + gain * S)`` of the mean mouth change M and the mean still change S: about 0.3 for
a still mouth, towards 1 for one that moves much more than the rest of the face. A face seen
for the first time, or without landmarks, has no score (None). Faces pair with the previous
frame's by their boxes, carried by the camera's own rotation when the caller knows it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np
from numpy.lib.stride_tricks import as_strided

from perception.faces import Detection, Point

# The five landmarks (right eye, left eye, nose tip, right and left mouth corner) of a
# frontal face in a 112 x 112 template (the common ArcFace alignment template).
TEMPLATE = np.array([[38.29, 51.70], [73.53, 51.50], [56.03, 71.74], [41.55, 92.37],
                     [70.73, 92.20]])
# Template regions (x0, y0, x1, y1): the mouth with room for the jaw to drop, and a still
# region from below the eyes to above the upper lip (nose and cheeks; no eyes, which blink).
MOUTH_BOX = (30.0, 80.0, 82.0, 108.0)
STILL_BOX = (32.0, 58.0, 80.0, 80.0)
UPPER_BOX = (20.0, 34.0, 92.0, 80.0)  # brows, eyes and nose: what registers frame to frame
MIN_RESPONSE = 0.1  # phase correlation weaker than this is not trusted
MAX_SHIFT_PX = 4.0  # nor a shift (patch px) larger than this
PATCH_SCALE = 0.5  # patch pixels per template unit: the mouth patch is 26 x 14 px
EPS = 1e-6
# the template's own centroid and its landmarks about it, which every alignment fits to
_TEMPLATE_MEAN = TEMPLATE.mean(axis=0)
_TEMPLATE_C = (TEMPLATE - _TEMPLATE_MEAN) @ np.array([1.0, 1j])  # x + iy


@dataclass(frozen=True)
class MouthSettings:
    """Tracker settings: ``window_s`` of smoothing; a face pairs with the previous frame's
    nearest one whose centre moved less than ``match_widths`` box widths and whose width
    changed less than ``match_scale``-fold; a track unseen for ``max_gap_s`` is dropped;
    ``gain`` weighs the still region's change (a still mouth scores about 1 / (1 + gain));
    ``steady``: how far the alignment's rotation and scale follow the landmarks each frame."""

    window_s: float = 0.3
    match_widths: float = 0.6
    match_scale: float = 1.5
    max_gap_s: float = 0.2
    gain: float = 2.0
    steady: float = 0.1


def template_transform(landmarks_px: tuple[Point, ...] | np.ndarray) -> np.ndarray:
    """The 2x3 similarity (rotation, uniform scale, shift) that maps image pixels to template
    units, fitted in least squares to the five landmarks (Umeyama's closed form)."""
    src = np.asarray(landmarks_px, dtype=np.float64).reshape(5, 2)
    ms, mt = _mean_rows(src), _TEMPLATE_MEAN
    a = src - ms
    # complex form: b = z * a with z = s * exp(i theta) minimising |b - z a|^2
    ac = a[:, 0] + 1j * a[:, 1]
    z = complex(np.vdot(ac, _TEMPLATE_C) / max(float(np.vdot(ac, ac).real), EPS))
    rot = np.array([[z.real, -z.imag], [z.imag, z.real]])
    out = np.empty((2, 3))
    out[:, :2] = rot
    out[:, 2] = mt - rot @ ms
    return out


def _mean_rows(points: np.ndarray) -> np.ndarray:
    """``points.mean(axis=0)`` to the bit (numpy's sum, then the division), without the
    wrapper's checks, which cost more than the sum of five points."""
    return np.add.reduce(points, axis=0) / points.shape[0]


def _zero_mean(patch: np.ndarray) -> np.ndarray:
    """``patch`` (uint8) as float32 less its mean, ``p - p.mean()`` to the bit: numpy's
    float32 sum divided in float64 as ``ndarray.mean`` does, subtracted in place."""
    p = patch.astype(np.float32)
    p -= np.float32(float(np.add.reduce(p, axis=None)) / p.size)
    return p


@lru_cache(maxsize=8)
def _cut(box: tuple[float, float, float, float]) -> tuple[np.ndarray, tuple[int, int]]:
    """The template region ``box``'s corner in patch pixels and its patch's size."""
    x0, y0, x1, y1 = box
    corner = np.array([x0 * PATCH_SCALE, y0 * PATCH_SCALE])
    corner.flags.writeable = False
    return corner, (round((x1 - x0) * PATCH_SCALE), round((y1 - y0) * PATCH_SCALE))


def _region(image: np.ndarray, to_patch: np.ndarray, box: tuple[float, float, float, float]
            ) -> np.ndarray:
    """The template region ``box`` of ``image`` as a float grayscale patch at PATCH_SCALE,
    zero mean; ``to_patch``: the image's transform to template units times PATCH_SCALE."""
    corner, size = _cut(box)
    out = to_patch.copy()
    out[:, 2] -= corner
    patch = cv2.warpAffine(image, out, size, flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)
    if patch.ndim == 3:
        patch = cv2.cvtColor(patch, cv2.COLOR_BGR2GRAY)
    return _zero_mean(patch)


@dataclass(frozen=True)
class FacePatches:
    """A face's patches in one frame, zero mean: ``upper`` (brows to nose, which speech does
    not move: the next frame registers against it), ``mouth`` and ``still``, these two
    normalised by their common contrast, so that the still region's change is noise against
    the face's contrast rather than noise amplified by its own low contrast."""

    upper: np.ndarray
    mouth: np.ndarray
    still: np.ndarray


def steady_transform(current: np.ndarray, previous: np.ndarray, centroid_px: np.ndarray,
                     alpha: float) -> np.ndarray:
    """``current`` with its rotation and scale moved only ``alpha`` of the way from
    ``previous``'s, still mapping the landmarks' centroid where ``current`` does: between two
    frames a face mostly shifts, while the fitted rotation and scale jitter with the
    landmarks, and a jitter of a degree misplaces the mouth as much as speech moves it."""
    linear = previous[:, :2] + alpha * (current[:, :2] - previous[:, :2])
    target = current[:, :2] @ centroid_px + current[:, 2]
    out = np.empty((2, 3))
    out[:, :2] = linear
    out[:, 2] = target - linear @ centroid_px
    return out


def face_view(image: np.ndarray, landmarks_px: np.ndarray, to_template: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray] | None:
    """The image to cut the face's patches from and its transform to template units: a face
    larger than the patches is first shrunk by area averaging so its fine texture does not
    alias. None for a face outside the image."""
    scale = math.hypot(to_template[0, 0], to_template[1, 0]) * PATCH_SCALE  # patch px / px
    if scale >= 0.5:
        return image, to_template
    reach = 0.6 * float(np.ptp(landmarks_px, axis=0).max())
    lo = np.maximum(np.floor(landmarks_px.min(axis=0) - reach).astype(int), 0)
    hi = np.minimum(np.ceil(landmarks_px.max(axis=0) + reach).astype(int),
                    (image.shape[1], image.shape[0]))
    if np.any(hi - lo < 2):
        return None
    crop = image[lo[1]:hi[1], lo[0]:hi[0]]
    f = 2.0 * scale
    small = cv2.resize(crop, (max(1, round(crop.shape[1] * f)), max(1, round(crop.shape[0] * f))),
                       interpolation=cv2.INTER_AREA)
    fx, fy = small.shape[1] / crop.shape[1], small.shape[0] / crop.shape[0]
    back = np.array([[1.0 / fx, 0.0, lo[0]], [0.0, 1.0 / fy, lo[1]], [0.0, 0.0, 1.0]])
    return small, to_template @ back


def cut_patches(view: np.ndarray, to_template: np.ndarray) -> FacePatches:
    """The face's patches from ``view`` by ``to_template`` (see ``face_view``)."""
    to_patch = PATCH_SCALE * to_template  # exact: a power of two
    return FacePatches(_region(view, to_patch, UPPER_BOX), *_mouth_still(view, to_patch))


def _mouth_still(view: np.ndarray, to_patch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mouth and still patches of ``cut_patches`` (``to_patch``: its transform times
    PATCH_SCALE), alone where a registered face needs no upper patch again."""
    mouth = _region(view, to_patch, MOUTH_BOX)
    still = _region(view, to_patch, STILL_BOX)
    contrast = max(math.sqrt((float(np.add.reduce(mouth * mouth, axis=None))
                              + float(np.add.reduce(still * still, axis=None)))
                             / (mouth.size + still.size)), 1.0)
    return mouth / contrast, still / contrast


def mouth_patches(image: np.ndarray, landmarks_px: tuple[Point, ...]) -> FacePatches | None:
    """The patches of the face with ``landmarks_px`` in ``image`` (BGR or gray), aligned by
    its landmarks alone; None without the five landmarks."""
    if len(landmarks_px) != 5:
        return None
    pts = np.asarray(landmarks_px, dtype=np.float64)
    view = face_view(image, pts, template_transform(pts))
    return None if view is None else cut_patches(*view)


def register(previous: np.ndarray, current: np.ndarray) -> tuple[float, float]:
    """The shift (dx, dy) in patch pixels by which ``current`` shows ``previous`` moved
    (current(x) ~ previous(x - shift)), by phase correlation; (0, 0) if the match is weak or
    implausibly far, so a bad registration falls back to the landmarks' alignment."""
    (dx, dy), response = cv2.phaseCorrelate(previous, current, _hanning(previous.shape))
    if not response >= MIN_RESPONSE or not math.hypot(dx, dy) <= MAX_SHIFT_PX:  # NaN too
        return 0.0, 0.0
    return float(dx), float(dy)


@lru_cache(maxsize=8)
def _hanning(shape: tuple[int, int]) -> np.ndarray:
    return cv2.createHanningWindow((shape[1], shape[0]), cv2.CV_32F)


def shifted(to_template: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``to_template`` moved so that its patches shift by (-dx, -dy) patch pixels, undoing
    a shift ``register`` found."""
    out = to_template.copy()
    out[:, 2] -= (dx / PATCH_SCALE, dy / PATCH_SCALE)
    return out


def patch_change(a: np.ndarray, b: np.ndarray, reach_px: int = 1) -> float:
    """Mean absolute difference of two normalised patches of the same region, at the best of
    the shifts by up to ``reach_px`` patch pixels: what landmark jitter moves is not change."""
    h, w = a.shape
    r = reach_px
    core = b[r:h - r, r:w - r]
    # every shift's differences at once (a third of the time of one by one); each row's sum
    # in the order np.mean sums a shift's, so the result is the same to the bit
    # (the windows as sliding_window_view gives them, without its checks and wrapping:
    # a contiguous patch's own memory read with its strides twice)
    n = 2 * r + 1
    shape = (n, n) + core.shape
    windows = (np.ndarray(shape, a.dtype, a, 0, a.strides * 2) if a.flags.c_contiguous
               else as_strided(a, shape, a.strides * 2, writeable=False))
    diffs = windows - core
    np.abs(diffs, out=diffs)
    sums = np.add.reduce(diffs.reshape(n * n, -1), axis=1)
    return float(sums.min() / core.size)


def activity_score(mouth_changes: list[float], still_changes: list[float],
                   gain: float) -> float | None:
    """``M / (M + gain * S)`` of the mean changes over a window; None if the window is
    empty."""
    if not mouth_changes:
        return None
    # np.mean to the bit: numpy's sum, divided as a float
    m = float(np.add.reduce(np.array(mouth_changes))) / len(mouth_changes)
    s = float(np.add.reduce(np.array(still_changes))) / len(still_changes)
    return m / (m + gain * s + EPS)


@dataclass
class _Track:
    """One face followed across frames: its last box, transform to the template, patches and
    recent changes (stamp_s, mouth, still)."""

    box: tuple[float, float, float, float]
    stamp_s: float
    to_template: np.ndarray | None = None
    patches: FacePatches | None = None
    changes: deque[tuple[float, float, float]] = field(default_factory=deque)


def _centre_w(box: tuple[float, float, float, float]) -> tuple[float, float, float]:
    x, y, w, h = box
    return x + w / 2.0, y + h / 2.0, w


def moved_box(box: tuple[float, float, float, float], homography: np.ndarray | None
              ) -> tuple[float, float, float, float]:
    """``box`` with its centre carried by ``homography`` (previous frame's pixels to this
    frame's: the camera's own rotation), its size kept."""
    if homography is None:
        return box
    u, v, _ = _centre_w(box)
    p = homography @ np.array([u, v, 1.0])
    if p[2] <= EPS:
        return box
    return (p[0] / p[2] - box[2] / 2.0, p[1] / p[2] - box[3] / 2.0, box[2], box[3])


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

    def update(self, stamp_s: float, image: np.ndarray, dets: list[Detection],
               motion: np.ndarray | None = None) -> list[float | None]:
        """The score in [0, 1] of each of ``dets`` found in ``image`` at ``stamp_s`` (None for
        a face new to the tracker or without landmarks). ``motion``: the homography from the
        previous frame's pixels to this one's by the camera's rotation between them, if
        known, so that faces pair across the eyes' saccades."""
        st = self.settings
        live = [t for t in self._tracks if stamp_s - t.stamp_s <= st.max_gap_s]
        boxes = [(d.x_px, d.y_px, d.w_px, d.h_px) for d in dets]
        pairs = pair_faces([moved_box(t.box, motion) for t in live], boxes, st.match_widths,
                           st.match_scale)
        tracks: list[_Track] = []
        scores: list[float | None] = []
        for i, (det, box) in enumerate(zip(dets, boxes)):
            old = live[pairs[i]] if i in pairs else None
            track = self._follow(stamp_s, image, det, box, old)
            while track.changes and track.changes[0][0] <= stamp_s - st.window_s:
                track.changes.popleft()
            tracks.append(track)
            scores.append(None if track.patches is None else activity_score(
                [c[1] for c in track.changes], [c[2] for c in track.changes], st.gain))
        paired = set(pairs.values())  # a face missed this frame may be found again in the next
        self._tracks = tracks + [t for j, t in enumerate(live) if j not in paired]
        return scores

    def _follow(self, stamp_s: float, image: np.ndarray, det: Detection,
                box: tuple[float, float, float, float], old: _Track | None) -> _Track:
        """The track of ``det``: its patches, and its change since ``old`` if that is the same
        face's track with patches."""
        if len(det.landmarks_px) != 5:
            return _Track(box, stamp_s)
        pts = np.asarray(det.landmarks_px, dtype=np.float64)
        to_template = template_transform(pts)
        if old is not None and old.to_template is not None:
            to_template = steady_transform(to_template, old.to_template, _mean_rows(pts),
                                           self.settings.steady)
        view = face_view(image, pts, to_template)
        if view is None:
            return _Track(box, stamp_s)
        patches = cut_patches(*view)
        track = _Track(box, stamp_s, to_template, patches)
        before = old.patches if old is not None else None
        if before is None or before.upper.shape != patches.upper.shape:
            return track
        dx, dy = register(before.upper, patches.upper)
        mouth, still = (patches.mouth, patches.still) if dx == dy == 0.0 else _mouth_still(
            view[0], PATCH_SCALE * shifted(view[1], dx, dy))  # the upper patch is not compared
        track.changes = old.changes  # type: ignore[union-attr]
        track.changes.append((stamp_s, patch_change(mouth, before.mouth),
                              patch_change(still, before.still)))
        return track
