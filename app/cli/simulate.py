"""``robotinho simulate``: the attentive robot in a simulated room, closed loop, with the board
emulator behind a real pty; writes the annotated video, plots and ``summary.json``."""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import resource
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.cli import ros2, view
from app.errors import UserError
from config import ConfigError, RobotConfig

VIDEO_SCALE = 0.5  # the video's cameras at half their resolution: a third of the encoding


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("simulate", help="closed loop in a simulated world (the main job)")
    p.add_argument("--scenario", metavar="FILE", help="world YAML (default: the bundled room)")
    p.add_argument("--out", metavar="DIR", default="results", help="output folder (results)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the world's)")
    p.add_argument("--no-video", action="store_true", help="skip the annotated video")
    p.add_argument("--video-scale", type=float, default=VIDEO_SCALE, metavar="F",
                   help=f"the video's panels at F of the cameras' resolution ({VIDEO_SCALE:g}; "
                   "1: full, the encoder then costs three times as much)")
    p.add_argument("--record", metavar="LOG.mcap", help="also record cameras, audio, joints, "
                   "tracks and decisions to an MCAP log")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    ros2.add_arguments(p)
    view.add_arguments(p)
    view.add_pace_arguments(p, "simulate no faster than the world's own time")
    p.set_defaults(run=run)
    return p


def rss_kib() -> int:
    """The process's resident set now, in KiB (from /proc; the peak where there is none)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() // 1024
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _libc(name: str, argtypes: list) -> Any:
    """The C library function ``name`` among the process's own symbols (glibc's), with its
    argument types and an int result; None where there is none (not glibc)."""
    try:
        fn = getattr(ctypes.CDLL(None), name)
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = argtypes, ctypes.c_int
    return fn


def release_memory() -> None:
    """Collect garbage and hand the C heap's free pages back (glibc's ``malloc_trim``), so
    that the plots made after the run do not add to what the run left resident."""
    gc.collect()
    trim = _libc("malloc_trim", [ctypes.c_size_t])
    if trim is not None:
        trim(0)


M_ARENA_MAX = -8  # glibc's mallopt parameter: how many heaps the threads allocate from


def one_heap() -> bool:
    """Have every thread started from now on allocate from the main heap (glibc's
    ``mallopt(M_ARENA_MAX, 1)``): each thread's own heap would hold its high-water mark of
    freed blocks (the cameras' and the video's arrays, a few MiB each) resident for the rest
    of the run. Whether it took (False: not glibc)."""
    mallopt = _libc("mallopt", [ctypes.c_int, ctypes.c_int])
    return mallopt is not None and mallopt(M_ARENA_MAX, 1) == 1


class Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal or asked for), and
    the resident set sampled at every tenth of the run (always), to show memory stays flat.

    ``total_s``: the run's length, which may exceed the world's (a repeating world); it
    overrides the total the simulation reports.
    """

    def __init__(self, enabled: bool, total_s: float | None = None) -> None:
        self.enabled = enabled
        self.total_s = total_s
        self._last = -1
        self.rss_kib: dict[int, int] = {}  # percent of the run (10, 20, ...) -> RSS then

    def __call__(self, t_s: float, total_s: float) -> None:
        total_s = self.total_s if self.total_s is not None else total_s
        if total_s <= 0:
            return
        pct = min(100, int(100 * t_s / total_s))
        if pct == self._last:
            return
        self._last = pct
        tenth = pct // 10 * 10  # the first call in each tenth samples (calls may skip a pct)
        if tenth > 0 and tenth not in self.rss_kib:
            self.rss_kib[tenth] = rss_kib()
        if self.enabled:
            bar = "#" * (pct // 4)
            mib = self.rss_kib[max(self.rss_kib)] / 1024 if self.rss_kib else rss_kib() / 1024
            sys.stderr.write(f"\rsimulate [{bar:<25}] {pct:3d}% {t_s:6.1f}/{total_s:.0f} s"
                             f"  RSS {mib:.0f} MiB")
            sys.stderr.flush()

    def memory_line(self) -> str:
        """Peak RSS (ru_maxrss, the whole command) and the resident set during the run: at
        its first and last tenth sampled, and their difference (the growth)."""
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
        line = f"memory: peak RSS {peak / 1024:.1f} MiB ({peak} KiB)"
        if len(self.rss_kib) >= 2:
            (p0, first), (p1, last) = min(self.rss_kib.items()), max(self.rss_kib.items())
            line += (f"; RSS {first / 1024:.1f} MiB at {p0} % of the run, {last / 1024:.1f} "
                     f"MiB at {p1} %: growth {(last - first) / 1024:+.1f} MiB (by tenth: "
                     + " ".join(f"{v / 1024:.0f}" for _, v in sorted(self.rss_kib.items()))
                     + ")")
        return line

    def done(self) -> None:
        if self.enabled and self._last >= 0:
            sys.stderr.write("\n")


def world_exhibits(spec, cfg: RobotConfig):
    """The exhibits of a world: its own, or the robot config's if it names none."""
    return cfg.exhibits if spec.exhibits is None else spec.exhibits


def _paced(progress: Progress, pace: Callable[[float], None]
           ) -> Callable[[float, float], None]:
    """The progress callback, held back each cycle until the world's time ``t_s`` is due
    (``--realtime``, ``--rate``, ``--view``); the simulation's own clock is untouched."""
    def call(t_s: float, total_s: float) -> None:
        progress(t_s, total_s)
        pace(t_s)
    return call


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    from app.report.outputs import out_dir, write_json
    from app.report.sim_outputs import explanations, plot_joints, plot_top_view, summary
    from app.runtime.sinks import QueuedSink, VideoSink, log_sink
    from app.sim.simulation import Simulation
    from app.sim.voices import speech_turns
    from app.sim.world import World, check_events, load_world
    from gaze.smoothness import line as smoothness_line

    one_heap()  # before the run's threads (the video's, the cameras') start
    try:
        spec = load_world(args.scenario)
        check_events(spec, world_exhibits(spec, cfg))
    except ConfigError as err:
        if not err.file:
            err = err.in_file(args.scenario or "the bundled world")
        raise UserError(err.line().removeprefix("config error: ")) from None
    seed = spec.seed if args.seed is None else args.seed
    duration = spec.duration_s if args.duration is None else args.duration
    if duration <= 0:
        raise UserError("--duration must be positive")
    if not 0 < args.video_scale <= 1:
        raise UserError("--video-scale must be in (0, 1]")
    world = World(spec, repeat=duration > spec.duration_s)  # longer runs play it again
    exhibits = world.exhibits(cfg.exhibits)
    out = out_dir(args.out)
    sinks: list = []
    video = None
    if not args.no_video:
        video = VideoSink(out / "cameras.mp4", [c.name for c in cfg.cameras],
                          size_px=cfg.cameras[0].resolution_px, scale=args.video_scale)
        sinks.append(QueuedSink(video, "video", capacity=3))  # 2.7 MB a record
    if args.record:
        sinks.append(log_sink(args.record, args.config, "virtual", view=view.log_encoder(
            cfg, truth=world.people_at, exhibits=exhibits)))
    sinks += view.sinks(args, cfg, truth=world.people_at, exhibits=exhibits)
    cfg = ros2.configured(args, cfg)
    node = None
    if cfg.ros2.enabled:
        from app.ros2.node import open_node, ros2_sink

        node = open_node(cfg)
        sinks.append(ros2_sink(cfg, node, live=False))
    progress = Progress(sys.stderr.isatty(), total_s=duration)
    pace = view.pacer(args)
    sim = Simulation(cfg, world, seed, progress=progress if pace is None else
                     _paced(progress, pace), sinks=sinks)
    stopped_by: list[signal.Signals] = []

    def on_signal(signum: int, _frame: object) -> None:
        """Ctrl-C or SIGTERM: end the run after its cycle, to neutral, with the outputs."""
        stopped_by.append(signal.Signals(signum))
        sim.stop()

    handlers = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stats = sim.run(duration)
    finally:
        for s, old in handlers.items():
            signal.signal(s, signal.SIG_DFL if old is None else old)
        progress.done()
        try:
            sim.agent.close()
        finally:
            if node is not None:
                node.close()
    status = 0
    if stopped_by:  # the outputs cover the simulated part; SIGINT exits 130, as Ctrl-C does
        duration = min(duration, stats.cycles * cfg.control_period_s)
        status = 128 + signal.SIGINT if stopped_by[0] == signal.SIGINT else 0
        print(f"simulate: stopped by {stopped_by[0].name} after {duration:g} s; "
              + stats.line(), file=sys.stderr, flush=True)
    data = summary(duration, sim.pipeline.counts, sim.log, stats.summary(),
                   speech_turns(spec, duration, world.repeat, sim.audio))
    sim.audio.release()  # the plots need the room's voices and reverberation no more
    release_memory()
    files = [write_json(out / "summary.json", data)]
    files.append(plot_top_view(out / "top_view.png", sim.log.truth_frames, exhibits,
                               (spec.room.depth_m, spec.room.width_m),
                               pointing=sim.log.pointing))
    files.append(plot_joints(out / "joints.png", sim.log.joints, sim.log.body_joints,
                             explanations(sim.log.pointing), sim.log.utterances))
    if video is not None:
        files.insert(0, video.path)
    if args.record:
        files.append(Path(args.record))
    if args.json:
        print(json.dumps(data, indent=2))
        print(progress.memory_line(), file=sys.stderr)  # stdout is the summary alone
    else:
        shares = ", ".join(f"{k} {v:.2f}" for k, v in data["attention_share"].items())
        again = f" (played {duration / spec.duration_s:.3g} times)" if world.repeat else ""
        print(f"simulated {duration:g} s of {spec.name}{again}: {data['frames']} frames, "
              f"{data['detections']} detections, {data['id_switches']} id switches, position "
              f"RMSE {data['position_rmse_m']} m; attention: {shares}")
        sp = data["speaker"]
        print(f"speaker attended {sp['share']} of speech time, voice onset to gaze median "
              f"{sp['latency_ms_median']} ms, {sp['turns_away_from_visible_over_0.3s']} turns "
              f"away from a visible speaker > 0.3 s ({sp['turns_away_over_0.3s']} counting "
              f"late arrivals at speakers out of view)")
        for u in data["utterances"]:
            print(f"robot said at {u['t_s']:.2f} s: {u['text']}")
        print(smoothness_line(data["smoothness"]))
        print(f"wrote {len(files)} files to {out}/: " + ", ".join(Path(f).name for f in files))
        print(progress.memory_line())
    return status
