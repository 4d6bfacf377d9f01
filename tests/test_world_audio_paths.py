"""The world audio's faster block paths give the very bits of the plain ones: the early
reflections one microphone at a time against both at once, and the late field and ambient
noise read as slices against boolean masks."""

from __future__ import annotations

import numpy as np
import pytest

from app.sim import room_acoustics as ra
from app.sim.world import PersonSpec, Room, World, WorldSpec
from app.sim.world_audio import (
    _AMBIENT_CHUNK,
    MIN_DISTANCE_M,
    WorldAudio,
    _gate,
    _gate_knots,
    _lagrange4,
    _on_plateau,
)
from config import RobotConfig
from perception.doa import SPEED_OF_SOUND_M_S


def _plain_early(audio: WorldAudio, index: int, voice: np.ndarray, p0: np.ndarray,
                 p1: np.ndarray, mics: tuple[np.ndarray, np.ndarray], t: np.ndarray,
                 ramp: np.ndarray) -> np.ndarray:
    """The early reflections as first written: all images and both microphones at once."""
    im0, reflections = ra.image_positions(p0, audio.lo_m, audio.hi_m, audio.order)
    im1, _ = ra.image_positions(p1, audio.lo_m, audio.hi_m, audio.order)
    m = np.stack(mics)[:, None, :]
    d0 = np.linalg.norm(im0[None] - m, axis=2)[..., None]
    d1 = np.linalg.norm(im1[None] - m, axis=2)[..., None]
    dist = d0 + (d1 - d0) * ramp
    emitted = t - dist / SPEED_OF_SOUND_M_S
    if audio.world.repeat:
        emitted = np.fmod(emitted, audio.world.duration_s)
    wall = (audio.beta ** reflections)[None, :, None]
    spec = audio.world.spec.people[index]
    knots = _gate_knots(spec)
    gain = (wall / np.maximum(dist, MIN_DISTANCE_M)).ravel()
    if knots is None or not _on_plateau(knots, float(emitted.min()), float(emitted.max())):
        gate = (_gate(spec, emitted.ravel()) if knots is None
                else np.interp(emitted.ravel(), knots[0], knots[1], left=0.0, right=0.0))
        gain = gate * gain
        live = gain != 0.0
    else:
        live = None
    if live is None or live.all():
        heard = gain * _lagrange4(voice, emitted.ravel() * audio.fs)
    else:
        heard = np.zeros(gain.size)
        heard[live] = gain[live] * _lagrange4(voice, emitted.ravel()[live] * audio.fs)
    return heard.reshape(dist.shape).sum(axis=1).T


def _world(repeat: bool, overlapping: bool) -> World:
    speaking = ((0.5, 1.2), (1.0, 2.0)) if overlapping else ((0.5, 1.2), (1.5, 2.0))
    person = PersonSpec("a", ((0.0, 2.0, 0.5, 1.6), (3.0, 1.0, -1.0, 1.5)), speaking,
                        voice_seed=2)
    return World(WorldSpec("w", 3.0, seed=1, people=(person,), room=Room(rt60_s=0.5)),
                 repeat=repeat)


@pytest.mark.parametrize(("repeat", "overlapping"), [(False, False), (True, False),
                                                     (False, True)])
def test_early_reflections_per_microphone_are_bit_identical(cfg: RobotConfig, repeat: bool,
                                                             overlapping: bool) -> None:
    audio = WorldAudio(_world(repeat, overlapping), cfg, seed=3)
    audio.voice(0)
    voice = audio._padded_voices[0]
    n = 320
    ramp = np.arange(n) / n
    mics = audio.microphones_m((0.0, 0.0, 1.2), (0.1, 1.0, 0.05))
    for t0 in (0.4, 0.49, 0.52, 0.8, 1.19, 1.21, 1.45, 1.9, 2.0, 2.05, 2.99, 3.3, 4.0):
        t = t0 + np.arange(n) / audio.fs
        p0 = np.asarray(audio.world.position_at(0, t0))
        p1 = np.asarray(audio.world.position_at(0, t0 + n / audio.fs))
        fast = audio._early(0, voice, p0, p1, mics, t, ramp)
        plain = _plain_early(audio, 0, voice, p0, p1, mics, t, ramp)
        assert fast.shape == plain.shape
        assert np.ascontiguousarray(fast).tobytes() == np.ascontiguousarray(plain).tobytes()


def _plain_late_at(audio: WorldAudio, index: int, t0_s: float, n: int) -> np.ndarray:
    late = audio.late_field(index)
    idx = int(round(t0_s * audio.fs)) + np.arange(n)
    out = np.zeros((n, 2))
    ok = (idx >= 0) & (idx < late.shape[0])
    out[ok] = late[idx[ok]]
    return out


def _plain_ambient_at(audio: WorldAudio, t0_s: float, n: int) -> np.ndarray:
    hop = _AMBIENT_CHUNK // 2
    idx = int(round(t0_s * audio.fs)) + np.arange(n)
    out = np.zeros((n, 2))
    for k in range(int(idx[0] // hop) - 1, int(idx[-1] // hop) + 1):
        sel = (idx >= k * hop) & (idx < k * hop + _AMBIENT_CHUNK)
        out[sel] += audio._ambient_chunk(k)[idx[sel] - k * hop]
    return out


def test_late_field_and_ambient_noise_as_slices_are_bit_identical(cfg: RobotConfig) -> None:
    audio = WorldAudio(_world(False, False), cfg, seed=3)
    field_s = audio.late_field(0).shape[0] / audio.fs
    hop_s = _AMBIENT_CHUNK // 2 / audio.fs
    for t0 in (-0.05, -0.01, 0.0, 0.7, hop_s - 0.01, 2 * hop_s - 0.005, field_s - 0.01,
               field_s + 0.5):
        for n in (1, 320, 777, 20000):
            assert audio._late_at(0, t0, n).tobytes() == _plain_late_at(audio, 0, t0, n).tobytes()
            assert audio._ambient_at(t0, n).tobytes() == _plain_ambient_at(audio, t0, n).tobytes()


def _plain_direct(audio: WorldAudio, spec: PersonSpec, voice: np.ndarray, p0: np.ndarray,
                  p1: np.ndarray, mics: tuple[np.ndarray, np.ndarray], t: np.ndarray,
                  ramp: np.ndarray, out: np.ndarray) -> None:
    """The direct sound as first written: one microphone after the other."""
    for ch, mic in enumerate(mics):
        d0, d1 = np.linalg.norm(p0 - mic), np.linalg.norm(p1 - mic)
        dist = d0 + (d1 - d0) * ramp
        emitted = t - dist / SPEED_OF_SOUND_M_S
        if audio.world.repeat:
            emitted = np.fmod(emitted, audio.world.duration_s)
        gain = _gate(spec, emitted) / np.maximum(dist, MIN_DISTANCE_M)
        if not gain.any():
            continue
        out[:, ch] += gain * _lagrange4(voice, emitted * audio.fs)


@pytest.mark.parametrize(("repeat", "overlapping"), [(False, False), (True, False),
                                                     (False, True)])
def test_direct_sound_of_both_microphones_at_once_is_bit_identical(
        cfg: RobotConfig, repeat: bool, overlapping: bool) -> None:
    audio = WorldAudio(_world(repeat, overlapping), cfg, seed=3)
    audio.voice(0)
    voice = audio._padded_voices[0]
    spec = audio.world.spec.people[0]
    n = 320
    ramp = np.arange(n) / n
    rng = np.random.default_rng(8)
    for t0 in (0.4, 0.49, 0.4995, 0.52, 0.8, 1.19, 1.1999, 1.21, 1.45, 1.9, 2.0, 2.05, 2.99, 3.3):
        mics = audio.microphones_m(rng.uniform(-0.5, 0.5, 3) + (0.0, 0.0, 1.2),
                                   rng.uniform(-1.0, 1.0, 3))
        t = t0 + np.arange(n) / audio.fs
        p0 = np.asarray(audio.world.position_at(0, t0))
        p1 = np.asarray(audio.world.position_at(0, t0 + n / audio.fs))
        start = rng.standard_normal((n, 2))
        fast, plain = start.copy(), start.copy()
        audio._direct(spec, voice, p0, p1, mics, t, ramp, fast)
        _plain_direct(audio, spec, voice, p0, p1, mics, t, ramp, plain)
        assert fast.tobytes() == plain.tobytes()
