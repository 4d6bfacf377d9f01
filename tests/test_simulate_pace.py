"""``simulate --realtime`` / ``--rate X``: the world's time held to the wall's (the default
with ``--view``), without touching the simulation's own clock."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.cli import view
from app.cli.simulate import Progress, _paced
from app.runtime.pacing import Pacer
from hardware.clock import VirtualClock

ROOT = Path(__file__).resolve().parents[1]


def test_each_cycle_waits_until_its_world_time_is_due_at_the_rate() -> None:
    clock = VirtualClock(start_s=100.0)
    progress = Progress(False, total_s=4.0)
    call = _paced(progress, Pacer(clock, rate=2.0))
    for t_s in (0.0, 0.012, 1.0, 3.0):
        call(t_s, 4.0)
    assert clock.now() == pytest.approx(101.5)  # 3 s of world at 2x
    assert progress._last == 75  # the progress still saw every call


def test_the_pace_follows_the_flags() -> None:
    def args(**kw: object) -> argparse.Namespace:
        return argparse.Namespace(**{"realtime": False, "rate": None, "view": False, **kw})

    assert view.pacer(args()) is None  # as fast as it goes
    assert view.pacer(args(view=True)).rate == 1.0
    assert view.pacer(args(realtime=True)).rate == 1.0
    assert view.pacer(args(rate=0.5, view=True)).rate == 0.5


def test_a_rate_that_is_not_positive_is_one_line() -> None:
    proc = subprocess.run([sys.executable, "-m", "app", "simulate", "--rate", "0", "--duration",
                           "1", "--no-video", "--out", "/nonexistent/never"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["error: --rate must be positive, got 0"]


@pytest.mark.realtime  # a lower bound on the wall time: the run is held to the world's time
def test_a_paced_run_takes_the_world_time_and_gives_the_same_summary(tmp_path: Path,
                                                                     capsys) -> None:
    """In this process (the pace is the command's, not the process's): 2 s of world as fast
    as it goes, then at 2x, which must take 1 s of wall time at least."""
    from app.cli.main import main

    outs = []
    for i, flags in enumerate(([], ["--rate", "2"])):
        capsys.readouterr()
        t0 = time.monotonic()
        status = main(["simulate", "--duration", "2", "--no-video", "--seed", "4", "--out",
                       str(tmp_path / str(i)), "--json", *flags])
        wall_s = time.monotonic() - t0
        out, err = capsys.readouterr()
        assert status == 0, err
        outs.append(json.loads(out))
    assert wall_s >= 2.0 / 2
    assert outs[0] == outs[1]
    assert outs[0]["duration_s"] == pytest.approx(2.0, abs=0.05)
