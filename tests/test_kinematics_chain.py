"""The chain's frames, each link's written out in one function, are exactly those of the
level-by-level code they replaced, whatever order the links are asked in."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest

from config import load_config
from gaze import kinematics as K
from gaze.kinematics import GazeAngles

KIN = load_config().kinematics


def chain_by_level(kin, q: GazeAngles, upto: str, eye: str = "left"):
    rot = K._yaw_pitch(q.legs_yaw_rad, 0.0)
    pos = (0.0, 0.0, 0.0)
    if upto == "floor":
        return rot, pos
    levels = [(kin.spine_offset_m, q.spine_yaw_rad, q.spine_pitch_rad)]
    if upto in ("neck", "eye"):
        levels.append((kin.neck_offset_m, q.neck_yaw_rad, q.neck_pitch_rad))
    if upto == "eye":
        offset = kin.left_eye_offset_m if eye == "left" else kin.right_eye_offset_m
        levels.append((offset, q.eye_yaw(eye), q.eye_pitch_rad))
    for offset, yaw, pitch in levels:
        d = K._apply(rot, offset)
        pos = (pos[0] + d[0], pos[1] + d[1], pos[2] + d[2])
        rot = K._mul(rot, K._yaw_pitch(yaw, pitch))
    return rot, pos


def random_angles(rng: random.Random) -> GazeAngles:
    return GazeAngles(*(rng.choice([0.0, -0.0, rng.uniform(-1.5, 1.5)]) for _ in range(8)))


@pytest.mark.parametrize("seed", range(5))
def test_frames_match_the_level_by_level_chain(seed: int) -> None:
    rng = random.Random(seed)
    links = [("floor", "left"), ("spine", "left"), ("neck", "left"), ("eye", "left"),
             ("eye", "right")]
    kins = [KIN, replace(KIN, neck_offset_m=(0.01, -0.02, 0.2))]
    q = random_angles(rng)
    for _ in range(200):
        if rng.random() < 0.4:
            q = random_angles(rng)  # else the same angles again
        kin = rng.choice(kins)
        upto, eye = rng.choice(links)
        assert K._chain(kin, q, upto, eye) == chain_by_level(kin, q, upto, eye)
        assert [repr(v) for v in K._chain(kin, q, upto, eye)[1]] == [
            repr(v) for v in chain_by_level(kin, q, upto, eye)[1]]  # signed zeros too
