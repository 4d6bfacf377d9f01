"""``robotinho simulate`` end to end on the bundled world (a shortened run)."""

from __future__ import annotations

import json
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from app.sim.simulation import Simulation
from app.sim.world import World, load_world
from config import load_config
from tests.conftest import simulate_3s

pytestmark = pytest.mark.slow  # end to end: skipped by `pytest -m 'not slow'`

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("sim")
    proc = subprocess.run([sys.executable, "-m", "app", "simulate", "--duration", "12",
                           "--out", str(out), "--json"], capture_output=True, text=True,
                          timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)


def test_outputs_and_summary_keys(short_run) -> None:
    out, data = short_run
    for name in ("cameras.mp4", "top_view.png", "joints.png"):
        assert (out / name).stat().st_size > 10_000, name
    for key in ("duration_s", "frames", "detections", "id_switches", "position_rmse_m",
                "attention_share", "loop", "latency_ms", "smoothness"):
        assert key in data
    assert json.loads((out / "summary.json").read_text()) == data
    assert data["frames"] > 500 and data["detections"] > 300  # 12 s, two cameras at 28 Hz
    assert data["loop"]["controller_errors"] == 0 and data["loop"]["decoder_errors"] == 0


def test_belief_matches_the_truth_and_the_speaker_gets_the_focus(short_run) -> None:
    _, data = short_run
    assert data["id_switches"] <= 1
    assert data["position_rmse_m"] < 0.5
    shares = data["attention_share"]
    # anna speaks 2-7 s and ben 6.5-10.5 s: both get most of the first 12 s
    assert shares.get("anna", 0) + shares.get("ben", 0) > 0.6
    assert data["latency_ms"]  # the gaze turned to someone it saw


def test_joint_limits_hold_and_the_run_is_deterministic() -> None:
    cfg = load_config()
    spec = load_world(None)
    runs = []
    for _ in range(2):
        sim = Simulation(cfg, World(spec), seed=3)
        sim.run(4.0)
        runs.append(sim)
    limits = {}
    for axis in ("yaw", "pitch"):
        for joint in getattr(cfg.gaze, axis).joints:
            for act in joint.actuators:
                limits[act] = joint.limit_rad
    peaks = runs[0].log.command_peak_rad  # the largest |command| each actuator was sent
    assert peaks
    for name, value in peaks.items():
        assert value <= limits[name] + 1e-9
    a, b = (r.log for r in runs)
    assert list(a.joints) == list(b.joints) and a.focus == b.focus
    assert runs[0].pipeline.counts == runs[1].pipeline.counts


def test_same_world_and_seed_give_byte_identical_summaries(simulated_log, tmp_path: Path
                                                           ) -> None:
    """A second process with the shared run's command line (the world's own seed) writes
    the same summary.json, byte for byte, and prints the same summary."""
    log, first = simulated_log
    proc = simulate_3s(tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = (tmp_path / "sim" / "summary.json").read_bytes()
    assert summary == (log.parent / "sim" / "summary.json").read_bytes()
    assert json.loads(proc.stdout) == first


def test_bad_scenario_file_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "room.yaml"
    bad.write_text("name: x\nduration_s: -1\n")
    proc = subprocess.run([sys.executable, "-m", "app", "simulate", "--scenario", str(bad),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 2
    assert "room.yaml" in proc.stderr and "duration_s" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_a_recorded_run_holds_every_cycle_the_merged_config_and_the_pointing(
        tmp_path: Path, capsys) -> None:
    """The log of ``simulate --record --config FILE`` (run in this process): every 12 ms
    cycle's readings and commands, the config as merged, and the decisions with pointing and
    utterances."""
    from app.cli.main import main
    from app.logs.messages import DecisionMsg, JointsMsg
    from app.logs.reader import LogReader

    user = tmp_path / "mine.yaml"
    user.write_text("attention:\n  arbiter:\n    explain_every_s: 1.5\n")
    log = tmp_path / "run.mcap"
    status = main(["simulate", "--duration", "4", "--no-video", "--out", str(tmp_path),
                   "--record", str(log), "--config", str(user)])
    assert status == 0, capsys.readouterr().err
    reader = LogReader(log)
    messages = list(reader.messages(decode_images=False))
    joints = [m.payload for m in messages if isinstance(m.payload, JointsMsg)]
    period = load_config().control_period_s
    cycles = round(4 / period)
    assert cycles <= len(joints) - 1 <= cycles + 1  # every cycle, then the posture left in
    stamps = [j.stamp_s for j in joints[:-1]]
    assert max(b - a for a, b in zip(stamps, stamps[1:])) == pytest.approx(period, abs=1e-6)
    assert all(j.commands_rad is not None for j in joints[:-1])
    assert "explain_every_s: 1.5" in reader.config_yaml
    assert load_config(user).attention.arbiter.explain_every_s == 1.5
    decisions = [m.payload for m in messages if isinstance(m.payload, DecisionMsg)]
    explaining = [d for d in decisions if d.pointing is not None]
    assert explaining and any(d.utterance for d in explaining)


def test_one_heap_is_taken_on_glibc() -> None:
    from app.cli.simulate import one_heap

    assert one_heap() is (platform.libc_ver()[0] == "glibc")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_release_memory_gives_the_heaps_holes_back() -> None:
    from app.cli.simulate import release_memory, rss_kib

    blocks = [bytes(20000) for _ in range(2000)]  # 40 MB on the C heap, below mmap's size
    del blocks[::2]  # 20 MB of holes between the blocks still held
    before = rss_kib()
    release_memory()
    assert before - rss_kib() > 8 * 1024
    assert len(blocks) == 1000
