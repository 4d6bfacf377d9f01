"""Shared fixtures: the bundled Robotinho config, its gaze chains, a simulated run's log."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from config import RobotConfig, load_config
from gaze.chain import ChainParams, chain_params

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def cfg() -> RobotConfig:
    return load_config()


@pytest.fixture(scope="session")
def yaw(cfg: RobotConfig) -> ChainParams:
    return chain_params(cfg, "yaw")


@pytest.fixture(scope="session")
def pitch(cfg: RobotConfig) -> ChainParams:
    return chain_params(cfg, "pitch")


@pytest.fixture(scope="session")
def simulated_log(tmp_path_factory) -> tuple[Path, dict]:
    """One ``simulate --duration 3 --no-video --record LOG --json`` (the bundled world), its
    log and summary: replayed, exported and bagged by several tests, which must not change it.
    A session fixture: made once a worker (pytest-xdist), whichever file asks first."""
    out = tmp_path_factory.mktemp("simulated")
    log = out / "run.mcap"
    proc = subprocess.run([sys.executable, "-m", "app", "simulate", "--duration", "3",
                           "--no-video", "--record", str(log), "--out", str(out / "sim"),
                           "--json"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return log, json.loads(proc.stdout)
