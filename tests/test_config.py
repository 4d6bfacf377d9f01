"""Configuration: the bundled robot, partial overrides, and one-line errors naming the key."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from config import ConfigError, RobotConfig, load_config
from config.loader import merge


def write(tmp_path: Path, text: str, name: str = "robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def error_of(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return info.value.line()


def test_default_is_the_paper_robot(cfg: RobotConfig) -> None:
    body = [a for a in cfg.actuators if a.group == "body"]
    head = [a for a in cfg.actuators if a.group == "head"]
    assert len(body) == 25 and len(head) == 15
    assert cfg.control_period_s == pytest.approx(0.012)
    assert cfg.gaze.a == pytest.approx(0.1) and cfg.gaze.eta == pytest.approx(0.05)
    limits = {j.name: j.limit_rad for j in cfg.gaze.yaw.joints}
    assert limits["eye"] == 0.5 and limits["neck"] == 0.56 and limits["spine"] == 1.11
    legs = [j for j in cfg.gaze.yaw.joints if j.name == "legs"]
    assert legs and legs[0].limit_rad is None and not legs[0].enabled
    cams = {c.name: c for c in cfg.cameras}
    assert cams["wide"].resolution_px == (765, 582)
    assert cams["wide"].hfov_rad == pytest.approx(1.1170107)
    assert cams["narrow"].hfov_rad == pytest.approx(0.3735005)
    assert cfg.microphones.spacing_m > 0
    assert len(cfg.exhibits) >= 1
    for act in cfg.actuators:
        assert act.min_rad <= act.neutral_rad <= act.max_rad


def test_records_are_frozen(cfg: RobotConfig) -> None:
    with pytest.raises(AttributeError):
        cfg.gaze.eta = 1.0  # type: ignore[misc]


def test_partial_override_keeps_the_rest(tmp_path: Path, cfg: RobotConfig) -> None:
    path = write(tmp_path, """
        gaze:
          eta: 0.04
          yaw:
            joints:
              - {name: neck, limit_rad: 0.5}
    """)
    user = load_config(path)
    assert user.gaze.eta == pytest.approx(0.04)
    neck = [j for j in user.gaze.yaw.joints if j.name == "neck"][0]
    assert neck.limit_rad == 0.5 and neck.actuators == ("neck_yaw",)
    assert [j.name for j in user.gaze.yaw.joints] == [j.name for j in cfg.gaze.yaw.joints]
    assert user.actuators == cfg.actuators


def test_merge_rules() -> None:
    base = {"a": {"b": 1, "c": [1, 2]}, "l": [{"name": "x", "v": 1}, {"name": "y", "v": 2}]}
    over = {"a": {"c": [3]}, "l": [{"name": "y", "v": 5}, {"name": "z", "v": 0}]}
    assert merge(base, over) == {
        "a": {"b": 1, "c": [3]},
        "l": [{"name": "x", "v": 1}, {"name": "y", "v": 5}, {"name": "z", "v": 0}],
    }


@pytest.mark.parametrize(
    "text, expected",
    [
        ("gaze:\n  yaw:\n    joints:\n      - {name: neck, limit_rad: -0.1}\n",
         "config error: robot.yaml: gaze.yaw.joints[1].limit_rad: must be > 0"),
        ("gaze:\n  etta: 0.1\n", "config error: robot.yaml: gaze.etta: unknown key"),
        ("gaze:\n  eta: fast\n",
         "config error: robot.yaml: gaze.eta: must be a number, got a string"),
        ("control_period_s: 0\n", "config error: robot.yaml: control_period_s: must be > 0"),
        ("cameras:\n  - {name: wide, resolution_px: [765]}\n",
         "config error: robot.yaml: cameras[0].resolution_px: must have 2 entries, got 1"),
        ("cameras:\n  - {name: wide, resolution_px: [765, 0]}\n",
         "config error: robot.yaml: cameras[0].resolution_px[1]: must be > 0"),
        ("exhibits:\n  - {name: vase}\n",
         "config error: robot.yaml: exhibits[3].position_m: missing"),
        ("gaze:\n  camera: fisheye\n", "config error: robot.yaml: gaze.camera: no camera"),
        ("gaze:\n  yaw:\n    joints:\n      - {name: eye, actuators: [eye_roll]}\n",
         "config error: robot.yaml: gaze.yaw.joints[0].actuators[0]: no actuator 'eye_roll'"),
        ("gaze:\n  yaw:\n    joints:\n      - {name: eye, limit_rad: 0.9}\n",
         "config error: robot.yaml: gaze.yaw.joints[0].limit_rad: exceeds the position limits"),
        ("actuators:\n  - {name: neck_yaw, min_rad: 0.7}\n",
         "config error: robot.yaml: actuators[23].max_rad: must be > min_rad"),
        ("actuators:\n  - {name: neck_yaw, neutral_rad: 0.7}\n",
         "config error: robot.yaml: actuators[23].neutral_rad: must lie within"),
        ("gaze:\n  eta: 0.5\n",
         "config error: robot.yaml: gaze.eta: step sizes too large for the discomfort"),
        ("gaze:\n  eta: 1.5\n",
         "config error: robot.yaml: gaze.eta: step sizes too large: sum of eta/I_k"),
        ("gaze:\n  linearise_at: 0.95\n",
         "config error: robot.yaml: gaze.linearise_at: the yaw chain is not stable"),
        ("gaze: [1, 2]\n", "config error: robot.yaml: gaze: must be a mapping, got a list"),
        ("gaze:\n  eta: 0.05\n   a: 1\n", "config error: robot.yaml: line 3"),
        ("- 1\n- 2\n", "config error: robot.yaml: must be a mapping of keys at the top level"),
    ],
)
def test_errors_name_file_and_key(tmp_path: Path, text: str, expected: str) -> None:
    line = error_of(write(tmp_path, text))
    assert line.startswith(expected), line
    assert "\n" not in line


def test_missing_file_is_named(tmp_path: Path) -> None:
    line = error_of(tmp_path / "nope.yaml")
    assert "nope.yaml" in line and "no such file" in line


def test_empty_user_file_gives_the_default(tmp_path: Path, cfg: RobotConfig) -> None:
    assert load_config(write(tmp_path, "")) == cfg


def test_cli_reports_config_error_in_one_line(tmp_path: Path) -> None:
    path = write(tmp_path, "gaze:\n  yaw:\n    joints:\n      - {name: neck, limit_rad: 0}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "app", "experiment", "step", "--config", str(path),
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        "config error: robot.yaml: gaze.yaw.joints[1].limit_rad: must be > 0"
    )
    assert "Traceback" not in proc.stderr


def test_every_profile_loads_over_the_bundled_config() -> None:
    from pathlib import Path

    from config import load_config

    profiles = sorted((Path(__file__).parents[1] / "config" / "profiles").glob("*.yaml"))
    assert len(profiles) >= 2
    for path in profiles:
        load_config(path)
    assert load_config(Path(__file__).parents[1] / "config/profiles/watchful.yaml"
                       ).attention.arbiter.glance_during_speech
    assert not load_config().attention.arbiter.glance_during_speech
