"""``robotinho config``: validate a config file and print the merged robot's main figures."""

from __future__ import annotations

import argparse
import json
import math

from config import RobotConfig


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("config", help="check a config file and show the gaze chains it gives")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.set_defaults(run=run)
    return p


def summary(cfg: RobotConfig) -> dict:
    """The robot's name, actuator count and, per chain, gains, limits and the stability bound."""
    from gaze.chain import chain_params
    from gaze.stability import spectral_bound

    chains = {}
    for axis in ("yaw", "pitch"):
        p = chain_params(cfg, axis)
        chains[axis] = {
            "joints": list(p.names),
            "limit_rad": list(p.limits_rad),
            "step_size": [round(g, 6) for g in p.gains],
            "linear_beyond_rad": [None if math.isinf(x) else round(x, 6) for x in p.x_lin_rad],
            "inertia_kg_m2": [float(f"{i:.6g}") for i in p.inertias_kg_m2],
            "rho": round(spectral_bound(p), 6),
        }
    return {
        "name": cfg.name,
        "actuators": len(cfg.actuators),
        "control_period_s": cfg.control_period_s,
        "cameras": [c.name for c in cfg.cameras],
        "exhibits": [e.name for e in cfg.exhibits],
        "chains": chains,
    }


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    info = summary(cfg)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    period_ms = cfg.control_period_s * 1e3
    print(f"{info['name']}: {info['actuators']} actuators, period {period_ms:g} ms")
    for axis, c in info["chains"].items():
        print(f"  {axis}: " + ", ".join(
            f"{n} (b={b}, eta/I={g}, linear beyond {x})"
            for n, b, g, x in zip(c["joints"], c["limit_rad"], c["step_size"],
                                  c["linear_beyond_rad"])
        ) + f"; rho={c['rho']}")
    return 0
