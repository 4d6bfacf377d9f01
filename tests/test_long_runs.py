"""Runs longer than their world: the world repeating, CLEAR MOT counted frame by frame, the
thinned plot series, run-length focus logs, and ``simulate --duration`` past the world's end."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Hashable, Sequence
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from app.report.sim_outputs import ThinnedSeries
from app.sim.scenarios import generate, run_belief, scenario
from app.sim.world import PersonSpec, Room, World, WorldSpec
from app.sim.world_audio import WorldAudio
from attention.metrics import ClearMot, Frame, attention_share, tracking_metrics
from config import RobotConfig
from gaze.kinematics import GazeAngles
from perception.sound_bearing import microphone_frame

pytestmark = pytest.mark.slow  # end to end: skipped by `pytest -m 'not slow'`

ROOT = Path(__file__).resolve().parents[1]
WALKER = PersonSpec("a", ((0.0, 2.0, 1.0, 1.5), (4.0, 2.5, -1.0, 1.6)), ((0.0, 2.0), (3.0, 5.0)),
                    voice_seed=5)


def _spec(noise_db: float = -50.0) -> WorldSpec:
    """A walker in a reverberant room (RT60 0.4 s) without ambient noise: the sensor noise
    at ``noise_db`` is the only sound that does not repeat."""
    return WorldSpec("w", 5.0, seed=3, noise_level_db=noise_db, people=(WALKER,),
                     room=Room(ambient_noise_db=None))


# --- the world repeating ----------------------------------------------------------------

def test_a_repeating_world_plays_its_scenario_again_and_the_first_period_is_unchanged() -> None:
    once, again = World(_spec()), World(_spec(), repeat=True)
    for t in np.arange(0.0, 5.0, 0.05):
        assert again.people_at(t) == once.people_at(t)  # exactly: a short run is unchanged
        for k in (1, 2, 37):
            now, later = again.people_at(t)[0], again.people_at(t + k * 5.0)[0]
            assert later.position_m == pytest.approx(now.position_m, abs=1e-9)
            if min(abs(t - e) for iv in WALKER.speaking for e in iv) > 1e-6:
                assert later.speaking == now.speaking
    assert once.people_at(7.0)[0].position_m == (2.5, -1.0, 1.6)  # held at the end
    assert again.people_at(7.0)[0].position_m == pytest.approx(once.people_at(2.0)[0].position_m)
    assert once.people_at(6.0)[0].speaking is False and again.people_at(6.0)[0].speaking


def test_a_repeating_world_sounds_the_same_every_period_apart_from_the_noise(
        cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles(neck_yaw_rad=0.1))
    n = 2000
    clean = WorldAudio(World(_spec(-150.0), repeat=True), cfg, seed=1)
    for t0 in (0.6, 1.9, 4.8):  # speech, its fade out, speech up to the end of the period
        first = clean.block(t0, n, (origin, axis))
        assert float(np.abs(first).max()) > 1e-3
        for k in (1, 3, 50):
            later = clean.block(t0 + k * 5.0, n, (origin, axis))
            np.testing.assert_allclose(later, first, atol=2e-5)
    wrap = clean.block(4.75, 8000, (origin, axis))  # 4.75-5.25 s: speech either side of 5 s
    assert min(float(np.abs(q).max()) for q in (wrap[:2000], wrap[-2000:])) > 1e-3
    noisy_once = WorldAudio(World(_spec()), cfg, seed=1)
    noisy = WorldAudio(World(_spec(), repeat=True), cfg, seed=1)
    assert np.array_equal(noisy.block(1.0, n, (origin, axis)),
                          noisy_once.block(1.0, n, (origin, axis)))  # first period unchanged
    quiet, quiet_later = (noisy.block(t, n, (origin, axis)) for t in (2.5, 7.5))
    assert not np.array_equal(quiet, quiet_later)  # the noise does not repeat ...
    assert 20 * math.log10(float(quiet_later.std())) == pytest.approx(-50.0, abs=0.5)  # ... or stop


# --- streaming CLEAR MOT ----------------------------------------------------------------

def _batch_clear_mot(frames: Sequence[Frame], max_d: float = 1.0) -> tuple:
    """The list-based CLEAR MOT as it was before ``ClearMot``: the reference to match."""
    last: dict[Hashable, int] = {}
    n_truth = n_match = misses = fps = switches = 0
    sq: list[float] = []
    for f in frames:
        pairs = []
        free_truth, free_est = dict(f.truth), dict(f.estimates)
        for person, pos in f.truth.items():
            tid = last.get(person)
            if tid is not None and tid in free_est and math.dist(pos, free_est[tid]) <= max_d:
                pairs.append((person, tid, math.dist(pos, free_est[tid])))
                del free_truth[person], free_est[tid]
        if free_truth and free_est:
            people, tids = list(free_truth), list(free_est)
            cost = np.array([[math.dist(free_truth[p], free_est[t]) for t in tids]
                             for p in people])
            for i, j in zip(*linear_sum_assignment(np.where(cost <= max_d, cost, 1e9))):
                if cost[i, j] <= max_d:
                    pairs.append((people[i], tids[j], float(cost[i, j])))
        for person, tid, d in pairs:
            switches += person in last and last[person] != tid
            last[person] = tid
            sq.append(d * d)
        n_truth += len(f.truth)
        n_match += len(pairs)
        misses += len(f.truth) - len(pairs)
        fps += len(f.estimates) - len(pairs)
    return (len(frames), n_truth, n_match, misses, fps, switches,
            math.sqrt(sum(sq) / len(sq)), 1.0 - (misses + fps + switches) / n_truth)


def test_clear_mot_frame_by_frame_equals_the_batch_on_a_scenario(cfg: RobotConfig) -> None:
    sc = scenario("crossing")
    frames, _ = run_belief(cfg, generate(cfg, sc, 0), scenario_truth=sc)
    rng = np.random.default_rng(2)
    # make it harder: track ids swapped for a while (switches), tracks dropped (misses)
    mixed = []
    for k, f in enumerate(frames):
        est = dict(f.estimates)
        if len(frames) // 3 < k < len(frames) // 2:
            est = {tid + 100: p for tid, p in est.items()}
        if rng.random() < 0.1 and est:
            est.pop(next(iter(est)))
        mixed.append(Frame(f.t_s, f.truth, est))
    acc = ClearMot()
    for f in mixed:
        acc.add(f)
    got = acc.result()
    assert got.id_switches > 0 and got.misses > 0
    assert tuple(got.as_dict().values()) == _batch_clear_mot(mixed)  # exactly
    assert tracking_metrics(mixed) == got


# --- bounded logs -----------------------------------------------------------------------

def test_thinned_series_stays_bounded_keeps_first_and_latest_and_all_of_a_short_run() -> None:
    short = ThinnedSeries[int](capacity=64)
    for i in range(63):
        short.append(i)
    assert list(short) == list(range(63))  # below capacity: everything
    series = ThinnedSeries[int](capacity=64)
    for i in range(100_000):
        series.append(i)
        assert len(series) <= 65
        assert series[0] == 0 and series[-1] == i
    kept = list(series)
    steps = set(np.diff(kept[:-1]))
    assert steps == {series.every} and len(kept) >= 32  # evenly thinned, still dense


def test_a_run_length_focus_log_gives_the_same_shares() -> None:
    rng = np.random.default_rng(0)
    full: list[tuple[float, str | None]] = []  # one entry per decision, as logs were
    who: str | None = "anna"
    for t in np.arange(0.0, 40.0, 0.08):
        if rng.random() < 0.1:
            who = [None, "anna", "ben", "carla"][int(rng.integers(4))]
        full.append((float(t), who))
    runs = [e for i, e in enumerate(full) if i == 0 or e[1] != full[i - 1][1]]
    assert 10 < len(runs) < len(full) // 3
    a, b = attention_share(full, end_s=40.0), attention_share(runs, end_s=40.0)
    assert {k: round(v, 4) for k, v in a.items()} == {k: round(v, 4) for k, v in b.items()}


# --- simulate past the world's end ------------------------------------------------------

def test_simulate_runs_past_the_end_of_a_short_world(tmp_path: Path) -> None:
    room = tmp_path / "room.yaml"
    room.write_text(
        "name: short\nduration_s: 2.0\nseed: 1\npeople:\n"
        "  - name: ann\n    path: [[0.0, 1.8, 0.3, 1.5], [2.0, 1.8, -0.3, 1.5]]\n"
        "    speaking: [[0.3, 1.5]]\n    voice_seed: 4\n")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "app", "simulate", "--scenario", str(room),
                           "--duration", "5", "--no-video", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "summary.json").read_text())
    assert data["duration_s"] == 5.0
    assert data["frames"] > 2 * 5 / 0.04 * 0.9  # two cameras for all 5 s, not 2
    assert data["loop"]["cycles"] >= round(5.0 / 0.012)
    assert data["attention_share"].get("ann", 0.0) > 0.5
    lines = proc.stdout.strip().splitlines()
    assert "simulated 5 s of short (played 2.5 times)" in lines[0]
    assert lines[-1].startswith("memory: peak RSS ") and "growth" in lines[-1]
    assert "memory" not in (out / "summary.json").read_text()
