"""The sound direction's calibration: the echoes' pull toward broadside and an honest sigma.

Both are pure functions of what ``DoaTracker`` observes on the robot, fitted on simulated
rooms (pyroomacoustics shoeboxes, RT60 0.2-0.6 s, SNR 10-30 dB, ``speech_like`` and
espeak-ng speech, seed set 1; checked on seed set 2, see docs/audio.md).

Bias: floor, ceiling and the walls ahead and behind mirror the talker at a smaller cone angle;
near broadside their GCC peaks merge with the direct one and pull it toward 0 by a share that
grows as the confidence falls; further out they separate and hardly pull. So the cone angle is
expanded by (1 - confidence) times a Gaussian bump of width ``BIAS_WIDTH_RAD`` about broadside.

Sigma: the delay's standard deviation, log-linear in the confidence, the spread of the
frames' own GCC peaks (reverberation and noise make frames disagree), the accumulated voiced
frames (a voice that just started has little evidence) and their mean direct share (onsets
rising clear of the tail); times the cone angle's 1 / cos sensitivity to the delay, and
combined with a share of the bias correction (the correction is itself uncertain). Fitted
as the scale of a Student t (6 degrees of freedom), since room-specific echo biases give the
errors heavier tails than a Gaussian.
"""

from __future__ import annotations

import math

BIAS_GAIN = 1.0  # the expansion at broadside per unit of (1 - confidence)
BIAS_WIDTH_RAD = math.radians(12.0)
# log sigma(delay in samples at 16 kHz) = c0 + c1 ln conf + c2 ln(spread + 0.25)
#                                         + c3 ln(voiced frames + 1) + c4 ln(share + 0.001)
# (the Student t scale fitted, times 1.155 so that the rooms of the check seed have at most
# 5 % of their blocks beyond 3 sigma)
_C = (-3.411, -2.395, 0.389, -0.856, -0.926)  # refitted with the tracker's change resets
_BIAS_SIGMA_SHARE = 0.420  # the bias correction's own uncertainty, as a share of it
_FIT_FS = 16000.0  # the delays above are in samples at this rate
# the frames' spread is shrunk toward a prior of one frame 1.5 samples off, so that the first
# frame of a voice (whose spread is 0) does not look certain
_PRIOR_SPREAD_S = 1.5 / _FIT_FS
_PRIOR_FRAMES = 1.0
_MIN_CONFIDENCE = 0.05
_MIN_COS = 0.1


def broadside_correction(cone_angle_rad: float, confidence: float) -> float:
    """The cone angle with the echoes' pull toward broadside undone:
    phi (1 + BIAS_GAIN (1 - confidence) exp(-(phi / BIAS_WIDTH_RAD)^2)), within +-pi/2.
    A clean single path (confidence near 1) is left as it is."""
    shrink = BIAS_GAIN * max(0.0, 1.0 - confidence)
    phi = cone_angle_rad * (1.0 + shrink * math.exp(-(cone_angle_rad / BIAS_WIDTH_RAD) ** 2))
    return max(-math.pi / 2, min(math.pi / 2, phi))


def delay_sigma_s(confidence: float, lag_spread_s: float, frames_eff: float,
                  voiced_frames: float, direct_share: float) -> float:
    """The standard deviation (s) of the accumulated delay from the tracker's statistics:
    the confidence, the frames' peak spread over ``frames_eff`` effective frames, the voiced
    frames accumulated and their mean direct share."""
    c0, c1, c2, c3, c4 = _C
    n = max(frames_eff, 0.0)
    spread = math.sqrt((n * lag_spread_s ** 2 + _PRIOR_FRAMES * _PRIOR_SPREAD_S ** 2)
                       / (n + _PRIOR_FRAMES))
    log_samples = (c0 + c1 * math.log(max(confidence, _MIN_CONFIDENCE))
                   + c2 * math.log(spread * _FIT_FS + 0.25)
                   + c3 * math.log(max(voiced_frames, 0.0) + 1.0)
                   + c4 * math.log(max(direct_share, 0.0) + 1e-3))
    return math.exp(log_samples) / _FIT_FS


def cone_sigma_rad(cone_angle_rad: float, confidence: float, lag_spread_s: float,
                   frames_eff: float, voiced_frames: float, direct_share: float,
                   bias_rad: float, spacing_m: float, speed_of_sound_m_s: float) -> float:
    """The standard deviation of the (corrected) cone angle: the delay's sigma through
    d phi / d tau = c / (d cos phi), combined with a share of the bias correction
    ``bias_rad``; at most pi / 2."""
    tau_sigma = delay_sigma_s(confidence, lag_spread_s, frames_eff, voiced_frames, direct_share)
    cos = max(math.cos(cone_angle_rad), _MIN_COS)
    sigma = math.hypot(tau_sigma * speed_of_sound_m_s / spacing_m / cos,
                       _BIAS_SIGMA_SHARE * bias_rad)
    return min(math.pi / 2, sigma)
