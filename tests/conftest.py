"""Shared fixtures: the bundled Robotinho config, its gaze chains, a simulated run's log."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
from collections.abc import Callable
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


def made_once(tmp_path_factory: pytest.TempPathFactory, name: str,
              make: Callable[[Path], None]) -> Path:
    """The folder ``name`` as ``make`` fills it, once a test session: pytest-xdist's workers
    share it (the first to ask makes it under a lock, the others wait for it and read it)."""
    if os.environ.get("PYTEST_XDIST_WORKER") is None:  # one process: its own temporary folder
        folder = tmp_path_factory.mktemp(name)
        make(folder)
        return folder
    root = tmp_path_factory.getbasetemp().parent  # the session's, above each worker's
    folder = root / name
    with open(root / f"{name}.lock", "w", encoding="ascii") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / ".made").exists():
            folder.mkdir(exist_ok=True)  # a worker that failed making it may have left it
            make(folder)
            (folder / ".made").touch()
    return folder


SIMULATE_3S = ["simulate", "--duration", "3", "--no-video", "--json"]  # the shared run's flags


def simulate_3s(out: Path) -> subprocess.CompletedProcess:
    """``simulate`` with SIMULATE_3S, recording ``out/run.mcap``, the outputs in ``out/sim``."""
    return subprocess.run([sys.executable, "-m", "app", *SIMULATE_3S, "--record",
                           str(out / "run.mcap"), "--out", str(out / "sim")],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


@pytest.fixture(scope="session")
def simulated_log(tmp_path_factory) -> tuple[Path, dict]:
    """One ``simulate --duration 3 --no-video --record LOG --json`` (the bundled world), its
    log and summary: replayed, exported, bagged and run again by several tests, which must not
    change it. Made once a session, whichever worker (pytest-xdist) asks first."""
    def make(out: Path) -> None:
        proc = simulate_3s(out)
        assert proc.returncode == 0, proc.stderr
        (out / "stdout.json").write_text(proc.stdout, encoding="utf-8")

    out = made_once(tmp_path_factory, "simulated", make)
    return out / "run.mcap", json.loads((out / "stdout.json").read_text(encoding="utf-8"))
