"""The command line as a user runs it: each command's JSON, files, and errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli.main import main


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_step_json_and_files(tmp_path: Path, capsys) -> None:
    assert main(["experiment", "step", "--json", "--out", str(tmp_path)]) == 0  # in this process
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"switch_step", "half_rise_step", "peak_step", "eye_overshoot_rad",
                         "final_rad", "final_error_rad"}
    assert data["switch_step"] == 37
    for key in ("half_rise_step", "peak_step", "final_rad"):
        assert set(data[key]) == {"eye", "neck", "spine"}
    assert (tmp_path / "step.png").stat().st_size > 10_000
    header = (tmp_path / "step.csv").read_text().splitlines()[0]
    assert header == "step,t_s,target_rad,eye_rad,neck_rad,spine_rad,error_rad"
    assert json.loads((tmp_path / "step.json").read_text()) == data


def test_compare_json_and_files(tmp_path: Path) -> None:
    assert main(["experiment", "compare", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "compare.json").read_text())
    assert data["angles_rad"] == [0.2, 0.5, 1.0, 1.5]
    assert set(data["strategies"]) == {"all", "no_spine", "eyes_only", "naive"}
    for rows in data["strategies"].values():
        assert [r["angle_rad"] for r in rows] == data["angles_rad"]
        for r in rows:
            assert set(r) == {"angle_rad", "discomfort", "work", "tracking_error"}
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    lines = (tmp_path / "compare.csv").read_text().splitlines()
    assert len(lines) == 1 + 16


@pytest.mark.parametrize("name", ["frequency", "amplitude"])
def test_oscillation_json(tmp_path: Path, name: str, capsys) -> None:
    assert main(["experiment", name, "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kind"] == name and len(data["windows"]) >= 10
    w = data["windows"][0]
    assert set(w) == {"start_s", "frequency_hz", "amplitude_rad", "share"}
    assert set(w["share"]) == {"eye", "neck", "spine"}
    assert (tmp_path / f"{name}.png").exists() and (tmp_path / f"{name}_shares.csv").exists()


def test_pitch_chain_experiment(tmp_path: Path, capsys) -> None:
    assert main(["experiment", "step", "--chain", "pitch", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["half_rise_step"]["eye"] < data["half_rise_step"]["spine"]


def test_bench_gaze_json(capsys) -> None:
    assert main(["bench", "gaze", "--steps", "300", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["steps"] == 300
    for key in ("step_us", "chain_update_us"):
        assert 0 < data[key]["median"] <= data[key]["p99"] <= data[key]["max"]
    assert data["compare_sweep_s"] > 0


def test_config_json(capsys) -> None:
    assert main(["config", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["actuators"] == 40
    assert data["chains"]["yaw"]["joints"] == ["eye", "neck", "spine"]
    assert data["chains"]["yaw"]["rho"] <= 1.0


def test_unwritable_output_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = run_cli("experiment", "step", "--out", str(blocker / "sub"))
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: cannot create output folder")
    assert len(proc.stderr.strip().splitlines()) == 1


def test_console_script_and_module_agree() -> None:
    exe = shutil.which("robotinho", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("the console script is installed by pip install (scripts/test.sh does)")
    proc = subprocess.run([exe, "config", "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert json.loads(proc.stdout) == json.loads(run_cli("config", "--json").stdout)


def test_unknown_experiment_is_a_usage_error() -> None:
    proc = run_cli("experiment", "saccade")
    assert proc.returncode == 2 and "invalid choice" in proc.stderr


def test_bench_decoder_json(capsys) -> None:
    assert main(["bench", "decoder", "--chunks", "3000", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["chunks"] == 3000 and data["exceptions"] == 0
    assert data["frames"] > 0 and data["throughput_mb_s"] > 0
    assert data["errors"]["bad_crc"] > 0 and data["errors"]["garbage_bytes"] > 0


@pytest.mark.realtime
def test_bench_loop_json() -> None:
    proc = run_cli("bench", "loop", "--cycles", "60", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["cycles"] == 60
    loop, floor = data["loop"], data["floor"]
    for key in ("lateness_p50_ms", "lateness_p99_ms", "missed", "work_p99_ms",
                "round_trip_p50_ms", "bytes_per_cycle", "link_capacity_bytes_per_cycle"):
        assert key in loop
    assert set(floor) == {"lateness_p50_ms", "lateness_p99_ms", "missed"}
    assert 100 < loop["bytes_per_cycle"] <= 130  # a 40-actuator command frame a cycle
    assert loop["link_capacity_bytes_per_cycle"] == 1200
    assert 0 < loop["round_trip_p50_ms"] < 12


def test_bench_replay_json(capsys) -> None:
    assert main(["bench", "replay", "--log-seconds", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frames"] > 20 and data["realtime_factor"] > 0 and data["log_bytes"] > 10_000
    assert data["same_result_with_one_worker"]  # the detector threads change nothing
    assert data["cpu_s_per_log_s"] > 0 and data["bound_realtime_factor"] > 0


@pytest.mark.realtime
def test_bench_latency_json(capsys) -> None:
    """The live pipeline finds the face and turns the eyes to it; how fast is the bench's
    figure (its goals travel in the JSON), not this test's: a loaded machine stretches it."""
    assert main(["bench", "latency", "--trials", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["trials"] == 1 and data["found"] == 1
    (ms,) = data["latency_ms"]
    assert ms > 0 and data["median_ms"] == data["max_ms"] == pytest.approx(ms, abs=0.05)
    assert (data["goal_ms"], data["goal_max_ms"]) == (40.0, 60.0)


@pytest.mark.parametrize("command", [["simulate", "--duration", "1", "--no-video", "--out",
                                      "{out}"],
                                     ["bench", "latency", "--trials", "1"]])
def test_a_face_model_that_does_not_load_is_one_line_before_anything_runs(
        tmp_path: Path, command: list[str]) -> None:
    cfg = tmp_path / "robot.yaml"
    cfg.write_text("faces: {model_path: /nope/yunet.onnx}\n", encoding="utf-8")
    out = tmp_path / "out"
    proc = run_cli(*(a.format(out=out) for a in command), "--config", str(cfg))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["error: YuNet model /nope/yunet.onnx: no such file"]
    assert not (out / "summary.json").exists()
