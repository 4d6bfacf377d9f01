"""``robotinho bench replay``: replay speed as a multiple of real time, on a log that a
simulation of the bundled world records first (the world repeats for logs longer than it).

Besides the wall time it reports the CPU time per second of log (the process's and its
worker processes', ``app.runtime.detect_procs``), and with it the bound that all cores busy
would give: on N cores replay cannot beat N / (CPU seconds per log second)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from config import RobotConfig
from hardware.clock import cpu_s, stopwatch_s


def bench_replay(cfg: RobotConfig, seconds: float = 60.0, workers: int = 2) -> dict:
    """Record ``seconds`` of the default world, then time the replay of that log with
    ``workers`` detector processes and with one, in the same run."""
    from app.logs.reader import LogReader
    from app.runtime.offline import replay_log
    from app.runtime.sinks import log_sink
    from app.sim.simulation import Simulation
    from app.sim.world import World, load_world

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "bench.mcap"
        sim = Simulation(cfg, World(load_world(None), repeat=True), seed=0,
                         sinks=[log_sink(str(log), None, "virtual")])
        t0 = stopwatch_s()
        sim.run(seconds)
        sim.agent.close()
        sim_s = stopwatch_s() - t0
        runs = {}
        for n in (workers, 1):
            reader = LogReader(log)
            t0, c0, k0 = stopwatch_s(), cpu_s(), _children_cpu_s()
            result = replay_log(cfg, reader, Path(tmp), video=False, workers=n)
            runs[n] = (stopwatch_s() - t0, cpu_s() - c0 + _children_cpu_s() - k0, result)
        size = log.stat().st_size
    wall, cpu, result = runs[workers]
    log_s = result["duration_s"]
    cores = len(os.sched_getaffinity(0))
    same = runs[1][2] == result
    return {"log_s": log_s, "log_bytes": size, "frames": result["frames"],
            "workers": workers, "replay_wall_s": wall, "realtime_factor": log_s / wall,
            "cpu_s_per_log_s": cpu / log_s, "cores": cores,
            "bound_realtime_factor": cores * log_s / cpu,
            "one_worker_wall_s": runs[1][0], "one_worker_realtime_factor": log_s / runs[1][0],
            "same_result_with_one_worker": same,
            "simulate_wall_s": sim_s, "goal_realtime_factor": 6.0}


def _children_cpu_s() -> float:
    """CPU seconds of the worker processes ended so far (replay joins its workers)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def lines(r: dict) -> list[str]:
    return [f"replay of a {r['log_s']:.1f} s log ({r['frames']} frames, "
            f"{r['log_bytes'] / 1e6:.1f} MB) with {r['workers']} detector processes: "
            f"{r['replay_wall_s']:.1f} s, {r['realtime_factor']:.2f}x real time "
            f"(goal >= {r['goal_realtime_factor']:g}x); with one: "
            f"{r['one_worker_realtime_factor']:.2f}x, same result: "
            f"{r['same_result_with_one_worker']}",
            f"CPU {r['cpu_s_per_log_s']:.2f} s per second of log: at most "
            f"{r['bound_realtime_factor']:.2f}x on {r['cores']} cores; simulating and "
            f"recording the log took {r['simulate_wall_s']:.1f} s"]
