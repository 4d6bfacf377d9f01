"""The robot's gaze shifts measured against human (and monkey) eye-head-torso data.

Pure functions and records, no I/O:

- ``measure_shift``: one simulated gaze shift of the yaw chain (eyes, neck, spine) of the
  paper's controller (Eq. 5 via ``gaze.experiments.run_planar``, ideal servos, 12 ms period):
  amplitudes, peak velocities, durations, onsets and their order.
- ``deviations``: each relation of ``gaze.human_refs.RELATIONS`` (the published ranges), the
  robot's value against its range; ``cost`` sums them up.

``gaze.human_fit`` fits a human-like profile to them.

Measurement conventions (ours, stated in docs/human_gaze.md): a joint moves while its velocity
in the direction of the shift is at least ``ONSET_DEG_S`` (10 deg/s); the head is the head in
space (neck + spine, the trunk turning the neck); the eye's movement ends when its velocity falls
below the threshold again, the head's likewise after its peak velocity.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from gaze.chain import ChainParams
from gaze.experiments import run_planar
from gaze.human_refs import INF, RELATIONS, Relation

DEG = math.pi / 180.0
ONSET_DEG_S = 10.0
WINDOW_S = 2.0  # the fixation after a shift (the head-contribution study held gaze 2 s)


# --- simulating and measuring one gaze shift ---------------------------------------------------


SETTLE_S = 60.0  # fixation before a shift from a steady posture (as step_experiment)


def settled_posture(p: ChainParams, target_rad: float, settle_s: float = SETTLE_S) -> np.ndarray:
    """The posture after fixating ``target_rad`` for ``settle_s`` from the neutral posture.

    Not Eq. 5's fixed point: near the centre h' = (U'U)' is tiny and the share-out between
    the joints converges over minutes, so the robot's posture depends on how long it looked.
    """
    if target_rad == 0.0:
        return np.zeros(p.size)
    return run_planar(p, np.full(int(settle_s / p.period_s), target_rad)).positions_rad[-1]


@dataclass(frozen=True)
class ShiftSpec:
    """A target jump of ``amplitude_deg`` from gaze ``start_deg``; ``start_posture_deg`` None
    starts from the posture after fixating the start for SETTLE_S, else from that posture
    (eye, neck, spine in deg)."""

    start_deg: float
    amplitude_deg: float
    start_posture_deg: tuple[float, ...] | None = None
    label: str = "steady"


@dataclass(frozen=True)
class ShiftMeasure:
    spec: ShiftSpec
    gaze_amplitude_deg: float
    gaze_at_eye_end_deg: float
    eye_amplitude_deg: float
    neck_amplitude_deg: float
    spine_amplitude_deg: float
    head_amplitude_deg: float
    head_final_deg: float
    eye_in_head_after_head_deg: float
    eye_peak_velocity_deg_s: float
    head_peak_velocity_deg_s: float
    neck_peak_velocity_deg_s: float
    spine_peak_velocity_deg_s: float
    eye_duration_ms: float | None
    head_duration_ms: float | None
    onset_ms: dict[str, float | None]
    head_onset_ms: float | None
    order: str
    positions_deg: np.ndarray = field(repr=False)
    period_s: float = field(repr=False, default=0.012)

    def lag_ms(self, joint: str) -> float | None:
        a, e = self.onset_ms.get(joint), self.onset_ms.get("eye")
        return None if a is None or e is None else a - e


def _onset(v: np.ndarray, thr: float) -> int | None:
    idx = np.nonzero(v >= thr)[0]
    return int(idx[0]) if len(idx) else None


def _end_after(v: np.ndarray, start: int, thr: float) -> int:
    idx = np.nonzero(v[start:] < thr)[0]
    return start + int(idx[0]) if len(idx) else len(v)


def measure_shift(p: ChainParams, spec: ShiftSpec, window_s: float = WINDOW_S) -> ShiftMeasure:
    """Simulate the shift ``spec`` on chain ``p`` and measure it (see the module docstring)."""
    if spec.start_posture_deg is None:
        start = settled_posture(p, spec.start_deg * DEG)
    else:
        start = np.array(spec.start_posture_deg, dtype=float) * DEG
    n = int(round(window_s / p.period_s))
    target = (spec.start_deg + spec.amplitude_deg) * DEG
    traj = run_planar(p, np.full(n, target), start)
    pos = np.vstack([start, traj.positions_rad]) / DEG  # deg; row 0 is the start
    sign = 1.0 if spec.amplitude_deg >= 0 else -1.0
    vel = sign * np.diff(pos, axis=0) / p.period_s  # deg/s in the shift's direction, per period
    k = {name: i for i, name in enumerate(p.names)}
    eye, neck, spine = k["eye"], k.get("neck"), k.get("spine")
    head_cols = [c for c in (neck, spine) if c is not None]
    head_pos = pos[:, head_cols].sum(axis=1) if head_cols else np.zeros(len(pos))
    head_vel = vel[:, head_cols].sum(axis=1) if head_cols else np.zeros(len(vel))
    ms = p.period_s * 1e3
    onsets: dict[str, int | None] = {name: _onset(vel[:, i], ONSET_DEG_S)
                                     for name, i in k.items()}
    eye_on = onsets["eye"]
    if eye_on is None:
        eye_end, eye_dur = 0, None
    else:
        eye_end = _end_after(vel[:, eye], eye_on, ONSET_DEG_S)
        eye_dur = (eye_end - eye_on) * ms
    head_on = _onset(head_vel, ONSET_DEG_S)
    if head_on is None:
        head_end, head_dur = eye_end, None
    else:
        peak = int(np.argmax(head_vel))
        head_end = _end_after(head_vel, max(peak, head_on), ONSET_DEG_S)
        head_dur = (head_end - head_on) * ms
    head_end = min(head_end, len(pos) - 1)
    at = lambda row, col: float(sign * (pos[row, col] - pos[0, col]))  # noqa: E731
    gaze = pos.sum(axis=1)
    timed = sorted((t, name) for name, t in onsets.items() if t is not None)
    order = ""
    for i, (t, name) in enumerate(timed):
        sep = "" if i == 0 else ("=" if t == timed[i - 1][0] else "<")
        order += sep + name
    return ShiftMeasure(
        spec=spec,
        gaze_amplitude_deg=float(sign * (gaze[max(head_end, min(eye_end, len(pos) - 1))]
                                         - gaze[0])),
        gaze_at_eye_end_deg=float(sign * (gaze[min(eye_end, len(pos) - 1)] - gaze[0])),
        eye_amplitude_deg=at(min(eye_end, len(pos) - 1), eye),
        neck_amplitude_deg=at(head_end, neck) if neck is not None else 0.0,
        spine_amplitude_deg=at(head_end, spine) if spine is not None else 0.0,
        head_amplitude_deg=float(sign * (head_pos[head_end] - head_pos[0])),
        head_final_deg=float(head_pos[-1]),
        eye_in_head_after_head_deg=float(pos[head_end, eye]),
        eye_peak_velocity_deg_s=float(vel[:, eye].max()),
        head_peak_velocity_deg_s=float(head_vel.max()),
        neck_peak_velocity_deg_s=float(vel[:, neck].max()) if neck is not None else 0.0,
        spine_peak_velocity_deg_s=float(vel[:, spine].max()) if spine is not None else 0.0,
        eye_duration_ms=eye_dur,
        head_duration_ms=head_dur,
        onset_ms={name: (None if t is None else t * ms) for name, t in onsets.items()},
        head_onset_ms=None if head_on is None else head_on * ms,
        order=order or "-",
        positions_deg=pos,
        period_s=p.period_s,
    )


CENTRE_AMPLITUDES_DEG = (5, 10, 15, 20, 25, 30, 40, 50, 60, 80, 100, 120)


def default_shifts() -> tuple[ShiftSpec, ...]:
    """Shifts of 5-120 deg from the centre, from -40 and -80 deg (steady postures), and with
    the eyes starting 14.3 deg contralateral (head +14.3 deg, gaze straight ahead)."""
    specs = [ShiftSpec(0.0, a, None, "centre") for a in CENTRE_AMPLITUDES_DEG]
    specs += [ShiftSpec(-40.0, a, None, "from -40") for a in (20, 40, 60, 80, 120)]
    specs += [ShiftSpec(-80.0, a, None, "from -80") for a in (40, 80, 120)]
    e = 0.25 / DEG
    specs += [ShiftSpec(0.0, a, (-e, e, 0.0), "eyes contralateral") for a in (20, 40, 60)]
    return tuple(specs)


def measure_all(p: ChainParams, shifts: Iterable[ShiftSpec] | None = None
                ) -> tuple[ShiftMeasure, ...]:
    return tuple(measure_shift(p, s) for s in (shifts or default_shifts()))


# --- deviations --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Deviation:
    relation: Relation
    robot: float | None
    inside: bool | None  # None: not judged (no published number)


def _centre(ms: Sequence[ShiftMeasure]) -> dict[float, ShiftMeasure]:
    return {m.spec.amplitude_deg: m for m in ms if m.spec.label == "centre"}


def robot_values(ms: Sequence[ShiftMeasure]) -> dict[str, float | None]:
    """Each relation's robot value from the measured shifts (``default_shifts``)."""
    c = _centre(ms)
    large = [m for a, m in c.items() if a >= 40]
    moved = [m for m in ms if m.head_onset_ms is not None]

    def threshold(joint: str) -> float:
        for a in sorted(c):
            on = c[a].head_onset_ms if joint == "head" else c[a].onset_ms.get(joint)
            if on is not None:
                return float(a)
        return INF

    contra = {m.spec.amplitude_deg: m for m in ms if m.spec.label == "eyes contralateral"}
    durations = [m.eye_duration_ms for m in ms if m.eye_duration_ms is not None]
    eye_first = [m for m in moved if m.onset_ms["eye"] is not None
                 and m.onset_ms["eye"] < m.head_onset_ms]
    return {
        "eye_peak_velocity_large": float(np.mean([m.eye_peak_velocity_deg_s for m in large])),
        "head_peak_velocity_large": float(np.mean([m.head_peak_velocity_deg_s for m in large])),
        "eye_velocity_change_20_60":
            c[60].eye_peak_velocity_deg_s - c[20].eye_peak_velocity_deg_s,
        "head_velocity_change_20_60":
            c[60].head_peak_velocity_deg_s - c[20].head_peak_velocity_deg_s,
        "eye_duration_max": float(max(durations)) if durations else None,
        "head_threshold": threshold("head"),
        "torso_threshold": threshold("spine"),
        "eye_amplitude_max": float(max(m.eye_amplitude_deg for m in c.values())),
        "eye_in_head_after_head":
            float(np.mean([abs(m.eye_in_head_after_head_deg) for m in large])),
        "head_share_steady": float(np.median(
            [m.head_final_deg / a for a, m in c.items() if a >= 10])),
        "eye_first_fraction": len(eye_first) / len(moved) if moved else None,
        "gaze_gain_at_eye_end":
            float(np.mean([m.gaze_at_eye_end_deg / m.spec.amplitude_deg for m in large])),
        "head_onset_lag": (float(np.mean([m.head_onset_ms - m.onset_ms["eye"] for m in moved
                                          if m.onset_ms["eye"] is not None]))
                           if moved else None),
        "eye_in_head_natural": None,
        "head_less_when_eyes_contralateral":
            contra[40].head_amplitude_deg - c[40].head_amplitude_deg if 40 in contra else None,
    }


def deviations(ms: Sequence[ShiftMeasure]) -> tuple[Deviation, ...]:
    values = robot_values(ms)
    out = []
    for r in RELATIONS:
        v = values.get(r.key)
        if not r.found or v is None or r.low is None or r.high is None:
            out.append(Deviation(r, v, None))
        else:
            out.append(Deviation(r, v, bool(r.low <= v <= r.high)))
    return tuple(out)


def cost(devs: Sequence[Deviation]) -> float:
    """Sum over judged relations of the distance outside the range, relative to its scale."""
    total = 0.0
    for d in devs:
        if d.inside is None or d.inside or d.robot is None:
            continue
        lo, hi = d.relation.low, d.relation.high
        finite = [abs(x) for x in (lo, hi) if x is not None and math.isfinite(x)]
        scale = max(max(finite, default=1.0), 1.0)
        if math.isinf(d.robot):
            total += 2.0
            continue
        gap = (lo - d.robot) if d.robot < lo else (d.robot - hi)
        total += min(gap / scale, 2.0)
    return total
