"""Sound direction: GCC-PHAT on known delays, the sign convention, the tracker in simulated
rooms, and the cone angle placed in the global frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.sim.signals import speech_like
from config import RobotConfig
from gaze.kinematics import GazeAngles, link_pose
from perception.doa import (
    DoaEstimate,
    DoaTracker,
    cone_angle_rad,
    gcc_lags_s,
    gcc_phat,
    max_tau_s,
)
from perception.sound_bearing import (
    axis_turn_rad,
    horizontal_azimuth_rad,
    microphone_frame,
    predicted_cone_angle,
    sound_measurement,
)
from perception.vad import VoiceActivityDetector
from tests.pra_rooms import pra_room

FS = 16000
SPACING = 0.14
MAX_TAU = max_tau_s(SPACING)
BLOCK = 320


def _delayed_pair(x: np.ndarray, delay_samples: float) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) with the right channel ``delay_samples`` later (fractional by FFT phase),
    cut from the middle so no circular wrap is seen."""
    spec = np.fft.rfft(x)
    w = 2 * np.pi * np.fft.rfftfreq(x.size)
    right = np.fft.irfft(spec * np.exp(-1j * w * delay_samples), x.size)
    cut = slice(x.size // 4, 3 * x.size // 4)
    return x[cut], right[cut]


@settings(max_examples=40, deadline=None)
@given(delay=st.floats(-6.0, 6.0), seed=st.integers(0, 2**16))
def test_gcc_phat_recovers_fractional_delays_of_noise(delay: float, seed: int) -> None:
    x = np.random.default_rng(seed).standard_normal(2048)
    left, right = _delayed_pair(x, delay)
    tau, conf, corr = gcc_phat(left, right, FS, MAX_TAU)
    assert tau * FS == pytest.approx(delay, abs=0.1)
    assert conf > 0.8
    assert corr.shape == gcc_lags_s(FS, MAX_TAU).shape


@pytest.mark.parametrize("delay", [-6.0, -3.0, -1.0, 0.0, 1.0, 2.0, 5.0, -4.7, -0.3, 0.25, 3.6])
def test_gcc_phat_on_speech_integer_and_fractional_both_signs(delay: float) -> None:
    speech, mask = speech_like(1.0, FS, np.random.default_rng(4))
    i = int(np.flatnonzero(mask)[0])
    x = speech[i:i + 1024] + 1e-4 * np.random.default_rng(1).standard_normal(1024)
    left, right = _delayed_pair(x, delay)
    for beta in (1.0, 0.7):
        tau, conf, _ = gcc_phat(left, right, FS, MAX_TAU, beta=beta)
        assert tau * FS == pytest.approx(delay, abs=0.1)
        assert conf > 0.5


def test_gcc_phat_snr_weighting_and_uncorrelated_noise() -> None:
    rng = np.random.default_rng(9)
    tau, conf, _ = gcc_phat(rng.standard_normal(512), rng.standard_normal(512), FS, MAX_TAU)
    assert conf < 0.3 and abs(tau) <= MAX_TAU
    x = rng.standard_normal(2048)
    left, right = _delayed_pair(x, 2.5)
    noise_psd = np.full(2048 // 2 + 1, 1e-6)
    tau, conf, _ = gcc_phat(left, right, FS, MAX_TAU, noise_psd=noise_psd)
    assert tau * FS == pytest.approx(2.5, abs=0.1)
    with pytest.raises(ValueError):
        gcc_phat(left, right[:-1], FS, MAX_TAU)


def test_cone_angle_sign_a_source_on_the_left_is_positive() -> None:
    """A source on the left reaches the left microphone (channel 0) first: the right channel
    lags, tau > 0, and the cone angle is positive, like the azimuth."""
    azimuth = math.radians(35.0)
    delay = SPACING * math.sin(azimuth) / 343.0 * FS  # right lags by this many samples
    left, right = _delayed_pair(np.random.default_rng(2).standard_normal(2048), delay)
    tau, _, _ = gcc_phat(left, right, FS, MAX_TAU)
    assert tau > 0
    assert cone_angle_rad(tau, SPACING) == pytest.approx(azimuth, abs=math.radians(1.0))
    tau, _, _ = gcc_phat(right, left, FS, MAX_TAU)  # swapped: the source is on the right
    assert cone_angle_rad(tau, SPACING) == pytest.approx(-azimuth, abs=math.radians(1.0))


def test_cone_angle_formula_and_clipping() -> None:
    assert cone_angle_rad(0.0, SPACING) == 0.0
    assert cone_angle_rad(MAX_TAU, SPACING) == pytest.approx(math.pi / 2)
    assert cone_angle_rad(-2 * MAX_TAU, SPACING) == pytest.approx(-math.pi / 2)
    tau = 0.2e-3
    assert cone_angle_rad(tau, SPACING) == pytest.approx(math.asin(343.0 * tau / SPACING))
    assert cone_angle_rad(tau, SPACING, 340.0) == pytest.approx(math.asin(340.0 * tau / SPACING))


def _room(rt60_s: float, snr_db: float, azimuth_deg: float, seed: int = 0,
          distance_m: float = 1.5) -> np.ndarray:
    """Speech in a 6 x 5 x 3 m shoebox, source and microphones at 1.2 m height."""
    return pra_room(rt60_s, snr_db, azimuth_deg, seed, distance_m)


def _track(x: np.ndarray, block: int = BLOCK) -> tuple[np.ndarray, list[DoaEstimate]]:
    vad = VoiceActivityDetector(FS, block_s=block / FS)
    tracker = DoaTracker(SPACING, FS)
    angles, estimates = [], []
    for i in range(0, x.shape[0] - block + 1, block):
        voiced = vad.step(x[i:i + block]).voiced
        est = tracker.step(x[i:i + block], voiced)
        estimates.append(est)
        if voiced:
            angles.append(est.cone_angle_rad)
    return np.degrees(angles), estimates


@pytest.mark.parametrize("azimuth", [-40.0, 25.0])
def test_tracker_anechoic_is_exact(azimuth: float) -> None:
    angles, _ = _track(_room(0.0, 40.0, azimuth))
    assert angles.size > 20
    assert np.percentile(np.abs(angles - azimuth), 90) < 0.5


@pytest.mark.parametrize(("rt60", "snr", "azimuth"), [
    (0.3, 10.0, -45.0), (0.3, 30.0, 60.0), (0.3, 10.0, 20.0),
    (0.6, 10.0, 20.0), (0.6, 30.0, -45.0), (0.6, 10.0, 60.0),
])
def test_tracker_in_reverberant_rooms(rt60: float, snr: float, azimuth: float) -> None:
    angles, estimates = _track(_room(rt60, snr, azimuth))
    errors = np.abs(angles - azimuth)
    assert angles.size > 20
    assert np.median(errors) < 2.5 and np.percentile(errors, 90) < 5.0
    voiced = [e for e in estimates if e.confidence > 0]
    assert all(0.0 < e.sigma_rad <= math.pi / 2 for e in voiced)


def test_tracker_does_not_depend_on_the_block_length() -> None:
    x = _room(0.3, 30.0, 30.0)
    medians = [np.median(_track(x, block)[0]) for block in (160, 320, 512)]
    assert max(medians) - min(medians) < 1.0
    assert all(abs(m - 30.0) < 1.5 for m in medians)


def test_tracker_ignores_unvoiced_blocks_and_ages_its_confidence() -> None:
    rng = np.random.default_rng(1)
    tracker = DoaTracker(SPACING, FS)
    est = tracker.step(rng.standard_normal((BLOCK, 2)), voiced=False)
    assert est.confidence == 0.0 and est.sigma_rad == pytest.approx(math.pi / 2)
    x = np.random.default_rng(2).standard_normal(FS)
    left, right = _delayed_pair(np.concatenate([x, x]), 3.0)
    pair = np.stack([left, right], axis=1)
    for i in range(0, 8 * BLOCK, BLOCK):
        est = tracker.step(pair[i:i + BLOCK], voiced=True)
    assert est.tau_s * FS == pytest.approx(3.0, abs=0.1) and est.confidence > 0.5
    fresh = est.confidence
    for _ in range(25):  # half a second of silence
        est = tracker.step(np.zeros((BLOCK, 2)), voiced=False)
    assert est.tau_s * FS == pytest.approx(3.0, abs=0.1)
    assert est.confidence < 0.5 * fresh
    tracker.reset()
    assert tracker.step(np.zeros((BLOCK, 2)), voiced=False).confidence == 0.0
    with pytest.raises(ValueError):
        tracker.step(np.zeros(BLOCK))


def test_a_voice_after_a_silence_is_heard_afresh() -> None:
    """One talker at +3 samples for a second, 0.3 s of silence, another at -4: the tracker
    finds the second on its first block, from its own frames alone; one that never forgets
    over a silence still carries the first talker's evidence."""
    rng = np.random.default_rng(5)
    first = np.stack(_delayed_pair(rng.standard_normal(2 * FS), 3.0), axis=1)
    second = np.stack(_delayed_pair(rng.standard_normal(2 * FS), -4.0), axis=1)
    found = {}
    for reset_s in (0.25, math.inf):
        tracker = DoaTracker(SPACING, FS, silence_reset_s=reset_s)
        for i in range(0, FS, BLOCK):
            tracker.step(first[i:i + BLOCK], voiced=True)
        for _ in range(15):  # 0.3 s of silence
            tracker.step(np.zeros((BLOCK, 2)), voiced=False)
        found[reset_s] = tracker.step(second[:BLOCK], voiced=True)
    assert found[0.25].tau_s * FS == pytest.approx(-4.0, abs=0.2)
    assert found[0.25].evidence <= BLOCK / (0.008 * FS) + 1  # this block's frames alone
    assert not found[0.25].new_talker  # after a silence: not a turn to another talker
    assert found[math.inf].evidence > 3 * found[0.25].evidence


def test_another_talker_without_a_pause_is_heard_within_a_few_frames() -> None:
    """Talker A at +3 samples, then at once talker B at -4 (a turn without a pause): the
    tracker reports B within 100 ms; one that neither restarts nor tracks a second talker
    still reports A then."""
    rng = np.random.default_rng(6)
    a = np.stack(_delayed_pair(rng.standard_normal(3 * FS), 3.0), axis=1)[:FS]
    b = np.stack(_delayed_pair(rng.standard_normal(3 * FS), -4.0), axis=1)
    x = np.concatenate([a, b[: FS // 2]])
    lags, turns = {}, {}
    for frames in (8, 0):
        tracker = DoaTracker(SPACING, FS, change_frames=frames, second_talker=frames > 0)
        out = [tracker.step(x[i:i + BLOCK], voiced=True)
               for i in range(0, x.shape[0] - BLOCK + 1, BLOCK)]
        lags[frames] = out[FS // BLOCK + 4].tau_s * FS  # 100 ms into B
        turns[frames] = [k for k, e in enumerate(out) if e.new_talker]
    assert lags[8] == pytest.approx(-4.0, abs=0.3)
    assert lags[0] > 0.0
    # the block where the report turns to B says so, once; A's own blocks never do
    assert len(turns[8]) == 1 and FS // BLOCK <= turns[8][0] <= FS // BLOCK + 4
    assert turns[0] == []


# --- the cone angle in the global frame --------------------------------------------------------

def test_axis_turn_is_the_head_turn_between_two_poses(cfg: RobotConfig) -> None:
    still = GazeAngles(neck_yaw_rad=0.2)
    assert axis_turn_rad(cfg, still, still) == pytest.approx(0.0, abs=1e-6)
    turned = GazeAngles(neck_yaw_rad=0.5, spine_yaw_rad=0.1)  # the eyes carry no microphones
    assert axis_turn_rad(cfg, still, turned) == pytest.approx(0.4, abs=1e-6)
    assert axis_turn_rad(cfg, still, GazeAngles(neck_yaw_rad=0.2, eye_yaw_rad=0.3)) \
        == pytest.approx(0.0, abs=1e-6)


def test_microphone_frame_follows_the_link_and_mount(cfg: RobotConfig) -> None:
    angles = GazeAngles(neck_yaw_rad=0.4, neck_pitch_rad=0.1)
    origin, axis, forward = microphone_frame(cfg, angles)
    pose = link_pose(cfg.kinematics, cfg.microphones.link, angles)
    expected = pose.position_m + pose.rotation @ np.array(cfg.microphones.mount_offset_m)
    np.testing.assert_allclose(origin, expected)
    np.testing.assert_allclose(axis, pose.rotation @ [0.0, 1.0, 0.0])
    np.testing.assert_allclose(forward, pose.rotation @ [1.0, 0.0, 0.0])


def test_turning_the_neck_turns_the_global_azimuth(cfg: RobotConfig) -> None:
    cone = math.radians(20.0)
    still = sound_measurement(cfg, 1.0, cone, 0.05, 0.8, True, GazeAngles())
    turned = sound_measurement(cfg, 1.0, cone, 0.05, 0.8, True,
                               GazeAngles(neck_yaw_rad=0.5, spine_yaw_rad=-0.2))
    assert still.azimuth_rad == pytest.approx(cone)
    assert turned.azimuth_rad == pytest.approx(cone + 0.3)
    assert turned.cone_angle_rad == cone and turned.stamp_s == 1.0 and turned.voiced
    assert turned.axis_m == pytest.approx((-math.sin(0.3), math.cos(0.3), 0.0))


def test_a_pitched_mount_still_gives_the_horizontal_azimuth_on_the_cone(cfg: RobotConfig) -> None:
    """Pitch leaves the mount's y axis horizontal: the cone angle still equals azimuth minus
    yaw for a source at the microphones' height, and the measurement is consistent with it."""
    angles = GazeAngles(neck_yaw_rad=-0.3, neck_pitch_rad=0.4)
    m = sound_measurement(cfg, 0.0, 0.25, 0.05, 0.9, True, angles)
    direction = (math.cos(m.azimuth_rad), math.sin(m.azimuth_rad), 0.0)
    assert math.asin(np.dot(direction, m.axis_m)) == pytest.approx(0.25)
    assert m.azimuth_rad == pytest.approx(-0.3 + 0.25)
    # a rolled-looking axis: the solution stays on the cone and in front
    axis = (0.1, math.sqrt(1 - 0.01 - 0.09), 0.3)
    az = horizontal_azimuth_rad(0.2, axis, (1.0, 0.0, 0.0))
    assert math.cos(az) > 0
    assert math.cos(az) * axis[0] + math.sin(az) * axis[1] == pytest.approx(math.sin(0.2))


def test_a_source_above_the_microphones_has_a_smaller_cone_angle() -> None:
    origin, axis = (0.0, 0.0, 1.2), (0.0, 1.0, 0.0)
    azimuth, elevation, r = math.radians(40.0), math.radians(30.0), 2.0
    p = (r * math.cos(elevation) * math.cos(azimuth), r * math.cos(elevation) * math.sin(azimuth),
         1.2 + r * math.sin(elevation))
    cone = predicted_cone_angle(p, origin, axis)
    assert cone == pytest.approx(math.asin(math.cos(elevation) * math.sin(azimuth)))
    assert cone < azimuth
    level = (r * math.cos(azimuth), r * math.sin(azimuth), 1.2)
    assert predicted_cone_angle(level, origin, axis) == pytest.approx(azimuth)
    behind = (-r * math.cos(azimuth), r * math.sin(azimuth), 1.2)  # the front/back mirror
    assert predicted_cone_angle(behind, origin, axis) == pytest.approx(azimuth)
    assert predicted_cone_angle(origin, origin, axis) == 0.0


@pytest.mark.slow
def test_bench_doa_runs_and_reports(cfg: RobotConfig) -> None:
    pytest.importorskip("pyroomacoustics")
    from app.bench.doa import bench_doa, lines

    result = bench_doa(cfg, trials=2, seed=3)
    assert set(result["overall"]) == {"ours", "ours_block", "SRP", "NormMUSIC", "TOPS"}
    assert result["overall"]["ours_block"]["n"] > 10
    assert math.isfinite(result["overall"]["ours"]["median_deg"])
    assert result["block_ms"]["median"] > 0
    text = lines(result)
    assert any("RT60" in line for line in text) and all(isinstance(t, str) for t in text)
    cal = result["calibration"]["speech_like"]
    assert cal["n"] == result["overall"]["ours_block"]["n"]
    assert 0.0 <= cal["beyond_3"] <= cal["beyond_2"] <= 1.0 and cal["z_spread"] > 0
    assert {"bias_deg", "raw_bias_deg", "z_rms", "z_median_abs"} <= set(cal)
    assert all("calibration" in c for c in result["conditions"])
    assert any("calibration per 20 ms block" in line for line in text)
    # one room of two overlapping talkers (half the trials), both trackers timed on it
    assert result["overlaps"]["rooms"] == 1 and result["single_talker_takeovers"] >= 0
    for key in ("second_talker", "without_second_talker"):
        f = result["overlaps"][key]
        assert f["never"] == 1 or 0.0 < f["onset_median_s"] <= f["onset_p90_s"]
    assert any("overlapping talkers" in line for line in text)
    assert bench_doa(cfg, trials=1, seed=3, vad=False, overlaps=0)["overlaps"] is None
