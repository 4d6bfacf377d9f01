"""The simulated room's acoustics: the reverberation time and energy of its impulse responses
(also against pyroomacoustics), echoes at the image sources' delays, the diffuse tails'
coherence, the anechoic room unchanged, the sound direction's bias toward broadside in a
reverberant room, and the world file's room keys."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from app.sim import room_acoustics as ra
from app.sim.world import PersonSpec, Room, World, WorldSpec, load_world
from app.sim.world_audio import WorldAudio
from config import RobotConfig
from config.validate import ConfigError
from gaze.kinematics import GazeAngles
from perception.doa import SPEED_OF_SOUND_M_S as C
from perception.doa import DoaTracker
from perception.sound_bearing import microphone_frame, predicted_cone_angle

FS = 16000
ROOM = Room()  # 6.5 x 6 x 2.8 m, the robot 1.5 m from the wall behind it
LO, HI = (np.array(b) for b in ROOM.bounds_m)
SOURCE = np.array([2.0, 1.0, 1.5])
MIC = np.array([0.05, 0.0, 1.2])  # not half-way up, or floor and ceiling echo as one


def _ir(rt60_s: float, seed: int = 0, **kw) -> np.ndarray:
    return ra.impulse_response(SOURCE, MIC, LO, HI, rt60_s, FS, np.random.default_rng(seed),
                               **kw)


def _direct_to_reverberant_db(h: np.ndarray, direct_sample: float) -> float:
    """Energy within 2.5 ms of the direct sound against all the rest, in dB."""
    k, w = int(direct_sample), int(0.0025 * FS)
    e = h ** 2
    direct = float(np.sum(e[max(0, k - w):k + w]))
    return 10.0 * math.log10(direct / (float(np.sum(e)) - direct))


def _edc_db(h: np.ndarray) -> np.ndarray:
    e = np.cumsum((h ** 2)[::-1])[::-1]
    return 10.0 * np.log10(np.maximum(e / e[0], 1e-300))


# --- impulse responses ----------------------------------------------------------------------

@pytest.mark.parametrize("rt60_s", [0.2, 0.4, 0.6])
def test_the_impulse_response_decays_at_the_configured_rt60(rt60_s: float) -> None:
    measured = [ra.schroeder_rt60_s(_ir(rt60_s, seed), FS) for seed in range(3)]
    assert np.median(measured) == pytest.approx(rt60_s, rel=0.15)
    pra = pytest.importorskip("pyroomacoustics")
    assert pra.experimental.measure_rt60(_ir(rt60_s), FS, decay_db=20) == pytest.approx(
        rt60_s, rel=0.15)


@pytest.mark.parametrize("rt60_s", [0.2, 0.4, 0.6])
def test_direct_to_reverberant_ratio_and_decay_agree_with_pyroomacoustics(
        rt60_s: float) -> None:
    pra = pytest.importorskip("pyroomacoustics")
    dims = HI - LO
    absorption, max_order = pra.inverse_sabine(rt60_s, dims)
    room = pra.ShoeBox(dims, fs=FS, materials=pra.Material(absorption), max_order=max_order)
    room.add_source(SOURCE - LO)
    room.add_microphone(MIC - LO)
    room.compute_rir()
    theirs = np.asarray(room.rir[0][0])[40:]  # their fractional delay filter is 40 taps late
    ours = _ir(rt60_s)
    direct = float(np.linalg.norm(SOURCE - MIC)) / C * FS
    assert _direct_to_reverberant_db(ours, direct) == pytest.approx(
        _direct_to_reverberant_db(theirs, direct), abs=2.5)
    n = min(ours.size, theirs.size)  # their gains are 1 / r like ours: total energy agrees
    assert 10 * math.log10(np.sum(ours[:n] ** 2) / np.sum(theirs[:n] ** 2)) == pytest.approx(
        0.0, abs=1.5)
    if rt60_s >= 0.4:  # at 0.2 s (absorption 0.6) their (1 - a)^k decays 50 % faster early
        e_ours, e_theirs = _edc_db(ours[:n]), _edc_db(theirs[:n])
        first_20db = e_theirs > -20.0
        assert np.max(np.abs(e_ours[first_20db] - e_theirs[first_20db])) < 2.5


def test_first_reflections_arrive_at_the_image_sources_delays() -> None:
    h = _ir(0.4)
    beta = ra.reflection_coefficient(0.4, LO, HI)
    direct_m = float(np.linalg.norm(SOURCE - MIC))
    floor_m = float(np.linalg.norm(SOURCE * [1, 1, -1] - MIC))
    ceiling_m = float(np.linalg.norm(np.array([*SOURCE[:2], 2 * HI[2] - SOURCE[2]]) - MIC))

    def arrival(distance_m: float) -> tuple[int, float]:
        """The first of an arrival's four Lagrange taps, and their sum (its gain)."""
        first = int(math.floor(distance_m / C * FS)) - 1
        return first, float(np.sum(h[first:first + 4]))

    k_direct, direct = arrival(direct_m)
    assert direct == pytest.approx(1.0 / direct_m, rel=1e-9)
    assert not h[:k_direct].any()
    k_floor, floor = arrival(floor_m)  # (|image - mic| - |source - mic|) / c after the direct
    assert floor == pytest.approx(beta / floor_m, rel=1e-9)
    assert not h[k_direct + 4:k_floor].any()  # nothing between the direct sound and the floor's
    _, ceiling = arrival(ceiling_m)
    assert ceiling == pytest.approx(beta / ceiling_m, rel=1e-9)
    assert (k_floor - k_direct) / FS == pytest.approx((floor_m - direct_m) / C, abs=1.0 / FS)
    assert ra.image_lattice(3)[0].shape[0] == 6 + 18 + 38  # images of 1, 2, 3 reflections


def _band_coherence(pairs: list[np.ndarray], freq_hz: float, half_band_hz: float) -> float:
    """The real part of the coherence of channel pairs (n, 2) around ``freq_hz``, pooled."""
    cross = power_l = power_r = 0.0
    for pair in pairs:
        spec = np.fft.rfft(pair, axis=0)
        band = np.abs(np.fft.rfftfreq(pair.shape[0], 1.0 / FS) - freq_hz) < half_band_hz
        cross += float(np.sum((spec[band, 0] * np.conj(spec[band, 1])).real))
        power_l += float(np.sum(np.abs(spec[band, 0]) ** 2))
        power_r += float(np.sum(np.abs(spec[band, 1]) ** 2))
    return cross / math.sqrt(power_l * power_r)


@pytest.fixture(scope="module")
def tails() -> list[np.ndarray]:
    """24 realisations of the late tails of a 0.6 s room, microphones 0.14 m apart."""
    return [ra.late_tail(0.6, LO, HI, 0.14, FS, np.random.default_rng(seed))
            for seed in range(24)]


@pytest.mark.parametrize("freq_hz", [300.0, 700.0, 1225.0, 2000.0])
def test_the_two_tails_and_the_ambient_noise_have_the_diffuse_field_coherence(
        tails: list[np.ndarray], freq_hz: float) -> None:
    spacing = 0.14
    expected = float(ra.diffuse_coherence(np.array([freq_hz]), spacing)[0])
    # a tail decays within ~0.1 s, so one pair resolves ~20 independent bins in 200 Hz:
    # pool several realisations, as the sinc law is an average over positions
    assert _band_coherence(tails, freq_hz, 100.0) == pytest.approx(expected, abs=0.1)
    noise = ra.diffuse_noise(1 << 16, FS, spacing, np.random.default_rng(2))
    assert _band_coherence([noise], freq_hz, 100.0) == pytest.approx(expected, abs=0.05)


# --- the world's audio ----------------------------------------------------------------------

def _world(room: Room, noise_db: float = -150.0, position=(2.0, 1.0, 1.5),
           speaking=((1.0, 4.0),)) -> World:
    person = PersonSpec("a", ((0.0, *position),), speaking, voice_seed=5)
    return World(WorldSpec("w", 5.0, seed=3, noise_level_db=noise_db, people=(person,),
                           room=room))


def _reference_lagrange(x: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Cubic Lagrange reading written out, for the anechoic reference."""
    b = np.floor(pos).astype(int)
    f = pos - b
    return (-f * (f - 1) * (f - 2) / 6 * x[b - 1] + (f + 1) * (f - 1) * (f - 2) / 2 * x[b]
            - (f + 1) * f * (f - 2) / 2 * x[b + 1] + (f + 1) * f * (f - 1) / 6 * x[b + 2])


def test_an_anechoic_room_is_the_direct_sound_and_white_noise_only(cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles(neck_yaw_rad=0.3))
    anechoic = Room(rt60_s=0.0, ambient_noise_db=None)
    audio = WorldAudio(_world(anechoic, -50.0), cfg, seed=2)
    silent = WorldAudio(World(WorldSpec("w", 5.0, seed=3, noise_level_db=-50.0,
                                        room=anechoic)), cfg, seed=2)
    n = 2000
    block = audio.block(2.0, n, (origin, axis))
    noise = silent.block(2.0, n, (origin, axis)).astype(float)
    t = 2.0 + np.arange(n) / FS
    for ch, mic in enumerate(audio.microphones_m(origin, axis)):
        r = float(np.linalg.norm(np.array([2.0, 1.0, 1.5]) - mic))
        direct = _reference_lagrange(audio.voice(0), (t - r / C) * FS) / r
        assert np.allclose(block[:, ch], direct + noise[:, ch], atol=2e-7)
    # no echo: once the last word has reached the microphones there is only the noise
    after = 4.0 + 0.01
    assert np.array_equal(audio.block(after, n, (origin, axis)),
                          silent.block(after, n, (origin, axis)))
    room = WorldAudio(_world(Room(rt60_s=0.4, ambient_noise_db=None), -50.0), cfg, seed=2)
    ringing = room.block(after, n, (origin, axis)).astype(float)
    assert ringing.std() > 3 * noise.std()  # the 0.4 s room still rings


def test_the_block_is_the_voice_through_the_rooms_impulse_responses(cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles(neck_yaw_rad=-0.4))
    audio = WorldAudio(_world(Room(rt60_s=0.4, ambient_noise_db=None)), cfg, seed=1)
    start, n = 2 * FS, 1000
    block = audio.block(start / FS, n, (origin, axis)).astype(float)
    late = audio.late_field(0)[start:start + n]
    voice = audio.voice(0)
    for ch, mic in enumerate(audio.microphones_m(origin, axis)):
        h = ra.impulse_response(np.array([2.0, 1.0, 1.5]), mic, LO, HI, 0.4, FS,
                                np.random.default_rng(0), length_s=0.15, with_tail=False)
        assert not h[int(0.1 * FS):].any()  # the images of 3 reflections are within 0.1 s
        early = np.convolve(voice[start - h.size + 1:start + n], h, "valid")
        assert np.allclose(block[:, ch], early + late[:, ch], atol=1e-5)
    assert float(np.std(late)) > 0.1 * float(np.std(block))


def test_room_audio_is_deterministic_and_the_ambient_noise_at_its_level(
        cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles())
    room = Room(rt60_s=0.4, ambient_noise_db=-40.0)
    a = WorldAudio(_world(room), cfg, seed=4).block(1.5, 777, (origin, axis))
    b = WorldAudio(_world(room), cfg, seed=4).block(1.5, 777, (origin, axis))
    c = WorldAudio(_world(room), cfg, seed=5).block(1.5, 777, (origin, axis))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    quiet = WorldAudio(_world(room, speaking=()), cfg)
    whole = quiet.block(0.0, 3 * FS, (origin, axis)).astype(float)
    assert 20 * math.log10(float(whole.std())) == pytest.approx(-40.0, abs=1.0)
    pieces = np.concatenate([quiet.block(k * 0.02, 320, (origin, axis)) for k in range(150)])
    assert np.allclose(pieces, whole[:150 * 320], atol=1e-6)  # blocks tile (sensor noise aside)


def test_in_a_repeating_world_the_end_of_a_period_rings_into_the_next(
        cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles())
    person = PersonSpec("a", ((0.0, 2.0, 1.0, 1.5),), ((3.5, 5.0),), voice_seed=5)
    spec = WorldSpec("w", 5.0, seed=3, noise_level_db=-150.0, people=(person,),
                     room=Room(rt60_s=0.4, ambient_noise_db=None))
    audio = WorldAudio(World(spec, repeat=True), cfg)
    first = audio.block(0.05, 800, (origin, axis))
    second, third = (audio.block(t, 800, (origin, axis)) for t in (5.05, 10.05))
    assert float(np.abs(first).max()) < 1e-6  # nothing before the first period
    assert float(np.abs(second).std()) > 1e-3  # the echoes of its last word
    np.testing.assert_allclose(third, second, atol=2e-5)


def _doa_errors_deg(cfg: RobotConfig, room: Room, az_deg: float) -> np.ndarray:
    """Cone-angle errors of DoaTracker on 20 ms blocks of one still speaker 2 m away."""
    origin, axis, _ = microphone_frame(cfg, GazeAngles())
    az = math.radians(az_deg)
    position = (2.0 * math.cos(az), 2.0 * math.sin(az), 1.5)
    audio = WorldAudio(_world(room, -50.0, position, ((0.5, 3.0),)), cfg)
    truth = predicted_cone_angle(position, origin, axis)
    tracker = DoaTracker(cfg.microphones.spacing_m, FS)
    errors = []
    for k in range(int(3.0 * FS / 320)):
        t = k * 320 / FS
        est = tracker.step(audio.block(t, 320, (origin, axis)), voiced=0.5 < t < 3.0)
        if 0.8 < t < 3.0:
            errors.append(math.degrees(est.cone_angle_rad - truth))
    return np.array(errors)


def test_the_sound_direction_works_in_the_room_but_is_biased_toward_broadside(
        cfg: RobotConfig) -> None:
    anechoic = _doa_errors_deg(cfg, Room(rt60_s=0.0, ambient_noise_db=None), 30.0)
    assert abs(float(np.median(anechoic))) < 0.5
    reverberant = _doa_errors_deg(cfg, Room(rt60_s=0.6), 30.0)
    assert -5.0 < float(np.median(reverberant)) < -0.4  # measured -0.9 deg: toward 0 deg
    assert np.median(np.abs(reverberant)) > np.median(np.abs(anechoic)) + 0.3


# --- world file keys ------------------------------------------------------------------------

def test_the_bundled_world_is_a_typical_room() -> None:
    room = load_world().room
    assert (room.width_m, room.depth_m, room.height_m, room.behind_m) == (6.0, 5.0, 2.8, 1.5)
    assert room.rt60_s == 0.4 and room.ambient_noise_db == -55.0
    assert ra.reflection_coefficient(0.0, LO, HI) == 0.0


@pytest.mark.parametrize(("room", "key", "message"), [
    ("{rt60_s: -0.1}", "room.rt60_s", ">= 0"),
    ("{rt60_s: 0.05}", "room.rt60_s", "too short"),
    ("{height_m: 0}", "room.height_m", "> 0"),
    ("{behind_m: -1}", "room.behind_m", "> 0"),
    ("{ambient_noise_db: 3}", "room.ambient_noise_db", "< 0"),
    ("{rt60: 0.4}", "room.rt60", "unknown key"),
])
def test_bad_room_keys_are_errors_naming_file_and_key(tmp_path: Path, room: str, key: str,
                                                      message: str) -> None:
    path = tmp_path / "room.yaml"
    path.write_text(f"name: w\nduration_s: 10\nroom: {room}\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_world(path)
    assert "room.yaml" in str(err.value) and key in str(err.value)
    assert message in str(err.value)
    quiet = tmp_path / "anechoic.yaml"
    quiet.write_text("name: w\nduration_s: 10\nroom: {rt60_s: 0, ambient_noise_db: null}\n",
                     encoding="utf-8")
    assert load_world(quiet).room == Room(rt60_s=0.0, ambient_noise_db=None)


def test_voices_and_reverberation_made_ahead_give_the_same_blocks() -> None:
    """``prepare`` makes the room's voices (float32) and late fields before the run, for
    the run's peak memory; the blocks are the same as when they are made at the first one."""
    from config import load_config

    cfg = load_config()
    spec = WorldSpec("w", 2.0, seed=3, people=(
        PersonSpec("a", ((0.0, 1.5, 0.4, 1.6),), speaking=((0.2, 1.5),), voice_seed=1),
        PersonSpec("b", ((0.0, 1.2, -0.8, 1.6),), voice_seed=2)),
        room=Room(rt60_s=0.4, ambient_noise_db=-50.0))
    ahead, lazy = WorldAudio(World(spec), cfg, 5), WorldAudio(World(spec), cfg, 5)
    ahead.prepare()
    assert ahead.voice(0).dtype == np.float32 and 1 not in ahead._voices  # b never speaks
    mics = ((0.0, 0.0, 1.6), (0.0, 1.0, 0.0))
    for t0 in (0.0, 0.5, 1.2, 1.8):
        np.testing.assert_array_equal(ahead.block(t0, 320, mics), lazy.block(t0, 320, mics))
