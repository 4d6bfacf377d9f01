"""``robotinho experiment NAME``: the paper's experiments, their plots, CSV files and JSON."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from app.errors import UserError
from config import RobotConfig, load_config

if TYPE_CHECKING:
    import numpy as np

    from gaze.chain import ChainParams
    from gaze.experiments import CompareResult, OscillationResult, StepResult, Trajectory

EXPERIMENTS = ("step", "frequency", "amplitude", "compare", "human")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("experiment", help="the paper's experiments and figures (Section VI)")
    p.add_argument("name", choices=EXPERIMENTS, help="which experiment")
    p.add_argument("--out", metavar="DIR", default="results",
                   help="folder for the PNG plots and CSV files (default: results)")
    p.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    p.add_argument("--chain", choices=("yaw", "pitch"), default="yaw",
                   help="the chain to run (the paper's experiments use yaw)")
    p.add_argument("--fit", action="store_true",
                   help="human only: fit a human-like profile (grid search, about a minute) "
                        "and write it as DIR/human_like.yaml")
    p.add_argument("--world", metavar="S", type=float, default=0.0,
                   help="human only: also simulate S seconds of the bundled world with each "
                        "profile for the eye-in-head distribution (slow: about 1.3 CPU s per "
                        "simulated second)")
    p.set_defaults(run=run)
    return p


def step_json(r: StepResult) -> dict:
    return {
        "switch_step": r.switch_step,
        "half_rise_step": r.half_rise_step,
        "peak_step": r.peak_step,
        "eye_overshoot_rad": r.eye_overshoot_rad,
        "final_rad": r.final_rad,
        "final_error_rad": r.final_error_rad,
    }


def oscillation_json(r: OscillationResult) -> dict:
    return {
        "kind": r.kind,
        "windows": [
            {"start_s": w.start_s, "frequency_hz": w.frequency_hz,
             "amplitude_rad": w.amplitude_rad, "share": w.share}
            for w in r.windows
        ],
    }


def compare_json(r: CompareResult) -> dict:
    return {
        "angles_rad": list(r.angles_rad),
        "strategies": {
            name: [
                {"angle_rad": a, "discomfort": m.discomfort_s, "work": m.work_j,
                 "tracking_error": m.tracking_error_rad_s}
                for a, m in zip(r.angles_rad, rows)
            ]
            for name, rows in r.metrics.items()
        },
    }


def _trajectory_rows(traj: Trajectory, *prefix: object):
    for t in range(len(traj.target_rad)):
        yield (*prefix, t, t * traj.period_s, float(traj.target_rad[t]),
               *map(float, traj.positions_rad[t]), float(traj.error_rad[t]))


def _trajectory_header(traj: Trajectory, *prefix: str) -> list[str]:
    return [*prefix, "step", "t_s", "target_rad", *(f"{n}_rad" for n in traj.names), "error_rad"]


def write_outputs(name: str, result: object, out: Path) -> list[Path]:
    """The plots and CSV files of one experiment's result in ``out``."""
    from app.report import plots  # matplotlib is loaded only when a figure is drawn
    from app.report.outputs import write_csv
    from gaze.experiments import CompareResult, OscillationResult, StepResult

    written: list[Path] = []
    if isinstance(result, StepResult):
        traj = result.trajectory
        written.append(write_csv(out / "step.csv", _trajectory_header(traj),
                                 _trajectory_rows(traj)))
        written.append(plots.plot_step(result, out / "step.png"))
    elif isinstance(result, OscillationResult):
        traj = result.trajectory
        written.append(write_csv(out / f"{name}.csv", _trajectory_header(traj),
                                 _trajectory_rows(traj)))
        names = traj.names
        written.append(write_csv(
            out / f"{name}_shares.csv",
            ["start_s", "frequency_hz", "amplitude_rad", *(f"{n}_share" for n in names)],
            ((w.start_s, w.frequency_hz, w.amplitude_rad, *(w.share[n] for n in names))
             for w in result.windows),
        ))
        written.append(plots.plot_oscillation(result, out / f"{name}.png"))
    elif isinstance(result, CompareResult):
        written.append(write_csv(
            out / "compare.csv",
            ["strategy", "angle_rad", "discomfort_s", "work_j", "tracking_error_rad_s"],
            ((s, a, m.discomfort_s, m.work_j, m.tracking_error_rad_s)
             for s, rows in result.metrics.items() for a, m in zip(result.angles_rad, rows)),
        ))
        first = next(iter(result.trajectories.values()))
        written.append(write_csv(
            out / "compare_trajectories.csv",
            _trajectory_header(first, "strategy", "angle_rad"),
            (row for (s, a), tr in result.trajectories.items()
             for row in _trajectory_rows(tr, s, a)),
        ))
        written.append(plots.plot_compare(result, out / "compare.png"))
    return written


def compute(name: str, p: ChainParams, eta: float) -> tuple[object, dict]:
    """Run experiment ``name`` on chain ``p``: the result record and its JSON form."""
    from gaze.experiments import (
        amplitude_experiment,
        compare_experiment,
        frequency_experiment,
        step_experiment,
    )

    if name == "step":
        r = step_experiment(p)
        return r, step_json(r)
    if name == "frequency":
        r = frequency_experiment(p)
        return r, oscillation_json(r)
    if name == "amplitude":
        r = amplitude_experiment(p)
        return r, oscillation_json(r)
    r = compare_experiment(p, eta)
    return r, compare_json(r)


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    from app.report.outputs import out_dir, write_json
    from gaze.chain import chain_params

    if args.name == "human":
        return run_human(args, cfg)
    if getattr(args, "fit", False) or getattr(args, "world", 0.0):
        raise UserError("--fit and --world apply to the human experiment only")
    p = chain_params(cfg, args.chain)
    out = out_dir(args.out)
    result, data = compute(args.name, p, cfg.gaze.eta)
    files = write_outputs(args.name, result, out)
    files.append(write_json(out / f"{args.name}.json", data))
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(_summary(args.name, data))
        print(f"wrote {len(files)} files to {out}/: " + ", ".join(f.name for f in files))
    return 0


def _summary(name: str, data: dict) -> str:
    if name == "step":
        return (
            f"step: switch at step {data['switch_step']}; half rise "
            + ", ".join(f"{k} {v}" for k, v in data["half_rise_step"].items())
            + f"; eye peak at step {data['peak_step']['eye']}, overshoot "
            f"{data['eye_overshoot_rad']:.3f} rad; final error {data['final_error_rad']:.4f} rad"
        )
    if name == "compare":
        lines = ["compare: integrated discomfort [s] / work [J] / tracking error [rad s]"]
        for s, rows in data["strategies"].items():
            cells = "  ".join(
                f"{r['angle_rad']:g}: {r['discomfort']:.3g}/{r['work']:.3g}/"
                f"{r['tracking_error']:.3g}"
                for r in rows
            )
            lines.append(f"  {s:<10} {cells}")
        return "\n".join(lines)
    first, last = data["windows"][0], data["windows"][-1]
    fmt = lambda w: ", ".join(f"{k} {v:.2f}" for k, v in w["share"].items())  # noqa: E731
    return f"{name}: share of the gaze first window: {fmt(first)}; last window: {fmt(last)}"


# --- the human comparison (gaze.human, docs/human_gaze.md) -------------------------------------

PROFILE_RESOURCE = "profiles/human_like.yaml"

SHIFT_COLUMNS = (
    "profile", "start", "start_gaze_deg", "target_step_deg", "gaze_amplitude_deg",
    "gaze_at_eye_end_deg",
    "eye_amplitude_deg", "neck_amplitude_deg", "spine_amplitude_deg", "head_amplitude_deg",
    "head_after_2s_deg", "eye_in_head_after_head_deg", "eye_peak_velocity_deg_s",
    "head_peak_velocity_deg_s", "neck_peak_velocity_deg_s", "spine_peak_velocity_deg_s",
    "eye_duration_ms", "head_duration_ms", "eye_onset_ms", "neck_onset_ms", "spine_onset_ms",
    "head_onset_ms",
    "neck_lag_ms", "spine_lag_ms", "onset_order",
)


def bundled_profile_config() -> RobotConfig:
    """The bundled robot with the bundled human-like profile merged over it."""
    from importlib import resources

    ref = resources.files("config").joinpath(PROFILE_RESOURCE)
    with resources.as_file(ref) as path:
        if not path.is_file():
            raise UserError(f"the bundled profile {PROFILE_RESOURCE} is missing")
        return load_config(path)


def shift_rows(profile: str, ms) -> list[tuple]:
    return [
        (profile, m.spec.label, m.spec.start_deg, m.spec.amplitude_deg, m.gaze_amplitude_deg,
         m.gaze_at_eye_end_deg,
         m.eye_amplitude_deg, m.neck_amplitude_deg, m.spine_amplitude_deg, m.head_amplitude_deg,
         m.head_final_deg, m.eye_in_head_after_head_deg, m.eye_peak_velocity_deg_s,
         m.head_peak_velocity_deg_s, m.neck_peak_velocity_deg_s, m.spine_peak_velocity_deg_s,
         m.eye_duration_ms, m.head_duration_ms, m.onset_ms.get("eye"), m.onset_ms.get("neck"),
         m.onset_ms.get("spine"), m.head_onset_ms, m.lag_ms("neck"), m.lag_ms("spine"), m.order)
        for m in ms
    ]


def _num(v):
    if v is None:
        return None
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def deviations_json(profiles: dict) -> dict:
    """Per relation: the published range and each profile's value and whether it lies inside."""
    from gaze import human, human_refs

    devs = {name: human.deviations(ms) for name, ms in profiles.items()}
    out = []
    for i, r in enumerate(human_refs.RELATIONS):
        out.append({
            "relation": r.key, "description": r.description, "unit": r.unit,
            "human_low": _num(r.low), "human_high": _num(r.high), "published": r.published,
            "subjects": r.subjects, "sources": list(r.sources),
            "tolerance_ours": r.tolerance_ours, "found": r.found,
            "robot": {name: {"value": _num(d[i].robot), "inside": d[i].inside}
                      for name, d in devs.items()},
        })
    return {
        "relations": out,
        "inside_count": {name: sum(1 for x in d if x.inside) for name, d in devs.items()},
        "judged_count": sum(1 for x in next(iter(devs.values())) if x.inside is not None),
        "cost": {name: human.cost(d) for name, d in devs.items()},
        "sources": {k: {"citation": s.citation, "url": s.url, "subjects": s.subjects}
                    for k, s in human_refs.SOURCES.items()},
    }


def run_human(args: argparse.Namespace, cfg: RobotConfig) -> int:
    """``experiment human [--fit]``: the robot's gaze shifts against the human relations."""
    import numpy as np

    from app.report import plots
    from app.report.outputs import out_dir, write_csv, write_json
    from gaze import human, human_fit
    from gaze.chain import chain_params

    if args.chain != "yaw":
        raise UserError("the human experiment runs the yaw chain (no pitch data compared)")
    out = out_dir(args.out)
    first = "config" if getattr(args, "config", None) else "paper"
    configs: dict[str, RobotConfig] = {first: cfg}
    files: list[Path] = []
    fit_info = None
    if args.fit:
        paper_cost = human.cost(human.deviations(human.measure_all(chain_params(cfg, "yaw"))))
        result = human_fit.fit(cfg)
        configs["fitted"] = human_fit.with_candidate(cfg, result.best)
        path = out / "human_like.yaml"
        try:
            path.write_text(human_fit.profile_yaml(result.best, result.best_cost, paper_cost),
                            encoding="utf-8")
        except OSError as exc:
            raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None
        files.append(path)
        fit_info = {"best": result.best.as_dict(), "cost": result.best_cost,
                    "paper_cost": paper_cost, "claims": result.claims,
                    "candidates_tried": result.tried, "candidates_stable": result.stable,
                    "grid": {k: list(v) for k, v in human_fit.FIT_GRID.items()}}
    else:
        configs["human_like"] = bundled_profile_config()
    profiles = {name: human.measure_all(chain_params(c, "yaw")) for name, c in configs.items()}
    files.append(write_csv(out / "human_shifts.csv", SHIFT_COLUMNS,
                           (row for name, ms in profiles.items() for row in shift_rows(name, ms))))
    dev = deviations_json(profiles)
    claims = {name: human_fit.paper_claims(chain_params(c, "yaw"), c.gaze.eta)
              for name, c in configs.items()}
    dev["paper_claims"] = claims
    if fit_info:
        dev["fit"] = fit_info
    files.append(write_json(out / "human_deviations.json", dev))
    files.append(plots.plot_human_main_sequence(profiles, out / "human_main_sequence.png"))
    files.append(plots.plot_human_head_contribution(profiles, out / "human_head_contribution.png"))
    files.append(plots.plot_human_onsets(profiles, out / "human_onsets.png"))
    if args.world < 0:
        raise UserError("--world must be positive")
    if args.world > 0:
        eyes = {name: world_eye_in_head_deg(c, args.world) for name, c in configs.items()}
        dev["world_eye_in_head"] = {
            "seconds": args.world,
            "human_range": "not found",
            "abs_percentiles_deg": {
                name: {str(q): float(np.percentile(np.abs(e), q)) for q in (50, 75, 90, 95, 99)}
                for name, e in eyes.items()},
        }
        write_json(out / "human_deviations.json", dev)
        files.append(plots.plot_human_world_eye(eyes, out / "human_world_eye.png"))
    if args.json:
        print(json.dumps(dev, indent=2))
    else:
        print(_human_summary(dev, fit_info))
        print(f"wrote {len(files)} files to {out}/: " + ", ".join(f.name for f in files))
    return 0


def world_eye_in_head_deg(cfg: RobotConfig, seconds: float) -> np.ndarray:
    """The eyes' yaw in the head (mean of both eye servos' readings, deg) during ``seconds``
    of the bundled world's simulation with the robot of ``cfg`` (the run's thinned joints)."""
    import numpy as np

    from app.sim.simulation import Simulation
    from app.sim.world import World, load_world

    spec = load_world(None)
    sim = Simulation(cfg, World(spec, repeat=seconds > spec.duration_s), spec.seed)
    sim.run(seconds)
    eye = next(j for j in cfg.gaze.yaw.joints if j.name == "eye")
    return np.array([sum(r[a] for a in eye.actuators) / len(eye.actuators)
                     for _t, r in sim.log.joints]) * 180.0 / math.pi


def _human_summary(dev: dict, fit_info: dict | None) -> str:
    names = list(dev["inside_count"])
    lines = [f"human: {dev['judged_count']} judged relations; inside the human range: "
             + ", ".join(f"{n} {dev['inside_count'][n]}" for n in names)
             + "; cost " + ", ".join(f"{n} {dev['cost'][n]:.3f}" for n in names)]
    head = f"  {'relation':<34} {'human range':>16} " + " ".join(f"{n:>16}" for n in names)
    lines.append(head)
    for r in dev["relations"]:
        rng = ("not found" if not r["found"] else
               f"[{_fmt(r['human_low'])}, {_fmt(r['human_high'])}]")
        cells = []
        for n in names:
            v = r["robot"][n]
            mark = {True: " in", False: " OUT", None: ""}[v["inside"]]
            cells.append(f"{_fmt(v['value']) + mark:>16}")
        lines.append(f"  {r['relation']:<34} {rng:>16} " + " ".join(cells))
    for n, c in dev["paper_claims"].items():
        bad = [k for k, ok in c.items() if not ok]
        lines.append(f"  paper claims (Fig. 4-6) with {n}: "
                     + ("all hold" if not bad else "FAIL " + ", ".join(bad)))
    if fit_info:
        lines.append("  fitted: " + ", ".join(f"{k} {v:g}" for k, v in fit_info["best"].items())
                     + f" (cost {fit_info['cost']:.3f}, {fit_info['candidates_stable']} stable "
                     f"of {fit_info['candidates_tried']} candidates)")
    return "\n".join(lines)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    return f"{v:.3g}"
