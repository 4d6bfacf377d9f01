"""The one attentive agent: the pipeline (perception, belief, arbiter), the decision schedule,
the drive of the 12 ms loop and the sinks, wired once. ``run``, ``record``, ``replay`` and
``simulate`` only feed it from their sources, on their clock, and choose its sinks.

Threads: ``joints`` and ``command`` are called by the loop's thread each cycle; ``audio``,
``frames`` and ``step`` by the perception side (a thread of its own live; the same thread in
simulation and replay). The loop's side only hands records to the sinks' queues.
"""

from __future__ import annotations

import math
import queue
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

from app.logs.messages import (
    AudioMsg,
    DecisionMsg,
    ImageMsg,
    JointsMsg,
    TracksMsg,
    decision_msg,
    tracks_msg,
)
from app.runtime.attention_drive import AttentionDrive
from app.runtime.pipeline import Pipeline
from app.runtime.sinks import (
    DecisionRecord,
    FramesRecord,
    PersonsRecord,
    Sink,
    Sinks,
    SoundRecord,
    VoiceRecord,
)
from attention.records import Decision, GazeTarget
from config import RobotConfig
from hardware.joints import ActuatorTable, JointCommand
from hardware.loop import LoopState
from perception.camera import Frame
from perception.faces import Detection
from perception.measurements import FrameResult
from perception.microphone import AudioBlock

_EPS_S = 1e-9


class DecisionSchedule:
    """When the arbiter decides: on a fixed grid of ``period_s`` from the first call, and at
    once when the pipeline says it is urgent (someone new, a new speaker). ``catch_up``: a
    call after a gap decides at every grid time passed (offline, where the data give the
    time); otherwise only once, now (live, where a late decision for the past is no use)."""

    def __init__(self, period_s: float, catch_up: bool) -> None:
        self.period_s = period_s
        self.catch_up = catch_up
        self.next_s: float | None = None  # the next grid time

    def due(self, t_s: float) -> list[float]:
        """The times to decide at, up to ``t_s`` (the grid's, then advanced past them)."""
        if self.next_s is None:
            self.next_s = t_s
        times = []
        while self.next_s <= t_s + _EPS_S:
            if self.catch_up and self.next_s < t_s - _EPS_S:
                times.append(self.next_s)
            elif not times or times[-1] != t_s:
                times.append(t_s)
            self.next_s += self.period_s
        return times


class Agent:
    """The attentive robot of ``cfg``; ``drive`` False: perceive and decide but command
    nothing (``record``, ``replay``). ``speak`` is called with an utterance as it begins;
    ``seed`` seeds the drive's face (its blinks)."""

    def __init__(self, cfg: RobotConfig, sinks: Sequence[Sink] = (), drive: bool = True,
                 catch_up: bool = False, decision_period_s: float | None = None,
                 speak: Callable[[float, str], None] | None = None, seed: int = 0) -> None:
        self.cfg = cfg
        self.pipeline = Pipeline(cfg)
        self.drive = AttentionDrive(cfg, seed=seed) if drive else None
        self.table = ActuatorTable.from_config(cfg)
        self.schedule = DecisionSchedule(
            cfg.attention.arbiter.period_s if decision_period_s is None else decision_period_s,
            catch_up)
        self.sinks = Sinks(sinks)
        self.speak = speak
        self._gaze = self.drive.gaze if self.drive is not None else None
        self._requests: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._look_at: tuple[tuple[float, float, float], float | None] | None = None

    # --- requests from other nodes (any thread) ---------------------------------------------

    def request(self, kind: str, value: Any) -> None:
        """Asks the agent, from any thread: ``look_at`` a world point (for
        ``ros2.look_at_hold_s``, overriding the arbiter), ``explain`` an exhibit (None: the
        one explained longest ago), or ``mode`` (engaged, semi, unengaged). Taken at the next
        ``step``, which decides at once."""
        self._requests.put((kind, value))

    def _take_requests(self) -> bool:
        """Applies the requests come since the last step; whether there were any."""
        if self._requests.empty():  # the usual step: no request, and no exception raised
            return False
        taken = False
        while True:
            try:
                kind, value = self._requests.get_nowait()
            except queue.Empty:
                return taken
            taken = True
            try:
                if kind == "look_at":
                    self._look_at = (value, None)  # held from this step's time
                elif kind == "explain":
                    self.pipeline.arbiter.explain(value)
                elif kind == "mode":
                    self.pipeline.arbiter.set_mode(value)
                else:
                    raise ValueError(f"unknown request {kind!r}")
            except ValueError as exc:
                print(f"request {kind} {value!r} refused: {exc}", file=sys.stderr, flush=True)

    def _overridden(self, t_s: float, decision: Decision) -> Decision:
        """The decision with its gaze on the requested point while the request holds."""
        if self._look_at is None:
            return decision
        point, until = self._look_at
        if until is None:
            until = t_s + self.cfg.ros2.look_at_hold_s
            self._look_at = (point, until)
        if t_s >= until:
            self._look_at = None
            return decision
        return replace(decision, gaze=GazeTarget(t_s, point, "idle", "look_at", "requested"))

    # --- the loop's thread ------------------------------------------------------------------

    def joints(self, stamp_s: float, readings: Mapping[str, float]) -> None:
        """Joint readings by actuator name (a cycle's, or a log's) into the pipeline."""
        if self._gaze is None:
            from gaze.gaze_controller import GazeController

            self._gaze = GazeController(self.cfg)
        if all(a in readings for a in self._gaze.actuators):
            self.pipeline.joints(stamp_s, self._gaze.angles_of(readings))

    def command(self, state: LoopState) -> JointCommand | None:
        """The cycle's command from the drive (None without one: hold still), and the cycle's
        readings and command to the sinks."""
        cmd = None if self.drive is None else self.drive(state)
        if state.status is not None and self.sinks.wants(JointsMsg):
            self.sinks.put(JointsMsg(state.stamp_s, self.table.names,
                                     tuple(state.status.positions_rad),
                                     None if cmd is None else tuple(cmd.targets_rad)))
        return cmd

    def cycle(self, state: LoopState) -> JointCommand | None:
        """The loop controller of ``run`` and ``record``: readings in, the command out."""
        if state.status is not None:
            self.joints(state.stamp_s, dict(zip(self.table.names, state.status.positions_rad)))
        return self.command(state)

    # --- the perception side ----------------------------------------------------------------

    def explain(self, exhibit: str | None = None) -> None:
        """A visitor asks about ``exhibit`` (None: the one explained longest ago): the arbiter
        explains it at its next decision."""
        self.pipeline.arbiter.explain(exhibit)

    def audio(self, block: AudioBlock, analysed: tuple[Any, Any] | None = None) -> bool:
        """One stereo block (and its voice activity and direction, if found elsewhere:
        ``Pipeline.audio``); returns whether it was voiced."""
        if self.sinks.wants(AudioMsg):
            self.sinks.put(AudioMsg(block.stamp_s, block.samples, block.sample_rate_hz))
        voiced = self.pipeline.audio(block, analysed)
        if self.sinks.wants(VoiceRecord):
            self.sinks.put(VoiceRecord(block.stamp_s, bool(voiced)))
        if voiced and self.pipeline.sound is not None and self.sinks.wants(SoundRecord):
            self.sinks.put(SoundRecord(self.pipeline.sound.stamp_s, self.pipeline.sound))
        return voiced

    def frames(self, stamp_s: float, frames: list[Frame], detections: list[list[Detection]],
               activity: list[list[float | None]] | None = None) -> list[FrameResult]:
        """The cameras' frames taken together at about ``stamp_s``, with their faces (and
        their mouth scores, if found with them)."""
        if self.sinks.wants(ImageMsg):
            for f in frames:
                self.sinks.put(ImageMsg(f.camera, f.stamp_s, f.image))
        results = self.pipeline.frames(stamp_s, frames, detections, activity)
        if self.sinks.wants(FramesRecord):  # the tracks are looked up only for the video
            tracks = {p.track_id: p.position_m for p in self.pipeline.persons(stamp_s)}
            self.sinks.put(FramesRecord(stamp_s, tuple(results), self.pipeline.decision,
                                        tracks))
        return results

    def step(self, t_s: float) -> Decision | None:
        """The decisions due by ``t_s`` (the schedule's, then an urgent one now); returns the
        last made, or None."""
        decision = None
        requested = self._take_requests()
        for t in self.schedule.due(t_s):
            decision = self._decide(t)
        if self.pipeline.urgent(t_s) or (requested and decision is None):
            decision = self._decide(t_s)
        return decision

    def _decide(self, t_s: float) -> Decision:
        decision = self._overridden(t_s, self.pipeline.decide(t_s))
        if self.drive is not None:
            self.drive.set_decision(decision)
        if self.sinks.wants(DecisionMsg):
            self.sinks.put(decision_msg(t_s, decision))
        if self.sinks.wants(DecisionRecord):
            self.sinks.put(DecisionRecord(t_s, decision))
        tracks, persons = self.sinks.wants(TracksMsg), self.sinks.wants(PersonsRecord)
        if tracks or persons:  # the belief's people, looked up once for the log and the view
            people = tuple(self.pipeline.persons(t_s))
            if tracks:
                self.sinks.put(tracks_msg(t_s, people))
            if persons:
                self.sinks.put(PersonsRecord(t_s, people))
        if decision.utterance is not None and self.speak is not None:
            self.speak(t_s, decision.utterance.text)
        return decision

    @property
    def decided_until_s(self) -> float:
        """The next grid time of the schedule (the decisions made cover up to it)."""
        return -math.inf if self.schedule.next_s is None else self.schedule.next_s

    def close(self) -> None:
        """Closes every sink (waiting for their queues); raises the first sink's error."""
        self.sinks.close()
