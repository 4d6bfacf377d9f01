"""Whose voice it is: credit over a window, visual speech activity, and the rules for
unseen-speaker hypotheses (started late, merged into a face that explains them, mirrored
behind the robot only when no face in view lies near the voice's cone)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.sim.scenarios import LOOK_UP, microphone_pose, sound_measurement
from attention.belief import Belief
from attention.visibility import camera_view
from attention.voice import cone_likelihood, mouth_odds
from config import load_config
from gaze.kinematics import GazeAngles
from perception.measurements import FaceMeasurement

CFG = load_config()
SETTINGS = CFG.attention.belief
DT = 0.04  # camera period
BLOCK = 0.02  # audio block


def face(point, origin, stamp_s: float, mouth: float | None = None) -> FaceMeasurement:
    d = np.asarray(point, dtype=float) - np.asarray(origin, dtype=float)
    rng = float(np.linalg.norm(d))
    cov = ((0.004**2, 0.0, 0.0), (0.0, 0.004**2, 0.0), (0.0, 0.0, (0.128 * rng) ** 2))
    return FaceMeasurement(stamp_s, "wide", math.atan2(d[1], d[0]),
                           math.atan2(d[2], math.hypot(d[0], d[1])), rng, cov,
                           tuple(float(v) for v in origin), 0.9, (0.0, 0.0, 30.0, 30.0),
                           mouth)


def see(b: Belief, points, t: float, angles: GazeAngles = LOOK_UP,
        mouths: dict[int, float] | None = None) -> None:
    """One wide-camera batch with a face at each of ``points`` (mouth scores by index)."""
    v = camera_view(CFG, "wide", angles, t)
    b.update_faces(t, [face(p, v.origin_m, t, (mouths or {}).get(i))
                       for i, p in enumerate(points)], [v])


def hear(b: Belief, source, t: float, sigma: float = 0.03, noise: float = 0.0,
         angles: GazeAngles = LOOK_UP) -> None:
    b.update_sound(sound_measurement(CFG, angles, source, t, sigma, noise))


def track_near(b: Belief, point, t: float):
    return min(b.persons(t), key=lambda p: math.dist(p.position_m, point))


ANNA = (2.2, 0.5, 1.6)  # about 13 deg left of the microphones
BEN = (2.0, -0.4, 1.5)  # about 11 deg right


def two_people(t_end: float = 0.4) -> tuple[Belief, float]:
    b = Belief(SETTINGS)
    t = 0.0
    while t < t_end:
        see(b, (ANNA, BEN), t)
        t += DT
    assert sum(p.status == "confirmed" for p in b.persons(t)) == 2
    return b, t


def conversation(b: Belief, t: float, turns, mouths=None, outliers=()) -> float:
    """Voice blocks from each (source, seconds) in turn, faces every camera period."""
    for source, seconds in turns:
        end = t + seconds
        k = 0
        while t < end:
            t += BLOCK
            k += 1
            if k % 2 == 0:
                see(b, (ANNA, BEN), t, mouths=mouths(t) if mouths else None)
            hear(b, BEN if (round(t / BLOCK) in outliers) else source, t)
    return t


def speak(b: Belief, t: float, source, seconds: float, faces=(ANNA, BEN),
          mouths: dict[int, float] | None = None, turn: bool = False) -> float:
    """Voice blocks from ``source`` for ``seconds``, ``faces`` every camera period (mouth
    scores by index); the first block the direction tracker's turn to it if ``turn``."""
    end, k = t + seconds, 0
    while t < end - 1e-9:
        t += BLOCK
        if k % 2 == 0:
            see(b, faces, t, mouths=mouths)
        b.update_sound(dataclasses.replace(
            sound_measurement(CFG, LOOK_UP, source, t, 0.03), new_talker=turn and k == 0))
        k += 1
    return t


def test_likelihoods_and_mouth_odds() -> None:
    assert cone_likelihood(0.0, 0.01) > 10 * cone_likelihood(16.0, 0.01)
    assert cone_likelihood(400.0, 0.01) > 0.0  # outliers are possible, not impossible
    assert mouth_odds(0.45, 1.0) == 1.0 and mouth_odds(0.0, 0.0) == 1.0
    assert mouth_odds(0.7, 1.0) / mouth_odds(0.3, 1.0) > 4.0
    assert 0.2 <= mouth_odds(0.0, 5.0) < mouth_odds(1.0, 5.0) <= 5.0


def test_the_voice_goes_to_the_face_that_explains_it_and_single_outliers_do_not_move_it(
) -> None:
    b, t = two_people()
    anna = track_near(b, ANNA, t).track_id
    ben = track_near(b, BEN, t).track_id
    outliers = {round((t + 0.3) / BLOCK), round((t + 0.7) / BLOCK)}  # two echo blocks
    t = conversation(b, t, [(ANNA, 1.0)], outliers=outliers)
    people = {p.track_id: p for p in b.persons(t)}
    assert people[anna].speaking and not people[ben].speaking
    assert b.counts["unseen_speakers"] == 0


def test_the_voice_changes_hands_within_a_few_blocks() -> None:
    b, t = two_people()
    ben = track_near(b, BEN, t).track_id
    t = conversation(b, t, [(ANNA, 1.0)])
    onset = t
    for _ in range(25):  # ben answers at once
        t += BLOCK
        hear(b, BEN, t)
        if b.person(ben, t).speaking:
            break
    assert t - onset <= 0.1
    assert b.person(ben, t).voice_onset_s == t


def test_a_moving_mouth_decides_between_faces_on_one_cone() -> None:
    """Two faces 1.5 deg apart: the voice alone cannot tell them apart, the mouths can."""
    near_ben = (2.0, -0.35, 1.5)
    b = Belief(SETTINGS)
    t = 0.0
    while t < 0.4:  # faces new to the belief come with mouth scores too
        see(b, (ANNA, near_ben), t, mouths={0: 0.45, 1: 0.45})
        t += DT
    quiet = track_near(b, near_ben, t).track_id
    talker = track_near(b, ANNA, t).track_id
    # anna's voice from between them, as echoes would blur it
    between = tuple((a + c) / 2 for a, c in zip(ANNA, near_ben))
    for k in range(50):
        t += BLOCK
        if k % 2 == 0:
            see(b, (ANNA, near_ben), t, mouths={0: 0.9, 1: 0.05})
        hear(b, between, t, sigma=0.2)
    assert b.person(talker, t).speaking and not b.person(quiet, t).speaking


def test_an_unseen_speaker_needs_several_blocks_no_face_explains() -> None:
    b, t = two_people()
    side = (0.5, 2.2, 1.6)  # far to the left, out of view
    for _ in range(SETTINGS.unseen_speaker_blocks - 1):
        t += BLOCK
        hear(b, side, t)
    assert b.counts["unseen_speakers"] == 0
    t += BLOCK
    hear(b, side, t)
    assert b.counts["unseen_speakers"] == 1
    (h,) = [p for p in b.persons(t) if p.unseen_speaker]
    assert h.speaking


def test_a_hypothesis_a_visible_face_explains_is_merged_into_it() -> None:
    """A voice from the side starts a hypothesis; the speaker then walks into view, their
    face is tracked, and the voice, now explained by the face, merges the hypothesis."""
    b = Belief(SETTINGS)
    speaker = (1.6, 1.1, 1.6)  # out of the wide view at LOOK_UP
    view = camera_view(CFG, "wide", LOOK_UP, 0.0)
    assert not view.sees(speaker)
    t = 0.0
    for _ in range(10):
        t += BLOCK
        hear(b, speaker, t)
    assert b.counts["unseen_speakers"] == 1
    (heard,) = b.persons(t)
    turned = GazeAngles(neck_yaw_rad=0.35, neck_pitch_rad=-0.25)
    assert camera_view(CFG, "wide", turned, t).sees(speaker)
    for k in range(40):  # the robot turned: face and voice together
        t += BLOCK
        if k % 2 == 0:
            see(b, (speaker,), t, turned)
        hear(b, speaker, t, angles=turned)
    people = b.persons(t)
    assert not [p for p in people if p.unseen_speaker]
    (p,) = [p for p in people if p.status == "confirmed"]
    assert p.speaking and math.dist(p.position_m, speaker) < 0.3
    assert b.counts["takeovers"] + b.counts["merged"] >= 1 and b.counts["flipped"] == 0
    assert p.track_id == heard.track_id  # heard first: the person keeps that id


def test_a_face_that_a_hypothesis_heard_first_is_merged_into_takes_its_id() -> None:
    """A voice from out of view, biased by echoes, starts a hypothesis; the robot turns,
    the speaker's face, 6 deg off the hypothesis, starts a track of its own; the next blocks
    gate with both and merge them. The person keeps the id they were heard under first."""
    b = Belief(SETTINGS)
    speaker = (1.6, 1.1, 1.6)  # out of the wide view at LOOK_UP
    t = 0.0
    for _ in range(8):
        t += BLOCK
        hear(b, speaker, t, sigma=0.01, noise=math.radians(6.0))
    (heard,) = b.persons(t)
    assert heard.unseen_speaker
    turned = GazeAngles(neck_yaw_rad=0.35, neck_pitch_rad=-0.25)
    for _ in range(4):  # the face alone: a track of its own, confirmed
        t += DT
        see(b, (speaker,), t, turned)
    assert b.counts["takeovers"] == 0
    for k in range(20):  # face and unbiased voice together
        t += BLOCK
        if k % 2 == 0:
            see(b, (speaker,), t, turned)
        hear(b, speaker, t, sigma=0.05, angles=turned)
    assert b.counts["merged"] == 1 and b.counts["takeovers"] == 0
    (p,) = b.persons(t)
    assert p.track_id == heard.track_id and not p.unseen_speaker and p.speaking
    assert p.first_seen_s == heard.first_seen_s and math.dist(p.position_m, speaker) < 0.3


def test_no_mirror_while_a_face_in_view_lies_near_the_voice() -> None:
    """Echoes bias the first blocks so far off ben's face that a hypothesis starts; looked
    at, it is not found, but ben's face lies near the voice's cone: the hypothesis is merged
    into ben, never moved behind the robot."""
    b, t = two_people()
    ben = track_near(b, BEN, t).track_id
    origin, _, _ = microphone_pose(CFG, LOOK_UP)
    for _ in range(8):  # 6 deg toward broadside, sigma far too small: no gate with ben
        t += BLOCK
        hear(b, BEN, t, sigma=0.01, noise=math.radians(6.0))
    assert b.counts["unseen_speakers"] == 1
    (h,) = [p for p in b.persons(t) if p.unseen_speaker]
    assert h.position_m[0] > origin[0]  # in front
    for _ in range(SETTINGS.confirm_window + 2):
        t += DT
        see(b, (ANNA, BEN), t)  # the hypothesis lies in view; no face is found there
    people = b.persons(t)
    assert not [p for p in people if p.unseen_speaker]
    assert b.counts["flipped"] == 0 and b.counts["merged"] == 1
    assert b.person(ben, t).speaking
    assert all(p.position_m[0] > 0.0 for p in people)


def test_a_hypothesis_between_two_faces_is_merged_into_the_one_seen_talking() -> None:
    """Carla talks; her voice comes biased toward anna, whose face is nearer that cone, and
    starts a hypothesis. It is merged into carla, whose mouth is seen moving, not into anna,
    not seen still but nearer the cone: when a block of the voice gates with both faces, and
    when the hypothesis is looked at and not found (``mouth``: a short glimpse of the faces
    between the blocks)."""
    carla = (2.2, 0.25, 1.6)  # about 6.5 deg left: 7 deg from anna, both in view
    between = (2.2, 0.42, 1.6)  # the voice's cone: nearer anna's than carla's
    mouths = {0: 0.40, 1: 0.75}
    for later_sigma in (0.05, None):  # later blocks gate with both faces; no later blocks
        b = Belief(SETTINGS)
        t = 0.0
        while t < 0.4:
            see(b, (ANNA, carla), t, mouths=mouths)
            t += DT
        talker, quiet = track_near(b, carla, t).track_id, track_near(b, ANNA, t).track_id
        for k in range(8):  # sigma far too small: the blocks gate with neither face
            t += BLOCK
            if k % 4 == 0:
                see(b, (ANNA, carla), t, mouths=mouths)
            hear(b, between, t, sigma=0.005)
        assert b.counts["unseen_speakers"] == 1
        for k in range(SETTINGS.confirm_window + 2):
            t += DT
            see(b, (ANNA, carla), t, mouths=mouths)
            if later_sigma is not None and k < 4:
                hear(b, between, t, sigma=later_sigma)
        assert not [p for p in b.persons(t) if p.unseen_speaker]
        assert b.counts["flipped"] == 0 and b.counts["merged"] == 1
        assert b.person(talker, t).speaking and not b.person(quiet, t).speaking


def test_the_mirror_is_still_taken_when_no_face_is_near_the_cone() -> None:
    b = Belief(SETTINGS)
    speaker = (-1.2, 1.5, 1.6)  # behind-left: heard at the mirrored front bearing
    t = 0.0
    for _ in range(10):
        t += BLOCK
        hear(b, speaker, t)
    (h,) = b.persons(t)
    assert h.unseen_speaker and h.position_m[0] > 0.0
    origin, _, _ = microphone_pose(CFG, LOOK_UP)
    front_az = math.atan2(h.position_m[1] - origin[1], h.position_m[0] - origin[0])
    look = GazeAngles(neck_yaw_rad=front_az - 0.1, neck_pitch_rad=-0.25)
    other = (2.25, 1.09, 1.6)  # a face in view, 0.45 rad from the voice's cone
    assert camera_view(CFG, "wide", look, t).sees(other)
    for _ in range(SETTINGS.confirm_window + 2):
        t += DT
        see(b, (other,), t, look)
    assert b.counts["flipped"] == 1
    (h2,) = [p for p in b.persons(t) if p.unseen_speaker]
    assert h2.position_m[0] < 0.0


def test_voice_settings_come_from_the_config() -> None:
    settings = dataclasses.replace(SETTINGS, unseen_speaker_blocks=2)
    b = Belief(settings)
    assert b.voices.settings.unseen_blocks == 2
    t = 0.0
    for _ in range(2):
        t += BLOCK
        hear(b, (0.5, 2.2, 1.6), t)
    assert b.counts["unseen_speakers"] == 1


def test_the_pipeline_decides_at_once_when_a_new_speaker_may_take_the_floor() -> None:
    """A voice from the side (nobody seen): once its speech has lasted the arbiter's
    ``speaker_confirm_s``, the pipeline asks for a decision before the next period, and
    the decision goes to the voice."""
    from app.runtime.pipeline import Pipeline
    from app.sim.world import PersonSpec, Room, World, WorldSpec
    from app.sim.world_audio import WorldAudio
    from perception.microphone import AudioBlock
    from perception.sound_bearing import microphone_frame

    spec = WorldSpec("w", 3.0, seed=1, people=(
        PersonSpec("a", ((0.0, 1.0, 1.8, 1.6),), speaking=((0.5, 3.0),), voice_seed=3),),
        room=Room(rt60_s=0.0, ambient_noise_db=None))
    audio = WorldAudio(World(spec), CFG, seed=1)
    pipe = Pipeline(CFG)
    origin, axis, _ = microphone_frame(CFG, LOOK_UP)
    confirm = CFG.attention.arbiter.speaker_confirm_s
    first_urgent = None
    t = 0.0
    while t < 3.0 and first_urgent is None:
        pipe.joints(t, LOOK_UP)
        block = audio.block(t, 320, (origin, axis))
        pipe.audio(AudioBlock(t, block, 16000))
        t += BLOCK
        if pipe.urgent(t):
            first_urgent = t
    assert first_urgent is not None
    onset = max(p.voice_onset_s for p in pipe.persons(t))
    assert onset + confirm <= first_urgent <= onset + confirm + 3 * BLOCK
    d = pipe.decide(first_urgent)
    assert d.gaze.reason == "unseen speaker" and not pipe.urgent(first_urgent)


def test_a_run_of_speech_spans_its_blocks_whole() -> None:
    """Five 20 ms blocks credited to ben are 100 ms of speech, from the first block's start
    to the last one's end: the arbiter's ``speaker_confirm_s`` (0.1 s) is reached with them,
    and the floor goes to ben."""
    from attention.arbiter import Arbiter

    b, t = two_people()
    arbiter = Arbiter(CFG)
    first = t + BLOCK
    for _ in range(5):
        t += BLOCK
        see(b, (ANNA, BEN), t)
        b.update_sound(dataclasses.replace(
            sound_measurement(CFG, LOOK_UP, BEN, t, 0.03, 0.0), duration_s=BLOCK))
    ben = track_near(b, BEN, t)
    assert ben.voice_onset_s == first - BLOCK / 2
    assert ben.last_voice_s - ben.voice_onset_s == pytest.approx(
        CFG.attention.arbiter.speaker_confirm_s)
    d = arbiter.step(t, b.persons(t))
    assert d.gaze.reason == "speaking" and arbiter.focus == ben.track_id


class ScriptedVad:
    """A voice activity detector that says voiced exactly inside ``voiced_s`` intervals of
    block start times (a real room's VAD misses blocks where two voices overlap)."""

    def __init__(self, voiced_s: tuple[tuple[float, float], ...]) -> None:
        self.voiced_s = voiced_s
        self.t = 0.0

    def step(self, samples: np.ndarray):
        from perception.vad import VadResult

        voiced = any(a <= self.t + 1e-9 < b for a, b in self.voiced_s)
        self.t += len(samples) / 16000
        return VadResult(voiced, 0.5 if voiced else 0.0, 5.0, 120.0, 20.0, 0.5)


def test_the_pipeline_asks_again_when_a_gap_held_the_new_speech_under_the_confirm_time(
        ) -> None:
    """The voice starts, pauses (unvoiced blocks) before it has lasted ``speaker_confirm_s``,
    then goes on: its first block past the confirm time asks for a decision at once, not at
    the next period, and the decision goes to the voice."""
    from app.runtime.pipeline import Pipeline
    from app.sim.world import PersonSpec, Room, World, WorldSpec
    from app.sim.world_audio import WorldAudio
    from perception.microphone import AudioBlock
    from perception.sound_bearing import microphone_frame

    spec = WorldSpec("w", 3.0, seed=1, people=(
        PersonSpec("a", ((0.0, 1.0, 1.8, 1.6),), speaking=((0.5, 3.0),), voice_seed=3),),
        room=Room(rt60_s=0.0, ambient_noise_db=None))
    audio = WorldAudio(World(spec), CFG, seed=1)
    pipe = Pipeline(CFG)
    gap = (0.66, 0.8)
    pipe.vad = ScriptedVad(((0.5, gap[0]), (gap[1], 3.0)))  # type: ignore[assignment]
    origin, axis, _ = microphone_frame(CFG, LOOK_UP)
    urgent = []
    t = 0.0
    while t < 1.2:
        pipe.joints(t, LOOK_UP)
        block = audio.block(t, 320, (origin, axis))
        pipe.audio(AudioBlock(t, block, 16000))
        t += BLOCK
        if pipe.urgent(t):
            urgent.append(t)
            d = pipe.decide(t)
    confirm = CFG.attention.arbiter.speaker_confirm_s
    onset = max(p.voice_onset_s for p in pipe.persons(t))
    assert onset < gap[0] < onset + confirm  # one run of speech, the gap before its confirm
    after_gap = [u for u in urgent if u > gap[1]]
    assert after_gap and after_gap[0] <= gap[1] + 2 * BLOCK + 1e-9
    assert d.gaze.reason == "unseen speaker"


def test_a_face_seen_talking_is_speaking_too_while_another_voice_fills_the_direction() -> None:
    """Anna talks (the direction is hers); ben's mouth is seen moving clearly: ben is
    speaking too, from his first such block, without his cone; a still face is not."""
    b, t = two_people()
    anna = track_near(b, ANNA, t).track_id
    ben = track_near(b, BEN, t).track_id
    t = conversation(b, t, [(ANNA, 0.5)], mouths=lambda _t: {0: 0.7, 1: 0.3})
    assert b.person(anna, t).speaking and not b.person(ben, t).speaking
    t = conversation(b, t, [(ANNA, 0.3)], mouths=lambda _t: {0: 0.7, 1: 0.8})
    assert b.person(anna, t).speaking and b.person(ben, t).speaking
    assert b.person(ben, t).voice_onset_s > b.person(anna, t).voice_onset_s
    assert b.counts["unseen_speakers"] == 0
    # his run is his mouth's alone (the arbiter confirms it longer), until the voice's
    # direction is his too
    assert b.person(ben, t).mouth_only and not b.person(anna, t).mouth_only
    t = conversation(b, t, [(BEN, 0.3)], mouths=lambda _t: {0: 0.3, 1: 0.8})
    assert b.person(ben, t).speaking and not b.person(ben, t).mouth_only


def test_a_voice_back_after_a_pause_as_the_direction_turns_to_it_is_a_new_run() -> None:
    """Ben speaks, anna answers for 1 s (ben is still in his speaking hold), then the
    direction turns to ben again: his voice after a pause over ``run_gap_s`` is a new run,
    newer than anna's, so the floor goes back to him. Back after a short pause, or with no
    turn of the direction (the voice credited to him again on the same cone), his run goes
    on, its onset kept."""
    from attention.arbiter import Arbiter

    assert SETTINGS.run_gap_s < 1.0 < SETTINGS.speaking_hold_s

    b, t = two_people()
    ben = track_near(b, BEN, t).track_id
    anna = track_near(b, ANNA, t).track_id
    t = conversation(b, t, [(BEN, 0.4), (ANNA, 0.25)])
    first = b.person(ben, t).voice_onset_s
    t = speak(b, t, BEN, 0.2, turn=True)  # after a pause shorter than run_gap_s
    assert b.person(ben, t).voice_onset_s == first
    arbiter = Arbiter(CFG)
    for turned in (False, True):
        t = conversation(b, t, [(ANNA, 1.0)])
        assert b.person(ben, t).speaking  # held: silent for less than speaking_hold_s
        assert b.person(anna, t).voice_onset_s > first
        assert arbiter.step(t, b.persons(t)).gaze.track_id == anna
        t = speak(b, t, BEN, 0.2, turn=turned)
        newer = b.person(ben, t).voice_onset_s > b.person(anna, t).voice_onset_s
        assert newer == turned
        d = arbiter.step(t, b.persons(t))
        assert d.gaze.track_id == (ben if turned else anna)
    assert d.gaze.reason == "speaking"


def test_a_wide_block_does_not_merge_a_hypothesis_into_a_face_far_off_its_cone() -> None:
    """A voice from out of view starts a hypothesis while another face is in view, 34 deg
    off its cone; blocks whose sigma a turning head has widened (17 deg) would let that face
    fit the gate: the hypothesis is not merged into it (``MERGE_MAX_RAD``)."""
    from attention.voice import MERGE_MAX_RAD

    b = Belief(SETTINGS)
    speaker = (1.6, 1.1, 1.6)  # out of the wide view at LOOK_UP, 34 deg left
    other = (2.0, 0.0, 1.5)  # straight ahead, in view
    view = camera_view(CFG, "wide", LOOK_UP, 0.0)
    assert not view.sees(speaker) and view.sees(other)
    t = 0.0
    while t < 0.4:
        see(b, (other,), t)
        t += DT
    for k in range(10):
        t += BLOCK
        if k % 2 == 0:
            see(b, (other,), t)
        hear(b, speaker, t)
    assert b.counts["unseen_speakers"] == 1
    wide = 0.3
    assert math.radians(34.0) / wide < 2.0 and math.radians(34.0) > MERGE_MAX_RAD
    for k in range(20):
        t += BLOCK
        if k % 2 == 0:
            see(b, (other,), t)
        hear(b, speaker, t, sigma=wide)
    assert b.counts["merged"] == 0
    assert [p for p in b.persons(t) if p.unseen_speaker]
    assert not track_near(b, other, t).speaking


def test_a_mouth_does_not_carry_a_run_on_once_the_direction_turned_from_it() -> None:
    """A face in view talks on its own cone for 0.6 s, its mouth moving; then the direction
    tracker turns to a voice out of view while the face's mouth still scores as talking
    (the score's window lags ``MOUTH_LAG_S``). Its mouth no longer credits it: the floor
    goes to the unseen speaker once the face's voice is ``VOICING_S`` old; once the run's
    hold is over, the mouth starts a run of its own. Without the turn (a second talker the
    tracker did not take over), or after a run shorter than the window (the direction
    flipping between two talkers as one starts), the mouth keeps the face speaking."""
    from attention.arbiter import VOICING_S, Arbiter
    from attention.voice import MOUTH_LAG_S
    from perception.mouth_activity import MouthSettings

    assert MouthSettings().window_s == MOUTH_LAG_S
    speaker = (1.6, 1.1, 1.6)  # out of the wide view at LOOK_UP, 34 deg left
    other = (2.0, 0.0, 1.5)  # straight ahead, in view
    assert camera_view(CFG, "wide", LOOK_UP, 0.0).sees(other)

    def talk(b: Belief, t: float, source, seconds: float, turn: bool = False) -> float:
        # the face's mouth: talking
        return speak(b, t, source, seconds, (other,), mouths={0: 0.75}, turn=turn)

    for turn, run_s in ((True, 0.6), (False, 0.6), (True, 0.1)):
        assert (run_s >= MOUTH_LAG_S) == (run_s == 0.6)
        b = Belief(SETTINGS)
        t = 0.0
        while t < 0.4:
            see(b, (other,), t)
            t += DT
        arbiter = Arbiter(CFG)
        t = talk(b, t, other, run_s)
        face_id = track_near(b, other, t).track_id
        turned_s = t
        t = talk(b, t, speaker, 0.5, turn)
        assert b.counts["unseen_speakers"] == 1
        heard_s = b.person(face_id, t).last_voice_s
        d = arbiter.step(t, b.persons(t))
        if turn and run_s >= MOUTH_LAG_S:
            assert heard_s < turned_s + 0.15  # a few blocks of the filter's memory, no more
            assert t - heard_s > VOICING_S and d.gaze.reason == "unseen speaker"
            # once its run's hold is over, the mouth starts a run of its own
            t = talk(b, t, speaker, SETTINGS.speaking_hold_s)
            face = b.person(face_id, t)
            assert face.speaking and face.mouth_only and face.voice_onset_s > heard_s
        else:
            assert heard_s > t - 2 * BLOCK  # its mouth credits it to the end
            assert d.gaze.track_id == face_id
