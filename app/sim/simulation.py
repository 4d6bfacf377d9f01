"""The closed loop in a simulated world: the board emulator behind a real pty, cameras
rendered from the eyes' current pose, the stereo microphone hearing the speakers, and the
whole pipeline, all on one virtual clock, so a run is as fast as the machine allows and the
same world, config and seed give the same results.

The loop and the emulator run in lockstep: each cycle the loop sends its command and waits
for the board's answer before virtual time moves on; the emulator's servos move by virtual
time. Camera frames, audio blocks and arbiter decisions are scheduled on the loop's cycles;
a frame pair's faces reach the pipeline the world's ``camera_latency_s`` after it was taken
(the audio heard meanwhile waits with it), as a real camera's do.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import replace

import numpy as np

from app.logs.messages import JointsMsg
from app.runtime.agent import Agent
from app.runtime.attention_drive import AttentionDrive
from app.runtime.sinks import Sink
from app.sim.render import project_face, render
from app.sim.sim_log import PointingSample, SimLog
from app.sim.world import World, check_events
from app.sim.world_audio import WorldAudio
from attention.metrics import Frame as TruthFrame
from attention.pointing import arm_ray
from config import RobotConfig
from gaze.kinematics import camera_pose, camera_tracking_error
from gaze.smoothness import SmoothnessMeter
from hardware.clock import VirtualClock
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable
from hardware.loop import ControlLoop, LoopState
from hardware.serial_link import SerialLink
from perception.camera import Frame
from perception.camera_model import CameraModel
from perception.detector_pool import single_threaded_opencv
from perception.face_measurement import CameraTurn
from perception.faces import Detection, make_detector
from perception.measurements import FrameResult
from perception.microphone import AudioBlock
from perception.mouth_activity import MouthTracker
from perception.region_detection import Region, RegionDetector
from perception.sound_bearing import microphone_frame

HINT_FACES = 4.0  # a face the belief expects is looked for in a square this many widths across
HINT_MIN_PX = 64  # ... and at least this many pixels
# with those hints a wide lens's camera (small faces, small regions) needs its whole frame
# only every 4th frame (docs/benchmarks.md, "Simulate speed": recall 0.9916 of whole frames)
WIDE_LENS_RAD = math.radians(40.0)
WIDE_FULL_FRAME_EVERY = 4
SETTLE_S = 0.5  # after a change of focus, the gaze shift is not counted as an error
WALKING_M_S = 0.3  # a person this fast is walking


def _hints(model: CameraModel, pose, positions_m, face_width_m: float) -> list[Region]:
    """The squares of ``model``'s image where the faces at ``positions_m`` (the belief's people)
    would be seen from ``pose``, HINT_FACES of their widths across."""
    out = []
    for pos in positions_m:
        face = project_face(model, pose, pos, face_width_m)
        if face is not None:
            u, v, w = face
            half = max(HINT_FACES * w, HINT_MIN_PX) / 2.0
            out.append((int(u - half), int(v - half), int(u + half) + 1, int(v + half) + 1))
    return out


class Simulation:
    """One run of ``world`` with the robot of ``cfg`` as one Agent with ``sinks`` (video, log);
    ``on_frames`` sees every frame pair at once, on the loop's thread (for measurements that
    read the pipeline as it was then)."""

    def __init__(self, cfg: RobotConfig, world: World, seed: int = 0,
                 camera_period_s: float = 0.04, audio_block_s: float = 0.02,
                 on_frames: Callable[[float, list[FrameResult], object], None] | None = None,
                 progress: Callable[[float, float], None] | None = None,
                 sinks: Sequence[Sink] = ()) -> None:
        cfg = replace(cfg, exhibits=world.exhibits(cfg.exhibits))
        self.cfg = cfg
        self.world = world
        self.seed = seed
        self.clock = VirtualClock(0.0)
        self.table = ActuatorTable.from_config(cfg)
        self.period = cfg.control_period_s
        self.camera_every = max(1, round(camera_period_s / self.period))
        self.decide_every = max(1, round(cfg.attention.arbiter.period_s / self.period))
        self.log = SimLog(smoothness=SmoothnessMeter(period_s=self.period))
        self._last_positions: dict[str, tuple[float, float, float]] = {}
        # the arbiter's period in whole loop cycles, its grid starting at the first cycle
        check_events(world.spec, cfg.exhibits)  # ConfigError: an event asks about no exhibit
        self.agent = Agent(cfg, sinks, decision_period_s=self.decide_every * self.period,
                           speak=lambda t, text: self.log.utterances.append((t, text)),
                           seed=seed)
        self._events_t: float | None = None  # the world's events are told up to here
        self.pipeline = self.agent.pipeline
        self.drive: AttentionDrive = self.agent.drive  # type: ignore[assignment]
        self.audio = WorldAudio(world, cfg, seed)
        self.models = {c.name: CameraModel.from_config(c) for c in cfg.cameras}
        self.rng = np.random.default_rng(seed)
        self.audio_block_s = audio_block_s
        self.on_frames = on_frames
        self.progress = progress
        # while running: a thread per camera, each finding its camera's faces in order
        # (tracking by detection, around the last faces and where the belief expects
        # faces), the two cameras side by side
        self.detectors: dict[str, tuple[ThreadPoolExecutor, RegionDetector]] = {}
        # ... and following their mouths there, as the pipeline's camera would (the same
        # frames, faces and camera rotations in the same order: the same scores)
        self._mouths = {c.name: MouthTracker() for c in cfg.cameras}
        self._turns = {c.name: CameraTurn(self.models[c.name]) for c in cfg.cameras}
        self.hinted = True  # False: around the last faces only, at the configured cadence
        self._face_m = cfg.faces.face_width_m
        self._audio_t = 0.0
        # the perception side's queue: audio blocks and frame pairs (with their faces' futures)
        # by the time they were taken, the frames held until their faces are due
        self._pending: deque[tuple[float, AudioBlock | tuple[list[Frame], list[Future]]]] = \
            deque()
        self.camera_latency_s = world.spec.camera_latency_s
        self._frame_index = 0
        self._fs = cfg.microphones.sample_rate_hz
        self._body_names = tuple(  # plotted with the face off too: still
            n for n in (*(a for arm in cfg.arms for a in arm.actuators), *cfg.face.actuators)
            if n in self.table.names)

    # --- the controller called by the loop each cycle ---------------------------------------

    def _cycle(self, state: LoopState):
        t = state.stamp_s
        if state.status is None:
            return None
        readings = dict(zip(self.table.names, state.status.positions_rad))
        self.agent.joints(t, readings)
        angles = self.drive.gaze.angles_of(readings)
        people = self.world.people_at(t)
        shot = None  # the frames taken now are detected while the audio is made
        if state.cycle % self.camera_every == 0:
            shot = self._shoot(t, angles, people)
        while self._audio_t + self.audio_block_s <= t + 1e-9:  # blocks heard up to now ...
            self._pending.append((self._audio_t, self._hear(self._audio_t, angles)))
            self._audio_t += self.audio_block_s
        if shot is not None:  # ... before the frames taken now
            self._pending.append((t, shot))
        self._perceive(t)
        for event in self.world.events_between(self._events_t, t):  # a visitor asks
            self.agent.explain(event.ask)
            self.log.asked.append((t, event.ask))
        self._events_t = t
        if self.agent.step(t) is not None:
            self._record(t, people, readings)
        self._gaze_error(t, angles, people)
        self.log.body_joints.append((t, {n: readings[n] for n in self._body_names}))
        cmd = self.agent.command(state)
        self.log.smoothness.add(t, self.table.names, state.status.positions_rad,
                                None if cmd is None else cmd.targets_rad)
        return cmd

    def _gaze_error(self, t: float, angles, people) -> None:
        """How far the gaze camera is off the true face of the person attended."""
        previous = self._last_positions
        self._last_positions = {p.name: p.position_m for p in people}
        if not self.log.focus:
            return
        since, who = self.log.focus[-1]
        person = next((p for p in people if p.name == who), None)
        if person is None or t - since < SETTLE_S or who not in previous:
            return
        err = camera_tracking_error(self.cfg.kinematics, self.drive.gaze.camera, angles,
                                    person.position_m)
        speed = math.dist(person.position_m, previous[who]) / self.period
        self.log.gaze_error.append((math.hypot(err.yaw_rad, err.pitch_rad),
                                    speed >= WALKING_M_S))

    def _motion(self, cam, t: float) -> np.ndarray | None:
        """The homography of ``cam``'s rotation since its last frame (None at its first), from
        the pipeline's joint history at ``t``, as ``FacePerception.measurements`` finds it."""
        rotation = camera_pose(self.cfg.kinematics, cam, self.pipeline.history.at(t)).rotation
        return self._turns[cam.name].step(rotation)

    def _detect(self, camera: str, t: float, image: np.ndarray, hints: list[Region],
                motion: np.ndarray | None) -> tuple[list[Detection], list[float | None]]:
        """On ``camera``'s thread: the faces in its frame at ``t`` and their mouth scores."""
        dets = self.detectors[camera][1].detect(image, hints)
        return dets, self._mouths[camera].update(t, image, dets, motion)

    def _shoot(self, t: float, angles, people) -> tuple[list[Frame], list[Future]]:
        """Render both cameras from the eyes' pose now and have each camera's thread find the
        faces and follow their mouths (the second camera renders while the first one's are
        sought, both while this thread hears the audio). Returns the frames and the threads'
        futures."""
        frames = []
        found = []
        index = self._frame_index
        self._frame_index += len(self.cfg.cameras)
        expected = [e.position_m for e in self.pipeline.persons(t)] if self.hinted else []
        seen: set[str] = set()
        for cam in self.cfg.cameras:
            model = self.models[cam.name]
            pose = camera_pose(self.cfg.kinematics, cam, angles)
            # drawn here: on the detection threads the drawing cost more than it saved
            image = render(model, pose, people, self.rng)
            executor = self.detectors[cam.name][0]
            hints = _hints(model, pose, expected, self._face_m)
            frames.append(Frame(cam.name, t, index, image))
            found.append(executor.submit(self._detect, cam.name, t, image, hints,
                                         self._motion(cam, t)))
            for person in people:
                if person.name not in seen and project_face(
                        model, pose, person.position_m, person.face_width_m) is not None:
                    seen.add(person.name)
        self.log.saw(t, frozenset(seen))
        return frames, found

    def _see(self, t: float, frames: list[Frame], found: list[Future]) -> None:
        """Give the frames of ``_shoot`` taken at ``t`` with their faces to the pipeline (and
        the video, and the log)."""
        dets, scores = zip(*(f.result() for f in found))
        results = self.agent.frames(t, frames, list(dets), list(scores))
        if self.on_frames is not None:
            self.on_frames(t, results, self.pipeline.decision)

    def _hear(self, t0: float, angles) -> AudioBlock:
        """The block the microphones hear from ``t0``, with the head as it is now."""
        origin, axis, _ = microphone_frame(self.cfg, angles)
        n = round(self.audio_block_s * self._fs)
        return AudioBlock(t0, self.audio.block(t0, n, (origin, axis)), self._fs)

    def _perceive(self, t: float) -> None:
        """The perception side at ``t``, as live: the audio blocks and frames in the order they
        were taken, each frame pair once its faces are due (``camera_latency_s`` after it was
        taken); what came after a frame pair waits for it."""
        pending = self._pending
        while pending:
            stamp, item = pending[0]
            if isinstance(item, AudioBlock):
                self.agent.audio(item)
            elif t + 1e-9 >= stamp + self.camera_latency_s:
                self._see(stamp, *item)
            else:
                return
            pending.popleft()

    def _record(self, t: float, people, readings: dict[str, float]) -> None:
        truth = {p.name: p.position_m for p in people}
        est = {e.track_id: e.position_m for e in self.pipeline.persons(t)
               if e.status != "tentative"}
        frame = TruthFrame(t, truth, est)
        self.log.tracking.add(frame)
        self.log.truth_frames.append(frame)
        self.log.joints.append((t, {n: readings[n] for n in self.drive.gaze.actuators}))
        sent = self.drive.last  # the gaze command the drive computed last
        if sent is not None:
            peak = self.log.command_peak_rad
            for name, value in zip(sent.actuators, sent.targets_rad):
                peak[name] = max(peak.get(name, 0.0), abs(value))
        decision = self.pipeline.decision
        if decision is not None and decision.pointing is not None:
            self._pointing(t, decision.pointing, readings)
        who = None
        if decision is not None and decision.gaze.track_id is not None:
            pos = decision.gaze.position_m
            who = min(truth, key=lambda k: math.dist(truth[k], pos)) if truth else None
            if who is not None and who not in self.log.first_eye_command:
                self.log.first_eye_command[who] = t
        if not self.log.focus or self.log.focus[-1][1] != who:  # a run of one focus: one entry
            self.log.focus.append((t, who))
        if self.progress is not None:
            self.progress(t, self.world.spec.duration_s)

    def _pointing(self, t: float, pointing, readings: dict[str, float]) -> None:
        arm = next((a for a in self.cfg.arms if a.side == pointing.arm), None)
        if arm is None:
            return
        shoulder, direction = arm_ray(self.cfg, arm, readings,
                                      self.drive.gaze.angles_of(readings))
        to = np.asarray(pointing.position_m) - shoulder
        cos = float(direction @ to / np.linalg.norm(to))
        self.log.pointing.append(PointingSample(
            t, pointing.exhibit, arm.side, tuple(float(v) for v in shoulder),
            tuple(float(v) for v in direction), tuple(pointing.position_m),
            math.acos(max(-1.0, min(1.0, cos)))))

    # --- the run ----------------------------------------------------------------------------

    _loop: ControlLoop | None = None  # the running loop, for stop()
    _stopping = False  # stop() was called: a run ends (or does not start) at once

    def stop(self) -> None:
        """Ask the run to end after its current cycle, walking the robot to neutral; safe
        from a signal handler or another thread, and before ``run`` (which then ends at once)."""
        self._stopping = True
        loop = self._loop
        if loop is not None:
            loop.stop()

    def run(self, duration_s: float | None = None):
        """Run the world (or ``duration_s`` of it, or until ``stop()``); returns the loop's
        statistics. The log, if recording, ends with the posture the robot was left in."""
        duration = self.world.spec.duration_s if duration_s is None else duration_s
        emulator = BoardEmulator(self.table, self.period, seed=self.seed, clock=self.clock,
                                 noise_rad=1e-4)
        emulator.start()
        # the room's voices and reverberation first: their transient then sits on the
        # imports alone, not on the detectors' sessions as well (the run's peak memory)
        self.audio.prepare()
        with single_threaded_opencv(), ExitStack() as pools:
            try:
                for cam in self.cfg.cameras:
                    executor = pools.enter_context(ThreadPoolExecutor(
                        max_workers=1, thread_name_prefix=f"detect-{cam.name}"))
                    # made on its thread; a model that does not load fails here, not mid-run
                    base = executor.submit(make_detector, self.cfg.faces, cam).result()
                    every = self.cfg.faces.full_frame_every
                    if self.hinted and cam.hfov_rad > WIDE_LENS_RAD:
                        every = max(every, WIDE_FULL_FRAME_EVERY)
                    self.detectors[cam.name] = (executor, RegionDetector(base, every))
                return self._run(emulator, duration)
            finally:
                face = self.drive.face
                self.log.face = None if face is None else face.counts.as_dict()
                self._loop = None
                self.detectors = {}
                emulator.stop()

    def _run(self, emulator: BoardEmulator, duration: float):
        """The loop against ``emulator`` for ``duration``, then to neutral."""
        link = SerialLink(self.table, replace(self.cfg.board, port=emulator.port))
        loop = ControlLoop(link, self.table, self.clock, self.period, self._cycle,
                           reply_wait_s=2.0, first_status_wait_s=5.0)
        self._loop = loop
        if self._stopping:  # stopped before the loop existed
            loop.stop()
        self.clock.advance(0.1)  # a silent host: the board starts reporting by itself
        self._audio_t = self.clock.now()
        stats = loop.run(cycles=int(round(duration / self.period)))  # then to neutral
        if loop.status is not None:  # the posture the robot was left in
            self.agent.sinks.put(JointsMsg(self.clock.now(), self.table.names,
                                           tuple(loop.status.positions_rad)))
            self.log.smoothness.add(self.clock.now(), self.table.names,
                                    loop.status.positions_rad)
        return stats
