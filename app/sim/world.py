"""The simulated world of ``robotinho simulate``: people who stand, walk and speak, by a scenario.

A scenario is a YAML file validated into frozen records (``WorldSpec``, ``PersonSpec``) with
``config.validate.build``, so a mistake names its file and key path like a config mistake.
``World`` answers where everybody is and who speaks at a time ``t_s`` (seconds from the start
of the simulation); it is pure (no clock), so the runtime's virtual clock drives it. A world
made with ``repeat=True`` plays its scenario over and over (time ``t_s`` is read as ``t_s`` mod
the duration), so a run may be longer than the scenario.

Positions are in the global frame (x forward, y left, z up at the robot's feet); a person's
position is the centre of the face, so ``z`` is the face height.
"""

from __future__ import annotations

import bisect
import importlib.util
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from app.sim.photos import FACE_PHOTOS
from app.sim.room_acoustics import sabine_absorption
from app.sim.voices import BUILT_IN
from config.loader import parse_yaml
from config.schema import Exhibit
from config.validate import ConfigError, build, field, join, unique

Vec3 = tuple[float, float, float]
Waypoint = tuple[float, float, float, float]  # (t_s, x_m, y_m, z_m)
Interval = tuple[float, float]  # (start_s, end_s)
Bgr = tuple[int, int, int]

DEFAULT_WORLD = "worlds/default.yaml"


@dataclass(frozen=True)
class PersonSpec:
    """One person of a scenario.

    ``path``: waypoints (t_s, x_m, y_m, z_m) with rising times, the face centre in the global
    frame, interpolated linearly and held before the first and after the last; ``speaking``:
    (start_s, end_s) intervals of speech; ``skin``: the face's (b, g, r) colour;
    ``voice_seed``: seeds the person's voice so it is the same on every run; ``voice``: whose
    voice it is (``app.sim.voices``: synthetic, espeak-ng, a real recording); ``face``: "drawn",
    or a photograph of ``app.sim.photos.FACE_PHOTOS`` whose mouth moves while speaking.
    """

    name: str
    path: tuple[Waypoint, ...] = field(min_len=1)
    speaking: tuple[Interval, ...] = ()
    skin: Bgr = (140, 170, 215)
    face_width_m: float = field(0.15, gt=0.05, lt=0.4)
    voice_seed: int = field(0, ge=0)
    voice: str = "synthetic"  # or espeak, arctic, or a WAV file's path (``app.sim.voices``)
    face: str = field("drawn", choices=("drawn", *FACE_PHOTOS))

    def validate(self, path: str) -> None:
        times = [w[0] for w in self.path]
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ConfigError(join(join(path, "path"), i), "waypoint times must rise")
        for i, w in enumerate(self.path):
            if w[3] <= 0:
                raise ConfigError(join(join(path, "path"), i), "face height z must be > 0")
        for i, (start, end) in enumerate(self.speaking):
            if not end > start:
                raise ConfigError(join(join(path, "speaking"), i), "end must be > start")
        for i, c in enumerate(self.skin):
            if not 0 <= c <= 255:
                raise ConfigError(join(join(path, "skin"), i), "must lie within 0..255")
        if self.face != "drawn" and importlib.util.find_spec("skimage") is None:
            raise ConfigError(join(path, "face"), f"{self.face!r} is a photograph scikit-image "
                              "ships: pip install scikit-image")
        if self.voice not in BUILT_IN and not Path(self.voice).is_file():
            raise ConfigError(join(path, "voice"), f"must be one of {', '.join(BUILT_IN)} or "
                              f"a WAV file (no file {self.voice!r})")


@dataclass(frozen=True)
class Room:
    """The room, a box in the global frame: x from ``-behind_m`` (the wall behind the robot)
    to ``depth_m`` (the back wall the renderer draws), y within +- ``width_m`` / 2, z from the
    floor to ``height_m``. ``rt60_s``: its reverberation time (0: anechoic, only the direct
    sound is heard); ``ambient_noise_db``: the level (dBFS RMS per microphone) of its diffuse,
    pink-ish noise (null: none), on top of the microphones' own ``WorldSpec.noise_level_db``."""

    width_m: float = field(6.0, gt=0)
    depth_m: float = field(5.0, gt=0)
    height_m: float = field(2.8, gt=0)
    behind_m: float = field(1.5, gt=0)
    rt60_s: float = field(0.4, ge=0, le=5.0)
    ambient_noise_db: float | None = field(-55.0, lt=0)

    @property
    def bounds_m(self) -> tuple[Vec3, Vec3]:
        """The room's lowest and highest corners (global frame)."""
        return ((-self.behind_m, -0.5 * self.width_m, 0.0),
                (self.depth_m, 0.5 * self.width_m, self.height_m))

    def validate(self, path: str) -> None:
        if self.rt60_s > 0:
            lo, hi = self.bounds_m
            alpha = sabine_absorption(self.rt60_s, np.array(lo), np.array(hi))
            if alpha > 1.0:
                shortest = self.rt60_s * alpha
                raise ConfigError(join(path, "rt60_s"),
                                  f"too short for a room this size (at least {shortest:.2f} s, "
                                  "or 0 for anechoic)")


@dataclass(frozen=True)
class WorldEvent:
    """Something scripted at ``at_s``: ``ask``, a visitor asks about the exhibit of that name
    (the simulation tells the arbiter, which explains it: gaze, pointing, utterance)."""

    at_s: float = field(ge=0)
    ask: str = field()


@dataclass(frozen=True)
class WorldSpec:
    """A scenario: its length, seed, the microphones' own white noise (``noise_level_db``,
    dBFS RMS, independent per channel), the cameras' latency (``camera_latency_s``: a
    frame's faces reach the pipeline this long after it was taken), people, room, exhibits
    (``exhibits`` null: the robot config's exhibits) and scripted ``events``."""

    name: str
    duration_s: float = field(gt=0)
    seed: int = field(0, ge=0)
    noise_level_db: float = field(-50.0, lt=0)
    camera_latency_s: float = field(0.03, ge=0, le=1.0)
    people: tuple[PersonSpec, ...] = ()
    exhibits: tuple[Exhibit, ...] | None = None
    room: Room = Room()
    events: tuple[WorldEvent, ...] = ()

    def validate(self, path: str) -> None:
        unique([p.name for p in self.people], join(path, "people"), "person")
        for i, event in enumerate(self.events):
            if event.at_s >= self.duration_s:
                raise ConfigError(join(join(join(path, "events"), i), "at_s"),
                                  f"must be < duration_s ({self.duration_s:g})")
        if self.exhibits is not None:
            check_events(self, self.exhibits)


def check_events(spec: WorldSpec, exhibits: tuple[Exhibit, ...]) -> None:
    """ConfigError if an event of ``spec`` asks about an exhibit not in ``exhibits``."""
    names = [e.name for e in exhibits]
    for i, event in enumerate(spec.events):
        if event.ask not in names:
            raise ConfigError(f"events[{i}].ask", f"no exhibit {event.ask!r} (have: "
                              f"{', '.join(names) or 'none'})")


@dataclass(frozen=True)
class PersonState:
    """A person at one instant: face centre (global frame), whether speaking, face size, skin,
    and the face drawn ("drawn" or a photograph's name)."""

    name: str
    position_m: Vec3
    speaking: bool
    face_width_m: float
    skin: Bgr
    face: str = "drawn"


def load_world(path: str | Path | None = None) -> WorldSpec:
    """The scenario in ``path``, or the bundled default world if None.

    Raises ConfigError naming the file and the key path of the first mistake.
    """
    if path is None:
        file = DEFAULT_WORLD
        text = resources.files("app.sim").joinpath(DEFAULT_WORLD).read_text(encoding="utf-8")
    else:
        file = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError("", "no such file", file) from None
        except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
            raise ConfigError("", f"cannot read: {exc.__class__.__name__}", file) from None
    data = parse_yaml(text, file)
    try:
        return build(WorldSpec, data)
    except ConfigError as err:
        raise err.in_file(file) from None


def _interpolate(path: tuple[Waypoint, ...], times: list[float], t_s: float) -> Vec3:
    """The path's point at ``t_s``: linear between waypoints, held at the ends."""
    if t_s <= times[0]:
        w = path[0]
        return (w[1], w[2], w[3])
    if t_s >= times[-1]:
        w = path[-1]
        return (w[1], w[2], w[3])
    k = bisect.bisect_right(times, t_s)
    a, b = path[k - 1], path[k]
    f = (t_s - a[0]) / (b[0] - a[0])
    return (a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3] + f * (b[3] - a[3]))


def speaking_at(spec: PersonSpec, t_s: float) -> bool:
    """Whether ``spec`` speaks at ``t_s`` (start inclusive, end exclusive)."""
    return any(start <= t_s < end for start, end in spec.speaking)


class World:
    """Where the scenario's people are and who speaks, at any time (pure, no clock).

    ``repeat``: play the scenario again every ``duration_s`` (positions, speech and the voices
    heard all follow ``scenario_time``), for runs longer than the scenario; without it the
    people hold their last positions and fall silent after the end.
    """

    def __init__(self, spec: WorldSpec, repeat: bool = False) -> None:
        self.spec = spec
        self.repeat = repeat
        self._times = [[w[0] for w in p.path] for p in spec.people]

    @property
    def duration_s(self) -> float:
        return self.spec.duration_s

    def scenario_time(self, t_s: float) -> float:
        """The scenario's time at run time ``t_s``: ``t_s`` itself, or when repeating
        ``fmod(t_s, duration_s)``, which is exact and leaves times within the first period
        (and before the start) as they are."""
        return math.fmod(t_s, self.spec.duration_s) if self.repeat else t_s

    def exhibits(self, default: tuple[Exhibit, ...]) -> tuple[Exhibit, ...]:
        """The scenario's exhibits, or ``default`` (the robot config's) if it names none."""
        return default if self.spec.exhibits is None else self.spec.exhibits

    def events_between(self, t0_s: float | None, t1_s: float) -> list[WorldEvent]:
        """The events that fall after ``t0_s`` (None: from the start) up to ``t1_s``, in
        order; a repeating world has them again every ``duration_s``."""
        lo = -math.inf if t0_s is None else t0_s
        due = []
        for event in self.spec.events:
            at = event.at_s
            if self.repeat and t1_s >= at:
                at += math.floor((t1_s - at) / self.spec.duration_s) * self.spec.duration_s
            if lo < at <= t1_s:
                due.append((at, event))
        return [e for _, e in sorted(due, key=lambda x: x[0])]

    def position_at(self, index: int, t_s: float) -> Vec3:
        """Face centre of person ``index`` at ``t_s``."""
        return _interpolate(self.spec.people[index].path, self._times[index],
                            self.scenario_time(t_s))

    def people_at(self, t_s: float) -> tuple[PersonState, ...]:
        """Everybody at ``t_s``, in the scenario's order."""
        t_s = self.scenario_time(t_s)
        return tuple(
            PersonState(p.name, _interpolate(p.path, times, t_s), speaking_at(p, t_s),
                        p.face_width_m, p.skin, p.face)
            for p, times in zip(self.spec.people, self._times)
        )
