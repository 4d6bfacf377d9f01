"""A human-like profile of the gaze controller: a bounded grid search over a, eta, the
inertia exponent and the eye and neck speed limits (at most the servos' top speeds) that
brings the robot nearest the published ranges (``gaze.human``) while the paper's qualitative
claims (Fig. 4-6, ``paper_claims``) still hold."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from config.schema import RobotConfig
from config.validate import ConfigError
from gaze.chain import ChainParams, chain_params
from gaze.experiments import (
    amplitude_experiment,
    compare_experiment,
    frequency_experiment,
    step_experiment,
)
from gaze.human import ShiftSpec, cost, default_shifts, deviations, measure_all

# --- the paper's qualitative claims (the checks of tests/test_experiments.py) ------------------


def paper_claims(p: ChainParams, eta: float) -> dict[str, bool]:
    """Whether Fig. 4 (order of movement), Fig. 5 (shares) and Fig. 6 (orderings) still hold,
    with the thresholds of tests/test_experiments.py."""
    out: dict[str, bool] = {}
    r = step_experiment(p)
    h = r.half_rise_step
    eye = p.index("eye")
    pos = r.trajectory.positions_rad
    pk = r.peak_step["eye"]
    out["fig4_order_eye_neck_spine"] = r.switch_step <= h["eye"] < h["neck"] < h["spine"]
    out["fig4_eye_peaks_then_turns_back"] = bool(
        r.switch_step + 2 <= pk <= r.switch_step + 15 and r.eye_overshoot_rad > 0.05
        and pos[pk + 50, eye] < pos[pk, eye])
    out["fig4_steady_error_small"] = 0 < r.final_error_rad < 0.1 and all(
        v > 0 for v in r.final_rad.values())
    f = frequency_experiment(p)
    a0, a1 = f.windows[0], f.windows[-1]
    out["fig5a_fast_targets_eyes"] = bool(
        a1.share["eye"] > a0.share["eye"] + 0.15 and a1.share["neck"] < a0.share["neck"]
        and a1.share["spine"] < a0.share["spine"])
    am = amplitude_experiment(p)
    b0, b1 = am.windows[0], am.windows[-1]
    necks = [w.share["neck"] for w in am.windows]
    out["fig5b_large_targets_neck_spine"] = bool(
        b1.share["neck"] > b0.share["neck"] + 0.1 and b1.share["spine"] > b0.share["spine"] + 0.1
        and np.all(np.diff(necks[2:]) > -0.01))
    c = compare_experiment(p, eta)

    def m(s: str, fld: str) -> np.ndarray:
        return np.array([getattr(x, fld) for x in c.metrics[s]])

    err = {s: m(s, "tracking_error_rad_s") for s in c.metrics}
    d = {s: m(s, "discomfort_s") for s in c.metrics}
    w = {s: m(s, "work_j") for s in c.metrics}
    angles = np.array(c.angles_rad)
    reach = angles <= p.limits_rad[eye]
    out["fig6_more_joints_less_error"] = bool(
        np.all(err["all"] < err["no_spine"]) and np.all(err["no_spine"] < err["eyes_only"]))
    out["fig6_more_joints_less_discomfort"] = bool(
        np.all(d["all"] < d["no_spine"]) and np.all(d["all"][reach] < d["eyes_only"][reach])
        and np.all(d["no_spine"][angles < 0.5] < d["eyes_only"][angles < 0.5]))
    out["fig6_simple_strategy_costs_more"] = bool(
        np.all(w["naive"] > 5 * w["all"]) and d["naive"].sum() > 2 * d["all"].sum()
        and np.all(d["naive"][angles >= 1.0] > 2 * d["all"][angles >= 1.0]))
    return out


# --- fitting a human-like profile --------------------------------------------------------------


@dataclass(frozen=True)
class Candidate:
    a: float
    eta: float
    inertia_exponent: float
    eye_speed_rad_s: float
    neck_speed_rad_s: float

    def as_dict(self) -> dict[str, float]:
        return {"a": self.a, "eta": self.eta, "inertia_exponent": self.inertia_exponent,
                "eye_max_speed_rad_s": self.eye_speed_rad_s,
                "neck_max_speed_rad_s": self.neck_speed_rad_s}


FIT_GRID = {
    "a": (0.05, 0.1, 0.2),
    "eta": (0.05, 0.1, 0.2, 0.3, 0.45),
    "inertia_exponent": (0.25, 0.4, 0.55, 0.7),
    "eye_fraction": (0.5, 0.75, 1.0),    # of the eye servos' top speed
    "neck_fraction": (0.5, 1.0),         # of the neck servo's top speed
}


def with_candidate(cfg: RobotConfig, c: Candidate) -> RobotConfig:
    """``cfg`` with the candidate's controller parameters in both chains' gaze settings."""
    gaze = cfg.gaze

    def chain(ch):
        joints = []
        for j in ch.joints:
            if j.name == "eye":
                j = replace(j, max_speed_rad_s=c.eye_speed_rad_s)
            elif j.name == "neck":
                j = replace(j, max_speed_rad_s=c.neck_speed_rad_s)
            joints.append(j)
        return replace(ch, joints=tuple(joints) if isinstance(ch.joints, tuple) else joints)

    gaze = replace(gaze, a=c.a, eta=c.eta, inertia_exponent=c.inertia_exponent,
                   yaw=chain(gaze.yaw), pitch=chain(gaze.pitch))
    return replace(cfg, gaze=gaze)


def servo_top_speed(cfg: RobotConfig, joint: str) -> float:
    """The slowest top speed of the yaw joint's actuators (the hardware limit)."""
    j = next(j for j in cfg.gaze.yaw.joints if j.name == joint)
    return min(cfg.actuator(a).max_speed_rad_s for a in j.actuators)


@dataclass(frozen=True)
class FitResult:
    best: Candidate
    best_cost: float
    claims: dict[str, bool]
    tried: int
    stable: int
    ranking: tuple[tuple[float, Candidate], ...] = field(repr=False)


def fit(cfg: RobotConfig, grid: dict[str, Sequence[float]] | None = None,
        shifts: Sequence[ShiftSpec] | None = None, check_claims: int = 60) -> FitResult:
    """Grid search: every stable candidate is scored by ``cost``; the best one for which all
    ``paper_claims`` hold (of the ``check_claims`` best) is returned."""
    from gaze.stability import check_config

    g = grid or FIT_GRID
    eye_top, neck_top = servo_top_speed(cfg, "eye"), servo_top_speed(cfg, "neck")
    shifts = tuple(shifts or default_shifts())
    scored: list[tuple[float, Candidate]] = []
    tried = 0
    for a, eta, ex, ef, nf in itertools.product(g["a"], g["eta"], g["inertia_exponent"],
                                                g["eye_fraction"], g["neck_fraction"]):
        tried += 1
        c = Candidate(a, eta, ex, round(ef * eye_top, 6), round(nf * neck_top, 6))
        cc = with_candidate(cfg, c)
        try:
            check_config(cc)
        except ConfigError:
            continue
        p = chain_params(cc, "yaw")
        scored.append((cost(deviations(measure_all(p, shifts))), c))
    # ties (a speed limit that is never reached) go to the faster, unchanged servo setting
    scored.sort(key=lambda t: (round(t[0], 9), -t[1].eye_speed_rad_s, -t[1].neck_speed_rad_s))
    if not scored:
        raise ValueError("no stable candidate in the grid")
    for value, c in scored[:check_claims]:
        cc = with_candidate(cfg, c)
        claims = paper_claims(chain_params(cc, "yaw"), c.eta)
        if all(claims.values()):
            return FitResult(c, value, claims, tried, len(scored), tuple(scored))
    value, c = scored[0]
    claims = paper_claims(chain_params(with_candidate(cfg, c), "yaw"), c.eta)
    return FitResult(c, value, claims, tried, len(scored), tuple(scored))


def profile_yaml(c: Candidate, cost_value: float, paper_cost: float) -> str:
    """The fitted candidate as a partial config to merge over the bundled robot."""
    return (
        "# Human-like gaze profile for Robotinho: the paper's controller (Eq. 1-5) with its\n"
        "# parameters fitted to published human/monkey eye-head-torso relations\n"
        "# (docs/human_gaze.md) by `robotinho experiment human --fit`, within the servos' top\n"
        "# speeds. Use: robotinho simulate --config config/profiles/human_like.yaml\n"
        f"# fit cost {cost_value:.3f} (the paper's profile: {paper_cost:.3f}); lower is nearer.\n"
        "gaze:\n"
        f"  a: {c.a:g}\n"
        f"  eta: {c.eta:g}\n"
        f"  inertia_exponent: {c.inertia_exponent:g}\n"
        "  yaw:\n"
        "    joints:\n"
        f"      - {{name: eye, max_speed_rad_s: {c.eye_speed_rad_s:g}}}\n"
        f"      - {{name: neck, max_speed_rad_s: {c.neck_speed_rad_s:g}}}\n"
        "  pitch:\n"
        "    joints:\n"
        f"      - {{name: eye, max_speed_rad_s: {c.eye_speed_rad_s:g}}}\n"
        f"      - {{name: neck, max_speed_rad_s: {c.neck_speed_rad_s:g}}}\n"
    )
