"""Camera images of the simulated world: a plain room and simply drawn people.

Each person is a body under a head whose face (skin ellipse, eyes with irises, eyebrows, nose
shading, mouth, hair) the real YuNet detector finds, or a real photograph's face
(``app.sim.photo_face``), so simulation exercises the same detector
and camera geometry as the robot. Sizes follow the pinhole model: a face ``face_width_m``
wide at depth ``d`` is ``fx * face_width_m / d`` pixels wide; the face is about 1.3 times as
tall as wide (times the pixel aspect fy / fx). People are drawn far to near, so near people
hide far ones. Drawing uses OpenCV primitives with sub-pixel coordinates (a few milliseconds
per frame).
"""

from __future__ import annotations

import functools
import zlib
from collections.abc import Sequence

import cv2
import numpy as np

from app.sim.photo_face import draw_photo_face
from app.sim.world import PersonState
from config.schema import Exhibit
from gaze.kinematics import Pose
from perception.camera_model import CameraModel

_SHIFT = 4  # sub-pixel bits of the drawing calls
_ONE = 1 << _SHIFT
_NEAR_M = 0.15  # nearer than this (in depth) a person is not drawn
_FACE_ASPECT = 1.3  # face height / width
_DRAW_SHIFT = 0.07  # the drawn face sits this many face heights above its true centre
_WALL_M = 5.0  # the back wall's distance when no room is given
_SHIRTS = ((120, 60, 40), (40, 90, 40), (50, 50, 140), (90, 90, 90), (130, 100, 30),
           (60, 40, 100))
_PANTS = (50, 40, 35)
_HAIR = ((30, 40, 60), (20, 25, 30), (40, 80, 120), (25, 35, 45))
_NOISE_PAD = 32
EXHIBIT_SIZE_M = 0.25  # exhibits are drawn as boxes this wide


def project_face(cam_model: CameraModel, pose: Pose, position_m: Sequence[float],
                 face_width_m: float) -> tuple[float, float, float] | None:
    """Pixel centre (u, v) and width w_px of a face at ``position_m`` seen by a camera at
    ``pose``; None if it is behind the camera or lies wholly outside the image."""
    local = pose.to_local(position_m)
    if local[0] <= _NEAR_M:
        return None
    u, v = cam_model.ray_to_pixel(local)[0]
    w = cam_model.fx * face_width_m / float(local[0])
    h = w * _FACE_ASPECT * cam_model.fy / cam_model.fx
    if (u + w / 2 < 0 or u - w / 2 > cam_model.width_px - 1
            or v + h / 2 < 0 or v - h / 2 > cam_model.height_px - 1):
        return None
    return float(u), float(v), float(w)


class _Noise:
    """A fixed noise texture, cut at random offsets per frame (cheap sensor noise)."""

    def __init__(self) -> None:
        self._tiles: dict[tuple[int, int], np.ndarray] = {}

    def tile(self, h: int, w: int) -> np.ndarray:
        key = (h, w)
        if key not in self._tiles:
            rng = np.random.default_rng(12345)
            self._tiles[key] = rng.integers(0, 7, (h + _NOISE_PAD, w + _NOISE_PAD, 3),
                                            dtype=np.uint8)
        return self._tiles[key]


_NOISE = _Noise()


def _background(cam_model: CameraModel, pose: Pose, wall_m: float) -> np.ndarray:
    """The room's column (h, 3): a floor darkening with range and a wall lit from above, split
    where the camera's rays (through the image's centre column) meet the floor at the wall."""
    h = cam_model.height_px
    d = cam_model.centre_column_rays @ pose.rotation.T
    height = max(float(pose.position_m[2]), 0.05)
    horiz = np.hypot(d[:, 0], d[:, 1])
    down = d[:, 2] < -1e-6
    floor_range = np.where(down, height * horiz / np.maximum(-d[:, 2], 1e-6), np.inf)
    floor = floor_range < wall_m
    colour = np.empty((h, 3))
    shade = np.clip(floor_range / wall_m, 0.0, 1.0)[:, None]
    colour_floor = np.array([70.0, 95.0, 115.0]) * (1.15 - 0.35 * shade)
    wall_z = height + wall_m * d[:, 2] / np.maximum(horiz, 1e-6)
    lit = np.clip(wall_z / 3.0, 0.0, 1.0)[:, None]
    colour_wall = np.array([175.0, 185.0, 190.0]) * (0.8 + 0.2 * lit)
    colour[:] = np.where(floor[:, None], colour_floor, colour_wall)
    return np.clip(colour, 0, 255).astype(np.uint8)


def _spread(column: np.ndarray, width: int) -> np.ndarray:
    """The column (h, 3) repeated across ``width`` columns (h, width, 3): the filled part
    copied onto the rest, doubling each time (a few block copies; half the time of
    OpenCV's nearest-neighbour resize, which is five times faster than numpy's repeat)."""
    img = np.empty((column.shape[0], width, column.shape[1]), dtype=column.dtype)
    img[:, 0] = column
    done = 1
    while done < width:
        step = min(done, width - done)
        img[:, done:done + step] = img[:, :step]
        done += step
    return img


def _noisy_background(column: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The background's column spread across the rows, plus the noise."""
    img = _spread(column, noise.shape[1])
    return cv2.add(img, noise, dst=img)


_LIM = 1 << 20  # drawn coordinates and axes are clamped to this many pixels


def _pt(u: float, v: float) -> tuple[int, int]:
    """A point (u, v) in pixels as the drawing calls' fixed-point coordinates."""
    return (int(round(max(-_LIM, min(_LIM, u)) * _ONE)),
            int(round(max(-_LIM, min(_LIM, v)) * _ONE)))


def _ellipse(img: np.ndarray, u: float, v: float, a: float, b: float, colour: tuple,
             angle: float = 0.0) -> None:
    """A filled, anti-aliased ellipse at (u, v) with half-axes a, b (at least half a pixel)."""
    cv2.ellipse(img, _pt(u, v), (int(round(min(_LIM, max(a, 0.5)) * _ONE)),
                                 int(round(min(_LIM, max(b, 0.5)) * _ONE))),
                angle, 0, 360, colour, -1, cv2.LINE_AA, _SHIFT)


def _rect(img: np.ndarray, u0: float, v0: float, u1: float, v1: float, colour: tuple) -> None:
    """A filled, anti-aliased axis-aligned rectangle."""
    p0, p1 = _pt(u0, v0), _pt(u1, v1)
    pts = np.array([p0, (p1[0], p0[1]), p1, (p0[0], p1[1])], dtype=np.int32)
    cv2.fillConvexPoly(img, pts, colour, cv2.LINE_AA, _SHIFT)


@functools.lru_cache(maxsize=256)
def _scaled(colour: tuple[int, ...], f: float) -> tuple[int, int, int]:
    """``colour`` times ``f``, clipped to 0..255 (cached: the people's few colours)."""
    return tuple(int(max(0, min(255, c * f))) for c in colour)  # type: ignore[return-value]


def _draw_person(img: np.ndarray, person: PersonState, u: float, v: float, w: float,
                 v_shoulder: float, v_hip: float, v_feet: float, fy_fx: float,
                 r: float) -> None:
    """One person: legs, torso, neck, hair, face and its features (w: face width, px; ``r``:
    the frame's random draw in [0, 1) for the mouth of a speaking person)."""
    h = w * _FACE_ASPECT * fy_fx
    v -= _DRAW_SHIFT * h  # YuNet's box runs brows to chin: centre it on the true face centre
    key = zlib.crc32(person.name.encode())
    shirt = _SHIRTS[key % len(_SHIRTS)]
    hair = _HAIR[(key >> 8) % len(_HAIR)]
    skin = tuple(int(c) for c in person.skin)
    torso_half = 1.45 * w
    _rect(img, u - 0.9 * w, v_hip, u + 0.9 * w, v_feet, _PANTS)
    _rect(img, u - torso_half, v_shoulder + 0.1 * h, u + torso_half, v_hip, shirt)
    _ellipse(img, u, v_shoulder + 0.1 * h, torso_half, 0.2 * h, shirt)
    _rect(img, u - 0.22 * w, v + 0.3 * h, u + 0.22 * w, v_shoulder + 0.05 * h,
          _scaled(skin, 0.85))
    # hair behind and above the face
    _ellipse(img, u, v - 0.1 * h, 0.56 * w, 0.5 * h, hair)
    _ellipse(img, u, v + 0.02 * h, 0.5 * w, 0.5 * h, skin)
    if person.face != "drawn":  # a photograph's face, its box centred on the true centre
        opening = (0.03 + 0.05 * r) if person.speaking else 0.0
        draw_photo_face(img, person.face, u, v + _DRAW_SHIFT * h, w, fy_fx, opening)
        return
    _ellipse(img, u, v - 0.36 * h, 0.42 * w, 0.15 * h, hair)
    # eyes: white, iris, pupil; eyebrows above
    eye_v = v - 0.06 * h
    for side in (-1.0, 1.0):
        eu = u + side * 0.2 * w
        _ellipse(img, eu, eye_v, 0.1 * w, 0.045 * h, (235, 235, 235))
        _ellipse(img, eu, eye_v, 0.045 * w, 0.045 * w * fy_fx, (60, 50, 40))
        _ellipse(img, eu, eye_v, 0.02 * w, 0.02 * w * fy_fx, (10, 10, 10))
        _ellipse(img, eu, eye_v - 0.09 * h, 0.12 * w, 0.02 * h, _scaled(hair, 0.9),
                 angle=-side * 8.0)
    # nose: a shaded ridge and its tip
    nose = _scaled(skin, 0.78)
    _ellipse(img, u, v + 0.06 * h, 0.05 * w, 0.11 * h, nose)
    _ellipse(img, u, v + 0.15 * h, 0.09 * w, 0.035 * h, _scaled(skin, 0.7))
    # mouth: open a bit wider while speaking
    open_h = (0.05 + 0.04 * r) if person.speaking else 0.018
    _ellipse(img, u, v + 0.29 * h, 0.15 * w, open_h * h, (60, 50, 150))
    if person.speaking:
        _ellipse(img, u, v + 0.29 * h, 0.1 * w, 0.6 * open_h * h, (30, 20, 60))


def _draw_exhibit(img: np.ndarray, u: float, v: float, size_px: float, v_floor: float,
                  colour: tuple[int, int, int]) -> None:
    """An exhibit: a box ``EXHIBIT_SIZE_M`` across on a grey stand down to the floor."""
    _rect(img, u - 0.2 * size_px, v, u + 0.2 * size_px, v_floor, (110, 110, 110))
    _rect(img, u - 0.5 * size_px, v - 0.5 * size_px, u + 0.5 * size_px, v + 0.5 * size_px,
          colour)
    _rect(img, u - 0.5 * size_px, v - 0.5 * size_px, u + 0.5 * size_px, v - 0.3 * size_px,
          _scaled(colour, 1.3))


def render(cam_model: CameraModel, pose: Pose, people: Sequence[PersonState],
           rng: np.random.Generator, wall_m: float = _WALL_M,
           exhibits: Sequence[Exhibit] = ()) -> np.ndarray:
    """The BGR (uint8) image of ``people`` (and ``exhibits``, boxes on stands) seen by a
    camera at ``pose`` (global frame), at the model's resolution, nearest in front.
    ``wall_m``: distance of the room's back wall (for the background)."""
    h, w = cam_model.height_px, cam_model.width_px
    dy, dx = (int(x) for x in rng.integers(0, _NOISE_PAD, 2))
    img = _noisy_background(_background(cam_model, pose, wall_m),
                            _NOISE.tile(h, w)[dy:dy + h, dx:dx + w])
    items: list[tuple[float, PersonState | Exhibit]] = []
    for item in (*people, *exhibits):
        local = pose.to_local(item.position_m)
        if local[0] > _NEAR_M:
            items.append((float(local[0]), item))
    if not items:
        return img
    items.sort(key=lambda entry: -entry[0])  # far to near
    pts = []
    for _, item in items:
        x, y, z = item.position_m
        for dz in (0.0, -0.2, -0.8):
            pts.append(pose.to_local((x, y, z + dz)))
        pts.append(pose.to_local((x, y, 0.0)))
    local_pts = np.array(pts)
    px = cam_model.ray_to_pixel(local_pts)
    px[local_pts[:, 0] < _NEAR_M, 1] = 4.0 * h  # a body point behind the camera: below
    fy_fx = cam_model.fy / cam_model.fx
    for i, (depth, item) in enumerate(items):
        (u, v), (_, v_sh), (_, v_hip), (_, v_feet) = px[4 * i: 4 * i + 4]
        if isinstance(item, Exhibit):
            size = cam_model.fx * EXHIBIT_SIZE_M / depth
            if -size < u < w + size:
                colour = _SHIRTS[(zlib.crc32(item.name.encode()) >> 4) % len(_SHIRTS)]
                _draw_exhibit(img, float(u), float(v), size, float(v_feet), colour)
            continue
        face_w = cam_model.fx * item.face_width_m / depth
        if u + 3 * face_w < 0 or u - 3 * face_w > w:
            continue
        r = float(rng.random()) if item.speaking else 0.0
        _draw_person(img, item, float(u), float(v), face_w, float(v_sh), float(v_hip),
                     float(v_feet), fy_fx, r)
    return img
