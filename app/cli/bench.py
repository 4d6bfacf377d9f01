"""``robotinho bench NAME``: performance benchmarks that print what they measure."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable

from app.errors import UserError
from config import RobotConfig

GOALS = {"step_us_p99": 30.0, "compare_sweep_s": 2.0}


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("bench", help="performance benchmarks")
    p.add_argument("name", choices=("gaze", "loop", "decoder", "detect", "doa", "belief",
                                    "replay", "latency", "mouth", "av"),
                   help="what to measure")
    p.add_argument("--steps", type=int, default=20000, help="gaze: controller steps to time")
    p.add_argument("--cycles", type=int, default=5000, help="loop: cycles to run")
    p.add_argument("--load", action="store_true",
                   help="loop: run a perception-like CPU load beside both loops")
    p.add_argument("--record", action="store_true",
                   help="loop: run it again while a log of the joints and both cameras is "
                   "written beside it")
    p.add_argument("--view", action="store_true",
                   help="loop: run it again while the live view serves the joints and both "
                   "cameras, without and with a viewer connected")
    p.add_argument("--chunks", type=int, default=100_000, help="decoder: chunks to feed")
    p.add_argument("--seconds", type=float, default=3.0,
                   help="detect: seconds per detector and camera; mouth: seconds per scene")
    p.add_argument("--noise", type=float, default=0.0,
                   help="mouth: extra sensor noise, grey levels (standard deviation)")
    p.add_argument("--closed-loop", dest="closed_loop", action="store_true",
                   help="mouth: also run the bundled photo world closed loop")
    p.add_argument("--trials", type=int, default=40,
                   help="doa: simulated rooms of one talker (and half as many of two "
                   "overlapping talkers)")
    p.add_argument("--log-seconds", dest="seconds_log", type=float, default=60.0,
                   help="replay: seconds of the bundled world to record and replay")
    p.add_argument("--seed", type=int, default=0, help="doa, av: seed of the simulated rooms")
    p.add_argument("--quick", action="store_true",
                   help="av: one scene in two rooms instead of every scene in nine")
    p.add_argument("--scene", action="append", metavar="NAME",
                   help="av: only this scene (repeatable)")
    p.add_argument("--camera-latency-ms", dest="camera_latency_ms", type=float, metavar="MS",
                   help="av: the simulated cameras' faces this late (default: a world's, 30)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.set_defaults(run=run)
    return p


def _stats_us(samples_ns: list[int]) -> dict[str, float]:
    import numpy as np

    arr = np.asarray(samples_ns, dtype=float) / 1e3
    return {"median": float(np.median(arr)), "p99": float(np.percentile(arr, 99)),
            "max": float(arr.max())}


def bench_gaze(cfg: RobotConfig, steps: int) -> dict:
    """Time single steps of the full gaze controller (both chains, 3-D errors) and of the
    yaw and pitch chain updates alone, on a target circling the robot, then the compare sweep."""
    from gaze.chain import chain_params
    from gaze.experiments import compare_experiment
    from gaze.gaze_controller import GazeController
    from hardware.clock import stopwatch_ns, stopwatch_s

    ctrl = GazeController(cfg)
    readings = {a.name: a.neutral_rad for a in cfg.actuators}
    full: list[int] = []
    chains: list[int] = []
    clock = stopwatch_ns
    for i in range(steps):
        phase = 2.0 * math.pi * i / 2000.0
        target = (1.5 * math.cos(phase), 1.5 * math.sin(phase), 0.9 + 0.3 * math.sin(3 * phase))
        t0 = clock()
        cmd = ctrl.step(readings, target)
        t1 = clock()
        full.append(t1 - t0)
        for name, value in zip(cmd.actuators, cmd.targets_rad):
            readings[name] = value
        yaw_x = list(cmd.yaw.targets_rad)
        pitch_x = list(cmd.pitch.targets_rad)
        t0 = clock()
        ctrl.yaw.step(yaw_x, cmd.error.yaw_rad)
        ctrl.pitch.step(pitch_x, cmd.error.pitch_rad)
        chains.append(clock() - t0)
    p = chain_params(cfg, "yaw")
    t0 = stopwatch_s()
    compare_experiment(p, cfg.gaze.eta)
    sweep_s = stopwatch_s() - t0
    return {
        "steps": steps,
        "step_us": _stats_us(full),
        "chain_update_us": _stats_us(chains),
        "compare_sweep_s": sweep_s,
        "goals": GOALS,
    }


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    if args.name == "loop":
        from app.bench.loop import bench_loop

        result = bench_loop(cfg, max(10, args.cycles), args.load, args.record)
        if args.view:  # again while the live view serves, without and with a viewer
            from app.bench.view import view_runs

            result.update(view_runs(cfg, max(10, args.cycles), args.load))
        return _print(args, result, _loop_lines)
    if args.name == "decoder":
        from app.bench.decoder import bench_decoder

        result = bench_decoder(max(1, args.chunks), len(cfg.actuators))
        return _print(args, result, _decoder_lines)
    if args.name == "detect":
        from app.bench.detect import bench_detect, lines

        return _print(args, bench_detect(cfg, max(0.2, args.seconds)), lines)
    if args.name == "mouth":
        from app.bench.mouth import bench_mouth
        from app.bench.mouth import lines as mouth_lines

        result = bench_mouth(cfg, max(0.5, args.seconds), max(0.0, args.noise))
        if args.closed_loop:
            from app.bench.mouth import closed_loop

            result["closed_loop"] = closed_loop(cfg)
        return _print(args, result, mouth_lines)
    if args.name == "latency":
        from app.bench.latency import bench_latency
        from app.bench.latency import lines as latency_lines

        return _print(args, bench_latency(cfg, max(1, min(args.trials, 50))), latency_lines)
    if args.name == "replay":
        from app.bench.replay import bench_replay
        from app.bench.replay import lines as replay_lines

        return _print(args, bench_replay(cfg, max(1.0, args.seconds_log)), replay_lines)
    if args.name == "belief":
        from app.bench.belief import bench_belief
        from app.bench.belief import lines as belief_lines

        return _print(args, bench_belief(cfg), belief_lines)
    if args.name == "av":
        from app.bench.av import SCENES, bench_av
        from app.bench.av import lines as av_lines

        unknown = [s for s in args.scene or () if s not in SCENES]
        if unknown:
            raise UserError(f"bench av --scene {unknown[0]!r}: no such scene (have: "
                            + ", ".join(SCENES) + ")")
        latency = args.camera_latency_ms
        if latency is not None and not 0.0 <= latency <= 1000.0:
            raise UserError(f"bench av --camera-latency-ms {latency:g}: must be 0-1000")
        result = bench_av(cfg, args.seed, args.quick, tuple(args.scene or ()) or None,
                          None if latency is None else latency / 1000.0)
        return _print(args, result, av_lines)
    if args.name == "doa":
        from app.bench.doa import bench_doa
        from app.bench.doa import lines as doa_lines

        return _print(args, bench_doa(cfg, max(1, args.trials), args.seed), doa_lines)
    return _print(args, bench_gaze(cfg, max(100, args.steps)), _gaze_lines)


def _print(args: argparse.Namespace, result: dict,
           lines: Callable[[dict], list[str]]) -> int:
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("\n".join(lines(result)))
    return 0


def _gaze_lines(result: dict) -> list[str]:
    s, c = result["step_us"], result["chain_update_us"]
    return [
        f"gaze step, both chains with 3-D errors ({result['steps']} steps): "
        f"median {s['median']:.1f} us, p99 {s['p99']:.1f} us, max {s['max']:.0f} us "
        f"(goal <= {GOALS['step_us_p99']:g} us)",
        f"chain updates alone (Eq. 5, yaw + pitch): median {c['median']:.1f} us, "
        f"p99 {c['p99']:.1f} us",
        f"compare sweep (4 angles x 4 strategies, 24 s each): {result['compare_sweep_s']:.3f} s "
        f"(goal < {GOALS['compare_sweep_s']:g} s)",
    ]


def _loop_lines(r: dict) -> list[str]:
    lines = [f"{r['cycles']} cycles{' under load' if r['load'] else ''}, "
             f"SCHED_FIFO {'on' if r['realtime'] else 'not available'}"]
    for title, run in (("", r), ("with the log written beside it: ", r.get("with_record")),
                       ("with the live view, no viewer: ", r.get("with_view")),
                       ("with the live view and a viewer connected: ",
                        r.get("with_view_client"))):
        if run is None:
            continue
        lp, fl = run["loop"], run["floor"]
        if "record" in run:
            rec = run["record"]
            lines.append(f"{title}{rec['frames']} camera frames and every cycle's joints, "
                         f"{rec['log_bytes'] / 1e6:.1f} MB, {rec['dropped']} records dropped")
        elif "view" in run:
            v, got = run["view"], run["view"]["received"]
            lines.append(f"{title}{v['frames']} camera frames and every cycle's joints, "
                         f"{v['sent']} messages served, {v['dropped']} records dropped"
                         + (f"; the viewer received {got['messages']} messages, "
                            f"{got['bytes'] / 1e6:.1f} MB" if got else ""))
        lines += [
            f"loop : lateness p50 {lp['lateness_p50_ms']:.3f} ms, p99 "
            f"{lp['lateness_p99_ms']:.3f} ms, max {lp['lateness_max_ms']:.3f} ms, missed "
            f"{lp['missed']}, work p99 {lp['work_p99_ms']:.3f} ms, max {lp['work_max_ms']:.3f}"
            f" ms, round trip p50 {lp['round_trip_p50_ms']:.3f} ms",
            f"floor: lateness p50 {fl.get('lateness_p50_ms', float('nan')):.3f} ms, p99 "
            f"{fl.get('lateness_p99_ms', float('nan')):.3f} ms, missed {fl.get('missed', '?')}",
        ]
    lp = r["loop"]
    lines.append(f"link : {lp['bytes_per_cycle']:.0f} bytes out and "
                 f"{lp['status_bytes_per_cycle']:.0f} in per cycle, capacity "
                 f"{lp['link_capacity_bytes_per_cycle']} bytes per cycle each way")
    return lines


def _decoder_lines(r: dict) -> list[str]:
    errors = ", ".join(f"{k} {v}" for k, v in r["errors"].items())
    return [
        f"decoder: {r['chunks']} chunks, {r['bytes'] / 1e6:.1f} MB in {r['seconds']:.2f} s = "
        f"{r['throughput_mb_s']:.1f} MB/s; {r['frames']} frames; {errors}; "
        f"{r['exceptions']} exceptions",
    ]
