"""Pure converters from the robot's state to Foxglove messages: a camera frame's annotations
(face boxes, track ids and ranges, the focus, another camera's field) and the 3-D scene (the
robot's head and gaze ray, the tracked people with their uncertainty, the truth, the exhibits,
the pointing ray, the sound's direction). No I/O: the view and the log encode what these give.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import foxglove.messages as fm
import numpy as np

from app.logs.messages import stamp_ns
from app.view.geometry import (
    Quat,
    Vec3,
    direction_quaternion,
    ellipsoid,
    nearest_track,
)

WORLD_FRAME = "world"
FOCUS = (1.0, 0.15, 0.15, 1.0)
FACE = (0.2, 0.9, 0.2, 1.0)
UNTRACKED = (1.0, 0.85, 0.1, 1.0)
FIELD = (0.1, 0.85, 1.0, 1.0)
SPEAKING = (1.0, 0.6, 0.0, 1.0)
VOICE_ONLY = (0.7, 0.3, 1.0, 1.0)
TENTATIVE = (0.6, 0.6, 0.6, 1.0)
TRUTH = (0.2, 0.4, 1.0, 1.0)
EXHIBIT = (0.55, 0.35, 0.15, 1.0)
ROBOT = (0.75, 0.75, 0.8, 1.0)
GAZE = (1.0, 0.15, 0.15, 1.0)
POINTING = (1.0, 0.55, 0.0, 1.0)
SOUND = (0.9, 0.1, 0.9, 1.0)


def timestamp(stamp_s: float) -> fm.Timestamp:
    """A Foxglove timestamp of a stamp in seconds (>= 0)."""
    sec, nsec = divmod(stamp_ns(stamp_s), 1_000_000_000)
    return fm.Timestamp(sec, nsec)


def color(rgba: tuple[float, float, float, float]) -> fm.Color:
    """A Foxglove colour of (r, g, b, a) in [0, 1]."""
    r, g, b, a = rgba
    return fm.Color(r=r, g=g, b=b, a=a)


def pose(position_m: Sequence[float], q: Quat = (0.0, 0.0, 0.0, 1.0)) -> fm.Pose:
    """A Foxglove pose of a position and a quaternion (x, y, z, w)."""
    x, y, z = (float(v) for v in position_m)
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z),
                   orientation=fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))


def vec3(size: Sequence[float]) -> fm.Vector3:
    """A Foxglove vector of three numbers."""
    x, y, z = (float(v) for v in size)
    return fm.Vector3(x=x, y=y, z=z)


@dataclass(frozen=True)
class Box:
    """A face box drawn on an image: pixels (x, y, w, h), its track (None: none near), range,
    and whether it is the focus."""

    box_px: tuple[float, float, float, float]
    track_id: int | None
    range_m: float
    focus: bool


def face_boxes(result: Any, tracks: Mapping[int, Vec3], focus_id: int | None) -> list[Box]:
    """The boxes of one camera frame (a FrameResult), each with the track nearest its face."""
    boxes = []
    for det, m in zip(result.detections, result.measurements):
        tid = nearest_track(tracks, m.position_m())
        boxes.append(Box((det.x_px, det.y_px, det.w_px, det.h_px), tid, float(m.range_m),
                         tid is not None and tid == focus_id))
    return boxes


def annotations(stamp_s: float, camera: str, boxes: Sequence[Box],
                fields: Mapping[str, Sequence[tuple[float, float]]] = {},  # noqa: B006
                caption: str | None = None) -> fm.ImageAnnotations:
    """One image's annotations: each box (red: the focus), labelled ``#id range``; the
    fields of other cameras (``fields``: camera name -> the loop of its border, pixels)
    named at their first corner; the camera's name and ``caption`` at the top left."""
    t = timestamp(stamp_s)
    points, texts = [], []
    for b in boxes:
        x, y, w, h = b.box_px
        rgba = FOCUS if b.focus else FACE if b.track_id is not None else UNTRACKED
        corners = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
        points.append(fm.PointsAnnotation(
            timestamp=t, type=fm.PointsAnnotationType.LineLoop,
            points=[fm.Point2(x=float(u), y=float(v)) for u, v in corners],
            outline_color=color(rgba), thickness=3.0 if b.focus else 2.0))
        label = f"#{b.track_id}" if b.track_id is not None else "?"
        texts.append(fm.TextAnnotation(
            timestamp=t, position=fm.Point2(x=float(x), y=float(max(0.0, y - 18))),
            text=f"{label} {b.range_m:.1f} m" + (" focus" if b.focus else ""), font_size=14.0,
            text_color=color(rgba), background_color=color((0.0, 0.0, 0.0, 0.5))))
    for name, loop in fields.items():
        if not loop:
            continue
        points.append(fm.PointsAnnotation(
            timestamp=t, type=fm.PointsAnnotationType.LineLoop,
            points=[fm.Point2(x=u, y=v) for u, v in loop], outline_color=color(FIELD),
            thickness=2.0))
        u0, v0 = min(loop, key=lambda p: p[0] + p[1])
        texts.append(fm.TextAnnotation(
            timestamp=t, position=fm.Point2(x=u0 + 4, y=v0 + 4), text=f"{name} camera",
            font_size=12.0, text_color=color(FIELD)))
    head = f"{camera}  t={stamp_s:.2f} s" + (f"  {caption}" if caption else "")
    texts.append(fm.TextAnnotation(
        timestamp=t, position=fm.Point2(x=8.0, y=8.0), text=head, font_size=14.0,
        text_color=color((1.0, 1.0, 1.0, 1.0)), background_color=color((0.0, 0.0, 0.0, 0.5))))
    return fm.ImageAnnotations(points=points, texts=texts)


@dataclass(frozen=True)
class Head:
    """The robot's head pose for the scene: the neck, the two eyes, the wide camera's
    position and viewing direction (unit), the spine and the shoulders (by arm side)."""

    neck_m: Vec3
    eyes_m: tuple[Vec3, Vec3]
    neck_yaw_rad: float
    camera_m: Vec3
    view_dir: Vec3
    shoulders_m: Mapping[str, Vec3]


@dataclass(frozen=True)
class Person:
    """A tracked person for the scene (from the belief's PersonEstimate)."""

    track_id: int
    position_m: Vec3
    covariance: Any
    status: str
    speaking: bool
    voice_only: bool


def _text(position_m: Sequence[float], text: str, rgba, size: float = 14.0) -> fm.TextPrimitive:
    return fm.TextPrimitive(pose=pose(position_m), billboard=True, font_size=size,
                            scale_invariant=True, color=color(rgba), text=text)


def _entity(t: fm.Timestamp, name: str, **parts: Any) -> fm.SceneEntity:
    return fm.SceneEntity(timestamp=t, frame_id=WORLD_FRAME, id=name, **parts)


def _line(points: Sequence[Sequence[float]], rgba, thickness: float = 3.0) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, thickness=thickness,
                            scale_invariant=True, points=[fm.Point3(x=float(p[0]), y=float(p[1]),
                                                                    z=float(p[2])) for p in points],
                            color=color(rgba))


def _arrow(origin_m: Sequence[float], direction: Sequence[float], length_m: float, rgba
           ) -> fm.ArrowPrimitive:
    return fm.ArrowPrimitive(pose=pose(origin_m, direction_quaternion(direction)),
                             shaft_length=length_m, shaft_diameter=0.02, head_length=0.1,
                             head_diameter=0.06, color=color(rgba))


def robot_entities(t: fm.Timestamp, head: Head, gaze_m: Vec3 | None, gaze_label: str,
                   pointing: tuple[str, Vec3] | None) -> list[fm.SceneEntity]:
    """The robot: trunk and head, eyes, the gaze ray (the wide camera's axis out to the gaze
    target's distance) and a line to the target; the pointing ray from the shoulder."""
    nx, ny, nz = head.neck_m
    yaw_q = (0.0, 0.0, math.sin(head.neck_yaw_rad / 2), math.cos(head.neck_yaw_rad / 2))
    body = _entity(t, "robot", cubes=[
        fm.CubePrimitive(pose=pose((nx, ny, nz / 2 - 0.1)), size=vec3((0.25, 0.35, nz - 0.2)),
                         color=color(ROBOT)),
        fm.CubePrimitive(pose=pose((nx, ny, nz + 0.08), yaw_q), size=vec3((0.2, 0.22, 0.24)),
                         color=color(ROBOT))],
        spheres=[fm.SpherePrimitive(pose=pose(e), size=vec3((0.05, 0.05, 0.05)),
                                    color=color((1.0, 1.0, 1.0, 1.0))) for e in head.eyes_m])
    reach = 2.0 if gaze_m is None else max(0.3, math.dist(head.camera_m, gaze_m))
    gaze_parts: dict[str, Any] = {"arrows": [_arrow(head.camera_m, head.view_dir, reach, GAZE)]}
    if gaze_m is not None:
        gaze_parts["lines"] = [_line([head.camera_m, gaze_m], (1.0, 0.5, 0.5, 0.6), 1.5)]
        gaze_parts["texts"] = [_text(gaze_m, gaze_label, GAZE, 12.0)]
    entities = [body, _entity(t, "gaze", **gaze_parts)]
    if pointing is not None:
        exhibit, target = pointing
        shoulder = next(iter(head.shoulders_m.values()), head.neck_m)
        entities.append(_entity(t, "pointing", lines=[_line([shoulder, target], POINTING, 5.0)],
                                texts=[_text(target, f"pointing: {exhibit}", POINTING)]))
    return entities


def person_entities(t: fm.Timestamp, persons: Sequence[Person], focus_id: int | None
                    ) -> list[fm.SceneEntity]:
    """Each tracked person: a sphere (red the focus, orange speaking, purple heard only, grey
    tentative), its 2-sigma uncertainty ellipsoid, and a label with id and speaking."""
    entities = []
    for p in persons:
        rgba = (FOCUS if p.track_id == focus_id else VOICE_ONLY if p.voice_only
                else SPEAKING if p.speaking else TENTATIVE if p.status == "tentative" else FACE)
        size, q = ellipsoid(p.covariance)
        label = f"#{p.track_id}" + (" speaking" if p.speaking else "") + (
            " (heard)" if p.voice_only else "") + (" focus" if p.track_id == focus_id else "")
        x, y, z = p.position_m
        entities.append(_entity(
            t, f"person/{p.track_id}",
            spheres=[fm.SpherePrimitive(pose=pose(p.position_m), size=vec3((0.18, 0.18, 0.18)),
                                        color=color(rgba)),
                     fm.SpherePrimitive(pose=pose(p.position_m, q),
                                        size=vec3(tuple(min(s, 6.0) for s in size)),
                                        color=color((rgba[0], rgba[1], rgba[2], 0.2)))],
            texts=[_text((x, y, z + 0.3), label, rgba)]))
    return entities


def truth_entities(t: fm.Timestamp, truth: Sequence[Any]) -> list[fm.SceneEntity]:
    """The simulated people where they really are (blue cubes with their names)."""
    return [_entity(t, f"truth/{p.name}", cubes=[fm.CubePrimitive(
                pose=pose(p.position_m), size=vec3((0.12, 0.12, 0.12)), color=color(TRUTH))],
                texts=[_text((p.position_m[0], p.position_m[1], p.position_m[2] - 0.25),
                             p.name + (" (speaking)" if p.speaking else ""), TRUTH, 12.0)])
            for p in truth]


def exhibit_entities(t: fm.Timestamp, exhibits: Sequence[Any]) -> list[fm.SceneEntity]:
    """The exhibits (brown cubes with their names)."""
    return [_entity(t, f"exhibit/{e.name}", cubes=[fm.CubePrimitive(
                pose=pose(e.position_m), size=vec3((0.25, 0.25, 0.25)), color=color(EXHIBIT))],
                texts=[_text((e.position_m[0], e.position_m[1], e.position_m[2] + 0.3), e.name,
                             EXHIBIT)])
            for e in exhibits]


def sound_entity(t: fm.Timestamp, origin_m: Sequence[float], azimuth_rad: float
                 ) -> fm.SceneEntity:
    """The direction of the last voiced sound: an arrow from the microphones, level."""
    d = (math.cos(azimuth_rad), math.sin(azimuth_rad), 0.0)
    return _entity(t, "sound", arrows=[_arrow(origin_m, d, 1.5, SOUND)])


def floor_entity(t: fm.Timestamp, origin_m: Sequence[float] = (0.0, 0.0, 0.0),
                 extent_m: float = 6.0) -> fm.SceneEntity:
    """A 1 m grid on the floor in front of the robot, for scale."""
    ox, oy, _ = origin_m
    lines = []
    for k in np.arange(-extent_m, extent_m + 0.5, 1.0):
        lines.append(_line([(ox, oy + k, 0.0), (ox + extent_m, oy + k, 0.0)],
                           (0.5, 0.5, 0.5, 0.4), 1.0))
    for k in np.arange(0.0, extent_m + 0.5, 1.0):
        lines.append(_line([(ox + k, oy - extent_m, 0.0), (ox + k, oy + extent_m, 0.0)],
                           (0.5, 0.5, 0.5, 0.4), 1.0))
    return _entity(t, "floor", lines=lines)


def scene(stamp_s: float, entities: Sequence[fm.SceneEntity]) -> fm.SceneUpdate:
    """A whole scene: everything earlier removed, ``entities`` drawn."""
    t = timestamp(stamp_s)
    return fm.SceneUpdate(deletions=[fm.SceneEntityDeletion(
        timestamp=t, type=fm.SceneEntityDeletionType.All)], entities=list(entities))
