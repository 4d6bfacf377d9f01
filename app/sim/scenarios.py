"""Synthetic ground truth for the belief: people moving along paths, a head that moves, and the
faces and sounds the cameras and the microphone pair would report, deterministic per seed.

Faces follow ``perception.face_measurement``: a face is detected (with ``miss_probability``
of not being) when it is in a camera's view, not hidden behind a nearer person and at least
the camera's ``min_face_px`` wide; its bearing noise is 8 % of the box width over fx, its range
noise the 12.8 % of the face-width spread and box noise combined, and the covariance is what
perception would attach. Sounds are 20 ms blocks from the speaking people: the cone angle
about the microphone axis from the true 3-D mouth position, with the pair on its link.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from attention.belief import Belief
from attention.metrics import Frame, TrackingMetrics, tracking_metrics
from attention.visibility import CameraView, camera_view
from config.schema import RobotConfig
from gaze.kinematics import GazeAngles, link_pose
from perception.camera_model import CameraModel
from perception.measurements import FaceMeasurement, SoundMeasurement

Vec3 = tuple[float, float, float]
SMOOTHING_S = 0.8  # people speed up and slow down within about this time


def _lerp(times: Sequence[float], values: Sequence[np.ndarray], t_s: float) -> np.ndarray:
    """Piecewise-linear interpolation, held constant before the first and after the last."""
    i = bisect.bisect_right(times, t_s)
    if i == 0:
        return values[0]
    if i == len(times):
        return values[-1]
    t0, t1 = times[i - 1], times[i]
    a = (t_s - t0) / (t1 - t0)
    return (1.0 - a) * values[i - 1] + a * values[i]


@dataclass(frozen=True)
class PersonPath:
    """A person's face position over time (piecewise linear through ``waypoints`` of
    (t_s, position)) and the intervals (start_s, end_s) in which they speak."""

    person_id: str
    waypoints: tuple[tuple[float, Vec3], ...]
    speaking: tuple[tuple[float, float], ...] = ()

    def position_m(self, t_s: float) -> Vec3:
        """The path averaged over ``SMOOTHING_S`` around ``t_s``: corners become arcs of
        bounded acceleration (a change of speed dv takes SMOOTHING_S), as people walk."""
        times = [w[0] for w in self.waypoints]
        points = [np.asarray(w[1], dtype=float) for w in self.waypoints]
        offsets = np.linspace(-0.5, 0.5, 9) * SMOOTHING_S
        p = sum(_lerp(times, points, t_s + dt) for dt in offsets) / len(offsets)
        return (float(p[0]), float(p[1]), float(p[2]))

    def speaks(self, t_s: float) -> bool:
        return any(a <= t_s < b for a, b in self.speaking)


@dataclass(frozen=True)
class Scenario:
    """People and the head's gaze angles over time (piecewise linear through ``head``)."""

    name: str
    duration_s: float
    people: tuple[PersonPath, ...]
    head: tuple[tuple[float, GazeAngles], ...] = ((0.0, GazeAngles(neck_pitch_rad=-0.25)),)

    def angles(self, t_s: float) -> GazeAngles:
        names = [f.name for f in fields(GazeAngles)]
        vals = [np.array([getattr(q, n) for n in names]) for _, q in self.head]
        v = _lerp([t for t, _ in self.head], vals, t_s)
        return GazeAngles(**{n: float(x) for n, x in zip(names, v)})

    def truth(self, t_s: float) -> dict[str, Vec3]:
        return {p.person_id: p.position_m(t_s) for p in self.people}


@dataclass(frozen=True)
class FaceBatch:
    """The faces of the frames taken at ``stamp_s`` and the views they were taken with;
    ``person_ids`` names the true person of each measurement (None: a false positive)."""

    stamp_s: float
    measurements: tuple[FaceMeasurement, ...]
    views: tuple[CameraView, ...]
    person_ids: tuple[str | None, ...]


@dataclass(frozen=True)
class SensorModel:
    """Rates and error rates of the simulated sensors."""

    frame_rate_hz: float = 20.0  # both cameras, synchronised: one batch per frame pair
    sound_rate_hz: float = 50.0
    miss_probability: float = 0.05
    false_positives_per_frame: float = 0.02
    false_positive_score: float = 0.8  # assumed under belief.confirm_score_first (0.9)
    sound_sigma_rad: float = 0.05
    voiced_probability: float = 0.85  # of a block while its person speaks
    occlusion_half_width_m: float = 0.2  # a nearer person hides faces this close, laterally
    face_width_bias: bool = False  # True: each person's face width drawn once (range bias)


Event = tuple[float, FaceBatch | SoundMeasurement]

LOOK_UP = GazeAngles(neck_pitch_rad=-0.25)  # the head tilted up towards faces 1.5-4 m away


def _still(pid: str, p: Vec3, speaking: tuple[tuple[float, float], ...] = ()) -> PersonPath:
    return PersonPath(pid, ((0.0, p),), speaking)


def standard_scenarios() -> tuple[Scenario, ...]:
    """Standing, walking, crossing, out of view and back, a turning head, an unseen
    speaker."""
    return (
        Scenario("standing", 8.0, (_still("a", (2.5, 0.6, 1.65)),
                                    _still("b", (3.0, -0.3, 1.75)),
                                    _still("c", (2.0, -0.8, 1.55)))),
        Scenario("walking", 10.0, (
            PersonPath("a", ((0.0, (3.8, 0.5, 1.7)), (6.0, (1.6, 0.2, 1.7)),
                             (10.0, (1.6, 0.2, 1.7)))),
            PersonPath("b", ((0.0, (2.8, -1.2, 1.6)), (1.0, (2.8, -1.2, 1.6)),
                             (5.0, (2.6, 0.9, 1.6)), (8.0, (3.4, 0.2, 1.6)))))),
        Scenario("crossing", 9.0, (
            PersonPath("near", ((0.0, (2.0, 0.9, 1.65)), (2.0, (2.0, 0.9, 1.65)),
                                (6.0, (2.0, -0.9, 1.65)), (9.0, (2.0, -0.9, 1.65)))),
            PersonPath("far", ((0.0, (3.3, -1.3, 1.75)), (2.0, (3.3, -1.3, 1.75)),
                               (6.0, (3.3, 1.3, 1.75)), (9.0, (3.3, 1.3, 1.75)))))),
        Scenario("out_and_back", 9.0, (
            PersonPath("walker", ((0.0, (2.5, 0.5, 1.7)), (1.0, (2.5, 0.5, 1.7)),
                                  (3.0, (2.3, 1.9, 1.7)), (3.8, (2.3, 1.9, 1.7)),
                                  (5.8, (2.5, 0.5, 1.7)))),
            _still("stayer", (2.8, -0.5, 1.6)))),
        Scenario("head_turns", 10.0, (_still("left", (2.5, 1.7, 1.65)),
                                      _still("centre", (3.0, 0.0, 1.7)),
                                      _still("right", (2.2, -1.4, 1.6))),
                 head=tuple((t, GazeAngles(neck_yaw_rad=y, neck_pitch_rad=-0.25))
                            for t, y in ((0.0, 0.0), (1.5, 0.0), (1.9, 0.4), (3.5, 0.4),
                                         (4.2, -0.4), (5.8, -0.4), (6.5, 0.4), (8.1, 0.4),
                                         (8.5, 0.0)))),
        Scenario("unseen_speaker", 9.0, (
            _still("visible", (2.6, -0.2, 1.7)),
            _still("speaker", (0.6, 2.3, 1.6), speaking=((1.0, 4.5), (6.0, 8.0)))),
            head=((0.0, LOOK_UP), (4.5, LOOK_UP),
                  (5.3, GazeAngles(spine_yaw_rad=0.6, neck_yaw_rad=0.5, neck_pitch_rad=-0.25)))),
    )


def scenario(name: str) -> Scenario:
    """The standard scenario called ``name``."""
    for s in standard_scenarios():
        if s.name == name:
            return s
    raise KeyError(name)


def _bearing(d: np.ndarray) -> tuple[float, float, float]:
    r = float(np.linalg.norm(d))
    return (math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1])), r)


def _face(cfg: RobotConfig, model: CameraModel, view: CameraView, az: float, el: float,
          rng_m: float, width_m: float, stamp_s: float, score: float = 0.9
          ) -> FaceMeasurement | None:
    """The measurement perception would give for a face of ``width_m`` at the (noisy)
    bearing and range, with perception's covariance; None if smaller than min_face_px."""
    faces = cfg.faces
    w_px = model.fx * 2.0 * math.atan(0.5 * width_m / rng_m)
    if w_px < cfg.camera(view.camera).detection.min_face_px:
        return None
    sigma_px = faces.box_sigma_fraction * w_px
    s_az = sigma_px / model.fx / max(math.cos(el), 0.1)
    s_el = sigma_px / model.fy
    s_r = rng_m * math.hypot(faces.face_width_sigma_m / faces.face_width_m,
                             faces.box_sigma_fraction)
    ray_g = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    ray_c = np.asarray(view.rotation).T @ ray_g
    if ray_c[0] <= 0.0:
        return None
    u, v = model.ray_to_pixel(ray_c)[0]
    cov = ((s_az**2, 0.0, 0.0), (0.0, s_el**2, 0.0), (0.0, 0.0, s_r**2))
    return FaceMeasurement(stamp_s, view.camera, az, el, rng_m, cov, view.origin_m, score,
                           (float(u - w_px / 2), float(v - w_px / 2), w_px, w_px))


def _frame_faces(cfg: RobotConfig, model: CameraModel, view: CameraView,
                 truth: dict[str, Vec3], widths: dict[str, float], sensors: SensorModel,
                 rng: np.random.Generator, stamp_s: float
                 ) -> list[tuple[FaceMeasurement, str | None]]:
    faces = cfg.faces
    o = np.asarray(view.origin_m)
    rel = math.hypot(faces.face_width_sigma_m / faces.face_width_m, faces.box_sigma_fraction)
    visible = {pid: np.asarray(p) - o for pid, p in truth.items() if view.sees(p)}
    out: list[tuple[FaceMeasurement, str | None]] = []
    for pid, d in visible.items():
        r = float(np.linalg.norm(d))
        hidden = any(
            float(np.linalg.norm(e)) < r
            and math.acos(min(1.0, float(d @ e) / (r * float(np.linalg.norm(e)))))
            < sensors.occlusion_half_width_m / float(np.linalg.norm(e))
            for q, e in visible.items() if q != pid)
        if hidden or rng.random() < sensors.miss_probability:
            continue
        az, el, _ = _bearing(d)
        w_px = model.fx * 2.0 * math.atan(0.5 * faces.face_width_m / r)
        sigma_px = faces.box_sigma_fraction * w_px
        az += rng.normal(0.0, sigma_px / model.fx / max(math.cos(el), 0.1))
        el += rng.normal(0.0, sigma_px / model.fy)
        r_meas = r * faces.face_width_m / widths[pid]
        r_meas = max(0.2, r_meas * (1.0 + rng.normal(0.0, rel)))
        m = _face(cfg, model, view, az, el, r_meas, faces.face_width_m, stamp_s)
        if m is not None:
            out.append((m, pid))
    if rng.random() < sensors.false_positives_per_frame:
        ray = model.pixel_to_ray(rng.uniform(0, model.width_px), rng.uniform(0, model.height_px))
        az, el, _ = _bearing(np.asarray(view.rotation) @ ray[0])
        m = _face(cfg, model, view, az, el, float(rng.uniform(1.0, 4.5)), faces.face_width_m,
                  stamp_s, sensors.false_positive_score)
        if m is not None:
            out.append((m, None))
    return out


def microphone_pose(cfg: RobotConfig, angles: GazeAngles) -> tuple[Vec3, Vec3, Vec3]:
    """Origin, axis (right -> left microphone) and forward vector of the microphone pair."""
    pose = link_pose(cfg.kinematics, cfg.microphones.link, angles)
    origin = pose.position_m + pose.rotation @ np.asarray(cfg.microphones.mount_offset_m)
    axis = pose.rotation @ np.array([0.0, 1.0, 0.0])
    fwd = pose.rotation @ np.array([1.0, 0.0, 0.0])
    return (tuple(float(v) for v in origin), tuple(float(v) for v in axis),  # type: ignore
            tuple(float(v) for v in fwd))


def sound_measurement(cfg: RobotConfig, angles: GazeAngles, source_m: Sequence[float] | None,
                      stamp_s: float, sigma_rad: float, noise_rad: float = 0.0,
                      voiced: bool = True) -> SoundMeasurement:
    """A sound block from ``source_m`` (None: a random, unvoiced direction) as the pair at
    ``angles`` hears it: cone angle from the 3-D position plus ``noise_rad``, and the front,
    same-height azimuth that reading implies."""
    origin, axis, fwd = microphone_pose(cfg, angles)
    if source_m is None:
        cone = 0.0
    else:
        d = np.asarray(source_m, dtype=float) - np.asarray(origin)
        cone = math.asin(max(-1.0, min(1.0, float(d @ np.asarray(axis)) / np.linalg.norm(d))))
    cone = max(-0.5 * math.pi, min(0.5 * math.pi, cone + noise_rad))
    direction = math.cos(cone) * np.asarray(fwd) + math.sin(cone) * np.asarray(axis)
    az = math.atan2(direction[1], direction[0])
    return SoundMeasurement(stamp_s, cone, sigma_rad, 0.8 if voiced else 0.1, voiced,
                            origin, axis, fwd, az)


def generate(cfg: RobotConfig, sc: Scenario, seed: int = 0,
             sensors: SensorModel = SensorModel()) -> list[Event]:
    """Every face batch and sound block of ``sc``, merged in stamp order."""
    rng = np.random.default_rng(seed)
    fw = cfg.faces
    widths = {p.person_id: (float(np.clip(rng.normal(fw.face_width_m, fw.face_width_sigma_m),
                                          0.1, 0.2)) if sensors.face_width_bias
                            else fw.face_width_m) for p in sc.people}
    models = {c.name: CameraModel.from_config(c) for c in cfg.cameras}
    events: list[Event] = []
    for k in range(int(sc.duration_s * sensors.frame_rate_hz) + 1):
        t = k / sensors.frame_rate_hz
        q, truth = sc.angles(t), sc.truth(t)
        views, found = [], []
        for cam in cfg.cameras:
            view = camera_view(cfg, cam, q, t)
            views.append(view)
            found += _frame_faces(cfg, models[cam.name], view, truth, widths, sensors, rng, t)
        events.append((t, FaceBatch(t, tuple(m for m, _ in found), tuple(views),
                                    tuple(pid for _, pid in found))))
    block_s = 1.0 / sensors.sound_rate_hz
    for k in range(int(sc.duration_s * sensors.sound_rate_hz)):
        t = (k + 0.5) * block_s
        speakers = [p for p in sc.people if p.speaks(t)]
        q = sc.angles(t)
        if speakers and rng.random() < sensors.voiced_probability:
            who = speakers[int(rng.integers(len(speakers)))]
            m = sound_measurement(cfg, q, who.position_m(t), t, sensors.sound_sigma_rad,
                                  float(rng.normal(0.0, sensors.sound_sigma_rad)))
        else:
            m = sound_measurement(cfg, q, None, t, 0.5, float(rng.uniform(-1.5, 1.5)),
                                  voiced=False)
        events.append((t, m))
    events.sort(key=lambda e: e[0])
    return events


def run_belief(cfg: RobotConfig, events: Sequence[Event], sample_period_s: float = 0.1,
               scenario_truth: Scenario | None = None, belief: Belief | None = None,
               ) -> tuple[list[Frame], Belief]:
    """Feed ``events`` to a belief and sample it every ``sample_period_s``. With
    ``scenario_truth`` each frame holds the people detected at least once so far (truth)
    and the confirmed and lost tracks (estimates)."""
    b = belief if belief is not None else Belief(cfg.attention.belief)
    frames: list[Frame] = []
    seen: set[str] = set()
    t_next = 0.0

    def sample(t: float) -> None:
        truth = ({} if scenario_truth is None else
                 {pid: p for pid, p in scenario_truth.truth(t).items() if pid in seen})
        est = {e.track_id: e.position_m for e in b.persons(t) if e.status != "tentative"}
        frames.append(Frame(t, truth, est))

    for stamp, ev in events:
        while t_next < stamp:
            sample(t_next)
            t_next += sample_period_s
        if isinstance(ev, FaceBatch):
            b.update_faces(ev.stamp_s, ev.measurements, ev.views)
            seen.update(pid for pid in ev.person_ids if pid is not None)
        else:
            b.update_sound(ev)
    return frames, b


def evaluate(cfg: RobotConfig, sc: Scenario, seed: int = 0,
             sensors: SensorModel = SensorModel()) -> TrackingMetrics:
    """CLEAR MOT metrics of the belief on scenario ``sc`` (match radius 1 m)."""
    frames, _ = run_belief(cfg, generate(cfg, sc, seed, sensors), scenario_truth=sc)
    return tracking_metrics(frames, 1.0)


def scenario_metrics(cfg: RobotConfig, seed: int = 0) -> dict[str, dict[str, float]]:
    """Metrics of every standard scenario, by name."""
    return {sc.name: evaluate(cfg, sc, seed).as_dict() for sc in standard_scenarios()}
