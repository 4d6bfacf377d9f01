"""``robotinho bench av`` on a short scene: the speaker figures are measured closed loop, and
a scene name that does not exist is a one-line error."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from app.bench.av import SCENES, lines, run_scene, scene_world
from config import load_config

pytestmark = pytest.mark.slow  # end to end: skipped by `pytest -m 'not slow'`

pytest.importorskip("skimage")


def test_a_short_pair_scene_looks_at_its_speakers() -> None:
    spec = scene_world("pair", 0.4, 20.0, seed=0, recorded="espeak", turns=3)
    assert len(spec.people) == len(SCENES["pair"])
    assert {p.face for p in spec.people} == {"astronaut", "drawn"}
    assert spec.room.rt60_s == 0.4 and spec.room.ambient_noise_db is not None
    run = run_scene(load_config(), spec, seed=0)
    assert run["speech_s"] > 3.0
    assert run["share"] >= 0.8  # the gaze is on whoever speaks most of the time
    assert run["latencies_s"] and all(math.isfinite(x) and x < 1.5 for x in run["latencies_s"])
    assert 0.5 <= run["credit_accuracy"] <= 1.0
    assert run["wrong_hypotheses"] <= run["hypotheses"]
    # the turns away from a visible speaker are parts of the runs off every speaker
    assert sum(run["away_visible_s"]) <= sum(run["away_s"]) + 1e-9
    row = {"rt60_s": 0.4, "snr_db": 20.0, "share": run["share"], "latency_median_s": 0.3,
           "turns_away_over_0.3s": 1, "longest_away_s": 0.4,
           "turns_away_from_visible_over_0.3s": 0, "longest_away_from_visible_s": 0.1,
           "credit_accuracy": run["credit_accuracy"], "hypotheses": 0, "wrong_hypotheses": 0,
           "id_switches": 0}
    assert spec.camera_latency_s == pytest.approx(0.03)  # the worlds' default
    assert scene_world("pair", 0.4, 20.0, 0, "espeak", camera_latency_s=0.0
                       ).camera_latency_s == 0.0
    text = lines({"scenes": ["pair"], "recorded_voice": "espeak", "camera_latency_s": 0.03,
                  "conditions": [row],
                  "overall": {"conditions_meeting_goal": 1, "conditions": 1},
                  "goals": {"share": 0.9, "latency_s": 0.5, "away_s": 0.3}, "seconds": 1.0})
    assert "camera latency 30 ms" in text[0]
    assert "0.4" in text[2] and "met in 1 of 1 rooms" in text[-1]
    assert text[2].split()[5:9] == ["0", "0.10", "s", "1"]  # away from a visible one, then off


def test_an_unknown_scene_is_one_line() -> None:
    out = subprocess.run([sys.executable, "-m", "app", "bench", "av", "--scene", "crowd"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "crowd" in out.stderr
    out = subprocess.run([sys.executable, "-m", "app", "bench", "av", "--camera-latency-ms",
                          "-5"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "--camera-latency-ms" in out.stderr
