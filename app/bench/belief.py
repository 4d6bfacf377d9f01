"""``robotinho bench belief``: time of one face batch through the belief, by crowd size, and
the tracking metrics of the standard synthetic scenarios.

Each crowd stands and sways in front of the robot, all in the wide camera's view; every batch
holds one noisy detection per person (as perception would report it), and the time of
``Belief.update_faces`` is taken per batch after the tracks are confirmed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from app.sim.scenarios import LOOK_UP, scenario_metrics
from attention.belief import Belief
from attention.visibility import camera_view
from config.schema import RobotConfig
from hardware.clock import cpu_s, stopwatch_ns
from perception.measurements import FaceMeasurement

GOAL_MS = {"20": 0.3}  # median time per batch for 20 people
WARMUP_BATCHES = 10


def _crowd(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` face positions spread over the wide camera's view, 1.5-4 m away, far enough
    apart that no face hides another."""
    az = np.linspace(-0.42, 0.42, n) if n > 1 else np.zeros(1)
    rng_m = 1.6 + 2.2 * rng.random(n)
    z = 1.55 + 0.2 * rng.random(n)
    return np.column_stack([rng_m * np.cos(az), rng_m * np.sin(az), z])


def _faces(cfg: RobotConfig, points: np.ndarray, origin: np.ndarray, stamp_s: float,
           rng: np.random.Generator) -> list[FaceMeasurement]:
    out = []
    cam = cfg.camera("wide")
    fx = 0.5 * cam.resolution_px[0] / math.tan(0.5 * cam.hfov_rad)
    for p in points:
        d = p - origin
        r = float(np.linalg.norm(d))
        s_ang = cfg.faces.box_sigma_fraction * cfg.faces.face_width_m / r
        s_r = 0.128 * r
        az = math.atan2(d[1], d[0]) + rng.normal(0.0, s_ang)
        el = math.atan2(d[2], math.hypot(d[0], d[1])) + rng.normal(0.0, s_ang)
        w = fx * cfg.faces.face_width_m / r
        out.append(FaceMeasurement(
            stamp_s, "wide", az, el, r + rng.normal(0.0, s_r),
            ((s_ang**2, 0.0, 0.0), (0.0, s_ang**2, 0.0), (0.0, 0.0, s_r**2)),
            tuple(float(v) for v in origin), 0.9, (0.0, 0.0, w, w)))  # type: ignore[arg-type]
    return out


def time_batches(cfg: RobotConfig, n: int, batches: int, seed: int = 0) -> dict[str, float]:
    """Median and p99 time (ms) of ``update_faces`` for ``n`` people, one face each, and the
    median CPU time of the process (ms; on a busy machine the wall also counts the time the
    process waited for a core)."""
    rng = np.random.default_rng(seed)
    belief = Belief(cfg.attention.belief)
    base = _crowd(n, rng)
    phase = rng.uniform(0.0, 2.0 * math.pi, n)
    samples: list[float] = []
    cpu: list[float] = []
    for k in range(batches + WARMUP_BATCHES):
        t = k * 0.05
        sway = 0.1 * np.column_stack([np.sin(0.5 * t + phase), np.cos(0.4 * t + phase),
                                      np.zeros(n)])
        view = camera_view(cfg, "wide", LOOK_UP, t)
        faces = _faces(cfg, base + sway, np.asarray(view.origin_m), t, rng)
        c0, t0 = cpu_s(), stopwatch_ns()
        belief.update_faces(t, faces, (view,))
        dt, dc = stopwatch_ns() - t0, cpu_s() - c0
        if k >= WARMUP_BATCHES:
            samples.append(dt / 1e6)
            cpu.append(dc * 1e3)
    arr = np.asarray(samples)
    confirmed = sum(p.status == "confirmed" for p in belief.persons(t))
    return {"median_ms": float(np.median(arr)), "p99_ms": float(np.percentile(arr, 99)),
            "median_cpu_ms": float(np.median(cpu)),
            "per_person_us": float(np.median(arr)) * 1e3 / n, "tracks": len(belief),
            "confirmed": confirmed}


def bench_belief(cfg: RobotConfig, people: Sequence[int] = (1, 5, 20, 50, 100),
                 batches: int = 300) -> dict:
    """Batch timings by crowd size and the metrics of the standard scenarios."""
    from app.sim.scenarios import standard_scenarios
    from app.sim.shares import scenario_attention

    timings = {str(n): time_batches(cfg, n, batches) for n in people}
    shares = {sc.name: scenario_attention(cfg, sc) for sc in standard_scenarios()}
    return {"batches": batches, "people": timings, "scenario_metrics": scenario_metrics(cfg),
            "attention_share": shares, "goals": {"median_ms": GOAL_MS}}


def _slopes(people: dict[str, dict[str, float]]) -> list[str]:
    """How the time grows with the crowd: the extra time per extra person from 20 people on,
    by the wall and the CPU medians (constant if the cost is linear in the people)."""
    sizes = sorted(int(n) for n in people if int(n) >= 20)
    out = []
    for a, b in zip(sizes, sizes[1:]):
        ra, rb = people[str(a)], people[str(b)]
        wall = (rb["median_ms"] - ra["median_ms"]) * 1e3 / (b - a)
        cpu = (rb["median_cpu_ms"] - ra["median_cpu_ms"]) * 1e3 / (b - a)
        out.append(f"  {a} -> {b} people: {wall:.1f} us per extra person (CPU {cpu:.1f} us)")
    return out


def lines(result: dict) -> list[str]:
    """The benchmark's figures as lines of text."""
    out = [f"belief: update_faces per batch ({result['batches']} batches, one face per person)"]
    for n, r in result["people"].items():
        out.append(f"  {n:>3} people: median {r['median_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms, "
                   f"CPU median {r['median_cpu_ms']:.3f} ms ({r['per_person_us']:.0f} us per "
                   f"person; {r['confirmed']}/{n} confirmed)")
    out.extend(_slopes(result["people"]))
    goal = result["goals"]["median_ms"]
    for n, limit in goal.items():
        if n in result["people"]:
            ok = result["people"][n]["median_ms"] <= limit
            out.append(f"  goal <= {limit} ms for {n} people: {'met' if ok else 'MISSED'}")
    out.append("scenarios (CLEAR MOT, match radius 1 m):")
    for name, m in result["scenario_metrics"].items():
        out.append(f"  {name:15s} id switches {m['id_switches']}, RMSE {m['rmse_m']:.3f} m, "
                   f"MOTA {m['mota']:.3f} (misses {m['misses']}, false positives "
                   f"{m['false_positives']}, of {m['truth_objects']})")
    out.append("share of time attended (arbiter over the scenario, scripted head):")
    for name, shares in result.get("attention_share", {}).items():
        cells = ", ".join(f"{who} {v:.2f}" for who, v in sorted(shares.items()))
        out.append(f"  {name:15s} {cells}")
    return out
